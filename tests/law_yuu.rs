//! The Yuu & Umekage law against hand evaluations of Eqs. 15-24, its symmetry, clamping, units
//! options and derivatives.
use grainsph::law::{
    handwritten, ClampCounts, Coef, ConstitutiveLaw, Family, ShearRate, StrainSign, Units,
    Validity, YuuUmekage,
};
use nalgebra::Matrix3;

fn law() -> YuuUmekage {
    let mut l = handwritten::glass_200um();
    l.a = [
        Coef::constant(30.0),
        Coef::constant(12.0),
        Coef::constant(3.0),
        Coef::constant(8.0),
        Coef::constant(2.0),
        Coef::constant(-1.5),
    ];
    l.b1 = 0.7;
    l.b2 = 1.3;
    l.validity = Validity::UNBOUNDED;
    l
}

fn sym(c: [f64; 6]) -> Matrix3<f64> {
    grainsph::samples::sym_from_voigt(c)
}

#[test]
fn static_stress_matches_eqs_15_to_22_by_hand() {
    let l = law();
    let e = sym([-0.02, -0.01, -0.015, 0.004, -0.003, 0.002]);
    let rho = 1500.0;
    let mut c = ClampCounts::default();
    let s = l.stress(&e, &Matrix3::zeros(), rho, &mut c);
    // Compression-positive strain sign: E' = -E.
    let ep = -e;
    let f = (rho - l.state.rho_0) / (l.state.rho_max - rho); // alpha_carries_pa: f = P/gamma
    let alpha = l.state.gamma;
    let (a1, a2, a3, a4, a5, a6) = (30.0, 12.0, 3.0, 8.0, 2.0, -1.5);
    let g = |i: usize, j: usize| ep[(i, j)];
    let sxx = f * alpha * (a1 * g(0, 0) + a2 * (g(1, 1) + g(2, 2)) + a3 * (g(0, 1) + g(0, 2)));
    let syy = f * alpha * (a1 * g(1, 1) + a2 * (g(2, 2) + g(0, 0)) + a3 * (g(1, 0) + g(1, 2)));
    let szz = f * alpha * (a1 * g(2, 2) + a2 * (g(0, 0) + g(1, 1)) + a3 * (g(2, 0) + g(2, 1)));
    let tau = (sxx + syy + szz).abs() / 2.0;
    let sxy = f * tau * (a4 * g(0, 1) + a5 * g(0, 2) + a6 * g(2, 1));
    let syz = f * tau * (a4 * g(1, 2) + a5 * g(1, 0) + a6 * g(0, 2));
    let szx = f * tau * (a4 * g(2, 0) + a5 * g(2, 1) + a6 * g(1, 0));
    let want = [sxx, syy, szz, sxy, syz, szx];
    let got = grainsph::samples::voigt(&s);
    for k in 0..6 {
        assert!(
            (got[k] - want[k]).abs() <= 1e-12 * sxx.abs(),
            "component {k}: {} vs {}",
            got[k],
            want[k]
        );
    }
    assert_eq!(s, s.transpose(), "Eq. 21: symmetric");
    // Compressive strain gives compressive (positive) normal stress with positive A's.
    assert!(sxx > 0.0);
    assert_eq!(c.evaluations, 1);
    assert_eq!(c.strain + c.density + c.rate, 0);
}

#[test]
fn zero_strain_gives_zero_static_stress_and_loose_material_is_stress_free() {
    let l = law();
    let mut c = ClampCounts::default();
    assert_eq!(
        l.stress(&Matrix3::zeros(), &Matrix3::zeros(), 1550.0, &mut c),
        Matrix3::zeros()
    );
    let e = sym([-0.02, -0.02, -0.02, 0.0, 0.0, 0.0]);
    assert_eq!(
        l.stress(&e, &Matrix3::identity(), l.state.rho_0 - 1.0, &mut c),
        Matrix3::zeros()
    );
}

#[test]
fn rate_stress_matches_eqs_23_24_and_engineering_option_doubles_shear() {
    let mut l = law();
    let e = sym([-0.02, -0.01, -0.015, 0.0, 0.0, 0.0]);
    let d = sym([-1.0, 0.5, 0.3, 2.0, -0.4, 0.6]);
    let rho = 1500.0;
    let mut c = ClampCounts::default();
    let p = l.stress_parts(&e, &d, rho, &mut c);
    let k = (l.grain_diameter / l.gravity).sqrt() * p.tau;
    for i in 0..3 {
        for j in 0..3 {
            let b = if i == j { l.b1 } else { l.b2 };
            assert!((p.rate_stress[(i, j)] + b * k * d[(i, j)]).abs() <= 1e-12 * p.tau);
        }
    }
    l.options.shear_rate = ShearRate::Engineering;
    let q = l.stress_parts(&e, &d, rho, &mut c);
    assert!((q.rate_stress[(0, 1)] - 2.0 * p.rate_stress[(0, 1)]).abs() <= 1e-12 * p.tau);
    assert_eq!(q.rate_stress[(0, 0)], p.rate_stress[(0, 0)]);
    // Dissipative: the rate stress does negative work on d (compression-positive stress).
    assert!((p.rate_stress.component_mul(&d)).sum() < 0.0);
}

#[test]
fn isotropic_case_is_invariant_under_axis_permutation() {
    // With A3 = A5 = A6 = 0 the law has the symmetry of the cube: relabelling the axes
    // relabels the stress. (A general rotation is not a symmetry of the lab-frame law.)
    let mut l = law();
    l.a[2] = Coef::ZERO;
    l.a[4] = Coef::ZERO;
    l.a[5] = Coef::ZERO;
    let q = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0); // cyclic permutation
    let e = sym([-0.02, -0.01, -0.015, 0.004, -0.003, 0.002]);
    let d = sym([-1.0, 0.5, 0.3, 2.0, -0.4, 0.6]);
    let mut c = ClampCounts::default();
    let s = l.stress(&e, &d, 1500.0, &mut c);
    let sr = l.stress(
        &(q * e * q.transpose()),
        &(q * d * q.transpose()),
        1500.0,
        &mut c,
    );
    assert!((sr - q * s * q.transpose()).abs().max() <= 1e-12 * s.abs().max());
}

#[test]
fn strain_sign_options_are_mirror_images() {
    let l = law();
    let mut t = l;
    t.options.strain_sign = StrainSign::TensionPositive;
    for c in t.a.iter_mut() {
        c.p[0] = -c.p[0];
    }
    let e = sym([-0.02, -0.01, -0.015, 0.004, -0.003, 0.002]);
    let mut c = ClampCounts::default();
    let a = l.stress(&e, &Matrix3::zeros(), 1500.0, &mut c);
    let b = t.stress(&e, &Matrix3::zeros(), 1500.0, &mut c);
    assert!((a - b).abs().max() <= 1e-12 * a.abs().max());
}

#[test]
fn units_options_give_the_same_stress_when_a4_to_a6_carry_one_over_pa() {
    // f_carries_pa: f = P (Pa), alpha = 1, A4..A6 in 1/Pa. Same law as alpha_carries_pa with
    // A4..A6 divided by gamma: the units option changes units, not physics.
    let l = law();
    let mut m = l;
    m.options.units = Units::FCarriesPa;
    m.alpha = 1.0;
    for k in 3..6 {
        m.a[k].p[0] /= l.state.gamma;
    }
    let e = sym([-0.02, -0.01, -0.015, 0.004, -0.003, 0.002]);
    let d = sym([-1.0, 0.5, 0.3, 2.0, -0.4, 0.6]);
    let mut c = ClampCounts::default();
    let a = l.stress(&e, &d, 1500.0, &mut c);
    let b = m.stress(&e, &d, 1500.0, &mut c);
    assert!((a - b).abs().max() <= 1e-10 * a.abs().max());
}

#[test]
fn out_of_range_evaluations_are_clamped_and_counted() {
    let mut l = law();
    l.validity = Validity {
        strain: [0.0, 0.03],
        rho_b: [1400.0, 1550.0],
        rate: [0.0, 5.0],
    };
    let e = sym([-0.04, -0.04, -0.04, 0.0, 0.0, 0.0]); // |E| = 0.069 > 0.03
    let d = sym([10.0, 0.0, -10.0, 0.0, 0.0, 0.0]); // |D| = 14.1 > 5
    let mut c = ClampCounts::default();
    let s = l.stress(&e, &d, 1580.0, &mut c); // rho above range
    assert_eq!((c.strain, c.density, c.rate, c.evaluations), (1, 1, 1, 1));
    // Same as evaluating at the range limits.
    let en = e * (0.03 / e.norm());
    let dn = d * (5.0 / d.norm());
    let mut c2 = ClampCounts::default();
    let s2 = l.unbounded().stress(&en, &dn, 1550.0, &mut c2);
    assert!((s - s2).abs().max() <= 1e-12 * s.abs().max());
    // Inside the ranges: nothing counted.
    let mut c3 = ClampCounts::default();
    l.stress(&(e * 0.3), &(d * 0.2), 1500.0, &mut c3);
    assert_eq!((c3.strain, c3.density, c3.rate), (0, 0, 0));
}

#[test]
fn analytic_derivatives_match_finite_differences() {
    let mut l = law();
    l.a[0] = Coef::new(Family::Power, &[1.0, 0.01, -0.8]);
    let e = sym([-0.02, -0.01, -0.015, 0.004, -0.003, 0.002]);
    let d = sym([-1.0, 0.5, 0.3, 2.0, -0.4, 0.6]);
    let (s0, _, db1, db2, _) = l.stress_derivatives(&e, &d, 1500.0);
    let mut c = ClampCounts::default();
    check_coefficient_derivatives(&l, &e, &d, 1500.0);
    let h = 1e-6;
    let mut p = l;
    p.b1 += h;
    let fd = (p.stress(&e, &d, 1500.0, &mut c) - s0) / h;
    assert!((fd - db1).abs().max() <= 1e-5 * db1.abs().max());
    let mut p = l;
    p.b2 += h;
    let fd = (p.stress(&e, &d, 1500.0, &mut c) - s0) / h;
    assert!((fd - db2).abs().max() <= 1e-5 * db2.abs().max());
}

#[test]
fn handwritten_law_reproduces_its_design_targets() {
    let l = handwritten::glass_200um();
    assert!(l.check().is_none());
    // Isotropic compression rho_0 -> 0.6 rho_p: mean stress equals P (the gauge of the law).
    let rho = 1500.0;
    let f = (l.state.rho_0 / rho).powf(1.0 / 3.0);
    let e = Matrix3::identity() * ((1.0 - 1.0 / (f * f)) / 2.0);
    let mut c = ClampCounts::default();
    let s = l.stress(&e, &Matrix3::zeros(), rho, &mut c);
    assert!((s.trace() / 3.0 / l.pressure(rho) - 1.0).abs() < 1e-12);
    // Simple shear on top of it: |S_xy| / p = tan 30 deg at the design shear, and friction-like
    // (bounded) beyond it: within 25 % of that at twice the shear.
    let r1 = handwritten::simple_shear_ratio(&l, handwritten::SHEAR_DESIGN);
    assert!((r1 / 30f64.to_radians().tan() - 1.0).abs() < 1e-9);
    let r2 = handwritten::simple_shear_ratio(&l, 2.0 * handwritten::SHEAR_DESIGN);
    assert!((r2 / r1 - 1.0).abs() < 0.25, "r1 {r1} r2 {r2}");
}

/// The `pole_polynomial` family a/(x + e0) + sum c_i x^i: value by hand, parameter derivatives
/// against central differences (relative 1e-7: O(h^2) with h = 1e-5 relative), name/degree
/// round trip, and the e0 > 0 rule.
#[test]
fn pole_polynomial_family_value_derivatives_and_rules() {
    let f = Family::from_name("pole_polynomial", Some(2)).unwrap();
    assert_eq!(f, Family::PolePolynomial { degree: 2 });
    assert_eq!(f.n_params(), 5);
    let names: Vec<String> = (0..5).map(|i| f.param_name(i)).collect();
    assert_eq!(names, ["a", "e0", "c0", "c1", "c2"]);
    assert!(f.is_amplitude(0) && !f.is_amplitude(1) && f.is_amplitude(4));
    assert!(f.check_param(1, 0.0).is_some() && f.check_param(1, 1e-3).is_none());
    assert!(Family::from_name("pole_polynomial", None).is_err());
    assert!(Family::from_name("pole_polynomial", Some(6)).is_err());
    let p = [0.7, 0.002, 3.0, -2.0, 5.0];
    let c = Coef::new(f, &p);
    let x = 0.3;
    let by_hand = 0.7 / (0.3 + 0.002) + 3.0 - 2.0 * 0.3 + 5.0 * 0.09;
    assert!((c.eval(x) - by_hand).abs() < 1e-13 * by_hand.abs());
    let g = c.dparams(x);
    for i in 0..5 {
        let h = 1e-5 * p[i].abs();
        let (mut pp, mut pm) = (p, p);
        pp[i] += h;
        pm[i] -= h;
        let fd = (Coef::new(f, &pp).eval(x) - Coef::new(f, &pm).eval(x)) / (2.0 * h);
        assert!(
            (g[i] - fd).abs() <= 1e-7 * fd.abs().max(1.0),
            "param {i}: {} vs {fd}",
            g[i]
        );
    }
}

/// The shipped (fitted) law, as the solver uses it.
fn shipped() -> YuuUmekage {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/glass-200um.json");
    grainsph::law::LawFile::load_law(&p).unwrap()
}

/// dA/d|E| of every family equals a central finite difference (step 1e-6, error O(1e-10)
/// relative for these smooth functions away from x = 0).
#[test]
fn coefficient_derivatives_match_finite_differences() {
    let coefs = [
        Coef::new(Family::Polynomial { degree: 3 }, &[1.0, -2.0, 3.0, -4.0]),
        Coef::new(Family::Power, &[2.0, 0.01, -0.7]),
        Coef::new(Family::Saturating, &[5.0, 0.05]),
        Coef::new(
            Family::PolePolynomial { degree: 2 },
            &[1.2, 0.002, -8.0, 300.0, -1000.0],
        ),
    ];
    for c in coefs {
        for x in [0.003, 0.05, 0.3, 0.9] {
            let h = 1e-6;
            let fd = (c.eval(x + h) - c.eval(x - h)) / (2.0 * h);
            let d = c.deriv(x);
            assert!(
                (d - fd).abs() <= 1e-6 * (1.0 + fd.abs()),
                "{:?} at {x}: {d} vs {fd}",
                c.family
            );
        }
    }
}

/// The law's wave speed bounds the speed of a real plane wave: for a uniaxial strain increment
/// along each axis from a set of states (E along principal directions and sheared, densities
/// from just above rho_0 to near the fitted top), the longitudinal modulus M = d sigma_nn /
/// d eps (strain and density change together, as in a P-wave) from finite differences of the
/// law itself satisfies M / rho <= c^2. And the bound is not wildly conservative: at the
/// stiffest of those states it is within a factor 3 of the measured modulus (a factor 3 in c
/// is a factor 3 in the number of steps).
#[test]
fn wave_speed_bounds_the_longitudinal_modulus_of_the_shipped_law() {
    let l = shipped();
    let mut worst_ratio = 0.0f64;
    let mut cc = ClampCounts::default();
    let states = [
        sym([-0.001, 0.0, 0.0, 0.0, 0.0, 0.0]),
        sym([0.0, 0.0, -0.0005, 0.0, 0.0, 0.0]),
        sym([-0.01, -0.01, -0.01, 0.0, 0.0, 0.0]),
        sym([0.02, -0.01, -0.03, 0.01, 0.0, 0.05]),
        sym([-0.05, 0.0, 0.03, 0.0, 0.0, -0.08]),
        sym([0.0, 0.0, 0.0, 0.2, 0.0, 0.0]),
    ];
    for rho in [1475.0, 1500.0, 1540.0, 1570.0] {
        for e in &states {
            let c = l.wave_speed(e, rho);
            assert!(c >= l.sound_speed(rho));
            for k in 0..3 {
                // Uniaxial stretch eps along k: Almansi dE_kk = d eps (to first order at any E
                // along a principal axis; the sheared states are within the bound's margin),
                // density rho (1 - d eps).
                let h = 1e-7;
                let mut de = Matrix3::zeros();
                de[(k, k)] = h;
                let d = Matrix3::zeros();
                let sp = l.stress(&(e - de), &d, rho * (1.0 + h), &mut cc)[(k, k)];
                let sm = l.stress(&(e + de), &d, rho * (1.0 - h), &mut cc)[(k, k)];
                let m = (sp - sm) / (2.0 * h);
                let c2_wave = m.abs() / rho;
                assert!(
                    c2_wave <= c * c * (1.0 + 1e-6),
                    "rho {rho}, E {e}, axis {k}: wave {} > bound {c}",
                    c2_wave.sqrt()
                );
                worst_ratio = worst_ratio.max(c2_wave.sqrt() / c);
            }
        }
    }
    assert!(
        worst_ratio > 1.0 / 3.0,
        "bound too loose: best ratio {worst_ratio}"
    );
}

/// With `reflection_symmetric` coupling, mirroring an axis (x -> -x flips E_xy and E_xz)
/// leaves every normal stress unchanged and flips exactly the shear stresses that involve x;
/// with the printed `signed` coupling the normal stress changes (the asymmetry it removes).
/// On a strain whose shear entries are all positive in E (negative in E', simple shear with a
/// positive rate) both readings give the same stress, to round-off.
#[test]
fn reflection_symmetric_coupling_is_mirror_invariant_and_agrees_on_positive_shear() {
    let mut l = law();
    let d = Matrix3::zeros();
    let mut cc = ClampCounts::default();
    let rho = 1.05 * l.rho_0();
    let e = sym([0.01, -0.02, 0.015, 0.03, 0.02, -0.04]);
    let mut m = Matrix3::identity();
    m[(0, 0)] = -1.0;
    let em = m * e * m;
    l.options.shear_coupling = grainsph::law::ShearCoupling::ReflectionSymmetric;
    let s = l.stress(&e, &d, rho, &mut cc);
    let sm = l.stress(&em, &d, rho, &mut cc);
    let want = m * s * m;
    assert!((sm - want).norm() <= 1e-12 * s.norm(), "{sm} vs {want}");
    l.options.shear_coupling = grainsph::law::ShearCoupling::Signed;
    let s = l.stress(&e, &d, rho, &mut cc);
    let sm = l.stress(&em, &d, rho, &mut cc);
    assert!(
        (sm[(1, 1)] - s[(1, 1)]).abs() > 0.1 * s[(1, 1)].abs(),
        "{s} {sm}"
    );
    // All shear entries positive in E, and above the sign's smoothing strain.
    let e = sym([0.01, -0.02, 0.015, 0.03, 0.02, 0.04]);
    let a = l.stress(&e, &d, rho, &mut cc);
    l.options.shear_coupling = grainsph::law::ShearCoupling::ReflectionSymmetric;
    let b = l.stress(&e, &d, rho, &mut cc);
    assert!((a - b).norm() <= 1e-12 * a.norm(), "{a} vs {b}");
}

/// A rotation about a generic axis (Rodrigues), for the objectivity checks.
fn rotation(axis: [f64; 3], angle: f64) -> Matrix3<f64> {
    let a = nalgebra::Vector3::from(axis).normalize();
    nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(a), angle).into_inner()
}

fn isotropic_law() -> YuuUmekage {
    let mut l = law();
    l.options.shear_rows = grainsph::law::ShearRows::Isotropic;
    l.a[0] = Coef::new(
        Family::PolePolynomial { degree: 1 },
        &[0.4, 0.002, 0.7, 2.0],
    );
    l.a[1] = Coef::new(Family::PolePolynomial { degree: 0 }, &[0.1, 0.002, 0.3]);
    l.a[2] = Coef::new(Family::Polynomial { degree: 1 }, &[-4.0, 3.0]);
    l
}

/// Under `shear_rows = "isotropic"` the static stress is an isotropic tensor function of E:
/// S(R E R^T) = R S(E) R^T for rotations about generic axes, to round-off (1e-12 of |S|),
/// and so is the rate stress (B1 on the volumetric, B2 on the deviatoric rate). A simple shear is then exactly as stiff as the pure
/// shear it is in its principal frame. With the printed rows (`tau`) the same check fails by
/// tens of per cent, which is what the option removes.
#[test]
fn isotropic_shear_rows_commute_with_rotations() {
    let l = isotropic_law();
    let mut cc = ClampCounts::default();
    let rho = 1.05 * l.rho_0();
    let e = sym([-0.012, 0.004, -0.02, 0.006, -0.003, 0.009]);
    let d = sym([-1.0, 0.5, 0.3, 2.0, -0.4, 0.6]);
    for (axis, angle) in [
        ([1.0, 2.0, 3.0], 0.7),
        ([0.0, 1.0, 0.0], 0.25 * std::f64::consts::PI),
        ([-2.0, 0.5, 1.0], 2.1),
    ] {
        let r = rotation(axis, angle);
        let s = l.stress(&e, &d, rho, &mut cc);
        let sr = l.stress(
            &(r * e * r.transpose()),
            &(r * d * r.transpose()),
            rho,
            &mut cc,
        );
        let want = r * s * r.transpose();
        assert!((sr - want).norm() <= 1e-12 * s.norm(), "{sr} vs {want}");
    }
    // Simple shear E_xz = g against its principal frame (pure shear +-g along the diagonals).
    let g = -0.01;
    let simple = sym([0.0, 0.0, 0.0, 0.0, 0.0, g]);
    let r = rotation([0.0, 1.0, 0.0], 0.25 * std::f64::consts::PI);
    let pure = r.transpose() * simple * r;
    assert!(pure[(0, 2)].abs() < 1e-15 && (pure[(0, 0)] + pure[(2, 2)]).abs() < 1e-15);
    let z = Matrix3::zeros();
    let s_simple = l.stress(&simple, &z, rho, &mut cc);
    let s_pure = r * l.stress(&pure, &z, rho, &mut cc) * r.transpose();
    assert!((s_simple - s_pure).norm() <= 1e-12 * s_simple.norm());
    let mut printed = law();
    printed.options.shear_rows = grainsph::law::ShearRows::Tau;
    let a = printed.stress(&simple, &z, rho, &mut cc);
    let b = r * printed.stress(&pure, &z, rho, &mut cc) * r.transpose();
    assert!((a - b).norm() > 0.1 * a.norm(), "{a} vs {b}");
}

/// The analytic derivatives of the calibration's Jacobian under the isotropic rows (the
/// shear rows through A1 - A2, the invariant A3 base) against central differences.
#[test]
fn isotropic_rows_derivatives_match_finite_differences() {
    let l = isotropic_law();
    let e = sym([-0.02, -0.01, -0.015, 0.004, -0.003, 0.002]);
    let d = sym([-1.0, 0.5, 0.3, 2.0, -0.4, 0.6]);
    let ds = check_coefficient_derivatives(&l, &e, &d, 1.05 * l.rho_0());
    // A4..A6 do not enter.
    for k in ds.iter().skip(3) {
        assert_eq!(*k, Matrix3::zeros());
    }
}

/// The stress of `stress_derivatives` equals `stress` (1e-12), and each d S / d A_k equals a
/// central difference in the value of A_k at |E| (a constant added to a polynomial copy; step
/// 1e-6 of the value, error O(step^2)): to 1e-6 of the derivative's size. Returns them.
fn check_coefficient_derivatives(
    l: &YuuUmekage,
    e: &Matrix3<f64>,
    d: &Matrix3<f64>,
    rho: f64,
) -> [Matrix3<f64>; 6] {
    let (s0, ds, _, _, x) = l.stress_derivatives(e, d, rho);
    let mut c = ClampCounts::default();
    assert!((s0 - l.stress(e, d, rho, &mut c)).abs().max() <= 1e-12 * s0.abs().max());
    for (k, dk) in ds.iter().enumerate() {
        let h = 1e-6 * l.a[k].eval(x).abs().max(1.0);
        let (mut p, mut m) = (*l, *l);
        p.a[k] = Coef::constant(l.a[k].eval(x) + h);
        m.a[k] = Coef::constant(l.a[k].eval(x) - h);
        let fd = (p.stress(e, d, rho, &mut c) - m.stress(e, d, rho, &mut c)) / (2.0 * h);
        assert!(
            (fd - dk).abs().max() <= 1e-6 * dk.abs().max().max(1.0),
            "A{}: {fd} vs {dk}",
            k + 1
        );
    }
    ds
}
