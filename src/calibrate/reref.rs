//! Re-referencing DEM strains to the state where the packing last crossed rho_0.
//!
//! The solver's Almansi strain is measured from the last state at or below rho_0 (the reset
//! rule, PHYSICS.md section 4); the samples' E is measured from the run's own reference. For
//! each history (one run, or a chain of runs that continue each other) this module recovers,
//! per sample, the inverse left Cauchy-Green tensor from the history's reference,
//! `Binv = I - 2E`, finds the last crossing of rho_0 and re-measures the strain from it:
//!
//! ```text
//! B'^-1 = Binv_k^(1/2) Binv_c^-1 Binv_k^(1/2),   E' = (I - B'^-1) / 2
//! ```
//!
//! **Assumption (documented, exact for the DEM cells here):** the deformation from the
//! reference to the crossing is rotation free and co-axial with the later deformation, so
//! F = V (left stretch) and `F_rel = F_k F_c^-1`. This is exact for isotropic, uniaxial-strain
//! and orthogonal-cell (pure shear) histories, and for any later deformation (simple shear
//! included) when the crossing state is isotropic or is the reference itself. The crossing is
//! located between the last sample at or below rho_0 and the next one by interpolating the
//! stretch logarithmically (exact for a constant velocity gradient of diagonal form).
//!
//! A history that never reaches rho_0 (it starts dense) is handled by
//! [`MissingHistory`]; the default assumes an isotropic compression from rho_0 to the
//! reference density, which composes exactly with any later deformation.

use super::config::{ChainConfig, MissingHistory};
use crate::samples::Sample;
use nalgebra::Matrix3;
use std::collections::BTreeMap;

/// What the re-referencing found for one history.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct HistoryInfo {
    /// Runs in the history, earliest first.
    pub runs: Vec<String>,
    /// Density at the history's reference state (E = 0), from rho_b det F, kg/m^3.
    pub rho_reference: f64,
    /// Relative spread (max - min)/mean of rho_b det F over the history.
    pub density_spread: f64,
    /// Number of crossings of rho_0 from below.
    pub crossings: usize,
    /// How the strain reference was set: "crossing", "isotropic_assumption", "kept", "dropped".
    pub reference: String,
}

/// Re-referencing errors.
#[derive(Debug, thiserror::Error)]
pub enum RerefError {
    /// I - 2E is not positive definite: E is not an Almansi strain of any deformation.
    #[error(
        "run '{run}', step {step}: E is not an Almansi strain (I - 2E has eigenvalue {eig} <= 0)"
    )]
    NotAlmansi {
        /// Run.
        run: String,
        /// Step.
        step: u64,
        /// Smallest eigenvalue.
        eig: f64,
    },
    /// rho_b det F is not constant: the strain and the density disagree.
    #[error("inconsistent units or kinematics in run(s) {runs:?}: rho_b * det(F) varies by {spread:.3} (relative; allowed {tol}) between step {step_lo} and step {step_hi}; E and rho_b disagree (strain in percent? rho_b not the cell density? wrong chain?)")]
    Inconsistent {
        /// Runs.
        runs: Vec<String>,
        /// Spread.
        spread: f64,
        /// Tolerance.
        tol: f64,
        /// Step of the smallest value.
        step_lo: u64,
        /// Step of the largest value.
        step_hi: u64,
    },
    /// A chained run is not in the samples.
    #[error("chain {chain:?}: run '{run}' has no samples")]
    MissingRun {
        /// The chain.
        chain: Vec<String>,
        /// Missing run.
        run: String,
    },
}

/// Symmetric matrix power M^t via the eigen decomposition (M symmetric positive definite).
pub fn sym_pow(m: &Matrix3<f64>, t: f64) -> Matrix3<f64> {
    let eig = m.symmetric_eigen();
    let v = eig.eigenvectors;
    let l = eig.eigenvalues.map(|x| x.max(f64::MIN_POSITIVE).powf(t));
    v * Matrix3::from_diagonal(&l) * v.transpose()
}

/// `S^(1/2) M S^(1/2)` with S symmetric positive definite (the co-axial composition).
fn sandwich(s: &Matrix3<f64>, m: &Matrix3<f64>) -> Matrix3<f64> {
    let h = sym_pow(s, 0.5);
    let r = h * m * h;
    (r + r.transpose()) * 0.5
}

/// One history prepared for repeated re-referencing (everything that does not depend on rho_0).
#[derive(Debug, Clone)]
struct PreparedHistory {
    runs: Vec<String>,
    idx: Vec<usize>,
    binv: Vec<Matrix3<f64>>,
    half: Vec<Matrix3<f64>>,
    rho: Vec<f64>,
    rho_ref: f64,
    spread: f64,
}

/// Samples prepared for re-referencing at any rho_0 (the fit re-references inside its
/// residuals when rho_0 is free, so this must be cheap: no eigen decompositions per sample).
#[derive(Debug, Clone)]
pub struct Prepared {
    histories: Vec<PreparedHistory>,
    n: usize,
}

/// Re-referenced E per sample (`None` where dropped) and one info per history.
///
/// `chains` lists runs that continue each other; every other run is its own history. Within a
/// run samples are ordered by step (time restarts after `read_restart`, step does not).
pub fn rereference(
    samples: &[Sample],
    rho_0: f64,
    missing: MissingHistory,
    chains: &[ChainConfig],
    consistency_tol: f64,
) -> Result<(Vec<Option<Matrix3<f64>>>, Vec<HistoryInfo>), RerefError> {
    Ok(prepare(samples, chains, consistency_tol)?.apply(rho_0, missing))
}

/// Order samples into histories, recover Binv and check rho_b det F (see [`rereference`]).
pub fn prepare(
    samples: &[Sample],
    chains: &[ChainConfig],
    consistency_tol: f64,
) -> Result<Prepared, RerefError> {
    let mut by_run: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, s) in samples.iter().enumerate() {
        by_run.entry(s.run.as_str()).or_default().push(i);
    }
    for v in by_run.values_mut() {
        v.sort_by(|&a, &b| {
            samples[a]
                .step
                .cmp(&samples[b].step)
                .then(samples[a].time.total_cmp(&samples[b].time))
        });
    }
    let mut histories: Vec<(Vec<String>, bool)> = Vec::new();
    let mut chained = std::collections::BTreeSet::new();
    for c in chains {
        for r in &c.runs {
            if !by_run.contains_key(r.as_str()) {
                return Err(RerefError::MissingRun {
                    chain: c.runs.clone(),
                    run: r.clone(),
                });
            }
            chained.insert(r.clone());
        }
        histories.push((c.runs.clone(), c.composed));
    }
    for r in by_run.keys() {
        if !chained.contains(*r) {
            histories.push((vec![r.to_string()], true));
        }
    }
    let mut out = Vec::new();
    for (runs, composed) in histories {
        let mut idx = Vec::new();
        let mut binv = Vec::new();
        let mut prev_end: Option<Matrix3<f64>> = None;
        for r in &runs {
            let mut last = None;
            for &i in &by_run[r.as_str()] {
                let s = &samples[i];
                let b = Matrix3::identity() - s.e * 2.0;
                let b = (b + b.transpose()) * 0.5;
                let m = b.symmetric_eigenvalues().min();
                if m <= 0.0 || !m.is_finite() {
                    return Err(RerefError::NotAlmansi {
                        run: s.run.clone(),
                        step: s.step,
                        eig: m,
                    });
                }
                let b = match (&prev_end, composed) {
                    (Some(pe), false) => sandwich(&b, pe),
                    _ => b,
                };
                last = Some(b);
                idx.push(i);
                binv.push(b);
            }
            prev_end = last;
        }
        let rref: Vec<f64> = idx
            .iter()
            .zip(&binv)
            .map(|(&i, b)| samples[i].rho_b / b.determinant().sqrt())
            .collect();
        let (mut lo, mut hi) = (0usize, 0usize);
        for k in 0..rref.len() {
            if rref[k] < rref[lo] {
                lo = k;
            }
            if rref[k] > rref[hi] {
                hi = k;
            }
        }
        let mean = rref.iter().sum::<f64>() / rref.len().max(1) as f64;
        let spread = if rref.is_empty() {
            0.0
        } else {
            (rref[hi] - rref[lo]) / mean
        };
        if spread > consistency_tol {
            return Err(RerefError::Inconsistent {
                runs: runs.clone(),
                spread,
                tol: consistency_tol,
                step_lo: samples[idx[lo]].step,
                step_hi: samples[idx[hi]].step,
            });
        }
        let half = binv.iter().map(|b| sym_pow(b, 0.5)).collect();
        let rho = idx.iter().map(|&i| samples[i].rho_b).collect();
        out.push(PreparedHistory {
            runs,
            idx,
            binv,
            half,
            rho,
            rho_ref: rref.first().copied().unwrap_or(mean),
            spread,
        });
    }
    Ok(Prepared {
        histories: out,
        n: samples.len(),
    })
}

impl Prepared {
    /// Re-referenced strains at `rho_0`.
    pub fn apply(
        &self,
        rho_0: f64,
        missing: MissingHistory,
    ) -> (Vec<Option<Matrix3<f64>>>, Vec<HistoryInfo>) {
        use rayon::prelude::*;
        let per: Vec<(Vec<(usize, Option<Matrix3<f64>>)>, HistoryInfo)> = self
            .histories
            .par_iter()
            .map(|h| h.apply(rho_0, missing))
            .collect();
        let mut out = vec![None; self.n];
        let mut infos = Vec::new();
        for (v, info) in per {
            for (i, e) in v {
                out[i] = e;
            }
            infos.push(info);
        }
        (out, infos)
    }
}

impl PreparedHistory {
    fn apply(
        &self,
        rho_0: f64,
        missing: MissingHistory,
    ) -> (Vec<(usize, Option<Matrix3<f64>>)>, HistoryInfo) {
        let rho_ref = self.rho_ref;
        // The reference state (E = 0) is a virtual first point of the history.
        let mut prev: (Matrix3<f64>, Matrix3<f64>, f64) =
            (Matrix3::identity(), Matrix3::identity(), rho_ref);
        let mut crossing: Option<Matrix3<f64>> = None;
        let mut crossings = 0usize;
        let mut below = rho_ref <= rho_0;
        let mut how = "crossing";
        if !below {
            match missing {
                MissingHistory::Isotropic => {
                    // Virtual isotropic compression rho_0 -> rho_ref: Binv_c = s^2 I,
                    // s = (rho_0/rho_ref)^(1/3); its inverse is s^-2 I.
                    let s = (rho_0 / rho_ref).powf(1.0 / 3.0);
                    crossing = Some(Matrix3::identity() / (s * s));
                    how = "isotropic_assumption";
                }
                MissingHistory::Keep => {
                    crossing = Some(Matrix3::identity());
                    how = "kept";
                }
                MissingHistory::Drop => how = "dropped",
            }
        }
        let mut out = Vec::with_capacity(self.idx.len());
        for k in 0..self.idx.len() {
            let i = self.idx[k];
            let (b, hb, rho) = (self.binv[k], self.half[k], self.rho[k]);
            if rho <= rho_0 {
                below = true;
                out.push((i, Some(Matrix3::zeros())));
            } else {
                if below {
                    // Crossed between prev and this sample: log-interpolate the stretch.
                    let (bp, hp, rp) = prev;
                    let t = if rho > rp && rp < rho_0 {
                        ((rho_0 / rp).ln() / (rho / rp).ln()).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let _ = bp;
                    let hpi = hp.try_inverse().unwrap_or_else(Matrix3::identity);
                    let step = sym_pow(&(hpi * b * hpi), t);
                    let c = hp * step * hp;
                    let c = (c + c.transpose()) * 0.5;
                    // Store the inverse of Binv_c.
                    crossing = Some(c.try_inverse().unwrap_or_else(Matrix3::identity));
                    crossings += 1;
                    below = false;
                    how = "crossing";
                }
                match &crossing {
                    Some(ci) => {
                        let bi = hb * ci * hb;
                        let bi = (bi + bi.transpose()) * 0.5;
                        out.push((i, Some((Matrix3::identity() - bi) * 0.5)));
                    }
                    // Dropped: no reference until the history first crosses rho_0.
                    None => out.push((i, None)),
                }
            }
            prev = (b, hb, rho);
        }
        (
            out,
            HistoryInfo {
                runs: self.runs.clone(),
                rho_reference: rho_ref,
                density_spread: self.spread,
                crossings,
                reference: how.to_string(),
            },
        )
    }
}
