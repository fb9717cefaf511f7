//! The scheme's acoustic time-step limit (`sph::Settings::acoustic_courant`): a bed of the
//! mu(I) law, whose stiffness is its state equation, stays at rest at the default settings
//! and rings when the limit is lifted. The bed is the DEM heap scene's block before release
//! (geostatic, in its box, h0 2 mm): its weight is carried by a compression of 0.05 % above
//! rho_0, so an acoustic instability of a few mm/s leaves part of it stress-free.
use grainsph::scene::run::{run, RunOptions};
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Largest speed 50 ms into a damped settle of the geostatic block, m/s.
fn settle_speed(tag: &str, extra: &[&str]) -> f64 {
    let out = std::env::temp_dir().join(format!("grainsph-acoustic-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut overrides = vec![
        "resolution.h0=\"2 mm\"".to_string(),
        "stages=[{name=\"settle\", duration=\"50 ms\", damping_time=\"5 ms\"}]".to_string(),
        "output.snapshots=[]".to_string(),
    ];
    overrides.extend(extra.iter().map(|s| s.to_string()));
    let o = RunOptions {
        scene: Some(root().join("examples/heap-2d.toml")),
        law: Some(root().join("calibration/glass-200um-mu-i.json")),
        out: out.clone(),
        overrides,
        quiet: true,
        no_figures: true,
        ..Default::default()
    };
    run(&o).unwrap();
    let f = hdf5::File::open(out.join("heap-2d.h5")).unwrap();
    let frames = f.group("frames").unwrap();
    let mut names = frames.member_names().unwrap();
    names.sort();
    let last = frames.group(names.last().unwrap()).unwrap();
    let t: f64 = last.attr("time").unwrap().read_scalar().unwrap();
    assert!((t - 0.05).abs() < 1e-3, "last frame at {t} s");
    let v: Vec<f64> = last.dataset("velocities").unwrap().read_raw().unwrap();
    drop(f);
    let _ = std::fs::remove_dir_all(&out);
    v.chunks(3)
        .map(|c| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt())
        .fold(0.0, f64::max)
}

/// Quiet at the default limit (damped by a 5 ms relaxation, the geostatic state's residual
/// motion decays below 1e-5 m/s within 50 ms); at acoustic_courant = 0.3 the same bed rings at
/// more than 1 mm/s (measured: cm/s at 0.25, slow growth at 0.2).
#[test]
fn a_state_equation_bed_stays_at_rest_only_within_the_acoustic_limit() {
    let quiet = settle_speed("default", &[]);
    assert!(quiet < 1e-5, "bed at rest moves at {quiet} m/s");
    let ringing = settle_speed("lifted", &["solver.acoustic_courant=0.3"]);
    assert!(
        ringing > 1e-3,
        "bed beyond the limit moves at only {ringing} m/s"
    );
}
