//! Air phase: gas solver, drag law and the two-way coupling with the SPH particles.
//! Each test checks a physical or numerical fact against an analytic value.

mod common;

use grainsph::air::{AirConfig, AirCoupling, FaceBc, Faces, Gas};
use grainsph::scene::units::{Pressure, Speed};
use grainsph::sph::testing::StateEquationLaw;
use grainsph::sph::{
    Boundaries, Coupling, CouplingInput, Dim, DtMode, DtPolicy, Particles, Scheme, Settings, Solver,
};
use nalgebra::Vector3;

const G: f64 = 9.81;
const RHO_P: f64 = 2500.0;
const D_P: f64 = 200e-6;

fn grain_volume() -> f64 {
    std::f64::consts::PI / 6.0 * D_P.powi(3)
}

fn isolated_settings(m0: f64, dt: f64, scheme: Scheme, gravity: Vector3<f64>) -> Settings {
    Settings {
        dim: Dim::Three,
        m0,
        scheme,
        dt: DtMode::Fixed(dt),
        // Isolated IPs feel no SPH force, so the sound-speed limit is irrelevant here.
        dt_policy: DtPolicy::Unchecked,
        gravity,
        ..Settings::default()
    }
}

/// Plane Poiseuille flow between no-slip walls z = 0 and z = H, driven by open ends at
/// gauge pressures dp and 0: u(z) = G z (H - z) / (2 mu), G = dp / L. The MAC scheme with
/// ghost walls is second order; at 20 cells across the error is ~ 1/(2 n^2) ~ 0.1 %; the
/// start-up transient decays as exp(-pi^2 nu t / H^2) (< 0.3 % at t = 4 s). Tolerance 1 %
/// of u_max.
#[test]
fn plane_poiseuille_profile() {
    let cell = 0.5e-3;
    let (l, h) = (4.0 * cell, 20.0 * cell);
    let mu = 1.81e-5;
    let u_max: f64 = 0.01;
    let grad = 8.0 * mu * u_max / (h * h);
    let mut cfg = AirConfig::air(cell);
    cfg.gravity = false;
    cfg.dt_max = grainsph::scene::units::Time::new(0.05);
    cfg.faces = Faces {
        x_min: FaceBc::Open {
            pressure: Pressure::new(grad * l),
        },
        x_max: FaceBc::Open {
            pressure: Pressure::new(0.0),
        },
        y_min: FaceBc::Slip,
        y_max: FaceBc::Slip,
        z_min: FaceBc::Wall,
        z_max: FaceBc::Wall,
    };
    let mut gas = Gas::new(&cfg, [0.0, -0.5, 0.0], [l, 0.5, h], true, Vector3::zeros()).unwrap();
    let mut t = 0.0;
    while t < 4.0 {
        let dt = gas.stable_dt();
        gas.step(dt).unwrap();
        t += dt;
    }
    let g = gas.grid.clone();
    for k in 0..g.n[2] {
        let z = (k as f64 + 0.5) * cell;
        let exact = grad * z * (h - z) / (2.0 * mu);
        let u = gas.u[0][g.face(0, [2, 0, k])];
        assert!(
            (u - exact).abs() < 0.01 * u_max,
            "z = {z}: u = {u}, exact {exact}"
        );
    }
    // Fully developed: the pressure falls linearly, p(x) = dp (1 - x / L).
    for i in 0..g.n[0] {
        let x = (i as f64 + 0.5) * cell;
        let p = gas.p[g.cell([i, 0, 5])];
        assert!((p - grad * (l - x)).abs() < 1e-3 * grad * l, "p({x}) = {p}");
    }
}

/// After a projection the volume flux Phi u + J is divergence-free to the CG tolerance:
/// |div|_2 V <= tol |b|_2 by construction of the residual, and |b| is at most the
/// divergence of the predicted field. A random field in a box with one open face.
#[test]
fn projection_is_divergence_free_to_tolerance() {
    let cell = 1e-3;
    let mut cfg = AirConfig::air(cell);
    cfg.gravity = false;
    cfg.tolerance = 1e-10;
    let mut gas = Gas::new(
        &cfg,
        [0.0; 3],
        [8.0 * cell, 6.0 * cell, 10.0 * cell],
        false,
        Vector3::zeros(),
    )
    .unwrap();
    // Pseudo-random interior velocities and voidage (reproducible), in [-0.5, 0.5).
    let mut gen = common::Lcg(12345);
    let mut rnd = || 0.5 * gen.next();
    let g = gas.grid.clone();
    for a in 0..3 {
        let m = g.fdims(a);
        for k in 0..m[2] {
            for j in 0..m[1] {
                for i in 0..m[0] {
                    if gas.active(a, [i, j, k]) {
                        gas.u[a][g.face(a, [i, j, k])] = rnd();
                    }
                }
            }
        }
    }
    for ph in gas.phi.iter_mut() {
        *ph = 0.6 + 0.3 * rnd();
    }
    let before: f64 = gas.divergence().iter().map(|d| d * d).sum::<f64>().sqrt();
    assert!(before * cell > 0.1, "the field starts far from solenoidal");
    let rep = gas.step(1e-5).unwrap();
    assert!(rep.converged && rep.iterations > 0);
    let after: f64 = gas.divergence().iter().map(|d| d * d).sum::<f64>().sqrt();
    // |div| V = |r| <= tol |b|; |b| ~ |div(predicted)| V ~ `before` V.
    assert!(
        after <= 10.0 * cfg.tolerance * before,
        "divergence {after:e} vs before {before:e}"
    );
}

/// The multigrid and MIC(0) preconditioners give the same pressure to the solve tolerance.
/// A random field (voidage 0.3-0.9, velocities, solid flux) in a 16 x 4 x 24 box with an
/// interior floor on plane 8 with a slit (blocked faces), walls and an open top, solved to
/// a relative residual of 1e-12 by each: |A (p_mg - p_mic)| <= 2e-12 |b|, so the pressures
/// differ by at most 2e-12 kappa relative, kappa the condition number (~n^2 x the
/// coefficient contrast, ~1e4 here): asserted 1e-7 of max |p|. The closed box (pure
/// Neumann, zero-mean pressure) too.
#[test]
fn multigrid_and_mic0_pressures_agree_to_tolerance() {
    use grainsph::air::PressureSolver;
    let cell = 1e-3;
    for closed in [false, true] {
        let mut ps = Vec::new();
        for solver in [PressureSolver::Mic0, PressureSolver::Multigrid] {
            let mut cfg = AirConfig::air(cell);
            cfg.tolerance = 1e-12;
            cfg.pressure_solver = solver;
            if closed {
                cfg.faces = Faces::all(FaceBc::Wall);
            }
            let mut gas = Gas::new(
                &cfg,
                [0.0; 3],
                [16.0 * cell, 4.0 * cell, 24.0 * cell],
                false,
                Vector3::new(0.0, 0.0, -G),
            )
            .unwrap();
            let g = gas.grid.clone();
            for f in g.plane_faces(2, 8) {
                if !(6..10).contains(&f[0]) {
                    gas.blocked[2][g.face(2, f)] = true;
                }
            }
            let mut gen = common::Lcg(99);
            let mut rnd = || 0.5 * gen.next();
            for a in 0..3 {
                let m = g.fdims(a);
                for k in 0..m[2] {
                    for j in 0..m[1] {
                        for i in 0..m[0] {
                            if gas.active(a, [i, j, k]) {
                                let fi = g.face(a, [i, j, k]);
                                gas.u[a][fi] = 0.1 * rnd();
                                gas.js[a][fi] = 0.01 * rnd();
                                gas.k[a][fi] = 5e4 * (0.5 + rnd());
                            }
                        }
                    }
                }
            }
            for ph in gas.phi.iter_mut() {
                *ph = 0.6 + 0.6 * rnd();
            }
            let rep = gas.step(1e-4).unwrap();
            assert!(rep.converged && rep.iterations > 0, "{solver:?}: {rep:?}");
            ps.push(gas.p.clone());
        }
        let scale = ps[0].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = ps[0]
            .iter()
            .zip(&ps[1])
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(scale > 0.0);
        assert!(
            diff <= 1e-7 * scale,
            "closed {closed}: |p_mg - p_mic| {diff:e} of max |p| {scale:e}"
        );
    }
}

/// A lone grain in still air (a tall closed tube, open at the top) reaches the terminal
/// velocity of the drag law. The analytic speed solves (rho_p - rho_a) g V = 3 pi mu D v
/// (1 + 0.15 Re^0.687) by bisection (~1.4 m/s). Started at 1 m/s, the approach is
/// exponential with tau = v_t / g ~ 0.14 s: after 0.6 s the gap is ~ 0.4 e^-4 ~ 0.5 %.
/// The grain's voidage correction is (1 - 5e-7)^-2.65 - 1 ~ 1e-6. Tolerance 2 %.
#[test]
fn lone_grain_reaches_terminal_velocity() {
    let cell = 0.02;
    let cfg = AirConfig::air(cell);
    let g = Vector3::new(0.0, 0.0, -G);
    let m0 = RHO_P * grain_volume();
    let mut air =
        AirCoupling::new(&cfg, [0.0; 3], [cell, cell, 1.2], Dim::Three, g, D_P, RHO_P).unwrap();
    let v_t = air.drag.balance_slip(1.0, G);
    assert!((v_t - 1.4).abs() < 0.05, "analytic v_t = {v_t}");
    let mut p = Particles::new();
    p.push(
        Vector3::new(0.5 * cell, 0.5 * cell, 1.1),
        Vector3::new(0.0, 0.0, -1.0),
        1500.0,
    );
    let law = StateEquationLaw::glass_beads();
    let settings = isolated_settings(m0, 2e-4, Scheme::Leapfrog, g);
    let mut s = Solver::new(p, law, Boundaries::none(), settings).unwrap();
    air.stats = Default::default();
    s.set_coupling(Box::new(air));
    s.run_until(0.6).unwrap();
    let v = s.particles().v[0].z;
    assert!((-v - v_t).abs() < 0.02 * v_t, "v = {v}, v_t = {v_t}");
}

/// Gas blown up through a fixed packed bed (voidage 0.4, exact on the grid: one IP per
/// cell at its centre, transfer support of one cell). Volume-averaged momentum of the gas
/// at rest in a uniform bed: dp/dz = -rho_a g - S_p / Phi, with S_p from Eq. 12 at the
/// interstitial slip U / Phi. Inside the bed the discrete gradient is exact to the solver
/// tolerance (tolerance 0.1 %); over the whole bed the two edge faces, where the transfer
/// halves the drag, give an O(cell / L) = 1/80 deviation (tolerance 2 %). At the onset
/// of fluidisation (U from the drag law by bisection) the drop is the bed's buoyant weight
/// per area and each IP's coupling acceleration cancels gravity.
#[test]
fn packed_bed_pressure_drop_and_fluidisation_onset() {
    let cell: f64 = 5e-3;
    let phi = 0.4;
    let (z0, z1) = (0.05, 0.45); // 80 cells of bed
    let m0 = (1.0 - phi) * cell.powi(3) * RHO_P;
    let g = Vector3::new(0.0, 0.0, -G);
    let run = |u_in: f64| {
        let mut cfg = AirConfig::air(cell);
        cfg.transfer_support = 1.0;
        cfg.faces = Faces {
            z_min: FaceBc::Inflow {
                velocity: Speed::new(u_in),
            },
            ..Faces::all(FaceBc::Slip)
        };
        cfg.faces.z_max = FaceBc::Open {
            pressure: Pressure::new(0.0),
        };
        let mut air =
            AirCoupling::new(&cfg, [0.0; 3], [cell, cell, 0.5], Dim::Three, g, D_P, RHO_P).unwrap();
        let mut p = Particles::new();
        let mut z = z0 + 0.5 * cell;
        while z < z1 {
            p.push(
                Vector3::new(0.5 * cell, 0.5 * cell, z),
                Vector3::zeros(),
                1500.0,
            );
            z += cell;
        }
        let b = Boundaries::none();
        let mut acc = vec![Vector3::zeros(); p.len()];
        // Each call with dt at the gas step starts a new interval: three updates converge
        // the explicit Reynolds-number lag (the velocity is fixed by continuity at once).
        for k in 0..4 {
            let inp = CouplingInput {
                time: k as f64,
                dt: 1.0,
                m0,
                dim: Dim::Three,
                particles: &p,
                boundaries: &b,
            };
            acc.iter_mut().for_each(|a| *a = Vector3::zeros());
            air.accelerations(&inp, &mut acc).unwrap();
        }
        (air, acc)
    };
    let law = run(0.0).0.drag;
    let w_mf = law.balance_slip(phi, G);
    for (u_in, onset) in [(0.3 * phi * w_mf, false), (phi * w_mf, true)] {
        let (air, acc) = run(u_in);
        let gas = &air.gas;
        let grid = &gas.grid;
        let pz = |z: f64| gas.p[grid.cell([0, 0, (z / cell) as usize])];
        let w = u_in / phi;
        let sp = (1.0 - phi) / grain_volume() * law.per_grain(phi, w) * w;
        let rho_a = law.rho_a;
        // Interior: between cells 20 cells apart, well inside the bed.
        let (za, zb) = (0.15 + 0.5 * cell, 0.35 + 0.5 * cell);
        let grad = (pz(za) - pz(zb)) / (zb - za) - rho_a * G;
        assert!(
            (grad / (sp / phi) - 1.0).abs() < 1e-3,
            "interior gradient {grad} vs {}",
            sp / phi
        );
        // Whole bed: cells just outside it.
        let (below, above) = (z0 - 0.5 * cell, z1 + 0.5 * cell);
        let dp = pz(below) - pz(above) - rho_a * G * (above - below);
        let predicted = sp / phi * (z1 - z0);
        assert!(
            (dp / predicted - 1.0).abs() < 0.02,
            "bed drop {dp} vs {predicted}"
        );
        if onset {
            let weight = (1.0 - phi) * (RHO_P - rho_a) * G * (z1 - z0);
            assert!((dp / weight - 1.0).abs() < 0.02, "{dp} vs weight {weight}");
            // An IP in the middle of the bed is held up: coupling acceleration = -g.
            let mid = acc.len() / 2;
            assert!(
                (acc[mid].z / G - 1.0).abs() < 1e-3,
                "a_z = {} (g = {G})",
                acc[mid].z
            );
        }
    }
}

/// Exchange balance: IPs moving through air in a closed box (open top), run by the SPH
/// solver over many steps and gas intervals. (1) The drag impulse the gas received (summed
/// over its faces) is minus what the grains received (summed over particles and steps), to
/// round-off. (2) The grains' momentum change is exactly gravity plus the coupling
/// impulses (they are isolated: no SPH force), so the solver held the force over each step
/// with both leapfrog and RK4.
#[test]
fn momentum_exchange_balances_to_round_off() {
    for scheme in [Scheme::Leapfrog, Scheme::Rk4] {
        let cell = 2e-3;
        let g = Vector3::new(0.0, 0.0, -G);
        let cfg = AirConfig::air(cell);
        let air = AirCoupling::new(
            &cfg,
            [0.0; 3],
            [8.0 * cell, 8.0 * cell, 12.0 * cell],
            Dim::Three,
            g,
            D_P,
            RHO_P,
        )
        .unwrap();
        let m0 = 1e-7;
        let mut p = Particles::new();
        for (k, x) in [[4.0, 4.0, 8.0], [2.5, 5.0, 6.0], [5.5, 2.5, 9.0]]
            .iter()
            .enumerate()
        {
            p.push(
                Vector3::new(x[0], x[1], x[2]) * cell,
                Vector3::new(0.3 - 0.2 * k as f64, 0.1 * k as f64, -0.5),
                1500.0,
            );
        }
        let mom0 = p.momentum(m0);
        let settings = isolated_settings(m0, 1e-4, scheme, g);
        let mut s = Solver::new(
            p,
            StateEquationLaw::glass_beads(),
            Boundaries::none(),
            settings,
        )
        .unwrap();
        s.set_coupling(Box::new(air));
        let mut t_total = 0.0;
        for _ in 0..60 {
            let info = s.step().unwrap();
            t_total += info.dt;
        }
        let rep = s.coupling().unwrap().report();
        let v3 = |k: &str| -> Vector3<f64> {
            let a = &rep["stats"][k];
            Vector3::new(
                a[0].as_f64().unwrap(),
                a[1].as_f64().unwrap(),
                a[2].as_f64().unwrap(),
            )
        };
        let on_gas = v3("drag_impulse_on_gas");
        let on_grains = v3("drag_impulse_on_grains");
        let pending = {
            let a = &rep["pending_impulse"];
            Vector3::new(
                a[0].as_f64().unwrap(),
                a[1].as_f64().unwrap(),
                a[2].as_f64().unwrap(),
            )
        };
        assert!(rep["stats"]["intervals"].as_u64().unwrap() >= 2);
        assert!(on_grains.norm() > 0.0);
        let imbalance = (on_gas + on_grains + pending).norm();
        assert!(
            imbalance <= 1e-12 * on_gas.norm(),
            "{scheme:?}: gas {on_gas:?}, grains {on_grains:?}, pending {pending:?}"
        );
        let dmom = s.particles().momentum(m0) - mom0;
        let expect = g * (3.0 * m0 * t_total) + on_grains + v3("pressure_impulse_on_grains");
        assert!(
            (dmom - expect).norm() <= 1e-10 * dmom.norm(),
            "{scheme:?}: dmom {dmom:?} vs {expect:?}"
        );
    }
}

/// The voidage transfer is conservative: the solid volume over the cells is the IPs'
/// total volume m0 / rho_p to round-off, also for IPs near and on the walls.
#[test]
fn voidage_transfer_conserves_solid_volume() {
    let cell = 1.25e-3;
    let cfg = AirConfig::air(cell);
    let g = Vector3::new(0.0, 0.0, -G);
    let mut air = AirCoupling::new(
        &cfg,
        [0.0; 3],
        [100e-3, 5e-3, 40e-3],
        Dim::Three,
        g,
        D_P,
        RHO_P,
    )
    .unwrap();
    let m0 = 6.94e-6;
    let h0 = 1.67e-3;
    let mut p = Particles::lattice(
        Vector3::new(0.0, 0.0, 0.0),
        // Three layers deep (3 h0 = 5.01 mm fills the 5 mm slab): packing 0.6 throughout.
        Vector3::new(100e-3, 3.0 * h0 + 1e-9, 30e-3),
        h0,
        1500.0,
        Dim::Three,
    );
    p.x[0] = Vector3::new(0.0, 0.0, 0.0); // on a corner
    let b = Boundaries::none();
    let inp = CouplingInput {
        time: 0.0,
        dt: 1e-5,
        m0,
        dim: Dim::Three,
        particles: &p,
        boundaries: &b,
    };
    let mut acc = vec![Vector3::zeros(); p.len()];
    air.accelerations(&inp, &mut acc).unwrap();
    let total: f64 = air.solid.iter().sum();
    let expect = p.len() as f64 * m0 / RHO_P;
    assert!((total / expect - 1.0).abs() < 1e-12, "{total} vs {expect}");
    // At packing 0.6 the interior voidage is about 0.4 (the lattice is not aligned with the
    // grid, so it fluctuates cell by cell; the kernel, two spacings wide, keeps it within 0.05).
    let grid = air.grid().clone();
    let c = grid.cell([40, 2, 12]);
    assert!(
        (air.gas.phi[c] - 0.4).abs() < 0.05,
        "phi = {}",
        air.gas.phi[c]
    );
}

/// The exchange does not depend on the number of threads: stencils and gathers are per IP,
/// and every cell and face sums its IPs' shares in particle order however the grid is split
/// among threads, so 1 and 3 threads give the same voidage, face fields and IP forces bit for
/// bit (a Table-1-like slab lattice with random velocities over many z planes).
#[test]
fn exchange_is_the_same_on_one_and_three_threads() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        pool.install(|| {
            let cell = 1.25e-3;
            let g = Vector3::new(0.0, 0.0, -G);
            let mut air = AirCoupling::new(
                &AirConfig::air(cell),
                [0.0; 3],
                [40e-3, 5e-3, 60e-3],
                Dim::Three,
                g,
                D_P,
                RHO_P,
            )
            .unwrap();
            let h0 = 1.67e-3;
            let mut p = Particles::lattice(
                Vector3::new(0.0, 0.0, 0.0),
                Vector3::new(40e-3, 3.0 * h0 + 1e-9, 50e-3),
                h0,
                1500.0,
                Dim::Three,
            );
            let mut gen = common::Lcg(7);
            for v in p.v.iter_mut() {
                *v = Vector3::new(gen.next() - 0.5, gen.next() - 0.5, -gen.next());
            }
            let b = Boundaries::none();
            let inp = CouplingInput {
                time: 0.0,
                dt: 1e-5,
                m0: 6.94e-6,
                dim: Dim::Three,
                particles: &p,
                boundaries: &b,
            };
            let mut acc = vec![Vector3::zeros(); p.len()];
            air.accelerations(&inp, &mut acc).unwrap();
            let fields = (
                air.solid.clone(),
                air.gas.phi.clone(),
                air.gas.k.clone(),
                air.gas.ku.clone(),
                air.gas.js.clone(),
            );
            (acc, fields)
        })
    };
    let (a1, f1) = run(1);
    let (a3, f3) = run(3);
    assert!(a1.iter().any(|a| a.norm() > 0.0), "no force on the IPs");
    assert!(f1.2[2].iter().any(|&k| k > 0.0), "no drag on the z faces");
    assert_eq!(a1, a3, "IP forces");
    assert_eq!(f1.0, f3.0, "solid volume");
    assert_eq!(f1.1, f3.1, "voidage");
    assert_eq!(f1.2, f3.2, "K");
    assert_eq!(f1.3, f3.3, "K U_p");
    assert_eq!(f1.4, f3.4, "solid flux");
}

/// Both shipped air scenes run through `grainsph run` for a few steps: the coupling is
/// built (grid of the documented size), the exchange balances to round-off, every pressure
/// solve converged to the scene's tolerance, and mass is conserved exactly. The same scene
/// without air carries no air report (nothing of the gas phase ran).
#[test]
fn shipped_air_scenes_run() {
    use grainsph::scene::run::{run, RunOptions};
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    for (scene, cells, air) in [
        ("hopper-air-preview.toml", [40, 2, 100], true),
        ("hopper-air.toml", [80, 4, 200], true),
        ("hopper-preview.toml", [0, 0, 0], false),
    ] {
        let out = std::env::temp_dir().join(format!("grainsph-air-{}-{scene}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let opts = RunOptions {
            scene: Some(root.join("examples").join(scene)),
            law: Some(root.join("calibration/handwritten-glass.json")),
            out: out.clone(),
            overrides: vec![
                "stages.settle.duration=\"20 us\"".into(),
                "stages.discharge.duration=\"20 us\"".into(),
            ],
            quiet: true,
            no_figures: true,
            ..Default::default()
        };
        let s = run(&opts).unwrap();
        assert_eq!(s["mass_kg"]["balance_error"].as_f64(), Some(0.0), "{scene}");
        if !air {
            assert!(s.get("air").is_none(), "{scene} has no gas phase");
            continue;
        }
        let a = &s["air"];
        let n: Vec<u64> = a["grid"]["cells"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        assert_eq!(n, cells.to_vec(), "{scene}");
        assert!(a["stats"]["gas_steps"].as_u64().unwrap() >= 1);
        assert!(
            a["exchange_balance_rel_error"].as_f64().unwrap() < 1e-12,
            "{a}"
        );
        assert!(a["stats"]["max_residual"].as_f64().unwrap() <= 1e-8, "{a}");
        let _ = std::fs::remove_dir_all(&out);
    }
}

/// The gas state is part of the run checkpoint: the air preview stopped during the
/// discharge (inside a gas interval, with forces frozen and pending) and resumed ends in
/// exactly the state of the uninterrupted run, bitwise: particles, gas velocities,
/// pressure, voidage, drag fields, frozen forces and the accounting (wall times excepted).
#[test]
fn resumed_air_run_equals_uninterrupted() {
    use grainsph::scene::run::{run, RunOptions};
    use serde_json::Value;
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("grainsph-air-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let opts = |out: &std::path::Path| RunOptions {
        scene: Some(root.join("examples/hopper-air-preview.toml")),
        law: Some(root.join("calibration/handwritten-glass.json")),
        out: out.to_path_buf(),
        overrides: vec![
            "stages.settle.duration=\"2 ms\"".into(),
            "stages.discharge.duration=\"3 ms\"".into(),
        ],
        quiet: true,
        no_figures: true,
        ..Default::default()
    };
    let ck = |d: &std::path::Path| -> Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("checkpoint.json")).unwrap()).unwrap()
    };
    let a = dir.join("a");
    run(&opts(&a)).unwrap();
    let b = dir.join("b");
    let mut o = opts(&b);
    o.stop_at = Some(0.0035);
    run(&o).unwrap();
    // The stop falls inside a running gas interval (the case that needs the saved state).
    let stop = ck(&b);
    let t = stop["solver"]["time"].as_f64().unwrap();
    let air = &stop["air"];
    assert!(air["started"].as_bool().unwrap(), "{t}");
    assert!(air["t_a"].as_f64().unwrap() < t && t < air["t_b"].as_f64().unwrap());
    run(&RunOptions {
        scene: None,
        law: None,
        out: b.clone(),
        resume: true,
        quiet: true,
        no_figures: true,
        ..Default::default()
    })
    .unwrap();
    let strip = |mut v: Value| -> Value {
        let s = v["stats"].as_object_mut().unwrap();
        s.retain(|k, _| !k.starts_with("wall_"));
        v
    };
    let (ca, cb) = (ck(&a), ck(&b));
    assert_eq!(ca["solver"]["state"], cb["solver"]["state"]);
    assert!(ca["air"]["stats"]["intervals"].as_u64().unwrap() >= 3);
    assert_eq!(strip(ca["air"].clone()), strip(cb["air"].clone()));
    let _ = std::fs::remove_dir_all(&dir);
}
