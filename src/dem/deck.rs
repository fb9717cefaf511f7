//! Reading a LAMMPS/LIGGGHTS input deck for what ingest needs: computes, variables, `fix
//! print` templates and files, `fix ave/time`, dumps, `fix deform`, restarts, timestep, grain
//! density and size, and contact parameters.
//!
//! Only the commands listed are interpreted; everything else is kept as raw commands. Loops,
//! `jump` and `include` are not followed (a deck using them is still read, its unread parts
//! just give no meanings).

use super::vars::Vars;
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
    /// `variable NAME equal|string|internal|index EXPR`, as the engine holds them at the end of
    /// the deck: `equal`/`string`/`internal` redefined in order, `index` keeping its first
    /// definition (or the `-var` override). `$` references in the definition are substituted.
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
/// quotes ("..", '..', """..""") group words. Variables are not substituted.
pub fn split_commands(text: &str) -> Vec<Command> {
    split_raw(text)
        .into_iter()
        .filter_map(|(line, raw)| {
            let words = tokenize(&raw);
            (!words.is_empty()).then_some(Command { line, words })
        })
        .collect()
}

/// Commands as text (continuations joined, comments removed) with their first line.
fn split_raw(text: &str) -> Vec<(u64, String)> {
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
        if !pending.trim().is_empty() {
            out.push((start_line, std::mem::take(&mut pending)));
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
        Deck::parse_with(text, path, &BTreeMap::new())
    }

    /// Interpret deck text run with `-var NAME VALUE` overrides (they win over the deck's
    /// `index` definitions, as in the engine). Variables are substituted in every command
    /// before it is read; a number that needs a variable the deck cannot give (undefined, or a
    /// formula of run-time values) is an error naming the variable.
    pub fn parse_with(
        text: &str,
        path: &Path,
        overrides: &BTreeMap<String, String>,
    ) -> Result<Deck> {
        let mut commands = Vec::new();
        let mut vars = Vars::with_overrides(overrides);
        let mut d = Deck {
            path: path.to_path_buf(),
            ..Default::default()
        };
        for (k, v) in overrides {
            d.variables.insert(k.clone(), v.clone());
        }
        let bad = |line: u64, msg: String| DemError::Deck {
            path: path.to_path_buf(),
            line,
            msg,
        };
        for (line, raw) in split_raw(text) {
            let (subst, failed) = vars.substitute(&raw);
            let words = tokenize(&subst);
            if words.is_empty() {
                continue;
            }
            let c = Command { line, words };
            // A number: None when the word is not one, an error when it is a variable
            // reference that could not be substituted (the reason names the variable).
            let number = |word: &str, what: &str| -> Result<Option<f64>> {
                if let Some(v) = num(word) {
                    return Ok(Some(v));
                }
                if let Some((_, why)) = failed.iter().find(|(r, _)| word.contains(r.as_str())) {
                    return Err(bad(line, format!("{what} '{word}': {why}")));
                }
                Ok(None)
            };
            let w = &c.words;
            let arg = |k: usize| w.get(k).map(|s| s.as_str()).unwrap_or("");
            match arg(0) {
                "variable" => {
                    if arg(2) == "delete" {
                        d.variables.remove(arg(1));
                    }
                    if let Some((name, text)) = vars.define(w) {
                        d.variables.insert(name, text);
                    }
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
                                        if let Some(v) = number(arg(k + 2), "density")? {
                                            d.densities.push(v);
                                        }
                                        k += 3;
                                    }
                                    "radius" if arg(k + 1) == "constant" => {
                                        if let Some(v) = number(arg(k + 2), "radius")? {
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
                    d.timestep = Some(number(arg(1), "timestep")?.ok_or_else(|| {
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
                                if let Some(v) = number(arg(k + 1), "density")? {
                                    d.densities.push(v);
                                }
                            }
                            "diameter" => {
                                if let Some(v) = number(arg(k + 1), "diameter")? {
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
            commands.push(c);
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

    /// The dump writing `file` (the name may have had `.gz` or `.zst` added after the run).
    pub fn dump_for(&self, file: &Path) -> Option<&DumpCmd> {
        let name = file.file_name()?.to_str()?;
        let strip = |n: &'_ str| -> String {
            n.strip_suffix(".gz")
                .or_else(|| n.strip_suffix(".zst"))
                .unwrap_or(n)
                .to_string()
        };
        let plain = strip(name);
        self.dumps.iter().find(|dc| {
            let b = base(&dc.file);
            b == name || strip(b) == plain
        })
    }

    /// Names of the files this deck writes: `fix print` and `fix ave/time` files and dumps.
    pub fn output_files(&self) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        v.extend(
            self.prints
                .iter()
                .filter_map(|p| p.file.as_deref().map(base))
                .map(String::from),
        );
        v.extend(
            self.ave_times
                .iter()
                .filter_map(|a| a.file.as_deref().map(base))
                .map(String::from),
        );
        v.extend(self.dumps.iter().map(|d| base(&d.file).to_string()));
        v
    }

    /// Read an engine log (`log.liggghts`, `log.lammps`, plain or compressed) as the record
    /// of the commands that ran, with the text of the deck that ran when it is known; see
    /// [`Deck::parse_log`].
    pub fn read_log(path: &Path, deck: Option<&Path>) -> Result<Deck> {
        let deck_text = match deck {
            Some(d) => Some(super::text::read_text(d)?),
            None => None,
        };
        Deck::parse_log(&super::text::read_text(path)?, path, deck_text.as_deref())
    }

    /// Interpret an engine log as the deck that ran. The engines echo each command, and after
    /// it, one line per variable substituted (the last being the command as run, with
    /// `-var` overrides applied); only that last line of each such chain is read. The value
    /// an echo chain shows for an `index` variable is taken as its override, so the
    /// `variables` map holds what ran. Output lines in between are read like commands and,
    /// not being commands ingest interprets, give nothing; the line after a `print` command
    /// (its output, free text) is skipped. `deck` (the input script's text) tells indented
    /// commands from indented engine output.
    pub fn parse_log(text: &str, path: &Path, deck: Option<&str>) -> Result<Deck> {
        let (cleaned, overrides) = log_commands(text, deck);
        Deck::parse_with(&cleaned, path, &overrides)
    }

    /// True when the deck has the commands of a run (a log written with `echo none` has
    /// none of them).
    pub fn has_run_commands(&self) -> bool {
        self.commands.iter().any(|c| {
            matches!(
                c.words[0].as_str(),
                "units" | "atom_style" | "read_restart" | "create_box" | "read_data"
            )
        })
    }
}

/// The first unquoted `$` reference in `line`: (start, end, variable name or None for `$(..)`).
fn first_ref(line: &str) -> Option<(usize, usize, Option<String>)> {
    let b = line.as_bytes();
    let mut q: Option<u8> = None;
    let mut i = 0;
    while i < b.len() {
        match (q, b[i]) {
            (None, b'"') | (None, b'\'') => q = Some(b[i]),
            (Some(o), c) if c == o => q = None,
            (None, b'$') if i + 1 < b.len() => {
                return match b[i + 1] {
                    b'{' => {
                        let end = line[i..].find('}')? + i;
                        Some((i, end + 1, Some(line[i + 2..end].to_string())))
                    }
                    b'(' => Some((i, i + 2, None)),
                    _ => {
                        let c = line[i + 1..].chars().next()?;
                        Some((i, i + 1 + c.len_utf8(), Some(c.to_string())))
                    }
                };
            }
            _ => {}
        }
        i += 1;
    }
    None
}

/// The log text with substitution chains reduced to their last line, `print` output and
/// other engine output blanked (line numbers kept), and the values echo chains show for
/// `index` variables. Engine output is indented ("  read_restart CPU = ..."), echoed commands
/// are not, unless the deck indents them: an indented line counts as a command only when it
/// is a line of `deck` (or continues the substitution chain of one).
fn log_commands(text: &str, deck: Option<&str>) -> (String, BTreeMap<String, String>) {
    let lines: Vec<&str> = text.lines().collect();
    let deck_lines: std::collections::HashSet<&str> = deck
        .map(|d| d.lines().map(str::trim).filter(|l| !l.is_empty()).collect())
        .unwrap_or_default();
    let first_word = |l: &str| l.split_ascii_whitespace().next().unwrap_or("").to_string();
    let mut keep = vec![false; lines.len()];
    let mut chained = vec![false; lines.len() + 1];
    let mut skip_output = vec![false; lines.len() + 1];
    let mut seen: BTreeMap<String, String> = BTreeMap::new();
    let mut index_vars: Vec<String> = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let indented = l.starts_with(|c: char| c.is_whitespace());
        let is_cmd = !skip_output[i]
            && (chained[i] || !indented || deck_lines.contains(l.trim()))
            && !l.trim().is_empty();
        if !is_cmd {
            continue;
        }
        keep[i] = true;
        let w: Vec<&str> = l.split_ascii_whitespace().collect();
        if w.len() >= 3
            && w[0] == "variable"
            && matches!(w[2], "index" | "loop" | "world" | "universe" | "uloop")
        {
            index_vars.push(w[1].to_string());
        }
        let next = lines.get(i + 1).copied().unwrap_or("");
        let chain = first_ref(l).filter(|_| first_word(next) == w[0]);
        let Some((p, q, name)) = chain else {
            if w[0] == "print" {
                skip_output[i + 1] = true;
            }
            continue;
        };
        keep[i] = false;
        chained[i + 1] = true;
        // One substitution per echo line: what replaced the reference is the value.
        let (head, tail) = (&l[..p], &l[q..]);
        if let Some(name) = name {
            if next.len() >= head.len() + tail.len()
                && next.starts_with(head)
                && next.ends_with(tail)
            {
                let value = &next[head.len()..next.len() - tail.len()];
                seen.entry(name).or_insert_with(|| value.to_string());
            }
        }
    }
    let overrides = seen
        .into_iter()
        .filter(|(k, _)| index_vars.contains(k))
        .collect();
    let mut out = String::with_capacity(text.len());
    for (l, k) in lines.iter().zip(&keep) {
        if *k {
            out.push_str(l);
        }
        out.push('\n');
    }
    (out, overrides)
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
