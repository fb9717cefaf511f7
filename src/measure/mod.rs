//! Measurements on simulation results (pure functions: no I/O).
//!
//! Each measurement is the number an experimentalist would quote, with an uncertainty:
//! the steady discharge rate of a hopper, the angle of repose of a heap, the normal-stress
//! profile under a pile and its mass balance.

mod discharge;
mod fit;
mod pile;
mod repose;
mod stream;

pub use discharge::{steady_discharge_rate, DischargeRate};
pub use fit::{linear_fit, LineFit};
pub use pile::{plate_stress_profile, PlateProfile, StressBin};
pub use repose::{free_surface, heap_flanks, repose_angle, ReposeAngle, SurfacePoint};
pub use stream::{mean_stream, stream_width, StreamSlice};

/// Errors from a measurement that has too little data to mean anything.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MeasureError {
    /// Fewer points than the measurement needs.
    #[error("{what}: needs at least {need} points, got {got}")]
    TooFewPoints {
        /// Which measurement.
        what: &'static str,
        /// Minimum number.
        need: usize,
        /// Number available.
        got: usize,
    },
    /// The data are degenerate (e.g. all x equal).
    #[error("{what}: {why}")]
    Degenerate {
        /// Which measurement.
        what: &'static str,
        /// Reason.
        why: String,
    },
}
