//! The 3D DEM heaps of `dem-data/heap3d/` and the SPH pile measurement read the same angle:
//! `measure::repose_angle_above` (the fit `pile.flank` uses) applied to each DEM run's
//! shipped radial profile reproduces the angle the DEM reduction (`reduce_heap3d.py`, its own
//! code) put in `heap3d_summary.json`, and the two series' summaries are the means of their
//! runs. So the SPH and DEM heap angles compared in `docs/law.md` section 13 are one
//! convention (20-80 % of H above the plate).

mod common;

use grainsph::measure::{repose_angle_above, SurfacePoint};
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("dem-data/heap3d/results")
}

/// The surface points of a run's shipped `profile.csv`.
fn profile(run: &str) -> Vec<SurfacePoint> {
    common::surface_profile(&root().join(format!("heap3d_{run}/profile.csv")))
}

/// Per run: the Rust fit on the shipped profile equals the DEM reduction's angle to 1e-4 deg
/// (the CSV's 7 digits move the slope by ~1e-6 relative) and uses the same number of annuli;
/// per series: the summary's mean and sample standard deviation are those of its runs (1e-9).
#[test]
fn the_sph_flank_fit_reads_the_dem_heaps_as_their_reduction_does() {
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root().join("heap3d_summary.json")).unwrap())
            .unwrap();
    for (key, runs) in [
        ("summary", ["s1", "s2", "s3"]),
        ("summary_d40", ["d40_s1", "d40_s2", "d40_s3"]),
    ] {
        let mut angles = Vec::new();
        for run in runs {
            let want = &s["runs"][run]["fit"];
            let a = repose_angle_above(&profile(run), 0.0, f64::INFINITY, 0.0, 0.2, 0.8).unwrap();
            let w = want["angle_deg"].as_f64().unwrap();
            assert!(
                (a.angle_deg - w).abs() < 1e-4,
                "{run}: {} vs {w}",
                a.angle_deg
            );
            assert_eq!(a.points as u64, want["n_annuli"].as_u64().unwrap(), "{run}");
            angles.push(w);
        }
        let (mean, sd) = common::mean_sd(&angles);
        let m = s[key]["angle_of_repose_deg_mean_over_seeds"]
            .as_f64()
            .unwrap();
        let d = s[key]["angle_of_repose_deg_std_over_seeds"]
            .as_f64()
            .unwrap();
        assert!(
            (m - mean).abs() < 1e-9 && (d - sd).abs() < 1e-9,
            "{key}: {m} {d}"
        );
    }
}
