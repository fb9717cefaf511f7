//! The pluggable law boundary and the laws that carry arrested states: the Yuu & Umekage
//! elastic-strain return (`law::Plasticity`), the mu(I) comparator (`law::mu_i`), the
//! registry of tagged law files, and a released 2D block that must stand as a heap.

use grainsph::law::tension::{clip_tension, compressive};
use grainsph::law::yield_cap::invariants;
use grainsph::law::{
    AnyLaw, ClampCounts, ConstitutiveLaw, LawFile, MaterialRules, Plasticity, StateAction,
    YuuUmekage,
};
use grainsph::scene::run::{run, RunOptions};
use nalgebra::Matrix3;
use std::path::{Path, PathBuf};

mod common;
use common::Lcg;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn shipped() -> YuuUmekage {
    LawFile::load_law(&root().join("calibration/glass-200um.json")).unwrap()
}

/// The monotonic-loading reading (no plasticity block).
const MONOTONIC: &str = "calibration/glass-200um-monotonic.json";

/// Without the new options the law is the printed one bitwise: the carried stress, wave
/// speed, transport and projection of the monotonic-loading law file equal the rule written
/// out by hand (reset at rho_0, law, tension cutoff, cap), through the registry too.
#[test]
fn printed_law_is_unchanged_bitwise_without_the_new_options() {
    let law = LawFile::load_law(&root().join(MONOTONIC)).unwrap();
    assert!(law.plasticity.is_none());
    let any = AnyLaw::load(&root().join(MONOTONIC)).unwrap();
    assert_eq!(any.tag(), "yuu_umekage");
    let rules = MaterialRules::default();
    let mut g = Lcg(11);
    for k in 0..4000 {
        let e = g.sym(0.05, -0.01);
        let d = g.sym(20.0, 0.0);
        let rho = 1440.0 + 120.0 * (0.5 + 0.5 * g.next());
        let mut c1 = ClampCounts::default();
        let e_eff = if rho <= law.state.rho_0 {
            Matrix3::zeros()
        } else {
            e
        };
        let (mut s, c) = law.stress_and_wave_speed(&e_eff, &d, rho, &mut c1);
        if !compressive(&s) {
            s = clip_tension(&s);
        }
        let s = law.admissible(&s, &mut c1);
        let mut c2 = ClampCounts::default();
        let (s2, cw2) = any.carried_stress(&e, &d, rho, rho, &rules, &mut c2);
        assert_eq!(s, s2, "sample {k}");
        assert_eq!(c, cw2);
        assert_eq!(c1, c2);
        assert_eq!(any.transported(&e, rho), e_eff);
        let (mut ea, mut eb) = (e, e);
        let act = any.project_state(&mut ea, rho, &d, &rules);
        if rho <= law.state.rho_0 {
            eb = Matrix3::zeros();
            assert_eq!(act, StateAction::Reset);
        } else {
            law.cap_strain(&mut eb);
        }
        assert_eq!(ea, eb);
    }
}

/// The shipped law, which carries the elasto-plastic reading (reset at phi 0.55).
fn plastic() -> YuuUmekage {
    let l = shipped();
    assert_eq!(
        l.plasticity,
        Some(Plasticity {
            reset_density: 0.55 * 2500.0
        })
    );
    l
}

/// The return puts the stress of the stored strain on the cap (q = M p to 1e-8 relative) and
/// keeps the volumetric part of the strain; a strain inside the cap is untouched bitwise; the
/// carried stress of a returned strain is its law stress (the cap no longer acts).
#[test]
fn the_return_keeps_stress_on_the_cap_and_the_strain_consistent_with_it() {
    let law = plastic();
    let m = law.yield_cap.unwrap().m;
    let rules = MaterialRules::default();
    let mut g = Lcg(5);
    let (mut returned, mut kept) = (0, 0);
    for _ in 0..2000 {
        // Compressed (volumetric strain negative in the tension-positive Almansi tensor)
        // plus a shear of either sense.
        let e = g.sym(0.03, -0.02);
        let rho = 1480.0 + 80.0 * (0.5 + 0.5 * g.next());
        let mut cc = ClampCounts::default();
        let before = law.stress(&e, &Matrix3::zeros(), rho, &mut cc);
        let mut e2 = e;
        let act = law.project_state(&mut e2, rho, &Matrix3::zeros(), &rules);
        assert!((e2.trace() - e.trace()).abs() < 1e-15);
        let mut s = law.stress(&e2, &Matrix3::zeros(), rho, &mut cc);
        if !compressive(&s) {
            s = clip_tension(&s);
        }
        let (p, q) = invariants(&s);
        match act {
            StateAction::Returned => {
                returned += 1;
                assert!(p > 0.0);
                assert!(
                    (q - m * p).abs() <= 1e-8 * (q + m * p),
                    "q/p = {} vs M = {m}",
                    q / p
                );
                let mut c2 = ClampCounts::default();
                let (sc, _) = law.carried_stress(&e2, &Matrix3::zeros(), rho, rho, &rules, &mut c2);
                assert!((sc - s).norm() <= 1e-6 * s.norm());
            }
            StateAction::Kept | StateAction::Capped => {
                kept += 1;
                let (p0, q0) = invariants(&if compressive(&before) {
                    before
                } else {
                    clip_tension(&before)
                });
                if act == StateAction::Kept {
                    assert_eq!(e2, e);
                    // Beyond the cap only where no strain on the ray carries a stress on it:
                    // the volumetric part alone carries no compression (the documented case
                    // of `return_to_cap`; the solver's cap then scales the stress).
                    let vol = Matrix3::identity() * (e.trace() / 3.0);
                    let sv = law.stress(&vol, &Matrix3::zeros(), rho, &mut cc);
                    let pv = invariants(&clip_tension(&sv)).0;
                    assert!(
                        q0 <= m * p0 * (1.0 + 1e-9) || p0 <= 0.0 || pv <= 0.0,
                        "kept beyond the cap: q/p {} > M {m}, volumetric p {pv}",
                        q0 / p0
                    );
                }
            }
            StateAction::Reset => panic!("rho {rho} is above the reset density"),
        }
    }
    assert!(
        returned > 50 && kept > 50,
        "{returned} returned, {kept} kept"
    );
}

/// The return commutes with the symmetries of the law itself (the cubic group: the lab-frame
/// Yuu & Umekage law is invariant under axis permutations, not under every rotation), and
/// the memory survives between the reset density and rho_0 (no stress there, no reset).
#[test]
fn the_return_commutes_with_the_laws_symmetry_and_memory_survives_below_rho_0() {
    let law = plastic();
    let rules = MaterialRules::default();
    let perm = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0);
    let mut g = Lcg(9);
    for _ in 0..500 {
        let e = g.sym(0.03, -0.02);
        let rho = 1500.0;
        let (mut a, mut b) = (e, perm * e * perm.transpose());
        law.project_state(&mut a, rho, &Matrix3::zeros(), &rules);
        law.project_state(&mut b, rho, &Matrix3::zeros(), &rules);
        assert!((perm * a * perm.transpose() - b).norm() <= 1e-9 * e.norm());
    }
    let e = Matrix3::new(-0.01, 0.004, 0.0, 0.004, -0.01, 0.0, 0.0, 0.0, -0.01);
    let mut e2 = e;
    let rho = 0.5 * (law.state.rho_0 + 0.55 * 2500.0);
    assert_eq!(
        law.project_state(&mut e2, rho, &Matrix3::zeros(), &rules),
        StateAction::Kept
    );
    assert_eq!(e2, e);
    let mut cc = ClampCounts::default();
    let (s, _) = law.carried_stress(&e, &Matrix3::zeros(), rho, rho, &rules, &mut cc);
    assert_eq!(s, Matrix3::zeros());
    assert_eq!(law.transported(&e, rho), e);
}

/// Tagged law files: the mu(I) file loads through the registry, an unknown tag names the
/// known ones, and a law file round-trips.
#[test]
fn tagged_law_files_select_their_law() {
    let p = root().join("calibration/glass-200um-mu-i.json");
    let any = AnyLaw::load(&p).unwrap();
    assert_eq!(any.tag(), "mu_i");
    let text = std::fs::read_to_string(&p)
        .unwrap()
        .replace("\"law\": \"mu_i\"", "\"law\": \"nonesuch\"");
    let e = AnyLaw::parse(&text, Path::new("x.json"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("nonesuch") && e.contains("yuu_umekage") && e.contains("mu_i"),
        "{e}"
    );
    let bad = std::fs::read_to_string(&p)
        .unwrap()
        .replace("\"unit\": \"m\"", "\"unit\": \"mm\"");
    let e = AnyLaw::parse(&bad, Path::new("x.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("grain_diameter") && e.contains("mm"), "{e}");
}

fn heap(law: &Path, tag: &str) -> serde_json::Value {
    heap_at(law, tag, "4 mm", "3 s")
}

/// The heap scene with `law` at resolution `h0` and release cap `cap`; its summary.
fn heap_at(law: &Path, tag: &str, h0: &str, cap: &str) -> serde_json::Value {
    let out = std::env::temp_dir().join(format!("grainsph-heap-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = RunOptions {
        scene: Some(root().join("examples/heap-2d.toml")),
        law: Some(law.to_path_buf()),
        out: out.clone(),
        overrides: vec![
            format!("resolution.h0=\"{h0}\""),
            format!("stages.release.duration=\"{cap}\""),
        ],
        quiet: true,
        no_figures: true,
        ..Default::default()
    };
    run(&o).unwrap();
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&out);
    s
}

/// A released 2D block on a plate (the DEM heap's geometry at h0 = 4 mm) comes to rest (the
/// scene's rule, the DEM runs': kinetic energy below 1e-6 M g (z_max - z_min), reached at
/// about 1 s, well before the 3 s cap) as a heap at the mu(I) law's
/// own angle: within 5 degrees of atan(mu_s / sqrt 3), the slope at which a flowing layer of
/// the law arrests (its static Mohr-Coulomb angle asin(mu_s / sqrt 3) is 3.7 degrees higher).
/// The band covers the resolution: 5 IPs across the heap's height, the flank fit's standard
/// error is 2.2 degrees, and the angle rises by 1.9 degrees from h0 4 to 2 mm.
#[test]
fn a_released_block_comes_to_rest_at_the_mu_i_laws_angle() {
    let p = root().join("calibration/glass-200um-mu-i.json");
    let AnyLaw::MuI(l) = AnyLaw::load(&p).unwrap() else {
        panic!("not a mu(I) law")
    };
    let own = (l.friction.mu_s / 3f64.sqrt()).atan().to_degrees();
    let s = heap(&p, "mui");
    let h = &s["heaps"]["block"];
    let a = h["angle_deg"].as_f64().unwrap_or(f64::NAN);
    assert!(
        (a - own).abs() < 5.0,
        "heap {a} deg vs the law's {own} deg: {h}"
    );
    let release = &s["stages"][1];
    let t_end = release["end_time_s"].as_f64().unwrap();
    assert!(t_end < 2.9, "the heap did not come to rest: {release}");
    // Material flowed off the plate's edges and the balance stays exact.
    let m = &s["mass_kg"];
    assert!(m["out"].as_f64().unwrap() > 0.0 && m["in_domain"].as_f64().unwrap() > 0.0);
    assert!(m["balance_error"].as_f64().unwrap().abs() < 1e-12);
}

/// A released 2D block of the shipped law in the DEM heap's geometry at h0 = 3 mm comes to rest
/// (the DEM's rule) before the 4 s cap as a heap at the DEM's angle: within 4 degrees of the
/// DEM heap's 26.2 deg (4 seeds, spread +- 0.8). The band is what this resolution allows: the
/// final heap depends on its last avalanches, so round-off-sized perturbations (the acoustic
/// Courant number 0.15 -> 0.1499 / 0.1501) give 25.9, 24.5 and 23.7 deg at 3 mm, and 25.1 deg at
/// 1 mm (24.8 at 2 mm). Both flanks stand above 18 deg: the monotonic reading (lab-frame shear
/// rows, isotropic-compression state equation) slumps to 9 deg in the same scene.
#[test]
fn a_released_block_of_the_shipped_law_comes_to_rest_at_the_dem_heaps_angle() {
    let s = heap_at(
        &root().join("calibration/glass-200um.json"),
        "yuu",
        "3 mm",
        "4 s",
    );
    let h = &s["heaps"]["block"];
    let a = h["angle_deg"].as_f64().unwrap_or(f64::NAN);
    assert!(
        (a - 26.2).abs() < 4.0,
        "heap {a} deg vs the DEM's 26.2 deg: {h}"
    );
    for side in ["left", "right"] {
        let f = h[side]["angle_deg"].as_f64().unwrap_or(f64::NAN);
        assert!(f > 18.0, "{side} flank {f} deg: {h}");
    }
    let release = &s["stages"][1];
    let t_end = release["end_time_s"].as_f64().unwrap();
    assert!(t_end < 3.9, "the heap did not come to rest: {release}");
    assert!(s["mass_kg"]["balance_error"].as_f64().unwrap().abs() < 1e-12);
}

/// `grainsph fit calibration/glass-200um.toml` reproduces the shipped law, and
/// `calibration/glass-200um-monotonic.toml` and `glass-200um-lode.toml` their files: the
/// options and the plasticity block exactly; every fitted parameter (the state equation, the
/// coefficients, B1, B2) to 1e-9 relative or within 1e-4 of its standard error in the shipped
/// file; the cap's M to 1e-9 and its section (alpha, a grid point) exactly.
/// The fit is seeded and deterministic for one build, but it ends where its convergence test
/// is met, and weakly identified parameters then move with last-bit differences of the
/// arithmetic: two builds that differ only in code outside the fit ended 2e-8 to 2e-6 apart
/// relative (B1, whose standard error is 8x its value, the most), at most 2.3e-6 of a
/// standard error. A refit that found another optimum would differ by standard errors.
#[test]
fn the_fits_reproduce_the_shipped_yuu_umekage_laws() {
    for (cfg, law) in [
        (
            "calibration/glass-200um.toml",
            "calibration/glass-200um.json",
        ),
        ("calibration/glass-200um-monotonic.toml", MONOTONIC),
        (
            "calibration/glass-200um-lode.toml",
            "calibration/glass-200um-lode.json",
        ),
    ] {
        let out = std::env::temp_dir().join(format!(
            "grainsph-refit-{}-{}.json",
            std::process::id(),
            cfg.len()
        ));
        grainsph::calibrate::run_fit(&root().join(cfg), &out, Some(false)).unwrap();
        let a = LawFile::load_law(&out).unwrap();
        let b = LawFile::load_law(&root().join(law)).unwrap();
        assert_eq!(a.options, b.options, "{cfg}");
        assert_eq!(a.plasticity, b.plasticity, "{cfg}");
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1e-300);
        let (ma, mb) = (a.yield_cap.unwrap().m, b.yield_cap.unwrap().m);
        assert!(close(ma, mb), "{cfg}: M {ma} vs {mb}");
        assert_eq!(
            a.yield_cap.unwrap().lode,
            b.yield_cap.unwrap().lode,
            "{cfg}"
        );
        let read = |p: &Path| -> serde_json::Value {
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
        };
        let (ja, jb) = (read(&out), read(&root().join(law)));
        let (pa, pb) = (
            ja["fit"]["parameters"].as_array().unwrap(),
            jb["fit"]["parameters"].as_array().unwrap(),
        );
        assert_eq!(pa.len(), pb.len(), "{cfg}");
        for (x, y) in pa.iter().zip(pb) {
            let name = y["name"].as_str().unwrap();
            assert_eq!(x["name"], y["name"], "{cfg}");
            assert_eq!(x["fixed"], y["fixed"], "{cfg}: {name}");
            let (u, v) = (x["value"].as_f64().unwrap(), y["value"].as_f64().unwrap());
            let se = y["se"].as_f64().unwrap_or(0.0);
            assert!(
                close(u, v) || (u - v).abs() <= 1e-4 * se,
                "{cfg}: {name} {u} vs {v} (standard error {se})"
            );
        }
        let _ = std::fs::remove_file(&out);
        let _ = std::fs::remove_file(out.with_extension("report.json"));
    }
}

/// `grainsph fit calibration/glass-200um-mu-i.toml` reproduces the shipped mu(I) law (every
/// parameter bitwise: the fit is a deterministic scan), and the fitted friction lies in the
/// DEM's steady q/p range.
#[test]
fn the_mu_i_fit_reproduces_the_shipped_comparator() {
    let out = std::env::temp_dir().join(format!("grainsph-mui-{}.json", std::process::id()));
    grainsph::calibrate::run_fit(
        &root().join("calibration/glass-200um-mu-i.toml"),
        &out,
        Some(false),
    )
    .unwrap();
    let read = |p: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let (a, b) = (
        read(&out),
        read(&root().join("calibration/glass-200um-mu-i.json")),
    );
    for k in [
        "state_equation",
        "shear_modulus_ratio",
        "friction",
        "grain_diameter",
        "grain_density",
        "rho_range",
    ] {
        assert_eq!(a[k], b[k], "{k}");
    }
    let mu_s = a["friction"]["mu_s"]["value"].as_f64().unwrap();
    assert!((0.8..1.0).contains(&mu_s), "mu_s {mu_s}");
    let _ = std::fs::remove_file(&out);
    let _ = std::fs::remove_file(out.with_extension("report.json"));
}
