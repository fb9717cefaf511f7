//! Tension treatment of a granular stress (pure): a cohesionless packing carries no tensile
//! principal stress. The solver's tension cutoff and the laws' returns use these helpers.

use nalgebra::Matrix3;

/// Is the symmetric stress positive semi-definite (no tensile principal value, compression
/// positive)? Sylvester's criterion on all principal minors: cheap, so the eigen-decomposition
/// runs only for the few particles that need clipping.
#[inline]
pub fn compressive(s: &Matrix3<f64>) -> bool {
    let (a, b, c) = (s[(0, 0)], s[(1, 1)], s[(2, 2)]);
    let (x, y, z) = (s[(0, 1)], s[(1, 2)], s[(0, 2)]);
    a >= 0.0
        && b >= 0.0
        && c >= 0.0
        && a * b - x * x >= 0.0
        && b * c - y * y >= 0.0
        && a * c - z * z >= 0.0
        && s.determinant() >= 0.0
}

/// Clip the tensile principal stresses of a symmetric stress to zero, keeping its principal
/// directions.
pub fn clip_tension(s: &Matrix3<f64>) -> Matrix3<f64> {
    let (l, v) = sym_eigen3(s);
    let l = l.map(|x| x.max(0.0));
    let mut out = Matrix3::zeros();
    for a in 0..3 {
        for b in a..3 {
            let x = (0..3).fold(0.0, |acc, k| acc + v[(a, k)] * l[k] * v[(b, k)]);
            out[(a, b)] = x;
            out[(b, a)] = x;
        }
    }
    out
}

/// Eigenvalues and eigenvectors (columns) of the symmetric part of a 3x3 matrix by cyclic
/// Jacobi rotations: each rotation zeroes one off-diagonal entry and the off-diagonal norm
/// falls quadratically, so 2-4 sweeps reach round-off (and stop there). Accurate for
/// repeated eigenvalues too. Measured on the hopper path only about 20 % cheaper than
/// nalgebra's general decomposition (the rotations are a chain of square roots and
/// divisions); the tension cutoff runs it for nearly every particle of a settling bed.
pub fn sym_eigen3(s: &Matrix3<f64>) -> ([f64; 3], Matrix3<f64>) {
    let mut a = [[0.0f64; 3]; 3];
    for (i, row) in a.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = 0.5 * (s[(i, j)] + s[(j, i)]);
        }
    }
    let mut v = Matrix3::<f64>::identity();
    let norm2: f64 = a.iter().flatten().map(|x| x * x).sum();
    for _sweep in 0..32 {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        // Stop at round-off of the matrix norm (also for the zero matrix and NaN input).
        if off.is_nan() || off <= 1e-34 * norm2 {
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            let apq = a[p][q];
            if apq == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
            // Smaller root of t^2 + 2 theta t - 1 = 0 (rotation angle below pi/4).
            let t = if theta.abs() > 1e150 {
                0.5 / theta
            } else {
                theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
            };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let sn = t * c;
            let r = 3 - p - q; // the third index
            let (arp, arq) = (a[r][p], a[r][q]);
            a[p][p] -= t * apq;
            a[q][q] += t * apq;
            a[p][q] = 0.0;
            a[q][p] = 0.0;
            let nrp = c * arp - sn * arq;
            let nrq = sn * arp + c * arq;
            a[r][p] = nrp;
            a[p][r] = nrp;
            a[r][q] = nrq;
            a[q][r] = nrq;
            for k in 0..3 {
                let (vp, vq) = (v[(k, p)], v[(k, q)]);
                v[(k, p)] = c * vp - sn * vq;
                v[(k, q)] = sn * vp + c * vq;
            }
        }
    }
    ([a[0][0], a[1][1], a[2][2]], v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Vector3};

    /// The Jacobi decomposition reconstructs the matrix, has orthonormal eigenvectors and
    /// the right eigenvalues, also for a repeated eigenvalue and a diagonal input (round-off
    /// tolerances: 1e-13 relative to the largest eigenvalue).
    #[test]
    fn jacobi_eigen_decomposition_is_exact_to_round_off() {
        let r = Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
        for l in [
            [5e3, -2e3, 1e2],
            [-1.0, 2.0, 2.0],
            [3.0, 3.0, 3.0],
            [0.0, 0.0, 0.0],
        ] {
            for rot in [r, Matrix3::identity()] {
                let m = rot * Matrix3::from_diagonal(&Vector3::from(l)) * rot.transpose();
                let (e, v) = sym_eigen3(&m);
                let scale = l.iter().fold(1e-300f64, |a, x| a.max(x.abs()));
                let back = v * Matrix3::from_diagonal(&Vector3::from(e)) * v.transpose();
                assert!((back - m).norm() < 1e-13 * scale, "{back} vs {m}");
                assert!((v.transpose() * v - Matrix3::identity()).norm() < 1e-13);
                let (mut got, mut want) = (e, l);
                got.sort_by(f64::total_cmp);
                want.sort_by(f64::total_cmp);
                for k in 0..3 {
                    assert!(
                        (got[k] - want[k]).abs() < 1e-13 * scale,
                        "{got:?} vs {want:?}"
                    );
                }
            }
        }
    }
}
