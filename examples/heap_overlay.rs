//! Overlay heap surface profiles in one figure: the DEM heaps of `dem-data/heap/` (their
//! `profile.csv`: x_m, z_surface_m, ...) against SPH runs of `examples/heap-2d.toml` (their
//! `heap-block-profile.csv`: x_m, z_surface_m), or the radial profiles of the 3D heaps of
//! `dem-data/heap3d/` (`profile.csv`: r_m, z_surface_m, ...) against `examples/heap-cylinder.toml`
//! (`pile-plate-profile.csv`: r_m, z_surface_m). The first two columns are read, in metres.
//!
//!   cargo run --release --example heap_overlay -- [--title=T] [--x=LABEL] [--fold] OUT.png LABEL=PROFILE.csv ...
//!
//! `--fold` draws a plane-strain profile against |x|, the two sides' heights at the same |x|
//! averaged (the SPH pile's profile of a plane-strain pour is already against |x|), as for the
//! poured heaps of `dem-data/pour2d/` against `examples/pile-2d-dem.toml`.
//!
//! A label starting with "DEM" is drawn as a line, every other as markers.

use grainsph::plot::{line_plot, Series};

fn read(path: &str) -> Result<Vec<(f64, f64)>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        let mut it = line.split(',');
        let mut num = |field: &str| -> Result<f64, String> {
            it.next()
                .and_then(|v| v.trim().parse::<f64>().ok())
                .ok_or_else(|| format!("{path}: line {}: field {field} is not a number", k + 1))
        };
        let (x, z) = (num("column 1 (x_m or r_m)")?, num("z_surface_m")?);
        out.push((x * 1e3, z * 1e3));
    }
    Ok(out)
}

/// The profile against |x|: heights at the same |x| (to 1 um) averaged, sorted by |x|.
fn folded(p: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut sums: std::collections::BTreeMap<i64, (f64, f64, u32)> = Default::default();
    for &(x, z) in p {
        // x is in mm here: 1 um keys.
        let e = sums
            .entry((x.abs() * 1e3).round() as i64)
            .or_insert((0.0, 0.0, 0));
        e.0 += x.abs();
        e.1 += z;
        e.2 += 1;
    }
    sums.values()
        .map(|&(x, z, n)| (x / n as f64, z / n as f64))
        .collect()
}

fn main() {
    let mut title = "released block on a 100 mm plate: heap surface, DEM and SPH".to_string();
    let mut xlabel = "x [mm]".to_string();
    let mut fold = false;
    let mut args = Vec::new();
    for a in std::env::args().skip(1) {
        if let Some(t) = a.strip_prefix("--title=") {
            title = t.to_string();
        } else if let Some(t) = a.strip_prefix("--x=") {
            xlabel = t.to_string();
        } else if a == "--fold" {
            fold = true;
        } else {
            args.push(a);
        }
    }
    if args.len() < 2 {
        eprintln!("usage: heap_overlay [--title=T] [--x=LABEL] [--fold] OUT.png LABEL=PROFILE.csv [LABEL=PROFILE.csv ...]");
        std::process::exit(1);
    }
    let mut data = Vec::new();
    for a in &args[1..] {
        let Some((label, path)) = a.split_once('=') else {
            eprintln!("'{a}': expected LABEL=PROFILE.csv");
            std::process::exit(1);
        };
        match read(path) {
            Ok(p) => data.push((label.to_string(), if fold { folded(&p) } else { p })),
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(1);
            }
        }
    }
    let series: Vec<Series> = data
        .iter()
        .map(|(l, p)| Series {
            label: l,
            points: p,
            markers: !l.starts_with("DEM"),
            colour: None,
        })
        .collect();
    if let Err(e) = line_plot(
        std::path::Path::new(&args[0]),
        &title,
        &xlabel,
        "z [mm]",
        &series,
    ) {
        eprintln!("{e}");
        std::process::exit(1);
    }
    println!("figure {}", args[0]);
}
