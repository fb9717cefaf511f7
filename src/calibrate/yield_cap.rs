//! Fit of the frictional yield cap (a cone q <= M g(theta) p, `law::yield_cap`) from the DEM
//! stress of the calibration samples, in the invariants the solver applies: p = tr(S)/3,
//! q = sqrt(3/2 s:s) and sin(3 theta) = 13.5 det(s)/q^3 of the (levelled) DEM stress S, static
//! and rate parts together as the cap acts on both. The law's coefficients do not enter: the
//! cap is a property of the data, fitted from the same training samples as the law but
//! independently of its form.
//!
//! The circle (Drucker-Prager) takes M as a quantile of q/p. The Lode-smooth section first
//! takes its shape alpha from the whole pool, by least squares of q/p against c g(theta; alpha)
//! (c in closed form at each alpha, alpha on a 0.001 grid over [`ALPHA_MIN`, 1]: one smooth
//! parameter, scanned so the fit is deterministic and cannot stop in a local minimum), then M
//! as the same quantile of (q/p)/g(theta): the envelope at the level the circle's is.

use super::config::{matches_any, YieldCapConfig};
use super::CalibrateError;
use crate::law::yield_cap::{
    invariants, lode_sin3, mean_and_deviator, LodeRun, LodeShapeFit, YieldCap, YieldCapFit,
    ALPHA_MIN,
};
use crate::samples::Sample;
use nalgebra::Matrix3;
use std::collections::BTreeMap;

/// Quantile `q` in [0, 1] of `v` by linear interpolation between order statistics (position
/// q (n - 1), the common "type 7" definition). `v` is sorted in place; empty gives NaN.
pub fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let pos = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

/// Principal stresses of a symmetric stress, descending (sigma_1 >= sigma_2 >= sigma_3).
fn principal(s: &Matrix3<f64>) -> [f64; 3] {
    let ev = s.symmetric_eigenvalues();
    let mut l = [ev[0], ev[1], ev[2]];
    l.sort_by(|a, b| b.total_cmp(a));
    l
}

/// Indices of the pool: for every training run (any run with `cfg.use_held_out`) matching
/// `cfg.runs`, the last `cfg.steady_fraction` of its samples by step, those with
/// p >= `cfg.min_pressure`.
pub fn pool(cfg: &YieldCapConfig, samples: &[Sample], held_out: &[bool]) -> Vec<usize> {
    let mut by_run: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, s) in samples.iter().enumerate() {
        if (cfg.use_held_out || !held_out[i]) && matches_any(&cfg.runs, &s.run) {
            by_run.entry(s.run.as_str()).or_default().push(i);
        }
    }
    let mut out = Vec::new();
    for idx in by_run.values_mut() {
        idx.sort_by_key(|&i| samples[i].step);
        let keep = ((idx.len() as f64) * cfg.steady_fraction).ceil() as usize;
        let start = idx.len() - keep.min(idx.len());
        out.extend(
            idx[start..]
                .iter()
                .copied()
                .filter(|&i| invariants(&samples[i].s).0 >= cfg.min_pressure.max(1e-300)),
        );
    }
    out
}

/// Smallest span of sin(3 theta) over the pool for which alpha is fitted: the plane-strain and
/// simple-shear runs alone sit near sin(3 theta) = 0.5-0.7 and do not see the section's shape.
pub const MIN_SIN3_SPAN: f64 = 1.0;

/// Least-squares level c of `r` against `g` (r ~ c g) and the RMS residual.
fn level_and_rms(r: &[f64], g: &[f64]) -> (f64, f64) {
    let (rg, gg) = r
        .iter()
        .zip(g)
        .fold((0.0, 0.0), |(a, b), (r, g)| (a + r * g, b + g * g));
    let c = rg / gg;
    let ss: f64 = r.iter().zip(g).map(|(r, g)| (r - c * g).powi(2)).sum();
    (c, (ss / r.len() as f64).sqrt())
}

/// Fit the cap: for the circle M is the `cfg.quantile` of q/p over [`pool`]; for the
/// Lode-smooth section alpha (fitted or fixed) then M as the quantile of (q/p)/g(theta).
/// Errors if the pool is empty, the form is unknown, alpha is to be fitted from a pool whose
/// Lode angles do not span [`MIN_SIN3_SPAN`], or the cap is not a possible friction cone.
pub fn fit(
    cfg: &YieldCapConfig,
    samples: &[Sample],
    held_out: &[bool],
) -> Result<(YieldCap, YieldCapFit), CalibrateError> {
    let idx = pool(cfg, samples, held_out);
    if idx.is_empty() {
        return Err(CalibrateError::NoData(format!(
            "yield_cap: no training sample of runs {:?} in the last {} of its run with p >= {} Pa",
            cfg.runs, cfg.steady_fraction, cfg.min_pressure
        )));
    }
    let mut runs_used: Vec<String> = idx.iter().map(|&i| samples[i].run.clone()).collect();
    runs_used.dedup();
    let mut ratio = Vec::with_capacity(idx.len());
    let mut sin3 = Vec::with_capacity(idx.len());
    let mut angle = Vec::with_capacity(idx.len());
    let mut bs = Vec::with_capacity(idx.len());
    for &i in &idx {
        let (p, dev) = mean_and_deviator(&samples[i].s);
        let q = (1.5 * dev.norm_squared()).sqrt();
        ratio.push(q / p);
        sin3.push(if q > 0.0 { lode_sin3(&dev, q) } else { 0.0 });
        let l = principal(&samples[i].s);
        let d = l[0] - l[2];
        bs.push(if d > 0.0 { (l[1] - l[2]) / d } else { 0.5 });
        angle.push((d / (l[0] + l[2])).clamp(-1.0, 1.0).asin().to_degrees());
    }
    let n = idx.len();
    let (cap, lode) = match cfg.form.as_str() {
        "drucker_prager" => (
            YieldCap::drucker_prager(quantile(&mut ratio.clone(), cfg.quantile)),
            None,
        ),
        "lode_smooth" => {
            let (cap, lode) = lode_section(cfg, samples, &idx, &ratio, &sin3, &bs, &angle)?;
            (cap, Some(lode))
        }
        other => {
            return Err(CalibrateError::NoData(format!(
                "yield_cap.form: unknown form '{other}' (known: drucker_prager, lode_smooth)"
            )))
        }
    };
    if let Some(msg) = cap.check() {
        return Err(CalibrateError::NoData(format!(
            "yield_cap: the fitted {msg} (runs {runs_used:?})"
        )));
    }
    let angle_mean = angle.iter().sum::<f64>() / n as f64;
    let fit = YieldCapFit {
        runs: cfg.runs.clone(),
        runs_used,
        held_out_used: cfg.use_held_out,
        steady_fraction: cfg.steady_fraction,
        min_pressure_pa: cfg.min_pressure,
        quantile: cfg.quantile,
        samples: n,
        q_over_p_median: quantile(&mut ratio, 0.5),
        q_over_p_max: ratio[n - 1],
        lode_b_mean: bs.iter().sum::<f64>() / n as f64,
        dem_friction_angle_mean_deg: angle_mean,
        dem_friction_angle_quantile_deg: quantile(&mut angle, cfg.quantile),
        lode,
    };
    Ok((cap, fit))
}

/// The Lode-smooth section of the pool `idx` (its q/p `ratio`, `sin3`, Lode `bs` and
/// Mohr-Coulomb `angle` per pool sample): alpha fitted (or `cfg.alpha`), M the quantile of
/// (q/p)/g, and the fit record with its per-run table.
fn lode_section(
    cfg: &YieldCapConfig,
    samples: &[Sample],
    idx: &[usize],
    ratio: &[f64],
    sin3: &[f64],
    bs: &[f64],
    angle: &[f64],
) -> Result<(YieldCap, LodeShapeFit), CalibrateError> {
    let span = [
        sin3.iter().copied().fold(f64::INFINITY, f64::min),
        sin3.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    ];
    let g_of = |alpha: f64| -> Vec<f64> {
        let c = YieldCap::lode_smooth(1.0, alpha);
        sin3.iter().map(|&x| c.lode_factor(x)).collect()
    };
    let (alpha, how) = match cfg.alpha {
        Some(a) => (a, "fixed"),
        None => {
            if span[1] - span[0] < MIN_SIN3_SPAN {
                return Err(CalibrateError::NoData(format!(
                    "yield_cap: alpha is not excited: sin(3 theta) of the pool spans [{:.2}, {:.2}], less than {MIN_SIN3_SPAN} (add axisymmetric compression and extension runs, e.g. axc*/axe*, to yield_cap.runs, or give yield_cap.alpha)",
                    span[0], span[1]
                )));
            }
            let steps = ((1.0 - ALPHA_MIN) / 0.001).round() as usize;
            let best = (0..=steps)
                .map(|k| ALPHA_MIN + 0.001 * k as f64)
                .map(|a| (a, level_and_rms(ratio, &g_of(a)).1))
                .fold((1.0, f64::INFINITY), |b, x| if x.1 < b.1 { x } else { b });
            (best.0, "fitted")
        }
    };
    let g = g_of(alpha);
    let mut scaled: Vec<f64> = ratio.iter().zip(&g).map(|(r, g)| r / g).collect();
    let m = quantile(&mut scaled, cfg.quantile);
    let (c, rms) = level_and_rms(ratio, &g);
    let (c1, rms1) = level_and_rms(ratio, &vec![1.0; ratio.len()]);
    let cap1 = YieldCap::lode_smooth(1.0, alpha);
    let mut by_run: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (k, &i) in idx.iter().enumerate() {
        by_run.entry(samples[i].run.as_str()).or_default().push(k);
    }
    let per_run = by_run
        .into_iter()
        .map(|(run, ks)| {
            let pick = |v: &[f64]| -> Vec<f64> { ks.iter().map(|&k| v[k]).collect() };
            LodeRun {
                run: run.to_string(),
                samples: ks.len(),
                lode_b_mean: ks.iter().map(|&k| bs[k]).sum::<f64>() / ks.len() as f64,
                q_over_p_median: quantile(&mut pick(ratio), 0.5),
                q_over_p_section: c * cap1.lode_factor(quantile(&mut pick(sin3), 0.5)),
                q_over_p_circle: c1,
                friction_angle_median_deg: quantile(&mut pick(angle), 0.5),
            }
        })
        .collect();
    let lode = LodeShapeFit {
        how: how.into(),
        alpha,
        sin3_range: span,
        rms_q_over_p: rms,
        rms_q_over_p_circle: rms1,
        per_run,
    };
    Ok((YieldCap::lode_smooth(m, alpha), lode))
}
