//! The drag law of Eq. 12 (pure functions).
//!
//! Drag per unit volume on the grains: S_p = 3 pi mu D_p (1 + 0.15 Re_p^0.687) n (u - u_p)
//! xi(Phi), with n the grain number density. Per IP carrying N = V_s / (pi D_p^3 / 6) grains
//! (V_s = m0 / rho_p its solid volume) the force is F = C (u - u_p) with the coefficient
//! C = 3 pi mu D_p (1 + 0.15 Re_p^0.687) xi(Phi) N, Re_p = rho_a D_p |u - u_p| / mu
//! (the particle Reynolds number at the slip speed).

use super::config::VoidageFunction;

/// Gas and grain properties the drag law needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DragLaw {
    /// Gas density rho_a, kg/m^3.
    pub rho_a: f64,
    /// Gas dynamic viscosity mu, Pa s.
    pub mu: f64,
    /// Grain diameter D_p, m.
    pub d_p: f64,
    /// Grain density rho_p, kg/m^3.
    pub rho_p: f64,
    /// Voidage function.
    pub voidage: VoidageFunction,
}

impl DragLaw {
    /// Particle Reynolds number at slip speed `w`, Re_p = rho_a D_p w / mu.
    pub fn reynolds(&self, w: f64) -> f64 {
        self.rho_a * self.d_p * w.abs() / self.mu
    }

    /// xi(Phi) at voidage `phi` and Reynolds number `re`.
    pub fn xi(&self, phi: f64, re: f64) -> f64 {
        match self.voidage {
            VoidageFunction::WenYu => phi.powf(-2.65),
            VoidageFunction::DiFelice => {
                // Di Felice's exponent; at Re -> 0 log10 diverges but exp(-inf) = 0.
                let l = re.max(1e-300).log10();
                let beta = 3.7 - 0.65 * (-(1.5 - l) * (1.5 - l) / 2.0).exp();
                phi.powf(-beta)
            }
        }
    }

    /// Drag force per grain and per unit slip velocity, N s/m:
    /// 3 pi mu D_p (1 + 0.15 Re^0.687) xi(Phi), at slip speed `w`.
    pub fn per_grain(&self, phi: f64, w: f64) -> f64 {
        let re = self.reynolds(w);
        3.0 * std::f64::consts::PI
            * self.mu
            * self.d_p
            * (1.0 + 0.15 * re.powf(0.687))
            * self.xi(phi, re)
    }

    /// Volume of one grain, m^3.
    pub fn grain_volume(&self) -> f64 {
        std::f64::consts::PI / 6.0 * self.d_p.powi(3)
    }

    /// Drag coefficient C of a body of solid volume `v_s` (N s/m): F = C (u - u_p).
    pub fn coefficient(&self, v_s: f64, phi: f64, w: f64) -> f64 {
        self.per_grain(phi, w) * v_s / self.grain_volume()
    }

    /// Drag per unit mixture volume and unit slip velocity (kg/(m^3 s)) at solid fraction
    /// 1 - phi: beta = n * per_grain.
    pub fn beta(&self, phi: f64, w: f64) -> f64 {
        (1.0 - phi) / self.grain_volume() * self.per_grain(phi, w)
    }

    /// The slip speed at which the drag balances the buoyant weight of the grains at voidage
    /// `phi` under gravity `g`: for a lone grain (phi = 1) the terminal velocity, for a bed
    /// the interstitial speed at minimum fluidisation. Per grain, in the volume-averaged
    /// model (grains feel -(1 - Phi) grad P): drag / Phi = (rho_p - rho_a) g V_grain.
    /// Solved by bisection on [0, the Stokes speed] (the drag grows monotonically with w).
    pub fn balance_slip(&self, phi: f64, g: f64) -> f64 {
        let target = (self.rho_p - self.rho_a) * g * self.grain_volume() * phi;
        let f = |w: f64| self.per_grain(phi, w) * w - target;
        // Without the Re correction the speed is larger: an upper bound.
        let mut hi = target / (3.0 * std::f64::consts::PI * self.mu * self.d_p * self.xi(phi, 1.0))
            * 2.0
            + 1e-12;
        while f(hi) < 0.0 {
            hi *= 2.0;
        }
        let mut lo = 0.0;
        for _ in 0..200 {
            let m = 0.5 * (lo + hi);
            if f(m) < 0.0 {
                lo = m;
            } else {
                hi = m;
            }
            if hi - lo <= 1e-15 * hi {
                break;
            }
        }
        0.5 * (lo + hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn glass() -> DragLaw {
        DragLaw {
            rho_a: 1.205,
            mu: 1.81e-5,
            d_p: 200e-6,
            rho_p: 2500.0,
            voidage: VoidageFunction::WenYu,
        }
    }

    /// PHYSICS.md section 6: 200 um glass beads in air fall at about 1.4 m/s.
    #[test]
    fn terminal_velocity_of_200um_glass_is_about_1_4() {
        let v = glass().balance_slip(1.0, 9.81);
        assert!((v - 1.4).abs() < 0.05, "v_t = {v}");
        // The root really balances weight and drag (relative 1e-12).
        let d = glass();
        let w = (d.rho_p - d.rho_a) * 9.81 * d.grain_volume();
        assert!((d.per_grain(1.0, v) * v - w).abs() < 1e-12 * w);
    }

    /// In the Stokes limit (tiny grains) the drag is 3 pi mu D w: v = (rho_p - rho_a) g D^2 / (18 mu).
    #[test]
    fn stokes_limit() {
        let mut d = glass();
        d.d_p = 5e-6;
        let v = d.balance_slip(1.0, 9.81);
        let stokes = (d.rho_p - d.rho_a) * 9.81 * d.d_p * d.d_p / (18.0 * d.mu);
        // Re ~ 3e-4 here, so the correction 0.15 Re^0.687 is ~ 6e-4.
        assert!((v / stokes - 1.0).abs() < 1e-3, "{v} vs {stokes}");
    }

    /// Di Felice's exponent is 3.7 - 0.65 = 3.05 at Re = 10^1.5 and tends to 3.7 far away.
    #[test]
    fn di_felice_exponent() {
        let mut d = glass();
        d.voidage = VoidageFunction::DiFelice;
        let phi: f64 = 0.5;
        assert!((d.xi(phi, 10f64.powf(1.5)) - phi.powf(-3.05)).abs() < 1e-12);
        assert!((d.xi(phi, 1e-8) / phi.powf(-3.7) - 1.0).abs() < 1e-12);
    }
}
