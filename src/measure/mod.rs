//! Measurements on simulation results (pure functions: no I/O).
//!
//! Each measurement is the number an experimentalist would quote, with an uncertainty:
//! the steady discharge rate of a hopper, the angle of repose of a heap, the normal-stress
//! profile under a pile and its mass balance, the stress on a wall against depth (and
//! Janssen's silo solution), Beverloo's law fitted to rates against orifice size, a
//! hopper's flow pattern (mass or funnel flow), the dynamic angle of repose of a bed in a
//! rotating drum.

mod beverloo;
mod discharge;
mod drum;
mod fit;
mod flow_pattern;
mod pile;
mod repose;
mod stream;
mod wall_stress;

pub use beverloo::{beverloo_fixed, beverloo_free, BeverlooFit};
pub use discharge::{steady_discharge_rate, DischargeRate};
pub use drum::{drum_surface, DrumSurface};
pub use fit::{linear_fit, LineFit};
pub use flow_pattern::{
    flow_pattern, BinSums, CentreLine, FlowFrame, FlowPattern, FlowPatternBin, FlowPatternGrid,
    FlowPatternSums, FlowVerdict, WallFlow, WallLine, MASS_FLOW_RATIO, MIN_BIN_SAMPLES,
};
pub use pile::{plate_stress_profile, PlateProfile, StressBin};
pub use repose::{
    free_surface, heap_flanks, repose_angle, repose_angle_above, ReposeAngle, SurfacePoint,
};
pub use stream::{mean_stream, stream_width, StreamSlice};
pub use wall_stress::{janssen_wall_stress, wall_stress_profile, WallLoad, WallStressBin};

/// Reads an f64 field as serde_json writes it: a non-finite value is written as `null` (JSON
/// has no NaN) and read back as NaN. For `#[serde(deserialize_with = "f64_or_nan")]` on the
/// fields of the measurements' results, which `summary.json` carries.
pub fn f64_or_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    use serde::Deserialize;
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// [`f64_or_nan`] for a pair.
pub fn f64_pair_or_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    use serde::Deserialize;
    let v = <[Option<f64>; 2]>::deserialize(d)?;
    Ok([v[0].unwrap_or(f64::NAN), v[1].unwrap_or(f64::NAN)])
}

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
