//! The Yuu & Umekage constitutive law (PHYSICS.md section 4, paper Eqs. 15-24).
//!
//! Static stress, x = |E|, A_k = A_k(x), s = strain sign (see [`StrainSign`]), E' = s E:
//!
//! ```text
//! S_xx = f(rho) alpha [A1 E'_xx + A2 (E'_yy + E'_zz) + A3 (E'_xy + E'_xz)]      (15-17, cyclic)
//! tau  = |S_xx + S_yy + S_zz| / 2                                                (22)
//! S_xy = f(rho) tau   [A4 E'_xy + A5 E'_xz + A6 E'_zy]                            (18)
//! S_yz = f(rho) tau   [A4 E'_yz + A5 E'_yx + A6 E'_xz]                            (19)
//! S_zx = f(rho) tau   [A4 E'_zx + A5 E'_zy + A6 E'_yx]                            (20)
//! ```
//! Rate stress (Eqs. 23-24), gd = strain-rate tensor (see [`ShearRate`]):
//! `S_pd,ii = -B1 sqrt(D_p/g) gd_ii tau`, `S_pd,ij = -B2 sqrt(D_p/g) gd_ij tau` (i != j).
//!
//! **Reading of f and alpha (the gauge).** f(rho) is the state equation's shape, and the product
//! f alpha is the state-equation pressure: with the default [`Units::AlphaCarriesPa`],
//! f = P(rho)/gamma is dimensionless and alpha = gamma (Pa), all A_k dimensionless; with
//! [`Units::FCarriesPa`], f = P(rho) in Pa, alpha = 1 and A4..A6 carry 1/Pa. Either way the
//! normal rows are P(rho) times a dimensionless bracket: the state equation sets the stress
//! level from the density, the bracket sets its direction and its dependence on strain. Only
//! products gamma * A1..A3 (normal rows) are identified by stress data; the gauge is fixed by
//! tying alpha to gamma as above and by fitting gamma to the isotropic-compression mean stress
//! (P is then the mean stress of isotropic compression, so the sound speed sqrt(dP/drho) is a
//! physical wave speed). The shear rows are invariant under that gauge.
//!
//! **Zero stress at E = 0.** As written, the law carries no stress at E = 0 at any density. With
//! the reset rule (E = 0 whenever rho <= rho_0) a packing above rho_0 always carries the strain
//! it accumulated since it crossed rho_0, so this is consistent provided the strain fed to the
//! fit is measured from that crossing (see `calibrate::reref`). P(rho) enters only through f.
//!
//! **Objectivity.** The lab-frame law is not isotropic: A3, A5, A6 couple shear and normal parts,
//! and even with A3 = A5 = A6 = 0 it is invariant only under the cubic group (axis permutations
//! and reflections), unless A1 = A2 and A4 = 0 (a pure pressure) with B1 = B2.

use super::family::Coef;
use super::rules::{MaterialRules, Tension};
use super::state::StateEquation;
use super::tension::{clip_tension, compressive};
use super::yield_cap::{lode_sin3, CapAction, YieldCap};
use super::{printed_project_state, ClampCounts, ConstitutiveLaw, StateAction};
use nalgebra::Matrix3;

/// How the strain magnitude |E| is measured (the fit and the solver must agree).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StrainNorm {
    /// sqrt(E_ij E_ij) (default: smooth, cheap, rotation invariant).
    #[default]
    Frobenius,
    /// Largest absolute principal strain (rotation invariant; not smooth where eigenvalues cross).
    MaxPrincipal,
}

/// Which tensor gamma_dot in Eqs. 23-24 is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShearRate {
    /// gamma_dot = d = (l + l^T)/2 (default).
    #[default]
    RateOfDeformation,
    /// Engineering shear rate: gamma_dot_ij = 2 d_ij for i != j, d_ii on the diagonal.
    Engineering,
}

/// Where the Pa of the static stress lives (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Units {
    /// f = P/gamma dimensionless, alpha = gamma in Pa, A1..A6 dimensionless (default).
    #[default]
    AlphaCarriesPa,
    /// f = P in Pa, alpha = 1 dimensionless, A4..A6 amplitudes in 1/Pa.
    FCarriesPa,
}

/// Sign with which the Almansi strain enters the static stress (the stress is always
/// compression positive).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StrainSign {
    /// E' = -E: compressive strain positive, as the stress (soil-mechanics convention), so a
    /// stiff material has positive A1 + 2 A2 and positive A4 (default).
    #[default]
    CompressionPositive,
    /// E' = E: Eqs. 15-20 literally with the tension-positive Almansi tensor; a stiff material
    /// then has negative A's.
    TensionPositive,
}

/// How the cross-coupling terms (A3 in the normal rows, A5 and A6 in the shear rows) see the
/// sign of the shear strains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShearCoupling {
    /// As printed (Eqs. 15-20): A3 (E'_xy + E'_xz), A5 E'_xz, A6 E'_zy. A normal stress then
    /// changes sign with the sense of a shear, so the law is not invariant under a mirror
    /// reflection of the axes: shearing one way compresses, the other way pulls.
    #[default]
    Signed,
    /// Invariant under reflections of each axis: A3 -(|E'_xy| + |E'_xz|) (shear of either sense
    /// adds the same normal stress: dilatancy), and in the shear rows
    /// sgn(E'_xy) (A5 |E'_xz| + A6 |E'_zy|) (cyclic), with sgn smoothed as E'_xy / max(|E'_xy|, 1e-3)
    /// so the stress stays continuous. Identical to `signed` on loadings whose shear strains
    /// are all negative in E' (positive in E for compression_positive), e.g. simple shear with
    /// a positive rate.
    ReflectionSymmetric,
}

/// The factor in front of tau in the shear rows (Eqs. 18-20).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShearRows {
    /// As printed: S_xy = f(rho) tau [A4 E'_xy + ...]. With f the state equation's shape
    /// (zero at rho_0) the shear stress grows like P^2 and the ratio S_xy / tau like f: the
    /// material loses its friction as the pressure falls (a 15 mm pile, ~200 Pa, has f ~ 0.003).
    #[default]
    FTau,
    /// S_xy = tau [A4 E'_xy + ...]: the shear rows are proportional to the pressure level tau
    /// alone, A4..A6 dimensionless in either units option, and the mobilised friction S_xy / tau
    /// a function of the strain only, as in the DEM shear runs (28-30 deg at 9-110 kPa).
    Tau,
    /// The objective (isotropic) reading: S_ij = f alpha (A1 - A2) E'_ij for i != j, the
    /// off-diagonal rows of the normal rows' own tensor form f alpha [(A1 - A2) E' + A2 tr(E') I],
    /// and the A3 base an invariant, -|dev E'| in every normal row (Reynolds dilatancy: shear
    /// at constant volume builds pressure). A4..A6 do not enter (fix them in a fit). The static
    /// stress is then an isotropic function of E (it commutes with rotations), so a simple
    /// shear is as stiff as the pure shear it is in its principal frame: the printed rows give a
    /// shear mode 10-100x softer than the normal deviator at the same strain (docs/law.md), which
    /// a heap's slope loads. The rate stress is objective too: -sqrt(D_p/g) tau (B1 tr(d)/3 I
    /// + B2 dev d), B1 on the volumetric and B2 on the deviatoric rate (`shear_rate` unused).
    Isotropic,
}

/// Smoothing strain of the sign in [`ShearCoupling::ReflectionSymmetric`].
pub const SIGN_SMOOTHING: f64 = 1e-3;

/// Every open choice of the law, written into the law file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LawOptions {
    /// |E| norm.
    pub strain_norm: StrainNorm,
    /// Shear-rate convention of Eqs. 23-24.
    pub shear_rate: ShearRate,
    /// Units convention of f, alpha and A4..A6.
    pub units: Units,
    /// Sign of the strain in Eqs. 15-20.
    pub strain_sign: StrainSign,
    /// Sign convention of the cross-coupling terms (absent in older law files: `signed`).
    #[serde(default)]
    pub shear_coupling: ShearCoupling,
    /// Factor of tau in the shear rows (absent in older law files: `f_tau`, as printed).
    #[serde(default)]
    pub shear_rows: ShearRows,
}

/// Ranges the law was fitted on; evaluation outside them clamps and counts.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Validity {
    /// [min, max] of |E|.
    pub strain: [f64; 2],
    /// [min, max] of rho_b, kg/m^3.
    pub rho_b: [f64; 2],
    /// [min, max] of |D| (Frobenius), 1/s.
    pub rate: [f64; 2],
}

impl Validity {
    /// No limits (used while fitting).
    pub const UNBOUNDED: Validity = Validity {
        strain: [0.0, f64::INFINITY],
        rho_b: [0.0, f64::INFINITY],
        rate: [0.0, f64::INFINITY],
    };
}

/// The Yuu & Umekage law with its coefficients. Small and `Copy`: evaluation never allocates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YuuUmekage {
    /// Open choices.
    pub options: LawOptions,
    /// State equation P(rho).
    pub state: StateEquation,
    /// Scaling factor alpha (Pa under `alpha_carries_pa`, 1 under `f_carries_pa`).
    pub alpha: f64,
    /// A1..A6.
    pub a: [Coef; 6],
    /// Rate coefficient of the normal components (Eq. 23), dimensionless.
    pub b1: f64,
    /// Rate coefficient of the shear components (Eq. 24), dimensionless.
    pub b2: f64,
    /// Grain diameter D_p, m.
    pub grain_diameter: f64,
    /// Gravity g in (D_p/g)^0.5, m/s^2.
    pub gravity: f64,
    /// Validity ranges.
    pub validity: Validity,
    /// Frictional yield cap applied by [`ConstitutiveLaw::admissible`] (None: no cap). Never
    /// part of [`YuuUmekage::stress_parts`]: the fit sees the law as printed.
    pub yield_cap: Option<YieldCap>,
    /// Elasto-plastic reading (None: the printed reset at rho_0 and no return). Needs the cap.
    pub plasticity: Option<Plasticity>,
}

/// The elasto-plastic reading of the law (PHYSICS.md section 4; absent from a law file: the
/// law as printed). The stored strain is read as the elastic part: after every step, a strain
/// whose static stress lies beyond the yield cap has its deviator scaled (at fixed volumetric
/// part) until the stress lies on the cap, so material that flowed keeps the stress ratio of
/// its yield surface when it stops, instead of a strain that keeps growing while the stress
/// is capped. The memory is reset only in the disconnected state, at or below
/// `reset_density` (at most rho_0: between the two the law carries no stress but keeps its
/// strain, so material that dilates slightly while it flows is frictional again as soon as
/// it is recompressed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plasticity {
    /// Density at or below which the stored strain is reset, kg/m^3 (<= rho_0).
    pub reset_density: f64,
}

/// The root of `h` on [0, 1] by regula falsi with the Illinois modification, given h(0) =
/// `f0` < 0 < `f1` = h(1): stops at |h| <= [`RETURN_TOLERANCE`], a bracket of 1e-15 or
/// `iters` iterations.
fn illinois(h: impl Fn(f64) -> f64, f0: f64, f1: f64, iters: usize) -> f64 {
    let (mut a, mut fa, mut b, mut fb) = (0.0f64, f0, 1.0f64, f1);
    let mut side = 0i8;
    let mut c = a;
    for _ in 0..iters {
        c = (a * fb - b * fa) / (fb - fa);
        let fc = h(c);
        if fc.abs() <= RETURN_TOLERANCE || (b - a) <= 1e-15 {
            break;
        }
        if fc > 0.0 {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    c
}

/// What the invariant shortcut of the return found.
#[derive(Debug, Clone, Copy, PartialEq)]
enum IsoReturn {
    /// The stress is inside the cap: nothing to return.
    Inside,
    /// The scale factor of the deviator that puts the stress on the cap.
    Root(f64),
    /// The shortcut does not apply; use the general return.
    NotApplicable,
}

/// Tolerance of the return: |q - M p| / (q + M |p|) after it.
pub const RETURN_TOLERANCE: f64 = 1e-10;

/// Static stress, rate stress and the scale tau of one evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StressParts {
    /// Static (strain) stress, Pa.
    pub static_stress: Matrix3<f64>,
    /// Rate stress, Pa.
    pub rate_stress: Matrix3<f64>,
    /// tau of Eq. 22, Pa.
    pub tau: f64,
}

/// The cross-coupling strain entries for E' (already sign-adjusted): for each normal row i the
/// A3 base (E'_ij + E'_ik), and for each shear row (xy, yz, zx) the A5 and A6 bases.
#[inline]
fn coupling_bases(es: &Matrix3<f64>, c: ShearCoupling) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let ee = |i: usize, j: usize| es[(i, j)];
    match c {
        ShearCoupling::Signed => (
            [
                ee(0, 1) + ee(0, 2),
                ee(1, 0) + ee(1, 2),
                ee(2, 0) + ee(2, 1),
            ],
            [ee(0, 2), ee(1, 0), ee(2, 1)],
            [ee(2, 1), ee(0, 2), ee(1, 0)],
        ),
        ShearCoupling::ReflectionSymmetric => {
            let m = |i: usize, j: usize| -ee(i, j).abs();
            let sg = |i: usize, j: usize| {
                let v = ee(i, j);
                -v / v.abs().max(SIGN_SMOOTHING)
            };
            let (sxy, syz, szx) = (sg(0, 1), sg(1, 2), sg(2, 0));
            (
                [m(0, 1) + m(0, 2), m(1, 0) + m(1, 2), m(2, 0) + m(2, 1)],
                [sxy * m(0, 2), syz * m(1, 0), szx * m(2, 1)],
                [sxy * m(2, 1), syz * m(0, 2), szx * m(1, 0)],
            )
        }
    }
}

/// The brackets of the normal rows (Eqs. 15-17) for coefficients `a`, strain E' `es` and A3
/// bases `c3`: row i = A1 E'_ii + A2 (E'_jj + E'_kk) + A3 c3_i.
#[inline]
fn normal_brackets(a: &[f64; 6], es: &Matrix3<f64>, c3: &[f64; 3]) -> [f64; 3] {
    let ee = |i: usize, j: usize| es[(i, j)];
    [
        a[0] * ee(0, 0) + a[1] * (ee(1, 1) + ee(2, 2)) + a[2] * c3[0],
        a[0] * ee(1, 1) + a[1] * (ee(2, 2) + ee(0, 0)) + a[2] * c3[1],
        a[0] * ee(2, 2) + a[1] * (ee(0, 0) + ee(1, 1)) + a[2] * c3[2],
    ]
}

/// (tr(t)/3 I, dev t): the volumetric and deviatoric parts of a strain or a rate.
#[inline]
fn split(t: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let (m, dev) = super::yield_cap::mean_and_deviator(t);
    (Matrix3::identity() * m, dev)
}

/// The cross-coupling bases of the options: [`coupling_bases`], or under
/// [`ShearRows::Isotropic`] the invariant A3 base -|dev E'| in every normal row and no A5, A6.
#[inline]
fn bases(es: &Matrix3<f64>, o: &LawOptions) -> ([f64; 3], [f64; 3], [f64; 3]) {
    match o.shear_rows {
        ShearRows::Isotropic => {
            let m = -split(es).1.norm();
            ([m; 3], [0.0; 3], [0.0; 3])
        }
        _ => coupling_bases(es, o.shear_coupling),
    }
}

impl YuuUmekage {
    /// A1..A6 at |E| = x; under the isotropic rows A4..A6 do not enter and are not evaluated.
    #[inline]
    fn coefficients_at(&self, x: f64) -> [f64; 6] {
        let n = if let ShearRows::Isotropic = self.options.shear_rows {
            3
        } else {
            6
        };
        std::array::from_fn(|k| if k < n { self.a[k].eval(x) } else { 0.0 })
    }

    /// The factor f(rho) of Eqs. 15-20 in the chosen units convention.
    #[inline]
    pub fn f(&self, rho: f64) -> f64 {
        match self.options.units {
            Units::AlphaCarriesPa => self.state.shape_value(rho),
            Units::FCarriesPa => self.state.pressure(rho),
        }
    }

    /// The density, strain magnitude and sign-adjusted strain E' the law evaluates at: the
    /// density clamped to the fitted range's top (or the cap below rho_max), counted, and only
    /// counted below the range but above rho_0 (the state equation is anchored at rho_0, so
    /// raising the density would invent stress in loose material); the strain scaled back onto
    /// the fitted range above it (direction kept, stress bounded), the A's evaluated at the
    /// range's lower end below it.
    #[inline]
    fn clamped_state(
        &self,
        e: &Matrix3<f64>,
        rho_b: f64,
        clamps: &mut ClampCounts,
    ) -> (f64, f64, Matrix3<f64>) {
        let v = &self.validity;
        let cap = v.rho_b[1].min(self.state.rho_cap());
        let mut rho = rho_b;
        if rho > cap {
            rho = cap;
            clamps.density += 1;
        } else if rho < v.rho_b[0] && rho > self.state.rho_0 {
            clamps.density += 1;
        }
        let mut x = self.strain_norm(e);
        let mut es = *e;
        if x > v.strain[1] {
            es *= v.strain[1] / x;
            x = v.strain[1];
            clamps.strain += 1;
        } else if x < v.strain[0] {
            x = v.strain[0];
            clamps.strain += 1;
        }
        if let StrainSign::CompressionPositive = self.options.strain_sign {
            es = -es;
        }
        (rho, x, es)
    }

    /// The factor of tau in the shear rows at density `rho` (f(rho), or 1: [`ShearRows`]).
    #[inline]
    pub fn shear_factor(&self, rho: f64) -> f64 {
        match self.options.shear_rows {
            ShearRows::FTau => self.f(rho),
            ShearRows::Tau => 1.0,
            ShearRows::Isotropic => 0.0,
        }
    }

    /// |E| in the chosen norm.
    #[inline]
    pub fn strain_norm(&self, e: &Matrix3<f64>) -> f64 {
        match self.options.strain_norm {
            StrainNorm::Frobenius => e.norm(),
            StrainNorm::MaxPrincipal => {
                let ev = e.symmetric_eigenvalues();
                ev.iter().fold(0.0f64, |m, v| m.max(v.abs()))
            }
        }
    }

    /// Static and rate parts, clamped to the validity ranges (counted in `clamps`).
    pub fn stress_parts(
        &self,
        e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho_b: f64,
        clamps: &mut ClampCounts,
    ) -> StressParts {
        clamps.evaluations += 1;
        let (rho, x, es) = self.clamped_state(e, rho_b, clamps);
        let a = self.coefficients_at(x);
        let (c3, c5, c6) = bases(&es, &self.options);
        let n = normal_brackets(&a, &es, &c3);
        self.parts_at(d, rho, &es, &a, &n, &c5, &c6, clamps)
    }

    /// The stress and [`YuuUmekage::tangent_wave_speed`] at the same strain and density in
    /// one evaluation: the clamps, the A_k(x) and the normal brackets are computed once.
    /// The same numbers as the two separate calls (the same helpers on the same values);
    /// clamps are counted as by the stress alone.
    pub fn stress_and_wave_speed(
        &self,
        e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho_b: f64,
        clamps: &mut ClampCounts,
    ) -> (Matrix3<f64>, f64) {
        clamps.evaluations += 1;
        let (rho, x, es) = self.clamped_state(e, rho_b, clamps);
        let a = self.coefficients_at(x);
        let (c3, c5, c6) = bases(&es, &self.options);
        let n = normal_brackets(&a, &es, &c3);
        let p = self.parts_at(d, rho, &es, &a, &n, &c5, &c6, clamps);
        let c = self.wave_speed_at(rho, x, &a, &n);
        (p.static_stress + p.rate_stress, c)
    }

    /// [`YuuUmekage::stress_parts`] after the clamps: density `rho`, strain E' `es`, the
    /// A_k at |E|, the normal brackets `n` and the A5, A6 bases.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn parts_at(
        &self,
        d: &Matrix3<f64>,
        rho: f64,
        es: &Matrix3<f64>,
        a: &[f64; 6],
        n: &[f64; 3],
        c5: &[f64; 3],
        c6: &[f64; 3],
        clamps: &mut ClampCounts,
    ) -> StressParts {
        let v = &self.validity;
        let f = self.f(rho);
        let fa = f * self.alpha;
        let ee = |i: usize, j: usize| es[(i, j)];
        let [sxx, syy, szz] = n.map(|n| fa * n);
        let tau = (sxx + syy + szz).abs() / 2.0;
        let (sxy, syz, szx) = if let ShearRows::Isotropic = self.options.shear_rows {
            let g = fa * (a[0] - a[1]);
            (g * ee(0, 1), g * ee(1, 2), g * ee(2, 0))
        } else {
            let ft = self.shear_factor(rho) * tau;
            (
                ft * (a[3] * ee(0, 1) + a[4] * c5[0] + a[5] * c6[0]),
                ft * (a[3] * ee(1, 2) + a[4] * c5[1] + a[5] * c6[1]),
                ft * (a[3] * ee(2, 0) + a[4] * c5[2] + a[5] * c6[2]),
            )
        };
        let static_stress = Matrix3::new(sxx, sxy, szx, sxy, syy, syz, szx, syz, szz);

        let mut rate_stress = Matrix3::zeros();
        if self.has_rate_term() && tau > 0.0 {
            let mut ds = *d;
            let dn = d.norm();
            if dn > v.rate[1] {
                ds *= v.rate[1] / dn;
                clamps.rate += 1;
            } else if dn < v.rate[0] {
                clamps.rate += 1;
            }
            let c = (self.grain_diameter / self.gravity).sqrt() * tau;
            let off = match self.options.shear_rate {
                ShearRate::RateOfDeformation => 1.0,
                ShearRate::Engineering => 2.0,
            };
            if let ShearRows::Isotropic = self.options.shear_rows {
                // Objective split: B1 on the volumetric rate, B2 on the deviatoric rate.
                let (vol, dev) = split(&ds);
                rate_stress = -(vol * self.b1 + dev * self.b2) * c;
            } else {
                for i in 0..3 {
                    for j in 0..3 {
                        rate_stress[(i, j)] = if i == j {
                            -self.b1 * c * ds[(i, j)]
                        } else {
                            -self.b2 * c * off * ds[(i, j)]
                        };
                    }
                }
            }
        }
        StressParts {
            static_stress,
            rate_stress,
            tau,
        }
    }

    /// Stress (unclamped) with its derivatives with respect to the values of A1..A6 at |E| and
    /// to B1, B2; for the calibration's analytic Jacobian. Returns (stress, dS/dA_k, dS/dB1,
    /// dS/dB2, |E|).
    #[allow(clippy::type_complexity)]
    pub fn stress_derivatives(
        &self,
        e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho: f64,
    ) -> (
        Matrix3<f64>,
        [Matrix3<f64>; 6],
        Matrix3<f64>,
        Matrix3<f64>,
        f64,
    ) {
        let x = self.strain_norm(e);
        let es = match self.options.strain_sign {
            StrainSign::CompressionPositive => -e,
            StrainSign::TensionPositive => *e,
        };
        let ee = |i: usize, j: usize| es[(i, j)];
        let (c3, c5, c6) = bases(&es, &self.options);
        let a = self.coefficients_at(x);
        let f = self.f(rho);
        let fa = f * self.alpha;
        // Normal-row bases: row i = sum_k a_k nb[k][i].
        let nb = [
            [ee(0, 0), ee(1, 1), ee(2, 2)],
            [
                ee(1, 1) + ee(2, 2),
                ee(2, 2) + ee(0, 0),
                ee(0, 0) + ee(1, 1),
            ],
            c3,
        ];
        // Shear-row bases (xy, yz, zx) for A4, A5, A6.
        let sb = [[ee(0, 1), ee(1, 2), ee(2, 0)], c5, c6];
        let n: [f64; 3] =
            std::array::from_fn(|i| fa * (a[0] * nb[0][i] + a[1] * nb[1][i] + a[2] * nb[2][i]));
        let tr = n[0] + n[1] + n[2];
        let tau = tr.abs() / 2.0;
        let sgn = if tr < 0.0 { -1.0 } else { 1.0 };
        let br: [f64; 3] =
            std::array::from_fn(|i| a[3] * sb[0][i] + a[4] * sb[1][i] + a[5] * sb[2][i]);
        let c0 = (self.grain_diameter / self.gravity).sqrt();
        let off = match self.options.shear_rate {
            ShearRate::RateOfDeformation => 1.0,
            ShearRate::Engineering => 2.0,
        };
        let sym = |nn: [f64; 3], ss: [f64; 3]| {
            Matrix3::new(
                nn[0], ss[0], ss[2], ss[0], nn[1], ss[1], ss[2], ss[1], nn[2],
            )
        };
        // Rate stress per unit tau (for B1, B2 and for the tau derivative).
        let mut rd1 = Matrix3::zeros();
        let mut rd2 = Matrix3::zeros();
        if let ShearRows::Isotropic = self.options.shear_rows {
            let (vol, dev) = split(d);
            rd1 = -vol * c0;
            rd2 = -dev * c0;
        } else {
            for i in 0..3 {
                for j in 0..3 {
                    if i == j {
                        rd1[(i, j)] = -c0 * d[(i, j)];
                    } else {
                        rd2[(i, j)] = -c0 * off * d[(i, j)];
                    }
                }
            }
        }
        let rate_per_tau = rd1 * self.b1 + rd2 * self.b2;
        let fs = self.shear_factor(rho);
        let iso = matches!(self.options.shear_rows, ShearRows::Isotropic);
        let shear: [f64; 3] = if iso {
            std::array::from_fn(|i| fa * (a[0] - a[1]) * sb[0][i])
        } else {
            std::array::from_fn(|i| fs * tau * br[i])
        };
        let s_static = sym(n, shear);
        let stress = s_static + rate_per_tau * tau;
        let mut ds = [Matrix3::zeros(); 6];
        for k in 0..3 {
            let dn: [f64; 3] = std::array::from_fn(|i| fa * nb[k][i]);
            let dtau = sgn * (dn[0] + dn[1] + dn[2]) / 2.0;
            // Isotropic rows: d S_ij / d A1 = f alpha E'_ij, d / d A2 = -f alpha E'_ij.
            let dsh: [f64; 3] = match (iso, k) {
                (true, 0) => std::array::from_fn(|i| fa * sb[0][i]),
                (true, 1) => std::array::from_fn(|i| -fa * sb[0][i]),
                (true, _) => [0.0; 3],
                (false, _) => std::array::from_fn(|i| fs * dtau * br[i]),
            };
            ds[k] = sym(dn, dsh) + rate_per_tau * dtau;
        }
        for k in 3..6 {
            ds[k] = sym([0.0; 3], std::array::from_fn(|i| fs * tau * sb[k - 3][i]));
        }
        (stress, ds, rd1 * tau, rd2 * tau, x)
    }

    /// Tangent wave speed at strain `e` and density `rho_b`, m/s (see
    /// `ConstitutiveLaw::wave_speed`). With x = |E| and g_k = |A_k(x)| + x |A_k'(x)|, the
    /// longitudinal modulus is M = |f alpha| (|A1| + 2 |A2| + 2 |A3| + x (|A1'| + 2 |A2'| +
    /// 2 |A3'|)) plus rho s^2 b: a row sum of the normal rows' strain stiffness, which bounds
    /// both a plane wave along a principal direction (A1) and the volumetric mode (A1 + 2 A2),
    /// plus the state equation's stiffness times the bracket b = max_i |n_i| / (f alpha). The
    /// shear modulus is G = |f_s| (tau (g4 + g5 + g6) + |d tau / d E| (|A4| + |A5| + |A6|) x),
    /// f_s the shear rows' factor. The speed is sqrt(max(M, G) / rho), never below the state
    /// equation's sound speed. With the pole family a/(x + e0) the small-strain modulus is
    /// P a / e0: for the shipped law 3-4x the state equation's wave speed, hence this bound.
    pub fn tangent_wave_speed(&self, e: &Matrix3<f64>, rho_b: f64) -> f64 {
        // Same clamps as the stress (not counted: this is not a stress evaluation).
        let (rho, x, es) = self.clamped_state(e, rho_b, &mut ClampCounts::default());
        let a = self.coefficients_at(x);
        let (c3, _, _) = bases(&es, &self.options);
        let n = normal_brackets(&a, &es, &c3);
        self.wave_speed_at(rho, x, &a, &n)
    }

    /// [`YuuUmekage::tangent_wave_speed`] after the clamps: density `rho`, |E| `x`, the
    /// A_k at x and the normal brackets `n`.
    #[inline]
    fn wave_speed_at(&self, rho: f64, x: f64, a: &[f64; 6], n: &[f64; 3]) -> f64 {
        let cs = self.state.sound_speed(rho);
        let da: [f64; 6] = std::array::from_fn(|k| self.a[k].deriv(x).abs());
        let fa = (self.f(rho) * self.alpha).abs();
        let b = n.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let tau = fa * (n[0] + n[1] + n[2]).abs() / 2.0;
        let dn = x * (da[0] + 2.0 * da[1] + 2.0 * da[2]);
        // Row sum of the normal block (Gershgorin): bounds its volumetric mode A1 + 2 A2 too.
        // The isotropic A3 base -|dev E'| has a gradient of norm 1 in every row: bound it by 3.
        let (w3, dn) = if let ShearRows::Isotropic = self.options.shear_rows {
            (3.0, dn + x * da[2])
        } else {
            (2.0, dn)
        };
        let m_long =
            fa * (a[0].abs() + 2.0 * a[1].abs() + w3 * a[2].abs() + dn) + rho * cs * cs * b;
        let g_sum: f64 = (3..6).map(|k| a[k].abs() + x * da[k]).sum();
        let a_sum: f64 = (3..6).map(|k| a[k].abs()).sum();
        let dtau = 1.5 * fa * (2.0 * a[2].abs() + dn);
        let g = self.shear_factor(rho).abs() * (tau * g_sum + dtau * a_sum * x);
        let c2 = m_long.max(g) / rho.max(1e-300);
        c2.sqrt().max(cs)
    }

    /// (q - M p) / (q + M |p|) of the static stress at strain `e` and density `rho` after the
    /// tension cutoff (when `cutoff`), M the cap's slope at the stress's Lode angle: positive
    /// beyond the cone.
    fn cap_excess(&self, e: &Matrix3<f64>, rho: f64, cap: &YieldCap, cutoff: bool) -> f64 {
        let mut cc = ClampCounts::default();
        let mut s = self
            .stress_parts(e, &Matrix3::zeros(), rho, &mut cc)
            .static_stress;
        if cutoff && !compressive(&s) {
            s = clip_tension(&s);
        }
        let (p, dev) = super::yield_cap::mean_and_deviator(&s);
        let q = (1.5 * dev.norm_squared()).sqrt();
        let m = cap.slope(&dev, q);
        let scale = q + m * p.abs();
        if scale > 0.0 {
            (q - m * p) / scale
        } else {
            0.0
        }
    }

    /// The return of the elasto-plastic reading: scale the deviator of `e` (volumetric part
    /// kept) so that the static stress lies on the cap. Regula falsi (Illinois) on the
    /// scaling factor in [0, 1]; true if `e` was changed. A strain whose volumetric part alone
    /// is beyond the cap (a dilated packing: no compressive mean stress) is kept: its stress
    /// is zero anyway. The stress ratio of the shipped options does not depend on the
    /// density; at or below rho_0 the ratio is evaluated at the middle of the fitted density
    /// range.
    pub fn return_to_cap(&self, e: &mut Matrix3<f64>, rho: f64, cutoff: bool) -> bool {
        let Some(cap) = self.yield_cap else {
            return false;
        };
        let r = if rho > self.state.rho_0 {
            rho
        } else {
            (0.5 * (self.validity.rho_b[0] + self.validity.rho_b[1]))
                .max(self.state.rho_0 * (1.0 + 1e-6))
                .min(self.state.rho_cap())
        };
        let (vol, dv) = split(e);
        match self.isotropic_return(e, &cap) {
            // Inside the cone with p > 0: compressive (M < 1.5), so the cutoff does nothing
            // and the full stress says the same.
            IsoReturn::Inside => return false,
            IsoReturn::Root(l) => {
                // Verified on the full stress (clamps, cutoff) before it is taken.
                let el = vol + dv * l;
                if self.cap_excess(&el, r, &cap, cutoff).abs() <= 10.0 * RETURN_TOLERANCE {
                    *e = el;
                    return true;
                }
            }
            IsoReturn::NotApplicable => {}
        }
        let h1 = self.cap_excess(e, r, &cap, cutoff);
        if h1 <= RETURN_TOLERANCE {
            return false;
        }
        match self.general_return(&vol, &dv, r, &cap, cutoff, h1) {
            Some(l) => {
                *e = vol + dv * l;
                true
            }
            None => false,
        }
    }

    /// The return's scale factor for the strain `vol + dv` by regula falsi (Illinois) on the
    /// full static stress at density `r` (clamps and tension cutoff included); `h1` is the
    /// excess at 1. None when the volumetric part alone is not inside the cap.
    fn general_return(
        &self,
        vol: &Matrix3<f64>,
        dv: &Matrix3<f64>,
        r: f64,
        cap: &YieldCap,
        cutoff: bool,
        h1: f64,
    ) -> Option<f64> {
        let h = |l: f64| self.cap_excess(&(vol + dv * l), r, cap, cutoff);
        let h0 = h(0.0);
        if h0 >= 0.0 {
            return None;
        }
        Some(illinois(h, h0, h1, 60))
    }

    /// The return's scale factor under [`ShearRows::Isotropic`] from the invariants alone: with
    /// E(l) = vol + l dev, t = tr E', D = |dev E| and x(l) = |E(l)|, the static stress has
    /// p = f alpha [(A1 + 2 A2) t / 3 - A3 l D] and q = sqrt(3/2) f alpha |A1 - A2| l D, so the
    /// root of q - M p needs three coefficient values per iterate instead of a stress
    /// evaluation. The stress deviator is f alpha (A1 - A2) l dev E' with E' = s E, so its Lode
    /// angle is that of s dev E while A1 > A2 (checked at l = 1), and M is the cap's slope
    /// there for every l. `Inside` when the strain's stress is inside the cone with p > 0 (then
    /// compressive, as M < 1.5, so the tension cutoff does not act); `NotApplicable` when the
    /// shortcut does not apply (other rows, the max-principal norm, M >= 1.5, a strain beyond
    /// the fitted range, A1 <= A2 at l = 1, no sign change on [0, 1]); the caller verifies a
    /// root on the full stress (tension cutoff and clamps) and falls back otherwise.
    fn isotropic_return(&self, e: &Matrix3<f64>, cap: &YieldCap) -> IsoReturn {
        if !matches!(self.options.shear_rows, ShearRows::Isotropic)
            || !matches!(self.options.strain_norm, StrainNorm::Frobenius)
            || cap.m >= 1.5
        {
            return IsoReturn::NotApplicable;
        }
        let sign = match self.options.strain_sign {
            StrainSign::CompressionPositive => -1.0,
            StrainSign::TensionPositive => 1.0,
        };
        let tr = e.trace();
        let t = sign * tr;
        let vol2 = tr * tr / 3.0;
        let dev = split(e).1;
        let dd = dev.norm();
        let xmax = self.validity.strain[1];
        if e.norm() > xmax {
            return IsoReturn::NotApplicable;
        }
        let m = match cap.lode {
            super::yield_cap::Lode::Circular => cap.m,
            super::yield_cap::Lode::Smooth { .. } => {
                let x1 = e.norm().max(self.validity.strain[0]);
                if self.a[0].eval(x1) <= self.a[1].eval(x1) {
                    return IsoReturn::NotApplicable;
                }
                let qd = 1.5f64.sqrt() * dd;
                if qd > 0.0 {
                    cap.m * cap.lode_factor(lode_sin3(&(dev * sign), qd))
                } else {
                    cap.m
                }
            }
        };
        let k = 1.5f64.sqrt();
        let pq = |l: f64| {
            let x = (vol2 + l * l * dd * dd).sqrt().max(self.validity.strain[0]);
            let (a1, a2, a3) = (self.a[0].eval(x), self.a[1].eval(x), self.a[2].eval(x));
            let p = (a1 + 2.0 * a2) * t / 3.0 - a3 * l * dd;
            let q = k * (a1 - a2).abs() * l * dd;
            (p, q)
        };
        let h = |l: f64| {
            let (p, q) = pq(l);
            let sc = q + m * p.abs();
            if sc > 0.0 {
                (q - m * p) / sc
            } else {
                0.0
            }
        };
        let (p1, _) = pq(1.0);
        let fb = h(1.0);
        if p1 > 0.0 && fb <= RETURN_TOLERANCE {
            return IsoReturn::Inside;
        }
        let fa = h(0.0);
        if !(fa < 0.0 && fb > 0.0) {
            return IsoReturn::NotApplicable;
        }
        IsoReturn::Root(illinois(h, fa, fb, 100))
    }

    /// Copy with the validity ranges removed (for fitting and for reference evaluations).
    pub fn unbounded(&self) -> YuuUmekage {
        YuuUmekage {
            validity: Validity::UNBOUNDED,
            ..*self
        }
    }

    /// `Some(reason)` if the coefficients are physically impossible: bad state equation,
    /// alpha <= 0, negative rate coefficients (they would pump energy in), impossible family
    /// parameters, or a negative bulk stiffness A1 + 2 A2 (in the compression-positive strain
    /// sign) anywhere on the fitted |E| range.
    pub fn check(&self) -> Option<String> {
        if let Some(m) = self.state.check() {
            return Some(m);
        }
        if let Some(m) = self.yield_cap.as_ref().and_then(|c| c.check()) {
            return Some(m);
        }
        if let Some(p) = &self.plasticity {
            if self.yield_cap.is_none() {
                return Some("plasticity needs a yield_cap to return onto".into());
            }
            if !(p.reset_density.is_finite()
                && p.reset_density > 0.0
                && p.reset_density <= self.state.rho_0)
            {
                return Some(format!(
                    "plasticity.reset_density = {} must be finite, > 0 and <= rho_0 = {}",
                    p.reset_density, self.state.rho_0
                ));
            }
        }
        let scalars = [
            ("alpha", self.alpha),
            ("B1", self.b1),
            ("B2", self.b2),
            ("grain_diameter", self.grain_diameter),
            ("gravity", self.gravity),
        ];
        for (n, v) in scalars {
            if !v.is_finite() {
                return Some(format!("{n} is not finite"));
            }
        }
        if self.alpha <= 0.0 {
            return Some(format!("alpha = {} must be > 0", self.alpha));
        }
        if let Units::FCarriesPa = self.options.units {
            if self.alpha != 1.0 {
                return Some(format!(
                    "alpha = {} but units = f_carries_pa fixes alpha = 1 (the gauge)",
                    self.alpha
                ));
            }
        }
        if self.b1 < 0.0 || self.b2 < 0.0 {
            return Some(format!(
                "B1 = {}, B2 = {}: negative rate coefficients are not dissipative",
                self.b1, self.b2
            ));
        }
        if self.grain_diameter <= 0.0 || self.gravity <= 0.0 {
            return Some("grain_diameter and gravity must be > 0".into());
        }
        for (k, c) in self.a.iter().enumerate() {
            for i in 0..c.family.n_params() {
                if !c.p[i].is_finite() {
                    return Some(format!(
                        "A{} parameter {} is not finite",
                        k + 1,
                        c.family.param_name(i)
                    ));
                }
                if let Some(m) = c.family.check_param(i, c.p[i]) {
                    return Some(format!("A{}: {m}", k + 1));
                }
            }
            if let super::family::Family::Polynomial { degree } = c.family {
                if degree as usize >= super::family::MAX_COEF_PARAMS {
                    return Some(format!("A{}: polynomial degree {degree} > 7", k + 1));
                }
            }
        }
        let v = &self.validity;
        for (n, r) in [("strain", v.strain), ("rho_b", v.rho_b), ("rate", v.rate)] {
            if !(r[0].is_finite() && r[1].is_finite()) || r[0] < 0.0 || r[0] > r[1] {
                return Some(format!(
                    "validity.{n} = [{}, {}] must be finite, >= 0 and ordered",
                    r[0], r[1]
                ));
            }
        }
        let sign = match self.options.strain_sign {
            StrainSign::CompressionPositive => 1.0,
            StrainSign::TensionPositive => -1.0,
        };
        for i in 0..=16 {
            let x = v.strain[0] + (v.strain[1] - v.strain[0]) * i as f64 / 16.0;
            let k = sign * (self.a[0].eval(x) + 2.0 * self.a[1].eval(x));
            if k < 0.0 {
                return Some(format!(
                    "negative bulk stiffness: A1 + 2 A2 = {} at |E| = {x} (strain_sign {:?})",
                    sign * k,
                    self.options.strain_sign
                ));
            }
        }
        // Coefficients out of scale (a typo of 1e300 for 3.0) pass every check above and give
        // astronomically large stresses: bound the stress over the fitted range.
        let rho = v.rho_b[1].min(self.state.rho_cap());
        let top = v.strain[1];
        let rate = if v.rate[1].is_finite() {
            v.rate[1]
        } else {
            0.0
        };
        let modes = [
            Matrix3::from_diagonal(&nalgebra::Vector3::new(0.0, 0.0, -1.0)),
            Matrix3::identity() * (-1.0 / 3f64.sqrt()),
            Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 0.0, -1.0)) / 2f64.sqrt(),
            Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0) / 2f64.sqrt(),
        ];
        if let Some(m) = self.state.check_scale(rho, MAX_STRESS) {
            return Some(m);
        }
        let mut cc = ClampCounts::default();
        for m in &modes {
            for frac in [0.01, 0.1, 0.5, 1.0] {
                for sgn in [1.0, -1.0] {
                    let e = m * (sgn * frac * top);
                    let d = m * (sgn * rate);
                    let st = ConstitutiveLaw::stress(self, &e, &d, rho, &mut cc);
                    let n = st.norm();
                    if !(n.is_finite() && n <= MAX_STRESS) {
                        return Some(format!(
                            "the law gives |sigma| = {n:e} Pa at rho_b = {rho} kg/m^3, |E| = {:e} \
                             inside its fitted range, beyond any granular bulk stress ({MAX_STRESS:e} Pa): \
                             a coefficient out of scale?",
                            frac * top
                        ));
                    }
                }
            }
        }
        None
    }
}

/// Largest stress a law may give inside its fitted range, Pa: 10 GPa, a sixth of the Young's
/// modulus of glass and orders above any bulk stress a DEM calibration reaches.
pub const MAX_STRESS: f64 = 1e10;

impl ConstitutiveLaw for YuuUmekage {
    #[inline]
    fn stress(
        &self,
        e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho_b: f64,
        clamps: &mut ClampCounts,
    ) -> Matrix3<f64> {
        let p = self.stress_parts(e, d, rho_b, clamps);
        p.static_stress + p.rate_stress
    }
    fn pressure(&self, rho_b: f64) -> f64 {
        self.state.pressure(rho_b)
    }
    fn sound_speed(&self, rho_b: f64) -> f64 {
        self.state.sound_speed(rho_b)
    }
    fn wave_speed(&self, e: &Matrix3<f64>, rho_b: f64) -> f64 {
        self.tangent_wave_speed(e, rho_b)
    }
    #[inline]
    fn stress_and_wave_speed(
        &self,
        e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho_b: f64,
        clamps: &mut ClampCounts,
    ) -> (Matrix3<f64>, f64) {
        YuuUmekage::stress_and_wave_speed(self, e, d, rho_b, clamps)
    }
    fn cap_strain(&self, e: &mut Matrix3<f64>) -> bool {
        let top = self.validity.strain[1];
        if !top.is_finite() {
            return false;
        }
        let x = self.strain_norm(e);
        if x > top {
            *e *= top / x;
            true
        } else {
            false
        }
    }
    #[inline]
    fn admissible(&self, s: &Matrix3<f64>, clamps: &mut ClampCounts) -> Matrix3<f64> {
        match &self.yield_cap {
            None => *s,
            Some(c) => {
                let (out, act) = c.apply(s);
                if act != CapAction::Kept {
                    clamps.yield_cap += 1;
                }
                out
            }
        }
    }
    /// The printed rule, then the elasto-plastic return when the plasticity block is on.
    #[inline]
    fn project_state(
        &self,
        e: &mut Matrix3<f64>,
        rho: f64,
        _d: &Matrix3<f64>,
        rules: &MaterialRules,
    ) -> StateAction {
        let act = printed_project_state(self, e, rho, rules);
        if act != StateAction::Reset
            && self.plasticity.is_some()
            && self.return_to_cap(e, rho, rules.tension == Tension::Cutoff)
        {
            return StateAction::Returned;
        }
        act
    }
    /// rho_0 as printed, the plasticity block's disconnected density otherwise.
    fn reset_density(&self) -> f64 {
        self.plasticity
            .map_or(self.state.rho_0, |p| p.reset_density)
    }
    fn rho_0(&self) -> f64 {
        self.state.rho_0
    }
    fn rho_max(&self) -> f64 {
        self.state.rho_max
    }
    fn has_rate_term(&self) -> bool {
        self.b1 != 0.0 || self.b2 != 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The invariant shortcut of the return agrees with the general return on the shipped law
    /// and 2x10^4 random compressed, sheared strains: it never returns a strain the full
    /// stress puts inside the cap, never calls one beyond it inside, and finds the same scale
    /// factor to 1e-10 (both stop at |q - M p| <= 1e-10 (q + M p), and the normalised excess
    /// has a slope of order one), for most of the strains beyond the cap.
    #[test]
    fn the_isotropic_shortcut_agrees_with_the_general_return() {
        let p =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/glass-200um.json");
        let shipped = crate::law::LawFile::load_law(&p).unwrap();
        let m = shipped.yield_cap.unwrap().m;
        // The shipped cap and a Lode-smooth one of the same compression slope (alpha 0.75,
        // about the Mohr-Coulomb section of 26 deg).
        for cap in [shipped.yield_cap.unwrap(), YieldCap::lode_smooth(m, 0.75)] {
            let law = YuuUmekage {
                yield_cap: Some(cap),
                ..shipped
            };
            shortcut_agrees(&law, &cap);
        }
    }

    fn shortcut_agrees(law: &YuuUmekage, cap: &YieldCap) {
        let mut g = 0x9e37_79b9_7f4a_7c15u64;
        let mut u = || {
            g ^= g << 13;
            g ^= g >> 7;
            g ^= g << 17;
            (g >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let (mut both, mut n, mut inside) = (0, 0, 0);
        for _ in 0..20000 {
            let mut e = Matrix3::zeros();
            for i in 0..3 {
                for j in i..3 {
                    let v = 0.03 * u() + if i == j { -0.02 } else { 0.0 };
                    e[(i, j)] = v;
                    e[(j, i)] = v;
                }
            }
            let rho = 1420.0 + 140.0 * (0.5 + 0.5 * u());
            let h1 = law.cap_excess(&e, rho, cap, true);
            let iso = law.isotropic_return(&e, cap);
            if h1 <= RETURN_TOLERANCE {
                // Inside on the full stress: the shortcut never returns it.
                assert!(!matches!(iso, IsoReturn::Root(_)), "{iso:?} at {e}");
                inside += usize::from(iso == IsoReturn::Inside);
                continue;
            }
            assert!(iso != IsoReturn::Inside, "beyond the cap ({h1}) at {e}");
            n += 1;
            let (vol, dv) = split(&e);
            let general = law.general_return(&vol, &dv, rho, cap, true, h1);
            if let (IsoReturn::Root(a), Some(b)) = (iso, general) {
                both += 1;
                assert!((a - b).abs() <= 1e-10, "{a} vs {b} at {e}");
            }
        }
        assert!(n > 5000 && both > n / 2, "{both} of {n} ({cap:?})");
        assert!(inside > 1000, "{inside} inside");
    }
}
