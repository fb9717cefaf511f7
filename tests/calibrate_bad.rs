//! Bad data and bad configs give clear errors, never a panic.
use grainsph::calibrate::{config::Config, fit_samples, synth, CalibrateError};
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
    let _ = CalibrateError::NoData(String::new());
}
