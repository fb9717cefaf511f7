//! Round trips: samples generated from known coefficients are fitted back, to round-off
//! without noise and within the reported confidence intervals with noise.
use grainsph::calibrate::{bench, config::Config, fit::get_param, fit_samples, synth, FitOutcome};
use grainsph::law::{Coef, Family, StateForm, YuuUmekage};
use std::path::Path;

fn fit(
    law: &YuuUmekage,
    per_phase: usize,
    noise_rel: f64,
    perturb: f64,
    gamma_fixed: bool,
    seed: u64,
) -> (FitOutcome, f64) {
    fit_ms(law, per_phase, noise_rel, perturb, gamma_fixed, seed, 1)
}

#[allow(clippy::too_many_arguments)]
fn fit_ms(
    law: &YuuUmekage,
    per_phase: usize,
    noise_rel: f64,
    perturb: f64,
    gamma_fixed: bool,
    seed: u64,
    starts: usize,
) -> (FitOutcome, f64) {
    let runs = synth::standard_runs(law.state.rho_0, law.state.rho_max, per_phase);
    let clean = synth::generate(law, &runs, 0.0, 2500.0, seed);
    let rms =
        (clean.iter().map(|s| s.s.norm_squared()).sum::<f64>() / (9 * clean.len()) as f64).sqrt();
    let noise = noise_rel * rms;
    let samples = synth::generate(law, &runs, noise, 2500.0, seed);
    let text = synth::config_toml(law, "synthetic.csv", perturb, gamma_fixed)
        .replace("multistart = 1", &format!("multistart = {starts}"));
    let cfg = Config::parse(&text, Path::new("t.toml")).unwrap();
    (
        fit_samples(&cfg, &samples, Path::new("t.toml")).unwrap(),
        noise,
    )
}

/// Compare every fitted parameter with the truth (gamma fixed, so no gauge).
fn check_zero_noise(o: &FitOutcome, truth: &YuuUmekage, rel: f64) {
    for d in &o.params {
        let want = get_param(truth, d.target);
        let got = get_param(&o.law, d.target);
        assert!(
            (got - want).abs() <= rel * want.abs().max(1e-3),
            "{}: fitted {got}, truth {want}",
            d.name
        );
    }
}

#[test]
fn every_family_zero_noise_recovers_coefficients_to_round_off() {
    // A1 power, A2 saturating, A3 constant, A4 power, A5 saturating, A6 linear polynomial,
    // B1, B2, default state equation; initial values 20 % off.
    let truth = bench::truth_law();
    let (o, _) = fit(&truth, 12, 0.0, 0.2, true, 1);
    // Parameters to 1e-6 relative (the strongest correlation |r| ~ 0.999 amplifies the
    // round-off of a ~1e-12 relative residual by the condition number, ~1e5 here).
    check_zero_noise(&o, &truth, 1e-6);
    assert!(
        o.report.train.rmse_all < 1e-8 * o.report.train.rms_dem,
        "{}",
        o.report.train.rmse_all
    );
}

#[test]
fn power_and_exponential_state_equations_round_trip() {
    for (form, shape) in [(StateForm::Power, 2.0), (StateForm::Exponential, 60.0)] {
        let mut truth = grainsph::law::handwritten::glass_200um();
        truth.state.form = form;
        truth.state.shape = shape;
        truth.a[0] = Coef::new(Family::Saturating, &[40.0, 0.02]);
        truth.a[1] = Coef::constant(15.0);
        truth.a[3] = Coef::constant(6.0);
        let (o, _) = fit(&truth, 8, 0.0, 0.15, true, 2);
        check_zero_noise(&o, &truth, 1e-6);
    }
}

#[test]
fn with_noise_the_truth_lies_within_the_reported_intervals() {
    let truth = bench::truth_law();
    let (o, noise) = fit_ms(&truth, 25, 0.01, 0.2, true, 7, 4);
    // The residual standard deviation must equal the noise (a fit to the noise, not beyond):
    // RMSE/noise = sqrt((m - p)/m) ~ 1 within 5 % for m ~ 4000 residuals.
    let ratio = o.report.train.rmse_all / noise;
    assert!((ratio - 1.0).abs() < 0.05, "RMSE/noise {ratio}");
    // Each coefficient within its interval. The samples' noise is independent, so the
    // Jacobian covariance is the right one; with 17 parameters the chance that all 95 %
    // intervals cover is only ~40 %, so the test uses 1.7 x the 95 % half width (3.3 sigma,
    // 99.9 % each, ~98 % for all 17). The seed is fixed: the outcome is deterministic.
    for p in &o.report.parameters {
        if p.fixed {
            continue;
        }
        let d = o.params.iter().find(|d| d.name == p.name).unwrap();
        let want = get_param(&truth, d.target);
        let ci = p.ci95.expect("interval");
        let half = (ci[1] - ci[0]) / 2.0;
        assert!(half > 0.0 && half.is_finite(), "{}", p.name);
        assert!(
            (p.value - want).abs() <= 1.7 * half,
            "{}: fitted {} +- {half} (95 %), truth {want}",
            p.name,
            p.value
        );
    }
}

#[test]
fn gauge_free_gamma_leaves_the_stress_products_fixed() {
    // With gamma free in the state stage only (never in the joint refinement), gamma is set by
    // the isotropic mean stress; the normal amplitudes then carry the inverse factor, and the
    // products gamma * A1..A3 (what the stress sees) are recovered.
    let truth = bench::truth_law();
    let (o, _) = fit(&truth, 12, 0.0, 0.2, false, 1);
    let g = o.law.state.gamma / truth.state.gamma;
    assert!(
        (g - 1.0).abs() > 1e-3,
        "the isotropic mean stress of this law is not exactly P"
    );
    for (k, i) in [(0usize, 0usize), (1, 0), (2, 0)] {
        let got = o.law.a[k].p[i] * o.law.state.gamma;
        let want = truth.a[k].p[i] * truth.state.gamma;
        assert!(
            (got / want - 1.0).abs() < 1e-6,
            "gamma*A{}: {got} vs {want}",
            k + 1
        );
    }
    for (k, i) in [
        (0usize, 1usize),
        (0, 2),
        (1, 1),
        (3, 0),
        (3, 1),
        (3, 2),
        (4, 0),
        (5, 0),
        (5, 1),
    ] {
        let (got, want) = (o.law.a[k].p[i], truth.a[k].p[i]);
        assert!(
            (got / want - 1.0).abs() < 1e-6,
            "A{} p{i}: {got} vs {want}",
            k + 1
        );
    }
    assert!((o.law.state.rho_0 / truth.state.rho_0 - 1.0).abs() < 1e-9);
    // gamma is the gauge: it is not a parameter of the joint fit (absent from its correlation
    // matrix); its interval comes from the state stage that fixes it.
    assert!(!o
        .report
        .correlation_names
        .iter()
        .any(|n| n == "state.gamma"));
    let r = o.report.param("state.gamma").unwrap();
    let se = r.se.expect("gamma's interval from the state stage");
    assert!(se.is_finite() && se >= 0.0, "se {se}");
}

#[test]
fn gauss_newton_line_search_option_also_round_trips() {
    // argmin's Gauss-Newton with backtracking line search (the `gauss_newton_ls` option) on a
    // well-conditioned law (constant and saturating families).
    let mut truth = grainsph::law::handwritten::glass_200um();
    truth.a[0] = Coef::new(Family::Saturating, &[40.0, 0.05]);
    truth.a[1] = Coef::constant(15.0);
    truth.a[3] = Coef::constant(6.0);
    let runs = synth::standard_runs(truth.state.rho_0, truth.state.rho_max, 8);
    let samples = synth::generate(&truth, &runs, 0.0, 2500.0, 3);
    let text = synth::config_toml(&truth, "s.csv", 0.1, true)
        .replace("[fit]\n", "[fit]\nsolver = \"gauss_newton_ls\"\n");
    let cfg = Config::parse(&text, Path::new("t.toml")).unwrap();
    let o = fit_samples(&cfg, &samples, Path::new("t.toml")).unwrap();
    assert!(o
        .report
        .stages
        .iter()
        .any(|s| s.method.contains("gauss_newton_ls")));
    check_zero_noise(&o, &truth, 1e-6);
}
