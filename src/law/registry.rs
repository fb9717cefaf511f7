//! The registry of laws: a law file's `"law"` tag selects its type. Adding a law is its own
//! file (the law, its file block, [`LawKind`]) plus one line in the `laws!` list below; the
//! solver and the scenes see only [`AnyLaw`] through [`ConstitutiveLaw`] (static dispatch:
//! one `match` per call, no virtual call inside the pair loops).

use std::path::Path;

use nalgebra::Matrix3;

use super::file::{LawFile, LawFileError, SCHEMA_VERSION};
use super::mu_i::{MuI, MuIFile};
use super::rules::MaterialRules;
use super::{ClampCounts, ConstitutiveLaw, StateAction, YuuUmekage};

/// A JSON error of law file `path` with its line and column.
fn json_error(path: &Path, e: serde_json::Error) -> LawFileError {
    LawFileError::Json {
        path: path.to_path_buf(),
        line: e.line(),
        column: e.column(),
        msg: e.to_string(),
    }
}

/// The text of law file `path`.
fn read_text(path: &Path) -> Result<String, LawFileError> {
    std::fs::read_to_string(path).map_err(|cause| LawFileError::Io {
        path: path.to_path_buf(),
        cause,
    })
}

/// What the registry needs of a law type beyond [`ConstitutiveLaw`].
pub trait LawKind: ConstitutiveLaw + Sized {
    /// The law file's `"law"` tag.
    const TAG: &'static str;
    /// Parse and check the law file text (schema version already checked).
    fn from_text(text: &str, path: &Path) -> Result<Self, LawFileError>;
    /// The same law without its rate dependence (a scene's `physics.rate_stress = false`).
    fn without_rate_term(&mut self);
}

impl LawKind for YuuUmekage {
    const TAG: &'static str = "yuu_umekage";
    fn from_text(text: &str, path: &Path) -> Result<Self, LawFileError> {
        LawFile::parse(text, path)?.to_law(path)
    }
    /// B1 = B2 = 0: the law without Eqs. 23-24.
    fn without_rate_term(&mut self) {
        self.b1 = 0.0;
        self.b2 = 0.0;
    }
}

impl LawKind for MuI {
    const TAG: &'static str = "mu_i";
    fn from_text(text: &str, path: &Path) -> Result<Self, LawFileError> {
        let f: MuIFile = serde_json::from_str(text).map_err(|e| json_error(path, e))?;
        f.to_law(path)
    }
    /// mu_2 = mu_s: a rate-independent friction.
    fn without_rate_term(&mut self) {
        self.friction.mu_2 = self.friction.mu_s;
    }
}

macro_rules! laws {
    ($($variant:ident($ty:ty)),* $(,)?) => {
        /// Any registered law, as loaded from a tagged law file. Held by value (one per
        /// solver): boxing the large variant would add an indirection to every evaluation.
        #[allow(clippy::large_enum_variant)]
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub enum AnyLaw {
            $(
                #[doc = concat!("`", stringify!($ty), "`")]
                $variant($ty),
            )*
        }

        /// The tags of every registered law.
        pub const LAW_TAGS: &[&str] = &[$(<$ty as LawKind>::TAG),*];

        impl AnyLaw {
            /// The law file tag of this law.
            pub fn tag(&self) -> &'static str {
                match self {
                    $(AnyLaw::$variant(_) => <$ty as LawKind>::TAG,)*
                }
            }
            /// The same law without its rate dependence.
            pub fn without_rate_term(&mut self) {
                match self {
                    $(AnyLaw::$variant(l) => l.without_rate_term(),)*
                }
            }
            fn from_tag(tag: &str, text: &str, path: &Path) -> Result<AnyLaw, LawFileError> {
                $(
                    if tag == <$ty as LawKind>::TAG {
                        return Ok(AnyLaw::$variant(<$ty as LawKind>::from_text(text, path)?));
                    }
                )*
                Err(LawFileError::Invalid {
                    path: path.to_path_buf(),
                    field: "law".into(),
                    msg: format!("unknown law '{tag}' (known: {})", LAW_TAGS.join(", ")),
                })
            }
        }

        macro_rules! dispatch {
            ($s:expr, $l:ident => $e:expr) => {
                match $s {
                    $(AnyLaw::$variant($l) => $e,)*
                }
            };
        }
    };
}

// The registry: one line per law.
laws! {
    YuuUmekage(YuuUmekage),
    MuI(MuI),
}

impl AnyLaw {
    /// Parse a tagged law file's text; `path` names the source in errors.
    pub fn parse(text: &str, path: &Path) -> Result<AnyLaw, LawFileError> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| json_error(path, e))?;
        match v.get("schema_version") {
            Some(serde_json::Value::Number(n)) if n.as_u64() == Some(SCHEMA_VERSION as u64) => {}
            other => {
                return Err(LawFileError::Version {
                    path: path.to_path_buf(),
                    found: other.map_or("<missing>".into(), |o| o.to_string()),
                })
            }
        }
        let tag = match v.get("law") {
            Some(serde_json::Value::String(s)) => s.clone(),
            _ => {
                return Err(LawFileError::Invalid {
                    path: path.to_path_buf(),
                    field: "law".into(),
                    msg: format!("missing or not a string (known: {})", LAW_TAGS.join(", ")),
                })
            }
        };
        AnyLaw::from_tag(&tag, text, path)
    }

    /// Read and check a tagged law file.
    pub fn load(path: &Path) -> Result<AnyLaw, LawFileError> {
        let text = read_text(path)?;
        AnyLaw::parse(&text, path)
    }

    /// The `status` field of a law file ("fitted" or "handwritten").
    pub fn status_of(path: &Path) -> Result<String, LawFileError> {
        let text = read_text(path)?;
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| json_error(path, e))?;
        Ok(v.get("status")
            .and_then(|s| s.as_str())
            .unwrap_or("<missing>")
            .to_string())
    }
}

impl ConstitutiveLaw for AnyLaw {
    #[inline]
    fn stress(
        &self,
        e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho_b: f64,
        clamps: &mut ClampCounts,
    ) -> Matrix3<f64> {
        dispatch!(self, l => l.stress(e, d, rho_b, clamps))
    }
    fn pressure(&self, rho_b: f64) -> f64 {
        dispatch!(self, l => l.pressure(rho_b))
    }
    fn sound_speed(&self, rho_b: f64) -> f64 {
        dispatch!(self, l => l.sound_speed(rho_b))
    }
    #[inline]
    fn wave_speed(&self, e: &Matrix3<f64>, rho_b: f64) -> f64 {
        dispatch!(self, l => l.wave_speed(e, rho_b))
    }
    #[inline]
    fn stress_and_wave_speed(
        &self,
        e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho_b: f64,
        clamps: &mut ClampCounts,
    ) -> (Matrix3<f64>, f64) {
        dispatch!(self, l => l.stress_and_wave_speed(e, d, rho_b, clamps))
    }
    fn cap_strain(&self, e: &mut Matrix3<f64>) -> bool {
        dispatch!(self, l => l.cap_strain(e))
    }
    #[inline]
    fn admissible(&self, s: &Matrix3<f64>, clamps: &mut ClampCounts) -> Matrix3<f64> {
        dispatch!(self, l => l.admissible(s, clamps))
    }
    #[inline]
    fn carried_stress(
        &self,
        e: &Matrix3<f64>,
        d: &Matrix3<f64>,
        rho_eval: f64,
        rho: f64,
        rules: &MaterialRules,
        clamps: &mut ClampCounts,
    ) -> (Matrix3<f64>, f64) {
        dispatch!(self, l => l.carried_stress(e, d, rho_eval, rho, rules, clamps))
    }
    #[inline]
    fn carried_wave_speed(&self, e: &Matrix3<f64>, rho_eval: f64, rho: f64) -> f64 {
        dispatch!(self, l => l.carried_wave_speed(e, rho_eval, rho))
    }
    #[inline]
    fn transported(&self, e: &Matrix3<f64>, rho: f64) -> Matrix3<f64> {
        dispatch!(self, l => l.transported(e, rho))
    }
    #[inline]
    fn project_state(
        &self,
        e: &mut Matrix3<f64>,
        rho: f64,
        d: &Matrix3<f64>,
        rules: &MaterialRules,
    ) -> StateAction {
        dispatch!(self, l => l.project_state(e, rho, d, rules))
    }
    fn reset_density(&self) -> f64 {
        dispatch!(self, l => l.reset_density())
    }
    fn rho_0(&self) -> f64 {
        dispatch!(self, l => l.rho_0())
    }
    fn rho_max(&self) -> f64 {
        dispatch!(self, l => l.rho_max())
    }
    fn has_rate_term(&self) -> bool {
        dispatch!(self, l => l.has_rate_term())
    }
}
