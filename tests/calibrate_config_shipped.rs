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
