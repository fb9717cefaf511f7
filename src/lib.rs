//! grainsph: DEM-calibrated SPH for granular flow.
//!
//! Data flow: DEM runs ([`dem`]) -> calibration samples ([`samples`]) -> fitted, frozen law
//! ([`calibrate`], [`law`]) -> SPH scenes ([`sph`]) -> measurements, HDF5 and plots.
//! See `ARCHITECTURE.md` for the module map.
#![warn(missing_docs)]

pub mod air;
pub mod calibrate;
pub mod dem;
pub mod law;
pub mod measure;
pub mod output;
pub mod plot;
pub mod samples;
pub mod scene;
pub mod sph;
pub mod sweep;

/// Code version recorded in every output (crate version plus git commit when built from a
/// checkout).
pub fn code_version() -> String {
    format!(
        "grainsph {} ({})",
        env!("CARGO_PKG_VERSION"),
        option_env!("GRAINSPH_GIT").unwrap_or("unknown commit")
    )
}
