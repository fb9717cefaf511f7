//! Least-squares machinery: parameter layout, residuals, argmin Gauss-Newton with line search,
//! Nelder-Mead fallback, multi-start, and covariance from the Jacobian.

use super::config::ParamSpec;
use crate::law::{ClampCounts, Units, YuuUmekage};
use argmin::core::{
    CostFunction, Error as ArgminError, Executor, Jacobian, Operator, State, TerminationReason,
    TerminationStatus,
};
use argmin::solver::gaussnewton::GaussNewtonLS;
use argmin::solver::linesearch::condition::ArmijoCondition;
use argmin::solver::linesearch::BacktrackingLineSearch;
use argmin::solver::neldermead::NelderMead;
use nalgebra::{DMatrix, DVector, Matrix3};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// One sample as the fit sees it (strain already re-referenced).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitSample {
    /// Re-referenced Almansi strain.
    pub e: Matrix3<f64>,
    /// Rate of deformation, 1/s.
    pub d: Matrix3<f64>,
    /// Bulk density, kg/m^3.
    pub rho: f64,
    /// DEM stress, Pa, compression positive.
    pub s: Matrix3<f64>,
    /// Weight (run weight).
    pub w: f64,
    /// Index of the run in the fit's run list.
    pub run: usize,
}

/// What a parameter sets in the law.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// gamma (and alpha = gamma under `alpha_carries_pa`: the gauge).
    Gamma,
    /// rho_0.
    Rho0,
    /// rho_max.
    RhoMax,
    /// State-equation shape.
    Shape,
    /// Parameter `i` of coefficient A_{k+1}.
    Coef(usize, usize),
    /// B1.
    B1,
    /// B2.
    B2,
}

/// One parameter of the fit.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamDef {
    /// Name, e.g. "A4.a", "state.rho_0", "B1".
    pub name: String,
    /// Unit.
    pub unit: String,
    /// What it sets.
    pub target: Target,
    /// Initial value, bounds, fixed.
    pub spec: ParamSpec,
    /// Whether it scales its term linearly (an amplitude): used for the excitation check.
    pub amplitude: bool,
}

/// Set one parameter in the law.
pub fn set_param(law: &mut YuuUmekage, t: Target, v: f64) {
    match t {
        Target::Gamma => {
            law.state.gamma = v;
            if law.options.units == Units::AlphaCarriesPa {
                law.alpha = v;
            }
        }
        Target::Rho0 => law.state.rho_0 = v,
        Target::RhoMax => law.state.rho_max = v,
        Target::Shape => law.state.shape = v,
        Target::Coef(k, i) => law.a[k].p[i] = v,
        Target::B1 => law.b1 = v,
        Target::B2 => law.b2 = v,
    }
}

/// Read one parameter from the law.
pub fn get_param(law: &YuuUmekage, t: Target) -> f64 {
    match t {
        Target::Gamma => law.state.gamma,
        Target::Rho0 => law.state.rho_0,
        Target::RhoMax => law.state.rho_max,
        Target::Shape => law.state.shape,
        Target::Coef(k, i) => law.a[k].p[i],
        Target::B1 => law.b1,
        Target::B2 => law.b2,
    }
}

/// Map from an unbounded internal coordinate u to the bounded parameter x.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Transform {
    /// x = u.
    Identity,
    /// x = lo + exp(u).
    Lower(f64),
    /// x = hi - exp(u).
    Upper(f64),
    /// x = lo + (hi - lo) / (1 + exp(-u)).
    Both(f64, f64),
}

impl Transform {
    /// From a spec's bounds.
    pub fn of(s: &ParamSpec) -> Transform {
        match (s.min, s.max) {
            (None, None) => Transform::Identity,
            (Some(a), None) => Transform::Lower(a),
            (None, Some(b)) => Transform::Upper(b),
            (Some(a), Some(b)) => Transform::Both(a, b),
        }
    }
    /// x(u).
    pub fn x(&self, u: f64) -> f64 {
        match *self {
            Transform::Identity => u,
            Transform::Lower(a) => a + u.exp(),
            Transform::Upper(b) => b - u.exp(),
            Transform::Both(a, b) => a + (b - a) / (1.0 + (-u).exp()),
        }
    }
    /// u(x), with x pulled strictly inside the bounds.
    pub fn u(&self, x: f64) -> f64 {
        match *self {
            Transform::Identity => x,
            Transform::Lower(a) => (x - a).max(1e-12 * a.abs().max(1e-300)).ln(),
            Transform::Upper(b) => (b - x).max(1e-12 * b.abs().max(1e-300)).ln(),
            Transform::Both(a, b) => {
                let t = ((x - a) / (b - a)).clamp(1e-9, 1.0 - 1e-9);
                (t / (1.0 - t)).ln()
            }
        }
    }
    /// dx/du.
    pub fn dxdu(&self, u: f64) -> f64 {
        match *self {
            Transform::Identity => 1.0,
            Transform::Lower(_) => u.exp(),
            Transform::Upper(_) => -u.exp(),
            Transform::Both(a, b) => {
                // s (1 - s) with s the logistic: e / (1 + e)^2 with e = exp(-u) is inf/inf =
                // NaN for u < -710, where the derivative is 0.
                let sg = 1.0 / (1.0 + (-u).exp());
                (b - a) * sg * (1.0 - sg)
            }
        }
    }
    /// Whether x sits within 1e-6 (relative to the range) of a bound.
    pub fn at_bound(&self, x: f64) -> bool {
        let near = |v: f64, b: f64| (v - b).abs() <= 1e-6 * b.abs().max(1e-12);
        match *self {
            Transform::Identity => false,
            Transform::Lower(a) => near(x, a),
            Transform::Upper(b) => near(x, b),
            Transform::Both(a, b) => {
                let r = (b - a) * 1e-6;
                x - a <= r || b - x <= r
            }
        }
    }
}

/// What the residuals compare.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// State equation P(rho) against the mean stress tr(S)/3.
    State,
    /// The law's stress against S, on the components selected (xx, yy, zz, xy, yz, zx).
    Law {
        /// Components used.
        comps: [bool; 6],
    },
}

/// Re-referencing inside the residuals, for fits where rho_0 is free: the strain reference
/// then moves with the candidate rho_0, so the fitted rho_0 and the strain it implies are
/// consistent by construction (no outer iteration needed).
pub struct RerefCtx {
    /// All input samples, prepared.
    pub prepared: super::reref::Prepared,
    /// Index into `samples` of each fit sample.
    pub index: Vec<usize>,
    /// Missing-history rule.
    pub missing: super::config::MissingHistory,
    /// Chains.
    pub chains: Vec<super::config::ChainConfig>,
    cache: Mutex<Vec<(u64, Arc<Vec<Option<Matrix3<f64>>>>)>>,
}

impl RerefCtx {
    /// New context.
    pub fn new(
        samples: Arc<Vec<crate::samples::Sample>>,
        index: Vec<usize>,
        missing: super::config::MissingHistory,
        chains: Vec<super::config::ChainConfig>,
    ) -> RerefCtx {
        // The consistency check already passed on the same samples.
        let prepared = super::reref::prepare(&samples, &chains, f64::INFINITY)
            .unwrap_or_else(|_| super::reref::prepare(&[], &[], f64::INFINITY).expect("empty"));
        RerefCtx {
            prepared,
            index,
            missing,
            chains,
            cache: Mutex::new(Vec::new()),
        }
    }

    /// Re-referenced strains at `rho_0` (cached for the last few values: a Jacobian needs
    /// three).
    pub fn at(&self, rho_0: f64) -> Arc<Vec<Option<Matrix3<f64>>>> {
        let key = rho_0.to_bits();
        if let Ok(c) = self.cache.lock() {
            if let Some((_, v)) = c.iter().find(|(k, _)| *k == key) {
                return v.clone();
            }
        }
        let v = Arc::new(self.prepared.apply(rho_0, self.missing).0);
        if let Ok(mut c) = self.cache.lock() {
            if c.len() >= 4 {
                c.remove(0);
            }
            c.push((key, v.clone()));
        }
        v
    }
}

/// A least-squares problem over a subset of parameters.
pub struct Problem {
    /// Samples.
    pub samples: Arc<Vec<FitSample>>,
    /// Law with every parameter not being fitted.
    pub base: YuuUmekage,
    /// Free parameters: target and transform.
    pub free: Vec<(Target, Transform)>,
    /// Residual kind.
    pub kind: Kind,
    /// Component weights (normal, shear).
    pub wc: [f64; 2],
    /// Stress scale dividing residuals, Pa.
    pub scale: f64,
    /// Re-reference inside the residuals (rho_0 free).
    pub reref: Option<Arc<RerefCtx>>,
    best: Arc<Mutex<(f64, DVector<f64>)>>,
    calls: AtomicUsize,
    guard: std::sync::atomic::AtomicBool,
}

/// Residual value substituted for non-finite ones, so a line search backs off instead of failing.
const BAD_RESIDUAL: f64 = 1e8;
/// Residual evaluations allowed between two Jacobians before the line search is abandoned
/// (a backtracking search at round-off level can otherwise take a thousand halvings).
const MAX_LS_EVALS: usize = 40;

impl Problem {
    /// New problem.
    pub fn new(
        samples: Arc<Vec<FitSample>>,
        base: YuuUmekage,
        free: Vec<(Target, Transform)>,
        kind: Kind,
        wc: [f64; 2],
        scale: f64,
    ) -> Problem {
        let n = free.len();
        Problem {
            samples,
            base: base.unbounded(),
            free,
            kind,
            wc,
            scale,
            reref: None,
            best: Arc::new(Mutex::new((f64::INFINITY, DVector::zeros(n)))),
            calls: AtomicUsize::new(0),
            guard: std::sync::atomic::AtomicBool::new(false),
        }
    }

    /// Number of residuals.
    pub fn n_residuals(&self) -> usize {
        self.samples.len() * self.ncomp()
    }

    fn ncomp(&self) -> usize {
        match self.kind {
            Kind::State => 1,
            Kind::Law { comps } => comps.iter().filter(|c| **c).count(),
        }
    }

    /// The law at internal coordinates u.
    pub fn law_at(&self, u: &DVector<f64>) -> YuuUmekage {
        let mut law = self.base;
        for (j, (t, tr)) in self.free.iter().enumerate() {
            set_param(&mut law, *t, tr.x(u[j]));
        }
        law
    }

    /// Internal coordinates of the current values in `law`.
    pub fn u_of(&self, law: &YuuUmekage) -> DVector<f64> {
        DVector::from_iterator(
            self.free.len(),
            self.free.iter().map(|(t, tr)| tr.u(get_param(law, *t))),
        )
    }

    /// Weighted, scaled residuals at u.
    pub fn residuals(&self, u: &DVector<f64>) -> DVector<f64> {
        let law = self.law_at(u);
        let nc = self.ncomp();
        let mut r = vec![0.0; self.samples.len() * nc];
        let kind = self.kind;
        let (wc, scale) = (self.wc, self.scale);
        let eref = self.reref.as_ref().map(|rc| (rc.at(law.state.rho_0), rc));
        r.par_chunks_mut(nc)
            .zip(self.samples.par_iter().enumerate())
            .for_each(|(out, (i, s))| match kind {
                Kind::State => {
                    out[0] = s.w * (law.state.pressure(s.rho) - s.s.trace() / 3.0) / scale;
                }
                Kind::Law { comps } => {
                    let e = match &eref {
                        Some((v, rc)) => v[rc.index[i]],
                        None => Some(s.e),
                    };
                    // No strain reference at this rho_0 (missing_history = drop): no residual.
                    let Some(e) = e else {
                        out.iter_mut().for_each(|o| *o = 0.0);
                        return;
                    };
                    let mut cl = ClampCounts::default();
                    let p = law.stress_parts(&e, &s.d, s.rho, &mut cl);
                    let st = p.static_stress + p.rate_stress;
                    let mut k = 0;
                    for (c, (a, b)) in crate::samples::VOIGT_PAIRS.iter().enumerate() {
                        if comps[c] {
                            let w = if c < 3 { wc[0] } else { wc[1] };
                            out[k] = s.w * w * (st[(*a, *b)] - s.s[(*a, *b)]) / scale;
                            k += 1;
                        }
                    }
                }
            });
        for v in r.iter_mut() {
            if !v.is_finite() {
                *v = BAD_RESIDUAL;
            }
        }
        DVector::from_vec(r)
    }

    /// Jacobian of the residuals in u: analytic for the coefficient and rate parameters of a
    /// law problem (one pass over the samples), central differences for the state-equation
    /// parameters (which also move the strain reference).
    pub fn jacobian_u(&self, u: &DVector<f64>) -> DMatrix<f64> {
        let m = self.n_residuals();
        let n = u.len();
        let analytic = |t: Target| matches!(t, Target::Coef(..) | Target::B1 | Target::B2);
        let mut ja = None;
        if let Kind::Law { comps } = self.kind {
            let law = self.law_at(u);
            let eref = self.reref.as_ref().map(|rc| (rc.at(law.state.rho_0), rc));
            let nc = self.ncomp();
            let free = &self.free;
            let (wc, scale) = (self.wc, self.scale);
            let mut buf = vec![0.0; m * n];
            // Row-major blocks of nc rows x n columns per sample.
            buf.par_chunks_mut(nc * n)
                .zip(self.samples.par_iter().enumerate())
                .for_each(|(out, (i, s))| {
                    let e = match &eref {
                        Some((v, rc)) => v[rc.index[i]],
                        None => Some(s.e),
                    };
                    let Some(e) = e else { return };
                    let (_, ds, db1, db2, x) = law.stress_derivatives(&e, &s.d, s.rho);
                    for (col, (t, tr)) in free.iter().enumerate() {
                        if !analytic(*t) {
                            continue;
                        }
                        let dsp = match *t {
                            Target::Coef(k, ip) => ds[k] * law.a[k].dparams(x)[ip],
                            Target::B1 => db1,
                            _ => db2,
                        } * tr.dxdu(u[col]);
                        let mut row = 0;
                        for (c, (a, b)) in crate::samples::VOIGT_PAIRS.iter().enumerate() {
                            if comps[c] {
                                let w = if c < 3 { wc[0] } else { wc[1] };
                                out[row * n + col] = s.w * w * dsp[(*a, *b)] / scale;
                                row += 1;
                            }
                        }
                    }
                });
            ja = Some(DMatrix::from_row_slice(m, n, &buf));
        }
        let cols: Vec<Option<DVector<f64>>> = (0..n)
            .map(|j| {
                if ja.is_some() && analytic(self.free[j].0) {
                    return None;
                }
                let h = 1e-5 * u[j].abs().max(1.0);
                let mut up = u.clone();
                up[j] += h;
                let mut um = u.clone();
                um[j] -= h;
                Some((self.residuals(&up) - self.residuals(&um)) / (2.0 * h))
            })
            .collect();
        let mut jm = ja.unwrap_or_else(|| DMatrix::zeros(m, n));
        for (j, c) in cols.iter().enumerate() {
            if let Some(c) = c {
                jm.set_column(j, c);
            }
        }
        jm
    }

    /// Jacobian in the physical parameters x (columns divided by dx/du).
    pub fn jacobian_x(&self, u: &DVector<f64>) -> DMatrix<f64> {
        let mut j = self.jacobian_u(u);
        for (k, (_, tr)) in self.free.iter().enumerate() {
            let s = tr.dxdu(u[k]);
            let mut c = j.column_mut(k);
            c /= s;
        }
        j
    }

    fn record(&self, u: &DVector<f64>, r: &DVector<f64>) {
        let c = r.norm_squared();
        if let Ok(mut b) = self.best.lock() {
            if c < b.0 {
                *b = (c, u.clone());
            }
        }
    }
}

impl Operator for Problem {
    type Param = DVector<f64>;
    type Output = DVector<f64>;
    fn apply(&self, u: &Self::Param) -> Result<Self::Output, ArgminError> {
        let n = self.calls.fetch_add(1, Ordering::Relaxed);
        if self.guard.load(Ordering::Relaxed) && n > MAX_LS_EVALS {
            return Err(argmin::core::ArgminError::ConditionViolated {
                text: "line search exhausted".into(),
            }
            .into());
        }
        let r = self.residuals(u);
        self.record(u, &r);
        Ok(r)
    }
}

impl Jacobian for Problem {
    type Param = DVector<f64>;
    type Jacobian = DMatrix<f64>;
    fn jacobian(&self, u: &Self::Param) -> Result<Self::Jacobian, ArgminError> {
        self.calls.store(0, Ordering::Relaxed);
        Ok(self.jacobian_u(u))
    }
}

/// Cost 0.5 |r|^2 for Nelder-Mead.
struct CostProblem(Arc<Problem>);

impl CostFunction for CostProblem {
    type Param = DVector<f64>;
    type Output = f64;
    fn cost(&self, u: &Self::Param) -> Result<f64, ArgminError> {
        let r = self.0.residuals(u);
        self.0.record(u, &r);
        Ok(0.5 * r.norm_squared())
    }
}

/// Result of one solve.
#[derive(Debug, Clone, PartialEq)]
pub struct Solved {
    /// Best internal coordinates.
    pub u: DVector<f64>,
    /// |r|^2 there.
    pub cost: f64,
    /// Which method produced it.
    pub method: String,
    /// Local-solver iterations (Jacobians).
    pub iterations: u64,
    /// Whether the last local solve met its convergence test (not stopped by `max_iters`).
    pub converged: bool,
}

fn best_of(p: &Problem) -> (f64, DVector<f64>) {
    p.best
        .lock()
        .map(|b| b.clone())
        .unwrap_or((f64::INFINITY, DVector::zeros(0)))
}

/// Minimise |r|^2 from u0: Levenberg-Marquardt (an argmin solver, [`super::lm`]); if it fails
/// or does not lower the cost, argmin's Nelder-Mead from the best point so far, then
/// Levenberg-Marquardt again to polish. `gauss_newton_ls` selects argmin's Gauss-Newton with
/// backtracking (Armijo) line search instead of Levenberg-Marquardt.
pub fn solve(problem: Problem, u0: &DVector<f64>, max_iters: u64, solver: SolverKind) -> Solved {
    let p = Arc::new(problem);
    let r0 = p.residuals(u0);
    p.record(u0, &r0);
    let c0 = r0.norm_squared();
    let iters = std::cell::Cell::new(0u64);
    let converged = std::cell::Cell::new(false);
    let met = |st: &TerminationStatus| {
        matches!(
            st,
            TerminationStatus::Terminated(TerminationReason::SolverConverged)
        )
    };
    let local = |p: &Arc<Problem>, start: DVector<f64>| -> bool {
        p.calls.store(0, Ordering::Relaxed);
        p.guard
            .store(solver == SolverKind::GaussNewtonLs, Ordering::Relaxed);
        let prob = ProblemRef(p.clone());
        match solver {
            SolverKind::LevenbergMarquardt => {
                Executor::new(prob, super::lm::LevenbergMarquardt::default())
                    .configure(|s| s.param(start).max_iters(max_iters))
                    .run()
                    .map(|r| {
                        iters.set(iters.get() + r.state().get_iter());
                        converged.set(met(r.state().get_termination_status()));
                    })
                    .is_ok()
            }
            SolverKind::GaussNewtonLs => {
                let Ok(ls) =
                    BacktrackingLineSearch::new(ArmijoCondition::new(1e-4).expect("valid c"))
                        .rho(0.5)
                else {
                    return false;
                };
                let tol = (1e-14 * start.len() as f64).max(1e-300);
                let Ok(gn) = GaussNewtonLS::new(ls).with_tolerance(tol) else {
                    return false;
                };
                Executor::new(prob, gn)
                    .configure(|s| s.param(start).max_iters(max_iters))
                    .run()
                    .map(|r| {
                        iters.set(iters.get() + r.state().get_iter());
                        converged.set(met(r.state().get_termination_status()));
                        r.state().get_termination_status().terminated()
                    })
                    .is_ok_and(|t| t)
            }
        }
    };
    let ok = local(&p, u0.clone());
    let (c1, u1) = best_of(&p);
    let mut method = match solver {
        SolverKind::LevenbergMarquardt => "levenberg_marquardt",
        SolverKind::GaussNewtonLs => "gauss_newton_ls",
    }
    .to_string();
    if (!ok && !(c1 < 0.999 * c0) && c0 > 1e-24 * r0.len() as f64) || !c1.is_finite() {
        // Derivative-free fallback: simplex around the best point, steps 10 % of each scale.
        let n = u1.len();
        let mut simplex = vec![u1.clone()];
        for j in 0..n {
            let mut v = u1.clone();
            v[j] += 0.1 * u1[j].abs().max(0.1);
            simplex.push(v);
        }
        let nm = NelderMead::new(simplex)
            .with_sd_tolerance(1e-14)
            .unwrap_or_else(|_| NelderMead::new(vec![u1.clone()]));
        let _ = Executor::new(CostProblem(p.clone()), nm)
            .configure(|s| s.max_iters(200 * (n as u64 + 1)))
            .run();
        let (_, u2) = best_of(&p);
        local(&p, u2);
        method = format!("nelder_mead+{method}");
    }
    let (c, u) = best_of(&p);
    Solved {
        u,
        cost: c,
        method,
        iterations: iters.get(),
        // A start that already fits to round-off has nothing to converge.
        converged: converged.get() || c <= 1e-24 * r0.len() as f64,
    }
}

/// Local least-squares solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SolverKind {
    /// Levenberg-Marquardt (default).
    #[default]
    LevenbergMarquardt,
    /// argmin's Gauss-Newton with backtracking line search.
    GaussNewtonLs,
}

/// Operator/Jacobian through an `Arc`, so the problem outlives the executor.
struct ProblemRef(Arc<Problem>);

impl Operator for ProblemRef {
    type Param = DVector<f64>;
    type Output = DVector<f64>;
    fn apply(&self, u: &Self::Param) -> Result<Self::Output, ArgminError> {
        self.0.apply(u)
    }
}

impl Jacobian for ProblemRef {
    type Param = DVector<f64>;
    type Jacobian = DMatrix<f64>;
    fn jacobian(&self, u: &Self::Param) -> Result<Self::Jacobian, ArgminError> {
        self.0.jacobian(u)
    }
}

/// Multi-start: the first start is u0, the others perturb it (seeded): bounded coordinates by
/// N(0, 0.7) in u, unbounded ones by 30 % of their value (0.1 where zero).
pub fn multistart<F: Fn() -> Problem>(
    make: F,
    u0: &DVector<f64>,
    starts: usize,
    seed: u64,
    max_iters: u64,
    solver: SolverKind,
) -> (Solved, usize) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut best: Option<Solved> = None;
    for s in 0..starts.max(1) {
        let p = make();
        let mut u = u0.clone();
        if s > 0 {
            for (j, (_, tr)) in p.free.iter().enumerate() {
                let z: f64 = {
                    let a: f64 = rng.gen::<f64>().max(1e-300);
                    let b: f64 = rng.gen();
                    (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
                };
                u[j] += match tr {
                    Transform::Identity => 0.3 * z * u[j].abs().max(0.33),
                    _ => 0.7 * z,
                };
            }
        }
        let r = solve(p, &u, max_iters, solver);
        if best.as_ref().map(|b| r.cost < b.cost).unwrap_or(true) {
            best = Some(r);
        }
    }
    (best.expect("at least one start"), starts.max(1))
}

/// Covariance of the physical parameters from the Jacobian J_x at the optimum:
/// sigma^2 (J^T J)^-1 with sigma^2 = |r|^2/(m - n), computed on column-scaled J through the SVD.
/// Also returns the reciprocal condition number of the scaled J and the smallest singular
/// vector (the least identified direction).
pub fn covariance(j: &DMatrix<f64>, cost: f64) -> (DMatrix<f64>, f64, DVector<f64>) {
    let (m, n) = (j.nrows(), j.ncols());
    let dof = (m as f64 - n as f64).max(1.0);
    let s2 = cost / dof;
    let norms: Vec<f64> = (0..n).map(|k| j.column(k).norm().max(1e-300)).collect();
    let mut js = j.clone();
    for (k, nk) in norms.iter().enumerate() {
        let mut c = js.column_mut(k);
        c /= *nk;
    }
    let jtj = js.transpose() * &js;
    let eig = jtj.clone().symmetric_eigen();
    let lmax = eig.eigenvalues.iter().cloned().fold(0.0f64, f64::max);
    let (kmin, lmin) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .fold(
            (0, f64::INFINITY),
            |a, (k, &v)| if v < a.1 { (k, v) } else { a },
        );
    let rcond = if lmax > 0.0 {
        (lmin.max(0.0) / lmax).sqrt()
    } else {
        0.0
    };
    let null = eig.eigenvectors.column(kmin).into_owned();
    let mut inv = DMatrix::zeros(n, n);
    for k in 0..n {
        let l = eig.eigenvalues[k];
        if l > lmax * 1e-24 {
            let v = eig.eigenvectors.column(k);
            inv += (v * v.transpose()) / l;
        }
    }
    let mut cov = inv * s2;
    for a in 0..n {
        for b in 0..n {
            cov[(a, b)] /= norms[a] * norms[b];
        }
    }
    (cov, rcond, null)
}

/// Whether a bounded parameter is pinned at a bound: its transform's dx/du is below 1e-9 of
/// the bound range (|u| > ~20 for the logistic map), so the data no longer move it and J_x is
/// not defined there (division by dx/du ~ 0).
pub fn pinned_at_bound(tr: &Transform, u: f64) -> bool {
    let d = tr.dxdu(u).abs();
    let range = match *tr {
        Transform::Identity => return false,
        Transform::Both(a, b) => b - a,
        Transform::Lower(a) | Transform::Upper(a) => a.abs().max(1.0),
    };
    !(d > 1e-9 * range) || tr.at_bound(tr.x(u))
}

/// The least identified direction as text: its largest components (at least one, at most
/// four, each at least a tenth of the largest), e.g. "+0.71 A1.a -0.70 A1.b".
pub fn describe_null(null: &DVector<f64>, names: &[String]) -> String {
    let mut order: Vec<usize> = (0..null.len().min(names.len())).collect();
    order.sort_by(|&a, &b| null[b].abs().total_cmp(&null[a].abs()));
    let top = order.first().map(|&k| null[k].abs()).unwrap_or(0.0);
    if !top.is_finite() || top == 0.0 {
        return format!("(undetermined direction among {})", names.join(", "));
    }
    order
        .iter()
        .take(4)
        .filter(|&&k| null[k].abs() >= 0.1 * top)
        .map(|&k| format!("{:+.2} {}", null[k], names[k]))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Two-sided 97.5 % quantile of Student's t with `dof` degrees of freedom (Cornish-Fisher
/// expansion about the normal quantile; better than 1e-3 for dof >= 5).
pub fn t975(dof: f64) -> f64 {
    let z: f64 = 1.959963984540054;
    let v = dof.max(1.0);
    z + (z.powi(3) + z) / (4.0 * v)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * v * v)
        + (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z) / (384.0 * v.powi(3))
}
