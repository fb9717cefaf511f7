//! A write that fails part way (a full disk) exits non-zero naming the file and leaves the
//! previous file intact, with no temporary file beside it. The failure is real: the binary
//! runs under a file-size limit (`ulimit -f`, SIGXFSZ ignored), so the kernel refuses the
//! write past the limit with EFBIG exactly as it refuses one on a full disk with ENOSPC.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grainsph-wfail-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run `grainsph ARGS` with files limited to `kib` KiB; (exit code, stderr).
fn limited(kib: u32, args: &[&str], cwd: &Path) -> (i32, String) {
    let cmd = format!("trap '' XFSZ; ulimit -f {kib}; exec \"$0\" \"$@\"");
    let o = Command::new("bash")
        .arg("-c")
        .arg(cmd)
        .arg(env!("CARGO_BIN_EXE_grainsph"))
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

/// `grainsph run SCENE -o out` (in `cwd`, one thread, no figures) with the settle and
/// discharge stages set to the durations given, under a file-size limit of `kib` KiB.
fn limited_run(kib: u32, scene: &Path, settle: &str, discharge: &str, cwd: &Path) -> (i32, String) {
    let settle = format!("stages.settle.duration=\"{settle}\"");
    let discharge = format!("stages.discharge.duration=\"{discharge}\"");
    limited(
        kib,
        &[
            "run",
            scene.to_str().unwrap(),
            "--no-figures",
            "--quiet",
            "--threads",
            "1",
            "--set",
            &settle,
            "--set",
            &discharge,
            "-o",
            "out",
        ],
        cwd,
    )
}

/// No temporary file (`NAME.tmp.*`) is left in `d`.
fn no_temporary_files(d: &Path) {
    let stray: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.contains(".tmp."))
        .collect();
    assert!(stray.is_empty(), "{stray:?}");
}

/// The folder holds exactly `names` (no temporary file left behind).
fn holds_only(d: &Path, names: &[&str]) {
    let mut got: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    got.sort();
    let mut want: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    want.sort();
    assert_eq!(got, want, "{}", d.display());
}

/// Ingest to CSV and to HDF5 (whose failure shows at HDF5's flush and close).
#[test]
fn a_failed_ingest_write_keeps_the_previous_samples() {
    let run = root().join("dem-data/runs/iso");
    for out in ["samples.csv", "samples.h5"] {
        let d = tmp(out);
        std::fs::write(d.join(out), "previous\n").unwrap();
        let (code, err) = limited(4, &["ingest", run.to_str().unwrap(), "-o", out], &d);
        assert_ne!(code, 0, "{out}: {err}");
        assert!(err.contains(out) && err.contains("File too large"), "{err}");
        assert_eq!(std::fs::read_to_string(d.join(out)).unwrap(), "previous\n");
        holds_only(&d, &[out]);
        // Without the limit the same command replaces the file.
        let (code, err) = limited(1 << 20, &["ingest", run.to_str().unwrap(), "-o", out], &d);
        assert_eq!(code, 0, "{err}");
        assert!(std::fs::metadata(d.join(out)).unwrap().len() > 4096);
        holds_only(&d, &[out]);
        let _ = std::fs::remove_dir_all(&d);
    }
}

/// A prediction CSV that cannot be written whole leaves the previous one, and no temporary
/// file; without the limit the same command replaces it.
#[test]
fn a_failed_predict_write_keeps_the_previous_predictions() {
    let d = tmp("predict");
    let law = root().join("calibration/glass-200um.json");
    let samples = root().join("dem-data/samples.csv");
    let args = [
        "predict",
        "--law",
        law.to_str().unwrap(),
        samples.to_str().unwrap(),
        "-o",
        "pred.csv",
    ];
    std::fs::write(d.join("pred.csv"), "previous\n").unwrap();
    let (code, err) = limited(4, &args, &d);
    assert_ne!(code, 0, "{err}");
    assert!(
        err.contains("pred.csv") && err.contains("File too large"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(d.join("pred.csv")).unwrap(),
        "previous\n"
    );
    holds_only(&d, &["pred.csv"]);
    let (code, err) = limited(1 << 20, &args, &d);
    assert_eq!(code, 0, "{err}");
    assert!(std::fs::metadata(d.join("pred.csv")).unwrap().len() > 4096);
    holds_only(&d, &["pred.csv"]);
    let _ = std::fs::remove_dir_all(&d);
}

/// A fit whose report cannot be written leaves the previous law file and report.
#[test]
fn a_failed_fit_write_keeps_the_previous_law() {
    let d = tmp("fit");
    let cfg = root().join("calibration/glass-200um-monotonic.toml");
    std::fs::write(d.join("law.json"), "previous law\n").unwrap();
    std::fs::write(d.join("law.report.json"), "previous report\n").unwrap();
    let (code, err) = limited(4, &["fit", cfg.to_str().unwrap(), "-o", "law.json"], &d);
    assert_ne!(code, 0, "{err}");
    assert!(err.contains("law.report.json"), "{err}");
    assert_eq!(
        std::fs::read_to_string(d.join("law.json")).unwrap(),
        "previous law\n"
    );
    assert_eq!(
        std::fs::read_to_string(d.join("law.report.json")).unwrap(),
        "previous report\n"
    );
    holds_only(&d, &["law.json", "law.report.json"]);
    let _ = std::fs::remove_dir_all(&d);
}

/// A run whose particle series cannot grow stops with an error naming it, and leaves the
/// previous summary intact.
#[test]
fn a_failed_run_write_is_an_error_naming_the_file() {
    let d = tmp("run");
    let out = d.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("summary.json"), "previous\n").unwrap();
    let scene = root().join("examples/hopper-preview.toml");
    let (code, err) = limited_run(64, &scene, "20 ms", "0.3 s", &d);
    assert_ne!(code, 0, "{err}");
    assert!(
        err.contains("hopper-preview.h5") || err.contains("hopper-preview.xdmf"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("summary.json")).unwrap(),
        "previous\n"
    );
    no_temporary_files(&out);
    let _ = std::fs::remove_dir_all(&d);
}

/// An air run whose gas series cannot be written (its first frame, 8,000 cells x 5 values =
/// 320 KB, past a 200 KiB limit that the first particle frame of 340 IPs stays under) exits
/// non-zero naming the gas file, and leaves no temporary file.
#[test]
fn a_failed_gas_write_is_an_error_naming_the_gas_file() {
    let d = tmp("gas");
    let out = d.join("out");
    let scene = root().join("examples/hopper-air-preview.toml");
    let (code, err) = limited_run(200, &scene, "5 ms", "5 ms", &d);
    assert_ne!(code, 0, "{err}");
    assert!(err.contains("hopper-air-preview-gas.h5"), "{err}");
    assert!(!out.join("summary.json").exists());
    no_temporary_files(&out);
    let _ = std::fs::remove_dir_all(&d);
}
