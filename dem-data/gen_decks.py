#!/usr/bin/env python3
"""Write the grainsph DEM calibration decks into dem-data/decks/.

One function per deck type; every physical parameter is set once at the top so that the
LIGGGHTS and LAMMPS decks describe the same material (see dem-data/README.md). The decks
themselves are plain, self-contained engine inputs (no include files), because the ingest
reads their computes, variables and fix print titles to identify the output columns.

Usage: python3 gen_decks.py [--test]   (--test: a few hundred grains and short runs, restarts
in work-test/ so that a smoke test never overwrites the production restarts in work/)
"""
import math
import os
import sys

TEST = "--test" in sys.argv
HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "decks-test" if TEST else "decks")

# ---- material: 200 um glass beads, soft-contact Hertz-Mindlin (DEM.md) -------------------
E_YOUNG = 5.0e7  # Pa; reduced from ~6e10 for glass (README: E/P and inertial number control)
NU = 0.25
REST = 0.9  # coefficient of restitution
MU = 0.4  # sliding friction
MU_R = 0.12  # rolling friction coefficient (LIGGGHTS epsd2 / LAMMPS sds mu_roll)
RHO_S = 2500.0  # kg/m^3
DIAMS = (1.8e-4, 2.0e-4, 2.2e-4)  # equal number fractions
DT = 5.0e-7  # s, ~15 % of the Rayleigh time
SKIN = 2.0e-5  # neighbour skin, 0.1 d

N_LIG = 300 if TEST else 3000
N_LMP_SIDE = 7 if TEST else 14  # LAMMPS grains start on an n^3 simple-cubic lattice (2744)
SCALE = 0.02 if TEST else 1.0  # run-length scale for the quick test
WORK = "../../work-test" if TEST else "../../work"  # restart files, seen from a run folder

# print intervals of the two isotropic parents; continued runs use divisors of them
ISO_PRINT = 20 if TEST else 500
LMP_ISO_PRINT = 20 if TEST else 400

V_MEAN = math.pi / 6.0 * sum(d**3 for d in DIAMS) / 3.0

# LAMMPS material equivalents (README "Contact model"):
#  - tangential damping ratio gamma_t/gamma_n = sqrt(S_t/S_n) = sqrt(2(1-nu)/(2-nu)), as in
#    the LIGGGHTS Hertz model where both dashpots come from the same restitution formula;
#  - rolling stiffness: epsd2 has k_r = 2.25 k_t mu_r^2 R*^2 (torque per radian); LAMMPS sds
#    is a pseudo-force spring on the rolling displacement R* theta, torque = R* F, so
#    k_roll = 2.25 mu_r^2 k_t with k_t = 8 G* a at the typical contact of a 40 kPa packing
#    (a ~ 1.2e-5 m, k_t ~ 550 N/m); gamma_roll gives a damping ratio ~0.3.
X_GAMMA_T = math.sqrt(2.0 * (1.0 - NU) / (2.0 - NU))
K_ROLL = 2.25 * MU_R**2 * 550.0
GAMMA_ROLL = 2.7e-4

# ---- states a heap passes through (README "States a heap passes through") ---------------
# Steady constant-volume plane-strain shear below and near jamming (phi_J = 0.586):
# (phi, true rate r in 1/s, true strain). Densities between the iso restarts are reached by
# an isotropic compression from the nearest lower restart at FLOW_PREP_RATE per axis and a
# FLOW_RELAX relaxation at fixed cell, in the same deck.
ISO_TAGS = ("0.55", "0.58", "0.60", "0.62")  # relaxed restarts written by iso
FLOW_RUNS = [  # shipped (runs/)
    ("0.55", 20.0, 0.40), ("0.55", 200.0, 0.40),  # two rates: Bagnold scaling p ~ r^2
    ("0.56", 200.0, 0.60), ("0.565", 200.0, 0.60),
    ("0.57", 20.0, 0.60), ("0.57", 200.0, 0.60),  # shear-jammed: p nearly independent of r
    ("0.59", 10.0, 0.60),
]
# decks written but not shipped (size budget; figures quoted in the README):
# `RUNS_DIR=runs-extra dem-data/run_all.sh flow58_r20 ...` regenerates them (into runs-extra/)
FLOW_EXTRA = [
    ("0.55", 2000.0, 0.40), ("0.56", 20.0, 0.60), ("0.565", 20.0, 0.60), ("0.575", 20.0, 0.60),
    ("0.58", 20.0, 0.60), ("0.58", 200.0, 0.60), ("0.585", 20.0, 0.60),
]
# near and above the critical density the pressure builds up over a larger strain: 0.6,
# where the cell is 3.3 times longer in x than in z (lz ~ 7.7 d)
FLOW_PREP_RATE = 5.0  # 1/s per axis (the iso gas-stage rate; the steady state forgets it)
FLOW_RELAX = 0.0025  # s at fixed cell after the compression
# Uniaxial-strain cycle along z from the relaxed 0.60 packing: turning points of the true
# strain eps_zz = ln(lz0/lz) (compression positive), true rate CYC_UNI_RATE.
CYC_UNI_RATE = 2.0
CYC_UNI_PATH = (0.03, 0.015, 0.05, 0.0)  # load, unload, reload past 0.03, unload to the start
# Plane-strain shear cycle (x trate +r, z trate -r while eps_zz grows) of the relaxed 0.60 packing
CYC_PS_RATE = 20.0
CYC_PS_PATH = (0.10, 0.07, 0.20, 0.17)  # load, unload, reload past 0.10, unload
# Shear reversal: forward to +0.15, reversed through 0 to -0.15, forward again to 0
REV_RATE = 20.0
REV_PATH = (0.15, -0.15, 0.0)


def header(title, desc):
    return f"# grainsph dem-data: {title}\n# {desc}\n# written by dem-data/gen_decks.py; see dem-data/README.md\n"


def lig_material():
    return f"""
# ---- contact model: Hertz-Mindlin with tangential history, epsd2 rolling resistance ----
neighbor        {SKIN:g} bin
neigh_modify    delay 0
fix m1 all property/global youngsModulus peratomtype {E_YOUNG:g}
fix m2 all property/global poissonsRatio peratomtype {NU:g}
fix m3 all property/global coefficientRestitution peratomtypepair 1 {REST:g}
fix m4 all property/global coefficientFriction peratomtypepair 1 {MU:g}
fix m5 all property/global coefficientRollingFriction peratomtypepair 1 {MU_R:g}
pair_style      gran model hertz tangential history rolling_friction epsd2
pair_coeff      * *
timestep        {DT:g}
"""


def lig_outputs(nprint, nthermo):
    return f"""
# ---- outputs (layout: /work/wt/DEM_RUN_LAYOUT.md) ----
compute tmp all temp
compute p all pressure tmp virial
compute cpl all pair/gran/local pos id force
variable step equal step
variable time equal time
variable lx equal lx
variable ly equal ly
variable lz equal lz
variable xy equal xy
variable xz equal xz
variable yz equal yz
variable pxx equal c_p[1]
variable pyy equal c_p[2]
variable pzz equal c_p[3]
variable pxy equal c_p[4]
variable pxz equal c_p[5]
variable pyz equal c_p[6]
variable vol equal vol
variable mass equal mass(all)
variable natoms equal count(all)
variable phi equal v_mass/({RHO_S:g}*vol)
variable press equal (c_p[1]+c_p[2]+c_p[3])/3.0
fix cell all print {nprint} "${{step}} ${{time}} ${{lx}} ${{ly}} ${{lz}} ${{xy}} ${{xz}} ${{yz}} ${{pxx}} ${{pyy}} ${{pzz}} ${{pxy}} ${{pxz}} ${{pyz}} ${{vol}} ${{mass}} ${{natoms}}" screen no file cell.txt title "# step time lx ly lz xy xz yz pxx pyy pzz pxy pxz pyz vol mass natoms"
thermo          {nthermo}
thermo_style    custom step time atoms ke v_phi v_press c_p[1] c_p[2] c_p[3] c_p[4]
thermo_modify   lost error norm no
"""


def lig_dumps(every, first):
    """atoms + contacts at the same steps; `first yes` adds the state at the run start."""
    fl = "yes" if first else "no"
    fmt_a = "%d %d " + " ".join(["%.15g"] * 8)
    # dump local values are doubles: integer columns need %.0f, not %d
    fmt_c = " ".join(["%.15g"] * 6) + " %.0f %.0f %.0f " + " ".join(["%.15g"] * 3)
    cols = " ".join(f"c_cpl[{k}]" for k in range(1, 13))
    return f"""
# ---- frames: atoms and contacts at the same steps (contacts: pos(6) id(3) force(3)) ----
dump da all custom {every} atoms.dump id type radius mass x y z vx vy vz
dump_modify da first {fl} append yes format "{fmt_a}"
dump dc all local {every} contacts.dump {cols}
dump_modify dc first {fl} append yes format "{fmt_c}"
"""


def frame_end(engine, p):
    """run p steps and write one atoms+contacts frame at the last of them.

    The frame is written at the end of a step, from the same force evaluation as the
    cell.txt row of that step (runs are aligned to multiples of the print interval p), and
    never at the setup of a run (dump every = a variable giving the one frame step)."""
    d = lig_dumps(1000000000, False) if engine == "lig" else lmp_dumps(1000000000, False)
    return (f"variable fs equal step+{p}\nvariable fsc equal ${{fs}}\n"
            "variable fnext equal v_fsc+(step>=v_fsc)*1000000000\n" + d
            + "dump_modify da every v_fnext\ndump_modify dc every v_fnext\n"
            + f"run {p}\nundump da\nundump dc\n")


def divisor_at_most(p, target):
    """largest divisor of the parent's print interval p not above target, so that a
    continued run (which starts at a multiple of p) stays aligned to its own interval."""
    return max(d for d in range(1, p + 1) if p % d == 0 and d <= max(target, 1))


def affine(rates, sign=1.0, engine="lig"):
    """velocity ramps adding sign * the affine field v_i = R_i (x_i - c_i) of a trate deform."""
    out = []
    for ax, r in zip("xyz", rates):
        if r == 0.0:
            continue
        out.append(f"variable va{ax} equal {-sign * r:.10g}*l{ax}/2.0")
        out.append(f"variable vb{ax} equal {sign * r:.10g}*l{ax}/2.0")
        out.append(f"variable lo{ax} equal {ax}lo")
        out.append(f"variable hi{ax} equal {ax}hi")
        out.append(f"velocity all ramp v{ax} ${{va{ax}}} ${{vb{ax}}} {ax} ${{lo{ax}}} ${{hi{ax}}} sum yes units box")
    return "\n".join(out) + "\n"


def deform(rates, nsteps, fid="def"):
    spec = " ".join(f"{ax} trate {r:.10g}" for ax, r in zip("xyz", rates) if r != 0.0)
    return f"fix {fid} all deform 1 {spec} remap v\nrun {nsteps}\nunfix {fid}\n"


def steps(t, p=1):
    """steps for duration t (scaled in --test), rounded to a multiple of the print interval p
    so that every run boundary (where frames are written) is also a cell.txt row."""
    return max(int(round(t * SCALE / DT / p)), 1) * p


# ------------------------------------------------------------------------------------------
def lig_iso():
    phi0 = 0.30
    L = (N_LIG * V_MEAN / phi0) ** (1.0 / 3.0)
    fast, slow = 5.0 / SCALE, 1.0 / SCALE  # 1/s true rate per axis: fast in the gas, slow when dense
    nprint = ISO_PRINT
    relax = steps(0.005, nprint)
    s = header("iso (LIGGGHTS)", "isotropic compression phi 0.30 -> 0.62, relaxed pauses at 0.55 0.58 0.60 0.62")
    s += f"""
units           si
atom_style      granular
atom_modify     map array
boundary        p p p
newton          off
communicate     single vel yes
region          box block 0 {L:.15g} 0 {L:.15g} 0 {L:.15g} units box
create_box      1 box
{lig_material()}
fix integr all nve/sphere
# ---- grains: 180/200/220 um, equal number fractions, inserted at phi ~ 0.30 ----
fix pts1 all particletemplate/sphere 15485863 atom_type 1 density constant {RHO_S:g} radius constant {DIAMS[0]/2:g}
fix pts2 all particletemplate/sphere 15485867 atom_type 1 density constant {RHO_S:g} radius constant {DIAMS[1]/2:g}
fix pts3 all particletemplate/sphere 32452843 atom_type 1 density constant {RHO_S:g} radius constant {DIAMS[2]/2:g}
fix pdd all particledistribution/discrete/numberbased 32452867 3 pts1 0.3333333 pts2 0.3333333 pts3 0.3333334
fix ins all insert/pack seed 49979687 distributiontemplate pdd insert_every once overlapcheck yes all_in yes particles_in_region {N_LIG} region box
{lig_outputs(nprint, nprint * 20)}
run {nprint}
unfix ins
"""
    # stages: (target phi, rate, write restart after relaxation?)
    stages = [(0.50, fast, None), (0.55, slow, "0.55"), (0.58, slow, "0.58"), (0.60, slow, "0.60"), (0.62, slow, "0.62")]
    for k, (target, r, tag) in enumerate(stages):
        rates = (-r, -r, -r)
        s += f"\n# ---- compress to phi {target} at true rate {r:g}/s per axis ----\n"
        # steps from the current solid fraction: ln(phi1/phi) = 3 r t
        s += f"variable n{k} equal round(ln({target}/v_phi)/(3*{r:g})/{DT:g}/{nprint})*{nprint}\n"
        s += affine(rates, 1.0)
        s += f"fix def all deform 1 x trate {-r:g} y trate {-r:g} z trate {-r:g} remap v\nrun ${{n{k}}}\nunfix def\n"
        s += affine(rates, -1.0)
        if tag:
            s += f"# relax at fixed cell; frame and restart of the relaxed state\nrun {relax - nprint}\n"
            s += frame_end("lig", nprint) + f"write_restart {WORK}/iso_phi{tag}.restart\n"
    return s


def lig_restart_head(tag, title, desc):
    return header(title, desc) + f"""
atom_modify     map array
read_restart    {WORK}/iso_phi{tag}.restart
newton          off
communicate     single vel yes
{lig_material()}
fix integr all nve/sphere
"""


def lig_uni(tag):
    r = 2.0  # 1/s true strain rate along z
    # loading true strain: enough to cross jamming (phi_J ~ 0.586) from the loosest start
    eload = 0.08 if tag == "0.55" else 0.05
    eun = eload / 2.0
    nprint = divisor_at_most(ISO_PRINT, (steps(eload / r) + steps(eun / r)) // 400)
    nl, nu = steps(eload / r, nprint), steps(eun / r, nprint)
    s = lig_restart_head(tag, f"uni{tag[2:]} (LIGGGHTS)",
                         f"uniaxial-strain compression along z from the relaxed iso packing at phi {tag}: load {eload:.1%}, unload {eun:.1%} (true strain)")
    s += lig_outputs(nprint, nprint * 20)
    s += f"\n# ---- load: z true rate -{r:g}/s, x and y fixed ----\n"
    s += affine((0, 0, -r), 1.0) + f"fix def all deform 1 z trate {-r:g} remap v\nrun {nl - nprint}\n"
    s += "# frame at the end of loading\n" + frame_end("lig", nprint) + "unfix def\n"
    s += affine((0, 0, -r), -1.0)
    s += f"\n# ---- unload: z true rate +{r:g}/s (frame at the end of loading) ----\n"
    s += affine((0, 0, r), 1.0) + f"fix def all deform 1 z trate {r:g} remap v\nrun {nu - nprint}\n"
    s += "# frame at the end of unloading\n" + frame_end("lig", nprint) + "unfix def\n"
    return s


def lig_shear(tag, r):
    eps = 0.30  # true strain along z (and -0.30 along x): constant-volume plane strain
    nprint = divisor_at_most(ISO_PRINT, steps(eps / r) // 300)
    half = steps(eps / r / 2, nprint)
    s = lig_restart_head(tag, f"ps{tag[2:]}_r{r:g} (LIGGGHTS)",
                         f"constant-volume plane-strain pure shear at phi {tag}: x trate +{r:g}/s, z trate -{r:g}/s, y fixed, to true strain {eps}")
    s += lig_outputs(nprint, nprint * 20)
    s += affine((r, 0, -r), 1.0)
    s += f"fix def all deform 1 x trate {r:g} z trate {-r:g} remap v\n"
    if r <= 20.0:
        s += f"# frames at half and full strain\nrun {half - nprint}\n" + frame_end("lig", nprint)
    else:  # fast runs: one frame at full strain (keeps dem-data under ~20 MB)
        s += f"# frame at full strain\nrun {half}\n"
    s += f"run {half - nprint}\n" + frame_end("lig", nprint) + "unfix def\n"
    return s


# ------------------------------------------------------------------------------------------
def lmp_head():
    return f"""
units           si
atom_style      sphere
atom_modify     map array
boundary        p p p
newton          off
comm_modify     vel yes
"""


def lmp_material():
    return f"""
# ---- contact model: Hertz (material), Mindlin tangential, sds rolling, Tsuji damping ----
# hertz/material E e(Tsuji: restitution) nu; tangential mindlin k_t=NULL (8 G* a) x_gamma_t mu
pair_style      granular
pair_coeff      * * hertz/material {E_YOUNG:g} {REST:g} {NU:g} tangential mindlin NULL {X_GAMMA_T:.6f} {MU:g} rolling sds {K_ROLL:.6g} {GAMMA_ROLL:g} {MU_R:g} damping tsuji
neighbor        {SKIN:g} bin
neigh_modify    delay 0
timestep        {DT:g}
fix integr all nve/sphere
"""


def lmp_outputs(nprint, nthermo):
    return f"""
# ---- outputs (layout: /work/wt/DEM_RUN_LAYOUT.md) ----
compute tmp all temp
compute p all pressure tmp virial
# contacts: pair/local dist, normal force on i (fx fy fz), then pair granular's single()
# extras p1..p12 = tangential force on i (3), |Ft|, rolling pseudo-force (3), |Fr|,
# twist torque magnitude, branch vector x_i - x_j (3); property/local gives the atom ids.
compute cpl all pair/local dist fx fy fz p1 p2 p3 p4 p5 p6 p7 p8 p9 p10 p11 p12 cutoff radius
compute cprop all property/local patom1 patom2 cutoff radius
variable step equal step
variable time equal time
variable lx equal lx
variable ly equal ly
variable lz equal lz
variable xy equal xy
variable xz equal xz
variable yz equal yz
variable pxx equal c_p[1]
variable pyy equal c_p[2]
variable pzz equal c_p[3]
variable pxy equal c_p[4]
variable pxz equal c_p[5]
variable pyz equal c_p[6]
variable vol equal vol
variable mass equal mass(all)
variable natoms equal count(all)
variable phi equal v_mass/({RHO_S:g}*vol)
variable press equal (c_p[1]+c_p[2]+c_p[3])/3.0
# print every {nprint} steps; the next-multiple schedule keeps LAMMPS from printing a
# second row at the setup of each run
variable pnext equal (floor(step/{nprint})+1)*{nprint}
fix cell all print v_pnext "${{step}} ${{time}} ${{lx}} ${{ly}} ${{lz}} ${{xy}} ${{xz}} ${{yz}} ${{pxx}} ${{pyy}} ${{pzz}} ${{pxy}} ${{pxz}} ${{pyz}} ${{vol}} ${{mass}} ${{natoms}}" screen no file cell.txt title "# step time lx ly lz xy xz yz pxx pyy pzz pxy pxz pyz vol mass natoms"
thermo          {nthermo}
thermo_style    custom step time atoms ke v_phi v_press c_p[1] c_p[2] c_p[3] c_p[4] c_p[5] c_p[6]
thermo_modify   lost error norm no
"""


def lmp_dumps(every, first):
    fl = "yes" if first else "no"
    return f"""
# ---- frames: atoms and contacts at the same steps (gzipped by run_all.sh) ----
dump da all custom {every} atoms.dump id type diameter mass x y z vx vy vz
dump_modify da first {fl} append yes format float %.15g
dump dc all local {every} contacts.dump index c_cprop[1] c_cprop[2] c_cpl[*]
dump_modify dc first {fl} append yes format float %.15g
"""


def lmp_iso():
    phi0 = 0.30
    a = (V_MEAN / phi0) ** (1.0 / 3.0)
    nprint = LMP_ISO_PRINT
    relax = steps(0.005, nprint)
    s = header("lmp_iso (LAMMPS)", "isotropic compression of a triclinic (zero-tilt) cell phi 0.30 -> 0.60 with relaxed pauses at 0.58 and 0.60")
    s += lmp_head()
    s += f"""
# grains start on a simple-cubic lattice (no overlaps; create_atoms random has no overlap
# check in this LAMMPS version) and are randomised by a granular gas phase before jamming
lattice         sc {a:.15g}
region          box prism 0 {N_LMP_SIDE} 0 {N_LMP_SIDE} 0 {N_LMP_SIDE} 0 0 0 units lattice
create_box      3 box
create_atoms    1 box
set             type 1 type/fraction 2 0.3333333 8675309
set             type 1 type/fraction 3 0.5 1234567
set             type 1 diameter {DIAMS[0]:g}
set             type 2 diameter {DIAMS[1]:g}
set             type 3 diameter {DIAMS[2]:g}
set             group all density {RHO_S:g}
{lmp_material()}
velocity        all create 1e13 4928459 dist gaussian mom yes rot yes
{lmp_outputs(nprint, nprint * 20)}
"""
    stages = [(0.50, 5.0 / SCALE, None), (0.58, 1.0 / SCALE, "0.58"), (0.60, 1.0 / SCALE, "0.60")]
    for k, (target, r, tag) in enumerate(stages):
        rates = (-r, -r, -r)
        s += f"\n# ---- compress to phi {target} at true rate {r:g}/s per axis ----\n"
        s += f"variable n{k} equal round(ln({target}/v_phi)/(3*{r:g})/{DT:g}/{nprint})*{nprint}\n"
        s += affine(rates, 1.0, "lmp")
        s += f"fix def all deform 1 x trate {-r:g} y trate {-r:g} z trate {-r:g} remap v flip no\nrun ${{n{k}}}\nunfix def\n"
        s += affine(rates, -1.0, "lmp")
        if tag:
            s += f"# relax at fixed cell; frame and restart of the relaxed state\nrun {relax - nprint}\n"
            s += frame_end("lmp", nprint) + f"write_restart {WORK}/lmp_iso_phi{tag}.restart\n"
    return s


def lmp_shear(name, tag, rxy, ryz, gamma):
    """simple shear (xy) or two-plane shear (xy and yz at once) at engineering rates."""
    r = max(rxy, ryz)
    nprint = divisor_at_most(LMP_ISO_PRINT, steps(gamma / r) // 300)
    half = steps(gamma / r / 2, nprint)
    planes = " and ".join(p for p, v in (("xy", rxy), ("yz", ryz)) if v)
    s = header(f"{name} (LAMMPS)", f"shear in {planes} at engineering rate {r:g}/s of the relaxed lmp_iso packing at phi {tag}, to shear strain {gamma}")
    s += f"""
atom_modify     map array
read_restart    {WORK}/lmp_iso_phi{tag}.restart
comm_modify     vel yes
{lmp_material()}
{lmp_outputs(nprint, nprint * 20)}
# ---- affine velocities of the tilt rates, then deform with remap v (no box flips) ----
"""
    if rxy:
        s += f"variable ylo equal ylo\nvariable yhi equal yhi\nvariable vyl equal {-rxy:g}*ly/2.0\nvariable vyh equal {rxy:g}*ly/2.0\n"
        s += "velocity all ramp vx ${vyl} ${vyh} y ${ylo} ${yhi} sum yes units box\n"
    if ryz:
        s += f"variable zlo equal zlo\nvariable zhi equal zhi\nvariable vzl equal {-ryz:g}*lz/2.0\nvariable vzh equal {ryz:g}*lz/2.0\n"
        s += "velocity all ramp vy ${vzl} ${vzh} z ${zlo} ${zhi} sum yes units box\n"
    spec = " ".join(f"{p} erate {v:g}" for p, v in (("xy", rxy), ("yz", ryz)) if v)
    s += f"fix def all deform 1 {spec} remap v flip no\n"
    if r <= 5.0:
        s += f"# frames at half and full strain\nrun {half - nprint}\n" + frame_end("lmp", nprint)
    else:  # faster runs: one frame at full strain (keeps dem-data under ~20 MB)
        s += f"# frame at full strain\nrun {half}\n"
    s += f"run {half - nprint}\n" + frame_end("lmp", nprint) + "unfix def\n"
    return s


# ---- states a heap passes through ---------------------------------------------------------
def strain_path(path):
    """legs (sign, |d eps_zz|) from 0 through the turning points of eps_zz."""
    pts = (0.0,) + tuple(path)
    return [(1.0 if b > a else -1.0, abs(b - a)) for a, b in zip(pts, pts[1:])]


def legs_deck(rates_of, legs, r, nprint, what):
    """one `fix deform` per leg of a strain path, the affine field switched at each turning
    point (old field removed, new one added); one frame at the end of the last leg."""
    s = ""
    for k, (sg, de) in enumerate(legs):
        rates = rates_of(sg)
        n = steps(de / r, nprint)
        s += f"\n# ---- leg {k + 1}: {what(sg)}, |d eps_zz| = {de:g} ----\n"
        s += affine(rates, 1.0)
        s += "fix def all deform 1 " + " ".join(f"{ax} trate {v:g}" for ax, v in zip("xyz", rates) if v) + " remap v\n"
        if k < len(legs) - 1:
            s += f"run {n}\nunfix def\n" + affine(rates, -1.0)
        else:
            s += f"run {n - nprint}\n" + frame_end("lig", nprint) + "unfix def\n"
    return s


def lig_flow(tag, r, eps):
    """steady constant-volume plane-strain pure shear at phi = tag (below / near jamming)."""
    src = max((t for t in ISO_TAGS if float(t) <= float(tag) + 1e-12), key=float)
    rp = FLOW_PREP_RATE / SCALE
    ns = steps(eps / r)
    n_prep = 0
    if src != tag:  # estimated steps of the compression and relaxation (rows budget)
        n_prep = int(math.log(float(tag) / float(src)) / (3 * rp) / DT) + steps(FLOW_RELAX)
    nprint = divisor_at_most(ISO_PRINT, max(ns // 300, (ns + n_prep) // 350))
    ns = steps(eps / r, nprint)
    name = f"flow{tag[2:]}_r{r:g}"
    prep = f"isotropic compression from the relaxed {src} packing at {FLOW_PREP_RATE:g}/s per axis and {FLOW_RELAX * 1e3:g} ms relaxation, then " if src != tag else ""
    s = lig_restart_head(src, f"{name} (LIGGGHTS)",
                         f"steady shear at phi {tag}: {prep}constant-volume plane-strain pure shear x trate +{r:g}/s, z trate -{r:g}/s, y fixed, to true strain {eps}")
    s += lig_outputs(nprint, nprint * 20)
    if src != tag:
        s += f"\n# ---- compress to phi {tag} at true rate {FLOW_PREP_RATE:g}/s per axis, relax at fixed cell ----\n"
        s += f"variable nc equal round(ln({tag}/v_phi)/(3*{rp:g})/{DT:g}/{nprint})*{nprint}\n"
        s += affine((-rp, -rp, -rp), 1.0)
        s += f"fix def all deform 1 x trate {-rp:g} y trate {-rp:g} z trate {-rp:g} remap v\nrun ${{nc}}\nunfix def\n"
        s += affine((-rp, -rp, -rp), -1.0)
        s += f"run {steps(FLOW_RELAX, nprint)}\n"
    s += f"\n# ---- shear: x trate +{r:g}/s, z trate -{r:g}/s, y fixed (constant volume); frame at full strain ----\n"
    s += affine((r, 0, -r), 1.0)
    s += f"fix def all deform 1 x trate {r:g} z trate {-r:g} remap v\n"
    s += f"run {ns - nprint}\n" + frame_end("lig", nprint) + "unfix def\n"
    return s


def lig_axi(tag, r, sense):
    """constant-volume axisymmetric shear of the relaxed packing at phi = tag: z trate -r
    (compression, sense +1: sigma_1 along z, sigma_2 = sigma_3, Lode b = 0) or +r (extension,
    sense -1: sigma_1 = sigma_2 > sigma_3, b = 1), x and y trate +-r/2, to |eps_zz| = 0.4 (the
    plane-strain runs' shear strain eps_1 - eps_3 = 0.6). By the material's isotropy the two
    lateral stresses are equal, so these runs fix the friction angle at the two ends of the
    Lode range; the plane-strain runs sit at b ~ 0.27 between them."""
    eps = 0.40
    name = f"{'axc' if sense > 0 else 'axe'}{tag[2:]}_r{r:g}"
    rates = (sense * r / 2.0, sense * r / 2.0, -sense * r)
    what = "compression" if sense > 0 else "extension"
    nprint = divisor_at_most(ISO_PRINT, steps(eps / r) // 300)
    half = steps(eps / r / 2, nprint)
    s = lig_restart_head(tag, f"{name} (LIGGGHTS)",
                         f"constant-volume axisymmetric {what} at phi {tag}: z trate {rates[2]:+g}/s, x and y trate {rates[0]:+g}/s, to |true strain| {eps} along z")
    s += lig_outputs(nprint, nprint * 20)
    s += affine(rates, 1.0)
    s += "fix def all deform 1 " + " ".join(f"{ax} trate {v:g}" for ax, v in zip("xyz", rates)) + " remap v\n"
    s += f"# frames at half and full strain\nrun {half - nprint}\n" + frame_end("lig", nprint)
    s += f"run {half - nprint}\n" + frame_end("lig", nprint) + "unfix def\n"
    return s


def lig_cyc_uni(tag):
    r, legs = CYC_UNI_RATE, strain_path(CYC_UNI_PATH)
    ntot = sum(steps(de / r) for _, de in legs)
    nprint = divisor_at_most(ISO_PRINT, ntot // 400)
    pts = " -> ".join(f"{e:g}" for e in (0.0,) + CYC_UNI_PATH)
    s = lig_restart_head(tag, f"cyc_uni{tag[2:]} (LIGGGHTS)",
                         f"uniaxial-strain cycle along z from the relaxed iso packing at phi {tag}, true rate {r:g}/s, eps_zz {pts} (true strain, compression positive)")
    s += lig_outputs(nprint, nprint * 20)
    s += legs_deck(lambda sg: (0.0, 0.0, -sg * r), legs, r, nprint,
                   lambda sg: f"z trate {-sg * r:g}/s ({'load' if sg > 0 else 'unload'}), x and y fixed")
    return s


def lig_ps_path(name, tag, r, path, desc):
    legs = strain_path(path)
    ntot = sum(steps(de / r) for _, de in legs)
    nprint = divisor_at_most(ISO_PRINT, ntot // 550)
    pts = " -> ".join(f"{e:g}" for e in (0.0,) + tuple(path))
    s = lig_restart_head(tag, f"{name} (LIGGGHTS)",
                         f"{desc} of the relaxed iso packing at phi {tag}: constant-volume plane-strain pure shear at true rate {r:g}/s (x trate +r, z trate -r while eps_zz grows; signs swapped on the way back), y fixed, eps_zz {pts}")
    s += lig_outputs(nprint, nprint * 20)
    s += legs_deck(lambda sg: (sg * r, 0.0, -sg * r), legs, r, nprint,
                   lambda sg: f"x trate {sg * r:g}/s, z trate {-sg * r:g}/s ({'forward' if sg > 0 else 'reversed'})")
    return s


RUNS = {}


def build():
    RUNS["iso"] = lig_iso()
    for tag in ("0.55", "0.58", "0.60"):
        RUNS[f"uni{tag[2:]}"] = lig_uni(tag)
    for tag in ("0.60", "0.62"):  # both above jamming (~0.585 here), so I spans 1e-4..1e-1
        for r in (2.0, 20.0, 200.0, 2000.0):
            RUNS[f"ps{tag[2:]}_r{r:g}"] = lig_shear(tag, r)
    RUNS["lmp_iso"] = lmp_iso()
    for r in (5.0, 50.0, 500.0, 5000.0):  # simple shear, I ~ 1e-4 .. 1e-1
        RUNS[f"lmp_ss60_r{r:g}"] = lmp_shear(f"lmp_ss60_r{r:g}", "0.60", r, 0.0, 0.45)
    for r in (5.0, 500.0):  # two-plane shear, quasi-static and rate-dependent
        RUNS[f"lmp_tp60_r{r:g}"] = lmp_shear(f"lmp_tp60_r{r:g}", "0.60", r, r, 0.45)
    # states a heap passes through (names outside the calibration globs iso, uni*, ps*, lmp_*)
    for tag, r, eps in FLOW_RUNS + FLOW_EXTRA:
        RUNS[f"flow{tag[2:]}_r{r:g}"] = lig_flow(tag, r, eps)
    # the Lode dependence of the friction angle: triaxial compression and extension (b = 0, 1)
    for sense in (1, -1):
        RUNS[f"{'axc' if sense > 0 else 'axe'}60_r20"] = lig_axi("0.60", 20.0, sense)
    RUNS["cyc_uni60"] = lig_cyc_uni("0.60")
    RUNS[f"cyc_ps60_r{CYC_PS_RATE:g}"] = lig_ps_path(f"cyc_ps60_r{CYC_PS_RATE:g}", "0.60", CYC_PS_RATE, CYC_PS_PATH, "plane-strain shear cycle")
    RUNS[f"rev_ps60_r{REV_RATE:g}"] = lig_ps_path(f"rev_ps60_r{REV_RATE:g}", "0.60", REV_RATE, REV_PATH, "shear reversal")


if __name__ == "__main__":
    build()
    os.makedirs(OUT, exist_ok=True)
    for name, text in RUNS.items():
        with open(os.path.join(OUT, f"in.{name}"), "w") as f:
            f.write(text)
    print("\n".join(RUNS))
