//! `grainsph bench-air`: the gas pressure solve with both preconditioners (MIC(0) and the
//! multigrid V-cycle) side by side, on hopper-shaped grids: a slab of cells of 1.25 mm, a
//! slit floor (blocked faces) at 60 % of the height with a slit of a quarter of the width, a
//! packed bed above it (voidage 0.4 +- 0.02, drag coefficient 5e4 kg/(m^3 s) on its faces,
//! as the Wen-Yu law gives for 200 um beads), air below, walls and an open top (the
//! Table-1 hopper's closed bin). Each gas step of 0.1 ms gets a fresh pseudo-random solid
//! flux in the bed (fixed seed) and warm-starts from the last pressure, as in a run; both
//! preconditioners see the same sequence. The first solve (cold start) is not timed.

use nalgebra::Vector3;

use super::config::{AirConfig, PressureSolver};
use super::gas::Gas;
use super::AirError;

/// One grid and preconditioner.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AirBenchResult {
    /// Cells per axis.
    pub grid: [usize; 3],
    /// `mic0` or `multigrid`.
    pub solver: String,
    /// Timed solves.
    pub solves: usize,
    /// Mean CG iterations per solve.
    pub iterations_per_solve: f64,
    /// Largest iteration count of a solve.
    pub max_iterations: usize,
    /// Mean wall time per solve (preconditioner set-up and CG), ms.
    pub ms_per_solve: f64,
    /// Largest final relative residual.
    pub max_residual: f64,
    /// Largest |p - p_mic0| / max |p_mic0| after the last solve (0 for MIC(0) itself).
    pub pressure_difference: f64,
}

/// The benchmark gas of `n` cells.
fn hopper_gas(n: [usize; 3], solver: PressureSolver, tol: f64) -> Result<Gas, AirError> {
    let cell = 1.25e-3;
    let mut cfg = AirConfig::air(cell);
    cfg.pressure_solver = solver;
    cfg.tolerance = tol;
    cfg.max_iterations = 20_000;
    let hi = [n[0] as f64 * cell, n[1] as f64 * cell, n[2] as f64 * cell];
    let mut gas = Gas::new(&cfg, [0.0; 3], hi, false, Vector3::new(0.0, 0.0, -9.81))?;
    let g = gas.grid.clone();
    // The floor on a plane that is a multiple of 8 cells where the grid allows (as the
    // Table-1 floor, 120 cells up, and the preview's, 60): kept by the coarse levels.
    let step = [8, 4, 2, 1]
        .into_iter()
        .find(|s| n[2] % s == 0)
        .unwrap_or(1);
    let kf = step * (0.6 * n[2] as f64 / step as f64).round() as usize;
    let kb = (0.93 * n[2] as f64).round() as usize;
    let (s0, s1) = (3 * n[0] / 8, 5 * n[0] / 8);
    for f in g.plane_faces(2, kf) {
        if f[0] < s0 || f[0] >= s1 {
            gas.blocked[2][g.face(2, f)] = true;
        }
    }
    let mut rnd = Noise::seeded(7);
    for k2 in 0..n[2] {
        for k1 in 0..n[1] {
            for k0 in 0..n[0] {
                let bed = k2 >= kf && k2 < kb;
                gas.phi[g.cell([k0, k1, k2])] = if bed { 0.4 + 0.04 * rnd.next() } else { 1.0 };
            }
        }
    }
    for a in 0..3 {
        let m = g.fdims(a);
        for k2 in 0..m[2] {
            for k1 in 0..m[1] {
                for k0 in 0..m[0] {
                    let f = [k0, k1, k2];
                    if gas.active(a, f) && k2 > kf && k2 < kb {
                        gas.k[a][g.face(a, f)] = 5e4;
                    }
                }
            }
        }
    }
    Ok(gas)
}

/// Reproducible pseudo-random numbers in [-0.5, 0.5).
struct Noise(rand_chacha::ChaCha8Rng);
impl Noise {
    fn seeded(seed: u64) -> Self {
        use rand::SeedableRng;
        Noise(rand_chacha::ChaCha8Rng::seed_from_u64(seed))
    }
    fn next(&mut self) -> f64 {
        use rand::Rng;
        self.0.gen_range(-0.5..0.5)
    }
}

/// Fresh solid flux in the bed (the same sequence for every preconditioner).
fn stir(gas: &mut Gas, rnd: &mut Noise) {
    let g = gas.grid.clone();
    for a in 0..3 {
        let m = g.fdims(a);
        for k2 in 0..m[2] {
            for k1 in 0..m[1] {
                for k0 in 0..m[0] {
                    let f = [k0, k1, k2];
                    let i = g.face(a, f);
                    gas.js[a][i] = if gas.k[a][i] > 0.0 {
                        0.02 * rnd.next()
                    } else {
                        0.0
                    };
                }
            }
        }
    }
}

/// Run `solves` timed solves per grid and preconditioner; returns the results and a table.
pub fn run(grids: &[[usize; 3]], solves: usize) -> Result<(Vec<AirBenchResult>, String), AirError> {
    let tol = AirConfig::air(1e-3).tolerance;
    let mut out = Vec::new();
    for &n in grids {
        let mut p_ref: Vec<f64> = Vec::new();
        for solver in [PressureSolver::Mic0, PressureSolver::Multigrid] {
            let mut gas = hopper_gas(n, solver, tol)?;
            let mut rnd = Noise::seeded(11);
            stir(&mut gas, &mut rnd);
            gas.step(1e-4)?;
            let (mut its, mut maxit, mut wall, mut res) = (0usize, 0usize, 0.0, 0.0f64);
            for _ in 0..solves {
                stir(&mut gas, &mut rnd);
                let rep = gas.step(1e-4)?;
                its += rep.iterations;
                maxit = maxit.max(rep.iterations);
                wall += gas.last_solve_wall_s();
                res = res.max(rep.relative_residual);
            }
            let diff = if p_ref.is_empty() {
                p_ref = gas.p.clone();
                0.0
            } else {
                let scale = p_ref.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                gas.p
                    .iter()
                    .zip(&p_ref)
                    .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
                    / scale
            };
            out.push(AirBenchResult {
                grid: n,
                solver: match solver {
                    PressureSolver::Mic0 => "mic0".into(),
                    PressureSolver::Multigrid => "multigrid".into(),
                },
                solves,
                iterations_per_solve: its as f64 / solves.max(1) as f64,
                max_iterations: maxit,
                ms_per_solve: 1e3 * wall / solves.max(1) as f64,
                max_residual: res,
                pressure_difference: diff,
            });
        }
    }
    let cpu = crate::sph::bench::cpu_model();
    let load = std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|t| t.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "n/a".into());
    let mut txt = format!(
        "{}\ngas pressure solve, hopper-shaped grid (slit floor, packed bed, open top), tolerance {tol:.0e}, \
         {solves} timed solves per case\nCPU {cpu}, threads {}, load average at end {load}\n\
         {:<14} {:>8} | {:>10} {:>10} | {:>10} {:>10} | {:>8} {:>10}\n",
        crate::code_version(),
        rayon::current_num_threads(),
        "grid",
        "cells",
        "MIC0 its",
        "MIC0 ms",
        "MG its",
        "MG ms",
        "speed-up",
        "|dp|/|p|",
    );
    for pair in out.chunks(2) {
        let (m, g) = (&pair[0], &pair[1]);
        let n = m.grid;
        txt += &format!(
            "{:<14} {:>8} | {:>10.1} {:>10.2} | {:>10.1} {:>10.2} | {:>7.2}x {:>10.1e}\n",
            format!("{}x{}x{}", n[0], n[1], n[2]),
            n[0] * n[1] * n[2],
            m.iterations_per_solve,
            m.ms_per_solve,
            g.iterations_per_solve,
            g.ms_per_solve,
            m.ms_per_solve / g.ms_per_solve,
            g.pressure_difference,
        );
    }
    Ok((out, txt))
}

/// Parse a grid `NXxNYxNZ` (e.g. `80x4x200`).
pub fn parse_grid(s: &str) -> Result<[usize; 3], String> {
    let v: Vec<usize> = s
        .split('x')
        .map(|t| t.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("grid `{s}`: {e} (expected NXxNYxNZ, e.g. 80x4x200)"))?;
    if v.len() != 3 || v.contains(&0) {
        return Err(format!(
            "grid `{s}`: expected three positive counts NXxNYxNZ, e.g. 80x4x200"
        ));
    }
    Ok([v[0], v[1], v[2]])
}
