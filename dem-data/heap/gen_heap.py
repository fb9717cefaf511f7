#!/usr/bin/env python3
"""Write the LIGGGHTS decks of the grainsph angle-of-repose test (released block, fixed base).

Geometry (README.md): quasi-2D slab periodic in y; a finite horizontal plate (ASCII STL mesh,
x in [-W/2, W/2], top face at z = 0) with free edges; a block of grains is poured between two
temporary frictional side walls at x = -W/2 and +W/2, settled, then the walls are removed at
once; what flows off the edges falls and is deleted below the plate; the run ends when the
grains on the plate are at rest. Every parameter is set once below; geometry in units of the
mean diameter D_MEAN so that the scale check (another D_MEAN) is the same dimensionless test.

Usage: python3 gen_heap.py [--test]   (--test: a small, short smoke-test deck in test/)
Writes in.heap_s<k> (d = 2 mm, production seeds s1-s4), in.heap_d1_s<k> (d = 1 mm scale
check) and the plate STL files plate_<tag>.stl next to this script.
"""
import math
import os
import sys

TEST = "--test" in sys.argv
HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "test") if TEST else HERE

# ---- material: the dem-data beads (dem-data/README.md), only the size is scaled ------------
E_YOUNG = 5.0e7  # Pa
NU = 0.25
REST = 0.9  # coefficient of restitution (grain-grain and grain-wall)
MU = 0.4  # sliding friction (grain-grain and grain-wall)
MU_R = 0.12  # epsd2 rolling friction (grain-grain and grain-wall)
RHO_S = 2500.0  # kg/m^3
DIAM_RATIO = (0.9, 1.0, 1.1)  # 180/200/220 um mix, equal number fractions, times D_MEAN/200 um
G = 9.81  # m/s^2, along -z
DT_FRAC = 0.15  # time step as a fraction of the Rayleigh time of the smallest grain

# ---- geometry, in units of the mean diameter --------------------------------------------
W_D = 50.0  # plate width W (x in [-W/2, W/2])
DEPTH_D = 5.0  # periodic slab depth along y
HB_D = 20.0  # target height of the settled block (walls at x = +-W/2)
PHI_BLOCK = 0.58  # solid fraction assumed for the settled block (sets the grain count)
PHI_INS = 0.30  # solid fraction of the insertion region (insert/pack, overlap check)
SKIN_D = 0.1  # neighbour skin
X_MARGIN_D = 30.0  # domain beyond each plate edge (grains fall there and are deleted)
Z_FLOOR_D = -15.0  # domain bottom (below the plate)
Z_DELETE_D = -2.0  # grains below this (i.e. off the plate, falling) are deleted

# ---- run control -------------------------------------------------------------------------
T_CHUNK = 0.01  # s between deletions / stop checks (scaled with sqrt(d) below)
T_SETTLE_MIN = 0.15  # s, minimum settling time of the poured block (at d = 2 mm)
T_SETTLE_MAX = 0.6
V_SETTLE = 0.01  # m/s: block settled when the fastest grain is below this (at d = 2 mm) ...
KE_SETTLE = 1.0e-6  # ... or its kinetic energy is below KE_SETTLE * m g ztop (a bouncing top grain
#                     keeps vmax ~ 0.05 m/s long after the block is at rest)
T_REL_MIN = 0.3  # s after release before the stop test is applied (at d = 2 mm)
T_REL_MAX = 2.5  # s, cap on the post-release run (at d = 2 mm)
T_SNAP = 1.0  # s after release (at d = 2 mm): an extra frame heap_t1.dump (drift check)
V_STOP = 1.0e-3  # m/s: heap at rest when the fastest grain on the plate is below this ...
KE_STOP = 1.0e-6  # ... or the kinetic energy on the plate is below KE_STOP * m_plate g H_top

# ---- runs: (tag, mean diameter, insertion seed) -------------------------------------------
SEEDS = (15485863, 15485867, 32452843, 32452867)  # primes (LIGGGHTS requires prime seeds > 10000)
RUNS = ([(f"s{k + 1}", 2.0e-3, s) for k, s in enumerate(SEEDS)]
        + [("d1_s1", 1.0e-3, SEEDS[0]), ("d1_s2", 1.0e-3, SEEDS[1])])
TEMPLATE_SEEDS = (86028121, 86028157, 49979687, 49979693)  # fixed in every run

if TEST:
    W_D, HB_D = 20.0, 8.0
    T_REL_MAX = 0.3
    T_SETTLE_MAX = 0.25
    RUNS = [("test", 2.0e-3, SEEDS[0])]


def rayleigh_time(r):
    g_shear = E_YOUNG / (2.0 * (1.0 + NU))
    return math.pi * r * math.sqrt(RHO_S / g_shear) / (0.1631 * NU + 0.8766)


def geometry(d):
    diams = [f * d for f in DIAM_RATIO]
    v_mean = math.pi / 6.0 * sum(x**3 for x in diams) / 3.0
    W, D, HB = W_D * d, DEPTH_D * d, HB_D * d
    n = int(round(PHI_BLOCK * W * D * HB / v_mean))
    h_ins = n * v_mean / (PHI_INS * W * D)
    dt_raw = DT_FRAC * rayleigh_time(diams[0] / 2.0)
    dt = float(f"{dt_raw:.2g}")  # 2 significant digits
    tscale = math.sqrt(d / 2.0e-3)  # gravity time scale sqrt(d/g) relative to d = 2 mm
    return dict(d=d, diams=diams, v_mean=v_mean, W=W, D=D, HB=HB, n=n, h_ins=h_ins, dt=dt,
                dt_rayleigh=rayleigh_time(diams[0] / 2.0), tscale=tscale)


def write_stl(path, W, D):
    """plate top face z = 0, x in [-W/2, W/2], y in [0, D], normal +z, split into square
    cells of side D along x (two triangles each): a single pair of long 100 x 10 mm
    triangles makes fix insert/pack abort (region_neighbor_list assertion), README."""
    n = max(int(round(W / D)), 1)
    xs = [-W / 2.0 + W * k / n for k in range(n + 1)]
    with open(path, "w") as f:
        f.write("solid plate\n")
        for a, b in zip(xs[:-1], xs[1:]):
            for t in (((a, 0, 0), (b, 0, 0), (b, D, 0)), ((a, 0, 0), (b, D, 0), (a, D, 0))):
                f.write("  facet normal 0 0 1\n    outer loop\n")
                for p in t:
                    f.write(f"      vertex {p[0]:.10g} {p[1]:.10g} {p[2]:.10g}\n")
                f.write("    endloop\n  endfacet\n")
        f.write("endsolid plate\n")


def steps(t, dt):
    return max(int(round(t / dt)), 1)


def deck(tag, d, seed, stl):
    g = geometry(d)
    W, D, dt, ts = g["W"], g["D"], g["dt"], g["tscale"]
    rmax = max(g["diams"]) / 2.0
    xlo, xhi = -W / 2 - X_MARGIN_D * d, W / 2 + X_MARGIN_D * d
    zlo, zhi = Z_FLOOR_D * d, g["h_ins"] + 5 * d
    nchunk = steps(T_CHUNK * ts, dt)
    nset_min = int(math.ceil(T_SETTLE_MIN * ts / (nchunk * dt)))
    nset_max = int(math.ceil(T_SETTLE_MAX * ts / (nchunk * dt)))
    nrel_min = int(math.ceil(T_REL_MIN * ts / (nchunk * dt)))
    nrel_max = int(math.ceil(T_REL_MAX * ts / (nchunk * dt)))
    nsnap = int(round(T_SNAP * ts / (nchunk * dt)))
    v_settle = V_SETTLE * ts  # velocity scale sqrt(g d)
    fmt_a = "%d %d " + " ".join(["%.15g"] * 8)
    wall = "model hertz tangential history rolling_friction epsd2"
    return f"""# grainsph dem-data/heap: angle of repose, released block on a finite plate ({tag})
# written by dem-data/heap/gen_heap.py; see dem-data/heap/README.md
# d_mean {d:g} m, W {W:g} m, depth {D:g} m, target block height {g['HB']:g} m, {g['n']} grains,
# dt {dt:g} s ({dt / g['dt_rayleigh']:.3f} x Rayleigh time {g['dt_rayleigh']:.4g} s of the smallest grain)
units           si
atom_style      granular
atom_modify     map array
boundary        f p f
newton          off
communicate     single vel yes
region          box block {xlo:.10g} {xhi:.10g} 0 {D:.10g} {zlo:.10g} {zhi:.10g} units box
create_box      1 box

# ---- contact model (as dem-data): Hertz-Mindlin with history, epsd2 rolling resistance ----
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
fix plate all mesh/surface file {stl} type 1
fix wplate all wall/gran {wall} mesh n_meshes 1 meshes plate
# ---- temporary side walls (same material) at the plate edges ----
fix wleft all wall/gran {wall} primitive type 1 xplane {-W / 2:.10g}
fix wright all wall/gran {wall} primitive type 1 xplane {W / 2:.10g}
fix integr all nve/sphere

# ---- grains: {g['diams'][0]:g}/{g['diams'][1]:g}/{g['diams'][2]:g} m, equal number fractions ----
fix pts1 all particletemplate/sphere {TEMPLATE_SEEDS[0]} atom_type 1 density constant {RHO_S:g} radius constant {g['diams'][0] / 2:.10g}
fix pts2 all particletemplate/sphere {TEMPLATE_SEEDS[1]} atom_type 1 density constant {RHO_S:g} radius constant {g['diams'][1] / 2:.10g}
fix pts3 all particletemplate/sphere {TEMPLATE_SEEDS[2]} atom_type 1 density constant {RHO_S:g} radius constant {g['diams'][2] / 2:.10g}
fix pdd all particledistribution/discrete/numberbased {TEMPLATE_SEEDS[3]} 3 pts1 0.3333333 pts2 0.3333333 pts3 0.3333334
region ins block {-W / 2:.10g} {W / 2:.10g} 0 {D:.10g} {rmax:.10g} {g['h_ins'] + rmax:.10g} units box
fix ins all insert/pack seed {seed} distributiontemplate pdd insert_every once overlapcheck yes all_in yes particles_in_region {g['n']} region ins

# ---- monitors ----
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
thermo_modify   lost error norm no
fix ts all print {nchunk} "${{step}} ${{time}} ${{natoms}} ${{mass}} ${{ke}} ${{erot}} ${{vmax}} ${{ztop}} ${{xmin}} ${{xmax}} ${{mplate}} ${{keplate}} ${{kerel}}" screen no file timeseries.txt title "# step time natoms mass ke erot vmax_on_plate ztop xmin xmax mass_on_plate ke_on_plate ke_on_plate/(m_plate*g*ztop)"

# ---- pour and settle the block between the walls ----
run {nchunk}
unfix ins
variable k loop {nset_max}
label settle
run {nchunk}
if "${{k}} >= {nset_min} && ${{vmax}} < {v_settle:.6g}" then "jump SELF settled"
if "${{k}} >= {nset_min} && ${{kerel}} < {KE_SETTLE:g}" then "jump SELF settled"
next k
jump SELF settle
label settled
variable tset equal time
print "SETTLED t = ${{tset}} s natoms ${{natoms}} ztop ${{ztop}} vmax ${{vmax}} ke/(m g ztop) ${{kerel}}"
write_dump all custom block.dump id type radius mass x y z vx vy vz modify format "{fmt_a}"

# ---- release: remove both side walls at once ----
unfix wleft
unfix wright
variable t0 equal ${{tset}}
variable j loop {nrel_max}
label release
run {nchunk}
delete_atoms region gone compress no
if "${{j}} == {nsnap}" then "write_dump all custom heap_t1.dump id type radius mass x y z vx vy vz"  # 6 digits
if "${{j}} >= {nrel_min} && ${{vmax}} < {V_STOP:g}" then "jump SELF rest"
if "${{j}} >= {nrel_min} && ${{kerel}} < {KE_STOP:g}" then "jump SELF rest"
next j
jump SELF release
print "CAP REACHED: the heap did not meet the rest criterion within {T_REL_MAX * ts:g} s"
label rest
variable tend equal time
print "END t = ${{tend}} s (released at ${{t0}} s) natoms ${{natoms}} vmax_on_plate ${{vmax}} ke_on_plate/(m g ztop) ${{kerel}} ke ${{ke}} erot ${{erot}}"
write_dump all custom final.dump id type radius mass x y z vx vy vz modify format "{fmt_a}"
"""


def main():
    os.makedirs(OUT, exist_ok=True)
    for tag, d, seed in RUNS:
        stl = f"plate_d{d * 1e3:g}mm.stl"
        g = geometry(d)
        write_stl(os.path.join(OUT, stl), g["W"], g["D"])
        with open(os.path.join(OUT, f"in.heap_{tag}"), "w") as f:
            f.write(deck(tag, d, seed, stl))
        print(f"in.heap_{tag}: d {d:g} m, {g['n']} grains, dt {g['dt']:g} s, W {g['W']:g} m, "
              f"insertion height {g['h_ins']:.4g} m")


if __name__ == "__main__":
    main()
