//! Constitutive laws for the granular phase (pure: no I/O).
//!
//! The SPH solver sees a law only through [`ConstitutiveLaw`]; the Yuu & Umekage law fitted
//! from DEM data is one implementation. Conventions: stress in Pa, compression positive;
//! `e` is the Eulerian Almansi strain, `d` the rate of deformation (l + l^T)/2 in 1/s.

use nalgebra::Matrix3;

use tension::{clip_tension, compressive};

pub mod family;
pub mod file;
pub mod handwritten;
pub mod mu_i;
pub mod registry;
pub mod rules;
pub mod state;
pub mod tension;
pub mod yield_cap;
pub mod yuu_umekage;

pub use family::{Coef, Family};
pub use file::{LawFile, LawFileError};
pub use mu_i::{MuI, MuOfI};
pub use registry::{AnyLaw, LawKind, LAW_TAGS};
pub use rules::{MaterialRules, StrainMemory, Tension};
pub use state::{StateEquation, StateForm};
pub use yield_cap::{CapAction, Lode, YieldCap, YieldCapFit};
pub use yuu_umekage::{
    LawOptions, Plasticity, ShearCoupling, ShearRate, ShearRows, StrainNorm, StrainSign, Units,
    Validity, YuuUmekage,
};

/// How often an evaluation left the law's validity ranges and was clamped. Counted per
/// evaluation so the solver can report the fraction of clamped evaluations.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ClampCounts {
    /// Evaluations with |E| outside the fitted range.
    pub strain: u64,
    /// Evaluations with rho_b outside the fitted range (including the rho_max clamp).
    pub density: u64,
    /// Evaluations with |D| outside the fitted range.
    pub rate: u64,
    /// Total evaluations.
    pub evaluations: u64,
    /// Stresses the yield cap changed (deviator scaled onto the cone, or a mean tension set
    /// to zero); counted by [`ConstitutiveLaw::admissible`] (absent in older outputs: 0).
    #[serde(default)]
    pub yield_cap: u64,
}

impl ClampCounts {
    /// Add another counter into this one.
    pub fn merge(&mut self, o: &ClampCounts) {
        self.strain += o.strain;
        self.density += o.density;
        self.rate += o.rate;
        self.evaluations += o.evaluations;
        self.yield_cap += o.yield_cap;
    }
}

/// What [`ConstitutiveLaw::project_state`] did to one stored state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateAction {
    /// Unchanged.
    Kept,
    /// Set to the law's unloaded state (the printed law's reset at rho_0).
    Reset,
    /// Brought back to the law's fitted strain range.
    Capped,
    /// Returned onto the yield surface (the stored strain is the elastic part).
    Returned,
}

/// The printed law's rule on a stored strain after a step: reset at or below the law's reset
/// density, otherwise brought back to the fitted range when `rules.strain_memory` asks for it
/// (the default of [`ConstitutiveLaw::project_state`], shared with laws that add to it).
#[inline]
pub fn printed_project_state<L: ConstitutiveLaw + ?Sized>(
    law: &L,
    e: &mut Matrix3<f64>,
    rho: f64,
    rules: &MaterialRules,
) -> StateAction {
    if rho <= law.reset_density() {
        *e = Matrix3::zeros();
        StateAction::Reset
    } else if rules.strain_memory == StrainMemory::CapAtFittedRange && law.cap_strain(e) {
        StateAction::Capped
    } else {
        StateAction::Kept
    }
}

/// A constitutive law as the solver uses it. One evaluation is a small fixed-size computation
/// that must not allocate: it runs inside the SPH inner loop.
pub trait ConstitutiveLaw: Send + Sync {
    /// Total stress (static + rate part), Pa, compression positive, symmetric.
    fn stress(
        &self,
        e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho_b: f64,
        clamps: &mut ClampCounts,
    ) -> Matrix3<f64>;
    /// State-equation pressure P(rho_b), Pa (zero at and below rho_0).
    fn pressure(&self, rho_b: f64) -> f64;
    /// Sound speed sqrt(dP/drho) at rho_b, m/s; used by the Courant time step.
    fn sound_speed(&self, rho_b: f64) -> f64;
    /// Speed of the fastest small-amplitude wave of the law at strain `e` and density `rho_b`,
    /// m/s: the Courant time step (Eq. 25) and the artificial viscosity use it. The default is
    /// the state equation's sound speed (Eq. 26); a law whose strain terms are stiffer than its
    /// state equation must return the larger speed, or an explicit step is unstable.
    fn wave_speed(&self, e: &Matrix3<f64>, rho_b: f64) -> f64 {
        let _ = e;
        self.sound_speed(rho_b)
    }
    /// [`ConstitutiveLaw::stress`] and [`ConstitutiveLaw::wave_speed`] at the same state in
    /// one call (a law may share work between them); must return the same numbers as the
    /// two calls. The default makes the two calls.
    fn stress_and_wave_speed(
        &self,
        e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho_b: f64,
        clamps: &mut ClampCounts,
    ) -> (Matrix3<f64>, f64) {
        (self.stress(e, d, rho_b, clamps), self.wave_speed(e, rho_b))
    }
    /// Bring a stored strain back to the largest magnitude the law was fitted on, keeping its
    /// direction; true if it was changed. The default keeps every strain. (Beyond the fitted
    /// range the law evaluates at the range's end anyway, so a larger stored strain changes no
    /// stress; it only grows without bound in a steadily sheared, never loosened region.)
    fn cap_strain(&self, e: &mut Matrix3<f64>) -> bool {
        let _ = e;
        false
    }
    /// The nearest stress the material can carry: the law's frictional yield cap applied to a
    /// stress it returned (after any tension cutoff), counted in `clamps.yield_cap` when it
    /// acts. The default (no cap) returns `s` unchanged.
    fn admissible(&self, s: &Matrix3<f64>, clamps: &mut ClampCounts) -> Matrix3<f64> {
        let _ = clamps;
        *s
    }
    /// The stress the material carries at its stored state, with the wave speed there: what
    /// the solver's law pass uses. `e` is the stored state (the transported strain), `rho_eval`
    /// the density the law evaluates at (clamped below rho_max by the solver), `rho` the
    /// particle's density. The default is the printed law's reading: no strain memory at or
    /// below rho_0, the law's stress, the tension cutoff when `rules` ask for it, then
    /// [`ConstitutiveLaw::admissible`].
    #[inline]
    fn carried_stress(
        &self,
        e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho_eval: f64,
        rho: f64,
        rules: &MaterialRules,
        clamps: &mut ClampCounts,
    ) -> (Matrix3<f64>, f64) {
        let e_eff = if rho <= self.reset_density() {
            Matrix3::zeros()
        } else {
            *e
        };
        let (mut s, c) = self.stress_and_wave_speed(&e_eff, d, rho_eval, clamps);
        if rules.tension == Tension::Cutoff && !compressive(&s) {
            s = clip_tension(&s);
        }
        // The yield cap after the cutoff: clipping tension can raise q/p.
        (self.admissible(&s, clamps), c)
    }
    /// The fastest wave at the stored state `e` (as [`ConstitutiveLaw::carried_stress`] sees
    /// it), for the Courant step; the default evaluates at zero strain at or below rho_0.
    #[inline]
    fn carried_wave_speed(&self, e: &Matrix3<f64>, rho_eval: f64, rho: f64) -> f64 {
        if rho <= self.reset_density() {
            self.wave_speed(&Matrix3::zeros(), rho_eval)
        } else {
            self.wave_speed(e, rho_eval)
        }
    }
    /// The stored state the Almansi transport dE/dt = d - l^T E - E l acts on at density
    /// `rho`; the default (the printed law) transports no memory at or below rho_0.
    #[inline]
    fn transported(&self, e: &Matrix3<f64>, rho: f64) -> Matrix3<f64> {
        if rho <= self.reset_density() {
            Matrix3::zeros()
        } else {
            *e
        }
    }
    /// The law's rules on its stored state after every completed step, at the particle's
    /// density `rho` and rate of deformation `d` (from the last evaluation). The default is the
    /// printed law's: the strain is reset at or below rho_0, otherwise brought back to the
    /// fitted range when `rules.strain_memory` asks for it. Returns what it did.
    #[inline]
    fn project_state(
        &self,
        e: &mut Matrix3<f64>,
        rho: f64,
        d: &Matrix3<f64>,
        rules: &MaterialRules,
    ) -> StateAction {
        let _ = d;
        printed_project_state(self, e, rho, rules)
    }
    /// Density at or below which the stored state is reset (no memory), kg/m^3; the
    /// defaults above use it. The printed law's: rho_0.
    fn reset_density(&self) -> f64 {
        self.rho_0()
    }
    /// Density below which the printed law carries no strain memory (reset rule), kg/m^3;
    /// every law's stress vanishes at and below it (the jamming density of its state equation).
    fn rho_0(&self) -> f64;
    /// Maximum packing density; the solver clamps below it, kg/m^3.
    fn rho_max(&self) -> f64;
    /// Whether the law has a rate (strain-rate) stress; without one the solver skips it.
    fn has_rate_term(&self) -> bool;
}
