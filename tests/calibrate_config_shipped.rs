//! The shipped calibration config parses and names the real data path.
use grainsph::calibrate::config::Config;
use std::path::Path;

#[test]
fn shipped_glass_config_is_valid() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/glass-200um.toml");
    let c = Config::load(&p).unwrap();
    assert_eq!(
        c.data.samples,
        vec![std::path::PathBuf::from("../dem-data/samples.csv")]
    );
    let defs = grainsph::calibrate::param_defs(&c, &p).unwrap();
    assert!(defs.iter().any(|d| d.name == "A6.c0") && defs.iter().any(|d| d.name == "B2"));
}

/// The yield cap's section in a config: an unknown form, an alpha given to the circle and an
/// alpha below the convexity limit are refused naming the key and the file; the shipped
/// Lode-smooth config parses.
#[test]
fn yield_cap_form_and_alpha_are_checked_with_the_config() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/glass-200um.toml");
    let text = std::fs::read_to_string(&p).unwrap();
    let lode = p.with_file_name("glass-200um-lode.toml");
    assert!(Config::load(&lode).is_ok());
    let with = |extra: &str| {
        let t = text.replace("[yield_cap]\n", &format!("[yield_cap]\n{extra}\n"));
        assert_ne!(t, text);
        Config::parse(&t, Path::new("cap.toml"))
            .unwrap_err()
            .to_string()
    };
    for (extra, key) in [
        ("form = \"mohr_coulomb\"", "yield_cap.form"),
        ("alpha = 0.8", "yield_cap.alpha"),
        ("form = \"lode_smooth\"\nalpha = 0.5", "yield_cap.alpha"),
    ] {
        let e = with(extra);
        assert!(e.contains(key) && e.contains("cap.toml"), "{extra}: {e}");
    }
}
