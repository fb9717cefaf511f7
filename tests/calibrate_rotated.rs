//! A LIGGGHTS-only calibration set (no tilted cells, so no off-diagonal strain): the lab-frame
//! shear rows of the monotonic reading cannot be excited by it, the same runs seen in a
//! rotated frame (`[[data.rotated]]`: the DEM material is isotropic, so a rotated sample is a
//! valid sample) can; the shipped law's isotropic rows need no rotation, their shear response
//! is the normal rows' deviator.

use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The LIGGGHTS runs of `dem-data/samples.csv` (iso, uni*, ps*) and the config `config`
/// pointed at them, without the LAMMPS stress level; `rotated` adds the rotation block.
fn setup(dir: &std::path::Path, config: &str, rotated: bool) -> PathBuf {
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
    let mut cfg = std::fs::read_to_string(root().join(config)).unwrap();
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
    let stem = std::path::Path::new(config)
        .file_stem()
        .unwrap()
        .to_string_lossy();
    let p = dir.join(format!("{stem}{}.toml", if rotated { "-rot" } else { "" }));
    std::fs::write(&p, cfg).unwrap();
    p
}

#[test]
fn a_liggghts_only_set_excites_the_shear_rows_in_a_rotated_frame() {
    let dir = std::env::temp_dir().join(format!("grainsph-rot-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    const MONOTONIC: &str = "calibration/glass-200um-monotonic.toml";
    let plain = setup(&dir, MONOTONIC, false);
    let e = grainsph::calibrate::run_fit(&plain, &dir.join("plain.json"), Some(false))
        .unwrap_err()
        .to_string();
    assert!(e.contains("not excited"), "{e}");
    let rot = setup(&dir, MONOTONIC, true);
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

/// The shipped config (isotropic rows) on the same LIGGGHTS-only set fits without rotated
/// copies, and the material resists shear: the shear modulus of the rows, proportional to
/// A1 - A2, is positive over the fitted strain range, and so is the bulk stiffness A1 + 2 A2.
#[test]
fn a_liggghts_only_set_fits_the_isotropic_rows_without_rotation() {
    let dir = std::env::temp_dir().join(format!("grainsph-iso-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = setup(&dir, "calibration/glass-200um.toml", false);
    let out = dir.join("iso.json");
    grainsph::calibrate::run_fit(&cfg, &out, Some(false)).unwrap();
    let law = grainsph::law::LawFile::load_law(&out).unwrap();
    assert_eq!(law.options.shear_rows, grainsph::law::ShearRows::Isotropic);
    for k in 0..=8 {
        let x = law.validity.strain[0]
            + (law.validity.strain[1] - law.validity.strain[0]) * k as f64 / 8.0;
        let (a1, a2) = (law.a[0].eval(x), law.a[1].eval(x));
        assert!(a1 - a2 > 0.0, "A1 - A2 at |E| = {x}: {}", a1 - a2);
        assert!(
            a1 + 2.0 * a2 > 0.0,
            "A1 + 2 A2 at |E| = {x}: {}",
            a1 + 2.0 * a2
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
