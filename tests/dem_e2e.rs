//! End to end: a tiny deck (300 spheres, isotropic compression of a periodic cell, about a
//! second) runs through LIGGGHTS and `grainsph ingest`; the ingested density and stress must
//! match the engine's own time series. Skipped, with a notice, when `liggghts` is not on PATH,
//! except under `CI=true`, where it fails.

use grainsph::samples::read_csv_file;
use std::path::{Path, PathBuf};
use std::process::Command;

fn on_path(bin: &str) -> bool {
    std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).any(|d| d.join(bin).is_file()))
        .unwrap_or(false)
}

fn rows(p: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split_whitespace().map(|t| t.parse().unwrap()).collect())
        .collect()
}

fn ingest(dir: &Path, files: &[&str], out: &str) -> Vec<grainsph::samples::Sample> {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_grainsph"));
    cmd.arg("ingest");
    for f in files {
        cmd.arg(dir.join(f));
    }
    let o = cmd
        .arg("-o")
        .arg(dir.join(out))
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(summary.contains("samples from 1 run"), "{summary}");
    read_csv_file(&dir.join(out)).unwrap()
}

#[test]
fn liggghts_tiny_run_ingests_to_engine_density_and_stress() {
    if !on_path("liggghts") {
        // On CI the engine is part of the contract (`.ci/run` installs it): a missing engine
        // fails there instead of passing silently.
        assert!(
            std::env::var("CI").map_or(true, |v| v != "true"),
            "liggghts not on PATH under CI=true: make deps installs it"
        );
        eprintln!(
            "NOTICE: liggghts not on PATH: end-to-end DEM test skipped (make deps installs it)"
        );
        return;
    }
    let dir: PathBuf = std::env::temp_dir()
        .join(format!("grainsph-e2e-{}", std::process::id()))
        .join("e2e");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let deck =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dem/runs/lig_iso/in.lig_iso");
    std::fs::copy(&deck, dir.join("in.e2e")).unwrap();
    let o = Command::new("liggghts")
        .args(["-in", "in.e2e", "-log", "log.liggghts"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "liggghts failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let engine = rows(&dir.join("cell.txt"));

    // 1. The run's main outputs (the static-frame dumps the deck also writes are left out:
    //    one atom dump per run).
    let s = ingest(
        &dir,
        &[
            "in.e2e",
            "log.liggghts",
            "cell.txt",
            "atoms.dump",
            "contacts.dump",
            "pressure.avetime",
        ],
        "samples.csv",
    );
    assert_eq!(s.len(), engine.len());
    for (smp, row) in s.iter().zip(&engine) {
        // cell.txt: step time lx ly lz xy xz yz pxx pyy pzz pxy pxz pyz vol mass natoms
        assert_eq!(smp.step, row[0] as u64);
        assert_eq!(smp.run, "e2e");
        let rho = row[15] / row[14];
        // Density: grain mass over lx*ly*lz vs the engine's mass/vol, both 15 digits.
        assert!(
            (smp.rho_b - rho).abs() < 1e-12 * rho,
            "step {}: {} vs {rho}",
            smp.step,
            smp.rho_b
        );
        // Stress: the engine's virial pressure tensor, compression positive, in Pa.
        for (k, &(i, j)) in [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]
            .iter()
            .enumerate()
        {
            assert_eq!(smp.s[(i, j)], row[8 + k]);
            assert_eq!(smp.s[(j, i)], row[8 + k]);
        }
        // phi = rho_b / 2500 (the deck's density)
        assert!((smp.phi - smp.rho_b / 2500.0).abs() < 1e-12);
    }
    // Love-Weber from the contact dump at the dense dump step against the engine: the dump's
    // contact forces are re-evaluated after the step's velocity update, so the damping part
    // differs by O(dt) (DEM.md: ~3e-5 on the fly); 1e-4 of the pressure allows for that.
    let dense = s.iter().find(|x| x.step == 10000).unwrap();
    let p_eng = dense.s.trace() / 3.0;
    let p_contact = dense.extra["P_lw"] - dense.extra["P_kin"];
    assert!(
        p_eng > 1e3,
        "the packing must be jammed at step 10000: {p_eng} Pa"
    );
    assert!(
        (p_contact - p_eng).abs() < 1e-4 * p_eng,
        "{p_contact} vs {p_eng}"
    );
    // The kinetic term of this slow compression is small but positive.
    assert!(dense.extra["P_kin"] > 0.0 && dense.extra["P_kin"] < 1e-3 * p_eng);
    // Isotropic compression at trate -55: D = -55 I (central differences, 250-step spacing:
    // relative error (r dt)^2/6 ~ 3e-5).
    let mid = &s[s.len() / 2];
    for k in 0..3 {
        assert!((mid.d[(k, k)] + 55.0).abs() < 1e-3 * 55.0, "{}", mid.d);
    }

    // 2. The dumps alone (no time series): states from the dump frames, density from the
    //    atoms' masses and the 6-digit BOX BOUNDS, stress from stress/atom. Six significant
    //    digits on each bound give up to ~4e-6 relative per length: 2e-5 covers the volume.
    let s2 = ingest(
        &dir,
        &["in.e2e", "atoms.dump", "contacts.dump"],
        "dumps.csv",
    );
    assert_eq!(
        s2.iter().map(|x| x.step).collect::<Vec<_>>(),
        vec![5000, 10000]
    );
    for smp in &s2 {
        let row = engine.iter().find(|r| r[0] as u64 == smp.step).unwrap();
        let rho = row[15] / row[14];
        assert!(
            (smp.rho_b - rho).abs() < 2e-5 * rho,
            "{} vs {rho}",
            smp.rho_b
        );
        let scale = row[8..14].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (k, &(i, j)) in [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]
            .iter()
            .enumerate()
        {
            assert!(
                (smp.s[(i, j)] - row[8 + k]).abs() < 2e-5 * scale,
                "step {} S{i}{j}",
                smp.step
            );
        }
    }
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}
