//! Simple, documented constitutive laws for the solver's tests and the benchmark, so that the
//! SPH core can be checked independently of the fitted Yuu-Umekage law. Conventions as in
//! [`crate::law`]: stress in Pa, compression positive.

use nalgebra::Matrix3;

use crate::law::{ClampCounts, ConstitutiveLaw};

/// A granular-like test law: the paper's state equation (PHYSICS.md section 5) as the
/// isotropic stress plus a small linear-elastic deviatoric part,
/// `sigma = P(rho) I - 2 G dev(E)`, `P = gamma (rho - rho_0)/(rho_max - rho)` for
/// rho > rho_0 and 0 below (no tension). An extension (E > 0) gives a tensile deviator,
/// hence the minus sign with compression-positive stress. Sound speed: the longitudinal
/// speed `sqrt(dP/drho + 4 G / (3 rho))` with dP/drho of Eq. 26 at every density
/// (so loose material still has a finite signal speed for the Courant condition).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateEquationLaw {
    /// Stiffness gamma of the state equation, Pa (the paper: about 200 kPa).
    pub gamma: f64,
    /// Density below which the material is stress free and strain-memory free, kg/m^3.
    pub rho_0: f64,
    /// Maximum packing density, kg/m^3.
    pub rho_max: f64,
    /// Shear modulus G of the deviatoric part, Pa (0 gives a pure pressure law).
    pub shear_modulus: f64,
}

impl StateEquationLaw {
    /// Glass beads of 2500 kg/m^3 between packing 0.6 (rho_0 = 1500) and 0.64
    /// (rho_max = 1600), gamma = 200 kPa, G = 0 (pressure only).
    pub fn glass_beads() -> Self {
        StateEquationLaw {
            gamma: 2.0e5,
            rho_0: 1500.0,
            rho_max: 1600.0,
            shear_modulus: 0.0,
        }
    }

    /// dP/drho of the state equation (Eq. 26 squared).
    pub fn dp_drho(&self, rho: f64) -> f64 {
        let g = self.rho_max - rho;
        self.gamma * (self.rho_max - self.rho_0) / (g * g)
    }
}

impl ConstitutiveLaw for StateEquationLaw {
    fn stress(
        &self,
        e: &Matrix3<f64>,
        _d: &Matrix3<f64>,
        rho_b: f64,
        clamps: &mut ClampCounts,
    ) -> Matrix3<f64> {
        clamps.evaluations += 1;
        let p = self.pressure(rho_b);
        let mut s = Matrix3::identity() * p;
        if self.shear_modulus != 0.0 {
            let dev = e - Matrix3::identity() * (e.trace() / 3.0);
            s -= dev * (2.0 * self.shear_modulus);
        }
        s
    }
    fn pressure(&self, rho_b: f64) -> f64 {
        if rho_b <= self.rho_0 {
            0.0
        } else {
            self.gamma * (rho_b - self.rho_0) / (self.rho_max - rho_b)
        }
    }
    fn sound_speed(&self, rho_b: f64) -> f64 {
        (self.dp_drho(rho_b) + 4.0 * self.shear_modulus / (3.0 * rho_b)).sqrt()
    }
    fn rho_0(&self) -> f64 {
        self.rho_0
    }
    fn rho_max(&self) -> f64 {
        self.rho_max
    }
    fn has_rate_term(&self) -> bool {
        false
    }
}

/// A weakly compressible linear fluid, `sigma = c0^2 (rho - rho_ref) I` (tension allowed),
/// for smooth problems such as the convergence tests. No reset (rho_0 = 0) and no
/// practical maximum packing (rho_max = 100 rho_ref).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearFluid {
    /// Sound speed, m/s.
    pub c0: f64,
    /// Stress-free density, kg/m^3.
    pub rho_ref: f64,
}

impl ConstitutiveLaw for LinearFluid {
    fn stress(
        &self,
        _e: &Matrix3<f64>,
        _d: &Matrix3<f64>,
        rho_b: f64,
        clamps: &mut ClampCounts,
    ) -> Matrix3<f64> {
        clamps.evaluations += 1;
        Matrix3::identity() * self.pressure(rho_b)
    }
    fn pressure(&self, rho_b: f64) -> f64 {
        self.c0 * self.c0 * (rho_b - self.rho_ref)
    }
    fn sound_speed(&self, _rho_b: f64) -> f64 {
        self.c0
    }
    fn rho_0(&self) -> f64 {
        0.0
    }
    fn rho_max(&self) -> f64 {
        100.0 * self.rho_ref
    }
    fn has_rate_term(&self) -> bool {
        false
    }
}

/// A stress-free medium with a nominal signal speed `c` (m/s) for the time step: particles
/// move ballistically, which makes homogeneous deformations exactly affine (kinematics tests).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZeroStress {
    /// Nominal sound speed for the Courant condition, m/s.
    pub c: f64,
}

impl ConstitutiveLaw for ZeroStress {
    fn stress(
        &self,
        _e: &Matrix3<f64>,
        _d: &Matrix3<f64>,
        _rho_b: f64,
        clamps: &mut ClampCounts,
    ) -> Matrix3<f64> {
        clamps.evaluations += 1;
        Matrix3::zeros()
    }
    fn pressure(&self, _rho_b: f64) -> f64 {
        0.0
    }
    fn sound_speed(&self, _rho_b: f64) -> f64 {
        self.c
    }
    fn rho_0(&self) -> f64 {
        0.0
    }
    fn rho_max(&self) -> f64 {
        f64::MAX
    }
    fn has_rate_term(&self) -> bool {
        false
    }
}

/// A weakly compressible Newtonian fluid, `sigma = c0^2 (rho - rho_ref) I - 2 eta d`, with a
/// rate term (so it exercises the solver's rate-stress path): a sinusoidal shear wave decays
/// as exp(-(eta/rho) k^2 t).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViscousFluid {
    /// Sound speed, m/s.
    pub c0: f64,
    /// Stress-free density, kg/m^3.
    pub rho_ref: f64,
    /// Dynamic viscosity, Pa s.
    pub eta: f64,
}

impl ViscousFluid {
    fn linear(&self) -> LinearFluid {
        LinearFluid {
            c0: self.c0,
            rho_ref: self.rho_ref,
        }
    }
}

impl ConstitutiveLaw for ViscousFluid {
    fn stress(
        &self,
        _e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho_b: f64,
        clamps: &mut ClampCounts,
    ) -> Matrix3<f64> {
        clamps.evaluations += 1;
        Matrix3::identity() * self.pressure(rho_b) - d * (2.0 * self.eta)
    }
    // The equation of state is the linear fluid's: one definition.
    fn pressure(&self, rho_b: f64) -> f64 {
        self.linear().pressure(rho_b)
    }
    fn sound_speed(&self, rho_b: f64) -> f64 {
        self.linear().sound_speed(rho_b)
    }
    fn rho_0(&self) -> f64 {
        self.linear().rho_0()
    }
    fn rho_max(&self) -> f64 {
        self.linear().rho_max()
    }
    fn has_rate_term(&self) -> bool {
        true
    }
}
