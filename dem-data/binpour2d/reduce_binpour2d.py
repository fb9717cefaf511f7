#!/usr/bin/env python3
"""Reduce the bin-heap runs of dem-data/binpour2d: stream parameters, profiles, angles, summary.

For every results/binpour2d_<run>/ that has final.dump.gz (see run_binpour2d.sh):
  - surface profile z_s(x), as dem-data/pour2d: the bin x in [0, W] in bins of width d_mean,
    the periodic depth in 5 cells of width d_mean; in each d x d cell the top (z + r) of the
    highest grain centred in it (0 if empty); z_s of a bin = mean over its depth cells;
    profile.csv (x_m, z_surface_m, z_envelope_m = max over the depth, n_grains);
  - crest: H = max z_s; each side of the crest its base z_b = the lowest z_s between the wall
    and the crest (the surface at the wall); the flank = least-squares line through the bins
    of that side with z_b + 0.2 (H - z_b) <= z_s <= z_b + 0.8 (H - z_b); angle = atan(|slope|);
    for reference also the window 0.2 H <= z_s <= 0.8 H above the floor (pour2d's rule);
  - mass in the bin, bulk packing = mass / (rho_s * area under z_s * depth);
  - the frame at the end of the feed (the falling stream left out: grains with vx = vy = 0
    exactly have not touched anything yet);
  - the stream (stream.txt, every 0.5 ms during the feed): solid fraction and speed in the
    layer 0-3 mm below the entry face over the steady part of the feed; impact speed in the
    layer 1-4 mm above the floor before the first grain reaches the floor.
Writes results/binpour2d_summary.json, results/profiles.svg, results/profiles.png (standard
library only).  Usage: python3 reduce_binpour2d.py [--test]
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
import gen_binpour2d as G  # noqa: E402  (parameters: one source of truth)

RES = os.path.join(HERE, "test", "results") if G.TEST else os.path.join(HERE, "results")
FIT_LO, FIT_HI = 0.2, 0.8
PLATEAU_X = (0.030, 0.070)  # m: x range of the plateau-height median (the central 40 mm)
WINDOWS = ((0.1, 0.9), (0.3, 0.7), (0.2, 0.6), (0.4, 0.8))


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
    W = G.W_BIN
    nx = int(round(W / d))
    ny = int(round(D / d))
    bw, bd = W / nx, D / ny
    top = [[0.0] * ny for _ in range(nx)]
    cnt = [0] * nx
    for a in atoms:
        i = min(max(int(math.floor(a["x"] / bw)), 0), nx - 1)
        j = min(max(int(math.floor((a["y"] % D) / bd)), 0), ny - 1)
        top[i][j] = max(top[i][j], a["z"] + a["r"])
        cnt[i] += 1
    xs = [(i + 0.5) * bw for i in range(nx)]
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


def side_bins(n, ic, side):
    return range(0, ic) if side == "left" else range(ic + 1, n)


def flank_fit(xs, zs, side, ic, zlo, zhi):
    pts = [(xs[i], zs[i]) for i in side_bins(len(xs), ic, side) if zlo <= zs[i] <= zhi]
    if len(pts) < 2:
        return dict(intercept_m=0.0, slope=0.0, angle_deg=float("nan"), angle_stderr_deg=float("nan"),
                    n_bins=len(pts), x_range_m=[0.0, 0.0], z_window_m=[zlo, zhi], rms_residual_m=float("nan"))
    x = [p[0] for p in pts]
    z = [p[1] for p in pts]
    a, b, rms, se = linfit(x, z)
    return dict(intercept_m=a, slope=b, angle_deg=math.degrees(math.atan(abs(b))),
                angle_stderr_deg=math.degrees(se / (1 + b * b)), n_bins=len(x),
                x_range_m=[min(x), max(x)], z_window_m=[zlo, zhi], rms_residual_m=rms)


def base(xs, zs, ic, side):
    sel = list(side_bins(len(xs), ic, side))
    if not sel:
        return zs[ic], xs[ic]
    i = min(sel, key=lambda k: zs[k])
    return zs[i], xs[i]


def fits(xs, zs, ic, lo=FIT_LO, hi=FIT_HI):
    """flank fits over lo-hi of the rise from each side's base to the crest"""
    H = zs[ic]
    out = {}
    for side in ("left", "right"):
        zb, xb = base(xs, zs, ic, side)
        f = flank_fit(xs, zs, side, ic, zb + lo * (H - zb), zb + hi * (H - zb))
        f.update(base_z_m=zb, base_x_m=xb)
        out[side] = f
    return out


def heap_stats(atoms, d, D):
    xs, zs, env, cnt, bw = profile(atoms, d, D)
    H = max(zs)
    ic = zs.index(H)
    fb = fits(xs, zs, ic)
    ff = {side: flank_fit(xs, zs, side, ic, FIT_LO * H, FIT_HI * H) for side in ("left", "right")}
    mass = sum(a["m"] for a in atoms)
    area = sum(zs) * bw
    return dict(xs=xs, zs=zs, env=env, cnt=cnt, bw=bw, H=H, ic=ic, left=fb["left"], right=fb["right"],
                floor_left=ff["left"], floor_right=ff["right"], mass=mass, area=area, n=len(atoms))


def summarise_heap(h, d, D):
    L, R = h["left"], h["right"]
    zp = statistics.median([z for x, z in zip(h["xs"], h["zs"]) if PLATEAU_X[0] <= x <= PLATEAU_X[1]])
    top = [x for x, z in zip(h["xs"], h["zs"]) if z >= zp - 0.5 * d]
    return dict(
        plateau_height_m=zp, plateau_note="median z_s over %g-%g mm" % (PLATEAU_X[0] * 1e3, PLATEAU_X[1] * 1e3),
        plateau_x_range_m=[min(top) - 0.5 * h["bw"], max(top) + 0.5 * h["bw"]] if top else None,
        plateau_x_range_note="first and last bin with z_s >= plateau height - d/2",
        rise_wall_to_plateau_m=[zp - h["zs"][0], zp - h["zs"][-1]],
        angle_wall_to_plateau_edge_deg=[math.degrees(math.atan((zp - h["zs"][0]) / (min(top) - h["xs"][0]))),
                                        math.degrees(math.atan((zp - h["zs"][-1]) / (h["xs"][-1] - max(top))))]
        if top else None,
        angle_from_rise_over_half_width_deg=math.degrees(math.atan((zp - 0.5 * (h["zs"][0] + h["zs"][-1]))
                                                                   / (0.5 * G.W_BIN))),
        angle_left_deg=L["angle_deg"], angle_right_deg=R["angle_deg"],
        angle_mean_deg=0.5 * (L["angle_deg"] + R["angle_deg"]),
        crest_height_H_m=h["H"], crest_height_over_d=h["H"] / d, crest_x_m=h["xs"][h["ic"]],
        base_left_z_m=L["base_z_m"], base_left_x_m=L["base_x_m"],
        base_right_z_m=R["base_z_m"], base_right_x_m=R["base_x_m"],
        rise_left_m=h["H"] - L["base_z_m"], rise_right_m=h["H"] - R["base_z_m"],
        surface_at_walls_m=[h["zs"][0], h["zs"][-1]],
        mean_surface_m=statistics.mean(h["zs"]),
        floor_window_angle_left_deg=h["floor_left"]["angle_deg"],
        floor_window_angle_right_deg=h["floor_right"]["angle_deg"],
        floor_window_bins=[h["floor_left"]["n_bins"], h["floor_right"]["n_bins"]],
        mass_in_bin_kg=h["mass"], mass_in_bin_kg_per_m=h["mass"] / D, grains_in_bin=h["n"],
        bulk_packing=h["mass"] / (G.RHO_S * h["area"] * D) if h["area"] > 0 else None)


def log_info(run_dir):
    with gzip.open(os.path.join(run_dir, "log.liggghts.gz"), "rt") as f:
        txt = f.read()
    ver = next((ln for ln in txt.split("\n") if ln.startswith("LIGGGHTS (")), "")
    fe = re.search(r"^FEED END t = (\S+) s inserted (\S+) grains mass (\S+) kg natoms (\S+)", txt, re.M)
    e = re.search(r"^END t = (\S+) s \(feed ended at (\S+) s\) natoms (\S+) vmax (\S+) ke/\(m g ztop\) (\S+)", txt, re.M)
    packets = [int(n) for n in re.findall(r"inserted (\d+) particle templates \(mass", txt)]
    short = len(re.findall(r"Less insertions than requested", txt))
    steps = sum(int(s) for s in re.findall(r"for (\d+) steps", txt))
    return dict(version=ver, steps=steps, capped=bool(re.search(r"^CAP REACHED", txt, re.M)),
                t_feed_end_s=float(fe.group(1)), grains_inserted=int(float(fe.group(2))),
                mass_inserted_kg=float(fe.group(3)), natoms_at_feed_end=int(float(fe.group(4))),
                t_end_s=float(e.group(1)) if e else None, natoms_end=int(float(e.group(3))) if e else None,
                final_vmax_m_s=float(e.group(4)) if e else None, final_ke_rel=float(e.group(5)) if e else None,
                packets=packets, short_packets=short)


def read_table(path):
    with gzip.open(path, "rt") as f:
        rows = [ln.split() for ln in f if ln.strip() and not ln.startswith("#")]
    return [[float(v) for v in r] for r in rows]


def stream_stats(run_dir, g, t_end):
    """stream.txt: step time n_ins m_ins n_exit m_exit vz_exit xmin xmax n_floor vz_floor"""
    rows = read_table(os.path.join(run_dir, "stream.txt.gz"))
    h_ex = G.Z_SAMPLE_EXIT[1] - G.Z_SAMPLE_EXIT[0]
    v0 = g["v_entry"]
    t_cross = h_ex / v0
    ss = [r for r in rows if t_cross + 0.002 <= r[1] <= t_end - t_cross - 0.002]
    vol_layer = G.B_EXIT * g["D"] * h_ex
    phis = [r[5] / (G.RHO_S * vol_layer) for r in ss]
    mtot = sum(r[5] for r in ss)
    vz = sum(r[5] * r[6] for r in ss) / mtot
    phi = statistics.mean(phis)
    zp0, zp1 = G.Z_SAMPLE_FLOOR
    v_imp_th = math.sqrt(v0 ** 2 + 2 * G.G * (G.Z_EXIT - 0.5 * (zp0 + zp1)))
    first = next(r[1] for r in rows if r[9] > 0)
    t_back = first + (zp1 - zp0) / v_imp_th + (zp0 - g["d"] / 2) / v_imp_th
    imp = [r for r in rows if first <= r[1] <= t_back and r[9] > 0]
    v_imp = sum(r[9] * r[10] for r in imp) / sum(r[9] for r in imp)
    return dict(
        exit_layer_m=[G.Z_EXIT + G.Z_SAMPLE_EXIT[0], G.Z_EXIT + G.Z_SAMPLE_EXIT[1]],
        steady_window_s=[ss[0][1], ss[-1][1]], n_samples=len(ss),
        solid_fraction_below_exit=phi,
        solid_fraction_below_exit_std_over_samples=statistics.pstdev(phis),
        solid_fraction_note="grain volume with the centre in the layer / (entry width B x depth x layer height)",
        speed_below_exit_m_s=-vz,
        speed_below_exit_expected_m_s=math.sqrt(v0 ** 2 + 2 * G.G * 0.5 * h_ex),
        stream_centre_x_range_m=[statistics.mean(r[7] for r in ss), statistics.mean(r[8] for r in ss)],
        mass_flux_below_exit_kg_s_per_m=phi * G.RHO_S * G.B_EXIT * (-vz),
        mass_rate_inserted_kg_s_per_m=(rows[-1][3] / g["D"]) / t_end,
        impact_layer_m=[zp0, zp1], impact_window_s=[first, t_back], impact_samples=len(imp),
        impact_speed_on_floor_measured_m_s=-v_imp, impact_speed_free_fall_layer_centre_m_s=v_imp_th,
        impact_speed_free_fall_at_floor_m_s=math.sqrt(v0 ** 2 + 2 * G.G * G.Z_EXIT))


def timings():
    out = {}
    p = os.path.join(RES, "timings.tsv")
    if os.path.exists(p):
        with open(p) as f:
            for row in csv.DictReader(f, delimiter="\t"):
                out[row["run"]] = row
    return out


def reduce_run(run, seed, tim):
    rd = os.path.join(RES, f"binpour2d_{run}")
    g = G.geometry()
    d, D = g["d"], g["D"]
    info = log_info(rd)
    step, atoms = read_dump(os.path.join(rd, "final.dump.gz"))
    h = heap_stats(atoms, d, D)
    with open(os.path.join(rd, "profile.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["x_m", "z_surface_m", "z_envelope_m", "n_grains"])
        for row in zip(h["xs"], h["zs"], h["env"], h["cnt"]):
            w.writerow([f"{row[0]:.6e}", f"{row[1]:.6e}", f"{row[2]:.6e}", row[3]])
    res = summarise_heap(h, d, D)
    windows = {}
    for lo, hi in WINDOWS:
        fw = fits(h["xs"], h["zs"], h["ic"], lo, hi)
        windows[f"{lo:g}-{hi:g} of the rise"] = dict(left=fw["left"]["angle_deg"], right=fw["right"]["angle_deg"],
                                                     mean=0.5 * (fw["left"]["angle_deg"] + fw["right"]["angle_deg"]))
    fe, feed_curve = None, None
    fp = os.path.join(rd, "feed_end.dump.gz")
    if os.path.exists(fp):
        _, fat = read_dump(fp)
        heap_grains = [a for a in fat if not (a["vx"] == 0.0 and a["vy"] == 0.0)]
        fh = heap_stats(heap_grains, d, D)
        fe = summarise_heap(fh, d, D)
        fe.update(t_s=info["t_feed_end_s"], stream_grains_excluded=len(fat) - len(heap_grains),
                  fit_left=fh["left"], fit_right=fh["right"],
                  note="the heap at the end of the feed without the grains of the stream that have not touched "
                       "anything yet (vx = vy = 0); grains in flight after a bounce are included")
        feed_curve = (fh["xs"], fh["zs"])
    if info["capped"]:
        stop = "cap reached (not at rest by the criterion)"
    elif info["final_vmax_m_s"] is not None and info["final_vmax_m_s"] < G.V_STOP:
        stop = "rest: max speed < %g m/s" % G.V_STOP
    else:
        stop = "rest: KE < %g m g ztop" % G.KE_STOP
    t = tim.get(run, {})
    st = stream_stats(rd, g, info["t_feed_end_s"])
    st["impact_speed_free_fall_at_final_crest_m_s"] = math.sqrt(g["v_entry"] ** 2 + 2 * G.G * (G.Z_EXIT - h["H"]))
    if fe:
        st["impact_speed_free_fall_at_feed_end_crest_m_s"] = math.sqrt(
            g["v_entry"] ** 2 + 2 * G.G * (G.Z_EXIT - fe["crest_height_H_m"]))
    res.update(
        run=run, insertion_seed=seed, d_mean_m=d,
        fit_left=h["left"], fit_right=h["right"],
        fit_floor_window_left=h["floor_left"], fit_floor_window_right=h["floor_right"],
        fit_window_sensitivity_deg=windows,
        mass_poured_kg=info["mass_inserted_kg"], grains_poured=info["grains_inserted"],
        grains_in_final_dump=len(atoms), grains_lost=info["grains_inserted"] - len(atoms),
        final_max_speed_m_s=max(a["v"] for a in atoms), stream=st,
        insertion_packets=info["packets"], short_packets=info["short_packets"],
        t_feed_end_s=info["t_feed_end_s"], t_end_s=info["t_end_s"],
        rest_time_after_feed_s=(info["t_end_s"] - info["t_feed_end_s"]) if info["t_end_s"] else None,
        stop=stop, final_vmax_m_s=info["final_vmax_m_s"], final_ke_over_m_g_ztop=info["final_ke_rel"],
        at_feed_end=fe, final_step=step, steps=info["steps"],
        wall_time_s=float(t["wall_s"]) if t else None, liggghts_version=info["version"])
    return res, (run, h["xs"], h["zs"], h["left"], h["right"], feed_curve)


COLS = ["#1f77b4", "#d62728", "#2ca02c"]
COLS_RGB = [(31, 119, 180), (214, 39, 40), (44, 160, 44)]
ZMAX_MM = 160.0


def svg(curves, path):
    """final profiles in mm (bin walls black, entry face grey at z = 150 mm), fitted flanks
    (thick, light); grey dotted: the first run at the end of the feed"""
    Wm = G.W_BIN * 1e3
    sx = 5.0
    w, h = int((Wm + 20) * sx), int((ZMAX_MM + 10) * sx)
    X = lambda x: (x * 1e3 + 10) * sx  # noqa: E731
    Y = lambda z: h - (z * 1e3 + 5) * sx  # noqa: E731
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">',
           f'<rect width="{w}" height="{h}" fill="white"/>',
           f'<polyline points="{X(0)},{Y(0.155)} {X(0)},{Y(0)} {X(G.W_BIN)},{Y(0)} {X(G.W_BIN)},{Y(0.155)}" '
           'fill="none" stroke="black" stroke-width="3"/>',
           f'<rect x="{X(G.X_EXIT - G.B_EXIT / 2)}" y="{Y(G.Z_EXIT) - 2}" width="{G.B_EXIT * 1e3 * sx}" height="4" fill="grey"/>']
    for k in range(0, 151, 10):
        out.append(f'<line x1="{X(0)}" y1="{Y(k / 1e3)}" x2="{X(G.W_BIN)}" y2="{Y(k / 1e3)}" stroke="#e0e0e0"/>'
                   f'<text x="{X(0) + 3}" y="{Y(k / 1e3) - 2}" fill="#909090">{k}</text>')
    for run, xs, zs, left, right, fc in curves[:1]:
        if fc:
            pts = " ".join(f"{X(x):.1f},{Y(z):.1f}" for x, z in zip(*fc))
            out.append(f'<polyline points="{pts}" fill="none" stroke="grey" stroke-width="1.5" stroke-dasharray="2,2"/>')
    for n, (run, xs, zs, left, right, fc) in enumerate(curves):
        c = COLS[n % len(COLS)]
        pts = " ".join(f"{X(x):.1f},{Y(z):.1f}" for x, z in zip(xs, zs))
        out.append(f'<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="1.5"/>')
        for fit in (left, right):
            if fit["n_bins"] < 2:
                continue
            x0, x1 = fit["x_range_m"]
            a, b = fit["intercept_m"], fit["slope"]
            out.append(f'<line x1="{X(x0):.1f}" y1="{Y(a + b * x0):.1f}" x2="{X(x1):.1f}" '
                       f'y2="{Y(a + b * x1):.1f}" stroke="{c}" stroke-width="5" opacity="0.4"/>')
        out.append(f'<text x="{X(0.06)}" y="{20 + 16 * n}" fill="{c}">{run}: '
                   f'{left["angle_deg"]:.1f} / {right["angle_deg"]:.1f} deg</text>')
    out.append(f'<text x="{X(0)}" y="{h - 4}">bin x 0-100 mm, z_s in mm; grey bar: entry face (z = 150 mm); thick: '
               f'20-80 % rise fits; grey dotted: {curves[0][0] if curves else ""} at the end of the feed</text></svg>')
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def png(curves, path):
    """the same figure as a plain-stdlib PNG (no text; grid every 10 mm)"""
    import struct
    import zlib
    Wm, sc = G.W_BIN * 1e3, 4
    w, h = int((Wm + 20) * sc), int((ZMAX_MM + 10) * sc)
    img = [[(255, 255, 255)] * w for _ in range(h)]
    X = lambda x: int(round((x * 1e3 + 10) * sc))  # noqa: E731
    Y = lambda z: int(round(h - 1 - (z * 1e3 + 5) * sc))  # noqa: E731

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
    for k in range(0, 151, 10):
        line(X(0), Y(k / 1e3), X(G.W_BIN), Y(k / 1e3), grey)
    for k in range(0, 101, 10):
        line(X(k / 1e3), Y(0), X(k / 1e3), Y(0.15), grey)
    line(X(0) - 2, Y(0) + 2, X(G.W_BIN) + 2, Y(0) + 2, (0, 0, 0), 1)
    line(X(0) - 2, Y(0), X(0) - 2, Y(0.155), (0, 0, 0), 1)
    line(X(G.W_BIN) + 2, Y(0), X(G.W_BIN) + 2, Y(0.155), (0, 0, 0), 1)
    line(X(G.X_EXIT - G.B_EXIT / 2), Y(G.Z_EXIT), X(G.X_EXIT + G.B_EXIT / 2), Y(G.Z_EXIT), (128, 128, 128), 1)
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


def main():
    tim = timings()
    runs = [(tag, seed) for tag, seed in G.RUNS
            if os.path.exists(os.path.join(RES, f"binpour2d_{tag}", "final.dump.gz"))]
    per, curves = {}, []
    for run, seed in runs:
        s, c = reduce_run(run, seed, tim)
        per[run] = s
        curves.append(c)
        st, fe = s["stream"], s["at_feed_end"]
        print(f"{run}: left {s['angle_left_deg']:.2f} right {s['angle_right_deg']:.2f} mean {s['angle_mean_deg']:.2f} deg "
              f"(floor window {s['floor_window_angle_left_deg']:.2f} / {s['floor_window_angle_right_deg']:.2f}); "
              f"crest {s['crest_height_H_m'] * 1e3:.2f} mm at x {s['crest_x_m'] * 1e3:.0f} mm; bases "
              f"{s['base_left_z_m'] * 1e3:.2f} / {s['base_right_z_m'] * 1e3:.2f} mm; mass {s['mass_in_bin_kg'] * 1e3:.2f} g "
              f"of {s['mass_poured_kg'] * 1e3:.2f}; plateau {s['plateau_height_m'] * 1e3:.2f} mm over "
              f"{[round(v * 1e3, 1) for v in s['plateau_x_range_m']]} mm, wall-to-plateau-edge "
              f"{[round(v, 1) for v in s['angle_wall_to_plateau_edge_deg']]} deg; packing {s['bulk_packing']:.3f}; {s['stop']} "
              f"{s['rest_time_after_feed_s']} s after the feed; feed end: {fe['angle_left_deg']:.2f} / "
              f"{fe['angle_right_deg']:.2f} deg crest {fe['crest_height_H_m'] * 1e3:.2f} mm; stream phi "
              f"{st['solid_fraction_below_exit']:.3f} v {st['speed_below_exit_m_s']:.3f} impact "
              f"{st['impact_speed_on_floor_measured_m_s']:.3f} m/s; short packets {s['short_packets']}; wall {s['wall_time_s']} s")
    summ = {}
    if len(per) > 1:
        for k in ("angle_mean_deg", "angle_left_deg", "angle_right_deg", "crest_height_H_m", "bulk_packing",
                  "mass_in_bin_kg", "rest_time_after_feed_s"):
            vals = [per[r][k] for r in per]
            summ[k] = dict(mean=statistics.mean(vals), std=statistics.stdev(vals))
        fl = [per[r][k] for r in per for k in ("angle_left_deg", "angle_right_deg")]
        summ["angle_over_flanks_deg"] = dict(mean=statistics.mean(fl), std=statistics.stdev(fl))
        summ["std_note"] = "sample standard deviation (n - 1) over the seeds"
    g = G.geometry()
    out = dict(
        description="DEM heap built by a falling stream in a walled bin (the bin heap of examples/hopper.toml), "
                    "quasi-2D slab, dem-data material (dem-data/binpour2d/README.md). SI units.",
        material=dict(E_Pa=G.E_YOUNG, nu=G.NU, restitution=G.REST, sliding_friction=G.MU,
                      side_wall_sliding_friction=G.MU_WALL, floor_sliding_friction=G.MU,
                      rolling_friction_epsd2=G.MU_R, rho_s_kg_m3=G.RHO_S, diameter_ratio=list(G.DIAM_RATIO),
                      d_mean_m=G.D_MEAN, pair_style="gran model hertz tangential history rolling_friction epsd2",
                      gravity_m_s2=G.G),
        geometry=dict(bin_x_m=[0.0, G.W_BIN], floor_z_m=0.0, slab_depth_m=g["D"], periodic="y",
                      dt_s=g["dt"], diameters_m=g["diams"]),
        stream_for_sph=dict(face_centre_x_m=G.X_EXIT, face_z_m=G.Z_EXIT, face_width_m=G.B_EXIT,
                            entry_speed_m_s=G.V_ENTRY, mass_rate_kg_s_per_m=G.Q_LINE, duration_s=g["t_feed"],
                            mass_kg_per_m=G.Q_LINE * G.T_FEED, nominal_solid_fraction=g["phi_nominal"],
                            packets=g["n_packets"], packet_steps=g["insert_every"], packet_length_m=g["packet_length"]),
        rest_criterion=dict(vmax_m_s=G.V_STOP, or_ke_over_m_g_ztop=G.KE_STOP, checked_from_s_after_feed=G.T_REST_MIN,
                            cap_s_after_feed=G.T_REST_MAX, chunk_s=G.T_CHUNK,
                            note="KE translational, of every grain (all are in the bin)"),
        profile_method="cells of d x d in (x, y); top z + r of the highest grain centred in each cell (0 if empty); "
                       "z_s = mean over the depth cells; crest = max z_s; each side: base z_b = lowest z_s between the "
                       "wall and the crest; flank fit over z_b + 0.2 (H - z_b) <= z_s <= z_b + 0.8 (H - z_b); "
                       "floor window: 0.2 H <= z_s <= 0.8 H",
        summary=summ, runs=per)
    with open(os.path.join(RES, "binpour2d_summary.json"), "w") as f:
        json.dump(out, f, indent=1)
    svg(curves, os.path.join(RES, "profiles.svg"))
    png(curves, os.path.join(RES, "profiles.png"))


if __name__ == "__main__":
    main()
