//! The law file: round trip and every rejection.
use grainsph::law::{handwritten, LawFile, LawFileError};
use std::path::Path;

fn good_json() -> serde_json::Value {
    let law = handwritten::glass_200um();
    let prov = grainsph::law::file::Provenance {
        samples: vec![],
        config: None,
        config_text: None,
        code_version: grainsph::code_version(),
        date: "2026-01-01T00:00:00Z".into(),
        notes: "test".into(),
    };
    serde_json::to_value(LawFile::from_law(&law, "handwritten", None, prov)).unwrap()
}

fn parse(v: &serde_json::Value) -> Result<LawFile, LawFileError> {
    LawFile::parse(
        &serde_json::to_string_pretty(v).unwrap(),
        Path::new("law.json"),
    )
}

fn err(v: &serde_json::Value) -> String {
    let e = parse(v).expect_err("must be rejected").to_string();
    assert!(e.contains("law.json"), "names the file: {e}");
    e
}

#[test]
fn round_trip_is_exact() {
    let law = handwritten::glass_200um();
    let f = parse(&good_json()).unwrap();
    assert_eq!(f.to_law(Path::new("x")).unwrap(), law);
}

#[test]
fn shipped_handwritten_law_loads_and_is_labelled() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/handwritten-glass.json");
    let f = LawFile::load(&p).unwrap();
    assert_eq!(f.status, "handwritten");
    assert!(f.provenance.notes.contains("NOT fitted"));
    assert_eq!(f.to_law(&p).unwrap(), handwritten::glass_200um());
}

#[test]
fn unknown_or_missing_version_is_rejected() {
    let mut v = good_json();
    v["schema_version"] = 2.into();
    assert!(err(&v).contains("schema_version 2"));
    v.as_object_mut().unwrap().remove("schema_version");
    assert!(err(&v).contains("<missing>"));
}

#[test]
fn missing_and_unknown_fields_are_rejected() {
    let mut v = good_json();
    v.as_object_mut().unwrap().remove("alpha");
    assert!(err(&v).contains("alpha"));
    let mut v = good_json();
    v["state_equation"]
        .as_object_mut()
        .unwrap()
        .remove("rho_max");
    assert!(err(&v).contains("rho_max"));
    let mut v = good_json();
    v["coefficients"]["A1"]["params"]
        .as_object_mut()
        .unwrap()
        .remove("e0");
    assert!(err(&v).contains("coefficients.A1.params.e0"));
    let mut v = good_json();
    v["surprise"] = 1.into();
    assert!(err(&v).contains("surprise"));
}

#[test]
fn non_finite_numbers_are_rejected() {
    // JSON has no NaN: serde writes null, which must not load as a number.
    let mut v = good_json();
    v["state_equation"]["gamma"]["value"] = serde_json::Value::Null;
    assert!(err(&v).contains("null"));
    let text = serde_json::to_string(&good_json())
        .unwrap()
        .replace("\"value\":200000.0", "\"value\":1e999");
    let e = LawFile::parse(&text, Path::new("law.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("law.json"), "{e}");
}

#[test]
fn impossible_values_are_rejected() {
    let mut v = good_json();
    v["state_equation"]["rho_max"]["value"] = 1300.0.into();
    assert!(err(&v).contains("must exceed rho_0"));
    let mut v = good_json();
    v["state_equation"]["gamma"]["value"] = (-2e5).into();
    assert!(err(&v).contains("stiffness must be positive"));
    let mut v = good_json();
    v["coefficients"]["A1"]["params"]["a"]["value"] = (-5.0).into();
    assert!(err(&v).contains("negative bulk stiffness"));
    let mut v = good_json();
    v["rate"]["B1"]["value"] = (-1.0).into();
    assert!(err(&v).contains("dissipative"));
    let mut v = good_json();
    v["coefficients"]["A1"]["params"]["e0"]["value"] = 0.0.into();
    assert!(err(&v).contains("e0 must be > 0"));
}

/// A coefficient or a stiffness out of scale (1e300 for a typo) passes every sign and
/// finiteness check but gives astronomical stresses: refused, naming the bound. The shipped
/// fitted laws lie orders of magnitude inside it.
#[test]
fn coefficients_out_of_scale_are_rejected() {
    let mut v = good_json();
    v["coefficients"]["A1"]["params"]["a"]["value"] = 1e300.into();
    assert!(err(&v).contains("beyond any granular bulk stress"));
    let mut v = good_json();
    v["state_equation"]["gamma"]["value"] = 1e300.into();
    assert!(err(&v).contains("beyond any granular bulk stress"));
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration");
    for f in ["glass-200um.json", "glass-200um-monotonic.json"] {
        LawFile::load_law(&root.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
    // The mu(I) comparator's pressure is bounded the same way.
    let p = root.join("glass-200um-mu-i.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    grainsph::law::AnyLaw::load(&p).unwrap();
    m["state_equation"]["gamma"]["value"] = 1e300.into();
    let dir = std::env::temp_dir().join(format!("grainsph-lawscale-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("mu.json");
    std::fs::write(&bad, serde_json::to_string(&m).unwrap()).unwrap();
    let e = grainsph::law::AnyLaw::load(&bad).unwrap_err().to_string();
    assert!(
        e.contains("mu.json") && e.contains("beyond any granular bulk stress"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn inconsistent_units_are_rejected() {
    let mut v = good_json();
    v["state_equation"]["gamma"]["unit"] = "kPa".into();
    let e = err(&v);
    assert!(
        e.contains("state_equation.gamma") && e.contains("'Pa'"),
        "{e}"
    );
    let mut v = good_json();
    v["coefficients"]["A4"]["params"]["a"]["unit"] = "1/Pa".into(); // only with f_carries_pa
    assert!(err(&v).contains("coefficients.A4.params.a"));
}
