//! The rate-stress path (a Newtonian shear wave decays at the analytic rate, with the lagged
//! and the two-pass rate of deformation) and the summation-density option.

use grainsph::sph::testing::{LinearFluid, ViscousFluid};
use grainsph::sph::{
    Boundaries, DensityMode, Dim, Particles, Periodic, RateStress, Settings, Solver, Tension,
};
use nalgebra::Vector3;

fn periodic_2d(l: f64) -> Boundaries {
    Boundaries {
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
    }
}

fn shear_wave_decay(mode: RateStress, n: usize) -> (f64, f64) {
    let (l, rho) = (16e-3, 1000.0);
    let dx = l / n as f64;
    let k = 2.0 * std::f64::consts::PI / l;
    let nu_target_tau = 0.05; // decay time 1/(nu k^2), s
    let nu = 1.0 / (nu_target_tau * k * k);
    let law = ViscousFluid {
        c0: 2.0,
        rho_ref: rho,
        eta: nu * rho,
    };
    let mut p = Particles::lattice(Vector3::zeros(), Vector3::new(l, 0.0, l), dx, rho, Dim::Two);
    let a0 = 1e-3;
    for i in 0..p.len() {
        p.v[i][0] = a0 * (k * p.x[i][2]).sin();
    }
    let settings = Settings {
        dim: Dim::Two,
        m0: rho * dx * dx,
        gravity: Vector3::zeros(),
        // Artificial viscosity off: the decay must come from the law's rate stress alone.
        alpha: 0.0,
        h_factor: 1.3,
        rate_stress: mode,
        // A Newtonian fluid carries tensile principal stresses: the granular cutoff is off.
        tension: Tension::Allow,
        ..Settings::default()
    };
    let mut s = Solver::new(p, law, periodic_2d(l), settings).expect("setup");
    let t = 0.02;
    s.run_until(t).expect("run");
    let p = s.particles();
    let amp = 2.0 / p.len() as f64
        * p.x
            .iter()
            .zip(&p.v)
            .map(|(x, v)| v[0] * (k * x[2]).sin())
            .sum::<f64>();
    (amp / a0, (-t / nu_target_tau).exp())
}

#[test]
fn newtonian_shear_wave_decays_at_the_analytic_rate() {
    // A sin(k z) shear wave under sigma = -2 eta d decays as exp(-nu k^2 t). The SPH second
    // derivative (divergence of a kernel gradient) underestimates k^2 by O((k h)^2): the
    // decay exponent must approach the analytic one at second order in resolution (error
    // ratio near 4 from 16 to 32 IPs per wavelength; at least 3 asked) and be within 3 % at
    // 32 IPs per wavelength.
    for mode in [RateStress::TwoPass, RateStress::Lagged] {
        let err = |n: usize| {
            let (got, expect) = shear_wave_decay(mode, n);
            (got.ln() - expect.ln()).abs() / expect.ln().abs()
        };
        let (e16, e32) = (err(16), err(32));
        eprintln!("{mode:?}: decay-exponent error {e16:.4} (16/wavelength), {e32:.4} (32)");
        assert!(e16 / e32 > 3.0, "{mode:?}: errors {e16} -> {e32}");
        assert!(e32 < 0.03, "{mode:?}: error {e32} at 32 IPs per wavelength");
    }
}

#[test]
fn summation_density_of_a_uniform_lattice() {
    // Summation (Eq. 7) on a periodic lattice: every IP has the same full neighbourhood, so
    // all densities are equal to round-off and equal m0 sum_j W_ij, the lattice quadrature of
    // the kernel's unit integral: within 1 % of the nominal density for h = 1.3 dx.
    let (n, dx, rho) = (10, 1e-3, 1000.0);
    let l = n as f64 * dx;
    let p = Particles::lattice(Vector3::zeros(), Vector3::new(l, 0.0, l), dx, rho, Dim::Two);
    let settings = Settings {
        dim: Dim::Two,
        m0: rho * dx * dx,
        gravity: Vector3::zeros(),
        h_factor: 1.3,
        density: DensityMode::Summation,
        ..Settings::default()
    };
    let fluid = LinearFluid {
        c0: 2.0,
        rho_ref: rho,
    };
    let mut s = Solver::new(p, fluid, periodic_2d(l), settings).expect("setup");
    s.step().expect("step");
    let r = &s.particles().rho;
    let (lo, hi) = r
        .iter()
        .fold((f64::INFINITY, 0.0f64), |a, &x| (a.0.min(x), a.1.max(x)));
    assert!(hi - lo < 1e-9 * rho, "densities spread {lo}..{hi}");
    assert!((lo - rho).abs() < 0.01 * rho, "summation density {lo}");
}

/// The tension cutoff (granular packings carry no tension): a compressive stress passes
/// unchanged (bit for bit), a tensile principal value is clipped to zero while the principal
/// directions and the compressive values are kept (to round-off of the eigen-decomposition).
#[test]
fn tension_cutoff_clips_only_tensile_principal_stresses() {
    use grainsph::sph::equations::{clip_tension, compressive};
    use nalgebra::{Matrix3, Rotation3};
    let r = Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
    let comp = r * Matrix3::from_diagonal(&Vector3::new(5e3, 2e3, 1e2)) * r.transpose();
    assert!(compressive(&comp));
    let tens = r * Matrix3::from_diagonal(&Vector3::new(5e3, -2e3, 1e2)) * r.transpose();
    assert!(!compressive(&tens));
    let clipped = clip_tension(&tens);
    let want = r * Matrix3::from_diagonal(&Vector3::new(5e3, 0.0, 1e2)) * r.transpose();
    assert!((clipped - want).norm() < 1e-9 * 5e3, "{clipped} vs {want}");
}
