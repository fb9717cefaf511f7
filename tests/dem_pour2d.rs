//! The plane-strain DEM pours of `dem-data/pour2d/` and the SPH pile measurement read the same
//! angle: `measure::repose_angle_above` (the fit `pile.flank` uses) applied to each side of a
//! DEM run's shipped profile, split at its crest, reproduces the flank angles the DEM reduction
//! (`reduce_pour2d.py`, its own code) put in `pour2d_summary.json`, with the same bins; and the
//! series' figures are the means and sample deviations of their runs. So the DEM and SPH pours
//! compared in `docs/law.md` section 13 use one convention (20-80 % of H above the plate).

mod common;

use grainsph::measure::{repose_angle_above, SurfacePoint};
use serde_json::Value;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("dem-data/pour2d/results")
}

/// The surface points of a run's shipped `profile.csv`.
fn profile(run: &str) -> Vec<SurfacePoint> {
    common::surface_profile(&root().join(format!("pour2d_{run}/profile.csv")))
}

/// Per run: each flank's Rust fit equals the reduction's angle to 1e-4 deg (the CSV's 7
/// digits move a slope by ~1e-6 relative) over the same number of bins. The crest bin is in
/// both sides' ranges so that each side's H is the heap's; it lies above 0.8 H, so neither
/// side fits it. Per series: the summary's mean and sample deviation of the per-run mean
/// angles are those of its runs (1e-9).
#[test]
fn the_sph_flank_fit_reads_the_dem_pours_as_their_reduction_does() {
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(root().join("pour2d_summary.json")).unwrap())
            .unwrap();
    let check = |runs: &[&str], series: &Value| {
        let mut means = Vec::new();
        for &run in runs {
            let r = &s["runs"][run];
            let surface = profile(run);
            // The crest is the highest bin: taken from the CSV so that it falls inside both
            // ranges exactly (the JSON's x differs from the CSV's in the last digits).
            let crest = surface
                .iter()
                .fold(&surface[0], |a, p| if p.z > a.z { p } else { a })
                .x;
            assert!(
                (crest - r["crest_x_m"].as_f64().unwrap()).abs() < 1e-9,
                "{run}"
            );
            let mut both = Vec::new();
            for (side, x0, x1) in [
                ("fit_left", f64::NEG_INFINITY, crest),
                ("fit_right", crest, f64::INFINITY),
            ] {
                let a = repose_angle_above(&surface, x0, x1, 0.0, 0.2, 0.8).unwrap();
                let want = &r[side];
                let w = want["angle_deg"].as_f64().unwrap();
                assert!(
                    (a.angle_deg - w).abs() < 1e-4,
                    "{run} {side}: {} vs {w}",
                    a.angle_deg
                );
                assert_eq!(
                    a.points as u64,
                    want["n_bins"].as_u64().unwrap(),
                    "{run} {side}"
                );
                both.push(w);
            }
            let m = 0.5 * (both[0] + both[1]);
            assert!(
                (m - r["angle_mean_deg"].as_f64().unwrap()).abs() < 1e-9,
                "{run}"
            );
            means.push(m);
        }
        let (m, sd) = common::mean_sd(&means);
        let a = &series["angle_mean_deg"];
        assert!(
            (a["mean"].as_f64().unwrap() - m).abs() < 1e-9
                && (a["std"].as_f64().unwrap() - sd).abs() < 1e-9,
            "{runs:?}: {a} against {m} +- {sd}"
        );
    };
    let full: Vec<String> = s["summary"]["production_runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    let full: Vec<&str> = full.iter().map(String::as_str).collect();
    assert_eq!(full, ["s1", "s2", "s3"]);
    check(&full, &s["summary"]);
    check(&["lr_s1", "lr_s2"], &s["summary"]["low_rate"]);
}
