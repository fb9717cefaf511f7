//! What a run will cost, estimated from the checked scene before anything is allocated: the
//! IP count (fills and pours), the memory that takes, the simulated time the stages allow and
//! the step count at the initial state's acoustic time step. A run beyond the limits is
//! refused unless the user says `--yes` (LAMMPS checks its memory the same way); a run far
//! beyond anything allocatable is refused outright.

use super::schema::{Dimensionality, Scene, Source};

/// Bytes per IP: state, integrator copies, neighbour and pair lists, ghosts (measured order).
pub const BYTES_PER_IP: f64 = 3.0e3;
/// IPs beyond which a scene is refused even with `--yes` (3 TB at [`BYTES_PER_IP`]).
pub const HARD_MAX_IPS: f64 = 1e9;
/// Steps beyond which a run needs `--yes`.
pub const MAX_STEPS: f64 = 1e8;

/// The estimate (every figure an order of magnitude, not a promise).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Estimate {
    /// IPs of the initial fills.
    #[serde(deserialize_with = "crate::measure::f64_or_nan")]
    pub ips_initial: f64,
    /// IPs once every pour has run (outflow not subtracted).
    #[serde(deserialize_with = "crate::measure::f64_or_nan")]
    pub ips_max: f64,
    /// Memory at `ips_max`, bytes.
    #[serde(deserialize_with = "crate::measure::f64_or_nan")]
    pub memory_bytes: f64,
    /// Simulated time the stages allow (None: a stage has no cap), s.
    pub sim_time_s: Option<f64>,
    /// Time step: the fixed one, or the acoustic bound at the initial density, s.
    #[serde(deserialize_with = "crate::measure::f64_or_nan")]
    pub dt_s: f64,
    /// Whether `dt_s` is the scene's fixed step.
    pub dt_fixed: bool,
    /// Steps over `sim_time_s`.
    pub steps: Option<f64>,
}

impl Estimate {
    /// One line for the terminal.
    pub fn describe(&self) -> String {
        let steps = match (self.steps, self.sim_time_s) {
            (Some(n), Some(t)) => format!(
                "{t} s simulated in about {n:.2e} steps of {:.2e} s ({})",
                self.dt_s,
                if self.dt_fixed {
                    "the fixed step"
                } else {
                    "the initial state's acoustic step; compaction and impacts shorten it"
                }
            ),
            _ => "a stage without a time cap: steps unknown".into(),
        };
        format!(
            "{:.3e} IPs ({:.3e} initially), about {:.2} GB; {steps}",
            self.ips_max,
            self.ips_initial,
            self.memory_bytes / 1e9
        )
    }

    /// Why the run needs `--yes` (memory beyond `available_bytes`, or more than
    /// [`MAX_STEPS`] steps), or None.
    pub fn needs_consent(&self, available_bytes: Option<f64>) -> Option<String> {
        if let Some(a) = available_bytes {
            if self.memory_bytes > 0.8 * a {
                return Some(format!(
                    "needs about {:.2} GB, beyond 80 % of the {:.2} GB available",
                    self.memory_bytes / 1e9,
                    a / 1e9
                ));
            }
        }
        match self.steps {
            Some(n) if n > MAX_STEPS => {
                Some(format!("needs about {n:.2e} steps, beyond {MAX_STEPS:.0e}"))
            }
            _ => None,
        }
    }
}

/// Estimate a scene's cost at spacing `h0` and IP mass `m0` (kg, kg/m in 2D), with the
/// law's sound speed `sound_speed(rho)`. Pure: allocates nothing in proportion to the scene.
pub fn estimate(s: &Scene, h0: f64, m0: f64, sound_speed: impl Fn(f64) -> f64) -> Estimate {
    let two_d = s.domain.dimension == Dimensionality::TwoD;
    let rho_p = s.grains.density.si;
    let mut ips_initial = 0.0;
    let mut ips_poured = 0.0;
    let mut rho_init: f64 = 0.0;
    for src in s.sources.values() {
        match src {
            Source::Fill {
                min, max, packing, ..
            } => {
                let n: f64 = (0..3)
                    .filter(|&k| !(two_d && k == 1))
                    .map(|k| ((max[k].si - min[k].si) / h0).round().max(1.0))
                    .product();
                ips_initial += n;
                rho_init = rho_init.max(packing * rho_p);
            }
            Source::Pour {
                mass_rate,
                start,
                stop,
                packing,
                ..
            } => {
                let t0 = start.map(|t| t.si).unwrap_or(0.0);
                ips_poured += mass_rate.si * (stop.si - t0).max(0.0) / m0;
                rho_init = rho_init.max(packing * rho_p);
            }
        }
    }
    let ips_max = ips_initial + ips_poured;
    let sim_time_s = super::validate::latest_end(s);
    let dt_s = match s.solver.dt_fixed {
        Some(dt) => dt.si,
        None => {
            let c = sound_speed(rho_init).max(1e-300);
            let k = s
                .solver
                .acoustic_courant
                .unwrap_or(crate::sph::Settings::default().acoustic_courant);
            // The solver's support is 2h with h ~ (support_factor / 2) h0.
            k * s.solver.support_factor * h0 / c
        }
    };
    Estimate {
        ips_initial,
        ips_max,
        memory_bytes: ips_max * BYTES_PER_IP,
        sim_time_s,
        dt_s,
        dt_fixed: s.solver.dt_fixed.is_some(),
        steps: sim_time_s.map(|t| t / dt_s),
    }
}

/// MemAvailable from /proc/meminfo, bytes (None where it cannot be read).
pub fn available_memory() -> Option<f64> {
    let t = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = t.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}
