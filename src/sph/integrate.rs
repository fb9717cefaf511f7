//! Time integrators, written once against a small state trait so that the same code advances
//! a harmonic oscillator in the tests and the SPH particles in the solver (PHYSICS.md
//! section 3: positions, velocities, densities and strains all go through one integrator).
//!
//! Every scheme keeps the rates at the current state (`k0`) between steps, so a step costs:
//! Euler 1, [`Scheme::Leapfrog`] 1 and RK4 4 evaluations.

/// The operations an integrator needs on a state. The rates of a state have the same type:
/// the rate of the position slot is the velocity, that of the velocity slot the acceleration.
pub trait OdeState: Clone + Send {
    /// self = base + sum_k c_k f_k.
    fn set_lincomb(&mut self, base: &Self, terms: &[(f64, &Self)]);
    /// positions += c * (acceleration slot of f). Used by the leapfrog position update.
    fn add_position_kick(&mut self, f: &Self, c: f64);
    /// In a rates object: set the position-rate slot to the velocity of state `y`.
    fn set_position_rate_from(&mut self, y: &Self);
    /// self = o (reusing storage).
    fn copy_from(&mut self, o: &Self);
    /// Reorder (and possibly shrink): `new[k] = old[perm[k]]`.
    fn permute(&mut self, perm: &[usize]);
}

/// A system of ODEs y' = f(t, y). `rates` may change `y` (e.g. summation density sets the
/// density slot); `project` applies constraints after a completed step.
pub trait OdeSystem<S: OdeState> {
    /// Error type of an evaluation.
    type Error;
    /// Evaluate f(t, y) into `f`; `dt` is the current step (for rate-level stick friction).
    fn rates(&mut self, t: f64, dt: f64, y: &mut S, f: &mut S) -> Result<(), Self::Error>;
    /// Constrain the state after a step (density clamp, strain reset...). Default: nothing.
    fn project(&mut self, _t: f64, _y: &mut S) {}
}

/// Time-integration scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// Explicit Euler, first order; one evaluation per step. For comparison only.
    Euler,
    /// Second-order kick-drift-kick leapfrog generalised to the whole state (default).
    /// x_{n+1} = x_n + dt v_n + dt^2/2 a_n; the other slots are predicted with Euler,
    /// evaluated once, and corrected with the trapezoidal rule
    /// y_{n+1} = y_n + dt/2 (f_n + f_{n+1}). For forces that depend on positions only this is
    /// exactly velocity Verlet (symplectic); the rates carried into the next step are those
    /// at the predicted state (PEC mode), which keeps second order with one evaluation.
    #[default]
    Leapfrog,
    /// Classical fourth-order Runge-Kutta; four evaluations per step.
    Rk4,
}

impl Scheme {
    /// Formal order of accuracy.
    pub fn order(self) -> u32 {
        match self {
            Scheme::Euler => 1,
            Scheme::Leapfrog => 2,
            Scheme::Rk4 => 4,
        }
    }
    /// Force evaluations per step.
    pub fn evaluations_per_step(self) -> u32 {
        match self {
            Scheme::Euler | Scheme::Leapfrog => 1,
            Scheme::Rk4 => 4,
        }
    }
    /// Stable name (as used in scene files).
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Euler => "euler",
            Scheme::Leapfrog => "leapfrog",
            Scheme::Rk4 => "rk4",
        }
    }
}

/// An integrator with its preallocated buffers.
#[derive(Debug, Clone)]
pub struct Stepper<S: OdeState> {
    scheme: Scheme,
    /// State at the start of the current/last step (the watchdog's checkpoint).
    y0: S,
    /// Rates at the current state (valid when `valid`).
    k0: S,
    k: [S; 3],
    valid: bool,
}

impl<S: OdeState> Stepper<S> {
    /// A stepper for `scheme`; `like` gives the buffer shapes.
    pub fn new(scheme: Scheme, like: &S) -> Self {
        Stepper {
            scheme,
            y0: like.clone(),
            k0: like.clone(),
            k: [like.clone(), like.clone(), like.clone()],
            valid: false,
        }
    }

    /// The scheme in use.
    pub fn scheme(&self) -> Scheme {
        self.scheme
    }

    /// Forget the stored rates (after the state was changed from outside).
    pub fn invalidate(&mut self) {
        self.valid = false;
    }

    /// Whether rates at the current state are stored.
    pub fn has_rates(&self) -> bool {
        self.valid
    }

    /// Rates at the current state, if evaluated.
    pub fn rates(&self) -> Option<&S> {
        self.valid.then_some(&self.k0)
    }

    /// Stored rates, mutable (a coupling adds its frozen acceleration), if evaluated.
    pub fn rates_mut(&mut self) -> Option<&mut S> {
        self.valid.then_some(&mut self.k0)
    }

    /// Install stored rates (resuming from a checkpoint).
    pub fn set_rates(&mut self, f: &S) {
        self.k0.copy_from(f);
        self.valid = true;
    }

    /// State at the start of the last step.
    pub fn start_state(&self) -> &S {
        &self.y0
    }

    /// Reorder the stored rates together with the state (sorting, removal).
    pub fn permute(&mut self, perm: &[usize]) {
        if self.valid {
            self.k0.permute(perm);
        }
    }

    /// Evaluate the rates at `y` if they are not stored.
    pub fn ensure_rates<Sys: OdeSystem<S>>(
        &mut self,
        sys: &mut Sys,
        t: f64,
        dt: f64,
        y: &mut S,
    ) -> Result<(), Sys::Error> {
        if !self.valid {
            sys.rates(t, dt, y, &mut self.k0)?;
            self.valid = true;
        }
        Ok(())
    }

    /// Advance `y` from `t` to `t + dt`.
    pub fn step<Sys: OdeSystem<S>>(
        &mut self,
        sys: &mut Sys,
        t: f64,
        dt: f64,
        y: &mut S,
    ) -> Result<(), Sys::Error> {
        self.ensure_rates(sys, t, dt, y)?;
        self.y0.copy_from(y);
        // Rates are invalid until the final evaluation of this step succeeds.
        self.valid = false;
        match self.scheme {
            Scheme::Euler => {
                y.set_lincomb(&self.y0, &[(dt, &self.k0)]);
                sys.project(t + dt, y);
                sys.rates(t + dt, dt, y, &mut self.k0)?;
            }
            Scheme::Leapfrog => {
                y.set_lincomb(&self.y0, &[(dt, &self.k0)]);
                y.add_position_kick(&self.k0, 0.5 * dt * dt);
                let [k1, _, _] = &mut self.k;
                sys.rates(t + dt, dt, y, k1)?;
                // Trapezoidal corrector; for the position slot it reproduces the predictor.
                y.set_lincomb(&self.y0, &[(0.5 * dt, &self.k0), (0.5 * dt, k1)]);
                sys.project(t + dt, y);
                std::mem::swap(&mut self.k0, k1);
                // The rates were evaluated at the predicted velocity; the next position
                // update must use the corrected one (else it is not velocity Verlet).
                self.k0.set_position_rate_from(y);
            }
            Scheme::Rk4 => {
                let [k2, k3, k4] = &mut self.k;
                y.set_lincomb(&self.y0, &[(0.5 * dt, &self.k0)]);
                sys.rates(t + 0.5 * dt, dt, y, k2)?;
                y.set_lincomb(&self.y0, &[(0.5 * dt, k2)]);
                sys.rates(t + 0.5 * dt, dt, y, k3)?;
                y.set_lincomb(&self.y0, &[(dt, k3)]);
                sys.rates(t + dt, dt, y, k4)?;
                let c = dt / 6.0;
                y.set_lincomb(
                    &self.y0,
                    &[(c, &self.k0), (2.0 * c, k2), (2.0 * c, k3), (c, k4)],
                );
                sys.project(t + dt, y);
                sys.rates(t + dt, dt, y, &mut self.k0)?;
            }
        }
        self.valid = true;
        Ok(())
    }
}
