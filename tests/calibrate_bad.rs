//! Bad data and bad configs give clear errors, never a panic.
use grainsph::calibrate::{config::Config, fit_samples, synth};
use grainsph::law::handwritten;
use grainsph::samples::Sample;
use std::path::Path;

fn samples() -> Vec<Sample> {
    let law = handwritten::glass_200um();
    let runs = synth::standard_runs(law.state.rho_0, law.state.rho_max, 6);
    synth::generate(&law, &runs, 0.0, 2500.0, 1)
}

fn cfg() -> Config {
    let text = synth::config_toml(&handwritten::glass_200um(), "s.csv", 0.1, true);
    Config::parse(&text, Path::new("c.toml")).unwrap()
}

fn fit_err(c: &Config, s: &[Sample]) -> String {
    match fit_samples(c, s, Path::new("c.toml")) {
        Ok(_) => panic!("must fail"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn too_few_samples_for_the_families() {
    // Two dense isotropic samples: the state stage alone has two free parameters.
    let mut s: Vec<Sample> = samples().into_iter().filter(|x| x.run == "iso_a").collect();
    s.drain(..s.len() - 2);
    let e = fit_err(&cfg(), &s);
    assert!(e.contains("too few samples") && e.contains("state"), "{e}");
}

#[test]
fn a_coefficient_no_sample_excites_is_named() {
    // Only compression runs: nothing shears, so A4 (the shear coefficient) is not excited.
    let s: Vec<Sample> = samples()
        .into_iter()
        .filter(|x| x.run.starts_with("iso") || x.run.starts_with("uniax"))
        .collect();
    let e = fit_err(&cfg(), &s);
    assert!(e.contains("'A4.a' is not excited"), "{e}");
}

#[test]
fn nan_rows_are_reported_with_run_step_and_field() {
    let mut s = samples();
    s[7].s[(0, 1)] = f64::NAN;
    s[7].s[(1, 0)] = f64::NAN;
    let e = fit_err(&cfg(), &s);
    assert!(
        e.contains(&s[7].run) && e.contains(&format!("step {}", s[7].step)) && e.contains("S_xy"),
        "{e}"
    );
}

#[test]
fn inconsistent_units_are_caught() {
    // Density in g/cm^3.
    let mut s = samples();
    for x in s.iter_mut() {
        x.rho_b /= 1000.0;
    }
    let e = fit_err(&cfg(), &s);
    assert!(
        e.contains("inconsistent units") && e.contains("rho_b / phi"),
        "{e}"
    );
    // Strain in percent: I - 2E is no longer positive definite, or rho_b det F drifts.
    let mut s = samples();
    for x in s.iter_mut() {
        x.e *= 100.0;
    }
    let e = fit_err(&cfg(), &s);
    assert!(
        e.contains("not an Almansi strain") || e.contains("inconsistent units"),
        "{e}"
    );
    // Strain off by a few percent (e.g. engineering vs true): rho_b det F not constant.
    let mut s = samples();
    for x in s.iter_mut() {
        x.e *= 1.3;
    }
    let e = fit_err(&cfg(), &s);
    assert!(e.contains("rho_b * det(F) varies"), "{e}");
}

#[test]
fn config_errors_name_the_key() {
    let good = synth::config_toml(&handwritten::glass_200um(), "s.csv", 0.1, true);
    let e = Config::parse(
        &good.replace("[fit]", "[fit]\nbogus = 1"),
        Path::new("c.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("c.toml") && e.contains("bogus"), "{e}");
    let e = Config::parse(
        &good.replace("family = \"power\"", "family = \"cubic\""),
        Path::new("c.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("coefficients.A1") && e.contains("unknown family"),
        "{e}"
    );
    let e = Config::parse(
        &good.replace(
            "rho_max = { init = ",
            "rho_max = { init = 1300.0, min = 1000.0, max = 2000.0 }\n# ",
        ),
        Path::new("c.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("rho_max"), "{e}");
    let e = Config::parse(&good.replace("e0 = {", "e9 = {"), Path::new("c.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("e9"), "{e}");
}

#[test]
fn a_chain_naming_a_missing_run_is_an_error() {
    let mut c = cfg();
    c.data.chain.push(grainsph::calibrate::config::ChainConfig {
        runs: vec!["iso_a".into(), "nope".into()],
        composed: true,
    });
    let e = fit_err(&c, &samples());
    assert!(e.contains("'nope' has no samples"), "{e}");
}

/// Regression (real DEM data, `grainsph fit calibration/glass-200um.toml` with `joint = true`):
/// a parameter that ended at a bound made the Jacobian in the physical parameters 0/0 = NaN
/// (the bound transform's dx/du underflows to zero there), the NaN poisoned the
/// eigen-decomposition, and the fit failed with "singular design (reciprocal condition 0.00e0):
/// the combination  is not identified" naming nothing. A parameter at its bound is an active
/// constraint: the fit succeeds and flags it AT BOUND; every reported interval is finite.
#[test]
fn singular_design_with_empty_combination_when_a_parameter_ends_at_a_bound() {
    let law = handwritten::glass_200um();
    assert!(
        law.b1 > 0.2,
        "the test needs a true B1 above the bound below"
    );
    let text = synth::config_toml(&law, "s.csv", 0.1, true).replace(
        "B1 = { init = 0.9, min = 0.0, max = 100.0 }",
        "B1 = { init = 0.05, min = 0.0, max = 0.1 }",
    );
    assert!(
        text.contains("max = 0.1 }"),
        "config template changed:\n{text}"
    );
    let c = Config::parse(&text, Path::new("c.toml")).unwrap();
    let out = match fit_samples(&c, &samples(), Path::new("c.toml")) {
        Ok(o) => o,
        Err(e) => panic!("a parameter at a bound is not a singular design: {e}"),
    };
    let b1 = out
        .report
        .parameters
        .iter()
        .find(|p| p.name == "B1")
        .unwrap();
    // The truth (1.0) lies above the bound, so the optimum sits on it.
    assert!(b1.at_bound && (b1.value - 0.1).abs() < 1e-6, "{b1:?}");
    // Every other free parameter keeps a finite interval.
    for p in &out.report.parameters {
        if let Some(s) = p.se {
            assert!(s.is_finite(), "{p:?}");
        }
    }
    assert!(out.cov.iter().all(|v| v.is_finite()));
}

/// A genuinely singular design names the parameters of its least identified direction (the
/// smallest singular vector of the column-scaled Jacobian), and a NaN direction -- the old
/// failure -- still names the candidates instead of nothing.
#[test]
fn singular_design_names_the_parameters() {
    use grainsph::calibrate::fit::describe_null;
    use nalgebra::DVector;
    use std::f64::consts::FRAC_1_SQRT_2;
    let names: Vec<String> = ["A1.a", "A1.b", "A4.a"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    // Null direction of J = [c, c, d]: (1, -1, 0)/sqrt 2.
    let v = DVector::from_vec(vec![FRAC_1_SQRT_2, -FRAC_1_SQRT_2, 1e-9]);
    assert_eq!(describe_null(&v, &names), "+0.71 A1.a -0.71 A1.b");
    let v = DVector::from_vec(vec![f64::NAN; 3]);
    let d = describe_null(&v, &names);
    assert!(d.contains("A1.a") && d.contains("A4.a"), "{d}");
}

/// The root of the empty-combination failure: far beyond a bound the logistic transform's
/// derivative was computed as e/(1 + e)^2 with e = exp(-u) = inf, i.e. NaN instead of 0, and
/// the fit's Jacobian in x = J_u / (dx/du) became NaN. The derivative must go to 0, finitely.
#[test]
fn singular_design_with_empty_combination_bound_transform_derivative_is_finite() {
    use grainsph::calibrate::fit::Transform;
    let t = Transform::Both(1400.0, 1500.0);
    for u in [-2.5e4, -800.0, -40.0, 0.0, 40.0, 800.0, 2.5e4] {
        let d = t.dxdu(u);
        assert!(d.is_finite() && d >= 0.0, "u = {u}: dx/du = {d}");
        // Analytic value (b - a)/4 at u = 0; below 1e-15 of it beyond |u| = 40.
        if u == 0.0 {
            assert!((d - 25.0).abs() < 1e-12);
        } else {
            assert!(d < 25.0 * 1e-15, "u = {u}: {d}");
        }
    }
}

/// A fit stopped by its iteration limit is not a fitted law: `fit.max_iters = 0` (a law of
/// R^2 -2.2 if it were written) is an error naming the stage and the key, while the same
/// config with the default limit fits (and reports every stage's convergence).
#[test]
fn an_unconverged_fit_is_an_error_naming_max_iters() {
    let s = samples();
    let mut c = cfg();
    c.fit.max_iters = 0;
    let e = fit_err(&c, &s);
    assert!(
        e.contains("did not converge") && e.contains("fit.max_iters = 0"),
        "{e}"
    );
    let out = fit_samples(&cfg(), &s, Path::new("c.toml")).unwrap();
    let last = out
        .report
        .stages
        .iter()
        .rev()
        .find(|r| r.skipped.is_none())
        .unwrap();
    assert!(last.converged, "{last:?}");
}

/// One sample with S_xx = 1e12 Pa (a unit slip) among a thousand sane ones drags the fit to
/// a law of 1e13 Pa stresses (RMSE 5e9 Pa). That law fails the stress bound every law file
/// must meet, so no law file is written and the error names the bound and the report.
#[test]
fn an_absurd_sample_gives_no_law_file() {
    let mut s = samples();
    let k = s.len() / 2;
    s[k].s[(0, 0)] = 1e12;
    let dir = std::env::temp_dir().join(format!("grainsph-absurd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut buf = Vec::new();
    grainsph::samples::write_csv(&mut buf, &s).unwrap();
    std::fs::write(dir.join("s.csv"), buf).unwrap();
    let text = synth::config_toml(&handwritten::glass_200um(), "s.csv", 0.1, true);
    std::fs::write(dir.join("c.toml"), text).unwrap();
    let out = dir.join("law.json");
    let e = grainsph::calibrate::run_fit(&dir.join("c.toml"), &out, Some(false))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("physically impossible") && e.contains("beyond any granular bulk stress"),
        "{e}"
    );
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}
