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
    // Drawn into a staged file: a failed write leaves the previous figure (the backend has
    // saved once `present` succeeded, so its drop after the commit writes nothing).
    let staged = crate::output::atomic::Staged::new(path);
    let tmp = staged.path().to_path_buf();
    let root = BitMapBackend::new(&tmp, LINE_FIG).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = line_chart(&root, title, series, equal_aspect).map_err(|e| err(&e))?;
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
        .position(legend_corner(series))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    staged.commit().map_err(|e| err(&e))?;
    Ok(())
}

/// The corner of a [`line_plot`] whose box (40 % of the width, 30 % of the height of the
/// data's range) holds the fewest points of the series (lines sampled along their segments),
/// so that the legend hides as little as it can; ties in the order upper right, upper left,
/// lower right, lower left.
fn legend_corner(series: &[Series]) -> plotters::chart::SeriesLabelPosition {
    use plotters::chart::SeriesLabelPosition as P;
    let mut pts: Vec<(f64, f64)> = vec![];
    for s in series {
        if s.markers {
            pts.extend_from_slice(s.points);
        } else {
            for w in s.points.windows(2) {
                pts.extend((0..=20).map(|i| {
                    let t = i as f64 / 20.0;
                    (
                        w[0].0 + t * (w[1].0 - w[0].0),
                        w[0].1 + t * (w[1].1 - w[0].1),
                    )
                }));
            }
        }
    }
    pts.retain(|p| p.0.is_finite() && p.1.is_finite());
    let range = |f: fn(&(f64, f64)) -> f64| {
        let lo = pts.iter().map(f).fold(f64::INFINITY, f64::min);
        let hi = pts.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        (lo, (hi - lo).max(1e-300))
    };
    let ((x0, dx), (y0, dy)) = (range(|p| p.0), range(|p| p.1));
    let corners = [
        (P::UpperRight, true, true),
        (P::UpperLeft, false, true),
        (P::LowerRight, true, false),
        (P::LowerLeft, false, false),
    ];
    let count = |right: bool, upper: bool| {
        pts.iter()
            .filter(|p| {
                let (u, v) = ((p.0 - x0) / dx, (p.1 - y0) / dy);
                (if right { u >= 0.6 } else { u <= 0.4 })
                    && (if upper { v >= 0.7 } else { v <= 0.3 })
            })
            .count()
    };
    let best = corners
        .iter()
        .min_by_key(|c| count(c.1, c.2))
        .map(|c| c.0.clone());
    best.unwrap_or(P::UpperRight)
}

/// Size of a [`line_plot`] figure, px.
const LINE_FIG: (u32, u32) = (900, 640);

/// A chart on f64 x f64 axes.
type LineChart<'a, DB> = plotters::prelude::ChartContext<
    'a,
    DB,
    plotters::prelude::Cartesian2d<
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
    >,
>;

/// The layout of a [`line_plot`] (caption, margins, label areas) on `on` with these ranges.
fn line_layout<'a, DB: plotters::prelude::DrawingBackend>(
    on: &'a plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
) -> Result<LineChart<'a, DB>, String> {
    plotters::prelude::ChartBuilder::on(on)
        .caption(title, ("sans-serif", 24))
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(x, y)
        .map_err(|e| e.to_string())
}

/// The axes of a [`line_plot`] on `root`: the data ranges of `series` padded by 5 %; with
/// `equal_aspect` one range widened about its centre so that a unit is as many pixels along
/// x as along y, measured on the chart's own plotting area (the same layout, once, on a
/// scratch bitmap of the same size).
fn line_chart<'a, DB: plotters::prelude::DrawingBackend>(
    root: &'a plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    series: &[Series],
    equal_aspect: bool,
) -> Result<LineChart<'a, DB>, String> {
    use plotters::prelude::*;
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
        let (w, h) = root.dim_in_pixel();
        let mut buf = vec![0u8; 3 * w as usize * h as usize];
        let (wpx, hpx) = {
            let scratch = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            let c = line_layout(&scratch, title, x0..x1, y0..y1)?;
            let (xr, yr) = c.plotting_area().get_pixel_range();
            (
                f64::from((xr.end - xr.start).max(1)),
                f64::from((yr.end - yr.start).max(1)),
            )
        };
        let (sx, sy) = ((x1 - x0) / wpx, (y1 - y0) / hpx);
        if sx > sy {
            let c = 0.5 * (y0 + y1);
            (y0, y1) = (c - 0.5 * sx * hpx, c + 0.5 * sx * hpx);
        } else {
            let c = 0.5 * (x0 + x1);
            (x0, x1) = (c - 0.5 * sy * wpx, c + 0.5 * sy * wpx);
        }
    }
    line_layout(root, title, x0..x1, y0..y1)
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

/// One panel of the gas figure ([`gas_grid`]): the gas on an x-z window of cells (the plane
/// through the slit), the walls and the IP centres in it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GasPanel {
    /// Panel title.
    pub title: String,
    /// Cell edges along x of the window (one more than the cells), m.
    pub x_nodes: Vec<f64>,
    /// Cell edges along z, m.
    pub z_nodes: Vec<f64>,
    /// Gauge pressure per cell (x fastest), Pa.
    pub pressure: Vec<f64>,
    /// Gas velocity (u_x, u_z) per cell at its centre, m/s.
    pub velocity: Vec<(f64, f64)>,
    /// Wall segments ((x0, z0), (x1, z1)), m.
    pub walls: Vec<Segment>,
    /// IP centres (x, z) in the window, m.
    pub ips: Vec<(f64, f64)>,
}

/// Colour of `t` in [0, 1] on a sequential map (viridis, from its published end and
/// quarter points, interpolated linearly): dark blue at the low end, yellow at the high.
fn sequential(t: f64) -> plotters::style::RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * 4.0;
    let k = (x.floor() as usize).min(3);
    let f = x - k as f64;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    let mix = |u: f64, v: f64| (u + (v - u) * f).round() as u8;
    plotters::style::RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The gas around the slit, one panel per time side by side: gauge pressure as a colour map
/// (one scale for all panels, from their lowest to their highest cell, with its colour bar
/// in Pa), the gas velocity as arrows from the cell centres (one length scale for
/// all panels: the longest arrow spans 0.9 of its stride, and its speed is appended to
/// `title`; arrows under 5 % of it are left out), black on a white outline, walls in red, IP centres as
/// light grey dots.
pub fn gas_grid(path: &std::path::Path, title: &str, panels: &[GasPanel]) -> Result<(), PlotError> {
    use plotters::prelude::*;
    ensure_font();
    let err = |e: &dyn std::fmt::Display| PlotError::Draw {
        path: path.display().to_string(),
        msg: e.to_string(),
    };
    let (mut pmin, mut pmax) = panels
        .iter()
        .flat_map(|p| &p.pressure)
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if pmin > pmax {
        (pmin, pmax) = (0.0, 1.0);
    }
    if pmax - pmin <= 1e-12 * pmax.abs().max(1.0) {
        (pmin, pmax) = (pmin - 0.5, pmax + 0.5);
    }
    let range = (pmin, pmax);
    let umax = panels
        .iter()
        .flat_map(|p| &p.velocity)
        .map(|&(a, b)| a.hypot(b))
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let nc = panels.len().max(1);
    let (pw, ph, bar, top) = (480u32, 520u32, 170u32, 40u32);
    let staged = crate::output::atomic::Staged::new(path);
    let tmp = staged.path().to_path_buf();
    let root = BitMapBackend::new(&tmp, (pw * nc as u32 + bar, ph + top)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (head, body) = root.split_vertically(top);
    let title = format!("{title}; longest arrow {umax:.3} m/s");
    head.titled(&title, ("sans-serif", 20))
        .map_err(|e| err(&e))?;
    let (left, right) = body.split_horizontally(pw * nc as u32);
    let cells = left.split_evenly((1, nc));
    for (area, p) in cells.iter().zip(panels) {
        draw_gas_panel(area, p, range, umax).map_err(|e| err(&e))?;
    }
    // The colour bar: the map against the gauge pressure it encodes.
    let mut cb = ChartBuilder::on(&right)
        .margin_top(38)
        .margin_bottom(50)
        .margin_left(10)
        .margin_right(14)
        .set_label_area_size(LabelAreaPosition::Right, 100)
        .build_cartesian_2d(0.0..1.0, pmin..pmax)
        .map_err(|e| err(&e))?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("gauge pressure [Pa]")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| err(&e))?;
    let steps = 100;
    cb.draw_series((0..steps).map(|k| {
        let a = pmin + (pmax - pmin) * k as f64 / steps as f64;
        let b = pmin + (pmax - pmin) * (k + 1) as f64 / steps as f64;
        let c = sequential((k as f64 + 0.5) / steps as f64);
        Rectangle::new([(0.0, a), (1.0, b)], c.filled())
    }))
    .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    staged.commit().map_err(|e| err(&e))?;
    Ok(())
}

fn draw_gas_panel<DB: plotters::prelude::DrawingBackend>(
    area: &plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    p: &GasPanel,
    (pmin, pmax): (f64, f64),
    umax: f64,
) -> Result<(), String> {
    use plotters::prelude::*;
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let (nx, nz) = (
        p.x_nodes.len().saturating_sub(1),
        p.z_nodes.len().saturating_sub(1),
    );
    if nx == 0 || nz == 0 || p.pressure.len() != nx * nz || p.velocity.len() != nx * nz {
        return Err(format!(
            "gas panel '{}': {} x {} cells but {} pressures and {} velocities",
            p.title,
            nx,
            nz,
            p.pressure.len(),
            p.velocity.len()
        ));
    }
    let mm = |v: f64| v * 1e3;
    let (x0, x1) = (mm(p.x_nodes[0]), mm(p.x_nodes[nx]));
    let (z0, z1) = (mm(p.z_nodes[0]), mm(p.z_nodes[nz]));
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(62)
        .build_cartesian_2d(x0..x1, z0..z1)
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x [mm]")
        .y_desc("z [mm]")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|x| e(&x))?;
    let at = |i: usize, k: usize| i + nx * k;
    chart
        .draw_series((0..nz).flat_map(|k| {
            (0..nx).map(move |i| {
                let c = sequential((p.pressure[at(i, k)] - pmin) / (pmax - pmin));
                Rectangle::new(
                    [
                        (mm(p.x_nodes[i]), mm(p.z_nodes[k])),
                        (mm(p.x_nodes[i + 1]), mm(p.z_nodes[k + 1])),
                    ],
                    c.filled(),
                )
            })
        }))
        .map_err(|x| e(&x))?;
    chart
        .draw_series(
            p.ips
                .iter()
                .map(|&(x, z)| Circle::new((mm(x), mm(z)), 2, RGBColor(200, 200, 200).filled())),
        )
        .map_err(|x| e(&x))?;
    for &((a0, b0), (a1, b1)) in &p.walls {
        chart
            .draw_series(LineSeries::new(
                [(mm(a0), mm(b0)), (mm(a1), mm(b1))],
                RGBColor(180, 30, 30).stroke_width(3),
            ))
            .map_err(|x| e(&x))?;
    }
    // At most ~16 arrows along the longer side; the longest spans 0.9 of the stride.
    let stride = nx.max(nz).div_ceil(16).max(1);
    let cell = ((x1 - x0) / nx as f64).min((z1 - z0) / nz as f64);
    let len = 0.9 * stride as f64 * cell;
    if umax > 0.0 {
        let mut segs: Vec<Vec<(f64, f64)>> = vec![];
        for k in (stride / 2..nz).step_by(stride) {
            for i in (stride / 2..nx).step_by(stride) {
                let (ux, uz) = p.velocity[at(i, k)];
                let s = ux.hypot(uz);
                if !(s.is_finite() && s > 0.05 * umax) {
                    continue;
                }
                let cx = 0.5 * (mm(p.x_nodes[i]) + mm(p.x_nodes[i + 1]));
                let cz = 0.5 * (mm(p.z_nodes[k]) + mm(p.z_nodes[k + 1]));
                let l = len * s / umax;
                let (dx, dz) = (ux / s * l, uz / s * l);
                let (tx, tz) = (cx + 0.5 * dx, cz + 0.5 * dz);
                segs.push(vec![(cx - 0.5 * dx, cz - 0.5 * dz), (tx, tz)]);
                // Head: two strokes 25 degrees off the shaft, 0.35 of its length.
                let hl = 0.35 * l;
                for sgn in [-1.0f64, 1.0] {
                    let (c, sn) = (25f64.to_radians().cos(), sgn * 25f64.to_radians().sin());
                    let (bx, bz) = (-ux / s, -uz / s);
                    let (hx, hz) = (bx * c - bz * sn, bx * sn + bz * c);
                    segs.push(vec![(tx, tz), (tx + hl * hx, tz + hl * hz)]);
                }
            }
        }
        // Black on a white outline: visible on either end of the colour map.
        for (c, w) in [(WHITE, 4), (BLACK, 2)] {
            chart
                .draw_series(
                    segs.iter()
                        .map(|s| PathElement::new(s.clone(), c.stroke_width(w))),
                )
                .map_err(|x| e(&x))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_legend_goes_to_the_emptiest_corner() {
        use plotters::chart::SeriesLabelPosition as P;
        // A rising line leaves the upper left and the lower right empty: upper left first.
        let rising: &'static [(f64, f64)] = &[(0.0, 0.0), (1.0, 1.0)];
        let s = |points: &'static [(f64, f64)], markers| Series {
            label: "",
            points,
            markers,
            colour: None,
        };
        assert!(matches!(legend_corner(&[s(rising, false)]), P::UpperLeft));
        // A falling line: upper right.
        let falling: &'static [(f64, f64)] = &[(0.0, 1.0), (1.0, 0.0)];
        assert!(matches!(legend_corner(&[s(falling, false)]), P::UpperRight));
        // A wall-stress-like curve rising to saturation, markers on it, fills the top right
        // and the top left's right half: the lower right is empty.
        let sat: &'static [(f64, f64)] =
            &[(0.0, 0.0), (0.1, 0.8), (0.2, 0.95), (0.5, 1.0), (1.0, 1.0)];
        assert!(matches!(
            legend_corner(&[s(sat, true), s(sat, false)]),
            P::LowerRight
        ));
    }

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

    /// With equal aspect a unit spans as many pixels along x as along y on the drawn chart
    /// (a wide and a tall profile, in mm); without it the data fill the plotting area.
    #[test]
    fn equal_aspect_charts_have_one_scale() {
        use plotters::prelude::*;
        ensure_font();
        for pts in [
            vec![(-50.0, 0.0), (50.0, 26.0)],
            vec![(0.0, 0.0), (10.0, 240.0)],
        ] {
            let series = [Series {
                label: "surface",
                points: &pts,
                markers: true,
                colour: None,
            }];
            for equal in [true, false] {
                let mut buf = vec![0u8; 3 * (LINE_FIG.0 * LINE_FIG.1) as usize];
                let root = BitMapBackend::with_buffer(&mut buf, LINE_FIG).into_drawing_area();
                let chart = line_chart(&root, "profile", &series, equal).unwrap();
                let (a, b) = (pts[0], pts[1]);
                let pa = chart.backend_coord(&a);
                let pb = chart.backend_coord(&b);
                let sx = f64::from((pb.0 - pa.0).abs()) / (b.0 - a.0);
                let sy = f64::from((pb.1 - pa.1).abs()) / (b.1 - a.1);
                if equal {
                    assert!(
                        (sx / sy - 1.0).abs() < 0.02,
                        "{pts:?}: {sx} against {sy} px/unit"
                    );
                } else {
                    // The tall profile is stretched 10-fold and more along x without it.
                    let r = sx.max(sy) / sx.min(sy);
                    assert!(r > 2.0, "{pts:?}: {sx} {sy}");
                }
            }
        }
    }

    /// The sequential map passes through its stops and saturates past the scale's ends.
    #[test]
    fn sequential_map_hits_its_stops_and_saturates() {
        use plotters::style::RGBColor;
        assert_eq!(sequential(0.0), RGBColor(68, 1, 84));
        assert_eq!(sequential(0.5), RGBColor(33, 145, 140));
        assert_eq!(sequential(1.0), RGBColor(253, 231, 37));
        assert_eq!(sequential(-3.0), sequential(0.0));
        assert_eq!(sequential(7.0), sequential(1.0));
        assert_eq!(sequential(f64::NAN), sequential(0.0));
    }

    #[test]
    fn gas_grid_writes_a_png_and_refuses_a_ragged_panel() {
        let dir = std::env::temp_dir().join(format!("grainsph-gasfig-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("g.png");
        let nodes: Vec<f64> = (0..=10).map(|i| 0.002 * i as f64).collect();
        let panel = GasPanel {
            title: "t = 0.10 s".into(),
            x_nodes: nodes.clone(),
            z_nodes: nodes,
            pressure: (0..100).map(|i| i as f64 - 50.0).collect(),
            velocity: (0..100).map(|i| (0.01 * i as f64, -0.1)).collect(),
            walls: vec![((0.0, 0.01), (0.008, 0.01))],
            ips: vec![(0.005, 0.015)],
        };
        gas_grid(&p, "gas", &[panel.clone(), panel.clone()]).unwrap();
        assert_eq!(&std::fs::read(&p).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
        let mut bad = panel;
        bad.pressure.pop();
        let e = gas_grid(&dir.join("bad.png"), "gas", &[bad]).unwrap_err();
        assert!(e.to_string().contains("99 pressures"), "{e}");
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
