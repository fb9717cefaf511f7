//! The one hook through which another phase (the air of `crate::air`) acts on the IPs.
//!
//! A [`Coupling`] is asked, at the start of every SPH step, for an extra acceleration per
//! particle; the solver holds it constant over the whole step (operator splitting with the
//! exchange force frozen over the step). Every stage of every integrator sees the same
//! extra acceleration, so the step adds exactly `a_i dt` to the velocity of particle i
//! (Euler, leapfrog and RK4 alike: their weights sum to one), and the momentum the
//! particles gain is `m0 sum_i a_i dt` to round-off. That is what lets the other phase lose
//! exactly the same. The stored rates between steps stay those of the SPH equations alone.
//!
//! A coupling may also name a synchronisation time that the next step must not pass (the
//! end of its own, longer, time step): the solver then shortens that one step. A solver
//! without a coupling skips all of this (one `Option` test per step, no allocation).

use nalgebra::Vector3;

use super::boundary::Boundaries;
use super::integrate::OdeSystem;
use super::kernel::Dim;
use super::particles::Particles;

/// What a coupling sees at the start of an SPH step.
#[derive(Debug, Clone, Copy)]
pub struct CouplingInput<'a> {
    /// Time at the start of the step, s.
    pub time: f64,
    /// The step about to be taken, s.
    pub dt: f64,
    /// IP mass m0, kg (kg/m in 2D).
    pub m0: f64,
    /// Dimension of the SPH problem.
    pub dim: Dim,
    /// The particle state at `time`.
    pub particles: &'a Particles,
    /// Walls (with their enabled flags: gates), periodic axes, outflow.
    pub boundaries: &'a Boundaries,
}

/// Another phase acting on the IPs through an extra acceleration held over each SPH step.
pub trait Coupling: Send {
    /// A time the step that starts at `time` must not pass (None: no constraint).
    fn sync_time(&self, time: f64) -> Option<f64>;
    /// Write the extra acceleration (m/s^2) of every particle of `input.particles`, in their
    /// current order, into `acc` (resized by the caller to the particle count, zeroed).
    /// It is held constant over `[input.time, input.time + input.dt]`.
    fn accelerations(
        &mut self,
        input: &CouplingInput<'_>,
        acc: &mut [Vector3<f64>],
    ) -> Result<(), String>;
    /// A JSON report of the coupling (cost, balance, solver statistics) for summaries.
    fn report(&self) -> serde_json::Value;
    /// The coupling's whole state for a checkpoint (None: nothing to save; the runner
    /// restores it into the coupling it builds on resume).
    fn save_state(&self) -> Option<serde_json::Value> {
        None
    }
    /// The coupling as [`std::any::Any`], so a caller that knows the concrete phase (the
    /// runner writing the air's gas fields) can read it (None: not offered).
    fn as_any(&self) -> Option<&dyn std::any::Any> {
        None
    }
}

/// An ODE system with a frozen extra acceleration added to every evaluation.
pub(crate) struct WithExtra<'a, Sys> {
    pub(crate) sys: &'a mut Sys,
    pub(crate) acc: &'a [Vector3<f64>],
}

impl<Sys: OdeSystem<Particles>> OdeSystem<Particles> for WithExtra<'_, Sys> {
    type Error = Sys::Error;
    fn rates(
        &mut self,
        t: f64,
        dt: f64,
        y: &mut Particles,
        f: &mut Particles,
    ) -> Result<(), Self::Error> {
        self.sys.rates(t, dt, y, f)?;
        for (a, e) in f.v.iter_mut().zip(self.acc) {
            *a += e;
        }
        Ok(())
    }
    fn project(&mut self, t: f64, y: &mut Particles) {
        self.sys.project(t, y);
    }
}

/// Add (`sign` = 1) or remove (`sign` = -1) the extra acceleration from stored rates.
pub(crate) fn shift_rates(f: &mut Particles, acc: &[Vector3<f64>], sign: f64) {
    for (a, e) in f.v.iter_mut().zip(acc) {
        *a += e * sign;
    }
}
