#!/usr/bin/env python3
"""Reduce the poured-heap runs of dem-data/pour2d: stream parameters, profiles, angles, summary.

For every results/pour2d_<run>/ that has final.dump.gz (see run_pour2d.sh):
  - grains on the plate: all grains with z > 0 (centre above the plate top face z = 0);
    grains that flowed off and are still falling (z < 0) are left out;
  - surface profile z_s(x), as dem-data/heap/reduce_heap.py: the plate x in [-W/2, W/2] in
    bins of width d_mean, the periodic depth in 5 cells of width d_mean; in each d x d cell the
    top (z + r) of the highest grain centred in it (0 if empty); z_s of a bin = mean over its
    depth cells.  Written as profile.csv (x_m, z_surface_m, z_envelope_m = max over the depth,
    n_grains);
  - H = max z_s (crest bin); each flank (bins left / right of the crest) fitted by a
    least-squares line over 0.2 H <= z_s <= 0.8 H; angle = atan(|slope|);
  - deposit: the run of contiguous bins through the crest with z_s >= 0.5 d; R = half its
    width; atan(H / R); mass on the plate vs poured; bulk packing = mass / (rho_s * area under
    z_s * depth);
  - the stream (stream.txt, every 0.5 ms during the feed): solid fraction and speed in the
    layer 0-3 mm below the exit, over the steady part of the feed; impact speed in the layer
    1-4 mm above the plate before the first grain reaches the plate.
Writes results/pour2d_summary.json, results/profiles.svg and results/profiles.png (standard
library only: no numpy or matplotlib on this machine).  Usage: python3 reduce_pour2d.py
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
import gen_pour2d as G  # noqa: E402  (parameters: one source of truth)

RES = os.path.join(HERE, "test", "results") if G.TEST else os.path.join(HERE, "results")
FIT_LO, FIT_HI = 0.2, 0.8
PRODUCTION = ("s1", "s2", "s3")
PLATEAU_X = (0.010, 0.035)  # m: |x| range of the plateau-thickness median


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
        vel = [float(v[idx[c]]) for c in ("vx", "vy", "vz")]
        atoms.append(dict(r=float(v[idx["radius"]]), m=float(v[idx["mass"]]), x=float(v[idx["x"]]),
                          y=float(v[idx["y"]]), z=float(v[idx["z"]]), vx=vel[0], vy=vel[1], vz=vel[2],
                          v=math.sqrt(sum(c * c for c in vel))))
    return step, atoms


def profile(atoms, d, D):
    W = G.W
    nx = int(round(W / d))
    ny = int(round(D / d))
    bw, bd = W / nx, D / ny
    top = [[0.0] * ny for _ in range(nx)]
    cnt = [0] * nx
    for a in atoms:
        i = int(math.floor((a["x"] + W / 2) / bw))
        if i < 0 or i >= nx:
            continue
        j = min(max(int(math.floor((a["y"] % D) / bd)), 0), ny - 1)
        top[i][j] = max(top[i][j], a["z"] + a["r"])
        cnt[i] += 1
    xs = [-W / 2 + (i + 0.5) * bw for i in range(nx)]
    zs = [sum(t) / ny for t in top]
    env = [max(t) for t in top]
    return xs, zs, env, cnt, bw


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


def flank_fit(xs, zs, H, side, icrest, lo=FIT_LO, hi=FIT_HI):
    sel = range(0, icrest) if side == "left" else range(icrest + 1, len(xs))
    pts = [(xs[i], zs[i]) for i in sel if lo * H <= zs[i] <= hi * H]
    if len(pts) < 2:
        return dict(intercept_m=0.0, slope=0.0, angle_deg=float("nan"), angle_stderr_deg=float("nan"),
                    n_bins=len(pts), x_range_m=[0.0, 0.0], rms_residual_m=float("nan"))
    x = [p[0] for p in pts]
    z = [p[1] for p in pts]
    a, b, rms, se = linfit(x, z)
    return dict(intercept_m=a, slope=b, angle_deg=math.degrees(math.atan(abs(b))),
                angle_stderr_deg=math.degrees(se / (1 + b * b)), n_bins=len(x),
                x_range_m=[min(x), max(x)], rms_residual_m=rms)


def deposit(xs, zs, ic, d, bw):
    """contiguous bins through the crest with z_s >= 0.5 d: (x_left_edge, x_right_edge)"""
    i0 = ic
    while i0 > 0 and zs[i0 - 1] >= 0.5 * d:
        i0 -= 1
    i1 = ic
    while i1 < len(xs) - 1 and zs[i1 + 1] >= 0.5 * d:
        i1 += 1
    return xs[i0] - bw / 2, xs[i1] + bw / 2, i0, i1


def plateau_and_edges(xs, zs, d):
    """secondary shape measures for a deposit that covers the plate: plateau thickness h_p =
    median z_s over PLATEAU_X <= |x| <= ...; edge angles = least-squares line through the bins
    contiguous from each plate edge inwards with 0.2 h_p <= z_s <= 0.8 h_p (the first bins below
    0.2 h_p are skipped)"""
    lo, hi = PLATEAU_X
    hp = statistics.median([z for x, z in zip(xs, zs) if lo <= abs(x) <= hi])
    out = dict(plateau_thickness_m=hp, plateau_x_range_m=[lo, hi])
    for side, order in (("left", range(len(xs))), ("right", range(len(xs) - 1, -1, -1))):
        pts, started = [], False
        for i in order:
            if zs[i] > 0.8 * hp:
                break
            if zs[i] >= 0.2 * hp:
                started = True
                pts.append((xs[i], zs[i]))
            elif started:
                break
        if len(pts) >= 2:
            a, b, rms, se = linfit([p[0] for p in pts], [p[1] for p in pts])
            out[f"edge_angle_{side}_deg"] = math.degrees(math.atan(abs(b)))
            out[f"edge_fit_{side}"] = dict(intercept_m=a, slope=b, n_bins=len(pts),
                                           x_range_m=[min(p[0] for p in pts), max(p[0] for p in pts)])
        else:
            out[f"edge_angle_{side}_deg"] = None
    return out


def heap_stats(atoms, d, D):
    on = [a for a in atoms if a["z"] > 0.0]
    xs, zs, env, cnt, bw = profile(on, d, D)
    H = max(zs)
    ic = zs.index(H)
    left = flank_fit(xs, zs, H, "left", ic)
    right = flank_fit(xs, zs, H, "right", ic)
    xl, xr, i0, i1 = deposit(xs, zs, ic, d, bw)
    R = 0.5 * (xr - xl)
    mass = sum(a["m"] for a in on)
    area = sum(zs) * bw
    in_dep = [a for a in on if xl <= a["x"] <= xr]
    return dict(on=on, xs=xs, zs=zs, env=env, cnt=cnt, bw=bw, H=H, ic=ic, left=left, right=right,
                x_left=xl, x_right=xr, R=R, mass=mass, area=area,
                outside=len(on) - len(in_dep), mass_outside=mass - sum(a["m"] for a in in_dep))


def log_info(run_dir):
    with gzip.open(os.path.join(run_dir, "log.liggghts.gz"), "rt") as f:
        txt = f.read()
    ver = next((ln for ln in txt.split("\n") if ln.startswith("LIGGGHTS (")), "")
    fe = re.search(r"^FEED END t = (\S+) s inserted (\S+) grains mass (\S+) kg natoms (\S+)", txt, re.M)
    e = re.search(r"^END t = (\S+) s \(feed ended at (\S+) s\) natoms (\S+) vmax_on_plate (\S+) "
                  r"ke_on_plate/\(m g ztop\) (\S+)", txt, re.M)
    packets = [int(n) for n in re.findall(r"inserted (\d+) particle templates \(mass", txt)]
    short = len(re.findall(r"Less insertions than requested", txt))
    steps = sum(int(s) for s in re.findall(r"for (\d+) steps", txt))
    return dict(version=ver, steps=steps, capped=bool(re.search(r"^CAP REACHED", txt, re.M)),
                t_feed_end_s=float(fe.group(1)), grains_inserted=int(float(fe.group(2))),
                mass_inserted_kg=float(fe.group(3)), natoms_at_feed_end=int(float(fe.group(4))),
                t_end_s=float(e.group(1)) if e else None,
                final_vmax_on_plate_m_s=float(e.group(4)) if e else None,
                final_ke_rel=float(e.group(5)) if e else None,
                packets=packets, short_packets=short)


def read_table(path):
    with gzip.open(path, "rt") as f:
        rows = [ln.split() for ln in f if ln.strip() and not ln.startswith("#")]
    return [[float(v) for v in r] for r in rows]


def stream_stats(run_dir, g):
    """stream.txt: step time n_ins m_ins n_exit m_exit vz_exit xmin xmax n_plate vz_plate"""
    rows = read_table(os.path.join(run_dir, "stream.txt.gz"))
    h_ex = G.Z_SAMPLE_EXIT[1] - G.Z_SAMPLE_EXIT[0]
    h_pl = G.Z_SAMPLE_PLATE[1] - G.Z_SAMPLE_PLATE[0]
    v0 = g["v_entry"]
    # steady part: from the time the first grains have crossed the sampling layer to the end of
    # the feed less the crossing time
    t_cross = h_ex / v0
    t_end = g["n_packets"] * g["insert_every"] * g["dt"]
    ss = [r for r in rows if t_cross + 0.002 <= r[1] <= t_end - t_cross - 0.002]
    vol_layer = G.B_EXIT * g["D"] * h_ex
    phis = [r[5] / (G.RHO_S * vol_layer) for r in ss]
    mtot = sum(r[5] for r in ss)
    vz = sum(r[5] * r[6] for r in ss) / mtot
    phi = statistics.mean(phis)
    # impact: samples of the plate layer while the stream front is in it and before any grain
    # can have reached the plate and come back up (front at z = zp1 -> plate at z ~ r: (zp1 - r)/v)
    zp0, zp1 = G.Z_SAMPLE_PLATE
    v_imp_th = math.sqrt(v0 ** 2 + 2 * G.G * (G.Z_EXIT - 0.5 * (zp0 + zp1)))
    first = next(r[1] for r in rows if r[9] > 0)
    t_back = first + (zp1 - zp0) / v_imp_th + (zp0 - g["d"] / 2) / v_imp_th  # front at the plate
    imp = [r for r in rows if first <= r[1] <= t_back and r[9] > 0]
    v_imp = sum(r[9] * r[10] for r in imp) / sum(r[9] for r in imp)
    ins = [(r[1], r[3]) for r in rows]
    return dict(
        exit_layer_m=[G.Z_EXIT + G.Z_SAMPLE_EXIT[0], G.Z_EXIT + G.Z_SAMPLE_EXIT[1]],
        steady_window_s=[ss[0][1], ss[-1][1]], n_samples=len(ss),
        solid_fraction_below_exit=phi,
        solid_fraction_below_exit_std_over_samples=statistics.pstdev(phis),
        solid_fraction_note="grain volume with the centre in the layer / (exit width B x depth x layer height)",
        speed_below_exit_m_s=-vz,
        speed_below_exit_expected_m_s=math.sqrt(v0 ** 2 + 2 * G.G * 0.5 * h_ex),
        stream_centre_x_range_m=[statistics.mean(r[7] for r in ss), statistics.mean(r[8] for r in ss)],
        mass_flux_below_exit_kg_s_per_m=phi * G.RHO_S * G.B_EXIT * (-vz),
        mass_rate_inserted_kg_s_per_m=(ins[-1][1] / g["D"]) / t_end,
        impact_layer_m=[zp0, zp1], impact_window_s=[first, t_back], impact_samples=len(imp),
        impact_speed_measured_m_s=-v_imp, impact_speed_free_fall_layer_centre_m_s=v_imp_th,
        impact_speed_free_fall_at_plate_m_s=math.sqrt(v0 ** 2 + 2 * G.G * G.Z_EXIT),
    )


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


def summarise_heap(h, d, D):
    return dict(angle_left_deg=h["left"]["angle_deg"], angle_right_deg=h["right"]["angle_deg"],
                angle_mean_deg=0.5 * (h["left"]["angle_deg"] + h["right"]["angle_deg"]),
                heap_height_H_m=h["H"], heap_height_H_over_d=h["H"] / d, crest_x_m=h["xs"][h["ic"]],
                deposit_x_m=[h["x_left"], h["x_right"]], deposit_half_width_R_m=h["R"],
                angle_from_H_over_R_deg=math.degrees(math.atan(h["H"] / h["R"])) if h["R"] > 0 else None,
                mass_on_plate_kg=h["mass"], grains_on_plate=len(h["on"]),
                grains_on_plate_outside_deposit=h["outside"],
                bulk_packing=h["mass"] / (G.RHO_S * h["area"] * D) if h["area"] > 0 else None)


def reduce_run(run, tim):
    rd = os.path.join(RES, f"pour2d_{run}")
    d, seed, rate = run_params(run)
    g = G.geometry(d, rate)
    D = g["D"]
    info = log_info(rd)
    step, atoms = read_dump(os.path.join(rd, "final.dump.gz"))
    h = heap_stats(atoms, d, D)
    with open(os.path.join(rd, "profile.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["x_m", "z_surface_m", "z_envelope_m", "n_grains"])
        for row in zip(h["xs"], h["zs"], h["env"], h["cnt"]):
            w.writerow([f"{row[0]:.6e}", f"{row[1]:.6e}", f"{row[2]:.6e}", row[3]])
    res = summarise_heap(h, d, D)
    res["shape"] = plateau_and_edges(h["xs"], h["zs"], d)
    windows = {}
    for lo, hi in ((0.1, 0.9), (0.3, 0.7), (0.2, 0.6), (0.4, 0.8)):
        fl = flank_fit(h["xs"], h["zs"], h["H"], "left", h["ic"], lo, hi)
        fr = flank_fit(h["xs"], h["zs"], h["H"], "right", h["ic"], lo, hi)
        windows[f"{lo:g}-{hi:g}H"] = dict(left=fl["angle_deg"], right=fr["angle_deg"],
                                           mean=0.5 * (fl["angle_deg"] + fr["angle_deg"]))
    # the frame at the end of the feed (the falling stream, grains that never touched anything,
    # i.e. vx = vy = 0 exactly, is left out)
    fe, feed_curve = None, None
    fp = os.path.join(rd, "feed_end.dump.gz")
    if os.path.exists(fp):
        _, fat = read_dump(fp)
        heap_grains = [a for a in fat if not (a["vx"] == 0.0 and a["vy"] == 0.0)]
        fh = heap_stats(heap_grains, d, D)
        fe = summarise_heap(fh, d, D)
        feed_curve = (fh["xs"], fh["zs"])
        fe["t_s"] = info["t_feed_end_s"]
        fe["stream_grains_excluded"] = len(fat) - len(heap_grains)
        fe["note"] = ("the heap at the end of the feed, without the grains of the stream that have not touched "
                      "anything yet; H includes the splash above the impact zone")
        base = [a for a in heap_grains if 0 < a["z"] < 2 * d and 0.02 <= abs(a["x"]) <= 0.04]
        fe["mean_speed_bottom_layer_m_s"] = statistics.mean(a["v"] for a in base) if base else None
        fe["mean_outward_velocity_bottom_layer_m_s"] = (statistics.mean(math.copysign(1, a["x"]) * a["vx"]
                                                                       for a in base) if base else None)
        fe["bottom_layer_note"] = "grains with 0 < z < 2 d and 20 mm <= |x| <= 40 mm"
    if info["capped"]:
        stop = "cap reached (not at rest by the criterion)"
    elif info["final_vmax_on_plate_m_s"] is not None and info["final_vmax_on_plate_m_s"] < G.V_STOP:
        stop = "rest: max speed on the plate < %g m/s" % G.V_STOP
    else:
        stop = "rest: KE on the plate < %g m g ztop" % G.KE_STOP
    t = tim.get(run, {})
    res.update(
        run=run, insertion_seed=seed, d_mean_m=d, mass_rate_factor=rate,
        fit_left=h["left"], fit_right=h["right"], fit_window_sensitivity_deg=windows,
        mass_poured_kg=info["mass_inserted_kg"], grains_poured=info["grains_inserted"],
        mass_on_plate_over_poured=h["mass"] / info["mass_inserted_kg"],
        grains_in_final_dump=len(atoms),
        final_max_speed_on_plate_m_s=max(a["v"] for a in h["on"]),
        stream=stream_stats(rd, g),
        insertion_packets=info["packets"], short_packets=info["short_packets"],
        t_feed_end_s=info["t_feed_end_s"], t_end_s=info["t_end_s"],
        rest_time_after_feed_s=(info["t_end_s"] - info["t_feed_end_s"]) if info["t_end_s"] else None,
        stop=stop, final_vmax_on_plate_m_s=info["final_vmax_on_plate_m_s"],
        final_ke_on_plate_over_m_g_ztop=info["final_ke_rel"],
        at_feed_end=fe, final_step=step, steps=info["steps"],
        wall_time_s=float(t["wall_s"]) if t else None, liggghts_version=info["version"],
        geometry=dict(plate_x_m=[-G.W / 2, G.W / 2], slab_depth_m=D, exit_x_m=[-G.B_EXIT / 2, G.B_EXIT / 2],
                      exit_z_m=G.Z_EXIT, entry_speed_m_s=g["v_entry"],
                      mass_rate_kg_s_per_m=G.Q_LINE * rate, feed_duration_s=g["t_feed"],
                      nominal_stream_solid_fraction=g["phi_nominal"], packets=g["n_packets"],
                      packet_steps=g["insert_every"], packet_length_m=g["packet_length"],
                      diameters_m=g["diams"], dt_s=g["dt"], rayleigh_time_smallest_s=g["dt_rayleigh"]),
    )
    return res, (run, h["xs"], h["zs"], h["left"], h["right"], feed_curve)


COLS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]
COLS_RGB = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189), (255, 127, 14), (140, 86, 75)]


def svg(curves, path):
    """final profiles (all runs overlaid) with the fitted flank lines, in mm; grey dotted: the
    heap of s1 at the end of the feed"""
    Wm = G.W * 1e3
    sx = sy = 8.0
    w, h = int((Wm + 16) * sx), int(36 * sy)
    X = lambda x: (x * 1e3 + Wm / 2 + 8) * sx  # noqa: E731
    Y = lambda z: h - (z * 1e3 + 4) * sy  # noqa: E731
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">',
           f'<rect width="{w}" height="{h}" fill="white"/>',
           f'<line x1="{X(-G.W / 2)}" y1="{Y(0)}" x2="{X(G.W / 2)}" y2="{Y(0)}" stroke="black" stroke-width="3"/>',
           f'<rect x="{X(-G.B_EXIT / 2)}" y="{Y(G.Z_EXIT) - 2}" width="{G.B_EXIT * 1e3 * sx}" height="4" fill="grey"/>']
    for k in range(0, 31, 5):
        out.append(f'<line x1="{X(-G.W / 2) - 5}" y1="{Y(k / 1e3)}" x2="{X(-G.W / 2)}" y2="{Y(k / 1e3)}" stroke="black"/>'
                   f'<text x="{X(-G.W / 2) - 30}" y="{Y(k / 1e3) + 4}">{k}</text>')
    for run, xs, zs, left, right, fc in curves[:1]:
        if fc:
            pts = " ".join(f"{X(x):.1f},{Y(z):.1f}" for x, z in zip(*fc))
            out.append(f'<polyline points="{pts}" fill="none" stroke="grey" stroke-width="1.5" stroke-dasharray="2,2"/>')
    for n, (run, xs, zs, left, right, fc) in enumerate(curves):
        c = COLS[n % len(COLS)]
        pts = " ".join(f"{X(x):.1f},{Y(z):.1f}" for x, z in zip(xs, zs))
        dash = ' stroke-dasharray="6,3"' if not run.startswith("s") else ""
        out.append(f'<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="1.5"{dash}/>')
        for fit in (left, right):
            if fit["n_bins"] < 2:
                continue
            x0, x1 = fit["x_range_m"]
            a, b = fit["intercept_m"], fit["slope"]
            out.append(f'<line x1="{X(x0):.1f}" y1="{Y(a + b * x0):.1f}" x2="{X(x1):.1f}" '
                       f'y2="{Y(a + b * x1):.1f}" stroke="{c}" stroke-width="4" opacity="0.4"/>')
        out.append(f'<text x="{X(G.W / 2) - 200}" y="{20 + 16 * n}" fill="{c}">{run}: '
                   f'{left["angle_deg"]:.1f} / {right["angle_deg"]:.1f} deg</text>')
    out.append(f'<text x="{X(-G.W / 2)}" y="{h - 8}">x from -50 to 50 mm (plate, black); z_s in mm; grey: exit '
               '(z = 30 mm); thick lines: 20-80 % H fits; dashed: lr_s1, d2_s1; grey dotted: {curves[0][0]} at the end '
               'of the feed</text></svg>')
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def png(curves, path):
    """the same figure as a plain-stdlib PNG (no text: colours as in profiles.svg; grid every 5 mm;
    plate = black bar at z = 0; exit = grey bar at z = 30 mm; grey: the first run at the end of the feed)"""
    import struct
    import zlib
    Wm, sc = G.W * 1e3, 8
    w, h = int((Wm + 16) * sc), int(36 * sc)
    img = [[(255, 255, 255)] * w for _ in range(h)]
    X = lambda x: int(round((x * 1e3 + Wm / 2 + 8) * sc))  # noqa: E731
    Y = lambda z: int(round(h - 1 - (z * 1e3 + 3) * sc))  # noqa: E731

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
    for k in range(0, 31, 5):
        line(X(-G.W / 2), Y(k / 1e3), X(G.W / 2), Y(k / 1e3), grey)
    for k in range(-50, 51, 5):
        line(X(k / 1e3), Y(0), X(k / 1e3), Y(0.03), grey)
    line(X(-G.W / 2), Y(0) + 2, X(G.W / 2), Y(0) + 2, (0, 0, 0), 1)
    line(X(-G.B_EXIT / 2), Y(G.Z_EXIT), X(G.B_EXIT / 2), Y(G.Z_EXIT), (128, 128, 128), 1)
    fc = curves[0][5] if curves else None
    if fc:
        for k in range(len(fc[0]) - 1):
            line(X(fc[0][k]), Y(fc[1][k]), X(fc[0][k + 1]), Y(fc[1][k + 1]), (150, 150, 150), 0)
    for n, (run, xs, zs, left, right, _) in enumerate(curves):
        c = COLS_RGB[n % len(COLS_RGB)]
        light = tuple(int(v + (255 - v) * 0.55) for v in c)
        for fit in (left, right):
            if fit["n_bins"] < 2:
                continue
            x0, x1 = fit["x_range_m"]
            a, b = fit["intercept_m"], fit["slope"]
            line(X(x0), Y(a + b * x0), X(x1), Y(a + b * x1), light, 2)
    for n, (run, xs, zs, left, right, _) in enumerate(curves):
        c = COLS_RGB[n % len(COLS_RGB)]
        for k in range(len(xs) - 1):
            line(X(xs[k]), Y(zs[k]), X(xs[k + 1]), Y(zs[k + 1]), c, 0)
    raw = b"".join(b"\x00" + bytes(v for px in row for v in px) for row in img)

    def chunk(t, data):
        return struct.pack(">I", len(data)) + t + data + struct.pack(">I", zlib.crc32(t + data) & 0xffffffff)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def mean_std(vals):
    vals = [v for v in vals if v is not None]
    return (statistics.mean(vals), statistics.stdev(vals) if len(vals) > 1 else None)


def main():
    tim = timings()
    runs = [tag for tag, _, _, _ in G.RUNS if os.path.exists(os.path.join(RES, f"pour2d_{tag}", "final.dump.gz"))]
    per, curves = {}, []
    for run in runs:
        s, c = reduce_run(run, tim)
        per[run] = s
        curves.append(c)
        st = s["stream"]
        print(f"{run}: left {s['angle_left_deg']:.2f} right {s['angle_right_deg']:.2f} mean {s['angle_mean_deg']:.2f} deg; "
              f"H {s['heap_height_H_m'] * 1e3:.2f} mm, R {s['deposit_half_width_R_m'] * 1e3:.1f} mm, "
              f"atan(H/R) {s['angle_from_H_over_R_deg']:.2f}; on plate {s['mass_on_plate_kg'] * 1e3:.3f} g of "
              f"{s['mass_poured_kg'] * 1e3:.3f} g; phi {s['bulk_packing']:.3f}; {s['stop']} "
              f"{s['rest_time_after_feed_s']:.3f} s after the feed; plateau {s['shape']['plateau_thickness_m'] * 1e3:.2f} mm, "
              f"edges {s['shape']['edge_angle_left_deg']:.1f} / {s['shape']['edge_angle_right_deg']:.1f} deg; feed end: "
              f"bottom-layer outward v {s['at_feed_end']['mean_outward_velocity_bottom_layer_m_s']:.3f} m/s; stream phi {st['solid_fraction_below_exit']:.3f} "
              f"v {st['speed_below_exit_m_s']:.3f} impact {st['impact_speed_measured_m_s']:.3f} m/s; "
              f"short packets {s['short_packets']}; wall {s['wall_time_s']} s")
    prod = [r for r in runs if r in PRODUCTION]
    summ = {}
    if prod:
        keys = ("angle_mean_deg", "angle_left_deg", "angle_right_deg", "heap_height_H_m", "deposit_half_width_R_m",
                "angle_from_H_over_R_deg", "mass_on_plate_kg", "mass_on_plate_over_poured", "bulk_packing",
                "rest_time_after_feed_s")
        for k in keys:
            m, sd = mean_std([per[r][k] for r in prod])
            summ[k] = dict(mean=m, std=sd)
        flanks = [per[r][k] for r in prod for k in ("angle_left_deg", "angle_right_deg")]
        summ["angle_over_flanks_deg"] = dict(mean=statistics.mean(flanks),
                                             std=statistics.stdev(flanks) if len(flanks) > 1 else None)
        for k in ("plateau_thickness_m", "edge_angle_left_deg", "edge_angle_right_deg"):
            m, sd = mean_std([per[r]["shape"][k] for r in prod])
            summ["shape_" + k] = dict(mean=m, std=sd)
        for k in ("solid_fraction_below_exit", "speed_below_exit_m_s", "impact_speed_measured_m_s",
                  "mass_flux_below_exit_kg_s_per_m"):
            m, sd = mean_std([per[r]["stream"][k] for r in prod])
            summ["stream_" + k] = dict(mean=m, std=sd)
        summ.update(production_runs=prod, n_seeds=len(prod), std_note="sample standard deviation (n - 1) over the seeds")
    low = [r for r in runs if r.startswith("lr_")]
    if low:
        summ["low_rate"] = dict(runs=low, mass_rate_kg_s_per_m=G.Q_LINE * per[low[0]]["mass_rate_factor"],
                                **{k: dict(zip(("mean", "std"), mean_std([per[r][k] for r in low])))
                                   for k in ("angle_mean_deg", "heap_height_H_m", "angle_from_H_over_R_deg",
                                             "mass_on_plate_over_poured", "bulk_packing", "rest_time_after_feed_s")})
    if "d2_s1" in per and "s1" in per:
        summ["scale_check_d2_s1_vs_s1"] = {k: [per["d2_s1"][k], per["s1"][k]] for k in (
            "angle_mean_deg", "heap_height_H_m", "angle_from_H_over_R_deg", "mass_on_plate_over_poured",
            "bulk_packing", "rest_time_after_feed_s")}
        summ["scale_check_d2_s1_vs_s1"]["plateau_thickness_m"] = [per["d2_s1"]["shape"]["plateau_thickness_m"],
                                                                  per["s1"]["shape"]["plateau_thickness_m"]]
    out = dict(
        description="DEM angle of repose of a poured heap of the dem-data material on a finite plate, quasi-2D "
                    "slab (dem-data/pour2d/README.md). SI units.",
        material=dict(E_Pa=G.E_YOUNG, nu=G.NU, restitution=G.REST, sliding_friction=G.MU,
                      rolling_friction_epsd2=G.MU_R, rho_s_kg_m3=G.RHO_S, diameter_ratio=list(G.DIAM_RATIO),
                      pair_style="gran model hertz tangential history rolling_friction epsd2", gravity_m_s2=G.G),
        stream_for_sph=dict(exit_centre_x_m=0.0, exit_z_m=G.Z_EXIT, exit_width_m=G.B_EXIT,
                            entry_speed_m_s=G.V_ENTRY, mass_rate_kg_s_per_m=G.Q_LINE, duration_s=G.T_FEED,
                            nominal_solid_fraction=G.Q_LINE / (G.RHO_S * G.B_EXIT * G.V_ENTRY),
                            measured=({k: summ["stream_" + k] for k in ("solid_fraction_below_exit",
                                       "speed_below_exit_m_s", "impact_speed_measured_m_s")} if prod else None)),
        rest_criterion=dict(vmax_on_plate_m_s=G.V_STOP, or_ke_on_plate_over_m_g_ztop=G.KE_STOP,
                            checked_from_s_after_feed=G.T_REST_MIN, cap_s_after_feed=G.T_REST_MAX,
                            note="KE is translational, of the grains with z > 0; checked every 0.01 sqrt(d/2mm) s"),
        profile_method="cells of d x d in (x, y); top z + r of the highest grain centred in each cell (0 if empty); "
                       "z_s = mean over the depth cells; flank fits over 0.2 H <= z_s <= 0.8 H each side of the "
                       "crest; deposit = contiguous bins through the crest with z_s >= 0.5 d, R = half its width",
        summary=summ, runs=per)
    with open(os.path.join(RES, "pour2d_summary.json"), "w") as f:
        json.dump(out, f, indent=1)
    svg(curves, os.path.join(RES, "profiles.svg"))
    png(curves, os.path.join(RES, "profiles.png"))
    if prod:
        a = summ["angle_mean_deg"]
        print(f"poured heap over {prod}: {a['mean']:.2f} +- {a['std'] or float('nan'):.2f} deg (seeds); "
              f"flanks {summ['angle_over_flanks_deg']['mean']:.2f} +- {summ['angle_over_flanks_deg']['std'] or float('nan'):.2f}")


if __name__ == "__main__":
    main()
