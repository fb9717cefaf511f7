#!/usr/bin/env python3
"""Write the LIGGGHTS decks of the 3D poured pile (dem-data/pour3d, README.md).

Geometry: the SPH scene examples/pile.toml (Yuu & Umekage, Figs. 5-6) shifted down by 70 mm:
fully 3D (`boundary f f f`); a finite horizontal disc of diameter 70 mm (ASCII STL mesh,
centred on x = y = 0, top face z = 0, free edge); a steady stream of grains enters downwards
through a circular exit of diameter 15 mm centred on the axis at z = 30 mm (the 30 mm drop of
the scene) at the mass rate 0.106 kg/s for 0.30 s (31.8 g); what flows off the disc edge is
deleted below it; after the pour the run continues until the grains on the disc are at rest
(the KE rule of dem-data/heap3d), with a cap.
Material, contact block and time-step rule: those of dem-data/heap3d (the dem-data beads,
size scaled), copied unchanged.  Geometry and times in SI, the same at both grain sizes; the
neighbour skin, the deletion level and the rest-check chunk scale with d.

The stream: LIGGGHTS' `fix insert/stream` places the grains of each packet at random without
overlap in the exit circle extruded upwards by one packet length; it cannot reach the SPH's
solid fraction 0.6, so the stream enters at the same mass rate through the same exit at a lower
nominal solid fraction, phi_nom = Q / (rho_s A_exit V_ENTRY) = 0.40, hence faster (V_ENTRY =
0.60 m/s instead of 0.4 m/s).  Its measured solid fraction and speed just below the exit and
its impact speed are in stream.txt (reduce_pour3d.py).

Usage: python3 gen_pour3d.py [--test]   (--test: a short, small smoke-test deck in test/)
Writes in.pour3d_<run>, plate_D70mm.stl and exit_D15mm.stl next to this script.
"""
import math
import os
import sys

TEST = "--test" in sys.argv
HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "test") if TEST else HERE

# ---- material: the dem-data beads (as dem-data/heap3d/gen_heap3d.py), only the size is scaled --
E_YOUNG = 5.0e7  # Pa
NU = 0.25
REST = 0.9  # coefficient of restitution (grain-grain and grain-wall)
MU = 0.4  # sliding friction (grain-grain and grain-wall)
MU_R = 0.12  # epsd2 rolling friction (grain-grain and grain-wall)
RHO_S = 2500.0  # kg/m^3
DIAM_RATIO = (0.9, 1.0, 1.1)  # equal number fractions, times the mean diameter
G = 9.81  # m/s^2, along -z
DT_FRAC = 0.15  # time step as a fraction of the Rayleigh time of the smallest grain

# ---- geometry (SI), examples/pile.toml with the plate top at z = 0 ------------------------
Z_SHIFT = 0.070  # the scene's plate top (deck z = scene z - Z_SHIFT)
D_PLATE = 0.070  # plate (disc) diameter, centred on x = y = 0, top face z = 0, free edge
DR_PLATE = 0.004  # ring spacing of the plate mesh (2 d at d = 2 mm, as dem-data/heap3d; edges 3.9-5.5 mm)
D_EXIT = 0.015  # exit diameter, centred on the axis
Z_EXIT = 0.030  # exit height above the plate top face (scene: 100 mm - 70 mm)
DR_EXIT = 0.0015  # ring spacing of the exit-face mesh
XY_HALF = 0.100  # domain x, y in [-XY_HALF, XY_HALF] (grains that leave it are off the plate)
Z_FLOOR = -0.030  # domain bottom
Z_TOP_MARGIN = 0.030  # domain top above the insertion volume
Z_DELETE_D = -2.0  # grains below z = -2 d (off the plate, falling) are deleted
SKIN_D = 0.1  # neighbour skin

# ---- stream (examples/pile.toml: 0.106 kg/s for 0.30 s; SPH 0.4 m/s at solid fraction 0.6) --
Q = 0.106  # kg/s
T_FEED = 0.30  # s
V_ENTRY = 0.60  # m/s downwards at the exit face: nominal solid fraction Q / (rho_s A_exit V_ENTRY) = 0.40
# (the densest LIGGGHTS fills in every packet: nominal 0.42 still does, 0.45 leaves packets short;
# all_in yes - whole grains inside the exit circle - already leaves them short at 0.35)
N_PACKETS = 20  # insertion packets over T_FEED (15 ms each)
MAXATTEMPT = 200  # insertion attempts per grain (overlap check)
ALL_IN = "no"  # grain centres uniformly over the exit circle (as the SPH's particles)
STREAM_EVERY = 0.0005  # s between samples of the stream (stream.txt)
H_LAYER = 0.003  # sampling layers: 3 mm high ...
R_LAYER_EXTRA_D = 1.0  # ... radius D_EXIT/2 + 1 d (grains counted by their centres)
Z_LAYERS = ((Z_EXIT - H_LAYER, Z_EXIT), (0.5 * Z_EXIT - 0.5 * H_LAYER, 0.5 * Z_EXIT + 0.5 * H_LAYER),
            (0.001, 0.001 + H_LAYER))  # just below the exit, mid-drop, just above the plate
T_SNAP = 0.14  # s: frames at T_SNAP and 4 T_SNAP = 0.56 s (the scene's snapshots)

# ---- run control (the rest rule of dem-data/heap3d) ---------------------------------------
T_CHUNK = 0.01  # s between deletions / stop checks after the pour, times sqrt(d / 2 mm)
T_REST_MIN = 0.26  # s after the end of the pour before the stop test is applied (past 0.56 s)
T_REST_MAX = 1.5  # s, cap after the end of the pour
V_STOP = 1.0e-3  # m/s: at rest when the fastest grain on the plate is below this ...
KE_STOP = 1.0e-6  # ... or the translational KE on the plate is below KE_STOP * m_plate g z_top

# ---- runs: (tag, mean diameter, insertion seed, mass-rate factor) --------------------------
SEEDS = (15485863, 15485867, 32452843)  # dem-data/heap3d s1 s2 s3
RUNS = [(f"s{k + 1}", 2.0e-3, s, 1.0) for k, s in enumerate(SEEDS)] + [
    ("d15_s1", 1.5e-3, SEEDS[0], 1.0),  # scale check, d = 1.5 mm
    ("lr_s1", 2.0e-3, SEEDS[0], 1.0 / 3.0),  # a third of the rate for three times as long (not the scene)
]
PRODUCTION = ("s1", "s2", "s3")
TEMPLATE_SEEDS = (86028121, 86028157, 49979687, 49979693)  # as dem-data/heap3d, fixed in every run

if TEST:
    T_FEED, N_PACKETS = 0.06, 4
    T_REST_MIN, T_REST_MAX = 0.02, 0.04
    T_SNAP = 0.02
    RUNS = [("test", 2.0e-3, SEEDS[0], 1.0)]


def rayleigh_time(r):
    g_shear = E_YOUNG / (2.0 * (1.0 + NU))
    return math.pi * r * math.sqrt(RHO_S / g_shear) / (0.1631 * NU + 0.8766)


def geometry(d, rate=1.0):
    """rate: mass-rate factor; the same mass is poured in T_FEED / rate through the same exit at the
    same entry speed (nominal solid fraction times rate), in packets of the same length"""
    diams = [f * d for f in DIAM_RATIO]
    v_mean = math.pi / 6.0 * sum(x**3 for x in diams) / 3.0
    dt_raw = DT_FRAC * rayleigh_time(diams[0] / 2.0)
    dt = float(f"{dt_raw:.2g}")
    a_exit = math.pi * D_EXIT**2 / 4.0
    v_entry = V_ENTRY
    q = Q * rate
    phi_nom = q / (RHO_S * a_exit * v_entry)
    n_pk = int(round(N_PACKETS / rate))
    ie = int(round(T_FEED / (N_PACKETS * dt)))  # steps between packets
    mass = Q * T_FEED
    return dict(d=d, diams=diams, v_mean=v_mean, dt=dt, dt_rayleigh=rayleigh_time(diams[0] / 2.0),
                a_exit=a_exit, v_entry=v_entry, phi_nom=phi_nom, q=q, rate=rate, n_packets=n_pk,
                insert_every=ie, t_feed=n_pk * ie * dt,
                packet_length=v_entry * ie * dt, mass=mass, n_grains_nominal=mass / (RHO_S * v_mean),
                n_snap=int(round(T_SNAP / dt)), tscale=math.sqrt(d / 2.0e-3),
                v_impact_free_fall=math.sqrt(v_entry**2 + 2 * G * Z_EXIT),
                v_impact_sph=math.sqrt(0.4**2 + 2 * G * Z_EXIT))


def disc_triangles(R, dr):
    """dem-data/heap3d/gen_heap3d.py: concentric rings, circle k (radius k dr, k = 1..K) carries
    6k points; ring k is cut into 6(2k-1) triangles (the centre is a fan of 6).  The rim is a
    6K-gon inscribed in the circle of radius R."""
    K = max(int(round(R / dr)), 1)
    dr = R / K

    def circ(k):
        if k == 0:
            return [(0.0, 0.0)]
        return [(k * dr * math.cos(2 * math.pi * i / (6 * k)), k * dr * math.sin(2 * math.pi * i / (6 * k)))
                for i in range(6 * k)]

    tris = []
    for k in range(1, K + 1):
        inner, outer = circ(k - 1), circ(k)
        ni, no = len(inner), len(outer)
        if k == 1:
            for i in range(no):
                tris.append((inner[0], outer[i], outer[(i + 1) % no]))
            continue
        i = j = 0
        while i < ni or j < no:
            a, b = inner[i % ni], outer[j % no]
            if i >= ni:
                adv_outer = True
            elif j >= no:
                adv_outer = False
            else:
                adv_outer = math.dist(a, outer[(j + 1) % no]) <= math.dist(b, inner[(i + 1) % ni])
            if adv_outer:
                tris.append((a, b, outer[(j + 1) % no]))
                j += 1
            else:
                tris.append((a, b, inner[(i + 1) % ni]))
                i += 1
    return tris, K


def write_stl(path, R, dr, z, name, area_equivalent=False):
    """flat disc mesh at height z, normal +z.  area_equivalent: scale the mesh so that the
    area of its 6K-gon rim equals pi R^2 (the exit face: the stream's cross-section)."""
    tris, K = disc_triangles(R, dr)
    n = 6 * K
    ratio = n / (2 * math.pi) * math.sin(2 * math.pi / n)  # polygon area / circle area
    s = 1.0 / math.sqrt(ratio) if area_equivalent else 1.0
    with open(path, "w") as f:
        f.write(f"solid {name}\n")
        for t in tris:
            (x0, y0), (x1, y1), (x2, y2) = t
            if (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0) < 0:
                t = (t[0], t[2], t[1])
            f.write("  facet normal 0 0 1\n    outer loop\n")
            for p in t:
                f.write(f"      vertex {s * p[0]:.10g} {s * p[1]:.10g} {z:.10g}\n")
            f.write("    endloop\n  endfacet\n")
        f.write(f"endsolid {name}\n")
    return dict(facets=len(tris), rings=K, rim_polygon=n, rim_area_over_circle=ratio * s * s, scale=s)


STL_PLATE, STL_EXIT = "plate_D70mm.stl", "exit_D15mm.stl"


def deck(tag, d, seed, rate=1.0):
    g = geometry(d, rate)
    dt, ts = g["dt"], g["tscale"]
    L = XY_HALF
    zhi = Z_EXIT + g["packet_length"] + Z_TOP_MARGIN
    nchunk = max(int(round(T_CHUNK * ts / dt)), 1)
    nrest_min = int(math.ceil(T_REST_MIN / (nchunk * dt)))
    nrest_max = int(math.ceil(T_REST_MAX / (nchunk * dt)))
    ie, npk = g["insert_every"], g["n_packets"]
    nsample = max(int(round(STREAM_EVERY / dt)), 1)
    n_tail = 20  # steps after the last packet's interval (its last grains cross the exit face)
    fmt_a = "%d %d " + " ".join(["%.10g"] * 9)
    wall = "model hertz tangential history rolling_friction epsd2"
    rl = D_EXIT / 2 + R_LAYER_EXTRA_D * d
    layers = "\n".join(f"region rl{k} cylinder z 0 0 {rl:.10g} {z0:.10g} {z1:.10g} units box"
                       for k, (z0, z1) in enumerate(Z_LAYERS))
    lvars = []
    lcols = []
    for k in range(len(Z_LAYERS)):
        lvars.append(f"compute r2l{k} all reduce/region rl{k} sum v_r2\n"
                     f"variable n{k} equal count(all,rl{k})\nvariable m{k} equal mass(all,rl{k})\n"
                     f"variable vz{k} equal vcm(all,z,rl{k})\nvariable rr{k} equal sqrt(c_r2l{k}/(v_n{k}+1e-30))")
        lcols += [f"${{n{k}}}", f"${{m{k}}}", f"${{vz{k}}}", f"${{rr{k}}}"]
    ltitle = " ".join(f"n{k} mass{k} vz{k} rms_r{k}" for k in range(len(Z_LAYERS)))
    lz = ", ".join(f"{k}: z in [{z0:g}, {z1:g}] m" for k, (z0, z1) in enumerate(Z_LAYERS))
    nsnap = g["n_snap"]
    return f"""# grainsph dem-data/pour3d: 3D poured pile on a finite disc ({tag})
# written by dem-data/pour3d/gen_pour3d.py; see dem-data/pour3d/README.md
# examples/pile.toml shifted down by {Z_SHIFT * 1e3:g} mm: plate (disc) D {D_PLATE:g} m, top face z = 0; exit D {D_EXIT:g} m at z = {Z_EXIT:g} m
# d_mean {d:g} m; stream {g['q']:.6g} kg/s for {g['t_feed']:.6g} s ({g['mass']:.6g} kg, ~{g['n_grains_nominal']:.0f} grains), entry speed
# {g['v_entry']:.6g} m/s (nominal solid fraction {g['phi_nom']:.4f}); {npk} packets of {ie} steps ({g['packet_length'] * 1e3:.4g} mm);
# dt {dt:g} s ({dt / g['dt_rayleigh']:.3f} x Rayleigh time {g['dt_rayleigh']:.4g} s of the smallest grain)
units           si
atom_style      granular
atom_modify     map array
boundary        f f f
newton          off
communicate     single vel yes
region          box block {-L:.10g} {L:.10g} {-L:.10g} {L:.10g} {Z_FLOOR:.10g} {zhi:.10g} units box
create_box      1 box

# ---- contact model (as dem-data/heap3d): Hertz-Mindlin with history, epsd2 rolling resistance ----
neighbor        {SKIN_D * d:g} bin
neigh_modify    delay 0
fix m1 all property/global youngsModulus peratomtype {E_YOUNG:g}
fix m2 all property/global poissonsRatio peratomtype {NU:g}
fix m3 all property/global coefficientRestitution peratomtypepair 1 {REST:g}
fix m4 all property/global coefficientFriction peratomtypepair 1 {MU:g}
fix m5 all property/global coefficientRollingFriction peratomtypepair 1 {MU_R:g}
pair_style      gran {wall}
pair_coeff      * *
timestep        {dt:g}
fix grav all gravity {G:g} vector 0 0 -1

# ---- plate: finite disc mesh (same material type 1), top face z = 0, D {D_PLATE:g} m; wall force per grain stored ----
fix plate all mesh/surface file {STL_PLATE} type 1
fix wplate all wall/gran {wall} mesh n_meshes 1 meshes plate store_force yes
# ---- exit face (insertion face only, not a wall): D {D_EXIT:g} m at z = {Z_EXIT:g} m ----
fix exitface all mesh/surface/planar file {STL_EXIT} type 1
fix integr all nve/sphere

# ---- grains: {g['diams'][0]:g}/{g['diams'][1]:g}/{g['diams'][2]:g} m, equal number fractions ----
fix pts1 all particletemplate/sphere {TEMPLATE_SEEDS[0]} atom_type 1 density constant {RHO_S:g} radius constant {g['diams'][0] / 2:.10g}
fix pts2 all particletemplate/sphere {TEMPLATE_SEEDS[1]} atom_type 1 density constant {RHO_S:g} radius constant {g['diams'][1] / 2:.10g}
fix pts3 all particletemplate/sphere {TEMPLATE_SEEDS[2]} atom_type 1 density constant {RHO_S:g} radius constant {g['diams'][2] / 2:.10g}
fix pdd all particledistribution/discrete/numberbased {TEMPLATE_SEEDS[3]} 3 pts1 0.3333333 pts2 0.3333333 pts3 0.3333334
fix ins all insert/stream seed {seed} distributiontemplate pdd mass {g['mass']:.10g} massrate {g['q']:.10g} insert_every {ie} overlapcheck yes maxattempt {MAXATTEMPT} all_in {ALL_IN} vel constant 0 0 {-g['v_entry']:.10g} insertion_face exitface

# ---- monitors (as dem-data/heap3d) ----
region gone block INF INF INF INF INF {Z_DELETE_D * d:.10g} units box
variable vmag atom sqrt(vx*vx+vy*vy+vz*vz)*(z>0)
variable rad atom sqrt(x*x+y*y)*(z>0)
compute vm all reduce max v_vmag v_rad
compute erot all erotate/sphere
compute kea all ke/atom
variable keon atom c_kea*(z>0)
variable mon atom mass*(z>0)
compute kep all reduce sum v_keon v_mon
variable keplate equal c_kep[1]
variable mplate equal c_kep[2]
variable pescale equal c_kep[2]*{G:g}*bound(all,zmax)
variable kerel equal v_keplate/(v_pescale+1e-30)
variable vmax equal c_vm[1]
variable rmaxon equal c_vm[2]
variable fzw atom f_force_wplate[3]
compute fwall all reduce sum v_fzw
variable fzplate equal c_fwall
variable step equal step
variable time equal time
variable natoms equal count(all)
variable mass equal mass(all)
variable ke equal ke
variable erot equal c_erot
variable ztop equal bound(all,zmax)
thermo          {nchunk}
thermo_style    custom step time atoms ke c_erot v_vmax v_ztop v_rmaxon v_kerel v_mplate v_fzplate
thermo_modify   lost ignore norm no
fix ts all print {nchunk} "${{step}} ${{time}} ${{natoms}} ${{mass}} ${{ke}} ${{erot}} ${{vmax}} ${{ztop}} ${{rmaxon}} ${{mplate}} ${{keplate}} ${{kerel}} ${{fzplate}}" screen no file timeseries.txt title "# step time natoms mass ke erot vmax_on_plate ztop rmax_on_plate(centre) mass_on_plate ke_on_plate ke_on_plate/(m_plate*g*ztop) fz_wall_on_grains"

# ---- stream samples: cylinders of radius {rl:g} m around the axis ({lz}) ----
{layers}
variable r2 atom x*x+y*y
variable nins equal f_ins[1]
variable mins equal f_ins[2]
{chr(10).join(lvars)}
fix st all print {nsample} "${{step}} ${{time}} ${{nins}} ${{mins}} {' '.join(lcols)}" screen no file stream.txt title "# step time n_inserted mass_inserted {ltitle}  (layers {lz}; radius {rl:g} m; counted by centre)"

# ---- frames at {T_SNAP:g} s and {4 * T_SNAP:g} s (every {nsnap} steps; the run script keeps those two) ----
dump snap all custom {nsnap} snap_*.dump id type radius mass x y z vx vy vz

# ---- pour: {npk} packets of {ie} steps, deletion of falling grains after each ----
variable p loop {npk}
label feed
run {ie}
delete_atoms region gone compress no
next p
jump SELF feed
run {n_tail}
variable tf equal time
variable tfeed equal ${{tf}}
print "FEED END t = ${{tfeed}} s inserted ${{nins}} grains mass ${{mins}} kg natoms ${{natoms}}"
unfix st
unfix ins
write_dump all custom feed_end.dump id type radius mass x y z vx vy vz  # 6 digits

# ---- come to rest: chunks, deletion, KE stop rule (from {T_REST_MIN:g} s after the pour, cap {T_REST_MAX:g} s) ----
variable j loop {nrest_max}
label rest_loop
run {nchunk}
delete_atoms region gone compress no
if "${{j}} == {nrest_min}" then "undump snap"
if "${{j}} >= {nrest_min} && ${{vmax}} < {V_STOP:g}" then "jump SELF rest"
if "${{j}} >= {nrest_min} && ${{kerel}} < {KE_STOP:g}" then "jump SELF rest"
next j
jump SELF rest_loop
print "CAP REACHED: the pile did not meet the rest criterion within {T_REST_MAX:g} s after the pour"
label rest
variable tend equal time
print "END t = ${{tend}} s (pour ended at ${{tfeed}} s) natoms ${{natoms}} vmax_on_plate ${{vmax}} ke_on_plate/(m g ztop) ${{kerel}} ke ${{ke}} erot ${{erot}} fz_wall ${{fzplate}} m_plate ${{mplate}}"
run 0
write_dump all custom final.dump id type radius mass x y z vx vy vz f_force_wplate[3] modify format "{fmt_a}"
"""


def main():
    os.makedirs(OUT, exist_ok=True)
    mp = write_stl(os.path.join(OUT, STL_PLATE), D_PLATE / 2, DR_PLATE, 0.0, "plate")
    me = write_stl(os.path.join(OUT, STL_EXIT), D_EXIT / 2, DR_EXIT, Z_EXIT, "exit", area_equivalent=True)
    print(f"{STL_PLATE}: {mp['facets']} facets, {mp['rings']} rings, rim {mp['rim_polygon']}-gon "
          f"(area {mp['rim_area_over_circle']:.5f} of the circle)")
    print(f"{STL_EXIT}: {me['facets']} facets, {me['rings']} rings, rim {me['rim_polygon']}-gon scaled by "
          f"{me['scale']:.5f} (area {me['rim_area_over_circle']:.5f} of the circle)")
    for tag, d, seed, rate in RUNS:
        g = geometry(d, rate)
        with open(os.path.join(OUT, f"in.pour3d_{tag}"), "w") as f:
            f.write(deck(tag, d, seed, rate))
        print(f"in.pour3d_{tag}: d {d:g} m, dt {g['dt']:g} s, {g['n_grains_nominal']:.0f} grains, entry "
              f"{g['v_entry']:.4g} m/s (phi_nom {g['phi_nom']:.4f}, {g['q']:.4g} kg/s), {g['n_packets']} packets x {g['insert_every']} steps "
              f"({g['packet_length'] * 1e3:.3g} mm), free-fall impact {g['v_impact_free_fall']:.3f} m/s "
              f"(SPH 0.4 m/s entry: {g['v_impact_sph']:.3f})")


if __name__ == "__main__":
    main()
