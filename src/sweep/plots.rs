//! Figures of a sweep (Pareto front, convergence) and of the stability map, drawn with
//! plotters and the bundled font of [`crate::plot`].

use super::Row;
use crate::plot::{ensure_font, PlotError};
use plotters::prelude::*;
use std::path::Path;

fn err(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> PlotError + '_ {
    move |e| PlotError::Draw {
        path: path.display().to_string(),
        msg: e.to_string(),
    }
}

/// A labelled point set of a log-log figure.
pub struct LogSeries {
    /// Legend label.
    pub label: String,
    /// Points (x, y, point label); non-positive values are skipped.
    pub points: Vec<(f64, f64, String)>,
    /// Join the points with a line (in the given order).
    pub line: bool,
    /// Draw the points as markers.
    pub markers: bool,
}

/// A log-log scatter figure; returns false (and draws nothing) when no point is positive.
pub fn loglog(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[LogSeries],
) -> Result<bool, PlotError> {
    ensure_font();
    let e = err(path);
    let pos =
        |p: &&(f64, f64, String)| p.0 > 0.0 && p.1 > 0.0 && p.0.is_finite() && p.1.is_finite();
    let all: Vec<&(f64, f64, String)> = series
        .iter()
        .flat_map(|s| s.points.iter().filter(pos))
        .collect();
    if all.is_empty() {
        return Ok(false);
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in &all {
        x0 = x0.min(p.0);
        x1 = x1.max(p.0);
        y0 = y0.min(p.1);
        y1 = y1.max(p.1);
    }
    // Half a decade of margin, and at least one decade on each axis.
    let (x0, x1) = (x0 / 1.6, (x1 * 1.6).max(x0 * 10.0));
    let (y0, y1) = (y0 / 1.6, (y1 * 1.6).max(y0 * 10.0));
    // Drawn into a staged file: a failed write leaves the previous figure (the backend has
    // saved once `present` succeeded, so its drop after the commit writes nothing).
    let staged = crate::output::atomic::Staged::new(path);
    let tmp = staged.path().to_path_buf();
    let root = BitMapBackend::new(&tmp, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc(xlabel)
        .y_desc(ylabel)
        // Few enough ticks that their labels do not run into each other on a log axis.
        .x_labels(6)
        .y_labels(6)
        .x_label_formatter(&|v| format!("{v:.1e}"))
        .y_label_formatter(&|v| format!("{v:.1e}"))
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|x| e(&x))?;
    for (k, s) in series.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        let pts: Vec<(f64, f64, String)> = s.points.iter().filter(|p| pos(p)).cloned().collect();
        if s.line && pts.len() > 1 {
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|p| (p.0, p.1)),
                    color.stroke_width(1),
                ))
                .map_err(|x| e(&x))?;
        }
        if s.markers {
            chart
                .draw_series(
                    pts.iter()
                        .map(|p| Circle::new((p.0, p.1), 4, color.filled())),
                )
                .map_err(|x| e(&x))?
                .label(s.label.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
        } else {
            // A line-only series: an empty marker series carries its legend entry.
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(|x| e(&x))?
                .label(s.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
    }
    // Point labels placed so that none overlaps another label or a marker, nor leaves the
    // plotting area (`place_labels`).
    let font = ("sans-serif", 11).into_font();
    let (ax, ay) = chart.plotting_area().get_pixel_range();
    let marks: Vec<(i32, i32)> = all
        .iter()
        .map(|p| chart.backend_coord(&(p.0, p.1)))
        .collect();
    let mut texts: Vec<(String, Label)> = Vec::new();
    for s in series {
        for p in s.points.iter().filter(pos).filter(|p| !p.2.is_empty()) {
            let at = chart.backend_coord(&(p.0, p.1));
            let size = root
                .estimate_text_size(&p.2, &TextStyle::from(font.clone()))
                .map(|(w, h)| (w as i32, h as i32))
                .unwrap_or((6 * p.2.len() as i32, 12));
            texts.push((p.2.clone(), (at, size)));
        }
    }
    let wanted: Vec<Label> = texts.iter().map(|t| t.1).collect();
    let spots = place_labels(&marks, &wanted, (ax.start, ax.end, ay.start, ay.end));
    for ((text, _), at) in texts.iter().zip(spots) {
        root.draw(&Text::new(text.clone(), at, font.clone()))
            .map_err(|x| e(&x))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))?;
    staged.commit().map_err(|x| e(&x))?;
    Ok(true)
}

/// A point label to place: its point (x, y) and its size (w, h), pixels.
pub(crate) type Label = ((i32, i32), (i32, i32));

/// Top-left corners for point labels (each `((x, y) of its point, (w, h))`, pixels): greedy in
/// order, each at the first of eight spots around its point that overlaps no marker (a 10 px
/// box at each of `marks`), no label placed before it, and stays inside `area`
/// (x0, x1, y0, y1); the least-overlapping spot inside when none is free.
pub(crate) fn place_labels(
    marks: &[(i32, i32)],
    labels: &[Label],
    area: (i32, i32, i32, i32),
) -> Vec<(i32, i32)> {
    let mut boxes: Vec<[i32; 4]> = marks
        .iter()
        .map(|&(x, y)| [x - 5, y - 5, x + 5, y + 5])
        .collect();
    let overlap = |a: &[i32; 4], b: &[i32; 4]| {
        ((a[2].min(b[2]) - a[0].max(b[0])).max(0) * (a[3].min(b[3]) - a[1].max(b[1])).max(0)) as i64
    };
    let mut out = Vec::with_capacity(labels.len());
    for &((px, py), (w, h)) in labels {
        let spots = [
            (px + 7, py - h / 2),
            (px - 7 - w, py - h / 2),
            (px - w / 2, py - 7 - h),
            (px - w / 2, py + 7),
            (px + 7, py - 7 - h),
            (px + 7, py + 7),
            (px - 7 - w, py - 7 - h),
            (px - 7 - w, py + 7),
        ];
        let cost = |&(x, y): &(i32, i32)| -> i64 {
            let b = [x, y, x + w, y + h];
            let outside = (b[0] < area.0 || b[2] > area.1 || b[1] < area.2 || b[3] > area.3) as i64;
            outside * 1_000_000 + boxes.iter().map(|o| overlap(&b, o)).sum::<i64>()
        };
        let best = spots
            .iter()
            .min_by_key(|sp| cost(sp))
            .copied()
            .unwrap_or((px, py));
        boxes.push([best.0, best.1, best.0 + w, best.1 + h]);
        out.push(best);
    }
    out
}

fn integrator(r: &Row) -> String {
    r.variant
        .values
        .iter()
        .find(|(k, _)| k == "solver.integrator")
        .map(|(_, v)| v.trim_matches('"').to_string())
        .unwrap_or_else(|| "scene integrator".into())
}

/// Pareto figure: primary error against the machine-independent cost (particle force
/// evaluations, which count RK4's four per step), one colour per integrator, the non-dominated front joined by a line. False when nothing to draw.
pub fn pareto(path: &Path, rows: &[Row]) -> Result<bool, PlotError> {
    let pts: Vec<(f64, f64, String, String)> = rows
        .iter()
        .filter(|r| !r.finest)
        .filter_map(|r| {
            let m = r.metrics.as_ref()?;
            // Law evaluations count RK4's four force evaluations per step; summaries
            // without them fall back to particle-steps.
            let cost = if m.particle_evals > 0.0 {
                m.particle_evals
            } else {
                m.particle_steps
            };
            // The integrator is the colour: the label names the other values.
            let label = r
                .variant
                .name
                .split('_')
                .filter(|seg| !seg.starts_with("integrator-"))
                .collect::<Vec<_>>()
                .join(" ");
            Some((cost, r.errors.primary?, label, integrator(r)))
        })
        .collect();
    let name = rows
        .iter()
        .find_map(|r| r.errors.primary_name.clone())
        .unwrap_or_else(|| "error".into());
    let mut groups: Vec<String> = pts.iter().map(|p| p.3.clone()).collect();
    groups.sort();
    groups.dedup();
    let mut series: Vec<LogSeries> = groups
        .iter()
        .map(|g| LogSeries {
            label: g.clone(),
            points: pts
                .iter()
                .filter(|p| &p.3 == g)
                .map(|p| (p.0, p.1, p.2.clone()))
                .collect(),
            line: false,
            markers: true,
        })
        .collect();
    // Front: sorted by cost, keep each point with a lower error than all cheaper ones.
    let mut by_cost: Vec<&(f64, f64, String, String)> =
        pts.iter().filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
    by_cost.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best = f64::INFINITY;
    let front: Vec<(f64, f64, String)> = by_cost
        .into_iter()
        .filter(|p| {
            let keep = p.1 < best;
            best = best.min(p.1);
            keep
        })
        .map(|p| (p.0, p.1, String::new()))
        .collect();
    series.push(LogSeries {
        label: "Pareto front".into(),
        points: front,
        line: true,
        markers: false,
    });
    loglog(
        path,
        &format!("error against cost ({name} vs the finest variant)"),
        "cost: particle force evaluations",
        &name,
        &series,
    )
}

/// Convergence figure: primary error against h0, one series per combination of the other
/// varied keys (excluding the resolution key). False when nothing to draw.
pub fn convergence(path: &Path, rows: &[Row], keys: &[String]) -> Result<bool, PlotError> {
    let group = |r: &Row| {
        r.variant
            .values
            .iter()
            .filter(|(k, _)| k != "resolution.h0" && k != "resolution.ip_count")
            .filter(|(k, _)| keys.contains(k))
            .map(|(k, v)| format!("{}={v}", k.rsplit('.').next().unwrap_or(k)))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let mut gs: Vec<String> = rows.iter().map(group).collect();
    gs.sort();
    gs.dedup();
    let series: Vec<LogSeries> = gs
        .iter()
        .map(|g| {
            let mut points: Vec<(f64, f64, String)> = rows
                .iter()
                .filter(|r| &group(r) == g && !r.finest)
                .filter_map(|r| Some((r.metrics.as_ref()?.h0_m, r.errors.primary?, String::new())))
                .collect();
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            LogSeries {
                label: if g.is_empty() {
                    "all".into()
                } else {
                    g.clone()
                },
                points,
                line: true,
                markers: true,
            }
        })
        .collect();
    loglog(
        path,
        "error against the finest variant by resolution",
        "h0 (m)",
        "primary error",
        &series,
    )
}

/// A stability-map cell for [`grid`].
pub struct Cell {
    /// Row (study) name.
    pub row: String,
    /// Column label (the parameter value).
    pub col: String,
    /// Outcome: `ok`, `unbounded`, `unstable`, `refused`, `error`.
    pub outcome: String,
    /// A short annotation (a measured error or the failing quantity).
    pub note: String,
}

fn outcome_colour(o: &str) -> RGBColor {
    match o {
        "ok" => RGBColor(120, 200, 120),
        "unbounded" => RGBColor(245, 190, 80),
        "unstable" => RGBColor(220, 90, 80),
        "refused" => RGBColor(160, 160, 200),
        _ => RGBColor(170, 170, 170),
    }
}

/// The stability map: rows of cells coloured by outcome with their labels and notes.
pub fn grid(path: &Path, title: &str, cells: &[Cell]) -> Result<(), PlotError> {
    ensure_font();
    let e = err(path);
    let mut rows: Vec<&str> = vec![];
    for c in cells {
        if !rows.contains(&c.row.as_str()) {
            rows.push(&c.row);
        }
    }
    let ncol = rows
        .iter()
        .map(|r| cells.iter().filter(|c| c.row == *r).count())
        .max()
        .unwrap_or(1)
        .max(1);
    let (cw, ch, left, top) = (150i32, 70i32, 170i32, 60i32);
    let w = (left + cw * ncol as i32 + 20) as u32;
    let h = (top + ch * rows.len() as i32 + 70) as u32;
    // Drawn into a staged file: a failed write leaves the previous figure (the backend has
    // saved once `present` succeeded, so its drop after the commit writes nothing).
    let staged = crate::output::atomic::Staged::new(path);
    let tmp = staged.path().to_path_buf();
    let root = BitMapBackend::new(&tmp, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let font = |s: i32| ("sans-serif", s).into_font();
    root.draw(&Text::new(title.to_string(), (10, 15), font(20)))
        .map_err(|x| e(&x))?;
    for (ri, r) in rows.iter().enumerate() {
        let y = top + ch * ri as i32;
        root.draw(&Text::new(r.to_string(), (8, y + ch / 2 - 8), font(15)))
            .map_err(|x| e(&x))?;
        for (ci, c) in cells.iter().filter(|c| c.row == *r).enumerate() {
            let x = left + cw * ci as i32;
            root.draw(&Rectangle::new(
                [(x + 2, y + 2), (x + cw - 2, y + ch - 2)],
                outcome_colour(&c.outcome).filled(),
            ))
            .map_err(|x| e(&x))?;
            root.draw(&Text::new(c.col.clone(), (x + 8, y + 8), font(14)))
                .map_err(|x| e(&x))?;
            root.draw(&Text::new(c.outcome.clone(), (x + 8, y + 28), font(13)))
                .map_err(|x| e(&x))?;
            let note: String = c.note.chars().take(22).collect();
            root.draw(&Text::new(note, (x + 8, y + 46), font(11)))
                .map_err(|x| e(&x))?;
        }
    }
    let ly = top + ch * rows.len() as i32 + 20;
    for (k, o) in ["ok", "unbounded", "unstable", "refused", "error"]
        .iter()
        .enumerate()
    {
        let x = 10 + 150 * k as i32;
        root.draw(&Rectangle::new(
            [(x, ly), (x + 20, ly + 20)],
            outcome_colour(o).filled(),
        ))
        .map_err(|x| e(&x))?;
        root.draw(&Text::new(o.to_string(), (x + 26, ly + 2), font(14)))
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    staged.commit().map_err(|x| e(&x))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{place_labels, Label};

    fn boxes_of(labels: &[Label], at: &[(i32, i32)]) -> Vec<[i32; 4]> {
        labels
            .iter()
            .zip(at)
            .map(|(&(_, (w, h)), &(x, y))| [x, y, x + w, y + h])
            .collect()
    }

    fn overlaps(a: &[i32; 4], b: &[i32; 4]) -> bool {
        a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3]
    }

    /// Twelve points in a tight column (8 px apart, labels 120 x 12 px as the sweep's variant
    /// names, so side-by-side labels must alternate sides), one point at the right edge and
    /// one at the top: every label is inside the plotting area, on no marker and on no other
    /// label.
    #[test]
    fn crowded_labels_neither_overlap_nor_leave_the_area() {
        let area = (100, 900, 50, 600);
        let mut marks: Vec<(i32, i32)> = (0..12).map(|k| (400, 200 + 8 * k)).collect();
        marks.push((898, 300));
        marks.push((500, 52));
        let labels: Vec<Label> = marks.iter().map(|&m| (m, (120, 12))).collect();
        let at = place_labels(&marks, &labels, area);
        let b = boxes_of(&labels, &at);
        for (i, x) in b.iter().enumerate() {
            assert!(
                x[0] >= area.0 && x[2] <= area.1 && x[1] >= area.2 && x[3] <= area.3,
                "label {i} at {x:?} leaves the area"
            );
            for &(mx, my) in &marks {
                assert!(
                    !overlaps(x, &[mx - 5, my - 5, mx + 5, my + 5]),
                    "label {i} on a marker"
                );
            }
            for (j, y) in b.iter().enumerate().skip(i + 1) {
                assert!(!overlaps(x, y), "labels {i} and {j} overlap: {x:?} {y:?}");
            }
        }
    }
}
