//! Figures of a run: snapshots (and their panel data), and `compare` of several runs'
//! snapshots.

use super::{io, write_json, RunError};
use crate::law::AnyLaw;
use crate::plot::{self, Segment};
use crate::scene::schema::*;
use crate::sph::{Boundaries, Solver, WallExtent};
use std::path::{Path, PathBuf};

/// Gated walls' x-z segments for the snapshots (enabled walls with a horizontal or x normal).
fn wall_segments(b: &Boundaries) -> Vec<Segment> {
    let mut out = vec![];
    for w in b.walls.iter().filter(|w| w.enabled) {
        let p = w.point;
        let n = w.normal;
        match &w.extent {
            WallExtent::Rect { u, half_u, .. } => {
                if n.y.abs() > 0.5 {
                    continue;
                }
                let a = p - u * *half_u;
                let c = p + u * *half_u;
                out.push(((a.x, a.z), (c.x, c.z)));
            }
            WallExtent::Disc { radius } => out.push(((p.x - radius, p.z), (p.x + radius, p.z))),
            WallExtent::Infinite => {}
        }
    }
    out
}

/// The Fig. 4 style snapshot of the current state, and its panel data beside it.
pub(super) fn draw_snapshot(
    path: &Path,
    s: &Solver<AnyLaw>,
    scene: &Scene,
    h0: f64,
    t_rel: f64,
    since_gate: bool,
) -> Result<(), RunError> {
    let p = s.particles();
    let h = s.smoothing_lengths();
    let three_d = scene.domain.dimension == Dimensionality::ThreeD;
    let yc = 0.5 * (scene.domain.min[1].si + scene.domain.max[1].si);
    // In 3D a slice through the centre (|y - yc| < 1.5 h0) shows the section, as in Fig. 5.
    let keep: Vec<usize> = (0..p.len())
        .filter(|&i| !three_d || (p.x[i].y - yc).abs() < 1.5 * h0)
        .collect();
    let xz: Vec<(f64, f64)> = keep.iter().map(|&i| (p.x[i].x, p.x[i].z)).collect();
    let hh: Vec<f64> = keep.iter().map(|&i| h[i]).collect();
    let title = if since_gate {
        format!("{}: t = {:.2} s after opening", scene.name, t_rel)
    } else {
        format!("{}: t = {:.2} s", scene.name, t_rel)
    };
    let panel = plot::SnapshotPanel {
        title,
        xz,
        h: hh,
        x_range: (scene.domain.min[0].si, scene.domain.max[0].si),
        z_range: (scene.domain.min[2].si, scene.domain.max[2].si),
        walls: wall_segments(s.boundaries()),
        seed: scene.seed,
    };
    // The panel's data next to its picture: `grainsph compare` lays runs side by side.
    write_json(&path.with_extension("json"), &panel)?;
    plot::snapshot_grid(path, "", &[vec![panel]], 50)?;
    Ok(())
}

/// Lay the snapshots of several run folders side by side (one row per run, one column per
/// snapshot time, Fig. 4 style) from their `snapshot-*.json` panels; returns the figure path.
pub fn compare(dirs: &[PathBuf], out: &Path, title: &str) -> Result<PathBuf, RunError> {
    let mut rows = vec![];
    for d in dirs {
        let mut files: Vec<PathBuf> = std::fs::read_dir(d)
            .map_err(io(d))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.extension().is_some_and(|x| x == "json")
                    && p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("snapshot-"))
            })
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(RunError::Unsupported {
                key: d.display().to_string(),
                msg: "no snapshot-*.json in this folder (run the scene with figures on)".into(),
            });
        }
        let mut row = vec![];
        for f in files {
            let text = std::fs::read_to_string(&f).map_err(io(&f))?;
            let p: plot::SnapshotPanel =
                serde_json::from_str(&text).map_err(|e| RunError::Unsupported {
                    key: f.display().to_string(),
                    msg: format!("not a snapshot panel: {e}"),
                })?;
            row.push(p);
        }
        rows.push(row);
    }
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
    }
    plot::snapshot_grid(out, title, &rows, 50)?;
    Ok(out.to_path_buf())
}
