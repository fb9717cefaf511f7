//! Synthetic calibration samples from a known law: round-trip tests and the fit benchmark.
//!
//! A run is a sequence of phases of constant velocity gradient l; F(t) = expm(l t) F_start,
//! rho = rho_start / det F, E = (I - F^-T F^-1)/2 from the run's start (what a DEM ingest
//! writes), D = (l + l^T)/2. The stress is the law evaluated at the strain measured exactly
//! from the last crossing of rho_0 (computed analytically per phase), or, for a run that starts
//! dense, from a virtual isotropic compression from rho_0 (the calibration's default
//! `missing_history`). Noise: independent Gaussian on each stress component.

use crate::law::{ClampCounts, ConstitutiveLaw, YuuUmekage};
use crate::samples::Sample;
use nalgebra::Matrix3;
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;

/// One phase of constant velocity gradient.
#[derive(Debug, Clone, PartialEq)]
pub struct Phase {
    /// Velocity gradient l, 1/s.
    pub l: Matrix3<f64>,
    /// Duration, s.
    pub duration: f64,
    /// Samples recorded in the phase (evenly spaced, at the end of each interval).
    pub samples: usize,
}

/// One synthetic run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Run name.
    pub name: String,
    /// Density at the run's reference state, kg/m^3.
    pub rho_start: f64,
    /// Phases in order.
    pub phases: Vec<Phase>,
}

/// expm of a 3x3 matrix by scaling and squaring with a Taylor series (exact to round-off for
/// the small velocity-gradient products used here).
pub fn expm(a: &Matrix3<f64>) -> Matrix3<f64> {
    let n = a.norm();
    let mut s = 0;
    let mut scale = 1.0;
    while n * scale > 0.5 {
        scale *= 0.5;
        s += 1;
    }
    let b = a * scale;
    let mut term = Matrix3::identity();
    let mut sum = Matrix3::identity();
    for k in 1..20 {
        term = term * b / k as f64;
        sum += term;
    }
    for _ in 0..s {
        sum = sum * sum;
    }
    sum
}

fn almansi(f: &Matrix3<f64>) -> Matrix3<f64> {
    let fi = f.try_inverse().unwrap_or_else(Matrix3::identity);
    let e = (Matrix3::identity() - fi.transpose() * fi) * 0.5;
    (e + e.transpose()) * 0.5
}

/// Standard normal deviate (Box-Muller).
fn normal<R: Rng>(rng: &mut R) -> f64 {
    let u1: f64 = rng.gen::<f64>().max(1e-300);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Samples of `runs` under `law`; `noise` is the standard deviation of the Gaussian noise on
/// each stress component, Pa. `particle_density` sets phi = rho_b / rho_p.
pub fn generate(
    law: &YuuUmekage,
    runs: &[RunSpec],
    noise: f64,
    particle_density: f64,
    seed: u64,
) -> Vec<Sample> {
    let law = law.unbounded();
    let rho_0 = law.rho_0();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for run in runs {
        let mut f = Matrix3::identity();
        let mut t = 0.0;
        let mut step = 0u64;
        // F at the last crossing (None while at or below rho_0).
        let mut fc: Option<Matrix3<f64>> = if run.rho_start > rho_0 {
            // Virtual isotropic compression from rho_0: F_c = s^-1 I relative to the start.
            let s = (rho_0 / run.rho_start).powf(1.0 / 3.0);
            Some(Matrix3::identity() / s)
        } else {
            None
        };
        for ph in &run.phases {
            let f0 = f;
            let rho_ph: f64 = run.rho_start / f0.determinant();
            let tr: f64 = ph.l.trace();
            // Crossing of rho_0 from below within this phase: rho(t) = rho_ph exp(-tr t).
            let t_cross = if fc.is_none() && tr < 0.0 && rho_ph <= rho_0 {
                Some((rho_0 / rho_ph).ln() / (-tr))
            } else {
                None
            };
            let t_below = if fc.is_some() && tr > 0.0 && rho_ph > rho_0 {
                Some((rho_ph / rho_0).ln() / tr)
            } else {
                None
            };
            let d = (ph.l + ph.l.transpose()) * 0.5;
            for j in 1..=ph.samples {
                let tau = ph.duration * j as f64 / ph.samples as f64;
                f = expm(&(ph.l * tau)) * f0;
                let rho = run.rho_start / f.determinant();
                if let Some(tc) = t_cross {
                    if tau >= tc && fc.is_none() {
                        fc = Some(expm(&(ph.l * tc)) * f0);
                    }
                }
                if let Some(tb) = t_below {
                    if tau >= tb {
                        fc = None;
                    }
                }
                let e_true = match (&fc, rho > rho_0) {
                    (Some(c), true) => almansi(&(f * c.try_inverse().unwrap())),
                    _ => Matrix3::zeros(),
                };
                let mut cl = ClampCounts::default();
                let mut s = law.stress(&e_true, &d, rho, &mut cl);
                if noise > 0.0 {
                    for (a, b) in crate::samples::VOIGT_PAIRS {
                        let n = noise * normal(&mut rng);
                        s[(a, b)] += n;
                        if a != b {
                            s[(b, a)] = s[(a, b)];
                        }
                    }
                }
                step += 100;
                out.push(Sample {
                    run: run.name.clone(),
                    step,
                    time: t + tau,
                    rho_b: rho,
                    phi: rho / particle_density,
                    e: almansi(&f),
                    d,
                    s,
                    extra: BTreeMap::new(),
                });
            }
            t += ph.duration;
        }
    }
    out
}

/// The standard synthetic test matrix (mirrors the DEM matrix): isotropic compression through
/// rho_0, uniaxial-strain compression at three initial densities, plane-strain pure shear,
/// simple shear and two-plane shear, each shear at two rates. `per_phase` samples per phase.
pub fn standard_runs(rho_0: f64, rho_max: f64, per_phase: usize) -> Vec<RunSpec> {
    let w = rho_max - rho_0;
    let z = Matrix3::zeros();
    let mut runs = Vec::new();
    // Isotropic: from 0.9 rho_0 to rho_0 + 0.6 w at volumetric rate 3 r.
    let r = 1.0;
    let target = rho_0 + 0.6 * w;
    let dur = (target / (0.9 * rho_0)).ln() / (3.0 * r);
    runs.push(RunSpec {
        name: "iso_a".into(),
        rho_start: 0.9 * rho_0,
        phases: vec![Phase {
            l: Matrix3::identity() * -r,
            duration: dur,
            samples: 2 * per_phase,
        }],
    });
    for (k, frac) in [0.15, 0.3, 0.45].iter().enumerate() {
        let mut l = z;
        l[(2, 2)] = -0.5;
        runs.push(RunSpec {
            name: format!("uniax_{k}"),
            rho_start: rho_0 + frac * w,
            phases: vec![Phase {
                l,
                duration: 0.08,
                samples: per_phase,
            }],
        });
    }
    for (k, rate) in [2.0, 20.0].iter().enumerate() {
        let frac = [0.25, 0.4][k];
        let rho = rho_0 + frac * w;
        let mut lp = z;
        lp[(0, 0)] = *rate;
        lp[(2, 2)] = -*rate;
        let mut ls = z;
        ls[(0, 1)] = *rate;
        let mut lt = z;
        lt[(0, 1)] = *rate;
        lt[(0, 2)] = 0.5 * rate;
        let mut lu = z;
        lu[(1, 2)] = *rate;
        lu[(1, 0)] = -0.7 * rate;
        let strain = 0.05;
        for (name, l) in [
            ("shear", lp),
            ("sshear", ls),
            ("tshear", lt),
            ("tshear2", lu),
        ] {
            runs.push(RunSpec {
                name: format!("{name}_{k}"),
                rho_start: rho,
                phases: vec![Phase {
                    l,
                    duration: strain / rate,
                    samples: per_phase,
                }],
            });
        }
    }
    runs
}

/// A calibration config (TOML) whose families and options are those of `law`, every initial
/// value off the law's by the factor (1 + `perturb`) (shape parameters) or (1 - `perturb`)
/// (amplitudes), zero-family coefficients left out; `gamma_fixed` fixes gamma at the law's
/// value (removing the gauge, so fitted values compare directly with the law's). For tests.
pub fn config_toml(law: &YuuUmekage, samples: &str, perturb: f64, gamma_fixed: bool) -> String {
    use crate::law::{Family, StateForm};
    let st = &law.state;
    let w = st.rho_max - st.rho_0;
    let mut t = format!(
        "[data]\nsamples = [\"{samples}\"]\nparticle_density = 2500.0\ngrain_diameter = {}\ngravity = {}\n\n",
        law.grain_diameter, law.gravity
    );
    t += &format!(
        "[options]\nstrain_norm = \"{}\"\nshear_rate = \"{}\"\nunits = \"{}\"\nstrain_sign = \"{}\"\n\n",
        serde_json::to_value(law.options.strain_norm).unwrap().as_str().unwrap_or(""),
        serde_json::to_value(law.options.shear_rate).unwrap().as_str().unwrap_or(""),
        serde_json::to_value(law.options.units).unwrap().as_str().unwrap_or(""),
        serde_json::to_value(law.options.strain_sign).unwrap().as_str().unwrap_or(""),
    );
    let gamma = if gamma_fixed {
        format!("{{ init = {}, fixed = true }}", st.gamma)
    } else {
        format!(
            "{{ init = {}, min = {}, max = {} }}",
            st.gamma * (1.0 - perturb),
            st.gamma * 1e-2,
            st.gamma * 1e2
        )
    };
    t += &format!(
        "[state]\nform = \"{}\"\ngamma = {gamma}\nrho_0 = {{ init = {}, min = {}, max = {} }}\nrho_max = {{ init = {}, min = {}, max = {} }}\n",
        st.form.name(),
        st.rho_0 + 0.1 * perturb * w,
        st.rho_0 - 0.3 * w,
        st.rho_0 + 0.3 * w,
        // Only the default form identifies rho_max (elsewhere the fit holds it at init).
        if st.form == StateForm::GutfraindSavage { st.rho_max - 0.05 * perturb * w } else { st.rho_max },
        st.rho_max - 0.2 * w,
        st.rho_max + 0.5 * w,
    );
    match st.form {
        StateForm::GutfraindSavage => {}
        StateForm::Power => {
            t += &format!(
                "shape = {{ init = {}, min = 1.0, max = 6.0 }}\n",
                st.shape * (1.0 + perturb)
            )
        }
        StateForm::Exponential => {
            t += &format!(
                "shape = {{ init = {}, min = {}, max = {} }}\n",
                st.shape * (1.0 + perturb),
                st.shape * 0.1,
                st.shape * 10.0
            )
        }
    }
    t += "\n";
    for (k, c) in law.a.iter().enumerate() {
        if c.family == Family::Zero {
            continue;
        }
        t += &format!(
            "[coefficients.A{}]\nfamily = \"{}\"\n",
            k + 1,
            c.family.name()
        );
        if let Family::Polynomial { degree } | Family::PolePolynomial { degree } = c.family {
            t += &format!("degree = {degree}\n");
        }
        let mut ps = Vec::new();
        for i in 0..c.family.n_params() {
            let n = c.family.param_name(i);
            let v = c.p[i];
            let spec = match (c.family, i) {
                (Family::Power, 1) | (Family::Saturating, 1) => {
                    format!(
                        "{{ init = {}, min = 1e-5, max = 1.0 }}",
                        v * (1.0 + perturb)
                    )
                }
                (Family::Power, 2) => format!(
                    "{{ init = {}, min = -4.0, max = 2.0 }}",
                    v * (1.0 - 0.5 * perturb)
                ),
                _ => format!(
                    "{{ init = {} }}",
                    if v == 0.0 {
                        0.1 * perturb
                    } else {
                        v * (1.0 - perturb)
                    }
                ),
            };
            ps.push(format!("{n} = {spec}"));
        }
        t += &format!("params = {{ {} }}\n\n", ps.join(", "));
    }
    if law.b1 != 0.0 || law.b2 != 0.0 {
        t += &format!(
            "[rate]\nB1 = {{ init = {}, min = 0.0, max = 100.0 }}\nB2 = {{ init = {}, min = 0.0, max = 100.0 }}\n\n",
            (law.b1 * (1.0 - perturb)).max(0.01),
            (law.b2 * (1.0 - perturb)).max(0.01)
        );
    }
    t += "[fit]\nmultistart = 1\nplots = false\n";
    t
}
