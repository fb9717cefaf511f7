//! Kinematics of the periodic cell against analytic deformations (PHYSICS.md section 4).

use grainsph::dem::kinematics::{
    almansi, cell_rate, deformation_gradient, rate_of_deformation, velocity_gradient, Cell,
};
use nalgebra::{Matrix3, Rotation3, Vector3};

fn close(a: &Matrix3<f64>, b: &Matrix3<f64>, tol: f64) -> bool {
    (a - b).abs().max() <= tol
}

fn cell0() -> Cell {
    Cell {
        lx: 1.2e-3,
        ly: 1.1e-3,
        lz: 1.3e-3,
        xy: 0.0,
        xz: 0.0,
        yz: 0.0,
    }
}

#[test]
fn uniaxial_compression_almansi_is_analytic() {
    // Stretch lambda along z: F = diag(1, 1, lambda), E_zz = (1 - lambda^-2)/2 (negative in
    // compression), others zero.
    let h0 = cell0().h();
    for lambda in [0.99, 0.9, 0.7] {
        let mut c = cell0();
        c.lz *= lambda;
        let f = deformation_gradient(&c.h(), &h0).unwrap();
        assert!(close(
            &f,
            &Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, lambda)),
            1e-15
        ));
        let e = almansi(&f).unwrap();
        let want = Matrix3::from_diagonal(&Vector3::new(0.0, 0.0, 0.5 * (1.0 - lambda.powi(-2))));
        assert!(close(&e, &want, 1e-14), "{e}");
        assert!(e[(2, 2)] < 0.0);
    }
}

#[test]
fn isotropic_compression_almansi_is_analytic() {
    let h0 = cell0().h();
    let lambda: f64 = 0.8;
    let c = Cell {
        lx: 1.2e-3 * lambda,
        ly: 1.1e-3 * lambda,
        lz: 1.3e-3 * lambda,
        ..cell0()
    };
    let e = almansi(&deformation_gradient(&c.h(), &h0).unwrap()).unwrap();
    let want = Matrix3::identity() * (0.5 * (1.0 - lambda.powi(-2)));
    assert!(close(&e, &want, 1e-14), "{e}");
}

#[test]
fn simple_shear_almansi_is_analytic() {
    // Tilting b by xy = gamma * ly is simple shear F = I + gamma e_x e_y^T;
    // E = (I - F^-T F^-1)/2 = [[0, g/2, 0], [g/2, -g^2/2, 0], [0, 0, 0]].
    let h0 = cell0().h();
    for gamma in [0.01, 0.3, 1.0] {
        let c = Cell {
            xy: gamma * cell0().ly,
            ..cell0()
        };
        let f = deformation_gradient(&c.h(), &h0).unwrap();
        let mut want_f = Matrix3::identity();
        want_f[(0, 1)] = gamma;
        assert!(close(&f, &want_f, 1e-14));
        let e = almansi(&f).unwrap();
        let want = Matrix3::new(
            0.0,
            gamma / 2.0,
            0.0, //
            gamma / 2.0,
            -gamma * gamma / 2.0,
            0.0, //
            0.0,
            0.0,
            0.0,
        );
        assert!(close(&e, &want, 1e-14), "{e}");
    }
}

#[test]
fn rigid_rotation_gives_zero_strain() {
    // H = R H0 (cell vectors rotated, not in LAMMPS's restricted form, which is fine for F):
    // F = R, F^-T F^-1 = I, so E = 0 to round-off, while F itself is far from I.
    let h0 = Cell {
        xy: 2e-4,
        xz: -1e-4,
        yz: 3e-4,
        ..cell0()
    }
    .h();
    for (axis, angle) in [
        (Vector3::z_axis(), 0.3),
        (Vector3::x_axis(), 1.2),
        (
            nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, -0.5)),
            2.5,
        ),
    ] {
        let r = Rotation3::from_axis_angle(&axis, angle).into_inner();
        let f = deformation_gradient(&(r * h0), &h0).unwrap();
        assert!(close(&f, &r, 1e-12));
        assert!((f - Matrix3::identity()).abs().max() > 0.1);
        let e = almansi(&f).unwrap();
        assert!(e.abs().max() < 1e-13, "{e}");
    }
}

#[test]
fn velocity_gradient_of_constant_rate_simple_shear_is_exact() {
    // xy(t) = gamma_dot * ly * t is linear in time, so finite differences are exact:
    // l = dH/dt H^-1 = gamma_dot e_x e_y^T, D = gamma_dot/2 (e_x e_y^T + e_y e_x^T).
    let gd = 50.0;
    let times: Vec<f64> = (0..5).map(|k| k as f64 * 1e-4).collect();
    let hs: Vec<Matrix3<f64>> = times
        .iter()
        .map(|t| {
            Cell {
                xy: gd * cell0().ly * t,
                ..cell0()
            }
            .h()
        })
        .collect();
    for k in 0..hs.len() {
        let l = velocity_gradient(&cell_rate(&times, &hs, k).unwrap(), &hs[k]).unwrap();
        let mut want = Matrix3::zeros();
        want[(0, 1)] = gd;
        assert!(close(&l, &want, 1e-9 * gd), "{l}");
        let d = rate_of_deformation(&l);
        assert!(
            (d[(0, 1)] - gd / 2.0).abs() < 1e-9 * gd && (d[(1, 0)] - gd / 2.0).abs() < 1e-9 * gd
        );
    }
}

#[test]
fn velocity_gradient_of_exponential_compression_converges_second_order() {
    // fix deform trate r: L(t) = L0 exp(r t), l = diag(r). The central difference has error
    // (r dt)^2 / 6 relative; halving dt must cut it by 4 (second order).
    let r = -20.0;
    let err = |dt: f64| {
        let times: Vec<f64> = (0..3).map(|k| k as f64 * dt).collect();
        let hs: Vec<Matrix3<f64>> = times
            .iter()
            .map(|t| {
                Cell {
                    lz: cell0().lz * (r * t).exp(),
                    ..cell0()
                }
                .h()
            })
            .collect();
        let l = velocity_gradient(&cell_rate(&times, &hs, 1).unwrap(), &hs[1]).unwrap();
        (l[(2, 2)] - r).abs() / r.abs()
    };
    let (e1, e2) = (err(1e-3), err(5e-4));
    assert!(
        (e1 / ((r * 1e-3f64).powi(2) / 6.0) - 1.0).abs() < 0.05,
        "e1 {e1}"
    );
    assert!((e1 / e2 - 4.0).abs() < 0.05, "ratio {}", e1 / e2);
}
