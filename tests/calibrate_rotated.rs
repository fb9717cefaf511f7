//! A LIGGGHTS-only calibration set (no tilted cells, so no off-diagonal strain) cannot excite
//! the shear rows; the same runs seen in a rotated frame (`[[data.rotated]]`: the DEM material
//! is isotropic, so a rotated sample is a valid sample) can.

use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The LIGGGHTS runs of `dem-data/samples.csv` (iso, uni*, ps*) and the shipped config
/// pointed at them, without the LAMMPS stress level; `rotated` adds the rotation block.
fn setup(dir: &std::path::Path, rotated: bool) -> PathBuf {
    let text = std::fs::read_to_string(root().join("dem-data/samples.csv")).unwrap();
    let mut lines = text.lines();
    let mut out = String::from(lines.next().unwrap());
    out.push('\n');
    for l in lines {
        let run = l.split(',').next().unwrap_or("");
        if run == "iso" || run.starts_with("uni") || run.starts_with("ps6") {
            out.push_str(l);
            out.push('\n');
        }
    }
    std::fs::write(dir.join("samples.csv"), out).unwrap();
    let mut cfg = std::fs::read_to_string(root().join("calibration/glass-200um.toml")).unwrap();
    cfg = cfg.replace(
        "samples = [\"../dem-data/samples.csv\"]",
        "samples = [\"samples.csv\"]",
    );
    cfg = cfg
        .lines()
        .filter(|l| !l.starts_with("stress_level"))
        .collect::<Vec<_>>()
        .join("\n");
    if rotated {
        cfg = cfg.replacen(
            "[options]",
            "[[data.rotated]]\nruns = [\"ps*\"]\neuler_deg = [20.0, 35.0, 50.0]\nsuffix = \"_rot\"\n\n[options]",
            1,
        );
    }
    let p = dir.join(if rotated { "rot.toml" } else { "plain.toml" });
    std::fs::write(&p, cfg).unwrap();
    p
}

#[test]
fn a_liggghts_only_set_excites_the_shear_rows_in_a_rotated_frame() {
    let dir = std::env::temp_dir().join(format!("grainsph-rot-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let plain = setup(&dir, false);
    let e = grainsph::calibrate::run_fit(&plain, &dir.join("plain.json"), Some(false))
        .unwrap_err()
        .to_string();
    assert!(e.contains("not excited"), "{e}");
    let rot = setup(&dir, true);
    grainsph::calibrate::run_fit(&rot, &dir.join("rot.json"), Some(false)).unwrap();
    let law = grainsph::law::LawFile::load_law(&dir.join("rot.json")).unwrap();
    // The material resists shear in the rotated frame: a positive shear stiffness A4 over
    // the fitted strain range (compression-positive strain sign).
    for k in 0..=8 {
        let x = law.validity.strain[0]
            + (law.validity.strain[1] - law.validity.strain[0]) * k as f64 / 8.0;
        assert!(law.a[3].eval(x) > 0.0, "A4({x}) = {}", law.a[3].eval(x));
    }
    let _ = std::fs::remove_dir_all(&dir);
}
