//! Calibration config (TOML). See `docs/law.md` and `calibration/README.md` for the format.

use crate::law::{Family, LawOptions, StateForm};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One fitted parameter: initial value, optional bounds, or fixed.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamSpec {
    /// Initial value (the value itself when fixed).
    pub init: f64,
    /// Lower bound (none if absent).
    #[serde(default)]
    pub min: Option<f64>,
    /// Upper bound (none if absent).
    #[serde(default)]
    pub max: Option<f64>,
    /// Hold at `init`.
    #[serde(default)]
    pub fixed: bool,
}

impl ParamSpec {
    /// Free parameter with no bounds.
    pub fn free(init: f64) -> ParamSpec {
        ParamSpec {
            init,
            min: None,
            max: None,
            fixed: false,
        }
    }
    /// Free parameter with bounds.
    pub fn bounded(init: f64, min: f64, max: f64) -> ParamSpec {
        ParamSpec {
            init,
            min: Some(min),
            max: Some(max),
            fixed: false,
        }
    }
    /// Fixed parameter.
    pub fn fixed(v: f64) -> ParamSpec {
        ParamSpec {
            init: v,
            min: None,
            max: None,
            fixed: true,
        }
    }
}

/// What to do with a run whose (chained) history never reaches rho_0 (it starts dense).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MissingHistory {
    /// Assume the packing reached its reference state by isotropic compression from rho_0
    /// (default: exact for any later deformation, since an isotropic F commutes).
    #[default]
    Isotropic,
    /// Keep the run's own reference (a warning is recorded: the law cannot carry pre-stress).
    Keep,
    /// Leave such runs out of the fit.
    Drop,
}

/// Runs that continue each other (`read_restart`), in order.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainConfig {
    /// Run names, earliest first.
    pub runs: Vec<String>,
    /// Whether the later runs' E in the samples is already measured from the first run's
    /// reference (the ingest composes chained runs: true, the default) or from their own start.
    #[serde(default = "yes")]
    pub composed: bool,
}

fn yes() -> bool {
    true
}
fn g0() -> f64 {
    9.81
}
fn tol2() -> f64 {
    0.02
}

/// `[data]`: samples and how to read them.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataConfig {
    /// Sample CSV files, relative to the config file's folder.
    pub samples: Vec<PathBuf>,
    /// Grain (solid) density, kg/m^3; every sample must have rho_b / phi equal to it.
    pub particle_density: f64,
    /// Grain diameter D_p, m (Eqs. 23-24).
    pub grain_diameter: f64,
    /// Gravity in (D_p/g)^0.5, m/s^2.
    #[serde(default = "g0")]
    pub gravity: f64,
    /// Held-out runs: names or patterns with `*`.
    #[serde(default)]
    pub held_out: Vec<String>,
    /// Families (name prefixes such as "uniax") from each of which the middle run (by sorted
    /// name) is held out, when the family has at least three runs.
    #[serde(default)]
    pub held_out_auto: Vec<String>,
    /// Runs whose history never reaches rho_0.
    #[serde(default)]
    pub missing_history: MissingHistory,
    /// Runs that continue each other.
    #[serde(default)]
    pub chain: Vec<ChainConfig>,
    /// Largest allowed relative spread of rho_b det(F) within one history (the reference
    /// density): a larger spread means E and rho_b disagree (units, or a wrong reference).
    #[serde(default = "tol2")]
    pub consistency_tol: f64,
    /// Stress-level factors by run pattern (first match wins; default 1): the DEM stress of
    /// the matching runs is multiplied by the factor before fitting (and in the report and
    /// plots). For runs of a second DEM material that shares the dimensionless response
    /// (friction, flow rule, stress ratios) but not the pressure level of the material the law
    /// is for: it maps them onto that material's pressure scale, which in this law is the same
    /// as giving their runs their own alpha (every stress term scales with alpha: the normal
    /// rows directly, the shear and rate rows through tau). See docs/law.md, "Shipped law".
    #[serde(default)]
    pub stress_level: BTreeMap<String, f64>,
    /// Runs added again in a rotated frame (the DEM material is isotropic, so a sample seen in
    /// a rotated frame is a valid sample): what a LIGGGHTS-only set needs, whose cells cannot
    /// shear a tilted cell, to excite the shear rows (A3-A6) from its orthogonal runs.
    #[serde(default)]
    pub rotated: Vec<RotatedRuns>,
}

/// `[[data.rotated]]`: copies of the matching runs with E, D and the stress seen in the frame
/// turned by the Euler angles (X' = R X R^T, R = Rz(c) Ry(b) Rx(a)), named run + `suffix`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotatedRuns {
    /// Run patterns.
    pub runs: Vec<String>,
    /// Euler angles (roll about x, pitch about y, yaw about z), degrees.
    pub euler_deg: [f64; 3],
    /// Suffix of the copies' run names (must make them new names).
    pub suffix: String,
}

/// `[state]`: the state equation to fit.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateConfig {
    /// Form (default gutfraind_savage).
    #[serde(default = "gs")]
    pub form: StateForm,
    /// gamma, Pa.
    pub gamma: ParamSpec,
    /// rho_0, kg/m^3.
    pub rho_0: ParamSpec,
    /// rho_max, kg/m^3.
    pub rho_max: ParamSpec,
    /// Shape (power: n; exponential: delta, kg/m^3).
    #[serde(default)]
    pub shape: Option<ParamSpec>,
}

fn gs() -> StateForm {
    StateForm::GutfraindSavage
}

/// `[coefficients.Ak]`: one coefficient's family and parameters.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoefConfig {
    /// zero, polynomial, power, saturating.
    pub family: String,
    /// Degree (polynomial only).
    #[serde(default)]
    pub degree: Option<u8>,
    /// Parameters by name (c0.., a, e0, b, e_c); missing ones take the family defaults.
    #[serde(default)]
    pub params: BTreeMap<String, ParamSpec>,
}

/// `[rate]`: B1 and B2 (absent: no rate term).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RateConfig {
    /// B1 (Eq. 23).
    #[serde(rename = "B1")]
    pub b1: ParamSpec,
    /// B2 (Eq. 24).
    #[serde(rename = "B2")]
    pub b2: ParamSpec,
}

fn st_state() -> Vec<String> {
    vec!["iso*".into()]
}
fn st_normal() -> Vec<String> {
    vec!["iso*".into(), "uniax*".into()]
}
fn st_shear() -> Vec<String> {
    vec!["shear*".into(), "sshear*".into(), "tshear*".into()]
}

/// `[stages]`: which runs each stage of the staged fit uses (patterns).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StagesConfig {
    /// State equation from the mean stress of these runs (default iso*).
    #[serde(default = "st_state")]
    pub state: Vec<String>,
    /// A1, A2 from the normal stresses of these runs (default iso*, uniax*).
    #[serde(default = "st_normal")]
    pub normal: Vec<String>,
    /// A3..A6 from these runs (default shear*, sshear*, tshear*).
    #[serde(default = "st_shear")]
    pub shear: Vec<String>,
    /// B1, B2 from these runs (default as shear).
    #[serde(default = "st_shear")]
    pub rate: Vec<String>,
    /// Refine all free parameters jointly on all training runs (gamma stays fixed: the gauge).
    #[serde(default = "yes")]
    pub joint: bool,
    /// Only the steady, quasi-static part of the state stage's runs (absent: every sample):
    /// the state equation is then the critical-state line, the pressure of material that
    /// flows and of material that stopped flowing.
    #[serde(default)]
    pub state_steady: Option<SteadyFilter>,
}

/// `stages.state_steady`: the critical-state samples of a run.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SteadyFilter {
    /// Fraction of each run's samples, the last ones (by step), taken as steady (default 0.4).
    #[serde(default = "steady")]
    pub steady_fraction: f64,
    /// Largest inertial number I = sqrt(2 D':D') d / sqrt(p / rho_s) kept (quasi-static).
    pub max_inertial_number: f64,
    /// Samples with a mean stress below this are left out, Pa (default 1).
    #[serde(default = "one")]
    pub min_pressure: f64,
}

impl Default for StagesConfig {
    fn default() -> Self {
        StagesConfig {
            state: st_state(),
            normal: st_normal(),
            shear: st_shear(),
            rate: st_shear(),
            joint: true,
            state_steady: None,
        }
    }
}

fn one() -> f64 {
    1.0
}
fn ms() -> usize {
    3
}
fn iters() -> u64 {
    500
}
fn sub() -> usize {
    4000
}
fn refit() -> usize {
    4
}

/// `[fit]`: weights and solver settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitConfig {
    /// Weight of the normal-stress residuals.
    #[serde(default = "one")]
    pub weight_normal: f64,
    /// Weight of the shear-stress residuals.
    #[serde(default = "one")]
    pub weight_shear: f64,
    /// Per-run weights by pattern (first match wins; default 1).
    #[serde(default)]
    pub run_weights: BTreeMap<String, f64>,
    /// Stress scale dividing residuals, Pa (default: RMS stress component of the training data).
    #[serde(default)]
    pub stress_scale: Option<f64>,
    /// Number of starts per stage (the first is the config's initial values).
    #[serde(default = "ms")]
    pub multistart: usize,
    /// Seed of the multi-start perturbations.
    #[serde(default)]
    pub seed: u64,
    /// Iterations of the local solver per solve (one Jacobian each).
    #[serde(default = "iters")]
    pub max_iters: u64,
    /// Outer iterations of (re-reference strain with rho_0, refit).
    #[serde(default = "refit")]
    pub reference_iterations: usize,
    /// Also refine rho_0, rho_max and the shape in the joint stage.
    #[serde(default = "yes")]
    pub joint_state: bool,
    /// Write PNG plots next to the report.
    #[serde(default = "yes")]
    pub plots: bool,
    /// Largest number of samples used by the stages and the first joint pass (every k-th
    /// sample); the final joint refinement uses all of them. 0: no thinning.
    #[serde(default = "sub")]
    pub subsample: usize,
    /// Local solver: levenberg_marquardt (default) or gauss_newton_ls.
    #[serde(default)]
    pub solver: super::fit::SolverKind,
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            weight_normal: 1.0,
            weight_shear: 1.0,
            run_weights: BTreeMap::new(),
            stress_scale: None,
            multistart: ms(),
            seed: 0,
            max_iters: iters(),
            reference_iterations: refit(),
            joint_state: true,
            plots: true,
            solver: Default::default(),
            subsample: sub(),
        }
    }
}

fn steady() -> f64 {
    0.4
}
fn circular() -> String {
    "drucker_prager".into()
}
fn q99() -> f64 {
    0.99
}
fn p_min() -> f64 {
    1000.0
}

/// `[yield_cap]`: fit a cap q <= M g(theta) p (q = sqrt(3/2 s:s); g = 1 for the circle) from
/// the DEM stress of steady shear (absent: no cap, the law as printed). M is the `quantile` of
/// (q/p)/g over the last `steady_fraction` of the samples (by step) of every training run
/// matching `runs` (any run with `use_held_out`), samples with p below `min_pressure` left
/// out. The law's coefficients are not affected.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YieldCapConfig {
    /// Run patterns (training runs only: held-out runs never enter the pool).
    pub runs: Vec<String>,
    /// Fraction of each run's samples, the last ones, taken as steady shear (default 0.4).
    #[serde(default = "steady")]
    pub steady_fraction: f64,
    /// Samples with p below this are left out, Pa (default 1000).
    #[serde(default = "p_min")]
    pub min_pressure: f64,
    /// Quantile of q/p taken as M, in (0, 1]; 1 = the maximum (default 0.99).
    #[serde(default = "q99")]
    pub quantile: f64,
    /// Section of the cone: "drucker_prager" (circular, the default) or "lode_smooth"
    /// (Sheng et al.'s section, `law::yield_cap`).
    #[serde(default = "circular")]
    pub form: String,
    /// "lode_smooth" only: the extension-to-compression ratio of q/p. Absent: fitted from the
    /// pool (its Lode angles must span compression and extension).
    #[serde(default)]
    pub alpha: Option<f64>,
    /// Take the matching held-out runs into the pool too (default false). The cap depends on
    /// the DEM's stress ratios alone, not on the coefficients, so runs held out from the
    /// coefficients (predicted in the report) may still set it; the fit record lists them.
    #[serde(default)]
    pub use_held_out: bool,
}

/// The elasto-plastic reading of the fitted law (`law::Plasticity`): not fitted, written into
/// the law file with the fitted coefficients. Needs `[yield_cap]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlasticityConfig {
    /// Only "elastic_strain_return".
    pub form: String,
    /// Solid fraction at or below which the stored strain is reset (the disconnected
    /// state); the density is this times `data.particle_density`.
    pub reset_packing: f64,
    /// Why (copied into the law file).
    #[serde(default)]
    pub reason: Option<String>,
}

/// The whole calibration config.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Data.
    pub data: DataConfig,
    /// Law options (defaults: frobenius, rate_of_deformation, alpha_carries_pa,
    /// compression_positive).
    #[serde(default)]
    pub options: LawOptions,
    /// State equation.
    pub state: StateConfig,
    /// A1..A6 (absent coefficients are zero).
    #[serde(default)]
    pub coefficients: BTreeMap<String, CoefConfig>,
    /// Rate terms (absent: no rate term).
    #[serde(default)]
    pub rate: Option<RateConfig>,
    /// Stages.
    #[serde(default)]
    pub stages: StagesConfig,
    /// Solver and weights.
    #[serde(default)]
    pub fit: FitConfig,
    /// Frictional yield cap fitted from the samples (absent: no cap).
    #[serde(default)]
    pub yield_cap: Option<YieldCapConfig>,
    /// Elasto-plastic reading (absent: the law as printed).
    #[serde(default)]
    pub plasticity: Option<PlasticityConfig>,
}

/// Config errors.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Could not read the file.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause (not a `source`: the message already includes it).
        cause: std::io::Error,
    },
    /// TOML syntax or schema error (line and column from the parser).
    #[error("{path}: {msg}")]
    Toml {
        /// File.
        path: PathBuf,
        /// Parser message with line, column and key.
        msg: String,
    },
    /// A value is wrong.
    #[error("{path}: key '{key}': {msg}")]
    Invalid {
        /// File.
        path: PathBuf,
        /// Dotted key.
        key: String,
        /// What is wrong.
        msg: String,
    },
}

/// Family default for parameter `name`.
pub fn default_param(family: &Family, name: &str) -> ParamSpec {
    match (family, name) {
        (Family::Power, "e0") => ParamSpec::bounded(0.01, 1e-6, 1.0),
        (Family::PolePolynomial { .. }, "e0") => ParamSpec::bounded(0.01, 1e-6, 1.0),
        (Family::Power, "b") => ParamSpec::bounded(-1.0, -4.0, 4.0),
        (Family::Saturating, "e_c") => ParamSpec::bounded(0.02, 1e-6, 10.0),
        _ => ParamSpec::free(0.0),
    }
}

impl Config {
    /// Parse TOML text; `path` names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Config, ConfigError> {
        let c: Config = toml::from_str(text).map_err(|e| ConfigError::Toml {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })?;
        c.validate(path)?;
        Ok(c)
    }

    /// Read and parse a config file.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|cause| ConfigError::Io {
            path: path.to_path_buf(),
            cause,
        })?;
        Config::parse(&text, path)
    }

    /// Family of coefficient `k` (0-based) and its parameter specs in family order.
    pub fn coef(&self, k: usize, path: &Path) -> Result<(Family, Vec<ParamSpec>), ConfigError> {
        let name = format!("A{}", k + 1);
        let Some(c) = self.coefficients.get(&name) else {
            return Ok((Family::Zero, vec![]));
        };
        let key = format!("coefficients.{name}");
        let bad = |key: String, msg: String| ConfigError::Invalid {
            path: path.to_path_buf(),
            key,
            msg,
        };
        let fam = Family::from_name(&c.family, c.degree).map_err(|m| bad(key.clone(), m))?;
        let names: Vec<String> = (0..fam.n_params()).map(|i| fam.param_name(i)).collect();
        if let Some(u) = c.params.keys().find(|n| !names.contains(n)) {
            return Err(bad(
                format!("{key}.params.{u}"),
                format!(
                    "unknown parameter for family '{}' (known: {names:?})",
                    fam.name()
                ),
            ));
        }
        let specs = names
            .iter()
            .map(|n| c.params.get(n).copied().unwrap_or(default_param(&fam, n)))
            .collect();
        Ok((fam, specs))
    }

    fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let bad = |key: &str, msg: String| ConfigError::Invalid {
            path: path.to_path_buf(),
            key: key.to_string(),
            msg,
        };
        if self.data.samples.is_empty() {
            return Err(bad("data.samples", "no sample files given".into()));
        }
        for (k, v) in [
            ("data.particle_density", self.data.particle_density),
            ("data.grain_diameter", self.data.grain_diameter),
            ("data.gravity", self.data.gravity),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(k, format!("{v} must be finite and > 0")));
            }
        }
        if let Some(k) = self
            .coefficients
            .keys()
            .find(|k| !["A1", "A2", "A3", "A4", "A5", "A6"].contains(&k.as_str()))
        {
            return Err(bad(
                "coefficients",
                format!("unknown coefficient '{k}' (A1..A6)"),
            ));
        }
        for k in 0..6 {
            let (_, specs) = self.coef(k, path)?;
            for s in specs {
                check_spec(&s).map_err(|m| bad(&format!("coefficients.A{}", k + 1), m))?;
            }
        }
        if let Some(f) = &self.stages.state_steady {
            if !(f.steady_fraction > 0.0 && f.steady_fraction <= 1.0) {
                return Err(bad(
                    "stages.state_steady.steady_fraction",
                    format!("{} must be in (0, 1]", f.steady_fraction),
                ));
            }
            if !(f.max_inertial_number.is_finite() && f.max_inertial_number > 0.0) {
                return Err(bad(
                    "stages.state_steady.max_inertial_number",
                    format!("{} must be finite and > 0", f.max_inertial_number),
                ));
            }
            if !(f.min_pressure.is_finite() && f.min_pressure >= 0.0) {
                return Err(bad(
                    "stages.state_steady.min_pressure",
                    format!("{} must be finite and >= 0", f.min_pressure),
                ));
            }
        }
        let st = &self.state;
        for (k, s) in [
            ("state.gamma", &st.gamma),
            ("state.rho_0", &st.rho_0),
            ("state.rho_max", &st.rho_max),
        ] {
            check_spec(s).map_err(|m| bad(k, m))?;
        }
        match (st.form.has_shape(), &st.shape) {
            (true, None) => {
                return Err(bad(
                    "state.shape",
                    format!("form '{}' needs a shape parameter", st.form.name()),
                ))
            }
            (false, Some(_)) => {
                return Err(bad(
                    "state.shape",
                    "gutfraind_savage has no shape parameter".into(),
                ))
            }
            (_, Some(s)) => check_spec(s).map_err(|m| bad("state.shape", m))?,
            _ => {}
        }
        if st.rho_max.init <= st.rho_0.init {
            return Err(bad(
                "state.rho_max",
                format!(
                    "init {} must exceed rho_0 init {}",
                    st.rho_max.init, st.rho_0.init
                ),
            ));
        }
        if let Some(r) = &self.rate {
            check_spec(&r.b1).map_err(|m| bad("rate.B1", m))?;
            check_spec(&r.b2).map_err(|m| bad("rate.B2", m))?;
        }
        let f = &self.fit;
        if !(f.weight_normal >= 0.0 && f.weight_shear >= 0.0) {
            return Err(bad("fit.weight_*", "weights must be >= 0".into()));
        }
        if f.multistart == 0 {
            return Err(bad("fit.multistart", "must be >= 1".into()));
        }
        if let Some(y) = &self.yield_cap {
            if y.runs.is_empty() {
                return Err(bad("yield_cap.runs", "no run patterns given".into()));
            }
            if !(y.steady_fraction > 0.0 && y.steady_fraction <= 1.0) {
                return Err(bad(
                    "yield_cap.steady_fraction",
                    format!("{} must be in (0, 1]", y.steady_fraction),
                ));
            }
            if !(y.quantile > 0.0 && y.quantile <= 1.0) {
                return Err(bad(
                    "yield_cap.quantile",
                    format!("{} must be in (0, 1]", y.quantile),
                ));
            }
            if !(y.min_pressure.is_finite() && y.min_pressure >= 0.0) {
                return Err(bad(
                    "yield_cap.min_pressure",
                    format!("{} Pa must be finite and >= 0", y.min_pressure),
                ));
            }
            match (y.form.as_str(), y.alpha) {
                ("drucker_prager", None) | ("lode_smooth", _) => {}
                ("drucker_prager", Some(_)) => {
                    return Err(bad(
                        "yield_cap.alpha",
                        "belongs to form 'lode_smooth' (the circle has none)".into(),
                    ))
                }
                (f, _) => {
                    return Err(bad(
                        "yield_cap.form",
                        format!("unknown form '{f}' (known: drucker_prager, lode_smooth)"),
                    ))
                }
            }
            if let Some(a) = y.alpha {
                if let Some(msg) = crate::law::YieldCap::lode_smooth(1.0, a).check() {
                    return Err(bad("yield_cap.alpha", msg));
                }
            }
        }
        Ok(())
    }
}

fn check_spec(s: &ParamSpec) -> Result<(), String> {
    if !s.init.is_finite() {
        return Err(format!("init {} is not finite", s.init));
    }
    if let (Some(lo), Some(hi)) = (s.min, s.max) {
        if !(lo < hi) {
            return Err(format!("min {lo} must be < max {hi}"));
        }
    }
    if !s.fixed {
        if let Some(lo) = s.min {
            if s.init < lo {
                return Err(format!("init {} below min {lo}", s.init));
            }
        }
        if let Some(hi) = s.max {
            if s.init > hi {
                return Err(format!("init {} above max {hi}", s.init));
            }
        }
    }
    Ok(())
}

/// Whether `name` matches `pattern` (`*` matches any run of characters).
pub fn glob_match(pattern: &str, name: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == name;
    }
    let mut rest = name;
    for (i, p) in parts.iter().enumerate() {
        if i == 0 {
            if !rest.starts_with(p) {
                return false;
            }
            rest = &rest[p.len()..];
        } else if i == parts.len() - 1 {
            return rest.ends_with(p);
        } else if let Some(pos) = rest.find(p) {
            rest = &rest[pos + p.len()..];
        } else {
            return false;
        }
    }
    true
}

/// Whether `name` matches any of `patterns`.
pub fn matches_any(patterns: &[String], name: &str) -> bool {
    patterns.iter().any(|p| glob_match(p, name))
}
