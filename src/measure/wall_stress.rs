//! Wall stress against depth (normal and shear, binned), and Janssen's silo solution to
//! compare it with.

use super::MeasureError;
use serde::{Deserialize, Serialize};

/// The load one wall puts on one IP, located by its depth below the material's surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallLoad {
    /// Depth below the surface (along gravity), m.
    pub depth: f64,
    /// Normal force of the wall on the IP, N (N/m in 2D; positive pushes into the material).
    pub normal_force: f64,
    /// Shear (friction) force of the wall on the IP along the wall's upward in-plane
    /// direction, N (N/m in 2D; positive holds the material up).
    pub shear_force: f64,
}

/// One depth bin of a wall's stress profile.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WallStressBin {
    /// Depth of the bin: the mean depth of its contacts weighted by their tributary depths,
    /// m.
    pub depth_m: f64,
    /// IP-wall contacts in the bin.
    pub count: usize,
    /// Wall depth its contacts cover (the sum of their tributary depths), m.
    pub covered_m: f64,
    /// Normal wall stress: the bin's normal force over the wall area its contacts cover, Pa.
    pub normal_pa: f64,
    /// Shear wall stress (positive holding the material up), Pa.
    pub shear_pa: f64,
}

/// Normal and shear stress on a wall against depth. Each contact carries the wall over its
/// tributary depth, half-way to its neighbours in depth (the first from the surface, depth
/// 0; the last as far below as its upper neighbour is above); the loads are summed in bins
/// of `bin` (m of depth) from the surface and each sum divided by the wall area its contacts
/// cover, `area_per_depth` (m^2 per m of depth; per metre in 2D: 1 for a vertical wall; the
/// wall's width across the depth over the sine of its inclination) times their tributary
/// depths. So a bin holding four or five IPs of a lattice reads the same stress, and for a
/// traction linear in depth the bin reads it exactly at its `depth_m`. Bins without a
/// contact are left out; loads above the surface (depth < 0) count at depth 0.
pub fn wall_stress_profile(
    loads: &[WallLoad],
    bin: f64,
    area_per_depth: f64,
) -> Result<Vec<WallStressBin>, MeasureError> {
    let what = "wall stress profile";
    if !(bin > 0.0 && bin.is_finite() && area_per_depth > 0.0 && area_per_depth.is_finite()) {
        return Err(MeasureError::Degenerate {
            what,
            why: format!("bin {bin} m, area per depth {area_per_depth} m"),
        });
    }
    if loads.is_empty() {
        return Err(MeasureError::TooFewPoints {
            what,
            need: 1,
            got: 0,
        });
    }
    let mut l: Vec<WallLoad> = loads.to_vec();
    for x in &mut l {
        x.depth = x.depth.max(0.0);
    }
    l.sort_by(|a, b| a.depth.total_cmp(&b.depth));
    let n = l.len();
    let trib = |i: usize| -> f64 {
        let up = if i == 0 {
            l[0].depth
        } else {
            0.5 * (l[i].depth - l[i - 1].depth)
        };
        let down = if i + 1 < n {
            0.5 * (l[i + 1].depth - l[i].depth)
        } else if n > 1 {
            0.5 * (l[i].depth - l[i - 1].depth)
        } else {
            l[0].depth
        };
        up + down
    };
    let nb = (l[n - 1].depth / bin).floor() as usize + 1;
    // Per bin: count, covered depth, depth moment, normal and shear force sums.
    let mut sums = vec![(0usize, 0.0, 0.0, 0.0, 0.0); nb];
    for (i, x) in l.iter().enumerate() {
        let k = ((x.depth / bin).floor() as usize).min(nb - 1);
        let t = trib(i);
        let s = &mut sums[k];
        s.0 += 1;
        s.1 += t;
        s.2 += t * x.depth;
        s.3 += x.normal_force;
        s.4 += x.shear_force;
    }
    Ok(sums
        .iter()
        .filter(|s| s.0 > 0 && s.1 > 0.0)
        .map(|&(count, cov, mom, fnrm, fsh)| WallStressBin {
            depth_m: mom / cov,
            count,
            covered_m: cov,
            normal_pa: fnrm / (cov * area_per_depth),
            shear_pa: fsh / (cov * area_per_depth),
        })
        .collect())
}

/// Janssen's wall normal stress in a plane-strain slot of width `d` (m) at depth `z` (m):
/// sigma_w = K sigma_v = rho g D / (2 mu_w) (1 - exp(-2 mu_w K z / D)), from the vertical
/// balance of a slice, D dsigma_v/dz = rho g D - 2 mu_w K sigma_v, with the wall friction
/// fully mobilised. `rho` bulk density (kg/m^3), `g` (m/s^2), `mu_w` wall friction, `k` the
/// ratio of horizontal to vertical stress.
pub fn janssen_wall_stress(z: f64, rho: f64, g: f64, d: f64, mu_w: f64, k: f64) -> f64 {
    if mu_w == 0.0 {
        return k * rho * g * z;
    }
    rho * g * d / (2.0 * mu_w) * (1.0 - (-2.0 * mu_w * k * z / d).exp())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hydrostatic column at rest against a vertical wall in 2D: the prescribed stress field
    /// sigma_xx = K rho g z, with the wall friction mobilised, tau = mu sigma_xx. Each wall IP
    /// carries the traction over its own tributary depth (half-way to its neighbours), at
    /// uneven spacings and in bins that hold different numbers of IPs: the traction is
    /// linear in z, so every bin reads K rho g at its depth to round-off, and the covered
    /// depths add up to the column's.
    #[test]
    fn a_hydrostatic_column_gives_k_rho_g_depth() {
        let (k, rho, g, mu) = (0.4, 1500.0, 9.81, 0.3);
        // Spacings between 0.6 and 1.4 mm (a fixed pattern), the first IP half a gap down.
        let gaps: Vec<f64> = (0..60)
            .map(|i| 1e-3 * (1.0 + 0.4 * ((i * 7 % 11) as f64 / 5.0 - 1.0)))
            .collect();
        let mut z = vec![0.5 * gaps[0]];
        for w in gaps.windows(2) {
            z.push(z.last().unwrap() + 0.5 * (w[0] + w[1]));
        }
        let n = z.len();
        let trib = |i: usize| {
            let up = if i == 0 {
                z[0]
            } else {
                0.5 * (z[i] - z[i - 1])
            };
            let down = if i + 1 < n {
                0.5 * (z[i + 1] - z[i])
            } else {
                0.5 * (z[i] - z[i - 1])
            };
            up + down
        };
        let loads: Vec<WallLoad> = (0..n)
            .map(|i| {
                let s = k * rho * g * z[i];
                WallLoad {
                    depth: z[i],
                    normal_force: s * trib(i),
                    shear_force: mu * s * trib(i),
                }
            })
            .collect();
        let bin = 3.7e-3;
        let prof = wall_stress_profile(&loads, bin, 1.0).unwrap();
        let counts: std::collections::BTreeSet<usize> = prof.iter().map(|b| b.count).collect();
        assert!(counts.len() > 1, "bins of different IP counts: {counts:?}");
        for b in &prof {
            let want = k * rho * g * b.depth_m;
            assert!((b.normal_pa - want).abs() < 1e-12 * want, "{b:?} vs {want}");
            assert!((b.shear_pa - mu * want).abs() < 1e-12 * want);
        }
        let covered: f64 = prof.iter().map(|b| b.covered_m).sum();
        let column = z[n - 1] + 0.5 * (z[n - 1] - z[n - 2]);
        assert!((covered - column).abs() < 1e-15 * 1e3);
        // A 3D wall 20 mm wide: the same forces over 0.02 of the area per depth.
        let p3 = wall_stress_profile(&loads, bin, 0.02).unwrap();
        assert!((p3[3].normal_pa * 0.02 - prof[3].normal_pa).abs() < 1e-9);
        assert!(wall_stress_profile(&[], bin, 1.0).is_err());
        assert!(wall_stress_profile(&loads, 0.0, 1.0).is_err());
    }

    /// Janssen's solution: hydrostatic K rho g z near the surface, saturating at
    /// rho g D / (2 mu_w) deep down, and the slice balance it comes from,
    /// dsigma_v/dz = rho g - 2 mu_w sigma_w / D, holds at every depth (central differences).
    #[test]
    fn janssen_is_hydrostatic_on_top_saturates_below_and_balances_a_slice() {
        let (rho, g, d, mu, k) = (1500.0, 9.81, 0.04, 0.4, 0.5);
        let f = |z: f64| janssen_wall_stress(z, rho, g, d, mu, k);
        let z0 = 1e-5;
        assert!((f(z0) / (k * rho * g * z0) - 1.0).abs() < 1e-3);
        let sat = rho * g * d / (2.0 * mu);
        assert!((f(100.0 * d) / sat - 1.0).abs() < 1e-12);
        for i in 1..40 {
            let z = i as f64 * 0.005;
            let h = 1e-6;
            let dsv = (f(z + h) - f(z - h)) / (2.0 * h) / k;
            let rhs = rho * g - 2.0 * mu * f(z) / d;
            assert!((dsv - rhs).abs() < 1e-5 * rho * g, "z {z}: {dsv} vs {rhs}");
        }
        assert_eq!(
            janssen_wall_stress(0.1, rho, g, d, 0.0, k),
            k * rho * g * 0.1
        );
    }
}
