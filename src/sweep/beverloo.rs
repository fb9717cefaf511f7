//! Beverloo's law over a sweep of a round orifice's diameter: when a varied key is
//! `geometry.NAME.diameter` of an `orifice_floor`, the successful variants' steady rates
//! against their diameters are fitted with W = C rho_b sqrt(g) (D - k d)^n at n = 5/2 and
//! with n free (`measure::beverloo_fixed`, `beverloo_free`), written into `sweep.json`
//! (`beverloo`), `sweep.md` and `beverloo.png`.

use super::{Row, SweepError, SweepOptions};
use crate::measure::{self, BeverlooFit};
use crate::plot::{self, Series};
use crate::scene::parts::Part;
use serde::Serialize;

/// The Beverloo analysis of a diameter sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Beverloo {
    /// The varied key (`geometry.NAME.diameter`).
    pub key: String,
    /// (orifice diameter m, steady rate kg/s, its standard error kg/s) per successful variant
    /// with a rate, in the sweep's order.
    pub points: Vec<(f64, f64, f64)>,
    /// Bulk density of the bed, kg/m^3: the IP mass over h0^3 (the fill's packing times
    /// the grain density).
    pub rho_b_kg_per_m3: f64,
    /// Grain diameter d, m (k = k d / d).
    pub grain_diameter_m: f64,
    /// IP spacing h0, m (k d / h0 says how much of the empty annulus the resolution sets).
    pub h0_m: f64,
    /// Gravity, m/s^2.
    pub g_m_per_s2: f64,
    /// The fit at Beverloo's n = 5/2.
    pub fixed: Option<BeverlooFit>,
    /// The fit with n free (4 rates or more).
    pub free: Option<BeverlooFit>,
    /// Why a fit is missing.
    pub errors: Vec<String>,
}

/// The Beverloo analysis of `rows`, or `None` when no varied key is an orifice floor's
/// diameter. Loads the scene once per variant (with its overrides) to read the diameter,
/// grains and gravity as the runner saw them.
pub fn analyse(opts: &SweepOptions, rows: &[Row]) -> Option<Beverloo> {
    let base = crate::scene::load(&opts.scene, &opts.set).ok()?;
    let key = opts.vary.iter().map(|(k, _)| k).find(|k| {
        let parts: Vec<&str> = k.split('.').collect();
        parts.len() == 3
            && parts[0] == "geometry"
            && parts[2] == "diameter"
            && matches!(
                base.scene.geometry.get(parts[1]),
                Some(Part::OrificeFloor(_))
            )
    })?;
    let name = key.split('.').nth(1).unwrap_or_default();
    let mut bev = Beverloo {
        key: key.clone(),
        points: vec![],
        rho_b_kg_per_m3: f64::NAN,
        grain_diameter_m: base.scene.grains.diameter.si,
        h0_m: f64::NAN,
        g_m_per_s2: nalgebra::Vector3::from(base.scene.domain.gravity).norm(),
        fixed: None,
        free: None,
        errors: vec![],
    };
    for r in rows.iter().filter(|r| r.status == "ok") {
        let Some(m) = &r.metrics else {
            bev.errors
                .push(format!("{}: no metrics: left out", r.variant.name));
            continue;
        };
        let sc = match crate::scene::load(&opts.scene, &r.variant.overrides) {
            Ok(sc) => sc,
            Err(e) => {
                bev.errors.push(format!(
                    "{}: the scene does not load ({e}): left out",
                    r.variant.name
                ));
                continue;
            }
        };
        let Some(Part::OrificeFloor(o)) = sc.scene.geometry.get(name) else {
            bev.errors.push(format!(
                "{}: geometry.{name} is not an orifice floor: left out",
                r.variant.name
            ));
            continue;
        };
        if bev.h0_m.is_finite() && (m.h0_m - bev.h0_m).abs() > 1e-12 * bev.h0_m {
            bev.errors.push(format!(
                "{}: h0 {} m differs from the other variants' {} m: left out (one fit per \
                 resolution)",
                r.variant.name, m.h0_m, bev.h0_m
            ));
            continue;
        }
        let dd = o.diameter.si;
        match (m.discharge_rate, m.discharge_rate_stderr) {
            (Some(w), _) if w > 0.0 && !flowing_at_end(&m.discharge_curve, w) => {
                bev.errors.push(format!(
                    "{}: the flow stopped before the run ended (D / h0 = {:.1}): left out",
                    r.variant.name,
                    dd / m.h0_m
                ))
            }
            (Some(w), se) if w > 0.0 => {
                bev.points.push((dd, w, se.unwrap_or(f64::NAN)));
                bev.rho_b_kg_per_m3 = m.ip_mass_kg / m.h0_m.powi(3);
                bev.h0_m = m.h0_m;
            }
            _ => bev
                .errors
                .push(format!("{}: no steady discharge rate", r.variant.name)),
        }
    }
    let pts: Vec<(f64, f64)> = bev.points.iter().map(|p| (p.0, p.1)).collect();
    let (rho, g, d) = (bev.rho_b_kg_per_m3, bev.g_m_per_s2, bev.grain_diameter_m);
    match measure::beverloo_fixed(&pts, 2.5, rho, g, d) {
        Ok(f) => bev.fixed = Some(f),
        Err(e) => bev.errors.push(format!("n = 5/2: {e}")),
    }
    match measure::beverloo_free(&pts, (1.0, 4.0), rho, g, d) {
        Ok(f) => {
            if f.exponent_at_bound {
                bev.errors.push(format!(
                    "free n: the best exponent lies at the end of the range searched, {:.2} \
                     (the rates do not bound it)",
                    f.exponent
                ));
            }
            bev.free = Some(f)
        }
        Err(e) => bev.errors.push(format!("free n: {e}")),
    }
    Some(bev)
}

/// Whether a discharge (time since opening s, discharged kg) still flows at its end: over
/// the last quarter of its time span it discharges at least half the steady rate `w`. An
/// orifice a few IP spacings wide flows for a while and then holds an arch; its rate is not
/// a steady one.
pub fn flowing_at_end(curve: &[(f64, f64)], w: f64) -> bool {
    let (Some(first), Some(last)) = (curve.first(), curve.last()) else {
        return false;
    };
    let t_q = last.0 - 0.25 * (last.0 - first.0);
    let Some(q) = curve.iter().find(|p| p.0 >= t_q) else {
        return false;
    };
    last.0 > q.0 && (last.1 - q.1) / (last.0 - q.0) >= 0.5 * w
}

/// The markdown section of `sweep.md`.
pub fn md(b: &Beverloo) -> String {
    let mut s = format!(
        "\n## Beverloo's law over `{}`\n\nW = C rho_b sqrt(g) (D - k d)^n, rho_b {:.0} kg/m^3, d {:.3} mm, h0 {:.3} mm.\n\n| D (mm) | W (kg/s) | +- |\n|---|---|---|\n",
        b.key,
        b.rho_b_kg_per_m3,
        b.grain_diameter_m * 1e3,
        b.h0_m * 1e3
    );
    for p in &b.points {
        s.push_str(&format!("| {:.2} | {:.5} | {:.5} |\n", p.0 * 1e3, p.1, p.2));
    }
    s.push_str(
        "\n| fit | n | C | k d (mm) | k | k d / h0 | rel. RMS |\n|---|---|---|---|---|---|---|\n",
    );
    for (label, f) in [("n = 5/2", &b.fixed), ("n free", &b.free)] {
        if let Some(f) = f {
            let pm = |v: f64, se: f64, scale: f64, digits: usize| {
                if se.is_finite() {
                    format!("{:.*} +- {:.*}", digits, v * scale, digits, se * scale)
                } else {
                    format!("{:.*}", digits, v * scale)
                }
            };
            s.push_str(&format!(
                "| {label} | {:.2} | {} | {} | {:.1} | {:.2} | {:.3} |\n",
                f.exponent,
                pm(f.c, f.c_stderr, 1.0, 3),
                pm(f.kd_m, f.kd_stderr_m, 1e3, 2),
                f.k,
                f.kd_m / b.h0_m,
                f.rel_rms
            ));
        }
    }
    for e in &b.errors {
        s.push_str(&format!("\n- {e}"));
    }
    s.push('\n');
    s
}

/// `beverloo.png`: W^(2/5) against D (Beverloo's straight line, crossing zero at D = k d),
/// the variants as markers, the n = 5/2 fit as a line and the line of the values usually
/// quoted for glass beads (C 0.58, k 1.4). Returns false when there is no fit.
pub fn figure(path: &std::path::Path, b: &Beverloo) -> Result<bool, SweepError> {
    let Some(f) = &b.fixed else {
        return Ok(false);
    };
    let pts: Vec<(f64, f64)> = b
        .points
        .iter()
        .map(|p| (p.0 * 1e3, p.1.powf(0.4)))
        .collect();
    let amp = (f.c * b.rho_b_kg_per_m3 * b.g_m_per_s2.sqrt()).powf(0.4);
    let dmax = b.points.iter().map(|p| p.0).fold(0.0, f64::max) * 1.1;
    let line = [(f.kd_m * 1e3, 0.0), (dmax * 1e3, amp * (dmax - f.kd_m))];
    let label = format!(
        "fit: C = {:.3}, k d = {:.2} mm (n = 5/2)",
        f.c,
        f.kd_m * 1e3
    );
    // The values usually quoted from Beverloo et al. (1961), for the sweep's grains.
    let (c_ref, k_ref) = (0.58, 1.4);
    let kd_ref = k_ref * b.grain_diameter_m;
    let amp_ref = (c_ref * b.rho_b_kg_per_m3 * b.g_m_per_s2.sqrt()).powf(0.4);
    let reference = [(kd_ref * 1e3, 0.0), (dmax * 1e3, amp_ref * (dmax - kd_ref))];
    plot::line_plot(
        path,
        "Discharge through a round orifice: Beverloo's law",
        "orifice diameter D [mm]",
        "W^(2/5) [(kg/s)^(2/5)]",
        &[
            Series {
                label: "SPH, steady rate",
                points: &pts,
                markers: true,
                colour: Some(0),
            },
            Series {
                label: &label,
                points: &line,
                markers: false,
                colour: Some(0),
            },
            Series {
                label: "Beverloo et al. 1961: C = 0.58, k = 1.4",
                points: &reference,
                markers: false,
                colour: Some(2),
            },
        ],
    )?;
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::flowing_at_end;

    #[test]
    fn an_arrested_discharge_is_told_from_a_steady_one() {
        let steady: Vec<(f64, f64)> = (0..=100)
            .map(|i| (i as f64 * 0.01, i as f64 * 1e-4))
            .collect();
        assert!(flowing_at_end(&steady, 0.01));
        // The same flow stopping at 60 % of the run.
        let arrested: Vec<(f64, f64)> = steady.iter().map(|&(t, m)| (t, m.min(0.006))).collect();
        assert!(!flowing_at_end(&arrested, 0.01));
        assert!(!flowing_at_end(&[], 0.01));
    }
}
