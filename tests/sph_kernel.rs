//! Kernel checks (PHYSICS.md section 2, Eqs. 3, 5, 6, 9).
#![allow(clippy::needless_range_loop)] // index loops mirror the SPH sums over particles

use grainsph::sph::kernel::{
    gradient, gradient_corrected, interpolate, interpolate_shepard, moment_matrix,
};
use grainsph::sph::{CubicSpline, Dim};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// 5-point Gauss-Legendre on [a, b]: exact for polynomials up to degree 9, so the radial
/// integrals of the piecewise-cubic spline (times r^(d-1) or r^d) are exact to round-off.
fn gauss(a: f64, b: f64, f: impl Fn(f64) -> f64) -> f64 {
    let x = [
        0.0,
        -0.538_469_310_105_683_1,
        0.538_469_310_105_683_1,
        -0.906_179_845_938_664,
        0.906_179_845_938_664,
    ];
    let w = [
        0.568_888_888_888_888_9,
        0.478_628_670_499_366_5,
        0.478_628_670_499_366_5,
        0.236_926_885_056_189_1,
        0.236_926_885_056_189_1,
    ];
    let (m, r) = (0.5 * (a + b), 0.5 * (b - a));
    (0..5).map(|k| w[k] * f(m + r * x[k])).sum::<f64>() * r
}

/// Radial integral over the support, split at the kernel's breakpoint q = 1.
fn radial(h: f64, f: impl Fn(f64) -> f64 + Copy) -> f64 {
    gauss(0.0, h, f) + gauss(h, 2.0 * h, f)
}

fn shell(d: Dim, r: f64) -> f64 {
    match d {
        Dim::One => 2.0,
        Dim::Two => 2.0 * std::f64::consts::PI * r,
        Dim::Three => 4.0 * std::f64::consts::PI * r * r,
    }
}

#[test]
fn kernel_integrates_to_one_in_1d_2d_3d() {
    for d in [Dim::One, Dim::Two, Dim::Three] {
        let k = CubicSpline::new(d);
        for h in [1e-3, 0.37, 2.0] {
            let i = radial(h, |r| shell(d, r) * k.w(r, h));
            assert!((i - 1.0).abs() < 1e-12, "{d:?} h = {h}: integral {i}");
        }
    }
}

#[test]
fn kernel_gradient_has_zero_mean_and_unit_first_moment() {
    // Zero mean: grad W is odd, so its integral vanishes; the meaningful radial check is
    // the first moment: integral of x_a dW/dx_b = -delta_ab (integration by parts with
    // integral W = 1), i.e. (|S^(d-1)|/d) int r^d dW/dr dr = -1.
    for d in [Dim::One, Dim::Two, Dim::Three] {
        let k = CubicSpline::new(d);
        let h = 0.5;
        let n = d.n() as f64;
        let m = radial(h, |r| shell(d, r) * r * r * k.dw_over_r(r, h)) / n;
        assert!((m + 1.0).abs() < 1e-12, "{d:?}: first moment {m}");
        // Discrete zero mean on a symmetric lattice: sum_j grad W_ij = 0 to round-off.
        let dx = 0.4;
        let mut g = Vector3::zeros();
        let span = -6i32..=6;
        for i in span.clone() {
            for j in if d.n() >= 2 { span.clone() } else { 0..=0 } {
                for l in if d.n() == 3 { span.clone() } else { 0..=0 } {
                    let r = Vector3::new(i as f64, l as f64, j as f64) * dx;
                    g += k.grad(&r, h);
                }
            }
        }
        assert!(
            g.norm() < 1e-12 * k.w(0.0, h) / h,
            "{d:?}: lattice sum of grad W = {g}"
        );
    }
}

#[test]
fn kernel_derivative_matches_finite_differences() {
    for d in [Dim::One, Dim::Two, Dim::Three] {
        let k = CubicSpline::new(d);
        let h = 1.3;
        for q in [0.1, 0.5, 0.99, 1.01, 1.5, 1.9] {
            let r = q * h;
            let e = 1e-6 * h;
            let fd = (k.w(r + e, h) - k.w(r - e, h)) / (2.0 * e);
            let an = k.dw_over_r(r, h) * r;
            // Central differences: error ~ e^2 W''' ~ 1e-12 relative.
            assert!(
                (fd - an).abs() < 1e-7 * k.w(0.0, h) / h,
                "{d:?} q = {q}: {fd} vs {an}"
            );
        }
    }
}

/// A 3D lattice of spacing dx in a cube of n^3 points, and its volumes.
fn lattice(n: i32, dx: f64, jitter: f64, seed: u64) -> (Vec<Vector3<f64>>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut xs = Vec::new();
    for i in 0..n {
        for j in 0..n {
            for l in 0..n {
                let mut x = Vector3::new(i as f64, j as f64, l as f64) * dx;
                if jitter > 0.0 {
                    for a in 0..3 {
                        x[a] += jitter * dx * rng.gen_range(-1.0..1.0);
                    }
                }
                xs.push(x);
            }
        }
    }
    let v = vec![dx * dx * dx; xs.len()];
    (xs, v)
}

#[test]
fn linear_fields_are_reproduced_in_the_interior() {
    let k = CubicSpline::new(Dim::Three);
    let dx = 0.1;
    let h = 1.2 * dx;
    let (xs, vol) = lattice(9, dx, 0.0, 1);
    let grad = Vector3::new(0.3, -1.2, 2.5);
    let f: Vec<f64> = xs.iter().map(|x| 1.5 + grad.dot(x)).collect();
    let centre = Vector3::repeat(4.0 * dx);
    let ic = xs
        .iter()
        .position(|x| (x - centre).norm() < 1e-12)
        .expect("centre");
    // Shepard interpolation: exact for a linear field where the neighbourhood is
    // point-symmetric (the lattice interior), to round-off.
    for off in [Vector3::zeros(), Vector3::new(0.5, 0.5, 0.5) * dx] {
        let x = centre + off;
        let v = interpolate_shepard(&k, &x, h, &xs, &vol, &f);
        assert!(
            (v - (1.5 + grad.dot(&x))).abs() < 1e-12,
            "Shepard at {x}: {v}"
        );
    }
    // Plain interpolant: the lattice sum of V W differs from 1 by the quadrature error of
    // the lattice (well below 1 % for h = 1.2 dx); the plain value carries that factor.
    let ones = vec![1.0; xs.len()];
    let s = interpolate(&k, &centre, h, &xs, &vol, &ones);
    assert!((s - 1.0).abs() < 0.01, "sum V W = {s}");
    let v = interpolate(&k, &centre, h, &xs, &vol, &f);
    assert!((v - s * f[ic]).abs() < 1e-12);
    // Gradients: the corrected gradient is exact for linear fields at any arrangement
    // (jittered lattice, and at a corner where the neighbourhood is one-sided).
    let (xj, vj) = lattice(9, dx, 0.2, 7);
    let fj: Vec<f64> = xj.iter().map(|x| 1.5 + grad.dot(x)).collect();
    for i in [ic, 0] {
        let g = gradient_corrected(&k, i, h, &xj, &vj, &fj);
        assert!((g - grad).norm() < 1e-10, "corrected gradient at {i}: {g}");
    }
    // Plain gradient at the interior of the regular lattice: exact up to the lattice
    // moment M (a multiple of I by cubic symmetry), i.e. M^T grad f.
    let g = gradient(&k, ic, h, &xs, &vol, &f);
    let m = moment_matrix(&k, ic, h, &xs, &vol);
    assert!((g - m.transpose() * grad).norm() < 1e-10);
    assert!((m[(0, 0)] - 1.0).abs() < 0.05 && m[(0, 1)].abs() < 1e-12);
}
