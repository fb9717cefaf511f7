//! A hand-written (NOT fitted) law for 200 um glass beads, for developing the solver until a
//! fitted law exists. Values are plausible, not measured:
//!
//! - state equation gutfraind_savage with gamma = 200 kPa (paper: ~200 kPa; Gutfraind & Savage
//!   190 kPa), rho_0 = 0.55 * 2500, rho_max = 0.64 * 2500 kg/m^3;
//! - isotropic-case A's (A3 = A5 = A6 = 0): A1 = a1/(|E| + e0), A2 = a2/(|E| + e0) with
//!   a2/a1 = 0.5 (lateral stress ratio K0 = A2/A1 = 0.5 in uniaxial strain, Jaky's 1 - sin 30deg),
//!   scaled so that the mean stress of isotropic compression from rho_0 to 0.6 rho_p equals
//!   P(rho) (the gauge of section "Reading of f and alpha"); e0 = 0.005;
//! - A4 = a4/(|E| + e0) with a4 chosen so that simple shear of 0.8 at 0.6 rho_p gives the stress
//!   ratio |S_xy|/p = tan 30deg (friction-like: the ratio is bounded and set by the pressure);
//! - B1 = B2 = 1 (a weak rate stiffening: about +7 % of p at 10 1/s).

use super::family::{Coef, Family};
use super::state::{StateEquation, StateForm};
use super::yuu_umekage::{LawOptions, Validity, YuuUmekage};

/// The hand-written glass-bead law (status "handwritten" in its file).
pub fn glass_200um() -> YuuUmekage {
    let rho_p = 2500.0;
    let state = StateEquation {
        form: StateForm::GutfraindSavage,
        gamma: 2.0e5,
        rho_0: 0.55 * rho_p,
        rho_max: 0.64 * rho_p,
        shape: 0.0,
    };
    let e0 = 0.005;
    // Isotropic compression rho_0 -> rho: E = e I (compression positive e > 0 after the sign),
    // |E| = sqrt(3) e, mean stress = P (A1 + 2 A2) e. Require (A1 + 2A2) e = 1 at 0.6 rho_p.
    let rho = 0.6 * rho_p;
    let s = (state.rho_0 / rho).powf(1.0 / 3.0);
    let e = (1.0 / (s * s) - 1.0) / 2.0;
    let x = 3f64.sqrt() * e;
    let sum = (x + e0) / e; // a1 + 2 a2
    let a1 = sum / 2.0;
    let a2 = 0.5 * a1;
    let p = |a: f64| Coef::new(Family::Power, &[a, e0, -1.0]);
    let mut law = YuuUmekage {
        options: LawOptions::default(),
        state,
        alpha: state.gamma,
        a: [p(a1), p(a2), Coef::ZERO, p(1.0), Coef::ZERO, Coef::ZERO],
        b1: 1.0,
        b2: 1.0,
        grain_diameter: 200e-6,
        gravity: 9.81,
        validity: Validity {
            strain: [0.0, 0.5],
            rho_b: [state.rho_0, state.rho_cap()],
            rate: [0.0, 100.0],
        },
        yield_cap: None,
        plasticity: None,
    };
    // A4: the shear rows are linear in a4 and the normal rows do not depend on it, so scale a4
    // to give |S_xy|/p = tan 30deg in the design state of [`SHEAR_DESIGN`].
    let ratio = simple_shear_ratio(&law, SHEAR_DESIGN);
    law.a[3].p[0] = 30f64.to_radians().tan() / ratio;
    law
}

/// Shear strain gamma of the design state for A4: simple shear of amount gamma applied to an
/// isotropic compression from rho_0 to 0.6 rho_p.
pub const SHEAR_DESIGN: f64 = 0.8;

/// |S_xy| / p of `law` after simple shear `g` on top of isotropic compression from rho_0 to
/// 1500 kg/m^3 (no rate term).
pub fn simple_shear_ratio(law: &YuuUmekage, g: f64) -> f64 {
    use super::{ClampCounts, ConstitutiveLaw};
    use nalgebra::Matrix3;
    let rho = 1500.0;
    let s = (law.rho_0() / rho).powf(1.0 / 3.0);
    let f = Matrix3::new(1.0, g, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0) * s;
    let fi = f.try_inverse().unwrap_or_else(Matrix3::identity);
    let e = (Matrix3::identity() - fi.transpose() * fi) * 0.5;
    let mut c = ClampCounts::default();
    let p = law
        .unbounded()
        .stress_parts(&e, &Matrix3::zeros(), rho, &mut c);
    p.static_stress[(0, 1)].abs() / (p.static_stress.trace() / 3.0)
}
