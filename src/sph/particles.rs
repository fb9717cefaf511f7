//! Particle storage: one array per field (structure of arrays), reordered by cell at
//! neighbour-list rebuilds so that neighbours sit close in memory.

use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use super::integrate::OdeState;
use super::kernel::Dim;

/// The integrated state of the imaginary particles (IPs). All IPs carry the same mass m0,
/// which lives in the solver settings, not here.
///
/// The same type holds the time derivatives of a state: there `x` is the velocity, `v` the
/// acceleration, `rho` the density rate and `e` the strain rate (`id` is unused).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Particles {
    /// Positions, m.
    pub x: Vec<Vector3<f64>>,
    /// Velocities, m/s.
    pub v: Vec<Vector3<f64>>,
    /// Bulk density rho_b, kg/m^3 (in 2D plane strain the mass m0 is per unit depth, kg/m,
    /// and rho is still a volume density).
    pub rho: Vec<f64>,
    /// Eulerian Almansi strain E (dimensionless, symmetric).
    pub e: Vec<Matrix3<f64>>,
    /// Stable particle identifiers (survive sorting and removal).
    pub id: Vec<u64>,
    /// Next identifier [`Particles::push`] hands out.
    #[serde(default)]
    pub next_id: u64,
}

impl Particles {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Append one particle at state `x`, `v`, density `rho`, zero strain; the id is
    /// the next free one (a pouring source can add particles between steps through
    /// `Solver::particles_mut`).
    pub fn push(&mut self, x: Vector3<f64>, v: Vector3<f64>, rho: f64) {
        if self.next_id == 0 {
            // Built by hand without a counter: start after the largest id (once).
            self.next_id = self.id.iter().max().map_or(0, |m| m + 1);
        }
        let id = self.next_id;
        self.next_id += 1;
        self.x.push(x);
        self.v.push(v);
        self.rho.push(rho);
        self.e.push(Matrix3::zeros());
        self.id.push(id);
    }

    /// Fill the box [lo, hi) with a regular lattice of spacing `dx` (cell-centred, so the
    /// first layer sits dx/2 inside each face), all at rest with density `rho`. In
    /// [`Dim::Two`] the lattice lies in the x-z plane at y = 0; in [`Dim::One`] along x.
    pub fn lattice(lo: Vector3<f64>, hi: Vector3<f64>, dx: f64, rho: f64, dim: Dim) -> Self {
        let mut p = Particles::new();
        let count = |a: usize| (((hi[a] - lo[a]) / dx) + 1e-9).floor().max(0.0) as usize;
        let (nx, ny, nz) = match dim {
            Dim::One => (count(0), 1, 1),
            Dim::Two => (count(0), 1, count(2)),
            Dim::Three => (count(0), count(1), count(2)),
        };
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let c = |a: usize, n: usize| lo[a] + (n as f64 + 0.5) * dx;
                    let x = match dim {
                        Dim::One => Vector3::new(c(0, i), 0.0, 0.0),
                        Dim::Two => Vector3::new(c(0, i), 0.0, c(2, k)),
                        Dim::Three => Vector3::new(c(0, i), c(1, j), c(2, k)),
                    };
                    p.x.push(x);
                    p.v.push(Vector3::zeros());
                    p.rho.push(rho);
                    p.e.push(Matrix3::zeros());
                    p.id.push(p.id.len() as u64);
                }
            }
        }
        p.next_id = p.id.len() as u64;
        p
    }

    /// Total mass for a per-particle mass `m0`.
    pub fn total_mass(&self, m0: f64) -> f64 {
        m0 * self.len() as f64
    }

    /// Total linear momentum for a per-particle mass `m0`.
    pub fn momentum(&self, m0: f64) -> Vector3<f64> {
        self.v.iter().fold(Vector3::zeros(), |a, v| a + v) * m0
    }

    /// Total angular momentum about the origin.
    pub fn angular_momentum(&self, m0: f64) -> Vector3<f64> {
        self.x
            .iter()
            .zip(&self.v)
            .fold(Vector3::zeros(), |a, (x, v)| a + x.cross(v))
            * m0
    }

    /// Total kinetic energy.
    pub fn kinetic_energy(&self, m0: f64) -> f64 {
        0.5 * m0 * self.v.iter().map(|v| v.norm_squared()).sum::<f64>()
    }

    /// Check that every field has the same length.
    pub fn consistent(&self) -> bool {
        let n = self.x.len();
        self.v.len() == n && self.rho.len() == n && self.e.len() == n && self.id.len() == n
    }
}

fn permute_vec<T: Copy + Send + Sync>(v: &mut Vec<T>, perm: &[usize]) {
    if v.is_empty() {
        return;
    }
    let new: Vec<T> = perm.par_iter().map(|&k| v[k]).collect();
    *v = new;
}

/// base + sum c f(term), summed in the order of `terms`.
#[inline(always)]
fn lincomb<T: Copy + std::ops::AddAssign + std::ops::Mul<f64, Output = T>>(
    base: T,
    terms: &[(f64, &Particles)],
    f: impl Fn(&Particles) -> T,
) -> T {
    let mut s = base;
    for (c, t) in terms {
        s += f(t) * *c;
    }
    s
}

impl OdeState for Particles {
    fn set_lincomb(&mut self, base: &Self, terms: &[(f64, &Self)]) {
        let n = base.len();
        self.x.resize(n, Vector3::zeros());
        self.v.resize(n, Vector3::zeros());
        self.rho.resize(n, 0.0);
        self.e.resize(n, Matrix3::zeros());
        if self.id.len() != base.id.len() || self.id != base.id {
            self.id.clone_from(&base.id);
        }
        // One parallel pass over all four fields (fewer parallel regions per step; the
        // same operations per element).
        (
            &mut self.x[..],
            &mut self.v[..],
            &mut self.rho[..],
            &mut self.e[..],
        )
            .into_par_iter()
            .enumerate()
            .for_each(|(i, (x, v, rho, e))| {
                *x = lincomb(base.x[i], terms, |f| f.x[i]);
                *v = lincomb(base.v[i], terms, |f| f.v[i]);
                *rho = lincomb(base.rho[i], terms, |f| f.rho[i]);
                *e = lincomb(base.e[i], terms, |f| f.e[i]);
            });
    }

    fn add_position_kick(&mut self, f: &Self, c: f64) {
        self.x
            .par_iter_mut()
            .zip(f.v.par_iter())
            .for_each(|(x, a)| *x += a * c);
    }

    fn set_position_rate_from(&mut self, y: &Self) {
        self.x.clone_from(&y.v);
    }

    fn copy_from(&mut self, o: &Self) {
        self.x.clone_from(&o.x);
        self.v.clone_from(&o.v);
        self.rho.clone_from(&o.rho);
        self.e.clone_from(&o.e);
        self.id.clone_from(&o.id);
    }

    fn permute(&mut self, perm: &[usize]) {
        permute_vec(&mut self.x, perm);
        permute_vec(&mut self.v, perm);
        permute_vec(&mut self.rho, perm);
        permute_vec(&mut self.e, perm);
        permute_vec(&mut self.id, perm);
    }
}
