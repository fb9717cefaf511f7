#!/usr/bin/env python3
"""Write the LIGGGHTS decks of the 3D angle-of-repose test (released column on a finite disc).

Geometry (README.md): `boundary f f f`; a finite horizontal disc (ASCII STL mesh, diameter
60 d or 40 d - a per-run parameter, see SERIES - centred on x = y = 0, top face z = 0, free
edge); a column of grains is poured inside a temporary frictional cylinder wall (`primitive
zcylinder`, radius R_COL_D d, axis z through the origin), settled, then the wall is removed
at once; what flows off the edge falls and is deleted below the disc; the run ends when the
grains on the disc are at rest.
Material, contact model, time-step rule and run control are those of the quasi-2D slab
heap (dem-data/heap/gen_heap.py), copied here unchanged.  Every parameter is set once below;
geometry in units of the mean diameter D_MEAN.

Usage: python3 gen_heap3d.py [--test]   (--test: a small, short smoke-test deck in test/)
Writes in.heap3d_s<k> (disc 60 d) and in.heap3d_d40_s<k> (disc 40 d), d = 2 mm, seeds s1-s3,
and the disc STLs disc_d2mm.stl (60 d) and disc_d2mm_D40d.stl (40 d) next to this script.
"""
import math
import os
import sys

TEST = "--test" in sys.argv
HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "test") if TEST else HERE

# ---- material: the dem-data beads (as dem-data/heap/gen_heap.py), only the size is scaled --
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
DISC_D_D = 60.0  # disc diameter of the first series (radius 30 d), centred at x = y = 0, top z = 0
DISC_DR_D = 2.0  # ring spacing of the disc mesh (triangles with edges of 2.0-2.9 d)
R_COL_D = 15.0  # inner radius of the temporary cylinder wall (axis z through the origin)
HC_D = 15.0  # target height of the settled column
PHI_COL = 0.58  # solid fraction assumed for the settled column (sets the grain count)
PHI_INS = 0.30  # solid fraction of the insertion region (insert/pack, overlap check)
SKIN_D = 0.1  # neighbour skin
XY_HALF_D = 45.0  # domain x, y in [-XY_HALF_D, XY_HALF_D] d
Z_FLOOR_D = -15.0  # domain bottom (below the disc)
Z_TOP_MARGIN_D = 5.0  # domain top = insertion top + this
Z_DELETE_D = -2.0  # grains below this (i.e. off the disc, falling) are deleted

# ---- run control (as the slab) -----------------------------------------------------------
T_CHUNK = 0.01  # s between deletions / stop checks (scaled with sqrt(d) below)
T_SETTLE_MIN = 0.15  # s, minimum settling time of the poured column (at d = 2 mm)
T_SETTLE_MAX = 0.6
V_SETTLE = 0.01  # m/s: column settled when the fastest grain is below this (at d = 2 mm) ...
KE_SETTLE = 1.0e-6  # ... or its kinetic energy is below KE_SETTLE * m g ztop
T_REL_MIN = 0.3  # s after release before the stop test is applied (at d = 2 mm)
T_REL_MAX = 2.5  # s, cap on the post-release run (at d = 2 mm)
T_SNAP = 1.0  # s after release (at d = 2 mm): an extra frame heap_t1.dump (drift check)
V_STOP = 1.0e-3  # m/s: heap at rest when the fastest grain on the disc is below this ...
KE_STOP = 1.0e-6  # ... or the kinetic energy on the disc is below KE_STOP * m_disc g ztop

# ---- runs: (tag, mean diameter, insertion seed, disc diameter in d) ------------------------
SEEDS = (15485863, 15485867, 32452843)  # the slab's first three (primes > 10000)
# series: (disc diameter in d, tag prefix); everything else is identical between the series.
# 60 d: runs s1-s3 (volume-limited: the heap covers the disc); 40 d: runs d40_s1-s3
SERIES = ((DISC_D_D, ""), (40.0, "d40_"))
RUNS = [(f"{pre}s{k + 1}", 2.0e-3, s, disc) for disc, pre in SERIES for k, s in enumerate(SEEDS)]
TEMPLATE_SEEDS = (86028121, 86028157, 49979687, 49979693)  # as the slab, fixed in every run

if TEST:
    DISC_D_D, R_COL_D, HC_D, XY_HALF_D = 24.0, 6.0, 6.0, 18.0
    T_REL_MAX = 0.3
    T_SETTLE_MAX = 0.25
    RUNS = [("test", 2.0e-3, SEEDS[0], DISC_D_D)]


def rayleigh_time(r):
    g_shear = E_YOUNG / (2.0 * (1.0 + NU))
    return math.pi * r * math.sqrt(RHO_S / g_shear) / (0.1631 * NU + 0.8766)


def geometry(d, disc_d_d):
    diams = [f * d for f in DIAM_RATIO]
    v_mean = math.pi / 6.0 * sum(x**3 for x in diams) / 3.0
    rmax = max(diams) / 2.0
    R_disc, R_col, HC = disc_d_d * d / 2.0, R_COL_D * d, HC_D * d
    R_ins = R_col - rmax
    n = int(round(PHI_COL * math.pi * R_col**2 * HC / v_mean))
    h_ins = n * v_mean / (PHI_INS * math.pi * R_ins**2)
    dt_raw = DT_FRAC * rayleigh_time(diams[0] / 2.0)
    dt = float(f"{dt_raw:.2g}")  # 2 significant digits
    tscale = math.sqrt(d / 2.0e-3)  # gravity time scale sqrt(d/g) relative to d = 2 mm
    return dict(d=d, disc_d_d=disc_d_d, diams=diams, v_mean=v_mean, rmax=rmax, R_disc=R_disc,
                R_col=R_col, HC=HC,
                R_ins=R_ins, n=n, h_ins=h_ins, z_ins_top=rmax + h_ins, dt=dt,
                dt_rayleigh=rayleigh_time(diams[0] / 2.0), tscale=tscale)


def disc_triangles(R, dr):
    """Concentric rings: circle k (radius k dr, k = 1..K) carries 6k points; ring k (between
    circles k-1 and k) is cut into 6(2k-1) triangles of edges dr-1.3 dr (the centre is a fan
    of 6).  The rim is a 6K-gon inscribed in the circle of radius R."""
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
        # stitch the two point rings (both start at angle 0), always closing the triangle
        # with the shorter new edge (greedy shortest diagonal)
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
    return tris, K, dr


def write_stl(path, R, dr):
    tris, K, dr = disc_triangles(R, dr)
    with open(path, "w") as f:
        f.write("solid disc\n")
        for t in tris:
            # counter-clockwise seen from +z: normal +z
            (x0, y0), (x1, y1), (x2, y2) = t
            if (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0) < 0:
                t = (t[0], t[2], t[1])
            f.write("  facet normal 0 0 1\n    outer loop\n")
            for p in t:
                f.write(f"      vertex {p[0]:.10g} {p[1]:.10g} 0\n")
            f.write("    endloop\n  endfacet\n")
        f.write("endsolid disc\n")
    return len(tris), K, dr


def steps(t, dt):
    return max(int(round(t / dt)), 1)


def stl_name(d, disc_d_d):
    """disc_d2mm.stl for the 60 d disc, disc_d2mm_D<n>d.stl for any other"""
    base = f"disc_d{d * 1e3:g}mm"
    return base + (".stl" if disc_d_d == DISC_D_D else f"_D{disc_d_d:g}d.stl")


def deck(tag, d, seed, disc_d_d, stl):
    g = geometry(d, disc_d_d)
    dt, ts, rmax = g["dt"], g["tscale"], g["rmax"]
    L = XY_HALF_D * d
    zlo, zhi = Z_FLOOR_D * d, g["z_ins_top"] + Z_TOP_MARGIN_D * d
    nchunk = steps(T_CHUNK * ts, dt)
    nset_min = int(math.ceil(T_SETTLE_MIN * ts / (nchunk * dt)))
    nset_max = int(math.ceil(T_SETTLE_MAX * ts / (nchunk * dt)))
    nrel_min = int(math.ceil(T_REL_MIN * ts / (nchunk * dt)))
    nrel_max = int(math.ceil(T_REL_MAX * ts / (nchunk * dt)))
    nsnap = int(round(T_SNAP * ts / (nchunk * dt)))
    v_settle = V_SETTLE * ts  # velocity scale sqrt(g d)
    fmt_a = "%d %d " + " ".join(["%.15g"] * 8)
    wall = "model hertz tangential history rolling_friction epsd2"
    return f"""# grainsph dem-data/heap3d: angle of repose, released column on a finite disc ({tag})
# written by dem-data/heap3d/gen_heap3d.py; see dem-data/heap3d/README.md
# d_mean {d:g} m, disc radius {g['R_disc']:g} m, column radius {g['R_col']:g} m, target column height {g['HC']:g} m,
# {g['n']} grains, dt {dt:g} s ({dt / g['dt_rayleigh']:.3f} x Rayleigh time {g['dt_rayleigh']:.4g} s of the smallest grain)
units           si
atom_style      granular
atom_modify     map array
boundary        f f f
newton          off
communicate     single vel yes
region          box block {-L:.10g} {L:.10g} {-L:.10g} {L:.10g} {zlo:.10g} {zhi:.10g} units box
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

# ---- disc: finite mesh (same material type 1), top face z = 0, radius {g['R_disc']:g} m ----
fix plate all mesh/surface file {stl} type 1
fix wplate all wall/gran {wall} mesh n_meshes 1 meshes plate
# ---- temporary cylinder wall (same material), radius {g['R_col']:g} m, axis z through the origin ----
fix wcyl all wall/gran {wall} primitive type 1 zcylinder {g['R_col']:.10g} 0 0
fix integr all nve/sphere

# ---- grains: {g['diams'][0]:g}/{g['diams'][1]:g}/{g['diams'][2]:g} m, equal number fractions ----
fix pts1 all particletemplate/sphere {TEMPLATE_SEEDS[0]} atom_type 1 density constant {RHO_S:g} radius constant {g['diams'][0] / 2:.10g}
fix pts2 all particletemplate/sphere {TEMPLATE_SEEDS[1]} atom_type 1 density constant {RHO_S:g} radius constant {g['diams'][1] / 2:.10g}
fix pts3 all particletemplate/sphere {TEMPLATE_SEEDS[2]} atom_type 1 density constant {RHO_S:g} radius constant {g['diams'][2] / 2:.10g}
fix pdd all particledistribution/discrete/numberbased {TEMPLATE_SEEDS[3]} 3 pts1 0.3333333 pts2 0.3333333 pts3 0.3333334
region ins cylinder z 0 0 {g['R_ins']:.10g} {rmax:.10g} {g['z_ins_top']:.10g} units box
fix ins all insert/pack seed {seed} distributiontemplate pdd insert_every once overlapcheck yes all_in yes particles_in_region {g['n']} region ins

# ---- monitors ----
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
variable step equal step
variable time equal time
variable natoms equal count(all)
variable mass equal mass(all)
variable ke equal ke
variable erot equal c_erot
variable ztop equal bound(all,zmax)
thermo          {nchunk}
thermo_style    custom step time atoms ke c_erot v_vmax v_ztop v_rmaxon v_kerel
thermo_modify   lost error norm no
fix ts all print {nchunk} "${{step}} ${{time}} ${{natoms}} ${{mass}} ${{ke}} ${{erot}} ${{vmax}} ${{ztop}} ${{rmaxon}} ${{mplate}} ${{keplate}} ${{kerel}}" screen no file timeseries.txt title "# step time natoms mass ke erot vmax_on_disc ztop rmax_on_disc(centre) mass_on_disc ke_on_disc ke_on_disc/(m_disc*g*ztop)"

# ---- pour and settle the column inside the cylinder wall ----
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
write_dump all custom column.dump id type radius mass x y z vx vy vz modify format "{fmt_a}"

# ---- release: remove the cylinder wall at once ----
unfix wcyl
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
    for tag, d, seed, disc in RUNS:
        stl = stl_name(d, disc)
        g = geometry(d, disc)
        nt, K, dr = write_stl(os.path.join(OUT, stl), g["R_disc"], DISC_DR_D * d)
        with open(os.path.join(OUT, f"in.heap3d_{tag}"), "w") as f:
            f.write(deck(tag, d, seed, disc, stl))
        print(f"in.heap3d_{tag}: d {d:g} m, {g['n']} grains, dt {g['dt']:g} s, disc R {g['R_disc']:g} m "
              f"({nt} facets, {K} rings of {dr:g} m), column R {g['R_col']:g} m, insertion height "
              f"{g['h_ins']:.4g} m (top {g['z_ins_top']:.4g} m)")


if __name__ == "__main__":
    main()
