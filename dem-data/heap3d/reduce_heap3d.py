#!/usr/bin/env python3
"""Reduce the 3D heap runs of dem-data/heap3d: radial surface profiles, angles of repose, summary.

For every results/heap3d_<run>/ that has final.dump.gz (see run_heap3d.sh):
  - grains on the disc: all grains with z > 0 (centre above the disc top face z = 0);
    grains that flowed off and are still falling (z < 0) are left out;
  - surface z_s(x, y): the square [-R, R]^2 around the disc centre is cut into cells of
    d x d; only the cells whose centre lies on the disc (r < R) are kept; in each the top
    (z + r) of the highest grain whose centre lies in it (0 for an empty cell);
  - heap axis: the mass centroid (x, y) of the grains on the disc; radial profile: mean z_s
    over the cells whose centres lie in annuli [k d, (k + 1) d) around the axis, out to the
    disc radius; r of an annulus = mean distance of its cell centres from the axis.
    Written as profile.csv (r_m, z_surface_m, cells, r_lo_m, r_hi_m, z_max_m);
  - H = max of the radial profile; flank = annuli outside the crest annulus with
    0.2 H <= z_s <= 0.8 H; least-squares line z_s(r); angle = atan(|slope|).  The same fit
    on the profile of each azimuthal quadrant (sectors of 90 deg around the axis from +x,
    counter-clockwise; window from the full profile's H) and for other fit windows;
  - base radius: outer edge of the outermost annulus with z_s >= 0.5 d; mass on the disc;
    bulk packing = mass / (rho_s * volume under z_s).
A fit with fewer than MIN_FIT annuli in its window is flagged (angle null, reason given).
The runs form one series per disc diameter (gen_heap3d.SERIES: 60 d, runs s1-s3; 40 d, runs
d40_s1-s3); each series has its own summary (mean and sample std over its seeds) and figure.
Writes results/heap3d_summary.json ("summary": the 60 d series, "summary_d40": the 40 d one),
results/profiles.svg/.png (60 d) and results/profiles_d40.svg/.png (40 d) (standard library
only: no numpy or matplotlib on this machine).  Usage: python3 reduce_heap3d.py [--test]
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
import gen_heap3d as G  # noqa: E402  (parameters: one source of truth; --test is read there)

RES = os.path.join(HERE, "test", "results") if G.TEST else os.path.join(HERE, "results")
FIT_LO, FIT_HI = 0.2, 0.8
WINDOWS = ((0.1, 0.9), (0.3, 0.7), (0.2, 0.6), (0.4, 0.8))
MIN_FIT = 5  # fewer annuli than this in a fit window: no angle reported
SLAB_REF = "dem-data/heap (quasi-2D released block): 26.2 +- 0.8 deg"
SLAB_ANGLE_DEG = 26.2  # the slab's angle, for the cone-volume comparison in the summaries


def read_dump(path):
    with gzip.open(path, "rt") as f:
        lines = f.read().split("\n")
    step = int(lines[1])
    n = int(lines[3])
    cols = lines[8].split()[2:]
    idx = {c: k for k, c in enumerate(cols)}
    atoms = []
    for ln in lines[9:9 + n]:
        v = ln.split()
        atoms.append(dict(r=float(v[idx["radius"]]), m=float(v[idx["mass"]]), x=float(v[idx["x"]]),
                          y=float(v[idx["y"]]), z=float(v[idx["z"]]),
                          v=math.sqrt(sum(float(v[idx[c]]) ** 2 for c in ("vx", "vy", "vz")))))
    return step, atoms


def surface(atoms, d, R):
    """cells of d x d over [-R, R]^2, kept if their centre is on the disc; returns
    {(i, j): (xc, yc, z_top)}"""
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
    """mean z_s over annuli of width d around axis (optionally only the cells of one 90-deg
    sector); list of dicts per annulus k = 0..K-1 (None for an empty annulus)"""
    K = int(round(R / d))
    acc = [[0.0, 0.0, 0, 0.0] for _ in range(K)]  # sum r, sum z, cells, max z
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
    else:
        out["angle_deg_unreliable"] = math.degrees(math.atan(abs(b)))
    return out


def analyse(atoms, g):
    """the whole reduction of one frame"""
    d, R = g["d"], g["R_disc"]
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
        qp = radial(top, d, R, axis, sector=q)
        qf = flank_fit(qp, H, kc)
        qf["sector_deg"] = [90 * q, 90 * (q + 1)]
        quads.append((qp, qf))
    windows = {}
    for lo, hi in WINDOWS:
        f = flank_fit(prof, H, kc, lo, hi)
        windows[f"{lo:g}-{hi:g}H"] = dict(angle_deg=f.get("angle_deg"), n_annuli=f["n_annuli"],
                                           **({"note": f["note"]} if "note" in f else {}))
    occupied = [p for p in valid if p["z"] >= 0.5 * d]
    r_base = max(p["r_hi"] for p in occupied) if occupied else 0.0
    vol = sum(c[2] for c in top.values()) * d * d
    return dict(on=on, mass=mass, axis=axis, top=top, prof=prof, H=H, kc=kc, fit=fit, quads=quads,
                windows=windows, r_base=r_base, vol=vol)


def log_info(run_dir):
    with gzip.open(os.path.join(run_dir, "log.liggghts.gz"), "rt") as f:
        txt = f.read()
    ver = next((ln for ln in txt.split("\n") if ln.startswith("LIGGGHTS (")), "")
    m = re.search(r"^SETTLED t = (\S+) s natoms (\S+) ztop (\S+) vmax (\S+) ke/\(m g ztop\) (\S+)", txt, re.M)
    e = re.search(r"^END t = (\S+) s \(released at (\S+) s\) natoms (\S+) vmax_on_plate (\S+) "
                  r"ke_on_plate/\(m g ztop\) (\S+)", txt, re.M)
    steps = sum(int(s) for s in re.findall(r"for (\d+) steps", txt))
    capped = bool(re.search(r"^CAP REACHED", txt, re.M))
    return dict(version=ver, steps=steps, capped=capped,
                t_settled_s=float(m.group(1)) if m else None,
                settle_vmax_m_s=float(m.group(4)) if m else None,
                settle_ke_rel=float(m.group(5)) if m else None,
                t_end_s=float(e.group(1)) if e else None,
                t_release_s=float(e.group(2)) if e else None,
                final_vmax_on_plate_m_s=float(e.group(4)) if e else None,
                final_ke_rel=float(e.group(5)) if e else None)


def timings():
    out = {}
    p = os.path.join(RES, "timings.tsv")
    if os.path.exists(p):
        with open(p) as f:
            for row in csv.DictReader(f, delimiter="\t"):
                out[row["run"]] = row
    return out


def deck_params(run):
    for tag, d, seed, disc in G.RUNS:
        if tag == run:
            return d, seed, disc
    raise KeyError(run)


def series_suffix(disc):
    """suffix of a series' summary key and figure names: "" for the 60 d disc (summary,
    profiles.svg), "_d40" for the 40 d one (summary_d40, profiles_d40.svg)"""
    return "" if disc == G.DISC_D_D else f"_d{disc:g}"


def column_stats(rd, g, info):
    """settled column before release (column.dump.gz is shipped for s1 only, size budget;
    column_stats.json caches these figures, written while the dump was there)"""
    cpath, cjson = os.path.join(rd, "column.dump.gz"), os.path.join(rd, "column_stats.json")
    if os.path.exists(cpath):
        _, col = read_dump(cpath)
        top = surface(col, g["d"], g["R_disc"])
        mid = [c[2] for c in top.values() if math.hypot(c[0], c[1]) <= 0.8 * g["R_col"]]
        hc = sum(mid) / len(mid)
        cmass = sum(a["m"] for a in col)
        stats = dict(grains=len(col), mass_kg=cmass, height_m=hc, height_over_d=hc / g["d"],
                     height_note="mean z_s over the cells with centres at r <= 0.8 R_col",
                     solid_fraction=cmass / (G.RHO_S * math.pi * g["R_col"] ** 2 * hc),
                     max_r_plus_radius_m=max(math.hypot(a["x"], a["y"]) + a["r"] for a in col),
                     t_settled_s=info["t_settled_s"], settle_vmax_m_s=info["settle_vmax_m_s"],
                     settle_ke_over_m_g_ztop=info["settle_ke_rel"])
        with open(cjson, "w") as f:
            json.dump(stats, f, indent=1)
        return stats
    with open(cjson) as f:
        return json.load(f)


def fit_brief(f):
    keys = ("angle_deg", "angle_deg_unreliable", "angle_stderr_deg", "n_annuli", "slope", "intercept_m",
            "r_range_m", "rms_residual_m", "note", "sector_deg", "window")
    return {k: f[k] for k in keys if k in f}


def reduce_run(run, tim):
    rd = os.path.join(RES, f"heap3d_{run}")
    d, seed, disc = deck_params(run)
    g = G.geometry(d, disc)
    step, atoms = read_dump(os.path.join(rd, "final.dump.gz"))
    A = analyse(atoms, g)
    with open(os.path.join(rd, "profile.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["r_m", "z_surface_m", "cells", "r_lo_m", "r_hi_m", "z_max_m"])
        for p in A["prof"]:
            if p:
                w.writerow([f"{p['r']:.6e}", f"{p['z']:.6e}", p["cells"], f"{p['r_lo']:.6e}",
                            f"{p['r_hi']:.6e}", f"{p['zmax']:.6e}"])
    info = log_info(rd)
    col = column_stats(rd, g, info)
    t = tim.get(run, {})
    fit = A["fit"]
    qang = [qf.get("angle_deg") for _, qf in A["quads"]]
    qok = [a for a in qang if a is not None]
    # drift check: the same reduction on the frame 1.0 s after release, if written
    snap = None
    sp = os.path.join(rd, "heap_t1.dump.gz")
    if os.path.exists(sp):
        sstep, satoms = read_dump(sp)
        S = analyse(satoms, g)
        snap = dict(step=sstep, time_after_release_s=G.T_SNAP * g["tscale"], grains_on_disc=len(S["on"]),
                    heap_height_H_m=S["H"], angle_deg=S["fit"].get("angle_deg"),
                    quadrant_angles_deg=[qf.get("angle_deg") for _, qf in S["quads"]],
                    base_radius_m=S["r_base"])
    if info["capped"]:
        stop = "cap reached (not at rest by the criterion)"
    elif info["final_vmax_on_plate_m_s"] is not None and info["final_vmax_on_plate_m_s"] < G.V_STOP:
        stop = "rest: max speed on the disc < %g m/s" % G.V_STOP
    else:
        stop = "rest: KE on the disc < %g m_disc g ztop" % G.KE_STOP
    on = A["on"]
    ang = fit.get("angle_deg")
    s = dict(
        run=run, insertion_seed=seed, d_mean_m=d, disc_diameter_m=2 * g["R_disc"], disc_diameter_over_d=disc,
        angle_deg=ang, fit=fit_brief(fit),
        quadrant_angles_deg=qang,
        quadrant_angle_mean_deg=statistics.mean(qok) if qok else None,
        quadrant_angle_std_deg=statistics.stdev(qok) if len(qok) > 1 else None,
        quadrant_angle_range_deg=(max(qok) - min(qok)) if qok else None,
        quadrant_fits=[fit_brief(qf) for _, qf in A["quads"]],
        quadrant_note="sectors of 90 deg around the heap axis, counter-clockwise from +x; each its own "
                      "radial profile; fit window 0.2-0.8 H with the H of the full profile",
        fit_window_sensitivity_deg=A["windows"],
        angle_from_height_over_base_radius_deg=math.degrees(math.atan(A["H"] / A["r_base"])) if A["r_base"] else None,
        heap_height_H_m=A["H"], heap_height_H_over_d=A["H"] / d,
        crest_annulus=[A["prof"][A["kc"]]["r_lo"], A["prof"][A["kc"]]["r_hi"]],
        base_radius_m=A["r_base"], base_radius_over_d=A["r_base"] / d,
        base_radius_note="outer edge of the outermost annulus (around the axis) with z_s >= 0.5 d; the disc radius is %g m"
                         % g["R_disc"],
        axis_xy_m=list(A["axis"]), axis_offset_m=math.hypot(*A["axis"]),
        axis_note="mass centroid (x, y) of the grains on the disc; offset = its distance from the disc centre",
        grains_on_disc=len(on), mass_on_disc_kg=A["mass"],
        mass_on_disc_fraction=A["mass"] / col["mass_kg"],
        grains_in_final_dump=len(atoms), grains_inserted=col["grains"], mass_poured_kg=col["mass_kg"],
        volume_under_surface_m3=A["vol"], bulk_packing=A["mass"] / (G.RHO_S * A["vol"]),
        max_grain_r_from_disc_centre_m=max(math.hypot(a["x"], a["y"]) for a in on),
        final_max_speed_on_disc_m_s=max(a["v"] for a in on),
        column_settled=col,
        t_release_s=info["t_release_s"], t_end_s=info["t_end_s"],
        time_after_release_s=(info["t_end_s"] - info["t_release_s"]) if info["t_end_s"] else None,
        stop=stop, capped=info["capped"], snapshot_1s_after_release=snap,
        final_vmax_on_disc_m_s=info["final_vmax_on_plate_m_s"],
        final_ke_on_disc_over_m_g_ztop=info["final_ke_rel"],
        final_step=step, steps=info["steps"], wall_time_s=float(t["wall_s"]) if t else None,
        liggghts_version=info["version"],
        geometry=dict(disc_radius_m=g["R_disc"], column_inner_radius_m=g["R_col"],
                      target_column_height_m=g["HC"], insertion_region=dict(radius_m=g["R_ins"],
                      z_m=[g["rmax"], g["z_ins_top"]], solid_fraction=G.PHI_INS),
                      domain_xy_m=[-G.XY_HALF_D * d, G.XY_HALF_D * d],
                      diameters_m=g["diams"], dt_s=g["dt"], rayleigh_time_smallest_s=g["dt_rayleigh"],
                      dt_over_rayleigh=g["dt"] / g["dt_rayleigh"]),
    )
    return s, (run, A["prof"], fit, d)


def svg(curves, path, Rd):
    """radial profiles (the runs of one series overlaid) with the fitted flank lines, in units
    of d; Rd = disc radius in d."""
    sx = sy = 20.0
    w, h = max(int((Rd + 6) * sx), 720), int(24 * sy)  # >= 720 px: room for the caption line
    X = lambda r: (r + 3) * sx  # noqa: E731
    Y = lambda z: h - (z + 3) * sy  # noqa: E731
    col = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"]
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">',
           f'<rect width="{w}" height="{h}" fill="white"/>']
    for k in range(0, 21, 5):
        out.append(f'<line x1="{X(0)}" y1="{Y(k)}" x2="{X(Rd)}" y2="{Y(k)}" stroke="#e0e0e0"/>'
                   f'<text x="{X(0) - 25}" y="{Y(k) + 4}">{k}</text>')
    for k in range(0, int(Rd) + 1, 5):
        out.append(f'<line x1="{X(k)}" y1="{Y(0)}" x2="{X(k)}" y2="{Y(20)}" stroke="#e0e0e0"/>'
                   f'<text x="{X(k) - 6}" y="{Y(0) + 18}">{k}</text>')
    out.append(f'<line x1="{X(0)}" y1="{Y(0) + 2}" x2="{X(Rd)}" y2="{Y(0) + 2}" stroke="black" stroke-width="3"/>')
    for n, (run, prof, fit, d) in enumerate(curves):
        c = col[n % len(col)]
        pts = " ".join(f"{X(p['r'] / d):.1f},{Y(p['z'] / d):.1f}" for p in prof if p)
        out.append(f'<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="1.5"/>')
        if "slope" in fit:
            r0, r1 = fit["r_range_m"]
            a, b = fit["intercept_m"], fit["slope"]
            out.append(f'<line x1="{X(r0 / d):.1f}" y1="{Y((a + b * r0) / d):.1f}" x2="{X(r1 / d):.1f}" '
                       f'y2="{Y((a + b * r1) / d):.1f}" stroke="{c}" stroke-width="5" opacity="0.35"/>')
        ang = fit.get("angle_deg")
        out.append(f'<text x="{X(Rd) - 150}" y="{20 + 16 * n}" fill="{c}">{run}: '
                   + (f"{ang:.1f} deg" if ang is not None else "no fit") + '</text>')
    out.append(f'<text x="{X(0)}" y="{h - 8}">r/d from the heap axis (disc radius {Rd:g} d, black bar); '
               'z_s/d (annulus means); thick lines: 20-80 % H fits</text></svg>')
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def png(curves, path, Rd):
    """the same figure as a plain-stdlib PNG (no text: colours and axes as in profiles.svg;
    grid lines every 5 d; the disc is the black bar at z = 0)."""
    import struct
    import zlib
    sc = 20
    w, h = int((Rd + 4) * sc), int(22 * sc)
    img = [[(255, 255, 255)] * w for _ in range(h)]
    X = lambda r: int(round((r + 2) * sc))  # noqa: E731
    Y = lambda z: int(round(h - 1 - (z + 2) * sc))  # noqa: E731

    def put(px, py, c, r=0):
        for dx in range(-r, r + 1):
            for dy in range(-r, r + 1):
                if 0 <= px + dx < w and 0 <= py + dy < h:
                    img[py + dy][px + dx] = c

    def line(x0, y0, x1, y1, c, r=0):
        n = max(abs(x1 - x0), abs(y1 - y0), 1)
        for k in range(n + 1):
            put(int(round(x0 + (x1 - x0) * k / n)), int(round(y0 + (y1 - y0) * k / n)), c, r)

    grey = (225, 225, 225)
    for k in range(0, 21, 5):
        line(X(0), Y(k), X(Rd), Y(k), grey)
    for k in range(0, int(Rd) + 1, 5):
        line(X(k), Y(0), X(k), Y(20), grey)
    line(X(0), Y(0) + 2, X(Rd), Y(0) + 2, (0, 0, 0), 1)
    col = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189), (255, 127, 14)]
    for n, (run, prof, fit, d) in enumerate(curves):
        if "slope" not in fit:
            continue
        c = col[n % len(col)]
        light = tuple(int(v + (255 - v) * 0.55) for v in c)
        r0, r1 = fit["r_range_m"]
        a, b = fit["intercept_m"], fit["slope"]
        line(X(r0 / d), Y((a + b * r0) / d), X(r1 / d), Y((a + b * r1) / d), light, 2)
    for n, (run, prof, fit, d) in enumerate(curves):
        c = col[n % len(col)]
        pts = [p for p in prof if p]
        for p, q in zip(pts[:-1], pts[1:]):
            line(X(p["r"] / d), Y(p["z"] / d), X(q["r"] / d), Y(q["z"] / d), c, 0)
    raw = b"".join(b"\x00" + bytes(v for px in row for v in px) for row in img)

    def chunk(t, data):
        return struct.pack(">I", len(data)) + t + data + struct.pack(">I", zlib.crc32(t + data) & 0xffffffff)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def series_summary(runs, per, disc):
    """mean and sample std over the seeds of one series, and the volume comparison"""
    ok = [r for r in runs if per[r]["angle_deg"] is not None]
    if not ok:
        return {}
    angs = [per[r]["angle_deg"] for r in ok]
    qa = [a for r in runs for a in per[r]["quadrant_angles_deg"] if a is not None]
    qr = [per[r]["quadrant_angle_range_deg"] for r in runs if per[r]["quadrant_angle_range_deg"] is not None]

    def ms(key):
        v = [per[r][key] for r in runs if per[r][key] is not None]
        return (statistics.mean(v) if v else None), (statistics.stdev(v) if len(v) > 1 else None)

    d = per[runs[0]]["d_mean_m"]
    R = per[runs[0]]["geometry"]["disc_radius_m"]
    R_col = per[runs[0]]["geometry"]["column_inner_radius_m"]
    v_col = statistics.mean(math.pi * R_col ** 2 * per[r]["column_settled"]["height_m"] for r in runs)
    mean_ang = statistics.mean(angs)
    cone = lambda th: math.pi * R ** 3 * math.tan(math.radians(th)) / 3.0  # noqa: E731
    summ = dict(
        runs=runs, runs_with_angle=ok, d_mean_m=d, disc_diameter_m=2 * R, disc_diameter_over_d=disc,
        angle_of_repose_deg_mean_over_seeds=mean_ang,
        angle_of_repose_deg_std_over_seeds=statistics.stdev(angs) if len(angs) > 1 else None,
        angle_of_repose_deg_mean_over_quadrants=statistics.mean(qa) if qa else None,
        angle_of_repose_deg_std_over_quadrants=statistics.stdev(qa) if len(qa) > 1 else None,
        n_quadrant_fits=len(qa),
        n_seeds=len(ok), std_note="sample standard deviation (n - 1)",
        heap_height_mean_m=statistics.mean(per[r]["heap_height_H_m"] for r in runs),
        base_radius_mean_m=statistics.mean(per[r]["base_radius_m"] for r in runs),
        axis_offset_max_m=max(per[r]["axis_offset_m"] for r in runs),
        mass_on_disc_mean_kg=statistics.mean(per[r]["mass_on_disc_kg"] for r in runs),
        mass_on_disc_fraction_mean=statistics.mean(per[r]["mass_on_disc_fraction"] for r in runs),
        bulk_packing_mean=statistics.mean(per[r]["bulk_packing"] for r in runs),
        any_run_capped=any(per[r]["capped"] for r in runs),
        reference_quasi_2d=SLAB_REF,
    )
    for key in ("heap_height_H_m", "base_radius_m", "mass_on_disc_kg", "mass_on_disc_fraction",
                "time_after_release_s", "wall_time_s"):
        summ[f"{key}_mean_std"] = list(ms(key))
    summ["quadrant_angle_range_deg_min_max"] = [min(qr), max(qr)] if qr else None
    summ["volume_comparison"] = dict(
        settled_column_bulk_volume_m3=v_col,
        cone_on_disc_at_slab_angle_m3=cone(SLAB_ANGLE_DEG),
        column_over_cone_at_slab_angle=v_col / cone(SLAB_ANGLE_DEG),
        cone_on_disc_at_mean_angle_m3=cone(mean_ang),
        volume_under_surface_mean_m3=statistics.mean(per[r]["volume_under_surface_m3"] for r in runs),
        note="settled column: pi R_col^2 h_c (bulk, mean over the seeds); cone: pi R_disc^3 tan(angle) / 3, "
             "the largest heap of that angle the disc can carry; slab angle %g deg" % SLAB_ANGLE_DEG)
    missing = [r for r in runs if per[r]["angle_deg"] is None]
    if missing:
        summ["runs_without_angle"] = {r: per[r]["fit"].get("note") for r in missing}
    return summ


def main():
    tim = timings()
    runs = [tag for tag, _, _, _ in G.RUNS if os.path.exists(os.path.join(RES, f"heap3d_{tag}", "final.dump.gz"))]
    per, curves = {}, {}
    for run in runs:
        s, cur = reduce_run(run, tim)
        per[run] = s
        curves[run] = cur
        fa = s["angle_deg"]
        print(f"{run}: angle " + (f"{fa:.2f}" if fa is not None else "n/a") + " deg (quadrants "
              + " ".join(f"{a:.2f}" if a is not None else "n/a" for a in s["quadrant_angles_deg"])
              + "; windows " + " ".join(f"{k} {v['angle_deg']:.2f}" if v["angle_deg"] is not None else f"{k} n/a"
                                         for k, v in s["fit_window_sensitivity_deg"].items())
              + f"), H {s['heap_height_H_m'] * 1e3:.2f} mm, R_base {s['base_radius_m'] * 1e3:.0f} mm, "
              f"axis offset {s['axis_offset_m'] * 1e3:.2f} mm, phi {s['bulk_packing']:.3f}, "
              f"{s['grains_on_disc']} grains ({s['mass_on_disc_fraction']:.3f} of the mass), {s['stop']} "
              f"at {s['time_after_release_s']} s, wall {s['wall_time_s']} s")
    discs = []  # the series, in the order of G.RUNS
    for _, _, _, disc in G.RUNS:
        if disc not in discs:
            discs.append(disc)
    summaries, series = {}, []
    for disc in discs:
        sruns = [r for r in runs if deck_params(r)[2] == disc]
        if not sruns:
            continue
        suf = series_suffix(disc)
        summaries["summary" + suf] = series_summary(sruns, per, disc)
        series.append(dict(disc_diameter_over_d=disc, runs=sruns, summary_key="summary" + suf,
                           figures=[f"profiles{suf}.svg", f"profiles{suf}.png"]))
        sc = [curves[r] for r in sruns]
        Rd = per[sruns[0]]["disc_diameter_over_d"] / 2
        svg(sc, os.path.join(RES, f"profiles{suf}.svg"), Rd)
        png(sc, os.path.join(RES, f"profiles{suf}.png"), Rd)
    out = dict(
        description="DEM angle of repose of the dem-data material, released column (lifted cylinder) on a finite "
                    "disc (dem-data/heap3d/README.md); one series per disc diameter, everything else identical. "
                    "SI units.",
        material=dict(E_Pa=G.E_YOUNG, nu=G.NU, restitution=G.REST, sliding_friction=G.MU,
                      rolling_friction_epsd2=G.MU_R, rho_s_kg_m3=G.RHO_S, diameter_ratio=list(G.DIAM_RATIO),
                      pair_style="gran model hertz tangential history rolling_friction epsd2",
                      gravity_m_s2=G.G,
                      stiffness_number_E_over_rho_g_d_at_2mm=G.E_YOUNG / (G.RHO_S * G.G * 2e-3)),
        walls=dict(disc="fix mesh/surface (ASCII STL, flat, z = 0, circle of radius %s d, %g-d rings of triangles) + "
                        "fix wall/gran model hertz tangential history rolling_friction epsd2; same material as the "
                        "grains (type 1: E, nu, e 0.9, mu 0.4, mu_r 0.12); geometrically smooth"
                        % (" or ".join(f"{x / 2:g}" for x in discs), G.DISC_DR_D),
                   column="fix wall/gran (same model and material) primitive type 1 zcylinder, radius %g d, axis z "
                          "through the disc centre; removed (unfix) at release" % G.R_COL_D,
                   off_disc="grains with z < %g d are deleted (delete_atoms region) every %g s (at d = 2 mm)"
                            % (G.Z_DELETE_D, G.T_CHUNK)),
        rest_criterion=dict(vmax_on_disc_m_s=G.V_STOP, or_ke_on_disc_over_m_g_ztop=G.KE_STOP,
                            checked_after_release_s=G.T_REL_MIN, cap_after_release_s=G.T_REL_MAX,
                            note="times scale with sqrt(d / 2 mm); KE is translational"),
        profile_method="cells of d x d over the disc; top z + r of the highest grain centred in each cell (0 if "
                       "empty); radial profile = mean z_s over annuli of width d around the mass centroid of the "
                       "grains on the disc; fit over the annuli outside the crest with 0.2 H <= z_s <= 0.8 H; "
                       "angle = atan(|slope|); fewer than %d annuli in a window: no angle" % MIN_FIT,
        series=series, **summaries, runs=per)
    with open(os.path.join(RES, "heap3d_summary.json"), "w") as f:
        json.dump(out, f, indent=1)
    for key, summ in summaries.items():
        if summ.get("angle_of_repose_deg_mean_over_seeds") is not None:
            print(f"{key} (disc {summ['disc_diameter_over_d']:g} d): angle of repose "
                  f"{summ['angle_of_repose_deg_mean_over_seeds']:.2f} +- "
                  f"{summ['angle_of_repose_deg_std_over_seeds'] or float('nan'):.2f} deg over seeds; "
                  f"{summ['angle_of_repose_deg_mean_over_quadrants'] or float('nan'):.2f} +- "
                  f"{summ['angle_of_repose_deg_std_over_quadrants'] or float('nan'):.2f} over "
                  f"{summ['n_quadrant_fits']} quadrant fits")


if __name__ == "__main__":
    main()
