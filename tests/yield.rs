//! The frictional yield cap (`law::yield_cap`): the return map, its invariance, the law-file
//! block (old files without it unchanged), and the fit of M from the DEM samples.

use grainsph::calibrate::config::YieldCapConfig;
use grainsph::calibrate::yield_cap;
use grainsph::law::yield_cap::{
    friction_angle_deg, invariants, lode_sin3, lode_sin3_of_b, mean_and_deviator, CapAction,
    YieldCap,
};
use grainsph::law::{ClampCounts, ConstitutiveLaw, LawFile, YuuUmekage};
use grainsph::samples::Sample;
use nalgebra::{Matrix3, Rotation3, Vector3};
use std::path::{Path, PathBuf};

mod common;
use common::Lcg;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn shipped_path() -> PathBuf {
    root().join("calibration/glass-200um.json")
}

const M: f64 = 0.99;

/// Inadmissible stresses with p > 0 land on the cone (q = M p to round-off, 1e-13 relative)
/// with p unchanged (to 1e-15 of |sigma|) and stay symmetric; admissible ones come back
/// bitwise unchanged; p <= 0 gives zero. The random set has all three cases.
#[test]
fn return_map_lands_on_the_cone_keeps_p_and_leaves_admissible_states_bitwise() {
    let cap = YieldCap::drucker_prager(M);
    let mut rng = Lcg(42);
    let (mut kept, mut scaled, mut zeroed) = (0, 0, 0);
    for _ in 0..20000 {
        let s = rng.sym(3e4, 2e4);
        let (p, q) = invariants(&s);
        let (out, act) = cap.apply(&s);
        match act {
            CapAction::Kept => {
                kept += 1;
                assert!(p >= 0.0 && q <= M * p);
                assert_eq!(out, s, "an admissible stress must come back bitwise");
            }
            CapAction::Scaled => {
                scaled += 1;
                assert!(p > 0.0 && q > M * p);
                let (p2, q2) = invariants(&out);
                assert!((p2 - p).abs() <= 1e-15 * s.norm(), "p {p} -> {p2}");
                assert!(
                    (q2 / (M * p) - 1.0).abs() <= 1e-13,
                    "q {q2} vs M p {}",
                    M * p
                );
                assert!((out - out.transpose()).norm() <= 1e-15 * s.norm());
                // Radial: the new deviator is a positive multiple of the old one.
                let d0 = s - Matrix3::identity() * p;
                let d1 = out - Matrix3::identity() * p2;
                let k = d1.norm() / d0.norm();
                assert!(k > 0.0 && k < 1.0);
                assert!((d1 - d0 * k).norm() <= 1e-12 * d0.norm());
            }
            CapAction::Zeroed => {
                zeroed += 1;
                assert!(p <= 0.0);
                assert_eq!(out, Matrix3::zeros());
            }
        }
    }
    assert!(
        kept > 100 && scaled > 100 && zeroed > 100,
        "{kept} {scaled} {zeroed}"
    );
    // The zero stress (loose material) is admissible and not counted as capped.
    assert_eq!(cap.apply(&Matrix3::zeros()).1, CapAction::Kept);
}

/// Objectivity: capping a rotated stress equals rotating the capped stress (1e-12 relative):
/// the cap uses invariants only.
#[test]
fn cap_commutes_with_rotation() {
    let cap = YieldCap::drucker_prager(M);
    let mut rng = Lcg(7);
    for _ in 0..2000 {
        let s = rng.sym(3e4, 2e4);
        let axis = Vector3::new(rng.next(), rng.next(), rng.next() + 1.5);
        let r = Rotation3::from_axis_angle(
            &nalgebra::Unit::new_normalize(axis),
            std::f64::consts::PI * rng.next(),
        )
        .into_inner();
        let a = cap.apply(&(r * s * r.transpose())).0;
        let b = r * cap.apply(&s).0 * r.transpose();
        assert!((a - b).norm() <= 1e-12 * s.norm(), "{a} vs {b}");
    }
}

/// A positive semi-definite stress (what the tension cutoff returns) stays positive
/// semi-definite after the cap (convexity of the cone); uniaxial stress (q/p = 3, the extreme
/// a cutoff leaves, e.g. a laterally extended column) is brought to q/p = M.
#[test]
fn capped_psd_stress_stays_psd() {
    let cap = YieldCap::drucker_prager(M);
    let uni = Matrix3::from_diagonal(&Vector3::new(0.0, 0.0, 1e3));
    let (p, q) = invariants(&uni);
    assert!((q / p - 3.0).abs() < 1e-12);
    let (out, act) = cap.apply(&uni);
    assert_eq!(act, CapAction::Scaled);
    let (p2, q2) = invariants(&out);
    assert!((q2 / p2 - M).abs() < 1e-12);
    let mut rng = Lcg(3);
    for _ in 0..2000 {
        let a = rng.sym(3e4, 2e4);
        let s = a * a.transpose() / 3e4; // PSD
        let ev = cap.apply(&s).0.symmetric_eigenvalues();
        assert!(ev.min() >= -1e-12 * s.norm(), "{ev}");
    }
}

/// The friction-angle readings: b = 0 is the textbook triaxial-compression match
/// sin(phi) = 3M/(6 + M), b = 1/2 is sin(phi) = M / sqrt(3); and at any b a principal stress
/// state built with that b on the cone has exactly that Mohr-Coulomb angle.
#[test]
fn friction_angle_readings() {
    for m in [0.5f64, 0.99, 1.2] {
        let tc = (3.0 * m / (6.0 + m)).asin().to_degrees();
        assert!((friction_angle_deg(m, 0.0) - tc).abs() < 1e-12);
        let ps = (m / 3f64.sqrt()).asin().to_degrees();
        assert!((friction_angle_deg(m, 0.5) - ps).abs() < 1e-12);
        for b in [0.0, 0.25, 0.5, 0.75, 1.0] {
            // sigma_1 = 1, sigma_3 = x, sigma_2 = x + b (1 - x): pick x so that q/p = m.
            let ratio = |x: f64| {
                let s = Matrix3::from_diagonal(&Vector3::new(1.0, x + b * (1.0 - x), x));
                let (p, q) = invariants(&s);
                q / p
            };
            let (mut lo, mut hi) = (0.0, 1.0); // q/p falls from ratio(0) to 0 as x -> 1
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if ratio(mid) > m {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            let x = 0.5 * (lo + hi);
            if ratio(0.0) < m {
                continue; // this b cannot reach q/p = m without tension
            }
            let mc = ((1.0 - x) / (1.0 + x)).asin().to_degrees();
            assert!((friction_angle_deg(m, b) - mc).abs() < 1e-9, "m {m} b {b}");
        }
    }
}

/// The monotonic-loading law through the trait: `stress` is the law as printed (bitwise equal to the
/// same law with the cap removed, i.e. an old law file), `admissible` caps and counts; a law
/// without the cap returns every stress bitwise and counts nothing.
#[test]
fn old_law_file_without_the_key_loads_and_gives_bitwise_the_same_stress() {
    // The monotonic-loading law: a cap without the plasticity block that needs it.
    let shipped_path = || root().join("calibration/glass-200um-monotonic.json");
    let text = std::fs::read_to_string(shipped_path()).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(v.get("yield_cap").is_some(), "the shipped law has a cap");
    v.as_object_mut().unwrap().remove("yield_cap");
    let old_text = serde_json::to_string_pretty(&v).unwrap();
    let old = LawFile::parse(&old_text, Path::new("old.json"))
        .unwrap()
        .to_law(Path::new("old.json"))
        .unwrap();
    let new = LawFile::load_law(&shipped_path()).unwrap();
    assert!(old.yield_cap.is_none() && new.yield_cap.is_some());
    let hand = LawFile::load_law(&root().join("calibration/handwritten-glass.json")).unwrap();
    assert!(hand.yield_cap.is_none());
    let mut rng = Lcg(11);
    let (mut c_old, mut c_new) = (ClampCounts::default(), ClampCounts::default());
    let mut capped = 0;
    for _ in 0..3000 {
        let mut e = Matrix3::zeros();
        let mut d = Matrix3::zeros();
        for i in 0..3 {
            for j in i..3 {
                let x = 0.05 * rng.next() - if i == j { 0.02 } else { 0.0 };
                e[(i, j)] = x;
                e[(j, i)] = x;
                let y = 5.0 * rng.next();
                d[(i, j)] = y;
                d[(j, i)] = y;
            }
        }
        let rho = 1480.0 + 60.0 * (rng.next() + 1.0);
        let so = old.stress(&e, &d, rho, &mut c_old);
        let sn = new.stress(&e, &d, rho, &mut c_new);
        assert_eq!(so, sn, "stress must not depend on the cap");
        assert_eq!(old.admissible(&so, &mut c_old), so);
        let a = new.admissible(&sn, &mut c_new);
        if a != sn {
            capped += 1;
        }
    }
    assert_eq!(c_old.yield_cap, 0);
    assert_eq!(c_new.yield_cap, capped);
    assert!(capped > 0);
    assert_eq!(c_old.evaluations, c_new.evaluations);
    // Serialised counts carry the new field; counts from before it (no field) read as 0.
    let js = serde_json::to_value(c_new).unwrap();
    assert_eq!(js["yield_cap"].as_u64(), Some(capped));
    let before: ClampCounts =
        serde_json::from_str(r#"{"strain":1,"density":2,"rate":3,"evaluations":4}"#).unwrap();
    assert_eq!(before.yield_cap, 0);
}

/// The law-file block round-trips exactly and bad values are rejected naming the field.
#[test]
fn law_file_yield_cap_round_trip_and_rejections() {
    let text = std::fs::read_to_string(shipped_path()).unwrap();
    let f = LawFile::parse(&text, Path::new("l.json")).unwrap();
    let again = serde_json::to_string_pretty(&f).unwrap();
    let g = LawFile::parse(&again, Path::new("l.json")).unwrap();
    assert_eq!(f, g);
    let law: YuuUmekage = g.to_law(Path::new("l.json")).unwrap();
    assert_eq!(
        law.yield_cap.unwrap().m,
        f.yield_cap.as_ref().unwrap().m.value
    );
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let bad = |edit: &dyn Fn(&mut serde_json::Value)| parse_error(&v, edit);
    let e = bad(&|w| w["yield_cap"]["M"]["value"] = (-0.5).into());
    assert!(e.contains("yield_cap.M"), "{e}");
    let e = bad(&|w| w["yield_cap"]["M"]["value"] = 3.5.into());
    assert!(e.contains("yield_cap.M"), "{e}");
    let e = bad(&|w| w["yield_cap"]["M"]["unit"] = "Pa".into());
    assert!(e.contains("yield_cap.M") && e.contains("unit"), "{e}");
    let e = bad(&|w| w["yield_cap"]["form"] = "mohr_coulomb".into());
    assert!(e.contains("yield_cap.form"), "{e}");
    let e = bad(&|w| w["yield_cap"]["slope"] = 1.0.into());
    assert!(e.contains("slope"), "{e}");
}

/// The error of parsing law file `v` after `edit` (which must make it invalid).
fn parse_error(v: &serde_json::Value, edit: &dyn Fn(&mut serde_json::Value)) -> String {
    let mut w = v.clone();
    edit(&mut w);
    match LawFile::parse(&w.to_string(), Path::new("l.json")) {
        Ok(_) => panic!("must fail"),
        Err(e) => e.to_string(),
    }
}

fn sample(run: &str, step: u64, s: Matrix3<f64>) -> Sample {
    Sample {
        run: run.into(),
        step,
        time: step as f64,
        rho_b: 1500.0,
        phi: 0.6,
        e: Matrix3::zeros(),
        d: Matrix3::zeros(),
        s,
        extra: Default::default(),
    }
}

/// The fit on constructed samples: a run whose last 40 % has q/p = 0.5, 0.6, ..., with earlier
/// samples at q/p = 2 (a transient peak), a held-out run at q/p = 2, a low-pressure sample at
/// q/p = 2 and a run not matching the patterns: M is exactly the quantile of the steady pool.
#[test]
fn fit_takes_the_quantile_of_the_steady_training_pool() {
    let st = |p: f64, r: f64| {
        // Triaxial compression state with mean p and q/p = r: sigma = p I + q diag(2,-1,-1)/3.
        let q = r * p;
        Matrix3::from_diagonal(&Vector3::new(p + 2.0 * q / 3.0, p - q / 3.0, p - q / 3.0))
    };
    let mut s = Vec::new();
    let mut held = Vec::new();
    for k in 0..6 {
        s.push(sample("shear_a", k, st(2e4, 2.0)));
        held.push(false);
    }
    for k in 0..4 {
        s.push(sample("shear_a", 6 + k, st(2e4, 0.5 + 0.1 * k as f64)));
        held.push(false);
    }
    s.push(sample("shear_b", 9, st(2e4, 2.0)));
    held.push(true);
    s.push(sample("other", 9, st(2e4, 2.0)));
    held.push(false);
    s[9] = sample("shear_a", 9, st(500.0, 2.0)); // last sample, below min_pressure
    let cfg = YieldCapConfig {
        runs: vec!["shear_*".into()],
        steady_fraction: 0.4,
        min_pressure: 1000.0,
        quantile: 0.5,
        form: "drucker_prager".into(),
        alpha: None,
        use_held_out: false,
    };
    let (cap, fit) = yield_cap::fit(&cfg, &s, &held).unwrap();
    // Pool: q/p 0.5, 0.6, 0.7 (0.8 replaced by the low-pressure sample): median 0.6.
    assert_eq!(fit.samples, 3);
    assert!((cap.m - 0.6).abs() < 1e-12, "{}", cap.m);
    assert_eq!(fit.runs_used, vec!["shear_a".to_string()]);
    let cfg1 = YieldCapConfig {
        quantile: 1.0,
        ..cfg.clone()
    };
    assert!((yield_cap::fit(&cfg1, &s, &held).unwrap().0.m - 0.7).abs() < 1e-12);
    // Triaxial compression states: b = 0, and the DEM angle is the textbook one.
    assert!(fit.lode_b_mean.abs() < 1e-9);
    let want = (0..3)
        .map(|k| friction_angle_deg(0.5 + 0.1 * k as f64, 0.0))
        .sum::<f64>()
        / 3.0;
    assert!((fit.dem_friction_angle_mean_deg - want).abs() < 1e-9);
    let none = YieldCapConfig {
        runs: vec!["nothing*".into()],
        ..cfg
    };
    assert!(yield_cap::fit(&none, &s, &held).is_err());
}

/// The shipped cap reproduces the DEM material's friction. Computed here from the DEM
/// samples independently of the fitting code (own pool, own eigenvalues, own quantile): the
/// last 40 % of each quasi-static training shear run, p >= 1 kPa.
/// - M equals the 99th percentile of q/p of that pool (to 1e-12: the provenance is exact);
/// - the DEM's mean Mohr-Coulomb angle asin((s1 - s3)/(s1 + s3)) over the pool is in the
///   material's documented 28-30 deg within 1 deg (dem-data/README.md);
/// - M read at the pool's mean b lies between that mean angle and 3 deg above it (M is the
///   upper envelope of the fluctuating steady state, whose angle spread is ~3 deg), and
///   within 1 deg of the DEM's own 99th-percentile angle.
#[test]
fn fitted_m_reproduces_the_dem_friction_angle() {
    let samples = grainsph::samples::read_csv_file(&root().join("dem-data/samples.csv")).unwrap();
    let runs = [
        "lmp_ss60_r5",
        "lmp_ss60_r50",
        "lmp_tp60_r5",
        "lmp_tp60_r500",
        "ps60_r2",
        "ps60_r20",
        "ps62_r2",
        "ps62_r20",
    ];
    let (mut ratio, mut angle, mut bsum) = (Vec::new(), Vec::new(), 0.0);
    for r in runs {
        let mut v: Vec<&Sample> = samples.iter().filter(|s| s.run == r).collect();
        assert!(!v.is_empty(), "{r}");
        v.sort_by_key(|s| s.step);
        let keep = (v.len() as f64 * 0.4).ceil() as usize;
        for s in &v[v.len() - keep..] {
            let t = s.s;
            let p = t.trace() / 3.0;
            if p < 1000.0 {
                continue;
            }
            let dv = t - Matrix3::identity() * p;
            let j2 = 0.5 * (dv * dv).trace();
            ratio.push((3.0 * j2).sqrt() / p);
            let mut l: Vec<f64> = t.symmetric_eigenvalues().iter().copied().collect();
            l.sort_by(|a, b| b.partial_cmp(a).unwrap());
            angle.push(((l[0] - l[2]) / (l[0] + l[2])).asin().to_degrees());
            bsum += (l[1] - l[2]) / (l[0] - l[2]);
        }
    }
    let n = ratio.len();
    assert!(n > 1000);
    let q99 = |v: &mut Vec<f64>| {
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let pos = 0.99 * (v.len() - 1) as f64;
        let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
        v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
    };
    let m = q99(&mut ratio);
    let mean_angle = angle.iter().sum::<f64>() / n as f64;
    let angle99 = q99(&mut angle);
    let b = bsum / n as f64;
    let law = LawFile::load_law(&shipped_path()).unwrap();
    let cap = law.yield_cap.expect("the shipped law has a yield cap");
    assert!((cap.m / m - 1.0).abs() < 1e-12, "M {} vs {m}", cap.m);
    assert!((27.0..=31.0).contains(&mean_angle), "{mean_angle}");
    let phi = cap.friction_angle_deg(b);
    assert!(
        phi >= mean_angle && phi <= mean_angle + 3.0,
        "{phi} vs DEM {mean_angle}"
    );
    assert!((phi - angle99).abs() < 1.0, "{phi} vs DEM 99 % {angle99}");
}

/// The cap in the solver's law pass: a 2D block of the shipped law (12 x 12 IPs, 1 mm, packing
/// 0.60) released in a box collapses under gravity. Every stress the law pass hands to the
/// momentum equation is on or inside the cone (q <= M p to 1e-12) and free of tension (the
/// cutoff comes first, the cap keeps it), and the cap acted (counted in the solver's law
/// counters). The same run without the cap does carry stresses far outside the cone (q/p up
/// to the cutoff's limit of 3), so the assertion is not vacuous.
#[test]
fn solver_stresses_stay_inside_the_cone() {
    use grainsph::sph::{Boundaries, Dim, Particles, Settings, Solver};
    let dx = 1e-3;
    let run = |law: YuuUmekage| {
        let p = Particles::lattice(
            Vector3::zeros(),
            Vector3::new(12.0 * dx, 0.0, 12.0 * dx),
            dx,
            1500.0,
            Dim::Two,
        );
        let b = Boundaries::closed_box(Vector3::zeros(), Vector3::new(0.04, 0.0, 0.03), true);
        let settings = Settings {
            dim: Dim::Two,
            m0: 1500.0 * dx * dx,
            ..Settings::default()
        };
        let mut s = Solver::new(p, law, b, settings).unwrap();
        let mut worst = 0.0f64;
        for _ in 0..400 {
            s.step().unwrap();
            for t in s.stress() {
                let (p, q) = invariants(t);
                if p > 0.0 {
                    worst = worst.max(q / p);
                }
            }
        }
        (s, worst)
    };
    let law = LawFile::load_law(&shipped_path()).unwrap();
    let m = law.yield_cap.unwrap().m;
    let (s, worst) = run(law);
    for t in s.stress() {
        let (p, q) = invariants(t);
        assert!(p >= 0.0 && q <= m * p * (1.0 + 1e-12) + 1e-9, "p {p} q {q}");
        let ev = t.symmetric_eigenvalues();
        assert!(ev.min() >= -1e-9 * t.norm().max(1.0), "{ev}");
    }
    assert!(worst <= m * (1.0 + 1e-12), "{worst}");
    assert!(s.diagnostics().eval.law.yield_cap > 0);
    let mut nocap = law;
    nocap.yield_cap = None;
    let (s2, worst2) = run(nocap);
    assert_eq!(s2.diagnostics().eval.law.yield_cap, 0);
    assert!(
        worst2 > 1.5 * m,
        "without the cap q/p reached only {worst2}"
    );
}

/// A principal stress state with mean `p`, q/p = `r` and Lode parameter `b`, rotated by `rot`.
fn state_b(p: f64, r: f64, b: f64, rot: &Matrix3<f64>) -> Matrix3<f64> {
    // Deviator of (1, b, 0) scaled to q = r p.
    let m = (1.0 + b) / 3.0;
    let d = Vector3::new(1.0 - m, b - m, -m);
    let q1 = (1.5 * d.norm_squared()).sqrt();
    let s = Matrix3::identity() * p + Matrix3::from_diagonal(&(d * (r * p / q1)));
    rot * s * rot.transpose()
}

/// The Lode-smooth section (Sheng et al. 2000): its slope is M in triaxial compression and
/// alpha M in extension (exact: g is 1 and alpha there); alpha = (3 - sin phi)/(3 + sin phi)
/// gives the Mohr-Coulomb angle phi at both corners (1e-9 deg); alpha = 1 is the circle
/// (1e-12); and the section is convex for alpha in [0.62, 1]: the midpoint of any two stresses
/// on it at the same p is admissible (2000 random pairs per alpha).
#[test]
fn lode_smooth_section_meets_its_corners_and_is_convex() {
    assert!((lode_sin3_of_b(0.0) - 1.0).abs() < 1e-12);
    assert!((lode_sin3_of_b(1.0) + 1.0).abs() < 1e-12);
    assert!(lode_sin3_of_b(0.5).abs() < 1e-12);
    for phi in [20.0f64, 26.0, 35.0, 44.0] {
        let sp = phi.to_radians().sin();
        let alpha = (3.0 - sp) / (3.0 + sp);
        let m = 6.0 * sp / (3.0 - sp);
        let cap = YieldCap::lode_smooth(m, alpha);
        assert!(cap.check().is_none(), "{phi}");
        assert!((cap.friction_angle_deg(0.0) - phi).abs() < 1e-9);
        assert!((cap.friction_angle_deg(1.0) - phi).abs() < 1e-9);
        // Between the corners the smooth section lies outside the Mohr-Coulomb hexagon's
        // inscribed circle and within its circumscribed one: phi_tc <= angle <= DP's.
        for b in [0.25, 0.5, 0.75] {
            let a = cap.friction_angle_deg(b);
            assert!(
                a >= phi - 1e-9 && a <= friction_angle_deg(m, b) + 1e-9,
                "{phi} {b} {a}"
            );
        }
    }
    let circle = YieldCap::lode_smooth(M, 1.0);
    for b in [0.0, 0.3, 0.7, 1.0] {
        assert!((circle.friction_angle_deg(b) - friction_angle_deg(M, b)).abs() < 1e-12);
    }
    assert!(YieldCap::lode_smooth(M, 0.61).check().is_some());
    assert!(YieldCap::lode_smooth(M, 1.01).check().is_some());
    let mut rng = Lcg(5);
    for alpha in [0.62, 0.75, 0.9] {
        let cap = YieldCap::lode_smooth(M, alpha);
        for _ in 0..2000 {
            let on = |b: f64| {
                let s0 = state_b(1e4, 1.0, b, &Matrix3::identity());
                let r = cap.slope_of(&s0);
                state_b(1e4, r, b, &Matrix3::identity())
            };
            let (b1, b2) = (0.5 + 0.5 * rng.next(), 0.5 + 0.5 * rng.next());
            let mid = (on(b1) + on(b2)) * 0.5;
            let (p, q) = invariants(&mid);
            assert!(
                q <= cap.slope_of(&mid) * p * (1.0 + 1e-12),
                "alpha {alpha}: b {b1} {b2}"
            );
        }
    }
}

/// The return onto the Lode-smooth cone: inadmissible stresses land on it (q = M g p to 1e-12)
/// with p and the Lode angle kept (radial in the deviatoric plane), admissible ones come back
/// bitwise, p <= 0 gives zero; and the return commutes with rotation (1e-12).
#[test]
fn lode_smooth_return_is_radial_and_objective() {
    let cap = YieldCap::lode_smooth(M, 0.8);
    let mut rng = Lcg(21);
    let (mut kept, mut scaled) = (0, 0);
    for _ in 0..20000 {
        let s = rng.sym(3e4, 2e4);
        let (p, dev) = mean_and_deviator(&s);
        let q = (1.5 * dev.norm_squared()).sqrt();
        let (out, act) = cap.apply(&s);
        match act {
            CapAction::Kept => {
                kept += 1;
                assert!(p >= 0.0 && q <= cap.slope_of(&s) * p);
                assert_eq!(out, s);
            }
            CapAction::Scaled => {
                scaled += 1;
                let (p2, dev2) = mean_and_deviator(&out);
                let q2 = (1.5 * dev2.norm_squared()).sqrt();
                assert!((p2 - p).abs() <= 1e-15 * s.norm());
                assert!((q2 / (cap.slope_of(&out) * p) - 1.0).abs() <= 1e-12);
                assert!((lode_sin3(&dev2, q2) - lode_sin3(&dev, q)).abs() <= 1e-9);
                assert!(q > cap.slope_of(&s) * p);
            }
            CapAction::Zeroed => assert!(p <= 0.0),
        }
        let axis = Vector3::new(rng.next(), rng.next(), rng.next() + 1.5);
        let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), rng.next() * 3.0)
            .into_inner();
        let a = cap.apply(&(r * s * r.transpose())).0;
        let b = r * out * r.transpose();
        assert!((a - b).norm() <= 1e-12 * s.norm());
    }
    assert!(kept > 100 && scaled > 100, "{kept} {scaled}");
}

/// The Lode-smooth fit on constructed steady states: samples at b = 0, 0.27 and 1 whose q/p
/// follow a section with alpha 0.8 and level 0.9, with +-2 % scatter. The fit recovers alpha
/// within 0.01, puts M at the quantile of (q/p)/g (its 0.5 quantile within 2 % of 0.9), and
/// its RMS is below the circle's. A pool of plane-strain states alone (sin 3 theta ~ 0.6) is
/// refused as not exciting alpha, and a fixed alpha is taken as given.
#[test]
fn lode_smooth_fit_recovers_the_section_and_refuses_a_narrow_pool() {
    let truth = YieldCap::lode_smooth(0.9, 0.8);
    let mut rng = Lcg(9);
    let mut s = Vec::new();
    for (run, b) in [("axc", 0.0), ("ps", 0.27), ("axe", 1.0)] {
        for k in 0..200 {
            let r = truth.m * truth.lode_factor(lode_sin3_of_b(b)) * (1.0 + 0.02 * rng.next());
            s.push(sample(run, k, state_b(3e4, r, b, &Matrix3::identity())));
        }
    }
    let held = vec![false; s.len()];
    let cfg = YieldCapConfig {
        runs: vec!["ax*".into(), "ps".into()],
        steady_fraction: 1.0,
        min_pressure: 1000.0,
        quantile: 0.5,
        form: "lode_smooth".into(),
        alpha: None,
        use_held_out: false,
    };
    let (cap, fit) = yield_cap::fit(&cfg, &s, &held).unwrap();
    let lode = fit.lode.as_ref().unwrap();
    assert!((cap.alpha() - 0.8).abs() < 0.01, "alpha {}", cap.alpha());
    assert!((cap.m / 0.9 - 1.0).abs() < 0.02, "M {}", cap.m);
    assert!(
        lode.rms_q_over_p < 0.5 * lode.rms_q_over_p_circle,
        "{lode:?}"
    );
    assert_eq!(lode.per_run.len(), 3);
    let narrow = YieldCapConfig {
        runs: vec!["ps".into()],
        ..cfg.clone()
    };
    let e = yield_cap::fit(&narrow, &s, &held).unwrap_err().to_string();
    assert!(e.contains("not excited") && e.contains("alpha"), "{e}");
    let fixed = YieldCapConfig {
        alpha: Some(0.7),
        ..narrow
    };
    let (c, f) = yield_cap::fit(&fixed, &s, &held).unwrap();
    assert_eq!(c.alpha(), 0.7);
    assert_eq!(f.lode.unwrap().how, "fixed");
}

/// The Lode-smooth law-file block round-trips and names its field when alpha is missing, out
/// of range or given to the circle.
#[test]
fn lode_smooth_law_file_block_round_trips_and_rejects_bad_alpha() {
    let text = std::fs::read_to_string(shipped_path()).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["yield_cap"]["form"] = "lode_smooth".into();
    v["yield_cap"]["alpha"] = serde_json::json!({"value": 0.8, "unit": "1"});
    let f = LawFile::parse(&v.to_string(), Path::new("l.json")).unwrap();
    let law: YuuUmekage = f.to_law(Path::new("l.json")).unwrap();
    assert_eq!(
        law.yield_cap.unwrap(),
        YieldCap::lode_smooth(f.yield_cap.as_ref().unwrap().m.value, 0.8)
    );
    let g = LawFile::parse(
        &serde_json::to_string_pretty(&f).unwrap(),
        Path::new("l.json"),
    )
    .unwrap();
    assert_eq!(f, g);
    let bad = |edit: &dyn Fn(&mut serde_json::Value)| parse_error(&v, edit);
    let e = bad(&|w| w["yield_cap"]["alpha"]["value"] = 0.5.into());
    assert!(e.contains("yield_cap.alpha"), "{e}");
    let e = bad(&|w| {
        w["yield_cap"].as_object_mut().unwrap().remove("alpha");
    });
    assert!(e.contains("yield_cap.alpha"), "{e}");
    let e = bad(&|w| w["yield_cap"]["form"] = "drucker_prager".into());
    assert!(e.contains("yield_cap.alpha"), "{e}");
}

/// The Lode-smooth option follows the DEM's axisymmetric runs, computed here from
/// `dem-data/samples.csv` with own code (last 40 % of each run, p >= 1 kPa, medians):
/// - the DEM's q/p in extension over compression is 0.7-0.9: the circle (1) is not the
///   material's section, nor is Mohr-Coulomb at the compression angle ((3 - sin)/(3 + sin),
///   0.75) off by more than 0.05;
/// - the option's alpha is within 0.05 of that ratio (alpha is fitted over the whole pool, the
///   ratio from two runs);
/// - its friction angles in compression and extension are at or above the DEM's medians and
///   within 3.5 deg of them (the cap is the 99th percentile; the steady state's angle spreads
///   over ~3 deg), while the circle's extension angle is more than 6 deg above the DEM's.
#[test]
fn the_lode_cap_follows_the_dem_compression_and_extension_runs() {
    let samples = grainsph::samples::read_csv_file(&root().join("dem-data/samples.csv")).unwrap();
    let median_of = |run: &str| -> (f64, f64) {
        let mut v: Vec<&Sample> = samples.iter().filter(|s| s.run == run).collect();
        assert!(!v.is_empty(), "{run}");
        v.sort_by_key(|s| s.step);
        let keep = (v.len() as f64 * 0.4).ceil() as usize;
        let (mut r, mut a) = (Vec::new(), Vec::new());
        for s in &v[v.len() - keep..] {
            let p = s.s.trace() / 3.0;
            if p < 1000.0 {
                continue;
            }
            let dv = s.s - Matrix3::identity() * p;
            r.push((1.5 * (dv * dv).trace()).sqrt() / p);
            let mut l: Vec<f64> = s.s.symmetric_eigenvalues().iter().copied().collect();
            l.sort_by(|a, b| b.partial_cmp(a).unwrap());
            a.push(((l[0] - l[2]) / (l[0] + l[2])).asin().to_degrees());
        }
        let med = |v: &mut Vec<f64>| {
            v.sort_by(|a, b| a.partial_cmp(b).unwrap());
            let n = v.len();
            if n % 2 == 1 {
                v[n / 2]
            } else {
                0.5 * (v[n / 2 - 1] + v[n / 2])
            }
        };
        (med(&mut r), med(&mut a))
    };
    let (rc, ac) = median_of("axc60_r20");
    let (re, ae) = median_of("axe60_r20");
    let ratio = re / rc;
    assert!((0.7..=0.9).contains(&ratio), "DEM ratio {ratio}");
    let sp = ac.to_radians().sin();
    assert!(
        (ratio - (3.0 - sp) / (3.0 + sp)).abs() < 0.05,
        "{ratio} vs MC"
    );
    let lode = LawFile::load_law(&root().join("calibration/glass-200um-lode.json"))
        .unwrap()
        .yield_cap
        .unwrap();
    assert!(
        (lode.alpha() - ratio).abs() < 0.05,
        "alpha {} vs {ratio}",
        lode.alpha()
    );
    for (b, dem) in [(0.0, ac), (1.0, ae)] {
        let phi = lode.friction_angle_deg(b);
        assert!(phi >= dem && phi <= dem + 3.5, "b {b}: {phi} vs DEM {dem}");
    }
    let circle = LawFile::load_law(&shipped_path())
        .unwrap()
        .yield_cap
        .unwrap();
    assert!(circle.friction_angle_deg(1.0) > ae + 6.0);
}
