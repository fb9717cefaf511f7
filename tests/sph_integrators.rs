//! Integrators alone, on oscillators with analytic solutions: Euler, leapfrog and RK4 show
#![allow(clippy::needless_range_loop)] // index loops mirror the SPH sums over particles
//! their orders 1, 2 and 4 (STYLE.md: each scheme tested on a harmonic oscillator before it
//! meets SPH).

use grainsph::sph::integrate::{OdeState, OdeSystem, Stepper};
use grainsph::sph::Scheme;

/// x, v and a passive first-order slot q (like density or strain: not a position).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Osc {
    x: f64,
    v: f64,
    q: f64,
}

impl OdeState for Osc {
    fn set_lincomb(&mut self, b: &Self, terms: &[(f64, &Self)]) {
        *self = *b;
        for (c, f) in terms {
            self.x += c * f.x;
            self.v += c * f.v;
            self.q += c * f.q;
        }
    }
    fn add_position_kick(&mut self, f: &Self, c: f64) {
        self.x += c * f.v;
    }
    fn set_position_rate_from(&mut self, y: &Self) {
        self.x = y.v;
    }
    fn copy_from(&mut self, o: &Self) {
        *self = *o;
    }
    fn permute(&mut self, _p: &[usize]) {}
}

/// Damped oscillator x'' = -w^2 x - 2 z w x' (velocity-dependent force, like artificial
/// viscosity) and q' = x - q (a slot whose rate depends on the state, like continuity).
struct Damped {
    w: f64,
    z: f64,
}

impl OdeSystem<Osc> for Damped {
    type Error = ();
    fn rates(&mut self, _t: f64, _dt: f64, y: &mut Osc, f: &mut Osc) -> Result<(), ()> {
        f.x = y.v;
        f.v = -self.w * self.w * y.x - 2.0 * self.z * self.w * y.v;
        f.q = y.x - y.q;
        Ok(())
    }
}

/// Exact solution for x(0) = 1, v(0) = 0, q(0) = 0 (underdamped), by closed form for x, v
/// and a fine RK4-independent quadrature for q: q(t) = int_0^t e^(s - t) x(s) ds done with
/// composite Simpson on 20000 intervals (error ~1e-16).
fn exact(w: f64, z: f64, t: f64) -> Osc {
    let wd = w * (1.0 - z * z).sqrt();
    let x = |s: f64| (-z * w * s).exp() * ((wd * s).cos() + z * w / wd * (wd * s).sin());
    let v = -(-z * w * t).exp() * (w * w / wd) * (wd * t).sin();
    let n = 20000;
    let hs = t / n as f64;
    let mut q = 0.0;
    for k in 0..=n {
        let s = k as f64 * hs;
        let c = if k == 0 || k == n {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        };
        q += c * (s - t).exp() * x(s);
    }
    Osc {
        x: x(t),
        v,
        q: q * hs / 3.0,
    }
}

fn error(scheme: Scheme, steps: usize, z: f64) -> f64 {
    let (w, t_end) = (2.0 * std::f64::consts::PI, 1.0);
    let mut sys = Damped { w, z };
    let mut y = Osc {
        x: 1.0,
        v: 0.0,
        q: 0.0,
    };
    let mut st = Stepper::new(scheme, &y);
    let dt = t_end / steps as f64;
    for k in 0..steps {
        st.step(&mut sys, k as f64 * dt, dt, &mut y)
            .expect("no error");
    }
    let e = exact(w, z, t_end);
    ((y.x - e.x).powi(2) + (y.v - e.v).powi(2) / (w * w) + (y.q - e.q).powi(2)).sqrt()
}

fn observed_order(scheme: Scheme, z: f64, n0: usize) -> f64 {
    let e1 = error(scheme, n0, z);
    let e2 = error(scheme, 2 * n0, z);
    let e3 = error(scheme, 4 * n0, z);
    // Mean of the two successive ratios.
    0.5 * ((e1 / e2).log2() + (e2 / e3).log2())
}

#[test]
fn harmonic_oscillator_orders() {
    // Undamped (leapfrog is velocity Verlet here) and damped (velocity-dependent force and a
    // state-dependent first-order slot: the PEC form of the leapfrog must stay second order).
    for z in [0.0, 0.1] {
        for (scheme, n0) in [
            (Scheme::Euler, 400),
            (Scheme::Leapfrog, 50),
            (Scheme::Rk4, 25),
        ] {
            let p = observed_order(scheme, z, n0);
            let expect = scheme.order() as f64;
            // Asymptotic regime: within 0.15 of the formal order.
            assert!(
                (p - expect).abs() < 0.15,
                "{scheme:?} z = {z}: observed order {p}, expected {expect}"
            );
        }
    }
}

#[test]
fn leapfrog_conserves_oscillator_energy_over_long_times() {
    // Symplectic for position-dependent forces: the energy error stays bounded (O(dt^2))
    // instead of drifting; 100 periods at 50 steps per period.
    let w = 2.0 * std::f64::consts::PI;
    let mut sys = Damped { w, z: 0.0 };
    let mut y = Osc {
        x: 1.0,
        v: 0.0,
        q: 0.0,
    };
    let mut st = Stepper::new(Scheme::Leapfrog, &y);
    let dt = 1.0 / 50.0;
    let e0 = 0.5 * w * w;
    let mut worst: f64 = 0.0;
    for k in 0..5000 {
        st.step(&mut sys, k as f64 * dt, dt, &mut y).expect("ok");
        let e = 0.5 * y.v * y.v + 0.5 * w * w * y.x * y.x;
        worst = worst.max((e - e0).abs() / e0);
    }
    // Velocity Verlet conserves v^2 + w^2 x^2 (1 - (w dt)^2/4) exactly, so the energy error
    // is bounded by (w dt)^2 / 4 ~ 0.4 % and does not grow.
    assert!(
        worst < (w * dt).powi(2) / 4.0 * (1.0 + 1e-6),
        "energy error {worst}"
    );
}
