//! `grainsph bench-fit`: time the whole calibration on synthetic samples of a known law.

use super::config::Config;
use super::synth;
use crate::law::{Coef, Family, YuuUmekage};
use std::path::Path;

/// The synthetic truth: the hand-written glass law with every coefficient switched on, one of
/// each family (A1 power, A2 saturating, A3 constant, A4 power, A5 saturating, A6 linear).
pub fn truth_law() -> YuuUmekage {
    let mut l = crate::law::handwritten::glass_200um();
    let a1 = l.a[0].p[0];
    let a4 = l.a[3].p[0];
    l.a = [
        Coef::new(Family::Power, &[a1 * 2.5, 0.02, -0.9]),
        Coef::new(Family::Saturating, &[0.5 * a1 / 0.02, 0.02]),
        Coef::constant(2.0),
        Coef::new(Family::Power, &[a4 * 2.5, 0.02, -0.9]),
        Coef::new(Family::Saturating, &[0.3 * a4 / 0.02, 0.02]),
        Coef::new(Family::Polynomial { degree: 1 }, &[4.0, -10.0]),
    ];
    l.b1 = 1.0;
    l.b2 = 1.5;
    l
}

/// A config matching [`truth_law`]'s families, initial values 20-30 % off the truth.
pub fn truth_config_toml(samples: &str) -> String {
    let t = truth_law();
    let a1 = t.a[0].p[0];
    let a2 = t.a[1].p[0];
    let a4 = t.a[3].p[0];
    let a5 = t.a[4].p[0];
    format!(
        r#"[data]
samples = ["{samples}"]
particle_density = 2500.0
grain_diameter = 200e-6

[state]
gamma = {{ init = 1.6e5, min = 1e3, max = 1e8 }}
rho_0 = {{ init = 1390.0, min = 1300.0, max = 1450.0 }}
rho_max = {{ init = 1590.0, min = 1500.0, max = 1700.0 }}

[coefficients.A1]
family = "power"
params = {{ a = {{ init = {a1i} }}, e0 = {{ init = 0.006, min = 1e-4, max = 0.1 }}, b = {{ init = -0.9, min = -3.0, max = 1.0 }} }}
[coefficients.A2]
family = "saturating"
params = {{ a = {{ init = {a2i} }}, e_c = {{ init = 0.006, min = 1e-4, max = 1.0 }} }}
[coefficients.A3]
family = "polynomial"
degree = 0
params = {{ c0 = {{ init = 1.0 }} }}
[coefficients.A4]
family = "power"
params = {{ a = {{ init = {a4i} }}, e0 = {{ init = 0.006, min = 1e-4, max = 0.1 }}, b = {{ init = -0.8, min = -3.0, max = 1.0 }} }}
[coefficients.A5]
family = "saturating"
params = {{ a = {{ init = {a5i} }}, e_c = {{ init = 0.007, min = 1e-4, max = 1.0 }} }}
[coefficients.A6]
family = "polynomial"
degree = 1
params = {{ c0 = {{ init = 3.0 }}, c1 = {{ init = 0.0 }} }}

[rate]
B1 = {{ init = 0.5, min = 0.0, max = 100.0 }}
B2 = {{ init = 0.5, min = 0.0, max = 100.0 }}

[fit]
multistart = 1
plots = false
"#,
        a1i = 0.8 * a1,
        a2i = 0.75 * a2,
        a4i = 1.25 * a4,
        a5i = 0.8 * a5,
    )
}

/// One benchmark row.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BenchRow {
    /// Samples.
    pub samples: usize,
    /// Free parameters.
    pub params: usize,
    /// Wall time of the fit, s.
    pub seconds: f64,
    /// Training RMSE over the noise level (1 = fit down to the noise).
    pub rmse_over_noise: f64,
}

/// Fit synthetic data sets of about each size (1 % noise) and time the whole fit.
pub fn bench_fit(sizes: &[usize]) -> Result<Vec<BenchRow>, super::CalibrateError> {
    let law = truth_law();
    let mut rows = Vec::new();
    for &n in sizes {
        let base = synth::standard_runs(law.state.rho_0, law.state.rho_max, 1);
        let per_run_unit: usize = base
            .iter()
            .map(|r| r.phases.iter().map(|p| p.samples).sum::<usize>())
            .sum();
        let per_phase = (n / per_run_unit).max(3);
        let runs = synth::standard_runs(law.state.rho_0, law.state.rho_max, per_phase);
        let clean = synth::generate(&law, &runs, 0.0, 2500.0, 1);
        let rms = (clean.iter().map(|s| s.s.norm_squared()).sum::<f64>()
            / (9 * clean.len()) as f64)
            .sqrt();
        let noise = 0.01 * rms;
        let samples = synth::generate(&law, &runs, noise, 2500.0, 1);
        let cfg = Config::parse(&truth_config_toml("synthetic.csv"), Path::new("bench.toml"))?;
        let t = std::time::Instant::now();
        let out = super::fit_samples(&cfg, &samples, Path::new("bench.toml"))?;
        rows.push(BenchRow {
            samples: samples.len(),
            params: out.free_names.len(),
            seconds: t.elapsed().as_secs_f64(),
            rmse_over_noise: out.report.train.rmse_all / noise,
        });
    }
    Ok(rows)
}

/// Nanoseconds per law evaluation (`ConstitutiveLaw::stress`, all terms on, inside the
/// validity ranges), single thread, over `n` evaluations.
pub fn bench_law_eval(n: usize) -> f64 {
    use crate::law::{ClampCounts, ConstitutiveLaw};
    let law = truth_law();
    let e0 = crate::samples::sym_from_voigt([-0.02, -0.015, -0.03, 0.004, -0.002, 0.003]);
    let d = crate::samples::sym_from_voigt([-1.0, 0.5, 0.2, 2.0, 0.1, -0.3]);
    let mut c = ClampCounts::default();
    let mut acc = nalgebra::Matrix3::zeros();
    let t = std::time::Instant::now();
    for i in 0..n {
        let e = e0 * (1.0 + 1e-9 * i as f64);
        acc += law.stress(&e, &d, 1500.0 + 1e-6 * i as f64, &mut c);
    }
    let ns = t.elapsed().as_secs_f64() * 1e9 / n as f64;
    std::hint::black_box(acc);
    ns
}

/// Run [`bench_fit`] and format a table.
pub fn run_bench_fit(sizes: &[usize]) -> Result<String, super::CalibrateError> {
    let law_ns = bench_law_eval(2_000_000);
    let rows = bench_fit(sizes)?;
    let mut s = format!(
        "bench-fit ({} threads): synthetic samples of the truth law, 1 % noise, full staged + joint fit\n{:>9} {:>7} {:>10} {:>16}",
        rayon::current_num_threads(),
        "samples", "params", "seconds", "RMSE/noise"
    );
    s = format!("law evaluation: {law_ns:.1} ns (one thread, all terms)\n{s}");
    for r in rows {
        s.push_str(&format!(
            "\n{:>9} {:>7} {:>10.2} {:>16.4}",
            r.samples, r.params, r.seconds, r.rmse_over_noise
        ));
    }
    Ok(s)
}
