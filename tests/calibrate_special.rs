//! Special cases: the isotropic case (A3 = A5 = A6 = 0) and rigid rotations of the samples.
use grainsph::calibrate::{config::Config, fit::get_param, fit_samples, synth, FitOutcome};
use grainsph::law::{handwritten, Coef, Family, YuuUmekage};
use grainsph::samples::Sample;
use nalgebra::{Matrix3, Rotation3, Vector3};
use std::path::Path;

fn iso_truth() -> YuuUmekage {
    let mut l = handwritten::glass_200um();
    for k in [0, 1, 3] {
        l.a[k].p[1] = 0.02; // e0 inside the sampled |E| range: well-conditioned
    }
    l.a[0].p[0] *= 2.0;
    l.a[1].p[0] *= 2.0;
    l.a[3].p[0] *= 2.0;
    l
}

fn data(law: &YuuUmekage, noise_rel: f64, seed: u64) -> (Vec<Sample>, f64) {
    let runs = synth::standard_runs(law.state.rho_0, law.state.rho_max, 14);
    let clean = synth::generate(law, &runs, 0.0, 2500.0, seed);
    let rms =
        (clean.iter().map(|s| s.s.norm_squared()).sum::<f64>() / (9 * clean.len()) as f64).sqrt();
    (
        synth::generate(law, &runs, noise_rel * rms, 2500.0, seed),
        noise_rel * rms,
    )
}

fn run(text: &str, samples: &[Sample]) -> FitOutcome {
    let cfg = Config::parse(text, Path::new("t.toml")).unwrap();
    fit_samples(&cfg, samples, Path::new("t.toml")).unwrap()
}

fn rotate(samples: &[Sample], q: &Matrix3<f64>) -> Vec<Sample> {
    samples
        .iter()
        .map(|s| Sample {
            e: q * s.e * q.transpose(),
            d: q * s.d * q.transpose(),
            s: q * s.s * q.transpose(),
            ..s.clone()
        })
        .collect()
}

#[test]
fn isotropic_case_round_trips_and_free_couplings_fit_to_zero() {
    let truth = iso_truth();
    let (clean, _) = data(&truth, 0.0, 3);
    let text = synth::config_toml(&truth, "s.csv", 0.2, true);
    let o = run(&text, &clean);
    for d in &o.params {
        let (got, want) = (get_param(&o.law, d.target), get_param(&truth, d.target));
        assert!(
            (got - want).abs() <= 1e-6 * want.abs().max(1e-3),
            "{}: {got} vs {want}",
            d.name
        );
    }
    // Free A3, A5, A6 (constants) on noisy isotropic-case data: each consistent with zero.
    let (noisy, _) = data(&truth, 0.01, 4);
    let mut text = text.clone();
    for k in [3, 5, 6] {
        text = text.replace(
            "[rate]",
            &format!("[coefficients.A{k}]\nfamily = \"polynomial\"\ndegree = 0\nparams = {{ c0 = {{ init = 0.5 }} }}\n\n[rate]"),
        );
    }
    let o = run(&text, &noisy);
    // Jointly consistent with zero: v^T C^-1 v over (A3, A5, A6) is chi-square with 3 degrees
    // of freedom under the reported covariance; its 99.9 % quantile is 16.27.
    let idx: Vec<usize> = ["A3.c0", "A5.c0", "A6.c0"]
        .iter()
        .map(|n| o.free_names.iter().position(|f| f == n).unwrap())
        .collect();
    let v = nalgebra::Vector3::from_iterator(
        idx.iter()
            .map(|&i| o.report.param(&o.free_names[i]).unwrap().value),
    );
    let c = Matrix3::from_fn(|a, b| o.cov[(idx[a], idx[b])]);
    let chi2 = (v.transpose() * c.try_inverse().unwrap() * v)[0];
    assert!(chi2 < 16.27, "chi2 {chi2}, values {v:?}");
}

#[test]
fn axis_permutation_leaves_the_isotropic_case_fit_unchanged() {
    // A3 = A5 = A6 = 0 has cubic symmetry and the cost weights all normal (and all shear)
    // components alike, so relabelling the axes of the samples is an exact symmetry of the
    // least-squares problem: the fit must not change beyond round-off.
    let truth = iso_truth();
    let (noisy, _) = data(&truth, 0.01, 5);
    let q = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0);
    let text = synth::config_toml(&truth, "s.csv", 0.2, true);
    let a = run(&text, &noisy);
    let b = run(&text, &rotate(&noisy, &q));
    for (pa, pb) in a.report.parameters.iter().zip(&b.report.parameters) {
        let tol = 1e-6 * pa.value.abs().max(pa.se.unwrap_or(0.0)).max(1e-12);
        assert!(
            (pa.value - pb.value).abs() <= tol,
            "{}: {} vs {}",
            pa.name,
            pa.value,
            pb.value
        );
    }
}

#[test]
fn rigid_rotation_changes_an_isotropic_fit_by_less_than_the_noise() {
    // A truly isotropic material inside the family: A1 = A2 (a pure pressure), A4 = 0,
    // B1 = B2. Rotated samples are then samples of the same law, and the fitted law may move
    // only within its statistical error.
    let mut truth = iso_truth();
    truth.a[1] = truth.a[0];
    truth.a[3] = Coef::ZERO;
    truth.b2 = truth.b1;
    let (noisy, _) = data(&truth, 0.01, 6);
    let q = *Rotation3::from_axis_angle(
        &nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, 0.5)),
        0.7,
    )
    .matrix();
    let text = synth::config_toml(&truth, "s.csv", 0.2, true).replace(
        "[rate]",
        "[coefficients.A4]\nfamily = \"polynomial\"\ndegree = 0\nparams = { c0 = { init = 0.5 } }\n\n[rate]",
    );
    let a = run(&text, &noisy);
    let b = run(&text, &rotate(&noisy, &q));
    for (pa, pb) in a.report.parameters.iter().zip(&b.report.parameters) {
        if pa.fixed {
            continue;
        }
        // Two estimates from differently projected noise: their difference has a standard
        // error of at most sqrt(se_a^2 + se_b^2) (less, as they share the noise); allow 3.3 of
        // it, as the other interval tests do.
        let se = (pa.se.unwrap().powi(2) + pb.se.unwrap().powi(2)).sqrt();
        assert!(
            (pa.value - pb.value).abs() <= 3.3 * se,
            "{}: {} vs {} (se {se})",
            pa.name,
            pa.value,
            pb.value
        );
    }
    let a4 = b.report.param("A4.c0").unwrap();
    assert!(a4.value.abs() <= 1.7 * (a4.ci95.unwrap()[1] - a4.ci95.unwrap()[0]) / 2.0);
    let _ = Family::Zero;
}
