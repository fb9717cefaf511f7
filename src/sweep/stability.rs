//! The stability map (`grainsph stability`): a small 2D block of beads in a closed box
//! (`examples/stability/block.toml`), pushed to the extremes one parameter at a time —
//! packing from very loose to beyond rho_max, impact speed, resolution, Courant number, a
//! fixed dt beyond the limit with `dt_policy = unchecked`, locked-in shear strain beyond the
//! law's fitted range. Each cell either completes (its mass and energy errors measured) or
//! stops with the solver's diagnosis and a checkpoint of the last good state.
//!
//! Energy: E = kinetic + potential + the volumetric elastic energy of the state equation,
//! sum m0 u(rho) with u(rho) = integral from rho_0 to rho of P(r)/r^2 dr (the work of the
//! pressure per unit mass; the deviatoric elastic energy is not counted). A dissipative
//! granular material can only lose E; the cell reports the largest gain max_t E(t) - E(0)
//! relative to E_ref = |E_kin(0)| + M g H_block + |U(0)|, and is `unbounded` when it exceeds
//! [`ENERGY_TOLERANCE`] or when mass left the closed box.

use super::plots::{grid, Cell};
use super::{io, SweepError};
use crate::law::AnyLaw;
use crate::law::ConstitutiveLaw;
use crate::scene::run::{setup, Setup};
use crate::sph::{DtMode, DtPolicy, Solver, SphError};
use nalgebra::Matrix3;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// Largest relative energy gain of a completed cell still counted as bounded: the
/// deviatoric elastic energy stored in a sheared or compressed packing, which E does not
/// count, may be released as kinetic energy; 5 % of E_ref leaves room for it.
pub const ENERGY_TOLERANCE: f64 = 0.05;

/// Step cap of one cell (a cell that reaches it is `unfinished`, reported as `error`).
pub const MAX_STEPS: u64 = 200_000;

/// What one cell changes relative to the base scene.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum Change {
    /// Fill packing fraction (rho = packing x rho_p).
    Packing(f64),
    /// Initial downward speed of the whole block at the floor, m/s (impact from
    /// H = v^2 / 2g).
    Impact(f64),
    /// IP spacing h0, m.
    H0(f64),
    /// Courant number of the adaptive step.
    Courant(f64),
    /// Fixed dt as a multiple of the initial stability limit, `dt_policy = unchecked`.
    DtFactor(f64),
    /// Initial shear strain E_xz = E_zx of every IP (the law's fitted |E| range ends near
    /// 0.55).
    Shear(f64),
}

/// One cell of the map.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CellSpec {
    /// Study (row) name.
    pub row: &'static str,
    /// Label of the value (column).
    pub label: String,
    /// The change.
    pub change: Change,
}

/// The default map: six studies of five to seven cells.
pub fn default_cells() -> Vec<CellSpec> {
    let mut c = vec![];
    let mut add =
        |row: &'static str, label: String, change: Change| c.push(CellSpec { row, label, change });
    for p in [0.40, 0.50, 0.60, 0.65, 0.665, 0.70] {
        add("packing", format!("phi = {p}"), Change::Packing(p));
    }
    for v in [0.5f64, 2.0, 5.0, 10.0, 20.0, 40.0] {
        add(
            "impact",
            format!("{v} m/s (H {:.2} m)", v * v / (2.0 * 9.81)),
            Change::Impact(v),
        );
    }
    for h in [20.0, 10.0, 5.0, 2.0, 1.0, 0.5] {
        add("resolution", format!("h0 = {h} mm"), Change::H0(h * 1e-3));
    }
    for k in [0.05, 0.1, 0.3, 0.6, 1.0, 1.5] {
        add("courant", format!("k = {k}"), Change::Courant(k));
    }
    for f in [0.5, 1.0, 2.0, 5.0, 20.0] {
        add("fixed dt", format!("{f} x limit"), Change::DtFactor(f));
    }
    for s in [0.2, 0.55, 1.0, 2.0, 5.0, 12.0] {
        add("shear strain", format!("E_xz = {s}"), Change::Shear(s));
    }
    c
}

/// Result of one cell.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CellResult {
    /// The cell.
    pub spec: CellSpec,
    /// `ok`, `unbounded` (completed, energy gain or escaped mass beyond tolerance),
    /// `unstable` (watchdog), `refused` (settings or dt refused), `error` (other, or the step
    /// cap).
    pub outcome: String,
    /// Diagnosis or error message.
    pub diagnosis: String,
    /// Watchdog quantity (unstable cells).
    pub quantity: Option<String>,
    /// Failure checkpoint written (unstable cells).
    pub checkpoint: Option<String>,
    /// Steps taken.
    pub steps: u64,
    /// IPs.
    pub particles: usize,
    /// Simulated time reached, s.
    pub time: f64,
    /// (mass in box + mass out - initial) / initial.
    pub mass_error: f64,
    /// Mass that left the closed box / initial (wall crossing).
    pub mass_escaped: f64,
    /// max_t (E(t) - E(0)) / E_ref.
    pub energy_gain: f64,
    /// (E(end) - E(0)) / E_ref (negative: dissipated).
    pub energy_change: f64,
    /// Largest density reached / rho_max.
    pub rho_max_ratio: f64,
    /// Law clamp counts (strain, density, rate, yield cap) at the end.
    pub law_clamps: [u64; 4],
    /// Solver density clamps.
    pub density_clamps: u64,
    /// Wall time, s.
    pub wall_s: f64,
}

/// Options of `grainsph stability`.
#[derive(Debug, Clone)]
pub struct StabilityOptions {
    /// Base scene (default `examples/stability/block.toml`).
    pub scene: PathBuf,
    /// Law file replacing the scene's.
    pub law: Option<PathBuf>,
    /// Output folder.
    pub out: PathBuf,
    /// Simulated time per cell, s.
    pub duration: f64,
    /// Only the cells whose row is in this list (empty: all).
    pub rows: Vec<String>,
    /// No progress bar.
    pub quiet: bool,
}

/// Volumetric elastic energy per unit mass u(rho) = integral of P/r^2 from rho_0, J/kg, by
/// the trapezoid rule on a table (256 intervals to rho).
fn elastic_energy(law: &impl ConstitutiveLaw, rho: f64) -> f64 {
    // The solver evaluates the law at most at its density clamp (0.995 rho_max by default):
    // beyond it the pressure does no further work.
    let rho = rho.min(law.rho_max() * (1.0 - crate::sph::Settings::default().rho_max_margin));
    let r0 = law.rho_0();
    if rho <= r0 {
        return 0.0;
    }
    let n = 256;
    let dr = (rho - r0) / n as f64;
    let g = |r: f64| law.pressure(r) / (r * r);
    let mut s = 0.5 * (g(r0) + g(rho));
    for k in 1..n {
        s += g(r0 + k as f64 * dr);
    }
    s * dr
}

fn energy(s: &Solver<AnyLaw>, m0: f64, g: nalgebra::Vector3<f64>) -> f64 {
    let p = s.particles();
    let law = s.law();
    (0..p.len())
        .map(|i| {
            m0 * (0.5 * p.v[i].norm_squared() - g.dot(&p.x[i]) + elastic_energy(law, p.rho[i]))
        })
        .sum()
}

/// Build a cell's set-up: the base scene with the cell's overrides, then its particle and
/// settings changes.
fn cell_setup(base: &Path, law: Option<&Path>, c: &CellSpec) -> Result<Setup, String> {
    let mut ov: Vec<String> = vec![];
    if let Some(l) = law {
        let abs = std::path::absolute(l).unwrap_or_else(|_| l.to_path_buf());
        ov.push(format!(
            "grains.law={}",
            toml::Value::String(abs.display().to_string())
        ));
    }
    match c.change {
        Change::Packing(p) => ov.push(format!("sources.block.packing={p}")),
        Change::H0(h) => ov.push(format!("resolution.h0={h}")),
        Change::Courant(k) => ov.push(format!("solver.courant={k}")),
        _ => {}
    }
    let loaded = crate::scene::load(base, &ov).map_err(|e| e.to_string())?;
    let mut st = setup(loaded).map_err(|e| e.to_string())?;
    match c.change {
        Change::Impact(v) => {
            for vi in st.particles.v.iter_mut() {
                vi.z = -v;
            }
            // The watchdog's speed limit covers the energy the impact starts with.
            st.settings.watchdog = crate::scene::run::watchdog_for(&st.loaded.scene, v);
        }
        Change::Shear(s) => {
            let e = Matrix3::new(0.0, 0.0, s, 0.0, 0.0, 0.0, s, 0.0, 0.0);
            for ei in st.particles.e.iter_mut() {
                *ei = e;
            }
        }
        _ => {}
    }
    Ok(st)
}

/// Run one cell; a failing cell writes `dir/failure-checkpoint.json` (the solver's
/// checkpoint of the start of the failing step) and `dir/diagnosis.json`.
pub fn run_cell(
    base: &Path,
    law: Option<&Path>,
    c: &CellSpec,
    duration: f64,
    dir: &Path,
) -> Result<CellResult, SweepError> {
    let t_wall = std::time::Instant::now();
    let mut r = CellResult {
        spec: c.clone(),
        outcome: "ok".into(),
        diagnosis: String::new(),
        quantity: None,
        checkpoint: None,
        steps: 0,
        particles: 0,
        time: 0.0,
        mass_error: 0.0,
        mass_escaped: 0.0,
        energy_gain: 0.0,
        energy_change: 0.0,
        rho_max_ratio: 0.0,
        law_clamps: [0; 4],
        density_clamps: 0,
        wall_s: 0.0,
    };
    let refused = |r: &mut CellResult, msg: String| {
        r.outcome = "refused".into();
        r.diagnosis = msg;
    };
    let st = match cell_setup(base, law, c) {
        Ok(s) => s,
        Err(msg) => {
            refused(&mut r, msg);
            return Ok(r);
        }
    };
    let m0 = st.m0;
    let g = st.settings.gravity;
    let mut settings = st.settings.clone();
    let n0 = st.particles.len();
    r.particles = n0;
    let mass0 = n0 as f64 * m0;
    let mut z_lo = f64::INFINITY;
    let mut z_hi = f64::NEG_INFINITY;
    for x in &st.particles.x {
        z_lo = z_lo.min(x.z);
        z_hi = z_hi.max(x.z);
    }
    let make = |settings: crate::sph::Settings| {
        Solver::new(
            st.particles.clone(),
            st.law,
            st.boundaries.clone(),
            settings,
        )
    };
    let solver = match c.change {
        Change::DtFactor(f) => make(settings.clone()).and_then(|s| {
            settings.dt = DtMode::Fixed(f * s.dt_limit());
            settings.dt_policy = DtPolicy::Unchecked;
            make(settings.clone())
        }),
        // The solver caps a stored strain at the law's fitted range by default, which would
        // erase a locked-in strain at the first step: the strain study runs with an unbounded
        // memory, so that the cell probes the watchdog's strain limit as it did.
        Change::Shear(_) => {
            settings.strain_memory = crate::sph::StrainMemory::Unbounded;
            make(settings.clone())
        }
        _ => make(settings.clone()),
    };
    let mut solver = match solver {
        Ok(s) => s,
        Err(e) => {
            refused(&mut r, e.to_string());
            return Ok(r);
        }
    };
    let e0 = energy(&solver, m0, g);
    let u0: f64 = (0..n0)
        .map(|i| m0 * elastic_energy(solver.law(), solver.particles().rho[i]))
        .sum();
    let k0 = solver.particles().kinetic_energy(m0);
    let e_ref = k0.abs() + mass0 * g.norm() * (z_hi - z_lo).max(st.h0) + u0.abs();
    let rho_max = solver.law().rho_max();
    let mut e_max = e0;
    let mut rho_peak = solver.particles().rho.iter().fold(0.0f64, |a, &b| a.max(b));
    let failure = loop {
        if solver.time() >= duration * (1.0 - 1e-12) {
            break None;
        }
        if solver.steps() >= MAX_STEPS {
            r.outcome = "error".into();
            r.diagnosis = format!(
                "unfinished: step cap {MAX_STEPS} reached at t = {:.4e} s (dt {:.2e} s)",
                solver.time(),
                solver.dt_limit()
            );
            break None;
        }
        let res = if solver.time() + solver.dt_limit() >= duration {
            solver.run_until(duration)
        } else {
            solver.step().map(|_| ())
        };
        if let Err(e) = res {
            break Some(e);
        }
        e_max = e_max.max(energy(&solver, m0, g));
        rho_peak = solver
            .particles()
            .rho
            .iter()
            .fold(rho_peak, |a, &b| a.max(b));
    };
    r.steps = solver.steps();
    r.time = solver.time();
    r.rho_max_ratio = rho_peak / rho_max;
    let d = solver.diagnostics();
    r.law_clamps = [
        d.eval.law.strain,
        d.eval.law.density,
        d.eval.law.rate,
        d.eval.law.yield_cap,
    ];
    r.density_clamps = d.density_clamps;
    r.mass_error = (solver.mass_in() + solver.mass_out() - mass0) / mass0;
    r.mass_escaped = solver.mass_out() / mass0;
    r.energy_gain = (e_max - e0) / e_ref;
    r.energy_change = (energy(&solver, m0, g) - e0) / e_ref;
    match failure {
        None => {
            if r.outcome == "ok"
                && (r.energy_gain > ENERGY_TOLERANCE
                    || r.mass_escaped > 0.0
                    || r.mass_error.abs() > 1e-12)
            {
                r.outcome = "unbounded".into();
            }
        }
        Some(SphError::Unstable {
            diagnosis,
            checkpoint,
        }) => {
            std::fs::create_dir_all(dir).map_err(io(dir))?;
            let ck = dir.join("failure-checkpoint.json");
            let text = serde_json::to_string(&*checkpoint).unwrap_or_default();
            crate::output::atomic::write_file(&ck, text).map_err(io(&ck))?;
            let dj = dir.join("diagnosis.json");
            let text = serde_json::to_string_pretty(&json!({
                "diagnosis": &*diagnosis, "message": diagnosis.to_string(),
                "checkpoint": ck.display().to_string(),
            }))
            .unwrap_or_default();
            crate::output::atomic::write_file(&dj, text).map_err(io(&dj))?;
            r.outcome = "unstable".into();
            r.quantity = Some(format!("{:?}", diagnosis.quantity));
            r.diagnosis = diagnosis.to_string();
            r.checkpoint = Some(ck.display().to_string());
        }
        Some(e @ (SphError::TimeStepTooLarge { .. } | SphError::Setting { .. })) => {
            refused(&mut r, e.to_string())
        }
        Some(e) => {
            r.outcome = "error".into();
            r.diagnosis = e.to_string();
        }
    }
    r.wall_s = t_wall.elapsed().as_secs_f64();
    Ok(r)
}

fn cell_dir(c: &CellSpec) -> String {
    let lab: String = c
        .label
        .chars()
        .map(|ch| {
            if ch.is_ascii_alphanumeric() || ch == '.' {
                ch
            } else {
                '_'
            }
        })
        .collect();
    format!("{}_{}", c.row.replace(' ', "-"), lab)
}

fn note(r: &CellResult) -> String {
    match r.outcome.as_str() {
        "ok" | "unbounded" => format!("dE {:+.1e} {}st", r.energy_gain, r.steps),
        "unstable" => format!(
            "{} at step {}",
            r.quantity.as_deref().unwrap_or("?"),
            r.steps
        ),
        _ => r.diagnosis.chars().take(22).collect(),
    }
}

/// Run the map: every cell, then `stability.csv`, `stability.md`, `stability.json` and
/// `stability-map.png` in `OUT`. Returns the JSON.
pub fn stability(opts: &StabilityOptions) -> Result<Value, SweepError> {
    std::fs::create_dir_all(&opts.out).map_err(io(&opts.out))?;
    let cells: Vec<CellSpec> = default_cells()
        .into_iter()
        .filter(|c| opts.rows.is_empty() || opts.rows.iter().any(|r| r == c.row))
        .collect();
    let bar = if opts.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(cells.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} cells | {elapsed} | {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    };
    let mut results = vec![];
    for c in &cells {
        bar.set_message(format!("{} {}", c.row, c.label));
        let dir = opts.out.join("cells").join(cell_dir(c));
        results.push(run_cell(
            &opts.scene,
            opts.law.as_deref(),
            c,
            opts.duration,
            &dir,
        )?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let mut w = csv::Writer::from_writer(vec![]);
    let _ = w.write_record([
        "row",
        "cell",
        "outcome",
        "quantity",
        "steps",
        "particles",
        "time_s",
        "mass_error",
        "mass_escaped",
        "energy_gain",
        "energy_change",
        "rho_max_ratio",
        "law_strain_clamps",
        "law_density_clamps",
        "law_yield_cap_clamps",
        "density_clamps",
        "wall_s",
        "diagnosis",
        "checkpoint",
    ]);
    let mut md = String::from(
        "| study | cell | outcome | steps | IPs | t reached s | mass error | energy gain | energy change | max rho / rho_max | strain clamps | diagnosis |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in &results {
        let _ = w.write_record([
            r.spec.row.to_string(),
            r.spec.label.clone(),
            r.outcome.clone(),
            r.quantity.clone().unwrap_or_default(),
            r.steps.to_string(),
            r.particles.to_string(),
            format!("{:.6e}", r.time),
            format!("{:.3e}", r.mass_error),
            format!("{:.3e}", r.mass_escaped),
            format!("{:.3e}", r.energy_gain),
            format!("{:.3e}", r.energy_change),
            format!("{:.4}", r.rho_max_ratio),
            r.law_clamps[0].to_string(),
            r.law_clamps[1].to_string(),
            r.law_clamps[3].to_string(),
            r.density_clamps.to_string(),
            format!("{:.2}", r.wall_s),
            r.diagnosis.clone(),
            r.checkpoint.clone().unwrap_or_default(),
        ]);
        let diag: String = r.diagnosis.chars().take(140).collect();
        md += &format!(
            "| {} | {} | {} | {} | {} | {:.4} | {:.0e} | {:+.2e} | {:+.2e} | {:.4} | {} | {} |\n",
            r.spec.row,
            r.spec.label,
            r.outcome,
            r.steps,
            r.particles,
            r.time,
            r.mass_error,
            r.energy_gain,
            r.energy_change,
            r.rho_max_ratio,
            r.law_clamps[0],
            diag.replace('|', "/")
        );
    }
    let csv_path = opts.out.join("stability.csv");
    let csv_text = String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default();
    crate::output::atomic::write_file(&csv_path, csv_text).map_err(io(&csv_path))?;
    let md_path = opts.out.join("stability.md");
    crate::output::atomic::write_file(&md_path, &md).map_err(io(&md_path))?;
    let png = opts.out.join("stability-map.png");
    let gc: Vec<Cell> = results
        .iter()
        .map(|r| Cell {
            row: r.spec.row.to_string(),
            col: r.spec.label.clone(),
            outcome: r.outcome.clone(),
            note: note(r),
        })
        .collect();
    grid(
        &png,
        &format!(
            "stability map: {} ({} s per cell)",
            opts.scene.display(),
            opts.duration
        ),
        &gc,
    )?;
    let v = json!({
        "scene": opts.scene.display().to_string(),
        "duration_s": opts.duration,
        "energy_tolerance": ENERGY_TOLERANCE,
        "cells": results,
        "tables": {"csv": csv_path.display().to_string(), "md": md_path.display().to_string()},
        "figure": png.display().to_string(),
        "code_version": crate::code_version(),
    });
    let js = opts.out.join("stability.json");
    crate::output::atomic::write_file(&js, serde_json::to_string_pretty(&v).unwrap_or_default())
        .map_err(io(&js))?;
    Ok(v)
}

/// What `grainsph stability` prints: the markdown table and where the files are.
pub fn report(v: &Value) -> String {
    let md = v["tables"]["md"].as_str().unwrap_or("");
    let mut s = std::fs::read_to_string(md).unwrap_or_default();
    s += &format!("\nmap {}\n", v["figure"].as_str().unwrap_or(""));
    s
}
