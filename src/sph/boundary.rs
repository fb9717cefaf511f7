//! Boundaries (PHYSICS.md section 7): plane walls with mirrored ghost particles, Coulomb wall
//! friction, outflow regions, and periodic axes.
//!
//! A ghost is an isometric image of a real particle, x_g = R x_s + t, carrying the source's
//! density and smoothing length, velocity R v_s and stress R sigma_s R^T. A mirror across a
//! wall with unit normal n has R = I - 2 n n^T, so the normal velocity is reversed and the
//! tangential one kept; a periodic image has R = I and a translation by the period. Images
//! across several mutually orthogonal walls (box corners) and mixed wall/periodic images are
//! compositions of these.

use nalgebra::{Matrix3, Vector3};

/// Where on its plane a wall acts (the foot point of a particle must lie inside).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum WallExtent {
    /// The whole plane.
    Infinite,
    /// A rectangle centred on the wall's point, spanned by the in-plane unit vector `u` and
    /// n x u, with half-widths `half_u`, `half_v` (m).
    Rect {
        /// First in-plane direction (unit, orthogonal to the normal).
        u: Vector3<f64>,
        /// Half-width along `u`, m.
        half_u: f64,
        /// Half-width along n x u, m.
        half_v: f64,
    },
    /// A disc of `radius` (m) centred on the wall's point (e.g. the pile plate).
    Disc {
        /// Radius, m.
        radius: f64,
    },
    /// The whole plane outside a disc of `radius` (m) centred on the wall's point: a floor
    /// with a round orifice.
    Outside {
        /// Radius of the hole, m.
        radius: f64,
    },
}

/// A one-sided plane wall: material lives on the side the normal points to.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Wall {
    /// Name used in reports (e.g. "floor", "left").
    pub name: String,
    /// A point on the plane (the centre for finite extents), m.
    pub point: Vector3<f64>,
    /// Unit normal pointing into the material.
    pub normal: Vector3<f64>,
    /// Part of the plane that acts.
    pub extent: WallExtent,
    /// Coulomb wall friction coefficient mu_w (0 = frictionless mirror).
    pub friction: f64,
    /// Disabled walls make no ghosts (a gate that opens at a stage).
    pub enabled: bool,
}

impl Wall {
    /// An infinite frictionless wall through `point` with material on the side of `normal`.
    pub fn plane(name: &str, point: Vector3<f64>, normal: Vector3<f64>) -> Self {
        Wall {
            name: name.to_string(),
            point,
            normal: normal.normalize(),
            extent: WallExtent::Infinite,
            friction: 0.0,
            enabled: true,
        }
    }

    /// The same wall with friction coefficient `mu`.
    pub fn with_friction(mut self, mu: f64) -> Self {
        self.friction = mu;
        self
    }

    /// The same wall restricted to `extent`.
    pub fn with_extent(mut self, extent: WallExtent) -> Self {
        self.extent = extent;
        self
    }

    /// Signed distance of `x` from the plane (positive on the material side).
    #[inline]
    pub fn distance(&self, x: &Vector3<f64>) -> f64 {
        (x - self.point).dot(&self.normal)
    }

    /// Whether the foot point of `x` on the plane lies inside the extent.
    pub fn covers(&self, x: &Vector3<f64>) -> bool {
        let rel = x - self.point;
        let inplane = rel - self.normal * rel.dot(&self.normal);
        match &self.extent {
            WallExtent::Infinite => true,
            WallExtent::Rect { u, half_u, half_v } => {
                let w = self.normal.cross(u);
                inplane.dot(u).abs() <= *half_u && inplane.dot(&w).abs() <= *half_v
            }
            WallExtent::Disc { radius } => inplane.norm() <= *radius,
            WallExtent::Outside { radius } => inplane.norm() > *radius,
        }
    }

    /// The reflection across this wall.
    pub fn mirror(&self) -> Transform {
        let n = self.normal;
        let r = Matrix3::identity() - n * n.transpose() * 2.0;
        Transform {
            r,
            t: n * (2.0 * self.point.dot(&n)),
            walls: 0,
        }
    }
}

/// An isometry x -> R x + t; `walls` is a bit mask of the walls it mirrors across.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// Orthogonal part.
    pub r: Matrix3<f64>,
    /// Translation, m.
    pub t: Vector3<f64>,
    /// Bit k set when wall k is one of the mirrors composed here.
    pub walls: u64,
}

impl Transform {
    /// Image of a point.
    #[inline]
    pub fn apply(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.r * x + self.t
    }
    /// self after o: x -> self(o(x)).
    pub fn compose(&self, o: &Transform) -> Transform {
        Transform {
            r: self.r * o.r,
            t: self.r * o.t + self.t,
            walls: self.walls | o.walls,
        }
    }
}

/// A periodic axis: coordinates along `axis` (0 = x, 1 = y, 2 = z) repeat with period
/// hi - lo.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Periodic {
    /// Axis index 0..3.
    pub axis: usize,
    /// Lower end of the period, m.
    pub lo: f64,
    /// Upper end, m.
    pub hi: f64,
}

/// Region whose particles are removed (outflow). A particle is removed when it lies on the
/// negative side of any of the planes or outside the box.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Outflow {
    /// Remove particles with (x - point) . normal < 0 (e.g. below an exit level).
    Plane {
        /// A point on the plane, m.
        point: Vector3<f64>,
        /// Unit normal pointing into the kept region.
        normal: Vector3<f64>,
    },
    /// Remove particles outside the axis-aligned box [lo, hi].
    OutsideBox {
        /// Lower corner, m.
        lo: Vector3<f64>,
        /// Upper corner, m.
        hi: Vector3<f64>,
    },
}

impl Outflow {
    /// Whether a particle at `x` has left.
    pub fn has_left(&self, x: &Vector3<f64>) -> bool {
        match self {
            Outflow::Plane { point, normal } => (x - point).dot(normal) < 0.0,
            Outflow::OutsideBox { lo, hi } => (0..3).any(|a| x[a] < lo[a] || x[a] > hi[a]),
        }
    }
}

/// One particle removed by an outflow.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OutflowRecord {
    /// Simulation time of removal (the end of the step in which it left), s.
    pub time: f64,
    /// Particle id.
    pub id: u64,
    /// Mass, kg (kg/m in 2D).
    pub mass: f64,
    /// Momentum m v at removal.
    pub momentum: Vector3<f64>,
    /// Position at removal.
    pub position: Vector3<f64>,
}

/// All boundaries of a problem.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Boundaries {
    /// Plane walls (at most 64).
    pub walls: Vec<Wall>,
    /// Periodic axes.
    pub periodic: Vec<Periodic>,
    /// Outflow regions.
    pub outflow: Vec<Outflow>,
}

impl Boundaries {
    /// No boundaries at all (free space).
    pub fn none() -> Self {
        Self::default()
    }

    /// Six (or, in 2D, four: no y walls) frictionless walls around the box [lo, hi].
    pub fn closed_box(lo: Vector3<f64>, hi: Vector3<f64>, two_d: bool) -> Self {
        let mut walls = Vec::new();
        let names = [("x-", "x+"), ("y-", "y+"), ("z-", "z+")];
        for a in 0..3 {
            if two_d && a == 1 {
                continue;
            }
            let mut n = Vector3::zeros();
            n[a] = 1.0;
            walls.push(Wall::plane(names[a].0, lo, n));
            walls.push(Wall::plane(names[a].1, hi, -n));
        }
        Boundaries {
            walls,
            ..Default::default()
        }
    }

    /// Add a wall, returning its index.
    pub fn add_wall(&mut self, w: Wall) -> usize {
        self.walls.push(w);
        self.walls.len() - 1
    }

    /// Index of the wall called `name`.
    pub fn wall_index(&self, name: &str) -> Option<usize> {
        self.walls.iter().position(|w| w.name == name)
    }

    /// Wrap a position into the periodic cell.
    pub fn wrap(&self, x: &mut Vector3<f64>) {
        for p in &self.periodic {
            let l = p.hi - p.lo;
            let a = p.axis;
            if x[a] < p.lo || x[a] >= p.hi {
                x[a] -= l * ((x[a] - p.lo) / l).floor();
                if x[a] >= p.hi {
                    x[a] = p.lo;
                }
            }
        }
    }

    /// Append to `out` the images of a particle at `x` that lie within `range` of it
    /// through a boundary (mirrors across walls within `range`, periodic images, and their
    /// compositions). `out` receives transforms; callers apply them.
    pub fn images(&self, x: &Vector3<f64>, range: f64, out: &mut Vec<Transform>) {
        // Elementary generators active for this particle.
        let mut gens: [Option<(Transform, Vector3<f64>)>; 16] = [None; 16];
        let mut ng = 0;
        for (k, w) in self.walls.iter().enumerate() {
            if !w.enabled || ng == gens.len() {
                continue;
            }
            let d = w.distance(x);
            // Particles behind the wall make no ghost: the solver reflects a particle that
            // crossed a wall back across it at the end of the step.
            if (0.0..range).contains(&d) && w.covers(x) {
                let mut t = w.mirror();
                t.walls = 1u64 << k;
                gens[ng] = Some((t, w.normal));
                ng += 1;
            }
        }
        for p in &self.periodic {
            let l = p.hi - p.lo;
            let mut e = Vector3::zeros();
            e[p.axis] = 1.0;
            if x[p.axis] < p.lo + range && ng < gens.len() {
                gens[ng] = Some((
                    Transform {
                        r: Matrix3::identity(),
                        t: e * l,
                        walls: 0,
                    },
                    e,
                ));
                ng += 1;
            }
            if x[p.axis] > p.hi - range && ng < gens.len() {
                gens[ng] = Some((
                    Transform {
                        r: Matrix3::identity(),
                        t: -e * l,
                        walls: 0,
                    },
                    e,
                ));
                ng += 1;
            }
        }
        // All non-empty subsets of mutually orthogonal generators (a wall and a period along
        // its normal, two parallel walls or two images along one axis do not compose).
        let ng = ng.min(8);
        for mask in 1u32..(1u32 << ng) {
            let mut ok = true;
            let mut tr: Option<Transform> = None;
            let mut dirs: [Vector3<f64>; 8] = [Vector3::zeros(); 8];
            let mut nd = 0;
            for (g, gen) in gens.iter().enumerate().take(ng) {
                if mask & (1 << g) == 0 {
                    continue;
                }
                let (t, dir) = gen.expect("generator present");
                if dirs[..nd].iter().any(|d| d.dot(&dir).abs() > 1e-9) {
                    ok = false;
                    break;
                }
                dirs[nd] = dir;
                nd += 1;
                tr = Some(match tr {
                    None => t,
                    Some(prev) => t.compose(&prev),
                });
            }
            if ok {
                if let Some(t) = tr {
                    out.push(t);
                }
            }
        }
    }
}
