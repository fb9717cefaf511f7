//! `grainsph ingest` and `grainsph bench-ingest`: arguments and the functions `main` calls.

use super::bench::bench_ingest;
use super::homogenise::{discover, ingest, IngestOptions, Range, ReferenceSpec, RunReport};
use super::meaning::UserMap;
use super::{DemError, Result};
use crate::output::{sha256_file, write_samples, RunMeta};
use crate::samples::Sample;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Arguments of `grainsph ingest`.
#[derive(Debug, Clone, clap::Args)]
pub struct IngestArgs {
    /// Run folders or individual files (types are detected from content).
    #[arg(required = true)]
    pub paths: Vec<PathBuf>,
    /// Output file: .csv, or .h5/.hdf5 (HDF5 with provenance).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Reference state of the strain: STEP for every run or RUN=STEP (repeatable); default
    /// the first state of each run (of the first run of a restart chain).
    #[arg(long = "reference", value_name = "[RUN=]STEP")]
    pub reference: Vec<String>,
    /// Reset-rule reference instead: measure each state's strain from the last state (along
    /// its restart chain) with bulk density at or below RHO0 kg/m^3 (PHYSICS.md section 4).
    #[arg(long, value_name = "RHO0", conflicts_with = "reference")]
    pub reference_density: Option<f64>,
    /// Column meaning: FILE:COLUMN=MEANING, COLUMN a header name or 1-based index
    /// (repeatable), e.g. `--map cell.txt:c_p[1]=pxx`.
    #[arg(long = "map", value_name = "FILE:COL=MEANING")]
    pub map: Vec<String>,
    /// Grain density, kg/m^3, for runs whose deck, dumps and restart chain do not give it
    /// (a continuation given without the run it continues).
    #[arg(long, value_name = "KG_M3")]
    pub particle_density: Option<f64>,
    /// Grain diameters, m, comma-separated, likewise (used for the inertial number).
    #[arg(long, value_name = "D1,D2,...", value_delimiter = ',')]
    pub grain_diameters: Vec<f64>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Arguments of `grainsph bench-ingest`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchIngestArgs {
    /// A dump file (atoms or local, plain or gzip).
    pub file: PathBuf,
}

fn range(r: &Option<Range>, unit: &str) -> String {
    match r {
        Some(r) => format!("{:.6e} .. {:.6e}{unit}", r.min, r.max),
        None => "-".into(),
    }
}

/// Human summary of an ingest.
pub fn summary(samples: &[Sample], reports: &[RunReport]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{} samples from {} run(s)", samples.len(), reports.len());
    // (value, run, step) of the largest absolute and relative Love-Weber/engine differences.
    let mut worst_abs: Option<(f64, String, u64)> = None;
    let mut worst_rel: Option<(f64, String, u64)> = None;
    for r in reports {
        let _ = writeln!(
            s,
            "run {}: {} samples ({})",
            r.name,
            r.n_samples,
            r.engine.as_deref().unwrap_or("engine unknown")
        );
        if let Some(c) = &r.continues {
            let _ = writeln!(s, "  continues run {c} (restart chain)");
        }
        if let Some((rr, st)) = &r.reference {
            let _ = writeln!(s, "  strain reference: run {rr}, step {st}");
        }
        let _ = writeln!(s, "  rho_b    {}", range(&r.rho_b, " kg/m^3"));
        let _ = writeln!(s, "  |E|      {}", range(&r.e_norm, ""));
        let _ = writeln!(s, "  |D|      {}", range(&r.d_norm, " 1/s"));
        let _ = writeln!(s, "  pressure {}", range(&r.pressure, " Pa"));
        if let Some(a) = &r.lw_vs_engine {
            let _ = writeln!(
                s,
                "  Love-Weber vs engine stress: {} states, max |diff| {:.3e} Pa, max relative \
                 {:.3e} (step {})",
                a.n, a.max_abs, a.max_rel, a.worst_step
            );
            if worst_abs.as_ref().map(|w| a.max_abs > w.0).unwrap_or(true) {
                worst_abs = Some((a.max_abs, r.name.clone(), a.worst_abs_step));
            }
            if worst_rel.as_ref().map(|w| a.max_rel > w.0).unwrap_or(true) {
                worst_rel = Some((a.max_rel, r.name.clone(), a.worst_step));
            }
        }
        if let Some(a) = &r.stress_atom_vs_engine {
            let _ = writeln!(
                s,
                "  stress/atom vs pressure: {} states, max |diff| {:.3e} Pa, max relative {:.3e}",
                a.n, a.max_abs, a.max_rel
            );
        }
        for n in &r.notes {
            let _ = writeln!(s, "  note: {n}");
        }
    }
    match (worst_abs, worst_rel) {
        (Some((abs, ra, sa)), Some((rel, rr, sr))) => {
            let _ = writeln!(
                s,
                "largest Love-Weber vs engine stress difference: {abs:.3e} Pa (run {ra}, step \
                 {sa}); largest relative to the state's largest component: {rel:.3e} (run {rr}, \
                 step {sr})"
            );
        }
        _ => {
            let _ = writeln!(
                s,
                "no state has both a contact dump and engine stress: Love-Weber not compared"
            );
        }
    }
    s
}

/// Provenance of each run for the HDF5 file (checksums every source file).
pub fn run_meta(reports: &[RunReport]) -> Result<Vec<RunMeta>> {
    let mut out = Vec::new();
    for r in reports {
        let mut sources = Vec::new();
        for p in r.sources.used_files() {
            sources.push(sha256_file(&p).map_err(|e| DemError::Output {
                path: p.clone(),
                msg: e.to_string(),
            })?);
        }
        out.push(RunMeta {
            name: r.name.clone(),
            engine: r.engine.clone().unwrap_or_default(),
            particle_density: r.particle_density.unwrap_or(f64::NAN),
            diameters: r.diameters.clone(),
            contact: r.contact.clone(),
            reference: r.reference.clone().unwrap_or_default(),
            continues: r.continues.clone().unwrap_or_default(),
            notes: r.notes.clone(),
            sources,
        });
    }
    Ok(out)
}

/// Run `grainsph ingest`: read, homogenise, write, and return the summary text.
pub fn run_ingest(args: &IngestArgs) -> Result<String> {
    let reference = args
        .reference
        .iter()
        .map(|r| ReferenceSpec::parse(r))
        .collect::<Result<Vec<_>>>()?;
    let opts = IngestOptions {
        reference,
        map: UserMap::parse(&args.map)?,
        progress: !args.quiet,
        reference_density: args.reference_density,
        particle_density: args.particle_density,
        grain_diameters: args.grain_diameters.clone(),
    };
    if let Some(r) = args.particle_density {
        if !(r.is_finite() && r > 0.0) {
            return Err(DemError::Argument {
                arg: format!("--particle-density {r}"),
                msg: "must be a positive density in kg/m^3".into(),
            });
        }
    }
    if let Some(d) = args
        .grain_diameters
        .iter()
        .find(|d| !(d.is_finite() && **d > 0.0))
    {
        return Err(DemError::Argument {
            arg: format!("--grain-diameters {d}"),
            msg: "each diameter must be a positive length in m".into(),
        });
    }
    if let Some(r) = args.reference_density {
        if !(r.is_finite() && r > 0.0) {
            return Err(DemError::Argument {
                arg: format!("--reference-density {r}"),
                msg: "must be a positive density in kg/m^3".into(),
            });
        }
    }
    let sources = discover(&args.paths)?;
    let (samples, reports) = ingest(sources, &opts)?;
    let fmt = crate::output::format_of(&args.output).map_err(|e| DemError::Output {
        path: args.output.clone(),
        msg: e.to_string(),
    })?;
    let meta = if fmt == crate::output::Format::Hdf5 {
        run_meta(&reports)?
    } else {
        Vec::new()
    };
    write_samples(&args.output, &samples, &meta).map_err(|e| DemError::Output {
        path: args.output.clone(),
        msg: e.to_string(),
    })?;
    let mut s = summary(&samples, &reports);
    let _ = writeln!(s, "wrote {}", args.output.display());
    Ok(s)
}

/// Run `grainsph bench-ingest`: parse a dump fully and report the speed.
pub fn run_bench_ingest(args: &BenchIngestArgs) -> Result<String> {
    let r = bench_ingest(&args.file)?;
    Ok(r.to_string())
}
