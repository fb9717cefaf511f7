//! Ordinary least-squares straight line with standard errors.

use super::MeasureError;

/// Result of fitting y = a + b x.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LineFit {
    /// Intercept a.
    pub intercept: f64,
    /// Slope b.
    pub slope: f64,
    /// Standard error of the slope (from the residual variance, n - 2 degrees of freedom).
    pub slope_stderr: f64,
    /// Standard error of the intercept.
    pub intercept_stderr: f64,
    /// Coefficient of determination.
    pub r2: f64,
    /// Number of points.
    pub n: usize,
}

/// Least-squares line through `pts` (x, y).
pub fn linear_fit(pts: &[(f64, f64)]) -> Result<LineFit, MeasureError> {
    let n = pts.len();
    if n < 3 {
        return Err(MeasureError::TooFewPoints {
            what: "line fit",
            need: 3,
            got: n,
        });
    }
    let nf = n as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / nf;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / nf;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
    if sxx <= 0.0 {
        return Err(MeasureError::Degenerate {
            what: "line fit",
            why: "all x are equal".into(),
        });
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let ssr: f64 = pts
        .iter()
        .map(|p| (p.1 - intercept - slope * p.0).powi(2))
        .sum();
    let s2 = ssr / (nf - 2.0);
    let slope_stderr = (s2 / sxx).sqrt();
    let intercept_stderr = (s2 * (1.0 / nf + mx * mx / sxx)).sqrt();
    let r2 = if syy > 0.0 { 1.0 - ssr / syy } else { 1.0 };
    Ok(LineFit {
        intercept,
        slope,
        slope_stderr,
        intercept_stderr,
        r2,
        n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_line_is_recovered_with_zero_error() {
        let pts: Vec<_> = (0..10).map(|i| (i as f64, 2.0 - 0.5 * i as f64)).collect();
        let f = linear_fit(&pts).unwrap();
        assert!((f.slope + 0.5).abs() < 1e-14 && (f.intercept - 2.0).abs() < 1e-13);
        assert!(f.slope_stderr < 1e-14 && (f.r2 - 1.0).abs() < 1e-14);
    }

    #[test]
    fn slope_stderr_matches_textbook_formula() {
        let pts = [(0.0, 1.0), (1.0, 0.0), (2.0, 3.0), (3.0, 2.0)];
        let f = linear_fit(&pts).unwrap();
        // By hand: mx = my = 1.5, sxx = 5, sxy = 3 -> slope 0.6, intercept 0.6;
        // residuals 0.4, -1.2, 1.2, -0.4 -> ssr = 3.2, s2 = ssr/(n-2) = 1.6, se = sqrt(1.6/5).
        assert!((f.slope - 0.6).abs() < 1e-14 && (f.intercept - 0.6).abs() < 1e-14);
        assert!((f.slope_stderr - (1.6f64 / 5.0).sqrt()).abs() < 1e-14);
    }

    #[test]
    fn too_few_points_is_an_error() {
        assert!(matches!(
            linear_fit(&[(0.0, 0.0), (1.0, 1.0)]),
            Err(MeasureError::TooFewPoints { .. })
        ));
    }
}
