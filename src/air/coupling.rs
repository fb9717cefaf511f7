//! Two-way coupling of the gas with the SPH particles ([`crate::sph::Coupling`]).
//!
//! **Transfer.** Each IP i (solid volume V_i = m0 / rho_p) spreads onto the grid points of a
//! set (cell centres, or the interior open faces of one velocity component) with the
//! cubic-spline shape of support R_i = `transfer_support` x max(cell, (m0/rho_i)^(1/dim)),
//! normalised over the points reached so that the weights sum to one: the solid volume over
//! the cells equals sum_i V_i to round-off. The voidage is Phi_c = 1 - solid_c / V_cell,
//! floored at `min_voidage` (reported).
//!
//! **Exchange.** Over a gas interval [t_a, t_a + Dt] the particles are frozen (state at t_a).
//! Drag coefficient C_i from the drag law at the IP's voidage and slip (Eq. 12); the faces
//! receive K_f V = sum_i w_if C_i and (K U)_f V = sum_i w_if C_i u_p,i, the gas step treats
//! the drag implicitly, and each IP then gets F_i = sum_f w_if C_i (u'_f - u_p,i) with the same
//! weights and the end-of-step gas velocity u': sum_i F_i is exactly minus the drag the gas
//! felt. The IP also feels -V_i grad p interpolated with the same weights (the
//! -(1 - Phi) grad P of Eq. 10 per unit volume). F_i and the pressure force are held
//! constant over the whole interval, which the SPH solver tiles exactly with its steps
//! (the coupling's `sync_time`), so the momentum the grains gain is the momentum the gas
//! lost, to round-off.
//!
//! **Time stepping.** The interval is K SPH steps (super-cycling, K = floor(dt_gas / dt_sph),
//! at least 1); when one SPH step is longer than the stable gas step the gas sub-cycles
//! within it with the same frozen drag fields.

// Grid code indexes several arrays by the same axis or cell index: range loops read best.
#![allow(clippy::needless_range_loop)]

use std::time::Instant;

use nalgebra::Vector3;
use rayon::prelude::*;

use super::config::AirConfig;
use super::drag::DragLaw;
use super::gas::{Gas, Grid};
use super::AirError;
use crate::sph::coupling::{Coupling, CouplingInput};
use crate::sph::Dim;

/// Momentum and cost accounting of the coupling.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct AirStats {
    /// Gas intervals (exchange updates).
    pub intervals: u64,
    /// Gas steps (sub-cycles included).
    pub gas_steps: u64,
    /// SPH steps coupled.
    pub sph_steps: u64,
    /// Pressure CG iterations in total.
    pub cg_iterations: u64,
    /// Largest relative residual of a converged solve.
    pub max_residual: f64,
    /// Wall time in the gas phase (transfer, gas steps, forces), s.
    pub wall_s: f64,
    /// Impulse the gas received from the drag of the grains, N s (minus what they got).
    pub drag_impulse_on_gas: [f64; 3],
    /// Drag impulse delivered to the grains over the SPH steps, N s.
    pub drag_impulse_on_grains: [f64; 3],
    /// Pressure-gradient impulse delivered to the grains, N s.
    pub pressure_impulse_on_grains: [f64; 3],
    /// Impulse not delivered because IPs left the domain during an interval, N s.
    pub undelivered_impulse: [f64; 3],
    /// Cell-intervals at which the voidage hit `min_voidage`.
    pub voidage_floor_hits: u64,
    /// Walls the grid cannot represent (tilted or between grid planes).
    pub walls_ignored: usize,
    /// Intervals whose length was set by the gas's own stable step (advective, viscous).
    pub bound_gas: u64,
    /// ... by the cap `dt_max`.
    pub bound_dt_max: u64,
    /// ... by the solid volume flux (voidage change per interval).
    pub bound_solid_flux: u64,
    /// ... by the grains' drag relaxation time.
    pub bound_drag_relaxation: u64,
    /// ... by one SPH step being longer than all of these (K = 1).
    pub bound_sph_step: u64,
    /// Largest IP speed at the start of an interval, m/s.
    pub max_ip_speed: f64,
    /// Wall time of the transfer both ways (stencils, voidage, drag and flux fields onto the
    /// grid; the IPs' voidage, gas velocity and forces gathered from it after every gas
    /// step), s.
    pub wall_transfer_s: f64,
    /// Wall time of the gas steps (predictor, pressure solve, correction), s.
    pub wall_gas_step_s: f64,
    /// Wall time of the pressure solves alone (part of `wall_gas_step_s`), s.
    pub wall_pressure_s: f64,
}

/// The air phase as a [`Coupling`] of the SPH solver.
pub struct AirCoupling {
    /// The gas.
    pub gas: Gas,
    /// The drag law.
    pub drag: DragLaw,
    /// Transfer support factor.
    support: f64,
    /// Floor of the voidage.
    min_voidage: f64,
    /// Current interval [t_a, t_b].
    t_a: f64,
    t_b: f64,
    started: bool,
    /// Frozen drag and pressure forces per particle id, N.
    f_drag: Vec<Vector3<f64>>,
    f_press: Vec<Vector3<f64>>,
    has_force: Vec<bool>,
    /// Impulse of the interval still to deliver per id (for the undelivered count).
    delivered: Vec<f64>,
    walls_key: Vec<bool>,
    /// Accounting.
    pub stats: AirStats,
    /// Solid volume on the cells at the last transfer, m^3.
    pub solid: Vec<f64>,
    /// Work arrays of the transfer, kept between intervals.
    tr: Transfer,
}

/// Kernel stencil of one IP on one point set: the points lo + k, k < cnt per axis (a box),
/// with their weights stored densely (axis 0 fastest) at `off` in [`Transfer::w`],
/// normalised over the open points and 0 on closed faces.
#[derive(Debug, Clone, Copy, Default)]
struct Tp {
    lo: [usize; 3],
    cnt: [usize; 3],
    off: usize,
}

impl Tp {
    fn len(&self) -> usize {
        self.cnt[0] * self.cnt[1] * self.cnt[2]
    }
    /// Whether the stencil has points on the z planes [z0, z1).
    fn meets_planes(&self, z0: usize, z1: usize) -> bool {
        self.cnt[2] > 0 && self.lo[2] < z1 && self.lo[2] + self.cnt[2] > z0
    }
}

/// Work arrays of the transfer.
#[derive(Debug, Clone, Default)]
struct Transfer {
    /// Stencils per IP: cells, faces of x, y, z.
    tp: Vec<[Tp; 4]>,
    /// Weights of all stencils.
    w: Vec<f64>,
    /// 1 on the open interior faces of each component, 0 elsewhere.
    open: [Vec<f64>; 3],
    /// Drag coefficient C_i per IP, N s/m.
    coef: Vec<f64>,
    /// Force sums of the sub-steps per IP.
    fd: Vec<Vector3<f64>>,
    fp: Vec<Vector3<f64>>,
}

/// The whole state of the coupling (gas fields, interval, frozen forces, accounting), for
/// checkpoints: restoring it into a coupling built from the same scene continues the run
/// exactly.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct AirState {
    /// Cells per axis (checked on restore).
    pub cells: [usize; 3],
    /// Face velocities, m/s.
    pub u: [Vec<f64>; 3],
    /// Gauge pressure, Pa.
    pub p: Vec<f64>,
    /// Voidage.
    pub phi: Vec<f64>,
    /// Drag fields and solid flux of the current interval.
    pub k: [Vec<f64>; 3],
    /// K U_p.
    pub ku: [Vec<f64>; 3],
    /// Solid volume flux.
    pub js: [Vec<f64>; 3],
    /// Indices of the blocked faces per component.
    pub blocked: [Vec<usize>; 3],
    /// Last pressure solve and totals.
    pub last_solve: super::pcg::SolveReport,
    /// Pressure solves so far.
    pub solves: u64,
    /// CG iterations so far.
    pub iterations: u64,
    /// Current interval.
    pub t_a: f64,
    /// End of the current interval.
    pub t_b: f64,
    /// Whether an interval was started.
    pub started: bool,
    /// Frozen forces by particle id, N.
    pub f_drag: Vec<Vector3<f64>>,
    /// Frozen pressure forces by particle id, N.
    pub f_press: Vec<Vector3<f64>>,
    /// Which ids have a force.
    pub has_force: Vec<bool>,
    /// Time of the interval delivered per id, s.
    pub delivered: Vec<f64>,
    /// Enabled flags of the walls at the last blocking.
    pub walls_key: Vec<bool>,
    /// Accounting.
    pub stats: AirStats,
    /// Solid volume on the cells, m^3.
    pub solid: Vec<f64>,
}

/// Points per axis up to which [`AirCoupling::fill`] tabulates the offsets along each axis
/// (a support of 2 x max(cell, IP spacing) reaches 5-6; larger stencils take the general
/// path).
const STENCIL_AXIS_MAX: usize = 16;

fn spline(q: f64) -> f64 {
    if q < 1.0 {
        1.0 - 1.5 * q * q + 0.75 * q * q * q
    } else if q < 2.0 {
        0.25 * (2.0 - q).powi(3)
    } else {
        0.0
    }
}

/// Visit the points of a stencil (flat index in an array of dims `m`, weight), in a fixed
/// order; `w` is the stencil's weight box.
#[inline]
fn for_each_point(tp: &Tp, w: &[f64], m: [usize; 3], mut f: impl FnMut(usize, f64)) {
    let [c0, c1, c2] = tp.cnt;
    let mut at = 0;
    for k2 in 0..c2 {
        let b2 = (tp.lo[2] + k2) * m[1];
        for k1 in 0..c1 {
            let base = (b2 + tp.lo[1] + k1) * m[0] + tp.lo[0];
            for (k0, &wk) in w[at..at + c0].iter().enumerate() {
                f(base + k0, wk);
            }
            at += c0;
        }
    }
}

/// Slabs of whole z planes for the parallel sums onto a point set of dims `m`: (points per
/// plane, planes per slab). Any split gives the same sums (each point adds its IPs in
/// particle order); eight slabs per thread keep both cores busy on uneven stencils.
fn plane_chunk(m: [usize; 3]) -> (usize, usize) {
    let plane = m[0] * m[1];
    let slabs = 8 * rayon::current_num_threads();
    (plane, m[2].div_ceil(slabs).max(1))
}

/// As [`for_each_point`], restricted to the points of the z planes [z0, z0 + len / plane)
/// and indexed from the first point of plane z0 (a slab of `len` points).
#[inline]
fn for_each_point_in_planes(
    tp: &Tp,
    w: &[f64],
    m: [usize; 3],
    z0: usize,
    len: usize,
    mut f: impl FnMut(usize, f64),
) {
    let plane = m[0] * m[1];
    let z1 = z0 + len / plane;
    let [c0, c1, c2] = tp.cnt;
    let k2_lo = z0.saturating_sub(tp.lo[2]).min(c2);
    let k2_hi = z1.saturating_sub(tp.lo[2]).min(c2);
    for k2 in k2_lo..k2_hi {
        let b2 = (tp.lo[2] + k2 - z0) * m[1];
        let mut at = c0 * c1 * k2;
        for k1 in 0..c1 {
            let base = (b2 + tp.lo[1] + k1) * m[0] + tp.lo[0];
            for (k0, &wk) in w[at..at + c0].iter().enumerate() {
                f(base + k0, wk);
            }
            at += c0;
        }
    }
}

impl AirCoupling {
    /// A coupling with gas at rest over the domain box [lo, hi] (2D: the y extent is
    /// replaced by one metre of depth), grains of diameter `d_p` and density `rho_p`.
    pub fn new(
        cfg: &AirConfig,
        lo: [f64; 3],
        hi: [f64; 3],
        dim: Dim,
        gravity: Vector3<f64>,
        d_p: f64,
        rho_p: f64,
    ) -> Result<Self, AirError> {
        let two_d = dim == Dim::Two;
        let (lo, hi) = if two_d {
            ([lo[0], -0.5, lo[2]], [hi[0], 0.5, hi[2]])
        } else {
            (lo, hi)
        };
        if dim == Dim::One {
            return Err(AirError::Config {
                key: "domain.dimension".into(),
                msg: "air needs a 2D or 3D scene".into(),
            });
        }
        if !(d_p > 0.0 && rho_p > 0.0) {
            return Err(AirError::Config {
                key: "grains".into(),
                msg: "air needs a positive grain diameter and density".into(),
            });
        }
        let gas = Gas::new(cfg, lo, hi, two_d, gravity)?;
        let n = gas.grid.cells();
        Ok(AirCoupling {
            drag: DragLaw {
                rho_a: cfg.density.si,
                mu: cfg.viscosity.si,
                d_p,
                rho_p,
                voidage: cfg.voidage,
            },
            gas,
            support: cfg.transfer_support,
            min_voidage: cfg.min_voidage,
            t_a: 0.0,
            t_b: 0.0,
            started: false,
            f_drag: vec![],
            f_press: vec![],
            has_force: vec![],
            delivered: vec![],
            walls_key: vec![],
            stats: AirStats::default(),
            solid: vec![0.0; n],
            tr: Transfer::default(),
        })
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.gas.grid
    }

    /// The box of points of `set` (None: cells; Some(a): faces of component a) within the
    /// support radius `r` of a point `x` along each axis.
    fn range(g: &Grid, set: Option<usize>, x: &Vector3<f64>, r: f64) -> Tp {
        let mut tp = Tp::default();
        for b in 0..3 {
            let off = if set == Some(b) { 0.0 } else { 0.5 };
            let npts = if set == Some(b) { g.n[b] + 1 } else { g.n[b] };
            let s = (x[b] - g.lo[b]) / g.d[b] - off;
            let lo = ((s - r / g.d[b]).ceil().max(0.0) as usize).min(npts - 1);
            let hi = ((s + r / g.d[b]).floor().max(0.0) as usize).min(npts - 1);
            tp.lo[b] = lo;
            tp.cnt[b] = hi.max(lo) - lo + 1;
        }
        tp
    }

    /// The weights of the stencil `tp` (from [`Self::range`]) of a point `x` with support
    /// radius `r` on `set`, into `w` (`tp.len()` long): the cubic-spline shape of the
    /// distance (none along an axis with one layer of cells), normalised over the open
    /// points reached (`open`: 1 on open faces); a support reaching no open point falls
    /// back to the nearest point (if open).
    fn fill(
        g: &Grid,
        open: &[Vec<f64>; 3],
        set: Option<usize>,
        x: &Vector3<f64>,
        r: f64,
        tp: &mut Tp,
        w: &mut [f64],
    ) {
        let h = 0.5 * r;
        let m = match set {
            None => g.n,
            Some(a) => g.fdims(a),
        };
        // Squared offsets along each axis, computed once per axis instead of once per point
        // (the same values and the same summation order as the distance of each point, so
        // the weights are bitwise those of the point-by-point form); none along an axis with
        // one layer of cells (slab, 2D).
        let mut sq: [[f64; STENCIL_AXIS_MAX]; 3] = [[0.0; STENCIL_AXIS_MAX]; 3];
        let fits = tp.cnt.iter().all(|&c| c <= STENCIL_AXIS_MAX);
        if fits {
            for b in 0..3 {
                let off = if set == Some(b) { 0.0 } else { 0.5 };
                for k in 0..tp.cnt[b] {
                    if g.n[b] > 1 {
                        let pb = g.lo[b] + ((tp.lo[b] + k) as f64 + off) * g.d[b];
                        sq[b][k] = (x[b] - pb).powi(2);
                    }
                }
            }
        }
        let mut sum = 0.0;
        let mut at = 0;
        for k2 in 0..tp.cnt[2] {
            for k1 in 0..tp.cnt[1] {
                let row = m[0] * ((tp.lo[1] + k1) + m[1] * (tp.lo[2] + k2));
                for k0 in 0..tp.cnt[0] {
                    let f = [tp.lo[0] + k0, tp.lo[1] + k1, tp.lo[2] + k2];
                    let is_open = match set {
                        None => true,
                        Some(a) => open[a][f[0] + row] > 0.0,
                    };
                    let mut v = 0.0;
                    if is_open {
                        let d2 = if fits {
                            0.0 + sq[0][k0] + sq[1][k1] + sq[2][k2]
                        } else {
                            let p = g.point(set, f);
                            let mut d2 = 0.0;
                            for b in 0..3 {
                                if g.n[b] > 1 {
                                    d2 += (x[b] - p[b]).powi(2);
                                }
                            }
                            d2
                        };
                        // Well outside the support the spline is zero: no square root (the
                        // margin keeps the points where rounding decides it on the full path).
                        if d2 <= r * r * (1.0 + 1e-12) {
                            v = spline(d2.sqrt() / h);
                        }
                    }
                    w[at] = v;
                    sum += v;
                    at += 1;
                }
            }
        }
        if sum > 0.0 {
            w.iter_mut().for_each(|v| *v /= sum);
            return;
        }
        // Support reaching no open point: the nearest point of the set.
        let mut f = [0usize; 3];
        for b in 0..3 {
            let off = if set == Some(b) { 0.0 } else { 0.5 };
            let npts = if set == Some(b) { g.n[b] + 1 } else { g.n[b] };
            let s = ((x[b] - g.lo[b]) / g.d[b] - off).round().max(0.0) as usize;
            f[b] = s.min(npts - 1);
        }
        let ok = match set {
            None => true,
            Some(a) => open[a][f[0] + m[0] * (f[1] + m[1] * f[2])] > 0.0,
        };
        tp.lo = f;
        tp.cnt = if ok { [1, 1, 1] } else { [0, 0, 0] };
        w[0] = 1.0;
    }

    fn radius(&self, input: &CouplingInput<'_>, rho: f64) -> f64 {
        let g = &self.gas.grid;
        let cell = (0..3)
            .filter(|&b| g.n[b] > 1)
            .map(|b| g.d[b])
            .fold(0.0, f64::max);
        let e = if input.dim == Dim::Two {
            0.5
        } else {
            1.0 / 3.0
        };
        self.support * cell.max((input.m0 / rho).powf(e))
    }

    /// Start a gas interval at the input's time: transfer, gas step(s), frozen forces.
    ///
    /// Deterministic: the per-IP work (stencils, gathers, forces) runs in parallel but each
    /// result is computed by one task from data it does not write; the sums onto the grid
    /// run sequentially in particle order.
    fn exchange(&mut self, input: &CouplingInput<'_>) -> Result<(), String> {
        let t_start = Instant::now();
        let p = input.particles;
        let n = p.len();
        let vs = input.m0 / self.drag.rho_p;
        // Walls (gates) may have changed: re-block the grid.
        let key: Vec<bool> = input.boundaries.walls.iter().map(|w| w.enabled).collect();
        if key != self.walls_key {
            self.stats.walls_ignored = self.gas.block_walls(input.boundaries);
            self.walls_key = key;
        }
        let g = self.gas.grid.clone();
        let vcell = g.cell_volume();
        let mut tr = std::mem::take(&mut self.tr);
        // Open-face masks.
        for a in 0..3 {
            let m = g.fdims(a);
            let gas = &self.gas;
            tr.open[a].clear();
            tr.open[a].resize(g.faces(a), 0.0);
            tr.open[a]
                .par_chunks_mut(m[0] * m[1])
                .enumerate()
                .for_each(|(j2, pl)| {
                    for j1 in 0..m[1] {
                        for j0 in 0..m[0] {
                            if gas.active(a, [j0, j1, j2]) {
                                pl[j0 + m[0] * j1] = 1.0;
                            }
                        }
                    }
                });
        }
        // Stencils of every particle: cells and three face sets (pure per particle).
        let radii: Vec<f64> = p
            .rho
            .iter()
            .map(|&r| self.radius(input, r.max(1e-300)))
            .collect();
        tr.tp.clear();
        tr.tp.resize(n, Default::default());
        tr.tp.par_iter_mut().enumerate().for_each(|(i, tp)| {
            for (k, set) in [None, Some(0), Some(1), Some(2)].into_iter().enumerate() {
                tp[k] = Self::range(&g, set, &p.x[i], radii[i]);
            }
        });
        let mut total = 0;
        for tp in tr.tp.iter_mut() {
            for t in tp.iter_mut() {
                t.off = total;
                total += t.len();
            }
        }
        tr.w.clear();
        tr.w.resize(total, 0.0);
        {
            // One slice of the weight buffer per IP (its four stencils are consecutive).
            let mut slices: Vec<&mut [f64]> = Vec::with_capacity(n);
            let mut rest: &mut [f64] = &mut tr.w;
            for tp in &tr.tp {
                let len: usize = tp.iter().map(Tp::len).sum();
                let (a, b) = rest.split_at_mut(len);
                slices.push(a);
                rest = b;
            }
            let open = &tr.open;
            tr.tp
                .par_iter_mut()
                .zip(slices.par_iter_mut())
                .enumerate()
                .for_each(|(i, (tp, w))| {
                    let mut at = 0;
                    for (k, set) in [None, Some(0), Some(1), Some(2)].into_iter().enumerate() {
                        let len = tp[k].len();
                        let wk = &mut w[at..at + len];
                        Self::fill(&g, open, set, &p.x[i], radii[i], &mut tp[k], wk);
                        at += len;
                    }
                });
        }
        let tw = &tr.w;
        let tps = &tr.tp;
        let wts = |i: usize, k: usize| {
            let t = &tps[i][k];
            &tw[t.off..t.off + t.len()]
        };
        // Voidage: every cell sums its IPs' shares in particle order (the sequential sum's
        // order), in parallel over disjoint slabs of z planes.
        let chunk = plane_chunk(g.n);
        self.solid
            .par_chunks_mut(chunk.0 * chunk.1)
            .enumerate()
            .for_each(|(c, out)| {
                out.iter_mut().for_each(|v| *v = 0.0);
                let z0 = c * chunk.1;
                let z1 = z0 + out.len() / chunk.0;
                for i in (0..n).filter(|&i| tps[i][0].meets_planes(z0, z1)) {
                    for_each_point_in_planes(&tps[i][0], wts(i, 0), g.n, z0, out.len(), |f, w| {
                        out[f] += w * vs
                    });
                }
            });
        for (ph, s) in self.gas.phi.iter_mut().zip(&self.solid) {
            let raw = 1.0 - s / vcell;
            if raw < self.min_voidage {
                self.stats.voidage_floor_hits += 1;
            }
            *ph = raw.max(self.min_voidage);
        }
        // Drag coefficients (per IP, in parallel) and face fields (sequential sums).
        let mut coef = std::mem::take(&mut tr.coef);
        coef.clear();
        coef.resize(n, 0.0);
        {
            let (gas, open, tp) = (&self.gas, &tr.open, &tr.tp);
            let drag = &self.drag;
            let floor = self.min_voidage;
            coef.par_iter_mut().enumerate().for_each(|(i, c)| {
                let mut phi_i = 0.0;
                for_each_point(&tp[i][0], wts(i, 0), g.n, |k, w| phi_i += w * gas.phi[k]);
                let mut ug = Vector3::zeros();
                for a in 0..3 {
                    let mut s = 0.0;
                    for_each_point(&tp[i][a + 1], wts(i, a + 1), g.fdims(a), |f, w| {
                        s += w * open[a][f] * gas.u[a][f]
                    });
                    ug[a] = s;
                }
                let slip = (ug - p.v[i]).norm();
                *c = drag.coefficient(vs, phi_i.max(floor), slip);
            });
        }
        // Face fields: each face sums its IPs' shares in particle order (as a sequential
        // sum would), in parallel over disjoint slabs of z planes.
        for a in 0..3 {
            let m = g.fdims(a);
            let chunk = plane_chunk(m);
            let gas = &mut self.gas;
            let open = &tr.open[a];
            let coef = &coef;
            (
                gas.k[a].par_chunks_mut(chunk.0 * chunk.1),
                gas.ku[a].par_chunks_mut(chunk.0 * chunk.1),
                gas.js[a].par_chunks_mut(chunk.0 * chunk.1),
            )
                .into_par_iter()
                .enumerate()
                .for_each(|(c, (k, ku, js))| {
                    k.iter_mut().for_each(|v| *v = 0.0);
                    ku.iter_mut().for_each(|v| *v = 0.0);
                    js.iter_mut().for_each(|v| *v = 0.0);
                    let z0 = c * chunk.1;
                    let base = z0 * chunk.0;
                    let z1 = z0 + k.len() / chunk.0;
                    // Only the IPs whose stencil reaches this slab.
                    for i in (0..n).filter(|&i| tps[i][a + 1].meets_planes(z0, z1)) {
                        let ci = coef[i] / vcell;
                        let (cu, jv) = (ci * p.v[i][a], vs * p.v[i][a] / vcell);
                        for_each_point_in_planes(
                            &tps[i][a + 1],
                            wts(i, a + 1),
                            m,
                            z0,
                            k.len(),
                            |f, w| {
                                let w = w * open[base + f];
                                k[f] += w * ci;
                                ku[f] += w * cu;
                                js[f] += w * jv;
                            },
                        );
                    }
                });
        }
        // Interval length: a whole number K of SPH steps, as long as (1) the gas's own
        // stable step (sub-cycling the gas within one SPH step if that is shorter), (2) the
        // cap, (3) the voidage moves by at most `cfl` cells: the solid volume flux through a
        // face over the interval is at most cfl cells of solid at the densest packing the
        // gas equations allow (1 - min_voidage) -- for a packed bed moving at v this is
        // about the bound v dt <= cfl cell; a dilute stream, whose IPs carry little solid,
        // may move further in one interval, since the frozen fields it feeds (voidage,
        // drag, flux) change in proportion to its solid fraction; (4) the frozen force is
        // explicit for the grains: the interval is at most cfl times the shortest drag
        // relaxation time m0 / C_i of an IP.
        let dt_gas = self.gas.stable_dt();
        let gas_rate_bound = dt_gas < self.gas.dt_max;
        let s_max = 1.0 - self.min_voidage;
        let mut flux_rate = 0.0f64;
        for a in 0..3 {
            if g.n[a] > 1 {
                let jm = self.gas.js[a].iter().fold(0.0f64, |m, v| m.max(v.abs()));
                flux_rate = flux_rate.max(jm / (g.d[a] * s_max));
            }
        }
        let dt_flux = if flux_rate > 0.0 {
            self.gas.cfl / flux_rate
        } else {
            f64::INFINITY
        };
        let c_max = coef.iter().copied().fold(0.0, f64::max);
        let dt_relax = if c_max > 0.0 {
            self.gas.cfl * input.m0 / c_max
        } else {
            f64::INFINITY
        };
        let vmax = p.v.iter().map(|v| v.norm()).fold(0.0, f64::max);
        self.stats.max_ip_speed = self.stats.max_ip_speed.max(vmax);
        let dt_int = dt_gas.min(dt_flux).min(dt_relax);
        let kk = (dt_int / input.dt).floor().max(1.0);
        if input.dt > dt_int {
            self.stats.bound_sph_step += 1;
        } else if dt_int == dt_relax {
            self.stats.bound_drag_relaxation += 1;
        } else if dt_int == dt_flux {
            self.stats.bound_solid_flux += 1;
        } else if gas_rate_bound {
            self.stats.bound_gas += 1;
        } else {
            self.stats.bound_dt_max += 1;
        }
        let interval = kk * input.dt;
        let subs = (interval / dt_gas).ceil().max(1.0) as usize;
        let h = interval / subs as f64;
        self.stats.wall_transfer_s += t_start.elapsed().as_secs_f64();
        // Gas steps; forces averaged over the sub-steps.
        tr.fd.clear();
        tr.fd.resize(n, Vector3::zeros());
        tr.fp.clear();
        tr.fp.resize(n, Vector3::zeros());
        let mut gas_imp = Vector3::<f64>::zeros();
        for _ in 0..subs {
            let t_step = Instant::now();
            let rep = self.gas.step(h).map_err(|e| e.to_string())?;
            self.stats.wall_gas_step_s += t_step.elapsed().as_secs_f64();
            self.stats.wall_pressure_s += self.gas.last_solve_wall_s();
            self.stats.gas_steps += 1;
            self.stats.cg_iterations += rep.iterations as u64;
            self.stats.max_residual = self.stats.max_residual.max(rep.relative_residual);
            let t_gather = Instant::now();
            let gas = &self.gas;
            let (tp, open) = (&tr.tp, &tr.open);
            let coef = &coef;
            let inv = 1.0 / subs as f64;
            tr.fd
                .par_iter_mut()
                .zip(tr.fp.par_iter_mut())
                .enumerate()
                .for_each(|(i, (fdi, fpi))| {
                    for a in 0..3 {
                        let (u, gp, op) = (&gas.u[a], gas.face_grad_p(a), &open[a]);
                        let mut fsum = 0.0;
                        let mut psum = 0.0;
                        for_each_point(&tp[i][a + 1], wts(i, a + 1), g.fdims(a), |f, w| {
                            let w = w * op[f];
                            fsum += w * coef[i] * (u[f] - p.v[i][a]);
                            psum += w * gp[f];
                        });
                        fdi[a] += fsum * inv;
                        fpi[a] += -vs * psum * inv;
                    }
                });
            // What the gas felt, summed over its faces (a separate path from the particles).
            for a in 0..3 {
                let mut s = 0.0;
                for (f, (&k, &ku)) in self.gas.k[a].iter().zip(&self.gas.ku[a]).enumerate() {
                    if k != 0.0 {
                        s += (ku - k * self.gas.u[a][f]) * vcell;
                    }
                }
                gas_imp[a] += s * h;
            }
            self.stats.wall_transfer_s += t_gather.elapsed().as_secs_f64();
        }
        let t_end = Instant::now();
        for a in 0..3 {
            self.stats.drag_impulse_on_gas[a] += gas_imp[a];
        }
        // Undelivered rest of the previous interval (IPs that left).
        for (id, &has) in self.has_force.iter().enumerate() {
            if has {
                let rest = (self.t_b - self.t_a) - self.delivered[id];
                if rest > 0.0 {
                    let f = self.f_drag[id];
                    for a in 0..3 {
                        self.stats.undelivered_impulse[a] += f[a] * rest;
                    }
                }
            }
        }
        // Freeze the forces by particle id.
        let max_id = p.id.iter().copied().max().unwrap_or(0) as usize + 1;
        self.f_drag.clear();
        self.f_drag.resize(max_id, Vector3::zeros());
        self.f_press.clear();
        self.f_press.resize(max_id, Vector3::zeros());
        self.has_force.clear();
        self.has_force.resize(max_id, false);
        self.delivered.clear();
        self.delivered.resize(max_id, 0.0);
        for i in 0..n {
            let id = p.id[i] as usize;
            self.f_drag[id] = tr.fd[i];
            self.f_press[id] = tr.fp[i];
            self.has_force[id] = true;
        }
        tr.coef = coef;
        self.tr = tr;
        self.t_a = input.time;
        self.t_b = input.time + interval;
        self.started = true;
        self.stats.intervals += 1;
        self.stats.wall_transfer_s += t_end.elapsed().as_secs_f64();
        Ok(())
    }

    /// The coupling's whole state (see [`AirState`]).
    pub fn state(&self) -> AirState {
        let gas = &self.gas;
        let blocked = |a: usize| -> Vec<usize> {
            gas.blocked[a]
                .iter()
                .enumerate()
                .filter_map(|(i, &b)| b.then_some(i))
                .collect()
        };
        AirState {
            cells: gas.grid.n,
            u: gas.u.clone(),
            p: gas.p.clone(),
            phi: gas.phi.clone(),
            k: gas.k.clone(),
            ku: gas.ku.clone(),
            js: gas.js.clone(),
            blocked: [blocked(0), blocked(1), blocked(2)],
            last_solve: gas.last_solve,
            solves: gas.solves,
            iterations: gas.iterations,
            t_a: self.t_a,
            t_b: self.t_b,
            started: self.started,
            f_drag: self.f_drag.clone(),
            f_press: self.f_press.clone(),
            has_force: self.has_force.clone(),
            delivered: self.delivered.clone(),
            walls_key: self.walls_key.clone(),
            stats: self.stats.clone(),
            solid: self.solid.clone(),
        }
    }

    /// Restore a state saved by [`AirCoupling::state`] from a coupling of the same scene
    /// (same grid; checked, with every array's length).
    pub fn restore(&mut self, s: AirState) -> Result<(), AirError> {
        let g = self.gas.grid.clone();
        let bad = |what: &str| AirError::Config {
            key: "checkpoint.air".into(),
            msg: format!("{what} does not match the scene's air grid"),
        };
        if s.cells != g.n || s.p.len() != g.cells() || s.phi.len() != g.cells() {
            return Err(bad("the cell count"));
        }
        if s.solid.len() != g.cells() {
            return Err(bad("the solid field"));
        }
        for a in 0..3 {
            let nf = g.faces(a);
            if s.u[a].len() != nf || s.k[a].len() != nf || s.ku[a].len() != nf {
                return Err(bad("a face field"));
            }
            if s.js[a].len() != nf || s.blocked[a].iter().any(|&i| i >= nf) {
                return Err(bad("a face field"));
            }
        }
        let ids = s.has_force.len();
        if s.f_drag.len() != ids || s.f_press.len() != ids || s.delivered.len() != ids {
            return Err(bad("the per-IP force arrays"));
        }
        let gas = &mut self.gas;
        gas.u = s.u;
        gas.p = s.p;
        gas.phi = s.phi;
        gas.k = s.k;
        gas.ku = s.ku;
        gas.js = s.js;
        for a in 0..3 {
            gas.blocked[a].iter_mut().for_each(|b| *b = false);
            for &i in &s.blocked[a] {
                gas.blocked[a][i] = true;
            }
        }
        gas.last_solve = s.last_solve;
        gas.solves = s.solves;
        gas.iterations = s.iterations;
        self.t_a = s.t_a;
        self.t_b = s.t_b;
        self.started = s.started;
        self.f_drag = s.f_drag;
        self.f_press = s.f_press;
        self.has_force = s.has_force;
        self.delivered = s.delivered;
        self.walls_key = s.walls_key;
        self.stats = s.stats;
        self.solid = s.solid;
        Ok(())
    }

    /// The frozen (drag, pressure) force of particle `id` in the current interval, N.
    pub fn force(&self, id: u64) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let i = id as usize;
        (i < self.has_force.len() && self.has_force[i]).then(|| (self.f_drag[i], self.f_press[i]))
    }

    /// Whether the interval is over at `time` (to round-off of the summed SPH steps).
    fn interval_over(&self, time: f64) -> bool {
        time >= self.t_b - 1e-9 * (self.t_b - self.t_a)
    }

    /// End of the current gas interval, s.
    pub fn interval_end(&self) -> f64 {
        self.t_b
    }

    /// The time the gas fields belong to: the gas advances over a whole interval at its
    /// start, with the IPs frozen there, so inside [t_a, t_b] its velocity and pressure are
    /// those at t_b, and its voidage that of the IPs at t_a (None before the first interval:
    /// the gas is still as built, at rest and at voidage 1).
    pub fn fields_time(&self) -> Option<f64> {
        self.started.then_some(self.t_b)
    }
}

impl Coupling for AirCoupling {
    fn sync_time(&self, time: f64) -> Option<f64> {
        (self.started && !self.interval_over(time)).then_some(self.t_b)
    }

    fn accelerations(
        &mut self,
        input: &CouplingInput<'_>,
        acc: &mut [Vector3<f64>],
    ) -> Result<(), String> {
        let t0 = Instant::now();
        // A new interval when the last one is over (to round-off of the summed steps).
        if !self.started || self.interval_over(input.time) {
            self.exchange(input)?;
        }
        let p = input.particles;
        let dt = input.dt;
        for i in 0..p.len() {
            let id = p.id[i] as usize;
            if id < self.has_force.len() && self.has_force[id] {
                let fd = self.f_drag[id];
                let fp = self.f_press[id];
                acc[i] = (fd + fp) / input.m0;
                self.delivered[id] += dt;
                for a in 0..3 {
                    self.stats.drag_impulse_on_grains[a] += fd[a] * dt;
                    self.stats.pressure_impulse_on_grains[a] += fp[a] * dt;
                }
            }
        }
        self.stats.sph_steps += 1;
        self.stats.wall_s += t0.elapsed().as_secs_f64();
        Ok(())
    }

    fn save_state(&self) -> Option<serde_json::Value> {
        serde_json::to_value(self.state()).ok()
    }

    fn as_any(&self) -> Option<&dyn std::any::Any> {
        Some(self)
    }

    fn report(&self) -> serde_json::Value {
        let g = &self.gas.grid;
        let s = &self.stats;
        let gas = Vector3::from(s.drag_impulse_on_gas);
        let grains = Vector3::from(s.drag_impulse_on_grains);
        let undelivered = Vector3::from(s.undelivered_impulse);
        // The current interval's rest: already taken from the gas, not yet given.
        let mut pending = Vector3::<f64>::zeros();
        for (id, &has) in self.has_force.iter().enumerate() {
            if has {
                pending += self.f_drag[id] * ((self.t_b - self.t_a) - self.delivered[id]);
            }
        }
        let scale = gas.norm().max(grains.norm()).max(1e-300);
        serde_json::json!({
            "grid": {"cells": g.n, "cell_size_m": g.d, "lo_m": g.lo},
            "stats": s,
            "exchange_balance_rel_error":
                (gas + grains + undelivered + pending).norm() / scale,
            "pending_impulse": [pending.x, pending.y, pending.z],
            "cg_iterations_per_solve":
                s.cg_iterations as f64 / s.gas_steps.max(1) as f64,
            "gas_wall_s_per_sph_step": s.wall_s / s.sph_steps.max(1) as f64,
            "transfer_wall_s_per_sph_step": s.wall_transfer_s / s.sph_steps.max(1) as f64,
            "sph_steps_per_interval": s.sph_steps as f64 / s.intervals.max(1) as f64,
        })
    }
}

impl AirCoupling {
    /// The coupling a scene asks for: None unless `physics.air = true` (then the `[air]`
    /// table is required; validation checked it). The gas box is the scene's domain box.
    pub fn for_scene(scene: &crate::scene::Scene) -> Result<Option<Self>, AirError> {
        if !scene.physics.air {
            return Ok(None);
        }
        let cfg = scene.air.as_ref().ok_or_else(|| AirError::Config {
            key: "air".into(),
            msg: "physics.air = true needs an [air] table".into(),
        })?;
        let si = |v: &[crate::scene::units::Length; 3]| [v[0].si, v[1].si, v[2].si];
        let dim = match scene.domain.dimension {
            crate::scene::Dimensionality::TwoD => Dim::Two,
            _ => Dim::Three,
        };
        AirCoupling::new(
            cfg,
            si(&scene.domain.min),
            si(&scene.domain.max),
            dim,
            Vector3::from(scene.domain.gravity),
            scene.grains.diameter.si,
            scene.grains.density.si,
        )
        .map(Some)
    }
}
