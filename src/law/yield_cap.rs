//! Frictional yield cap on the law's stress (Drucker-Prager cone, cohesionless).
//!
//! Invariants (compression positive): p = tr(sigma)/3, s = sigma - p I,
//! q = sqrt(3/2 s:s) (the von Mises equivalent stress, q = sqrt(3 J2)). A stress is admissible
//! iff p >= 0 and q <= M p. An inadmissible stress with p > 0 is returned radially onto the
//! cone at fixed p (the deviator scaled by M p / q, Bui et al. 2008's "stress scaling" for SPH
//! granular flow); one with p <= 0 becomes zero (a cohesionless packing carries no mean
//! tension). Only invariants enter, so the cap commutes with any rotation of the stress; p is
//! kept, so it never changes the pressure the state equation sets.
//!
//! The cone is convex and contains the hydrostatic axis, so returning a positive
//! semi-definite stress (e.g. after the solver's tension cutoff) radially towards p I keeps it
//! positive semi-definite. With M <= 1.5 every stress on the cone is itself free of tension
//! (the smallest principal stress on the cone is at least p (1 - 2M/3)).
//!
//! Equivalent Mohr-Coulomb angles of M depend on the intermediate principal stress, measured
//! by b = (sigma_2 - sigma_3)/(sigma_1 - sigma_3): on the cone
//! sin(phi) = (M/k) / (2 + (M/k)(1 - 2b)/3), k = sqrt(b^2 - b + 1). b = 0 (triaxial
//! compression) gives the classical match sin(phi) = 3M/(6 + M); b = 1/2 (plane strain with
//! sigma_2 = p, the associated-flow plane-strain state) gives sin(phi) = M/sqrt(3).

use nalgebra::Matrix3;

/// Largest admissible M: M = 3 is a triaxial-compression friction angle of 90 degrees.
pub const M_MAX: f64 = 3.0;

/// A Drucker-Prager cone q <= M p with q = sqrt(3/2 s:s). Small and `Copy`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DruckerPrager {
    /// Slope M of the cone in the (p, q) plane, dimensionless, 0 < M < 3.
    pub m: f64,
}

/// What the cap did to one stress.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CapAction {
    /// Admissible: returned unchanged (bitwise).
    Kept,
    /// Deviator scaled onto the cone at fixed p > 0.
    Scaled,
    /// p <= 0 with a nonzero stress: set to zero.
    Zeroed,
}

/// p and q = sqrt(3/2 s:s) of a stress (the full 3x3 deviator: exact for a symmetric stress).
#[inline]
pub fn invariants(s: &Matrix3<f64>) -> (f64, f64) {
    let (p, dev) = mean_and_deviator(s);
    (p, (1.5 * dev.norm_squared()).sqrt())
}

/// p = tr(s)/3 and the deviator s - p I (of any 3x3 tensor: stress, strain, rate).
#[inline]
pub fn mean_and_deviator(s: &Matrix3<f64>) -> (f64, Matrix3<f64>) {
    let p = s.trace() / 3.0;
    (p, s - Matrix3::identity() * p)
}

impl DruckerPrager {
    /// `Some(reason)` if M is not a possible friction slope.
    pub fn check(&self) -> Option<String> {
        if !(self.m.is_finite() && self.m > 0.0 && self.m < M_MAX) {
            return Some(format!(
                "yield cap M = {} must be finite and in (0, {M_MAX}) (M = 3 is a friction angle of 90 deg)",
                self.m
            ));
        }
        None
    }

    /// Cap `s`; the action says whether it changed. The admissible case costs one trace and
    /// one squared norm (no square root, no eigen-decomposition).
    #[inline]
    pub fn apply(&self, s: &Matrix3<f64>) -> (Matrix3<f64>, CapAction) {
        let (p, dev) = mean_and_deviator(s);
        let q2 = 1.5 * dev.norm_squared();
        let mp = self.m * p;
        if p >= 0.0 && q2 <= mp * mp {
            return (*s, CapAction::Kept);
        }
        if p <= 0.0 {
            return (Matrix3::zeros(), CapAction::Zeroed);
        }
        let scale = mp / q2.sqrt();
        (Matrix3::identity() * p + dev * scale, CapAction::Scaled)
    }

    /// Mohr-Coulomb friction angle (degrees) of a stress on the cone whose intermediate
    /// principal stress has b = (sigma_2 - sigma_3)/(sigma_1 - sigma_3), b in [0, 1].
    pub fn friction_angle_deg(&self, b: f64) -> f64 {
        friction_angle_deg(self.m, b)
    }
}

/// Mohr-Coulomb angle (degrees) of a stress with q/p = `m` and Lode parameter `b` (module doc).
pub fn friction_angle_deg(m: f64, b: f64) -> f64 {
    let k = (b * b - b + 1.0).sqrt();
    let r = m / k;
    let s = r / (2.0 + r * (1.0 - 2.0 * b) / 3.0);
    s.clamp(-1.0, 1.0).asin().to_degrees()
}

/// How M was obtained from the calibration samples (written into the law file).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YieldCapFit {
    /// Run patterns whose training samples were used.
    pub runs: Vec<String>,
    /// The runs those patterns matched (training runs only: held-out runs are left out).
    pub runs_used: Vec<String>,
    /// Fraction of each run's samples (the last ones, by step) taken as steady shear.
    pub steady_fraction: f64,
    /// Samples with p below this were left out, Pa (q/p is noise near p = 0).
    pub min_pressure_pa: f64,
    /// Quantile of q/p taken as M (1 = the maximum).
    pub quantile: f64,
    /// Number of samples in the pool.
    pub samples: usize,
    /// Median q/p of the pool (the critical-state ratio).
    pub q_over_p_median: f64,
    /// Largest q/p of the pool.
    pub q_over_p_max: f64,
    /// Mean b = (sigma_2 - sigma_3)/(sigma_1 - sigma_3) of the pool.
    pub lode_b_mean: f64,
    /// Mean Mohr-Coulomb angle asin((sigma_1 - sigma_3)/(sigma_1 + sigma_3)) of the pool, deg.
    pub dem_friction_angle_mean_deg: f64,
    /// The same angle's `quantile`, deg.
    pub dem_friction_angle_quantile_deg: f64,
}
