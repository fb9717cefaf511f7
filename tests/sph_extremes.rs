//! Extremes: near rho_max, free fall, high impact speed, coarse and fine resolution, and a
#![allow(clippy::needless_range_loop)] // index loops mirror the SPH sums over particles
//! step far above the stability limit. Each case either completes with bounded errors or
//! stops with its diagnosis; the test states which and checks it.

use grainsph::law::ConstitutiveLaw;
use grainsph::sph::testing::StateEquationLaw;
use grainsph::sph::{
    Boundaries, Dim, DtMode, DtPolicy, Particles, Quantity, Settings, Solver, SphError,
};
use nalgebra::Vector3;

const G: f64 = 9.81;

fn block2d(nx: usize, nz: usize, dx: f64, z0: f64, rho: f64) -> Particles {
    Particles::lattice(
        Vector3::new(0.0, 0.0, z0),
        Vector3::new(nx as f64 * dx, 0.0, z0 + nz as f64 * dx),
        dx,
        rho,
        Dim::Two,
    )
}

fn settings2d(dx: f64, rho: f64) -> Settings {
    Settings {
        dim: Dim::Two,
        m0: rho * dx * dx,
        ..Settings::default()
    }
}

#[test]
fn free_fall_is_exact_and_ballistic() {
    // Completes: a block in free space falls as a rigid body; relative velocities stay
    // zero, so density and strain do not change and the centre of mass follows g t^2/2.
    let (dx, rho) = (1e-3, 1500.0);
    let p = block2d(6, 6, dx, 0.0, rho);
    let z0: f64 = p.x.iter().map(|x| x[2]).sum::<f64>() / p.len() as f64;
    let law = StateEquationLaw::glass_beads();
    let mut s = Solver::new(p, law, Boundaries::none(), settings2d(dx, rho)).expect("setup");
    let t = 0.05;
    s.run_until(t).expect("free fall completes");
    let p = s.particles();
    let z: f64 = p.x.iter().map(|x| x[2]).sum::<f64>() / p.len() as f64;
    let drop = z0 - z;
    // Leapfrog is exact for constant acceleration; round-off only.
    assert!((drop - 0.5 * G * t * t).abs() < 1e-10, "drop {drop}");
    for i in 0..p.len() {
        assert!((p.v[i][2] + G * t).abs() < 1e-10);
        assert!((p.rho[i] - rho).abs() < 1e-9 * rho);
        assert!(p.e[i].norm() < 1e-12);
    }
    // Particles without neighbours move ballistically as well.
    let mut p = Particles::new();
    p.push(
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(1.0, 0.0, 2.0),
        rho,
    );
    p.push(Vector3::new(1.0, 0.0, 0.0), Vector3::zeros(), rho);
    let mut s = Solver::new(p, law, Boundaries::none(), settings2d(dx, rho)).expect("setup");
    s.run_until(0.1).expect("ballistic");
    let q = &s.particles().x;
    let lone = s
        .particles()
        .id
        .iter()
        .position(|&id| id == 0)
        .expect("id 0");
    let expect = Vector3::new(0.1, 0.0, 0.2 - 0.5 * G * 0.01);
    assert!((q[lone] - expect).norm() < 1e-12);
    assert_eq!(s.diagnostics().eval.ballistic_last, 2);
}

/// Drop a block onto the floor at `speed`; returns the solver after `t_end`.
fn impact(speed: f64, t_end: f64) -> Result<(Solver<StateEquationLaw>, f64), SphError> {
    let (dx, rho) = (1e-3, 1500.0);
    let mut p = block2d(8, 8, dx, 0.5e-3, rho);
    for v in p.v.iter_mut() {
        v[2] = -speed;
    }
    let law = StateEquationLaw::glass_beads();
    let b = Boundaries::closed_box(Vector3::zeros(), Vector3::new(8e-3, 0.0, 0.1), true);
    let mut s = Solver::new(p, law, b, settings2d(dx, rho))?;
    let mut peak: f64 = 0.0;
    while s.time() < t_end {
        s.step()?;
        peak = s.particles().rho.iter().cloned().fold(peak, f64::max);
    }
    Ok((s, peak))
}

#[test]
fn high_speed_impact_near_rho_max_completes_bounded() {
    // Completes: a 5 m/s impact compresses the material towards rho_max: the acoustic
    // (water-hammer) pressure rho c u with c(rho_0) = 45 m/s is 335 kPa, which the state
    // equation reaches at rho = 1563 (c grows with compression, so the peak is higher).
    // Bounded: densities stay below the clamp, nobody leaves the box through the floor,
    // mass is exact, and kinetic energy does not grow beyond the initial kinetic plus the
    // potential energy released (no numerical energy source).
    let speed = 5.0;
    let (s, peak) = impact(speed, 3e-3).expect("impact completes");
    let p = s.particles();
    let law = s.law();
    let cap = law.rho_max() * (1.0 - s.settings().rho_max_margin);
    assert!(
        peak <= cap && peak > 1555.0,
        "peak density {peak}, cap {cap}"
    );
    assert!(
        p.x.iter().all(|x| x[2] >= 0.0),
        "a particle passed the floor"
    );
    assert_eq!(p.len(), 64);
    let m0 = s.settings().m0;
    let ke0 = 0.5 * m0 * 64.0 * speed * speed;
    let pe = m0 * 64.0 * G * 0.01;
    assert!(p.kinetic_energy(m0) <= ke0 + pe, "energy grew");
    assert!(p.iter_finite());
}

trait Finite {
    fn iter_finite(&self) -> bool;
}
impl Finite for Particles {
    fn iter_finite(&self) -> bool {
        self.x
            .iter()
            .chain(self.v.iter())
            .all(|v| v.iter().all(|c| c.is_finite()))
            && self.rho.iter().all(|r| r.is_finite())
    }
}

#[test]
fn density_pushed_past_rho_max_is_clamped_and_counted() {
    // Completes with a count: a state initialised above rho_max is clamped at the first
    // step and the clamp is reported.
    let (dx, rho) = (1e-3, 1500.0);
    let mut p = block2d(4, 4, dx, 0.0, rho);
    p.rho[5] = 1700.0;
    let law = StateEquationLaw::glass_beads();
    let mut s = Solver::new(
        p,
        law,
        Boundaries::none(),
        Settings {
            gravity: Vector3::zeros(),
            ..settings2d(dx, rho)
        },
    )
    .expect("setup");
    s.step().expect("step");
    assert!(s.diagnostics().density_clamps >= 1);
    let cap = law.rho_max * (1.0 - s.settings().rho_max_margin);
    assert!(s.particles().rho.iter().all(|&r| r <= cap));
}

#[test]
fn a_step_far_above_the_limit_stops_with_a_diagnosis_or_is_refused_or_reduced() {
    let (dx, rho) = (1e-3, 1500.0);
    let law = StateEquationLaw::glass_beads();
    let b = || Boundaries::closed_box(Vector3::zeros(), Vector3::new(8e-3, 0.0, 0.1), true);
    let mut p = block2d(8, 8, dx, 0.5e-3, rho);
    for v in p.v.iter_mut() {
        v[2] = -2.0;
    }
    // Limit ~ k 2h / s = 0.25 * 2e-3 / 45 = 1.1e-5 s; request 30x that.
    let dt = 3.3e-4;
    // Refuse: error naming the requested step and the limit.
    let mut s = Solver::new(
        p.clone(),
        law,
        b(),
        Settings {
            dt: DtMode::Fixed(dt),
            dt_policy: DtPolicy::Refuse,
            ..settings2d(dx, rho)
        },
    )
    .expect("setup");
    match s.step() {
        Err(SphError::TimeStepTooLarge {
            requested, limit, ..
        }) => {
            assert_eq!(requested, dt);
            assert!(limit < dt / 10.0);
            let msg = s.step().unwrap_err().to_string();
            assert!(msg.contains("stability limit"), "{msg}");
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
    // Reduce: completes, with the reductions counted and a message.
    let mut s = Solver::new(
        p.clone(),
        law,
        b(),
        Settings {
            dt: DtMode::Fixed(dt),
            ..settings2d(dx, rho)
        },
    )
    .expect("setup");
    for _ in 0..20 {
        let info = s.step().expect("reduced step");
        assert!(info.reduced && info.dt <= info.dt_limit);
    }
    assert_eq!(s.diagnostics().dt_reductions, 20);
    assert!(s.diagnostics().messages[0].contains("exceeds the stability limit"));
    // Unchecked: the watchdog stops the run with a diagnosis and a finite checkpoint.
    let mut s = Solver::new(
        p,
        law,
        b(),
        Settings {
            dt: DtMode::Fixed(dt),
            dt_policy: DtPolicy::Unchecked,
            ..settings2d(dx, rho)
        },
    )
    .expect("setup");
    let mut stopped = None;
    for _ in 0..2000 {
        if let Err(e) = s.step() {
            stopped = Some(e);
            break;
        }
    }
    match stopped {
        Some(SphError::Unstable {
            diagnosis,
            checkpoint,
        }) => {
            assert!(diagnosis.time > 0.0);
            assert!(diagnosis.particle < 64);
            assert!(matches!(
                diagnosis.quantity,
                Quantity::Speed | Quantity::Velocity | Quantity::Position | Quantity::Density
            ));
            assert!(
                diagnosis.cause.contains("stability limit"),
                "{}",
                diagnosis.cause
            );
            assert!(checkpoint.state.iter_finite());
            assert_eq!(checkpoint.state.len(), 64);
            assert!(checkpoint.time < diagnosis.time);
        }
        other => panic!("expected the watchdog to stop the run, got {other:?}"),
    }
}

/// Settle a 2D column nx x nz of spacing dx with damping; returns the relative error of
/// the base reaction against the weight.
fn column_reaction_error(nx: usize, nz: usize, dx: f64) -> f64 {
    let law = StateEquationLaw::glass_beads();
    let w = nx as f64 * dx;
    let p = block2d(nx, nz, dx, 0.0, law.rho_0);
    let n = p.len();
    let b = Boundaries::closed_box(
        Vector3::zeros(),
        Vector3::new(w, 0.0, 3.0 * nz as f64 * dx),
        true,
    );
    let settings = Settings {
        // Settling aid only: about 0.4 per acoustic transit time H / c.
        damping: 0.4 * (law.gamma / (law.rho_max - law.rho_0)).sqrt() / (nz as f64 * dx),
        alpha: 0.5,
        ..settings2d(dx, law.rho_0)
    };
    let mut s = Solver::new(p, law, b, settings).expect("setup");
    let c = (law.gamma / (law.rho_max - law.rho_0)).sqrt();
    s.run_until(40.0 * nz as f64 * dx / c).expect("settles");
    let floor = s.boundaries().wall_index("z-").expect("floor");
    let weight = n as f64 * s.settings().m0 * G;
    (s.wall_force(floor)[2] - weight).abs() / weight
}

#[test]
fn coarse_and_fine_columns_complete_with_the_weight_on_the_floor() {
    // Completes at both ends of resolution: 3 x 6 particles of 5 mm (coarse) and 12 x 40
    // of 0.6 mm (fine, 8x finer); the global balance (reaction = weight) holds within 1 % for both.
    for (nx, nz, dx) in [(3, 6, 5e-3), (12, 40, 0.6e-3)] {
        let e = column_reaction_error(nx, nz, dx);
        assert!(e < 0.01, "{nx} x {nz} at {dx} m: reaction error {e}");
    }
}
