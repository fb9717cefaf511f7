#!/usr/bin/env python3
"""Write the LIGGGHTS decks of the grainsph poured-heap test (dem-data/pour2d, README.md).

Geometry: quasi-2D slab periodic in y; a finite horizontal plate (ASCII STL mesh, x in
[-W/2, W/2], top face z = 0, free edges); a steady stream of grains enters through a
horizontal exit face (x in [-B/2, B/2], the whole periodic depth) at z = Z_EXIT, moving
downwards at V_ENTRY, for T_FEED at the mass rate Q (per metre of depth); the grains fall
freely onto the plate and build a heap; what flows off the plate edges is deleted below the
plate; after the feed the run continues until the grains on the plate are at rest (the KE
rule of dem-data/heap).  Material and contact block: those of dem-data/heap.  Geometry and
times in SI (the same at both grain sizes); only the slab depth (5 d), the neighbour skin and
the deletion level scale with d.

Usage: python3 gen_pour2d.py [--test]   (--test: a short smoke-test deck in test/)
Writes in.pour2d_<run>, plate_pour_d<d>mm.stl and exit_d<d>mm.stl next to this script.
"""
import math
import os
import sys

TEST = "--test" in sys.argv
HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "test") if TEST else HERE

# ---- material: dem-data/heap (the dem-data beads, size scaled) ------------------------------
E_YOUNG = 5.0e7  # Pa
NU = 0.25
REST = 0.9  # coefficient of restitution (grain-grain and grain-wall)
MU = 0.4  # sliding friction (grain-grain and grain-wall)
MU_R = 0.12  # epsd2 rolling friction (grain-grain and grain-wall)
RHO_S = 2500.0  # kg/m^3
DIAM_RATIO = (0.9, 1.0, 1.1)  # equal number fractions
G = 9.81  # m/s^2, along -z
DT_FRAC = 0.15  # time step as a fraction of the Rayleigh time of the smallest grain

# ---- geometry (SI), as examples/pile-2d.toml ---------------------------------------------
W = 0.100  # plate width, x in [-W/2, W/2]
B_EXIT = 0.015  # exit width, x in [-B/2, B/2]
Z_EXIT = 0.030  # exit height above the plate top face
DEPTH_D = 5.0  # periodic slab depth along y, in units of d
X_MARGIN = 0.100  # domain beyond each plate edge (bounced grains, grains falling off)
Z_FLOOR = -0.040  # domain bottom
Z_TOP_MARGIN = 0.030  # domain top above the insertion volume
Z_DELETE_D = -2.0  # grains below z = -2 d (off the plate, falling) are deleted
SKIN_D = 0.1  # neighbour skin

# ---- stream -------------------------------------------------------------------------------
Q_LINE = 9.0  # kg/s per metre of depth (pile-2d.toml)
T_FEED = 0.15  # s
V_ENTRY = 0.75  # m/s downwards at the exit face (0.7 m/s: short packets; SPH scene: 0.4 m/s at 0.6)
N_PACKETS_PER_T = 10  # insertion packets per T_FEED (packet length V_ENTRY*T_FEED/10 = 12 mm)
MAXATTEMPT = 200  # insertion attempts per grain (overlap check)
ALL_IN = "yes"  # grains entirely inside the insertion volume
STREAM_EVERY = 0.0005  # s between samples of the stream (stream.txt)
Z_SAMPLE_EXIT = (-0.003, 0.0)  # sampling layer just below the exit, relative to Z_EXIT
Z_SAMPLE_PLATE = (0.001, 0.004)  # sampling layer just above the plate (impact speed, early)

# ---- run control --------------------------------------------------------------------------
T_CHUNK = 0.01  # s between deletions / stop checks, times sqrt(d / 2 mm) (as dem-data/heap)
T_REST_MIN = 0.2  # s after the end of the feed before the stop test is applied
T_REST_MAX = 1.5  # s, cap after the end of the feed
V_STOP = 1.0e-3  # m/s: at rest when the fastest grain on the plate is below this ...
KE_STOP = 1.0e-6  # ... or the translational KE on the plate is below KE_STOP * m_plate g z_top

# ---- runs: (tag, mean diameter, insertion seed, mass-rate factor) --------------------------
SEEDS = (15485863, 15485867, 32452843)  # dem-data/heap s1 s2 s3
RUNS = [(f"s{k + 1}", 1.0e-3, s, 1.0) for k, s in enumerate(SEEDS)] + [
    ("lr_s1", 1.0e-3, SEEDS[0], 1.0 / 3.0),  # a third of the rate for three times as long
    ("lr_s2", 1.0e-3, SEEDS[1], 1.0 / 3.0),  # its second seed
    ("d2_s1", 2.0e-3, SEEDS[0], 1.0),  # scale check, d = 2 mm
]
TEMPLATE_SEEDS = (86028121, 86028157, 49979687, 49979693)  # fixed in every run

if TEST:
    T_REST_MIN, T_REST_MAX = 0.05, 0.1
    RUNS = [("test", 1.0e-3, SEEDS[0], 1.0)]


def rayleigh_time(r):
    g_shear = E_YOUNG / (2.0 * (1.0 + NU))
    return math.pi * r * math.sqrt(RHO_S / g_shear) / (0.1631 * NU + 0.8766)


def geometry(d, rate=1.0, v_entry=None):
    v_entry = V_ENTRY if v_entry is None else v_entry
    diams = [f * d for f in DIAM_RATIO]
    v_mean = math.pi / 6.0 * sum(x**3 for x in diams) / 3.0
    D = DEPTH_D * d
    dt_raw = DT_FRAC * rayleigh_time(diams[0] / 2.0)
    dt = float(f"{dt_raw:.2g}")
    t_feed = T_FEED / rate
    q = Q_LINE * rate * D  # kg/s through the exit of this slab
    mass = Q_LINE * T_FEED * D  # the same poured mass at every rate
    n_pk = int(round(N_PACKETS_PER_T / rate))  # packets of the same length at every rate
    ie = int(round(t_feed / (n_pk * dt)))  # steps between packets
    l_pk = v_entry * ie * dt  # packet (extrusion) length
    phi_nom = q / (RHO_S * B_EXIT * D * v_entry)
    return dict(d=d, diams=diams, v_mean=v_mean, D=D, dt=dt, dt_rayleigh=rayleigh_time(diams[0] / 2.0),
                t_feed=t_feed, q=q, mass=mass, n_grains_nominal=mass / (RHO_S * v_mean),
                n_packets=n_pk, insert_every=ie, packet_length=l_pk, v_entry=v_entry,
                phi_nominal=phi_nom, tscale=math.sqrt(d / 2.0e-3), rate=rate)


def write_rect_stl(path, x0, x1, D, z, name, cell):
    """flat rectangle x in [x0, x1], y in [0, D] at height z, normal +z, split into cells of
    width <= cell along x (two triangles each): long thin triangles make LIGGGHTS' region
    neighbour list abort (dem-data/heap/README.md)."""
    n = max(int(math.ceil((x1 - x0) / cell - 1e-9)), 1)
    xs = [x0 + (x1 - x0) * k / n for k in range(n + 1)]
    with open(path, "w") as f:
        f.write(f"solid {name}\n")
        for a, b in zip(xs[:-1], xs[1:]):
            for t in (((a, 0, z), (b, 0, z), (b, D, z)), ((a, 0, z), (b, D, z), (a, D, z))):
                f.write("  facet normal 0 0 1\n    outer loop\n")
                for p in t:
                    f.write(f"      vertex {p[0]:.10g} {p[1]:.10g} {p[2]:.10g}\n")
                f.write("    endloop\n  endfacet\n")
        f.write(f"endsolid {name}\n")


def deck(tag, d, seed, rate, stl_plate, stl_exit):
    g = geometry(d, rate)
    D, dt, ts = g["D"], g["dt"], g["tscale"]
    xlo, xhi = -W / 2 - X_MARGIN, W / 2 + X_MARGIN
    zlo, zhi = Z_FLOOR, Z_EXIT + g["packet_length"] + Z_TOP_MARGIN
    nchunk = max(int(round(T_CHUNK * ts / dt)), 1)
    nrest_min = int(math.ceil(T_REST_MIN / (nchunk * dt)))
    nrest_max = int(math.ceil(T_REST_MAX / (nchunk * dt)))
    ie, npk = g["insert_every"], g["n_packets"]
    nsample = max(int(round(STREAM_EVERY / dt)), 1)
    n_tail = 20  # steps after the last packet: its last grains cross the exit face
    fmt_a = "%d %d " + " ".join(["%.15g"] * 8)
    wall = "model hertz tangential history rolling_friction epsd2"
    ze0, ze1 = Z_EXIT + Z_SAMPLE_EXIT[0], Z_EXIT + Z_SAMPLE_EXIT[1]
    zp0, zp1 = Z_SAMPLE_PLATE
    bw = B_EXIT / 2 + d  # sampling half-width: the exit plus one d
    return f"""# grainsph dem-data/pour2d: poured heap on a finite plate ({tag})
# written by dem-data/pour2d/gen_pour2d.py; see dem-data/pour2d/README.md
# d_mean {d:g} m, plate W {W:g} m, depth {D:g} m; exit x in [{-B_EXIT / 2:g}, {B_EXIT / 2:g}] m at z = {Z_EXIT:g} m,
# entry speed {g['v_entry']:g} m/s, mass rate {g['q']:.6g} kg/s ({Q_LINE * rate:.6g} kg/s per m) for {g['t_feed']:.6g} s,
# mass {g['mass']:.6g} kg (~{g['n_grains_nominal']:.0f} grains), nominal solid fraction of the stream {g['phi_nominal']:.4f};
# {npk} packets of {ie} steps ({g['packet_length'] * 1e3:.4g} mm); dt {dt:g} s ({dt / g['dt_rayleigh']:.3f} x Rayleigh time {g['dt_rayleigh']:.4g} s)
units           si
atom_style      granular
atom_modify     map array
boundary        f p f
newton          off
communicate     single vel yes
region          box block {xlo:.10g} {xhi:.10g} 0 {D:.10g} {zlo:.10g} {zhi:.10g} units box
create_box      1 box

# ---- contact model (as dem-data/heap): Hertz-Mindlin with history, epsd2 rolling resistance ----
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

# ---- plate: finite mesh (same material type 1), top face z = 0, x in [-W/2, W/2] ----
fix plate all mesh/surface file {stl_plate} type 1
fix wplate all wall/gran {wall} mesh n_meshes 1 meshes plate
# ---- exit face (insertion face only, not a wall) ----
fix exitface all mesh/surface/planar file {stl_exit} type 1
fix integr all nve/sphere

# ---- grains: {g['diams'][0]:g}/{g['diams'][1]:g}/{g['diams'][2]:g} m, equal number fractions ----
fix pts1 all particletemplate/sphere {TEMPLATE_SEEDS[0]} atom_type 1 density constant {RHO_S:g} radius constant {g['diams'][0] / 2:.10g}
fix pts2 all particletemplate/sphere {TEMPLATE_SEEDS[1]} atom_type 1 density constant {RHO_S:g} radius constant {g['diams'][1] / 2:.10g}
fix pts3 all particletemplate/sphere {TEMPLATE_SEEDS[2]} atom_type 1 density constant {RHO_S:g} radius constant {g['diams'][2] / 2:.10g}
fix pdd all particledistribution/discrete/numberbased {TEMPLATE_SEEDS[3]} 3 pts1 0.3333333 pts2 0.3333333 pts3 0.3333334
fix ins all insert/stream seed {seed} distributiontemplate pdd mass {g['mass']:.10g} massrate {g['q']:.10g} insert_every {ie} overlapcheck yes maxattempt {MAXATTEMPT} all_in {ALL_IN} vel constant 0 0 {-g['v_entry']:.10g} insertion_face exitface

# ---- monitors (as dem-data/heap) ----
region gone block INF INF INF INF INF {Z_DELETE_D * d:.10g} units box
variable vmag atom sqrt(vx*vx+vy*vy+vz*vz)*(z>0)
compute vm all reduce max v_vmag
compute erot all erotate/sphere
compute kea all ke/atom
variable keon atom c_kea*(z>0)
variable mon atom mass*(z>0)
compute kep all reduce sum v_keon v_mon
variable keplate equal c_kep[1]
variable mplate equal c_kep[2]
variable pescale equal c_kep[2]*{G:g}*bound(all,zmax)
variable kerel equal v_keplate/(v_pescale+1e-30)
variable vmax equal c_vm
variable step equal step
variable time equal time
variable natoms equal count(all)
variable mass equal mass(all)
variable ke equal ke
variable erot equal c_erot
variable ztop equal bound(all,zmax)
variable xmin equal bound(all,xmin)
variable xmax equal bound(all,xmax)
thermo          {nchunk}
thermo_style    custom step time atoms ke c_erot c_vm v_ztop v_kerel
thermo_modify   lost ignore norm no
fix ts all print {nchunk} "${{step}} ${{time}} ${{natoms}} ${{mass}} ${{ke}} ${{erot}} ${{vmax}} ${{ztop}} ${{xmin}} ${{xmax}} ${{mplate}} ${{keplate}} ${{kerel}}" screen no file timeseries.txt title "# step time natoms mass ke erot vmax_on_plate ztop xmin xmax mass_on_plate ke_on_plate ke_on_plate/(m_plate*g*ztop)"

# ---- stream samples: layer just below the exit and layer just above the plate, |x| <= B/2 + d ----
region rexit block {-bw:.10g} {bw:.10g} INF INF {ze0:.10g} {ze1:.10g} units box
region rplate block {-bw:.10g} {bw:.10g} INF INF {zp0:.10g} {zp1:.10g} units box
variable nins equal f_ins[1]
variable mins equal f_ins[2]
variable nex equal count(all,rexit)
variable mex equal mass(all,rexit)
variable vzex equal vcm(all,z,rexit)
variable xex0 equal bound(all,xmin,rexit)
variable xex1 equal bound(all,xmax,rexit)
variable npl equal count(all,rplate)
variable vzpl equal vcm(all,z,rplate)
fix st all print {nsample} "${{step}} ${{time}} ${{nins}} ${{mins}} ${{nex}} ${{mex}} ${{vzex}} ${{xex0}} ${{xex1}} ${{npl}} ${{vzpl}}" screen no file stream.txt title "# step time n_inserted mass_inserted n_exit mass_exit vz_exit xmin_exit xmax_exit n_plate vz_plate  (exit layer z in [{ze0:g}, {ze1:g}] m, plate layer z in [{zp0:g}, {zp1:g}] m, |x| <= {bw:g} m)"

# ---- feed: {npk} packets of {ie} steps, deletion of falling grains after each ----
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

# ---- come to rest: chunks, deletion, KE stop rule (from {T_REST_MIN:g} s after the feed, cap {T_REST_MAX:g} s) ----
variable j loop {nrest_max}
label rest_loop
run {nchunk}
delete_atoms region gone compress no
if "${{j}} >= {nrest_min} && ${{vmax}} < {V_STOP:g}" then "jump SELF rest"
if "${{j}} >= {nrest_min} && ${{kerel}} < {KE_STOP:g}" then "jump SELF rest"
next j
jump SELF rest_loop
print "CAP REACHED: the heap did not meet the rest criterion within {T_REST_MAX:g} s after the feed"
label rest
variable tend equal time
print "END t = ${{tend}} s (feed ended at ${{tfeed}} s) natoms ${{natoms}} vmax_on_plate ${{vmax}} ke_on_plate/(m g ztop) ${{kerel}} ke ${{ke}} erot ${{erot}}"
write_dump all custom final.dump id type radius mass x y z vx vy vz modify format "{fmt_a}"
"""


def stl_names(d):
    return f"plate_pour_d{d * 1e3:g}mm.stl", f"exit_d{d * 1e3:g}mm.stl"


def main():
    os.makedirs(OUT, exist_ok=True)
    for tag, d, seed, rate in RUNS:
        g = geometry(d, rate)
        sp, se = stl_names(d)
        write_rect_stl(os.path.join(OUT, sp), -W / 2, W / 2, g["D"], 0.0, "plate", g["D"])
        write_rect_stl(os.path.join(OUT, se), -B_EXIT / 2, B_EXIT / 2, g["D"], Z_EXIT, "exit", g["D"])
        with open(os.path.join(OUT, f"in.pour2d_{tag}"), "w") as f:
            f.write(deck(tag, d, seed, rate, sp, se))
        print(f"in.pour2d_{tag}: d {d:g} m, dt {g['dt']:g} s, q {g['q']:.4g} kg/s for {g['t_feed']:.4g} s, "
              f"{g['n_grains_nominal']:.0f} grains, {g['n_packets']} packets x {g['insert_every']} steps "
              f"({g['packet_length'] * 1e3:.3g} mm), nominal stream solid fraction {g['phi_nominal']:.3f}")


if __name__ == "__main__":
    main()
