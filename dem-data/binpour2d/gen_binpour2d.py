#!/usr/bin/env python3
"""Write the LIGGGHTS decks of the grainsph bin-heap test (dem-data/binpour2d, README.md).

The DEM counterpart of the bin heap of examples/hopper.toml: a quasi-2D slab periodic in y;
a walled bin x in [0, W_BIN], floor z = 0 (fix wall/gran primitive zplane, grain material,
atom type 1), side walls x = 0 and x = W_BIN (primitive xplane, wall atom type 2: sliding
friction 0.3 against the grains, rolling friction and restitution as the grains); a steady
stream enters through a horizontal face (x in [X_EXIT - B/2, X_EXIT + B/2], the whole periodic
depth) at z = Z_EXIT, moving downwards at V_ENTRY, for T_FEED at the mass rate Q (per metre of
depth), falls into the bin and builds a heap; after the feed the run continues until the
grains are at rest (the KE rule of dem-data/pour2d, cap T_REST_MAX).  Material, contact block,
insertion and rest rule: those of dem-data/pour2d (d = 2 mm).

Usage: python3 gen_binpour2d.py [--test]   (--test: a short cost/smoke-test deck in test/)
Writes in.binpour2d_<run> and exit_binpour2d.stl next to this script.
"""
import math
import os
import sys

TEST = "--test" in sys.argv
HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "test") if TEST else HERE

# ---- material: dem-data/heap and dem-data/pour2d ---------------------------------------------
E_YOUNG = 5.0e7  # Pa
NU = 0.25
REST = 0.9  # coefficient of restitution (grain-grain, grain-floor, grain-side wall)
MU = 0.4  # sliding friction grain-grain and grain-floor
MU_WALL = 0.3  # sliding friction grain-side wall (hopper.toml: walls friction 0.3)
MU_R = 0.12  # epsd2 rolling friction (every pair)
RHO_S = 2500.0  # kg/m^3
DIAM_RATIO = (0.9, 1.0, 1.1)  # equal number fractions
D_MEAN = 2.0e-3  # m
G = 9.81  # m/s^2, along -z
DT = 5.2e-6  # s, as dem-data/heap/in.heap_s1 (0.151 x Rayleigh time of the 1.8 mm grain)

# ---- geometry (SI), as examples/hopper.toml ---------------------------------------------------
W_BIN = 0.100  # bin x in [0, W_BIN]
X_EXIT = 0.050  # centre of the stream (the slit of hopper.toml)
B_EXIT = 0.010  # width of the stream's entry face (the slit width)
Z_EXIT = 0.150  # height of the entry face (the hopper floor of hopper.toml)
DEPTH_D = 5.0  # periodic slab depth along y, in units of d (10 mm)
X_MARGIN = 0.001  # domain beyond each side wall
Z_FLOOR = -0.005  # domain bottom (below the floor z = 0)
Z_TOP = 0.300  # domain top (bounces off the bare floor at 1.9 m/s, e = 0.9, reach ~0.15 m)
SKIN_D = 0.1  # neighbour skin

# ---- stream -----------------------------------------------------------------------------------
Q_LINE = 3.0  # kg/s per metre of depth
T_FEED = 3.6  # s
V_ENTRY = 0.45  # m/s downwards at the entry face: solid fraction 0.267 (0.375 m/s at 0.32: short packets)
T_PACKET = 0.025  # s between insertion packets (packet length 0.45 m/s x 25 ms = 11.25 mm, as pour2d)
MAXATTEMPT = 200
ALL_IN = "yes"
STREAM_EVERY = 0.0005  # s between samples of the stream (stream.txt)
Z_SAMPLE_EXIT = (-0.003, 0.0)  # sampling layer just below the exit, relative to Z_EXIT
Z_SAMPLE_FLOOR = (0.001, 0.004)  # sampling layer just above the floor (impact speed, early)

# ---- run control ------------------------------------------------------------------------------
T_CHUNK = 0.01  # s between stop checks (pour2d at d = 2 mm)
T_REST_MIN = 0.2  # s after the end of the feed before the stop test is applied
T_REST_MAX = 1.0  # s, cap after the end of the feed
V_STOP = 1.0e-3  # m/s: at rest when the fastest grain is below this ...
KE_STOP = 1.0e-6  # ... or the translational KE is below KE_STOP * m g z_top
T_FEED_FRAMES = ()  # no intermediate frames (folder size)

SEEDS = (15485863, 15485867)  # pour2d s1 s2
RUNS = [("s1", SEEDS[0]), ("s2", SEEDS[1])]
TEMPLATE_SEEDS = (86028121, 86028157, 49979687, 49979693)

if TEST:
    T_FEED, T_REST_MIN, T_REST_MAX = 0.3, 0.02, 0.04
    RUNS = [("test", SEEDS[0])]


def rayleigh_time(r):
    g_shear = E_YOUNG / (2.0 * (1.0 + NU))
    return math.pi * r * math.sqrt(RHO_S / g_shear) / (0.1631 * NU + 0.8766)


def geometry():
    d = D_MEAN
    diams = [f * d for f in DIAM_RATIO]
    v_mean = math.pi / 6.0 * sum(x**3 for x in diams) / 3.0
    D = DEPTH_D * d
    ie = int(round(T_PACKET / DT))
    n_pk = int(round(T_FEED / (ie * DT)))
    q = Q_LINE * D
    mass = Q_LINE * T_FEED * D
    return dict(d=d, diams=diams, v_mean=v_mean, D=D, dt=DT, dt_rayleigh=rayleigh_time(diams[0] / 2.0),
                t_feed=n_pk * ie * DT, q=q, mass=mass, n_grains_nominal=mass / (RHO_S * v_mean),
                n_packets=n_pk, insert_every=ie, packet_length=V_ENTRY * ie * DT, v_entry=V_ENTRY,
                phi_nominal=q / (RHO_S * B_EXIT * D * V_ENTRY))


def write_rect_stl(path, x0, x1, D, z, name, cell):
    """flat rectangle x in [x0, x1], y in [0, D] at height z, normal +z, cells of width <= cell
    (as dem-data/pour2d)"""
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


def deck(tag, seed, stl_exit):
    g = geometry()
    d, D, dt = g["d"], g["D"], g["dt"]
    xlo, xhi = -X_MARGIN, W_BIN + X_MARGIN
    nchunk = max(int(round(T_CHUNK / dt)), 1)
    nrest_min = int(math.ceil(T_REST_MIN / (nchunk * dt)))
    nrest_max = int(math.ceil(T_REST_MAX / (nchunk * dt)))
    ie, npk = g["insert_every"], g["n_packets"]
    nfeed = ie * npk
    nsample = max(int(round(STREAM_EVERY / dt)), 1)
    n_tail = 20
    fmt_a = "%d %d " + " ".join(["%.15g"] * 8)
    wall = "model hertz tangential history rolling_friction epsd2"
    ze0, ze1 = Z_EXIT + Z_SAMPLE_EXIT[0], Z_EXIT + Z_SAMPLE_EXIT[1]
    zp0, zp1 = Z_SAMPLE_FLOOR
    bw = B_EXIT / 2 + d
    return f"""# grainsph dem-data/binpour2d: heap built by a falling stream in a walled bin ({tag})
# written by dem-data/binpour2d/gen_binpour2d.py; see dem-data/binpour2d/README.md
# d_mean {d:g} m, bin x in [0, {W_BIN:g}] m, floor z = 0, depth {D:g} m (periodic);
# entry face x in [{X_EXIT - B_EXIT / 2:g}, {X_EXIT + B_EXIT / 2:g}] m at z = {Z_EXIT:g} m, entry speed {g['v_entry']:g} m/s,
# mass rate {g['q']:.6g} kg/s ({Q_LINE:g} kg/s per m) for {g['t_feed']:.6g} s, mass {g['mass']:.6g} kg (~{g['n_grains_nominal']:.0f} grains),
# nominal solid fraction of the stream {g['phi_nominal']:.4f}; {npk} packets of {ie} steps ({g['packet_length'] * 1e3:.4g} mm);
# dt {dt:g} s ({dt / g['dt_rayleigh']:.3f} x Rayleigh time {g['dt_rayleigh']:.4g} s)
units           si
atom_style      granular
atom_modify     map array
boundary        f p f
newton          off
communicate     single vel yes
region          box block {xlo:.10g} {xhi:.10g} 0 {D:.10g} {Z_FLOOR:.10g} {Z_TOP:.10g} units box
create_box      2 box

# ---- contact model (as dem-data/pour2d): Hertz-Mindlin with history, epsd2 rolling resistance ----
# type 1: grains and the floor; type 2: the side walls (sliding friction {MU_WALL:g} against type 1)
neighbor        {SKIN_D * d:g} bin
neigh_modify    delay 0
fix m1 all property/global youngsModulus peratomtype {E_YOUNG:g} {E_YOUNG:g}
fix m2 all property/global poissonsRatio peratomtype {NU:g} {NU:g}
fix m3 all property/global coefficientRestitution peratomtypepair 2 {REST:g} {REST:g} {REST:g} {REST:g}
fix m4 all property/global coefficientFriction peratomtypepair 2 {MU:g} {MU_WALL:g} {MU_WALL:g} {MU_WALL:g}
fix m5 all property/global coefficientRollingFriction peratomtypepair 2 {MU_R:g} {MU_R:g} {MU_R:g} {MU_R:g}
pair_style      gran {wall}
pair_coeff      * *
timestep        {dt:g}
fix grav all gravity {G:g} vector 0 0 -1

# ---- bin: floor z = 0 (grain material, type 1), side walls x = 0 and x = {W_BIN:g} (type 2) ----
fix wfloor all wall/gran {wall} primitive type 1 zplane 0.0
fix wleft all wall/gran {wall} primitive type 2 xplane 0.0
fix wright all wall/gran {wall} primitive type 2 xplane {W_BIN:.10g}
# ---- entry face (insertion face only, not a wall) ----
fix exitface all mesh/surface/planar file {stl_exit} type 1
fix integr all nve/sphere

# ---- grains: {g['diams'][0]:g}/{g['diams'][1]:g}/{g['diams'][2]:g} m, equal number fractions ----
fix pts1 all particletemplate/sphere {TEMPLATE_SEEDS[0]} atom_type 1 density constant {RHO_S:g} radius constant {g['diams'][0] / 2:.10g}
fix pts2 all particletemplate/sphere {TEMPLATE_SEEDS[1]} atom_type 1 density constant {RHO_S:g} radius constant {g['diams'][1] / 2:.10g}
fix pts3 all particletemplate/sphere {TEMPLATE_SEEDS[2]} atom_type 1 density constant {RHO_S:g} radius constant {g['diams'][2] / 2:.10g}
fix pdd all particledistribution/discrete/numberbased {TEMPLATE_SEEDS[3]} 3 pts1 0.3333333 pts2 0.3333333 pts3 0.3333334
fix ins all insert/stream seed {seed} distributiontemplate pdd mass {g['mass']:.10g} massrate {g['q']:.10g} insert_every {ie} overlapcheck yes maxattempt {MAXATTEMPT} all_in {ALL_IN} vel constant 0 0 {-g['v_entry']:.10g} insertion_face exitface

# ---- monitors (as dem-data/pour2d; every grain is in the bin) ----
variable vmag atom sqrt(vx*vx+vy*vy+vz*vz)
compute vm all reduce max v_vmag
compute erot all erotate/sphere
compute kea all ke/atom
compute kep all reduce sum c_kea
variable keall equal c_kep
variable mass equal mass(all)
variable pescale equal v_mass*{G:g}*bound(all,zmax)
variable kerel equal v_keall/(v_pescale+1e-30)
variable vmax equal c_vm
variable step equal step
variable time equal time
variable natoms equal count(all)
variable ke equal ke
variable erot equal c_erot
variable ztop equal bound(all,zmax)
variable xmin equal bound(all,xmin)
variable xmax equal bound(all,xmax)
thermo          {nchunk}
thermo_style    custom step time atoms ke c_erot c_vm v_ztop v_kerel
thermo_modify   lost ignore norm no
fix ts all print {nchunk} "${{step}} ${{time}} ${{natoms}} ${{mass}} ${{ke}} ${{erot}} ${{vmax}} ${{ztop}} ${{xmin}} ${{xmax}} ${{kerel}}" screen no file timeseries.txt title "# step time natoms mass ke erot vmax ztop xmin xmax ke/(m*g*ztop)"

# ---- stream samples: layer just below the entry face and layer just above the floor, |x - {X_EXIT:g}| <= B/2 + d ----
region rexit block {X_EXIT - bw:.10g} {X_EXIT + bw:.10g} INF INF {ze0:.10g} {ze1:.10g} units box
region rfloor block {X_EXIT - bw:.10g} {X_EXIT + bw:.10g} INF INF {zp0:.10g} {zp1:.10g} units box
variable nins equal f_ins[1]
variable mins equal f_ins[2]
variable nex equal count(all,rexit)
variable mex equal mass(all,rexit)
variable vzex equal vcm(all,z,rexit)
variable xex0 equal bound(all,xmin,rexit)
variable xex1 equal bound(all,xmax,rexit)
variable npl equal count(all,rfloor)
variable vzpl equal vcm(all,z,rfloor)
fix st all print {nsample} "${{step}} ${{time}} ${{nins}} ${{mins}} ${{nex}} ${{mex}} ${{vzex}} ${{xex0}} ${{xex1}} ${{npl}} ${{vzpl}}" screen no file stream.txt title "# step time n_inserted mass_inserted n_exit mass_exit vz_exit xmin_exit xmax_exit n_floor vz_floor  (exit layer z in [{ze0:g}, {ze1:g}] m, floor layer z in [{zp0:g}, {zp1:g}] m, |x - {X_EXIT:g}| <= {bw:g} m)"

# ---- feed: {npk} packets of {ie} steps ({nfeed} steps) ----
run {nfeed}
run {n_tail}
variable tf equal time
variable tfeed equal ${{tf}}
print "FEED END t = ${{tfeed}} s inserted ${{nins}} grains mass ${{mins}} kg natoms ${{natoms}}"
unfix st
unfix ins
write_dump all custom feed_end.dump id type radius mass x y z vx vy vz  # 6 digits

# ---- come to rest: chunks, KE stop rule (from {T_REST_MIN:g} s after the feed, cap {T_REST_MAX:g} s) ----
variable j loop {nrest_max}
label rest_loop
run {nchunk}
if "${{j}} >= {nrest_min} && ${{vmax}} < {V_STOP:g}" then "jump SELF rest"
if "${{j}} >= {nrest_min} && ${{kerel}} < {KE_STOP:g}" then "jump SELF rest"
next j
jump SELF rest_loop
print "CAP REACHED: the heap did not meet the rest criterion within {T_REST_MAX:g} s after the feed"
label rest
variable tend equal time
print "END t = ${{tend}} s (feed ended at ${{tfeed}} s) natoms ${{natoms}} vmax ${{vmax}} ke/(m g ztop) ${{kerel}} ke ${{ke}} erot ${{erot}}"
write_dump all custom final.dump id type radius mass x y z vx vy vz modify format "{fmt_a}"
"""


STL_EXIT = "exit_binpour2d.stl"


def main():
    os.makedirs(OUT, exist_ok=True)
    g = geometry()
    write_rect_stl(os.path.join(OUT, STL_EXIT), X_EXIT - B_EXIT / 2, X_EXIT + B_EXIT / 2, g["D"], Z_EXIT,
                   "exit", g["D"])
    for tag, seed in RUNS:
        with open(os.path.join(OUT, f"in.binpour2d_{tag}"), "w") as f:
            f.write(deck(tag, seed, STL_EXIT))
        print(f"in.binpour2d_{tag}: dt {g['dt']:g} s, q {g['q']:.4g} kg/s for {g['t_feed']:.4g} s, "
              f"{g['n_grains_nominal']:.0f} grains, {g['n_packets']} packets x {g['insert_every']} steps "
              f"({g['packet_length'] * 1e3:.3g} mm), nominal stream solid fraction {g['phi_nominal']:.3f}")


if __name__ == "__main__":
    main()
