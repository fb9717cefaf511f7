#!/usr/bin/env python3
"""Figures of the runs for the states a heap passes through (dem-data/README.md, section
"States a heap passes through"): steady shear below and near jamming (flow*), the
uniaxial-strain and plane-strain shear cycles (cyc_*) and the shear reversal (rev_*).
Pure standard-library Python, no numpy; reads cell.txt (and the last atoms frame of the flow
runs for the kinetic stress).

Usage: python3 analyze_flow.py [runs-dir]    (default: runs/)  -> prints Markdown tables

Conventions (as analyze.py): p* in cell.txt are the engine's virial (contact) pressure tensor,
Pa, compression positive; p = tr(sigma)/3; q = sqrt(3 J2) from all six components; the
plane-strain form q_ps = sigma_zz - sigma_xx (z is the compressed axis of the forward
shear). True strain eps = ln(lz0 / lz) from the cell at the start of the deformation (the
relaxed state), compression of z positive; for pure shear at true rate r (x +r, z -r) the
shear rate is gamma_dot = sqrt(2 D':D') = 2 r (the ingest's definition), and the inertial
number I = gamma_dot d / sqrt(p / rho_s), d = 200 um (the number-mean diameter).
"""
import gzip
import math
import os
import re
import sys

RHO_S, D = 2500.0, 2.0e-4
STEADY_FROM = 0.6  # steady window: the last 40 % of the shear strain (as analyze.py)


def read_cell(path):
    rows = []
    with open(path) as f:
        names = f.readline().lstrip("#").split()
        for line in f:
            if line.strip():
                rows.append(dict(zip(names, map(float, line.split()))))
    return rows


def mean(xs):
    xs = list(xs)
    return sum(xs) / len(xs) if xs else float("nan")


def pres(c):
    return (c["pxx"] + c["pyy"] + c["pzz"]) / 3.0


def q_j2(c):
    j2 = ((c["pxx"] - c["pyy"]) ** 2 + (c["pyy"] - c["pzz"]) ** 2 + (c["pzz"] - c["pxx"]) ** 2) / 6.0 \
        + c["pxy"] ** 2 + c["pxz"] ** 2 + c["pyz"] ** 2
    return math.sqrt(3.0 * j2)


def phi_of(c):
    return c["mass"] / (RHO_S * c["vol"])


def slope(pts):
    """least-squares slope of (x, y) points."""
    if len(pts) < 2:
        return float("nan")
    mx, my = mean(x for x, _ in pts), mean(y for _, y in pts)
    sxx = sum((x - mx) ** 2 for x, _ in pts)
    return sum((x - mx) * (y - my) for x, y in pts) / sxx if sxx > 0 else float("nan")


def rate_of(name):
    m = re.search(r"_r([0-9.]+)$", name)
    return float(m.group(1)) if m else None


def legs(cell, key="lz"):
    """index ranges [i0, i1] of the monotonic legs of cell[key] (turning points shared); a
    leg starts where the key starts to change (rows at fixed cell before it are skipped)."""
    out, i0, sign = [], None, 0
    for i in range(1, len(cell)):
        d = cell[i][key] - cell[i - 1][key]
        s = (d > 0) - (d < 0)
        if s == 0:
            if i0 is not None and sign != 0:
                out.append((i0, i - 1))
                i0, sign = None, 0
            continue
        if i0 is None:
            i0, sign = i - 1, s
        elif s != sign:
            out.append((i0, i - 1))
            i0, sign = i - 1, s
    if i0 is not None:
        out.append((i0, len(cell) - 1))
    return out


def lz_start(cell, i0):
    """lz where the deformation leg starting at row i0 started. Inside a run the leg starts at
    a printed row; a leg that starts with the run (right after read_restart) started nprint
    steps before the first row: extrapolate ln lz linearly in time to time 0."""
    if i0 > 0 or cell[0]["time"] <= 0.0:
        return cell[i0]["lz"]
    c0, c1 = cell[0], cell[1]
    k = math.log(c1["lz"] / c0["lz"]) / (c1["time"] - c0["time"])
    return c0["lz"] * math.exp(-k * c0["time"])


def last_atoms_frame(path):
    with gzip.open(path, "rt") as f:
        text = f.read()
    block = text[text.rfind("ITEM: TIMESTEP"):].split("\n")
    step, n = int(block[1]), int(block[3])
    box = [list(map(float, block[5 + k].split()))[:2] for k in range(3)]
    names = block[8].split()[2:]
    rows = [list(map(float, l.split())) for l in block[9:9 + n]]
    return step, box, names, rows


def kinetic_pressure(run_dir, r, cell):
    """kinetic (fluctuation) pressure of the last frame: velocities minus the affine field
    v = (r (x - xc), 0, -r (z - zc)) of fix deform trate (box centre fixed), / V."""
    step, box, names, rows = last_atoms_frame(os.path.join(run_dir, "atoms.dump.gz"))
    c = {int(x["step"]): x for x in cell}.get(step)
    if c is None:
        return float("nan")
    ix = {k: names.index(k) for k in ("mass", "x", "z", "vx", "vy", "vz")}
    xc = 0.5 * (box[0][0] + box[0][1])
    zc = 0.5 * (box[2][0] + box[2][1])
    s = 0.0
    for a in rows:
        m = a[ix["mass"]]
        ux = a[ix["vx"]] - r * (a[ix["x"]] - xc)
        uz = a[ix["vz"]] + r * (a[ix["z"]] - zc)
        s += m * (ux * ux + a[ix["vy"]] ** 2 + uz * uz)
    return s / (3.0 * c["vol"])


def flow(name, run_dir, cell):
    r = rate_of(name)
    lg = legs(cell, "lz")
    # the shear leg is the last one (a compression leg in x, y, z comes first where present)
    i0, i1 = lg[-1]
    lz0 = lz_start(cell, i0)
    sh = [(math.log(lz0 / c["lz"]), c) for c in cell[i0:i1 + 1]]
    emax = sh[-1][0]
    tail = [c for e, c in sh if e >= STEADY_FROM * emax]
    half = len(tail) // 2
    p = mean(pres(c) for c in tail)
    drift = (mean(pres(c) for c in tail[half:]) - mean(pres(c) for c in tail[:half])) / p
    qj = mean(q_j2(c) for c in tail) / p
    qps = mean(c["pzz"] - c["pxx"] for c in tail) / p
    b = mean((c["pyy"] - c["pxx"]) / (c["pzz"] - c["pxx"]) for c in tail)
    phif = math.degrees(math.asin(mean(c["pzz"] - c["pxx"] for c in tail) / mean(c["pzz"] + c["pxx"] for c in tail)))
    gd = 2.0 * r
    i_num = gd * D / math.sqrt(p / RHO_S)
    pkin = kinetic_pressure(run_dir, r, cell)
    # relaxed p before the shear: the end of the fixed-cell relaxation after a compression
    # leg (decks with one), else the iso restart's state (analyze.py, README)
    relaxed = mean(pres(c) for c in cell[max(i0 - 4, 0):i0 + 1]) if len(lg) > 1 else float("nan")
    return dict(name=name, phi=phi_of(tail[-1]), r=r, emax=emax, p=p, drift=drift, qj=qj, qps=qps,
                b=b, phif=phif, I=i_num, bag=p / (RHO_S * D * D * gd * gd), pkin=pkin / p, p0=relaxed,
                eband=(STEADY_FROM * emax, emax))


def fit_window(seg, y_key, lo, hi):
    """slope of y against strain over |strain from the leg start| in [lo, hi]."""
    e0 = seg[0][0]
    return slope([(e, y) for e, y in ((e, y_key(c)) for e, c in seg) if lo <= abs(e - e0) <= hi + 1e-12])


def cycle_uni(name, cell):
    lz0 = lz_start(cell, 0)
    lg = legs(cell, "lz")
    seg = [[(math.log(lz0 / cell[i]["lz"]), cell[i]) for i in range(a, b + 1)] for a, b in lg]
    W = 0.001  # strain window for the tangent slopes (4 cell.txt intervals)
    out = dict(name=name, legs=[(s[0][0], s[-1][0]) for s in seg])
    # eps_v = eps_zz (x, y fixed): K = dp/d eps_v, M = d szz / d eps_zz
    kl_start = fit_window(seg[0], pres, 0.0, W)
    kl_end = slope([(e, pres(c)) for e, c in seg[0] if e >= seg[0][-1][0] - W])
    ml_end = slope([(e, c["pzz"]) for e, c in seg[0] if e >= seg[0][-1][0] - W])
    ku = fit_window(seg[1], pres, 0.0, W)
    mu_ = fit_window(seg[1], lambda c: c["pzz"], 0.0, W)
    kr = fit_window(seg[2], pres, 0.0, W)
    mr = fit_window(seg[2], lambda c: c["pzz"], 0.0, W)
    ku2 = fit_window(seg[3], pres, 0.0, W)
    ku_end = slope([(e, pres(c)) for e, c in seg[1] if e <= seg[1][-1][0] + W])
    # incremental lateral ratio d s_xx / d s_zz: end of loading, start of unloading
    lat = lambda pick: slope([(e, c["pxx"]) for e, c in pick]) / slope([(e, c["pzz"]) for e, c in pick])
    lat_load = lat([(e, c) for e, c in seg[0] if e >= seg[0][-1][0] - W])
    lat_unl = lat([(e, c) for e, c in seg[1] if abs(e - seg[1][0][0]) <= W + 1e-12])
    # loading slope of the virgin curve at the strain where reloading starts
    e_rl = seg[2][0][0]
    kl_at = slope([(e, pres(c)) for e, c in seg[0] if abs(e - e_rl) <= W / 2 + 1e-12])
    # reload past the previous maximum: p at the old turning strain, and the slope beyond it
    e_tp = seg[0][-1][0]
    p_tp_load = pres(seg[0][-1][1])
    p_tp_re = min(seg[2], key=lambda ec: abs(ec[0] - e_tp))[1]
    kbeyond = slope([(e, pres(c)) for e, c in seg[2] if e_tp + 0.005 <= e <= e_tp + 0.005 + W])
    kl_beyond_ref = slope([(e, pres(c)) for e, c in seg[0] if e >= e_tp - 2 * W])
    out.update(kl_start=kl_start, kl_end=kl_end, ml_end=ml_end, ku=ku, mu=mu_, kr=kr, mr=mr, ku2=ku2,
               kl_at=kl_at, p0=pres(cell[0]), p_tp_load=p_tp_load, p_tp_re=pres(p_tp_re),
               kbeyond=kbeyond, ku_end=ku_end, lat_load=lat_load, lat_unl=lat_unl, kl_beyond_ref=kl_beyond_ref, p_max=pres(seg[2][-1][1]),
               p_end=pres(cell[-1]), K_end=cell[-1]["pxx"] / cell[-1]["pzz"],
               K_load=seg[0][-1][1]["pxx"] / seg[0][-1][1]["pzz"],
               K_unl=seg[1][-1][1]["pxx"] / seg[1][-1][1]["pzz"])
    return out


def cycle_ps(name, cell, W=0.0015):
    """plane-strain shear cycle: G_ps = d q_ps / d eps (q_ps = szz - sxx) at the starts of
    the legs and at the end of the first loading."""
    lz0 = lz_start(cell, 0)
    lg = legs(cell, "lz")
    seg = [[(math.log(lz0 / cell[i]["lz"]), cell[i]) for i in range(a, b + 1)] for a, b in lg]
    qps = lambda c: c["pzz"] - c["pxx"]
    g = [fit_window(s, qps, 0.0, W) for s in seg]
    g_end = slope([(e, qps(c)) for e, c in seg[0] if e >= seg[0][-1][0] - W])
    # strain after the start of reloading at which the stress ratio is back to its value at
    # the first turning point
    eta_tp = qps(seg[0][-1][1]) / pres(seg[0][-1][1])
    back = next((e - seg[2][0][0] for e, c in seg[2] if qps(c) / pres(c) >= eta_tp), float("nan"))
    return dict(name=name, legs=[(s[0][0], s[-1][0]) for s in seg], g=g, g_end=g_end,
                eta=[(qps(s[0][1]) / pres(s[0][1]), qps(s[-1][1]) / pres(s[-1][1])) for s in seg],
                p=[(pres(s[0][1]), pres(s[-1][1]), min(pres(c) for _, c in s)) for s in seg],
                back=back, eta_tp=eta_tp)


def reversal(name, cell, eta_cs):
    lz0 = lz_start(cell, 0)
    lg = legs(cell, "lz")
    seg = [[(math.log(lz0 / cell[i]["lz"]), cell[i]) for i in range(a, b + 1)] for a, b in lg]
    eta = lambda c: (c["pzz"] - c["pxx"]) / pres(c)
    res = []
    for k, s in enumerate(seg):
        e0 = s[0][0]
        sg = 1.0 if s[-1][0] > e0 else -1.0  # direction of this leg
        after = {}
        for de in (0.0, 0.0025, 0.005, 0.01, 0.02, 0.05):
            c = min(s, key=lambda ec: abs(abs(ec[0] - e0) - de))[1]
            after[de] = eta(c)
        to = {}
        for frac in (0.5, 0.9, 0.95):
            to[frac] = next((abs(e - e0) for e, c in s if sg * eta(c) >= frac * eta_cs), float("nan"))
        pmin = min(s, key=lambda ec: pres(ec[1]))
        res.append(dict(e0=e0, e1=s[-1][0], sg=sg, after=after, to=to, p0=pres(s[0][1]),
                        pmin=pres(pmin[1]), e_pmin=abs(pmin[0] - e0), p1=pres(s[-1][1]),
                        eta1=eta(s[-1][1])))
    return res


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "runs")
    runs = sorted(os.listdir(root))
    done = lambda n: os.path.exists(os.path.join(root, n, "contacts.dump.gz"))
    cells = {n: read_cell(os.path.join(root, n, "cell.txt")) for n in runs if done(n)}

    fl = [flow(n, os.path.join(root, n), cells[n]) for n in runs if n.startswith("flow") and n in cells]
    fl.sort(key=lambda x: (x["phi"], x["r"]))
    print("### Steady plane-strain shear at constant volume (flow*)\n")
    print(f"Steady window: the last {1 - STEADY_FROM:.0%} of the shear strain; drift = change of p between "
          "its two halves / p; Bagnold coefficient p / (rho_s d^2 gamma_dot^2) = 1/I^2; P_kin/p: kinetic "
          "(fluctuation) pressure of the last frame, not in p (the virial is the contact stress).\n")
    print("| run | phi | r (1/s) | gamma_dot = 2r (1/s) | strain | relaxed p before shear (Pa) | steady p (Pa) | drift | I | q/p (sqrt(3 J2)) | (s_zz - s_xx)/p | plane-strain phi_f (deg) | b | p/(rho_s d^2 gamma_dot^2) | P_kin/p |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for x in fl:
        print(f"| {x['name']} | {x['phi']:.4f} | {x['r']:g} | {2 * x['r']:g} | {x['emax']:.2f} | {'iso' if x['p0'] != x['p0'] else format(x['p0'], '.2g')} | {x['p']:.4g} | {x['drift']:+.2f} | {x['I']:.3g} | {x['qj']:.3f} | {x['qps']:.3f} | {x['phif']:.1f} | {x['b']:.2f} | {x['bag']:.3g} | {x['pkin']:.1e} |")
    print()

    for n in runs:
        if n.startswith("cyc_uni") and n in cells:
            u = cycle_uni(n, cells[n])
            print(f"### {n}: uniaxial-strain cycle (eps_v = eps_zz; K = dp/d eps_v, M = d s_zz / d eps_zz, slopes over the first 0.001 of a leg, or the last 0.001 before a turning point)\n")
            print("legs (eps_zz from -> to): " + ", ".join(f"{a:.4f} -> {b:.4f}" for a, b in u["legs"]) + "\n")
            print("| quantity | value |")
            print("|---|---|")
            rows = [
                ("p at the first row (iso relaxed 0.60: 9098 Pa)", f"{u['p0']:.4g} Pa"),
                ("virgin loading K at the start", f"{u['kl_start']:.4g} Pa"),
                ("virgin loading K at the end of loading (eps 0.03), M there", f"{u['kl_end']:.4g} Pa, {u['ml_end']:.4g} Pa"),
                ("p, K0 = s_xx/s_zz at the end of loading", f"{u['p_tp_load']:.4g} Pa, {u['K_load']:.3f}"),
                ("unloading K at its start, M", f"{u['ku']:.4g} Pa ({u['ku'] / u['kl_end']:.1f} x loading), {u['mu']:.4g} Pa ({u['mu'] / u['ml_end']:.1f} x)"),
                ("incremental lateral ratio d s_xx / d s_zz: end of loading, start of unloading", f"{u['lat_load']:.3f}, {u['lat_unl']:.3f}"),
                ("unloading K at its end (eps 0.015)", f"{u['ku_end']:.4g} Pa"),
                ("K0 at the end of the first unloading", f"{u['K_unl']:.3f}"),
                ("reloading K at its start, M", f"{u['kr']:.4g} Pa ({u['kr'] / u['kl_end']:.1f} x loading at eps 0.03; virgin loading at the same strain: {u['kl_at']:.4g} Pa), {u['mr']:.4g} Pa ({u['mr'] / u['ml_end']:.1f} x)"),
                ("p at eps 0.03: loading, reloading", f"{u['p_tp_load']:.4g} Pa, {u['p_tp_re']:.4g} Pa"),
                ("reloading K 0.005 past the previous maximum", f"{u['kbeyond']:.4g} Pa (loading slope before the maximum {u['kl_beyond_ref']:.4g} Pa)"),
                ("p at the maximum (eps 0.05)", f"{u['p_max']:.4g} Pa"),
                ("second unloading K at its start", f"{u['ku2']:.4g} Pa"),
                ("p and K0 back at eps 0", f"{u['p_end']:.4g} Pa, {u['K_end']:.3f}"),
            ]
            for a, b in rows:
                print(f"| {a} | {b} |")
            print()
    for n in runs:
        if n.startswith("cyc_ps") and n in cells:
            c = cycle_ps(n, cells[n])
            print(f"### {n}: plane-strain shear cycle (G_ps = d(s_zz - s_xx)/d eps over the first 0.0015 of each leg)\n")
            print("| leg | eps from -> to | G_ps at the leg start (Pa) | eta = q_ps/p start -> end | p start -> end, min (Pa) |")
            print("|---|---|---|---|---|")
            for k, ((a, b), g, (e0, e1), (p0, p1, pm)) in enumerate(zip(c["legs"], c["g"], c["eta"], c["p"])):
                print(f"| {k + 1} | {a:.4f} -> {b:.4f} | {g:.4g} | {e0:+.3f} -> {e1:+.3f} | {p0:.4g} -> {p1:.4g}, {pm:.4g} |")
            print(f"\nHertzian scaling G ~ p^(1/3): G_ps / p_start^(1/3) relative to leg 1: "
          + ", ".join(f"{(g / pp[0] ** (1 / 3)) / (c['g'][0] / c['p'][0][0] ** (1 / 3)):.2f}" for g, pp in zip(c["g"], c["p"])))
    print(f"\nloading tangent at the end of leg 1: {c['g_end']:.4g} Pa (unloading start / it: {c['g'][1] / c['g_end']:.1f}); unloading / initial-loading stiffness "
                  f"{c['g'][1] / c['g'][0]:.2f}, reloading / initial {c['g'][2] / c['g'][0]:.2f}, second unloading / initial {c['g'][3] / c['g'][0]:.2f}; "
                  f"reloading needs {c['back']:.4f} of strain to get back to the stress ratio of the first turning point ({c['eta_tp']:.3f})\n")
    # critical-state ratio: the steady q_ps/p of ps60_r20 (same packing and rate), from cell.txt
    eta_cs = float("nan")
    if "ps60_r20" in cells:
        cl = cells["ps60_r20"]
        tail = cl[int(STEADY_FROM * len(cl)):]
        eta_cs = mean(c["pzz"] - c["pxx"] for c in tail) / mean(pres(c) for c in tail)
    for n in runs:
        if n.startswith("rev_") and n in cells:
            res = reversal(n, cells[n], eta_cs)
            print(f"### {n}: shear reversal (eta = (s_zz - s_xx)/p, signed; critical-state |eta| = {eta_cs:.3f} from ps60_r20)\n")
            print("| leg | eps from -> to | eta at the leg start, +0.0025, +0.005, +0.01, +0.02, +0.05 of strain | strain to 50 / 90 / 95 % of the critical ratio (in the leg's direction) | p start, min (at strain), end (Pa) | eta at the end |")
            print("|---|---|---|---|---|---|")
            for k, x in enumerate(res):
                a = ", ".join(f"{v:+.3f}" for v in x["after"].values())
                t = " / ".join(f"{v:.4f}" for v in x["to"].values())
                print(f"| {k + 1} | {x['e0']:+.4f} -> {x['e1']:+.4f} | {a} | {t} | {x['p0']:.4g}, {x['pmin']:.4g} (+{x['e_pmin']:.4f}), {x['p1']:.4g} | {x['eta1']:+.3f} |")
            print()


if __name__ == "__main__":
    main()
