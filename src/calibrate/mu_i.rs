//! Fitting the elasto-plastic mu(I) law (`law::mu_i`) to the DEM samples: the comparator of
//! the Yuu & Umekage fit, from the same sample files, selected by `law = "mu_i"` at the top
//! of a calibration config (format: `docs/law.md`, "The mu(I) comparator").
//!
//! Three independent least-squares problems, each with a closed-form inner solve:
//! - **friction** mu(I) = mu_s + (mu_2 - mu_s) / (1 + I_0 / I) on the steady part of the
//!   shear runs (q/p against I = gamma_dot d / sqrt(p / rho_s), gamma_dot = sqrt(2 D':D')):
//!   linear in (mu_s, mu_2 - mu_s) for a given I_0, so I_0 is scanned on a log grid and
//!   refined by golden section, and the inner problem solved exactly (mu_2 >= mu_s enforced);
//! - **state equation** p = P(rho) (Gutfraind-Savage) on the same steady samples at low I
//!   (the pressure of material at its critical state, which is what flowing and arrested
//!   material carries), rho_0 fixed at the config's jamming density: linear in gamma for a
//!   given rho_max, rho_max scanned and refined the same way;
//! - **shear modulus** G / p = median over the early loading of the shear runs of
//!   (q/p) / (sqrt(6) |dev E|) (the secant stiffness before the stress ratio reaches a
//!   fraction of mu_s).
//!
//! Every statistic is reported per run as well as in aggregate, training and held-out apart.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::Matrix3;
use serde::Deserialize;

use super::config::{glob_match, matches_any, ConfigError};
use super::report::LOADED_FRACTION;
use super::CalibrateError;
use crate::law::file::{sha256_hex, utc_now_iso8601, FileHash, Provenance};
use crate::law::mu_i::{shear_rate, MuI, MuIFile, MuOfI};
use crate::law::{StateEquation, StateForm};
use crate::samples::Sample;

/// Data block of a mu(I) config.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuIData {
    /// Sample files (relative to the config).
    pub samples: Vec<PathBuf>,
    /// Grain density rho_s, kg/m^3.
    pub particle_density: f64,
    /// Grain diameter d, m.
    pub grain_diameter: f64,
    /// Stress scale factors by run pattern (as in the Yuu & Umekage config).
    #[serde(default)]
    pub stress_level: BTreeMap<String, f64>,
    /// Runs predicted, not fitted.
    #[serde(default)]
    pub held_out: Vec<String>,
}

/// Friction block.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionConfig {
    /// Shear runs whose steady part enters.
    pub runs: Vec<String>,
    /// The last fraction of each run's samples taken as steady (default 0.4).
    #[serde(default = "steady")]
    pub steady_fraction: f64,
    /// Samples below this pressure are left out, Pa (default 100).
    #[serde(default = "p_min")]
    pub min_pressure: f64,
    /// Search range of I_0 (default [1e-4, 1]): data up to I ~ 0.2 fix the initial slope
    /// (mu_2 - mu_s) / I_0 but hardly the plateau mu_2, which runs away with an unbounded I_0.
    #[serde(default = "i0_range")]
    pub i0_range: [f64; 2],
}

/// State-equation block.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuIStateConfig {
    /// Search range of rho_0, kg/m^3: the density where steadily sheared material starts to
    /// carry pressure (below the isotropic jamming density: shear jamming).
    pub rho_0_range: [f64; 2],
    /// Only steady samples with I at most this enter (default 0.03).
    #[serde(default = "i_qs")]
    pub max_inertial_number: f64,
    /// Search range of rho_max, kg/m^3.
    pub rho_max_range: [f64; 2],
}

/// Elastic block.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElasticConfig {
    /// Shear runs whose early loading enters.
    pub runs: Vec<String>,
    /// Samples until q/p first reaches this fraction of mu_s (default 0.5).
    #[serde(default = "half")]
    pub ratio_fraction: f64,
}

fn steady() -> f64 {
    0.4
}
fn p_min() -> f64 {
    100.0
}
fn i_qs() -> f64 {
    0.03
}
fn i0_range() -> [f64; 2] {
    [1e-4, 1.0]
}
fn half() -> f64 {
    0.5
}

/// A mu(I) calibration config.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuIConfig {
    /// "mu_i".
    pub law: String,
    /// Data.
    pub data: MuIData,
    /// Friction.
    pub friction: FrictionConfig,
    /// State equation.
    pub state: MuIStateConfig,
    /// Shear modulus.
    pub elastic: ElasticConfig,
}

/// One steady sample: run, I, q/p, p, rho.
#[derive(Debug, Clone, Copy)]
struct Steady<'a> {
    run: &'a str,
    i: f64,
    ratio: f64,
    p: f64,
    rho: f64,
}

/// p and q = sqrt(3/2 s:s) of a stress.
fn pq(s: &Matrix3<f64>) -> (f64, f64) {
    crate::law::yield_cap::invariants(s)
}

fn level(cfg: &MuIConfig, run: &str) -> f64 {
    cfg.data
        .stress_level
        .iter()
        .find(|(k, _)| glob_match(k, run))
        .map_or(1.0, |(_, v)| *v)
}

/// Samples grouped by run, in file order.
fn by_run(samples: &[Sample]) -> BTreeMap<&str, Vec<&Sample>> {
    let mut m: BTreeMap<&str, Vec<&Sample>> = BTreeMap::new();
    for s in samples {
        m.entry(s.run.as_str()).or_default().push(s);
    }
    m
}

fn steady_samples<'a>(
    cfg: &MuIConfig,
    runs: &BTreeMap<&'a str, Vec<&'a Sample>>,
) -> Vec<Steady<'a>> {
    let fc = &cfg.friction;
    let mut out = Vec::new();
    for (run, v) in runs {
        if !matches_any(&fc.runs, run) {
            continue;
        }
        let n0 = ((1.0 - fc.steady_fraction) * v.len() as f64).floor() as usize;
        for s in &v[n0..] {
            let (p, q) = pq(&(s.s * level(cfg, run)));
            if p < fc.min_pressure {
                continue;
            }
            let gd = shear_rate(&s.d);
            let i = crate::law::mu_i::inertial_number(
                gd,
                p,
                cfg.data.grain_diameter,
                cfg.data.particle_density,
            );
            out.push(Steady {
                run,
                i,
                ratio: q / p,
                p,
                rho: s.rho_b,
            });
        }
    }
    out
}

/// Least squares of y = a + b x with b >= 0 and a + b <= [`MU_2_MAX`]; returns (a, b, sse).
fn line_nonneg(x: &[f64], y: &[f64]) -> (f64, f64, f64) {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let mut b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    if b < 0.0 {
        b = 0.0;
    }
    let mut a = my - b * mx;
    if a + b > MU_2_MAX {
        // On the bound mu_2 = a + b = MU_2_MAX: y - MU_2_MAX = b (x - 1).
        let (mut num, mut den) = (0.0, 0.0);
        for (u, v) in x.iter().zip(y) {
            num += (u - 1.0) * (v - MU_2_MAX);
            den += (u - 1.0) * (u - 1.0);
        }
        b = if den > 0.0 { (num / den).max(0.0) } else { 0.0 };
        a = MU_2_MAX - b;
    }
    let sse = x.iter().zip(y).map(|(u, v)| (v - a - b * u).powi(2)).sum();
    (a, b, sse)
}

/// Largest mu_2 the fit returns: below 1.5, where the cone starts to admit tension.
pub const MU_2_MAX: f64 = 1.45;

/// Minimise a 1D function on a log-spaced grid of [lo, hi], then golden section around the best
/// grid point. Returns the argument.
fn scan_min(lo: f64, hi: f64, f: impl Fn(f64) -> f64) -> f64 {
    let n = 160;
    let (la, lb) = (lo.ln(), hi.ln());
    let at = |k: usize| (la + (lb - la) * k as f64 / n as f64).exp();
    let best = (0..=n)
        .map(|k| (k, f(at(k))))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(0, |b| b.0);
    let (mut a, mut b) = (at(best.saturating_sub(1)).ln(), at((best + 1).min(n)).ln());
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..80 {
        let c = b - g * (b - a);
        let d = a + g * (b - a);
        if f(c.exp()) < f(d.exp()) {
            b = d;
        } else {
            a = c;
        }
    }
    (0.5 * (a + b)).exp()
}

/// Friction fit: (mu_s, mu_2, I0) of the training steady samples.
fn fit_friction(st: &[Steady], range: [f64; 2]) -> MuOfI {
    let x = |i0: f64| {
        st.iter()
            .map(|s| 1.0 / (1.0 + i0 / s.i))
            .collect::<Vec<_>>()
    };
    let y: Vec<f64> = st.iter().map(|s| s.ratio).collect();
    let i0 = scan_min(range[0], range[1], |i0| line_nonneg(&x(i0), &y).2);
    let (a, b, _) = line_nonneg(&x(i0), &y);
    MuOfI {
        mu_s: a,
        mu_2: a + b,
        i0,
    }
}

/// State-equation fit: (gamma, rho_0, rho_max), p = gamma (rho - rho_0)/(rho_max - rho): gamma
/// in closed form, rho_max scanned for each rho_0, rho_0 scanned (nested golden sections).
fn fit_state(cfg: &MuIStateConfig, st: &[Steady]) -> StateEquation {
    let pts: Vec<&Steady> = st
        .iter()
        .filter(|s| s.i <= cfg.max_inertial_number)
        .collect();
    let gamma_sse = |r0: f64, rmax: f64| {
        // One-parameter least squares for gamma with x = max(rho - rho_0, 0)/(rmax - rho).
        let x = |s: &Steady| (s.rho - r0).max(0.0) / (rmax - s.rho);
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for s in &pts {
            sxy += x(s) * s.p;
            sxx += x(s) * x(s);
        }
        let g = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        let sse: f64 = pts.iter().map(|s| (s.p - g * x(s)).powi(2)).sum();
        (g, sse)
    };
    let rhi = cfg.rho_max_range[1];
    let rlo = cfg.rho_max_range[0].max(pts.iter().fold(0.0f64, |m, s| m.max(s.rho)) + 1.0);
    let best_rmax = |r0: f64| scan_min(rlo, rhi, |r| gamma_sse(r0, r).1);
    let r0 = scan_min(cfg.rho_0_range[0], cfg.rho_0_range[1], |r0| {
        gamma_sse(r0, best_rmax(r0)).1
    });
    let rmax = best_rmax(r0);
    StateEquation {
        form: StateForm::GutfraindSavage,
        gamma: gamma_sse(r0, rmax).0,
        rho_0: r0,
        rho_max: rmax,
        shape: 0.0,
    }
}

/// G/p: median secant (q/p)/(sqrt 6 |dev E|) over the early loading of the elastic runs.
fn fit_shear_modulus(
    cfg: &MuIConfig,
    runs: &BTreeMap<&str, Vec<&Sample>>,
    mu_s: f64,
) -> (f64, usize) {
    let mut v = Vec::new();
    for (run, s) in runs {
        if !matches_any(&cfg.elastic.runs, run) || matches_any(&cfg.data.held_out, run) {
            continue;
        }
        let e0 = s.first().map_or(Matrix3::zeros(), |x| x.e);
        for x in s {
            let (p, q) = pq(&x.s);
            if p <= 0.0 {
                continue;
            }
            let de = x.e - e0;
            let dev = de - Matrix3::identity() * (de.trace() / 3.0);
            let r = q / p;
            if r >= cfg.elastic.ratio_fraction * mu_s {
                break;
            }
            let n = dev.norm();
            if n > 1e-6 {
                v.push(r / (6f64.sqrt() * n));
            }
        }
    }
    let n = v.len();
    if n == 0 {
        return (f64::NAN, 0);
    }
    v.sort_by(f64::total_cmp);
    (v[n / 2], n)
}

/// R^2 and RMSE of predictions against data.
fn stats(y: &[f64], f: &[f64]) -> serde_json::Value {
    let n = y.len().max(1) as f64;
    let m = y.iter().sum::<f64>() / n;
    let sst: f64 = y.iter().map(|v| (v - m).powi(2)).sum();
    let sse: f64 = y.iter().zip(f).map(|(a, b)| (a - b).powi(2)).sum();
    serde_json::json!({
        "samples": y.len(),
        "rmse": (sse / n).sqrt(),
        "r2": if sst > 0.0 { 1.0 - sse / sst } else { f64::NAN },
        "mean_data": m,
        "mean_law": f.iter().sum::<f64>() / n,
    })
}

/// The law's stress along one DEM run: the stored elastic strain integrated from zero at the
/// run's first sample with the DEM's rate of deformation (trapezoid in time; the spin is left
/// out: at elastic strains of ~1 % its terms are ~1 % of d), returned onto q/p = mu(I) after
/// every sample interval, p = P(rho). Returns the predicted stresses.
pub fn predict_run(law: &MuI, run: &[&Sample], level: f64) -> Vec<Matrix3<f64>> {
    let rules = crate::law::MaterialRules::default();
    let mut e = Matrix3::zeros();
    let mut out = Vec::with_capacity(run.len());
    let mut cc = crate::law::ClampCounts::default();
    for (k, s) in run.iter().enumerate() {
        if k > 0 {
            let a = run[k - 1];
            let dt = s.time - a.time;
            if dt > 0.0 {
                e += (a.d + s.d) * (0.5 * dt);
            }
        }
        use crate::law::ConstitutiveLaw;
        law.project_state(&mut e, s.rho_b, &s.d, &rules);
        out.push(law.stress(&e, &s.d, s.rho_b, &mut cc) / level);
    }
    out
}

/// Per-component statistics of predictions `f` against DEM stresses `y` of one run: R^2 and
/// RMSE per component (xx yy zz xy yz zx), whether it is loaded (DEM RMS at least
/// [`LOADED_FRACTION`] of the largest), and the smallest R^2 over the loaded ones.
pub fn component_stats(y: &[Matrix3<f64>], f: &[Matrix3<f64>]) -> serde_json::Value {
    let comp = crate::samples::VOIGT_PAIRS;
    let n = y.len().max(1) as f64;
    let mut r2 = [f64::NAN; 6];
    let mut rmse = [0.0; 6];
    let mut rms = [0.0; 6];
    for (c, &(i, j)) in comp.iter().enumerate() {
        let m = y.iter().map(|s| s[(i, j)]).sum::<f64>() / n;
        let sst: f64 = y.iter().map(|s| (s[(i, j)] - m).powi(2)).sum();
        let sse: f64 = y
            .iter()
            .zip(f)
            .map(|(a, b)| (a[(i, j)] - b[(i, j)]).powi(2))
            .sum();
        rms[c] = (y.iter().map(|s| s[(i, j)].powi(2)).sum::<f64>() / n).sqrt();
        rmse[c] = (sse / n).sqrt();
        r2[c] = if sst > 0.0 { 1.0 - sse / sst } else { f64::NAN };
    }
    let top = rms.iter().fold(0.0f64, |a, &b| a.max(b));
    let loaded: Vec<bool> = rms
        .iter()
        .map(|&r| r >= LOADED_FRACTION * top && r > 0.0)
        .collect();
    let min_loaded = (0..6)
        .filter(|&c| loaded[c])
        .map(|c| r2[c])
        .fold(f64::INFINITY, f64::min);
    serde_json::json!({"samples": y.len(), "r2": r2, "rmse_pa": rmse, "rms_dem_pa": rms,
        "loaded": loaded, "min_r2_loaded": min_loaded})
}

/// Fit the mu(I) law from `samples` per `cfg`; returns the law and its report.
pub fn fit(
    cfg: &MuIConfig,
    samples: &[Sample],
    path: &Path,
) -> Result<(MuI, serde_json::Value), CalibrateError> {
    let bad = |key: &str, msg: String| {
        CalibrateError::Config(ConfigError::Invalid {
            path: path.to_path_buf(),
            key: key.into(),
            msg,
        })
    };
    let runs = by_run(samples);
    let all = steady_samples(cfg, &runs);
    let (train, held): (Vec<Steady>, Vec<Steady>) = all
        .iter()
        .partition(|s| !matches_any(&cfg.data.held_out, s.run));
    if train.len() < 3 {
        return Err(bad(
            "friction.runs",
            format!(
                "{} steady training samples (need at least 3): no run matches {:?} with p >= {} Pa",
                train.len(),
                cfg.friction.runs,
                cfg.friction.min_pressure
            ),
        ));
    }
    let friction = fit_friction(&train, cfg.friction.i0_range);
    let state = fit_state(&cfg.state, &train);
    let (g, ng) = fit_shear_modulus(cfg, &runs, friction.mu_s);
    if ng == 0 || !g.is_finite() {
        return Err(bad(
            "elastic.runs",
            format!("no early-loading sample in runs {:?}", cfg.elastic.runs),
        ));
    }
    let rho_lo = all.iter().fold(f64::INFINITY, |m, s| m.min(s.rho));
    let rho_hi = all.iter().fold(0.0f64, |m, s| m.max(s.rho));
    let law = MuI {
        state,
        shear_modulus_ratio: g,
        friction,
        grain_diameter: cfg.data.grain_diameter,
        grain_density: cfg.data.particle_density,
        rho_range: [rho_lo.min(state.rho_0), rho_hi.min(state.rho_cap())],
    };
    if let Some(m) = law.check() {
        return Err(CalibrateError::Impossible(m, path.display().to_string()));
    }
    // Statistics: q/p against mu(I), p against P(rho), per run and in aggregate.
    let per = |set: &[Steady]| {
        let mut m: BTreeMap<String, serde_json::Value> = BTreeMap::new();
        let mut names: Vec<&str> = set.iter().map(|s| s.run).collect();
        names.dedup();
        for r in names {
            let sub: Vec<&Steady> = set.iter().filter(|s| s.run == r).collect();
            let y: Vec<f64> = sub.iter().map(|s| s.ratio).collect();
            let f: Vec<f64> = sub.iter().map(|s| friction.mu(s.i)).collect();
            let yp: Vec<f64> = sub.iter().map(|s| s.p).collect();
            let fp: Vec<f64> = sub.iter().map(|s| state.pressure(s.rho)).collect();
            let i_mean = sub.iter().map(|s| s.i).sum::<f64>() / sub.len() as f64;
            m.insert(
                r.to_string(),
                serde_json::json!({"I_mean": i_mean, "q_over_p": stats(&y, &f), "p": stats(&yp, &fp)}),
            );
        }
        let y: Vec<f64> = set.iter().map(|s| s.ratio).collect();
        let f: Vec<f64> = set.iter().map(|s| friction.mu(s.i)).collect();
        serde_json::json!({"q_over_p": stats(&y, &f), "runs": m})
    };
    // The law along every run's own path, per component.
    let mut paths = serde_json::Map::new();
    for (run, v) in &runs {
        let lv = level(cfg, run);
        let f = predict_run(&law, v, lv);
        let y: Vec<Matrix3<f64>> = v.iter().map(|s| s.s).collect();
        let mut st = component_stats(&y, &f);
        st["held_out"] = serde_json::json!(matches_any(&cfg.data.held_out, run));
        paths.insert(run.to_string(), st);
    }
    let report = serde_json::json!({
        "per_run_along_path": paths,
        "law": "mu_i",
        "friction": {"mu_s": friction.mu_s, "mu_2": friction.mu_2, "I0": friction.i0,
                     "friction_angle_deg_at_mu_s_plane_strain": (friction.mu_s / 3f64.sqrt()).asin().to_degrees()},
        "state_equation": {"gamma_pa": state.gamma, "rho_0": state.rho_0, "rho_max": state.rho_max,
                           "samples": train.iter().filter(|s| s.i <= cfg.state.max_inertial_number).count()},
        "shear_modulus_ratio": {"value": g, "samples": ng},
        "training": per(&train),
        "held_out": per(&held),
    });
    Ok((law, report))
}

/// `grainsph fit` for a `law = "mu_i"` config: fit, write the law file and the report next
/// to it; returns the terminal summary.
pub fn run_fit(config_path: &Path, text: &str, out: &Path) -> Result<String, CalibrateError> {
    let cfg: MuIConfig = toml::from_str(text).map_err(|e| ConfigError::Toml {
        path: config_path.to_path_buf(),
        msg: e.to_string(),
    })?;
    if cfg.law != "mu_i" {
        return Err(CalibrateError::Config(ConfigError::Invalid {
            path: config_path.to_path_buf(),
            key: "law".into(),
            msg: format!("'{}' is not 'mu_i'", cfg.law),
        }));
    }
    let (samples, hashes) = super::read_samples(config_path, &cfg.data.samples)?;
    let (law, report) = fit(&cfg, &samples, config_path)?;
    let stem = out.with_extension("");
    let rep_path = PathBuf::from(format!("{}.report.json", stem.display()));
    let js = serde_json::to_string_pretty(&report).unwrap_or_default();
    crate::output::atomic::write_file(&rep_path, js + "\n").map_err(|cause| {
        CalibrateError::Io {
            path: rep_path.clone(),
            cause,
        }
    })?;
    let prov = Provenance {
        samples: hashes,
        config: Some(FileHash {
            path: config_path.display().to_string(),
            sha256: sha256_hex(text.as_bytes()),
        }),
        config_text: Some(text.to_string()),
        code_version: crate::code_version(),
        date: utc_now_iso8601(),
        notes: "fitted by grainsph fit (mu_i); statistics in the report file next to this law"
            .into(),
    };
    let summary = serde_json::json!({
        "training_q_over_p": report["training"]["q_over_p"],
        "held_out_q_over_p": report["held_out"]["q_over_p"],
    });
    let lf = MuIFile::from_law(&law, "fitted", Some(summary), prov);
    let text_out = serde_json::to_string_pretty(&lf).unwrap_or_default();
    crate::output::atomic::write_file(out, text_out + "\n").map_err(|cause| {
        CalibrateError::Io {
            path: out.to_path_buf(),
            cause,
        }
    })?;
    Ok(format!(
        "mu(I) law: mu_s = {:.4}, mu_2 = {:.4}, I0 = {:.4e}; P(rho): gamma = {:.4e} Pa, rho_0 = {:.2}, rho_max = {:.2} kg/m^3; G/p = {:.2}\ntraining q/p: R^2 {:.3}, held-out q/p: R^2 {:.3}\nlaw: {}\nreport: {}",
        law.friction.mu_s,
        law.friction.mu_2,
        law.friction.i0,
        law.state.gamma,
        law.state.rho_0,
        law.state.rho_max,
        law.shear_modulus_ratio,
        report["training"]["q_over_p"]["r2"].as_f64().unwrap_or(f64::NAN),
        report["held_out"]["q_over_p"]["r2"].as_f64().unwrap_or(f64::NAN),
        out.display(),
        rep_path.display()
    ))
}
