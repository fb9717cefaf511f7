//! Output files: samples (CSV or HDF5 with provenance), HDF5 + XDMF particle time series for
//! ParaView, the air runs' cell-centred gas series beside them (HDF5 + XDMF on a rectilinear
//! grid, [`gas`]), and JSON summaries.

pub mod atomic;
pub mod gas;
pub mod particles;
mod samples;

pub use samples::*;

use std::path::PathBuf;

/// Errors writing outputs.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// File system failure.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        cause: std::io::Error,
    },
    /// CSV layer failure.
    #[error("{path}: {msg}")]
    Csv {
        /// File.
        path: PathBuf,
        /// Cause.
        msg: String,
    },
    /// HDF5 library failure.
    #[error("{path}: HDF5: {msg}")]
    Hdf5 {
        /// File.
        path: PathBuf,
        /// Cause.
        msg: String,
    },
    /// Inconsistent frame (field lengths differ).
    #[error("frame at t = {time}: field '{field}' has {got} entries, expected {want}")]
    Shape {
        /// Frame time.
        time: f64,
        /// Field.
        field: String,
        /// Entries given.
        got: usize,
        /// Entries expected (particle count).
        want: usize,
    },
    /// The extension names no known format.
    #[error("{path}: unknown output format (use .csv, .h5 or .hdf5)")]
    Format {
        /// File.
        path: PathBuf,
    },
}
