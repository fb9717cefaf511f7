//! The measurements at the end of a run: a slit scene's discharge, stream and repose angles,
//! the heap each gated box leaves (released block), the pile on the first plate. Each writes
//! its CSV and (unless `--no-figures`) its figures, and returns its part of the summary.

use super::figures;
use super::state::RunState;
use super::{io, RunError};
use crate::law::AnyLaw;
use crate::measure::{self, MeasureError};
use crate::scene::schema::*;
use crate::scene::summary::{
    BinAngle, Discharge, FlankFit, Heap, Pile, PlateBalance, ReposeAngles, Stream,
};
use crate::sph::Solver;
use nalgebra::Vector3;
use std::path::Path;

/// IPs slower than this factor times sqrt(g h0) count as at rest for the free surface of a
/// heap (0.2: 0.044 m/s at h0 = 5 mm, 0.026 m/s at 1.67 mm).
const REST_SPEED_FACTOR: f64 = 0.2;

/// Why a wedge hopper has no heaps beside its outlet.
const NO_FLOOR_BESIDE: &str =
    "no floor beside the outlet: the hopper's walls rise from its edges (a wedge hopper)";

/// Half the spacing of an IP of mass `m0` at density `rho`, (m0/rho)^(1/d)/2: how far its
/// material reaches above its centre at a free surface. It is h0/2 only where the IP's
/// density is its fill's (a pour's IPs carry the stream's packing in m0, not the deposit's).
fn half_extent(scene: &Scene, m0: f64, rho: f64) -> f64 {
    let v = m0 / rho;
    0.5 * if scene.domain.dimension == Dimensionality::TwoD {
        v.sqrt()
    } else {
        v.cbrt()
    }
}

/// What the end measurements need from the run.
#[derive(Clone, Copy)]
pub(super) struct MeasureCtx<'a> {
    pub out: &'a Path,
    pub scene: &'a Scene,
    pub m0: f64,
    pub h0: f64,
    pub no_figures: bool,
}

/// A slit scene's measurements.
pub(super) struct Hopper {
    pub stream: Stream,
    pub discharge: Discharge,
    /// The steady rate, kg/s, when its fit succeeded.
    pub rate_kg_per_s: Option<f64>,
    pub repose: ReposeAngles,
}

/// The discharge history (`discharge.csv`), its steady rate, the stream below the slit and
/// the repose angles of the heaps beside the slit (when a floor lies there) and in the bin
/// (final state); figures
/// `discharge.png` and `free-surface.png`.
pub(super) fn hopper(
    cx: &MeasureCtx,
    solver: &Solver<AnyLaw>,
    rs: &RunState,
    slit: &(String, f64, f64, f64, f64, f64),
    t_end: f64,
    figures: &mut Vec<String>,
) -> Result<Hopper, RunError> {
    let MeasureCtx {
        out,
        scene,
        h0,
        no_figures,
        ..
    } = *cx;
    let (sname, zf, x_min, x_max, xc, w) = slit;
    // Heaps beside the slit stand on a floor there; a wedge hopper's walls rise from its
    // outlet's edges, so what rests beside its outlet lies on the walls and has no repose
    // angle.
    let floor_beside = scene
        .geometry
        .get(sname)
        .and_then(|p| p.kind().slit())
        .is_none_or(|o| o.floor_beside);
    // Width of the falling stream against depth below the slit (final state).
    let p = solver.particles();
    let half = 0.5 * (x_max - x_min);
    let stream = Stream {
        time_s: t_end,
        band_m: 2.0 * h0,
        slices: measure::stream_width(&p.x, &p.v, *zf, *xc, half, 2.0 * h0, 0.05, 3),
        frames: rs.stream_frames.len(),
        mean_over_frames: measure::mean_stream(&rs.stream_frames),
    };
    let (discharge, hist, m_at_open) = discharge_history(out, rs)?;
    // Repose angles of the heaps in the final state.
    // The surface of the material at rest: IPs still falling or sliding (the stream, a
    // heap still being fed) are left out, so a stray IP does not define a column's top.
    // Columns one lattice spacing wide: a coarse flank keeps enough points to fit.
    let bin_w = h0;
    let v_rest = REST_SPEED_FACTOR * (9.81 * h0).sqrt();
    let resting = |k: &usize| p.v[*k].norm() < v_rest;
    let hop: Vec<(f64, f64)> = (0..p.len())
        .filter(resting)
        .filter(|&k| p.x[k].z >= *zf)
        .map(|k| (p.x[k].x, p.x[k].z))
        .collect();
    let bin: Vec<(f64, f64)> = (0..p.len())
        .filter(resting)
        .filter(|&k| p.x[k].z < *zf)
        .map(|k| (p.x[k].x, p.x[k].z))
        .collect();
    let dom_x = (scene.domain.min[0].si, scene.domain.max[0].si);
    let s_hop = measure::free_surface(&hop, *x_min, *x_max, bin_w);
    let s_bin = measure::free_surface(&bin, dom_x.0, dom_x.1, bin_w);
    let left_edge = xc - w / 2.0;
    let right_edge = xc + w / 2.0;
    let beside = |a: f64, b: f64| {
        if floor_beside {
            measure::repose_angle(&s_hop, a, b, 0.15, 0.85)
        } else {
            Err(MeasureError::Degenerate {
                what: "repose angle",
                why: NO_FLOOR_BESIDE.into(),
            })
        }
    };
    let fits: Vec<figures::NamedFit> = vec![
        ("hopper_left", beside(*x_min, left_edge), &s_hop),
        ("hopper_right", beside(right_edge, *x_max), &s_hop),
        (
            "bin_left",
            measure::repose_angle(&s_bin, dom_x.0, *xc, 0.15, 0.85),
            &s_bin,
        ),
        (
            "bin_right",
            measure::repose_angle(&s_bin, *xc, dom_x.1, 0.15, 0.85),
            &s_bin,
        ),
    ];
    let flank = |f: &Result<measure::ReposeAngle, MeasureError>| match f {
        Ok(a) => FlankFit::Fit(*a),
        Err(e) => FlankFit::Failed {
            error: e.to_string(),
        },
    };
    let hopper_flank = |f: &Result<measure::ReposeAngle, MeasureError>| {
        if floor_beside {
            flank(f)
        } else {
            FlankFit::NotMeasured {
                not_measured: NO_FLOOR_BESIDE.into(),
            }
        }
    };
    let bin_angle = match (&fits[2].1, &fits[3].1) {
        // The bin heap has two flanks: its angle is their mean, errors combined.
        (Ok(a), Ok(b)) => Some(BinAngle {
            angle_deg: 0.5 * (a.angle_deg + b.angle_deg),
            stderr_deg: 0.5 * (a.stderr_deg.powi(2) + b.stderr_deg.powi(2)).sqrt(),
        }),
        _ => None,
    };
    let repose = ReposeAngles {
        hopper_left: hopper_flank(&fits[0].1),
        hopper_right: hopper_flank(&fits[1].1),
        bin_left: flank(&fits[2].1),
        bin_right: flank(&fits[3].1),
        bin: bin_angle,
    };
    if !no_figures {
        let f = out.join("discharge.png");
        figures::discharge(&f, &hist, m_at_open)?;
        figures.push(f.display().to_string());
        let f = out.join("free-surface.png");
        figures::free_surface(&f, &s_hop, &s_bin, &fits)?;
        figures.push(f.display().to_string());
    }
    Ok(Hopper {
        stream,
        rate_kg_per_s: discharge.rate.map(|r| r.rate_kg_per_s),
        discharge,
        repose,
    })
}

/// The discharge since the gate opened: (time since opening s, discharged mass kg) samples.
type History = Vec<(f64, f64)>;

/// The discharge history (`discharge.csv`) and its steady rate, with the history since the
/// gate opened and the mass discharged at the opening.
fn discharge_history(out: &Path, rs: &RunState) -> Result<(Discharge, History, f64), RunError> {
    let csv_path = out.join("discharge.csv");
    let mut csv = String::from("time_s,discharged_kg\n");
    for (t, m) in &rs.discharge {
        csv.push_str(&format!("{t},{m}\n"));
    }
    crate::output::atomic::write_file(&csv_path, csv).map_err(io(&csv_path))?;
    let t0 = rs.t_open.unwrap_or(0.0);
    let hist: Vec<(f64, f64)> = rs
        .discharge
        .iter()
        .filter(|d| d.0 >= t0)
        .map(|&(t, m)| (t - t0, m))
        .collect();
    let m_at_open = hist.first().map(|d| d.1).unwrap_or(0.0);
    let ts: Vec<f64> = hist.iter().map(|d| d.0).collect();
    let ms: Vec<f64> = hist.iter().map(|d| d.1 - m_at_open).collect();
    let rate = measure::steady_discharge_rate(&ts, &ms, 0.2, 0.8);
    let discharge = Discharge {
        csv: csv_path.display().to_string(),
        time_origin: "gate opening".into(),
        discharged_kg: ms.last().copied().unwrap_or(0.0),
        rate: rate.as_ref().ok().copied(),
        rate_error: rate.as_ref().err().map(|e| e.to_string()),
    };
    Ok((discharge, hist, m_at_open))
}

/// A scene draining through a round orifice: the discharge history and its steady rate
/// (mass below the orifice floor or out of the domain), `discharge.png`.
pub(super) fn orifice_discharge(
    cx: &MeasureCtx,
    rs: &RunState,
    figures: &mut Vec<String>,
) -> Result<Discharge, RunError> {
    let (discharge, hist, m_at_open) = discharge_history(cx.out, rs)?;
    if !cx.no_figures {
        let f = cx.out.join("discharge.png");
        figures::discharge(&f, &hist, m_at_open)?;
        figures.push(f.display().to_string());
    }
    Ok(discharge)
}

/// A released block: the heap left on the floor of the gated box `gname` spanning
/// [`min`, `max`] (fixed-base repose test), its surface profile (`heap-NAME-profile.csv`)
/// and both flanks (fits over 20-80 % of the height each side of the crest, as
/// dem-data/heap/reduce_heap.py does for the DEM heap); figure `heap-NAME.png`.
pub(super) fn heap(
    cx: &MeasureCtx,
    solver: &Solver<AnyLaw>,
    gname: &str,
    (a, c): Corners,
    figures: &mut Vec<String>,
) -> Result<Heap, RunError> {
    let MeasureCtx {
        out,
        scene,
        m0,
        h0,
        no_figures,
    } = *cx;
    let p = solver.particles();
    let v_rest = REST_SPEED_FACTOR * (9.81 * h0).sqrt();
    let pts: Vec<(f64, f64)> = (0..p.len())
        .filter(|&k| p.v[k].norm() < v_rest && p.x[k].z >= a.z)
        .filter(|&k| p.x[k].x >= a.x && p.x[k].x <= c.x)
        .map(|k| (p.x[k].x, p.x[k].z + half_extent(scene, m0, p.rho[k])))
        .collect();
    let surf = measure::free_surface(&pts, a.x, c.x, h0);
    let csv_path = out.join(format!("heap-{gname}-profile.csv"));
    let mut csv = String::from("x_m,z_surface_m\n");
    for q in &surf {
        csv.push_str(&format!("{},{}\n", q.x, q.z - a.z));
    }
    crate::output::atomic::write_file(&csv_path, csv).map_err(io(&csv_path))?;
    let mass_on = pts.len() as f64 * m0;
    let mut h = Heap {
        profile_csv: csv_path.display().to_string(),
        surface: "top of the resting IPs: centre + half the IP's spacing (m0/rho)^(1/d)/2, above the floor".into(),
        mass_on_floor_kg: mass_on,
        rest_speed_m_per_s: v_rest,
        left: None,
        right: None,
        angle_deg: None,
        angle_stderr_deg: None,
        crest_x_m: None,
        height_m: None,
        error: None,
    };
    match measure::heap_flanks(&surf, a.x, c.x, 0.2, 0.8) {
        Ok((l, r, xc, zc)) => {
            h.left = Some(l);
            h.right = Some(r);
            h.angle_deg = Some(0.5 * (l.angle_deg + r.angle_deg));
            h.angle_stderr_deg = Some(0.5 * (l.stderr_deg.powi(2) + r.stderr_deg.powi(2)).sqrt());
            h.crest_x_m = Some(xc);
            h.height_m = Some(zc - a.z);
            if !no_figures {
                let f = out.join(format!("heap-{gname}.png"));
                figures::heap(&f, gname, &surf, a.z, &l, &r)?;
                figures.push(f.display().to_string());
            }
        }
        Err(e) => h.error = Some(e.to_string()),
    }
    Ok(h)
}

/// The pile on the plate `pname` (centre `c`, radius `rp`): what stands on it, its height and
/// base radius, the normal-stress profile and the plate's force against the weight (end state,
/// and averaged over the final stage from `rs.plate_impulse`); figure `plate-stress.png`.
pub(super) fn pile(
    cx: &MeasureCtx,
    solver: &Solver<AnyLaw>,
    rs: &RunState,
    (pname, c, rp): (String, Vector3<f64>, f64),
    figures: &mut Vec<String>,
) -> Result<Pile, RunError> {
    let MeasureCtx {
        out,
        scene,
        m0,
        h0,
        no_figures,
    } = *cx;
    let g = Vector3::from(scene.domain.gravity).norm();
    let p = solver.particles();
    let on: Vec<usize> = (0..p.len())
        .filter(|&i| {
            let x = p.x[i];
            x.z >= c.z && ((x.x - c.x).powi(2) + (x.y - c.y).powi(2)).sqrt() <= rp
        })
        .collect();
    let weight = on.len() as f64 * m0 * g;
    // Each IP on the plate as (distance from the axis, centre height, half its own spacing).
    let ips: Vec<(f64, f64, f64)> = on
        .iter()
        .map(|&i| {
            let x = p.x[i];
            (
                ((x.x - c.x).powi(2) + (x.y - c.y).powi(2)).sqrt(),
                x.z,
                half_extent(scene, m0, p.rho[i]),
            )
        })
        .collect();
    // H: the top of the highest IP above the plate (its centre plus half its own spacing);
    // R: the outer edge of the outermost IP of the bottom layer, capped at the plate.
    let top = ips.iter().map(|&(_, z, e)| z + e).fold(c.z, f64::max);
    let height = top - c.z;
    let base_r = ips
        .iter()
        .filter(|&&(_, z, _)| z < c.z + 1.5 * h0)
        .map(|&(r, _, e)| r + e)
        .fold(0.0, f64::max);
    let base_r = base_r.min(rp);
    let rho_ba = if on.is_empty() {
        0.0
    } else {
        on.iter().map(|&i| p.rho[i]).sum::<f64>() / on.len() as f64
    };
    let k = solver.boundaries().wall_index(&pname).unwrap_or(usize::MAX);
    let forces: Vec<(f64, f64)> = solver
        .wall_contacts()
        .iter()
        .filter(|wc| wc.wall as usize == k && (wc.particle as usize) < p.len())
        .map(|wc| {
            let x = p.x[wc.particle as usize];
            (
                ((x.x - c.x).powi(2) + (x.y - c.y).powi(2)).sqrt(),
                wc.normal_force,
            )
        })
        .collect();
    let prof =
        measure::plate_stress_profile(&forces, rp / 10.0, rp, weight, height, base_r, rho_ba, g);
    let mut pile = Pile {
        plate: pname,
        particles_on_plate: on.len(),
        mass_on_plate_kg: on.len() as f64 * m0,
        height_m: height,
        base_radius_m: base_r,
        mean_bulk_density_kg_per_m3: rho_ba,
        cone_volume_density_kg_per_m3: (base_r > 0.0 && height > 0.0).then(|| {
            on.len() as f64 * m0 / (std::f64::consts::PI * base_r * base_r * height / 3.0)
        }),
        flank: None,
        flank_error: None,
        profile: None,
        profile_error: None,
        profile_csv: None,
        mass_balance: None,
    };
    let radial: Vec<(f64, f64)> = ips.iter().map(|&(r, z, e)| (r, z + e)).collect();
    // The radial surface: the top of the highest IP of each bin above the plate, fitted over
    // 20-80 % of H above the plate as the DEM heaps are (a foot cut by the plate's edge does
    // not move the window), and written for overlays.
    let surface: Vec<measure::SurfacePoint> = measure::free_surface(&radial, 0.0, rp, h0)
        .into_iter()
        .map(|q| measure::SurfacePoint {
            x: q.x,
            z: q.z - c.z,
        })
        .collect();
    let csv_path = out.join(format!("pile-{}-profile.csv", pile.plate));
    let mut csv = String::from("r_m,z_surface_m\n");
    for q in &surface {
        csv.push_str(&format!("{},{}\n", q.x, q.z));
    }
    crate::output::atomic::write_file(&csv_path, csv).map_err(io(&csv_path))?;
    pile.profile_csv = Some(csv_path.display().to_string());
    match measure::repose_angle_above(&surface, 0.0, rp, 0.0, 0.2, 0.8) {
        Ok(a) => pile.flank = Some(a),
        Err(e) => pile.flank_error = Some(e.to_string()),
    }
    match prof {
        Ok(pr) => {
            // Instantaneous (end state) and averaged over the final stage: a pile that
            // still rings or creeps has sum m a != 0 at any instant, not on average.
            let (imp, span) = rs.plate_impulse;
            let mean = (span > 0.0).then(|| imp / span);
            pile.mass_balance = Some(PlateBalance {
                plate_force_n: pr.plate_force_n,
                weight_n: pr.weight_n,
                rel_error: pr.balance_rel_error,
                plate_force_mean_n: mean,
                rel_error_mean: mean.map(|m| (m - pr.weight_n) / pr.weight_n),
                mean_over_s: span,
                mean_over_stage: scene.stages.last().map(|s| s.name.clone()),
            });
            if !no_figures {
                let f = out.join("plate-stress.png");
                figures::plate_stress(&f, &pr)?;
                figures.push(f.display().to_string());
            }
            pile.profile = Some(pr);
        }
        Err(e) => pile.profile_error = Some(e.to_string()),
    }
    Ok(pile)
}

/// A box's lowest and highest corners, m.
pub(super) type Corners = (Vector3<f64>, Vector3<f64>);

/// The scene's gated boxes (released blocks): name and corners.
pub(super) fn gated_boxes(scene: &Scene) -> Vec<(&str, Corners)> {
    scene
        .geometry
        .iter()
        .filter_map(|(gname, part)| part.kind().released_block().map(|c| (gname.as_str(), c)))
        .collect()
}
