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
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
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
}

/// A stencil: (index in the set, weight), weights summing to one.
type Stencil = Vec<(usize, f64)>;

fn spline(q: f64) -> f64 {
    if q < 1.0 {
        1.0 - 1.5 * q * q + 0.75 * q * q * q
    } else if q < 2.0 {
        0.25 * (2.0 - q).powi(3)
    } else {
        0.0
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
        })
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.gas.grid
    }

    /// Kernel stencil of a point `x` with support radius `r` on `set` (None: cells;
    /// Some(a): the interior open faces of component a).
    fn stencil(&self, set: Option<usize>, x: &Vector3<f64>, r: f64, out: &mut Stencil) {
        out.clear();
        let g = &self.gas.grid;
        let mut range = [(0usize, 0usize); 3];
        for b in 0..3 {
            let off = if set == Some(b) { 0.0 } else { 0.5 };
            let npts = if set == Some(b) { g.n[b] + 1 } else { g.n[b] };
            let s = (x[b] - g.lo[b]) / g.d[b] - off;
            let lo = ((s - r / g.d[b]).ceil().max(0.0) as usize).min(npts - 1);
            let hi = ((s + r / g.d[b]).floor().max(0.0) as usize).min(npts - 1);
            range[b] = (lo, hi.max(lo));
        }
        let h = 0.5 * r;
        let mut sum = 0.0;
        for k2 in range[2].0..=range[2].1 {
            for k1 in range[1].0..=range[1].1 {
                for k0 in range[0].0..=range[0].1 {
                    let f = [k0, k1, k2];
                    if let Some(a) = set {
                        if !self.gas.active(a, f) {
                            continue;
                        }
                    }
                    let p = g.point(set, f);
                    let mut d2 = 0.0;
                    for b in 0..3 {
                        // A single layer across b: no distance along b (slab, 2D).
                        if g.n[b] > 1 {
                            d2 += (x[b] - p[b]).powi(2);
                        }
                    }
                    let w = spline(d2.sqrt() / h);
                    if w > 0.0 {
                        let idx = match set {
                            None => g.cell(f),
                            Some(a) => g.face(a, f),
                        };
                        out.push((idx, w));
                        sum += w;
                    }
                }
            }
        }
        if sum > 0.0 {
            out.iter_mut().for_each(|e| e.1 /= sum);
            return;
        }
        // Support smaller than the grid spacing: the nearest point of the set.
        let mut f = [0usize; 3];
        for b in 0..3 {
            let off = if set == Some(b) { 0.0 } else { 0.5 };
            let npts = if set == Some(b) { g.n[b] + 1 } else { g.n[b] };
            let s = ((x[b] - g.lo[b]) / g.d[b] - off).round().max(0.0) as usize;
            f[b] = s.min(npts - 1);
        }
        match set {
            None => out.push((g.cell(f), 1.0)),
            Some(a) => {
                if self.gas.active(a, f) {
                    out.push((g.face(a, f), 1.0));
                }
            }
        }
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
    fn exchange(&mut self, input: &CouplingInput<'_>) -> Result<(), String> {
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
        // Stencils of every particle: cells and three face sets.
        // (Pure per particle: computed in parallel, same result for any thread count.)
        let st: Vec<[Stencil; 4]> = (0..n)
            .into_par_iter()
            .map(|i| {
                let r = self.radius(input, p.rho[i].max(1e-300));
                let mut s: [Stencil; 4] = Default::default();
                for (k, set) in [None, Some(0), Some(1), Some(2)].into_iter().enumerate() {
                    self.stencil(set, &p.x[i], r, &mut s[k]);
                }
                s
            })
            .collect();
        // Voidage.
        self.solid.iter_mut().for_each(|v| *v = 0.0);
        for s in &st {
            for &(c, w) in &s[0] {
                self.solid[c] += w * vs;
            }
        }
        for (ph, s) in self.gas.phi.iter_mut().zip(&self.solid) {
            let raw = 1.0 - s / vcell;
            if raw < self.min_voidage {
                self.stats.voidage_floor_hits += 1;
            }
            *ph = raw.max(self.min_voidage);
        }
        // Drag coefficients and face fields.
        for a in 0..3 {
            self.gas.k[a].iter_mut().for_each(|v| *v = 0.0);
            self.gas.ku[a].iter_mut().for_each(|v| *v = 0.0);
            self.gas.js[a].iter_mut().for_each(|v| *v = 0.0);
        }
        let mut coef = vec![0.0; n];
        for i in 0..n {
            let phi_i: f64 = st[i][0].iter().map(|&(c, w)| w * self.gas.phi[c]).sum();
            let mut ug = Vector3::zeros();
            for a in 0..3 {
                ug[a] = st[i][a + 1]
                    .iter()
                    .map(|&(f, w)| w * self.gas.u[a][f])
                    .sum();
            }
            let slip = (ug - p.v[i]).norm();
            coef[i] = self.drag.coefficient(vs, phi_i.max(self.min_voidage), slip);
            for a in 0..3 {
                for &(f, w) in &st[i][a + 1] {
                    self.gas.k[a][f] += w * coef[i] / vcell;
                    self.gas.ku[a][f] += w * coef[i] * p.v[i][a] / vcell;
                    self.gas.js[a][f] += w * vs * p.v[i][a] / vcell;
                }
            }
        }
        // Interval length: a whole number of SPH steps, sub-cycling the gas if needed.
        let mut dt_gas = self.gas.stable_dt();
        let vmax = p.v.iter().map(|v| v.norm()).fold(0.0, f64::max);
        if vmax > 0.0 {
            let dmin = (0..3)
                .filter(|&b| g.n[b] > 1)
                .map(|b| g.d[b])
                .fold(f64::INFINITY, f64::min);
            dt_gas = dt_gas.min(self.gas.cfl * dmin / vmax);
        }
        let kk = (dt_gas / input.dt).floor().max(1.0);
        let interval = kk * input.dt;
        let subs = (interval / dt_gas).ceil().max(1.0) as usize;
        let h = interval / subs as f64;
        // Gas steps; forces averaged over the sub-steps.
        let mut fd = vec![Vector3::<f64>::zeros(); n];
        let mut fp = vec![Vector3::<f64>::zeros(); n];
        let mut gas_imp = Vector3::<f64>::zeros();
        for _ in 0..subs {
            let rep = self.gas.step(h).map_err(|e| e.to_string())?;
            self.stats.gas_steps += 1;
            self.stats.cg_iterations += rep.iterations as u64;
            self.stats.max_residual = self.stats.max_residual.max(rep.relative_residual);
            let this = &*self;
            fd.par_iter_mut()
                .zip(fp.par_iter_mut())
                .enumerate()
                .for_each(|(i, (fdi, fpi))| {
                    for a in 0..3 {
                        let mut fsum = 0.0;
                        let mut psum = 0.0;
                        for &(f, w) in &st[i][a + 1] {
                            fsum += w * coef[i] * (this.gas.u[a][f] - p.v[i][a]);
                            psum += w * this.gas_grad(a, f);
                        }
                        fdi[a] += fsum / subs as f64;
                        fpi[a] += -vs * psum / subs as f64;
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
        }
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
            self.f_drag[id] = fd[i];
            self.f_press[id] = fp[i];
            self.has_force[id] = true;
        }
        self.t_a = input.time;
        self.t_b = input.time + interval;
        self.started = true;
        self.stats.intervals += 1;
        Ok(())
    }

    fn gas_grad(&self, a: usize, f: usize) -> f64 {
        // Face index back to (i, j, k) of component a.
        let m = self.gas.grid.fdims(a);
        let c = [f % m[0], (f / m[0]) % m[1], f / (m[0] * m[1])];
        self.gas.grad_p(a, c)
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
