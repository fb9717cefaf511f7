//! State equations P(rho_b) and their sound speed s = sqrt(dP/drho).
//!
//! Forms (all zero at and below rho_0, the density below which the packing is contact-free):
//!
//! | name               | P(rho), rho_0 < rho < rho_max                    | shape parameter |
//! |--------------------|--------------------------------------------------|-----------------|
//! | `gutfraind_savage` | gamma (rho - rho_0) / (rho_max - rho)            | none            |
//! | `power`            | gamma ((rho - rho_0)/(rho_max - rho_0))^n        | n >= 1          |
//! | `exponential`      | gamma (exp((rho - rho_0)/delta) - 1)             | delta > 0, kg/m^3 |
//!
//! The default `gutfraind_savage` is the form whose derivative gives the paper's Eq. 26,
//! s = sqrt(gamma (rho_max - rho_0)) / (rho_max - rho). Densities at or above rho_max are
//! capped at [`StateEquation::rho_cap`] (the caller counts the clamp).

/// Functional form of the state equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StateForm {
    /// gamma (rho - rho_0)/(rho_max - rho) (Gutfraind & Savage; Eq. 26's sound speed).
    GutfraindSavage,
    /// gamma x^n with x = (rho - rho_0)/(rho_max - rho_0); `shape` = n.
    Power,
    /// gamma (exp((rho - rho_0)/delta) - 1); `shape` = delta, kg/m^3.
    Exponential,
}

impl StateForm {
    /// Stable name.
    pub fn name(&self) -> &'static str {
        match self {
            StateForm::GutfraindSavage => "gutfraind_savage",
            StateForm::Power => "power",
            StateForm::Exponential => "exponential",
        }
    }
    /// Whether the form has a shape parameter.
    pub fn has_shape(&self) -> bool {
        !matches!(self, StateForm::GutfraindSavage)
    }
    /// Unit of the shape parameter.
    pub fn shape_unit(&self) -> &'static str {
        match self {
            StateForm::Exponential => "kg/m^3",
            _ => "1",
        }
    }
}

/// Fraction of (rho_max - rho_0) left free below rho_max by the density cap: P stays finite
/// (1e4 gamma for the default form) and s stays below 100 s(rho_0).
pub const RHO_CAP_MARGIN: f64 = 1e-4;

/// A state equation with its parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateEquation {
    /// Form.
    pub form: StateForm,
    /// Stiffness scale gamma, Pa.
    pub gamma: f64,
    /// Density at which contacts (and strain memory) begin, kg/m^3.
    pub rho_0: f64,
    /// Maximum packing density, kg/m^3.
    pub rho_max: f64,
    /// Shape parameter (power: n; exponential: delta in kg/m^3; unused otherwise).
    pub shape: f64,
}

impl StateEquation {
    /// Highest density evaluated: rho_max - RHO_CAP_MARGIN (rho_max - rho_0).
    #[inline]
    pub fn rho_cap(&self) -> f64 {
        self.rho_max - RHO_CAP_MARGIN * (self.rho_max - self.rho_0)
    }

    /// Dimensionless shape f(rho) = P(rho)/gamma (zero at and below rho_0; rho capped).
    #[inline]
    pub fn shape_value(&self, rho: f64) -> f64 {
        if rho <= self.rho_0 {
            return 0.0;
        }
        let rho = rho.min(self.rho_cap());
        match self.form {
            StateForm::GutfraindSavage => (rho - self.rho_0) / (self.rho_max - rho),
            StateForm::Power => ((rho - self.rho_0) / (self.rho_max - self.rho_0)).powf(self.shape),
            StateForm::Exponential => ((rho - self.rho_0) / self.shape).exp_m1(),
        }
    }

    /// d f / d rho, 1/(kg/m^3); the one-sided limit from above at rho <= rho_0.
    #[inline]
    pub fn shape_derivative(&self, rho: f64) -> f64 {
        let rho = rho.max(self.rho_0).min(self.rho_cap());
        let w = self.rho_max - self.rho_0;
        match self.form {
            StateForm::GutfraindSavage => w / ((self.rho_max - rho) * (self.rho_max - rho)),
            StateForm::Power => {
                let x = (rho - self.rho_0) / w;
                if self.shape == 1.0 {
                    1.0 / w
                } else {
                    self.shape * x.powf(self.shape - 1.0) / w
                }
            }
            StateForm::Exponential => ((rho - self.rho_0) / self.shape).exp() / self.shape,
        }
    }

    /// Pressure P(rho), Pa.
    #[inline]
    pub fn pressure(&self, rho: f64) -> f64 {
        self.gamma * self.shape_value(rho)
    }

    /// Sound speed sqrt(dP/drho), m/s. At and below rho_0 it returns the limit from above
    /// (the loose material has no elastic wave, but the Courant step needs a continuous,
    /// finite bound); for the `power` form with n > 1 that limit is zero.
    #[inline]
    pub fn sound_speed(&self, rho: f64) -> f64 {
        (self.gamma * self.shape_derivative(rho)).sqrt()
    }

    /// `Some(reason)` if the pressure at `rho` (the top of a law's fitted range) is not finite
    /// or exceeds `max` Pa: parameters out of scale (a gamma of 1e300) pass [`Self::check`].
    pub fn check_scale(&self, rho: f64, max: f64) -> Option<String> {
        let p = self.pressure(rho);
        (!(p.is_finite() && p <= max)).then(|| {
            format!(
                "the state equation gives P = {p:e} Pa at rho_b = {rho} kg/m^3 inside the fitted \
                 range, beyond any granular bulk stress ({max:e} Pa): a parameter out of scale?"
            )
        })
    }

    /// `Some(reason)` if the parameters are physically impossible.
    pub fn check(&self) -> Option<String> {
        let fin = [self.gamma, self.rho_0, self.rho_max, self.shape];
        if fin.iter().any(|v| !v.is_finite()) {
            return Some("state equation parameters must be finite".into());
        }
        if self.gamma <= 0.0 {
            return Some(format!(
                "gamma = {} Pa: the stiffness must be positive",
                self.gamma
            ));
        }
        if self.rho_0 <= 0.0 {
            return Some(format!("rho_0 = {} kg/m^3 must be positive", self.rho_0));
        }
        if self.rho_max <= self.rho_0 {
            return Some(format!(
                "rho_max = {} kg/m^3 must exceed rho_0 = {} kg/m^3",
                self.rho_max, self.rho_0
            ));
        }
        match self.form {
            StateForm::Power if self.shape < 1.0 => Some(format!(
                "power state equation exponent n = {} must be >= 1 (n < 1 gives an infinite sound speed at rho_0)",
                self.shape
            )),
            StateForm::Exponential if self.shape <= 0.0 => Some(format!(
                "exponential state equation delta = {} kg/m^3 must be > 0",
                self.shape
            )),
            _ => None,
        }
    }
}
