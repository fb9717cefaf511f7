//! Beverloo's law for the discharge rate through an orifice: W = C rho_b sqrt(g) (D - k d)^n
//! (Beverloo, Leniger & van de Velde 1961; n = 5/2 for a round orifice, 3/2 per unit length
//! of a slot).

use super::{linear_fit, MeasureError};

/// One Beverloo fit: C and k at an exponent n, with standard errors where n is held fixed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BeverlooFit {
    /// Exponent n (held fixed, or the best one found).
    pub exponent: f64,
    /// Whether n was fitted (then with one degree of freedom fewer).
    pub exponent_fitted: bool,
    /// Whether the fitted n lies at an end of the range searched (the data do not bound it).
    #[serde(default)]
    pub exponent_at_bound: bool,
    /// Discharge coefficient C (dimensionless).
    pub c: f64,
    /// Standard error of C (fixed n only; NaN otherwise).
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub c_stderr: f64,
    /// The empty annulus k d, m.
    pub kd_m: f64,
    /// Standard error of k d, m (fixed n only; NaN otherwise).
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub kd_stderr_m: f64,
    /// k = k d / d for the grain diameter d given.
    pub k: f64,
    /// Relative RMS residual of W over the points.
    pub rel_rms: f64,
    /// Number of points.
    pub n_points: usize,
}

/// Fit W = C rho_b sqrt(g) (D - k d)^n to `points` (orifice size D in m, rate W in kg/s, or
/// kg/s per metre for a slot) at the exponent `n` held fixed. Linear in W^(1/n): the line
/// a D + b gives C = a^n / (rho_b sqrt g) and k d = -b / a, their standard errors from the
/// line's by first-order propagation (cov(a, b) included). Needs 3 points.
pub fn beverloo_fixed(
    points: &[(f64, f64)],
    n: f64,
    rho_b: f64,
    g: f64,
    d: f64,
) -> Result<BeverlooFit, MeasureError> {
    check(points, rho_b, g, d)?;
    let pts: Vec<(f64, f64)> = points
        .iter()
        .map(|&(dd, w)| (dd, w.powf(1.0 / n)))
        .collect();
    let line = linear_fit(&pts)?;
    let (a, b) = (line.slope, line.intercept);
    if a <= 0.0 {
        return Err(MeasureError::Degenerate {
            what: "Beverloo fit",
            why: "the rate does not grow with the orifice size".into(),
        });
    }
    let scale = rho_b * g.sqrt();
    let c = a.powf(n) / scale;
    let kd = -b / a;
    // cov(a, b) = -mean(D) var(a) for an OLS line.
    let mx = points.iter().map(|p| p.0).sum::<f64>() / points.len() as f64;
    let (va, vb) = (line.slope_stderr.powi(2), line.intercept_stderr.powi(2));
    let cab = -mx * va;
    let c_stderr = n * a.powf(n - 1.0) / scale * line.slope_stderr;
    // k d = -b/a: d/da = b/a^2, d/db = -1/a.
    let (ga, gb) = (b / (a * a), -1.0 / a);
    let kd_stderr = (ga * ga * va + gb * gb * vb + 2.0 * ga * gb * cab)
        .max(0.0)
        .sqrt();
    Ok(BeverlooFit {
        exponent: n,
        exponent_fitted: false,
        exponent_at_bound: false,
        c,
        c_stderr,
        kd_m: kd,
        kd_stderr_m: kd_stderr,
        k: kd / d,
        rel_rms: rel_rms(points, c * scale, kd, n),
        n_points: points.len(),
    })
}

/// Fit C, k and the exponent n: n by golden-section search on [n_lo, n_hi] for the least
/// relative RMS residual of W, C and k at each n from [`beverloo_fixed`]. Needs 4 points
/// (three parameters and one degree of freedom).
pub fn beverloo_free(
    points: &[(f64, f64)],
    n_range: (f64, f64),
    rho_b: f64,
    g: f64,
    d: f64,
) -> Result<BeverlooFit, MeasureError> {
    if points.len() < 4 {
        return Err(MeasureError::TooFewPoints {
            what: "Beverloo fit with a free exponent",
            need: 4,
            got: points.len(),
        });
    }
    let cost = |n: f64| {
        beverloo_fixed(points, n, rho_b, g, d)
            .map(|f| f.rel_rms)
            .unwrap_or(f64::INFINITY)
    };
    let (mut lo, mut hi) = n_range;
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = hi - phi * (hi - lo);
    let mut x2 = lo + phi * (hi - lo);
    let (mut f1, mut f2) = (cost(x1), cost(x2));
    while hi - lo > 1e-6 {
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - phi * (hi - lo);
            f1 = cost(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + phi * (hi - lo);
            f2 = cost(x2);
        }
    }
    let n = 0.5 * (lo + hi);
    let mut f = beverloo_fixed(points, n, rho_b, g, d)?;
    f.exponent_fitted = true;
    f.exponent_at_bound = (n - n_range.0).min(n_range.1 - n) < 1e-4;
    f.c_stderr = f64::NAN;
    f.kd_stderr_m = f64::NAN;
    Ok(f)
}

/// Relative RMS of W against the law A (D - k d)^n (zero below D = k d).
fn rel_rms(points: &[(f64, f64)], amp: f64, kd: f64, n: f64) -> f64 {
    let s: f64 = points
        .iter()
        .map(|&(dd, w)| {
            let m = amp * (dd - kd).max(0.0).powf(n);
            ((m - w) / w).powi(2)
        })
        .sum();
    (s / points.len() as f64).sqrt()
}

fn check(points: &[(f64, f64)], rho_b: f64, g: f64, d: f64) -> Result<(), MeasureError> {
    let bad = |why: String| {
        Err(MeasureError::Degenerate {
            what: "Beverloo fit",
            why,
        })
    };
    if let Some(p) = points
        .iter()
        .find(|p| !(p.0 > 0.0 && p.1 > 0.0 && p.0.is_finite() && p.1.is_finite()))
    {
        return bad(format!(
            "sizes and rates must be positive and finite, got D = {} m, W = {} kg/s",
            p.0, p.1
        ));
    }
    if !(rho_b > 0.0 && g > 0.0 && d > 0.0) {
        return bad(format!(
            "needs positive rho_b, g and d, got {rho_b}, {g}, {d}"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn synthetic(c: f64, kd: f64, n: f64, rho: f64, g: f64) -> Vec<(f64, f64)> {
        [6e-3, 8e-3, 10e-3, 12e-3, 16e-3]
            .iter()
            .map(|&dd: &f64| (dd, c * rho * g.sqrt() * (dd - kd).powf(n)))
            .collect()
    }

    #[test]
    fn exact_beverloo_data_give_back_c_and_k() {
        // Beverloo's own glass-bead values: C 0.58, k 1.4 (d 0.2 mm -> k d 0.28 mm).
        let pts = synthetic(0.58, 0.28e-3, 2.5, 1500.0, 9.81);
        let f = beverloo_fixed(&pts, 2.5, 1500.0, 9.81, 0.2e-3).unwrap();
        assert!((f.c - 0.58).abs() < 1e-12, "C {}", f.c);
        assert!((f.k - 1.4).abs() < 1e-9, "k {}", f.k);
        assert!(f.rel_rms < 1e-12 && f.c_stderr < 1e-10);
    }

    #[test]
    fn a_free_exponent_finds_the_one_the_data_were_made_with() {
        for n in [1.5, 2.5, 3.0] {
            let pts = synthetic(0.6, 1.5e-3, n, 1400.0, 9.81);
            let f = beverloo_free(&pts, (1.0, 4.0), 1400.0, 9.81, 0.2e-3).unwrap();
            assert!((f.exponent - n).abs() < 1e-4, "n {} for {n}", f.exponent);
            assert!(!f.exponent_at_bound);
            assert!((f.kd_m - 1.5e-3).abs() < 1e-6 && (f.c - 0.6).abs() < 1e-3);
        }
    }

    #[test]
    fn standard_errors_cover_the_truth_under_noise() {
        // +-1 % deterministic noise: the fitted C and k d lie within 3 standard errors of the
        // values the data were made with, and the errors are not zero.
        let mut pts = synthetic(0.58, 0.5e-3, 2.5, 1500.0, 9.81);
        for (i, p) in pts.iter_mut().enumerate() {
            p.1 *= 1.0 + if i % 2 == 0 { 0.01 } else { -0.01 };
        }
        let f = beverloo_fixed(&pts, 2.5, 1500.0, 9.81, 0.2e-3).unwrap();
        assert!(f.c_stderr > 0.0 && f.kd_stderr_m > 0.0);
        assert!((f.c - 0.58).abs() < 3.0 * f.c_stderr, "{f:?}");
        assert!((f.kd_m - 0.5e-3).abs() < 3.0 * f.kd_stderr_m, "{f:?}");
    }

    #[test]
    fn an_exponent_beyond_the_range_is_flagged() {
        let pts = synthetic(0.6, 1.5e-3, 3.0, 1400.0, 9.81);
        let f = beverloo_free(&pts, (1.0, 2.5), 1400.0, 9.81, 0.2e-3).unwrap();
        assert!(
            f.exponent_at_bound && (f.exponent - 2.5).abs() < 1e-4,
            "{f:?}"
        );
    }

    #[test]
    fn bad_input_is_an_error() {
        let pts = [(6e-3, 1e-3), (8e-3, 0.0), (1e-2, 3e-3)];
        assert!(beverloo_fixed(&pts, 2.5, 1500.0, 9.81, 2e-4).is_err());
        let falling = [(6e-3, 3e-3), (8e-3, 2e-3), (1e-2, 1e-3)];
        assert!(beverloo_fixed(&falling, 2.5, 1500.0, 9.81, 2e-4).is_err());
        let three = synthetic(0.58, 0.28e-3, 2.5, 1500.0, 9.81)[..3].to_vec();
        assert!(matches!(
            beverloo_free(&three, (1.0, 4.0), 1500.0, 9.81, 2e-4),
            Err(MeasureError::TooFewPoints { .. })
        ));
    }
}
