//! The declared wall-stress measurements (`[[measure]]` `kind = "wall_stress"`) on the end
//! state: the profile (`measure::wall_stress_profile`) from the wall's contacts, Janssen's
//! solution beside it, `wall-stress-NAME.csv` and `wall-stress-NAME.png`.

use super::measure::MeasureCtx;
use super::{io, RunError};
use crate::law::AnyLaw;
use crate::measure::{self, WallLoad};
use crate::plot::{self, Series};
use crate::scene::parts::wall_frame;
use crate::scene::schema::WallStressSpec;
use crate::scene::summary::{JanssenComparison, WallStress};
use crate::sph::Solver;
use nalgebra::Vector3;

/// Columns of `wall-stress-NAME.csv` (the last two empty without `janssen`).
const CSV_HEADER: &str = "depth_m,count,covered_m,normal_pa,shear_pa,janssen_pa,hydrostatic_pa\n";

/// The measurement `spec` on the solver's end state (its wall contacts must index the
/// current particle order: after `Solver::refresh`).
pub(super) fn wall_stress(
    cx: &MeasureCtx,
    solver: &Solver<AnyLaw>,
    spec: &WallStressSpec,
    figures: &mut Vec<String>,
) -> Result<WallStress, RunError> {
    let MeasureCtx {
        out,
        scene,
        h0,
        no_figures,
        ..
    } = *cx;
    let unsupported = |msg: String| RunError::Unsupported {
        key: format!("measure.{}.wall", spec.name),
        msg,
    };
    let frame = wall_frame(scene, &spec.wall).map_err(unsupported)?;
    let k = solver
        .boundaries()
        .wall_index(&spec.wall)
        .ok_or_else(|| unsupported(format!("no wall named '{}' was built", spec.wall)))?;
    let g = Vector3::from(scene.domain.gravity);
    let gh = g / g.norm();
    let p = solver.particles();
    let contacts: Vec<_> = solver
        .wall_contacts()
        .iter()
        .filter(|c| c.wall as usize == k && (c.particle as usize) < p.len())
        .collect();
    // Depth origin: the highest IP touching the wall, plus half a spacing (its own extent).
    let height = |x: &Vector3<f64>| -x.dot(&gh);
    let top = contacts
        .iter()
        .map(|c| height(&p.x[c.particle as usize]))
        .fold(f64::NEG_INFINITY, f64::max);
    let surface = top + 0.5 * h0;
    let loads: Vec<WallLoad> = contacts
        .iter()
        .map(|c| WallLoad {
            depth: surface - height(&p.x[c.particle as usize]),
            normal_force: c.normal_force,
            shear_force: c.friction.dot(&frame.up),
        })
        .collect();
    let bin = spec.bin.map_or(2.0 * h0, |b| b.si);
    let csv_path = out.join(format!("wall-stress-{}.csv", spec.name));
    let mut ws = WallStress {
        wall: spec.wall.clone(),
        csv: csv_path.display().to_string(),
        surface_m: surface,
        bin_m: bin,
        area_per_depth_m: frame.area_per_depth,
        bins: vec![],
        normal_force_n: loads.iter().map(|l| l.normal_force).sum(),
        shear_force_n: loads.iter().map(|l| l.shear_force).sum(),
        janssen: None,
        error: None,
    };
    let bins = match measure::wall_stress_profile(&loads, bin, frame.area_per_depth) {
        Ok(b) => b,
        Err(e) => {
            // The CSV exists either way: its header alone when there is no profile.
            crate::output::atomic::write_file(&csv_path, CSV_HEADER).map_err(io(&csv_path))?;
            ws.error = Some(e.to_string());
            return Ok(ws);
        }
    };
    if spec.janssen {
        let d = frame
            .facing_distance
            .ok_or_else(|| unsupported("no facing wall: Janssen's slot width is unknown".into()))?;
        match janssen(
            solver,
            &frame.wall.normal,
            gh,
            g.norm(),
            surface,
            d,
            frame.wall.friction,
            &bins,
        ) {
            Ok(c) => ws.janssen = Some(c),
            Err(e) => ws.error = Some(e),
        }
    }
    let mut csv =
        String::from("depth_m,count,covered_m,normal_pa,shear_pa,janssen_pa,hydrostatic_pa\n");
    for (i, b) in bins.iter().enumerate() {
        let (jp, hp) = match &ws.janssen {
            Some(j) => (j.janssen_pa[i].to_string(), j.hydrostatic_pa[i].to_string()),
            None => (String::new(), String::new()),
        };
        csv.push_str(&format!(
            "{},{},{},{},{},{jp},{hp}\n",
            b.depth_m, b.count, b.covered_m, b.normal_pa, b.shear_pa
        ));
    }
    crate::output::atomic::write_file(&csv_path, csv).map_err(io(&csv_path))?;
    ws.bins = bins;
    if !no_figures {
        let f = out.join(format!("wall-stress-{}.png", spec.name));
        figure(&f, &ws)?;
        figures.push(f.display().to_string());
    }
    Ok(ws)
}

/// Janssen's solution for the profile `bins` of a wall of normal `n` and friction `mu_w`
/// facing another at distance `d`: K and rho from the IPs at depths in [D/2, H - D/2] below
/// `surface` (H the deepest IP), compared over the bins whose depths lie there; `Err` when
/// those IPs carry no vertical stress (K undefined).
#[allow(clippy::too_many_arguments)] // the wall's geometry and the profile, all plain values
fn janssen(
    solver: &Solver<AnyLaw>,
    n: &Vector3<f64>,
    gh: Vector3<f64>,
    g: f64,
    surface: f64,
    d: f64,
    mu_w: f64,
    bins: &[measure::WallStressBin],
) -> Result<JanssenComparison, String> {
    let p = solver.particles();
    let sigma = solver.stress();
    let depth = |x: &Vector3<f64>| surface + x.dot(&gh);
    let deepest = p.x.iter().map(depth).fold(0.0, f64::max);
    let range = [0.5 * d, deepest - 0.5 * d];
    let (mut snn, mut szz, mut rho, mut cnt) = (0.0, 0.0, 0.0, 0usize);
    for ((x, s), r) in p.x.iter().zip(sigma).zip(&p.rho) {
        let z = depth(x);
        if z >= range[0] && z <= range[1] {
            snn += (s * n).dot(n);
            szz += (s * gh).dot(&gh);
            rho += r;
            cnt += 1;
        }
    }
    let k = snn / szz;
    if !(cnt > 0 && k.is_finite() && k > 0.0) {
        return Err(format!(
            "Janssen: no stress to take K from ({cnt} IPs at depths {range:?} m, sum sigma_zz {szz} Pa)"
        ));
    }
    let rho = rho / cnt as f64;
    let janssen_pa: Vec<f64> = bins
        .iter()
        .map(|b| measure::janssen_wall_stress(b.depth_m, rho, g, d, mu_w, k))
        .collect();
    let hydrostatic_pa: Vec<f64> = bins.iter().map(|b| k * rho * g * b.depth_m).collect();
    let cmp: Vec<(f64, f64)> = bins
        .iter()
        .zip(&janssen_pa)
        .filter(|(b, _)| b.depth_m >= range[0] && b.depth_m <= range[1])
        .map(|(b, j)| (b.depth_m, b.normal_pa - j))
        .collect();
    let rms = (cmp.iter().map(|c| c.1 * c.1).sum::<f64>() / cmp.len() as f64).sqrt();
    let sat = rho * g * d / (2.0 * mu_w);
    Ok(JanssenComparison {
        width_m: d,
        mu_w,
        k,
        k_depth_range_m: range,
        rho_kg_per_m3: rho,
        g_m_per_s2: g,
        saturation_pa: sat,
        janssen_pa,
        hydrostatic_pa,
        compared_depth_m: [
            cmp.first().map_or(f64::NAN, |c| c.0),
            cmp.last().map_or(f64::NAN, |c| c.0),
        ],
        rms_deviation_pa: rms,
        max_abs_deviation_pa: cmp.iter().map(|c| c.1.abs()).fold(f64::NAN, f64::max),
        rms_deviation_rel: rms / sat,
    })
}

/// `wall-stress-NAME.png`: normal and shear wall stress against depth, with Janssen's
/// solution and the frictionless K rho g z when compared.
fn figure(path: &std::path::Path, ws: &WallStress) -> Result<(), RunError> {
    let normal: Vec<(f64, f64)> = ws.bins.iter().map(|b| (b.depth_m, b.normal_pa)).collect();
    let shear: Vec<(f64, f64)> = ws.bins.iter().map(|b| (b.depth_m, b.shear_pa)).collect();
    let mut series = vec![
        Series {
            label: "SPH normal stress",
            points: &normal,
            markers: true,
            colour: Some(0),
        },
        Series {
            label: "SPH shear stress",
            points: &shear,
            markers: true,
            colour: Some(1),
        },
    ];
    let (jan, hyd, jlabel);
    if let Some(j) = &ws.janssen {
        // Janssen's curve on a fine depth grid (the bins' values are its samples).
        let zmax = ws.bins.last().map_or(0.0, |b| b.depth_m + 0.5 * ws.bin_m);
        jan = (0..=100)
            .map(|i| {
                let z = zmax * i as f64 / 100.0;
                let s = measure::janssen_wall_stress(
                    z,
                    j.rho_kg_per_m3,
                    j.g_m_per_s2,
                    j.width_m,
                    j.mu_w,
                    j.k,
                );
                (z, s)
            })
            .collect::<Vec<_>>();
        hyd = vec![
            (0.0, 0.0),
            (zmax, j.k * j.rho_kg_per_m3 * j.g_m_per_s2 * zmax),
        ];
        jlabel = format!(
            "Janssen, K = {:.2}, mu_w = {:.2}, D = {:.0} mm",
            j.k,
            j.mu_w,
            1e3 * j.width_m
        );
        series.push(Series {
            label: &jlabel,
            points: &jan,
            markers: false,
            colour: Some(0),
        });
        series.push(Series {
            label: "no wall friction: K rho g z",
            points: &hyd,
            markers: false,
            colour: Some(2),
        });
    }
    plot::line_plot(
        path,
        &format!("stress on wall {}", ws.wall),
        "depth below the surface (m)",
        "wall stress (Pa)",
        &series,
    )?;
    Ok(())
}
