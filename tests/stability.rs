//! Failure paths of the solver as seen by the scene runner and by the stability map: each
//! gives the right diagnosis, writes a checkpoint of the last good state and does not panic;
//! a quiet block completes with exact mass balance and no energy gain.

use grainsph::scene::run::{run, RunError, RunOptions};
use grainsph::scene::summary::SummaryFile;
use grainsph::sph::{Checkpoint, Quantity};
use grainsph::sweep::stability::{run_cell, CellSpec, Change, ENERGY_TOLERANCE};
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn block() -> PathBuf {
    root().join("examples/stability/block.toml")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grainsph-stab-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A 2D column of 10 x 5 IPs with no wall at all under a gravity of 1e6 m/s^2: after
/// 5 mm of fall (1e-4 s) it passes the watchdog's 100 m/s, well inside the 60 mm domain.
const FREE_FALL: &str = r#"
name = "free-fall"
[grains]
diameter = "200 um"
density = "2500 kg/m3"
law = "LAW"
[resolution]
h0 = "1 mm"
[domain]
dimension = "2d"
min = [0.0, 0.0, 0.0]
max = ["20 mm", "1 mm", "60 mm"]
gravity = [0.0, 0.0, -1.0e6]
[sources.col]
kind = "fill"
min = ["5 mm", 0.0, "50 mm"]
max = ["15 mm", "1 mm", "55 mm"]
packing = 0.6
[[stages]]
name = "fall"
duration = "1 ms"
[output]
interval = "0.1 ms"
"#;

/// The scene runner: a watchdog stop returns `RunError::Unstable` naming
/// `failure-checkpoint.json`, which holds a run checkpoint of a time before the failure, and
/// `summary.json` records the diagnosis and the file.
#[test]
fn runner_saves_the_failure_checkpoint_with_the_diagnosis() {
    let dir = tmp("runner");
    let law = root().join("calibration/glass-200um.json");
    let scene = dir.join("fall.toml");
    std::fs::write(&scene, FREE_FALL.replace("LAW", &law.display().to_string())).unwrap();
    let out = dir.join("out");
    let res = run(&RunOptions {
        scene: Some(scene),
        out: out.clone(),
        quiet: true,
        no_figures: true,
        ..Default::default()
    });
    let Err(e) = res else {
        panic!("a free fall at 1e6 m/s^2 must stop at 100 m/s")
    };
    let msg = e.to_string();
    let RunError::Unstable {
        diagnosis,
        checkpoint,
    } = e
    else {
        panic!("expected a watchdog stop, got {msg}")
    };
    assert_eq!(diagnosis.quantity, Quantity::Speed, "{msg}");
    assert!(diagnosis.value > 100.0);
    assert!(diagnosis.cause.contains("missing wall"), "{msg}");
    assert_eq!(checkpoint, out.join("failure-checkpoint.json"));
    assert!(msg.contains("failure-checkpoint.json"), "{msg}");
    let ck: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&checkpoint).unwrap()).unwrap();
    // The checkpoint is the start of the failing step: earlier than the diagnosis, and its
    // speeds are still below the limit.
    let t = ck["solver"]["time"].as_f64().unwrap();
    assert!(t < diagnosis.time && t > 0.0, "{t} vs {}", diagnosis.time);
    let solver: Checkpoint = serde_json::from_value(ck["solver"].clone()).unwrap();
    assert!(solver.state.v.iter().all(|v| v.norm() <= 100.0));
    assert_eq!(solver.state.len(), 50);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        summary["failure"]["checkpoint"].as_str().unwrap(),
        checkpoint.display().to_string()
    );
    assert_eq!(summary["failure"]["diagnosis"]["quantity"], "Speed");
    // The typed reading (the sweep's) gives the same diagnosis and writes the same JSON.
    let SummaryFile::Failed(typed) = SummaryFile::read(&out).unwrap() else {
        panic!("summary.json of a stopped run must read as a failure")
    };
    assert_eq!(typed.failure.diagnosis, *diagnosis);
    assert_eq!(typed.to_value(), summary);
    let _ = std::fs::remove_dir_all(&dir);
}

fn cell(row: &'static str, change: Change) -> CellSpec {
    CellSpec {
        row,
        label: format!("{change:?}"),
        change,
    }
}

/// A fixed dt 20 times the stability limit with `dt_policy = unchecked` blows up with the
/// monotonic-loading law within 0.02 s; the diagnosis names the fixed dt as the cause and the
/// checkpoint is a finite state. With the shipped law (its stress returned onto the cap every
/// step, every quantity kept finite by its clamps) the same cell gains energy until an IP
/// moves faster than the scene's free fall allows (`WatchdogSettings::from_energy`: 4.25 m/s
/// for the 60 mm box), and stops there with the speed diagnosis.
#[test]
fn a_fixed_dt_beyond_the_limit_is_diagnosed_with_a_checkpoint() {
    let shipped_dir = tmp("dt-shipped");
    let r = run_cell(
        &block(),
        None,
        &cell("fixed dt", Change::DtFactor(20.0)),
        0.02,
        &shipped_dir,
    )
    .unwrap();
    assert_eq!(r.outcome, "unstable", "{}", r.diagnosis);
    assert_eq!(r.quantity.as_deref(), Some("Speed"), "{}", r.diagnosis);
    let bound = 3.0 * (2.0f64 * 9.81 * 0.06).sqrt() + 1.0;
    assert!(
        r.diagnosis.contains("exceeds the stability limit"),
        "{}",
        r.diagnosis
    );
    assert!(
        r.diagnosis.contains(&format!("max_speed = {bound}")),
        "{}",
        r.diagnosis
    );
    let _ = std::fs::remove_dir_all(&shipped_dir);
    let dir = tmp("dt");
    let monotonic = root().join("calibration/glass-200um-monotonic.json");
    let r = run_cell(
        &block(),
        Some(&monotonic),
        &cell("fixed dt", Change::DtFactor(20.0)),
        0.02,
        &dir,
    )
    .unwrap();
    assert_eq!(r.outcome, "unstable", "{}", r.diagnosis);
    assert!(
        r.diagnosis.contains("exceeds the stability limit") && r.diagnosis.contains("unchecked"),
        "{}",
        r.diagnosis
    );
    let ck: Checkpoint = serde_json::from_str(
        &std::fs::read_to_string(dir.join("failure-checkpoint.json")).unwrap(),
    )
    .unwrap();
    assert!(ck.state.x.iter().all(|x| x.iter().all(|c| c.is_finite())));
    assert!(ck.state.rho.iter().all(|&r| r > 0.0 && r.is_finite()));
    assert!(dir.join("diagnosis.json").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A locked-in strain above the watchdog's |E| limit (10) stops at the first step with the
/// strain diagnosis.
#[test]
fn a_strain_beyond_the_watchdog_limit_is_diagnosed() {
    let dir = tmp("strain");
    // E_xz = E_zx = 12: |E| = 12 sqrt(2) = 17 > 10.
    let r = run_cell(
        &block(),
        None,
        &cell("shear strain", Change::Shear(12.0)),
        0.02,
        &dir,
    )
    .unwrap();
    assert_eq!(r.outcome, "unstable");
    assert_eq!(r.quantity.as_deref(), Some("Strain"));
    assert_eq!(r.steps, 1);
    assert!(dir.join("failure-checkpoint.json").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A Courant number above 1 is refused by the solver's settings check, naming the field.
#[test]
fn a_courant_number_above_one_is_refused() {
    let dir = tmp("courant");
    let r = run_cell(
        &block(),
        None,
        &cell("courant", Change::Courant(1.5)),
        0.02,
        &dir,
    )
    .unwrap();
    assert_eq!(r.outcome, "refused");
    assert!(r.diagnosis.contains("courant"), "{}", r.diagnosis);
    assert_eq!(r.steps, 0);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The quiet block at the base settings completes: mass is m0 times a count (balance exact)
/// and a dissipative material gains no energy beyond the tolerance.
#[test]
fn the_base_block_completes_with_bounded_errors() {
    let dir = tmp("base");
    let r = run_cell(
        &block(),
        None,
        &cell("packing", Change::Packing(0.6)),
        0.005,
        &dir,
    )
    .unwrap();
    assert_eq!(r.outcome, "ok", "{}", r.diagnosis);
    // Masses are m0 times counts: the balance is exact up to the round-off of the sum.
    assert!(r.mass_error.abs() < 1e-14, "{}", r.mass_error);
    assert_eq!(r.mass_escaped, 0.0);
    assert!(r.energy_gain < ENERGY_TOLERANCE, "{}", r.energy_gain);
    assert!((r.time - 0.005).abs() < 1e-12);
    let _ = std::fs::remove_dir_all(&dir);
}
