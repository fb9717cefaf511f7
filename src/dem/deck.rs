//! Reading a LAMMPS/LIGGGHTS input deck for what ingest needs: computes, variables, `fix
//! print` templates and files, `fix ave/time`, dumps, `fix deform`, restarts, timestep, grain
//! density and size, and contact parameters.
//!
//! Only the commands listed are interpreted; everything else is kept as raw commands. Loops,
//! `jump` and `include` are not followed (a deck using them is still read, its unread parts
//! just give no meanings).

use super::{DemError, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One command of the deck.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    /// 1-based line where the command starts.
    pub line: u64,
    /// Words after quote removal; the first is the command name.
    pub words: Vec<String>,
}

/// A `compute ID group style args...`.
#[derive(Debug, Clone, PartialEq)]
pub struct Compute {
    /// Compute ID.
    pub id: String,
    /// Style (e.g. `pressure`, `stress/atom`, `pair/gran/local`).
    pub style: String,
    /// Arguments after the style.
    pub args: Vec<String>,
    /// Deck line.
    pub line: u64,
}

/// A `fix ID group print N "template" ... file F title "..."`.
#[derive(Debug, Clone, PartialEq)]
pub struct FixPrint {
    /// Fix ID.
    pub id: String,
    /// Template string with `${var}`/`$v` references.
    pub template: String,
    /// Output file, if any.
    pub file: Option<String>,
    /// Title line, if given.
    pub title: Option<String>,
    /// Deck line.
    pub line: u64,
}

/// A `fix ID group ave/time Nevery Nrepeat Nfreq values... file F`.
#[derive(Debug, Clone, PartialEq)]
pub struct FixAveTime {
    /// Fix ID.
    pub id: String,
    /// Values averaged (`c_ID[k]`, `v_name`, ...).
    pub values: Vec<String>,
    /// Output file, if any.
    pub file: Option<String>,
    /// Deck line.
    pub line: u64,
}

/// A `dump ID group style N file columns...`.
#[derive(Debug, Clone, PartialEq)]
pub struct DumpCmd {
    /// Dump ID.
    pub id: String,
    /// Style (`custom`, `local`, `custom/gz`...).
    pub style: String,
    /// Output file.
    pub file: String,
    /// Column arguments.
    pub columns: Vec<String>,
    /// Deck line.
    pub line: u64,
}

/// Which engine the deck was written for, when it can be told.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    /// LIGGGHTS (granular fixes `particletemplate/sphere`, `property/global`, `pair gran`).
    Liggghts,
    /// LAMMPS (`pair_style granular`, `atom_style sphere`).
    Lammps,
}

/// What ingest takes from an input deck.
#[derive(Debug, Clone, Default)]
pub struct Deck {
    /// Deck file.
    pub path: PathBuf,
    /// All commands, in order.
    pub commands: Vec<Command>,
    /// `variable NAME equal|string EXPR` (last definition wins, as in the engine).
    pub variables: BTreeMap<String, String>,
    /// Computes by ID.
    pub computes: BTreeMap<String, Compute>,
    /// `fix print` commands.
    pub prints: Vec<FixPrint>,
    /// `fix ave/time` commands.
    pub ave_times: Vec<FixAveTime>,
    /// Dump commands.
    pub dumps: Vec<DumpCmd>,
    /// `fix deform` argument lists with their lines.
    pub deforms: Vec<(u64, Vec<String>)>,
    /// File named by `read_restart`.
    pub read_restart: Option<String>,
    /// Files named by `write_restart` (and `restart` commands).
    pub write_restarts: Vec<String>,
    /// `timestep`, s.
    pub timestep: Option<f64>,
    /// Particle densities found (kg/m^3).
    pub densities: Vec<f64>,
    /// Grain diameters found (m).
    pub diameters: Vec<f64>,
    /// Contact parameters: LIGGGHTS `property/global` names and pair style/coefficients.
    pub contact: BTreeMap<String, String>,
    /// `units` style.
    pub units: Option<String>,
    /// Engine the deck is written for.
    pub engine: Option<Engine>,
}

/// Split deck text into commands: `&` continues a line, `#` starts a comment outside quotes,
/// quotes ("..", '..', """..""") group words.
pub fn split_commands(text: &str) -> Vec<Command> {
    let mut out = Vec::new();
    let mut pending = String::new();
    let mut start_line = 0u64;
    let mut in_triple = false;
    for (i, raw) in text.lines().enumerate() {
        let ln = i as u64 + 1;
        if pending.is_empty() {
            start_line = ln;
        }
        let mut line = raw.to_string();
        if !in_triple {
            if let Some(p) = comment_start(&line) {
                line.truncate(p);
            }
        }
        if line.matches("\"\"\"").count() % 2 == 1 {
            in_triple = !in_triple;
        }
        let trimmed = line.trim_end();
        if let Some(stripped) = trimmed.strip_suffix('&') {
            pending.push_str(stripped);
            pending.push(' ');
            continue;
        }
        pending.push_str(trimmed);
        if in_triple {
            pending.push('\n');
            continue;
        }
        let words = tokenize(&pending);
        if !words.is_empty() {
            out.push(Command {
                line: start_line,
                words,
            });
        }
        pending.clear();
    }
    out
}

fn comment_start(line: &str) -> Option<usize> {
    let mut q: Option<char> = None;
    for (i, c) in line.char_indices() {
        match (q, c) {
            (None, '#') => return Some(i),
            (None, '"') | (None, '\'') => q = Some(c),
            (Some(o), c) if c == o => q = None,
            _ => {}
        }
    }
    None
}

fn tokenize(s: &str) -> Vec<String> {
    let mut out = Vec::new();
    let b: Vec<char> = s.chars().collect();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_whitespace() {
            i += 1;
            continue;
        }
        if i + 2 < b.len() && b[i] == '"' && b[i + 1] == '"' && b[i + 2] == '"' {
            let rest: String = b[i + 3..].iter().collect();
            if let Some(end) = rest.find("\"\"\"") {
                out.push(rest[..end].to_string());
                i += 3 + rest[..end].chars().count() + 3;
                continue;
            }
        }
        if b[i] == '"' || b[i] == '\'' {
            let q = b[i];
            let mut j = i + 1;
            while j < b.len() && b[j] != q {
                j += 1;
            }
            out.push(b[i + 1..j.min(b.len())].iter().collect());
            i = j + 1;
            continue;
        }
        let mut j = i;
        while j < b.len() && !b[j].is_whitespace() {
            j += 1;
        }
        out.push(b[i..j].iter().collect());
        i = j;
    }
    out
}

/// Names referenced by a `fix print` template, in order: `${name}`, `$x` (one letter) and
/// `$(expr)` (kept as the raw expression, prefixed with `=`).
pub fn template_refs(template: &str) -> Vec<String> {
    template
        .split_ascii_whitespace()
        .map(|tok| {
            if let Some(r) = tok.strip_prefix("${") {
                r.trim_end_matches('}').to_string()
            } else if let Some(r) = tok.strip_prefix("$(") {
                format!("={}", r.trim_end_matches(')'))
            } else if let Some(r) = tok.strip_prefix('$') {
                r.to_string()
            } else {
                format!("={tok}")
            }
        })
        .collect()
}

fn num(s: &str) -> Option<f64> {
    s.parse::<f64>().ok().filter(|v| v.is_finite())
}

impl Deck {
    /// Read and interpret a deck file.
    pub fn read(path: &Path) -> Result<Deck> {
        let text = std::fs::read_to_string(path).map_err(|source| DemError::Io {
            path: path.to_path_buf(),
            cause: source,
        })?;
        Deck::parse(&text, path)
    }

    /// Interpret deck text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Deck> {
        let commands = split_commands(text);
        let mut d = Deck {
            path: path.to_path_buf(),
            ..Default::default()
        };
        let bad = |line: u64, msg: String| DemError::Deck {
            path: path.to_path_buf(),
            line,
            msg,
        };
        for c in &commands {
            let w = &c.words;
            let arg = |k: usize| w.get(k).map(|s| s.as_str()).unwrap_or("");
            match arg(0) {
                "variable" if w.len() >= 4 && matches!(arg(2), "equal" | "string") => {
                    d.variables.insert(w[1].clone(), w[3..].join(" "));
                }
                "compute" => {
                    if w.len() < 4 {
                        return Err(bad(c.line, "compute needs ID, group and style".into()));
                    }
                    d.computes.insert(
                        w[1].clone(),
                        Compute {
                            id: w[1].clone(),
                            style: w[3].clone(),
                            args: w[4..].to_vec(),
                            line: c.line,
                        },
                    );
                }
                "fix" if w.len() >= 4 => {
                    let id = w[1].clone();
                    let style = arg(3);
                    match style {
                        "print" => {
                            if w.len() < 6 {
                                return Err(bad(c.line, "fix print needs N and a string".into()));
                            }
                            let mut file = None;
                            let mut title = None;
                            let mut k = 6;
                            while k < w.len() {
                                match arg(k) {
                                    "file" | "append" => {
                                        file = w.get(k + 1).cloned();
                                        k += 2;
                                    }
                                    "title" => {
                                        title = w.get(k + 1).cloned();
                                        k += 2;
                                    }
                                    "screen" => k += 2,
                                    _ => k += 1,
                                }
                            }
                            d.prints.push(FixPrint {
                                id,
                                template: w[5].clone(),
                                file,
                                title,
                                line: c.line,
                            });
                        }
                        "ave/time" => {
                            let mut values = Vec::new();
                            let mut file = None;
                            let mut k = 7;
                            let mut in_values = true;
                            while k < w.len() {
                                let a = arg(k);
                                if a == "file" {
                                    file = w.get(k + 1).cloned();
                                    k += 2;
                                    in_values = false;
                                    continue;
                                }
                                if matches!(
                                    a,
                                    "mode"
                                        | "ave"
                                        | "start"
                                        | "off"
                                        | "overwrite"
                                        | "title1"
                                        | "title2"
                                        | "title3"
                                        | "format"
                                ) {
                                    in_values = false;
                                }
                                if in_values {
                                    values.push(a.to_string());
                                }
                                k += 1;
                            }
                            d.ave_times.push(FixAveTime {
                                id,
                                values,
                                file,
                                line: c.line,
                            });
                        }
                        "deform" => d.deforms.push((c.line, w[4..].to_vec())),
                        "particletemplate/sphere" => {
                            d.engine = Some(Engine::Liggghts);
                            let mut k = 4;
                            while k < w.len() {
                                match arg(k) {
                                    "density" if arg(k + 1) == "constant" => {
                                        if let Some(v) = num(arg(k + 2)) {
                                            d.densities.push(v);
                                        }
                                        k += 3;
                                    }
                                    "radius" if arg(k + 1) == "constant" => {
                                        if let Some(v) = num(arg(k + 2)) {
                                            d.diameters.push(2.0 * v);
                                        }
                                        k += 3;
                                    }
                                    _ => k += 1,
                                }
                            }
                        }
                        "property/global" if w.len() >= 6 => {
                            d.engine = Some(Engine::Liggghts);
                            d.contact.insert(w[4].clone(), w[5..].join(" "));
                        }
                        _ => {}
                    }
                }
                "dump" if w.len() >= 6 => d.dumps.push(DumpCmd {
                    id: w[1].clone(),
                    style: w[3].clone(),
                    file: w[5].clone(),
                    columns: w[6..].to_vec(),
                    line: c.line,
                }),
                "read_restart" if w.len() >= 2 => d.read_restart = Some(w[1].clone()),
                "write_restart" if w.len() >= 2 => d.write_restarts.push(w[1].clone()),
                "restart" if w.len() >= 3 => d.write_restarts.extend(w[2..].iter().cloned()),
                "timestep" if w.len() >= 2 => {
                    d.timestep = Some(num(arg(1)).ok_or_else(|| {
                        bad(c.line, format!("timestep '{}' is not a number", arg(1)))
                    })?)
                }
                "units" if w.len() >= 2 => d.units = Some(w[1].clone()),
                "pair_style" => {
                    if arg(1) == "granular" {
                        d.engine = Some(Engine::Lammps);
                    }
                    d.contact.insert("pair_style".into(), w[1..].join(" "));
                }
                "pair_coeff" => {
                    let key = format!("pair_coeff {} {}", arg(1), arg(2));
                    d.contact
                        .insert(key, w.get(3..).unwrap_or_default().join(" "));
                }
                "atom_style" if arg(1) == "sphere" => {
                    d.engine.get_or_insert(Engine::Lammps);
                }
                "set" if w.len() >= 5 => {
                    // set type|group|atom ID density|diameter VALUE
                    let mut k = 3;
                    while k + 1 < w.len() {
                        match arg(k) {
                            "density" => {
                                if let Some(v) = num(arg(k + 1)) {
                                    d.densities.push(v);
                                }
                            }
                            "diameter" => {
                                if let Some(v) = num(arg(k + 1)) {
                                    d.diameters.push(v);
                                }
                            }
                            _ => {}
                        }
                        k += 2;
                    }
                }
                _ => {}
            }
        }
        d.commands = commands;
        Ok(d)
    }

    /// The `fix print` writing `file` (matched by file name).
    pub fn print_for(&self, file: &Path) -> Option<&FixPrint> {
        let name = file.file_name()?.to_str()?;
        self.prints
            .iter()
            .find(|p| p.file.as_deref().map(base) == Some(name))
    }

    /// The `fix ave/time` writing `file` or with ID `fix_id`.
    pub fn ave_time_for(&self, file: &Path, fix_id: Option<&str>) -> Option<&FixAveTime> {
        let name = file.file_name()?.to_str()?;
        self.ave_times
            .iter()
            .find(|a| a.file.as_deref().map(base) == Some(name))
            .or_else(|| fix_id.and_then(|id| self.ave_times.iter().find(|a| a.id == id)))
    }

    /// The dump writing `file` (the name may have had `.gz` added after the run).
    pub fn dump_for(&self, file: &Path) -> Option<&DumpCmd> {
        let name = file.file_name()?.to_str()?;
        let plain = name.strip_suffix(".gz").unwrap_or(name);
        self.dumps.iter().find(|dc| {
            let b = base(&dc.file);
            b == name || b == plain || b.strip_suffix(".gz") == Some(plain)
        })
    }
}

/// File name part of a deck path argument.
pub fn base(s: &str) -> &str {
    s.rsplit('/').next().unwrap_or(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn continuation_comments_and_quotes() {
        let t = "variable a equal c_p[1] # comment\nfix pr all print 10 \"${a} $b # not\" &\n  screen no file c.txt title \"# a b\"\n";
        let c = split_commands(t);
        assert_eq!(c.len(), 2);
        assert_eq!(c[1].line, 2);
        assert_eq!(c[1].words[5], "${a} $b # not");
        assert_eq!(c[1].words.last().unwrap(), "# a b");
        assert_eq!(template_refs(&c[1].words[5]), vec!["a", "b", "=#", "=not"]);
    }

    /// Commands cut short (as in a deck being edited) are kept as far as they go, not a
    /// panic: `pair_coeff` with fewer than its three words (a tests/fuzz_parsers.rs case).
    #[test]
    fn short_commands_parse() {
        let d = Deck::parse(
            "pair_coeff 1
pair_coeff
pair_style
",
            Path::new("in.x"),
        )
        .unwrap();
        assert_eq!(d.contact.get("pair_coeff 1 ").map(|s| s.as_str()), Some(""));
        assert_eq!(d.contact.get("pair_style").map(|s| s.as_str()), Some(""));
    }
}
