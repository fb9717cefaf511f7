//! Geometric multigrid on the cell-centred pressure grid of the MAC scheme, used as the
//! preconditioner of CG (`super::pcg`) for the gas pressure equation.
//!
//! The operator is a 7-point, variable-coefficient finite-volume Laplacian
//! `A p = sum_faces w_f (p_c - p_nb) + sum_axes D_a(c) p_c`: `w_f >= 0` the face
//! conductances (0 on blocked and wall faces), `D_a >= 0` the Dirichlet part that open
//! faces normal to axis a add to the diagonal. Given as `diag`, the off-diagonals
//! `offs[a][c] = A(c, c + e_a) = -w` (0 past the grid edge) and the Dirichlet parts `bnd[a]`.
//!
//! - **Coarsening.** Cells are merged in pairs along every axis that has more than one
//!   cell, an even count and a cell size within 1.5x the smallest of the axes still
//!   coarsened (so coarse cells stay nearly isotropic: the 80 x 4 x 200 Table-1 grid goes
//!   40 x 2 x 100, 20 x 1 x 50, 10 x 1 x 25, 5 x 1 x 25), down to at most 64 cells or no
//!   axis left to halve.
//! - **Transfers.** Piecewise-constant (aggregation): prolongation P gives every fine
//!   cell its parent's value (rows of P sum to one, so the closed box's constant null space
//!   is kept and nothing is interpolated across a wall); restriction is exactly `P^T` (the
//!   sum over the children), so the V-cycle is symmetric.
//! - **Coarse operators by rediscretisation**, not Galerkin. A coarse face's conductance is
//!   the finite-volume one of the mean of the fine face coefficients it covers:
//!   `w_C = (d_f / d_C) sum w_f` over the fine faces on it, the same for the open faces'
//!   Dirichlet parts; blocked fine faces enter with 0, so a partly blocked coarse face is a
//!   porous wall (the slit floor stays a floor with a slit on every level where it lies on
//!   a coarse plane). The Galerkin product `P^T A P` of these transfers is the same 7-point
//!   stencil with `w_C = sum w_f`: twice as stiff as the fine operator on smooth fields
//!   (the factor 2 of constant interpolation), so its correction is too small by half;
//!   rediscretisation is the over-corrected aggregation of Braess (1995), and measured on
//!   the Table-1 grid it takes 18.5 CG iterations per solve against 29 with Galerkin
//!   operators (one sweep; operator-aware cell-centred trilinear prolongation took 16, at
//!   1.5x the cost per cycle: 120 against 95 ms per solve). A wall on a fine plane inside a coarse cell (an odd plane index) is not
//!   seen by that coarse level: the iterations then rise (a 32^3 box with its floor on
//!   plane 19: 65 instead of 20 with one sweep), they do not fail. The scenes' slit
//!   floors lie on planes divisible by 8 (Table 1: 120; the preview: 60).
//! - **Smoother.** Red-black Gauss-Seidel: pre-smoothing red then black, post-smoothing
//!   black then red (the adjoint sequence), so the V-cycle is a symmetric positive definite
//!   operator (each colour pass is an exact block solve on that colour). The cells of one
//!   colour depend only on the other colour: a sweep runs in parallel over blocks of
//!   z-planes, both colours fused within a block (`sweep`), with results independent of
//!   the thread count and of the blocking.
//! - **Coarsest level.** Dense Cholesky of its operator when it has at most 512 cells (plus
//!   `c 1 1^T` in the pure-Neumann case, which gives the zero-mean solution of a
//!   compatible right-hand side; a region sealed by walls inside an open box, such as the
//!   bin under a closed gate, has a vanishing pivot: its last cell is pinned at 0);
//!   otherwise 8 symmetric red-black sweeps.
//!
//! Every loop has a fixed order per output value, so a V-cycle gives the same bits on any
//! number of threads.

// Grid code indexes several arrays by the same axis or cell index: range loops read best.
#![allow(clippy::needless_range_loop)]

use std::cell::RefCell;

use rayon::prelude::*;

use super::pcg::SpdOperator;

/// Red-black Gauss-Seidel sweeps before and after each coarse-grid correction (2 measured
/// faster than 1 on the Table-1 grid: 10 CG iterations per solve against 18.5).
const SWEEPS: usize = 2;
/// Stop coarsening at or below this many cells.
const COARSEST_CELLS: usize = 64;
/// Largest coarsest level solved by dense Cholesky.
const DENSE_MAX: usize = 512;
/// Levels with fewer cells run their loops sequentially.
const PAR_MIN: usize = 8192;

/// One level of the hierarchy.
#[derive(Debug, Clone, Default)]
struct Level {
    n: [usize; 3],
    d: [f64; 3],
    diag: Vec<f64>,
    dinv: Vec<f64>,
    offs: [Vec<f64>; 3],
    bnd: [Vec<f64>; 3],
    /// Axes halved to make the next coarser level.
    halve: [bool; 3],
    x: Vec<f64>,
    b: Vec<f64>,
    r: Vec<f64>,
}

impl Level {
    fn cells(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }
    fn stride(&self) -> [usize; 3] {
        [1, self.n[0], self.n[0] * self.n[1]]
    }
}

/// A shared mutable slice for the red-black sweeps (see [`sweep`] for which task writes
/// and reads which cells).
#[derive(Clone, Copy)]
struct Shared(*mut f64);
// SAFETY: the pointer is only used inside `sweep`, whose tasks write disjoint cells and
// never read a cell another task writes in the same phase.
unsafe impl Send for Shared {}
unsafe impl Sync for Shared {}

impl Shared {
    /// The pointer (a method, so that closures capture the whole `Shared`).
    #[inline]
    fn ptr(&self) -> *mut f64 {
        self.0
    }
}

/// The multigrid hierarchy and its work arrays (kept between solves: no allocation per
/// solve once the sizes are set).
#[derive(Debug, Clone, Default)]
pub struct Multigrid {
    levels: Vec<Level>,
    singular: bool,
    /// Dense Cholesky factor of the coarsest operator (lower triangle, row-major), if used.
    chol: Vec<f64>,
    /// Cells of the coarsest level pinned at 0 by the dense factor (vanishing pivots).
    dropped: Vec<bool>,
    dense: bool,
}

impl Multigrid {
    /// An empty hierarchy (call [`Multigrid::setup`]).
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of levels (1 when the grid cannot be coarsened).
    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    /// Cells per axis of every level, finest first.
    pub fn shapes(&self) -> Vec<[usize; 3]> {
        self.levels.iter().map(|l| l.n).collect()
    }

    /// Build the hierarchy for the operator on an `n` grid of cells `d`: `diag`, `offs`
    /// (A(c, c + e_a), 0 past the edge) and the open faces' Dirichlet parts `bnd[a]` of the
    /// diagonal; `singular` for the pure-Neumann case (no open face).
    pub fn setup(
        &mut self,
        n: [usize; 3],
        d: [f64; 3],
        diag: &[f64],
        offs: &[Vec<f64>; 3],
        bnd: &[Vec<f64>; 3],
        singular: bool,
    ) {
        self.singular = singular;
        let mut levels = std::mem::take(&mut self.levels);
        let mut depth = 0;
        // Level 0: the operator as given.
        if levels.is_empty() {
            levels.push(Level::default());
        }
        {
            let l0 = &mut levels[0];
            l0.n = n;
            l0.d = d;
            copy_into(&mut l0.diag, diag);
            for a in 0..3 {
                copy_into(&mut l0.offs[a], &offs[a]);
                copy_into(&mut l0.bnd[a], &bnd[a]);
            }
        }
        loop {
            let (n, d) = (levels[depth].n, levels[depth].d);
            let halve = halving(n, d);
            let cells = n[0] * n[1] * n[2];
            levels[depth].halve = halve;
            if cells <= COARSEST_CELLS || !halve.iter().any(|&h| h) {
                levels[depth].halve = [false; 3];
                break;
            }
            if levels.len() <= depth + 1 {
                levels.push(Level::default());
            }
            let (fine, rest) = levels.split_at_mut(depth + 1);
            coarsen(&fine[depth], &mut rest[0]);
            depth += 1;
        }
        levels.truncate(depth + 1);
        for l in levels.iter_mut() {
            let m = l.cells();
            l.dinv.clear();
            l.dinv
                .extend(l.diag.iter().map(|&v| if v > 0.0 { 1.0 / v } else { 0.0 }));
            for v in [&mut l.x, &mut l.b, &mut l.r] {
                v.clear();
                v.resize(m, 0.0);
            }
        }
        let last = &levels[depth];
        self.dense = last.cells() <= DENSE_MAX;
        if self.dense {
            factor_dense(last, singular, &mut self.chol, &mut self.dropped);
        }
        self.levels = levels;
    }

    /// z = M^-1 r: one symmetric V-cycle from a zero guess.
    pub fn vcycle(&mut self, r: &[f64], z: &mut [f64]) {
        let nl = self.levels.len();
        self.levels[0].b.copy_from_slice(r);
        for l in 0..nl - 1 {
            let (fine, rest) = self.levels.split_at_mut(l + 1);
            let f = &mut fine[l];
            f.x.iter_mut().for_each(|v| *v = 0.0);
            for _ in 0..SWEEPS {
                sweep(f, 0);
            }
            residual(f);
            restrict(f, &mut rest[0]);
        }
        {
            let c = &mut self.levels[nl - 1];
            if self.dense {
                solve_dense(&self.chol, &self.dropped, &c.b, &mut c.x);
            } else {
                c.x.iter_mut().for_each(|v| *v = 0.0);
                for _ in 0..8 {
                    sweep(c, 0);
                }
                for _ in 0..8 {
                    sweep(c, 1);
                }
            }
        }
        for l in (0..nl - 1).rev() {
            let (fine, rest) = self.levels.split_at_mut(l + 1);
            let f = &mut fine[l];
            prolong_add(&rest[0], f);
            for _ in 0..SWEEPS {
                sweep(f, 1);
            }
        }
        z.copy_from_slice(&self.levels[0].x);
    }
}

fn copy_into(dst: &mut Vec<f64>, src: &[f64]) {
    dst.clear();
    dst.extend_from_slice(src);
}

/// Axes to halve from a grid of `n` cells of size `d` (see the module notes).
fn halving(n: [usize; 3], d: [f64; 3]) -> [bool; 3] {
    let dmin = (0..3)
        .filter(|&a| n[a] > 1)
        .map(|a| d[a])
        .fold(f64::INFINITY, f64::min);
    let mut h = [false; 3];
    for a in 0..3 {
        h[a] = n[a] > 1 && n[a] % 2 == 0 && d[a] < 1.5 * dmin;
    }
    h
}

/// The children range of coarse index `c` along an axis (halved or not).
#[inline]
fn children(c: usize, halved: bool) -> std::ops::Range<usize> {
    if halved {
        2 * c..2 * c + 2
    } else {
        c..c + 1
    }
}

/// Build the coarse level `c` from `f` (its shape and operator).
fn coarsen(f: &Level, c: &mut Level) {
    let h = f.halve;
    let fs = f.stride();
    for a in 0..3 {
        c.n[a] = if h[a] { f.n[a] / 2 } else { f.n[a] };
        c.d[a] = if h[a] { 2.0 * f.d[a] } else { f.d[a] };
    }
    let nc = c.cells();
    let cs = c.stride();
    // Coarse off-diagonals and Dirichlet parts.
    for a in 0..3 {
        c.offs[a].clear();
        c.offs[a].resize(nc, 0.0);
        c.bnd[a].clear();
        c.bnd[a].resize(nc, 0.0);
    }
    c.diag.clear();
    c.diag.resize(nc, 0.0);
    for k2 in 0..c.n[2] {
        for k1 in 0..c.n[1] {
            for k0 in 0..c.n[0] {
                let cc = [k0, k1, k2];
                let ci = k0 + cs[1] * k1 + cs[2] * k2;
                for a in 0..3 {
                    let fac = f.d[a] / c.d[a];
                    let mut sb = 0.0;
                    let mut so = 0.0;
                    let up = cc[a] + 1 < c.n[a];
                    for j2 in children(cc[2], h[2]) {
                        for j1 in children(cc[1], h[1]) {
                            for j0 in children(cc[0], h[0]) {
                                let j = [j0, j1, j2];
                                let fi = j0 + fs[1] * j1 + fs[2] * j2;
                                sb += f.bnd[a][fi];
                                // The fine faces on the coarse face c + e_a/2: the
                                // children on the upper layer along a.
                                let top = if h[a] { 2 * cc[a] + 1 } else { cc[a] };
                                if up && j[a] == top {
                                    so += f.offs[a][fi];
                                }
                            }
                        }
                    }
                    c.bnd[a][ci] = fac * sb;
                    c.offs[a][ci] = fac * so;
                }
            }
        }
    }
    for k2 in 0..c.n[2] {
        for k1 in 0..c.n[1] {
            for k0 in 0..c.n[0] {
                let cc = [k0, k1, k2];
                let ci = k0 + cs[1] * k1 + cs[2] * k2;
                let mut dg = 0.0;
                for a in 0..3 {
                    dg += c.bnd[a][ci] - c.offs[a][ci];
                    if cc[a] > 0 {
                        dg -= c.offs[a][ci - cs[a]];
                    }
                }
                c.diag[ci] = dg;
            }
        }
    }
}

/// Update the cells of `colour` ((i + j + k) mod 2) on z-plane `k2` from the other colour.
///
/// # Safety
/// `x` points to the level's `cells()` values; no other thread writes a cell of the other
/// colour on planes k2 - 1 ..= k2 + 1 or a cell of this colour on plane k2 meanwhile.
#[inline]
unsafe fn colour_plane(l: &Level, x: Shared, colour: usize, k2: usize) {
    let n = l.n;
    let st = l.stride();
    let plane = st[2];
    let (b, dinv, offs) = (&l.b, &l.dinv, &l.offs);
    let xp = x.ptr();
    for k1 in 0..n[1] {
        let start = (colour + k1 + k2) % 2;
        for k0 in (start..n[0]).step_by(2) {
            let ci = k0 + st[1] * k1 + plane * k2;
            let mut s = b[ci];
            if k0 > 0 {
                s -= offs[0][ci - 1] * *xp.add(ci - 1);
            }
            if k0 + 1 < n[0] {
                s -= offs[0][ci] * *xp.add(ci + 1);
            }
            if k1 > 0 {
                s -= offs[1][ci - st[1]] * *xp.add(ci - st[1]);
            }
            if k1 + 1 < n[1] {
                s -= offs[1][ci] * *xp.add(ci + st[1]);
            }
            if k2 > 0 {
                s -= offs[2][ci - plane] * *xp.add(ci - plane);
            }
            if k2 + 1 < n[2] {
                s -= offs[2][ci] * *xp.add(ci + plane);
            }
            *xp.add(ci) = s * dinv[ci];
        }
    }
}

/// z-planes per block of a fused sweep.
const SWEEP_BLOCK: usize = 8;

/// One red-black Gauss-Seidel sweep: all cells of colour `first`, then all of the other.
///
/// Fused for the cache: within a block of z-planes the second colour of plane k - 1
/// follows the first colour of plane k (it needs the first colour of planes k - 2 ..= k,
/// all done; the first colour of plane k read the second colour of k - 1 before it
/// changed); the second colour of each block's first and last plane, which needs the
/// neighbouring blocks' first colour, is done after all blocks. Every value is computed
/// from the same inputs as in two separate colour passes: the result is the same bits for
/// any block split or thread count.
fn sweep(l: &mut Level, first: usize) {
    let second = 1 - first;
    let nz = l.n[2];
    let par = l.cells() >= PAR_MIN;
    let x = Shared(l.x.as_mut_ptr());
    let lv: &Level = l;
    let blocks = nz.div_ceil(SWEEP_BLOCK);
    let range = |bk: usize| (bk * SWEEP_BLOCK, ((bk + 1) * SWEEP_BLOCK).min(nz));
    // SAFETY (both phases): in phase 1 a block writes the first colour on its own planes and
    // the second colour on its interior planes (not its first or last), and reads the second
    // colour at most one plane outside it, where no block writes in phase 1; in phase 2 only
    // second-colour cells on block edge planes are written, each by one block, and only
    // first-colour cells are read. `x` is not otherwise borrowed meanwhile (`lv` is used
    // for `b`, `dinv`, `offs` and the shape only).
    let phase1 = |bk: usize| {
        let (ks, ke) = range(bk);
        for k in ks..ke {
            unsafe { colour_plane(lv, x, first, k) };
            if k >= ks + 2 {
                unsafe { colour_plane(lv, x, second, k - 1) };
            }
        }
    };
    let phase2 = |bk: usize| {
        let (ks, ke) = range(bk);
        unsafe { colour_plane(lv, x, second, ks) };
        if ke - 1 > ks {
            unsafe { colour_plane(lv, x, second, ke - 1) };
        }
    };
    if par {
        (0..blocks).into_par_iter().for_each(phase1);
        (0..blocks).into_par_iter().for_each(phase2);
    } else {
        (0..blocks).for_each(phase1);
        (0..blocks).for_each(phase2);
    }
}

/// y = A x for a level's operator (one output per cell, any thread count).
fn apply_level(l: &Level, x: &[f64], y: &mut [f64]) {
    let n = l.n;
    let st = l.stride();
    let plane = st[2];
    let (diag, offs) = (&l.diag, &l.offs);
    let body = |(k2, yp): (usize, &mut [f64])| {
        for k1 in 0..n[1] {
            for k0 in 0..n[0] {
                let ci = k0 + st[1] * k1 + plane * k2;
                let mut s = diag[ci] * x[ci];
                if k0 > 0 {
                    s += offs[0][ci - 1] * x[ci - 1];
                }
                if k0 + 1 < n[0] {
                    s += offs[0][ci] * x[ci + 1];
                }
                if k1 > 0 {
                    s += offs[1][ci - st[1]] * x[ci - st[1]];
                }
                if k1 + 1 < n[1] {
                    s += offs[1][ci] * x[ci + st[1]];
                }
                if k2 > 0 {
                    s += offs[2][ci - plane] * x[ci - plane];
                }
                if k2 + 1 < n[2] {
                    s += offs[2][ci] * x[ci + plane];
                }
                yp[k0 + st[1] * k1] = s;
            }
        }
    };
    if l.cells() >= PAR_MIN {
        y.par_chunks_mut(plane).enumerate().for_each(body);
    } else {
        y.chunks_mut(plane).enumerate().for_each(body);
    }
}

/// r = b - A x on a level.
fn residual(l: &mut Level) {
    let mut r = std::mem::take(&mut l.r);
    apply_level(l, &l.x, &mut r);
    for (rv, bv) in r.iter_mut().zip(&l.b) {
        *rv = bv - *rv;
    }
    l.r = r;
}

/// Coarse right-hand side b_c = P^T r_f: the sum over each coarse cell's children.
fn restrict(f: &Level, c: &mut Level) {
    let h = f.halve;
    let fs = f.stride();
    let cn = c.n;
    let cplane = cn[0] * cn[1];
    let r = &f.r;
    let body = |(k2, bp): (usize, &mut [f64])| {
        for k1 in 0..cn[1] {
            for k0 in 0..cn[0] {
                let mut s = 0.0;
                for j2 in children(k2, h[2]) {
                    for j1 in children(k1, h[1]) {
                        let row = fs[1] * j1 + fs[2] * j2;
                        for j0 in children(k0, h[0]) {
                            s += r[row + j0];
                        }
                    }
                }
                bp[k0 + cn[0] * k1] = s;
            }
        }
    };
    if f.cells() >= PAR_MIN {
        c.b.par_chunks_mut(cplane).enumerate().for_each(body);
    } else {
        c.b.chunks_mut(cplane).enumerate().for_each(body);
    }
}

/// x_f += P x_c: every fine cell takes its parent's value.
fn prolong_add(c: &Level, f: &mut Level) {
    let h = f.halve;
    let fn_ = f.n;
    let fplane = fn_[0] * fn_[1];
    let cs = c.stride();
    let xc = &c.x;
    let sh = |k: usize, a: usize| if h[a] { k / 2 } else { k };
    let body = |(k2, xp): (usize, &mut [f64])| {
        let c2 = cs[2] * sh(k2, 2);
        for k1 in 0..fn_[1] {
            let crow = c2 + cs[1] * sh(k1, 1);
            let frow = &mut xp[fn_[0] * k1..fn_[0] * (k1 + 1)];
            if h[0] {
                for (k0, v) in frow.iter_mut().enumerate() {
                    *v += xc[crow + k0 / 2];
                }
            } else {
                for (k0, v) in frow.iter_mut().enumerate() {
                    *v += xc[crow + k0];
                }
            }
        }
    };
    if f.cells() >= PAR_MIN {
        f.x.par_chunks_mut(fplane).enumerate().for_each(body);
    } else {
        f.x.chunks_mut(fplane).enumerate().for_each(body);
    }
}

/// Dense Cholesky factor of a level's operator (lower triangle, row-major n x n); in the
/// singular case of `A + c 1 1^T`, c the mean diagonal over n.
fn factor_dense(l: &Level, singular: bool, chol: &mut Vec<f64>, dropped: &mut Vec<bool>) {
    let m = l.cells();
    let st = l.stride();
    chol.clear();
    chol.resize(m * m, 0.0);
    let reg = if singular {
        l.diag.iter().sum::<f64>() / (m * m) as f64
    } else {
        0.0
    };
    for i in 0..m {
        chol[i * m + i] = l.diag[i] + reg;
        for j in 0..i {
            chol[i * m + j] = reg;
        }
        for a in 0..3 {
            // A(i, i - e_a) = offs[a][i - e_a] when i is not on the lower edge along a.
            let ka = (i / st[a]) % l.n[a];
            if ka > 0 {
                chol[i * m + (i - st[a])] += l.offs[a][i - st[a]];
            }
        }
    }
    dropped.clear();
    dropped.resize(m, false);
    for j in 0..m {
        let ajj = chol[j * m + j];
        let mut s = ajj;
        for k in 0..j {
            s -= chol[j * m + k] * chol[j * m + k];
        }
        // A pivot that vanishes (to round-off) closes a block with no open face: a region
        // sealed by walls (the bin under a closed gate) whose constant is in the null space.
        // Its last cell is pinned at 0 (row and column dropped): the coarse solve stays
        // symmetric positive semi-definite and bounded, and gives a solution of a
        // compatible right-hand side. An isolated cell (zero diagonal) is dropped the same way.
        if s <= 1e-10 * ajj || ajj <= 0.0 {
            dropped[j] = true;
            chol[j * m + j] = 1.0;
            for i in j + 1..m {
                chol[i * m + j] = 0.0;
            }
            continue;
        }
        let piv = s.sqrt();
        chol[j * m + j] = piv;
        for i in j + 1..m {
            let mut s = chol[i * m + j];
            for k in 0..j {
                s -= chol[i * m + k] * chol[j * m + k];
            }
            chol[i * m + j] = s / piv;
        }
    }
}

/// Solve L L^T x = b with the dense factor.
fn solve_dense(chol: &[f64], dropped: &[bool], b: &[f64], x: &mut [f64]) {
    let m = b.len();
    for i in 0..m {
        if dropped[i] {
            x[i] = 0.0;
            continue;
        }
        let mut s = b[i];
        for k in 0..i {
            s -= chol[i * m + k] * x[k];
        }
        x[i] = s / chol[i * m + i];
    }
    for i in (0..m).rev() {
        if dropped[i] {
            x[i] = 0.0;
            continue;
        }
        let mut s = x[i];
        for k in i + 1..m {
            s -= chol[k * m + i] * x[k];
        }
        x[i] = s / chol[i * m + i];
    }
}

/// An operator preconditioned by a V-cycle of `mg` (set up for the same operator).
pub struct MgPreconditioned<'a, A: SpdOperator> {
    /// The operator.
    pub op: &'a A,
    /// Its hierarchy (interior mutability for the V-cycle's work arrays).
    pub mg: RefCell<&'a mut Multigrid>,
}

impl<A: SpdOperator> SpdOperator for MgPreconditioned<'_, A> {
    fn len(&self) -> usize {
        self.op.len()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.op.apply(x, y)
    }
    fn diagonal(&self, d: &mut [f64]) {
        self.op.diagonal(d)
    }
    fn precondition(&self, r: &[f64], _dinv: &[f64], z: &mut [f64]) {
        self.mg.borrow_mut().vcycle(r, z)
    }
    fn singular(&self) -> bool {
        self.op.singular()
    }
}

/// A 7-point operator given by its diagonal and off-diagonals (for tests and benchmarks of
/// the multigrid outside the gas solver).
#[derive(Debug, Clone)]
pub struct Stencil7 {
    /// Cells per axis.
    pub n: [usize; 3],
    /// Cell size per axis.
    pub d: [f64; 3],
    /// Diagonal.
    pub diag: Vec<f64>,
    /// A(c, c + e_a), 0 past the grid edge.
    pub offs: [Vec<f64>; 3],
    /// Dirichlet parts of the diagonal per axis.
    pub bnd: [Vec<f64>; 3],
    /// Pure Neumann (constant null space).
    pub singular: bool,
}

impl Stencil7 {
    /// The finite-volume operator of div(c grad p) with face coefficients `coef(a, f)`
    /// (face f of component a, index triple as `super::Grid::face`; return 0 for a blocked
    /// face) and, on the domain faces `open[a][hi]`, Dirichlet p = 0 half a cell away.
    pub fn finite_volume(
        n: [usize; 3],
        d: [f64; 3],
        open: [[bool; 2]; 3],
        coef: impl Fn(usize, [usize; 3]) -> f64,
    ) -> Self {
        let m = n[0] * n[1] * n[2];
        let st = [1, n[0], n[0] * n[1]];
        let vol = d[0] * d[1] * d[2];
        let mut s = Stencil7 {
            n,
            d,
            diag: vec![0.0; m],
            offs: [vec![0.0; m], vec![0.0; m], vec![0.0; m]],
            bnd: [vec![0.0; m], vec![0.0; m], vec![0.0; m]],
            singular: !open.iter().flatten().any(|&o| o),
        };
        for k2 in 0..n[2] {
            for k1 in 0..n[1] {
                for k0 in 0..n[0] {
                    let c = [k0, k1, k2];
                    let ci = k0 + st[1] * k1 + st[2] * k2;
                    for a in 0..3 {
                        let w0 = vol / (d[a] * d[a]);
                        let mut up = c;
                        up[a] += 1;
                        if c[a] + 1 < n[a] {
                            let w = w0 * coef(a, up);
                            s.offs[a][ci] = -w;
                            s.diag[ci] += w;
                            s.diag[ci + st[a]] += w;
                        } else if open[a][1] {
                            s.bnd[a][ci] += 2.0 * w0 * coef(a, up);
                        }
                        if c[a] == 0 && open[a][0] {
                            s.bnd[a][ci] += 2.0 * w0 * coef(a, c);
                        }
                    }
                    s.diag[ci] += s.bnd[0][ci] + s.bnd[1][ci] + s.bnd[2][ci];
                }
            }
        }
        s
    }

    /// A hierarchy for this operator.
    pub fn multigrid(&self) -> Multigrid {
        let mut mg = Multigrid::new();
        mg.setup(
            self.n,
            self.d,
            &self.diag,
            &self.offs,
            &self.bnd,
            self.singular,
        );
        mg
    }
}

impl SpdOperator for Stencil7 {
    fn len(&self) -> usize {
        self.diag.len()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        LevelView {
            n: self.n,
            diag: &self.diag,
            offs: &self.offs,
        }
        .apply(x, y);
    }
    fn diagonal(&self, d: &mut [f64]) {
        d.copy_from_slice(&self.diag);
    }
    fn singular(&self) -> bool {
        self.singular
    }
}

/// A borrowed 7-point operator (sequential apply, fixed order).
struct LevelView<'a> {
    n: [usize; 3],
    diag: &'a [f64],
    offs: &'a [Vec<f64>; 3],
}

impl LevelView<'_> {
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let n = self.n;
        let st = [1, n[0], n[0] * n[1]];
        for k2 in 0..n[2] {
            for k1 in 0..n[1] {
                for k0 in 0..n[0] {
                    let ci = k0 + st[1] * k1 + st[2] * k2;
                    let k = [k0, k1, k2];
                    let mut s = self.diag[ci] * x[ci];
                    for a in 0..3 {
                        if k[a] > 0 {
                            s += self.offs[a][ci - st[a]] * x[ci - st[a]];
                        }
                        if k[a] + 1 < n[a] {
                            s += self.offs[a][ci] * x[ci + st[a]];
                        }
                    }
                    y[ci] = s;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::pcg;
    use super::*;

    /// Reproducible pseudo-random numbers in [-0.5, 0.5).
    fn lcg(seed: u64) -> impl FnMut() -> f64 {
        use rand::{Rng, SeedableRng};
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        move || r.gen_range(-0.5..0.5)
    }

    fn mg_solve(op: &Stencil7, b: &[f64], tol: f64) -> (Vec<f64>, pcg::SolveReport) {
        let mut mg = op.multigrid();
        let pre = MgPreconditioned {
            op,
            mg: RefCell::new(&mut mg),
        };
        let mut x = vec![0.0; b.len()];
        let rep = pcg::solve(&pre, b, &mut x, tol, 500);
        (x, rep)
    }

    /// A hopper-like box of n^3 unit cells: a floor on plane n/2 (blocked z faces) with a
    /// slit over the middle quarter of x, a "packed bed" above it (coefficient 0.03 +- 10 %,
    /// a 30x contrast as Phi^2 / a between bed and air), walls, and an open top unless
    /// `closed` (then pure Neumann).
    fn hopper_box(n: usize, closed: bool) -> Stencil7 {
        let mut rnd = lcg(3);
        let m = n * n * n;
        let noise: Vec<f64> = (0..3 * (m + n * n)).map(|_| rnd()).collect();
        let kf = n / 2;
        Stencil7::finite_volume(
            [n, n, n],
            [1.0; 3],
            [[false; 2], [false; 2], [false, !closed]],
            |a, f| {
                if a == 2 && f[2] == kf && (f[0] < 3 * n / 8 || f[0] >= 5 * n / 8) {
                    return 0.0;
                }
                let i = f[0] + n * (f[1] + n * f[2].min(n - 1)) + a * m;
                if f[2] >= kf {
                    0.03 * (1.0 + 0.2 * noise[i % noise.len()])
                } else {
                    1.0
                }
            },
        )
    }

    /// Manufactured solution with an interior wall: -lap p = f on the unit cube, walls on
    /// x and y, p = 0 on the open faces z = 0 and z = 1, a full wall at z = 1/2. Each half
    /// has its own solution with zero normal derivative on the wall (so p jumps across it):
    /// below, cos(pi x) cos(pi y) sin(pi z); above, 2 cos(2 pi x) cos(pi y) sin(pi (1 - z)).
    /// The cell-centred scheme is second order: halving the cell divides the largest error
    /// by ~4 (asserted > 3.5), and at 32^3 it is below 0.3 % of max |p|. Solved to 1e-12 so
    /// the solve error is far below the discretisation error.
    #[test]
    fn manufactured_solution_with_interior_wall_is_second_order() {
        let pi = std::f64::consts::PI;
        let exact = |x: f64, y: f64, z: f64| {
            if z < 0.5 {
                (pi * x).cos() * (pi * y).cos() * (pi * z).sin()
            } else {
                2.0 * (2.0 * pi * x).cos() * (pi * y).cos() * (pi * (1.0 - z)).sin()
            }
        };
        // -lap of each half: pi^2 (1 + 1 + 1) p below, pi^2 (4 + 1 + 1) p above.
        let rhs = |x: f64, y: f64, z: f64| {
            let k2 = if z < 0.5 { 3.0 } else { 6.0 };
            k2 * pi * pi * exact(x, y, z)
        };
        let mut errs = Vec::new();
        for n in [16usize, 32] {
            let h = 1.0 / n as f64;
            let op = Stencil7::finite_volume(
                [n, n, n],
                [h; 3],
                [[false; 2], [false; 2], [true, true]],
                |a, f| if a == 2 && f[2] == n / 2 { 0.0 } else { 1.0 },
            );
            let mut b = vec![0.0; n * n * n];
            let mut pe = vec![0.0; n * n * n];
            for k in 0..n {
                for j in 0..n {
                    for i in 0..n {
                        let (x, y, z) = (
                            (i as f64 + 0.5) * h,
                            (j as f64 + 0.5) * h,
                            (k as f64 + 0.5) * h,
                        );
                        let c = i + n * (j + n * k);
                        // The operator is -div grad integrated over the cell.
                        b[c] = rhs(x, y, z) * h * h * h;
                        pe[c] = exact(x, y, z);
                    }
                }
            }
            let (p, rep) = mg_solve(&op, &b, 1e-12);
            assert!(rep.converged, "{rep:?}");
            let scale = pe.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let err = p
                .iter()
                .zip(&pe)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
                / scale;
            errs.push(err);
        }
        eprintln!("max relative error at 16^3, 32^3: {errs:?}");
        assert!(errs[0] / errs[1] > 3.5, "errors {errs:?}");
        assert!(errs[1] < 3e-3, "errors {errs:?}");
    }

    /// MG-preconditioned CG on the hopper box takes a bounded, nearly grid-independent
    /// number of iterations to the gas solver's default tolerance 1e-8 on 16^3, 32^3 and
    /// 64^3 (measured 7, 8 and 9, open top and closed box alike; MIC(0) takes 32, 48 and 84
    /// on `grainsph bench-air`'s hopper grids of these sizes): asserted at most 16, spread
    /// at most 4.
    #[test]
    fn iterations_bounded_and_grid_independent() {
        for closed in [false, true] {
            let mut its = Vec::new();
            for n in [16usize, 32, 64] {
                let op = hopper_box(n, closed);
                let mut rnd = lcg(n as u64);
                let b: Vec<f64> = (0..n * n * n).map(|_| rnd()).collect();
                let (x, rep) = mg_solve(&op, &b, 1e-8);
                assert!(rep.converged, "n {n}: {rep:?}");
                // The residual recomputed from x (closed box: against the projected b).
                let mut bp = b.clone();
                if closed {
                    let m = bp.iter().sum::<f64>() / bp.len() as f64;
                    bp.iter_mut().for_each(|v| *v -= m);
                }
                let mut ax = vec![0.0; x.len()];
                op.apply(&x, &mut ax);
                let r: f64 = ax
                    .iter()
                    .zip(&bp)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let bn: f64 = bp.iter().map(|v| v * v).sum::<f64>().sqrt();
                assert!(r <= 1.01e-8 * bn, "n {n}: residual {r:e} of {bn:e}");
                its.push(rep.iterations);
            }
            eprintln!("closed {closed}: iterations at 16^3, 32^3, 64^3: {its:?}");
            let (lo, hi) = (its.iter().min().unwrap(), its.iter().max().unwrap());
            assert!(
                *hi <= 16 && hi - lo <= 4,
                "closed {closed}: iterations {its:?}"
            );
        }
    }

    /// The V-cycle and the solve give the same bits on 1 and 2 threads (32^3: every fine
    /// loop runs in parallel).
    #[test]
    fn one_and_two_threads_bitwise_identical() {
        let op = hopper_box(32, false);
        let mut rnd = lcg(5);
        let b: Vec<f64> = (0..op.len()).map(|_| rnd()).collect();
        let run = |t: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap()
                .install(|| mg_solve(&op, &b, 1e-10))
        };
        let (x1, r1) = run(1);
        let (x2, r2) = run(2);
        assert_eq!(r1, r2);
        assert!(x1.iter().zip(&x2).all(|(a, b)| a.to_bits() == b.to_bits()));
    }

    /// The coarsening of the Table-1 grid (80 x 4 x 200) stays nearly isotropic and ends in
    /// a dense coarsest level.
    #[test]
    fn table1_grid_hierarchy() {
        let n = [80, 4, 200];
        let m = n[0] * n[1] * n[2];
        let op = Stencil7::finite_volume(
            n,
            [1.25e-3; 3],
            [[false; 2], [false; 2], [false, true]],
            |_, _| 1.0,
        );
        assert_eq!(op.len(), m);
        let mg = op.multigrid();
        assert_eq!(
            mg.shapes(),
            vec![
                [80, 4, 200],
                [40, 2, 100],
                [20, 1, 50],
                [10, 1, 25],
                [5, 1, 25]
            ]
        );
        assert!(mg.dense);
    }
}
