//! Solver presets: `solver.preset = "preview" | "publication"` names a set of scene keys
//! (resolution, Courant number, integrator) per scene kind (hopper: a slit or orifice floor;
//! pile: a plate). The values come from the measured sweeps in `docs/sweep.md`.
//!
//! Precedence (lowest first): the preset's values, then the keys written in the scene file,
//! then `--set` overrides. A preset only fills keys that neither the file nor a `--set` gave;
//! its `resolution.h0` is skipped when the scene gives `resolution.h0` or
//! `resolution.ip_count`.

use super::SceneError;
use std::path::Path;

/// Scene kinds with presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SceneKind {
    /// A bed discharging through a slit or orifice floor.
    Hopper,
    /// A pile poured onto a plate.
    Pile,
}

/// Known preset names.
pub const NAMES: [&str; 2] = ["preview", "publication"];

/// The kind of a scene table: a slit or orifice floor makes a hopper, else a plate a pile.
pub fn kind_of(table: &toml::Table) -> Option<SceneKind> {
    let kinds: Vec<&str> = table
        .get("geometry")
        .and_then(|g| g.as_table())
        .map(|g| {
            g.values()
                .filter_map(|p| p.get("kind").and_then(|k| k.as_str()))
                .collect()
        })
        .unwrap_or_default();
    if kinds
        .iter()
        .any(|k| *k == "slit_floor" || *k == "orifice_floor")
    {
        Some(SceneKind::Hopper)
    } else if kinds.contains(&"plate") {
        Some(SceneKind::Pile)
    } else {
        None
    }
}

/// The keys of a preset as (dotted key, TOML value text), or None for an unknown name.
///
/// Measured (docs/sweep.md, sweep of the hopper preview scene, 25 mm slit, 0.15 s of
/// discharge, shipped law; reference = h0 3.3 mm, RK4, k = 0.15; cost in particle force
/// evaluations):
/// - hopper "preview": h0 = 4 mm, leapfrog, k = 0.3: 2.7e6 evaluations (7.5 s here), discharge
///   rate +14 % against the reference (5 mm: +21 %; 4 mm RK4 k = 0.3: +6 % at 4x the cost).
/// - hopper "publication": the paper's Table 1 resolution h0 = 1.67 mm, leapfrog, k = 0.2: at
///   3.3 mm leapfrog k = 0.2 is within 1.1 % of the reference rate (k = 0.3: +13 %, the
///   time-step error leapfrog keeps at k = 0.3; RK4 is within 0.5 % at k = 0.3 but costs 2.7x
///   leapfrog at k = 0.2). The rate still moves with h0 at 3.3 mm (observed order ~2.7-2.9),
///   hence the paper's resolution rather than the sweep's finest.
/// - pile "preview": h0 = 4 mm, leapfrog, k = 0.3: 3.5e5 evaluations (0.9 s), pile height
///   H -20 % against the sweep's finest (2.5 mm, k = 0.2); the pile does not build a cone with
///   the shipped law (it spreads over the plate), so the errors rank runs, not accuracy.
/// - pile "publication": the paper's h0 = 1.67 mm, leapfrog, k = 0.2 (as for the hopper; at
///   2.5 mm k = 0.3 against 0.2 changes H by 7 %).
pub fn preset(kind: SceneKind, name: &str) -> Option<Vec<(&'static str, &'static str)>> {
    let v = match (kind, name) {
        (SceneKind::Hopper, "preview") => vec![
            ("resolution.h0", "\"4 mm\""),
            ("solver.courant", "0.3"),
            ("solver.integrator", "\"leapfrog\""),
        ],
        (SceneKind::Hopper, "publication") => vec![
            ("resolution.h0", "\"1.67 mm\""),
            ("solver.courant", "0.2"),
            ("solver.integrator", "\"leapfrog\""),
        ],
        (SceneKind::Pile, "preview") => vec![
            ("resolution.h0", "\"4 mm\""),
            ("solver.courant", "0.3"),
            ("solver.integrator", "\"leapfrog\""),
        ],
        (SceneKind::Pile, "publication") => vec![
            ("resolution.h0", "\"1.67 mm\""),
            ("solver.courant", "0.2"),
            ("solver.integrator", "\"leapfrog\""),
        ],
        _ => return None,
    };
    Some(v)
}

fn has(table: &toml::Table, key: &str) -> bool {
    let mut cur = table;
    let segs: Vec<&str> = key.split('.').collect();
    for (k, s) in segs.iter().enumerate() {
        match cur.get(*s) {
            None => return false,
            Some(_) if k + 1 == segs.len() => return true,
            Some(toml::Value::Table(t)) => cur = t,
            Some(_) => return false,
        }
    }
    true
}

/// Apply the preset named by `solver.preset` in `table` (the scene with its `--set`
/// overrides applied) to the keys it does not give. Returns the applied `key=value` list
/// (empty without a preset).
pub fn apply(table: &mut toml::Table, path: &Path) -> Result<Vec<String>, SceneError> {
    let bad = |msg: String| SceneError::Invalid {
        path: path.to_path_buf(),
        key: "solver.preset".into(),
        msg,
    };
    let Some(p) = table.get("solver").and_then(|s| s.get("preset")) else {
        return Ok(vec![]);
    };
    let name = p
        .as_str()
        .ok_or_else(|| bad(format!("must be a string, one of {}", NAMES.join(", "))))?
        .to_string();
    let kind = kind_of(table).ok_or_else(|| {
        bad("presets exist for hopper scenes (a slit_floor or orifice_floor) and pile scenes (a plate); give the solver keys explicitly".into())
    })?;
    let entries = preset(kind, &name).ok_or_else(|| {
        bad(format!(
            "unknown preset '{name}': known {}",
            NAMES.join(", ")
        ))
    })?;
    let mut applied = vec![];
    for (key, val) in entries {
        let given = if key == "resolution.h0" {
            has(table, "resolution.h0") || has(table, "resolution.ip_count")
        } else {
            has(table, key)
        };
        if given {
            continue;
        }
        let (sect, leaf) = key.split_once('.').unwrap_or(("", key));
        let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {val}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .ok_or_else(|| bad(format!("internal preset value {key} = {val} is not TOML")))?;
        let t = table
            .entry(sect.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        match t {
            toml::Value::Table(t) => {
                t.insert(leaf.to_string(), value);
            }
            _ => return Err(bad(format!("[{sect}] is not a table"))),
        }
        applied.push(format!("{key}={val}"));
    }
    Ok(applied)
}
