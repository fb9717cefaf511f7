//! Steady discharge rate of a hopper from the discharged-mass history.

use super::{linear_fit, MeasureError};

/// Steady discharge rate and the window it was fitted over.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DischargeRate {
    /// Mass flow rate, kg/s.
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub rate_kg_per_s: f64,
    /// Standard error of the rate, kg/s.
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub stderr_kg_per_s: f64,
    /// Time window of the fit, s.
    pub window_s: (f64, f64),
    /// R^2 of the linear fit: close to 1 when the flow really is steady in the window.
    #[serde(deserialize_with = "super::f64_or_nan")]
    pub r2: f64,
}

/// Rate of a discharge `m(t)` (cumulative mass out, non-decreasing): a straight line fitted
/// to the part of the history between the fractions `lo` and `hi` of the final discharged
/// mass. The start-up transient (gate opening) and the tail (hopper emptying to its heaps)
/// are not steady and are left out; 0.2-0.8 is the default window.
pub fn steady_discharge_rate(
    t: &[f64],
    m: &[f64],
    lo: f64,
    hi: f64,
) -> Result<DischargeRate, MeasureError> {
    let total = m.last().copied().unwrap_or(0.0);
    if total <= 0.0 {
        return Err(MeasureError::Degenerate {
            what: "discharge rate",
            why: "no mass was discharged".into(),
        });
    }
    let pts: Vec<(f64, f64)> = t
        .iter()
        .zip(m)
        .filter(|(_, &mi)| mi >= lo * total && mi <= hi * total)
        .map(|(&ti, &mi)| (ti, mi))
        .collect();
    let f = linear_fit(&pts)?;
    Ok(DischargeRate {
        rate_kg_per_s: f.slope,
        stderr_kg_per_s: f.slope_stderr,
        window_s: (pts[0].0, pts[pts.len() - 1].0),
        r2: f.r2,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A start-up ramp, a steady part at 0.05 kg/s and a decaying tail: the fit over
    /// 20-80 % of the final mass lies in the steady part and returns its rate.
    #[test]
    fn steady_part_of_a_discharge_is_found() {
        let mut t = Vec::new();
        let mut m = Vec::new();
        for i in 0..=1000 {
            let ti = i as f64 * 1e-3;
            let mi = if ti < 0.1 {
                0.05 * ti * ti / 0.2 // accelerating start: rate rises linearly to 0.05
            } else if ti < 0.8 {
                0.0025 + 0.05 * (ti - 0.1)
            } else {
                0.0375 + 0.05 * 0.1 * (1.0 - (-(ti - 0.8) / 0.1).exp())
            };
            t.push(ti);
            m.push(mi);
        }
        let r = steady_discharge_rate(&t, &m, 0.2, 0.8).unwrap();
        assert!((r.rate_kg_per_s - 0.05).abs() < 1e-9, "{r:?}");
        assert!(r.window_s.0 > 0.1 && r.window_s.1 < 0.8);
    }
}
