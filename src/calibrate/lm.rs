//! Levenberg-Marquardt as an argmin [`Solver`]: damped Gauss-Newton whose damping acts as the
//! step control (a step is accepted only if it lowers the cost; otherwise the damping grows
//! and the step shortens and turns towards steepest descent, which is what a line search does
//! for plain Gauss-Newton). Marquardt's diagonal scaling makes it invariant to parameter units;
//! Nielsen's damping update.

use argmin::core::{
    ArgminFloat, Error, IterState, Jacobian, Operator, Problem, Solver, State, TerminationReason,
    TerminationStatus, KV,
};
use nalgebra::{DMatrix, DVector};

/// Levenberg-Marquardt settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevenbergMarquardt {
    mu: f64,
    nu: f64,
    /// Stop when a step lowers |r|^2 by less than this fraction.
    pub ftol: f64,
    /// Stop when the step is smaller than this relative to |x| + xtol.
    pub xtol: f64,
    /// Rejected trial steps per iteration before giving up.
    pub max_trials: usize,
    /// Use geodesic acceleration.
    pub geodesic: bool,
    converged: bool,
}

impl Default for LevenbergMarquardt {
    fn default() -> Self {
        LevenbergMarquardt {
            mu: 1e-3,
            nu: 2.0,
            ftol: 1e-15,
            xtol: 1e-14,
            max_trials: 40,
            geodesic: true,
            converged: false,
        }
    }
}

impl<O> Solver<O, IterState<DVector<f64>, (), (), (), (), f64>> for LevenbergMarquardt
where
    O: Operator<Param = DVector<f64>, Output = DVector<f64>>
        + Jacobian<Param = DVector<f64>, Jacobian = DMatrix<f64>>,
{
    fn name(&self) -> &str {
        "Levenberg-Marquardt"
    }

    fn init(
        &mut self,
        problem: &mut Problem<O>,
        state: IterState<DVector<f64>, (), (), (), (), f64>,
    ) -> Result<(IterState<DVector<f64>, (), (), (), (), f64>, Option<KV>), Error> {
        let x = state
            .get_param()
            .cloned()
            .ok_or_else(|| Error::msg("Levenberg-Marquardt needs an initial parameter vector"))?;
        let r = problem.apply(&x)?;
        let c = r.norm_squared();
        Ok((state.param(x).cost(c), None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<O>,
        state: IterState<DVector<f64>, (), (), (), (), f64>,
    ) -> Result<(IterState<DVector<f64>, (), (), (), (), f64>, Option<KV>), Error> {
        let x = state
            .get_param()
            .cloned()
            .ok_or_else(|| Error::msg("Levenberg-Marquardt lost its parameter vector"))?;
        let r = problem.apply(&x)?;
        let c = r.norm_squared();
        let j = problem.jacobian(&x)?;
        let a = j.transpose() * &j;
        let g = j.transpose() * &r;
        let n = x.len();
        // First-order optimality: the largest cosine between the residual and a Jacobian
        // column (scale free). Small steps alone are not convergence in a curved valley, where
        // a large damping makes every accepted step tiny.
        let cosmax = (0..n)
            .map(|i| g[i].abs() / (a[(i, i)] * c).sqrt().max(1e-300))
            .fold(0.0f64, f64::max);
        if cosmax < 1e-10 || c == 0.0 {
            self.converged = true;
            return Ok((state.param(x).cost(c), None));
        }
        // Marquardt scaling: damping proportional to the diagonal (floored so a zero column
        // cannot make the system singular).
        let dmax = (0..n).map(|i| a[(i, i)]).fold(0.0f64, f64::max).max(1e-300);
        let diag: Vec<f64> = (0..n).map(|i| a[(i, i)].max(1e-12 * dmax)).collect();
        let mut trials = 0;
        loop {
            let mut m = a.clone();
            for i in 0..n {
                m[(i, i)] += self.mu * diag[i];
            }
            let chol = m.cholesky();
            let step = chol.as_ref().map(|ch| ch.solve(&(-&g)));
            // Geodesic acceleration (Transtrum & Sethna 2012): a second-order correction along
            // the curved valleys typical of amplitude-shape pairs such as a (|E| + e0)^b,
            // from one extra residual evaluation; used only while it stays small.
            let step = match (step, chol.as_ref()) {
                (Some(v), Some(ch)) if self.geodesic => {
                    let h = 0.1;
                    let rh = problem.apply(&(&x + &v * h))?;
                    let rvv = ((rh - &r) / h - &j * &v) * (2.0 / h);
                    let acc = ch.solve(&(-(j.transpose() * rvv)));
                    if acc.iter().all(|a| a.is_finite()) && 2.0 * acc.norm() <= 0.75 * v.norm() {
                        Some(v + acc * 0.5)
                    } else {
                        None
                    }
                }
                (s, _) => s,
            };
            if let Some(dx) = step {
                let xn = &x + &dx;
                let rn = problem.apply(&xn)?;
                let cn = rn.norm_squared();
                // Predicted decrease of the linear model.
                let pred = -(dx.dot(&g) * 2.0 + (&j * &dx).norm_squared());
                let pred = -pred;
                if cn.is_finite() && cn < c {
                    let rho = if pred.abs() > 0.0 {
                        (c - cn) / pred.abs()
                    } else {
                        1.0
                    };
                    self.mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
                    self.nu = 2.0;
                    let small_f = (c - cn) <= self.ftol * c;
                    let small_x = dx.norm() <= self.xtol * (x.norm() + self.xtol);
                    // Trust small changes only when the step was close to Gauss-Newton.
                    self.converged = (small_f || small_x) && self.mu < 1e-2;
                    return Ok((state.param(xn).cost(cn), None));
                }
                if dx.norm() <= self.xtol * (x.norm() + self.xtol) {
                    self.converged = true;
                    return Ok((state.param(x).cost(c), None));
                }
            }
            self.mu *= self.nu;
            self.nu *= 2.0;
            trials += 1;
            if trials >= self.max_trials || !self.mu.is_finite() {
                // No downhill step at any damping: a (numerical) minimum.
                self.converged = true;
                return Ok((state.param(x).cost(c), None));
            }
        }
    }

    fn terminate(
        &mut self,
        _state: &IterState<DVector<f64>, (), (), (), (), f64>,
    ) -> TerminationStatus {
        if self.converged {
            TerminationStatus::Terminated(TerminationReason::SolverConverged)
        } else {
            TerminationStatus::NotTerminated
        }
    }
}

/// Keep the unused-import lint quiet for the float trait used by argmin's generic bounds.
#[allow(dead_code)]
fn _float<F: ArgminFloat>() {}
