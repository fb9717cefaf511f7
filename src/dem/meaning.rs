//! What each column of a DEM output means.
//!
//! Sources, strongest first: a mapping the user gives (`--map file:column=meaning`), the input
//! deck beside the outputs (the `fix print` template and the variables it references, the
//! `fix ave/time` value list, the computes behind `c_ID[k]` columns), and the names the engines
//! write for thermo keywords and per-atom attributes. Columns nothing identifies are reported;
//! a file where nothing needed is identified is an error naming its columns.

use super::deck::{template_refs, Deck};
use super::{DemError, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// The meaning of one column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Meaning {
    /// Timestep number.
    Step,
    /// Simulated time, s.
    Time,
    /// Cell parameter: 0..6 = lx ly lz xy xz yz (m).
    Cell(usize),
    /// Cell volume, m^3.
    Volume,
    /// Total grain mass, kg (time series) or per-atom mass (atom dumps).
    Mass,
    /// Number of atoms.
    NAtoms,
    /// Pressure tensor component 0..6 = xx yy zz xy xz yz (Pa, compression positive);
    /// `kinetic` says whether the engine included the lab-frame kinetic term.
    Pressure {
        /// Component.
        comp: usize,
        /// Includes m v v in the lab frame (thermo pxx.. or compute pressure without `virial`).
        kinetic: bool,
    },
    /// Atom ID.
    Id,
    /// Atom type.
    Type,
    /// Radius, m.
    Radius,
    /// Diameter, m.
    Diameter,
    /// Position 0..3 (wrapped or unwrapped), m.
    Pos(usize),
    /// Scaled (fractional) position 0..3.
    ScaledPos(usize),
    /// Velocity 0..3, m/s.
    Vel(usize),
    /// `compute stress/atom` component 0..6 (Pa m^3, tension positive).
    StressAtom {
        /// Component.
        comp: usize,
        /// Includes the kinetic term.
        kinetic: bool,
    },
    /// Contact: ID of atom 1 / atom 2.
    ContactId(usize),
    /// Contact crosses a periodic boundary (LIGGGHTS flag).
    Periodic,
    /// Contact: position of atom 1 (0..3) wrapped into the cell.
    Pos1(usize),
    /// Contact: position of atom 2 (0..3) wrapped into the cell.
    Pos2(usize),
    /// Contact: branch vector x1 - x2 (0..3), proper image.
    Branch(usize),
    /// Contact: total force on atom 1 (0..3).
    Force(usize),
    /// Contact: normal part of the force on atom 1.
    ForceNormal(usize),
    /// Contact: tangential part of the force on atom 1.
    ForceTangential(usize),
    /// Known but not used (torque, contact area, ...).
    Ignored,
}

const XYZ: [&str; 3] = ["x", "y", "z"];
const CELL: [&str; 6] = ["lx", "ly", "lz", "xy", "xz", "yz"];
const SIX: [&str; 6] = ["xx", "yy", "zz", "xy", "xz", "yz"];

/// Names accepted in `--map` (printed in errors).
pub fn meaning_names() -> &'static str {
    "step time lx ly lz xy xz yz vol mass natoms pxx pyy pzz pxy pxz pyz (virial pressure, \
     compression positive) | id type radius diameter mass x y z xs ys zs vx vy vz \
     sxx syy szz sxy sxz syz (stress/atom, Pa m^3, tension positive) | id1 id2 periodic \
     x1 y1 z1 x2 y2 z2 dx dy dz (x1-x2) fx fy fz (force on atom 1) fnx fny fnz ftx fty ftz | \
     ignore"
}

/// Parse a meaning name as given in `--map`.
pub fn parse_meaning(name: &str) -> Option<Meaning> {
    let n = name.trim().to_ascii_lowercase();
    let idx = |list: &[&str], s: &str| list.iter().position(|x| *x == s);
    Some(match n.as_str() {
        "step" => Meaning::Step,
        "time" => Meaning::Time,
        "vol" | "volume" => Meaning::Volume,
        "mass" => Meaning::Mass,
        "natoms" | "atoms" => Meaning::NAtoms,
        "id" => Meaning::Id,
        "type" => Meaning::Type,
        "radius" => Meaning::Radius,
        "diameter" => Meaning::Diameter,
        "id1" => Meaning::ContactId(0),
        "id2" => Meaning::ContactId(1),
        "periodic" => Meaning::Periodic,
        "ignore" => Meaning::Ignored,
        s => {
            if let Some(k) = idx(&CELL, s) {
                Meaning::Cell(k)
            } else if let Some(k) = idx(&XYZ, s) {
                Meaning::Pos(k)
            } else if let Some(r) = s.strip_prefix('p').and_then(|r| idx(&SIX, r)) {
                Meaning::Pressure {
                    comp: r,
                    kinetic: false,
                }
            } else if let Some(r) = s.strip_prefix('s').and_then(|r| idx(&SIX, r)) {
                Meaning::StressAtom {
                    comp: r,
                    kinetic: false,
                }
            } else if let Some(r) = s.strip_suffix('s').and_then(|r| idx(&XYZ, r)) {
                Meaning::ScaledPos(r)
            } else if let Some(r) = s.strip_prefix('v').and_then(|r| idx(&XYZ, r)) {
                Meaning::Vel(r)
            } else if let Some(r) = s.strip_prefix('d').and_then(|r| idx(&XYZ, r)) {
                Meaning::Branch(r)
            } else if let Some(r) = s.strip_prefix("fn").and_then(|r| idx(&XYZ, r)) {
                Meaning::ForceNormal(r)
            } else if let Some(r) = s.strip_prefix("ft").and_then(|r| idx(&XYZ, r)) {
                Meaning::ForceTangential(r)
            } else if let Some(r) = s.strip_prefix('f').and_then(|r| idx(&XYZ, r)) {
                Meaning::Force(r)
            } else if s.len() == 2 && s.ends_with('1') {
                Meaning::Pos1(idx(&XYZ, &s[..1])?)
            } else if s.len() == 2 && s.ends_with('2') {
                Meaning::Pos2(idx(&XYZ, &s[..1])?)
            } else {
                return None;
            }
        }
    })
}

/// User mappings: file name -> column (name or 1-based index) -> meaning.
#[derive(Debug, Clone, Default)]
pub struct UserMap {
    entries: BTreeMap<String, BTreeMap<String, Meaning>>,
}

impl UserMap {
    /// Parse `file:column=meaning` arguments.
    pub fn parse(args: &[String]) -> Result<UserMap> {
        let mut m = UserMap::default();
        for a in args {
            let bad = |msg: &str| DemError::Argument {
                arg: a.clone(),
                msg: msg.to_string(),
            };
            let (lhs, meaning) = a
                .rsplit_once('=')
                .ok_or_else(|| bad("expected FILE:COLUMN=MEANING"))?;
            let (file, col) = lhs
                .rsplit_once(':')
                .ok_or_else(|| bad("expected FILE:COLUMN=MEANING"))?;
            let mean = parse_meaning(meaning).ok_or_else(|| {
                bad(&format!(
                    "unknown meaning '{meaning}'; known: {}",
                    meaning_names()
                ))
            })?;
            let file = Path::new(file)
                .file_name()
                .and_then(|f| f.to_str())
                .unwrap_or(file)
                .to_string();
            m.entries
                .entry(file)
                .or_default()
                .insert(col.to_string(), mean);
        }
        Ok(m)
    }

    /// Mapping for column `k` (0-based) named `name` of `file`, if the user gave one.
    pub fn get(&self, file: &Path, k: usize, name: &str) -> Option<Meaning> {
        let f = file.file_name()?.to_str()?;
        let e = self.entries.get(f)?;
        e.get(name).or_else(|| e.get(&(k + 1).to_string())).copied()
    }

    /// File names the mappings refer to.
    pub fn files(&self) -> impl Iterator<Item = &str> {
        self.entries.keys().map(|s| s.as_str())
    }

    /// True when no mapping was given.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

/// Meaning of a thermo-style expression or variable name, following `v_name`/`${name}`
/// through the deck's variables.
pub fn resolve_expr(expr: &str, deck: Option<&Deck>, depth: usize) -> Option<Meaning> {
    let e = expr.trim();
    if depth > 8 {
        return None;
    }
    if let Some(d) = deck {
        let var = e
            .strip_prefix("v_")
            .or_else(|| e.strip_prefix("${").and_then(|r| r.strip_suffix('}')));
        if let Some(v) = var {
            return d
                .variables
                .get(v)
                .and_then(|x| resolve_expr(x, deck, depth + 1));
        }
        if let Some(m) = resolve_compute_ref(e, d, ComputeUse::Global) {
            return Some(m);
        }
    }
    thermo_keyword(e)
}

/// Thermo keywords and the usual column titles.
pub fn thermo_keyword(e: &str) -> Option<Meaning> {
    let l = e.to_ascii_lowercase();
    Some(match l.as_str() {
        "step" | "timestep" => Meaning::Step,
        "time" => Meaning::Time,
        "vol" | "volume" => Meaning::Volume,
        "mass(all)" | "mass" => Meaning::Mass,
        "atoms" | "natoms" | "count(all)" => Meaning::NAtoms,
        s => {
            if let Some(k) = CELL.iter().position(|c| *c == s) {
                Meaning::Cell(k)
            } else if let Some(k) = s
                .strip_prefix('p')
                .and_then(|r| SIX.iter().position(|c| *c == r))
            {
                // Thermo pxx.. include the lab-frame kinetic term.
                Meaning::Pressure {
                    comp: k,
                    kinetic: true,
                }
            } else {
                return None;
            }
        }
    })
}

/// Where a `c_ID[k]` reference is used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ComputeUse {
    /// Global value (time series).
    Global,
    /// Per-atom column of a dump custom.
    Atom,
    /// Local column of a dump local.
    Local,
}

fn split_ref(e: &str) -> Option<(&str, Option<usize>)> {
    let r = e.strip_prefix("c_")?;
    if let Some((id, rest)) = r.split_once('[') {
        let k: usize = rest.strip_suffix(']')?.parse().ok()?;
        Some((id, Some(k)))
    } else {
        Some((r, None))
    }
}

/// Meaning of `c_ID[k]` from the compute's style and arguments.
pub fn resolve_compute_ref(e: &str, deck: &Deck, usage: ComputeUse) -> Option<Meaning> {
    let (id, k) = split_ref(e)?;
    let c = deck.computes.get(id)?;
    let has = |w: &str| c.args.iter().any(|a| a == w);
    match (c.style.as_str(), usage) {
        ("pressure", ComputeUse::Global) => {
            let k = k?;
            if !(1..=6).contains(&k) {
                return None;
            }
            // `virial` (or `pair`, `fix`, ...) leaves out the kinetic term.
            let kinetic = !(has("virial") || has("pair"));
            Some(Meaning::Pressure {
                comp: k - 1,
                kinetic,
            })
        }
        ("stress/atom", ComputeUse::Atom) => {
            let k = k?;
            if !(1..=6).contains(&k) {
                return None;
            }
            let kinetic = !(has("virial") || has("pair"));
            Some(Meaning::StressAtom {
                comp: k - 1,
                kinetic,
            })
        }
        ("pair/gran/local", ComputeUse::Local) => pair_gran_local_column(&c.args, k?),
        ("property/local", ComputeUse::Local) => {
            let kw = if let Some(k) = k {
                c.args.get(k - 1)?
            } else {
                c.args.first()?
            };
            match kw.as_str() {
                "patom1" => Some(Meaning::ContactId(0)),
                "patom2" => Some(Meaning::ContactId(1)),
                _ => Some(Meaning::Ignored),
            }
        }
        ("pair/local", ComputeUse::Local) => {
            let kw = if let Some(k) = k {
                c.args.get(k - 1)?
            } else {
                c.args.first()?
            };
            pair_local_keyword(kw, deck)
        }
        _ => None,
    }
}

/// Column `k` (1-based) of LIGGGHTS `compute pair/gran/local` with keywords `args`. The
/// output order is fixed by the compute, not by the keyword order: pos(6) vel(6) id(3)
/// force(3) force_normal(3) force_tangential(3) torque(3) history(n) contactArea delta
/// heatFlux. The history length depends on the pair style: columns after it are unknown.
pub fn pair_gran_local_column(args: &[String], k: usize) -> Option<Meaning> {
    let has = |w: &str| args.iter().any(|a| a == w);
    let kw_args: Vec<&String> = args.iter().filter(|a| !a.contains('=')).collect();
    let default = kw_args.is_empty();
    let on = |w: &str| {
        if default {
            matches!(w, "pos" | "vel" | "id" | "force" | "torque" | "history")
        } else {
            has(w)
        }
    };
    let mut layout: Vec<Meaning> = Vec::new();
    if on("pos") {
        layout.extend((0..3).map(Meaning::Pos1));
        layout.extend((0..3).map(Meaning::Pos2));
    }
    if on("vel") {
        layout.extend(std::iter::repeat_n(Meaning::Ignored, 6));
    }
    if on("id") {
        layout.push(Meaning::ContactId(0));
        layout.push(Meaning::ContactId(1));
        layout.push(Meaning::Periodic);
    }
    if on("force") {
        layout.extend((0..3).map(Meaning::Force));
    }
    if on("force_normal") {
        layout.extend((0..3).map(Meaning::ForceNormal));
    }
    if on("force_tangential") {
        layout.extend((0..3).map(Meaning::ForceTangential));
    }
    if on("torque") {
        layout.extend(std::iter::repeat_n(Meaning::Ignored, 3));
    }
    if on("history") {
        // Unknown length: nothing after it can be placed.
        return layout.get(k - 1).copied();
    }
    for w in ["contactArea", "delta", "heatFlux"] {
        if on(w) {
            layout.push(Meaning::Ignored);
        }
    }
    layout.get(k.checked_sub(1)?).copied()
}

/// LAMMPS `compute pair/local` keyword. `fx fy fz` are del*fpair from the pair style's
/// `single()`: for `pair_style granular` (LAMMPS 2022) that is the normal force on atom 1,
/// and `p1 p2 p3` are the tangential force on atom 1, `p10 p11 p12` the branch vector
/// x1 - x2 (checked against the engine virial in the tests).
fn pair_local_keyword(kw: &str, deck: &Deck) -> Option<Meaning> {
    let granular = deck
        .contact
        .get("pair_style")
        .map(|s| s.split_ascii_whitespace().next() == Some("granular"))
        .unwrap_or(false);
    match kw {
        "fx" if granular => Some(Meaning::ForceNormal(0)),
        "fy" if granular => Some(Meaning::ForceNormal(1)),
        "fz" if granular => Some(Meaning::ForceNormal(2)),
        "fx" => Some(Meaning::Force(0)),
        "fy" => Some(Meaning::Force(1)),
        "fz" => Some(Meaning::Force(2)),
        "dist" | "eng" | "force" => Some(Meaning::Ignored),
        p if granular && p.starts_with('p') => match p[1..].parse::<usize>().ok()? {
            1..=3 => Some(Meaning::ForceTangential(p[1..].parse::<usize>().ok()? - 1)),
            10..=12 => Some(Meaning::Branch(p[1..].parse::<usize>().ok()? - 10)),
            _ => Some(Meaning::Ignored),
        },
        _ => None,
    }
}

/// Names a `dump custom` writes for per-atom attributes.
pub fn atom_keyword(name: &str) -> Option<Meaning> {
    Some(match name {
        "id" => Meaning::Id,
        "type" => Meaning::Type,
        "radius" => Meaning::Radius,
        "diameter" => Meaning::Diameter,
        "mass" => Meaning::Mass,
        "x" | "xu" => Meaning::Pos(0),
        "y" | "yu" => Meaning::Pos(1),
        "z" | "zu" => Meaning::Pos(2),
        "xs" | "xsu" => Meaning::ScaledPos(0),
        "ys" | "ysu" => Meaning::ScaledPos(1),
        "zs" | "zsu" => Meaning::ScaledPos(2),
        "vx" => Meaning::Vel(0),
        "vy" => Meaning::Vel(1),
        "vz" => Meaning::Vel(2),
        "ix" | "iy" | "iz" | "fx" | "fy" | "fz" | "omegax" | "omegay" | "omegaz" | "tqx"
        | "tqy" | "tqz" | "density" | "q" | "mol" | "proc" | "element" => Meaning::Ignored,
        _ => return None,
    })
}

/// Column meanings of one file, with the columns nothing identified.
#[derive(Debug, Clone, Default)]
pub struct Columns {
    /// Meaning per column index (None: unidentified).
    pub meanings: Vec<Option<Meaning>>,
    /// Column labels (header names or "column k").
    pub labels: Vec<String>,
}

impl Columns {
    /// Index of the first column with meaning `m`.
    pub fn find(&self, m: Meaning) -> Option<usize> {
        self.meanings.iter().position(|x| *x == Some(m))
    }

    /// Indices of three components built by `f`, if all present.
    pub fn find3(&self, f: impl Fn(usize) -> Meaning) -> Option<[usize; 3]> {
        Some([self.find(f(0))?, self.find(f(1))?, self.find(f(2))?])
    }

    /// Labels of unidentified columns.
    pub fn unidentified(&self) -> Vec<String> {
        self.meanings
            .iter()
            .zip(&self.labels)
            .filter(|(m, _)| m.is_none())
            .map(|(_, l)| l.clone())
            .collect()
    }

    /// Error naming every unidentified column (or all columns when none was).
    pub fn unknown_error(&self, path: &Path) -> DemError {
        let mut cols = self.unidentified();
        if cols.is_empty() {
            cols = self.labels.clone();
        }
        DemError::UnknownColumns {
            path: path.to_path_buf(),
            file: path
                .file_name()
                .and_then(|f| f.to_str())
                .unwrap_or("FILE")
                .to_string(),
            columns: cols.join(", "),
            meanings: meaning_names().to_string(),
        }
    }
}

/// Meanings of a time-series file's columns.
pub fn series_columns(
    path: &Path,
    names: Option<&[String]>,
    ncols: usize,
    fix_id: Option<&str>,
    deck: Option<&Deck>,
    user: &UserMap,
) -> Columns {
    let labels: Vec<String> = match names {
        Some(n) => n.to_vec(),
        None => (1..=ncols).map(|k| format!("column {k}")).collect(),
    };
    // From the deck: the fix print template or fix ave/time values writing this file.
    let mut from_deck: Vec<Option<Meaning>> = vec![None; ncols];
    if let Some(d) = deck {
        if let Some(p) = d.print_for(path) {
            let refs = template_refs(&p.template);
            if refs.len() == ncols {
                for (k, r) in refs.iter().enumerate() {
                    from_deck[k] = match r.strip_prefix('=') {
                        Some(inline) => resolve_expr(inline, deck, 0),
                        None => d.variables.get(r).and_then(|x| resolve_expr(x, deck, 0)),
                    };
                }
            }
        } else if let Some(a) = d.ave_time_for(path, fix_id) {
            if a.values.len() + 1 == ncols {
                from_deck[0] = Some(Meaning::Step);
                for (k, v) in a.values.iter().enumerate() {
                    from_deck[k + 1] = resolve_expr(v, deck, 0);
                }
            }
        }
    }
    let meanings = (0..ncols)
        .map(|k| {
            user.get(path, k, &labels[k])
                .or(from_deck[k])
                .or_else(|| names.and_then(|n| resolve_expr(&n[k], deck, 0)))
        })
        .collect();
    Columns { meanings, labels }
}

/// Meanings of a dump's columns (atoms or local).
pub fn dump_columns(
    path: &Path,
    columns: &[String],
    local: bool,
    deck: Option<&Deck>,
    user: &UserMap,
) -> Columns {
    let usage = if local {
        ComputeUse::Local
    } else {
        ComputeUse::Atom
    };
    let meanings = columns
        .iter()
        .enumerate()
        .map(|(k, name)| {
            user.get(path, k, name)
                .or_else(|| deck.and_then(|d| resolve_compute_ref(name, d, usage)))
                .or_else(|| if local { None } else { atom_keyword(name) })
        })
        .collect();
    Columns {
        meanings,
        labels: columns.to_vec(),
    }
}
