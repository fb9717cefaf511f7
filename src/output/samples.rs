//! Writing samples: CSV (the fixed schema of [`crate::samples`]) or HDF5 with provenance.
//!
//! HDF5 layout (readable with h5py):
//! - `/samples/<column>`: one 1-D dataset per CSV column, same names and order as the CSV
//!   (`run` as UTF-8 strings, `step` as u64, the rest f64), extras after them (NaN where a
//!   sample lacks that extra); group attribute `columns` lists them in order.
//! - `/runs/<run>`: group per run with attributes `engine`, `particle_density` (kg/m^3),
//!   `grain_diameters` (m), `reference_run`, `reference_step`, `continues`, `notes`, one
//!   `contact:<name>` string attribute per contact parameter of the deck, and datasets
//!   `source_files`, `source_sha256` (hex), `source_bytes`.
//! - root attributes `code_version`, `created_by`, `conventions`.

use crate::samples::{write_csv, Sample, CSV_COLUMNS, VOIGT_PAIRS};
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, BTreeSet};
use std::io::Read;
use std::path::{Path, PathBuf};

use super::OutputError;

/// One source file with its checksum.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceFile {
    /// Path as given.
    pub path: PathBuf,
    /// SHA-256, lowercase hex.
    pub sha256: String,
    /// Size in bytes.
    pub bytes: u64,
}

/// Provenance of one run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunMeta {
    /// Run name.
    pub name: String,
    /// Engine and version.
    pub engine: String,
    /// Grain density, kg/m^3.
    pub particle_density: f64,
    /// Grain diameters, m.
    pub diameters: Vec<f64>,
    /// Contact parameters from the deck.
    pub contact: BTreeMap<String, String>,
    /// Reference state (run, step).
    pub reference: (String, u64),
    /// Run this one continues.
    pub continues: String,
    /// Notes from the ingest.
    pub notes: Vec<String>,
    /// Source files.
    pub sources: Vec<SourceFile>,
}

/// SHA-256 of a file, streamed.
pub fn sha256_file(path: &Path) -> Result<SourceFile, OutputError> {
    let io = |source| OutputError::Io {
        path: path.to_path_buf(),
        cause: source,
    };
    let mut f = std::fs::File::open(path).map_err(io)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut bytes = 0u64;
    loop {
        let n = f.read(&mut buf).map_err(io)?;
        if n == 0 {
            break;
        }
        bytes += n as u64;
        h.update(&buf[..n]);
    }
    let sha256 = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    Ok(SourceFile {
        path: path.to_path_buf(),
        sha256,
        bytes,
    })
}

/// Format chosen by the output file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `.csv`
    Csv,
    /// `.h5` / `.hdf5`
    Hdf5,
}

/// Format of `path` from its extension.
pub fn format_of(path: &Path) -> Result<Format, OutputError> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("csv") => Ok(Format::Csv),
        Some("h5") | Some("hdf5") => Ok(Format::Hdf5),
        _ => Err(OutputError::Format {
            path: path.to_path_buf(),
        }),
    }
}

/// Write samples to `path` (format by extension); `runs` is the provenance for HDF5.
pub fn write_samples(path: &Path, samples: &[Sample], runs: &[RunMeta]) -> Result<(), OutputError> {
    match format_of(path)? {
        Format::Csv => super::atomic::write_with(path, |w| {
            write_csv(w, samples).map_err(|e| match e.into_kind() {
                csv::ErrorKind::Io(e) => e,
                k => std::io::Error::other(format!("{k:?}")),
            })
        })
        .map_err(|e| OutputError::Csv {
            path: path.to_path_buf(),
            msg: e.to_string(),
        }),
        Format::Hdf5 => write_hdf5(path, samples, runs),
    }
}

fn h5err(path: &Path) -> impl Fn(hdf5::Error) -> OutputError + '_ {
    move |e| OutputError::Hdf5 {
        path: path.to_path_buf(),
        msg: e.to_string(),
    }
}

fn vstr(s: &str) -> hdf5::types::VarLenUnicode {
    // Interior NULs cannot be stored in HDF5 strings; none occur in our text.
    s.replace('\0', " ")
        .parse::<hdf5::types::VarLenUnicode>()
        .unwrap_or_default()
}

fn str_attr(loc: &hdf5::Location, name: &str, value: &str) -> hdf5::Result<()> {
    loc.new_attr::<hdf5::types::VarLenUnicode>()
        .shape(())
        .create(name)?
        .write_scalar(&vstr(value))
}

/// Write the HDF5 layout described in the module docs (via a temporary file, closed with its
/// error checked, synced and renamed into place: a failed write leaves the previous file).
pub fn write_hdf5(path: &Path, samples: &[Sample], runs: &[RunMeta]) -> Result<(), OutputError> {
    let staged = super::atomic::Staged::new(path);
    let tmp = staged.path().to_path_buf();
    let e = h5err(path);
    {
        let file = hdf5::File::create(&tmp).map_err(&e)?;
        str_attr(&file, "code_version", &crate::code_version()).map_err(&e)?;
        str_attr(&file, "created_by", "grainsph ingest").map_err(&e)?;
        str_attr(
            &file,
            "conventions",
            "SI units; S is Cauchy stress in Pa, compression positive; E Eulerian Almansi \
             strain (I - F^-T F^-1)/2 with F = H H_ref^-1; D = (l + l^T)/2 with l = dH/dt \
             H^-1; tensor components (not engineering shear)",
        )
        .map_err(&e)?;
        let g = file.create_group("samples").map_err(&e)?;
        let runs_col: Vec<hdf5::types::VarLenUnicode> =
            samples.iter().map(|s| vstr(&s.run)).collect();
        g.new_dataset_builder()
            .with_data(&runs_col[..])
            .create("run")
            .map_err(&e)?;
        let steps: Vec<u64> = samples.iter().map(|s| s.step).collect();
        g.new_dataset_builder()
            .with_data(&steps[..])
            .create("step")
            .map_err(&e)?;
        let mut cols: Vec<(String, Vec<f64>)> = vec![
            ("time".into(), samples.iter().map(|s| s.time).collect()),
            ("rho_b".into(), samples.iter().map(|s| s.rho_b).collect()),
            ("phi".into(), samples.iter().map(|s| s.phi).collect()),
        ];
        let names = ["xx", "yy", "zz", "xy", "yz", "zx"];
        for (t, get) in [
            (
                "E",
                (|s: &Sample| s.e) as fn(&Sample) -> nalgebra::Matrix3<f64>,
            ),
            ("D", |s: &Sample| s.d),
            ("S", |s: &Sample| s.s),
        ] {
            for (k, &(i, j)) in VOIGT_PAIRS.iter().enumerate() {
                cols.push((
                    format!("{t}_{}", names[k]),
                    samples.iter().map(|s| get(s)[(i, j)]).collect(),
                ));
            }
        }
        let extras: BTreeSet<String> = samples
            .iter()
            .flat_map(|s| s.extra.keys().cloned())
            .collect();
        for x in &extras {
            cols.push((
                x.clone(),
                samples
                    .iter()
                    .map(|s| s.extra.get(x).copied().unwrap_or(f64::NAN))
                    .collect(),
            ));
        }
        for (name, data) in &cols {
            g.new_dataset_builder()
                .with_data(&data[..])
                .create(name.as_str())
                .map_err(&e)?;
        }
        let order: Vec<hdf5::types::VarLenUnicode> = CSV_COLUMNS
            .iter()
            .map(|c| vstr(c))
            .chain(extras.iter().map(|c| vstr(c)))
            .collect();
        g.new_attr_builder()
            .with_data(&order[..])
            .create("columns")
            .map_err(&e)?;
        let rg = file.create_group("runs").map_err(&e)?;
        for r in runs {
            let g = rg.create_group(&r.name).map_err(&e)?;
            str_attr(&g, "engine", &r.engine).map_err(&e)?;
            g.new_attr::<f64>()
                .shape(())
                .create("particle_density")
                .and_then(|a| a.write_scalar(&r.particle_density))
                .map_err(&e)?;
            g.new_attr_builder()
                .with_data(&r.diameters[..])
                .create("grain_diameters")
                .map_err(&e)?;
            str_attr(&g, "reference_run", &r.reference.0).map_err(&e)?;
            g.new_attr::<u64>()
                .shape(())
                .create("reference_step")
                .and_then(|a| a.write_scalar(&r.reference.1))
                .map_err(&e)?;
            str_attr(&g, "continues", &r.continues).map_err(&e)?;
            str_attr(&g, "notes", &r.notes.join("\n")).map_err(&e)?;
            for (k, v) in &r.contact {
                str_attr(&g, &format!("contact:{}", k.replace('/', "_")), v).map_err(&e)?;
            }
            let files: Vec<hdf5::types::VarLenUnicode> = r
                .sources
                .iter()
                .map(|s| vstr(&s.path.display().to_string()))
                .collect();
            let shas: Vec<hdf5::types::VarLenUnicode> =
                r.sources.iter().map(|s| vstr(&s.sha256)).collect();
            let bytes: Vec<u64> = r.sources.iter().map(|s| s.bytes).collect();
            g.new_dataset_builder()
                .with_data(&files[..])
                .create("source_files")
                .map_err(&e)?;
            g.new_dataset_builder()
                .with_data(&shas[..])
                .create("source_sha256")
                .map_err(&e)?;
            g.new_dataset_builder()
                .with_data(&bytes[..])
                .create("source_bytes")
                .map_err(&e)?;
        }
        // Every object closed first, so that the file's close does the last write and its
        // error (a full disk) is the one reported.
        drop((g, rg));
        file.flush().map_err(&e)?;
        file.close().map_err(&e)?;
    }
    staged.commit().map_err(|source| OutputError::Io {
        path: path.to_path_buf(),
        cause: source,
    })
}
