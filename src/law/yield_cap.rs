//! Frictional yield cap on the law's stress (cohesionless cone, circular or Lode-dependent).
//!
//! Invariants (compression positive): p = tr(sigma)/3, s = sigma - p I,
//! q = sqrt(3/2 s:s) (the von Mises equivalent stress, q = sqrt(3 J2)), and the Lode angle
//! through sin(3 theta) = 13.5 det(s) / q^3 (+1 in triaxial compression, sigma_2 = sigma_3;
//! -1 in triaxial extension, sigma_1 = sigma_2). A stress is admissible iff p >= 0 and
//! q <= M(theta) p. An inadmissible stress with p > 0 is returned radially onto the cone at
//! fixed p (the deviator scaled by M p / q, Bui et al. 2008's "stress scaling" for SPH granular
//! flow); scaling the deviator keeps its Lode angle, so the return is closed-form for both
//! shapes. One with p <= 0 becomes zero (a cohesionless packing carries no mean tension). Only
//! invariants enter, so the cap commutes with any rotation of the stress; p is kept, so it
//! never changes the pressure the state equation sets.
//!
//! Two shapes of the cone's cross-section ([`Lode`]):
//! - **Drucker-Prager** (circular): M(theta) = M. Its Mohr-Coulomb angle rises with the
//!   intermediate principal stress, from sin(phi) = 3M/(6 + M) in triaxial compression to
//!   3M/(6 - M) in extension (25 to 36.5 deg at M = 0.99).
//! - **Lode-smooth** (Sheng, Sloan & Yu 2000, Comput. Mech. 26): M(theta) = M g(theta),
//!   g = [2 a^4 / (1 + a^4 - (1 - a^4) sin 3 theta)]^(1/4), with M the slope in triaxial
//!   compression and a = g(extension) the extension-to-compression ratio of q/p. The section is
//!   smooth and, for [`ALPHA_MIN`] <= a <= 1, convex; a = (3 - sin phi)/(3 + sin phi) puts it
//!   through the Mohr-Coulomb corners of angle phi, a = 1 is the circle.
//!
//! The cone is convex and contains the hydrostatic axis, so returning a positive
//! semi-definite stress (e.g. after the solver's tension cutoff) radially towards p I keeps it
//! positive semi-definite. With M <= 1.5 every stress on the cone is itself free of tension
//! (the smallest principal stress on the cone is at least p (1 - 2M/3)).
//!
//! Equivalent Mohr-Coulomb angles depend on the intermediate principal stress, measured by
//! b = (sigma_2 - sigma_3)/(sigma_1 - sigma_3): a stress with q/p = m and Lode parameter b has
//! sin(phi) = (m/k) / (2 + (m/k)(1 - 2b)/3), k = sqrt(b^2 - b + 1). b = 0 (triaxial
//! compression) gives the classical match sin(phi) = 3m/(6 + m); b = 1/2 (plane strain with
//! sigma_2 = p, the associated-flow plane-strain state) gives sin(phi) = m/sqrt(3).

use nalgebra::Matrix3;

/// Largest admissible M: M = 3 is a triaxial-compression friction angle of 90 degrees.
pub const M_MAX: f64 = 3.0;

/// Smallest extension-to-compression ratio of the Lode-smooth section. The section's curvature
/// changes sign (it stops being convex) at alpha = 0.611; 0.62 keeps a margin and still
/// reaches the Mohr-Coulomb corners of 44.7 deg.
pub const ALPHA_MIN: f64 = 0.62;

/// Shape of the cone's cross-section in the deviatoric plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lode {
    /// Circular (Drucker-Prager): the same q/p at every Lode angle.
    Circular,
    /// Sheng et al.'s smooth section with extension-to-compression ratio `alpha` of q/p.
    Smooth {
        /// g in triaxial extension, in [ALPHA_MIN, 1].
        alpha: f64,
    },
}

/// A cohesionless cone q <= M g(theta) p with q = sqrt(3/2 s:s). Small and `Copy`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YieldCap {
    /// Slope M of the cone in the (p, q) plane in triaxial compression (for the circular
    /// section at every Lode angle), dimensionless, 0 < M < 3.
    pub m: f64,
    /// Cross-section shape.
    pub lode: Lode,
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

/// sin(3 theta) = 13.5 det(s) / q^3 of a deviator `dev` with q = sqrt(3/2 dev:dev) > 0,
/// clamped to [-1, 1] against round-off (+1: triaxial compression, compression positive).
#[inline]
pub fn lode_sin3(dev: &Matrix3<f64>, q: f64) -> f64 {
    (13.5 * dev.determinant() / (q * q * q)).clamp(-1.0, 1.0)
}

/// sin(3 theta) of the principal stress state with Lode parameter `b` in [0, 1]
/// (b = (sigma_2 - sigma_3)/(sigma_1 - sigma_3); b = 0 is +1, b = 1 is -1).
pub fn lode_sin3_of_b(b: f64) -> f64 {
    let p = (1.0 + b) / 3.0;
    let dev = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0 - p, b - p, -p));
    lode_sin3(&dev, (1.5 * dev.norm_squared()).sqrt())
}

impl YieldCap {
    /// The circular (Drucker-Prager) cone of slope `m`.
    pub fn drucker_prager(m: f64) -> YieldCap {
        YieldCap {
            m,
            lode: Lode::Circular,
        }
    }

    /// The Lode-smooth cone of compression slope `m` and extension ratio `alpha`.
    pub fn lode_smooth(m: f64, alpha: f64) -> YieldCap {
        YieldCap {
            m,
            lode: Lode::Smooth { alpha },
        }
    }

    /// The extension-to-compression ratio of q/p (1 for the circle).
    pub fn alpha(&self) -> f64 {
        match self.lode {
            Lode::Circular => 1.0,
            Lode::Smooth { alpha } => alpha,
        }
    }

    /// `Some(reason)` if M or the section's shape is not a possible friction cone.
    pub fn check(&self) -> Option<String> {
        if !(self.m.is_finite() && self.m > 0.0 && self.m < M_MAX) {
            return Some(format!(
                "yield cap M = {} must be finite and in (0, {M_MAX}) (M = 3 is a friction angle of 90 deg)",
                self.m
            ));
        }
        if let Lode::Smooth { alpha } = self.lode {
            if !(alpha.is_finite() && (ALPHA_MIN..=1.0).contains(&alpha)) {
                return Some(format!(
                    "yield cap alpha = {alpha} must be in [{ALPHA_MIN}, 1] (the section is not convex below {ALPHA_MIN}; 1 is the circle)"
                ));
            }
        }
        None
    }

    /// g(theta) of Sheng et al.'s section at sin(3 theta) = `sin3` (1 for the circle).
    #[inline]
    pub fn lode_factor(&self, sin3: f64) -> f64 {
        match self.lode {
            Lode::Circular => 1.0,
            Lode::Smooth { alpha } => {
                let a4 = alpha * alpha * alpha * alpha;
                (2.0 * a4 / (1.0 + a4 - (1.0 - a4) * sin3)).powf(0.25)
            }
        }
    }

    /// The slope M(theta) the cone has at the Lode angle of deviator `dev` (q its q).
    #[inline]
    pub fn slope(&self, dev: &Matrix3<f64>, q: f64) -> f64 {
        match self.lode {
            Lode::Circular => self.m,
            Lode::Smooth { .. } if q > 0.0 => self.m * self.lode_factor(lode_sin3(dev, q)),
            Lode::Smooth { .. } => self.m,
        }
    }

    /// The slope M(theta) at the Lode angle of stress `s`.
    #[inline]
    pub fn slope_of(&self, s: &Matrix3<f64>) -> f64 {
        let (_, dev) = mean_and_deviator(s);
        self.slope(&dev, (1.5 * dev.norm_squared()).sqrt())
    }

    /// Cap `s`; the action says whether it changed. The admissible case of the circle costs
    /// one trace and one squared norm (no square root, no eigen-decomposition); the smooth
    /// section adds a determinant only for stresses outside its inscribed circle.
    #[inline]
    pub fn apply(&self, s: &Matrix3<f64>) -> (Matrix3<f64>, CapAction) {
        let (p, dev) = mean_and_deviator(s);
        let q2 = 1.5 * dev.norm_squared();
        let mp = self.m * p;
        match self.lode {
            Lode::Circular => {
                if p >= 0.0 && q2 <= mp * mp {
                    return (*s, CapAction::Kept);
                }
                if p <= 0.0 {
                    return (Matrix3::zeros(), CapAction::Zeroed);
                }
                let scale = mp / q2.sqrt();
                (Matrix3::identity() * p + dev * scale, CapAction::Scaled)
            }
            Lode::Smooth { alpha } => {
                // g >= alpha: inside the inscribed circle needs no Lode angle.
                let inner = alpha * mp;
                if p >= 0.0 && q2 <= inner * inner {
                    return (*s, CapAction::Kept);
                }
                if p <= 0.0 {
                    return (Matrix3::zeros(), CapAction::Zeroed);
                }
                let q = q2.sqrt();
                let mq = self.slope(&dev, q) * p;
                if q <= mq {
                    return (*s, CapAction::Kept);
                }
                (Matrix3::identity() * p + dev * (mq / q), CapAction::Scaled)
            }
        }
    }

    /// Mohr-Coulomb friction angle (degrees) of a stress on the cone whose intermediate
    /// principal stress has b = (sigma_2 - sigma_3)/(sigma_1 - sigma_3), b in [0, 1].
    pub fn friction_angle_deg(&self, b: f64) -> f64 {
        friction_angle_deg(self.m * self.lode_factor(lode_sin3_of_b(b)), b)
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
    /// The runs those patterns matched (training runs only, unless `held_out_used`).
    pub runs_used: Vec<String>,
    /// Whether held-out runs (predicted by the coefficients) were taken into the pool.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub held_out_used: bool,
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
    /// The Lode-smooth section's shape and how the pool follows it (absent for the circle).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lode: Option<LodeShapeFit>,
}

/// How the Lode-smooth section's alpha was obtained, with the per-run test of the shape.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LodeShapeFit {
    /// "fitted" (least squares over the pool) or "fixed" (from the config).
    pub how: String,
    /// The ratio used.
    pub alpha: f64,
    /// Range of sin(3 theta) over the pool (+1 compression, -1 extension).
    pub sin3_range: [f64; 2],
    /// RMS of q/p about c g(theta) with c fitted, for the fitted section (the critical-state
    /// shape through the pool's medians, not the cap's quantile level).
    pub rms_q_over_p: f64,
    /// The same RMS for the circle (alpha = 1) with its own c: what the shape buys.
    pub rms_q_over_p_circle: f64,
    /// Per run of the pool: its mean b and median q/p, and the section's q/p there at the
    /// critical-state level c.
    pub per_run: Vec<LodeRun>,
}

/// One run's row of [`LodeShapeFit::per_run`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LodeRun {
    /// Run name.
    pub run: String,
    /// Samples of the pool from this run.
    pub samples: usize,
    /// Mean Lode parameter b.
    pub lode_b_mean: f64,
    /// Median q/p.
    pub q_over_p_median: f64,
    /// c g(theta) at the run's median sin(3 theta), fitted section.
    pub q_over_p_section: f64,
    /// The circle's c.
    pub q_over_p_circle: f64,
    /// Median Mohr-Coulomb angle asin((sigma_1 - sigma_3)/(sigma_1 + sigma_3)), deg.
    pub friction_angle_median_deg: f64,
}
