//! Fit statistics (R^2, RMSE per component and run, standard errors, confidence intervals,
//! correlations, held-out error) and the report's PNG plots.

use super::fit::{get_param, ParamDef, Target, Transform};
use super::reref::HistoryInfo;
use super::{FitOutcome, StageReport};
use crate::law::{ClampCounts, YuuUmekage};
use crate::plot::{line_plot, PlotError, Series};
use crate::samples::{Sample, VOIGT_NAMES, VOIGT_PAIRS};
use nalgebra::{DMatrix, Matrix3};
use std::collections::BTreeMap;
use std::path::Path;

/// One parameter in the report.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ParamReport {
    /// Name.
    pub name: String,
    /// Unit.
    pub unit: String,
    /// Fitted (or fixed) value.
    pub value: f64,
    /// Standard error (None: fixed). From the final (joint) stage; state-equation parameters
    /// the joint stage leaves fixed (`joint_state = false`) take theirs from the state stage.
    pub se: Option<f64>,
    /// 95 % confidence interval.
    pub ci95: Option<[f64; 2]>,
    /// Held fixed by the config.
    pub fixed: bool,
    /// Ended at a bound (its interval is not meaningful).
    pub at_bound: bool,
}

/// R^2 and RMSE per stress component.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ComponentStats {
    /// Samples.
    pub n: usize,
    /// R^2 per component (xx, yy, zz, xy, yz, zx); None where the DEM component has no
    /// variance.
    pub r2: [Option<f64>; 6],
    /// RMSE per component, Pa.
    pub rmse: [f64; 6],
    /// RMSE over all components, Pa.
    pub rmse_all: f64,
    /// RMS of the DEM stress components, Pa (scale for the RMSE).
    pub rms_dem: f64,
    /// Components the DEM loads: RMS at least [`LOADED_FRACTION`] of the largest component's
    /// (an unloaded component's R^2 measures noise around zero).
    pub loaded: [bool; 6],
    /// Smallest R^2 over the loaded components (None: none has a defined R^2).
    pub min_r2_loaded: Option<f64>,
}

/// Fraction of the largest component RMS below which a component counts as not loaded.
pub const LOADED_FRACTION: f64 = 0.1;

/// Per-run statistics.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RunStats {
    /// Run.
    pub run: String,
    /// Held out of the fit.
    pub held_out: bool,
    /// Stats.
    pub stats: ComponentStats,
}

/// The full fit report.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FitReport {
    /// Parameters.
    pub parameters: Vec<ParamReport>,
    /// Names in the correlation matrix.
    pub correlation_names: Vec<String>,
    /// Correlation matrix of the final free parameters.
    pub correlation: Vec<Vec<f64>>,
    /// Pairs with |r| > 0.95.
    pub correlated_pairs: Vec<(String, String, f64)>,
    /// Training statistics.
    pub train: ComponentStats,
    /// Held-out statistics.
    pub held_out: Option<ComponentStats>,
    /// Per run.
    pub runs: Vec<RunStats>,
    /// Stages.
    pub stages: Vec<StageReport>,
    /// Strain reference per history.
    pub histories: Vec<HistoryInfo>,
    /// rho_0 at each re-reference iteration (last = final).
    pub rho_0_iterations: Vec<f64>,
    /// Warnings.
    pub warnings: Vec<String>,
    /// Stress scale dividing residuals, Pa.
    pub stress_scale: f64,
    /// Residuals in the final stage.
    pub residuals: usize,
    /// Residual standard deviation (weighted, scaled) of the final stage.
    pub sigma: f64,
    /// Wall time of the fit, s.
    pub fit_seconds: f64,
    /// Validity ranges of the law.
    pub validity: crate::law::Validity,
}

fn stats(pairs: &[(Matrix3<f64>, Matrix3<f64>)]) -> ComponentStats {
    let n = pairs.len();
    let mut r2 = [None; 6];
    let mut rmse = [0.0; 6];
    let mut rms_c = [0.0; 6];
    let (mut se_all, mut s2_all) = (0.0, 0.0);
    for (c, (a, b)) in VOIGT_PAIRS.iter().enumerate() {
        let mean = pairs.iter().map(|p| p.0[(*a, *b)]).sum::<f64>() / n.max(1) as f64;
        let (mut ssr, mut sst, mut s2) = (0.0, 0.0, 0.0);
        for (dem, pred) in pairs {
            let y = dem[(*a, *b)];
            ssr += (pred[(*a, *b)] - y).powi(2);
            sst += (y - mean).powi(2);
            s2 += y * y;
        }
        rmse[c] = (ssr / n.max(1) as f64).sqrt();
        let rms = (s2 / n.max(1) as f64).sqrt();
        rms_c[c] = rms;
        // No variance (a component the runs never load): R^2 undefined.
        if sst > 1e-20 * (s2 + 1e-300) && sst.sqrt() > 1e-9 * rms.max(1e-300) && n > 1 {
            r2[c] = Some(1.0 - ssr / sst);
        }
        se_all += ssr;
        s2_all += s2;
    }
    let top = rms_c.iter().fold(0.0f64, |a, &b| a.max(b));
    let loaded = rms_c.map(|r| r > 0.0 && r >= LOADED_FRACTION * top);
    let min_r2_loaded = (0..6)
        .filter(|&c| loaded[c])
        .filter_map(|c| r2[c])
        .reduce(f64::min);
    ComponentStats {
        n,
        r2,
        rmse,
        rmse_all: (se_all / (6 * n.max(1)) as f64).sqrt(),
        rms_dem: (s2_all / (6 * n.max(1)) as f64).sqrt(),
        loaded,
        min_r2_loaded,
    }
}

/// Law prediction for each sample with a strain reference.
pub fn predictions(
    law: &YuuUmekage,
    samples: &[Sample],
    e_ref: &[Option<Matrix3<f64>>],
) -> Vec<Option<Matrix3<f64>>> {
    let l = law.unbounded();
    samples
        .iter()
        .zip(e_ref)
        .map(|(s, e)| {
            e.map(|e| {
                let mut c = ClampCounts::default();
                let p = l.stress_parts(&e, &s.d, s.rho_b, &mut c);
                p.static_stress + p.rate_stress
            })
        })
        .collect()
}

/// Build the report.
#[allow(clippy::too_many_arguments)]
pub fn build(
    law: &YuuUmekage,
    defs: &[ParamDef],
    cov: &DMatrix<f64>,
    free_names: &[String],
    samples: &[Sample],
    e_ref: &[Option<Matrix3<f64>>],
    held_out: &[bool],
    stages: Vec<StageReport>,
    histories: Vec<HistoryInfo>,
    rho_0_iterations: Vec<f64>,
    warnings: Vec<String>,
    stress_scale: f64,
    (m, cost): (usize, f64),
    fit_seconds: f64,
) -> FitReport {
    let n = free_names.len();
    let dof = (m as f64 - n as f64).max(1.0);
    let t = super::fit::t975(dof);
    let parameters = defs
        .iter()
        .map(|d| {
            let value = get_param(law, d.target);
            let k = free_names.iter().position(|f| *f == d.name);
            let se = k.map(|k| cov[(k, k)].max(0.0).sqrt());
            ParamReport {
                name: d.name.clone(),
                unit: d.unit.clone(),
                value,
                se,
                ci95: se.map(|s| [value - t * s, value + t * s]),
                fixed: d.spec.fixed,
                at_bound: !d.spec.fixed && Transform::of(&d.spec).at_bound(value),
            }
        })
        .collect();
    let mut corr = vec![vec![0.0; n]; n];
    let mut pairs = Vec::new();
    for a in 0..n {
        for b in 0..n {
            let den = (cov[(a, a)] * cov[(b, b)]).sqrt();
            corr[a][b] = if den > 0.0 { cov[(a, b)] / den } else { 0.0 };
            if b > a && corr[a][b].abs() > 0.95 {
                pairs.push((free_names[a].clone(), free_names[b].clone(), corr[a][b]));
            }
        }
    }
    let pred = predictions(law, samples, e_ref);
    let mut by_run: BTreeMap<&str, (bool, Vec<(Matrix3<f64>, Matrix3<f64>)>)> = BTreeMap::new();
    let (mut tr, mut ho) = (Vec::new(), Vec::new());
    for (i, s) in samples.iter().enumerate() {
        if let Some(p) = pred[i] {
            by_run
                .entry(&s.run)
                .or_insert((held_out[i], vec![]))
                .1
                .push((s.s, p));
            if held_out[i] {
                ho.push((s.s, p));
            } else {
                tr.push((s.s, p));
            }
        }
    }
    let runs = by_run
        .into_iter()
        .map(|(r, (h, v))| RunStats {
            run: r.to_string(),
            held_out: h,
            stats: stats(&v),
        })
        .collect();
    FitReport {
        parameters,
        correlation_names: free_names.to_vec(),
        correlation: corr,
        correlated_pairs: pairs,
        train: stats(&tr),
        held_out: (!ho.is_empty()).then(|| stats(&ho)),
        runs,
        stages,
        histories,
        rho_0_iterations,
        warnings,
        stress_scale,
        residuals: m,
        sigma: (cost / dof).sqrt(),
        fit_seconds,
        validity: law.validity,
    }
}

impl FitReport {
    /// Parameter by name.
    pub fn param(&self, name: &str) -> Option<&ParamReport> {
        self.parameters.iter().find(|p| p.name == name)
    }

    /// The summary stored in the law file's `fit` field.
    pub fn summary_json(&self) -> serde_json::Value {
        serde_json::json!({
            "train": self.train,
            "held_out": self.held_out,
            "parameters": self.parameters,
            "correlated_pairs": self.correlated_pairs,
            "histories": self.histories,
            "warnings": self.warnings,
            "fit_seconds": self.fit_seconds,
        })
    }

    /// A few lines for the terminal.
    pub fn text_summary(&self) -> String {
        let fmt_r2 = |s: &ComponentStats| {
            VOIGT_NAMES
                .iter()
                .zip(s.r2.iter())
                .map(|(n, r)| match r {
                    Some(v) => format!("{n} {v:.4}"),
                    None => format!("{n} -"),
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        let mut out = format!(
            "fit: {} training samples, RMSE {:.4e} Pa (RMS stress {:.4e} Pa), R^2: {}",
            self.train.n,
            self.train.rmse_all,
            self.train.rms_dem,
            fmt_r2(&self.train)
        );
        if let Some(h) = &self.held_out {
            out.push_str(&format!(
                "\nheld out: {} samples, RMSE {:.4e} Pa, R^2: {}",
                h.n,
                h.rmse_all,
                fmt_r2(h)
            ));
        }
        for p in &self.parameters {
            let ci = p
                .ci95
                .map(|c| format!(" [{:.5e}, {:.5e}]", c[0], c[1]))
                .unwrap_or_else(|| {
                    if p.fixed {
                        " (fixed)".into()
                    } else if p.at_bound {
                        " (held at the bound, no interval)".into()
                    } else {
                        " (gauge/not refined)".into()
                    }
                });
            out.push_str(&format!(
                "\n  {:<14} {:>13.6e} {}{}{}",
                p.name,
                p.value,
                p.unit,
                ci,
                if p.at_bound { " AT BOUND" } else { "" }
            ));
        }
        for (a, b, r) in &self.correlated_pairs {
            out.push_str(&format!("\n  correlated: {a} ~ {b}: r = {r:.3}"));
        }
        for w in &self.warnings {
            out.push_str(&format!("\n  warning: {w}"));
        }
        out.push_str(&format!("\nfit time {:.2} s", self.fit_seconds));
        out
    }
}

/// Write the report's plots into `dir`; returns how many were written.
pub fn plots(o: &FitOutcome, samples: &[Sample], dir: &Path) -> Result<usize, PlotError> {
    let law = &o.law;
    let pred = predictions(law, samples, &o.e_ref);
    let mut count = 0;
    let mut runs: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, s) in samples.iter().enumerate() {
        if o.e_ref[i].is_some() {
            runs.entry(&s.run).or_default().push(i);
        }
    }
    let comp_label: Vec<String> = VOIGT_NAMES.iter().map(|n| format!("S_{n}")).collect();
    for (run, idx) in &runs {
        let mut series_pts: Vec<(String, Vec<(f64, f64)>, bool, usize)> = Vec::new();
        let smax = idx
            .iter()
            .map(|&i| samples[i].s.abs().max())
            .fold(0.0f64, f64::max);
        for (c, (a, b)) in VOIGT_PAIRS.iter().enumerate() {
            let rms = (idx
                .iter()
                .map(|&i| samples[i].s[(*a, *b)].powi(2))
                .sum::<f64>()
                / idx.len() as f64)
                .sqrt();
            if rms < 0.02 * smax {
                continue;
            }
            let mut dem = Vec::new();
            let mut fit = Vec::new();
            // Against the run's time: loading, unloading and reversal runs go back and forth
            // in strain, but forward in time.
            for &i in idx {
                let x = samples[i].time;
                dem.push((x, samples[i].s[(*a, *b)] / 1e3));
                if let Some(p) = pred[i] {
                    fit.push((x, p[(*a, *b)] / 1e3));
                }
            }
            series_pts.push((format!("DEM {}", comp_label[c]), dem, true, c));
            series_pts.push((format!("fit {}", comp_label[c]), fit, false, c));
        }
        let series: Vec<Series> = series_pts
            .iter()
            // One colour per component: DEM as markers, the fitted law as a line.
            .map(|(l, p, m, c)| Series {
                label: l,
                points: p,
                markers: *m,
                colour: Some(*c),
            })
            .collect();
        let held = idx.first().map(|&i| o.held_out[i]).unwrap_or(false);
        line_plot(
            &dir.join(format!("run_{run}.png")),
            &format!(
                "{run}{}: DEM vs fitted stress",
                if held { " (held out)" } else { "" }
            ),
            "DEM time, s",
            "stress, kPa (compression positive)",
            &series,
        )?;
        count += 1;
    }
    // Residuals against |E|, rho_b and |D|.
    let mut res: [Vec<(f64, f64, f64, f64, f64)>; 1] = [Vec::new()];
    for (i, s) in samples.iter().enumerate() {
        if let (Some(e), Some(p)) = (o.e_ref[i], pred[i]) {
            let r = p - s.s;
            let rn =
                (r[(0, 0)].powi(2) + r[(1, 1)].powi(2) + r[(2, 2)].powi(2)).sqrt() / 3f64.sqrt();
            let rs =
                (r[(0, 1)].powi(2) + r[(1, 2)].powi(2) + r[(2, 0)].powi(2)).sqrt() / 3f64.sqrt();
            let sgn = |v: f64| if v < 0.0 { -1.0 } else { 1.0 };
            res[0].push((
                law.strain_norm(&e),
                s.rho_b,
                s.d.norm(),
                sgn(r.trace()) * rn / 1e3,
                rs / 1e3,
            ));
        }
    }
    for (k, (name, label)) in [
        ("strain", "|E|"),
        ("density", "rho_b, kg/m^3"),
        ("rate", "|D|, 1/s"),
    ]
    .iter()
    .enumerate()
    {
        let pick = |t: &(f64, f64, f64, f64, f64)| match k {
            0 => t.0,
            1 => t.1,
            _ => t.2,
        };
        let n: Vec<(f64, f64)> = res[0].iter().map(|t| (pick(t), t.3)).collect();
        let s: Vec<(f64, f64)> = res[0].iter().map(|t| (pick(t), t.4)).collect();
        line_plot(
            &dir.join(format!("residuals_vs_{name}.png")),
            &format!("residuals vs {label}"),
            label,
            "residual, kPa (RMS per sample)",
            &[
                Series {
                    label: "normal (signed by trace)",
                    points: &n,
                    markers: true,
                    colour: None,
                },
                Series {
                    label: "shear",
                    points: &s,
                    markers: true,
                    colour: None,
                },
            ],
        )?;
        count += 1;
    }
    // A_k(|E|) with 95 % bands (delta method on the covariance of the coefficient's parameters).
    let xmax = law.validity.strain[1].max(1e-6);
    // From 2 % of the range up: at |E| -> 0 a power law with small e0 is all band and no data.
    let xmin = law.validity.strain[0].max(0.02 * xmax);
    for k in 0..6 {
        let c = law.a[k];
        if c.family.n_params() == 0 {
            continue;
        }
        let idx: Vec<Option<usize>> = (0..c.family.n_params())
            .map(|i| {
                let name = o
                    .params
                    .iter()
                    .find(|d| d.target == Target::Coef(k, i))
                    .map(|d| d.name.clone());
                name.and_then(|n| o.free_names.iter().position(|f| *f == n))
            })
            .collect();
        let (mut mid, mut lo, mut hi) = (Vec::new(), Vec::new(), Vec::new());
        for j in 0..=100 {
            let x = xmin + (xmax - xmin) * j as f64 / 100.0;
            let v = c.eval(x);
            let g = c.dparams(x);
            let mut var = 0.0;
            for (a, ia) in idx.iter().enumerate() {
                for (b, ib) in idx.iter().enumerate() {
                    if let (Some(ia), Some(ib)) = (ia, ib) {
                        var += g[a] * g[b] * o.cov[(*ia, *ib)];
                    }
                }
            }
            let s = 1.96 * var.max(0.0).sqrt();
            mid.push((x, v));
            lo.push((x, v - s));
            hi.push((x, v + s));
        }
        line_plot(
            &dir.join(format!("A{}.png", k + 1)),
            &format!("A{}(|E|), {} family, 95 % band", k + 1, c.family.name()),
            "|E|",
            &format!("A{}", k + 1),
            &[
                Series {
                    label: "fit",
                    points: &mid,
                    markers: false,
                    colour: None,
                },
                Series {
                    label: "lower 95 %",
                    points: &lo,
                    markers: false,
                    colour: None,
                },
                Series {
                    label: "upper 95 %",
                    points: &hi,
                    markers: false,
                    colour: None,
                },
            ],
        )?;
        count += 1;
    }
    Ok(count)
}
