//! An elasto-plastic mu(I) law (pure): Drucker-Prager yield with a rate-dependent friction
//! mu(I) (Jop, Forterre & Pouliquen, Nature 2006; GDR MiDi 2004), pressure from a state
//! equation, and a stored elastic strain returned onto the yield surface, in the spirit of
//! the elasto-viscoplastic continuum of Dunatunga & Kamrin (JFM 2015). It is the comparator
//! of the Yuu & Umekage law: fitted by `grainsph fit` from the same DEM samples.
//!
//! State: the stored tensor is the deviatoric elastic Almansi strain Ee (tension positive),
//! transported objectively by the solver (dE/dt = d - l^T E - E l) and made deviatoric
//! again by [`MuI::project_state`]. Stress, compression positive:
//!
//! ```text
//! p     = P(rho)                       state equation (zero at and below rho_0: disconnected)
//! sigma = p (I - 2 g dev(Ee))          shear modulus G = g p (pressure-proportional)
//! q     = sqrt(3/2 s:s) = p g sqrt(6) |dev Ee|
//! yield q <= mu(I) p,  mu(I) = mu_s + (mu_2 - mu_s) / (1 + I_0 / I)
//! I     = gamma_dot d / sqrt(p / rho_s),  gamma_dot = sqrt(2 D':D')
//! ```
//!
//! With G proportional to p the stress ratio q/p is a function of the stored strain alone,
//! so the return (dev Ee scaled onto q/p = mu(I)) does not depend on the density: material
//! that flowed keeps its mobilised friction when it stops, when it is unloaded and when its
//! density dips to rho_0 (it carries no stress there, but loses no memory). Every term depends
//! on invariants only: the law is isotropic and objective.

use std::path::Path;

use nalgebra::Matrix3;

use super::file::{checked_quantity, LawFileError, Provenance, Quantity, StateFile};
use super::rules::MaterialRules;
use super::state::StateEquation;
use super::{ClampCounts, ConstitutiveLaw, StateAction};

/// mu(I) = mu_s + (mu_2 - mu_s) / (1 + I_0 / I).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuOfI {
    /// Quasi-static friction coefficient (I -> 0), q/p.
    pub mu_s: f64,
    /// Limit at large I, q/p (>= mu_s).
    pub mu_2: f64,
    /// Inertial number where half of the increase is reached.
    pub i0: f64,
}

impl MuOfI {
    /// mu at inertial number `i` (mu_2 for an infinite I).
    #[inline]
    pub fn mu(&self, i: f64) -> f64 {
        if i.is_infinite() {
            return self.mu_2;
        }
        if i <= 0.0 {
            return self.mu_s;
        }
        self.mu_s + (self.mu_2 - self.mu_s) / (1.0 + self.i0 / i)
    }
}

/// The elasto-plastic mu(I) law. Small and `Copy`: evaluation never allocates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuI {
    /// State equation p = P(rho).
    pub state: StateEquation,
    /// G / p, dimensionless.
    pub shear_modulus_ratio: f64,
    /// Friction law.
    pub friction: MuOfI,
    /// Grain diameter d in I, m.
    pub grain_diameter: f64,
    /// Grain (solid) density rho_s in I, kg/m^3.
    pub grain_density: f64,
    /// Fitted density range [min, max], kg/m^3 (above it the law clamps and counts).
    pub rho_range: [f64; 2],
}

/// sqrt(2 D':D'), the shear rate of the mu(I) rheology (equals gamma_dot in simple shear).
#[inline]
pub fn shear_rate(d: &Matrix3<f64>) -> f64 {
    (2.0 * dev(d).norm_squared()).sqrt()
}

/// Inertial number I = gd d / sqrt(p / rho_s) of shear rate `gd`, pressure `p`, grain
/// diameter `d` and grain density `rho_s` (0 without shear, infinite at p <= 0 with shear).
#[inline]
pub fn inertial_number(gd: f64, p: f64, d: f64, rho_s: f64) -> f64 {
    if gd <= 0.0 {
        return 0.0;
    }
    if p <= 0.0 {
        return f64::INFINITY;
    }
    gd * d / (p / rho_s).sqrt()
}

/// The deviator of a 3x3 tensor.
#[inline]
fn dev(e: &Matrix3<f64>) -> Matrix3<f64> {
    super::yield_cap::mean_and_deviator(e).1
}

impl MuI {
    /// Highest density the law evaluates at (the fitted range's top, below rho_max).
    #[inline]
    fn rho_cap(&self) -> f64 {
        self.rho_range[1].min(self.state.rho_cap())
    }

    /// Longitudinal wave speed sqrt((K + 4/3 G) / rho) with K = rho c_s^2, G = g p.
    #[inline]
    fn longitudinal_speed(&self, cs: f64, p: f64, rho: f64) -> f64 {
        (cs * cs + 4.0 / 3.0 * self.shear_modulus_ratio * p / rho.max(1e-300)).sqrt()
    }

    /// Pressure at `rho` with the density clamp counted.
    #[inline]
    fn p_clamped(&self, rho: f64, clamps: &mut ClampCounts) -> (f64, f64) {
        let cap = self.rho_cap();
        let r = if rho > cap {
            clamps.density += 1;
            cap
        } else {
            rho
        };
        (self.state.pressure(r), r)
    }

    /// Inertial number at pressure `p` and shear rate `gd` (infinite at p = 0 with gd > 0).
    #[inline]
    pub fn inertial_number(&self, p: f64, gd: f64) -> f64 {
        inertial_number(gd, p, self.grain_diameter, self.grain_density)
    }

    /// The stress ratio q/p of a stored strain (independent of the density).
    #[inline]
    pub fn stress_ratio(&self, e: &Matrix3<f64>) -> f64 {
        self.shear_modulus_ratio * 6f64.sqrt() * dev(e).norm()
    }

    /// Stress and wave speed; `capped` reports whether the yield surface acted.
    #[inline]
    fn evaluate(
        &self,
        e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho: f64,
        clamps: &mut ClampCounts,
    ) -> (Matrix3<f64>, f64) {
        clamps.evaluations += 1;
        let (p, r) = self.p_clamped(rho, clamps);
        let cs = self.state.sound_speed(r);
        if p <= 0.0 {
            return (Matrix3::zeros(), cs);
        }
        let g = self.shear_modulus_ratio;
        let mut s = dev(e) * (-2.0 * g * p);
        let ratio = self.stress_ratio(e);
        let mu = self.friction.mu(self.inertial_number(p, shear_rate(d)));
        if ratio > mu {
            s *= mu / ratio;
            clamps.yield_cap += 1;
        }
        (
            s + Matrix3::identity() * p,
            self.longitudinal_speed(cs, p, r),
        )
    }

    /// `Some(reason)` if a parameter is impossible.
    pub fn check(&self) -> Option<String> {
        if let Some(m) = self.state.check() {
            return Some(m);
        }
        let f = &self.friction;
        let vals = [
            ("shear_modulus_ratio", self.shear_modulus_ratio),
            ("friction.mu_s", f.mu_s),
            ("friction.mu_2", f.mu_2),
            ("friction.I0", f.i0),
            ("grain_diameter", self.grain_diameter),
            ("grain_density", self.grain_density),
        ];
        for (n, v) in vals {
            if !(v.is_finite() && v > 0.0) {
                return Some(format!("{n} = {v} must be finite and > 0"));
            }
        }
        if f.mu_2 < f.mu_s {
            return Some(format!(
                "friction.mu_2 = {} below mu_s = {}: friction must not fall with I",
                f.mu_2, f.mu_s
            ));
        }
        if f.mu_2 >= 1.5 {
            return Some(format!(
                "friction.mu_2 = {} >= 1.5: the cone would admit tensile principal stresses",
                f.mu_2
            ));
        }
        let [lo, hi] = self.rho_range;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
            return Some(format!(
                "rho_range [{lo}, {hi}] must be finite, > 0, ordered"
            ));
        }
        // A state equation out of scale (gamma 1e300) passes the checks above: bound the
        // pressure over the fitted range as the Yuu & Umekage check does.
        if let Some(m) = self
            .state
            .check_scale(hi.min(self.rho_cap()), super::yuu_umekage::MAX_STRESS)
        {
            return Some(m);
        }
        None
    }
}

impl ConstitutiveLaw for MuI {
    fn stress(
        &self,
        e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho_b: f64,
        clamps: &mut ClampCounts,
    ) -> Matrix3<f64> {
        self.evaluate(e, d, rho_b, clamps).0
    }
    fn pressure(&self, rho_b: f64) -> f64 {
        self.state.pressure(rho_b)
    }
    fn sound_speed(&self, rho_b: f64) -> f64 {
        self.state.sound_speed(rho_b)
    }
    fn wave_speed(&self, e: &Matrix3<f64>, rho_b: f64) -> f64 {
        let _ = e;
        let r = rho_b.min(self.rho_cap());
        self.longitudinal_speed(self.state.sound_speed(r), self.state.pressure(r), r)
    }
    #[inline]
    fn stress_and_wave_speed(
        &self,
        e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho_b: f64,
        clamps: &mut ClampCounts,
    ) -> (Matrix3<f64>, f64) {
        self.evaluate(e, d, rho_b, clamps)
    }
    /// The stress is on or inside the cone by construction (the cone with mu < 1.5 holds
    /// no tension), so neither the tension cutoff nor a second cap is needed; the memory is
    /// never reset.
    #[inline]
    fn carried_stress(
        &self,
        e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho_eval: f64,
        _rho: f64,
        _rules: &MaterialRules,
        clamps: &mut ClampCounts,
    ) -> (Matrix3<f64>, f64) {
        self.evaluate(e, d, rho_eval, clamps)
    }
    #[inline]
    fn carried_wave_speed(&self, e: &Matrix3<f64>, rho_eval: f64, _rho: f64) -> f64 {
        self.wave_speed(e, rho_eval)
    }
    #[inline]
    fn transported(&self, e: &Matrix3<f64>, _rho: f64) -> Matrix3<f64> {
        *e
    }
    /// Keep the deviatoric part, and return it onto q/p = mu(I) when it lies beyond (at the
    /// particle's pressure and shear rate; mu_2 where the material is disconnected, p = 0).
    fn project_state(
        &self,
        e: &mut Matrix3<f64>,
        rho: f64,
        d: &Matrix3<f64>,
        _rules: &MaterialRules,
    ) -> StateAction {
        *e = dev(e);
        let ratio = self.stress_ratio(e);
        let p = self.state.pressure(rho.min(self.rho_cap()));
        let mu = self.friction.mu(self.inertial_number(p, shear_rate(d)));
        if ratio > mu {
            *e *= mu / ratio;
            StateAction::Returned
        } else {
            StateAction::Kept
        }
    }
    fn rho_0(&self) -> f64 {
        self.state.rho_0
    }
    fn rho_max(&self) -> f64 {
        self.state.rho_max
    }
    fn has_rate_term(&self) -> bool {
        self.friction.mu_2 > self.friction.mu_s
    }
}

/// The law file of [`MuI`] (`"law": "mu_i"`), JSON; every quantity with its unit.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuIFile {
    /// Schema version (`law::file::SCHEMA_VERSION`).
    pub schema_version: u32,
    /// "mu_i".
    pub law: String,
    /// "fitted" or "handwritten".
    pub status: String,
    /// State equation p = P(rho).
    pub state_equation: StateFile,
    /// G / p, unit "1".
    pub shear_modulus_ratio: Quantity,
    /// mu(I) parameters.
    pub friction: MuOfIFile,
    /// Grain diameter d in I, m.
    pub grain_diameter: Quantity,
    /// Grain density rho_s in I, kg/m^3.
    pub grain_density: Quantity,
    /// Fitted density range [min, max], kg/m^3.
    pub rho_range: [f64; 2],
    /// Fit statistics (null for a hand-written law).
    pub fit: Option<serde_json::Value>,
    /// Provenance.
    pub provenance: Provenance,
}

/// mu(I) block of a [`MuIFile`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuOfIFile {
    /// mu_s, unit "1".
    pub mu_s: Quantity,
    /// mu_2, unit "1".
    pub mu_2: Quantity,
    /// I_0, unit "1".
    #[serde(rename = "I0")]
    pub i0: Quantity,
}

impl MuIFile {
    /// File for `law` with fit statistics and provenance.
    pub fn from_law(
        law: &MuI,
        status: &str,
        fit: Option<serde_json::Value>,
        provenance: Provenance,
    ) -> MuIFile {
        MuIFile {
            schema_version: super::file::SCHEMA_VERSION,
            law: "mu_i".into(),
            status: status.into(),
            state_equation: StateFile::from_state(&law.state),
            shear_modulus_ratio: Quantity::new(law.shear_modulus_ratio, "1"),
            friction: MuOfIFile {
                mu_s: Quantity::new(law.friction.mu_s, "1"),
                mu_2: Quantity::new(law.friction.mu_2, "1"),
                i0: Quantity::new(law.friction.i0, "1"),
            },
            grain_diameter: Quantity::new(law.grain_diameter, "m"),
            grain_density: Quantity::new(law.grain_density, "kg/m^3"),
            rho_range: law.rho_range,
            fit,
            provenance,
        }
    }

    /// Build the law, checking units, finiteness and physical possibility; errors name `path`
    /// and the field.
    pub fn to_law(&self, path: &Path) -> Result<MuI, LawFileError> {
        let bad = |field: &str, msg: String| LawFileError::Invalid {
            path: path.to_path_buf(),
            field: field.to_string(),
            msg,
        };
        let q = |f: &str, v: &Quantity, u: &str| checked_quantity(path, f, v, u);
        if self.law != "mu_i" {
            return Err(bad("law", format!("'{}' is not 'mu_i'", self.law)));
        }
        if self.status != "fitted" && self.status != "handwritten" {
            return Err(bad(
                "status",
                format!("'{}' must be 'fitted' or 'handwritten'", self.status),
            ));
        }
        let law = MuI {
            state: self.state_equation.to_state(path)?,
            shear_modulus_ratio: q("shear_modulus_ratio", &self.shear_modulus_ratio, "1")?,
            friction: MuOfI {
                mu_s: q("friction.mu_s", &self.friction.mu_s, "1")?,
                mu_2: q("friction.mu_2", &self.friction.mu_2, "1")?,
                i0: q("friction.I0", &self.friction.i0, "1")?,
            },
            grain_diameter: q("grain_diameter", &self.grain_diameter, "m")?,
            grain_density: q("grain_density", &self.grain_density, "kg/m^3")?,
            rho_range: self.rho_range,
        };
        if let Some(m) = law.check() {
            return Err(bad("<law>", m));
        }
        Ok(law)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::StateForm;
    use nalgebra::Rotation3;

    fn law() -> MuI {
        MuI {
            state: StateEquation {
                form: StateForm::GutfraindSavage,
                gamma: 5.7e4,
                rho_0: 1472.0,
                rho_max: 1670.0,
                shape: 0.0,
            },
            shear_modulus_ratio: 40.0,
            friction: MuOfI {
                mu_s: 0.9,
                mu_2: 1.1,
                i0: 0.1,
            },
            grain_diameter: 2e-4,
            grain_density: 2500.0,
            rho_range: [1400.0, 1600.0],
        }
    }

    /// After the return the stored strain's ratio is mu(I) to round-off, the stress computed
    /// from it lies on the cone (the cap no longer acts), and p is the state equation's.
    #[test]
    fn return_puts_the_stored_strain_on_the_yield_surface() {
        let l = law();
        let mut e = Matrix3::new(0.01, 0.03, 0.0, 0.03, -0.02, 0.01, 0.0, 0.01, 0.004);
        let d = Matrix3::new(0.0, 5.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let rho = 1520.0;
        let act = l.project_state(&mut e, rho, &d, &MaterialRules::default());
        assert_eq!(act, StateAction::Returned);
        assert!(e.trace().abs() < 1e-15);
        let mut cc = ClampCounts::default();
        let s = l.stress(&e, &d, rho, &mut cc);
        assert_eq!(cc.yield_cap, 0, "the cap must not act on a returned strain");
        let (p, q) = crate::law::yield_cap::invariants(&s);
        let mu = l
            .friction
            .mu(l.inertial_number(l.state.pressure(rho), shear_rate(&d)));
        assert!((p - l.state.pressure(rho)).abs() < 1e-9 * p);
        assert!((q / p - mu).abs() < 1e-12, "q/p {} vs mu {}", q / p, mu);
    }

    /// Isotropy/objectivity: sigma(R E R^T, R D R^T) = R sigma(E, D) R^T and the return
    /// commutes with the rotation (round-off).
    #[test]
    fn the_law_and_its_return_are_objective() {
        let l = law();
        let r = Rotation3::from_euler_angles(0.4, -1.1, 2.3).into_inner();
        let e = Matrix3::new(0.02, 0.01, -0.03, 0.01, -0.01, 0.02, -0.03, 0.02, 0.0);
        let d = Matrix3::new(1.0, 3.0, 0.0, 3.0, -2.0, 1.0, 0.0, 1.0, 1.0);
        let mut cc = ClampCounts::default();
        for rho in [1480.0, 1550.0] {
            let a = r * l.stress(&e, &d, rho, &mut cc) * r.transpose();
            let b = l.stress(
                &(r * e * r.transpose()),
                &(r * d * r.transpose()),
                rho,
                &mut cc,
            );
            assert!((a - b).norm() < 1e-10 * a.norm(), "{a} vs {b}");
            let (mut e1, mut e2) = (e, r * e * r.transpose());
            l.project_state(&mut e1, rho, &d, &MaterialRules::default());
            l.project_state(
                &mut e2,
                rho,
                &(r * d * r.transpose()),
                &MaterialRules::default(),
            );
            assert!((r * e1 * r.transpose() - e2).norm() < 1e-14);
        }
    }

    /// Disconnected (rho <= rho_0): no stress, and the memory survives (bounded by mu_2).
    #[test]
    fn disconnected_material_is_stress_free_and_keeps_its_memory() {
        let l = law();
        let e = Matrix3::new(0.0, 0.002, 0.0, 0.002, 0.0, 0.0, 0.0, 0.0, 0.0);
        let mut cc = ClampCounts::default();
        assert_eq!(
            l.stress(&e, &Matrix3::zeros(), 1400.0, &mut cc),
            Matrix3::zeros()
        );
        let mut e1 = e;
        let act = l.project_state(
            &mut e1,
            1400.0,
            &Matrix3::zeros(),
            &MaterialRules::default(),
        );
        assert_eq!(act, StateAction::Kept);
        assert_eq!(e1, e);
        // Back above rho_0 the mobilised friction is there at once.
        let s = l.stress(&e1, &Matrix3::zeros(), 1500.0, &mut cc);
        let (p, q) = crate::law::yield_cap::invariants(&s);
        assert!((q / p - l.stress_ratio(&e)).abs() < 1e-12);
    }

    /// mu(I) limits and the monotone rise.
    #[test]
    fn mu_of_i_has_its_limits() {
        let f = law().friction;
        assert_eq!(f.mu(0.0), f.mu_s);
        assert_eq!(f.mu(f64::INFINITY), f.mu_2);
        assert!((f.mu(f.i0) - 0.5 * (f.mu_s + f.mu_2)).abs() < 1e-15);
        assert!(f.mu(1e-3) < f.mu(1e-2) && f.mu(1e-2) < f.mu(1e-1));
    }
}
