//! Fit of the frictional yield cap (a Drucker-Prager cone q <= M p, `law::yield_cap`) from the
//! DEM stress of the calibration samples, in the invariants the solver applies:
//! p = tr(S)/3, q = sqrt(3/2 s:s) of the (levelled) DEM stress S, static and rate parts
//! together as the cap acts on both. The law's coefficients do not enter: M is a property of
//! the data, so the cap is fitted from the same training samples as the law but independently
//! of its form.

use super::config::{matches_any, YieldCapConfig};
use super::CalibrateError;
use crate::law::yield_cap::{invariants, DruckerPrager, YieldCapFit};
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

/// Indices of the pool: for every training run matching `cfg.runs`, the last
/// `cfg.steady_fraction` of its samples by step, those with p >= `cfg.min_pressure`.
pub fn pool(cfg: &YieldCapConfig, samples: &[Sample], held_out: &[bool]) -> Vec<usize> {
    let mut by_run: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, s) in samples.iter().enumerate() {
        if !held_out[i] && matches_any(&cfg.runs, &s.run) {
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

/// Fit M: the `cfg.quantile` of q/p over [`pool`]. Errors if the pool is empty or M is not a
/// possible friction slope.
pub fn fit(
    cfg: &YieldCapConfig,
    samples: &[Sample],
    held_out: &[bool],
) -> Result<(DruckerPrager, YieldCapFit), CalibrateError> {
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
    let mut angle = Vec::with_capacity(idx.len());
    let mut b_sum = 0.0;
    for &i in &idx {
        let (p, q) = invariants(&samples[i].s);
        ratio.push(q / p);
        let l = principal(&samples[i].s);
        let d = l[0] - l[2];
        b_sum += if d > 0.0 { (l[1] - l[2]) / d } else { 0.5 };
        angle.push((d / (l[0] + l[2])).clamp(-1.0, 1.0).asin().to_degrees());
    }
    let n = idx.len();
    let m = quantile(&mut ratio, cfg.quantile);
    let cap = DruckerPrager { m };
    if let Some(msg) = cap.check() {
        return Err(CalibrateError::NoData(format!(
            "yield_cap: the fitted {msg} (runs {runs_used:?})"
        )));
    }
    let angle_mean = angle.iter().sum::<f64>() / n as f64;
    let fit = YieldCapFit {
        runs: cfg.runs.clone(),
        runs_used,
        steady_fraction: cfg.steady_fraction,
        min_pressure_pa: cfg.min_pressure,
        quantile: cfg.quantile,
        samples: n,
        q_over_p_median: quantile(&mut ratio, 0.5),
        q_over_p_max: ratio[n - 1],
        lode_b_mean: b_sum / n as f64,
        dem_friction_angle_mean_deg: angle_mean,
        dem_friction_angle_quantile_deg: quantile(&mut angle, cfg.quantile),
    };
    Ok((cap, fit))
}
