//! The air phase (PHYSICS.md section 6): a finite-difference gas on a fixed staggered grid,
//! two-way coupled to the SPH particles by the drag law of Eq. 12 and the air-pressure
//! gradient. Only a scene with `physics.air = true` builds any of it.
//!
//! - [`config`]: the `[air]` table ([`AirConfig`]), voidage functions, face conditions.
//! - [`drag`]: the drag law (pure), terminal and minimum-fluidisation slip by root finding.
//! - [`gas`]: the MAC grid and the volume-averaged incompressible Navier-Stokes step with
//!   implicit drag and a pressure projection.
//! - [`pcg`]: preconditioned conjugate gradients (Jacobi default; the pressure uses a
//!   multigrid V-cycle or MIC(0), `air.pressure_solver`).
//! - [`multigrid`]: the geometric multigrid V-cycle on the cell-centred grid.
//! - [`bench`](mod@bench): `grainsph bench-air`, the pressure solve with both preconditioners.
//! - [`coupling`]: [`AirCoupling`], the [`crate::sph::Coupling`] that ties both phases.
//!
//! User documentation: `docs/air.md`.

pub mod bench;
pub mod config;
pub mod coupling;
pub mod drag;
pub mod gas;
pub mod multigrid;
pub mod pcg;

pub use config::{AirConfig, FaceBc, Faces, PressureSolver, VoidageFunction};
pub use coupling::{AirCoupling, AirState, AirStats};
pub use drag::DragLaw;
pub use gas::{Gas, Grid};
pub use pcg::SolveReport;

/// Errors of the air phase.
#[derive(Debug, thiserror::Error)]
pub enum AirError {
    /// A setting is unusable; `key` is the scene key.
    #[error("`{key}`: {msg}")]
    Config {
        /// Scene key (e.g. `air.cell`).
        key: String,
        /// What is wrong.
        msg: String,
    },
    /// The gas solver failed (pressure solve not converged, non-finite field).
    #[error("air solver: {0}")]
    Solver(String),
}
