//! The frictional yield cap (`law::yield_cap`): the return map, its invariance, the law-file
//! block (old files without it unchanged), and the fit of M from the DEM samples.

use grainsph::calibrate::config::YieldCapConfig;
use grainsph::calibrate::yield_cap;
use grainsph::law::yield_cap::{friction_angle_deg, invariants, CapAction, DruckerPrager};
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
    let cap = DruckerPrager { m: M };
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
    let cap = DruckerPrager { m: M };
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
    let cap = DruckerPrager { m: M };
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
    let bad = |edit: &dyn Fn(&mut serde_json::Value)| -> String {
        let mut w = v.clone();
        edit(&mut w);
        match LawFile::parse(&w.to_string(), Path::new("l.json")) {
            Ok(_) => panic!("must fail"),
            Err(e) => e.to_string(),
        }
    };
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
