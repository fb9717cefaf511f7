//! Strain re-referencing to the last crossing of rho_0.
use grainsph::calibrate::config::{ChainConfig, MissingHistory};
use grainsph::calibrate::reref::rereference;
use grainsph::calibrate::synth::{self, Phase, RunSpec};
use grainsph::samples::Sample;
use nalgebra::Matrix3;

fn iso_run() -> Vec<Sample> {
    let law = grainsph::law::handwritten::glass_200um();
    let runs = vec![RunSpec {
        name: "iso".into(),
        rho_start: 1200.0,
        phases: vec![Phase {
            l: Matrix3::identity() * -1.0,
            duration: 0.09,
            samples: 40,
        }],
    }];
    synth::generate(&law, &runs, 0.0, 2500.0, 1)
}

#[test]
fn isotropic_compression_is_measured_from_rho_0() {
    let s = iso_run();
    let rho_0 = 1375.0;
    let (e, info) = rereference(&s, rho_0, MissingHistory::Isotropic, &[], 1e-9).unwrap();
    assert_eq!(info[0].crossings, 1);
    let mut above = 0;
    for (x, e) in s.iter().zip(e) {
        let e = e.unwrap();
        if x.rho_b <= rho_0 {
            assert_eq!(e, Matrix3::zeros());
        } else {
            // F = (rho_0/rho)^(1/3) I from the crossing: E = (1 - (rho/rho_0)^(2/3))/2 I.
            let want = (1.0 - (x.rho_b / rho_0).powf(2.0 / 3.0)) / 2.0;
            assert!(
                (e - Matrix3::identity() * want).abs().max() < 1e-12,
                "rho {}",
                x.rho_b
            );
            above += 1;
        }
    }
    assert!(above > 10);
}

#[test]
fn an_unchained_continuation_composes_like_the_single_run() {
    // Split the run in two; the second part's strain measured from its own start. Chained with
    // composed = false, the re-referenced strains equal those of the unsplit run.
    let s = iso_run();
    let (whole, _) = rereference(&s, 1375.0, MissingHistory::Isotropic, &[], 1e-9).unwrap();
    let k = 25;
    let f_k = {
        // Binv at the split point: I - 2E; the continuation's E is relative to that state.
        Matrix3::identity() - s[k - 1].e * 2.0
    };
    let mut split = s.clone();
    for x in split.iter_mut().skip(k) {
        x.run = "iso_b".into();
        // Coaxial: Binv_later = Binv_total Binv_k^-1 (diagonal here).
        let b = (Matrix3::identity() - x.e * 2.0) * f_k.try_inverse().unwrap();
        x.e = (Matrix3::identity() - b) * 0.5;
    }
    for x in split.iter_mut().take(k) {
        x.run = "iso_a".into();
    }
    let chain = ChainConfig {
        runs: vec!["iso_a".into(), "iso_b".into()],
        composed: false,
    };
    let (e, info) = rereference(&split, 1375.0, MissingHistory::Isotropic, &[chain], 1e-9).unwrap();
    assert_eq!(info.len(), 1);
    for (a, b) in whole.iter().zip(&e) {
        assert!((a.unwrap() - b.unwrap()).abs().max() < 1e-12);
    }
}

#[test]
fn dense_start_uses_the_isotropic_assumption_and_rotations_commute() {
    let law = grainsph::law::handwritten::glass_200um();
    let mut l = Matrix3::zeros();
    l[(0, 1)] = 1.0;
    let runs = vec![RunSpec {
        name: "sshear".into(),
        rho_start: 1450.0,
        phases: vec![Phase {
            l,
            duration: 0.1,
            samples: 10,
        }],
    }];
    let s = synth::generate(&law, &runs, 0.0, 2500.0, 1);
    let (e, info) = rereference(&s, 1375.0, MissingHistory::Isotropic, &[], 1e-9).unwrap();
    assert_eq!(info[0].reference, "isotropic_assumption");
    // Exact: F_rel = F s I with s = (rho_0/rho_start)^(1/3), so B^-1 = s^-2 Binv.
    let sc = (1375.0f64 / 1450.0).powf(1.0 / 3.0);
    for (x, e) in s.iter().zip(&e) {
        let binv = (Matrix3::identity() - x.e * 2.0) / (sc * sc);
        let want = (Matrix3::identity() - binv) * 0.5;
        assert!((e.unwrap() - want).abs().max() < 1e-12);
    }
    // Rotating the samples rotates the re-referenced strain.
    let q = *nalgebra::Rotation3::from_euler_angles(0.3, -0.5, 1.1).matrix();
    let rs: Vec<Sample> = s
        .iter()
        .map(|x| Sample {
            e: q * x.e * q.transpose(),
            ..x.clone()
        })
        .collect();
    let (er, _) = rereference(&rs, 1375.0, MissingHistory::Isotropic, &[], 1e-9).unwrap();
    for (a, b) in e.iter().zip(&er) {
        assert!((q * a.unwrap() * q.transpose() - b.unwrap()).abs().max() < 1e-12);
    }
    let (ek, info) = rereference(&s, 1375.0, MissingHistory::Keep, &[], 1e-9).unwrap();
    assert_eq!(info[0].reference, "kept");
    assert!((ek[3].unwrap() - s[3].e).abs().max() < 1e-15);
    let (ed, _) = rereference(&s, 1375.0, MissingHistory::Drop, &[], 1e-9).unwrap();
    assert!(ed.iter().all(|x| x.is_none()));
}
