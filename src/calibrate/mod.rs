//! Calibration of the Yuu & Umekage law to DEM samples: staged fit, joint refinement,
//! statistics, frozen law file, plots; prediction with a frozen law; fit benchmark.
//!
//! Stages (each a least-squares solve over its own parameters and runs, see [`config::StagesConfig`]):
//! 1. `state`: gamma, rho_0, rho_max (, shape) from the mean stress of isotropic compression.
//!    This fixes the gauge: only products gamma * A1..A3 enter the stress, and tying P(rho) to
//!    the isotropic mean stress gives gamma a physical meaning. gamma is never refined later.
//! 2. re-reference every run's strain to its last crossing of rho_0 ([`reref`]).
//! 3. `normal`: A1, A2 from the normal stresses of isotropic and uniaxial compression.
//! 4. `shear`: A3..A6 from all components of the shear runs.
//! 5. `rate`: B1, B2 from the shear runs (the difference between rates at equal strain).
//! 6. `joint`: every free parameter but gamma on all training runs; then re-reference with the
//!    new rho_0 and repeat until rho_0 moves less than 1e-6 relative.

// `!(a < b)` is deliberate where a NaN must count as failure; the tuple types are local.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::type_complexity)]

pub mod bench;
pub mod config;
pub mod fit;
pub mod lm;
pub mod mu_i;
pub mod predict;
pub mod report;
pub mod reref;
pub mod synth;
pub mod yield_cap;

use crate::law::{Coef, Family, StateEquation, Validity, YuuUmekage};
use crate::samples::Sample;
use config::{Config, MissingHistory, ParamSpec};
use fit::{FitSample, Kind, ParamDef, Problem, Target, Transform};
use nalgebra::{DMatrix, DVector};
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::sync::Arc;

/// Calibration errors.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// Config problem.
    #[error(transparent)]
    Config(#[from] config::ConfigError),
    /// Sample file problem.
    #[error(transparent)]
    Samples(#[from] crate::samples::SampleError),
    /// Strain re-referencing problem.
    #[error(transparent)]
    Reref(#[from] reref::RerefError),
    /// Law file problem.
    #[error(transparent)]
    LawFile(#[from] crate::law::LawFileError),
    /// Plot problem.
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
    /// File I/O.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause (not a `source`: the message already includes it).
        cause: std::io::Error,
    },
    /// A sample has a non-finite value.
    #[error("run '{run}', step {step}: field '{field}' is not finite ({value})")]
    BadSample {
        /// Run.
        run: String,
        /// Step.
        step: u64,
        /// Field.
        field: String,
        /// Value.
        value: f64,
    },
    /// Units disagree with the config.
    #[error("inconsistent units: run '{run}', step {step}: {msg}")]
    Units {
        /// Run.
        run: String,
        /// Step.
        step: u64,
        /// What disagrees.
        msg: String,
    },
    /// Fewer residuals than free parameters.
    #[error("stage '{stage}': too few samples: {residuals} residuals from {samples} samples of runs {runs:?} for {params} free parameters {names:?}; add runs or fix parameters")]
    TooFewSamples {
        /// Stage.
        stage: String,
        /// Samples.
        samples: usize,
        /// Residuals.
        residuals: usize,
        /// Free parameters.
        params: usize,
        /// Their names.
        names: Vec<String>,
        /// Runs used.
        runs: Vec<String>,
    },
    /// A free parameter has no effect on any residual of its stage.
    #[error("stage '{stage}': parameter '{param}' is not excited by any sample (its Jacobian column is zero): {hint}")]
    Unexcited {
        /// Stage.
        stage: String,
        /// Parameter.
        param: String,
        /// What data would excite it.
        hint: String,
    },
    /// The design is singular: a combination of parameters is not identified.
    #[error("stage '{stage}': singular design (reciprocal condition {rcond:.2e}): the combination {combo} is not identified by the data; fix one of these parameters or add data that separates them")]
    Singular {
        /// Stage.
        stage: String,
        /// Reciprocal condition number.
        rcond: f64,
        /// Dominant parameters of the null direction.
        combo: String,
    },
    /// No usable training samples.
    #[error("no training samples: {0}")]
    NoData(String),
    /// The fitted law fails the physical checks a law file must pass (it would not load).
    #[error(
        "the fitted law is physically impossible ({0}); no law file written, see the report {1}"
    )]
    Impossible(String, String),
    /// The stage that fixes the law stopped at its iteration limit before converging.
    #[error(
        "the fit did not converge: stage '{stage}' stopped after {iterations} iterations at \
         fit.max_iters = {max_iters} before meeting its convergence test; raise fit.max_iters \
         (no law file written)"
    )]
    NotConverged {
        /// Stage name.
        stage: String,
        /// Iterations of its best start.
        iterations: u64,
        /// The configured limit.
        max_iters: u64,
    },
}

/// One stage's outcome.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StageReport {
    /// Stage name.
    pub stage: String,
    /// Outer (re-reference) iteration.
    pub iteration: usize,
    /// Samples used.
    pub samples: usize,
    /// Free parameters.
    pub params: Vec<String>,
    /// |r|^2 before.
    pub cost_initial: f64,
    /// |r|^2 after.
    pub cost_final: f64,
    /// Solver path.
    pub method: String,
    /// Number of starts.
    pub starts: usize,
    /// Local-solver iterations of the best start.
    pub iterations: u64,
    /// Whether the best start met the solver's convergence test (false: stopped by
    /// `fit.max_iters`). Absent in older reports.
    #[serde(default)]
    pub converged: bool,
    /// Skipped (no runs for this stage, or nothing free): why.
    pub skipped: Option<String>,
}

/// The fitted law and everything needed to report it.
#[derive(Debug, Clone)]
pub struct FitOutcome {
    /// Fitted law with validity ranges set from the training data.
    pub law: YuuUmekage,
    /// Report.
    pub report: report::FitReport,
    /// Re-referenced strain per input sample (None: dropped).
    pub e_ref: Vec<Option<nalgebra::Matrix3<f64>>>,
    /// Whether each input sample is held out.
    pub held_out: Vec<bool>,
    /// Parameter definitions (all, fixed included).
    pub params: Vec<ParamDef>,
    /// Covariance of the free parameters of the final stage, in the order of `free_names`.
    pub cov: DMatrix<f64>,
    /// Names of the parameters in `cov`.
    pub free_names: Vec<String>,
    /// How the yield cap (`law.yield_cap`) was fitted; None without `[yield_cap]`.
    pub yield_cap_fit: Option<crate::law::YieldCapFit>,
}

/// All parameter definitions of a config, in a fixed order.
pub fn param_defs(cfg: &Config, path: &std::path::Path) -> Result<Vec<ParamDef>, CalibrateError> {
    let mut v = Vec::new();
    let st = &cfg.state;
    let mut push = |name: &str, unit: &str, target, spec: ParamSpec, amp| {
        v.push(ParamDef {
            name: name.into(),
            unit: unit.into(),
            target,
            spec,
            amplitude: amp,
        })
    };
    push("state.gamma", "Pa", Target::Gamma, st.gamma, true);
    push("state.rho_0", "kg/m^3", Target::Rho0, st.rho_0, false);
    // Only the default form contains rho_max beyond a scale (power: gamma/w^n is one number;
    // exponential: absent), so elsewhere it is held at its value: it still bounds the density.
    let rho_max = match st.form {
        crate::law::StateForm::GutfraindSavage => st.rho_max,
        _ => ParamSpec::fixed(st.rho_max.init),
    };
    push("state.rho_max", "kg/m^3", Target::RhoMax, rho_max, false);
    if let Some(s) = st.shape {
        push("state.shape", st.form.shape_unit(), Target::Shape, s, false);
    }
    for k in 0..6 {
        let (fam, specs) = cfg.coef(k, path)?;
        for (i, s) in specs.into_iter().enumerate() {
            let unit = crate::law::file::coef_param_unit(cfg.options.units, k, &fam, i);
            push(
                &format!("A{}.{}", k + 1, fam.param_name(i)),
                unit,
                Target::Coef(k, i),
                s,
                fam.is_amplitude(i),
            );
        }
    }
    if let Some(r) = &cfg.rate {
        push("B1", "1", Target::B1, r.b1, true);
        push("B2", "1", Target::B2, r.b2, true);
    }
    Ok(v)
}

/// The law at the config's initial values (validity unbounded).
pub fn initial_law(cfg: &Config, path: &std::path::Path) -> Result<YuuUmekage, CalibrateError> {
    let mut a = [Coef::ZERO; 6];
    for (k, ak) in a.iter_mut().enumerate() {
        let (fam, specs) = cfg.coef(k, path)?;
        let p: Vec<f64> = specs.iter().map(|s| s.init).collect();
        *ak = Coef::new(fam, &p);
    }
    let st = &cfg.state;
    let state = StateEquation {
        form: st.form,
        gamma: st.gamma.init,
        rho_0: st.rho_0.init,
        rho_max: st.rho_max.init,
        shape: st.shape.map(|s| s.init).unwrap_or(0.0),
    };
    let alpha = match cfg.options.units {
        crate::law::Units::AlphaCarriesPa => state.gamma,
        crate::law::Units::FCarriesPa => 1.0,
    };
    Ok(YuuUmekage {
        options: cfg.options,
        state,
        alpha,
        a,
        b1: cfg.rate.as_ref().map(|r| r.b1.init).unwrap_or(0.0),
        b2: cfg.rate.as_ref().map(|r| r.b2.init).unwrap_or(0.0),
        grain_diameter: cfg.data.grain_diameter,
        gravity: cfg.data.gravity,
        validity: Validity::UNBOUNDED,
        yield_cap: None,
        plasticity: None,
    })
}

/// Check samples: finite values and rho_b/phi equal to the particle density (1 %).
pub fn check_samples(samples: &[Sample], rho_p: f64) -> Result<(), CalibrateError> {
    for s in samples {
        let bad = |field: &str, value: f64| CalibrateError::BadSample {
            run: s.run.clone(),
            step: s.step,
            field: field.into(),
            value,
        };
        for (n, v) in [("time", s.time), ("rho_b", s.rho_b), ("phi", s.phi)] {
            if !v.is_finite() {
                return Err(bad(n, v));
            }
        }
        for (t, m) in [("E", &s.e), ("D", &s.d), ("S", &s.s)] {
            for (c, (a, b)) in crate::samples::VOIGT_PAIRS.iter().enumerate() {
                if !m[(*a, *b)].is_finite() {
                    return Err(bad(
                        &format!("{t}_{}", crate::samples::VOIGT_NAMES[c]),
                        m[(*a, *b)],
                    ));
                }
            }
        }
        if s.rho_b <= 0.0 || s.phi <= 0.0 {
            return Err(CalibrateError::Units {
                run: s.run.clone(),
                step: s.step,
                msg: format!("rho_b = {} and phi = {} must be positive", s.rho_b, s.phi),
            });
        }
        let rp = s.rho_b / s.phi;
        if (rp / rho_p - 1.0).abs() > 0.01 {
            return Err(CalibrateError::Units {
                run: s.run.clone(),
                step: s.step,
                msg: format!(
                    "rho_b / phi = {rp} kg/m^3 but data.particle_density = {rho_p} kg/m^3 (rho_b in g/cm^3? phi in percent?)"
                ),
            });
        }
    }
    Ok(())
}

fn stage_hint(t: Target) -> &'static str {
    match t {
        Target::Gamma | Target::Rho0 | Target::RhoMax | Target::Shape => {
            "add isotropic compression runs through rho_0"
        }
        Target::Coef(0, _) | Target::Coef(1, _) => "add isotropic or uniaxial compression runs",
        Target::Coef(2, _) => "A3 needs shear strain with normal stress response (simple shear)",
        Target::Coef(3, _) => "A4 needs shear runs (simple or pure shear)",
        Target::Coef(4, _) | Target::Coef(5, _) => {
            "A5/A6 need shear in two planes at once (two-plane shear runs)"
        }
        Target::Coef(_, _) => "add shear runs",
        Target::B1 => "B1 needs normal strain rates (compression or pure shear at several rates)",
        Target::B2 => "B2 needs shear strain rates (simple shear at several rates)",
    }
}

struct Ctx<'a> {
    cfg: &'a Config,
    defs: &'a [ParamDef],
    scale: f64,
    reports: Vec<StageReport>,
    multistart: usize,
}

impl Ctx<'_> {
    /// Run one stage on `samples` over the free parameters `free` (indices into defs).
    #[allow(clippy::too_many_arguments)]
    fn stage(
        &mut self,
        name: &str,
        iteration: usize,
        kind: Kind,
        samples: Vec<FitSample>,
        runs: Vec<String>,
        free: Vec<usize>,
        law: &mut YuuUmekage,
        reref: Option<Arc<fit::RerefCtx>>,
    ) -> Result<Option<(Problem, DVector<f64>, f64)>, CalibrateError> {
        let names: Vec<String> = free.iter().map(|&i| self.defs[i].name.clone()).collect();
        let skip = |why: String| StageReport {
            stage: name.into(),
            iteration,
            samples: samples.len(),
            params: names.clone(),
            cost_initial: 0.0,
            cost_final: 0.0,
            method: String::new(),
            starts: 0,
            iterations: 0,
            converged: true,
            skipped: Some(why),
        };
        if free.is_empty() {
            self.reports.push(skip("no free parameters".into()));
            return Ok(None);
        }
        if samples.is_empty() {
            // Parameters stay at their initial values; the joint stage or the excitation check
            // later reports whether anything else identifies them.
            self.reports
                .push(skip("no runs match this stage's patterns".into()));
            return Ok(None);
        }
        let arc = Arc::new(samples);
        let wc = [self.cfg.fit.weight_normal, self.cfg.fit.weight_shear];
        let tr: Vec<(Target, Transform)> = free
            .iter()
            .map(|&i| (self.defs[i].target, Transform::of(&self.defs[i].spec)))
            .collect();
        let base = *law;
        let scale = self.scale;
        let make = || {
            let mut p = Problem::new(arc.clone(), base, tr.clone(), kind, wc, scale);
            p.reref = reref.clone();
            p
        };
        let p0 = make();
        let m = p0.n_residuals();
        if m <= free.len() {
            return Err(CalibrateError::TooFewSamples {
                stage: name.into(),
                samples: arc.len(),
                residuals: m,
                params: free.len(),
                names,
                runs,
            });
        }
        let u0 = p0.u_of(law);
        let c0 = p0.residuals(&u0).norm_squared();
        // Excitation: an amplitude's column is zero only if no sample has the strain (or
        // rate) component it multiplies, whatever the other parameters are.
        let j0 = p0.jacobian_u(&u0);
        let cmax = (0..free.len())
            .map(|k| j0.column(k).norm())
            .fold(0.0f64, f64::max);
        for (k, &i) in free.iter().enumerate() {
            let d = &self.defs[i];
            let c = j0.column(k).norm();
            // A parameter an earlier stage left at its bound has dx/du ~ 0, so its column in u
            // is zero whatever the data: that says nothing about excitation.
            if fit::pinned_at_bound(&tr[k].1, u0[k]) {
                continue;
            }
            if d.amplitude && !(c > 1e-12 * cmax.max(1e-300)) {
                return Err(CalibrateError::Unexcited {
                    stage: name.into(),
                    param: d.name.clone(),
                    hint: stage_hint(d.target).into(),
                });
            }
        }
        let (best, starts) = fit::multistart(
            make,
            &u0,
            self.multistart,
            self.cfg.fit.seed.wrapping_add(iteration as u64 * 1000),
            self.cfg.fit.max_iters,
            self.cfg.fit.solver,
        );
        let p = make();
        *law = p.law_at(&best.u);
        self.reports.push(StageReport {
            stage: name.into(),
            iteration,
            samples: arc.len(),
            params: names,
            cost_initial: c0,
            cost_final: best.cost,
            method: best.method.clone(),
            starts,
            iterations: best.iterations,
            converged: best.converged,
            skipped: None,
        });
        Ok(Some((p, best.u, best.cost)))
    }
}

/// Held-out flags per run name.
pub fn held_out_runs(cfg: &Config, runs: &BTreeSet<String>) -> BTreeSet<String> {
    let mut h: BTreeSet<String> = runs
        .iter()
        .filter(|r| config::matches_any(&cfg.data.held_out, r))
        .cloned()
        .collect();
    for fam in &cfg.data.held_out_auto {
        let members: Vec<&String> = runs
            .iter()
            .filter(|r| r.starts_with(fam.as_str()))
            .collect();
        if members.len() >= 3 {
            h.insert(members[members.len() / 2].clone());
        }
    }
    h
}

/// The samples with `data.stress_level` applied: the stress of each run matching a pattern
/// multiplied by its factor (first match wins), the others unchanged.
pub fn level_samples(cfg: &Config, samples: &[Sample]) -> Result<Vec<Sample>, CalibrateError> {
    for (p, f) in &cfg.data.stress_level {
        if !(f.is_finite() && *f > 0.0) {
            return Err(CalibrateError::NoData(format!(
                "data.stress_level[\"{p}\"] = {f}: a stress-level factor must be finite and > 0"
            )));
        }
    }
    Ok(samples
        .iter()
        .map(|s| {
            let mut s = s.clone();
            if let Some((_, f)) = cfg
                .data
                .stress_level
                .iter()
                .find(|(p, _)| config::glob_match(p, &s.run))
            {
                s.s *= *f;
            }
            s
        })
        .collect())
}

/// The samples plus the rotated copies of `data.rotated` (their run names with the suffix).
/// An entry matching no run, or a suffix that gives an existing name, is an error.
pub fn rotated_samples(cfg: &Config, samples: Vec<Sample>) -> Result<Vec<Sample>, CalibrateError> {
    let names: BTreeSet<String> = samples.iter().map(|s| s.run.clone()).collect();
    let mut out = samples;
    for (k, r) in cfg.data.rotated.iter().enumerate() {
        if r.suffix.is_empty() || r.euler_deg.iter().any(|a| !a.is_finite()) {
            return Err(CalibrateError::NoData(format!(
                "data.rotated[{k}]: a non-empty suffix and finite angles are needed"
            )));
        }
        let [a, b, c] = r.euler_deg.map(f64::to_radians);
        let rot = nalgebra::Rotation3::from_euler_angles(a, b, c).into_inner();
        let add: Vec<Sample> = out
            .iter()
            .filter(|s| names.contains(&s.run) && config::matches_any(&r.runs, &s.run))
            .map(|s| {
                let mut t = s.clone();
                t.run = format!("{}{}", s.run, r.suffix);
                t.e = rot * s.e * rot.transpose();
                t.d = rot * s.d * rot.transpose();
                t.s = rot * s.s * rot.transpose();
                t
            })
            .collect();
        if add.is_empty() {
            return Err(CalibrateError::NoData(format!(
                "data.rotated[{k}]: no run matches {:?}",
                r.runs
            )));
        }
        if let Some(n) = add.iter().find(|t| names.contains(&t.run)) {
            return Err(CalibrateError::NoData(format!(
                "data.rotated[{k}]: suffix '{}' gives '{}', an existing run",
                r.suffix, n.run
            )));
        }
        out.extend(add);
    }
    Ok(out)
}

/// The state stage's samples: the training samples of the runs `sr`, or under
/// `stages.state_steady` their steady, quasi-static part (the last `steady_fraction` of each
/// run by file order, I <= `max_inertial_number`, mean stress >= `min_pressure`).
fn state_samples(
    cfg: &Config,
    samples: &[Sample],
    train_idx: &[usize],
    sr: &[String],
) -> Vec<usize> {
    let in_stage: Vec<usize> = train_idx
        .iter()
        .copied()
        .filter(|&i| sr.contains(&samples[i].run))
        .collect();
    let Some(f) = cfg.stages.state_steady else {
        return in_stage;
    };
    let mut count: BTreeMap<&str, usize> = BTreeMap::new();
    for &i in &in_stage {
        *count.entry(samples[i].run.as_str()).or_default() += 1;
    }
    let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
    in_stage
        .into_iter()
        .filter(|&i| {
            let s = &samples[i];
            let k = seen.entry(s.run.as_str()).or_default();
            let pos = *k;
            *k += 1;
            let n = count[s.run.as_str()];
            let first = ((1.0 - f.steady_fraction) * n as f64).floor() as usize;
            let p = s.s.trace() / 3.0;
            if pos < first || p < f.min_pressure || p <= 0.0 {
                return false;
            }
            let i_num = crate::law::mu_i::inertial_number(
                crate::law::mu_i::shear_rate(&s.d),
                p,
                cfg.data.grain_diameter,
                cfg.data.particle_density,
            );
            i_num <= f.max_inertial_number
        })
        .collect()
}

/// Fit the law of `cfg` to `samples` (no I/O). `cfg_path` names the config in errors.
/// `data.stress_level` is applied here (see [`level_samples`]).
pub fn fit_samples(
    cfg: &Config,
    samples: &[Sample],
    cfg_path: &std::path::Path,
) -> Result<FitOutcome, CalibrateError> {
    let t_start = std::time::Instant::now();
    check_samples(samples, cfg.data.particle_density)?;
    let leveled = rotated_samples(cfg, level_samples(cfg, samples)?)?;
    let samples = leveled.as_slice();
    if samples.is_empty() {
        return Err(CalibrateError::NoData("the sample files are empty".into()));
    }
    let defs = param_defs(cfg, cfg_path)?;
    let mut law = initial_law(cfg, cfg_path)?;
    let run_set: BTreeSet<String> = samples.iter().map(|s| s.run.clone()).collect();
    let runs: Vec<String> = run_set.iter().cloned().collect();
    let run_idx: BTreeMap<&str, usize> = runs
        .iter()
        .enumerate()
        .map(|(i, r)| (r.as_str(), i))
        .collect();
    let held = held_out_runs(cfg, &run_set);
    let held_out: Vec<bool> = samples.iter().map(|s| held.contains(&s.run)).collect();
    let train_idx: Vec<usize> = (0..samples.len()).filter(|&i| !held_out[i]).collect();
    if train_idx.is_empty() {
        return Err(CalibrateError::NoData("every run is held out".into()));
    }
    let scale = cfg.fit.stress_scale.unwrap_or_else(|| {
        let mut s2 = 0.0;
        for &i in &train_idx {
            s2 += crate::samples::voigt(&samples[i].s)
                .iter()
                .map(|v| v * v)
                .sum::<f64>();
        }
        (s2 / (6 * train_idx.len()) as f64).sqrt().max(1e-12)
    });
    let run_weight = |r: &str| -> f64 {
        cfg.fit
            .run_weights
            .iter()
            .find(|(p, _)| config::glob_match(p, r))
            .map(|(_, w)| *w)
            .unwrap_or(1.0)
    };
    let mut ctx = Ctx {
        cfg,
        defs: &defs,
        scale,
        reports: Vec::new(),
        multistart: cfg.fit.multistart,
    };
    let free_of = |pred: &dyn Fn(Target) -> bool| -> Vec<usize> {
        defs.iter()
            .enumerate()
            .filter(|(_, d)| !d.spec.fixed && pred(d.target))
            .map(|(i, _)| i)
            .collect()
    };
    let is_state = |t: Target| {
        matches!(
            t,
            Target::Gamma | Target::Rho0 | Target::RhoMax | Target::Shape
        )
    };
    let stage_runs = |pats: &[String]| -> Vec<String> {
        runs.iter()
            .filter(|r| !held.contains(*r) && config::matches_any(pats, r))
            .cloned()
            .collect()
    };

    // Stage 1: state equation (no strain needed).
    let mut state_stats: Option<(Vec<String>, DMatrix<f64>, f64)> = None;
    {
        let sr = stage_runs(&cfg.stages.state);
        let keep = state_samples(cfg, samples, &train_idx, &sr);
        let fs: Vec<FitSample> = keep
            .iter()
            .map(|&i| {
                let s = &samples[i];
                FitSample {
                    e: s.e,
                    d: s.d,
                    rho: s.rho_b,
                    s: s.s,
                    w: run_weight(&s.run),
                    run: run_idx[s.run.as_str()],
                }
            })
            .collect();
        let free = free_of(&is_state);
        let names: Vec<String> = free.iter().map(|&i| defs[i].name.clone()).collect();
        if let Some((p, u, cost)) =
            ctx.stage("state", 0, Kind::State, fs, sr, free, &mut law, None)?
        {
            // Intervals of the state-equation parameters from their own stage: used when the
            // joint stage leaves them fixed (joint_state = false), so they still get an error.
            // A parameter pinned at its bound has no interval (the report says AT BOUND):
            // its column (dx/du ~ 0) is left out, as in the joint stage.
            let keep: Vec<usize> = (0..u.len())
                .filter(|&k| !fit::pinned_at_bound(&p.free[k].1, u[k]))
                .collect();
            let jk = p.jacobian_x(&u).select_columns(keep.iter());
            let (cov, _, _) = fit::covariance(&jk, cost);
            state_stats = Some((
                keep.iter().map(|&k| names[k].clone()).collect(),
                cov,
                (p.n_residuals() as f64 - u.len() as f64).max(1.0),
            ));
        }
    }

    let all_samples = Arc::new(samples.to_vec());
    let mut rho0_hist = Vec::new();
    let mut e_ref = Vec::new();
    let mut infos = Vec::new();
    let mut last: Option<(Problem, DVector<f64>, f64)> = None;
    let all = [true; 6];
    let normal = [true, true, true, false, false, false];
    for it in 0..cfg.fit.reference_iterations.max(1) {
        let rho0 = law.state.rho_0;
        rho0_hist.push(rho0);
        let (er, inf) = reref::rereference(
            samples,
            rho0,
            cfg.data.missing_history,
            &cfg.data.chain,
            cfg.data.consistency_tol,
        )?;
        e_ref = er;
        infos = inf;
        // Samples of a stage: its runs' training samples with a strain reference, thinned to at
        // most `fit.subsample` (every k-th, so each run keeps its whole strain range) when
        // `thin`; the final joint refinement always uses every sample.
        let build =
            |pats: Option<&[String]>, thin: bool| -> (Vec<FitSample>, Vec<String>, Vec<usize>) {
                let rs: Vec<String> = match pats {
                    Some(p) => stage_runs(p),
                    None => runs
                        .iter()
                        .filter(|r| !held.contains(*r))
                        .cloned()
                        .collect(),
                };
                let mut index: Vec<usize> = train_idx
                    .iter()
                    .copied()
                    .filter(|&i| rs.contains(&samples[i].run) && e_ref[i].is_some())
                    .collect();
                let cap = cfg.fit.subsample;
                if thin && cap > 0 && index.len() > cap {
                    let k = index.len().div_ceil(cap);
                    index = index.into_iter().step_by(k).collect();
                }
                let v = index
                    .iter()
                    .map(|&i| {
                        let s = &samples[i];
                        FitSample {
                            e: e_ref[i].unwrap_or_default(),
                            d: s.d,
                            rho: s.rho_b,
                            s: s.s,
                            w: run_weight(&s.run),
                            run: run_idx[s.run.as_str()],
                        }
                    })
                    .collect();
                (v, rs, index)
            };
        if it == 0 || !cfg.stages.joint {
            let (fs, rs, _) = build(Some(&cfg.stages.normal), true);
            ctx.stage(
                "normal",
                it,
                Kind::Law { comps: normal },
                fs,
                rs,
                free_of(&|t| matches!(t, Target::Coef(0, _) | Target::Coef(1, _))),
                &mut law,
                None,
            )?;
            let (fs, rs, _) = build(Some(&cfg.stages.shear), true);
            ctx.stage(
                "shear",
                it,
                Kind::Law { comps: all },
                fs,
                rs,
                free_of(&|t| matches!(t, Target::Coef(k, _) if k >= 2)),
                &mut law,
                None,
            )?;
            let (fs, rs, _) = build(Some(&cfg.stages.rate), true);
            ctx.stage(
                "rate",
                it,
                Kind::Law { comps: all },
                fs,
                rs,
                free_of(&|t| matches!(t, Target::B1 | Target::B2)),
                &mut law,
                None,
            )?;
        }
        let joint_state = cfg.fit.joint_state;
        let (fs, rs, index) = build(None, true);
        let full_n = build(None, false).0.len();
        if fs.is_empty() {
            return Err(CalibrateError::NoData(
                "no training sample has a strain reference (missing_history = drop?)".into(),
            ));
        }
        // Joint (or, without it, an evaluation-only problem over the same parameters for the
        // statistics): every free parameter except gamma, the gauge.
        let jfree = free_of(&|t| !matches!(t, Target::Gamma) && (joint_state || !is_state(t)));
        let rho0_free = jfree.iter().any(|&i| defs[i].target == Target::Rho0);
        let rc = rho0_free.then(|| {
            Arc::new(fit::RerefCtx::new(
                all_samples.clone(),
                index.clone(),
                cfg.data.missing_history,
                cfg.data.chain.clone(),
            ))
        });
        if cfg.stages.joint {
            // Two starts: the staged result, and the config's initial values (with the staged
            // state equation). A stage can end in a degenerate corner (a scale parameter at its
            // bound) that the joint problem, seeing all data, would not choose.
            let mut alt = initial_law(cfg, cfg_path)?;
            alt.state = law.state;
            alt.alpha = law.alpha;
            let mut law_b = alt;
            let a = ctx.stage(
                "joint",
                it,
                Kind::Law { comps: all },
                fs.clone(),
                rs.clone(),
                jfree.clone(),
                &mut law,
                rc.clone(),
            )?;
            let b = ctx.stage(
                "joint_from_init",
                it,
                Kind::Law { comps: all },
                fs,
                rs.clone(),
                jfree.clone(),
                &mut law_b,
                rc,
            )?;
            last = match (a, b) {
                // The alternative must be clearly better (both usually converge to the same optimum).
                (Some(a), Some(b)) if b.2 < 0.5 * a.2 => {
                    law = law_b;
                    Some(b)
                }
                (a, _) => a,
            };
            if full_n > last.as_ref().map(|l| l.0.samples.len()).unwrap_or(full_n) {
                // Refine on every sample from the thinned optimum (few iterations).
                let (fs, rs, index) = build(None, false);
                let rc = rho0_free.then(|| {
                    Arc::new(fit::RerefCtx::new(
                        all_samples.clone(),
                        index,
                        cfg.data.missing_history,
                        cfg.data.chain.clone(),
                    ))
                });
                let ms = ctx.multistart;
                ctx.multistart = 1;
                last = ctx.stage(
                    "joint_full",
                    it,
                    Kind::Law { comps: all },
                    fs,
                    rs,
                    jfree,
                    &mut law,
                    rc,
                )?;
                ctx.multistart = ms;
            }
        } else {
            let tr: Vec<(Target, Transform)> = jfree
                .iter()
                .map(|&i| (defs[i].target, Transform::of(&defs[i].spec)))
                .collect();
            let p = Problem::new(
                Arc::new(fs),
                law,
                tr,
                Kind::Law { comps: all },
                [cfg.fit.weight_normal, cfg.fit.weight_shear],
                scale,
            );
            let u = p.u_of(&law);
            let c = p.residuals(&u).norm_squared();
            last = Some((p, u, c));
        }
        let moved = (law.state.rho_0 - rho0).abs();
        // A joint fit with rho_0 free re-references inside its residuals: already consistent.
        if moved <= 1e-6 * rho0 || (rho0_free && cfg.stages.joint) {
            break;
        }
    }
    // Final re-reference with the final rho_0 (for the statistics and plots).
    if (law.state.rho_0 - rho0_hist.last().copied().unwrap_or(law.state.rho_0)).abs() > 0.0 {
        let (er, inf) = reref::rereference(
            samples,
            law.state.rho_0,
            cfg.data.missing_history,
            &cfg.data.chain,
            cfg.data.consistency_tol,
        )?;
        e_ref = er;
        infos = inf;
    }
    rho0_hist.push(law.state.rho_0);

    // Covariance of the final free parameters. A parameter driven hard into one of its bounds
    // (the bound transform's dx/du underflowed to exactly 0, as for u = -2.5e4 on the real
    // data) has no J_x column: J_x = J_u / (dx/du) is 0/0 = NaN there, and one NaN column used
    // to poison the whole eigen-decomposition (reciprocal condition 0, an empty "combination").
    // Such a parameter is held at its bound for the statistics (`AT BOUND`, no interval). A
    // parameter merely near its bound (dx/du > 0) keeps its column, so its neighbours'
    // intervals still show that the data do not pin it.
    let (cov, free_names, singular) = match &last {
        Some((p, u, cost)) => {
            let jx = p.jacobian_x(u);
            let name_of = |t: Target| {
                defs.iter()
                    .find(|d| d.target == t)
                    .map(|d| d.name.clone())
                    .unwrap_or_default()
            };
            let keep: Vec<usize> = p
                .free
                .iter()
                .enumerate()
                .filter(|(k, (_, tr))| tr.dxdu(u[*k]).abs() > 0.0)
                .map(|(k, _)| k)
                .collect();
            let bad: Vec<String> = keep
                .iter()
                .filter(|&&k| jx.column(k).iter().any(|v| !v.is_finite()))
                .map(|&k| name_of(p.free[k].0))
                .collect();
            if !bad.is_empty() {
                return Err(CalibrateError::Singular {
                    stage: "joint".into(),
                    rcond: f64::NAN,
                    combo: format!(
                        "(non-finite Jacobian columns of {}: the stress is not differentiable there)",
                        bad.join(", ")
                    ),
                });
            }
            let jk = jx.select_columns(keep.iter());
            let (cov, rcond, null) = fit::covariance(&jk, *cost);
            let names: Vec<String> = keep.iter().map(|&k| name_of(p.free[k].0)).collect();
            (
                cov,
                names.clone(),
                (rcond, fit::describe_null(&null, &names)),
            )
        }
        None => (DMatrix::zeros(0, 0), vec![], (1.0, String::new())),
    };
    if !(singular.0 >= 1e-10) {
        return Err(CalibrateError::Singular {
            stage: "joint".into(),
            rcond: singular.0,
            combo: singular.1,
        });
    }

    // Validity ranges from the training samples with a strain reference.
    let mut v = Validity {
        strain: [f64::INFINITY, 0.0],
        rho_b: [f64::INFINITY, 0.0],
        rate: [f64::INFINITY, 0.0],
    };
    for &i in &train_idx {
        if let Some(e) = e_ref[i] {
            let s = &samples[i];
            let x = law.strain_norm(&e);
            let dn = s.d.norm();
            v.strain = [v.strain[0].min(x), v.strain[1].max(x)];
            v.rho_b = [v.rho_b[0].min(s.rho_b), v.rho_b[1].max(s.rho_b)];
            v.rate = [v.rate[0].min(dn), v.rate[1].max(dn)];
        }
    }
    let mut law_out = law;
    v.rho_b[1] = v.rho_b[1].min(law.state.rho_cap());
    law_out.validity = v;
    // The yield cap: from the same training samples, independent of the fitted coefficients.
    let yield_cap_fit = match &cfg.yield_cap {
        Some(yc) => {
            let (cap, f) = yield_cap::fit(yc, samples, &held_out)?;
            law_out.yield_cap = Some(cap);
            Some(f)
        }
        None => None,
    };
    if let Some(pc) = &cfg.plasticity {
        let bad = |field: &str, msg: String| config::ConfigError::Invalid {
            path: cfg_path.to_path_buf(),
            key: format!("plasticity.{field}"),
            msg,
        };
        if pc.form != "elastic_strain_return" {
            return Err(bad(
                "form",
                format!("'{}': known forms: elastic_strain_return", pc.form),
            )
            .into());
        }
        if cfg.yield_cap.is_none() {
            return Err(bad("form", "needs a [yield_cap] block to return onto".into()).into());
        }
        let rd = pc.reset_packing * cfg.data.particle_density;
        if !(pc.reset_packing.is_finite() && pc.reset_packing > 0.0 && rd <= law_out.state.rho_0) {
            return Err(bad(
                "reset_packing",
                format!(
                    "{} must be > 0 and at most the fitted jamming packing {:.4}",
                    pc.reset_packing,
                    law_out.state.rho_0 / cfg.data.particle_density
                ),
            )
            .into());
        }
        law_out.plasticity = Some(crate::law::Plasticity { reset_density: rd });
    }
    let mut warnings = Vec::new();
    // The last fitted stage fixes the law: it must converge. Earlier stages only give later
    // ones their start, so one stopped at the limit is a warning.
    let fitted: Vec<&StageReport> = ctx.reports.iter().filter(|r| r.skipped.is_none()).collect();
    if let Some((last, earlier)) = fitted.split_last() {
        if !last.converged {
            return Err(CalibrateError::NotConverged {
                stage: last.stage.clone(),
                iterations: last.iterations,
                max_iters: cfg.fit.max_iters,
            });
        }
        for r in earlier.iter().filter(|r| !r.converged) {
            warnings.push(format!(
                "stage '{}' stopped after {} iterations at fit.max_iters = {} before its convergence test; later stages start from it",
                r.stage, r.iterations, cfg.fit.max_iters
            ));
        }
    }
    if singular.0 < 1e-6 {
        warnings.push(format!(
            "ill-conditioned design (reciprocal condition {:.2e}); weakest direction: {}",
            singular.0, singular.1
        ));
    }
    for h in &infos {
        match h.reference.as_str() {
            "isotropic_assumption" => warnings.push(format!(
                "history {:?} never reaches rho_0 = {:.2}: assumed an isotropic compression from rho_0 to its reference density {:.2}",
                h.runs, law.state.rho_0, h.rho_reference
            )),
            "kept" => warnings.push(format!(
                "history {:?} never reaches rho_0: its own reference kept (the law cannot carry its pre-stress)",
                h.runs
            )),
            "dropped" => warnings.push(format!("history {:?} never reaches rho_0: dropped", h.runs)),
            _ => {}
        }
    }
    if cfg.data.missing_history == MissingHistory::Keep {
        warnings.push("missing_history = keep: pre-stressed packings at E = 0 bias the fit".into());
    }
    if let Some(m) = law_out.check() {
        warnings.push(format!("fitted law fails the physical check: {m}"));
    }
    let rep = report::build(
        &law_out,
        &defs,
        &cov,
        &free_names,
        samples,
        &e_ref,
        &held_out,
        ctx.reports,
        infos,
        rho0_hist,
        warnings,
        scale,
        last.as_ref()
            .map(|l| (l.0.n_residuals(), l.2))
            .unwrap_or((0, 0.0)),
        t_start.elapsed().as_secs_f64(),
    );
    let mut rep = rep;
    if let Some((names, scov, dof)) = &state_stats {
        let t = fit::t975(*dof);
        for pr in rep
            .parameters
            .iter_mut()
            .filter(|pr| pr.se.is_none() && !pr.fixed)
        {
            if let Some(k) = names.iter().position(|n| *n == pr.name) {
                let se = scov[(k, k)].max(0.0).sqrt();
                pr.se = Some(se);
                pr.ci95 = Some([pr.value - t * se, pr.value + t * se]);
            }
        }
    }
    let _ = Family::Zero;
    Ok(FitOutcome {
        law: law_out,
        report: rep,
        e_ref,
        held_out,
        params: defs,
        cov,
        free_names,
        yield_cap_fit,
    })
}

/// The samples of `files` (relative to the config's folder) and each file's SHA-256 for the
/// law's provenance.
pub fn read_samples(
    config_path: &std::path::Path,
    files: &[PathBuf],
) -> Result<(Vec<Sample>, Vec<crate::law::file::FileHash>), CalibrateError> {
    let base = config_path.parent().unwrap_or(std::path::Path::new("."));
    let mut samples = Vec::new();
    let mut hashes = Vec::new();
    for f in files {
        let p = base.join(f);
        samples.extend(crate::samples::read_csv_file(&p)?);
        let h = crate::law::file::sha256_file(&p).map_err(|cause| CalibrateError::Io {
            path: p.clone(),
            cause,
        })?;
        hashes.push(crate::law::file::FileHash {
            path: f.display().to_string(),
            sha256: h,
        });
    }
    Ok((samples, hashes))
}

/// `grainsph fit CONFIG -o LAW`: read the config and samples, fit, write the law file, the
/// report (`<law stem>.report.json`) and plots (`<law stem>-plots/`). Returns a one-paragraph
/// summary for the terminal.
pub fn run_fit(
    config_path: &std::path::Path,
    out: &std::path::Path,
    plots: Option<bool>,
) -> Result<String, CalibrateError> {
    let text = std::fs::read_to_string(config_path).map_err(|cause| CalibrateError::Io {
        path: config_path.to_path_buf(),
        cause,
    })?;
    // The law a config fits: `law = "mu_i"` at its top selects the mu(I) comparator.
    if let Ok(v) = text.parse::<toml::Table>() {
        if v.get("law").and_then(|x| x.as_str()) == Some("mu_i") {
            return mu_i::run_fit(config_path, &text, out);
        }
    }
    let cfg = Config::parse(&text, config_path)?;
    let (samples, hashes) = read_samples(config_path, &cfg.data.samples)?;
    let outcome = fit_samples(&cfg, &samples, config_path)?;
    let stem = out.with_extension("");
    let rep_path = PathBuf::from(format!("{}.report.json", stem.display()));
    let js = serde_json::to_string_pretty(&outcome.report).unwrap_or_default();
    crate::output::atomic::write_file(&rep_path, js + "\n").map_err(|cause| {
        CalibrateError::Io {
            path: rep_path.clone(),
            cause,
        }
    })?;
    if let Some(m) = outcome.law.check() {
        return Err(CalibrateError::Impossible(
            m,
            rep_path.display().to_string(),
        ));
    }
    let prov = crate::law::file::Provenance {
        samples: hashes,
        config: Some(crate::law::file::FileHash {
            path: config_path.display().to_string(),
            sha256: crate::law::file::sha256_hex(text.as_bytes()),
        }),
        config_text: Some(text.clone()),
        code_version: crate::code_version(),
        date: crate::law::file::utc_now_iso8601(),
        notes: "fitted by grainsph fit; statistics in the report file next to this law".into(),
    };
    let mut lf = crate::law::LawFile::from_law(
        &outcome.law,
        "fitted",
        Some(outcome.report.summary_json()),
        prov,
    );
    lf.yield_cap = outcome
        .law
        .yield_cap
        .map(|c| crate::law::file::YieldCapFile::new(&c, outcome.yield_cap_fit.clone()));
    if let (Some(p), Some(pc)) = (lf.plasticity.as_mut(), cfg.plasticity.as_ref()) {
        p.reason = pc.reason.clone();
    }
    lf.save(out)?;
    let mut msg = outcome.report.text_summary();
    if let (Some(c), Some(f)) = (&outcome.law.yield_cap, &outcome.yield_cap_fit) {
        msg.push_str(&format!(
            "\nyield cap: M = {:.4} (q/p quantile {} of {} steady-shear samples of {:?}; median {:.4}): friction angle {:.2} deg in triaxial compression, {:.2} deg at the DEM's b = {:.3} (DEM mean {:.2} deg), {:.2} deg in plane strain with sigma_2 = p",
            c.m,
            f.quantile,
            f.samples,
            f.runs_used,
            f.q_over_p_median,
            c.friction_angle_deg(0.0),
            c.friction_angle_deg(f.lode_b_mean),
            f.lode_b_mean,
            f.dem_friction_angle_mean_deg,
            c.friction_angle_deg(0.5)
        ));
        if let Some(l) = &f.lode {
            msg.push_str(&format!(
                "\nLode-smooth section: alpha = {:.3} ({}; sin 3 theta over [{:.2}, {:.2}]), friction angle {:.2} deg in triaxial extension; RMS of q/p about its median level {:.4} (the circle's {:.4})",
                l.alpha,
                l.how,
                l.sin3_range[0],
                l.sin3_range[1],
                c.friction_angle_deg(1.0),
                l.rms_q_over_p,
                l.rms_q_over_p_circle
            ));
        }
    }
    if plots.unwrap_or(cfg.fit.plots) {
        let dir = PathBuf::from(format!("{}-plots", stem.display()));
        std::fs::create_dir_all(&dir).map_err(|cause| CalibrateError::Io {
            path: dir.clone(),
            cause,
        })?;
        let n = report::plots(&outcome, &level_samples(&cfg, &samples)?, &dir)?;
        msg.push_str(&format!("\n{n} plots in {}", dir.display()));
    }
    msg.push_str(&format!(
        "\nlaw: {}\nreport: {}",
        out.display(),
        rep_path.display()
    ));
    Ok(msg)
}
