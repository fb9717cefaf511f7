//! Observed order of convergence from a sequence of levels (pure functions, no I/O).
//!
//! Levels are given coarse to fine as (h, f): h is the step (IP spacing h0, Courant number
//! or time step), f a scalar result.
//!
//! - Three levels (Celik et al. 2008, "Procedure for estimation and reporting of uncertainty
//!   due to discretization in CFD applications", J. Fluids Eng. 130): with coarse c, medium
//!   m and fine f, r_cm = h_c/h_m, r_mf = h_m/h_f, e_cm = f_c - f_m, e_mf = f_m - f_f and
//!   s = sign(e_cm/e_mf), p solves p ln r_mf = ln|e_cm/e_mf| + ln((r_mf^p - s)/(r_cm^p - s)).
//!   For equal ratios r this is p = ln((f_c - f_m)/(f_m - f_f))/ln r. s < 0 is oscillatory
//!   convergence (reported, p then measures the decay of |e|). A negative p means the
//!   differences grow under refinement (no convergence seen).
//! - Fit against the finest: e_i = |f_i - f_finest| ~ C h_i^p, least squares in log-log over
//!   every level but the finest (needs two). It treats the finest level as exact, so it is
//!   biased low when the finest level is not well converged; it uses all levels.

/// Result of the three-level estimate.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ThreeLevel {
    /// Observed order p.
    pub p: f64,
    /// The differences e_cm and e_mf have the same sign (monotone convergence).
    pub monotone: bool,
    /// Richardson extrapolated value f_f - e_mf / (r_mf^p - 1) (None when p <= 0).
    pub extrapolated: Option<f64>,
}

/// Three-level observed order for (h, f) levels ordered coarse, medium, fine (h decreasing).
/// `None` when the levels are not strictly refined, a difference is zero or not finite, or
/// the fixed-point iteration for unequal ratios does not converge.
pub fn three_level(levels: [(f64, f64); 3]) -> Option<ThreeLevel> {
    let [(hc, fc), (hm, fm), (hf, ff)] = levels;
    if !(hc > hm && hm > hf && hf > 0.0) {
        return None;
    }
    let (r_cm, r_mf) = (hc / hm, hm / hf);
    let (e_cm, e_mf) = (fc - fm, fm - ff);
    if !(e_cm.is_finite() && e_mf.is_finite()) || e_cm == 0.0 || e_mf == 0.0 {
        return None;
    }
    let ratio = (e_cm / e_mf).abs();
    let s = (e_cm / e_mf).signum();
    let mut p = ratio.ln() / r_mf.ln();
    if ((r_cm - r_mf) / r_mf).abs() > 1e-12 {
        // Fixed point iteration of Celik's equation, started at the equal-ratio value.
        let mut converged = false;
        for _ in 0..200 {
            let q = ((r_mf.powf(p) - s) / (r_cm.powf(p) - s)).ln();
            let next = (ratio.ln() + q) / r_mf.ln();
            if !next.is_finite() {
                return None;
            }
            if (next - p).abs() < 1e-12 * (1.0 + p.abs()) {
                p = next;
                converged = true;
                break;
            }
            p = next;
        }
        if !converged {
            return None;
        }
    }
    let extrapolated = (p > 0.0).then(|| ff - e_mf / (r_mf.powf(p) - 1.0));
    Some(ThreeLevel {
        p,
        monotone: s > 0.0,
        extrapolated,
    })
}

/// Order from a log-log least-squares fit of |f_i - f_finest| against h_i over the levels
/// other than the finest (the one with the smallest h). `None` with fewer than two usable
/// levels (a level equal to the finest has no error to fit).
pub fn fit_against_finest(levels: &[(f64, f64)]) -> Option<f64> {
    let finest = levels
        .iter()
        .filter(|l| l.0 > 0.0 && l.1.is_finite())
        .min_by(|a, b| a.0.total_cmp(&b.0))?;
    let pts: Vec<(f64, f64)> = levels
        .iter()
        .filter(|l| l.0 > finest.0 && l.1.is_finite() && (l.1 - finest.1).abs() > 0.0)
        .map(|l| (l.0.ln(), (l.1 - finest.1).abs().ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}
