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
    /// Benchmark the SPH core on a 3D granular block (10^4 and 10^5 particles by default).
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
        /// Support factor h = f (m0/rho)^(1/3) (1.06 gives about 40 neighbours).
        #[arg(long, default_value_t = 1.06)]
        h_factor: f64,
        /// Integrator: euler, leapfrog or rk4.
        #[arg(long, default_value = "leapfrog")]
        integrator: String,
    },
}

fn main() {
    let cli = Cli::parse();
    let res: anyhow::Result<()> = match cli.cmd {
        Cmd::Version => {
            println!("{}", grainsph::code_version());
            Ok(())
        }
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
