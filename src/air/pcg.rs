//! Preconditioned conjugate gradients for a symmetric positive (semi-)definite operator
//! given matrix-free. The preconditioner is the operator's own (`SpdOperator::precondition`;
//! default Jacobi; the gas pressure uses modified incomplete Cholesky, MIC(0)).

// Grid code indexes several arrays by the same axis or cell index: range loops read best.
#![allow(clippy::needless_range_loop)]

/// A symmetric positive (semi-)definite linear operator.
pub trait SpdOperator {
    /// Number of unknowns.
    fn len(&self) -> usize;
    /// Whether there are no unknowns.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// y = A x.
    fn apply(&self, x: &[f64], y: &mut [f64]);
    /// The diagonal of A (for the Jacobi preconditioner), positive.
    fn diagonal(&self, d: &mut [f64]);
    /// z = M^-1 r for a symmetric positive definite preconditioner M; `dinv` is the inverse
    /// diagonal. Default: Jacobi, z = dinv r.
    fn precondition(&self, r: &[f64], dinv: &[f64], z: &mut [f64]) {
        for ((z, r), d) in z.iter_mut().zip(r).zip(dinv) {
            *z = r * d;
        }
    }
    /// Whether A is singular with the constant vector as its null space (a closed box:
    /// pure Neumann). Then the right-hand side is projected onto the range and the
    /// solution fixed to zero mean.
    fn singular(&self) -> bool;
}

/// What a solve did.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct SolveReport {
    /// Iterations taken.
    pub iterations: usize,
    /// Final residual |b - A x| / |b| (0 when b = 0).
    pub relative_residual: f64,
    /// Whether the tolerance was reached.
    pub converged: bool,
}

/// Dot product with four independent partial sums in a fixed order (vectorisable, and the
/// same result on every run and thread count).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

fn remove_mean(v: &mut [f64]) {
    let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
    v.iter_mut().for_each(|x| *x -= m);
}

/// Scratch vectors of a solve, kept between solves to avoid allocating them each time.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    b: Vec<f64>,
    dinv: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
}

/// Solve A x = b to |b - A x| <= tol |b|, starting from the `x` given (warm start), in at
/// most `max_iter` iterations.
pub fn solve<A: SpdOperator>(
    a: &A,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iter: usize,
) -> SolveReport {
    solve_with(a, b, x, tol, max_iter, &mut Workspace::default())
}

/// [`solve`] with caller-kept scratch vectors.
pub fn solve_with<A: SpdOperator>(
    a: &A,
    b_in: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iter: usize,
    ws: &mut Workspace,
) -> SolveReport {
    let n = a.len();
    for v in [
        &mut ws.b,
        &mut ws.dinv,
        &mut ws.r,
        &mut ws.z,
        &mut ws.p,
        &mut ws.q,
    ] {
        v.resize(n, 0.0);
    }
    let Workspace {
        b,
        dinv,
        r,
        z,
        p,
        q,
    } = ws;
    b.copy_from_slice(b_in);
    let singular = a.singular();
    if singular {
        remove_mean(b);
    }
    let bnorm = dot(b, b).sqrt();
    if bnorm == 0.0 {
        x.iter_mut().for_each(|v| *v = 0.0);
        return SolveReport {
            iterations: 0,
            relative_residual: 0.0,
            converged: true,
        };
    }
    a.diagonal(dinv);
    dinv.iter_mut()
        .for_each(|d| *d = if *d > 0.0 { 1.0 / *d } else { 1.0 });
    a.apply(x, r);
    for i in 0..n {
        r[i] = b[i] - r[i];
    }
    let mut rel = dot(r, r).sqrt() / bnorm;
    if rel <= tol {
        if singular {
            remove_mean(x);
        }
        return SolveReport {
            iterations: 0,
            relative_residual: rel,
            converged: true,
        };
    }
    a.precondition(r, dinv, z);
    if singular {
        remove_mean(z);
    }
    p.copy_from_slice(z);
    let mut rz = dot(r, z);
    let mut it = 0;
    while rel > tol && it < max_iter {
        a.apply(p, q);
        let pq = dot(p, q);
        if pq <= 0.0 {
            break;
        }
        let alpha = rz / pq;
        for i in 0..n {
            x[i] += alpha * p[i];
        }
        for i in 0..n {
            r[i] -= alpha * q[i];
        }
        it += 1;
        rel = dot(r, r).sqrt() / bnorm;
        if rel <= tol {
            break;
        }
        a.precondition(r, dinv, z);
        if singular {
            remove_mean(z);
        }
        let rz_new = dot(r, z);
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
    }
    if singular {
        remove_mean(x);
    }
    SolveReport {
        iterations: it,
        relative_residual: rel,
        converged: rel <= tol,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1D Dirichlet Laplacian tridiag(-1, 2, -1) with a variable diagonal shift.
    struct Lap(usize);
    impl SpdOperator for Lap {
        fn len(&self) -> usize {
            self.0
        }
        fn apply(&self, x: &[f64], y: &mut [f64]) {
            let n = self.0;
            for i in 0..n {
                let l = if i > 0 { x[i - 1] } else { 0.0 };
                let r = if i + 1 < n { x[i + 1] } else { 0.0 };
                y[i] = (2.0 + i as f64 * 0.01) * x[i] - l - r;
            }
        }
        fn diagonal(&self, d: &mut [f64]) {
            for (i, v) in d.iter_mut().enumerate() {
                *v = 2.0 + i as f64 * 0.01;
            }
        }
        fn singular(&self) -> bool {
            false
        }
    }

    /// CG solves an SPD system to the requested tolerance (the residual is recomputed
    /// independently from the returned x).
    #[test]
    fn solves_spd_system_to_tolerance() {
        let a = Lap(200);
        let b: Vec<f64> = (0..200).map(|i| ((i * 7) % 13) as f64 - 6.0).collect();
        let mut x = vec![0.0; 200];
        let rep = solve(&a, &b, &mut x, 1e-10, 1000);
        assert!(rep.converged);
        let mut ax = vec![0.0; 200];
        a.apply(&x, &mut ax);
        let res: f64 = ax
            .iter()
            .zip(&b)
            .map(|(p, q)| (p - q).powi(2))
            .sum::<f64>()
            .sqrt();
        let bn: f64 = b.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(res <= 1.0001e-10 * bn, "{res}");
        // Exact arithmetic would finish in n = 200 iterations.
        assert!(rep.iterations <= 200);
    }
}
