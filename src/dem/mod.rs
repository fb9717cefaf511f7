//! DEM ingest: LAMMPS/LIGGGHTS text outputs of a homogeneously deformed periodic cell become
//! calibration [`Sample`](crate::samples::Sample)s.
//!
//! Readers stream (memory bounded by one frame): [`dump`] (`dump custom` atoms and `dump local`
//! contacts, plain or gzip), [`timeseries`] (`fix print`, `fix ave/time`), [`deck`] (the input
//! deck: computes, variables, `fix print` templates, restarts, grain and contact parameters).
//! [`meaning`] decides what each column is; [`kinematics`] and [`stress`] hold the pure
//! continuum formulas; [`homogenise`] joins everything into samples; [`cli`] is the
//! `grainsph ingest` entry point and [`bench`](mod@bench) measures reader speed.

pub mod bench;
pub mod cli;
pub mod deck;
pub mod dump;
pub mod homogenise;
pub mod kinematics;
pub mod meaning;
pub mod stress;
pub mod text;
pub mod timeseries;
pub mod vars;

use std::path::PathBuf;

/// Every way DEM ingest can fail. File-level errors name the file and the 1-based line.
#[derive(Debug, thiserror::Error)]
pub enum DemError {
    /// The file could not be opened or read.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        cause: std::io::Error,
    },
    /// A frame or row ended before all its lines or fields arrived.
    #[error("{path}: line {line}: truncated {what}")]
    Truncated {
        /// File.
        path: PathBuf,
        /// Line where the input ended or the short row is.
        line: u64,
        /// What was being read.
        what: String,
    },
    /// A column needed for the calculation is not in the file.
    #[error("{path}: line {line}: missing column '{column}' (columns present: {present})")]
    MissingColumn {
        /// File.
        path: PathBuf,
        /// Line of the header naming the columns.
        line: u64,
        /// The needed column (its meaning).
        column: String,
        /// The columns the file has.
        present: String,
    },
    /// The number of atoms or entries disagrees with what the header or another source says.
    #[error("{path}: line {line}: step {step}: {what}: expected {expected}, found {found}")]
    CountMismatch {
        /// File.
        path: PathBuf,
        /// Line.
        line: u64,
        /// Timestep of the frame.
        step: u64,
        /// What was counted.
        what: String,
        /// Expected count.
        expected: u64,
        /// Actual count.
        found: u64,
    },
    /// A value is NaN or infinite.
    #[error("{path}: line {line}: field '{field}': non-finite value '{value}'")]
    NonFinite {
        /// File.
        path: PathBuf,
        /// Line.
        line: u64,
        /// Column name.
        field: String,
        /// Raw text.
        value: String,
    },
    /// A value does not parse as a number.
    #[error("{path}: line {line}: field '{field}': not a number: '{value}'")]
    NotANumber {
        /// File.
        path: PathBuf,
        /// Line.
        line: u64,
        /// Column name.
        field: String,
        /// Raw text.
        value: String,
    },
    /// The timestep (or time) decreased.
    #[error("{path}: line {line}: {what} goes backwards: {value} after {previous}")]
    Backwards {
        /// File.
        path: PathBuf,
        /// Line.
        line: u64,
        /// "timestep" or "time".
        what: String,
        /// New value.
        value: String,
        /// Previous value.
        previous: String,
    },
    /// No column of a file (or none of the needed ones) could be given a meaning.
    #[error(
        "{path}: cannot identify columns {columns}: no input deck beside the file defines them \
         and they are not names the engine writes for known computes; give a mapping with \
         --map {file}:COLUMN=MEANING (meanings: {meanings})"
    )]
    UnknownColumns {
        /// File.
        path: PathBuf,
        /// Its file name, for the suggested mapping.
        file: String,
        /// The unidentified columns.
        columns: String,
        /// Allowed meaning names.
        meanings: String,
    },
    /// The file's structure is not what its type requires.
    #[error("{path}: line {line}: {msg}")]
    Format {
        /// File.
        path: PathBuf,
        /// Line.
        line: u64,
        /// What is wrong.
        msg: String,
    },
    /// An input deck command could not be understood.
    #[error("{path}: line {line}: {msg}")]
    Deck {
        /// Deck file.
        path: PathBuf,
        /// Line of the command.
        line: u64,
        /// What is wrong.
        msg: String,
    },
    /// A `--map` or `--reference` argument is malformed or names nothing.
    #[error("{arg}: {msg}")]
    Argument {
        /// The argument as given.
        arg: String,
        /// What is wrong.
        msg: String,
    },
    /// The sources of a run do not add up to samples.
    #[error("run '{run}': {msg}")]
    Run {
        /// Run name.
        run: String,
        /// What is missing or inconsistent.
        msg: String,
    },
    /// Writing the samples failed (`msg` names the file).
    #[error("writing the samples failed: {msg}")]
    Output {
        /// Output file.
        path: PathBuf,
        /// Cause.
        msg: String,
    },
}

/// Result alias for DEM ingest.
pub type Result<T> = std::result::Result<T, DemError>;
