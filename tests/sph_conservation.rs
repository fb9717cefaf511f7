//! Conservation: total mass exact, linear momentum to round-off in a periodic box without
#![allow(clippy::needless_range_loop)] // index loops mirror the SPH sums over particles
//! walls and gravity, angular momentum drift bounded for a free rotating cluster; a uniform
//! state at rest stays at rest with periodic images and with mirror walls (the ghosts
//! complete every neighbourhood, corners included).

use grainsph::law::ConstitutiveLaw;
use grainsph::sph::testing::{LinearFluid, StateEquationLaw};
use grainsph::sph::{Boundaries, Dim, Particles, Periodic, Settings, Solver, Wall};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn periodic_box(l: f64) -> Boundaries {
    Boundaries {
        periodic: (0..3)
            .map(|axis| Periodic {
                axis,
                lo: 0.0,
                hi: l,
            })
            .collect(),
        ..Default::default()
    }
}

#[test]
fn momentum_is_conserved_to_round_off_in_a_periodic_box() {
    let (n, dx, rho) = (8, 1e-3, 1550.0);
    let l = n as f64 * dx;
    let mut p = Particles::lattice(Vector3::zeros(), Vector3::repeat(l), dx, rho, Dim::Three);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for i in 0..p.len() {
        for a in 0..3 {
            p.x[i][a] += 0.2 * dx * rng.gen_range(-1.0..1.0);
            p.v[i][a] = 0.5 * rng.gen_range(-1.0..1.0);
        }
        p.rho[i] *= 1.0 + 0.01 * rng.gen_range(-1.0..1.0);
    }
    let law = StateEquationLaw {
        shear_modulus: 2e4,
        ..StateEquationLaw::glass_beads()
    };
    let m0 = rho * dx * dx * dx;
    let settings = Settings {
        m0,
        gravity: Vector3::zeros(),
        alpha: 0.5,
        ..Settings::default()
    };
    let n0 = p.len();
    let p0 = p.momentum(m0);
    let scale = m0 * p.v.iter().map(|v| v.norm()).sum::<f64>();
    let mut s = Solver::new(p, law, periodic_box(l), settings).expect("setup");
    for _ in 0..100 {
        s.step().expect("step");
    }
    let p1 = s.particles().momentum(m0);
    // Pair terms are bitwise antisymmetric; only summation order differs: round-off of
    // ~1e-16 per operation over ~1e5 operations per component.
    assert!(
        (p1 - p0).norm() < 1e-11 * scale,
        "momentum change {} vs scale {scale}",
        (p1 - p0).norm()
    );
    // Mass: particle count and m0 fixed.
    assert_eq!(s.particles().len(), n0);
    assert_eq!(s.mass_in(), n0 as f64 * m0);
    assert!(s.diagnostics().rebuilds >= 1);
}

#[test]
fn angular_momentum_drift_is_bounded_for_a_free_cluster() {
    // A free block spinning at omega about its centre, pressure-only law: pair forces are
    // central, so the torque of each pair vanishes; the remaining drift comes from the time
    // integration (O(dt^2) per unit time) and must stay below 1e-6 of L over 200 steps.
    let (n, dx) = (8, 1e-3);
    let fluid = LinearFluid {
        c0: 20.0,
        rho_ref: 1000.0,
    };
    let mut p = Particles::lattice(
        Vector3::zeros(),
        Vector3::repeat(n as f64 * dx),
        dx,
        1000.0,
        Dim::Three,
    );
    let c = Vector3::repeat(0.5 * n as f64 * dx);
    let omega = Vector3::new(0.0, 0.0, 20.0);
    for i in 0..p.len() {
        p.x[i] -= c;
        p.v[i] = omega.cross(&p.x[i]);
    }
    let m0 = 1000.0 * dx * dx * dx;
    let settings = Settings {
        m0,
        gravity: Vector3::zeros(),
        alpha: 0.1,
        ..Settings::default()
    };
    let l0 = p.angular_momentum(m0);
    let mut s = Solver::new(p, fluid, Boundaries::none(), settings.clone()).expect("setup");
    for _ in 0..200 {
        s.step().expect("step");
    }
    let l1 = s.particles().angular_momentum(m0);
    let drift = (l1 - l0).norm() / l0.norm();
    assert!(drift < 1e-6, "angular momentum drift {drift}");
    // With a deviatoric stress the pair force is no longer central: the drift is then a
    // discretisation error, bounded by (shear stress / pressure scale) x the relative
    // rotation over the run; here G = 0.05 (rho c0^2), so below 1 %.
    let law = StateEquationLaw {
        gamma: 2e5,
        rho_0: 1400.0,
        rho_max: 1600.0,
        shear_modulus: 0.05 * 1500.0 * 400.0,
    };
    let mut p = Particles::lattice(
        Vector3::zeros(),
        Vector3::repeat(n as f64 * dx),
        dx,
        1500.0,
        Dim::Three,
    );
    for i in 0..p.len() {
        p.x[i] -= c;
        p.v[i] = omega.cross(&p.x[i]);
    }
    let m0 = 1500.0 * dx * dx * dx;
    let l0 = p.angular_momentum(m0);
    let mut s =
        Solver::new(p, law, Boundaries::none(), Settings { m0, ..settings }).expect("setup");
    for _ in 0..200 {
        s.step().expect("step");
    }
    let drift = (s.particles().angular_momentum(m0) - l0).norm() / l0.norm();
    assert!(
        drift < 1e-2,
        "angular momentum drift with shear stress {drift}"
    );
}

/// A uniform pre-compressed state at rest, no gravity: every neighbourhood is complete
/// (periodic images, or mirror ghosts at walls half a spacing outside the lattice), so all
/// accelerations vanish to round-off.
fn uniform_state_stays_at_rest(bounds: Boundaries, n: usize, dx: f64) {
    let rho = 1550.0; // above rho_0: P = 100 kPa
    let l = n as f64 * dx;
    let p = Particles::lattice(Vector3::zeros(), Vector3::repeat(l), dx, rho, Dim::Three);
    let law = StateEquationLaw::glass_beads();
    let m0 = rho * dx * dx * dx;
    let settings = Settings {
        m0,
        gravity: Vector3::zeros(),
        ..Settings::default()
    };
    let mut s = Solver::new(p, law, bounds, settings).expect("setup");
    s.refresh().expect("evaluate");
    let f = s.rates().expect("rates");
    // Acceleration scale P / (rho dx) ~ 4e4 m/s^2; round-off ~1e-12 of it.
    let scale = law.pressure(rho) / (rho * dx);
    let amax = f.v.iter().map(|a| a.norm()).fold(0.0, f64::max);
    assert!(
        amax < 1e-10 * scale,
        "max acceleration {amax} vs scale {scale}"
    );
}

#[test]
fn uniform_state_at_rest_with_periodic_images() {
    uniform_state_stays_at_rest(periodic_box(6e-3), 6, 1e-3);
}

#[test]
fn uniform_state_at_rest_in_a_closed_box_of_mirror_walls() {
    let l = 6e-3;
    uniform_state_stays_at_rest(
        Boundaries::closed_box(Vector3::zeros(), Vector3::repeat(l), false),
        6,
        1e-3,
    );
}

#[test]
fn uniform_state_at_rest_in_a_slab_with_walls_and_a_periodic_depth() {
    // Thin slab: walls in x and z, periodic in y (3 particles deep).
    let (n, dx) = (6, 1e-3);
    let l = n as f64 * dx;
    let mut b = Boundaries::closed_box(Vector3::zeros(), Vector3::repeat(l), true);
    b.periodic.push(Periodic {
        axis: 1,
        lo: 0.0,
        hi: l,
    });
    let _ = Wall::plane("unused", Vector3::zeros(), Vector3::z());
    uniform_state_stays_at_rest(b, n, dx);
}
