//! The `grainsph` command line: a thin layer over the library.
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "grainsph",
    version,
    about = "DEM-calibrated SPH for granular flow"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Print the code version.
    Version,
    /// Turn DEM runs (LIGGGHTS/LAMMPS outputs) into calibration samples (.csv or .h5).
    Ingest(grainsph::dem::cli::IngestArgs),
    /// Measure DEM dump reading speed (MB/s) on a file.
    BenchIngest(grainsph::dem::cli::BenchIngestArgs),
    /// Fit the Yuu & Umekage law to DEM samples and freeze it into a law file.
    Fit {
        /// Calibration config (TOML).
        config: std::path::PathBuf,
        /// Output law file (JSON); the report and plots go next to it.
        #[arg(short, long)]
        out: std::path::PathBuf,
        /// Skip the PNG plots.
        #[arg(long)]
        no_plots: bool,
    },
    /// Predict stresses of samples with a frozen law (adds S_xx_pred .. S_zx_pred).
    Predict {
        /// Law file.
        #[arg(long)]
        law: std::path::PathBuf,
        /// Samples CSV.
        samples: std::path::PathBuf,
        /// Output CSV.
        #[arg(short, long)]
        out: std::path::PathBuf,
    },
    /// Benchmark the calibration on synthetic samples of a known law.
    BenchFit {
        /// Approximate sample counts, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "10000,100000")]
        sizes: Vec<usize>,
    },
    /// Run the Cartesian product of scene variants: table, Pareto plot, convergence orders.
    Sweep {
        /// Scene file (TOML).
        scene: std::path::PathBuf,
        /// KEY=V1,V2,... (repeatable; `none` leaves the key as in the scene).
        #[arg(long, required = true)]
        vary: Vec<String>,
        /// Law file replacing the scene's grains.law.
        #[arg(long)]
        law: Option<std::path::PathBuf>,
        /// Output folder (one subfolder per variant).
        #[arg(short, long, default_value = "out/sweep")]
        out: std::path::PathBuf,
        /// Variants run at once (threads split between them).
        #[arg(long, default_value_t = 1)]
        jobs: usize,
        /// key=value override applied to every variant (repeatable).
        #[arg(long)]
        set: Vec<String>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Let every variant draw its figures.
        #[arg(long)]
        variant_figures: bool,
        /// Reuse variants whose summary.json matches (re-tabulate without re-running; also
        /// assembles the table after a job array of `--only` runs).
        #[arg(long)]
        reuse: bool,
        /// Print each variant's index, name and exact `grainsph run` command; run nothing.
        #[arg(long)]
        list: bool,
        /// Run only variant K (0-based, as `--list` numbers them), e.g.
        /// `--only $SLURM_ARRAY_TASK_ID` in a job array; no tables.
        #[arg(long, value_name = "K")]
        only: Option<usize>,
    },
    /// Stability map over extreme settings on a small 2D block (table and PNG grid).
    Stability {
        /// Base scene.
        #[arg(long, default_value = "examples/stability/block.toml")]
        scene: std::path::PathBuf,
        /// Law file replacing the scene's grains.law.
        #[arg(long)]
        law: Option<std::path::PathBuf>,
        /// Output folder.
        #[arg(short, long, default_value = "out/stability")]
        out: std::path::PathBuf,
        /// Simulated time per cell, s.
        #[arg(long, default_value_t = 0.02)]
        duration: f64,
        /// Only these studies (packing, impact, resolution, courant, "fixed dt", "shear strain").
        #[arg(long)]
        rows: Vec<String>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Run a scene file (hopper, pile, ...): outputs, measurements and summary.json in OUTDIR.
    Run {
        /// Scene file (TOML); optional with --resume (the checkpoint names it).
        scene: Option<std::path::PathBuf>,
        /// Law file replacing the scene's grains.law.
        #[arg(long)]
        law: Option<std::path::PathBuf>,
        /// Output folder.
        #[arg(short, long, default_value = "out/run")]
        out: std::path::PathBuf,
        /// Override a scene key: --set geometry.slit.width=0.008 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Continue the run in OUTDIR from its checkpoint.json.
        #[arg(long, value_name = "OUTDIR")]
        resume: Option<std::path::PathBuf>,
        /// Stop (writing a checkpoint) at this simulation time, s: an interrupted run.
        #[arg(long, hide = true)]
        stop_at: Option<f64>,
        /// Start the run even when its estimated memory or step count is beyond the limits
        /// (printed before a run starts).
        #[arg(long)]
        yes: bool,
        /// Skip the PNG figures.
        #[arg(long)]
        no_figures: bool,
        /// Worker threads (default: rayon's, one per core or RAYON_NUM_THREADS); results do
        /// not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// When stderr is not a terminal (batch jobs, nohup, CI): one plain progress line
        /// every this many seconds of wall time (0: none).
        #[arg(long, default_value_t = 30.0, value_name = "SECONDS")]
        progress_every: f64,
    },
    /// Lay the snapshots of run folders side by side (one row per run), Fig. 4 style.
    Compare {
        /// Run folders (each with the snapshot-*.json a run writes with its figures).
        #[arg(required = true)]
        runs: Vec<std::path::PathBuf>,
        /// Output PNG.
        #[arg(short, long, default_value = "out/compare.png")]
        out: std::path::PathBuf,
        /// Figure title.
        #[arg(long, default_value = "")]
        title: String,
    },
    /// Benchmark the SPH core on a 3D granular block (10^4 and 10^5 particles by default).
    /// Law pass cost per IP of each law side by side (shipped, Lode-cap and monotonic Yuu &
    /// Umekage, mu(I)).
    BenchLaw {
        /// Yuu & Umekage law file (the shipped reading).
        #[arg(long, default_value = "calibration/glass-200um.json")]
        yuu: std::path::PathBuf,
        /// Yuu & Umekage law file with the Lode-smooth yield cap.
        #[arg(long, default_value = "calibration/glass-200um-lode.json")]
        lode: std::path::PathBuf,
        /// Yuu & Umekage law file of the monotonic-loading reading.
        #[arg(long, default_value = "calibration/glass-200um-monotonic.json")]
        monotonic: std::path::PathBuf,
        /// mu(I) law file.
        #[arg(long, default_value = "calibration/glass-200um-mu-i.json")]
        mu_i: std::path::PathBuf,
        /// Random states per law.
        #[arg(long, default_value_t = 1_000_000)]
        states: usize,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Benchmark the gas pressure solve: iterations and ms per solve with the MIC(0) and the
    /// multigrid preconditioner side by side on hopper-shaped grids.
    BenchAir {
        /// Grid NXxNYxNZ (repeatable); default 40x2x100, 80x4x200 (Table 1), 160x8x400.
        #[arg(long)]
        grid: Vec<String>,
        /// Timed solves per grid and preconditioner.
        #[arg(long, default_value_t = 5)]
        solves: usize,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    Bench {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Particle count (repeatable); default 10000 and 100000.
        #[arg(long)]
        particles: Vec<usize>,
        /// Timed steps per size (default 2e6/N, between 20 and 200).
        #[arg(long)]
        steps: Option<usize>,
        /// Threads (default: RAYON_NUM_THREADS or all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Support factor h = f (m0/rho)^(1/3) (1.1 gives about 40 neighbours).
        #[arg(long, default_value_t = 1.1)]
        h_factor: f64,
        /// Integrator: euler, leapfrog or rk4.
        #[arg(long, default_value = "leapfrog")]
        integrator: String,
    },
}

fn main() {
    // A closed pipe (`grainsph fit ... | head`) ends the output, not the program with a panic:
    // restore the default SIGPIPE action that Rust's runtime sets to ignore.
    #[cfg(unix)]
    // SAFETY: signal(2) with SIG_DFL at start-up, before any thread exists.
    unsafe {
        libc_sigpipe_default();
    }
    let cli = Cli::parse();
    let res: anyhow::Result<()> = match cli.cmd {
        Cmd::Version => {
            println!("{}", grainsph::code_version());
            Ok(())
        }
        Cmd::Ingest(a) => grainsph::dem::cli::run_ingest(&a)
            .map(|s| print!("{s}"))
            .map_err(anyhow::Error::from),
        Cmd::BenchIngest(a) => grainsph::dem::cli::run_bench_ingest(&a)
            .map(|s| println!("{s}"))
            .map_err(anyhow::Error::from),
        Cmd::Fit {
            config,
            out,
            no_plots,
        } => grainsph::calibrate::run_fit(&config, &out, no_plots.then_some(false))
            .map(|m| println!("{m}"))
            .map_err(Into::into),
        Cmd::Predict { law, samples, out } => {
            grainsph::calibrate::predict::run_predict(&law, &samples, &out)
                .map(|m| println!("{m}"))
                .map_err(Into::into)
        }
        Cmd::BenchLaw {
            yuu,
            lode,
            monotonic,
            mu_i,
            states,
            json,
        } => (|| -> anyhow::Result<()> {
            let y = grainsph::law::LawFile::load_law(&yuu)?;
            let l = grainsph::law::LawFile::load_law(&lode)?;
            let mono = grainsph::law::LawFile::load_law(&monotonic)?;
            let grainsph::law::AnyLaw::MuI(m) = grainsph::law::AnyLaw::load(&mu_i)? else {
                anyhow::bail!("{}: not a mu_i law file", mu_i.display());
            };
            let (costs, txt) = grainsph::sph::bench::run_law_bench(&y, &l, &mono, &m, states);
            if json {
                println!("{}", serde_json::to_string_pretty(&costs)?);
            } else {
                print!("{txt}");
            }
            Ok(())
        })(),
        Cmd::BenchFit { sizes } => grainsph::calibrate::bench::run_bench_fit(&sizes)
            .map(|m| println!("{m}"))
            .map_err(Into::into),
        Cmd::Run {
            scene,
            law,
            out,
            set,
            quiet,
            resume,
            stop_at,
            yes,
            no_figures,
            threads,
            progress_every,
        } => (|| -> anyhow::Result<()> {
            if let Some(n) = threads {
                anyhow::ensure!(n >= 1, "--threads {n}: at least 1");
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build_global()
                    .map_err(|e| anyhow::anyhow!("--threads {n}: {e}"))?;
            }
            anyhow::ensure!(
                progress_every.is_finite() && progress_every >= 0.0,
                "--progress-every {progress_every}: a number of seconds >= 0"
            );
            // SIGTERM (a scheduler's time limit) or SIGINT (Ctrl-C): checkpoint at the next
            // step and exit non-zero; a second SIGINT exits at once.
            let interrupt = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
            #[cfg(unix)]
            for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
                signal_hook::flag::register_conditional_shutdown(sig, 130, interrupt.clone())?;
                signal_hook::flag::register(sig, interrupt.clone())?;
            }
            let opts = grainsph::scene::run::RunOptions {
                scene,
                law,
                out: resume.clone().unwrap_or(out),
                overrides: set,
                yes,
                checkpoint_wall_s: None,
                quiet,
                resume: resume.is_some(),
                stop_at,
                no_figures,
                progress_every,
                interrupt: Some(interrupt),
            };
            grainsph::scene::run::run_scene(&opts)
                .map(|o| println!("{}", o.report()))
                .map_err(Into::into)
        })(),
        Cmd::Compare { runs, out, title } => grainsph::scene::run::compare(&runs, &out, &title)
            .map(|p| println!("figure {}", p.display()))
            .map_err(Into::into),
        Cmd::Sweep {
            scene,
            vary,
            law,
            out,
            jobs,
            set,
            quiet,
            variant_figures,
            reuse,
            list,
            only,
        } => vary
            .iter()
            .map(|v| grainsph::sweep::parse_vary(v))
            .collect::<Result<Vec<_>, _>>()
            .and_then(|vary| {
                let o = grainsph::sweep::SweepOptions {
                    scene,
                    law,
                    vary,
                    set,
                    out,
                    jobs,
                    quiet,
                    variant_figures,
                    reuse,
                    only,
                };
                if list {
                    for (i, name, cmd) in grainsph::sweep::commands(&o) {
                        println!("{i}\t{name}\t{cmd}");
                    }
                    return Ok(());
                }
                grainsph::sweep::sweep(&o).map(|s| println!("{}", grainsph::sweep::report(&s)))
            })
            .map_err(Into::into),
        Cmd::Stability {
            scene,
            law,
            out,
            duration,
            rows,
            quiet,
        } => grainsph::sweep::stability::stability(&grainsph::sweep::stability::StabilityOptions {
            scene,
            law,
            out,
            duration,
            rows,
            quiet,
        })
        .map(|s| println!("{}", grainsph::sweep::stability::report(&s)))
        .map_err(Into::into),
        Cmd::BenchAir { grid, solves, json } => (|| -> anyhow::Result<()> {
            let grids = if grid.is_empty() {
                vec![[40, 2, 100], [80, 4, 200], [160, 8, 400]]
            } else {
                grid.iter()
                    .map(|g| grainsph::air::bench::parse_grid(g))
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(anyhow::Error::msg)?
            };
            anyhow::ensure!(solves >= 1, "--solves {solves}: at least 1");
            let (res, txt) = grainsph::air::bench::run(&grids, solves)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&res)?);
            } else {
                print!("{txt}");
            }
            Ok(())
        })(),
        Cmd::Bench {
            json,
            particles,
            steps,
            threads,
            h_factor,
            integrator,
        } => bench(json, particles, steps, threads, h_factor, &integrator),
    };
    if let Err(e) = res {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn bench(
    json: bool,
    particles: Vec<usize>,
    steps: Option<usize>,
    threads: Option<usize>,
    h_factor: f64,
    integrator: &str,
) -> anyhow::Result<()> {
    use grainsph::sph::{bench, Scheme};
    let scheme = match integrator {
        "euler" => Scheme::Euler,
        "leapfrog" => Scheme::Leapfrog,
        "rk4" => Scheme::Rk4,
        other => anyhow::bail!("--integrator {other}: allowed values are euler, leapfrog, rk4"),
    };
    let mut cfg = bench::BenchConfig {
        steps,
        threads,
        h_factor,
        scheme,
        ..Default::default()
    };
    if !particles.is_empty() {
        cfg.particles = particles;
    }
    let rep = bench::run(&cfg)?;
    if json {
        println!("{}", rep.to_json());
    } else {
        print!("{}", rep.to_text());
    }
    Ok(())
}

/// Set SIGPIPE back to its default action (terminate quietly), as C programs have it.
#[cfg(unix)]
unsafe fn libc_sigpipe_default() {
    extern "C" {
        fn signal(signum: i32, handler: usize) -> usize;
    }
    const SIGPIPE: i32 = 13;
    const SIG_DFL: usize = 0;
    signal(SIGPIPE, SIG_DFL);
}
