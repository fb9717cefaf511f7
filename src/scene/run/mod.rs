//! The scene runner behind `grainsph run`: builds particles, walls and solver settings from a
//! loaded scene, runs its stages with a progress bar, writes the HDF5 + XDMF series, snapshots,
//! checkpoints, the measurements and `summary.json`. Layout of the outputs: `docs/scenes.md`.

mod figures;
mod frames;
mod setup;
mod stages;
mod state;
mod walls;

pub use figures::compare;
pub use setup::{setup, Setup};

use super::SceneError;
use crate::law::file::{sha256_file, sha256_hex, LawFileError};
use crate::law::AnyLaw;
use crate::measure::{self, MeasureError};
use crate::output::particles::SeriesWriter;
use crate::output::OutputError;
use crate::plot::{self, PlotError, Series};
use crate::sph::{Solver, SphError};
use frames::discharged_mass;
use nalgebra::Vector3;
use serde_json::{json, Value};
use setup::rho_of_pour;
use stages::{max_speed, run_stages, LoopEnd, StageCtx};
use state::{RunState, WallSplit};
use std::path::{Path, PathBuf};
use walls::{first_plate, slit_of};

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
    let cx = StageCtx {
        opts,
        out,
        ck_path: &ck_path,
        scene: &scene,
        law: st.law,
        m0,
        h0,
        slit: &slit,
        z_floor,
        sample_dt,
        has_gates,
        wall_start,
    };
    let (end, stage_mark) = run_stages(&cx, &mut solver, &mut rs, &mut series)?;
    let (interrupted, stopped_early) = (end == LoopEnd::Interrupted, end == LoopEnd::Stopped);
    let wall = rs.wall_time_before + wall_start.elapsed().as_secs_f64();
    // A final checkpoint: `--resume` of a finished run is a no-op, and tests compare states.
    rs.solver = solver.checkpoint();
    let mut saved = rs.clone();
    saved.air = solver.coupling().and_then(|c| c.save_state());
    saved.wall_time_before = wall;
    saved.frames_written = Some(series.frames());
    saved.wall_split.stage_now += stage_mark.elapsed().as_secs_f64();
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
            "max_speed_final_m_per_s": max_speed(&solver),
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
