//! Time step: dt follows the sound speed of the law's state equation as the density changes
#![allow(clippy::needless_range_loop)] // index loops mirror the SPH sums over particles
//! (Eqs. 25-26); Euler, leapfrog and RK4 show their orders on a smooth SPH problem.

use grainsph::sph::testing::{LinearFluid, StateEquationLaw};
use grainsph::sph::{
    Boundaries, Dim, DtMode, Particles, Periodic, Scheme, Settings, Solver, Tension,
};
use nalgebra::Vector3;

#[test]
fn dt_follows_the_sound_speed_as_density_changes() {
    let law = StateEquationLaw::glass_beads();
    let dx = 1e-3;
    let m0 = law.rho_0 * dx * dx * dx;
    let k = 0.25;
    // acoustic_courant = 1 leaves Eq. 25 alone; at its default (0.15 < k) the scheme's
    // acoustic bound on the same sound speed sets the step instead.
    for (acoustic, k_eff) in [(1.0, k), (Settings::default().acoustic_courant, 0.15)] {
        for rho in [1450.0, 1500.0, 1540.0, 1580.0, 1595.0] {
            let mut p =
                Particles::lattice(Vector3::zeros(), Vector3::repeat(4e-3), dx, rho, Dim::Three);
            let u = 0.7;
            p.v[5] = Vector3::new(0.0, u, 0.0);
            let settings = Settings {
                m0,
                courant: k,
                acoustic_courant: acoustic,
                gravity: Vector3::zeros(),
                ..Settings::default()
            };
            let s = Solver::new(p, law, Boundaries::none(), settings).expect("setup");
            // Eq. 26 written out here, independently of the law code:
            // s = sqrt(gamma (rho_max - rho_0)) / (rho_max - rho); l = 2 h, h = (m0/rho)^(1/3).
            // Above rho_max (1 - margin) the solver evaluates the law at the clamp.
            let rc = rho.min(law.rho_max * (1.0 - Settings::default().rho_max_margin));
            let c = (law.gamma * (law.rho_max - law.rho_0)).sqrt() / (law.rho_max - rc);
            let h = (m0 / rho).cbrt();
            let expect = k_eff * 2.0 * h / (c + u);
            let dt = s.dt_limit();
            assert!(
                (dt - expect).abs() < 1e-12 * expect,
                "rho = {rho}, acoustic_courant {acoustic}: dt = {dt}, Eq. 25 gives {expect}"
            );
        }
    }
}

/// A smooth periodic problem: a 2D weakly compressible fluid with a small sinusoidal
/// velocity field (no viscosity, no gravity). Returns the state at t_end.
fn wave(scheme: Scheme, steps: usize, t_end: f64) -> Particles {
    let (n, dx, rho) = (12, 1e-2, 1000.0);
    let l = n as f64 * dx;
    let mut p = Particles::lattice(Vector3::zeros(), Vector3::new(l, 0.0, l), dx, rho, Dim::Two);
    let kx = 2.0 * std::f64::consts::PI / l;
    for i in 0..p.len() {
        let (x, z) = (p.x[i][0], p.x[i][2]);
        p.v[i] = Vector3::new((kx * z).sin(), 0.0, 0.5 * (kx * x).cos()) * 0.05;
        p.rho[i] = rho * (1.0 + 1e-3 * (kx * x).sin() * (kx * z).cos());
    }
    let b = Boundaries {
        periodic: vec![
            Periodic {
                axis: 0,
                lo: 0.0,
                hi: l,
            },
            Periodic {
                axis: 2,
                lo: 0.0,
                hi: l,
            },
        ],
        ..Default::default()
    };
    let settings = Settings {
        dim: Dim::Two,
        m0: rho * dx * dx,
        scheme,
        dt: DtMode::Fixed(t_end / steps as f64),
        gravity: Vector3::zeros(),
        alpha: 0.0,
        h_factor: 1.3,
        // The coarsest steps sit inside each scheme's own stability region (see the test),
        // beyond the leapfrog-measured acoustic bound for RK4: lift it.
        acoustic_courant: 1.0,
        // A linear-pressure fluid wave has tensile half-periods: the granular cutoff is off,
        // or the smooth problem would not be smooth.
        tension: Tension::Allow,
        ..Settings::default()
    };
    let fluid = LinearFluid {
        c0: 2.0,
        rho_ref: rho,
    };
    let mut s = Solver::new(p, fluid, b, settings).expect("setup");
    s.run_until(t_end).expect("run");
    let mut out = s.particles().clone();
    // Compare by particle id (order changes with sorting).
    let mut idx: Vec<usize> = (0..out.len()).collect();
    idx.sort_by_key(|&i| out.id[i]);
    grainsph::sph::integrate::OdeState::permute(&mut out, &idx);
    out
}

fn distance(a: &Particles, b: &Particles) -> f64 {
    let mut s = 0.0;
    for i in 0..a.len() {
        s += (a.x[i] - b.x[i]).norm_squared() / 1e-4
            + (a.v[i] - b.v[i]).norm_squared() / 1e-2
            + ((a.rho[i] - b.rho[i]) / 1.0).powi(2);
    }
    (s / a.len() as f64).sqrt()
}

#[test]
fn integrators_show_their_order_on_a_smooth_sph_problem() {
    // t_end = 0.1 s is 1.7 acoustic periods of the box (l / c0 = 0.06 s). Coarsest steps are
    // chosen inside each scheme's stability region for the fastest grid mode
    // (omega ~ c0 pi / dx: Euler needs many steps to damp less than it errs, RK4 needs
    // omega dt < 2.8) and in the asymptotic range. Reference: RK4 with a quarter of the finest RK4 step (its
    // error is ~4^4 times smaller than the finest RK4 run's, so it does not bias the ratios).
    let t_end = 0.1;
    let reference = wave(Scheme::Rk4, 512, t_end);
    for (scheme, n0) in [
        (Scheme::Euler, 512),
        (Scheme::Leapfrog, 64),
        (Scheme::Rk4, 32),
    ] {
        let e1 = distance(&wave(scheme, n0, t_end), &reference);
        let e2 = distance(&wave(scheme, 2 * n0, t_end), &reference);
        let e3 = distance(&wave(scheme, 4 * n0, t_end), &reference);
        let p = 0.5 * ((e1 / e2).log2() + (e2 / e3).log2());
        eprintln!("{scheme:?}: {e1:.3e} {e2:.3e} {e3:.3e} order {p:.3}");
        let expect = scheme.order() as f64;
        assert!(
            (p - expect).abs() < 0.25,
            "{scheme:?}: errors {e1:.3e} {e2:.3e} {e3:.3e}, observed order {p:.2}, expected {expect}"
        );
    }
}
