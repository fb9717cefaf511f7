//! Initial and injected material: lattice fills and seeded pours (pure: no I/O).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A regular lattice of IP positions filling a box.
#[derive(Debug, Clone, PartialEq)]
pub struct Lattice {
    /// IP centres, m.
    pub positions: Vec<[f64; 3]>,
    /// Lattice spacing per axis (the box extent divided by the IP count on that axis), m.
    pub spacing: [f64; 3],
    /// IP counts per axis.
    pub counts: [usize; 3],
}

impl Lattice {
    /// Volume per IP, m^3 (in 2D the y spacing is taken as 1 m, i.e. per metre of depth).
    pub fn cell_volume(&self) -> f64 {
        self.spacing.iter().product()
    }
}

/// Fill the box [min, max] with IPs at spacing close to `h0`: each axis gets
/// round(extent/h0) IPs (at least one), spaced evenly at cell centres, so the fill touches
/// the walls at half a spacing. With `two_d`, y holds one layer at the box's centre and its
/// spacing is 1 (per unit depth).
pub fn lattice_fill(min: [f64; 3], max: [f64; 3], h0: f64, two_d: bool) -> Lattice {
    let mut counts = [1usize; 3];
    let mut spacing = [1.0; 3];
    for k in 0..3 {
        if two_d && k == 1 {
            continue;
        }
        let ext = max[k] - min[k];
        counts[k] = ((ext / h0).round() as usize).max(1);
        spacing[k] = ext / counts[k] as f64;
    }
    let mut positions = Vec::with_capacity(counts.iter().product());
    for iz in 0..counts[2] {
        for iy in 0..counts[1] {
            for ix in 0..counts[0] {
                let y = if two_d {
                    0.5 * (min[1] + max[1])
                } else {
                    min[1] + (iy as f64 + 0.5) * spacing[1]
                };
                positions.push([
                    min[0] + (ix as f64 + 0.5) * spacing[0],
                    y,
                    min[2] + (iz as f64 + 0.5) * spacing[2],
                ]);
            }
        }
    }
    Lattice {
        positions,
        spacing,
        counts,
    }
}

/// One horizontal layer of a geostatic fill.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeostaticLayer {
    /// Height of the layer's centre, m.
    pub z: f64,
    /// Bulk density, kg/m^3.
    pub rho: f64,
    /// Vertical Almansi strain (tension positive, as the solver stores it) of a uniaxial
    /// compression from rho_0: stretch lambda = rho_0 / rho, E_zz = (1 - lambda^-2) / 2.
    pub e_zz: f64,
    /// Vertical stress the layer carries, Pa (compression positive).
    pub sigma_zz: f64,
    /// Layer thickness mass_per_area / rho, m.
    pub thickness: f64,
}

/// The vertical Almansi strain of a uniaxial compression from `rho_0` to `rho`.
pub fn uniaxial_almansi(rho: f64, rho_0: f64) -> f64 {
    0.5 * (1.0 - (rho / rho_0).powi(2))
}

/// Layers of a column at rest under gravity `g` (m/s^2, > 0), listed bottom first: `n`
/// layers, each of mass `mass_per_area` (kg/m^2), the lowest one resting on `z_bottom`.
/// Layer k from the top carries sigma_k = g mass_per_area (k + 1/2) at its centre;
/// `sigma_zz(rho)` is the material's vertical stress under uniaxial compression from rho_0 to
/// rho (increasing on (rho_0, rho_hi]), solved for rho_k by bisection to round-off; the
/// layer's thickness is mass_per_area / rho_k. `Err(sigma)` if a layer's stress exceeds
/// `sigma_zz(rho_hi)`.
pub fn geostatic_layers(
    z_bottom: f64,
    n: usize,
    mass_per_area: f64,
    g: f64,
    rho_0: f64,
    rho_hi: f64,
    sigma_zz: impl Fn(f64) -> f64,
) -> Result<Vec<GeostaticLayer>, f64> {
    let top = sigma_zz(rho_hi);
    let mut from_top = Vec::with_capacity(n);
    for k in 0..n {
        let sigma = g * mass_per_area * (k as f64 + 0.5);
        if sigma > top {
            return Err(sigma);
        }
        let (mut lo, mut hi) = (rho_0, rho_hi);
        // Bisection to adjacent floats: robust to a stress curve with kinks (the yield cap).
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if sigma_zz(mid) < sigma {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let rho = hi;
        from_top.push(GeostaticLayer {
            z: 0.0,
            rho,
            e_zz: uniaxial_almansi(rho, rho_0),
            sigma_zz: sigma,
            thickness: mass_per_area / rho,
        });
    }
    let mut z = z_bottom;
    let mut out: Vec<GeostaticLayer> = from_top.into_iter().rev().collect();
    for l in &mut out {
        l.z = z + 0.5 * l.thickness;
        z += l.thickness;
    }
    Ok(out)
}

/// A pour: IPs of mass `m0` enter through a horizontal circular exit (a segment of the x axis
/// in 2D, a strip across the depth in a slab) moving down at `speed`, at `mass_rate`, between
/// `start` and `stop`. Positions are uniform over the exit, drawn from a seeded ChaCha stream;
/// the state is the stream position and the emitted count, so a resumed run continues the
/// same sequence.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pour {
    /// Exit centre, m.
    pub center: [f64; 3],
    /// Exit radius, m.
    pub radius: f64,
    /// Entry speed (downwards), m/s.
    pub speed: f64,
    /// IP mass, kg.
    pub m0: f64,
    /// Mass rate, kg/s.
    pub mass_rate: f64,
    /// Start and stop times, s.
    pub window: (f64, f64),
    /// Shape of the exit.
    pub shape: ExitShape,
    /// Seed.
    pub seed: u64,
    /// IPs emitted so far.
    pub emitted: u64,
}

/// Shape of a pour exit by dimensionality.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum ExitShape {
    /// A disc (3D).
    Disc,
    /// A strip |x - cx| <= r over the given depth range in y (slab).
    Strip {
        /// Lower bound of the depth range, m.
        y_min: f64,
        /// Upper bound of the depth range, m.
        y_max: f64,
    },
    /// A segment |x - cx| <= r at y = cy (2D).
    Segment,
}

impl Pour {
    /// Number of IPs that should have entered by time `t`.
    pub fn due(&self, t: f64) -> u64 {
        let (t0, t1) = self.window;
        let active = (t.min(t1) - t0).max(0.0);
        (active * self.mass_rate / self.m0).floor() as u64
    }

    /// Emit the IPs due by `t` (positions and velocities). Each IP is placed below the exit by
    /// the distance it has travelled since its own entry time, so a large step does not stack
    /// IPs on top of each other.
    pub fn emit(&mut self, t: f64) -> Vec<([f64; 3], [f64; 3])> {
        let target = self.due(t);
        let mut out = Vec::new();
        while self.emitted < target {
            let k = self.emitted;
            // One independent stream per IP: positions do not depend on how steps group them.
            let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
            rng.set_stream(k);
            let t_entry = self.window.0 + (k as f64 + 1.0) * self.m0 / self.mass_rate;
            let drop = self.speed * (t - t_entry).max(0.0);
            let c = self.center;
            let p = match self.shape {
                ExitShape::Disc => {
                    // Uniform over the disc: r = R sqrt(u).
                    let r = self.radius * rng.gen::<f64>().sqrt();
                    let a = std::f64::consts::TAU * rng.gen::<f64>();
                    [c[0] + r * a.cos(), c[1] + r * a.sin(), c[2] - drop]
                }
                ExitShape::Strip { y_min, y_max } => {
                    let x = c[0] + self.radius * (2.0 * rng.gen::<f64>() - 1.0);
                    let y = y_min + (y_max - y_min) * rng.gen::<f64>();
                    [x, y, c[2] - drop]
                }
                ExitShape::Segment => [
                    c[0] + self.radius * (2.0 * rng.gen::<f64>() - 1.0),
                    c[1],
                    c[2] - drop,
                ],
            };
            out.push((p, [0.0, 0.0, -self.speed]));
            self.emitted += 1;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Table 1: 100 x 5 x 83.3 mm at h0 = 1.67 mm is 60 x 3 x 50 = 9,000 IPs, and with
    /// m0 = rho_b dV at packing 0.6 the IP mass is the paper's 6.94e-6 kg within 1 %.
    #[test]
    fn table_1_bed_has_9000_ips_of_the_papers_mass() {
        let l = lattice_fill([0.0, 0.0, 0.150], [0.100, 0.005, 0.2333], 1.67e-3, false);
        assert_eq!(l.counts, [60, 3, 50]);
        assert_eq!(l.positions.len(), 9000);
        let m0 = 0.6 * 2500.0 * l.cell_volume();
        assert!((m0 / 6.94e-6 - 1.0).abs() < 0.01, "m0 = {m0}");
        // Mass of the lattice equals the bed's bulk mass exactly (spacing fills the box).
        let bed = 0.6 * 2500.0 * 0.100 * 0.005 * 0.0833;
        assert!((m0 * 9000.0 / bed - 1.0).abs() < 1e-12);
    }

    /// A linear material sigma = K (rho/rho_0 - 1) has the closed-form layer densities
    /// rho_k = rho_0 (1 + sigma_k / K); the bisection recovers them to round-off, the layers
    /// stack without gaps from the bottom, the lowest one carries the column's weight less
    /// half a layer, and a column too heavy for rho_hi is refused.
    #[test]
    fn geostatic_layers_match_a_linear_material() {
        let (rho0, k, g, mpa, n) = (1000.0, 5.0e4, 9.81, 2.0, 40);
        let sig = |r: f64| k * (r / rho0 - 1.0);
        let ls = geostatic_layers(0.1, n, mpa, g, rho0, 2.0 * rho0, sig).unwrap();
        assert_eq!(ls.len(), n);
        let mut z = 0.1;
        for (i, l) in ls.iter().enumerate() {
            let from_top = (n - 1 - i) as f64;
            let s = g * mpa * (from_top + 0.5);
            assert!((l.sigma_zz - s).abs() < 1e-9 * s);
            let exact = rho0 * (1.0 + s / k);
            assert!((l.rho / exact - 1.0).abs() < 1e-14, "{} vs {exact}", l.rho);
            let t = mpa / l.rho;
            assert!((l.z - (z + 0.5 * t)).abs() < 1e-15);
            z += t;
            // Uniaxial compression: lambda = rho_0/rho, E_zz = (1 - lambda^-2)/2 < 0.
            let lam = rho0 / l.rho;
            assert!((l.e_zz - 0.5 * (1.0 - 1.0 / (lam * lam))).abs() < 1e-15);
        }
        let bottom = ls[0].sigma_zz;
        assert!((bottom - g * mpa * (n as f64 - 0.5)).abs() < 1e-9 * bottom);
        assert!(geostatic_layers(0.0, n, mpa, g, rho0, 1.001 * rho0, sig).is_err());
    }

    /// The pour delivers mass_rate * duration (to one IP), its positions are uniform over the
    /// disc (mean radius^2 = R^2/2 within 3 standard errors), and emitting in one call or
    /// many gives identical IPs (restart-safe).
    #[test]
    fn pour_rate_uniformity_and_step_independence() {
        let mk = || Pour {
            center: [0.0, 0.0, 0.1],
            radius: 0.0075,
            speed: 0.4,
            m0: 6.94e-6,
            mass_rate: 0.106,
            window: (0.0, 0.3),
            shape: ExitShape::Disc,
            seed: 1,
            emitted: 0,
        };
        let mut a = mk();
        let all = a.emit(1.0);
        let expect = 0.106 * 0.3 / 6.94e-6;
        assert!(
            (all.len() as f64 - expect).abs() <= 1.0,
            "{} vs {expect}",
            all.len()
        );
        let r2: Vec<f64> = all.iter().map(|(p, _)| p[0] * p[0] + p[1] * p[1]).collect();
        let n = r2.len() as f64;
        let mean = r2.iter().sum::<f64>() / n;
        let var = r2.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let want = 0.0075f64.powi(2) / 2.0;
        assert!(
            (mean - want).abs() < 3.0 * (var / n).sqrt(),
            "{mean} vs {want}"
        );
        let mut b = mk();
        let mut pieces = Vec::new();
        let mut t = 0.0;
        while t < 1.0 {
            t += 0.0137;
            pieces.extend(b.emit(t));
        }
        let xy =
            |v: &Vec<([f64; 3], [f64; 3])>| v.iter().map(|(p, _)| [p[0], p[1]]).collect::<Vec<_>>();
        assert_eq!(xy(&all), xy(&pieces));
    }
}
