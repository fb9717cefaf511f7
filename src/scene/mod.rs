//! Scenes: a TOML file describing grains, law, resolution, geometry, sources, physics,
//! solver settings, stages and outputs; loaded, overridden (`--set key=value`) and checked as a
//! whole before step 0.

pub mod build;
pub mod estimate;
pub mod parts;
pub mod presets;
pub mod run;
pub mod schema;
pub mod summary;
pub mod units;
mod validate;

pub use schema::*;

use std::path::{Path, PathBuf};

/// Errors loading a scene. Each names the file and, where it can, the line, column and key.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        cause: std::io::Error,
    },
    /// Syntax or type error in the file.
    #[error("{path}:{line}:{col}: {msg}")]
    Parse {
        /// File.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        col: usize,
        /// What is wrong (key, expected values).
        msg: String,
    },
    /// A `--set` override could not be applied, or made the scene invalid.
    #[error("--set {key}: {msg}")]
    Override {
        /// The dotted key.
        key: String,
        /// What is wrong.
        msg: String,
    },
    /// The scene is well-formed but inconsistent.
    #[error("{path}: {key}: {msg}")]
    Invalid {
        /// File.
        path: PathBuf,
        /// Dotted key path of the offending value.
        key: String,
        /// What is wrong.
        msg: String,
    },
}

/// A loaded, validated scene with the file it came from.
#[derive(Debug, Clone)]
pub struct LoadedScene {
    /// The scene.
    pub scene: Scene,
    /// The scene file.
    pub path: PathBuf,
    /// The law file, resolved against the scene's folder.
    pub law_path: PathBuf,
    /// The scene text as read (recorded in outputs for provenance).
    pub text: String,
    /// The overrides applied, in order.
    pub overrides: Vec<String>,
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.len() - before.rfind('\n').map(|i| i + 1).unwrap_or(0) + 1;
    (line, col)
}

fn parse_err(path: &Path, text: &str, e: toml::de::Error) -> SceneError {
    let (line, col) = e.span().map(|s| line_col(text, s.start)).unwrap_or((0, 0));
    SceneError::Parse {
        path: path.to_path_buf(),
        line,
        col,
        msg: e.message().trim().to_string(),
    }
}

/// Load a scene file, apply `overrides` ("dotted.key=value", value in TOML syntax or a bare
/// string), and validate it.
pub fn load(path: &Path, overrides: &[String]) -> Result<LoadedScene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
        path: path.to_path_buf(),
        cause: source,
    })?;
    load_str(&text, path, overrides)
}

/// [`load`] from text; `path` names the file in errors and anchors the law path.
pub fn load_str(text: &str, path: &Path, overrides: &[String]) -> Result<LoadedScene, SceneError> {
    // First pass on the raw text, so errors in the file carry its line and column.
    let scene: Scene = toml::from_str(text).map_err(|e| parse_err(path, text, e))?;
    let preset_given = scene.solver.preset.is_some()
        || overrides
            .iter()
            .any(|o| o.trim_start().starts_with("solver.preset"));
    let scene = if overrides.is_empty() && !preset_given {
        scene
    } else {
        let mut table: toml::Table = toml::from_str(text).map_err(|e| parse_err(path, text, e))?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        // A preset fills only the keys that neither the file nor a --set gave.
        presets::apply(&mut table, path)?;
        let key = overrides.join(" ");
        toml::Value::Table(table)
            .try_into::<Scene>()
            .map_err(|e| SceneError::Override {
                key,
                msg: e.message().trim().to_string(),
            })?
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    let law_path = dir.join(&scene.grains.law);
    let loaded = LoadedScene {
        scene,
        path: path.to_path_buf(),
        law_path,
        text: text.to_string(),
        overrides: overrides.to_vec(),
    };
    validate::check(&loaded)?;
    Ok(loaded)
}

/// Apply one "a.b.c=value" override to a TOML table. Arrays of tables are addressed by the
/// `name` of an element or by index (`stages.discharge.t_end`, `stages.1.t_end`).
pub fn apply_override(table: &mut toml::Table, spec: &str) -> Result<(), SceneError> {
    let (key, raw) = spec.split_once('=').ok_or_else(|| SceneError::Override {
        key: spec.to_string(),
        msg: "expected key=value".into(),
    })?;
    let key = key.trim();
    let bad = |msg: String| SceneError::Override {
        key: key.to_string(),
        msg,
    };
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.trim().to_string()),
    };
    let segs: Vec<&str> = key.split('.').collect();
    if segs.len() > 1 && !table.contains_key(segs[0]) {
        // A table the file leaves to its defaults ([solver], [physics], ...): start it empty
        // (an unknown name is still refused when the scene is deserialised).
        table.insert(segs[0].to_string(), toml::Value::Table(toml::Table::new()));
    }
    let mut cur: &mut toml::Value = table
        .get_mut(segs[0])
        .ok_or_else(|| bad(format!("no top-level key '{}'", segs[0])))?;
    if segs.len() == 1 {
        *cur = value;
        return Ok(());
    }
    for (k, seg) in segs[1..].iter().enumerate() {
        let last = k + 2 == segs.len();
        cur = match cur {
            toml::Value::Table(t) => {
                if last {
                    t.insert(seg.to_string(), value);
                    return Ok(());
                }
                let have: Vec<String> = t.keys().cloned().collect();
                t.get_mut(*seg)
                    .ok_or_else(|| bad(format!("no key '{seg}' (have: {})", have.join(", "))))?
            }
            toml::Value::Array(a) => {
                let idx = match seg.parse::<usize>() {
                    Ok(i) if i < a.len() => i,
                    _ => a
                        .iter()
                        .position(|v| v.get("name").and_then(|n| n.as_str()) == Some(seg))
                        .ok_or_else(|| bad(format!("no element named '{seg}'")))?,
                };
                if last {
                    a[idx] = value;
                    return Ok(());
                }
                &mut a[idx]
            }
            _ => {
                return Err(bad(format!(
                    "'{seg}' is inside a value that is not a table"
                )))
            }
        };
    }
    unreachable!("the loop returns on the last segment")
}
