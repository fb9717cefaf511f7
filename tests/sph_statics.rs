//! Statics: a granular column at rest under gravity in a frictionless box (PHYSICS.md
#![allow(clippy::needless_range_loop)] // index loops mirror the SPH sums over particles
//! section 3: the sign of the stress divergence is fixed by this test, compression positive).

use grainsph::sph::testing::StateEquationLaw;
use grainsph::sph::{Boundaries, CubicSpline, Dim, Particles, Settings, Solver};
use nalgebra::Vector3;

const G: f64 = 9.81;

/// Settle a column of nx x nz particles (2D plane strain, spacing dx) in a box with
/// frictionless walls; returns (solver, width).
fn settled_column(nx: usize, nz: usize, dx: f64) -> (Solver<StateEquationLaw>, f64) {
    let law = StateEquationLaw::glass_beads();
    let w = nx as f64 * dx;
    let hgt = nz as f64 * dx;
    let p = Particles::lattice(
        Vector3::zeros(),
        Vector3::new(w, 0.0, hgt),
        dx,
        law.rho_0,
        Dim::Two,
    );
    let b = Boundaries::closed_box(Vector3::zeros(), Vector3::new(w, 0.0, 3.0 * hgt), true);
    let settings = Settings {
        dim: Dim::Two,
        m0: law.rho_0 * dx * dx,
        // Non-physical damping only to reach the static state quickly; the static state
        // itself does not depend on it. 1/damping ~ a few acoustic transit times.
        damping: 400.0,
        alpha: 0.5,
        ..Settings::default()
    };
    let mut s = Solver::new(p, law, b, settings).expect("valid setup");
    // Acoustic transit time of the column: H / s with s = sqrt(gamma/(rho_max - rho_0)).
    let c = (law.gamma / (law.rho_max - law.rho_0)).sqrt();
    let t_transit = hgt / c;
    s.run_until(40.0 * t_transit)
        .expect("settles without instability");
    (s, w)
}

/// Lattice moment c = -sum_j V_j x_j^2 (dW/dr / r) over a square lattice of spacing dx
/// (V_j = dx^2), computed from the kernel formula.
fn lattice_moment(k: &CubicSpline, dx: f64, h: f64) -> f64 {
    let mut c = 0.0;
    for i in -5i32..=5 {
        for j in -5i32..=5 {
            if i == 0 && j == 0 {
                continue;
            }
            let (x, z) = (i as f64 * dx, j as f64 * dx);
            c -= dx * dx * x * x * k.dw_over_r((x * x + z * z).sqrt(), h);
        }
    }
    c
}

/// Weight per unit width of the material above height z (half of the own layer counted).
fn weight_above(p: &Particles, m0: f64, w: f64, z: f64, tol: f64) -> f64 {
    p.x.iter()
        .map(|x| {
            if (x[2] - z).abs() < tol {
                0.5
            } else if x[2] > z {
                1.0
            } else {
                0.0
            }
        })
        .sum::<f64>()
        * m0
        * G
        / w
}

/// Check the settled column: base reaction within `tol_reaction` of the weight; vertical
/// stress, as the SPH field (Shepard interpolant of the particle stresses, Eq. 5), within
/// `tol_field` of the weight above, and each particle's own value within `tol_particle`
/// (the particle values carry the layer-to-layer zero-energy mode of SPH on a lattice), in
/// the middle half of the depth.
fn check_column(
    s: &Solver<StateEquationLaw>,
    w: f64,
    dx: f64,
    tol_field: f64,
    tol_particle: f64,
    tol_reaction: f64,
) {
    let p = s.particles();
    let m0 = s.settings().m0;
    let n = p.len();
    let weight = n as f64 * m0 * G;
    let floor = s.boundaries().wall_index("z-").expect("floor");
    let reaction = s.wall_force(floor)[2];
    assert!(
        (reaction - weight).abs() <= tol_reaction * weight,
        "base reaction {reaction} N/m vs weight {weight} N/m"
    );
    let vmax = p.v.iter().map(|v| v.norm()).fold(0.0, f64::max);
    assert!(vmax < 1e-3, "column not at rest: max speed {vmax} m/s");
    let zmax = p.x.iter().map(|x| x[2]).fold(0.0, f64::max);
    let zmin = p.x.iter().map(|x| x[2]).fold(f64::INFINITY, f64::min);
    let height = zmax - zmin;
    let sig = s.stress();
    let h = s.smoothing_lengths();
    let k = CubicSpline::new(Dim::Two);
    let mut checked = 0;
    let (mut worst_p, mut worst_f, mut worst_c) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..n {
        let z = p.x[i][2];
        if z < zmin + 0.25 * height || z > zmax - 0.25 * height {
            continue;
        }
        let above = weight_above(p, m0, w, z, 0.25 * dx);
        let szz = sig[i][(2, 2)];
        assert!(szz > 0.0, "vertical stress must be compressive (positive)");
        assert!(
            (szz - above).abs() <= tol_particle * above,
            "particle {i} at z = {z}: sigma_zz = {szz} Pa, weight above = {above} Pa"
        );
        // Shepard interpolant of sigma_zz at x_i, and of the expected field likewise
        // (so the comparison is not biased by the kernel's smoothing of a linear field
        // near the side walls, where the sum is one-sided).
        let (mut num, mut exp, mut den) = (0.0, 0.0, 0.0);
        for j in 0..n {
            let wij = k.w((p.x[i] - p.x[j]).norm(), h[i]) * m0 / p.rho[j];
            num += wij * sig[j][(2, 2)];
            exp += wij * weight_above(p, m0, w, p.x[j][2], 0.25 * dx);
            den += wij;
        }
        let (field, expected) = (num / den, exp / den);
        assert!(
            (field - expected).abs() <= tol_field * expected,
            "at z = {z}: SPH field sigma_zz = {field} Pa, weight above = {expected} Pa"
        );
        // Sharper: the SPH gradient on a square lattice is the true gradient times the
        // lattice moment c = -sum_j V_j x_j dW/dx_j (1.013 for h = dx in 2D), so the
        // discrete equilibrium carries rho g depth / c; within 1.5 % of that (the kernel
        // average does not fully cancel the +-2.5 % layer-to-layer mode of the particles).
        let c = lattice_moment(&k, dx, h[i]);
        assert!(
            (field - expected / c).abs() <= 0.015 * expected,
            "at z = {z}: field {field} Pa vs weight/c = {} Pa (c = {c})",
            expected / c
        );
        worst_p = worst_p.max((szz - above).abs() / above);
        worst_f = worst_f.max((field - expected).abs() / expected);
        worst_c = worst_c.max((field - expected / c).abs() / expected);
        checked += 1;
    }
    assert!(checked > 0);
    eprintln!(
        "column: reaction/weight - 1 = {:.2e}; middle half: particle {worst_p:.3}, field {worst_f:.3}, field vs weight/c {worst_c:.4}",
        reaction / weight - 1.0
    );
}

#[test]
fn column_at_rest_carries_its_weight() {
    // 10 x 40 particles of 1 mm: a 40 mm column. Tolerances: a few per cent on the
    // profile (SPH stress of a layered lattice near walls), 1 % on the global balance.
    let (s, w) = settled_column(10, 40, 1e-3);
    check_column(&s, w, 1e-3, 0.03, 0.05, 0.01);
}
