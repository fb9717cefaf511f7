//! The scene runner behind `grainsph run`: builds particles, walls and solver settings from a
//! loaded scene, runs its stages with a progress bar, writes the HDF5 + XDMF series, snapshots,
//! checkpoints, the measurements and `summary.json`. Layout of the outputs: `docs/scenes.md`.

use super::build::{geostatic_layers, lattice_fill, uniaxial_almansi, ExitShape, Pour};
use super::schema::*;
use super::{LoadedScene, SceneError};
use crate::law::file::{sha256_file, sha256_hex, LawFileError};
use crate::law::{AnyLaw, ClampCounts, ConstitutiveLaw};
use crate::measure::{self, MeasureError};
use crate::output::particles::{Frame, SeriesWriter};
use crate::output::OutputError;
use crate::plot::{self, PlotError, Segment, Series};
use crate::sph::{
    Boundaries, Checkpoint, Dim, DtMode, Outflow, Particles, Periodic, Scheme, Settings, Solver,
    SphError, Wall, WallExtent,
};
use nalgebra::{Matrix3, Vector3};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// Errors of a run; each names the file or key involved.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scene could not be loaded.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The law file could not be loaded.
    #[error(transparent)]
    Law(#[from] LawFileError),
    /// The solver refused the set-up or stopped.
    #[error("solver: {0}")]
    Sph(#[from] SphError),
    /// Writing particle output failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Drawing a figure failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// File system failure.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        cause: std::io::Error,
    },
    /// A checkpoint could not be read or does not belong to this scene.
    #[error("{path}: {msg}")]
    Checkpoint {
        /// File.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// The watchdog stopped the solver; the last good state was saved (as a run checkpoint,
    /// the same format as `checkpoint.json`) and a `summary.json` with the diagnosis written.
    #[error("solver stopped: {diagnosis}; last good state saved in {}", checkpoint.display())]
    Unstable {
        /// The watchdog's diagnosis.
        diagnosis: Box<crate::sph::Diagnosis>,
        /// `OUTDIR/failure-checkpoint.json`.
        checkpoint: PathBuf,
    },
    /// A signal stopped the run; its state is in the checkpoint.
    #[error(
        "interrupted at t = {time:.6} s; checkpoint written to {}: continue with `grainsph run --resume {}`",
        checkpoint.display(),
        out.display()
    )]
    Interrupted {
        /// Simulation time of the checkpoint, s.
        time: f64,
        /// `OUTDIR/checkpoint.json`.
        checkpoint: PathBuf,
        /// OUTDIR.
        out: PathBuf,
    },
    /// The estimated cost is beyond the limits and `--yes` was not given.
    #[error("{msg}; the estimate: {estimate}. Run with --yes to start it anyway")]
    TooLarge {
        /// What is beyond which limit.
        msg: String,
        /// [`super::estimate::Estimate::describe`].
        estimate: String,
    },
    /// The scene asks for something the runner does not implement.
    #[error("{key}: {msg}")]
    Unsupported {
        /// Scene key.
        key: String,
        /// What is missing.
        msg: String,
    },
}

/// Wall time between checkpoints of a scene without `output.checkpoint_interval`, s.
pub const WALL_CHECKPOINT_S: f64 = 600.0;

/// Options of one run (the command line of `grainsph run`).
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Scene file (may be omitted with `resume`: the checkpoint names it).
    pub scene: Option<PathBuf>,
    /// Law file replacing the scene's `grains.law`.
    pub law: Option<PathBuf>,
    /// Output folder.
    pub out: PathBuf,
    /// `key=value` overrides.
    pub overrides: Vec<String>,
    /// Start a run whose estimate exceeds the limits ([`super::estimate`]).
    pub yes: bool,
    /// Wall time between checkpoints when the scene sets no `output.checkpoint_interval`, s
    /// (None: [`WALL_CHECKPOINT_S`]).
    pub checkpoint_wall_s: Option<f64>,
    /// No progress bar.
    pub quiet: bool,
    /// Continue from `OUT/checkpoint.json`.
    pub resume: bool,
    /// Stop (after writing a checkpoint) at the first step at or after this simulation time:
    /// simulates an interrupted run (used by the restart test).
    pub stop_at: Option<f64>,
    /// Skip the PNG figures (tests).
    pub no_figures: bool,
    /// Seconds of wall time between plain progress lines on stderr when it is not a
    /// terminal (0: none; on a terminal the progress bar shows instead).
    pub progress_every: f64,
    /// Set (by a SIGTERM/SIGINT handler) to stop at the next step: the run writes its
    /// checkpoint and returns [`RunError::Interrupted`].
    pub interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> RunError + '_ {
    move |cause| RunError::Io {
        path: path.to_path_buf(),
        cause,
    }
}

fn si3(v: &[super::units::Length; 3]) -> Vector3<f64> {
    Vector3::new(v[0].si, v[1].si, v[2].si)
}

/// Everything derived from the scene before step 0 (deterministic: a resumed run rebuilds it).
pub struct Setup {
    /// The loaded scene.
    pub loaded: LoadedScene,
    /// Initial particles.
    pub particles: Particles,
    /// Walls, periodic axes, outflow.
    pub boundaries: Boundaries,
    /// Solver settings.
    pub settings: Settings,
    /// Pouring sources (name, state).
    pub pours: Vec<(String, Pour)>,
    /// The law (rate terms zeroed when `physics.rate_stress = false`).
    pub law: AnyLaw,
    /// Initial IP spacing, m.
    pub h0: f64,
    /// IP mass, kg (kg/m in 2D).
    pub m0: f64,
    /// The run's estimated cost.
    pub estimate: super::estimate::Estimate,
}

fn build_law(l: &LoadedScene) -> Result<AnyLaw, RunError> {
    let mut law = AnyLaw::load(&l.law_path)?;
    if !l.scene.physics.rate_stress {
        // "Rate stress off" is the law without its rate dependence (for Yuu & Umekage:
        // Eqs. 23-24 with B1 = B2 = 0).
        law.without_rate_term();
    }
    Ok(law)
}

/// Build particles, boundaries and settings for a loaded scene.
pub fn setup(loaded: LoadedScene) -> Result<Setup, RunError> {
    let s = &loaded.scene;
    let law = build_law(&loaded)?;
    let two_d = s.domain.dimension == Dimensionality::TwoD;
    let dim = if two_d { Dim::Two } else { Dim::Three };
    let rho_p = s.grains.density.si;
    type FillSpec<'a> = (&'a String, Vector3<f64>, Vector3<f64>, f64, FillState);
    let fills: Vec<FillSpec> = s
        .sources
        .iter()
        .filter_map(|(n, src)| match src {
            Source::Fill {
                min,
                max,
                packing,
                initial_state,
            } => Some((n, si3(min), si3(max), *packing, *initial_state)),
            _ => None,
        })
        .collect();
    let h0 = match (s.resolution.h0, s.resolution.ip_count) {
        (Some(h), _) => h.si,
        (None, Some(n)) => {
            // h0 from the IP count of the initial fills: one IP per h0^d of fill.
            let vol: f64 = fills
                .iter()
                .map(|(_, a, b, _, _)| {
                    let d = b - a;
                    if two_d {
                        d.x * d.z
                    } else {
                        d.x * d.y * d.z
                    }
                })
                .sum();
            if vol <= 0.0 {
                return Err(RunError::Unsupported {
                    key: "resolution.ip_count".into(),
                    msg: "needs a fill source to derive h0; give resolution.h0".into(),
                });
            }
            (vol / n as f64).powf(if two_d { 0.5 } else { 1.0 / 3.0 })
        }
        _ => unreachable!("validated: exactly one of h0 and ip_count"),
    };
    // The cost, before anything is allocated in proportion to the scene: a scene far beyond
    // anything allocatable is refused here; `run` asks for `--yes` beyond the soft limits.
    let first_packing = fills.first().map(|f| f.3).or_else(|| {
        s.sources.values().find_map(|src| match src {
            Source::Pour { packing, .. } => Some(*packing),
            _ => None,
        })
    });
    let m0_est = first_packing.unwrap_or(0.6) * rho_p * h0.powi(if two_d { 2 } else { 3 });
    let est = super::estimate::estimate(s, h0, m0_est, |r| law.sound_speed(r));
    if est.ips_max.is_nan() || est.ips_max > super::estimate::HARD_MAX_IPS {
        return Err(SceneError::Invalid {
            path: loaded.path.clone(),
            key: "resolution".into(),
            msg: format!(
                "h0 = {h0:e} m makes {:.3e} IPs (about {:.3e} GB), beyond the {:.0e} any machine \
                 holds: use a larger resolution.h0",
                est.ips_max,
                est.memory_bytes / 1e9,
                super::estimate::HARD_MAX_IPS
            ),
        }
        .into());
    }
    let mut particles = Particles::new();
    let mut m0 = None;
    // A fill thinner than two spacings along an axis is one IP (or one row) standing for the
    // whole region: its mass and shape are not resolved at all. (A slab's depth may hold a
    // single layer: it is the quasi-2D direction.)
    let resolved_axes: &[usize] = if s.domain.dimension == Dimensionality::ThreeD {
        &[0, 1, 2]
    } else {
        &[0, 2]
    };
    for (name, lo, hi, packing, state) in &fills {
        let lat = lattice_fill([lo.x, lo.y, lo.z], [hi.x, hi.y, hi.z], h0, two_d);
        if let Some(&a) = resolved_axes.iter().find(|&&a| lat.counts[a] < 2) {
            let ext = (hi - lo)[a];
            return Err(SceneError::Invalid {
                path: loaded.path.clone(),
                key: format!("sources.{name}"),
                msg: format!(
                    "the fill is {ext:.4e} m along {}, under two IP spacings (h0 = {h0:.4e} m): \
                     {} IPs in all; use a smaller resolution.h0 or a larger fill",
                    ["x", "y", "z"][a],
                    lat.positions.len()
                ),
            }
            .into());
        }
        let cell = lat.cell_volume();
        // m0 = packing rho_p dV of the first fill; later fills keep m0 and get the density
        // that makes their lattice carry their packing: rho = m0 / dV.
        let m = *m0.get_or_insert(packing * rho_p * cell);
        let rho = m / cell;
        match state {
            FillState::Unstrained => {
                for p in &lat.positions {
                    let y = if two_d { 0.0 } else { p[1] };
                    particles.push(Vector3::new(p[0], y, p[2]), Vector3::zeros(), rho);
                }
            }
            FillState::Geostatic => {
                let layers = geostatic_fill(&law, s, name, &lat, m, lo.z)?;
                let z_top = layers.last().map_or(lo.z, |l| l.z + 0.5 * l.thickness);
                if z_top > s.domain.max[2].si {
                    return Err(RunError::Unsupported {
                        key: format!("sources.{name}.initial_state"),
                        msg: format!(
                            "the geostatic bed reaches z = {z_top:.5} m, above the domain's top {:.5} m",
                            s.domain.max[2].si
                        ),
                    });
                }
                let per_layer = lat.counts[0] * lat.counts[1];
                for (k, p) in lat.positions.iter().enumerate() {
                    let l = &layers[k / per_layer];
                    let y = if two_d { 0.0 } else { p[1] };
                    particles.push(Vector3::new(p[0], y, l.z), Vector3::zeros(), l.rho);
                    *particles.e.last_mut().expect("just pushed") = geostatic_strain(&law, l.rho);
                }
            }
        }
    }
    let dom_lo = si3(&s.domain.min);
    let dom_hi = si3(&s.domain.max);
    let mut pours = Vec::new();
    for (name, src) in &s.sources {
        if let Source::Pour {
            center,
            diameter,
            speed,
            mass_rate,
            packing,
            start,
            stop,
        } = src
        {
            let m = *m0.get_or_insert(packing * rho_p * h0.powi(if two_d { 2 } else { 3 }));
            let c = si3(center);
            let shape = match s.domain.dimension {
                Dimensionality::ThreeD => ExitShape::Disc,
                // Half a spacing off the front and back walls, like a lattice fill.
                Dimensionality::Slab => ExitShape::Strip {
                    y_min: dom_lo.y + 0.5 * h0,
                    y_max: dom_hi.y - 0.5 * h0,
                },
                Dimensionality::TwoD => ExitShape::Segment,
            };
            pours.push((
                name.clone(),
                Pour {
                    center: [c.x, if two_d { 0.0 } else { c.y }, c.z],
                    radius: diameter.si / 2.0,
                    speed: speed.si,
                    m0: m,
                    mass_rate: mass_rate.si,
                    window: (start.map(|t| t.si).unwrap_or(0.0), stop.si),
                    shape,
                    seed: s.seed ^ hash_name(name),
                    emitted: 0,
                },
            ));
        }
    }
    let m0 = m0.expect("validated: at least one source");
    let boundaries = build_walls(s, h0)?;
    let sv = &s.solver;
    let settings = Settings {
        dim,
        m0,
        // The solver's support is 2h with h = h_factor (m0/rho)^(1/d) ~ h_factor h0, so a
        // support of `support_factor` h0 is h_factor = support_factor / 2.
        h_factor: sv.support_factor / 2.0,
        scheme: match sv.integrator {
            Integrator::Euler => Scheme::Euler,
            Integrator::Leapfrog => Scheme::Leapfrog,
            Integrator::Rk4 => Scheme::Rk4,
        },
        courant: sv.courant,
        acoustic_courant: sv
            .acoustic_courant
            .unwrap_or(Settings::default().acoustic_courant),
        dt: match sv.dt_fixed {
            Some(t) => DtMode::Fixed(t.si),
            None => DtMode::Adaptive,
        },
        alpha: sv.viscosity.alpha,
        beta: sv.viscosity.beta,
        gravity: Vector3::from(s.domain.gravity),
        skin_fraction: sv
            .skin_fraction
            .unwrap_or(Settings::default().skin_fraction),
        ..Settings::default()
    };
    Ok(Setup {
        loaded,
        particles,
        boundaries,
        settings,
        pours,
        law,
        h0,
        m0,
        estimate: est,
    })
}

/// The stored state of a geostatic layer at density `rho`: the uniaxial Almansi strain from
/// rho_0, projected by the law as after a step (an elasto-plastic law returns it onto its
/// yield cap), so the fill starts in the state the solver keeps.
fn geostatic_strain(law: &AnyLaw, rho: f64) -> Matrix3<f64> {
    let mut e = Matrix3::from_diagonal(&Vector3::new(0.0, 0.0, uniaxial_almansi(rho, law.rho_0())));
    let rules = Settings::default().material_rules();
    law.project_state(&mut e, rho, &Matrix3::zeros(), &rules);
    e
}

/// The layers of a geostatic fill (`FillState::Geostatic`): the lattice's layers (its z
/// counts), each of mass m0 per lattice column, at the law's uniaxial state carrying the
/// weight above. The stress is the solver's: the law at the uniaxial Almansi strain from
/// rho_0 as the law projects it ([`geostatic_strain`]), then its yield cap (a K0 compression of the shipped law lies beyond the cap), with
/// the density capped as the solver caps it.
fn geostatic_fill(
    law: &AnyLaw,
    s: &Scene,
    name: &str,
    lat: &super::build::Lattice,
    m0: f64,
    z_bottom: f64,
) -> Result<Vec<super::build::GeostaticLayer>, RunError> {
    let g = -s.domain.gravity[2];
    let rho0 = law.rho_0();
    let rho_hi = law.rho_max() * (1.0 - Settings::default().rho_max_margin);
    let sigma = |rho: f64| {
        let e = geostatic_strain(law, rho);
        let mut cc = ClampCounts::default();
        let rules = Settings::default().material_rules();
        law.carried_stress(&e, &Matrix3::zeros(), rho, rho, &rules, &mut cc)
            .0[(2, 2)]
    };
    let mass_per_area = m0 / (lat.spacing[0] * lat.spacing[1]);
    geostatic_layers(
        z_bottom,
        lat.counts[2],
        mass_per_area,
        g,
        rho0,
        rho_hi,
        sigma,
    )
    .map_err(|sig| RunError::Unsupported {
        key: format!("sources.{name}.initial_state"),
        msg: format!(
            "the law carries at most {:.4e} Pa under uniaxial compression below its density \
                 cap {rho_hi:.1} kg/m^3; the fill needs {sig:.4e} Pa at its base",
            sigma(rho_hi)
        ),
    })
}

fn hash_name(n: &str) -> u64 {
    // FNV-1a: a stable per-source seed offset (std's hasher is not stable across versions).
    n.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    })
}

fn rect(
    name: &str,
    c: Vector3<f64>,
    n: Vector3<f64>,
    u: Vector3<f64>,
    hu: f64,
    hv: f64,
    mu: f64,
) -> Wall {
    Wall::plane(name, c, n)
        .with_extent(WallExtent::Rect {
            u,
            half_u: hu,
            half_v: hv,
        })
        .with_friction(mu)
}

/// Walls from the geometry: box side walls and floor (rectangles), slit floors as two floor
/// segments plus the gate over the slit (a wall named after the part), orifice floors as four
/// rectangles around a square hole of the orifice's area (the solver has no annulus extent),
/// plates as discs; front/back walls or a periodic depth for slabs; outflow outside the domain.
fn build_walls(s: &Scene, h0: f64) -> Result<Boundaries, RunError> {
    let mut b = Boundaries::none();
    let lo = si3(&s.domain.min);
    let hi = si3(&s.domain.max);
    let two_d = s.domain.dimension == Dimensionality::TwoD;
    let slab = s.domain.dimension == Dimensionality::Slab;
    let (ex, ey, ez) = (Vector3::x(), Vector3::y(), Vector3::z());
    // Depth half-width of floors: the domain's (2D: any, y is 0).
    let ymid = if two_d { 0.0 } else { 0.5 * (lo.y + hi.y) };
    let yhalf = if two_d { 1.0 } else { 0.5 * (hi.y - lo.y) };
    if slab {
        match s.domain.depth_boundary {
            DepthBoundary::Walls => {
                let mu = s.domain.front_back_friction;
                b.add_wall(Wall::plane("front", lo, ey).with_friction(mu));
                b.add_wall(Wall::plane("back", hi, -ey).with_friction(mu));
            }
            DepthBoundary::Periodic => b.periodic.push(Periodic {
                axis: 1,
                lo: lo.y,
                hi: hi.y,
            }),
        }
    }
    let floor_heights: Vec<f64> = s
        .geometry
        .values()
        .filter_map(|p| match p {
            Part::SlitFloor { z, .. } | Part::OrificeFloor { z, .. } => Some(z.si),
            _ => None,
        })
        .collect();
    for (name, p) in &s.geometry {
        match p {
            Part::Box {
                min, max, friction, ..
            } => {
                let (a, c) = (si3(min), si3(max));
                let m = 0.5 * (a + c);
                let half = 0.5 * (c - a);
                let (yc, yh) = if two_d { (0.0, 1.0) } else { (m.y, half.y) };
                b.add_wall(rect(
                    &format!("{name}.x-"),
                    Vector3::new(a.x, yc, m.z),
                    ex,
                    ez,
                    half.z,
                    yh,
                    *friction,
                ));
                b.add_wall(rect(
                    &format!("{name}.x+"),
                    Vector3::new(c.x, yc, m.z),
                    -ex,
                    ez,
                    half.z,
                    yh,
                    *friction,
                ));
                if s.domain.dimension == Dimensionality::ThreeD {
                    b.add_wall(rect(
                        &format!("{name}.y-"),
                        Vector3::new(m.x, a.y, m.z),
                        ey,
                        ez,
                        half.z,
                        half.x,
                        *friction,
                    ));
                    b.add_wall(rect(
                        &format!("{name}.y+"),
                        Vector3::new(m.x, c.y, m.z),
                        -ey,
                        ez,
                        half.z,
                        half.x,
                        *friction,
                    ));
                }
                // A box standing on a slit or orifice floor has that floor as its bottom.
                if !floor_heights.iter().any(|z| (z - a.z).abs() < 1e-9) {
                    b.add_wall(rect(
                        &format!("{name}.floor"),
                        Vector3::new(m.x, yc, a.z),
                        ez,
                        ex,
                        half.x,
                        yh,
                        *friction,
                    ));
                }
            }
            Part::SlitFloor {
                z,
                x_min,
                x_max,
                center,
                width,
                gate,
                friction,
            } => {
                let (z, c, w2) = (z.si, center.si, width.si / 2.0);
                let (l0, l1) = (x_min.si, c - w2);
                let (r0, r1) = (c + w2, x_max.si);
                if l1 > l0 {
                    b.add_wall(rect(
                        &format!("{name}.left"),
                        Vector3::new(0.5 * (l0 + l1), ymid, z),
                        ez,
                        ex,
                        0.5 * (l1 - l0),
                        yhalf,
                        *friction,
                    ));
                }
                if r1 > r0 {
                    b.add_wall(rect(
                        &format!("{name}.right"),
                        Vector3::new(0.5 * (r0 + r1), ymid, z),
                        ez,
                        ex,
                        0.5 * (r1 - r0),
                        yhalf,
                        *friction,
                    ));
                }
                if *gate {
                    b.add_wall(rect(
                        name,
                        Vector3::new(c, ymid, z),
                        ez,
                        ex,
                        w2,
                        yhalf,
                        *friction,
                    ));
                }
            }
            Part::OrificeFloor {
                z,
                center,
                diameter,
                gate,
                friction,
            } => {
                let (z, cx, cy) = (z.si, center[0].si, center[1].si);
                // Square hole of the orifice's area: side a = sqrt(pi) D / 2.
                let a2 = 0.25 * std::f64::consts::PI.sqrt() * diameter.si;
                let (x0, x1, y0, y1) = (lo.x, hi.x, lo.y, hi.y);
                let pieces = [
                    ("x-", (x0, cx - a2), (y0, y1)),
                    ("x+", (cx + a2, x1), (y0, y1)),
                    ("y-", (cx - a2, cx + a2), (y0, cy - a2)),
                    ("y+", (cx - a2, cx + a2), (cy + a2, y1)),
                ];
                for (tag, (xa, xb), (ya, yb)) in pieces {
                    if xb > xa && yb > ya {
                        b.add_wall(rect(
                            &format!("{name}.{tag}"),
                            Vector3::new(0.5 * (xa + xb), 0.5 * (ya + yb), z),
                            ez,
                            ex,
                            0.5 * (xb - xa),
                            0.5 * (yb - ya),
                            *friction,
                        ));
                    }
                }
                if *gate {
                    b.add_wall(rect(
                        name,
                        Vector3::new(cx, cy, z),
                        ez,
                        ex,
                        a2,
                        a2,
                        *friction,
                    ));
                }
            }
            Part::Plate {
                center,
                diameter,
                friction,
            } => {
                let c = si3(center);
                if two_d {
                    b.add_wall(rect(
                        name,
                        Vector3::new(c.x, 0.0, c.z),
                        ez,
                        ex,
                        diameter.si / 2.0,
                        1.0,
                        *friction,
                    ));
                } else {
                    b.add_wall(
                        Wall::plane(name, c, ez)
                            .with_extent(WallExtent::Disc {
                                radius: diameter.si / 2.0,
                            })
                            .with_friction(*friction),
                    );
                }
            }
        }
    }
    let _ = h0;
    let big = 1e3;
    // y is unbounded for the outflow in 2D (y = 0) and with a periodic depth (wrapped).
    let (olo, ohi) = if two_d || (slab && s.domain.depth_boundary == DepthBoundary::Periodic) {
        (
            Vector3::new(lo.x, -big, lo.z),
            Vector3::new(hi.x, big, hi.z),
        )
    } else {
        (lo, hi)
    };
    b.outflow.push(Outflow::OutsideBox { lo: olo, hi: ohi });
    Ok(b)
}

/// State of the runner beyond the solver's, checkpointed with it.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct RunState {
    /// Scene file, overrides (the --law override included) and the SHA-256 of the scene text.
    scene_path: PathBuf,
    overrides: Vec<String>,
    scene_sha256: String,
    solver: Checkpoint,
    pours: Vec<(String, Pour)>,
    /// Stage in progress and whether its start actions (opening gates) were done.
    stage: usize,
    stage_started: bool,
    stage_t0: f64,
    /// A settle stage ends only after its IPs have moved faster than the threshold once.
    armed: bool,
    /// Since when every IP has been slower than the settle threshold (for `settle_hold`).
    #[serde(default)]
    calm_since: Option<f64>,
    t_open: Option<f64>,
    /// (t, discharged mass) samples, and (t, mass in domain).
    discharge: Vec<(f64, f64)>,
    next_sample: f64,
    next_output: f64,
    next_checkpoint: f64,
    snapshots_done: Vec<bool>,
    stage_ends: Vec<(String, f64, u64)>,
    wall_time_before: f64,
    segment: usize,
    mass_initial: f64,
    /// Sum over steps of the particle count.
    particle_steps: f64,
    /// (time integral of the first plate's normal force, duration) over the current stage:
    /// the final stage's mean plate force, for the pile's mass balance.
    #[serde(default)]
    plate_impulse: (f64, f64),
    /// The air coupling's state at the checkpoint (`air::AirState`; None without air, and
    /// in memory between checkpoints).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    air: Option<Value>,
    /// Stream widths at the frames after the gate opened, so far.
    #[serde(default)]
    stream_frames: Vec<Vec<measure::StreamSlice>>,
    /// Figures written so far.
    #[serde(default)]
    figures: Vec<String>,
    /// Wall time by stage and by kind of work, so far.
    #[serde(default)]
    wall_split: WallSplit,
    /// Frames in the particle series at the checkpoint: a resumed run reopens the series,
    /// drops the frames written after it and appends (None: a new series segment).
    #[serde(default)]
    frames_written: Option<usize>,
}

impl RunState {
    /// `Err(field and why)` if the run state cannot belong to `scene` (with `n_pours` pours):
    /// a stage index past the last stage, per-snapshot or per-pour lists of another length,
    /// non-finite or negative times and masses.
    fn check(&self, scene: &Scene, n_pours: usize) -> Result<(), String> {
        let n_st = scene.stages.len();
        if self.stage > n_st {
            return Err(format!(
                "stage = {}: the scene has {n_st} stages",
                self.stage
            ));
        }
        if self.stage_ends.len() > n_st {
            return Err(format!(
                "stage_ends has {} entries for {n_st} stages",
                self.stage_ends.len()
            ));
        }
        let n_snap = scene.output.snapshots.len();
        if self.snapshots_done.len() != n_snap {
            return Err(format!(
                "snapshots_done has {} entries; the scene has {n_snap} snapshots",
                self.snapshots_done.len()
            ));
        }
        if self.pours.len() != n_pours {
            return Err(format!(
                "pours has {} entries; the scene has {n_pours} pours",
                self.pours.len()
            ));
        }
        let times = [
            ("stage_t0", self.stage_t0),
            ("next_sample", self.next_sample),
            ("next_output", self.next_output),
            ("next_checkpoint", self.next_checkpoint),
            ("wall_time_before", self.wall_time_before),
            ("particle_steps", self.particle_steps),
        ];
        for (k, v) in times {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{k} = {v} must be finite and >= 0"));
            }
        }
        let sim_times = [
            ("solver.time", self.solver.time),
            ("stage_t0", self.stage_t0),
            ("next_sample", self.next_sample),
            ("next_output", self.next_output),
            ("t_open", self.t_open.unwrap_or(0.0)),
            ("calm_since", self.calm_since.unwrap_or(0.0)),
        ];
        for (k, v) in sim_times {
            if v > MAX_SIM_TIME {
                return Err(format!(
                    "{k} = {v} s is beyond any run's simulated time ({MAX_SIM_TIME:e} s)"
                ));
            }
        }
        if !(self.mass_initial.is_finite() && self.mass_initial > 0.0) {
            return Err(format!(
                "mass_initial = {} must be finite and > 0",
                self.mass_initial
            ));
        }
        if let Some(t) = self.t_open {
            if !(t.is_finite() && t >= 0.0) {
                return Err(format!("t_open = {t} must be finite and >= 0"));
            }
        }
        if let Some((k, _)) = self
            .discharge
            .iter()
            .enumerate()
            .find(|(_, (t, m))| !(t.is_finite() && m.is_finite()))
        {
            return Err(format!("discharge[{k}] is not finite"));
        }
        if let Some(c) = self.calm_since {
            if !c.is_finite() {
                return Err(format!("calm_since = {c} is not finite"));
            }
        }
        if !(self.plate_impulse.0.is_finite() && self.plate_impulse.1.is_finite()) {
            return Err("plate_impulse is not finite".into());
        }
        Ok(())
    }
}

/// Where a run's wall time went, s (all segments of a resumed run): each finished stage, the
/// stage in progress, and inside them the particle frames (fields, HDF5 write, stream
/// widths), checkpoints and snapshot figures.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
struct WallSplit {
    stages: Vec<(String, f64)>,
    stage_now: f64,
    output: f64,
    checkpoint: f64,
    snapshots: f64,
}

/// Simulated times a checkpoint may hold, s: beyond 10^9 s a step of 10^-7 s rounds away
/// (f64 resolves 2.2e-16 relative), so no run of the solver reaches it.
const MAX_SIM_TIME: f64 = 1e9;

/// Move `next` along its grid `next + k dt` to the first point after `t` (the bookkeeping of
/// samples, frames and checkpoints). The same additions as a step-by-step catch-up when
/// `next` is a few intervals behind; a jump when it is far behind (a resumed state), so the
/// cost does not grow with the gap.
fn catch_up(next: &mut f64, t: f64, dt: f64) {
    let behind = (t + 1e-12 - *next) / dt;
    if behind > 1e3 {
        *next += (behind.floor() - 1.0) * dt;
    }
    while *next <= t + 1e-12 {
        let before = *next;
        *next += dt;
        if *next == before {
            // dt below the resolution of `next`: nothing later on this grid is reachable.
            *next = f64::INFINITY;
        }
    }
}

fn frame_fields<L: ConstitutiveLaw>(
    s: &Solver<L>,
    fields: &[String],
    m0: f64,
    two_d: bool,
) -> FrameData {
    let p = s.particles();
    let n = p.len();
    let want = |f: &str| fields.iter().any(|x| x == f);
    // The upper triangle row by row: the XDMF `Tensor6` order VTK (ParaView) expands.
    let t6 = |m: &Matrix3<f64>| {
        [
            m[(0, 0)],
            m[(0, 1)],
            m[(0, 2)],
            m[(1, 1)],
            m[(1, 2)],
            m[(2, 2)],
        ]
    };
    // The stress array is from the last evaluation: before the first one (the initial frame)
    // and after an outflow removal until the next one it does not cover every IP; the frame
    // then leaves the stress (and what derives from it) out rather than misalign or pad.
    let stress = s.stress();
    let sigma: Vec<[f64; 6]> = if want("stress") && stress.len() == n {
        stress.iter().map(t6).collect()
    } else {
        vec![]
    };
    // p = tr(sigma)/3 and q = sqrt(3 J2) (compression positive); q/p is 0 where p <= 0
    // (a stress-free IP has no stress ratio).
    let mut pressure = Vec::with_capacity(sigma.len());
    let mut q = Vec::with_capacity(sigma.len());
    let mut q_over_p = Vec::with_capacity(sigma.len());
    for m in stress.iter().take(sigma.len()) {
        let pm = m.trace() / 3.0;
        let dev = m - Matrix3::identity() * pm;
        let qm = (1.5 * dev.norm_squared()).sqrt();
        pressure.push(pm);
        q.push(qm);
        q_over_p.push(if pm > 0.0 { qm / pm } else { 0.0 });
    }
    FrameData {
        time: s.time(),
        x: p.x.iter().map(|v| [v.x, v.y, v.z]).collect(),
        v: if want("velocities") {
            p.v.iter().map(|v| [v.x, v.y, v.z]).collect()
        } else {
            vec![]
        },
        speed: if want("velocities") {
            p.v.iter().map(|v| v.norm()).collect()
        } else {
            vec![]
        },
        rho: if want("density") {
            p.rho.clone()
        } else {
            vec![]
        },
        h: if want("h") {
            s.smoothing_lengths()
        } else {
            vec![]
        },
        mass: if want("mass") { vec![m0; n] } else { vec![] },
        sigma,
        pressure,
        q,
        q_over_p,
        e: if want("strain") {
            p.e.iter().map(t6).collect()
        } else {
            vec![]
        },
        ids: p.id.clone(),
        two_d,
    }
}

struct FrameData {
    time: f64,
    x: Vec<[f64; 3]>,
    v: Vec<[f64; 3]>,
    speed: Vec<f64>,
    rho: Vec<f64>,
    h: Vec<f64>,
    mass: Vec<f64>,
    sigma: Vec<[f64; 6]>,
    pressure: Vec<f64>,
    q: Vec<f64>,
    q_over_p: Vec<f64>,
    e: Vec<[f64; 6]>,
    ids: Vec<u64>,
    two_d: bool,
}

impl FrameData {
    fn write(&self, w: &mut SeriesWriter) -> Result<(), OutputError> {
        // A field is written when it was gathered (empty: not asked for, or not available).
        let mut vectors = vec![];
        if !self.v.is_empty() {
            vectors.push(("velocities", self.v.as_slice()));
        }
        let mut scalars = vec![];
        for (name, v) in [
            ("speed", &self.speed),
            ("density", &self.rho),
            ("h", &self.h),
            ("mass", &self.mass),
            ("pressure", &self.pressure),
            ("q", &self.q),
            ("q_over_p", &self.q_over_p),
        ] {
            if !v.is_empty() {
                scalars.push((name, v.as_slice()));
            }
        }
        let mut tensors = vec![];
        for (name, v) in [("stress", &self.sigma), ("strain", &self.e)] {
            if !v.is_empty() {
                tensors.push((name, v.as_slice()));
            }
        }
        // A 2D IP is a prism of unit depth: its mass is per metre, its density still kg/m^3.
        let mass_unit = if self.two_d { "kg/m" } else { "kg" };
        let units = [
            ("velocities", "m/s"),
            ("speed", "m/s"),
            ("density", "kg/m^3"),
            ("h", "m"),
            ("mass", mass_unit),
            ("stress", "Pa"),
            ("pressure", "Pa"),
            ("q", "Pa"),
            ("q_over_p", "1"),
            ("strain", "1"),
            ("id", "1"),
        ];
        w.write(&Frame {
            time: self.time,
            positions: &self.x,
            vectors,
            scalars,
            tensors,
            ids: &self.ids,
            units: &units,
        })
    }
}

/// Gated walls' x-z segments for the snapshots (enabled walls with a horizontal or x normal).
fn wall_segments(b: &Boundaries) -> Vec<Segment> {
    let mut out = vec![];
    for w in b.walls.iter().filter(|w| w.enabled) {
        let p = w.point;
        let n = w.normal;
        match &w.extent {
            WallExtent::Rect { u, half_u, .. } => {
                if n.y.abs() > 0.5 {
                    continue;
                }
                let a = p - u * *half_u;
                let c = p + u * *half_u;
                out.push(((a.x, a.z), (c.x, c.z)));
            }
            WallExtent::Disc { radius } => out.push(((p.x - radius, p.z), (p.x + radius, p.z))),
            WallExtent::Infinite => {}
        }
    }
    out
}

fn discharged_mass<L: ConstitutiveLaw>(s: &Solver<L>, z_floor: Option<f64>, m0: f64) -> f64 {
    match z_floor {
        // Material below the slit floor has passed the slit (nothing climbs back up), plus
        // whatever has left the domain.
        Some(z) => m0 * s.particles().x.iter().filter(|x| x.z < z).count() as f64 + s.mass_out(),
        None => s.mass_out(),
    }
}

fn slit_of(s: &Scene) -> Option<(String, f64, f64, f64, f64, f64)> {
    s.geometry.iter().find_map(|(n, p)| match p {
        Part::SlitFloor {
            z,
            x_min,
            x_max,
            center,
            width,
            ..
        } => Some((n.clone(), z.si, x_min.si, x_max.si, center.si, width.si)),
        _ => None,
    })
}

/// A solver error inside the stage loop: a watchdog stop saves its last good state as
/// `OUT/failure-checkpoint.json` (a run checkpoint: the runner's state with the solver's
/// checkpoint of the start of the failing step) and a `summary.json` with the diagnosis;
/// other errors pass through.
fn save_failure(out: &Path, rs: &RunState, scene: &str, e: SphError) -> RunError {
    let SphError::Unstable {
        diagnosis,
        checkpoint,
    } = e
    else {
        return e.into();
    };
    let path = out.join("failure-checkpoint.json");
    let mut st = rs.clone();
    st.solver = *checkpoint;
    if let Err(w) = write_json(&path, &st) {
        return w;
    }
    let summary = json!({
        "scene": scene,
        "failure": {
            "diagnosis": &*diagnosis,
            "message": diagnosis.to_string(),
            "checkpoint": path.display().to_string(),
        },
        "provenance": {"overrides": rs.overrides, "code_version": crate::code_version()},
    });
    if let Err(w) = write_json(&out.join("summary.json"), &summary) {
        return w;
    }
    RunError::Unstable {
        diagnosis,
        checkpoint: path,
    }
}

fn write_json(path: &Path, v: &impl serde::Serialize) -> Result<(), RunError> {
    let text = serde_json::to_string_pretty(v).map_err(|e| RunError::Checkpoint {
        path: path.to_path_buf(),
        msg: e.to_string(),
    })?;
    // Whole or not at all: an interrupted write never leaves a truncated checkpoint.
    crate::output::atomic::write_file(path, text + "\n").map_err(io(path))
}

/// Run a scene (or resume one) and return the summary that was written to `OUT/summary.json`.
pub fn run(opts: &RunOptions) -> Result<Value, RunError> {
    let out = &opts.out;
    let ck_path = out.join("checkpoint.json");
    let resumed: Option<RunState> = if opts.resume {
        let text = std::fs::read_to_string(&ck_path).map_err(io(&ck_path))?;
        Some(
            serde_json::from_str(&text).map_err(|e| RunError::Checkpoint {
                path: ck_path.clone(),
                msg: format!("not a grainsph run checkpoint: {e}"),
            })?,
        )
    } else {
        None
    };
    let (scene_path, overrides) = match &resumed {
        Some(r) => (r.scene_path.clone(), r.overrides.clone()),
        None => {
            let p = opts.scene.clone().ok_or_else(|| RunError::Unsupported {
                key: "SCENE".into(),
                msg: "a scene file is needed (or --resume OUTDIR)".into(),
            })?;
            let mut ov = opts.overrides.clone();
            if let Some(l) = &opts.law {
                // --law is an override of grains.law, made absolute (the scene's folder
                // anchors relative paths).
                let abs = std::path::absolute(l).map_err(io(l))?;
                ov.push(format!(
                    "grains.law={}",
                    toml::Value::String(abs.display().to_string())
                ));
            }
            (p, ov)
        }
    };
    let loaded = super::load(&scene_path, &overrides)?;
    let scene_sha = sha256_hex(loaded.text.as_bytes());
    if let Some(r) = &resumed {
        if r.scene_sha256 != scene_sha {
            return Err(RunError::Checkpoint {
                path: ck_path.clone(),
                msg: format!(
                    "{} changed since the checkpoint was written (SHA-256 differs)",
                    scene_path.display()
                ),
            });
        }
    }
    let law_sha = sha256_file(&loaded.law_path).map_err(io(&loaded.law_path))?;
    let law_status = AnyLaw::status_of(&loaded.law_path)?;
    let st = setup(loaded)?;
    if !opts.quiet {
        eprintln!("estimate: {}", st.estimate.describe());
    }
    if !opts.yes {
        if let Some(why) = st
            .estimate
            .needs_consent(super::estimate::available_memory())
        {
            return Err(RunError::TooLarge {
                msg: format!("{}: {why}", scene_path.display()),
                estimate: st.estimate.describe(),
            });
        }
    }
    // OUTDIR only once the scene is valid and built: a refused scene leaves no folder.
    std::fs::create_dir_all(out).map_err(io(out))?;
    let scene = st.loaded.scene.clone();
    let m0 = st.m0;
    let h0 = st.h0;
    let wall_start = std::time::Instant::now();

    if let Some(r) = &resumed {
        r.check(&scene, st.pours.len())
            .and_then(|_| r.solver.check(st.boundaries.walls.len()))
            .map_err(|msg| RunError::Checkpoint {
                path: ck_path.clone(),
                msg: format!("{msg}: not a checkpoint of this scene's run"),
            })?;
    }
    let (mut solver, mut rs) = match resumed {
        Some(r) => {
            let s = Solver::from_checkpoint(
                r.solver.clone(),
                st.law,
                st.boundaries.clone(),
                st.settings.clone(),
            )?;
            let mut r = r;
            r.segment += 1;
            (s, r)
        }
        None => {
            let mut pours = st.pours.clone();
            let mut particles = st.particles.clone();
            let mut t_start = 0.0;
            if particles.is_empty() {
                // The solver needs a particle to start: begin at the first pour entry.
                let (t1, k) = pours
                    .iter()
                    .enumerate()
                    // (A hair past the entry time, so that floor() in `due` counts the first IP.)
                    .map(|(k, (_, p))| ((p.window.0 + p.m0 / p.mass_rate) * (1.0 + 1e-12), k))
                    .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a });
                for (x, v) in pours[k].1.emit(t1) {
                    particles.push(
                        Vector3::from(x),
                        Vector3::from(v),
                        rho_of_pour(&scene, &pours[k].0),
                    );
                }
                t_start = t1;
            }
            let mass_initial = particles.total_mass(m0);
            let mut s = Solver::new(
                particles,
                st.law,
                st.boundaries.clone(),
                st.settings.clone(),
            )?;
            if t_start > 0.0 {
                let mut ck = s.checkpoint();
                ck.time = t_start;
                s = Solver::from_checkpoint(
                    ck,
                    st.law,
                    st.boundaries.clone(),
                    st.settings.clone(),
                )?;
            }
            let rs = RunState {
                scene_path: scene_path.clone(),
                overrides: overrides.clone(),
                scene_sha256: scene_sha.clone(),
                solver: s.checkpoint(),
                pours,
                stage: 0,
                stage_started: false,
                stage_t0: t_start,
                armed: false,
                calm_since: None,
                t_open: None,
                discharge: vec![],
                next_sample: t_start,
                next_output: t_start,
                next_checkpoint: scene
                    .output
                    .checkpoint_interval
                    .map(|c| t_start + c.si)
                    .unwrap_or(f64::MAX),
                snapshots_done: vec![false; scene.output.snapshots.len()],
                stage_ends: vec![],
                wall_time_before: 0.0,
                segment: 0,
                mass_initial,
                particle_steps: 0.0,
                plate_impulse: (0.0, 0.0),
                air: None,
                stream_frames: vec![],
                figures: vec![],
                wall_split: WallSplit::default(),
                frames_written: Some(0),
            };
            (s, rs)
        }
    };

    // Air (only when the scene asks): the gas starts at rest, or from the checkpoint's state.
    if let Some(mut c) =
        crate::air::AirCoupling::for_scene(&scene).map_err(|e| RunError::Unsupported {
            key: "air".into(),
            msg: e.to_string(),
        })?
    {
        if let Some(v) = rs.air.take() {
            let bad = |msg: String| RunError::Checkpoint {
                path: ck_path.clone(),
                msg,
            };
            let st = serde_json::from_value(v).map_err(|e| bad(format!("air state: {e}")))?;
            c.restore(st).map_err(|e| bad(e.to_string()))?;
        }
        solver.set_coupling(Box::new(c));
    }
    let provenance = json!({
        "scene": scene_path.display().to_string(), "scene_sha256": scene_sha,
        "overrides": overrides, "law": st.loaded.law_path.display().to_string(),
        "law_sha256": law_sha, "code_version": crate::code_version(),
    });
    // One series per run: a resumed run appends to it from the checkpoint's frame count
    // (frames written after the checkpoint, by a run killed later, are dropped). A series
    // that is gone, or a checkpoint that does not count frames, starts a new segment file.
    let mut base = out.join(&scene.name);
    let reopened = match rs.frames_written {
        Some(n) if rs.segment > 0 && base.with_extension("h5").exists() => {
            Some(SeriesWriter::reopen(&base, n)?)
        }
        _ => None,
    };
    let mut series = match reopened {
        Some(s) => s,
        None => {
            if rs.segment > 0 {
                base = out.join(format!("{}-resume{}", scene.name, rs.segment));
                if !opts.quiet {
                    eprintln!(
                        "note: {} is not this run's series to append to: frames from t = {:.6} s go to {}",
                        out.join(&scene.name).with_extension("h5").display(),
                        solver.time(),
                        base.with_extension("h5").display()
                    );
                }
            }
            rs.frames_written = Some(0);
            SeriesWriter::create(&base, &provenance.to_string())?
        }
    };
    let slit = slit_of(&scene);
    let z_floor = slit.as_ref().map(|s| s.1);
    let sample_dt = (scene.output.interval.si / 5.0).min(1e-3);
    let has_gates = scene.stages.iter().any(|s| !s.open.is_empty());
    let mut last_ck_wall = std::time::Instant::now();
    // Wall time of the stage in progress is folded into rs.wall_split at every checkpoint
    // and stage end (so a checkpoint carries it).
    let mut stage_mark = std::time::Instant::now();
    for m in super::validate::unreachable_snapshots(&scene) {
        eprintln!("note: {m}");
    }
    // Estimated end for the progress bar: stage caps in order.
    let t_total = super::validate::stages_end(&scene.stages[rs.stage..], rs.stage_t0).0;
    use std::io::IsTerminal;
    let tty = std::io::stderr().is_terminal();
    // Batch jobs (stderr to a file or pipe): plain lines instead of a bar.
    let plain_every =
        (!opts.quiet && !tty && opts.progress_every > 0.0).then_some(opts.progress_every);
    let mut last_line = std::time::Instant::now();
    let t_run0 = solver.time();
    let bar = if opts.quiet || !tty {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:30} {msg} | left {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    };
    let steps0 = solver.steps();
    let mut last_draw = std::time::Instant::now();
    let mut stopped_early = false;
    let mut interrupted = false;
    let vmax = |s: &Solver<AnyLaw>| {
        s.particles()
            .v
            .iter()
            .map(|v| v.norm_squared())
            .fold(0.0, f64::max)
            .sqrt()
    };
    // Kinetic energy of the IPs over M g (z_max - z_min): the DEM heap's rest measure
    // (dem-data/heap: KE below 1e-6 m g z_top). IP masses are equal, so m0 cancels.
    let g_abs = Vector3::from(scene.domain.gravity).norm();
    let energy_ratio = |s: &Solver<AnyLaw>| {
        let p = s.particles();
        if p.is_empty() || g_abs <= 0.0 {
            return f64::INFINITY;
        }
        let ke: f64 = p.v.iter().map(|v| 0.5 * v.norm_squared()).sum();
        let (lo, hi) =
            p.x.iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(x[2]), b.max(x[2]))
                });
        let pe = p.len() as f64 * g_abs * (hi - lo);
        if pe > 0.0 {
            ke / pe
        } else {
            f64::INFINITY
        }
    };

    let plate_wall = first_plate(&scene).and_then(|(n, _, _)| solver.boundaries().wall_index(&n));
    // Cumulative reflection impulse on the plate so far (restored with a checkpoint).
    let mut pen_before = plate_wall
        .and_then(|k| solver.diagnostics().penetration_impulse.get(k).copied())
        .unwrap_or(0.0);
    'stages: while rs.stage < scene.stages.len() {
        let stg = scene.stages[rs.stage].clone();
        // Set on every entry (also on resume): the solver's settings come from the scene.
        solver.set_damping(stg.damping_time.map_or(0.0, |t| 1.0 / t.si))?;
        if !rs.stage_started {
            for g in &stg.open {
                // A gated box opens by losing its side walls (those it built).
                let names: Vec<String> = match scene.geometry.get(g) {
                    Some(crate::scene::schema::Part::Box { gate: true, .. }) => {
                        ["x-", "x+", "y-", "y+"]
                            .iter()
                            .map(|sfx| format!("{g}.{sfx}"))
                            .filter(|n| solver.boundaries().walls.iter().any(|w| &w.name == n))
                            .collect()
                    }
                    _ => vec![g.clone()],
                };
                if names.is_empty() || !names.iter().all(|n| solver.set_wall_enabled(n, false)) {
                    return Err(RunError::Unsupported {
                        key: format!("stages.{}.open", stg.name),
                        msg: format!("no wall named '{g}' was built"),
                    });
                }
                rs.t_open.get_or_insert(solver.time());
            }
            rs.stage_t0 = solver.time();
            rs.stage_started = true;
            rs.armed = false;
            rs.calm_since = None;
            rs.plate_impulse = (0.0, 0.0);
        }
        let mut t_stop = f64::INFINITY;
        if let Some(d) = stg.duration {
            t_stop = t_stop.min(rs.stage_t0 + d.si);
        }
        if let Some(te) = stg.t_end {
            t_stop = t_stop.min(te.si);
        }
        let settle = stg.settle_speed.map(|v| v.si);
        let settle_energy = stg.settle_energy;
        let hold = stg.settle_hold.map_or(0.0, |t| t.si);
        loop {
            let t = solver.time();
            // Bookkeeping at the current state (also at the stage's first state).
            if t >= rs.next_sample - 1e-12 {
                rs.discharge
                    .push((t, discharged_mass(&solver, z_floor, m0)));
                catch_up(&mut rs.next_sample, t, sample_dt);
            }
            if t >= rs.next_output - 1e-12 {
                let w0 = std::time::Instant::now();
                // The stress of the current state (after a pour's new IPs or a gate it is
                // stale until evaluated; the next step reuses this evaluation).
                if let Err(e) = solver.evaluate_if_stale() {
                    bar.finish_and_clear();
                    return Err(save_failure(out, &rs, &scene.name, e));
                }
                frame_fields(
                    &solver,
                    &scene.output.fields,
                    m0,
                    scene.domain.dimension == Dimensionality::TwoD,
                )
                .write(&mut series)?;
                if let (Some(sl), Some(_)) = (&slit, rs.t_open) {
                    let p = solver.particles();
                    let half = 0.5 * (sl.3 - sl.2);
                    rs.stream_frames.push(measure::stream_width(
                        &p.x,
                        &p.v,
                        sl.1,
                        sl.4,
                        half,
                        2.0 * h0,
                        0.05,
                        3,
                    ));
                }
                catch_up(&mut rs.next_output, t, scene.output.interval.si);
                rs.wall_split.output += w0.elapsed().as_secs_f64();
            }
            let t_ref = if has_gates { rs.t_open } else { Some(0.0) };
            if let Some(t_ref) = t_ref {
                for (k, ts) in scene.output.snapshots.iter().enumerate() {
                    if !rs.snapshots_done[k] && t - t_ref >= ts.si - 1e-9 {
                        rs.snapshots_done[k] = true;
                        if !opts.no_figures {
                            let w0 = std::time::Instant::now();
                            let f = out.join(format!("snapshot-{:.3}s.png", ts.si));
                            draw_snapshot(&f, &solver, &scene, h0, t - t_ref, has_gates)?;
                            rs.figures.push(f.display().to_string());
                            rs.wall_split.snapshots += w0.elapsed().as_secs_f64();
                        }
                    }
                }
            }
            let signalled = opts
                .interrupt
                .as_ref()
                .is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed));
            if signalled {
                interrupted = true;
                break 'stages;
            }
            // Without a simulation-time interval, a checkpoint every WALL_CHECKPOINT_S of wall
            // time, so a killed run loses at most that much (a checkpoint changes no state).
            let wall_due = scene.output.checkpoint_interval.is_none()
                && last_ck_wall.elapsed().as_secs_f64()
                    >= opts.checkpoint_wall_s.unwrap_or(WALL_CHECKPOINT_S);
            if wall_due || t >= rs.next_checkpoint - 1e-12 || opts.stop_at.is_some_and(|ts| t >= ts)
            {
                // The stage's share and the segment's wall so far read off one instant (a
                // resumed run's stages must not outgrow its wall time); the segment's wall
                // is added for the checkpoint and removed after it (the write's own time
                // stays in the run's).
                let now = std::time::Instant::now();
                last_ck_wall = now;
                rs.wall_split.stage_now += now.duration_since(stage_mark).as_secs_f64();
                stage_mark = now;
                let seg_wall = now.duration_since(wall_start).as_secs_f64();
                rs.solver = solver.checkpoint();
                rs.air = solver.coupling().and_then(|c| c.save_state());
                rs.wall_time_before += seg_wall;
                rs.frames_written = Some(series.frames());
                write_json(&ck_path, &rs)?;
                rs.wall_split.checkpoint += last_ck_wall.elapsed().as_secs_f64();
                rs.air = None;
                rs.wall_time_before -= seg_wall;
                if let Some(c) = scene.output.checkpoint_interval {
                    catch_up(&mut rs.next_checkpoint, t, c.si);
                }
                if opts.stop_at.is_some_and(|ts| t >= ts) {
                    stopped_early = true;
                    break 'stages;
                }
            }
            // End conditions.
            if t >= t_stop * (1.0 - 1e-12) {
                break;
            }
            if settle.is_some() || settle_energy.is_some() {
                // Calm when every IP is slower than settle_speed, or when the kinetic
                // energy is below settle_energy (either rule, as in the DEM heap runs).
                let calm = settle.is_some_and(|vs| vmax(&solver) <= vs)
                    || settle_energy.is_some_and(|f| energy_ratio(&solver) <= f);
                if !calm {
                    rs.armed = true;
                    rs.calm_since = None;
                } else if rs.armed {
                    let since = *rs.calm_since.get_or_insert(t);
                    if t - since >= hold - 1e-12 {
                        break;
                    }
                }
            }
            if solver.particles().is_empty() {
                break;
            }
            // One step, landing exactly on the stage end.
            let stepped = if t_stop.is_finite() && t + solver.dt_limit() >= t_stop {
                solver.run_until(t_stop)
            } else {
                solver.step().map(|_| ())
            };
            if let Err(e) = stepped {
                bar.finish_and_clear();
                return Err(save_failure(out, &rs, &scene.name, e));
            }
            rs.particle_steps += solver.particles().len() as f64;
            if let Some(k) = plate_wall {
                let dt = solver.time() - t;
                let f: f64 = solver
                    .wall_contacts()
                    .iter()
                    .filter(|wc| wc.wall as usize == k)
                    .map(|wc| wc.normal_force)
                    .sum();
                // Ghost forces over the step, plus the impulse of the IPs the plate reflected.
                let pen = solver
                    .diagnostics()
                    .penetration_impulse
                    .get(k)
                    .copied()
                    .unwrap_or(0.0);
                rs.plate_impulse.0 += f * dt + (pen - pen_before);
                pen_before = pen;
                rs.plate_impulse.1 += dt;
            }
            let t = solver.time();
            let mut added = false;
            let mut ck: Option<Checkpoint> = None;
            for (name, p) in rs.pours.iter_mut() {
                let new = p.emit(t);
                if !new.is_empty() {
                    let rho = rho_of_pour(&scene, name);
                    let c = ck.get_or_insert_with(|| solver.checkpoint());
                    for (x, v) in new {
                        c.state.push(Vector3::from(x), Vector3::from(v), rho);
                    }
                    added = true;
                }
            }
            if added {
                // The solver's per-particle work arrays do not follow `particles_mut` pushes
                // (a permutation at the next rebuild indexes past them), so new IPs go in
                // through a checkpoint: state extended, rates and lists re-derived.
                let mut c = ck.expect("set when added");
                let n = c.state.len();
                c.rates = None;
                c.build = None;
                c.d_prev.resize(n, Matrix3::zeros());
                // Current settings and walls (damping of the stage, gates opened so far),
                // and the air coupling carried across.
                let air = solver.take_coupling();
                let (settings, walls) = (solver.settings().clone(), solver.boundaries().clone());
                solver = Solver::from_checkpoint(c, st.law, walls, settings)?;
                if let Some(a) = air {
                    solver.set_coupling(a);
                }
            }
            if last_draw.elapsed().as_secs_f64() > 0.25 {
                last_draw = std::time::Instant::now();
                let el = wall_start.elapsed().as_secs_f64().max(1e-9);
                let sps = (solver.steps() - steps0) as f64 / el;
                bar.set_position((1000.0 * t / t_total.max(1e-12)).clamp(0.0, 1000.0) as u64);
                bar.set_message(format!(
                    "{} t = {:.4} s, dt = {:.2e} s, {:.0} steps/s, {} IPs",
                    stg.name,
                    t,
                    solver.dt_limit(),
                    sps,
                    solver.particles().len()
                ));
            }
            if let Some(every) = plain_every {
                if last_line.elapsed().as_secs_f64() >= every {
                    last_line = std::time::Instant::now();
                    let el = wall_start.elapsed().as_secs_f64().max(1e-9);
                    let rate = (t - t_run0) / el;
                    let eta = if rate > 0.0 && t_total.is_finite() {
                        format!("{:.0} s", ((t_total - t) / rate).max(0.0))
                    } else {
                        "unknown".to_string()
                    };
                    eprintln!(
                        "{}: stage {} t = {:.4} s of {:.4} s, dt = {:.2e} s, {:.0} steps/s, {} IPs, ETA {eta}",
                        scene.name,
                        stg.name,
                        t,
                        t_total,
                        solver.dt_limit(),
                        (solver.steps() - steps0) as f64 / el,
                        solver.particles().len()
                    );
                }
            }
        }
        rs.stage_ends
            .push((stg.name.clone(), solver.time(), solver.steps()));
        let w = rs.wall_split.stage_now + stage_mark.elapsed().as_secs_f64();
        rs.wall_split.stages.push((stg.name.clone(), w));
        rs.wall_split.stage_now = 0.0;
        stage_mark = std::time::Instant::now();
        rs.stage += 1;
        rs.stage_started = false;
    }
    bar.finish_and_clear();
    // The run's wall time and the open stage's share read off one instant, so a resumed
    // run's stages never sum to more than its wall time.
    let now = std::time::Instant::now();
    let wall = rs.wall_time_before + now.duration_since(wall_start).as_secs_f64();
    let stage_open = now.duration_since(stage_mark).as_secs_f64();
    // A final checkpoint: `--resume` of a finished run is a no-op, and tests compare states.
    rs.solver = solver.checkpoint();
    let mut saved = rs.clone();
    saved.air = solver.coupling().and_then(|c| c.save_state());
    saved.wall_time_before = wall;
    saved.frames_written = Some(series.frames());
    saved.wall_split.stage_now += stage_open;
    let series_path = series.h5_path().to_path_buf();
    series.finish()?;
    // The end figures join the snapshots (the final checkpoint lists only the latter, so a
    // resumed finished run draws the end figures once).
    let mut figures = std::mem::take(&mut rs.figures);
    write_json(&ck_path, &saved)?;
    if interrupted {
        return Err(RunError::Interrupted {
            time: solver.time(),
            checkpoint: ck_path.clone(),
            out: out.clone(),
        });
    }
    if stopped_early {
        return Ok(
            json!({"stopped_at": solver.time(), "checkpoint": ck_path.display().to_string()}),
        );
    }

    // Final bookkeeping: a last discharge sample and frame at the end state.
    let t_end = solver.time();
    if rs.discharge.last().map(|d| d.0) != Some(t_end) {
        rs.discharge
            .push((t_end, discharged_mass(&solver, z_floor, m0)));
    }
    // Re-evaluate once so that wall contacts index the current particle order.
    solver.refresh()?;
    let diag = solver.diagnostics().clone();
    let steps = solver.steps();
    let n_now = solver.particles().len();
    let mass_in = solver.mass_in();
    let mass_out = solver.mass_out();
    let poured: f64 = rs.pours.iter().map(|(_, p)| p.emitted as f64 * p.m0).sum();
    let mass_initial = st.particles.len() as f64 * m0;
    let mut summary = json!({
        "scene": scene.name,
        "wall_time_s": wall,
        "steps": steps,
        "particles": n_now,
        "particles_initial": st.particles.len(),
        "sim_time_s": t_end,
        "particle_steps_per_s": rs.particle_steps / wall.max(1e-12),
        "h0_m": h0,
        "m0_kg": m0,
        "mass_kg": {
            "initial": mass_initial,
            "poured": poured,
            "in_domain": mass_in,
            "out": mass_out,
            "balance_error": mass_in + mass_out - mass_initial - poured,
        },
        "stages": rs.stage_ends.iter().map(|(n, t, k)| json!({"name": n, "end_time_s": t, "end_step": k})).collect::<Vec<_>>(),
        "gate_opened_at_s": rs.t_open,
        "law": {
            "path": st.loaded.law_path.display().to_string(),
            "sha256": law_sha,
            "status": law_status,
            "clamps": diag.eval.law,
            "density_clamps": diag.density_clamps,
            "strain_caps": diag.strain_caps,
        },
        "provenance": {
            "scene": scene_path.display().to_string(),
            "scene_sha256": scene_sha,
            "overrides": overrides,
            "code_version": crate::code_version(),
            "resumed_segments": rs.segment,
        },
        "solver": {
            "rebuilds": diag.rebuilds,
            "penetrations": diag.penetrations,
            "dt_reductions": diag.dt_reductions,
            "messages": diag.messages,
            "max_speed_final_m_per_s": vmax(&solver),
        },
        "outputs": {
            "series": series_path.display().to_string(),
            "xdmf": base.with_extension("xdmf").display().to_string(),
            "checkpoint": ck_path.display().to_string(),
        },
    });
    // Snapshots the run ended before (a stage that ended on its rest rule, or a gate that
    // never opened): said, not silently missing.
    let missed: Vec<String> = scene
        .output
        .snapshots
        .iter()
        .zip(&rs.snapshots_done)
        .filter(|(_, done)| !**done)
        .map(|(ts, _)| {
            format!(
                "output.snapshots: {} s was not written: the run ended at t = {t_end:.4} s{}",
                ts.si,
                match (has_gates, rs.t_open) {
                    (true, Some(t)) => format!(" ({:.4} s after the gate opened)", t_end - t),
                    (true, None) => " before any gate opened".to_string(),
                    _ => String::new(),
                }
            )
        })
        .collect();
    for m in &missed {
        eprintln!("note: {m}");
    }
    summary["snapshots_missed"] = json!(missed);
    // Where the wall time went (wall_* keys: what differs between two runs of one scene).
    let ws = &rs.wall_split;
    let frac = |x: f64| if wall > 0.0 { x / wall } else { 0.0 };
    summary["wall_split_s"] = json!({
        "stages": ws.stages.iter().map(|(n, w)| (n.clone(), json!(w))).collect::<serde_json::Map<_, _>>(),
        "output": ws.output, "checkpoint": ws.checkpoint, "snapshots": ws.snapshots,
    });
    summary["wall_fractions"] = json!({
        "stages": ws.stages.iter().map(|(n, w)| (n.clone(), json!(frac(*w)))).collect::<serde_json::Map<_, _>>(),
        "output": frac(ws.output), "checkpoint": frac(ws.checkpoint), "snapshots": frac(ws.snapshots),
    });
    summary["estimate"] = json!(st.estimate);
    if let Some(c) = solver.coupling() {
        summary["air"] = c.report();
    }
    // Discharge history (CSV) and hopper measurements.
    if let Some((_, zf, x_min, x_max, xc, w)) = &slit {
        // Width of the falling stream against depth below the slit (final state).
        let p = solver.particles();
        let half = 0.5 * (x_max - x_min);
        summary["stream"] = json!({"time_s": t_end, "band_m": 2.0 * h0, "slices":
            measure::stream_width(&p.x, &p.v, *zf, *xc, half, 2.0 * h0, 0.05, 3),
            "frames": rs.stream_frames.len(), "mean_over_frames": measure::mean_stream(&rs.stream_frames)});
        let csv_path = out.join("discharge.csv");
        let mut csv = String::from("time_s,discharged_kg\n");
        for (t, m) in &rs.discharge {
            csv.push_str(&format!("{t},{m}\n"));
        }
        crate::output::atomic::write_file(&csv_path, csv).map_err(io(&csv_path))?;
        let t0 = rs.t_open.unwrap_or(0.0);
        let hist: Vec<(f64, f64)> = rs
            .discharge
            .iter()
            .filter(|d| d.0 >= t0)
            .map(|&(t, m)| (t - t0, m))
            .collect();
        let m_at_open = hist.first().map(|d| d.1).unwrap_or(0.0);
        let ts: Vec<f64> = hist.iter().map(|d| d.0).collect();
        let ms: Vec<f64> = hist.iter().map(|d| d.1 - m_at_open).collect();
        let rate = measure::steady_discharge_rate(&ts, &ms, 0.2, 0.8);
        summary["discharge"] = json!({
            "csv": csv_path.display().to_string(),
            "time_origin": "gate opening",
            "discharged_kg": ms.last().copied().unwrap_or(0.0),
        });
        match &rate {
            Ok(r) => {
                summary["discharge_rate_kg_per_s"] = json!(r.rate_kg_per_s);
                summary["discharge"]["rate"] = json!(r);
            }
            Err(e) => summary["discharge"]["rate_error"] = json!(e.to_string()),
        }
        // Repose angles of the heaps in the final state.
        // The surface of the material at rest: IPs still falling or sliding (the stream, a
        // heap still being fed) are left out, so a stray IP does not define a column's top.
        // Columns one lattice spacing wide: a coarse flank keeps enough points to fit.
        let p = solver.particles();
        let bin_w = h0;
        let v_rest = REST_SPEED_FACTOR * (9.81 * h0).sqrt();
        let resting = |k: &usize| p.v[*k].norm() < v_rest;
        let hop: Vec<(f64, f64)> = (0..p.len())
            .filter(resting)
            .filter(|&k| p.x[k].z >= *zf)
            .map(|k| (p.x[k].x, p.x[k].z))
            .collect();
        let bin: Vec<(f64, f64)> = (0..p.len())
            .filter(resting)
            .filter(|&k| p.x[k].z < *zf)
            .map(|k| (p.x[k].x, p.x[k].z))
            .collect();
        let dom_x = (scene.domain.min[0].si, scene.domain.max[0].si);
        let s_hop = measure::free_surface(&hop, *x_min, *x_max, bin_w);
        let s_bin = measure::free_surface(&bin, dom_x.0, dom_x.1, bin_w);
        let left_edge = xc - w / 2.0;
        let right_edge = xc + w / 2.0;
        let fits: Vec<(
            &str,
            Result<measure::ReposeAngle, MeasureError>,
            &Vec<measure::SurfacePoint>,
        )> = vec![
            (
                "hopper_left",
                measure::repose_angle(&s_hop, *x_min, left_edge, 0.15, 0.85),
                &s_hop,
            ),
            (
                "hopper_right",
                measure::repose_angle(&s_hop, right_edge, *x_max, 0.15, 0.85),
                &s_hop,
            ),
            (
                "bin_left",
                measure::repose_angle(&s_bin, dom_x.0, *xc, 0.15, 0.85),
                &s_bin,
            ),
            (
                "bin_right",
                measure::repose_angle(&s_bin, *xc, dom_x.1, 0.15, 0.85),
                &s_bin,
            ),
        ];
        let mut angles = serde_json::Map::new();
        for (name, f, _) in &fits {
            angles.insert(
                name.to_string(),
                match f {
                    Ok(a) => json!(a),
                    Err(e) => json!({"error": e.to_string()}),
                },
            );
        }
        if let (Ok(a), Ok(b)) = (&fits[2].1, &fits[3].1) {
            // The bin heap has two flanks: its angle is their mean, errors combined.
            let se = 0.5 * (a.stderr_deg.powi(2) + b.stderr_deg.powi(2)).sqrt();
            angles.insert(
                "bin".into(),
                json!({"angle_deg": 0.5 * (a.angle_deg + b.angle_deg), "stderr_deg": se}),
            );
        }
        summary["repose_angles_deg"] = Value::Object(angles);
        summary["repose_experiment_deg"] = json!([28.0, 30.0]);
        if !opts.no_figures {
            let f = out.join("discharge.png");
            plot::line_plot(
                &f,
                "discharged mass",
                "time since gate opening [s]",
                "mass [kg]",
                &[Series {
                    label: "discharged",
                    points: &hist
                        .iter()
                        .map(|&(t, m)| (t, m - m_at_open))
                        .collect::<Vec<_>>(),
                    markers: false,
                    colour: None,
                }],
            )?;
            figures.push(f.display().to_string());
            let f = out.join("free-surface.png");
            let sh: Vec<(f64, f64)> = s_hop.iter().map(|p| (p.x * 1e3, p.z * 1e3)).collect();
            let sb: Vec<(f64, f64)> = s_bin.iter().map(|p| (p.x * 1e3, p.z * 1e3)).collect();
            let mut lines: Vec<(String, Vec<(f64, f64)>)> = vec![];
            for (name, fit, surf) in &fits {
                if let Ok(a) = fit {
                    // The fitted line through the mean of the fitted points.
                    let pts: Vec<&measure::SurfacePoint> = surf
                        .iter()
                        .filter(|p| p.x >= a.x_range.0 && p.x <= a.x_range.1)
                        .collect();
                    let mx = pts.iter().map(|p| p.x).sum::<f64>() / pts.len().max(1) as f64;
                    let mz = pts.iter().map(|p| p.z).sum::<f64>() / pts.len().max(1) as f64;
                    let line = [a.x_range.0, a.x_range.1]
                        .iter()
                        .map(|&x| (x * 1e3, (mz + a.slope * (x - mx)) * 1e3))
                        .collect();
                    lines.push((
                        format!("{name} {:.1}±{:.1}°", a.angle_deg, a.stderr_deg),
                        line,
                    ));
                }
            }
            let mut series_v = vec![
                Series {
                    label: "hopper surface",
                    points: &sh,
                    markers: true,
                    colour: None,
                },
                Series {
                    label: "bin surface",
                    points: &sb,
                    markers: true,
                    colour: None,
                },
            ];
            for (l, pts) in &lines {
                series_v.push(Series {
                    label: l,
                    points: pts,
                    markers: false,
                    colour: None,
                });
            }
            plot::line_plot_with(
                &f,
                "free surface and repose lines",
                "x [mm]",
                "z [mm]",
                &series_v,
                true,
            )?;
            figures.push(f.display().to_string());
        }
    }
    // A released block: the heap left on the floor of each gated box (fixed-base repose
    // test), its surface profile (CSV) and both flanks (fits over 20-80 % of the height each
    // side of the crest, as dem-data/heap/reduce_heap.py does for the DEM heap).
    for (gname, part) in &scene.geometry {
        let crate::scene::schema::Part::Box {
            min,
            max,
            gate: true,
            ..
        } = part
        else {
            continue;
        };
        let (a, c) = (si3(min), si3(max));
        let p = solver.particles();
        let v_rest = REST_SPEED_FACTOR * (9.81 * h0).sqrt();
        let pts: Vec<(f64, f64)> = (0..p.len())
            .filter(|&k| p.v[k].norm() < v_rest && p.x[k].z >= a.z)
            .filter(|&k| p.x[k].x >= a.x && p.x[k].x <= c.x)
            .map(|k| (p.x[k].x, p.x[k].z + 0.5 * h0))
            .collect();
        let surf = measure::free_surface(&pts, a.x, c.x, h0);
        let csv_path = out.join(format!("heap-{gname}-profile.csv"));
        let mut csv = String::from("x_m,z_surface_m\n");
        for q in &surf {
            csv.push_str(&format!("{},{}\n", q.x, q.z - a.z));
        }
        crate::output::atomic::write_file(&csv_path, csv).map_err(io(&csv_path))?;
        let mass_on = pts.len() as f64 * m0;
        let mut h = json!({"profile_csv": csv_path.display().to_string(),
            "surface": "top of the resting IPs: centre + h0/2, above the floor",
            "mass_on_floor_kg": mass_on, "rest_speed_m_per_s": v_rest});
        match measure::heap_flanks(&surf, a.x, c.x, 0.2, 0.8) {
            Ok((l, r, xc, zc)) => {
                h["left"] = json!(l);
                h["right"] = json!(r);
                h["angle_deg"] = json!(0.5 * (l.angle_deg + r.angle_deg));
                h["angle_stderr_deg"] =
                    json!(0.5 * (l.stderr_deg.powi(2) + r.stderr_deg.powi(2)).sqrt());
                h["crest_x_m"] = json!(xc);
                h["height_m"] = json!(zc - a.z);
                if !opts.no_figures {
                    let f = out.join(format!("heap-{gname}.png"));
                    let sp: Vec<(f64, f64)> = surf
                        .iter()
                        .map(|q| (q.x * 1e3, (q.z - a.z) * 1e3))
                        .collect();
                    let line = |fit: &measure::ReposeAngle| -> Vec<(f64, f64)> {
                        let sel: Vec<&measure::SurfacePoint> = surf
                            .iter()
                            .filter(|q| q.x >= fit.x_range.0 && q.x <= fit.x_range.1)
                            .collect();
                        let n = sel.len().max(1) as f64;
                        let mx = sel.iter().map(|q| q.x).sum::<f64>() / n;
                        let mz = sel.iter().map(|q| q.z - a.z).sum::<f64>() / n;
                        [fit.x_range.0, fit.x_range.1]
                            .iter()
                            .map(|&x| (x * 1e3, (mz + fit.slope * (x - mx)) * 1e3))
                            .collect()
                    };
                    let (ll, lr) = (line(&l), line(&r));
                    let (tl, tr) = (
                        format!("left {:.1}±{:.1}°", l.angle_deg, l.stderr_deg),
                        format!("right {:.1}±{:.1}°", r.angle_deg, r.stderr_deg),
                    );
                    plot::line_plot_with(
                        &f,
                        &format!("heap on {gname}: surface and flank fits"),
                        "x [mm]",
                        "z [mm]",
                        &[
                            Series {
                                label: "surface",
                                points: &sp,
                                markers: true,
                                colour: None,
                            },
                            Series {
                                label: &tl,
                                points: &ll,
                                markers: false,
                                colour: None,
                            },
                            Series {
                                label: &tr,
                                points: &lr,
                                markers: false,
                                colour: None,
                            },
                        ],
                        true,
                    )?;
                    figures.push(f.display().to_string());
                }
            }
            Err(e) => h["error"] = json!(e.to_string()),
        }
        summary["heaps"][gname] = h;
    }
    // Pile measurements on the first plate.
    if let Some((pname, c, rp)) = first_plate(&scene) {
        let g = Vector3::from(scene.domain.gravity).norm();
        let p = solver.particles();
        let on: Vec<usize> = (0..p.len())
            .filter(|&i| {
                let x = p.x[i];
                x.z >= c.z && ((x.x - c.x).powi(2) + (x.y - c.y).powi(2)).sqrt() <= rp
            })
            .collect();
        let weight = on.len() as f64 * m0 * g;
        // H: top IP centre above the plate plus half a spacing (the IP's own extent);
        // R: outermost IP centre of the bottom layer plus half a spacing, capped at the plate.
        let top = on.iter().map(|&i| p.x[i].z).fold(c.z, f64::max);
        let height = top - c.z + 0.5 * h0;
        let base_r = on
            .iter()
            .filter(|&&i| p.x[i].z < c.z + 1.5 * h0)
            .map(|&i| ((p.x[i].x - c.x).powi(2) + (p.x[i].y - c.y).powi(2)).sqrt())
            .fold(0.0, f64::max);
        let base_r = (base_r + 0.5 * h0).min(rp);
        let rho_ba = if on.is_empty() {
            0.0
        } else {
            on.iter().map(|&i| p.rho[i]).sum::<f64>() / on.len() as f64
        };
        let k = solver.boundaries().wall_index(&pname).unwrap_or(usize::MAX);
        let forces: Vec<(f64, f64)> = solver
            .wall_contacts()
            .iter()
            .filter(|wc| wc.wall as usize == k && (wc.particle as usize) < p.len())
            .map(|wc| {
                let x = p.x[wc.particle as usize];
                (
                    ((x.x - c.x).powi(2) + (x.y - c.y).powi(2)).sqrt(),
                    wc.normal_force,
                )
            })
            .collect();
        let prof = measure::plate_stress_profile(
            &forces,
            rp / 10.0,
            rp,
            weight,
            height,
            base_r,
            rho_ba,
            g,
        );
        let mut pile = json!({
            "plate": pname,
            "particles_on_plate": on.len(),
            "mass_on_plate_kg": on.len() as f64 * m0,
            "height_m": height,
            "base_radius_m": base_r,
            "mean_bulk_density_kg_per_m3": rho_ba,
            "cone_volume_density_kg_per_m3": on.len() as f64 * m0 / (std::f64::consts::PI * base_r * base_r * height / 3.0),
        });
        match &prof {
            Ok(pr) => {
                pile["profile"] = json!(pr);
                // Instantaneous (end state) and averaged over the final stage: a pile that
                // still rings or creeps has sum m a != 0 at any instant, not on average.
                let (imp, span) = rs.plate_impulse;
                let mean = (span > 0.0).then(|| imp / span);
                pile["mass_balance"] = json!({
                    "plate_force_n": pr.plate_force_n, "weight_n": pr.weight_n,
                    "rel_error": pr.balance_rel_error,
                    "plate_force_mean_n": mean,
                    "rel_error_mean": mean.map(|m| (m - pr.weight_n) / pr.weight_n),
                    "mean_over_s": span,
                    "mean_over_stage": scene.stages.last().map(|s| s.name.clone()),
                });
                if !opts.no_figures {
                    let f = out.join("plate-stress.png");
                    let pts: Vec<(f64, f64)> =
                        pr.bins.iter().map(|b| (b.r_over_r, b.sigma_norm)).collect();
                    // The references of Fig. 6: a cone of the same H and R carrying its
                    // weight by vertical columns, 1 - r/R, whose area mean is 1/3 (any cone's,
                    // whatever its stress distribution: the mass balance).
                    let column = [(0.0, 1.0), (1.0, 0.0)];
                    let third = [(0.0, 1.0 / 3.0), (1.0, 1.0 / 3.0)];
                    let mean = [(0.0, pr.mean_stress_norm), (1.0, pr.mean_stress_norm)];
                    let mean_label = format!("SPH area mean {:.2}", pr.mean_stress_norm);
                    plot::line_plot(
                        &f,
                        "normal stress on the plate",
                        "r / R",
                        "sigma / (rho_ba g H)",
                        &[
                            Series {
                                label: "SPH",
                                points: &pts,
                                markers: true,
                                colour: None,
                            },
                            Series {
                                label: &mean_label,
                                points: &mean,
                                markers: false,
                                colour: None,
                            },
                            Series {
                                label: "cone, vertical columns: 1 - r/R",
                                points: &column,
                                markers: false,
                                colour: None,
                            },
                            Series {
                                label: "cone area mean rho_ba g H / 3",
                                points: &third,
                                markers: false,
                                colour: None,
                            },
                        ],
                    )?;
                    figures.push(f.display().to_string());
                }
            }
            Err(e) => pile["profile_error"] = json!(e.to_string()),
        }
        summary["pile"] = pile;
    }
    summary["figures"] = json!(figures);
    write_json(&out.join("summary.json"), &summary)?;
    Ok(summary)
}

/// IPs slower than this factor times sqrt(g h0) count as at rest for the free surface of a
/// heap (0.2: 0.044 m/s at h0 = 5 mm, 0.026 m/s at 1.67 mm).
const REST_SPEED_FACTOR: f64 = 0.2;

/// The scene's first plate (the pile measurements' plate): name, centre, radius.
fn first_plate(scene: &Scene) -> Option<(String, Vector3<f64>, f64)> {
    scene.geometry.iter().find_map(|(n, p)| match p {
        Part::Plate {
            center, diameter, ..
        } => Some((n.clone(), si3(center), diameter.si / 2.0)),
        _ => None,
    })
}

fn rho_of_pour(scene: &Scene, name: &str) -> f64 {
    match scene.sources.get(name) {
        Some(Source::Pour { packing, .. }) => packing * scene.grains.density.si,
        _ => scene.grains.density.si * 0.6,
    }
}

fn draw_snapshot(
    path: &Path,
    s: &Solver<AnyLaw>,
    scene: &Scene,
    h0: f64,
    t_rel: f64,
    since_gate: bool,
) -> Result<(), RunError> {
    let p = s.particles();
    let h = s.smoothing_lengths();
    let three_d = scene.domain.dimension == Dimensionality::ThreeD;
    let yc = 0.5 * (scene.domain.min[1].si + scene.domain.max[1].si);
    // In 3D a slice through the centre (|y - yc| < 1.5 h0) shows the section, as in Fig. 5.
    let keep: Vec<usize> = (0..p.len())
        .filter(|&i| !three_d || (p.x[i].y - yc).abs() < 1.5 * h0)
        .collect();
    let xz: Vec<(f64, f64)> = keep.iter().map(|&i| (p.x[i].x, p.x[i].z)).collect();
    let hh: Vec<f64> = keep.iter().map(|&i| h[i]).collect();
    let title = if since_gate {
        format!("{}: t = {:.2} s after opening", scene.name, t_rel)
    } else {
        format!("{}: t = {:.2} s", scene.name, t_rel)
    };
    let panel = plot::SnapshotPanel {
        title,
        xz,
        h: hh,
        x_range: (scene.domain.min[0].si, scene.domain.max[0].si),
        z_range: (scene.domain.min[2].si, scene.domain.max[2].si),
        walls: wall_segments(s.boundaries()),
        seed: scene.seed,
    };
    // The panel's data next to its picture: `grainsph compare` lays runs side by side.
    write_json(&path.with_extension("json"), &panel)?;
    plot::snapshot_grid(path, "", &[vec![panel]], 50)?;
    Ok(())
}

/// Lay the snapshots of several run folders side by side (one row per run, one column per
/// snapshot time, Fig. 4 style) from their `snapshot-*.json` panels; returns the figure path.
pub fn compare(dirs: &[PathBuf], out: &Path, title: &str) -> Result<PathBuf, RunError> {
    let mut rows = vec![];
    for d in dirs {
        let mut files: Vec<PathBuf> = std::fs::read_dir(d)
            .map_err(io(d))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.extension().is_some_and(|x| x == "json")
                    && p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("snapshot-"))
            })
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(RunError::Unsupported {
                key: d.display().to_string(),
                msg: "no snapshot-*.json in this folder (run the scene with figures on)".into(),
            });
        }
        let mut row = vec![];
        for f in files {
            let text = std::fs::read_to_string(&f).map_err(io(&f))?;
            let p: plot::SnapshotPanel =
                serde_json::from_str(&text).map_err(|e| RunError::Unsupported {
                    key: f.display().to_string(),
                    msg: format!("not a snapshot panel: {e}"),
                })?;
            row.push(p);
        }
        rows.push(row);
    }
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
    }
    plot::snapshot_grid(out, title, &rows, 50)?;
    Ok(out.to_path_buf())
}

/// A short human report of a summary (what `grainsph run` prints).
pub fn report(s: &Value) -> String {
    if let Some(t) = s.get("stopped_at") {
        return format!("stopped at t = {t} s; checkpoint {}", s["checkpoint"]);
    }
    let mut r = format!(
        "{}: {} steps, {:.4} s simulated in {:.1} s wall ({:.3e} particle-steps/s), {} IPs; mass in {:.6e} kg + out {:.6e} kg",
        s["scene"].as_str().unwrap_or("?"),
        s["steps"],
        s["sim_time_s"].as_f64().unwrap_or(0.0),
        s["wall_time_s"].as_f64().unwrap_or(0.0),
        s["particle_steps_per_s"].as_f64().unwrap_or(0.0),
        s["particles"],
        s["mass_kg"]["in_domain"].as_f64().unwrap_or(0.0),
        s["mass_kg"]["out"].as_f64().unwrap_or(0.0),
    );
    if let Some(q) = s.get("discharge_rate_kg_per_s") {
        r += &format!("\ndischarge rate {q} kg/s");
    }
    if let Some(a) = s.get("repose_angles_deg").and_then(|a| a.as_object()) {
        for (k, v) in a {
            if let Some(d) = v.get("angle_deg") {
                r += &format!(
                    "\nrepose {k}: {:.1} +- {:.1} deg",
                    d.as_f64().unwrap_or(0.0),
                    v["stderr_deg"].as_f64().unwrap_or(0.0)
                );
            }
        }
    }
    if let Some(p) = s.get("pile") {
        r += &format!(
            "\npile: H = {:.4} m, R = {:.4} m, rho_ba = {:.0} kg/m3, plate force / weight - 1 = {}",
            p["height_m"].as_f64().unwrap_or(0.0),
            p["base_radius_m"].as_f64().unwrap_or(0.0),
            p["mean_bulk_density_kg_per_m3"].as_f64().unwrap_or(0.0),
            p["mass_balance"]["rel_error"]
        );
    }
    if let Some(f) = s.get("figures").and_then(|f| f.as_array()) {
        for x in f {
            r += &format!("\nfigure {}", x.as_str().unwrap_or(""));
        }
    }
    r += &format!(
        "\nsummary in {}",
        s["outputs"]["series"]
            .as_str()
            .map(|p| Path::new(p)
                .with_file_name("summary.json")
                .display()
                .to_string())
            .unwrap_or_default()
    );
    r
}
