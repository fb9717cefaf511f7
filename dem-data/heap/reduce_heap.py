#!/usr/bin/env python3
"""Reduce the heap runs of dem-data/heap: surface profiles, angles of repose, summary.

For every results/heap_<run>/ that has final.dump.gz (see run_heap.sh):
  - grains on the plate: all grains with z > 0 (centre above the plate top face z = 0);
    grains that flowed off and are still falling (z < 0) are left out;
  - surface profile z_s(x): the plate x in [-W/2, W/2] is cut into bins of width d_mean,
    the periodic depth into DEPTH_D cells of width d_mean (so cells of d x d); in each cell
    the top of the highest grain whose centre lies in it (z + r; 0 for an empty cell); z_s
    of a bin is the mean over its depth cells.  Written as profile.csv
    (x_m, z_surface_m, z_envelope_m = max over the depth, n_grains);
  - heap height H = max z_s; crest = bin of the maximum; for each flank (bins left / right
    of the crest) a least-squares line through the bins with 0.2 H <= z_s <= 0.8 H; angle =
    atan(|slope|);
  - mass on the plate, base width, bulk packing = mass / (rho_s * area under z_s * depth).
Writes results/heap_summary.json, results/profiles.svg and results/profiles.png (both drawn
with the standard library: no numpy or matplotlib on this machine).  Usage: python3 reduce_heap.py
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
import gen_heap as G  # noqa: E402  (parameters: one source of truth)

RES = os.path.join(HERE, "test", "results") if G.TEST else os.path.join(HERE, "results")
FIT_LO, FIT_HI = 0.2, 0.8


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


def profile(atoms, g):
    d, W, D = g["d"], g["W"], g["D"]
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
    # standard error of the slope
    se = math.sqrt(sum(r * r for r in res) / max(n - 2, 1) / sxx) if n > 2 else float("nan")
    return a, b, rms, se


def flank_fit(xs, zs, H, side, icrest, lo=FIT_LO, hi=FIT_HI):
    sel = range(0, icrest) if side == "left" else range(icrest + 1, len(xs))
    pts = [(xs[i], zs[i]) for i in sel if lo * H <= zs[i] <= hi * H]
    x = [p[0] for p in pts]
    z = [p[1] for p in pts]
    a, b, rms, se = linfit(x, z)
    ang = math.degrees(math.atan(abs(b)))
    ang_se = math.degrees(se / (1 + b * b))
    return dict(intercept_m=a, slope=b, angle_deg=ang, angle_stderr_deg=ang_se, n_bins=len(x),
                x_range_m=[min(x), max(x)], rms_residual_m=rms)


def log_info(run_dir):
    with gzip.open(os.path.join(run_dir, "log.liggghts.gz"), "rt") as f:
        txt = f.read()
    ver = next((ln for ln in txt.split("\n") if ln.startswith("LIGGGHTS (")), "")
    m = re.search(r"^SETTLED t = (\S+) s natoms (\S+) ztop (\S+) vmax (\S+)", txt, re.M)
    e = re.search(r"^END t = (\S+) s \(released at (\S+) s\) natoms (\S+) vmax_on_plate (\S+) "
                  r"ke_on_plate/\(m g ztop\) (\S+)", txt, re.M)
    steps = sum(int(s) for s in re.findall(r"for (\d+) steps", txt))
    capped = bool(re.search(r"^CAP REACHED", txt, re.M))
    return dict(version=ver, steps=steps, capped=capped,
                t_settled_s=float(m.group(1)) if m else None,
                settle_vmax_m_s=float(m.group(4)) if m else None,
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
    for tag, d, seed in G.RUNS:
        if tag == run:
            return d, seed
    raise KeyError(run)


def reduce_run(run, tim):
    rd = os.path.join(RES, f"heap_{run}")
    d, seed = deck_params(run)
    g = G.geometry(d)
    g["d"] = d
    step, atoms = read_dump(os.path.join(rd, "final.dump.gz"))
    on = [a for a in atoms if a["z"] > 0.0]
    xs, zs, env, cnt, bw = profile(on, g)
    with open(os.path.join(rd, "profile.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["x_m", "z_surface_m", "z_envelope_m", "n_grains"])
        for row in zip(xs, zs, env, cnt):
            w.writerow([f"{row[0]:.6e}", f"{row[1]:.6e}", f"{row[2]:.6e}", row[3]])
    H = max(zs)
    ic = zs.index(H)
    left = flank_fit(xs, zs, H, "left", ic)
    right = flank_fit(xs, zs, H, "right", ic)
    mass = sum(a["m"] for a in on)
    area = sum(zs) * bw
    # secondary, integral measures (robust to single grains on the crest):
    #  - height angle atan(H / (W/2)) (a triangle over the whole plate; H is the top of one
    #    grain, so this is biased high); fit-window sensitivity of the flank fits
    ang_h = math.degrees(math.atan(H / (g["W"] / 2)))
    windows = {}
    for lo, hi in ((0.1, 0.9), (0.3, 0.7), (0.2, 0.6), (0.4, 0.8)):
        fl, fr = flank_fit(xs, zs, H, "left", ic, lo, hi), flank_fit(xs, zs, H, "right", ic, lo, hi)
        windows[f"{lo:g}-{hi:g}H"] = dict(left=fl["angle_deg"], right=fr["angle_deg"],
                                           mean=0.5 * (fl["angle_deg"] + fr["angle_deg"]))
    phi = mass / (G.RHO_S * area * g["D"])
    occupied = [x for x, z in zip(xs, zs) if z >= 0.5 * d]
    base_w = (max(occupied) - min(occupied) + bw) if occupied else 0.0
    grain_extent = max(a["x"] + a["r"] for a in on) - min(a["x"] - a["r"] for a in on)
    # settled block (before release)
    # (block.dump.gz is shipped for s1 and d1_s1 only, size budget; block_stats.json caches
    # these figures, written while the dump was there)
    info = log_info(rd)
    bpath, bjson = os.path.join(rd, "block.dump.gz"), os.path.join(rd, "block_stats.json")
    if os.path.exists(bpath):
        _, blk = read_dump(bpath)
        bxs, bzs, _, _, _ = profile(blk, g)
        mid = [z for x, z in zip(bxs, bzs) if abs(x) <= 0.4 * g["W"]]
        hb = sum(mid) / len(mid)
        bmass = sum(a["m"] for a in blk)
        block = dict(grains=len(blk), mass_kg=bmass, height_m=hb,
                     height_note="mean z_s over |x| <= 0.4 W of the settled block",
                     solid_fraction=bmass / (G.RHO_S * g["W"] * g["D"] * hb),
                     t_settled_s=info["t_settled_s"], settle_vmax_m_s=info["settle_vmax_m_s"])
        with open(bjson, "w") as f:
            json.dump(block, f, indent=1)
    else:
        with open(bjson) as f:
            block = json.load(f)
    t = tim.get(run, {})
    # drift check: the same reduction on the frame 1.0 s (scaled) after release, if written
    snap = None
    sp = os.path.join(rd, "heap_t1.dump.gz")
    if os.path.exists(sp):
        sstep, satoms = read_dump(sp)
        son = [a for a in satoms if a["z"] > 0.0]
        sx, sz, _, _, _ = profile(son, g)
        sH = max(sz)
        sic = sz.index(sH)
        sl, sr = flank_fit(sx, sz, sH, "left", sic), flank_fit(sx, sz, sH, "right", sic)
        snap = dict(step=sstep, time_after_release_s=G.T_SNAP * g["tscale"], grains_on_plate=len(son),
                    heap_height_H_m=sH, angle_left_deg=sl["angle_deg"], angle_right_deg=sr["angle_deg"],
                    angle_mean_deg=0.5 * (sl["angle_deg"] + sr["angle_deg"]))
    if info["capped"]:
        stop = "cap reached (not at rest by the criterion)"
    elif info["final_vmax_on_plate_m_s"] is not None and info["final_vmax_on_plate_m_s"] < G.V_STOP:
        stop = "rest: max speed on the plate < %g m/s" % G.V_STOP
    else:
        stop = "rest: KE on the plate < %g m g ztop" % G.KE_STOP
    apex = (right["intercept_m"] - left["intercept_m"]) / (left["slope"] - right["slope"])
    return dict(
        run=run, insertion_seed=seed, d_mean_m=d,
        angle_left_deg=left["angle_deg"], angle_right_deg=right["angle_deg"],
        angle_mean_deg=0.5 * (left["angle_deg"] + right["angle_deg"]),
        fit_left=left, fit_right=right, fit_window_sensitivity_deg=windows,
        angle_from_height_deg=ang_h,
        heap_height_H_m=H, heap_height_H_over_d=H / d, crest_x_m=xs[ic],
        apex_of_fitted_lines_m=[apex, left["intercept_m"] + left["slope"] * apex],
        base_width_m=base_w, base_width_note="x extent of the bins with z_s >= 0.5 d",
        grain_extent_x_m=grain_extent,
        mass_on_plate_kg=mass, grains_on_plate=len(on), grains_in_final_dump=len(atoms),
        area_under_profile_m2=area, bulk_packing=phi,
        final_max_speed_on_plate_m_s=max(a["v"] for a in on),
        block_settled=block,
        t_release_s=info["t_release_s"], t_end_s=info["t_end_s"],
        time_after_release_s=(info["t_end_s"] - info["t_release_s"]) if info["t_end_s"] else None,
        stop=stop, snapshot_1s_after_release=snap,
        final_vmax_on_plate_m_s=info["final_vmax_on_plate_m_s"],
        final_ke_on_plate_over_m_g_ztop=info["final_ke_rel"],
        final_step=step, steps=info["steps"], wall_time_s=float(t["wall_s"]) if t else None,
        grains_inserted=block["grains"], liggghts_version=info["version"],
        geometry=dict(plate_width_W_m=g["W"], plate_x_m=[-g["W"] / 2, g["W"] / 2],
                      slab_depth_m=g["D"], target_block_height_m=g["HB"],
                      block_width_m=g["W"], diameters_m=g["diams"], dt_s=g["dt"],
                      rayleigh_time_smallest_s=g["dt_rayleigh"], dt_over_rayleigh=g["dt"] / g["dt_rayleigh"]),
    ), (xs, zs, left, right, d)


def svg(curves, path):
    """profiles (all runs overlaid) with the fitted flank lines, in units of d."""
    Wd = G.W_D
    sx, sy = 14.0, 14.0
    w, h = int((Wd + 8) * sx), int(30 * sy)
    X = lambda x: (x + Wd / 2 + 4) * sx  # noqa: E731
    Y = lambda z: h - (z + 3) * sy  # noqa: E731
    col = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"]
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">',
           f'<rect width="{w}" height="{h}" fill="white"/>',
           f'<line x1="{X(-Wd / 2)}" y1="{Y(0)}" x2="{X(Wd / 2)}" y2="{Y(0)}" stroke="black" stroke-width="3"/>']
    for k in range(0, 26, 5):
        out.append(f'<line x1="{X(-Wd / 2) - 5}" y1="{Y(k)}" x2="{X(-Wd / 2)}" y2="{Y(k)}" stroke="black"/>'
                   f'<text x="{X(-Wd / 2) - 30}" y="{Y(k) + 4}">{k}</text>')
    for n, (run, xs, zs, left, right, d) in enumerate(curves):
        c = col[n % len(col)]
        pts = " ".join(f"{X(x / d):.1f},{Y(z / d):.1f}" for x, z in zip(xs, zs))
        dash = ' stroke-dasharray="6,3"' if run.startswith("d1") else ""
        out.append(f'<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="1.5"{dash}/>')
        for fit in (left, right):
            x0, x1 = fit["x_range_m"]
            a, b = fit["intercept_m"], fit["slope"]
            out.append(f'<line x1="{X(x0 / d):.1f}" y1="{Y((a + b * x0) / d):.1f}" x2="{X(x1 / d):.1f}" '
                       f'y2="{Y((a + b * x1) / d):.1f}" stroke="{c}" stroke-width="4" opacity="0.4"/>')
        out.append(f'<text x="{X(Wd / 2) - 230}" y="{20 + 16 * n}" fill="{c}">{run}: '
                   f'{left["angle_deg"]:.1f} / {right["angle_deg"]:.1f} deg</text>')
    out.append(f'<text x="{X(-Wd / 2)}" y="{h - 8}">x/d from -W/2 to W/2 (W = {Wd:g} d); z_s/d; '
               'thick lines: 20-80 % H fits; dashed: d = 1 mm</text></svg>')
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def png(curves, path):
    """the same figure as a plain-stdlib PNG (no text: colours and axes as in profiles.svg;
    grid lines every 5 d; the plate is the black bar at z = 0)."""
    import struct
    import zlib
    Wd, sc = G.W_D, 16
    w, h = int((Wd + 8) * sc), int(22 * sc)
    img = [[(255, 255, 255)] * w for _ in range(h)]
    X = lambda x: int(round((x + Wd / 2 + 4) * sc))  # noqa: E731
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
        line(X(-Wd / 2), Y(k), X(Wd / 2), Y(k), grey)
    for k in range(-25, 26, 5):
        line(X(k), Y(0), X(k), Y(20), grey)
    line(X(-Wd / 2), Y(0) + 2, X(Wd / 2), Y(0) + 2, (0, 0, 0), 1)
    col = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189), (255, 127, 14), (140, 86, 75)]
    for n, (run, xs, zs, left, right, d) in enumerate(curves):
        c = col[n % len(col)]
        light = tuple(int(v + (255 - v) * 0.55) for v in c)
        for fit in (left, right):
            x0, x1 = fit["x_range_m"]
            a, b = fit["intercept_m"], fit["slope"]
            line(X(x0 / d), Y((a + b * x0) / d), X(x1 / d), Y((a + b * x1) / d), light, 2)
    for n, (run, xs, zs, left, right, d) in enumerate(curves):
        c = col[n % len(col)]
        for k in range(len(xs) - 1):
            line(X(xs[k] / d), Y(zs[k] / d), X(xs[k + 1] / d), Y(zs[k + 1] / d), c, 0)
    raw = b"".join(b"\x00" + bytes(v for px in row for v in px) for row in img)

    def chunk(t, data):
        return struct.pack(">I", len(data)) + t + data + struct.pack(">I", zlib.crc32(t + data) & 0xffffffff)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def main():
    tim = timings()
    runs = [tag for tag, _, _ in G.RUNS if os.path.exists(os.path.join(RES, f"heap_{tag}", "final.dump.gz"))]
    per, curves = {}, []
    for run in runs:
        s, (xs, zs, left, right, d) = reduce_run(run, tim)
        per[run] = s
        curves.append((run, xs, zs, left, right, d))
        print(f"{run}: left {s['angle_left_deg']:.2f} right {s['angle_right_deg']:.2f} mean "
              f"{s['angle_mean_deg']:.2f} deg (height {s['angle_from_height_deg']:.2f}; "
              f"windows " + " ".join(f"{k} {v['mean']:.2f}" for k, v in
              s['fit_window_sensitivity_deg'].items()) + f"), H {s['heap_height_H_m'] * 1e3:.2f} mm, phi {s['bulk_packing']:.3f}, "
              f"{s['grains_on_plate']} grains, {s['stop']}, wall {s['wall_time_s']} s")
    prod = [r for r in runs if not r.startswith("d1")]
    summ = {}
    if prod:
        means = [per[r]["angle_mean_deg"] for r in prod]
        flanks = [per[r][k] for r in prod for k in ("angle_left_deg", "angle_right_deg")]
        summ = dict(
            production_runs=prod, d_mean_m=per[prod[0]]["d_mean_m"],
            angle_of_repose_deg_mean_over_seeds=statistics.mean(means),
            angle_of_repose_deg_std_over_seeds=statistics.stdev(means) if len(means) > 1 else None,
            angle_of_repose_deg_mean_over_flanks=statistics.mean(flanks),
            angle_of_repose_deg_std_over_flanks=statistics.stdev(flanks) if len(flanks) > 1 else None,
            n_seeds=len(prod), std_note="sample standard deviation (n - 1)",
            heap_height_mean_m=statistics.mean(per[r]["heap_height_H_m"] for r in prod),
            angle_from_height_deg_mean=statistics.mean(per[r]["angle_from_height_deg"] for r in prod),
            mass_on_plate_mean_kg=statistics.mean(per[r]["mass_on_plate_kg"] for r in prod),
            bulk_packing_mean=statistics.mean(per[r]["bulk_packing"] for r in prod),
        )
    scale = [r for r in runs if r.startswith("d1")]
    if scale:
        summ["scale_check"] = {r: dict(d_mean_m=per[r]["d_mean_m"], angle_mean_deg=per[r]["angle_mean_deg"],
                                       angle_left_deg=per[r]["angle_left_deg"],
                                       angle_right_deg=per[r]["angle_right_deg"],
                                       angle_from_height_deg=per[r]["angle_from_height_deg"],
                                       stiffness_number_E_over_rho_g_d=G.E_YOUNG / (G.RHO_S * G.G * per[r]["d_mean_m"]))
                               for r in scale}
        sm = [per[r]["angle_mean_deg"] for r in scale]
        summ["scale_check_mean_deg"] = statistics.mean(sm)
        summ["scale_check_std_deg"] = statistics.stdev(sm) if len(sm) > 1 else None
    out = dict(
        description="DEM angle of repose of the dem-data material, released block on a finite plate "
                    "(dem-data/heap/README.md). SI units.",
        material=dict(E_Pa=G.E_YOUNG, nu=G.NU, restitution=G.REST, sliding_friction=G.MU,
                      rolling_friction_epsd2=G.MU_R, rho_s_kg_m3=G.RHO_S, diameter_ratio=list(G.DIAM_RATIO),
                      pair_style="gran model hertz tangential history rolling_friction epsd2",
                      gravity_m_s2=G.G,
                      stiffness_number_E_over_rho_g_d_at_2mm=G.E_YOUNG / (G.RHO_S * G.G * 2e-3)),
        walls=dict(plate="fix mesh/surface (ASCII STL, flat, z = 0, x in [-W/2, W/2], y over the periodic depth) + "
                         "fix wall/gran model hertz tangential history rolling_friction epsd2; same material as the "
                         "grains (type 1: E, nu, e 0.9, mu 0.4, mu_r 0.12); geometrically smooth",
                   side_walls="two fix wall/gran primitive xplane at x = -W/2 and +W/2 (same model and material), "
                              "removed together (unfix) at release",
                   off_plate="grains with z < %g d are deleted (delete_atoms region) every %g s (at d = 2 mm)"
                             % (G.Z_DELETE_D, G.T_CHUNK)),
        rest_criterion=dict(vmax_on_plate_m_s=G.V_STOP, or_ke_on_plate_over_m_g_ztop=G.KE_STOP,
                            checked_after_release_s=G.T_REL_MIN, cap_after_release_s=G.T_REL_MAX,
                            note="times scale with sqrt(d / 2 mm); KE is translational"),
        profile_method="cells of d x d in (x, y); top z + r of the highest grain centred in each cell (0 if "
                       "empty); z_s = mean over the depth cells; flank fits over 0.2 H <= z_s <= 0.8 H each side "
                       "of the crest",
        summary=summ, runs=per)
    with open(os.path.join(RES, "heap_summary.json"), "w") as f:
        json.dump(out, f, indent=1)
    svg(curves, os.path.join(RES, "profiles.svg"))
    png(curves, os.path.join(RES, "profiles.png"))
    if summ.get("angle_of_repose_deg_mean_over_seeds") is not None:
        print(f"angle of repose: {summ['angle_of_repose_deg_mean_over_seeds']:.2f} +- "
              f"{summ['angle_of_repose_deg_std_over_seeds'] or float('nan'):.2f} deg over seeds; "
              f"{summ['angle_of_repose_deg_mean_over_flanks']:.2f} +- "
              f"{summ['angle_of_repose_deg_std_over_flanks'] or float('nan'):.2f} over flanks")


if __name__ == "__main__":
    main()
