//! Families for the coefficient functions A_k(|E|) of the Yuu & Umekage law.
//!
//! The paper states only that A1..A6 are nonlinear functions of the strain magnitude |E|; their
//! form is not published. Each family here is one named, documented choice:
//!
//! | name          | A(x), x = \|E\|            | parameters          |
//! |---------------|----------------------------|---------------------|
//! | `zero`        | 0                          | none                |
//! | `polynomial`  | sum_i c_i x^i, i = 0..=n   | c0 .. cn            |
//! | `power`       | a (x + e0)^b               | a, e0 > 0, b        |
//! | `saturating`  | a / (1 + x / e_c)          | a, e_c > 0          |
//! | `pole_polynomial` | a / (x + e0) + sum_i c_i x^i, i = 0..=n | a, e0 > 0, c0 .. cn (n <= 5) |
//!
//! A coefficient is a small `Copy` value with a fixed-size parameter array, so evaluating it
//! inside the SPH inner loop never allocates.

/// Largest number of parameters of one coefficient (polynomial degree up to 7).
pub const MAX_COEF_PARAMS: usize = 8;

/// Functional family of one coefficient A_k(|E|).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// Identically zero (the coefficient is switched off, e.g. A3 = A5 = A6 = 0 for the
    /// isotropic special case).
    Zero,
    /// Polynomial in |E| of the given degree (0 = constant).
    Polynomial {
        /// Degree n (at most 7).
        degree: u8,
    },
    /// Power law a (|E| + e0)^b; e0 > 0 keeps it finite at |E| = 0 for b < 0.
    Power,
    /// Saturating a / (1 + |E|/e_c): linear response below e_c, stress bounded above it.
    Saturating,
    /// a / (|E| + e0) + polynomial of the given degree (at most 5). The pole term makes the
    /// bracket A E a strain *direction* at small |E| (with e0 << |E| the stress is P(rho) times
    /// E/|E|, the reading in which f alpha is the isotropic pressure), the polynomial the
    /// hardening at large |E| (shear at constant volume): one family for both regimes.
    PolePolynomial {
        /// Degree n of the polynomial part (at most 5).
        degree: u8,
    },
}

impl Family {
    /// Stable name, as written in configs and law files.
    pub fn name(&self) -> &'static str {
        match self {
            Family::Zero => "zero",
            Family::Polynomial { .. } => "polynomial",
            Family::Power => "power",
            Family::Saturating => "saturating",
            Family::PolePolynomial { .. } => "pole_polynomial",
        }
    }

    /// Family from its name and (for polynomials) degree; the message says what is wrong.
    pub fn from_name(name: &str, degree: Option<u8>) -> Result<Family, String> {
        let f = match name {
            "zero" => Family::Zero,
            "polynomial" => {
                let d = degree.ok_or("family 'polynomial' needs 'degree'")?;
                if d as usize >= MAX_COEF_PARAMS {
                    return Err(format!("polynomial degree {d} exceeds the maximum 7"));
                }
                Family::Polynomial { degree: d }
            }
            "power" => Family::Power,
            "saturating" => Family::Saturating,
            "pole_polynomial" => {
                let d = degree.ok_or("family 'pole_polynomial' needs 'degree'")?;
                if d as usize + 3 > MAX_COEF_PARAMS {
                    return Err(format!(
                        "pole_polynomial degree {d} exceeds the maximum {}",
                        MAX_COEF_PARAMS - 3
                    ));
                }
                Family::PolePolynomial { degree: d }
            }
            other => {
                return Err(format!(
                    "unknown family '{other}' (known: zero, polynomial, power, saturating, pole_polynomial)"
                ))
            }
        };
        if degree.is_some()
            && !matches!(f, Family::Polynomial { .. } | Family::PolePolynomial { .. })
        {
            return Err(format!("'degree' is only for polynomials, not '{name}'"));
        }
        Ok(f)
    }

    /// Number of parameters.
    pub fn n_params(&self) -> usize {
        match self {
            Family::Zero => 0,
            Family::Polynomial { degree } => *degree as usize + 1,
            Family::Power => 3,
            Family::Saturating => 2,
            Family::PolePolynomial { degree } => *degree as usize + 3,
        }
    }

    /// Name of parameter `i` (`c0`.., `a`, `e0`, `b`, `e_c`).
    pub fn param_name(&self, i: usize) -> String {
        match self {
            Family::Zero => String::new(),
            Family::Polynomial { .. } => format!("c{i}"),
            Family::Power => ["a", "e0", "b"][i].to_string(),
            Family::Saturating => ["a", "e_c"][i].to_string(),
            Family::PolePolynomial { .. } => match i {
                0 => "a".into(),
                1 => "e0".into(),
                _ => format!("c{}", i - 2),
            },
        }
    }

    /// Whether parameter `i` multiplies the whole function (an amplitude: carries the
    /// coefficient's unit) rather than shaping it (dimensionless).
    pub fn is_amplitude(&self, i: usize) -> bool {
        match self {
            Family::Zero => false,
            Family::Polynomial { .. } => true,
            Family::Power | Family::Saturating => i == 0,
            Family::PolePolynomial { .. } => i != 1,
        }
    }

    /// Parameter constraints a law file must satisfy: `Some(msg)` if `p[i]` is impossible.
    pub fn check_param(&self, i: usize, v: f64) -> Option<&'static str> {
        match (self, i) {
            (Family::Power, 1) if v <= 0.0 => {
                Some("e0 must be > 0 (A would be singular at |E| = 0)")
            }
            (Family::Saturating, 1) if v <= 0.0 => Some("e_c must be > 0"),
            (Family::PolePolynomial { .. }, 1) if v <= 0.0 => {
                Some("e0 must be > 0 (A would be singular at |E| = 0)")
            }
            _ => None,
        }
    }
}

/// One coefficient function A_k(|E|): a family and its parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coef {
    /// The family.
    pub family: Family,
    /// Parameters, first `family.n_params()` used.
    pub p: [f64; MAX_COEF_PARAMS],
}

impl Coef {
    /// The zero coefficient.
    pub const ZERO: Coef = Coef {
        family: Family::Zero,
        p: [0.0; MAX_COEF_PARAMS],
    };

    /// A coefficient from a family and its parameters (`params.len()` must equal
    /// `family.n_params()`; extra entries are ignored, missing ones are zero).
    pub fn new(family: Family, params: &[f64]) -> Coef {
        let mut p = [0.0; MAX_COEF_PARAMS];
        for (d, s) in p.iter_mut().zip(params.iter()).take(family.n_params()) {
            *d = *s;
        }
        Coef { family, p }
    }

    /// A constant coefficient (degree-0 polynomial).
    pub fn constant(c: f64) -> Coef {
        Coef::new(Family::Polynomial { degree: 0 }, &[c])
    }

    /// Value at strain magnitude `x` >= 0.
    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let p = &self.p;
        match self.family {
            Family::Zero => 0.0,
            Family::Polynomial { degree } => {
                // Horner
                let mut v = 0.0;
                for i in (0..=degree as usize).rev() {
                    v = v * x + p[i];
                }
                v
            }
            Family::Power => p[0] * (x + p[1]).powf(p[2]),
            Family::Saturating => p[0] / (1.0 + x / p[1]),
            Family::PolePolynomial { degree } => {
                let mut v = 0.0;
                for i in (0..=degree as usize).rev() {
                    v = v * x + p[i + 2];
                }
                p[0] / (x + p[1]) + v
            }
        }
    }

    /// Derivative dA/dx of the value with respect to the strain magnitude at `x` >= 0 (for
    /// the law's tangent stiffness, which bounds the time step).
    #[inline]
    pub fn deriv(&self, x: f64) -> f64 {
        let p = &self.p;
        match self.family {
            Family::Zero => 0.0,
            Family::Polynomial { degree } => poly_deriv(&p[..=degree as usize], x),
            Family::Power => p[0] * p[2] * (x + p[1]).powf(p[2] - 1.0),
            Family::Saturating => {
                let q = 1.0 + x / p[1];
                -p[0] / (p[1] * q * q)
            }
            Family::PolePolynomial { degree } => {
                let q = x + p[1];
                -p[0] / (q * q) + poly_deriv(&p[2..=degree as usize + 2], x)
            }
        }
    }

    /// Derivative of the value with respect to each parameter at `x` (for the delta-method
    /// bands of the fit report); entries beyond `n_params` are zero.
    pub fn dparams(&self, x: f64) -> [f64; MAX_COEF_PARAMS] {
        let p = &self.p;
        let mut g = [0.0; MAX_COEF_PARAMS];
        match self.family {
            Family::Zero => {}
            Family::Polynomial { degree } => {
                let mut xi = 1.0;
                for gi in g.iter_mut().take(degree as usize + 1) {
                    *gi = xi;
                    xi *= x;
                }
            }
            Family::Power => {
                let base = x + p[1];
                let v = base.powf(p[2]);
                g[0] = v;
                g[1] = p[0] * p[2] * base.powf(p[2] - 1.0);
                g[2] = p[0] * v * base.ln();
            }
            Family::Saturating => {
                let q = 1.0 + x / p[1];
                g[0] = 1.0 / q;
                g[1] = p[0] * x / (p[1] * p[1] * q * q);
            }
            Family::PolePolynomial { degree } => {
                let q = x + p[1];
                g[0] = 1.0 / q;
                g[1] = -p[0] / (q * q);
                let mut xi = 1.0;
                for gi in g.iter_mut().skip(2).take(degree as usize + 1) {
                    *gi = xi;
                    xi *= x;
                }
            }
        }
        g
    }
}

/// d/dx of sum_i c_i x^i (Horner).
#[inline]
fn poly_deriv(c: &[f64], x: f64) -> f64 {
    let mut v = 0.0;
    for i in (1..c.len()).rev() {
        v = v * x + i as f64 * c[i];
    }
    v
}
