//! Boundaries: outflow records mass, momentum and time; Coulomb wall friction decelerates a
#![allow(clippy::needless_range_loop)] // index loops mirror the SPH sums over particles
//! sliding block at mu_w g and then holds it (stick); a checkpointed run resumes to the same
//! result bit for bit.

use grainsph::sph::testing::StateEquationLaw;
use grainsph::sph::{Boundaries, Dim, Outflow, Particles, Settings, Solver};
use nalgebra::Vector3;

const G: f64 = 9.81;

#[test]
fn outflow_removes_particles_and_records_mass_momentum_and_time() {
    // A block in free fall through an exit plane 10 mm below its bottom layer.
    let (dx, rho) = (1e-3, 1500.0);
    let p = Particles::lattice(
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(5e-3, 0.0, 5e-3),
        dx,
        rho,
        Dim::Two,
    );
    let n0 = p.len();
    let z_exit = -10e-3;
    let b = Boundaries {
        outflow: vec![Outflow::Plane {
            point: Vector3::new(0.0, 0.0, z_exit),
            normal: Vector3::z(),
        }],
        ..Default::default()
    };
    let m0 = rho * dx * dx;
    let settings = Settings {
        dim: Dim::Two,
        m0,
        ..Settings::default()
    };
    let z_start: Vec<(u64, f64)> = p.id.iter().cloned().zip(p.x.iter().map(|x| x[2])).collect();
    let mut s = Solver::new(p, StateEquationLaw::glass_beads(), b, settings).expect("setup");
    let mut t_prev = 0.0;
    while !s.particles().is_empty() && s.time() < 0.2 {
        // Mass balance at every step: in the domain + out = initial, exactly in particle
        // counts (all IPs carry m0), to round-off in kg.
        assert_eq!(s.particles().len() as u64 + s.particles_out(), n0 as u64);
        assert!((s.mass_in() + s.mass_out() - n0 as f64 * m0).abs() < 1e-14 * n0 as f64 * m0);
        t_prev = s.time();
        s.step().expect("step");
    }
    assert!(
        s.particles().is_empty(),
        "all particles must have left by {t_prev} s"
    );
    let rec = s.outflow();
    assert_eq!(rec.len(), n0);
    for r in rec {
        let z0 = z_start.iter().find(|(id, _)| *id == r.id).expect("id").1;
        // Free fall (the block falls rigidly): crossing time sqrt(2 (z0 - z_exit) / g);
        // removal happens at the end of the crossing step, within one step (~1e-5 s, and
        // the record must not precede the crossing).
        let t_cross = (2.0 * (z0 - z_exit) / G).sqrt();
        assert!(
            r.time >= t_cross - 1e-9 && r.time < t_cross + 1e-4,
            "id {}: {} vs {t_cross}",
            r.id,
            r.time
        );
        assert_eq!(r.mass, m0);
        assert!((r.momentum[2] + m0 * G * r.time).abs() < 1e-9 * m0 * G * r.time);
        assert!(r.position[2] < z_exit);
    }
}

/// A row of particles (2D, periodic in x) sliding on a floor with wall friction mu; returns
/// the time series of the mean horizontal velocity and the solver.
fn slide(mu: f64, v0: f64, t_end: f64) -> (Vec<(f64, f64)>, Solver<StateEquationLaw>) {
    let (dx, law) = (1e-3, StateEquationLaw::glass_beads());
    let l = 10e-3;
    let mut p = Particles::lattice(
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(l, 0.0, dx),
        dx,
        law.rho_0,
        Dim::Two,
    );
    for v in p.v.iter_mut() {
        v[0] = v0;
    }
    let mut b = Boundaries::none();
    b.add_wall(
        grainsph::sph::Wall::plane("floor", Vector3::zeros(), Vector3::z()).with_friction(mu),
    );
    b.periodic.push(grainsph::sph::Periodic {
        axis: 0,
        lo: 0.0,
        hi: l,
    });
    let settings = Settings {
        dim: Dim::Two,
        m0: law.rho_0 * dx * dx,
        alpha: 0.5,
        ..Settings::default()
    };
    let mut s = Solver::new(p, law, b, settings).expect("setup");
    let mut series = Vec::new();
    while s.time() < t_end {
        s.step().expect("step");
        let p = s.particles();
        let vx = p.v.iter().map(|v| v[0]).sum::<f64>() / p.len() as f64;
        series.push((s.time(), vx));
    }
    (series, s)
}

#[test]
fn coulomb_wall_friction_decelerates_at_mu_g_then_sticks() {
    let (mu, v0) = (0.3, 0.1);
    // Sliding phase: every particle of the row rests on the floor, the floor carries its
    // weight, so Coulomb friction decelerates it at mu g (= 2.94 m/s^2); it stops at
    // t = v0 / (mu g) = 34 ms and then sticks.
    let t_stop = v0 / (mu * G);
    let (series, s) = slide(mu, v0, 1.5 * t_stop);
    // Fit the deceleration over the middle of the sliding phase (skip the initial
    // settling of the row onto the floor).
    let pts: Vec<&(f64, f64)> = series
        .iter()
        .filter(|(t, _)| *t > 0.2 * t_stop && *t < 0.8 * t_stop)
        .collect();
    let n = pts.len() as f64;
    let (mt, mv) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let slope = pts.iter().map(|p| (p.0 - mt) * (p.1 - mv)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mt).powi(2)).sum::<f64>();
    // 5 %: the normal force fluctuates while the row's vertical oscillation on the floor
    // is damped.
    assert!(
        (-slope - mu * G).abs() < 0.05 * mu * G,
        "deceleration {} vs mu g = {}",
        -slope,
        mu * G
    );
    // Stick phase: after the stop the block stays (no creep back or forth) and the
    // stick counter shows it.
    let end = series.last().expect("steps").1;
    assert!(end.abs() < 0.01 * v0, "residual speed {end}");
    assert!(s.diagnostics().eval.stick > 0);
    // Frictionless reference: no deceleration at all.
    let (series0, _) = slide(0.0, v0, 0.3 * t_stop);
    let last = series0.last().expect("steps").1;
    assert!(
        (last - v0).abs() < 1e-3 * v0,
        "frictionless wall slowed the block: {last}"
    );
}

#[test]
fn a_resumed_run_equals_the_uninterrupted_one() {
    let (dx, rho) = (1e-3, 1500.0);
    let law = StateEquationLaw {
        shear_modulus: 5e4,
        ..StateEquationLaw::glass_beads()
    };
    let make = || {
        let mut p = Particles::lattice(
            Vector3::new(0.0, 0.0, 1e-3),
            Vector3::new(6e-3, 6e-3, 7e-3),
            dx,
            rho,
            Dim::Three,
        );
        for (i, v) in p.v.iter_mut().enumerate() {
            *v = Vector3::new(0.1 * (i as f64).sin(), 0.0, -0.5);
        }
        let mut b = Boundaries::closed_box(Vector3::zeros(), Vector3::repeat(10e-3), false);
        for w in b.walls.iter_mut() {
            w.friction = 0.4;
        }
        let settings = Settings {
            m0: rho * dx * dx * dx,
            ..Settings::default()
        };
        (p, b, settings)
    };
    let (p, b, st) = make();
    let mut full = Solver::new(p, law, b, st).expect("setup");
    for _ in 0..120 {
        full.step().expect("step");
    }
    let (p, b, st) = make();
    let mut first = Solver::new(p, law, b.clone(), st.clone()).expect("setup");
    for _ in 0..60 {
        first.step().expect("step");
    }
    // Round trip through JSON, as a scene would write it.
    let first_ck = first.checkpoint();
    let text = serde_json::to_string(&first_ck).expect("serialise");
    drop(first);
    // (serde_json's float_roundtrip feature makes the f64 round trip exact.)
    let ck: grainsph::sph::Checkpoint = serde_json::from_str(&text).expect("deserialise");
    assert_eq!(ck, first_ck);
    let mut second = Solver::from_checkpoint(ck, law, b, st).expect("resume");
    for _ in 0..60 {
        second.step().expect("step");
    }
    assert_eq!(second.time(), full.time());
    // Bitwise equal state (compared field by field to keep failure messages short).
    let (a, b) = (second.particles(), full.particles());
    assert_eq!(a.id, b.id, "particle order differs");
    assert!(
        a.x == b.x && a.v == b.v && a.rho == b.rho && a.e == b.e,
        "states differ"
    );
}
