//! The silo preview (`examples/silo-janssen.toml` at h0 4 mm, ~10 s): a plane-strain column at
//! rest between frictional walls carries its weight partly on the walls, so the declared
//! `wall_stress` measurement shows Janssen's signature: the wall stress falls below the
//! frictionless K rho g z and saturates with depth, and follows Janssen's solution with the
//! run's own K and rho. Also: the typed summary reads back, and a `[[measure]]` naming a wall
//! no part builds is an error naming the key.

use grainsph::measure::janssen_wall_stress;
use grainsph::scene::run::{run_scene, Outcome, RunOptions};
use grainsph::scene::summary::SummaryFile;
use grainsph::scene::{self, SceneError};
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn the_silo_preview_shows_janssen_saturation() {
    let out = std::env::temp_dir().join(format!("grainsph-silo-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let opts = RunOptions {
        scene: Some(root().join("examples/silo-janssen.toml")),
        out: out.clone(),
        overrides: vec!["resolution.h0=\"4 mm\"".into()],
        quiet: true,
        ..Default::default()
    };
    let Outcome::Finished(s) = run_scene(&opts).expect("run") else {
        panic!("the run stopped early")
    };
    // The summary on disk is the typed one.
    match SummaryFile::read(&out).expect("summary.json") {
        SummaryFile::Finished(r) => assert_eq!(r.wall_stress, s.wall_stress),
        SummaryFile::Failed(f) => panic!("failed: {f:?}"),
    }
    // At rest: the profile is that of a static column.
    assert!(s.solver.max_speed_final_m_per_s < 1e-3);
    let w = &s.wall_stress["left"];
    assert!(std::path::Path::new(&w.csv).is_file());
    assert!(s
        .figures
        .iter()
        .any(|f| f.ends_with("wall-stress-left.png")));
    let j = w.janssen.as_ref().expect("janssen = true");
    let (d, mu, k, rho, g) = (j.width_m, j.mu_w, j.k, j.rho_kg_per_m3, j.g_m_per_s2);
    assert_eq!((d, mu), (0.04, 0.3));
    assert!(k > 0.0 && k < 1.0, "K = {k}");
    let sat = j.saturation_pa;
    let [z0, z1] = j.compared_depth_m;
    let cmp: Vec<_> = w
        .bins
        .iter()
        .filter(|b| b.depth_m >= z0 && b.depth_m <= z1)
        .collect();
    assert!(cmp.len() >= 10, "{} bins compared", cmp.len());
    for b in &w.bins {
        // Coulomb: no bin's shear exceeds mu_w times its normal stress (every contact obeys
        // |F_t| <= mu_w F_n).
        assert!(b.shear_pa <= mu * b.normal_pa * (1.0 + 1e-9), "{b:?}");
    }
    for b in &cmp {
        let z = b.depth_m;
        let janssen = janssen_wall_stress(z, rho, g, d, mu, k);
        let hydro = k * rho * g * z;
        eprintln!(
            "z {z:.3} m: SPH {:.0} Pa, Janssen {janssen:.0}, K rho g z {hydro:.0}, tau/sigma {:.2}",
            b.normal_pa,
            b.shear_pa / b.normal_pa
        );
        // Janssen within 10 % of its saturation stress rho g D / (2 mu_w): its assumptions
        // (K constant with depth, friction fully mobilised at every depth) hold only
        // roughly in the run (tau/sigma_w rises from about 0.1 at D to 0.29 at 5 D), and the
        // depth origin (the top wall IP + h0/2) is uncertain by h0/2, K rho g h0/2 ~ 1.3 % of
        // it.
        assert!(
            (b.normal_pa - janssen).abs() < 0.1 * sat,
            "z {z}: {} vs Janssen {janssen} (saturation {sat})",
            b.normal_pa
        );
        if z > 2.0 * d {
            // Below 2 D the walls carry part of the weight: under the frictionless wall stress.
            assert!(
                b.normal_pa < hydro,
                "z {z}: {} >= K rho g z {hydro}",
                b.normal_pa
            );
        }
    }
    // Saturation: below 3 D the wall stress grows at under half the frictionless rate K rho g
    // (Janssen: K rho g exp(-2 mu_w K z / D), 0.47 K rho g at 3 D for K 0.42; without wall
    // friction it would be 1).
    let deep: Vec<_> = cmp.iter().filter(|b| b.depth_m >= 3.0 * d).collect();
    let (a, b) = (
        deep.first().expect("bins below 3 D"),
        deep.last().expect("bins"),
    );
    let slope = (b.normal_pa - a.normal_pa) / (b.depth_m - a.depth_m);
    eprintln!(
        "slope below 3 D: {slope:.0} Pa/m = {:.2} K rho g",
        slope / (k * rho * g)
    );
    assert!(
        slope < 0.5 * k * rho * g,
        "slope {slope} Pa/m vs K rho g = {}",
        k * rho * g
    );
    // The friction is mobilised deep down (Janssen's assumption): tau / sigma_w near mu_w.
    assert!(b.shear_pa > 0.8 * mu * b.normal_pa, "{b:?}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_measurement_of_an_unbuilt_wall_names_the_key() {
    let text = std::fs::read_to_string(root().join("examples/silo-janssen.toml")).unwrap();
    let path = root().join("examples/silo-janssen.toml");
    let err = |set: &str| match scene::load_str(&text, &path, &[set.to_string()]) {
        Err(SceneError::Invalid { key, msg, .. }) => (key, msg),
        other => panic!("{set}: expected an invalid scene, got {other:?}"),
    };
    let (key, msg) = err("measure.left.wall=\"silo.y-\"");
    assert_eq!(key, "measure.left.wall");
    assert!(msg.contains("silo.x-"), "lists the walls: {msg}");
    // The floor is horizontal: no depth profile along it.
    assert_eq!(
        err("measure.left.wall=\"silo.floor\"").0,
        "measure.left.wall"
    );
    assert_eq!(err("measure.left.bin=\"0 mm\"").0, "measure.left.bin");
}
