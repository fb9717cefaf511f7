//! The watchdog: after every step it checks each particle for non-finite or runaway values and
//! stops the run with a diagnosis (particle, quantity, value, time, likely cause) and the
//! last good state as a checkpoint. It does no I/O: the caller decides where the checkpoint
//! goes.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::particles::Particles;

/// Limits beyond which a run is considered to have blown up.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WatchdogSettings {
    /// Largest plausible particle speed, m/s (granular flows here move at a few m/s; free
    /// fall from 1 m reaches 4.4 m/s).
    pub max_speed: f64,
    /// Largest plausible Almansi strain norm |E| (E_ij -> 1/2 under infinite stretch, so
    /// larger values can only come from an unstable transport).
    pub max_strain: f64,
}

impl WatchdogSettings {
    /// The limits with `max_speed` from the energy a scene can give a particle: no IP of a
    /// dissipative material moves faster than its fastest start `v0` (initial state or a
    /// pour's exit) plus free fall over the domain's height `height` under `gravity`,
    /// sqrt(v0^2 + 2 g H); the bound allows three times that plus 1 m/s (elastic rebound,
    /// splashes), never more than the default 100 m/s.
    pub fn from_energy(gravity: f64, height: f64, v0: f64) -> Self {
        let reach = (v0 * v0 + 2.0 * gravity.abs() * height.abs()).sqrt();
        let d = Self::default();
        WatchdogSettings {
            max_speed: (3.0 * reach + 1.0).min(d.max_speed),
            ..d
        }
    }
}

impl Default for WatchdogSettings {
    fn default() -> Self {
        WatchdogSettings {
            max_speed: 100.0,
            max_strain: 10.0,
        }
    }
}

/// Which quantity went wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Quantity {
    /// Position not finite.
    Position,
    /// Velocity not finite.
    Velocity,
    /// Speed above the limit.
    Speed,
    /// Density not finite or not positive.
    Density,
    /// Strain not finite or above the limit.
    Strain,
}

/// What the watchdog found.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Diagnosis {
    /// Index of the first offending particle (current order).
    pub particle: usize,
    /// Its stable id.
    pub id: u64,
    /// The quantity.
    pub quantity: Quantity,
    /// The offending value (a norm for vectors and tensors).
    pub value: f64,
    /// Its position (may be non-finite).
    pub position: Vector3<f64>,
    /// Simulation time at the end of the failing step, s.
    pub time: f64,
    /// Step number of the failing step.
    pub step: u64,
    /// The most likely cause, in words.
    pub cause: String,
}

impl std::fmt::Display for Diagnosis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "particle {} (id {}) has {:?} = {:e} at t = {:.6e} s (step {}), x = ({:.4e}, {:.4e}, {:.4e}); likely cause: {}",
            self.particle,
            self.id,
            self.quantity,
            self.value,
            self.time,
            self.step,
            self.position[0],
            self.position[1],
            self.position[2],
            self.cause
        )
    }
}

/// Check a state; `Err` with the first offending particle (lowest index, independent of the
/// thread count). `dt_note` is appended to the cause (e.g. an unchecked time step).
pub fn check(
    p: &Particles,
    lim: &WatchdogSettings,
    rho_max: f64,
    time: f64,
    step: u64,
    dt_note: Option<String>,
) -> Result<(), Box<Diagnosis>> {
    let bad = (0..p.len()).into_par_iter().find_first(|&i| {
        let good = p.x[i].iter().all(|c| c.is_finite())
            && p.v[i].iter().all(|c| c.is_finite())
            && p.v[i].norm() <= lim.max_speed
            && p.rho[i].is_finite()
            && p.rho[i] > 0.0
            && p.e[i].iter().all(|c| c.is_finite())
            && p.e[i].norm() <= lim.max_strain;
        !good
    });
    let Some(i) = bad else { return Ok(()) };
    let dt_hint = "the time step above the stability limit (Courant number too large or a \
                   fixed dt), or an unbounded stress from the law";
    let (quantity, value, mut cause) = if !p.x[i].iter().all(|c| c.is_finite()) {
        (Quantity::Position, p.x[i].norm(), dt_hint.to_string())
    } else if !p.v[i].iter().all(|c| c.is_finite()) {
        (Quantity::Velocity, p.v[i].norm(), dt_hint.to_string())
    } else if !(p.rho[i].is_finite() && p.rho[i] > 0.0) {
        (
            Quantity::Density,
            p.rho[i],
            format!(
                "the density left (0, rho_max = {rho_max}): the continuity equation was \
                 integrated with a step too large for the sound speed near maximum packing"
            ),
        )
    } else if !p.v[i].norm().is_finite() || p.v[i].norm() > lim.max_speed {
        (
            Quantity::Speed,
            p.v[i].norm(),
            format!(
                "speed above max_speed = {} m/s: energy is growing, from {dt_hint}, or a \
                 missing wall lets particles fall without limit",
                lim.max_speed
            ),
        )
    } else {
        (
            Quantity::Strain,
            p.e[i].norm(),
            format!(
                "|E| above max_strain = {}: the strain transport is unstable (time step) \
                 or the material never relaxes below rho_0 (check the law's rho_0)",
                lim.max_strain
            ),
        )
    };
    if let Some(note) = dt_note {
        cause.push_str("; ");
        cause.push_str(&note);
    }
    Err(Box::new(Diagnosis {
        particle: i,
        id: p.id.get(i).copied().unwrap_or(i as u64),
        quantity,
        value,
        position: p.x[i],
        time,
        step,
        cause,
    }))
}

#[cfg(test)]
mod tests {
    use super::WatchdogSettings;

    #[test]
    fn the_speed_limit_is_three_free_falls_over_the_domain() {
        // Free fall over 60 mm from rest: sqrt(2 g H) = 1.085 m/s.
        let w = WatchdogSettings::from_energy(9.81, 0.06, 0.0);
        assert!((w.max_speed - (3.0 * (2.0f64 * 9.81 * 0.06).sqrt() + 1.0)).abs() < 1e-12);
        // A start at 3 m/s over the same height: sqrt(9 + 2 g H).
        let w = WatchdogSettings::from_energy(-9.81, 0.06, 3.0);
        assert!((w.max_speed - (3.0 * (9.0 + 2.0 * 9.81 * 0.06f64).sqrt() + 1.0)).abs() < 1e-12);
        // Never above the default, and the strain limit is the default's.
        let w = WatchdogSettings::from_energy(1e6, 1.0, 0.0);
        assert_eq!(w.max_speed, WatchdogSettings::default().max_speed);
        assert_eq!(w.max_strain, WatchdogSettings::default().max_strain);
    }
}
