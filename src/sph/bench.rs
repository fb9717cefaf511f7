//! The `grainsph bench` benchmark: a 3D granular block settling in a box with frictional
//! walls, run for a fixed number of steps with the default integrator. Reports particles,
//! neighbours per particle, threads, particle-steps per second, interactions per second
//! (particles x neighbours x force evaluations per second) and the time per step split into
//! neighbour search, interactions and integration.

use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::boundary::Boundaries;
use super::kernel::Dim;
use super::particles::Particles;
use super::solver::{Settings, Solver};
use super::testing::StateEquationLaw;
use super::SphError;

/// Benchmark configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchConfig {
    /// Particle counts to run (each rounded to a cube of lattice points).
    pub particles: Vec<usize>,
    /// Timed steps per size (None: 200 for 10^4, scaled as 2 10^6 / N, at least 20).
    pub steps: Option<usize>,
    /// Threads (None: rayon's default, i.e. RAYON_NUM_THREADS or the core count).
    pub threads: Option<usize>,
    /// Support factor h = f (m0/rho)^(1/3); 1.1 gives about 40 neighbours within 2h on the
    /// benchmark's jittered lattice (1.06 gives 34).
    pub h_factor: f64,
    /// Integrator.
    pub scheme: super::Scheme,
}

impl Default for BenchConfig {
    fn default() -> Self {
        BenchConfig {
            particles: vec![10_000, 100_000],
            steps: None,
            threads: None,
            h_factor: 1.1,
            scheme: super::Scheme::Leapfrog,
        }
    }
}

/// One benchmark result.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BenchResult {
    /// Particles.
    pub particles: usize,
    /// Mean neighbours within 2h per particle.
    pub neighbours_per_particle: f64,
    /// Verlet-list entries per particle (neighbours plus skin).
    pub list_entries_per_particle: f64,
    /// Ghost particles.
    pub ghosts: usize,
    /// Threads used.
    pub threads: usize,
    /// Integrator name.
    pub integrator: String,
    /// Timed steps.
    pub steps: usize,
    /// Neighbour-list builds during the timed steps.
    pub rebuilds: u64,
    /// Wall-clock time of the timed steps, s.
    pub wall_s: f64,
    /// Particle-steps per second.
    pub particle_steps_per_s: f64,
    /// Particle-neighbour interactions per second (all force evaluations).
    pub interactions_per_s: f64,
    /// Time per step in neighbour search (builds and sorting), ms.
    pub ms_per_step_neighbours: f64,
    /// Time per step in interactions (law, ghosts, pair loop, wall contacts), ms.
    pub ms_per_step_interactions: f64,
    /// Time per step in integration and bookkeeping, ms.
    pub ms_per_step_integration: f64,
    /// Simulated time per step, s.
    pub dt: f64,
    /// Wall time of one neighbour-list rebuild (wrap, spatial sort, ghosts, lists, pair
    /// indices), ms; the timed steps may contain none when the block barely moves.
    pub ms_per_rebuild: f64,
    /// CPU time of the process during the timed steps (all threads), s; None where
    /// /proc/self/stat is unavailable. With other jobs on the machine, particle-steps per
    /// CPU-second times the thread count estimates the figure on an idle machine.
    pub cpu_s: Option<f64>,
    /// Particle-steps per CPU-second.
    pub particle_steps_per_cpu_s: Option<f64>,
    /// Load average (1 min) at the start, from /proc/loadavg.
    pub load_average: Option<f64>,
}

/// CPU time (user + system) of this process so far, s, from /proc/self/stat.
fn process_cpu_seconds() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = text.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let (ut, st): (f64, f64) = (f.get(11)?.parse().ok()?, f.get(12)?.parse().ok()?);
    // Clock ticks are 100 Hz on Linux (USER_HZ).
    Some((ut + st) / 100.0)
}

fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// All results of a benchmark run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BenchReport {
    /// Code version.
    pub code_version: String,
    /// CPU model name.
    pub cpu: String,
    /// The pair loop's code path on this CPU.
    pub simd: String,
    /// One result per size.
    pub results: Vec<BenchResult>,
}

impl BenchReport {
    /// Human-readable table.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "{}\nCPU {}, pair loop {}\n",
            self.code_version, self.cpu, self.simd
        );
        for r in &self.results {
            s += &format!(
                "particles {:>8}  neighbours/particle {:5.1} (list {:5.1})  threads {}  {}  steps {}  rebuilds {}\n  \
                 particle-steps/s {:10.3e}  interactions/s {:10.3e}\n  \
                 per step: neighbours {:.3} ms, interactions {:.3} ms, integration {:.3} ms (dt {:.3e} s); one rebuild {:.2} ms\n  \
                 cpu {} s, particle-steps per cpu-second {}, load average at start {}\n",
                r.particles,
                r.neighbours_per_particle,
                r.list_entries_per_particle,
                r.threads,
                r.integrator,
                r.steps,
                r.rebuilds,
                r.particle_steps_per_s,
                r.interactions_per_s,
                r.ms_per_step_neighbours,
                r.ms_per_step_interactions,
                r.ms_per_step_integration,
                r.dt,
                r.ms_per_rebuild,
                r.cpu_s.map_or("n/a".into(), |c| format!("{c:.2}")),
                r.particle_steps_per_cpu_s
                    .map_or("n/a".into(), |c| format!("{c:.3e}")),
                r.load_average.map_or("n/a".into(), |c| format!("{c:.2}")),
            );
        }
        s
    }

    /// JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}

/// Errors of the benchmark.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The solver failed.
    #[error(transparent)]
    Sph(#[from] SphError),
    /// The thread pool could not be built.
    #[error("bench: cannot build a thread pool with {threads} threads: {msg}")]
    Threads {
        /// Requested threads.
        threads: usize,
        /// Reason.
        msg: String,
    },
    /// Bad configuration.
    #[error("bench: {0}")]
    Config(String),
}

/// The benchmark block: glass beads at packing 0.6 on a jittered cubic lattice of spacing
/// 1.67 mm (the paper's h0), in a box with walls of friction 0.3 and a free top.
pub fn block(n: usize, h_factor: f64) -> Result<Solver<StateEquationLaw>, SphError> {
    let side = (n as f64).cbrt().round().max(2.0) as usize;
    let dx = 1.67e-3;
    let law = StateEquationLaw::glass_beads();
    let rho = law.rho_0;
    let l = side as f64 * dx;
    let mut p = Particles::lattice(Vector3::zeros(), Vector3::new(l, l, l), dx, rho, Dim::Three);
    // Random packing rather than a lattice: +-0.15 dx jitter, fixed seed.
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    for x in p.x.iter_mut() {
        for a in 0..3 {
            x[a] += dx * rng.gen_range(-0.15..0.15);
        }
    }
    let mut b = Boundaries::closed_box(Vector3::zeros(), Vector3::new(l, l, 2.0 * l), false);
    b.walls.retain(|w| w.name != "z+");
    for w in b.walls.iter_mut() {
        w.friction = 0.3;
    }
    let settings = Settings {
        m0: rho * dx * dx * dx,
        h_factor,
        ..Settings::default()
    };
    Solver::new(p, law, b, settings)
}

fn run_one(n: usize, cfg: &BenchConfig, threads: usize) -> Result<BenchResult, BenchError> {
    let mut s = block(n, cfg.h_factor)?;
    let mut settings_scheme = s.settings().clone();
    settings_scheme.scheme = cfg.scheme;
    if cfg.scheme != super::Scheme::Leapfrog {
        let p = s.particles().clone();
        let law = *s.law();
        let b = s.boundaries().clone();
        s = Solver::new(p, law, b, settings_scheme)?;
    }
    let np = s.particles().len();
    let steps = cfg
        .steps
        .unwrap_or_else(|| ((2.0e6 / np as f64) as usize).clamp(20, 200));
    // Warm-up: first evaluation, a few steps (caches, first rebuild).
    for _ in 0..3 {
        s.step()?;
    }
    s.set_timing(true);
    let d0 = s.diagnostics().clone();
    let load = load_average();
    let cpu0 = process_cpu_seconds();
    let t0 = std::time::Instant::now();
    let mut dt = 0.0;
    for _ in 0..steps {
        dt = s.step()?.dt;
    }
    let wall = t0.elapsed().as_secs_f64();
    let cpu = match (cpu0, process_cpu_seconds()) {
        (Some(a), Some(b)) if b > a => Some(b - a),
        _ => None,
    };
    let d1 = s.diagnostics().clone();
    let inter = (d1.eval.interactions - d0.eval.interactions) as f64;
    let tn = d1.eval.t_neighbours - d0.eval.t_neighbours;
    let ti = d1.eval.t_interactions - d0.eval.t_interactions;
    let (entries, ghosts) = s.list_sizes();
    let tr = std::time::Instant::now();
    for _ in 0..3 {
        s.rebuild_now();
    }
    let ms_per_rebuild = 1e3 * tr.elapsed().as_secs_f64() / 3.0;
    let k = steps as f64;
    Ok(BenchResult {
        particles: np,
        neighbours_per_particle: d1.eval.interactions_last as f64 / np as f64,
        list_entries_per_particle: entries as f64 / np as f64,
        ghosts,
        threads,
        integrator: cfg.scheme.name().to_string(),
        steps,
        rebuilds: d1.rebuilds - d0.rebuilds,
        wall_s: wall,
        particle_steps_per_s: np as f64 * k / wall,
        interactions_per_s: inter / wall,
        ms_per_step_neighbours: 1e3 * tn / k,
        ms_per_step_interactions: 1e3 * ti / k,
        ms_per_step_integration: 1e3 * (wall - tn - ti).max(0.0) / k,
        dt,
        ms_per_rebuild,
        cpu_s: cpu,
        particle_steps_per_cpu_s: cpu.map(|c| np as f64 * k / c),
        load_average: load,
    })
}

/// Run the benchmark.
pub fn run(cfg: &BenchConfig) -> Result<BenchReport, BenchError> {
    if cfg.particles.is_empty() || cfg.particles.iter().any(|&n| n < 8) {
        return Err(BenchError::Config("--particles must be at least 8".into()));
    }
    let pool = match cfg.threads {
        Some(t) => rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .map_err(|e| BenchError::Threads {
                threads: t,
                msg: e.to_string(),
            })?,
        None => rayon::ThreadPoolBuilder::new()
            .build()
            .map_err(|e| BenchError::Threads {
                threads: 0,
                msg: e.to_string(),
            })?,
    };
    let threads = pool.current_num_threads();
    let results = pool.install(|| {
        cfg.particles
            .iter()
            .map(|&n| run_one(n, cfg, threads))
            .collect::<Result<Vec<_>, _>>()
    })?;
    Ok(BenchReport {
        code_version: crate::code_version(),
        cpu: cpu_model(),
        simd: super::equations::simd_path().to_string(),
        results,
    })
}

/// One law's per-IP cost in the solver's law pass and projection, ns.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LawCost {
    /// Which law (and option).
    pub law: String,
    /// `carried_stress` per call, ns.
    pub stress_ns: f64,
    /// `project_state` per call, ns.
    pub project_ns: f64,
    /// Fraction of the projections that returned the state onto the yield surface.
    pub returned_fraction: f64,
}

/// `grainsph bench-law`: the law pass's cost per IP for each law side by side in one run, on
/// the same random states (compressed strains with shear of either sense, densities 1400-1560
/// kg/m^3, rates up to 20 1/s): the shipped Yuu & Umekage law (isotropic rows, elastic-strain
/// return), the same law with the Lode-smooth cap, its monotonic-loading reading (lab-frame
/// rows, reset at rho_0; directly and through `AnyLaw`), and the mu(I) comparator. One thread;
/// the figures are a ratio, not an absolute speed (machines differ).
pub fn run_law_bench(
    shipped: &crate::law::YuuUmekage,
    lode: &crate::law::YuuUmekage,
    monotonic: &crate::law::YuuUmekage,
    mu_i: &crate::law::MuI,
    n: usize,
) -> (Vec<LawCost>, String) {
    use crate::law::{ClampCounts, ConstitutiveLaw, MaterialRules, StateAction};
    let mut g = 0x2545_f491_4f6c_dd1du64;
    let mut u = || {
        g ^= g << 13;
        g ^= g >> 7;
        g ^= g << 17;
        (g >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let sym = |u: &mut dyn FnMut() -> f64, scale: f64, bias: f64| {
        let mut m = Matrix3::zeros();
        for i in 0..3 {
            for j in i..3 {
                let v = scale * u() + if i == j { bias } else { 0.0 };
                m[(i, j)] = v;
                m[(j, i)] = v;
            }
        }
        m
    };
    let states: Vec<(Matrix3<f64>, Matrix3<f64>, f64)> = (0..n)
        .map(|_| {
            let e = sym(&mut u, 0.02, -0.01);
            let d = sym(&mut u, 20.0, 0.0);
            let r = 1480.0 + 80.0 * u();
            (e, d, r)
        })
        .collect();
    let rules = MaterialRules::default();
    let mut out = Vec::new();
    fn time<L: ConstitutiveLaw>(
        name: &str,
        law: &L,
        states: &[(Matrix3<f64>, Matrix3<f64>, f64)],
        rules: &MaterialRules,
    ) -> LawCost {
        let mut cc = ClampCounts::default();
        let mut sink = 0.0;
        let t0 = std::time::Instant::now();
        for (e, d, r) in states {
            let (s, c) = law.carried_stress(e, d, *r, *r, rules, &mut cc);
            sink += s[(0, 0)] + c;
        }
        let ts = t0.elapsed().as_secs_f64();
        let mut ret = 0usize;
        let t0 = std::time::Instant::now();
        for (e, d, r) in states {
            let mut e2 = *e;
            if law.project_state(&mut e2, *r, d, rules) == StateAction::Returned {
                ret += 1;
            }
            sink += e2[(0, 1)];
        }
        let tp = t0.elapsed().as_secs_f64();
        std::hint::black_box(sink);
        let n = states.len().max(1) as f64;
        LawCost {
            law: name.into(),
            stress_ns: ts / n * 1e9,
            project_ns: tp / n * 1e9,
            returned_fraction: ret as f64 / n,
        }
    }
    let any_mono = crate::law::AnyLaw::YuuUmekage(*monotonic);
    out.push(time("yuu_umekage monotonic", monotonic, &states, &rules));
    out.push(time(
        "yuu_umekage monotonic via AnyLaw",
        &any_mono,
        &states,
        &rules,
    ));
    out.push(time("yuu_umekage shipped", shipped, &states, &rules));
    out.push(time("yuu_umekage lode-smooth cap", lode, &states, &rules));
    out.push(time("mu_i", mu_i, &states, &rules));
    let cpu = cpu_model();
    let mut txt = format!(
        "law pass per IP, one thread, {n} random states, CPU {cpu} (scalar f64 path)\n{:<36} {:>12} {:>12} {:>10}\n",
        "law", "stress ns", "project ns", "returned"
    );
    for c in &out {
        txt.push_str(&format!(
            "{:<36} {:>12.1} {:>12.1} {:>9.1}%\n",
            c.law,
            c.stress_ns,
            c.project_ns,
            100.0 * c.returned_fraction
        ));
    }
    (out, txt)
}

/// The CPU's model name (Linux `/proc/cpuinfo`; "unknown" elsewhere), printed by every
/// benchmark beside its figures.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}
