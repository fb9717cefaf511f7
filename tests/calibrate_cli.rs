//! `fit` and `predict` end to end on files: law file, report, plots, predictions.
use grainsph::calibrate::{predict::run_predict, run_fit, synth};
use grainsph::law::{handwritten, LawFile};
use std::path::PathBuf;

#[test]
fn fit_writes_law_report_and_plots_and_predict_reproduces_the_data() {
    let dir = std::env::temp_dir().join(format!("grainsph-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let law = handwritten::glass_200um();
    let runs = synth::standard_runs(law.state.rho_0, law.state.rho_max, 6);
    let samples = synth::generate(&law, &runs, 0.0, 2500.0, 1);
    let csv = dir.join("s.csv");
    grainsph::samples::write_csv(std::fs::File::create(&csv).unwrap(), &samples).unwrap();
    let text = synth::config_toml(&law, "s.csv", 0.1, true)
        .replace("plots = false", "plots = true")
        .replace("[data]\n", "[data]\nheld_out = [\"uniax_1\"]\n");
    let cfg = dir.join("c.toml");
    std::fs::write(&cfg, &text).unwrap();
    let out = dir.join("law.json");
    let msg = run_fit(&cfg, &out, None).unwrap();
    assert!(msg.contains("held out"), "{msg}");

    let f = LawFile::load(&out).unwrap();
    assert_eq!(f.status, "fitted");
    assert_eq!(
        f.provenance.samples[0].sha256,
        grainsph::law::file::sha256_file(&csv).unwrap()
    );
    assert_eq!(f.provenance.config_text.as_deref(), Some(text.as_str()));
    assert_eq!(f.provenance.code_version, grainsph::code_version());
    let fitted = f.to_law(&out).unwrap();
    // Zero-noise data of a law in the family: the fit is the law (gamma fixed, no gauge).
    assert!((fitted.state.rho_0 / law.state.rho_0 - 1.0).abs() < 1e-8);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("law.report.json")).unwrap())
            .unwrap();
    assert!(report["held_out"]["n"].as_u64().unwrap() > 0);
    for png in [
        "run_iso_a.png",
        "run_uniax_1.png",
        "residuals_vs_strain.png",
        "A1.png",
        "A4.png",
    ] {
        let b = std::fs::read(dir.join("law-plots").join(png)).unwrap();
        assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{png}");
    }

    // predict with the hand-written law on its own samples gives back their stress.
    let hw = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("calibration/handwritten-glass.json");
    let pred = dir.join("pred.csv");
    run_predict(&hw, &csv, &pred).unwrap();
    let mut rd = csv::Reader::from_path(&pred).unwrap();
    let h = rd.headers().unwrap().clone();
    let names: Vec<&str> = h.iter().collect();
    let first = names.iter().position(|n| *n == "S_xx_pred").unwrap();
    assert_eq!(
        &names[first..first + 6],
        [
            "S_xx_pred",
            "S_yy_pred",
            "S_zz_pred",
            "S_xy_pred",
            "S_yz_pred",
            "S_zx_pred"
        ]
    );
    let sxx = names.iter().position(|n| *n == "S_xx").unwrap();
    let mut n = 0;
    for rec in rd.records() {
        let r = rec.unwrap();
        for c in 0..6 {
            let dem: f64 = r[sxx + c].parse().unwrap();
            let p: f64 = r[first + c].parse().unwrap();
            assert!(
                (dem - p).abs() <= 1e-9 * dem.abs().max(1.0),
                "row {n} comp {c}: {dem} vs {p}"
            );
        }
        n += 1;
    }
    assert_eq!(n, samples.len());
    std::fs::remove_dir_all(&dir).ok();
}
