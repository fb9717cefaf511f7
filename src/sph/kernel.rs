//! Cubic-spline kernel (PHYSICS.md section 2, Eq. 3) and the interpolants built on it.
//!
//! With q = r/h and support 2h:
//! `W(r, h) = sigma_d / h^d * { 1 - 1.5 q^2 + 0.75 q^3 (q <= 1); 0.25 (2 - q)^3 (1 < q <= 2); 0 }`
//! with sigma_1 = 2/3, sigma_2 = 10/(7 pi), sigma_3 = 1/pi, so that the integral of W over
//! d-dimensional space is 1 (Eq. 9). Pure functions, no allocation.

use nalgebra::{Matrix3, Vector3};

/// Spatial dimension of an SPH problem. `Two` is plane strain in the x-z plane (y = 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Dim {
    /// One dimension (along x); used for kernel checks.
    One,
    /// Plane strain in the x-z plane; all particles have y = 0.
    Two,
    /// Full 3D (also used for thin slabs, with walls or a periodic axis in y).
    Three,
}

impl Dim {
    /// Number of spatial dimensions.
    pub fn n(self) -> usize {
        match self {
            Dim::One => 1,
            Dim::Two => 2,
            Dim::Three => 3,
        }
    }
}

/// The cubic spline of Eq. 3 in a given dimension.
#[derive(Debug, Clone, Copy)]
pub struct CubicSpline {
    dim: Dim,
    sigma: f64,
}

impl CubicSpline {
    /// Kernel for `dim` with the normalisation that makes its integral one.
    pub fn new(dim: Dim) -> Self {
        let sigma = match dim {
            Dim::One => 2.0 / 3.0,
            Dim::Two => 10.0 / (7.0 * std::f64::consts::PI),
            Dim::Three => 1.0 / std::f64::consts::PI,
        };
        CubicSpline { dim, sigma }
    }

    /// The dimension this kernel is normalised for.
    pub fn dim(&self) -> Dim {
        self.dim
    }

    #[inline(always)]
    fn norm(&self, h: f64) -> f64 {
        match self.dim {
            Dim::One => self.sigma / h,
            Dim::Two => self.sigma / (h * h),
            Dim::Three => self.sigma / (h * h * h),
        }
    }

    /// Kernel value W(r, h), 1/m^d.
    #[inline(always)]
    pub fn w(&self, r: f64, h: f64) -> f64 {
        let q = r / h;
        let f = if q <= 1.0 {
            1.0 - 1.5 * q * q + 0.75 * q * q * q
        } else if q <= 2.0 {
            let t = 2.0 - q;
            0.25 * t * t * t
        } else {
            0.0
        };
        self.norm(h) * f
    }

    /// dW/dr divided by r (so that grad_i W = r_ij * this), 1/m^(d+2). Finite at r = 0.
    #[inline(always)]
    pub fn dw_over_r(&self, r: f64, h: f64) -> f64 {
        let q = r / h;
        // dW/dq / q, written so that q -> 0 stays finite: -3 + 2.25 q.
        let g = if q <= 1.0 {
            -3.0 + 2.25 * q
        } else if q < 2.0 {
            let t = 2.0 - q;
            -0.75 * t * t / q
        } else {
            0.0
        };
        self.norm(h) * g / (h * h)
    }

    /// Gradient of W(|r|, h) with respect to the first point, for r = x_i - x_j.
    #[inline(always)]
    pub fn grad(&self, r: &Vector3<f64>, h: f64) -> Vector3<f64> {
        r * self.dw_over_r(r.norm(), h)
    }
}

/// Plain SPH interpolant (Eq. 5) of a scalar field at `x`: sum_j V_j f_j W(|x - x_j|, h).
pub fn interpolate(
    k: &CubicSpline,
    x: &Vector3<f64>,
    h: f64,
    xs: &[Vector3<f64>],
    vol: &[f64],
    f: &[f64],
) -> f64 {
    xs.iter()
        .zip(vol)
        .zip(f)
        .map(|((xj, vj), fj)| vj * fj * k.w((x - xj).norm(), h))
        .sum()
}

/// Shepard-normalised interpolant: sum_j V_j f_j W / sum_j V_j W. Exact for linear fields
/// wherever the neighbourhood is point-symmetric (the interior of a lattice).
pub fn interpolate_shepard(
    k: &CubicSpline,
    x: &Vector3<f64>,
    h: f64,
    xs: &[Vector3<f64>],
    vol: &[f64],
    f: &[f64],
) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for ((xj, vj), fj) in xs.iter().zip(vol).zip(f) {
        let w = vj * k.w((x - xj).norm(), h);
        num += w * fj;
        den += w;
    }
    if den > 0.0 {
        num / den
    } else {
        0.0
    }
}

/// Plain SPH gradient (Eq. 6, difference form): sum_j V_j (f_j - f_i) grad_i W_ij.
pub fn gradient(
    k: &CubicSpline,
    i: usize,
    h: f64,
    xs: &[Vector3<f64>],
    vol: &[f64],
    f: &[f64],
) -> Vector3<f64> {
    let mut g = Vector3::zeros();
    for (j, (xj, vj)) in xs.iter().zip(vol).enumerate() {
        if j != i {
            g += k.grad(&(xs[i] - xj), h) * (vj * (f[j] - f[i]));
        }
    }
    g
}

/// Moment matrix M_i = -sum_j V_j r_ij (x) grad_i W_ij (close to the identity in a full
/// neighbourhood). Dividing the plain gradient by it makes gradients of linear fields exact.
pub fn moment_matrix(
    k: &CubicSpline,
    i: usize,
    h: f64,
    xs: &[Vector3<f64>],
    vol: &[f64],
) -> Matrix3<f64> {
    let mut m = Matrix3::zeros();
    for (j, (xj, vj)) in xs.iter().zip(vol).enumerate() {
        if j != i {
            let r = xs[i] - xj;
            m -= r * k.grad(&r, h).transpose() * *vj;
        }
    }
    m
}

/// Invert a moment matrix, completing the unused axes of a lower-dimensional problem with
/// ones; `None` when it is too ill-conditioned to be trusted (too few neighbours).
pub fn invert_moment(m: &Matrix3<f64>, dim: Dim) -> Option<Matrix3<f64>> {
    let mut a = *m;
    match dim {
        Dim::One => {
            a = Matrix3::identity();
            a[(0, 0)] = m[(0, 0)];
        }
        Dim::Two => {
            for c in 0..3 {
                a[(1, c)] = 0.0;
                a[(c, 1)] = 0.0;
            }
            a[(1, 1)] = 1.0;
        }
        Dim::Three => {}
    }
    // M ~ I in a full neighbourhood and ~ I/2, I/4, I/8 at a face, edge or corner (still
    // well conditioned). Refuse only a nearly empty (mean diagonal < 0.02) or nearly
    // degenerate one (det / mean^d < 0.05: neighbours almost on a line or plane), where the
    // correction would amplify noise.
    let n = dim.n() as i32;
    let mean = (a.trace() - (3 - n) as f64) / n as f64;
    // (written so that NaN also refuses)
    if mean.partial_cmp(&0.02) != Some(std::cmp::Ordering::Greater)
        || a.determinant() < 0.05 * mean.powi(n)
    {
        return None;
    }
    a.try_inverse()
}

/// Corrected gradient: the plain gradient times M_i^-1 (exact for linear fields).
pub fn gradient_corrected(
    k: &CubicSpline,
    i: usize,
    h: f64,
    xs: &[Vector3<f64>],
    vol: &[f64],
    f: &[f64],
) -> Vector3<f64> {
    let g = gradient(k, i, h, xs, vol, f);
    match invert_moment(&moment_matrix(k, i, h, xs, vol), k.dim()) {
        // grad f = M^-T g for the row convention g_b = sum V df d_bW and M_ab = -sum r_a d_bW.
        Some(minv) => minv.transpose() * g,
        None => g,
    }
}
