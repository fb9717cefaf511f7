#!/usr/bin/env python3
"""Summarise the dem-data runs from their cell.txt (and contact dumps): the figures quoted
in dem-data/README.md. Pure standard-library Python, no numpy.

Usage: python3 analyze.py [runs-dir]    (default: runs/)  -> prints a Markdown summary
(the figures of the flow*, cyc_* and rev_* runs: analyze_flow.py)

Conventions: p* in cell.txt are the engine's virial pressure tensor (Pa, compression
positive). Inertial number I = gamma_dot d / sqrt(P / rho_s) with d = 200 um and
gamma_dot = sqrt(2 D:D) (pure shear at true rate r on x and -r on z: gamma_dot = 2 r;
simple shear at engineering rate g: gamma_dot = g; two-plane shear g in xy and yz:
gamma_dot = sqrt(2) g).
"""
import gzip
import math
import os
import re
import sys

RHO_S, D = 2500.0, 2.0e-4


def read_cell(path):
    rows = []
    with open(path) as f:
        names = f.readline().lstrip("#").split()
        for line in f:
            if line.strip():
                rows.append(dict(zip(names, map(float, line.split()))))
    return rows


def derived(r):
    p = (r["pxx"] + r["pyy"] + r["pzz"]) / 3.0
    return p, r["mass"] / (RHO_S * r["vol"])


def mean(xs):
    return sum(xs) / len(xs) if xs else float("nan")


def frames(path):
    """yield (step, box lines, column names, rows) of a gzip LAMMPS dump (local or atoms)."""
    with gzip.open(path, "rt") as f:
        lines = f.read().split("\n")
    i = 0
    while i < len(lines):
        if lines[i].startswith("ITEM: TIMESTEP"):
            step, n = int(lines[i + 1]), int(lines[i + 3])
            box = [list(map(float, lines[i + 5 + k].split())) for k in range(3)]
            names = lines[i + 8].split()[2:]
            rows = [list(map(float, l.split())) for l in lines[i + 9:i + 9 + n]]
            yield step, box, names, rows
            i += 9 + n
        else:
            i += 1


def love_weber_check(run_dir, cell):
    """largest relative difference |LW - virial| / max|virial| over the frames."""
    by_step = {int(r["step"]): r for r in cell}
    worst, zsum, nfr, njam = 0.0, 0.0, 0, 0
    lmp = os.path.basename(run_dir).startswith("lmp_")
    for step, box, names, rows in frames(os.path.join(run_dir, "contacts.dump.gz")):
        c = by_step.get(step)
        if c is None:
            continue
        nfr += 1
        s = [[0.0] * 3 for _ in range(3)]
        for r in rows:
            if lmp:  # index id1 id2 dist fn(3) ft(3) |ft| fr(3) |fr| twist branch(3)
                b, f = r[16:19], [r[4 + k] + r[7 + k] for k in range(3)]
            else:  # pos1(3) pos2(3) id1 id2 periodic force(3); orthogonal cell
                L = [c["lx"], c["ly"], c["lz"]]
                b = [r[k] - r[3 + k] for k in range(3)]
                b = [b[k] - L[k] * round(b[k] / L[k]) for k in range(3)]
                f = r[9:12]
            for a in range(3):
                for k in range(3):
                    s[a][k] += b[a] * f[k]
        v = c["vol"]
        lw = [s[0][0] / v, s[1][1] / v, s[2][2] / v, s[0][1] / v, s[0][2] / v, s[1][2] / v]
        ref = [c[k] for k in ("pxx", "pyy", "pzz", "pxy", "pxz", "pyz")]
        scale = max(abs(x) for x in ref) or 1.0
        if (ref[0] + ref[1] + ref[2]) / 3.0 < 100.0:
            continue  # unjammed frame: near-zero stress, a relative difference means nothing
        worst = max(worst, max(abs(a - b) for a, b in zip(lw, ref)) / scale)
        zsum += 2.0 * len(rows) / c["natoms"]
        njam += 1
    return worst, (zsum / njam if njam else float("nan")), nfr


def overlaps(run_dir):
    """mean and max contact overlap / d (d = 200 um) in the last frame."""
    lmp = os.path.basename(run_dir).startswith("lmp_")
    rad = None
    for step, box, names, rows in frames(os.path.join(run_dir, "atoms.dump.gz")):
        col = names.index("diameter" if lmp else "radius")
        f = 0.5 if lmp else 1.0
        rad = {int(r[0]): r[col] * f for r in rows}
        last = step
    ov = []
    for step, box, names, rows in frames(os.path.join(run_dir, "contacts.dump.gz")):
        if step != last:
            continue
        for r in rows:
            if lmp:
                i, j, dist = int(r[1]), int(r[2]), r[3]
            else:
                L = [box[k][1] - box[k][0] for k in range(3)]
                b = [r[k] - r[3 + k] for k in range(3)]
                b = [b[k] - L[k] * round(b[k] / L[k]) for k in range(3)]
                i, j, dist = int(r[6]), int(r[7]), math.sqrt(sum(x * x for x in b))
            ov.append((rad[i] + rad[j] - dist) / D)
    return (mean(ov), max(ov)) if ov else (float("nan"), float("nan"))


def layout_check(run_dir, cell):
    """contract checks: steps strictly increasing, frames identical in both dumps and each a
    cell.txt row, constant grain count, deck present. Returns a list of problems."""
    bad = []
    steps = [int(r["step"]) for r in cell]
    if any(b <= a for a, b in zip(steps, steps[1:])):
        bad.append("cell.txt steps not strictly increasing")
    fa = [st for st, _, _, _ in frames(os.path.join(run_dir, "atoms.dump.gz"))]
    fc = [st for st, _, _, _ in frames(os.path.join(run_dir, "contacts.dump.gz"))]
    if fa != fc:
        bad.append(f"frame steps differ: atoms {fa} contacts {fc}")
    if not set(fa) <= set(steps):
        bad.append(f"frames without cell row: {sorted(set(fa) - set(steps))}")
    if len({r["natoms"] for r in cell}) != 1:
        bad.append("grain count changes")
    name = os.path.basename(run_dir)
    if not os.path.exists(os.path.join(run_dir, f"in.{name}")):
        bad.append("deck missing")
    return bad


def rate_of(name):
    m = re.search(r"_r([0-9.]+)$", name)
    return float(m.group(1)) if m else None


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "runs")
    runs = sorted(os.listdir(root))
    out = ["| run | cell.txt rows | frames | phi range | P range (Pa) | figures | LW vs virial (max rel., frames with P > 100 Pa) | Z (those frames) | overlap/d mean, max (last frame) |",
           "|---|---|---|---|---|---|---|---|---|"]
    for name in runs:
        d = os.path.join(root, name)
        if not os.path.exists(os.path.join(d, "contacts.dump.gz")):
            continue  # not finished (run_all.sh gzips the dumps when the engine is done)
        cell = read_cell(os.path.join(d, "cell.txt"))
        ps, phis = zip(*(derived(r) for r in cell))
        problems = layout_check(d, cell)
        if problems:
            print(f"{name}: " + "; ".join(problems), file=sys.stderr)
        lw, z, nfr = love_weber_check(d, cell)
        fig = ""
        if name in ("iso", "lmp_iso"):
            # relaxed states: the last row of each constant-volume stretch
            relaxed = {}
            for a, b in zip(cell, cell[1:]):
                if abs(a["vol"] - b["vol"]) < 1e-12 * a["vol"]:
                    relaxed[round(derived(b)[1], 3)] = derived(b)[0]
            fig = "relaxed P: " + ", ".join(f"phi {k:.3f}: {v:.4g} Pa" for k, v in sorted(relaxed.items()))
            # jamming point from Hertz scaling P^(2/3) ~ (phi - phi_J) on the compression
            # branch with 100 Pa < P < max/2 (quasi-static part above jamming)
            pmax = max(ps)
            pts = [(f, p ** (2.0 / 3.0)) for p, f, a, b in zip(ps, phis, cell, cell[1:] + cell[-1:])
                   if 100.0 < p < pmax * 0.9 and abs(a["vol"] - b["vol"]) > 1e-12 * a["vol"]]
            if len(pts) > 3:
                mx, my = mean([x for x, _ in pts]), mean([y for _, y in pts])
                sl = sum((x - mx) * (y - my) for x, y in pts) / sum((x - mx) ** 2 for x, _ in pts)
                fig += f"; phi_J (P^(2/3) fit) = {mx - my / sl:.4f}"
        elif name.startswith("uni"):
            # lateral stress ratio K = sigma_xx / sigma_zz at the end of loading
            imax = max(range(len(cell)), key=lambda i: cell[i]["pzz"])
            c = cell[imax]
            fig = f"end of loading: phi {derived(c)[1]:.4f}, szz {c['pzz']:.4g} Pa, K=sxx/szz {c['pxx']/c['pzz']:.3f}; end: szz {cell[-1]['pzz']:.4g} Pa, K {cell[-1]['pxx']/cell[-1]['pzz']:.3f}"
        elif name.startswith("ps"):
            r = rate_of(name)
            tail = cell[int(0.6 * len(cell)):]  # last 40 % of the strain (true strain 0.18-0.30)
            q = mean([c["pzz"] - c["pxx"] for c in tail])
            p = mean([derived(c)[0] for c in tail])
            s13 = mean([c["pzz"] + c["pxx"] for c in tail])
            phi_f = math.degrees(math.asin(q / s13))
            i_num = 2.0 * r * D / math.sqrt(p / RHO_S)
            b = mean([(c["pyy"] - c["pxx"]) / (c["pzz"] - c["pxx"]) for c in tail])
            fig = f"steady (eps_zz 0.18-0.30): P {p:.4g} Pa, q/P {q/p:.3f}, plane-strain phi_f {phi_f:.1f} deg, b {b:.2f}, I {i_num:.2g}"
        elif name.startswith("lmp_ss") or name.startswith("lmp_tp"):
            r = rate_of(name)
            tail = cell[int(0.6 * len(cell)):]  # shear strain 0.27-0.45
            p = mean([derived(c)[0] for c in tail])
            txy = mean([c["pxy"] for c in tail])
            syy = mean([c["pyy"] for c in tail])
            gd = r * (math.sqrt(2.0) if name.startswith("lmp_tp") else 1.0)
            i_num = gd * D / math.sqrt(p / RHO_S)
            if name.startswith("lmp_tp"):
                tyz = mean([c["pyz"] for c in tail])
                # deviatoric invariant: q = sqrt(3 J2)
                j2 = mean([((c["pxx"] - c["pyy"]) ** 2 + (c["pyy"] - c["pzz"]) ** 2 + (c["pzz"] - c["pxx"]) ** 2) / 6.0
                           + c["pxy"] ** 2 + c["pyz"] ** 2 + c["pxz"] ** 2 for c in tail])
                fig = f"steady (gamma 0.27-0.45): P {p:.4g} Pa, sxy/P {txy/p:.3f}, syz/P {tyz/p:.3f}, sqrt(3J2)/P {math.sqrt(3*j2)/p:.3f}, I {i_num:.2g}"
            else:
                sxx = mean([c["pxx"] for c in tail])
                sinf = math.sqrt(((sxx - syy) / 2.0) ** 2 + txy ** 2) / ((sxx + syy) / 2.0)
                fig = f"steady (gamma 0.27-0.45): P {p:.4g} Pa, sxy/syy {txy/syy:.3f}, in-plane phi_f {math.degrees(math.asin(sinf)):.1f} deg, I {i_num:.2g}"
        elif name.startswith(("axc", "axe")):
            r = rate_of(name)
            tail = cell[int(0.6 * len(cell)):]  # last 40 % of the strain (eps_zz magnitude 0.24-0.40)
            p = mean([derived(c)[0] for c in tail])
            # principal stresses are the diagonal (no tilt); sigma_1 >= sigma_2 >= sigma_3
            srt = [sorted((c["pxx"], c["pyy"], c["pzz"]), reverse=True) for c in tail]
            q = mean([math.sqrt(((a - b) ** 2 + (b - c) ** 2 + (c - a) ** 2) / 2.0) for a, b, c in srt])
            phi_f = mean([math.degrees(math.asin((a - c) / (a + c))) for a, b, c in srt])
            b = mean([(m - c) / (a - c) for a, m, c in srt])
            i_num = math.sqrt(3.0) * r * D / math.sqrt(p / RHO_S)  # sqrt(2 D':D') = sqrt(3) r
            fig = f"steady (eps_zz magnitude 0.24-0.40): P {p:.4g} Pa, q/P {q/p:.3f}, Mohr-Coulomb phi_f {phi_f:.1f} deg, b {b:.2f}, I {i_num:.2g}"
        elif name.startswith(("flow", "cyc_", "rev_")):
            fig = "states a heap passes through: see analyze_flow.py"
        try:
            om, ox = overlaps(d)
        except KeyError:  # ids unreadable (early decks wrote dump-local ids with %d)
            om, ox = float("nan"), float("nan")
        out.append(f"| {name} | {len(cell)} | {nfr} | {min(phis):.4f}-{max(phis):.4f} | {min(ps):.3g}-{max(ps):.3g} | {fig} | {lw:.1e} | {z:.2f} | {om:.2e}, {ox:.2e} |")
    print("\n".join(out))


if __name__ == "__main__":
    main()
