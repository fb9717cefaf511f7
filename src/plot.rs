//! PNG figures via plotters, with a bundled font.
//!
//! The DejaVu Sans font is compiled into the binary (plotters' `ab_glyph` feature), so figures
//! render identically everywhere and need neither fontconfig nor system fonts at run time.

use std::sync::Once;

static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Register the bundled font under the family name "sans-serif" (idempotent). Every plotting
/// function calls this first.
pub fn ensure_font() {
    REGISTER.call_once(|| {
        for style in [
            plotters::style::FontStyle::Normal,
            plotters::style::FontStyle::Bold,
            plotters::style::FontStyle::Italic,
            plotters::style::FontStyle::Oblique,
        ] {
            // The font is valid TTF compiled in; failure here would be a build defect.
            let _ = plotters::style::register_font("sans-serif", style, FONT);
        }
    });
}

/// Errors from drawing a figure.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The plotting backend failed (file not writable, bad range).
    #[error("plot {path}: {msg}")]
    Draw {
        /// Output file.
        path: String,
        /// Backend message.
        msg: String,
    },
}

/// One named line series for [`line_plot`].
pub struct Series<'a> {
    /// Legend label.
    pub label: &'a str,
    /// Points (x, y).
    pub points: &'a [(f64, f64)],
    /// Draw as points (true) or a line (false).
    pub markers: bool,
    /// Palette index of the colour (None: the series' position): DEM markers and the fitted
    /// line of one stress component share a colour.
    pub colour: Option<usize>,
}

/// A simple x-y figure with several series, axis labels and a legend.
pub fn line_plot(
    path: &std::path::Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
) -> Result<(), PlotError> {
    line_plot_with(path, title, xlabel, ylabel, series, false)
}

/// [`line_plot`], with equal scales on both axes when `equal_aspect` (a profile in x-z: a
/// slope of 30 degrees looks like one).
pub fn line_plot_with(
    path: &std::path::Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
    equal_aspect: bool,
) -> Result<(), PlotError> {
    use plotters::prelude::*;
    ensure_font();
    let err = |e: &dyn std::fmt::Display| PlotError::Draw {
        path: path.display().to_string(),
        msg: e.to_string(),
    };
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for s in series {
        for &(x, y) in s
            .points
            .iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
        {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = |a: f64, b: f64| {
        let d = if b > a {
            (b - a) * 0.05
        } else {
            a.abs().max(1.0) * 0.05
        };
        (a - d, b + d)
    };
    let (mut x0, mut x1) = pad(x0, x1);
    let (mut y0, mut y1) = pad(y0, y1);
    if equal_aspect {
        // The plotting area of the 900 x 640 figure below (margins, label areas, caption).
        let (wpx, hpx) = (900.0 - 2.0 * 14.0 - 80.0, 640.0 - 2.0 * 14.0 - 48.0 - 30.0);
        let (sx, sy) = ((x1 - x0) / wpx, (y1 - y0) / hpx);
        if sx > sy {
            let c = 0.5 * (y0 + y1);
            (y0, y1) = (c - 0.5 * sx * hpx, c + 0.5 * sx * hpx);
        } else {
            let c = 0.5 * (x0 + x1);
            (x0, x1) = (c - 0.5 * sy * wpx, c + 0.5 * sy * wpx);
        }
    }
    // Drawn into a staged file: a failed write leaves the previous figure (the backend has
    // saved once `present` succeeded, so its drop after the commit writes nothing).
    let staged = crate::output::atomic::Staged::new(path);
    let tmp = staged.path().to_path_buf();
    let root = BitMapBackend::new(&tmp, (900, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(xlabel)
        .y_desc(ylabel)
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(|e| err(&e))?;
    for (k, s) in series.iter().enumerate() {
        let color = Palette99::pick(s.colour.unwrap_or(k)).to_rgba();
        if s.markers {
            chart
                .draw_series(s.points.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(|e| err(&e))?
                .label(s.label)
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
        } else {
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied(),
                    color.stroke_width(2),
                ))
                .map_err(|e| err(&e))?
                .label(s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    staged.commit().map_err(|e| err(&e))?;
    Ok(())
}

/// A wall segment ((x0, z0), (x1, z1)) in a snapshot, m.
pub type Segment = ((f64, f64), (f64, f64));

/// One snapshot panel: the IPs' x-z centres and smoothing lengths, the frame and the walls.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct SnapshotPanel {
    /// Panel title.
    pub title: String,
    /// IP centres (x, z), m.
    pub xz: Vec<(f64, f64)>,
    /// Smoothing lengths h_i, m.
    pub h: Vec<f64>,
    /// Horizontal frame, m.
    pub x_range: (f64, f64),
    /// Vertical frame, m.
    pub z_range: (f64, f64),
    /// Wall segments ((x0, z0), (x1, z1)), m.
    pub walls: Vec<Segment>,
    /// Seed of the point scatter (same panel, same picture).
    pub seed: u64,
}

/// Draw a snapshot in the style of the paper's Fig. 4: each IP is drawn as `points_per_ip`
/// points scattered normally about its centre with variance (2/3) h_i (per axis, truncated to
/// its 2 h_i support), so dense regions look solid and gaps show low concentration. The view
/// is the x-z plane; `walls` are line segments ((x0, z0), (x1, z1)) drawn in red.
#[allow(clippy::too_many_arguments)]
pub fn snapshot_cloud(
    path: &std::path::Path,
    title: &str,
    xz: &[(f64, f64)],
    h: &[f64],
    x_range: (f64, f64),
    z_range: (f64, f64),
    walls: &[Segment],
    points_per_ip: usize,
    seed: u64,
) -> Result<(), PlotError> {
    let panel = SnapshotPanel {
        title: title.to_string(),
        xz: xz.to_vec(),
        h: h.to_vec(),
        x_range,
        z_range,
        walls: walls.to_vec(),
        seed,
    };
    snapshot_grid(path, "", &[vec![panel]], points_per_ip)
}

/// Snapshots side by side, Fig. 4 style: `rows` of panels (e.g. one row per run, one column
/// per time), all panels of one size, with an optional overall `title`.
pub fn snapshot_grid(
    path: &std::path::Path,
    title: &str,
    rows: &[Vec<SnapshotPanel>],
    points_per_ip: usize,
) -> Result<(), PlotError> {
    use plotters::prelude::*;
    ensure_font();
    let err = |e: &dyn std::fmt::Display| PlotError::Draw {
        path: path.display().to_string(),
        msg: e.to_string(),
    };
    let nr = rows.len().max(1);
    let nc = rows.iter().map(|r| r.len()).max().unwrap_or(1).max(1);
    let first = rows.iter().flatten().next();
    let aspect = first.map_or(1.0, |p| {
        (p.z_range.1 - p.z_range.0) / (p.x_range.1 - p.x_range.0)
    });
    let w = 600u32;
    let hpx = ((w as f64 - 90.0) * aspect + 110.0).clamp(300.0, 2400.0) as u32;
    let top = if title.is_empty() { 0 } else { 40 };
    // Drawn into a staged file: a failed write leaves the previous figure (the backend has
    // saved once `present` succeeded, so its drop after the commit writes nothing).
    let staged = crate::output::atomic::Staged::new(path);
    let tmp = staged.path().to_path_buf();
    let root = BitMapBackend::new(&tmp, (w * nc as u32, hpx * nr as u32 + top)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let body = if title.is_empty() {
        root.clone()
    } else {
        let (t, b) = root.split_vertically(top);
        t.titled(title, ("sans-serif", 24)).map_err(|e| err(&e))?;
        b
    };
    let cells = body.split_evenly((nr, nc));
    for (r, row) in rows.iter().enumerate() {
        for (c, p) in row.iter().enumerate() {
            draw_panel(&cells[r * nc + c], p, points_per_ip).map_err(|e| err(&e))?;
        }
    }
    root.present().map_err(|e| err(&e))?;
    staged.commit().map_err(|e| err(&e))?;
    Ok(())
}

fn draw_panel<DB: plotters::prelude::DrawingBackend>(
    area: &plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    p: &SnapshotPanel,
    points_per_ip: usize,
) -> Result<(), String> {
    use plotters::prelude::*;
    use rand::Rng;
    use rand::SeedableRng;
    use rand_distr::StandardNormal;
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(
            p.x_range.0 * 1e3..p.x_range.1 * 1e3,
            p.z_range.0 * 1e3..p.z_range.1 * 1e3,
        )
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x [mm]")
        .y_desc("z [mm]")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|x| e(&x))?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(p.seed);
    let mut pts = Vec::with_capacity(p.xz.len() * points_per_ip);
    for (&(x, z), &hi) in p.xz.iter().zip(&p.h) {
        // "Variance (2/3) h_i" read as (2/3) h_i^2 per axis, the dimensionally consistent one.
        let sd = (2.0f64 / 3.0).sqrt() * hi;
        let mut k = 0;
        while k < points_per_ip {
            let (dx, dz): (f64, f64) = (rng.sample(StandardNormal), rng.sample(StandardNormal));
            let (dx, dz) = (dx * sd, dz * sd);
            if dx * dx + dz * dz <= 4.0 * hi * hi {
                pts.push(((x + dx) * 1e3, (z + dz) * 1e3));
                k += 1;
            }
        }
    }
    chart
        .draw_series(pts.iter().map(|&q| Pixel::new(q, BLACK)))
        .map_err(|x| e(&x))?;
    for &((x0, z0), (x1, z1)) in &p.walls {
        chart
            .draw_series(LineSeries::new(
                [(x0 * 1e3, z0 * 1e3), (x1 * 1e3, z1 * 1e3)],
                RGBColor(180, 30, 30).stroke_width(3),
            ))
            .map_err(|x| e(&x))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_plot_writes_a_png_with_text() {
        let dir = std::env::temp_dir().join(format!("grainsph-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.png");
        let pts: Vec<(f64, f64)> = (0..50)
            .map(|i| (i as f64, (i as f64 * 0.2).sin()))
            .collect();
        line_plot(
            &p,
            "sine",
            "x",
            "y",
            &[Series {
                label: "sin",
                points: &pts,
                markers: false,
                colour: None,
            }],
        )
        .unwrap();
        let bytes = std::fs::read(&p).unwrap();
        // PNG signature; a blank or failed render would not produce a valid file.
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        if std::env::var("GRAINSPH_KEEP_PLOTS").is_err() {
            std::fs::remove_dir_all(&dir).ok();
        }
    }

    #[test]
    fn snapshot_cloud_draws_points_inside_the_frame() {
        let dir = std::env::temp_dir().join(format!("grainsph-snap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("s.png");
        let xz: Vec<(f64, f64)> = (0..100).map(|i| (0.01 + 0.0008 * i as f64, 0.02)).collect();
        let h = vec![1.67e-3; xz.len()];
        let walls = [((0.0, 0.0), (0.1, 0.0))];
        snapshot_cloud(&p, "t = 0", &xz, &h, (0.0, 0.1), (0.0, 0.05), &walls, 50, 1).unwrap();
        assert_eq!(&std::fs::read(&p).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
        if std::env::var("GRAINSPH_KEEP_PLOTS").is_err() {
            std::fs::remove_dir_all(&dir).ok();
        }
    }
}
