//! The HDF5 + XDMF particle series (opened or reopened per segment), its frames, the gas
//! series beside it in air runs, and the discharge samples.

use super::state::RunState;
use super::RunError;
use crate::air::AirCoupling;
use crate::law::ConstitutiveLaw;
use crate::output::gas::{CellGrid, GasFrame, GasSeriesWriter};
use crate::output::particles::{Frame, SeriesWriter};
use crate::output::OutputError;
use crate::sph::Solver;
use nalgebra::Matrix3;
use std::path::{Path, PathBuf};

/// The requested fields of the current state, for the particle series.
pub(super) fn frame_fields<L: ConstitutiveLaw>(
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
    // The stress array is from the last evaluation (made current by `evaluate_if_stale`
    // before the frame); should it not cover every IP, the frame leaves the stress (and what
    // derives from it) out rather than misalign or pad.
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

/// One particle frame's data (empty vectors: not written).
pub(super) struct FrameData {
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
    pub(super) fn write(&self, w: &mut SeriesWriter) -> Result<(), OutputError> {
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

/// Mass past the slit floor (below it, or out of the domain), kg.
pub(super) fn discharged_mass<L: ConstitutiveLaw>(
    s: &Solver<L>,
    z_floor: Option<f64>,
    m0: f64,
) -> f64 {
    match z_floor {
        // Material below the slit floor has passed the slit (nothing climbs back up), plus
        // whatever has left the domain.
        Some(z) => m0 * s.particles().x.iter().filter(|x| x.z < z).count() as f64 + s.mass_out(),
        None => s.mass_out(),
    }
}

/// The particle series `OUT/NAME.h5` of this segment (and the path without extension):
/// `provenance` is its root attribute (JSON); `t_now` the segment's start, s.
pub(super) fn open_series(
    out: &Path,
    name: &str,
    rs: &mut RunState,
    provenance: &str,
    quiet: bool,
    t_now: f64,
) -> Result<(SeriesWriter, PathBuf), RunError> {
    // One series per run: a resumed run appends to it from the checkpoint's frame count
    // (frames written after the checkpoint, by a run killed later, are dropped). A series
    // that is gone, or a checkpoint that does not count frames, starts a new segment file.
    let mut base = out.join(name);
    let reopened = match rs.frames_written {
        Some(n) if rs.segment > 0 && base.with_extension("h5").exists() => {
            Some(SeriesWriter::reopen(&base, n)?)
        }
        _ => None,
    };
    let series = match reopened {
        Some(s) => s,
        None => {
            if rs.segment > 0 {
                base = out.join(format!("{}-resume{}", name, rs.segment));
                if !quiet {
                    eprintln!(
                        "note: {} is not this run's series to append to: frames from t = {:.6} s go to {}",
                        out.join(name).with_extension("h5").display(),
                        t_now,
                        base.with_extension("h5").display()
                    );
                }
            }
            rs.frames_written = Some(0);
            SeriesWriter::create(&base, provenance)?
        }
    };
    Ok((series, base))
}

/// The air coupling of the solver, when the scene has air.
pub(super) fn air_of<L: ConstitutiveLaw>(s: &Solver<L>) -> Option<&AirCoupling> {
    s.coupling()
        .and_then(|c| c.as_any())
        .and_then(|a| a.downcast_ref::<AirCoupling>())
}

/// The gas series' grid: the air coupling's.
fn cell_grid(air: &AirCoupling) -> CellGrid {
    let g = air.grid();
    CellGrid {
        n: g.n,
        d: g.d,
        lo: g.lo,
    }
}

/// The gas series of this segment beside the particle series (None without air):
/// `OUT/NAME-gas.h5`, reopened by a resumed run at the checkpoint's gas frame count as the
/// particle series is; one that is gone (or a checkpoint that does not count gas frames)
/// starts a new segment file `OUT/NAME-resumeK-gas.h5`.
pub(super) fn open_gas_series<L: ConstitutiveLaw>(
    out: &Path,
    name: &str,
    rs: &mut RunState,
    solver: &Solver<L>,
    ambient_pa: f64,
    provenance: &str,
    quiet: bool,
) -> Result<Option<GasSeriesWriter>, RunError> {
    let Some(air) = air_of(solver) else {
        return Ok(None);
    };
    let grid = cell_grid(air);
    let base = out.join(format!("{name}-gas"));
    if let Some(n) = rs.gas_frames_written {
        if rs.segment > 0 && base.with_extension("h5").exists() {
            return Ok(Some(GasSeriesWriter::reopen(&base, grid, n)?));
        }
    }
    let base = if rs.segment > 0 {
        let b = out.join(format!("{name}-resume{}-gas", rs.segment));
        if !quiet {
            eprintln!(
                "note: {} is not this run's gas series to append to: gas frames from t = {:.6} s go to {}",
                base.with_extension("h5").display(),
                solver.time(),
                b.with_extension("h5").display()
            );
        }
        b
    } else {
        base
    };
    rs.gas_frames_written = Some(0);
    Ok(Some(GasSeriesWriter::create(
        &base, grid, provenance, ambient_pa,
    )?))
}

/// Write the gas fields of the current state as the frame at `time` (the particle frame's).
pub(super) fn write_gas_frame(
    w: &mut GasSeriesWriter,
    air: &AirCoupling,
    time: f64,
) -> Result<(), OutputError> {
    let gas = &air.gas;
    let velocity = gas.cell_velocity();
    w.write(&GasFrame {
        time,
        gas_time: air.fields_time().unwrap_or(time),
        pressure: &gas.p,
        voidage: &gas.phi,
        velocity: &velocity,
    })
}
