//! Stress of a periodic granular cell, all returned as Cauchy stress in Pa, compression
//! positive (the law's convention). Pure.
//!
//! Sign conventions of the engines (both tested against each other in `tests/dem_stress.rs`):
//! - `compute pressure` (LAMMPS and LIGGGHTS): P_ab = (sum m v_a v_b + sum_pairs r_a f_b)/V,
//!   compression positive already; vector order xx yy zz xy xz yz. The off-diagonals are the
//!   raw upper-triangle pair sums sum l_x f_y (not symmetrised; tangential forces make
//!   sum l_y f_x differ slightly): [`from_pressure_vector`] mirrors them.
//! - `compute stress/atom`: per-atom stress times volume (Pa m^3), tension positive, order
//!   xx yy zz xy xz yz: S = -(sum over atoms)/V ([`from_stress_atom_sum`]).
//! - Love-Weber from contacts: S_ab = (1/V) sum_c l_a f_b with l = x1 - x2 (minimum image) and f
//!   the force on atom 1 from atom 2; a repulsive contact has l.f > 0, so this is compression
//!   positive ([`love_weber`]).

use nalgebra::{Matrix3, Vector3};

/// Symmetric part (A + A^T)/2.
pub fn symmetrise(a: &Matrix3<f64>) -> Matrix3<f64> {
    (a + a.transpose()) * 0.5
}

/// Tensor from LAMMPS vector order xx yy zz xy xz yz (symmetric).
pub fn from_lammps6(v: [f64; 6]) -> Matrix3<f64> {
    Matrix3::new(v[0], v[3], v[4], v[3], v[1], v[5], v[4], v[5], v[2])
}

/// Stress from a `compute pressure` vector (already compression positive).
pub fn from_pressure_vector(p: [f64; 6]) -> Matrix3<f64> {
    from_lammps6(p)
}

/// Stress from the sum over atoms of `compute stress/atom` (Pa m^3, tension positive) and the
/// cell volume.
pub fn from_stress_atom_sum(sum: [f64; 6], volume: f64) -> Matrix3<f64> {
    -from_lammps6(sum) / volume
}

/// Minimum-image vector: fractional coordinates s = H^-1 d wrapped to [-1/2, 1/2).
pub fn min_image(d: &Vector3<f64>, h: &Matrix3<f64>, h_inv: &Matrix3<f64>) -> Vector3<f64> {
    let mut s = h_inv * d;
    for k in 0..3 {
        s[k] -= s[k].round();
    }
    h * s
}

/// Love-Weber contact stress (1/V) sum_c l f^T, not symmetrised (its antisymmetric part is
/// the net contact couple of tangential forces); `contacts` yields (branch l from atom 2 to
/// atom 1, force on atom 1).
pub fn love_weber_full<I>(contacts: I, volume: f64) -> Matrix3<f64>
where
    I: IntoIterator<Item = (Vector3<f64>, Vector3<f64>)>,
{
    let mut s = Matrix3::zeros();
    for (l, f) in contacts {
        s += l * f.transpose();
    }
    s / volume
}

/// Symmetrised Love-Weber stress (the Cauchy stress used in samples).
pub fn love_weber<I>(contacts: I, volume: f64) -> Matrix3<f64>
where
    I: IntoIterator<Item = (Vector3<f64>, Vector3<f64>)>,
{
    symmetrise(&love_weber_full(contacts, volume))
}

/// The engines' view of a tensor: LAMMPS pressure and stress/atom report only the upper
/// triangle xy xz yz of the unsymmetrised pair sum; this mirrors it into a symmetric tensor,
/// for comparing a full Love-Weber tensor with them.
pub fn upper_as_symmetric(m: &Matrix3<f64>) -> Matrix3<f64> {
    from_lammps6([
        m[(0, 0)],
        m[(1, 1)],
        m[(2, 2)],
        m[(0, 1)],
        m[(0, 2)],
        m[(1, 2)],
    ])
}

/// Mass moments of an atom frame from which the kinetic stress relative to any homogeneous
/// (affine) velocity field u = l x + u0 follows exactly: positions taken relative to a
/// frame-chosen origin `x0` to keep the sums well conditioned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KineticMoments {
    /// Origin used for the positions.
    pub x0: Vector3<f64>,
    /// Total mass M.
    pub m: f64,
    /// sum m x.
    pub mx: Vector3<f64>,
    /// sum m v.
    pub mv: Vector3<f64>,
    /// sum m x x^T.
    pub mxx: Matrix3<f64>,
    /// sum m x v^T.
    pub mxv: Matrix3<f64>,
    /// sum m v v^T.
    pub mvv: Matrix3<f64>,
}

impl KineticMoments {
    /// Empty moments about origin `x0`.
    pub fn new(x0: Vector3<f64>) -> Self {
        KineticMoments {
            x0,
            m: 0.0,
            mx: Vector3::zeros(),
            mv: Vector3::zeros(),
            mxx: Matrix3::zeros(),
            mxv: Matrix3::zeros(),
            mvv: Matrix3::zeros(),
        }
    }

    /// Add one atom.
    pub fn add(&mut self, m: f64, x: &Vector3<f64>, v: &Vector3<f64>) {
        let x = x - self.x0;
        self.m += m;
        self.mx += x * m;
        self.mv += v * m;
        self.mxx += x * x.transpose() * m;
        self.mxv += x * v.transpose() * m;
        self.mvv += v * v.transpose() * m;
    }

    /// Kinetic stress (1/V) sum m w w^T, compression positive, of the velocity fluctuation
    /// w = v - l x - <v - l x> (mass-weighted mean removed, so the origin of the affine field
    /// does not matter).
    pub fn stress(&self, l: &Matrix3<f64>, volume: f64) -> Matrix3<f64> {
        if self.m <= 0.0 {
            return Matrix3::zeros();
        }
        // sum m (v - l x)(v - l x)^T expanded in the moments.
        let s = self.mvv - l * self.mxv - self.mxv.transpose() * l.transpose()
            + l * self.mxx * l.transpose();
        let wbar = (self.mv - l * self.mx) / self.m;
        let s = s - wbar * wbar.transpose() * self.m;
        symmetrise(&s) / volume
    }
}

/// Kinetic stress computed directly from atoms (reference for the moment form).
pub fn kinetic_direct(
    atoms: &[(f64, Vector3<f64>, Vector3<f64>)],
    l: &Matrix3<f64>,
    volume: f64,
) -> Matrix3<f64> {
    let m: f64 = atoms.iter().map(|a| a.0).sum();
    let wbar: Vector3<f64> = atoms
        .iter()
        .map(|(mi, x, v)| (v - l * x) * *mi)
        .sum::<Vector3<f64>>()
        / m;
    let mut s = Matrix3::zeros();
    for (mi, x, v) in atoms {
        let w = v - l * x - wbar;
        s += w * w.transpose() * *mi;
    }
    s / volume
}

/// Mean pressure tr(S)/3.
pub fn pressure(s: &Matrix3<f64>) -> f64 {
    s.trace() / 3.0
}

/// Largest absolute component difference max_ij |a_ij - b_ij|.
pub fn max_abs_diff(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    (a - b).iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinetic_moments_match_direct_sum() {
        // Affine field plus fluctuation: both forms are the same algebra, so they agree to
        // round-off relative to the fluctuation energy.
        let l = Matrix3::new(0.0, 3.0, 0.0, 0.0, -1.0, 0.0, 0.5, 0.0, 1.0);
        let mut atoms = Vec::new();
        for i in 0..50 {
            let t = i as f64;
            let x = Vector3::new((t * 0.37).sin(), (t * 0.71).cos(), (t * 0.13).sin()) * 1e-3;
            let w = Vector3::new((t * 1.3).cos(), (t * 2.1).sin(), (t * 0.9).cos()) * 1e-4;
            atoms.push((
                1e-8 * (1.0 + 0.1 * t),
                x,
                l * x + w + Vector3::new(0.01, 0.0, 0.0),
            ));
        }
        let mut km = KineticMoments::new(Vector3::new(5e-4, 5e-4, 5e-4));
        for (m, x, v) in &atoms {
            km.add(*m, x, v);
        }
        let a = km.stress(&l, 1e-9);
        let b = kinetic_direct(&atoms, &l, 1e-9);
        assert!(max_abs_diff(&a, &b) < 1e-9 * b.abs().max(), "{a} {b}");
    }
}
