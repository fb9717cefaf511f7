//! The frozen law file: versioned JSON with the law, its units, validity, fit statistics and
//! provenance. See `docs/law.md` for the format.
//!
//! Loading checks, in order: the JSON parses; `schema_version` is known; every field is present
//! and no unknown field appears; every number is finite; units are the expected ones; the values
//! are physically possible ([`YuuUmekage::check`]). Each failure names the file and the field.

use super::family::{Coef, Family};
use super::state::{StateEquation, StateForm};
use super::yield_cap::{Lode, YieldCap, YieldCapFit};
use super::yuu_umekage::{LawOptions, Plasticity, Units, Validity, YuuUmekage};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The schema version this code writes and reads.
pub const SCHEMA_VERSION: u32 = 1;

/// A value with its unit.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Quantity {
    /// Value.
    pub value: f64,
    /// Unit ("1" for dimensionless).
    pub unit: String,
}

impl Quantity {
    /// New quantity.
    pub fn new(value: f64, unit: &str) -> Quantity {
        Quantity {
            value,
            unit: unit.to_string(),
        }
    }
}

/// State equation block.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateFile {
    /// Form name.
    pub form: StateForm,
    /// gamma, Pa.
    pub gamma: Quantity,
    /// rho_0, kg/m^3.
    pub rho_0: Quantity,
    /// rho_max, kg/m^3.
    pub rho_max: Quantity,
    /// Shape parameter (power: n; exponential: delta), absent for gutfraind_savage.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shape: Option<Quantity>,
}

/// One coefficient A_k.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoefFile {
    /// Family name: zero, polynomial, power, saturating.
    pub family: String,
    /// Degree (polynomial only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub degree: Option<u8>,
    /// Parameters by name.
    pub params: BTreeMap<String, Quantity>,
}

/// Rate block (Eqs. 23-24).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RateFile {
    /// B1.
    #[serde(rename = "B1")]
    pub b1: Quantity,
    /// B2.
    #[serde(rename = "B2")]
    pub b2: Quantity,
    /// D_p, m.
    pub grain_diameter: Quantity,
    /// g, m/s^2.
    pub gravity: Quantity,
}

/// One input file with its hash.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileHash {
    /// Path as given.
    pub path: String,
    /// SHA-256, lowercase hex.
    pub sha256: String,
}

/// Where the law came from.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// Sample files used.
    pub samples: Vec<FileHash>,
    /// Calibration config (None for a hand-written law).
    pub config: Option<FileHash>,
    /// The config text itself, so the law can be refitted without the original file.
    pub config_text: Option<String>,
    /// `grainsph::code_version()` of the program that wrote the law.
    pub code_version: String,
    /// UTC date and time of writing, ISO 8601.
    pub date: String,
    /// Free-form notes.
    pub notes: String,
}

/// Equivalent Mohr-Coulomb angles of a yield cap, degrees (informative: recomputed from the
/// cap when written, not read back).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionAngles {
    /// Triaxial compression (b = 0); for the circle sin(phi) = 3M/(6 + M).
    pub triaxial_compression: f64,
    /// Plane strain with sigma_2 = p (b = 1/2); for the circle sin(phi) = M/sqrt(3).
    pub plane_strain_sigma2_eq_p: f64,
    /// Triaxial extension (b = 1); for the circle sin(phi) = 3M/(6 - M).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub triaxial_extension: Option<f64>,
    /// At the mean b of the DEM samples M was fitted on (absent for a hand-written cap).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at_dem_lode_b: Option<f64>,
}

/// Yield cap block: a cohesionless cone q <= M g(theta) p on the static + rate stress
/// (q = sqrt(3/2 s:s), p = tr(sigma)/3; see `law::yield_cap`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YieldCapFile {
    /// "drucker_prager" (circular section) or "lode_smooth" (Sheng et al.'s section).
    pub form: String,
    /// Cone slope M (in triaxial compression for "lode_smooth"), unit "1".
    #[serde(rename = "M")]
    pub m: Quantity,
    /// "lode_smooth" only: q/p in triaxial extension over q/p in compression, unit "1".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<Quantity>,
    /// Equivalent friction angles (informative).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_angle_deg: Option<FrictionAngles>,
    /// How M was fitted (absent for a hand-written cap).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fit: Option<YieldCapFit>,
}

impl YieldCapFile {
    /// Block for cap `c`, with the fit record `fit` (its mean Lode b gives the last angle).
    pub fn new(c: &YieldCap, fit: Option<YieldCapFit>) -> YieldCapFile {
        let (form, alpha) = match c.lode {
            Lode::Circular => ("drucker_prager", None),
            Lode::Smooth { alpha } => ("lode_smooth", Some(Quantity::new(alpha, "1"))),
        };
        YieldCapFile {
            form: form.into(),
            m: Quantity::new(c.m, "1"),
            alpha,
            friction_angle_deg: Some(FrictionAngles {
                triaxial_compression: c.friction_angle_deg(0.0),
                plane_strain_sigma2_eq_p: c.friction_angle_deg(0.5),
                triaxial_extension: Some(c.friction_angle_deg(1.0)),
                at_dem_lode_b: fit.as_ref().map(|f| c.friction_angle_deg(f.lode_b_mean)),
            }),
            fit,
        }
    }

    /// The cap this block describes; errors name the field (`q` reads a checked quantity).
    pub fn to_cap(
        &self,
        q: &dyn Fn(&str, &Quantity, &str) -> Result<f64, LawFileError>,
        bad: &dyn Fn(&str, String) -> LawFileError,
    ) -> Result<YieldCap, LawFileError> {
        let m = q("yield_cap.M", &self.m, "1")?;
        if let Some(msg) = YieldCap::drucker_prager(m).check() {
            return Err(bad("yield_cap.M", msg));
        }
        let c = match (self.form.as_str(), &self.alpha) {
            ("drucker_prager", None) => YieldCap::drucker_prager(m),
            ("drucker_prager", Some(_)) => {
                return Err(bad(
                    "yield_cap.alpha",
                    "alpha belongs to form 'lode_smooth' (the circular section has none)".into(),
                ))
            }
            ("lode_smooth", Some(a)) => YieldCap::lode_smooth(m, q("yield_cap.alpha", a, "1")?),
            ("lode_smooth", None) => {
                return Err(bad(
                    "yield_cap.alpha",
                    "form 'lode_smooth' needs alpha (q/p in extension over q/p in compression)"
                        .into(),
                ))
            }
            (f, _) => {
                return Err(bad(
                    "yield_cap.form",
                    format!("unknown yield cap form '{f}' (known: drucker_prager, lode_smooth)"),
                ))
            }
        };
        // M is checked above, so what is left is the section's shape.
        if let Some(msg) = c.check() {
            return Err(bad("yield_cap.alpha", msg));
        }
        Ok(c)
    }
}

/// A quantity's value, checked finite and in `unit`; errors name `path` and `field`.
pub fn checked_quantity(
    path: &Path,
    field: &str,
    q: &Quantity,
    unit: &str,
) -> Result<f64, LawFileError> {
    let bad = |msg: String| LawFileError::Invalid {
        path: path.to_path_buf(),
        field: field.to_string(),
        msg,
    };
    if !q.value.is_finite() {
        return Err(bad(format!("value {} is not finite", q.value)));
    }
    if q.unit != unit {
        return Err(bad(format!(
            "unit '{}' is inconsistent: expected '{unit}'",
            q.unit
        )));
    }
    Ok(q.value)
}

impl StateFile {
    /// Block for state equation `s`.
    pub fn from_state(s: &StateEquation) -> StateFile {
        StateFile {
            form: s.form,
            gamma: Quantity::new(s.gamma, "Pa"),
            rho_0: Quantity::new(s.rho_0, "kg/m^3"),
            rho_max: Quantity::new(s.rho_max, "kg/m^3"),
            shape: s
                .form
                .has_shape()
                .then(|| Quantity::new(s.shape, s.form.shape_unit())),
        }
    }

    /// The state equation, units and shape checked (not its physics: `StateEquation::check`).
    pub fn to_state(&self, path: &Path) -> Result<StateEquation, LawFileError> {
        let q = |f: &str, v: &Quantity, u: &str| checked_quantity(path, f, v, u);
        let s = self;
        let shape = match (s.form.has_shape(), &s.shape) {
            (true, Some(sh)) => q("state_equation.shape", sh, s.form.shape_unit())?,
            (true, None) => {
                return Err(LawFileError::Invalid {
                    path: path.to_path_buf(),
                    field: "state_equation.shape".into(),
                    msg: format!("missing: form '{}' needs it", s.form.name()),
                })
            }
            (false, Some(_)) => {
                return Err(LawFileError::Invalid {
                    path: path.to_path_buf(),
                    field: "state_equation.shape".into(),
                    msg: "form 'gutfraind_savage' has no shape parameter".into(),
                })
            }
            (false, None) => 0.0,
        };
        Ok(StateEquation {
            form: s.form,
            gamma: q("state_equation.gamma", &s.gamma, "Pa")?,
            rho_0: q("state_equation.rho_0", &s.rho_0, "kg/m^3")?,
            rho_max: q("state_equation.rho_max", &s.rho_max, "kg/m^3")?,
            shape,
        })
    }
}

/// The elasto-plastic reading of the Yuu & Umekage law (`law::Plasticity`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlasticityFile {
    /// Only "elastic_strain_return".
    pub form: String,
    /// Density at or below which the stored strain is reset (the disconnected state), kg/m^3.
    pub reset_density: Quantity,
    /// Why this reading (informative).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// The law file.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LawFile {
    /// Schema version ([`SCHEMA_VERSION`]).
    pub schema_version: u32,
    /// Law form; only "yuu_umekage".
    pub law: String,
    /// "fitted" or "handwritten" (not fitted: plausible values for development only).
    pub status: String,
    /// Every open choice.
    pub options: LawOptions,
    /// State equation.
    pub state_equation: StateFile,
    /// alpha.
    pub alpha: Quantity,
    /// A1..A6 by name.
    pub coefficients: BTreeMap<String, CoefFile>,
    /// Rate terms.
    pub rate: RateFile,
    /// Fitted ranges.
    pub validity: Validity,
    /// Frictional yield cap (absent in older law files: no cap, the law as printed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yield_cap: Option<YieldCapFile>,
    /// Elasto-plastic reading (absent: the law as printed, strain reset at rho_0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plasticity: Option<PlasticityFile>,
    /// Fit statistics (summary of the calibration report); null for a hand-written law.
    pub fit: Option<serde_json::Value>,
    /// Provenance.
    pub provenance: Provenance,
}

/// Errors loading or checking a law file.
#[derive(Debug, thiserror::Error)]
pub enum LawFileError {
    /// Could not read or write the file.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause (not a `source`: the message already includes it).
        cause: std::io::Error,
    },
    /// Malformed JSON, a missing or unknown field, or a wrong type (serde names the field).
    #[error("{path}: line {line}, column {column}: {msg}")]
    Json {
        /// File.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// Message.
        msg: String,
    },
    /// Unknown or missing schema version.
    #[error(
        "{path}: schema_version {found}: this build reads schema_version {SCHEMA_VERSION} only"
    )]
    Version {
        /// File.
        path: PathBuf,
        /// What was found.
        found: String,
    },
    /// A value is present but wrong (non-finite, wrong unit, physically impossible).
    #[error("{path}: field '{field}': {msg}")]
    Invalid {
        /// File.
        path: PathBuf,
        /// Dotted field path.
        field: String,
        /// What is wrong.
        msg: String,
    },
}

/// Expected unit of parameter `i` of coefficient `k` (0-based) under `units`.
pub fn coef_param_unit(units: Units, k: usize, family: &Family, i: usize) -> &'static str {
    if k >= 3 && family.is_amplitude(i) && units == Units::FCarriesPa {
        "1/Pa"
    } else {
        "1"
    }
}

/// Unit of alpha under `units`.
pub fn alpha_unit(units: Units) -> &'static str {
    match units {
        Units::AlphaCarriesPa => "Pa",
        Units::FCarriesPa => "1",
    }
}

impl LawFile {
    /// Law file for `law` with fit statistics and provenance.
    pub fn from_law(
        law: &YuuUmekage,
        status: &str,
        fit: Option<serde_json::Value>,
        provenance: Provenance,
    ) -> LawFile {
        let u = law.options.units;
        let mut coefficients = BTreeMap::new();
        for (k, c) in law.a.iter().enumerate() {
            let mut params = BTreeMap::new();
            for i in 0..c.family.n_params() {
                params.insert(
                    c.family.param_name(i),
                    Quantity::new(c.p[i], coef_param_unit(u, k, &c.family, i)),
                );
            }
            coefficients.insert(
                format!("A{}", k + 1),
                CoefFile {
                    family: c.family.name().to_string(),
                    degree: match c.family {
                        Family::Polynomial { degree } | Family::PolePolynomial { degree } => {
                            Some(degree)
                        }
                        _ => None,
                    },
                    params,
                },
            );
        }
        let s = &law.state;
        LawFile {
            schema_version: SCHEMA_VERSION,
            law: "yuu_umekage".into(),
            status: status.into(),
            options: law.options,
            state_equation: StateFile::from_state(s),
            alpha: Quantity::new(law.alpha, alpha_unit(u)),
            coefficients,
            rate: RateFile {
                b1: Quantity::new(law.b1, "1"),
                b2: Quantity::new(law.b2, "1"),
                grain_diameter: Quantity::new(law.grain_diameter, "m"),
                gravity: Quantity::new(law.gravity, "m/s^2"),
            },
            validity: law.validity,
            yield_cap: law.yield_cap.map(|c| YieldCapFile::new(&c, None)),
            plasticity: law.plasticity.map(|p| PlasticityFile {
                form: "elastic_strain_return".into(),
                reset_density: Quantity::new(p.reset_density, "kg/m^3"),
                reason: None,
            }),
            fit,
            provenance,
        }
    }

    /// Parse and check law-file text; `path` names the source in errors.
    pub fn parse(text: &str, path: &Path) -> Result<LawFile, LawFileError> {
        let json_err = |e: serde_json::Error| LawFileError::Json {
            path: path.to_path_buf(),
            line: e.line(),
            column: e.column(),
            msg: e.to_string(),
        };
        // Version first, so a file from another schema gets the version message rather than a
        // confusing field error.
        let v: serde_json::Value = serde_json::from_str(text).map_err(json_err)?;
        match v.get("schema_version") {
            Some(serde_json::Value::Number(n)) if n.as_u64() == Some(SCHEMA_VERSION as u64) => {}
            Some(other) => {
                return Err(LawFileError::Version {
                    path: path.to_path_buf(),
                    found: other.to_string(),
                })
            }
            None => {
                return Err(LawFileError::Version {
                    path: path.to_path_buf(),
                    found: "<missing>".into(),
                })
            }
        }
        let f: LawFile = serde_json::from_str(text).map_err(json_err)?;
        f.to_law(path)?;
        Ok(f)
    }

    /// Read and check a law file.
    pub fn load(path: &Path) -> Result<LawFile, LawFileError> {
        let text = std::fs::read_to_string(path).map_err(|cause| LawFileError::Io {
            path: path.to_path_buf(),
            cause,
        })?;
        LawFile::parse(&text, path)
    }

    /// Read a law file and build the law.
    pub fn load_law(path: &Path) -> Result<YuuUmekage, LawFileError> {
        LawFile::load(path)?.to_law(path)
    }

    /// Write as pretty JSON.
    pub fn save(&self, path: &Path) -> Result<(), LawFileError> {
        let text = serde_json::to_string_pretty(self).map_err(|e| LawFileError::Invalid {
            path: path.to_path_buf(),
            field: "<all>".into(),
            msg: e.to_string(),
        })?;
        crate::output::atomic::write_file(path, text + "\n").map_err(|cause| LawFileError::Io {
            path: path.to_path_buf(),
            cause,
        })
    }

    /// Build the law, checking units, finiteness and physical possibility.
    pub fn to_law(&self, path: &Path) -> Result<YuuUmekage, LawFileError> {
        let bad = |field: &str, msg: String| LawFileError::Invalid {
            path: path.to_path_buf(),
            field: field.to_string(),
            msg,
        };
        let q = |field: &str, q: &Quantity, unit: &str| -> Result<f64, LawFileError> {
            if !q.value.is_finite() {
                return Err(bad(field, format!("value {} is not finite", q.value)));
            }
            if q.unit != unit {
                return Err(bad(
                    field,
                    format!("unit '{}' is inconsistent: expected '{unit}'", q.unit),
                ));
            }
            Ok(q.value)
        };
        if self.law != "yuu_umekage" {
            return Err(bad("law", format!("unknown law form '{}'", self.law)));
        }
        if self.status != "fitted" && self.status != "handwritten" {
            return Err(bad(
                "status",
                format!("'{}' must be 'fitted' or 'handwritten'", self.status),
            ));
        }
        let u = self.options.units;
        let state = self.state_equation.to_state(path)?;
        let mut a = [Coef::ZERO; 6];
        for (k, ak) in a.iter_mut().enumerate() {
            let name = format!("A{}", k + 1);
            let c = self
                .coefficients
                .get(&name)
                .ok_or_else(|| bad(&format!("coefficients.{name}"), "missing".into()))?;
            let family = Family::from_name(&c.family, c.degree)
                .map_err(|m| bad(&format!("coefficients.{name}.family"), m))?;
            let mut p = Vec::new();
            for i in 0..family.n_params() {
                let pn = family.param_name(i);
                let field = format!("coefficients.{name}.params.{pn}");
                let qq = c
                    .params
                    .get(&pn)
                    .ok_or_else(|| bad(&field, "missing".into()))?;
                p.push(q(&field, qq, coef_param_unit(u, k, &family, i))?);
            }
            if c.params.len() != family.n_params() {
                let extra: Vec<&String> = c
                    .params
                    .keys()
                    .filter(|n| !(0..family.n_params()).any(|i| family.param_name(i) == **n))
                    .collect();
                return Err(bad(
                    &format!("coefficients.{name}.params"),
                    format!(
                        "unknown parameters {extra:?} for family '{}'",
                        family.name()
                    ),
                ));
            }
            *ak = Coef::new(family, &p);
        }
        if let Some(k) = self
            .coefficients
            .keys()
            .find(|k| !["A1", "A2", "A3", "A4", "A5", "A6"].contains(&k.as_str()))
        {
            return Err(bad("coefficients", format!("unknown coefficient '{k}'")));
        }
        let law = YuuUmekage {
            options: self.options,
            state,
            alpha: q("alpha", &self.alpha, alpha_unit(u))?,
            a,
            b1: q("rate.B1", &self.rate.b1, "1")?,
            b2: q("rate.B2", &self.rate.b2, "1")?,
            grain_diameter: q("rate.grain_diameter", &self.rate.grain_diameter, "m")?,
            gravity: q("rate.gravity", &self.rate.gravity, "m/s^2")?,
            validity: self.validity,
            yield_cap: match &self.yield_cap {
                None => None,
                Some(y) => Some(y.to_cap(&q, &bad)?),
            },
            plasticity: match &self.plasticity {
                None => None,
                Some(p) => {
                    if p.form != "elastic_strain_return" {
                        return Err(bad(
                            "plasticity.form",
                            format!(
                                "unknown plasticity form '{}' (known: elastic_strain_return)",
                                p.form
                            ),
                        ));
                    }
                    Some(Plasticity {
                        reset_density: q("plasticity.reset_density", &p.reset_density, "kg/m^3")?,
                    })
                }
            },
        };
        if let Some(m) = law.check() {
            return Err(bad("<law>", m));
        }
        Ok(law)
    }
}

/// SHA-256 of a file, lowercase hex.
pub fn sha256_file(path: &Path) -> Result<String, std::io::Error> {
    let bytes = std::fs::read(path)?;
    Ok(sha256_hex(&bytes))
}

/// SHA-256 of bytes, lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    let d = sha2::Sha256::digest(bytes);
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// Current UTC time as ISO 8601 (`YYYY-MM-DDThh:mm:ssZ`), from the system clock.
pub fn utc_now_iso8601() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let days = secs.div_euclid(86400);
    let rem = secs.rem_euclid(86400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719468;
    let era = z.div_euclid(146097);
    let doe = z - era * 146097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem % 3600) / 60,
        rem % 60
    )
}
