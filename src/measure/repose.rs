//! Free surface and angle of repose of a heap.

use super::{linear_fit, MeasureError};

/// One point of a free surface profile z(x).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SurfacePoint {
    /// Horizontal coordinate (bin centre), m.
    pub x: f64,
    /// Height of the highest material in the bin, m.
    pub z: f64,
}

/// Angle of repose fitted to a heap flank.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReposeAngle {
    /// Angle from the horizontal, degrees (always >= 0).
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub angle_deg: f64,
    /// One-sigma uncertainty of the angle from the slope's standard error, degrees.
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub stderr_deg: f64,
    /// Fitted slope dz/dx (signed: the flank's direction).
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub slope: f64,
    /// Horizontal window actually fitted, m.
    pub x_range: (f64, f64),
    /// Number of surface points in the fit.
    pub points: usize,
    /// R^2 of the straight-line fit (a curved flank shows as a low value).
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub r2: f64,
}

/// Free surface z(x) of a set of points (x, z): the highest point in each bin of width `bin`
/// between `x_min` and `x_max`; empty bins are left out (not interpolated).
pub fn free_surface(points: &[(f64, f64)], x_min: f64, x_max: f64, bin: f64) -> Vec<SurfacePoint> {
    let nb = (((x_max - x_min) / bin).ceil().max(1.0)) as usize;
    let mut top = vec![f64::NEG_INFINITY; nb];
    for &(x, z) in points {
        if x < x_min || x >= x_max || !x.is_finite() || !z.is_finite() {
            continue;
        }
        let b = (((x - x_min) / bin) as usize).min(nb - 1);
        top[b] = top[b].max(z);
    }
    top.iter()
        .enumerate()
        .filter(|(_, z)| z.is_finite())
        .map(|(b, &z)| SurfacePoint {
            x: x_min + (b as f64 + 0.5) * bin,
            z,
        })
        .collect()
}

/// Angle of repose of the flank of a heap whose surface is `surface`, using the points with
/// x in `[x0, x1]`. The toe and the crest are rounded in any real heap, so only the middle
/// part of the flank's height range, `[lo, hi]` as fractions (e.g. 0.15, 0.85), is fitted.
pub fn repose_angle(
    surface: &[SurfacePoint],
    x0: f64,
    x1: f64,
    lo: f64,
    hi: f64,
) -> Result<ReposeAngle, MeasureError> {
    let inside = inside_points(surface, x0, x1)?;
    let zmin = inside.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let zmax = inside.iter().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max);
    fit_window(
        &inside,
        zmin + lo * (zmax - zmin),
        zmin + hi * (zmax - zmin),
    )
}

/// Angle of repose of a heap standing on a base at height `base` (a plate): the points with x
/// in `[x0, x1]` whose height above the base is within `[lo, hi]` of the heap's height H (the
/// highest point above the base), the DEM heaps' convention (`dem-data/heap*/`). Unlike
/// [`repose_angle`] the window does not move up with a foot that ends above the base at a
/// plate's edge.
pub fn repose_angle_above(
    surface: &[SurfacePoint],
    x0: f64,
    x1: f64,
    base: f64,
    lo: f64,
    hi: f64,
) -> Result<ReposeAngle, MeasureError> {
    let inside = inside_points(surface, x0, x1)?;
    let h = inside.iter().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max) - base;
    fit_window(&inside, base + lo * h, base + hi * h)
}

/// The surface points with x in [x0, x1]; at least three.
fn inside_points(
    surface: &[SurfacePoint],
    x0: f64,
    x1: f64,
) -> Result<Vec<&SurfacePoint>, MeasureError> {
    let inside: Vec<&SurfacePoint> = surface.iter().filter(|p| p.x >= x0 && p.x <= x1).collect();
    if inside.len() < 3 {
        return Err(MeasureError::TooFewPoints {
            what: "repose angle",
            need: 3,
            got: inside.len(),
        });
    }
    Ok(inside)
}

/// The line fit of the points with za <= z <= zb, as an angle.
fn fit_window(inside: &[&SurfacePoint], za: f64, zb: f64) -> Result<ReposeAngle, MeasureError> {
    let pts: Vec<(f64, f64)> = inside
        .iter()
        .filter(|p| p.z >= za && p.z <= zb)
        .map(|p| (p.x, p.z))
        .collect();
    let f = linear_fit(&pts)?;
    let angle = f.slope.abs().atan();
    // d(atan s)/ds = 1/(1+s^2): first-order propagation of the slope's standard error.
    let se = f.slope_stderr / (1.0 + f.slope * f.slope);
    let xr = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.0), a.1.max(p.0))
    });
    Ok(ReposeAngle {
        angle_deg: angle.to_degrees(),
        stderr_deg: se.to_degrees(),
        slope: f.slope,
        x_range: xr,
        points: pts.len(),
        r2: f.r2,
    })
}

/// Both flanks of a single heap standing on [x0, x1]: the surface is split at its crest (the
/// highest point) and each side fitted by [`repose_angle`] over `[lo, hi]` of its height range.
/// Returns (left flank, right flank, crest x, crest height z).
pub fn heap_flanks(
    surface: &[SurfacePoint],
    x0: f64,
    x1: f64,
    lo: f64,
    hi: f64,
) -> Result<(ReposeAngle, ReposeAngle, f64, f64), MeasureError> {
    let crest = surface
        .iter()
        .filter(|p| p.x >= x0 && p.x <= x1)
        .max_by(|a, b| a.z.total_cmp(&b.z))
        .copied()
        .ok_or(MeasureError::TooFewPoints {
            what: "heap crest",
            need: 1,
            got: 0,
        })?;
    let left = repose_angle(surface, x0, crest.x, lo, hi)?;
    let right = repose_angle(surface, crest.x, x1, lo, hi)?;
    Ok((left, right, crest.x, crest.z))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Particles filling a heap of known slope (29 degrees) under a noisy surface: the fitted
    /// angle must fall within 3 standard errors of the truth, and the standard error must be
    /// small (< 1 degree) for this many points.
    #[test]
    fn synthetic_heap_angle_is_recovered() {
        let truth = 29.0f64.to_radians();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut pts = Vec::new();
        for _ in 0..20000 {
            let x: f64 = rng.gen_range(0.0..0.08);
            let zs = 0.05 - x * truth.tan(); // flank falling to the right, toe at x = 0.09
            let z: f64 = rng.gen_range(0.0..1.0) * zs.max(0.0);
            pts.push((x, z + rng.gen_range(-5e-4..5e-4)));
        }
        let s = free_surface(&pts, 0.0, 0.08, 0.002);
        let a = repose_angle(&s, 0.0, 0.08, 0.15, 0.85).unwrap();
        assert!(a.slope < 0.0);
        assert!(
            (a.angle_deg - 29.0).abs() < 3.0 * a.stderr_deg.max(0.1),
            "{a:?}"
        );
        assert!(a.stderr_deg < 1.0);
    }

    /// A heap whose foot ends 6 mm above its plate (a cone cut by the plate's edge) with a
    /// rounded crest: 10 degrees from its 20 mm top down to 16.5 mm, then a 30 degree flank down
    /// to the edge. Measured from the plate, 20-80 % of H (4-16 mm) takes the 30 degree flank
    /// only and recovers it to round-off. The height-range window, moved up by the raised foot
    /// (6 + 0.2..0.8 x 14 = 8.8-17.2 mm), reaches into the crest and reads flatter. So the two
    /// conventions differ where the foot is raised; the base convention is the DEM heaps'.
    #[test]
    fn the_window_above_the_plate_ignores_a_raised_foot() {
        let t30 = 30f64.to_radians().tan();
        let t10 = 10f64.to_radians().tan();
        let xc = 0.0035 / t10; // where the crest meets the flank
        let surf: Vec<SurfacePoint> = (0..80)
            .map(|k| {
                let x = 0.0005 + 0.001 * k as f64;
                let z = if x <= xc {
                    0.020 - x * t10
                } else {
                    0.0165 - (x - xc) * t30
                };
                SurfacePoint { x, z }
            })
            .filter(|p| p.z >= 0.006)
            .collect();
        let a = repose_angle_above(&surf, 0.0, 0.1, 0.0, 0.2, 0.8).unwrap();
        assert!((a.angle_deg - 30.0).abs() < 1e-9, "{a:?}");
        let b = repose_angle(&surf, 0.0, 0.1, 0.2, 0.8).unwrap();
        assert!(b.angle_deg < 29.5, "{b:?}");
    }

    /// A symmetric triangular heap of 26 degrees on [-0.05, 0.05]: both flanks recovered to
    /// round-off (the surface points lie exactly on the lines), crest at the centre.
    #[test]
    fn heap_flanks_of_a_triangle() {
        let t = 26f64.to_radians().tan();
        let s: Vec<SurfacePoint> = (0..101)
            .map(|k| {
                let x = -0.05 + 0.001 * k as f64;
                SurfacePoint {
                    x,
                    z: (0.05 - x.abs()) * t,
                }
            })
            .collect();
        let (l, r, xc, zc) = heap_flanks(&s, -0.05, 0.05, 0.2, 0.8).unwrap();
        assert!(xc.abs() < 1e-12 && (zc - 0.05 * t).abs() < 1e-12);
        assert!((l.angle_deg - 26.0).abs() < 1e-9 && (r.angle_deg - 26.0).abs() < 1e-9);
        assert!(l.slope > 0.0 && r.slope < 0.0);
    }

    #[test]
    fn empty_window_is_an_error() {
        let s = [SurfacePoint { x: 0.0, z: 0.0 }];
        assert!(repose_angle(&s, 1.0, 2.0, 0.1, 0.9).is_err());
    }
}
