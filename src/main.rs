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
}

fn main() {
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
    };
    if let Err(e) = res {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
