//! `grainsph run` from a batch job: with stderr not a terminal it prints plain progress lines
//! (stage, t, dt, steps/s, IPs, ETA), and `--threads` gives the same result as the default
//! pool (the solver's sums are order-independent).
use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn run(out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let _ = std::fs::remove_dir_all(out);
    Command::new(env!("CARGO_BIN_EXE_grainsph"))
        .arg("run")
        .arg(root().join("examples/heap-2d.toml"))
        .args(["--law"])
        .arg(root().join("calibration/glass-200um-mu-i.json"))
        .args([
            "--set",
            "resolution.h0=\"4 mm\"",
            "--set",
            "stages.release.duration=\"0.05 s\"",
            "--no-figures",
            "-o",
        ])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn batch_progress_lines_and_threads() {
    let base = std::env::temp_dir().join(format!("grainsph-runcli-{}", std::process::id()));
    let a = base.join("one");
    let o = run(&a, &["--threads", "1", "--progress-every", "1e-9"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    let line = err
        .lines()
        .find(|l| l.starts_with("heap-2d: stage "))
        .unwrap_or_else(|| panic!("no progress line in: {err}"));
    for part in [" t = ", " dt = ", " steps/s, ", " IPs, ETA "] {
        assert!(line.contains(part), "{line}");
    }
    let b = base.join("default");
    let o = run(&b, &["--progress-every", "0"]);
    assert!(o.status.success());
    assert!(
        !String::from_utf8_lossy(&o.stderr).contains("heap-2d: stage "),
        "progress lines with --progress-every 0"
    );
    // The solver state of the final checkpoint (positions, velocities, densities, strains).
    let state = |d: &std::path::Path| -> serde_json::Value {
        let c: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("checkpoint.json")).unwrap())
                .unwrap();
        c["solver"]["state"].clone()
    };
    let (pa, pb) = (
        std::fs::read_to_string(a.join("summary.json")).unwrap(),
        std::fs::read_to_string(b.join("summary.json")).unwrap(),
    );
    let ja: serde_json::Value = serde_json::from_str(&pa).unwrap();
    let jb: serde_json::Value = serde_json::from_str(&pb).unwrap();
    assert_eq!(ja["steps"], jb["steps"]);
    let (sa, sb) = (state(&a), state(&b));
    assert!(sa.is_object() && !sa.as_object().unwrap().is_empty());
    assert!(
        sa == sb,
        "final states differ between 1 thread and the default pool"
    );
    let bad = run(&base.join("bad"), &["--threads", "0"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--threads 0"));
    let _ = std::fs::remove_dir_all(&base);
}

/// A scene refused by validation (a name with a path in it) exits non-zero, names the key and
/// leaves no OUTDIR behind, and nothing is written where the name points.
#[test]
fn a_refused_scene_writes_nothing() {
    let base = std::env::temp_dir().join(format!("grainsph-refused-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let out = base.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_grainsph"))
        .arg("run")
        .arg(root().join("examples/heap-2d.toml"))
        .args(["--set", "name=\"../victim\"", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("name") && err.contains("plain file name"),
        "{err}"
    );
    assert!(!out.exists(), "OUTDIR created for a refused scene");
    assert!(!base.join("victim.h5").exists());
    let _ = std::fs::remove_dir_all(&base);
}

/// SIGTERM (a scheduler's time limit) and SIGINT (Ctrl-C) each stop a run at its next step
/// with a checkpoint and a non-zero exit whose message says how to resume; `--resume` then
/// finishes the run with the same end state as an uninterrupted one.
#[cfg(unix)]
#[test]
fn sigterm_and_sigint_checkpoint_and_the_run_resumes_to_the_same_end() {
    let base = std::env::temp_dir().join(format!("grainsph-sigterm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let args = |out: &std::path::Path| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_grainsph"));
        c.arg("run")
            .arg(root().join("examples/heap-2d.toml"))
            .arg("--law")
            .arg(root().join("calibration/glass-200um-mu-i.json"))
            .args([
                "--set",
                "resolution.h0=\"4 mm\"",
                "--set",
                "stages.release.duration=\"0.6 s\"",
                "--no-figures",
                "--threads",
                "1",
                "-o",
            ])
            .arg(out);
        c
    };
    let state = |d: &std::path::Path| -> serde_json::Value {
        let c: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("checkpoint.json")).unwrap())
                .unwrap();
        c["solver"]["state"].clone()
    };
    let b = base.join("straight");
    let o = args(&b).output().unwrap();
    assert!(o.status.success());
    for sig in ["TERM", "INT"] {
        let a = base.join(format!("interrupted-{sig}"));
        let child = args(&a)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Wait until the run is stepping (its first HDF5 frame exists), then signal it.
        let t0 = std::time::Instant::now();
        while !a.join("heap-2d.h5").exists() && t0.elapsed().as_secs() < 60 {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        std::thread::sleep(std::time::Duration::from_millis(300));
        let pid = child.id().to_string();
        assert!(Command::new("kill")
            .args([&format!("-{sig}"), &pid])
            .status()
            .unwrap()
            .success());
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success(),
            "SIG{sig}: the run ended before the signal (it takes seconds): {err}"
        );
        assert_eq!(o.status.code(), Some(1), "SIG{sig}: {err}");
        assert!(
            err.contains("interrupted at t = ") && err.contains("--resume"),
            "SIG{sig}: {err}"
        );
        assert!(a.join("checkpoint.json").exists());
        let r = Command::new(env!("CARGO_BIN_EXE_grainsph"))
            .args(["run", "--no-figures", "--threads", "1", "--resume"])
            .arg(&a)
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        assert!(
            state(&a) == state(&b),
            "SIG{sig}: the resumed run ends elsewhere than the uninterrupted one"
        );
    }
    let _ = std::fs::remove_dir_all(&base);
}
