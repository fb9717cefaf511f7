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
        Cmd::BenchFit { sizes } => grainsph::calibrate::bench::run_bench_fit(&sizes)
            .map(|m| println!("{m}"))
            .map_err(Into::into),
    };
    if let Err(e) = res {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
