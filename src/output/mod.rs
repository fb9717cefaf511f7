//! Output files: HDF5 (+ XDMF for ParaView) time series of particle fields, and JSON summaries.

pub mod particles;

/// Errors writing output files.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// HDF5 library error.
    #[error("{path}: HDF5: {msg}")]
    Hdf5 {
        /// File.
        path: String,
        /// Library message.
        msg: String,
    },
    /// Plain file error.
    #[error("{path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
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
}
