//! Normal stress under a pile on a circular plate, and its mass balance.

use super::MeasureError;

/// One annular bin of the plate-stress profile.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StressBin {
    /// Bin centre radius, m.
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub r: f64,
    /// Mean normal stress on the annulus, Pa (compression positive).
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub sigma: f64,
    /// r / R (R the pile base radius).
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub r_over_r: f64,
    /// sigma / (rho_ba g H).
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub sigma_norm: f64,
}

/// Plate-stress profile with the pile's geometry and mass balance.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlateProfile {
    /// Annular bins from the centre out.
    pub bins: Vec<StressBin>,
    /// Total normal force on the plate, N (area integral of the stress).
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub plate_force_n: f64,
    /// Weight of the material on the plate, N.
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub weight_n: f64,
    /// (plate force - weight) / weight: exact statics gives 0.
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub balance_rel_error: f64,
    /// Pile height H, m.
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub height_m: f64,
    /// Pile base radius R, m.
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub base_radius_m: f64,
    /// Mean bulk density of the pile rho_ba, kg/m^3.
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub mean_density: f64,
    /// Area mean of the stress over the base disc divided by rho_ba g H: 1/3 for a cone.
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub mean_stress_norm: f64,
}

/// Bin the normal forces `(r, f_n)` that the material exerts on the plate (N, at radius r from
/// the plate centre) into annuli of width `dr` out to `r_max`, and normalise by the pile's
/// height `h`, base radius `big_r` and mean bulk density `rho_ba`. `weight_n` is the weight of
/// the material on the plate, for the mass balance.
#[allow(clippy::too_many_arguments)]
pub fn plate_stress_profile(
    forces: &[(f64, f64)],
    dr: f64,
    r_max: f64,
    weight_n: f64,
    h: f64,
    big_r: f64,
    rho_ba: f64,
    g: f64,
) -> Result<PlateProfile, MeasureError> {
    if forces.is_empty() {
        return Err(MeasureError::TooFewPoints {
            what: "plate stress",
            need: 1,
            got: 0,
        });
    }
    if !(dr > 0.0 && r_max > dr && h > 0.0 && big_r > 0.0 && rho_ba > 0.0) {
        return Err(MeasureError::Degenerate {
            what: "plate stress",
            why: format!("bad geometry: dr {dr}, r_max {r_max}, H {h}, R {big_r}, rho {rho_ba}"),
        });
    }
    let nb = (r_max / dr).ceil() as usize;
    let mut sum = vec![0.0; nb];
    let mut total = 0.0;
    for &(r, f) in forces {
        total += f;
        if r < r_max {
            sum[((r / dr) as usize).min(nb - 1)] += f;
        }
    }
    let scale = rho_ba * g * h;
    let bins = sum
        .iter()
        .enumerate()
        .map(|(k, &f)| {
            let (a, b) = (k as f64 * dr, (k as f64 + 1.0) * dr);
            let area = std::f64::consts::PI * (b * b - a * a);
            let r = 0.5 * (a + b);
            StressBin {
                r,
                sigma: f / area,
                r_over_r: r / big_r,
                sigma_norm: f / area / scale,
            }
        })
        .collect();
    let base_area = std::f64::consts::PI * big_r * big_r;
    let inside: f64 = forces.iter().filter(|p| p.0 <= big_r).map(|p| p.1).sum();
    Ok(PlateProfile {
        bins,
        plate_force_n: total,
        weight_n,
        balance_rel_error: (total - weight_n) / weight_n,
        height_m: h,
        base_radius_m: big_r,
        mean_density: rho_ba,
        mean_stress_norm: inside / base_area / scale,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hydrostatic cone (sigma = rho g (H - z_surface(r))) sampled on a fine polar grid: the
    /// profile reproduces the analytic linear stress, the balance closes, and the area mean is
    /// rho g H / 3 (the exact value for a cone).
    #[test]
    fn cone_under_hydrostatics_gives_one_third() {
        let (h, big_r, rho, g) = (0.02, 0.035, 1500.0, 9.81);
        let n = 2000;
        let dr_s = big_r / n as f64;
        let mut forces = Vec::new();
        let mut weight = 0.0;
        for k in 0..n {
            let r = (k as f64 + 0.5) * dr_s;
            let sigma = rho * g * h * (1.0 - r / big_r);
            let area = 2.0 * std::f64::consts::PI * r * dr_s;
            forces.push((r, sigma * area));
            weight += sigma * area;
        }
        let p = plate_stress_profile(&forces, 0.0035, 0.035, weight, h, big_r, rho, g).unwrap();
        assert!(p.balance_rel_error.abs() < 1e-12);
        assert!(
            (p.mean_stress_norm - 1.0 / 3.0).abs() < 1e-5,
            "{}",
            p.mean_stress_norm
        );
        for b in &p.bins {
            // Exact area mean of 1 - r/R over the annulus [a, c]: 1 - 2(c^3-a^3)/(3R(c^2-a^2)).
            let (a, c) = (b.r - 0.00175, b.r + 0.00175);
            let exact = 1.0 - 2.0 * (c.powi(3) - a.powi(3)) / (3.0 * big_r * (c * c - a * a));
            // The sampling grid (2000 rings) resolves each bin to ~1e-6 relative.
            assert!((b.sigma_norm - exact).abs() < 1e-5, "{b:?} vs {exact}");
        }
    }
}
