#!/usr/bin/env python3
"""Reduce the 3D poured-pile runs of dem-data/pour3d: stream, profiles, angles, plate stress, summary.

For every results/pour3d_<run>/ that has final.dump.gz (see run_pour3d.sh):
  - the stream (stream.txt, every 0.5 ms during the pour; three layers 3 mm high, radius
    D_exit/2 + 1 d, grains counted by their centres): solid fraction = grain volume in the layer /
    (pi (D_exit/2)^2 x 3 mm) and mass-weighted vertical speed in the layer just below the exit
    and at mid-drop, each over a whole number of insertion packets of the steady part; rms
    radius of the grain centres; impact speed in the layer 1-4 mm above the plate from the first
    grain in it until the stream front reaches the plate (as dem-data/pour2d);
  - grains on the plate: z > 0 (centre above the plate top face z = 0);
  - surface, radial profile, fits, exactly as dem-data/heap3d/reduce_heap3d.py: cells of d x d
    over the plate (centres on it), top z + r of the highest grain centred in each (0 if
    empty); profile = mean z_s over annuli of width d around the mass centroid of the grains on
    the plate; H = max of the profile; flank fit over the annuli outside the crest with
    0.2 H <= z_s <= 0.8 H, angle = atan(|slope|); the same on the four 90-degree quadrants;
    other windows; base radius = outer edge of the outermost annulus with z_s >= 0.5 d, at most
    the plate radius; atan(H / R); bulk packing = mass / (rho_s x volume under z_s);
  - shape: rms residual of the flank line, curvature of a quadratic over the same window, the
    radius r_0.9 where the profile drops below 0.9 H, and the volume under z_s over that of the
    cone pi R^2 H / 3 (1 for a cone of height H and base radius R, 3 for a flat layer);
  - plate stress: the wall force on each grain (fix wall/gran ... store_force yes, column
    f_force_wplate[3] of final.dump) summed over annuli of width d around the plate centre (the
    last one cut at the plate edge; grains centred beyond the edge, touching the rim, go into
    it) and divided by the annulus area; its area mean against the weight of the grains on the
    plate, and normalised as sigma / (rho_b g H) against r / R (Yuu & Umekage, Fig. 6);
  - the frames at 0.14 s and 0.56 s (the SPH scene's snapshots): the same profile and fits on
    the grains that have touched something (grains of the falling stream, vx = vy = 0 exactly,
    are left out).
Writes results/pour3d_<run>/profile.csv, plate_stress.csv, profile_t0.14.csv, profile_t0.56.csv,
results/pour3d_summary.json and results/pour3d.svg (standard library only).
Usage: python3 reduce_pour3d.py [--test]
"""
import csv
import gzip
import json
import math
import os
import re
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import gen_pour3d as G  # noqa: E402  (parameters: one source of truth; --test is read there)

RES = os.path.join(HERE, "test", "results") if G.TEST else os.path.join(HERE, "results")
FIT_LO, FIT_HI = 0.2, 0.8
WINDOWS = ((0.1, 0.9), (0.3, 0.7), (0.2, 0.6), (0.4, 0.8))
MIN_FIT = 5  # fewer annuli than this in a fit window: no angle reported
R_PLATE = G.D_PLATE / 2.0
CONE_SHAPE_MAX = 1.5  # volume / (pi R^2 H / 3) below this and r_0.9 < 0.3 R: "cone"
LAYER_H_D = 2.0  # H below this many d: a grain layer, no pile (no angle reported)
HEAP3D_REF = "dem-data/heap3d (released column, disc 40 d): 23.4 +- 0.3 deg; disc 60 d: 16.6 +- 0.4 deg"


def read_dump(path):
    with gzip.open(path, "rt") as f:
        lines = f.read().split("\n")
    step = int(lines[1])
    n = int(lines[3])
    cols = lines[8].split()[2:]
    idx = {c: k for k, c in enumerate(cols)}
    fz = idx.get("f_force_wplate[3]")
    atoms = []
    for ln in lines[9:9 + n]:
        v = ln.split()
        vel = [float(v[idx[c]]) for c in ("vx", "vy", "vz")]
        atoms.append(dict(r=float(v[idx["radius"]]), m=float(v[idx["mass"]]), x=float(v[idx["x"]]),
                          y=float(v[idx["y"]]), z=float(v[idx["z"]]), vx=vel[0], vy=vel[1], vz=vel[2],
                          v=math.sqrt(sum(c * c for c in vel)),
                          fz=float(v[fz]) if fz is not None else None))
    return step, atoms


def read_table(path):
    with gzip.open(path, "rt") as f:
        return [[float(v) for v in ln.split()] for ln in f if ln.strip() and not ln.startswith("#")]


# ---- surface and profile (dem-data/heap3d conventions) ------------------------------------
def surface(atoms, d, R):
    n = int(round(2 * R / d))
    top = {}
    for i in range(n):
        for j in range(n):
            xc, yc = -R + (i + 0.5) * d, -R + (j + 0.5) * d
            if math.hypot(xc, yc) < R:
                top[(i, j)] = [xc, yc, 0.0]
    for a in atoms:
        key = (int(math.floor((a["x"] + R) / d)), int(math.floor((a["y"] + R) / d)))
        c = top.get(key)
        if c is not None:
            c[2] = max(c[2], a["z"] + a["r"])
    return top


def radial(top, d, R, axis, sector=None):
    K = int(round(R / d))
    acc = [[0.0, 0.0, 0, 0.0] for _ in range(K)]
    for xc, yc, z in top.values():
        dx, dy = xc - axis[0], yc - axis[1]
        r = math.hypot(dx, dy)
        k = int(r // d)
        if k >= K:
            continue
        if sector is not None:
            q = int((math.degrees(math.atan2(dy, dx)) % 360.0) // 90.0)
            if q != sector:
                continue
        a = acc[k]
        a[0] += r
        a[1] += z
        a[2] += 1
        a[3] = max(a[3], z)
    prof = []
    for k, (sr, sz, c, zmax) in enumerate(acc):
        prof.append(dict(k=k, r=sr / c, z=sz / c, cells=c, r_lo=k * d, r_hi=(k + 1) * d, zmax=zmax) if c else None)
    return prof


def linfit(x, y):
    n = len(x)
    mx, my = sum(x) / n, sum(y) / n
    sxx = sum((a - mx) ** 2 for a in x)
    sxy = sum((a - mx) * (b - my) for a, b in zip(x, y))
    b = sxy / sxx
    a = my - b * mx
    res = [yy - (a + b * xx) for xx, yy in zip(x, y)]
    rms = math.sqrt(sum(r * r for r in res) / n)
    se = math.sqrt(sum(r * r for r in res) / max(n - 2, 1) / sxx) if n > 2 else float("nan")
    return a, b, rms, se


def quadfit(x, y):
    """least squares z = c0 + c1 r + c2 r^2 (normal equations, 3 x 3, Cramer)"""
    S = [sum(xx ** k for xx in x) for k in range(5)]
    T = [sum(yy * xx ** k for xx, yy in zip(x, y)) for k in range(3)]
    M = [[S[0], S[1], S[2]], [S[1], S[2], S[3]], [S[2], S[3], S[4]]]

    def det(m):
        return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))
    D = det(M)
    if abs(D) < 1e-300:
        return None
    c = []
    for k in range(3):
        Mk = [row[:] for row in M]
        for i in range(3):
            Mk[i][k] = T[i]
        c.append(det(Mk) / D)
    return c


def flank_fit(prof, H, kcrest, lo=FIT_LO, hi=FIT_HI):
    pts = [(p["r"], p["z"]) for p in prof if p and p["k"] > kcrest and lo * H <= p["z"] <= hi * H]
    out = dict(window=[lo, hi], n_annuli=len(pts))
    if len(pts) < MIN_FIT:
        out.update(angle_deg=None, note=f"only {len(pts)} annuli in the {lo:g}-{hi:g} H window "
                                        f"(< {MIN_FIT}): no angle reported")
        if len(pts) < 2:
            return out
    x = [p[0] for p in pts]
    z = [p[1] for p in pts]
    a, b, rms, se = linfit(x, z)
    out.update(intercept_m=a, slope=b, r_range_m=[min(x), max(x)], rms_residual_m=rms,
               angle_stderr_deg=math.degrees(se / (1 + b * b)))
    if len(pts) >= MIN_FIT:
        out["angle_deg"] = math.degrees(math.atan(abs(b)))
        q = quadfit(x, z)
        if q:
            out["quadratic_curvature_per_m"] = 2 * q[2]
    else:
        out["angle_deg_unreliable"] = math.degrees(math.atan(abs(b)))
    return out


def analyse(atoms, d):
    """the whole surface reduction of one frame (grains already selected)"""
    R = R_PLATE
    on = [a for a in atoms if a["z"] > 0.0]
    mass = sum(a["m"] for a in on)
    axis = (sum(a["m"] * a["x"] for a in on) / mass, sum(a["m"] * a["y"] for a in on) / mass)
    top = surface(on, d, R)
    prof = radial(top, d, R, axis)
    valid = [p for p in prof if p]
    H = max(p["z"] for p in valid)
    kc = next(p["k"] for p in valid if p["z"] == H)
    fit = flank_fit(prof, H, kc)
    quads = []
    for q in range(4):
        qf = flank_fit(radial(top, d, R, axis, sector=q), H, kc)
        qf["sector_deg"] = [90 * q, 90 * (q + 1)]
        quads.append(qf)
    windows = {}
    for lo, hi in WINDOWS:
        f = flank_fit(prof, H, kc, lo, hi)
        windows[f"{lo:g}-{hi:g}H"] = dict(angle_deg=f.get("angle_deg"), n_annuli=f["n_annuli"])
    occupied = [p for p in valid if p["z"] >= 0.5 * d]
    r_base = min(max(p["r_hi"] for p in occupied), R) if occupied else 0.0
    vol = sum(c[2] for c in top.values()) * d * d
    # shape: r where the profile first drops below 0.9 H (outside the crest), volume vs cone
    r09 = next((p["r"] for p in valid if p["k"] > kc and p["z"] < 0.9 * H), None)
    cone_vol = math.pi * r_base ** 2 * H / 3.0 if r_base else None
    shape_factor = vol / cone_vol if cone_vol else None
    return dict(on=on, mass=mass, axis=axis, top=top, prof=prof, H=H, kc=kc, fit=fit, quads=quads,
                windows=windows, r_base=r_base, vol=vol, r09=r09, shape_factor=shape_factor)


def shape_label(A, d):
    sf, r09, R = A["shape_factor"], A["r09"], A["r_base"]
    if A["H"] < LAYER_H_D * d:
        return "layer (H < %g d: no pile)" % LAYER_H_D
    if sf is None or r09 is None:
        return "undetermined"
    return "cone" if (sf < CONE_SHAPE_MAX and r09 < 0.3 * R) else "flat-topped (truncated cone / layer)"


def fit_brief(f):
    keys = ("angle_deg", "angle_deg_unreliable", "angle_stderr_deg", "n_annuli", "slope", "intercept_m",
            "r_range_m", "rms_residual_m", "quadratic_curvature_per_m", "note", "sector_deg", "window")
    return {k: f[k] for k in keys if k in f}


def surface_summary(A, d):
    fit = A["fit"]
    layer = A["H"] < LAYER_H_D * d
    qang = [None if layer else qf.get("angle_deg") for qf in A["quads"]]
    qok = [a for a in qang if a is not None]
    cells = list(A["top"].values())
    a_plate = len(cells) * d * d
    extra = {}
    if layer:
        extra = dict(angle_note="H < %g d: a grain layer, not a pile; the 0.2-0.8 H fit of the layer's roughness "
                                "is kept as layer_fit_angle_deg and not reported as an angle" % LAYER_H_D,
                     layer_fit_angle_deg=fit.get("angle_deg"),
                     layer_fit_quadrant_angles_deg=[qf.get("angle_deg") for qf in A["quads"]])
    return dict(
        angle_deg=None if layer else fit.get("angle_deg"), **extra, fit=fit_brief(fit), quadrant_angles_deg=qang,
        quadrant_angle_std_deg=statistics.stdev(qok) if len(qok) > 1 else None,
        quadrant_angle_range_deg=(max(qok) - min(qok)) if qok else None,
        quadrant_fits=[fit_brief(qf) for qf in A["quads"]],
        fit_window_sensitivity_deg=A["windows"],
        pile_height_H_m=A["H"], pile_height_H_over_d=A["H"] / d,
        crest_annulus_m=[A["prof"][A["kc"]]["r_lo"], A["prof"][A["kc"]]["r_hi"]],
        base_radius_m=A["r_base"], base_radius_over_d=A["r_base"] / d,
        base_radius_at_plate_edge=A["r_base"] >= R_PLATE - 1e-12,
        angle_from_H_over_R_deg=math.degrees(math.atan(A["H"] / A["r_base"])) if A["r_base"] else None,
        axis_xy_m=list(A["axis"]), axis_offset_m=math.hypot(*A["axis"]),
        grains_on_plate=len(A["on"]), mass_on_plate_kg=A["mass"],
        volume_under_surface_m3=A["vol"], bulk_packing=A["mass"] / (G.RHO_S * A["vol"]) if A["vol"] else None,
        mean_thickness_over_plate_m=A["vol"] / a_plate, mean_thickness_over_plate_over_d=A["vol"] / a_plate / d,
        plate_cells_covered_fraction=sum(1 for c in cells if c[2] > 0) / len(cells),
        shape=dict(label=shape_label(A, d), r_below_0p9H_m=A["r09"],
                   r_below_0p9H_over_R=(A["r09"] / A["r_base"]) if (A["r09"] and A["r_base"]) else None,
                   volume_over_cone_piR2H_over_3=A["shape_factor"],
                   flank_rms_residual_over_d=(fit["rms_residual_m"] / d) if "rms_residual_m" in fit else None,
                   flank_quadratic_curvature_per_m=fit.get("quadratic_curvature_per_m"),
                   note="layer if H < %g d; else cone if volume / (pi R^2 H / 3) < %g and r_0.9H < 0.3 R, "
                        "flat-topped otherwise; curvature = 2 c2 of z = c0 + c1 r + c2 r^2 over the flank window "
                        "(< 0: convex, > 0: concave)" % (LAYER_H_D, CONE_SHAPE_MAX)),
    )


def write_profile(path, prof):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["r_m", "z_surface_m", "cells", "r_lo_m", "r_hi_m", "z_max_m"])
        for p in prof:
            if p:
                w.writerow([f"{p['r']:.6e}", f"{p['z']:.6e}", p["cells"], f"{p['r_lo']:.6e}",
                            f"{p['r_hi']:.6e}", f"{p['zmax']:.6e}"])


# ---- plate stress ---------------------------------------------------------------------------
def plate_stress(atoms, d):
    K = int(math.ceil(R_PLATE / d - 1e-9))
    fsum = [0.0] * K
    cnt = [0] * K
    ftot, nbeyond = 0.0, 0
    for a in atoms:
        if not a["fz"]:
            continue
        r = math.hypot(a["x"], a["y"])
        k = min(int(r // d), K - 1)
        if r > R_PLATE:
            nbeyond += 1
        fsum[k] += a["fz"]
        cnt[k] += 1
        ftot += a["fz"]
    rows = []
    for k in range(K):
        lo, hi = k * d, min((k + 1) * d, R_PLATE)
        area = math.pi * (hi * hi - lo * lo)
        rc = 2.0 / 3.0 * (hi ** 3 - lo ** 3) / (hi * hi - lo * lo)  # area centroid radius
        rows.append(dict(r=rc, r_lo=lo, r_hi=hi, area=area, f=fsum[k], n=cnt[k], sigma=fsum[k] / area))
    return rows, ftot, nbeyond


# ---- stream --------------------------------------------------------------------------------
def fall_time(v0, h):
    """time to fall h from speed v0 (downwards) under gravity"""
    return (-v0 + math.sqrt(v0 * v0 + 2 * G.G * h)) / G.G


def stream_stats(rd, g, t_feed_end):
    rows = read_table(os.path.join(rd, "stream.txt.gz"))
    A = g["a_exit"]
    v0 = g["v_entry"]
    P = g["insert_every"] * g["dt"]  # packet period
    out = dict(layers_m=[list(z) for z in G.Z_LAYERS], layer_radius_m=G.D_EXIT / 2 + G.R_LAYER_EXTRA_D * g["d"],
               packet_period_s=P, normalisation="grain volume (centres in the layer) / (pi (D_exit/2)^2 x layer height)")
    names = ("below_exit", "mid_drop")
    for k, name in enumerate(names):
        z0, z1 = G.Z_LAYERS[k]
        h = z1 - z0
        t_in = fall_time(v0, G.Z_EXIT - z0) + 0.002  # the front has crossed the layer
        npk = int((t_feed_end - t_in - fall_time(v0, G.Z_EXIT - z0) * 0 - 0.002) / P)
        ta, tb = t_in, t_in + npk * P
        ss = [r for r in rows if ta <= r[1] < tb]
        c = 4 + 4 * k
        phis = [r[c + 1] / (G.RHO_S * A * h) for r in ss]
        m = sum(r[c + 1] for r in ss)
        vz = sum(r[c + 1] * r[c + 2] for r in ss) / m
        flux = statistics.mean(r[c + 1] * (-r[c + 2]) / h for r in ss)
        rr = [r[c + 3] for r in ss if r[c] > 0]
        zc = 0.5 * (z0 + z1)
        out[name] = dict(
            layer_z_m=[z0, z1], window_s=[ta, tb], packets=npk, samples=len(ss),
            solid_fraction=statistics.mean(phis), solid_fraction_std_over_samples=statistics.pstdev(phis),
            speed_m_s=-vz, speed_free_fall_at_layer_centre_m_s=math.sqrt(v0 ** 2 + 2 * G.G * (G.Z_EXIT - zc)),
            mass_flux_kg_s=flux, rms_radius_m=statistics.mean(rr) if rr else None,
            rms_radius_uniform_disc_m=G.D_EXIT / 2 / math.sqrt(2))
    # impact: plate layer, from the first grain in it until the front reaches the plate
    z0, z1 = G.Z_LAYERS[2]
    c = 12
    first = next(r[1] for r in rows if r[c] > 0)
    v_th = math.sqrt(v0 ** 2 + 2 * G.G * (G.Z_EXIT - 0.5 * (z0 + z1)))
    t_back = first + (z1 - z0) / v_th + (z0 - g["d"] / 2) / v_th
    imp = [r for r in rows if first <= r[1] <= t_back and r[c] > 0]
    v_imp = sum(r[c + 1] * r[c + 2] for r in imp) / sum(r[c + 1] for r in imp)
    out["impact"] = dict(layer_z_m=[z0, z1], window_s=[first, t_back], samples=len(imp),
                         speed_m_s=-v_imp, speed_free_fall_layer_centre_m_s=v_th,
                         speed_free_fall_at_plate_m_s=math.sqrt(v0 ** 2 + 2 * G.G * G.Z_EXIT),
                         rms_radius_m=statistics.mean(r[c + 3] for r in imp),
                         note="the stream front at the bare plate (the first grains); later grains land on "
                              "the pile top, higher up")
    # inserted mass rate: least squares of mass_inserted against time over the pour
    ins = [(r[1], r[3]) for r in rows if r[1] <= t_feed_end]
    out["mass_inserted_kg"] = rows[-1][3]
    out["mass_rate_inserted_kg_s"] = rows[-1][3] / (g["n_packets"] * P)
    out["first_grain_below_exit_s"] = next(r[1] for r in rows if r[4] > 0)
    out["n_samples"] = len(ins)
    return out


# ---- logs and timings ------------------------------------------------------------------------
def log_info(rd):
    with gzip.open(os.path.join(rd, "log.liggghts.gz"), "rt") as f:
        txt = f.read()
    ver = next((ln for ln in txt.split("\n") if ln.startswith("LIGGGHTS (")), "")
    fe = re.search(r"^FEED END t = (\S+) s inserted (\S+) grains mass (\S+) kg natoms (\S+)", txt, re.M)
    e = re.search(r"^END t = (\S+) s \(pour ended at (\S+) s\) natoms (\S+) vmax_on_plate (\S+) "
                  r"ke_on_plate/\(m g ztop\) (\S+) ke (\S+) erot (\S+) fz_wall (\S+) m_plate (\S+)", txt, re.M)
    packets = [int(n) for n in re.findall(r"Particle insertion ins: inserted (\d+) particle templates", txt)]
    short = len(re.findall(r"Less insertions than requested", txt))
    steps = sum(int(s) for s in re.findall(r"for (\d+) steps", txt))
    return dict(version=ver, steps=steps, capped=bool(re.search(r"^CAP REACHED", txt, re.M)),
                t_feed_end_s=float(fe.group(1)), grains_inserted=int(float(fe.group(2))),
                mass_inserted_kg=float(fe.group(3)), natoms_at_feed_end=int(float(fe.group(4))),
                t_end_s=float(e.group(1)) if e else None, natoms_end=int(float(e.group(3))) if e else None,
                final_vmax_on_plate_m_s=float(e.group(4)) if e else None,
                final_ke_rel=float(e.group(5)) if e else None,
                fz_wall_end_N=float(e.group(8)) if e else None,
                grains_per_packet=packets, short_packets=short)


def timings():
    out = {}
    p = os.path.join(RES, "timings.tsv")
    if os.path.exists(p):
        with open(p) as f:
            for row in csv.DictReader(f, delimiter="\t"):
                out[row["run"]] = row
    return out


def run_params(run):
    for tag, d, seed, rate in G.RUNS:
        if tag == run:
            return d, seed, rate
    raise KeyError(run)


def frame(rd, name, d, t):
    p = os.path.join(rd, name)
    if not os.path.exists(p):
        return None
    step, atoms = read_dump(p)
    touched = [a for a in atoms if not (a["vx"] == 0.0 and a["vy"] == 0.0)]
    on = [a for a in touched if a["z"] > 0]
    if not on:
        return None
    A = analyse(touched, d)
    s = surface_summary(A, d)
    s.update(t_s=t, step=step, grains_in_frame=len(atoms), stream_grains_excluded=len(atoms) - len(touched),
             max_speed_on_plate_m_s=max(a["v"] for a in on),
             note="grains that have touched something (the falling stream, vx = vy = 0, left out); z > 0")
    return s, A


def reduce_run(run, tim):
    rd = os.path.join(RES, f"pour3d_{run}")
    d, seed, rate = run_params(run)
    g = G.geometry(d, rate)
    info = log_info(rd)
    step, atoms = read_dump(os.path.join(rd, "final.dump.gz"))
    A = analyse(atoms, d)
    write_profile(os.path.join(rd, "profile.csv"), A["prof"])
    S = surface_summary(A, d)
    # plate stress
    rows, ftot, nbeyond = plate_stress(atoms, d)
    rho_b = S["bulk_packing"] * G.RHO_S
    H, R = A["H"], A["r_base"]
    sig_ref = rho_b * G.G * H
    weight = A["mass"] * G.G
    with open(os.path.join(rd, "plate_stress.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["r_m", "sigma_Pa", "r_lo_m", "r_hi_m", "n_contacts", "force_N", "r_over_R", "sigma_over_rho_b_g_H"])
        for r in rows:
            w.writerow([f"{r['r']:.6e}", f"{r['sigma']:.6e}", f"{r['r_lo']:.6e}", f"{r['r_hi']:.6e}", r["n"],
                        f"{r['f']:.6e}", f"{r['r'] / R:.5f}", f"{r['sigma'] / sig_ref:.5f}"])
    a_plate = math.pi * R_PLATE ** 2
    a_dep = math.pi * R ** 2
    f_dep = sum(r["f"] for r in rows if r["r_hi"] <= R + 1e-12)
    stress = dict(
        annulus_width_m=d, centre="plate centre (x = y = 0)",
        total_wall_force_z_N=ftot, weight_on_plate_N=weight, force_over_weight=ftot / weight,
        area_mean_over_plate_Pa=ftot / a_plate, weight_over_plate_area_Pa=weight / a_plate,
        area_mean_over_deposit_Pa=f_dep / a_dep if a_dep else None,
        rho_b_kg_m3=rho_b, rho_b_g_H_Pa=sig_ref, cone_mean_rho_b_g_H_over_3_Pa=sig_ref / 3.0,
        area_mean_over_deposit_over_rho_b_g_H=(f_dep / a_dep / sig_ref) if a_dep else None,
        contacts=sum(r["n"] for r in rows), contacts_centred_beyond_edge=nbeyond,
        sigma_centre_annulus_Pa=rows[0]["sigma"],
        sigma_max_Pa=max(r["sigma"] for r in rows),
        r_of_sigma_max_m=max(rows, key=lambda r: r["sigma"])["r"],
        profile=[dict(r_over_R=r["r"] / R, sigma_over_rho_b_g_H=r["sigma"] / sig_ref, n=r["n"]) for r in rows],
        note="wall force on each grain at the final frame (store_force, instantaneous), by the grain centre's "
             "distance from the plate centre; the last annulus is cut at the plate edge")
    # stream
    st = stream_stats(rd, g, info["t_feed_end_s"])
    # frames at 0.14 s and 0.56 s
    frames = {}
    for t in (G.T_SNAP, 4 * G.T_SNAP):
        name = f"snap_t{t:g}.dump.gz"
        fr = frame(rd, name, d, t)
        if fr:
            frames[f"t{t:g}"] = fr[0]
            write_profile(os.path.join(rd, f"profile_t{t:g}.csv"), fr[1]["prof"])
    fe = frame(rd, "feed_end.dump.gz", d, info["t_feed_end_s"])
    if fe:
        frames["feed_end"] = fe[0]
    t = tim.get(run, {})
    if info["capped"]:
        stop = "cap reached (not at rest by the criterion)"
    elif info["final_vmax_on_plate_m_s"] is not None and info["final_vmax_on_plate_m_s"] < G.V_STOP:
        stop = "rest: max speed on the plate < %g m/s" % G.V_STOP
    else:
        stop = "rest: KE on the plate < %g m_plate g ztop" % G.KE_STOP
    on = A["on"]
    s = dict(run=run, insertion_seed=seed, d_mean_m=d, mass_rate_factor=rate, **S,
             mass_poured_kg=info["mass_inserted_kg"], grains_poured=info["grains_inserted"],
             mass_on_plate_over_poured=A["mass"] / info["mass_inserted_kg"],
             grains_in_final_dump=len(atoms), grains_lost_or_deleted=info["grains_inserted"] - len(atoms),
             final_max_speed_on_plate_m_s=max(a["v"] for a in on),
             max_grain_r_on_plate_m=max(math.hypot(a["x"], a["y"]) for a in on),
             plate_stress=stress, stream=st, frames=frames,
             t_pour_end_s=info["t_feed_end_s"], t_end_s=info["t_end_s"],
             rest_time_after_pour_s=(info["t_end_s"] - info["t_feed_end_s"]) if info["t_end_s"] else None,
             stop=stop, capped=info["capped"], final_vmax_on_plate_m_s=info["final_vmax_on_plate_m_s"],
             final_ke_on_plate_over_m_g_ztop=info["final_ke_rel"],
             grains_per_packet=info["grains_per_packet"], short_packets=info["short_packets"],
             final_step=step, steps=info["steps"], wall_time_s=float(t["wall_s"]) if t else None,
             liggghts_version=info["version"],
             geometry=dict(plate_diameter_m=G.D_PLATE, plate_top_z_m=0.0, scene_plate_top_z_m=G.Z_SHIFT,
                           exit_diameter_m=G.D_EXIT, exit_z_m=G.Z_EXIT, scene_exit_z_m=G.Z_EXIT + G.Z_SHIFT,
                           entry_speed_m_s=g["v_entry"], nominal_solid_fraction=g["phi_nom"],
                           mass_rate_kg_s=g["q"], pour_duration_s=g["t_feed"], packets=g["n_packets"],
                           packet_length_m=g["packet_length"], diameters_m=g["diams"], dt_s=g["dt"],
                           dt_over_rayleigh=g["dt"] / g["dt_rayleigh"]))
    f14 = frame(rd, f"snap_t{G.T_SNAP:g}.dump.gz", d, G.T_SNAP)
    return s, (run, A["prof"], A["fit"], d, rows, sig_ref, R, f14[1]["prof"] if f14 else None)


def mean_std(v):
    v = [x for x in v if x is not None]
    return dict(mean=statistics.mean(v) if v else None, std=statistics.stdev(v) if len(v) > 1 else None, n=len(v))


def svg(curves, path):
    """left: surface profiles z_s / 2 mm against r / 2 mm, final (solid) and at 0.14 s (dashed);
    right: sigma / (rho_b g H) against r / R (final frame)"""
    W, Hh = 1000, 420
    col = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"]
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{Hh}" font-family="sans-serif" font-size="12">',
           f'<rect width="{W}" height="{Hh}" fill="white"/>']
    # panel 1
    x0, y0, sx, sy = 50, 370, 25.0, 25.0
    X = lambda r: x0 + r * sx  # noqa: E731
    Y = lambda z: y0 - z * sy  # noqa: E731
    for k in range(0, 13, 2):
        out.append(f'<line x1="{X(0)}" y1="{Y(k)}" x2="{X(18)}" y2="{Y(k)}" stroke="#e0e0e0"/>'
                   f'<text x="{X(0) - 25}" y="{Y(k) + 4}">{k}</text>')
    for k in range(0, 19, 2):
        out.append(f'<line x1="{X(k)}" y1="{Y(0)}" x2="{X(k)}" y2="{Y(12)}" stroke="#e0e0e0"/>'
                   f'<text x="{X(k) - 6}" y="{Y(0) + 16}">{k}</text>')
    out.append(f'<line x1="{X(0)}" y1="{Y(0) + 2}" x2="{X(17.5)}" y2="{Y(0) + 2}" stroke="black" stroke-width="3"/>')
    for n, (run, prof, fit, d, rows, sref, R, p14) in enumerate(curves):
        c = col[n % len(col)]
        dd = 2e-3  # plot in units of the production d (2 mm) for every run
        pts = " ".join(f"{X(p['r'] / dd):.1f},{Y(p['z'] / dd):.1f}" for p in prof if p)
        out.append(f'<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="1.5"/>')
        if p14:
            pts = " ".join(f"{X(p['r'] / dd):.1f},{Y(p['z'] / dd):.1f}" for p in p14 if p)
            out.append(f'<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="1" stroke-dasharray="5,3"/>')
        if "slope" in fit:
            r0, r1 = fit["r_range_m"]
            a, b = fit["intercept_m"], fit["slope"]
            out.append(f'<line x1="{X(r0 / dd):.1f}" y1="{Y((a + b * r0) / dd):.1f}" x2="{X(r1 / dd):.1f}" '
                       f'y2="{Y((a + b * r1) / dd):.1f}" stroke="{c}" stroke-width="5" opacity="0.35"/>')
        out.append(f'<text x="{X(13)}" y="{30 + 16 * n}" fill="{c}">{run}</text>')
    out.append(f'<text x="{x0}" y="{Hh - 8}">z_s / 2 mm against r / 2 mm (plate radius 17.5, black bar); '
               'solid: at rest, dashed: t = 0.14 s</text>')
    # panel 2
    x0, y0, sx, sy = 560, 370, 400.0, 220.0
    for k in range(0, 16, 3):
        v = k / 10
        out.append(f'<line x1="{x0}" y1="{y0 - v * sy}" x2="{x0 + 1.0 * sx}" y2="{y0 - v * sy}" stroke="#e0e0e0"/>'
                   f'<text x="{x0 - 28}" y="{y0 - v * sy + 4}">{v:.1f}</text>')
        if v <= 1.0:
            out.append(f'<line x1="{x0 + v * sx}" y1="{y0}" x2="{x0 + v * sx}" y2="{y0 - 1.5 * sy}" stroke="#e0e0e0"/>'
                       f'<text x="{x0 + v * sx - 8}" y="{y0 + 16}">{v:.1f}</text>')
    out.append(f'<line x1="{x0}" y1="{y0 - sy / 3:.1f}" x2="{x0 + sx}" y2="{y0 - sy / 3:.1f}" stroke="black" '
               'stroke-dasharray="4,4"/>')
    for n, (run, prof, fit, d, rows, sref, R, p14) in enumerate(curves):
        c = col[n % len(col)]
        pts = " ".join(f"{x0 + min(r['r'] / R, 1.05) * sx:.1f},{y0 - min(r['sigma'] / sref, 1.6) * sy:.1f}" for r in rows)
        out.append(f'<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="1.5"/>')
    out.append(f'<text x="{x0}" y="{Hh - 8}">sigma_zz / (rho_b g H) on the plate against r / R; dashed: 1/3 (cone mean)</text>')
    out.append('</svg>')
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def main():
    tim = timings()
    runs = [tag for tag, _, _, _ in G.RUNS if os.path.exists(os.path.join(RES, f"pour3d_{tag}", "final.dump.gz"))]
    per, curves = {}, []
    for run in runs:
        s, cur = reduce_run(run, tim)
        per[run] = s
        curves.append(cur)
        st, ps = s["stream"], s["plate_stress"]
        fa = s["angle_deg"]
        print(f"{run}: angle " + (f"{fa:.2f}" if fa is not None else "n/a") + " deg (quadrants "
              + " ".join(f"{a:.2f}" if a is not None else "n/a" for a in s["quadrant_angles_deg"])
              + f"), H {s['pile_height_H_m'] * 1e3:.2f} mm, R {s['base_radius_m'] * 1e3:.1f} mm, atan(H/R) "
              f"{s['angle_from_H_over_R_deg']:.2f}, on plate {s['mass_on_plate_kg'] * 1e3:.2f} / "
              f"{s['mass_poured_kg'] * 1e3:.2f} g ({s['mass_on_plate_over_poured']:.3f}), phi {s['bulk_packing']:.3f}, "
              f"shape {s['shape']['label']} (V/cone {s['shape']['volume_over_cone_piR2H_over_3']:.2f}), "
              f"rest {s['rest_time_after_pour_s']:.3f} s after the pour ({s['stop']}), wall {s['wall_time_s']} s; "
              f"stream: phi {st['below_exit']['solid_fraction']:.3f} at {st['below_exit']['speed_m_s']:.3f} m/s "
              f"below the exit, mid {st['mid_drop']['solid_fraction']:.3f} at {st['mid_drop']['speed_m_s']:.3f}, "
              f"impact {st['impact']['speed_m_s']:.3f} m/s; plate force / weight {ps['force_over_weight']:.4f}, "
              f"short packets {s['short_packets']}")
    prod = [r for r in G.PRODUCTION if r in per]
    summ = {}
    if prod:
        keys = ("angle_deg", "pile_height_H_m", "base_radius_m", "angle_from_H_over_R_deg", "mass_on_plate_kg",
                "mass_on_plate_over_poured", "bulk_packing", "axis_offset_m", "rest_time_after_pour_s",
                "wall_time_s", "mass_poured_kg")
        summ = {k: mean_std([per[r][k] for r in prod]) for k in keys}
        summ["runs"] = prod
        summ["quadrant_angles_deg"] = mean_std([a for r in prod for a in per[r]["quadrant_angles_deg"]])
        summ["shape_labels"] = [per[r]["shape"]["label"] for r in prod]
        summ["volume_over_cone"] = mean_std([per[r]["shape"]["volume_over_cone_piR2H_over_3"] for r in prod])
        summ["flank_rms_residual_over_d"] = mean_std([per[r]["shape"]["flank_rms_residual_over_d"] for r in prod])
        for lay in ("below_exit", "mid_drop"):
            for k in ("solid_fraction", "speed_m_s", "mass_flux_kg_s", "rms_radius_m"):
                summ[f"stream_{lay}_{k}"] = mean_std([per[r]["stream"][lay][k] for r in prod])
        summ["stream_impact_speed_m_s"] = mean_std([per[r]["stream"]["impact"]["speed_m_s"] for r in prod])
        summ["stream_mass_rate_inserted_kg_s"] = mean_std([per[r]["stream"]["mass_rate_inserted_kg_s"] for r in prod])
        for k in ("force_over_weight", "rho_b_g_H_Pa", "cone_mean_rho_b_g_H_over_3_Pa", "area_mean_over_deposit_Pa",
                  "area_mean_over_deposit_over_rho_b_g_H", "sigma_centre_annulus_Pa", "sigma_max_Pa"):
            summ[f"plate_stress_{k}"] = mean_std([per[r]["plate_stress"][k] for r in prod])
        K = len(per[prod[0]]["plate_stress"]["profile"])
        summ["plate_stress_profile_normalised"] = [
            dict(r_over_R=mean_std([per[r]["plate_stress"]["profile"][k]["r_over_R"] for r in prod])["mean"],
                 sigma_over_rho_b_g_H=mean_std([per[r]["plate_stress"]["profile"][k]["sigma_over_rho_b_g_H"]
                                                for r in prod]))
            for k in range(K)]
        for fk in ("t0.14", "t0.56"):
            fr = [per[r]["frames"].get(fk) for r in prod]
            if all(fr):
                summ[f"frame_{fk}"] = {k: mean_std([f[k] for f in fr]) for k in
                                       ("angle_deg", "pile_height_H_m", "base_radius_m", "mass_on_plate_kg",
                                        "angle_from_H_over_R_deg", "bulk_packing")}
        summ["std_note"] = "sample standard deviation (n - 1) over the seeds"
    g2 = G.geometry(2.0e-3)
    stream_for_sph = dict(
        exit_centre_scene_m=[0.0, 0.0, G.Z_EXIT + G.Z_SHIFT], exit_centre_deck_m=[0.0, 0.0, G.Z_EXIT],
        exit_diameter_m=G.D_EXIT, entry_speed_m_s=g2["v_entry"], solid_fraction_at_entry=g2["phi_nom"],
        mass_rate_kg_s=G.Q, pour_start_s=0.0, pour_stop_s=G.T_FEED, mass_kg=G.Q * G.T_FEED,
        plate_top_scene_m=G.Z_SHIFT, plate_diameter_m=G.D_PLATE,
        measured=({k: summ[k] for k in summ if k.startswith("stream_")} if summ else None),
        note="entry speed and solid fraction at the exit face (rho_s phi v A = mass rate); measured: the layer "
             "0-3 mm below the exit (speed there includes 1.5 mm of free fall), mid-drop layer, impact at the "
             "plate (first grains)")
    out = dict(
        description="DEM poured pile of the dem-data material in the geometry of examples/pile.toml (Yuu & "
                    "Umekage, Figs. 5-6), plate top at z = 0 in the deck (70 mm in the scene); "
                    "dem-data/pour3d/README.md. SI units.",
        material=dict(E_Pa=G.E_YOUNG, nu=G.NU, restitution=G.REST, sliding_friction=G.MU,
                      rolling_friction_epsd2=G.MU_R, rho_s_kg_m3=G.RHO_S, diameter_ratio=list(G.DIAM_RATIO),
                      pair_style="gran model hertz tangential history rolling_friction epsd2", gravity_m_s2=G.G),
        stream_for_sph=stream_for_sph,
        rest_criterion=dict(vmax_on_plate_m_s=G.V_STOP, or_ke_on_plate_over_m_g_ztop=G.KE_STOP,
                            checked_after_pour_s=G.T_REST_MIN, cap_after_pour_s=G.T_REST_MAX),
        profile_method="as dem-data/heap3d: cells of d x d over the plate, top z + r of the highest grain in each; "
                       "annuli of width d around the mass centroid; fit 0.2-0.8 H; base radius: z_s >= 0.5 d, at "
                       "most the plate radius",
        reference=HEAP3D_REF,
        summary=summ, runs=per)
    with open(os.path.join(RES, "pour3d_summary.json"), "w") as f:
        json.dump(out, f, indent=1)
    svg(curves, os.path.join(RES, "pour3d.svg"))
    if summ and summ["angle_deg"]["mean"] is not None:
        a = summ["angle_deg"]
        print(f"summary {prod}: angle {a['mean']:.2f} +- {a['std'] or float('nan'):.2f} deg")


if __name__ == "__main__":
    main()
