//! Kinematics of a homogeneously deformed periodic cell (PHYSICS.md section 4). Pure.
//!
//! The cell matrix H has the cell vectors as columns, in LAMMPS's restricted triclinic form
//! a = (lx, 0, 0), b = (xy, ly, 0), c = (xz, yz, lz). With a reference cell H0:
//! F = H H0^-1, Eulerian Almansi strain E = (I - F^-T F^-1)/2, velocity gradient
//! l = dH/dt H^-1 and rate of deformation D = (l + l^T)/2.

use nalgebra::Matrix3;

/// Periodic cell: edge lengths and tilt factors, m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Cell {
    /// Length along x.
    pub lx: f64,
    /// Length along y.
    pub ly: f64,
    /// Length along z.
    pub lz: f64,
    /// Tilt of b along x.
    pub xy: f64,
    /// Tilt of c along x.
    pub xz: f64,
    /// Tilt of c along y.
    pub yz: f64,
}

impl Cell {
    /// Cell matrix H, cell vectors as columns.
    pub fn h(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.lx, self.xy, self.xz, //
            0.0, self.ly, self.yz, //
            0.0, 0.0, self.lz,
        )
    }

    /// Volume lx ly lz.
    pub fn volume(&self) -> f64 {
        self.lx * self.ly * self.lz
    }
}

/// F = H H0^-1; None when H0 is singular.
pub fn deformation_gradient(h: &Matrix3<f64>, h0: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    h0.try_inverse().map(|inv| h * inv)
}

/// Eulerian Almansi strain E = (I - F^-T F^-1)/2; None when F is singular.
pub fn almansi(f: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let finv = f.try_inverse()?;
    let b_inv = finv.transpose() * finv;
    let e = (Matrix3::identity() - b_inv) * 0.5;
    // Symmetric by construction; remove round-off asymmetry.
    Some((e + e.transpose()) * 0.5)
}

/// Velocity gradient l = dH/dt H^-1 from a finite-difference cell rate `h_dot`.
pub fn velocity_gradient(h_dot: &Matrix3<f64>, h: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    h.try_inverse().map(|inv| h_dot * inv)
}

/// dH/dt at state k of a sequence (times strictly increasing): central difference inside,
/// one-sided at the ends (second order inside, first order at the ends). None when fewer than
/// two states.
pub fn cell_rate(times: &[f64], hs: &[Matrix3<f64>], k: usize) -> Option<Matrix3<f64>> {
    let n = hs.len();
    if n < 2 || k >= n {
        return None;
    }
    let (a, b) = if k == 0 {
        (0, 1)
    } else if k == n - 1 {
        (n - 2, n - 1)
    } else {
        (k - 1, k + 1)
    };
    let dt = times[b] - times[a];
    if dt <= 0.0 {
        return None;
    }
    if k == 0 || k == n - 1 || a + 2 != b {
        return Some((hs[b] - hs[a]) / dt);
    }
    // Non-uniform central difference (exact for quadratic H(t)).
    let h1 = times[k] - times[a];
    let h2 = times[b] - times[k];
    if h1 <= 0.0 || h2 <= 0.0 {
        return Some((hs[b] - hs[a]) / dt);
    }
    Some((hs[b] - hs[k]) * (h1 / (h2 * (h1 + h2))) + (hs[k] - hs[a]) * (h2 / (h1 * (h1 + h2))))
}

/// Rate of deformation D = (l + l^T)/2.
pub fn rate_of_deformation(l: &Matrix3<f64>) -> Matrix3<f64> {
    (l + l.transpose()) * 0.5
}

/// Frobenius norm sqrt(A_ij A_ij) (the default |E| of PHYSICS.md section 4).
pub fn frobenius(a: &Matrix3<f64>) -> f64 {
    a.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// Shear rate magnitude sqrt(2 D'_ij D'_ij) of the deviatoric part D' (for the inertial
/// number).
pub fn shear_rate(d: &Matrix3<f64>) -> f64 {
    let dev = d - Matrix3::identity() * (d.trace() / 3.0);
    (2.0 * dev.iter().map(|v| v * v).sum::<f64>()).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounding_box_cell_volume_is_determinant() {
        let c = Cell {
            lx: 2.0,
            ly: 3.0,
            lz: 4.0,
            xy: 0.5,
            xz: -0.2,
            yz: 0.1,
        };
        assert!((c.h().determinant() - c.volume()).abs() < 1e-12);
    }
}
