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
}

fn main() {
    let cli = Cli::parse();
    let res: anyhow::Result<()> = match cli.cmd {
        Cmd::Version => {
            println!("{}", grainsph::code_version());
            Ok(())
        }
    };
    if let Err(e) = res {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
