//! Kinematics: rigid motions give zero strain and stress; homogeneous compression and shear
#![allow(clippy::needless_range_loop)] // index loops mirror the SPH sums over particles
//! reproduce the analytic Almansi strain E = (I - F^-T F^-1)/2 (PHYSICS.md section 4).

use grainsph::sph::testing::{StateEquationLaw, ZeroStress};
use grainsph::sph::{Boundaries, Dim, DtMode, Particles, Scheme, Settings, Solver};
use nalgebra::{Matrix3, Vector3};

fn block(n: usize, dx: f64, rho: f64) -> Particles {
    let l = n as f64 * dx;
    Particles::lattice(Vector3::zeros(), Vector3::repeat(l), dx, rho, Dim::Three)
}

fn free_settings(m0: f64) -> Settings {
    Settings {
        m0,
        gravity: Vector3::zeros(),
        alpha: 0.0,
        ..Settings::default()
    }
}

#[test]
fn rigid_translation_and_rotation_give_zero_strain_and_stress() {
    let (dx, rho) = (1e-3, 1500.0);
    // The granular law at rho_0 with a shear modulus: zero strain must give zero stress.
    let law = StateEquationLaw {
        shear_modulus: 1e5,
        ..StateEquationLaw::glass_beads()
    };
    let mut p = block(8, dx, rho);
    let c = Vector3::repeat(4.0 * dx);
    let omega = Vector3::new(3.0, -2.0, 5.0); // rad/s
    let u = Vector3::new(0.4, -0.1, 0.7); // m/s
    for i in 0..p.len() {
        p.v[i] = u + omega.cross(&(p.x[i] - c));
    }
    let mut s = Solver::new(
        p,
        law,
        Boundaries::none(),
        free_settings(rho * dx * dx * dx),
    )
    .expect("setup");
    s.refresh().expect("evaluate");
    let f = s.rates().expect("rates").clone();
    // Scale of a velocity gradient here: |omega| ~ 6 1/s; round-off of the sums ~1e-12.
    let tol = 1e-9 * omega.norm();
    for i in 0..s.particles().len() {
        // Everywhere, free surface and corners included (corrected gradient).
        let d = s.rate_of_deformation()[i];
        assert!(d.norm() < tol, "particle {i}: |d| = {}", d.norm());
        assert!(
            f.e[i].norm() < tol,
            "particle {i}: |dE/dt| = {}",
            f.e[i].norm()
        );
        // Rigid motion: v_ij . r_ij = 0 pairwise, so the density rate vanishes.
        assert!(f.rho[i].abs() < 1e-9 * rho * omega.norm());
        let l = s.velocity_gradient()[i];
        let w = Matrix3::new(
            0.0, -omega[2], omega[1], omega[2], 0.0, -omega[0], -omega[1], omega[0], 0.0,
        );
        assert!((l - w).norm() < tol, "spin at {i}");
        assert!(s.stress()[i].norm() < 1e-9, "stress at {i}");
    }
    // Translation over many steps: strain stays zero, density unchanged.
    let mut p = block(6, dx, rho);
    for v in p.v.iter_mut() {
        *v = u;
    }
    let mut s = Solver::new(
        p,
        law,
        Boundaries::none(),
        free_settings(rho * dx * dx * dx),
    )
    .expect("setup");
    for _ in 0..200 {
        s.step().expect("step");
    }
    let p = s.particles();
    for i in 0..p.len() {
        assert!(p.e[i].norm() < 1e-12 && (p.rho[i] - rho).abs() < 1e-9 * rho);
        assert!((p.v[i] - u).norm() < 1e-12);
    }
    // Rotation of a pre-strained state: dE/dt = W E - E W (objective rotation of E).
    let mut p = block(8, dx, 1550.0);
    let e0 = Matrix3::new(1e-3, 2e-4, 0.0, 2e-4, -5e-4, 1e-4, 0.0, 1e-4, 3e-4);
    for i in 0..p.len() {
        p.v[i] = omega.cross(&(p.x[i] - c));
        p.e[i] = e0;
    }
    let mut s = Solver::new(
        p,
        law,
        Boundaries::none(),
        free_settings(rho * dx * dx * dx),
    )
    .expect("setup");
    s.refresh().expect("evaluate");
    let w = Matrix3::new(
        0.0, -omega[2], omega[1], omega[2], 0.0, -omega[0], -omega[1], omega[0], 0.0,
    );
    let expect = w * e0 - e0 * w;
    let f = s.rates().expect("rates");
    for i in 0..s.particles().len() {
        assert!((f.e[i] - expect).norm() < 1e-9 * expect.norm().max(1e-12) + tol * e0.norm());
    }
}

/// Ballistic particles with v = L x0 deform affinely, F(t) = I + t L; the solver's strain
/// (velocity gradient from the neighbour sums, transport integrated with RK4) must match
/// E = (I - F^-T F^-1)/2 and the density rho0 / det F.
fn homogeneous(lgrad: Matrix3<f64>, t_end: f64) {
    let (dx, rho) = (1e-3, 1500.0);
    let mut p = block(7, dx, rho);
    let c = Vector3::repeat(3.5 * dx);
    for i in 0..p.len() {
        p.x[i] -= c;
        p.v[i] = lgrad * p.x[i];
    }
    let settings = Settings {
        scheme: Scheme::Rk4,
        dt: DtMode::Fixed(t_end / 200.0),
        ..free_settings(rho * dx * dx * dx)
    };
    let mut s = Solver::new(p, ZeroStress { c: 1.0 }, Boundaries::none(), settings).expect("setup");
    s.run_until(t_end).expect("run");
    let f = Matrix3::identity() + lgrad * t_end;
    let fi = f.try_inverse().expect("invertible");
    let e_exact = 0.5 * (Matrix3::identity() - fi.transpose() * fi);
    let p = s.particles();
    let mut worst: f64 = 0.0;
    for i in 0..p.len() {
        worst = worst.max((p.e[i] - e_exact).norm());
    }
    // RK4 with 200 steps on a smooth ODE: integration error ~ (|L| dt)^4 ~ 1e-12; the
    // velocity gradient is exact for a linear field, so the strain matches to ~1e-9.
    assert!(
        worst < 1e-9 * e_exact.norm(),
        "Almansi strain error {worst} vs |E| = {}",
        e_exact.norm()
    );
    // Density by continuity at the centre: the plain SPH divergence is tr(L M) with the
    // lattice moment M = I within 3 % for h = dx in 3D (also after the affine distortion of
    // the lattice), so the error is at most 3 % of the scale |L| t rho.
    let rho_exact = rho / f.determinant();
    let i =
        p.x.iter()
            .enumerate()
            .min_by(|a, b| a.1.norm().total_cmp(&b.1.norm()))
            .map(|(i, _)| i)
            .expect("particles");
    let drho_true = rho_exact - rho;
    let drho = p.rho[i] - rho;
    assert!(
        (drho - drho_true).abs() <= 0.03 * lgrad.norm() * t_end * rho,
        "density change {drho} vs {drho_true}"
    );
}

#[test]
fn homogeneous_compression_reproduces_almansi_strain() {
    // Uniaxial compression at 20 %/s for 0.5 s (10 % strain) plus a lateral one.
    homogeneous(Matrix3::from_diagonal(&Vector3::new(-0.2, 0.0, -0.05)), 0.5);
}

#[test]
fn simple_shear_reproduces_almansi_strain() {
    // Simple shear du_x/dz = 0.4 1/s for 0.5 s (shear strain 0.2); det F = 1.
    let mut l = Matrix3::zeros();
    l[(0, 2)] = 0.4;
    homogeneous(l, 0.5);
}
