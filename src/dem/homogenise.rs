//! Homogenisation: the files of a DEM run become one [`Sample`] per recorded state.
//!
//! A state is a timestep at which the cell is known (from a full-precision time series when
//! the run has one, otherwise from the dump headers). For each state: F = H H_ref^-1 against
//! the reference (default: the first state of the run, or of the first run of a restart
//! chain), Almansi E, l = dH/dt H^-1 by finite differences along the run, D = (l + l^T)/2,
//! bulk density = total grain mass / cell volume, solid fraction = grain volume / cell volume,
//! and the stress: the engine's own (virial pressure tensor, else summed stress/atom) when
//! present, else Love-Weber from contacts plus the kinetic term of the velocity fluctuation
//! about the affine field. When both exist they are compared and the largest difference is
//! reported.

use super::deck::{base, Deck};
use super::dump::{sniff as sniff_dump, DumpKind, DumpReader, Frame};
use super::kinematics::{
    almansi, cell_rate, deformation_gradient, frobenius, rate_of_deformation, shear_rate,
    velocity_gradient, Cell,
};
use super::meaning::{dump_columns, series_columns, Columns, Meaning, UserMap};
use super::stress::{
    from_pressure_vector, from_stress_atom_sum, love_weber_full, max_abs_diff, min_image, pressure,
    symmetrise, upper_as_symmetric, KineticMoments,
};
use super::text::head_lines;
use super::timeseries::{self, sniff as sniff_series};
use super::{DemError, Result};
use crate::samples::Sample;
use nalgebra::{Matrix3, Vector3};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// A user-chosen reference state: `STEP` for every run, or `RUN=STEP` for one run (or chain).
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceSpec {
    /// Run the choice applies to (None: all runs).
    pub run: Option<String>,
    /// Timestep of the reference state.
    pub step: u64,
}

impl ReferenceSpec {
    /// Parse `STEP` or `RUN=STEP`.
    pub fn parse(s: &str) -> Result<ReferenceSpec> {
        let bad = || DemError::Argument {
            arg: s.to_string(),
            msg: "expected STEP or RUN=STEP (a timestep number)".into(),
        };
        match s.rsplit_once('=') {
            Some((run, step)) => Ok(ReferenceSpec {
                run: Some(run.to_string()),
                step: step.trim().parse().map_err(|_| bad())?,
            }),
            None => Ok(ReferenceSpec {
                run: None,
                step: s.trim().parse().map_err(|_| bad())?,
            }),
        }
    }
}

/// Options of an ingest.
#[derive(Debug, Clone, Default)]
pub struct IngestOptions {
    /// Reference states chosen by the user.
    pub reference: Vec<ReferenceSpec>,
    /// Column mappings given by the user.
    pub map: UserMap,
    /// Draw a progress bar on stderr for large inputs.
    pub progress: bool,
    /// Reset-rule reference (PHYSICS.md section 4): when set, each state's strain is measured
    /// from the last state at or before it (along its restart chain) whose bulk density is at
    /// or below this value, kg/m^3; states before any such state use the default reference.
    pub reference_density: Option<f64>,
    /// Grain density, kg/m^3, for runs whose files and restart chain do not give one (a
    /// continuation given without the run it continues).
    pub particle_density: Option<f64>,
    /// Grain diameters, m, likewise (for the inertial number).
    pub grain_diameters: Vec<f64>,
}

/// The files of one run, classified from their content.
#[derive(Debug, Clone, Default)]
pub struct RunSources {
    /// Run name (folder name).
    pub name: String,
    /// Folder.
    pub dir: PathBuf,
    /// Input deck, if found.
    pub deck: Option<PathBuf>,
    /// Engine log, if found.
    pub log: Option<PathBuf>,
    /// Time series files.
    pub series: Vec<PathBuf>,
    /// Atom dumps.
    pub atoms: Vec<PathBuf>,
    /// Contact (local) dumps.
    pub contacts: Vec<PathBuf>,
    /// Files not used, with the reason.
    pub ignored: Vec<(PathBuf, String)>,
}

impl RunSources {
    /// Every file that contributed.
    pub fn used_files(&self) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = Vec::new();
        v.extend(self.deck.iter().cloned());
        v.extend(self.log.iter().cloned());
        v.extend(self.series.iter().cloned());
        v.extend(self.atoms.iter().cloned());
        v.extend(self.contacts.iter().cloned());
        v
    }
}

fn looks_like_deck(path: &Path, lines: &[String]) -> bool {
    let name = path.file_name().and_then(|f| f.to_str()).unwrap_or("");
    if name.starts_with("in.") || name.ends_with(".in") || name.ends_with(".lmp") {
        return true;
    }
    lines.iter().any(|l| {
        let w = l.split_ascii_whitespace().next().unwrap_or("");
        matches!(
            w,
            "atom_style" | "units" | "read_restart" | "create_box" | "boundary"
        )
    })
}

/// Classify one file by content.
fn classify(path: &Path, src: &mut RunSources) -> Result<()> {
    let Some(lines) = head_lines(path, 12)? else {
        src.ignored
            .push((path.to_path_buf(), "binary (restart file?)".into()));
        return Ok(());
    };
    let first = lines.first().map(|l| l.trim()).unwrap_or("");
    if first.starts_with("LIGGGHTS (") || first.starts_with("LAMMPS (") {
        if src.log.is_none() {
            src.log = Some(path.to_path_buf());
        } else {
            src.ignored
                .push((path.to_path_buf(), "second engine log".into()));
        }
        return Ok(());
    }
    match sniff_dump(path)? {
        Some(DumpKind::Atoms) => {
            src.atoms.push(path.to_path_buf());
            return Ok(());
        }
        Some(DumpKind::Local) => {
            src.contacts.push(path.to_path_buf());
            return Ok(());
        }
        None => {}
    }
    if looks_like_deck(path, &lines) {
        if src.deck.is_none() {
            src.deck = Some(path.to_path_buf());
        } else {
            src.ignored
                .push((path.to_path_buf(), "second input deck".into()));
        }
        return Ok(());
    }
    if sniff_series(path)? {
        src.series.push(path.to_path_buf());
        return Ok(());
    }
    src.ignored
        .push((path.to_path_buf(), "not a recognised DEM output".into()));
    Ok(())
}

/// Group PATHs (run folders or individual files) into runs, one per folder, classifying each
/// file from its content. A deck beside given files is found in their folder.
pub fn discover(paths: &[PathBuf]) -> Result<Vec<RunSources>> {
    let mut groups: BTreeMap<PathBuf, Vec<PathBuf>> = BTreeMap::new();
    let mut order: Vec<PathBuf> = Vec::new();
    for p in paths {
        let meta = std::fs::metadata(p).map_err(|source| DemError::Io {
            path: p.clone(),
            cause: source,
        })?;
        let (dir, files) = if meta.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|source| DemError::Io {
                    path: p.clone(),
                    cause: source,
                })?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.is_file())
                .collect();
            files.sort();
            (p.clone(), files)
        } else {
            let dir = p
                .parent()
                .map(|d| {
                    if d.as_os_str().is_empty() {
                        PathBuf::from(".")
                    } else {
                        d.to_path_buf()
                    }
                })
                .unwrap_or_else(|| PathBuf::from("."));
            (dir, vec![p.clone()])
        };
        if !groups.contains_key(&dir) {
            order.push(dir.clone());
        }
        let g = groups.entry(dir).or_default();
        for f in files {
            if !g.contains(&f) {
                g.push(f);
            }
        }
    }
    let mut runs = Vec::new();
    for dir in order {
        let files = &groups[&dir];
        let name = std::fs::canonicalize(&dir)
            .ok()
            .and_then(|d| d.file_name().map(|f| f.to_string_lossy().to_string()))
            .unwrap_or_else(|| "run".into());
        let mut src = RunSources {
            name: name.clone(),
            dir: dir.clone(),
            ..Default::default()
        };
        for f in files {
            classify(f, &mut src)?;
        }
        let decks: Vec<PathBuf> = src
            .deck
            .iter()
            .cloned()
            .chain(
                src.ignored
                    .iter()
                    .filter(|(_, why)| why == "second input deck")
                    .map(|(p, _)| p.clone()),
            )
            .collect();
        if decks.len() > 1 {
            runs.extend(split_by_deck(src, decks)?);
            continue;
        }
        if src.deck.is_none() {
            // The deck beside individually given outputs.
            let mut cands: Vec<PathBuf> = std::fs::read_dir(&dir)
                .map(|rd| {
                    rd.filter_map(|e| e.ok().map(|e| e.path()))
                        .filter(|f| {
                            f.is_file()
                                && f.file_name()
                                    .and_then(|n| n.to_str())
                                    .map(|n| n.starts_with("in."))
                                    .unwrap_or(false)
                        })
                        .collect()
                })
                .unwrap_or_default();
            cands.sort();
            let own = dir.join(format!("in.{name}"));
            if cands.contains(&own) {
                src.deck = Some(own);
            } else if cands.len() == 1 {
                src.deck = Some(cands[0].clone());
            } else {
                // Several decks beside: the one that writes the given files.
                let given: Vec<PathBuf> = src.used_files();
                let claims =
                    |d: &Deck| !given.is_empty() && given.iter().all(|f| deck_claims(d, f));
                if let Some(c) = cands
                    .iter()
                    .find(|c| Deck::read(c).map(|d| claims(&d)).unwrap_or(false))
                {
                    src.name = run_name_of_deck(c);
                    src.deck = Some(c.clone());
                }
            }
        }
        runs.push(src);
    }
    Ok(runs)
}

/// Run name of a deck: `in.NAME`, `NAME.in` or `NAME.lmp` give `NAME`.
fn run_name_of_deck(deck: &Path) -> String {
    let f = deck
        .file_name()
        .map(|f| f.to_string_lossy().to_string())
        .unwrap_or_default();
    f.strip_prefix("in.")
        .or_else(|| f.strip_suffix(".in"))
        .or_else(|| f.strip_suffix(".lmp"))
        .unwrap_or(&f)
        .to_string()
}

/// Does the deck write `file` (`fix print`, `fix ave/time` or dump, by file name)?
fn deck_claims(d: &Deck, file: &Path) -> bool {
    d.print_for(file).is_some()
        || d.ave_time_for(file, None).is_some()
        || d.dump_for(file).is_some()
}

/// A folder holding several decks: one run per deck, named after it, with the outputs that
/// deck writes and the log that echoes it; files no deck claims stay in a run named after the
/// folder. Restart chains between the runs are linked later by their restart file names.
fn split_by_deck(folder: RunSources, decks: Vec<PathBuf>) -> Result<Vec<RunSources>> {
    let parsed: Vec<Deck> = decks.iter().map(|d| Deck::read(d)).collect::<Result<_>>()?;
    let mut runs: Vec<RunSources> = decks
        .iter()
        .map(|d| RunSources {
            name: run_name_of_deck(d),
            dir: folder.dir.clone(),
            deck: Some(d.clone()),
            ..Default::default()
        })
        .collect();
    let mut rest = RunSources {
        name: folder.name.clone(),
        dir: folder.dir.clone(),
        ..Default::default()
    };
    // Logs: the one whose echoed commands write the same files and restarts as the deck,
    // else `log.NAME` for `in.NAME`.
    let logs: Vec<PathBuf> = folder
        .log
        .iter()
        .cloned()
        .chain(
            folder
                .ignored
                .iter()
                .filter(|(_, why)| why == "second engine log")
                .map(|(p, _)| p.clone()),
        )
        .collect();
    let signature = |d: &Deck| {
        (
            d.output_files(),
            d.read_restart.clone(),
            d.write_restarts.clone(),
        )
    };
    for log in logs {
        let from_log = Deck::read_log(&log, None)?;
        let lname = log
            .file_name()
            .map(|f| f.to_string_lossy().to_string())
            .unwrap_or_default();
        let k = parsed
            .iter()
            .position(|d| from_log.has_run_commands() && signature(d) == signature(&from_log))
            .or_else(|| runs.iter().position(|r| lname == format!("log.{}", r.name)));
        match k {
            Some(k) if runs[k].log.is_none() => runs[k].log = Some(log),
            _ => rest
                .ignored
                .push((log, "engine log of no deck in its folder".into())),
        }
    }
    let claim = |f: &Path| parsed.iter().position(|d| deck_claims(d, f));
    for (files, kind) in [
        (&folder.series, 0),
        (&folder.atoms, 1),
        (&folder.contacts, 2),
    ] {
        for f in files {
            let target = match claim(f) {
                Some(k) => &mut runs[k],
                None => &mut rest,
            };
            match kind {
                0 => target.series.push(f.clone()),
                1 => target.atoms.push(f.clone()),
                _ => target.contacts.push(f.clone()),
            }
        }
    }
    for (p, why) in folder.ignored {
        if why != "second input deck" && why != "second engine log" {
            rest.ignored.push((p, why));
        }
    }
    if !(rest.series.is_empty() && rest.atoms.is_empty() && rest.contacts.is_empty()) {
        runs.push(rest);
    } else if let Some(first) = runs.first_mut() {
        // Restart files and the like: listed in the summary of the folder's first run.
        first.ignored.extend(rest.ignored);
    }
    Ok(runs)
}

/// Everything known at one timestep of a run, merged from all its files.
#[derive(Debug, Clone, Default)]
struct Record {
    time: Option<f64>,
    cell: Option<Cell>,
    cell_precise: bool,
    volume: Option<f64>,
    mass: Option<f64>,
    natoms: Option<u64>,
    pressure: Option<(Matrix3<f64>, bool)>,
    stress_atom: Option<([f64; 6], bool)>,
    lw: Option<Matrix3<f64>>,
    n_contacts: Option<usize>,
    moments: Option<KineticMoments>,
    solid_volume: Option<f64>,
    atom_mass: Option<f64>,
}

/// Agreement between two stress estimates over a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Agreement {
    /// States compared.
    pub n: usize,
    /// Largest component difference, Pa.
    pub max_abs: f64,
    /// Largest component difference relative to the largest engine component at that state.
    pub max_rel: f64,
    /// Step where the largest relative difference occurs.
    pub worst_step: u64,
    /// Step where the largest absolute difference occurs.
    pub worst_abs_step: u64,
}

impl Agreement {
    fn add(&mut self, step: u64, engine: &Matrix3<f64>, other: &Matrix3<f64>) {
        let d = max_abs_diff(engine, other);
        let scale = engine.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let rel = if scale > 0.0 { d / scale } else { 0.0 };
        self.n += 1;
        if d >= self.max_abs {
            self.max_abs = d;
            self.worst_abs_step = step;
        }
        if rel >= self.max_rel {
            self.max_rel = rel;
            self.worst_step = step;
        }
    }
}

/// Closed range of a quantity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

impl Range {
    fn of(v: impl Iterator<Item = f64>) -> Option<Range> {
        let mut r: Option<Range> = None;
        for x in v {
            r = Some(match r {
                None => Range { min: x, max: x },
                Some(r) => Range {
                    min: r.min.min(x),
                    max: r.max.max(x),
                },
            });
        }
        r
    }
}

/// What one run gave, for the summary and the HDF5 metadata.
#[derive(Debug, Clone, Default)]
pub struct RunReport {
    /// Run name.
    pub name: String,
    /// Its files.
    pub sources: RunSources,
    /// Engine and version (log's first line, else the deck's style).
    pub engine: Option<String>,
    /// Samples produced.
    pub n_samples: usize,
    /// Bulk density range, kg/m^3.
    pub rho_b: Option<Range>,
    /// |E| (Frobenius) range.
    pub e_norm: Option<Range>,
    /// |D| (Frobenius) range, 1/s.
    pub d_norm: Option<Range>,
    /// Pressure tr(S)/3 range, Pa.
    pub pressure: Option<Range>,
    /// Love-Weber (contacts) against the engine virial.
    pub lw_vs_engine: Option<Agreement>,
    /// Summed stress/atom against the engine pressure tensor.
    pub stress_atom_vs_engine: Option<Agreement>,
    /// Grain (particle) density used, kg/m^3.
    pub particle_density: Option<f64>,
    /// Grain diameters found (deck or dump), m.
    pub diameters: Vec<f64>,
    /// Contact parameters from the deck.
    pub contact: BTreeMap<String, String>,
    /// Run this one continues (restart chain).
    pub continues: Option<String>,
    /// Reference state (run, step) of the strain.
    pub reference: Option<(String, u64)>,
    /// Things the user should know (duplicates replaced, columns ignored, ...).
    pub notes: Vec<String>,
}

/// A run after reading, before kinematics.
struct RunData {
    report: RunReport,
    deck: Option<Deck>,
    steps: Vec<u64>,
    times: Vec<f64>,
    cells: Vec<Cell>,
    recs: Vec<Record>,
    mass: f64,
    rho_p: Option<f64>,
    solid_volume: Option<f64>,
    mean_diameter: Option<f64>,
}

fn step_of(v: f64, path: &Path, line: u64) -> Result<u64> {
    if v < 0.0 || v.fract() != 0.0 || v > 9.0e15 {
        return Err(DemError::NotANumber {
            path: path.to_path_buf(),
            line,
            field: "step".into(),
            value: v.to_string(),
        });
    }
    Ok(v as u64)
}

/// Merge one time series into the records. Values already present (from a file read
/// earlier, fix print files first) are kept: fix ave/time writes 6 digits and may average.
fn read_series_data(
    ts: timeseries::TimeSeries,
    deck: Option<&Deck>,
    user: &UserMap,
    recs: &mut BTreeMap<u64, Record>,
    notes: &mut Vec<String>,
) -> Result<()> {
    let path = ts.path.as_path();
    let cols = series_columns(
        path,
        ts.names.as_deref(),
        ts.ncols,
        ts.fix_id.as_deref(),
        deck,
        user,
    );
    let useful = cols
        .meanings
        .iter()
        .filter(|m| matches!(m, Some(x) if *x != Meaning::Step && *x != Meaning::Ignored))
        .count();
    if useful == 0 {
        return Err(cols.unknown_error(path));
    }
    let present = cols.labels.join(" ");
    let missing = |c: &str| DemError::MissingColumn {
        path: path.to_path_buf(),
        line: ts.header_line,
        column: c.to_string(),
        present: present.clone(),
    };
    let i_step = cols.find(Meaning::Step).ok_or_else(|| missing("step"))?;
    let i_time = cols.find(Meaning::Time);
    let i_cell: Vec<Option<usize>> = (0..6).map(|k| cols.find(Meaning::Cell(k))).collect();
    let has_cell = i_cell[..3].iter().all(|c| c.is_some());
    if !has_cell && i_cell.iter().any(|c| c.is_some()) {
        return Err(missing("lx, ly and lz (only some cell columns found)"));
    }
    let i_vol = cols.find(Meaning::Volume);
    let i_mass = cols.find(Meaning::Mass);
    let i_n = cols.find(Meaning::NAtoms);
    let mut i_p: Vec<Option<(usize, bool)>> = vec![None; 6];
    for (k, m) in cols.meanings.iter().enumerate() {
        if let Some(Meaning::Pressure { comp, kinetic }) = m {
            i_p[*comp] = Some((k, *kinetic));
        }
    }
    let n_p = i_p.iter().filter(|x| x.is_some()).count();
    if n_p > 0 && n_p < 6 {
        return Err(missing(
            "pxx pyy pzz pxy pxz pyz (all six pressure components are needed)",
        ));
    }
    let unid = cols.unidentified();
    if !unid.is_empty() {
        notes.push(format!(
            "{}: columns not identified, not used: {}",
            path.display(),
            unid.join(", ")
        ));
    }
    if i_p.iter().flatten().any(|(_, kin)| *kin) {
        notes.push(format!(
            "{}: the pressure includes the lab-frame kinetic term (use compute pressure ... \
             virial): under imposed flow it counts the streaming velocity",
            path.display()
        ));
    }
    let mut last: Option<(u64, u64, f64)> = None;
    let mut dups = 0usize;
    for (line, row) in &ts.rows {
        let step = step_of(row[i_step], path, *line)?;
        let time = i_time.map(|i| row[i]);
        if let Some((ps, pline, pt)) = last {
            if step < ps {
                return Err(DemError::Backwards {
                    path: path.to_path_buf(),
                    line: *line,
                    what: "timestep".into(),
                    value: step.to_string(),
                    previous: format!("{ps} (line {pline})"),
                });
            }
            if let Some(t) = time {
                if t < pt {
                    return Err(DemError::Backwards {
                        path: path.to_path_buf(),
                        line: *line,
                        what: "time".into(),
                        value: t.to_string(),
                        previous: format!("{pt} (line {pline})"),
                    });
                }
            }
            if step == ps {
                // LAMMPS fix print prints again at the next run's setup: keep the row written
                // during the run (the one consistent with that step's dumps and virial).
                dups += 1;
                continue;
            }
        }
        last = Some((step, *line, time.unwrap_or(f64::NEG_INFINITY)));
        let r = recs.entry(step).or_default();
        if let (Some(t), None) = (time, r.time) {
            r.time = Some(t);
        }
        if has_cell && !r.cell_precise {
            let g = |k: usize| i_cell[k].map(|i| row[i]).unwrap_or(0.0);
            r.cell = Some(Cell {
                lx: g(0),
                ly: g(1),
                lz: g(2),
                xy: g(3),
                xz: g(4),
                yz: g(5),
            });
            r.cell_precise = true;
        }
        if let (Some(i), None) = (i_vol, r.volume) {
            r.volume = Some(row[i]);
        }
        if let (Some(i), None) = (i_mass, r.mass) {
            r.mass = Some(row[i]);
        }
        if let (Some(i), None) = (i_n, r.natoms) {
            r.natoms = Some(step_of(row[i], path, *line)?);
        }
        if n_p == 6 && r.pressure.is_none() {
            let mut p = [0.0; 6];
            let mut kin = false;
            for k in 0..6 {
                let (i, kk) = i_p[k].unwrap();
                p[k] = row[i];
                kin |= kk;
            }
            r.pressure = Some((from_pressure_vector(p), kin));
        }
    }
    if dups > 0 {
        notes.push(format!(
            "{}: {dups} row(s) repeat the previous timestep (re-printed at a run's setup); the \
             first row is used",
            path.display()
        ));
    }
    Ok(())
}

/// Column indices of an atom dump, resolved once per file.
struct AtomCols {
    mass: Option<usize>,
    radius: Option<(usize, f64)>,
    pos: Option<[usize; 3]>,
    scaled: Option<[usize; 3]>,
    vel: Option<[usize; 3]>,
    stress: Option<([usize; 6], bool)>,
    id: Option<usize>,
}

fn atom_cols(path: &Path, frame: &Frame, cols: &Columns) -> Result<AtomCols> {
    let useful = cols
        .meanings
        .iter()
        .filter(|m| matches!(m, Some(x) if *x != Meaning::Ignored && *x != Meaning::Id && *x != Meaning::Type))
        .count();
    if useful == 0 {
        return Err(cols.unknown_error(path));
    }
    let radius = cols
        .find(Meaning::Radius)
        .map(|i| (i, 1.0))
        .or_else(|| cols.find(Meaning::Diameter).map(|i| (i, 0.5)));
    let mut stress = [usize::MAX; 6];
    let mut kin = false;
    for (k, m) in cols.meanings.iter().enumerate() {
        if let Some(Meaning::StressAtom { comp, kinetic }) = m {
            stress[*comp] = k;
            kin |= *kinetic;
        }
    }
    let n_s = stress.iter().filter(|&&i| i != usize::MAX).count();
    if n_s > 0 && n_s < 6 {
        return Err(DemError::MissingColumn {
            path: path.to_path_buf(),
            line: frame.header_line,
            column: "all six stress/atom components".into(),
            present: frame.columns.join(" "),
        });
    }
    // A vector quantity needs all three components: one or two of them is a malformed dump
    // (a dropped `vz` would silently leave out the kinetic stress).
    type Component = fn(usize) -> Meaning;
    let groups: [(&str, Component); 3] = [
        ("x y z", Meaning::Pos),
        ("xs ys zs", Meaning::ScaledPos),
        ("vx vy vz", Meaning::Vel),
    ];
    for (names, m) in groups {
        let n = (0..3).filter(|&k| cols.find(m(k)).is_some()).count();
        if n > 0 && n < 3 {
            return Err(DemError::MissingColumn {
                path: path.to_path_buf(),
                line: frame.header_line,
                column: format!("all three of {names} (or none)"),
                present: frame.columns.join(" "),
            });
        }
    }
    Ok(AtomCols {
        mass: cols.find(Meaning::Mass),
        radius,
        pos: cols.find3(Meaning::Pos),
        scaled: cols.find3(Meaning::ScaledPos),
        vel: cols.find3(Meaning::Vel),
        stress: (n_s == 6).then_some((stress, kin)),
        id: cols.find(Meaning::Id),
    })
}

/// Positions of a frame's atoms in lab coordinates.
fn atom_position(
    f: &Frame,
    i: usize,
    ac: &AtomCols,
    h: &Matrix3<f64>,
    lo: [f64; 3],
) -> Option<Vector3<f64>> {
    let r = f.row(i);
    if let Some([a, b, c]) = ac.pos {
        return Some(Vector3::new(r[a], r[b], r[c]));
    }
    let [a, b, c] = ac.scaled?;
    Some(Vector3::new(lo[0], lo[1], lo[2]) + h * Vector3::new(r[a], r[b], r[c]))
}

/// Atoms that cannot be: a position farther from the box than 1000 box lengths (unwrapped
/// coordinates drift by whole periods, never that far; 1e300 would turn every moment into NaN),
/// or an atom ID that appears twice in one frame. Each names the row's line and the field.
fn check_atoms(path: &Path, f: &Frame, ac: &AtomCols) -> Result<()> {
    let (cell, lo) = f.bounds.cell();
    let h = cell.h();
    let ext = (0..3)
        .map(|k| h.column(k).norm())
        .fold(0.0f64, f64::max)
        .max(1e-300);
    let center = Vector3::new(lo[0], lo[1], lo[2]) + h * Vector3::new(0.5, 0.5, 0.5);
    let mut seen =
        std::collections::HashMap::with_capacity(if ac.id.is_some() { f.n_rows() } else { 0 });
    for i in 0..f.n_rows() {
        let line = f.header_line + 1 + i as u64;
        if let Some(x) = atom_position(f, i, ac, &h, lo) {
            let d = x - center;
            if let Some(k) = (0..3).find(|&k| d[k].is_nan() || d[k].abs() > 1000.0 * ext) {
                return Err(DemError::Format {
                    path: path.to_path_buf(),
                    line,
                    msg: format!(
                        "step {}: atom position {} = {:e} m lies {:e} box lengths from the box",
                        f.step,
                        ["x", "y", "z"][k],
                        x[k],
                        d[k].abs() / ext
                    ),
                });
            }
        }
        if let Some(c) = ac.id {
            let id = f.row(i)[c];
            if let Some(first) = seen.insert(id.to_bits(), line) {
                return Err(DemError::Format {
                    path: path.to_path_buf(),
                    line,
                    msg: format!(
                        "step {}: atom id {id} appears twice in the frame (first at line {first})",
                        f.step
                    ),
                });
            }
        }
    }
    Ok(())
}

fn process_atoms(f: &Frame, ac: &AtomCols, rho_p_deck: Option<f64>, rec: &mut Record) {
    let (cell, lo) = f.bounds.cell();
    let h = cell.h();
    let n = f.n_rows();
    let mut mass = 0.0;
    let mut solid = 0.0;
    let mut sum_s = [0.0; 6];
    let center = Vector3::new(lo[0], lo[1], lo[2]) + h * Vector3::new(0.5, 0.5, 0.5);
    let mut km = KineticMoments::new(center);
    let have_m = ac.mass.is_some() || (ac.radius.is_some() && rho_p_deck.is_some());
    for i in 0..n {
        let r = f.row(i);
        let rad = ac.radius.map(|(k, s)| r[k] * s);
        if let Some(rad) = rad {
            solid += 4.0 / 3.0 * std::f64::consts::PI * rad.powi(3);
        }
        let m = match (ac.mass, rad, rho_p_deck) {
            (Some(k), _, _) => r[k],
            (None, Some(rad), Some(rho)) => rho * 4.0 / 3.0 * std::f64::consts::PI * rad.powi(3),
            _ => 0.0,
        };
        mass += m;
        if let Some((idx, _)) = ac.stress {
            for k in 0..6 {
                sum_s[k] += r[idx[k]];
            }
        }
        if let (true, Some(x), Some([a, b, c])) = (have_m, atom_position(f, i, ac, &h, lo), ac.vel)
        {
            km.add(m, &x, &Vector3::new(r[a], r[b], r[c]));
        }
    }
    if rec.cell.is_none() || !rec.cell_precise {
        rec.cell = Some(cell);
        rec.cell_precise = false;
    }
    rec.natoms.get_or_insert(n as u64);
    if have_m {
        rec.atom_mass = Some(mass);
        if ac.vel.is_some() && (ac.pos.is_some() || ac.scaled.is_some()) {
            rec.moments = Some(km);
        }
    }
    if ac.radius.is_some() {
        rec.solid_volume = Some(solid);
    }
    if let Some((_, kin)) = ac.stress {
        // Divided by the volume once the precise cell is known (see build_states).
        rec.stress_atom = Some((sum_s, kin));
    }
}

/// Column indices of a contact dump.
struct ContactCols {
    branch: Option<[usize; 3]>,
    pos: Option<([usize; 3], [usize; 3])>,
    ids: Option<(usize, usize)>,
    force: Option<[usize; 3]>,
    normal: Option<[usize; 3]>,
    tangential: Option<[usize; 3]>,
}

fn contact_cols(path: &Path, frame: &Frame, cols: &Columns) -> Result<ContactCols> {
    let cc = ContactCols {
        branch: cols.find3(Meaning::Branch),
        pos: cols
            .find3(Meaning::Pos1)
            .and_then(|a| cols.find3(Meaning::Pos2).map(|b| (a, b))),
        ids: cols
            .find(Meaning::ContactId(0))
            .and_then(|a| cols.find(Meaning::ContactId(1)).map(|b| (a, b))),
        force: cols.find3(Meaning::Force),
        normal: cols.find3(Meaning::ForceNormal),
        tangential: cols.find3(Meaning::ForceTangential),
    };
    let no_meaning = cols
        .meanings
        .iter()
        .all(|m| m.is_none() || *m == Some(Meaning::Ignored));
    if no_meaning {
        return Err(cols.unknown_error(path));
    }
    let missing = |c: &str| DemError::MissingColumn {
        path: path.to_path_buf(),
        line: frame.header_line,
        column: c.to_string(),
        present: frame.columns.join(" "),
    };
    if cc.force.is_none() && !(cc.normal.is_some() && cc.tangential.is_some()) {
        return Err(missing(if cc.normal.is_some() {
            "tangential contact force (only the normal part is present; Love-Weber needs the \
             total force)"
        } else {
            "contact force fx fy fz"
        }));
    }
    if cc.branch.is_none() && cc.pos.is_none() && cc.ids.is_none() {
        return Err(missing(
            "branch vector (dx dy dz), both positions (x1..z2) or both atom IDs (id1 id2)",
        ));
    }
    Ok(cc)
}

struct IdPositions {
    map: HashMap<u64, Vector3<f64>>,
    step: u64,
}

#[allow(clippy::too_many_arguments)]
fn process_contacts(
    path: &Path,
    f: &Frame,
    cc: &ContactCols,
    cell: &Cell,
    atoms: Option<&IdPositions>,
    rec: &mut Record,
    notes: &mut Vec<String>,
) -> Result<()> {
    let h = cell.h();
    let Some(h_inv) = h.try_inverse() else {
        return Err(DemError::Format {
            path: path.to_path_buf(),
            line: f.line,
            msg: format!("step {}: singular cell", f.step),
        });
    };
    let n = f.n_rows();
    // The contact frame's own box: positions farther from it than 1000 box lengths, or a
    // branch vector longer than the box, cannot belong to a contact (as for atoms: 1e300 would
    // leave the minimum image and every moment meaningless).
    let (fcell, flo) = f.bounds.cell();
    let fh = fcell.h();
    let ext = (0..3)
        .map(|k| fh.column(k).norm())
        .fold(0.0f64, f64::max)
        .max(1e-300);
    let center = Vector3::new(flo[0], flo[1], flo[2]) + fh * Vector3::new(0.5, 0.5, 0.5);
    let mut pairs: Vec<(Vector3<f64>, Vector3<f64>)> = Vec::with_capacity(n);
    let mut touching = 0usize;
    // The atoms this frame's contacts can name (None: no atom frame at this step).
    let ap = atoms.filter(|a| a.step == f.step);
    for i in 0..n {
        let r = f.row(i);
        let v3 = |c: [usize; 3]| Vector3::new(r[c[0]], r[c[1]], r[c[2]]);
        // Atom k of the contact (column k), checked: a positive integer id of an atom in the
        // atom frame at this step.
        let atom = |k: usize| -> Result<Option<Vector3<f64>>> {
            let v = r[k];
            let bad = |what: String| DemError::Format {
                path: path.to_path_buf(),
                line: f.header_line + 1 + i as u64,
                msg: format!("step {}: column {}: {what}", f.step, f.columns[k]),
            };
            if !(v >= 1.0 && v.fract() == 0.0 && v < 9.007_199_254_740_992e15) {
                return Err(bad(format!("atom id {v} is not a positive integer")));
            }
            let id = v as u64;
            match ap {
                None => Ok(None),
                Some(ap) => ap.map.get(&id).copied().map(Some).ok_or_else(|| {
                    bad(format!(
                        "contact names atom {id}, absent from the atom dump"
                    ))
                }),
            }
        };
        let force = match cc.force {
            Some(c) => v3(c),
            None => v3(cc.normal.unwrap()) + v3(cc.tangential.unwrap()),
        };
        if let (Some((a, b)), true) = (cc.ids, cc.branch.is_some() || cc.pos.is_some()) {
            atom(a)?;
            atom(b)?;
        }
        // Column `c[k]` of row i is impossible: an error naming the line and the column.
        let far = |c: [usize; 3], k: usize, what: String| DemError::Format {
            path: path.to_path_buf(),
            line: f.header_line + 1 + i as u64,
            msg: format!("step {}: column {}: {what}", f.step, f.columns[c[k]]),
        };
        let l = if let Some(c) = cc.branch {
            let l = v3(c);
            if let Some(k) = (0..3).find(|&k| l[k].is_nan() || l[k].abs() > ext) {
                return Err(far(
                    c,
                    k,
                    format!(
                        "branch vector component {:e} m is longer than the box ({ext:e} m)",
                        l[k]
                    ),
                ));
            }
            l
        } else if let Some((a, b)) = cc.pos {
            for c in [a, b] {
                let d = v3(c) - center;
                if let Some(k) = (0..3).find(|&k| d[k].is_nan() || d[k].abs() > 1000.0 * ext) {
                    return Err(far(
                        c,
                        k,
                        format!(
                            "contact position {:e} m lies {:e} box lengths from the box",
                            r[c[k]],
                            d[k].abs() / ext
                        ),
                    ));
                }
            }
            min_image(&(v3(a) - v3(b)), &h, &h_inv)
        } else {
            let (a, b) = cc.ids.unwrap();
            if ap.is_none() {
                let msg = format!(
                    "{}: contacts name atoms by ID; frames at steps without an atom dump frame \
                     are not used, e.g. step",
                    path.display()
                );
                if !notes.iter().any(|n| n.starts_with(&msg)) {
                    notes.push(format!("{msg} {}", f.step));
                }
                return Ok(());
            }
            let (xa, xb) = (atom(a)?, atom(b)?);
            min_image(
                &(xa.unwrap_or_default() - xb.unwrap_or_default()),
                &h,
                &h_inv,
            )
        };
        if force.norm_squared() > 0.0 {
            touching += 1;
        }
        pairs.push((l, force));
    }
    rec.lw = Some(love_weber_full(pairs, 1.0));
    rec.n_contacts = Some(touching);
    Ok(())
}

fn engine_of(src: &RunSources, deck: Option<&Deck>) -> Option<String> {
    if let Some(log) = &src.log {
        if let Ok(Some(lines)) = head_lines(log, 1) {
            if let Some(l) = lines.first() {
                return Some(l.trim().to_string());
            }
        }
    }
    deck.and_then(|d| d.engine).map(|e| match e {
        super::deck::Engine::Liggghts => "LIGGGHTS (from the deck's commands)".to_string(),
        super::deck::Engine::Lammps => "LAMMPS (from the deck's commands)".to_string(),
    })
}

/// The commands of a run: its engine log when the log echoes them (the record of what ran,
/// with `-var` overrides applied), else its input deck.
pub fn load_deck(src: &RunSources) -> Result<Option<Deck>> {
    if let Some(log) = &src.log {
        let d = Deck::read_log(log, src.deck.as_deref())?;
        if d.has_run_commands() {
            return Ok(Some(d));
        }
    }
    match &src.deck {
        Some(p) => Ok(Some(Deck::read(p)?)),
        None => Ok(None),
    }
}

fn read_run(
    src: RunSources,
    opts: &IngestOptions,
    pb: Option<(&indicatif::ProgressBar, u64)>,
) -> Result<RunData> {
    let deck = load_deck(&src)?;
    let mut notes: Vec<String> = Vec::new();
    for (p, why) in &src.ignored {
        notes.push(format!("{}: not used ({why})", p.display()));
    }
    if src.atoms.len() > 1 || src.contacts.len() > 1 {
        return Err(DemError::Run {
            run: src.name.clone(),
            msg: format!(
                "one atom dump and one contact dump per run are supported; found atoms: [{}], \
                 contacts: [{}] (put other outputs in their own run folder)",
                src.atoms
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
                src.contacts
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        });
    }
    let mut recs: BTreeMap<u64, Record> = BTreeMap::new();
    let mut series = Vec::new();
    for s in &src.series {
        series.push(timeseries::read(s)?);
    }
    // fix print (full precision, instantaneous) before fix ave/time.
    series.sort_by_key(|t| t.kind == timeseries::SeriesKind::AveTime);
    for ts in series {
        read_series_data(ts, deck.as_ref(), &opts.map, &mut recs, &mut notes)?;
    }
    let rho_p_deck = deck.as_ref().and_then(|d| {
        let first = *d.densities.first()?;
        d.densities
            .iter()
            .all(|v| (v - first).abs() <= 1e-12 * first)
            .then_some(first)
    });
    // Atoms and contacts are streamed together, joined by timestep.
    let mut atoms = match src.atoms.first() {
        Some(p) => Some(DumpReader::open(p)?),
        None => None,
    };
    let mut contacts = match src.contacts.first() {
        Some(p) => Some(DumpReader::open(p)?),
        None => None,
    };
    let mut af = Frame::default();
    let mut cf = Frame::default();
    let mut a_has = match atoms.as_mut() {
        Some(r) => r.next_frame(&mut af)?,
        None => false,
    };
    let mut acols: Option<AtomCols> = None;
    let mut ccols: Option<ContactCols> = None;
    let mut diameters: Vec<f64> = Vec::new();
    let mut dup_frames = 0usize;
    let mut atom_notes: Vec<String> = Vec::new();
    let mut last_atom_step: Option<u64> = None;
    let mut base_bytes = 0u64;
    // Contacts that name atoms by id need the atoms' positions (no branch or positions of
    // their own) or, with a branch, the ids to check against the atom dump.
    let need_ids = |cc: &Option<ContactCols>| {
        cc.as_ref().and_then(|c| {
            c.ids
                .is_some()
                .then_some(c.branch.is_none() && c.pos.is_none())
        })
    };
    let mut handle_atoms = |af: &Frame,
                            acols: &mut Option<AtomCols>,
                            recs: &mut BTreeMap<u64, Record>,
                            want_ids: Option<bool>,
                            diameters: &mut Vec<f64>|
     -> Result<Option<IdPositions>> {
        let path = src.atoms[0].as_path();
        if acols.is_none() {
            let cols = dump_columns(path, &af.columns, false, deck.as_ref(), &opts.map);
            let ac = atom_cols(path, af, &cols)?;
            let unid = cols.unidentified();
            if !unid.is_empty() {
                atom_notes.push(format!(
                    "{}: columns not identified, not used: {}",
                    path.display(),
                    unid.join(", ")
                ));
            }
            if let Some((k, s)) = ac.radius {
                let mut ds: Vec<f64> = (0..af.n_rows()).map(|i| 2.0 * s * af.row(i)[k]).collect();
                ds.sort_by(|a, b| a.total_cmp(b));
                ds.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * b.abs());
                if ds.len() <= 16 {
                    *diameters = ds;
                }
            }
            *acols = Some(ac);
        }
        let ac = acols.as_ref().unwrap();
        if last_atom_step == Some(af.step) {
            // Same rule as for time series: the first frame of a repeated step is kept.
            dup_frames += 1;
            return Ok(None);
        }
        last_atom_step = Some(af.step);
        check_atoms(path, af, ac)?;
        let rec = recs.entry(af.step).or_default();
        // Mass from radii needs a density: the deck's, else the one given on the command line.
        process_atoms(af, ac, rho_p_deck.or(opts.particle_density), rec);
        if let Some(positions) = want_ids {
            let Some(idc) = ac.id else {
                if !positions {
                    // Ids only to check: an atom dump without ids has nothing to check against.
                    return Ok(None);
                }
                return Err(DemError::MissingColumn {
                    path: path.to_path_buf(),
                    line: af.header_line,
                    column: "id (the contact dump names atoms by ID)".into(),
                    present: af.columns.join(" "),
                });
            };
            let (cell, lo) = af.bounds.cell();
            let h = cell.h();
            let mut map = HashMap::with_capacity(af.n_rows());
            for i in 0..af.n_rows() {
                let x = atom_position(af, i, ac, &h, lo);
                let Some(x) = x.or((!positions).then(Vector3::zeros)) else {
                    return Err(DemError::MissingColumn {
                        path: path.to_path_buf(),
                        line: af.header_line,
                        column: "x y z (the contact dump names atoms by ID)".into(),
                        present: af.columns.join(" "),
                    });
                };
                map.insert(af.row(i)[idc] as u64, x);
            }
            return Ok(Some(IdPositions { map, step: af.step }));
        }
        Ok(None)
    };
    let tick = |pb: Option<(&indicatif::ProgressBar, u64)>, bytes: u64| {
        if let Some((pb, offset)) = pb {
            pb.set_position(offset + bytes);
        }
    };
    if let Some(cr) = contacts.as_mut() {
        let cpath = src.contacts[0].clone();
        while cr.next_frame(&mut cf)? {
            if ccols.is_none() {
                let cols = dump_columns(&cpath, &cf.columns, true, deck.as_ref(), &opts.map);
                let cc = contact_cols(&cpath, &cf, &cols)?;
                let unid = cols.unidentified();
                if !unid.is_empty() {
                    notes.push(format!(
                        "{}: columns not identified, not used: {}",
                        cpath.display(),
                        unid.join(", ")
                    ));
                }
                ccols = Some(cc);
            }
            let want_ids = need_ids(&ccols);
            let mut ids: Option<IdPositions> = None;
            while a_has && af.step <= cf.step {
                let got = handle_atoms(
                    &af,
                    &mut acols,
                    &mut recs,
                    want_ids.filter(|_| af.step == cf.step),
                    &mut diameters,
                )?;
                if got.is_some() {
                    ids = got;
                }
                a_has = atoms.as_mut().unwrap().next_frame(&mut af)?;
            }
            let rec = recs.entry(cf.step).or_default();
            let cell = match rec.cell {
                Some(c) => c,
                None => cf.bounds.cell().0,
            };
            process_contacts(
                &cpath,
                &cf,
                ccols.as_ref().unwrap(),
                &cell,
                ids.as_ref(),
                rec,
                &mut notes,
            )?;
            tick(
                pb,
                base_bytes + cr.disk_bytes() + atoms.as_ref().map(|a| a.disk_bytes()).unwrap_or(0),
            );
        }
        base_bytes += cr.disk_bytes();
    }
    while a_has {
        handle_atoms(&af, &mut acols, &mut recs, None, &mut diameters)?;
        a_has = atoms.as_mut().unwrap().next_frame(&mut af)?;
        tick(
            pb,
            base_bytes + atoms.as_ref().map(|a| a.disk_bytes()).unwrap_or(0),
        );
    }
    notes.append(&mut atom_notes);
    if dup_frames > 0 {
        notes.push(format!(
            "{}: {dup_frames} frame(s) repeat the previous timestep (run boundary); the first \
             frame is used",
            src.atoms[0].display()
        ));
    }
    build_run(src, deck, recs, notes, rho_p_deck, diameters)
}

fn build_run(
    src: RunSources,
    deck: Option<Deck>,
    recs: BTreeMap<u64, Record>,
    mut notes: Vec<String>,
    rho_p_deck: Option<f64>,
    dump_diameters: Vec<f64>,
) -> Result<RunData> {
    let run = src.name.clone();
    let err = |msg: String| DemError::Run {
        run: run.clone(),
        msg,
    };
    let any_precise = recs.values().any(|r| r.cell_precise);
    let mut unmatched = 0usize;
    let mut states: Vec<(u64, Record)> = Vec::new();
    for (step, r) in recs {
        let ok = r.cell.is_some() && (!any_precise || r.cell_precise);
        if ok {
            states.push((step, r));
        } else if r.cell.is_some()
            || r.lw.is_some()
            || r.stress_atom.is_some()
            || r.pressure.is_some()
        {
            unmatched += 1;
        }
    }
    if unmatched > 0 {
        notes.push(format!(
            "{unmatched} timestep(s) appear only in dumps or in series without the cell; the \
             cell series does not record them, so they give no sample"
        ));
    }
    if states.is_empty() {
        return Err(err(
            "no state with a known cell: need a time series with lx ly lz (fix print of \
             the box) or a dump"
                .into(),
        ));
    }
    // Total mass: constant for a periodic cell; every source must agree.
    let mut mass: Option<(f64, String)> = None;
    for (step, r) in &states {
        for (m, what) in [(r.mass, "time series"), (r.atom_mass, "atom dump")] {
            if let Some(m) = m {
                match &mass {
                    None => mass = Some((m, format!("{what} at step {step}"))),
                    Some((m0, w0)) => {
                        // Time series print mass with 15 digits: 1e-9 allows for that.
                        if (m - m0).abs() > 1e-9 * m0.abs() {
                            return Err(err(format!(
                                "total grain mass changes: {m0} ({w0}) vs {m} ({what} at step \
                                 {step}); grains lost or inserted during the run"
                            )));
                        }
                    }
                }
            }
        }
        if let (Some(n), Some(_)) = (r.natoms, r.cell) {
            if let Some((_, r0)) = states.first() {
                if let Some(n0) = r0.natoms {
                    if n != n0 {
                        return Err(err(format!(
                            "number of atoms changes from {n0} to {n} at step {step}"
                        )));
                    }
                }
            }
        }
    }
    let Some((mass, _)) = mass else {
        return Err(err(
            "total grain mass unknown: need a 'mass(all)' column in a time series or an atom \
             dump with mass (or radius plus a density in the deck)"
                .into(),
        ));
    };
    let solid_volume = states.iter().find_map(|(_, r)| r.solid_volume);
    // Unknown here for a restart continuation without dumps: inherited from its parent.
    let rho_p = match (rho_p_deck, solid_volume) {
        (Some(r), _) => Some(r),
        (None, Some(v)) if v > 0.0 => Some(mass / v),
        _ => None,
    };
    let dt = deck.as_ref().and_then(|d| d.timestep);
    let mut steps = Vec::new();
    let mut times = Vec::new();
    let mut cells = Vec::new();
    let mut rs = Vec::new();
    for (step, r) in states {
        let t = match (r.time, dt) {
            (Some(t), _) => t,
            (None, Some(dt)) => step as f64 * dt,
            (None, None) => {
                return Err(err(format!(
                    "step {step}: no time column and no 'timestep' in the deck to compute it"
                )))
            }
        };
        if let Some(&tp) = times.last() {
            if t <= tp {
                return Err(err(format!(
                    "time does not increase at step {step} ({t} after {tp}): mixed sources?"
                )));
            }
        }
        steps.push(step);
        times.push(t);
        cells.push(r.cell.unwrap());
        rs.push(r);
    }
    let mut diameters = deck
        .as_ref()
        .map(|d| d.diameters.clone())
        .unwrap_or_default();
    if diameters.is_empty() {
        diameters = dump_diameters;
    }
    diameters.sort_by(|a, b| a.total_cmp(b));
    diameters.dedup();
    let mean_diameter =
        (!diameters.is_empty()).then(|| diameters.iter().sum::<f64>() / diameters.len() as f64);
    let engine = engine_of(&src, deck.as_ref());
    let report = RunReport {
        name: src.name.clone(),
        engine,
        particle_density: rho_p,
        diameters,
        contact: deck.as_ref().map(|d| d.contact.clone()).unwrap_or_default(),
        notes,
        sources: src,
        ..Default::default()
    };
    Ok(RunData {
        report,
        deck,
        steps,
        times,
        cells,
        recs: rs,
        mass,
        rho_p,
        solid_volume,
        mean_diameter,
    })
}

/// A reference state: its cell matrix, run and step.
type RefState = (Matrix3<f64>, String, u64);

/// Does `pattern` (LAMMPS restart name, `*` = timestep) match `name`?
fn restart_matches(pattern: &str, name: &str) -> bool {
    let p = base(pattern);
    let n = base(name);
    match p.split_once('*') {
        None => p == n,
        Some((a, b)) => {
            n.len() >= a.len() + b.len()
                && n.starts_with(a)
                && n.ends_with(b)
                && n[a.len()..n.len() - b.len()]
                    .chars()
                    .all(|c| c.is_ascii_digit())
        }
    }
}

/// Ingest runs: read and homogenise each, chain restarts, return samples and reports.
pub fn ingest(
    sources: Vec<RunSources>,
    opts: &IngestOptions,
) -> Result<(Vec<Sample>, Vec<RunReport>)> {
    let total: u64 = sources
        .iter()
        .flat_map(|s| s.atoms.iter().chain(s.contacts.iter()))
        .filter_map(|p| std::fs::metadata(p).ok().map(|m| m.len()))
        .sum();
    let pb = (opts.progress && total > (32 << 20)).then(|| {
        let pb = indicatif::ProgressBar::with_draw_target(
            Some(total),
            indicatif::ProgressDrawTarget::stderr(),
        );
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{msg} [{bar:40}] {bytes}/{total_bytes} ({bytes_per_sec}, eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        pb
    });
    // A mapping for a file that is not among the inputs would silently do nothing.
    for f in opts.map.files() {
        let found = sources.iter().any(|s| {
            s.series
                .iter()
                .chain(&s.atoms)
                .chain(&s.contacts)
                .any(|p| p.file_name().and_then(|n| n.to_str()) == Some(f))
        });
        if !found {
            return Err(DemError::Argument {
                arg: format!("--map {f}:..."),
                msg: "no time series or dump of that name among the inputs".into(),
            });
        }
    }
    for r in &opts.reference {
        if let Some(name) = &r.run {
            if !sources.iter().any(|s| &s.name == name) {
                return Err(DemError::Argument {
                    arg: format!("--reference {name}={}", r.step),
                    msg: format!(
                        "no run named '{name}' (runs: {})",
                        sources
                            .iter()
                            .map(|s| s.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                });
            }
        }
    }
    let mut runs: Vec<RunData> = Vec::new();
    let mut done = 0u64;
    for s in sources {
        let bytes: u64 = s
            .atoms
            .iter()
            .chain(s.contacts.iter())
            .filter_map(|p| std::fs::metadata(p).ok().map(|m| m.len()))
            .sum();
        if let Some(pb) = &pb {
            pb.set_message(s.name.clone());
        }
        // Progress positions are offsets into the whole job.
        let rd = read_run(s, opts, pb.as_ref().map(|p| (p, done)))?;
        done += bytes;
        runs.push(rd);
    }
    if let Some(pb) = &pb {
        pb.finish_and_clear();
    }
    // Restart chains: a run whose deck reads a restart another given run wrote.
    let n = runs.len();
    let mut parent: Vec<Option<usize>> = vec![None; n];
    for i in 0..n {
        let Some(rr) = runs[i].deck.as_ref().and_then(|d| d.read_restart.clone()) else {
            continue;
        };
        let first = runs[i].steps[0];
        let mut best: Option<usize> = None;
        for j in 0..n {
            if j == i {
                continue;
            }
            let writes = runs[j]
                .deck
                .as_ref()
                .map(|d| d.write_restarts.iter().any(|w| restart_matches(w, &rr)))
                .unwrap_or(false);
            // A writer may write several restarts during its run (one per stage), so it
            // only has to have started before this run's first step.
            if writes
                && runs[j].steps[0] <= first
                && best
                    .map(|b| runs[b].steps[0] < runs[j].steps[0])
                    .unwrap_or(true)
            {
                best = Some(j);
            }
        }
        match best {
            Some(j) => {
                parent[i] = Some(j);
                runs[i].report.continues = Some(runs[j].report.name.clone());
            }
            None => runs[i].report.notes.push(format!(
                "continues a run from '{rr}' that was not given: strain measured from this \
                 run's own reference"
            )),
        }
    }
    // Order: parents before children (chains are short; a simple fixed point).
    let mut order: Vec<usize> = Vec::new();
    let mut placed = vec![false; n];
    while order.len() < n {
        let before = order.len();
        for i in 0..n {
            if !placed[i] && parent[i].map(|p| placed[p]).unwrap_or(true) {
                placed[i] = true;
                order.push(i);
            }
        }
        if order.len() == before {
            return Err(DemError::Run {
                run: runs[0].report.name.clone(),
                msg: "restart chain loops back on itself".into(),
            });
        }
    }
    // A continuation inherits grain properties its own files do not give.
    for &i in &order {
        if let Some(p) = parent[i] {
            let (pm, rp, sv, md, dia) = (
                runs[p].mass,
                runs[p].rho_p,
                runs[p].solid_volume,
                runs[p].mean_diameter,
                runs[p].report.diameters.clone(),
            );
            let r = &mut runs[i];
            if r.rho_p.is_none() {
                r.rho_p = rp;
                r.report.particle_density = rp;
            }
            if r.solid_volume.is_none() && (r.mass - pm).abs() <= 1e-9 * r.mass {
                r.solid_volume = sv;
            }
            if r.mean_diameter.is_none() {
                r.mean_diameter = md;
                r.report.diameters = dia;
            }
        }
        let r = &mut runs[i];
        if r.rho_p.is_none() {
            r.rho_p = opts.particle_density;
            r.report.particle_density = opts.particle_density;
        }
        if r.mean_diameter.is_none() && !opts.grain_diameters.is_empty() {
            let d = &opts.grain_diameters;
            r.mean_diameter = Some(d.iter().sum::<f64>() / d.len() as f64);
            r.report.diameters = d.clone();
        }
        if r.rho_p.is_none() {
            let why = match &r.report.continues {
                Some(c) => format!("nor in the run it continues ('{c}')"),
                None => match r.deck.as_ref().and_then(|d| d.read_restart.clone()) {
                    Some(f) => format!(
                        "and the run that wrote its restart file '{f}' is not among the inputs"
                    ),
                    None => "in the run's files".into(),
                },
            };
            return Err(DemError::Run {
                run: r.report.name.clone(),
                msg: format!(
                    "particle density unknown: no 'density' in the deck and no radius/diameter \
                     column in an atom dump {why}; give it with --particle-density KG_M3 (and \
                     the grain sizes with --grain-diameters D1,D2,... in m)"
                ),
            });
        }
    }
    let root_of = |mut i: usize| {
        while let Some(p) = parent[i] {
            i = p;
        }
        i
    };
    // Reference cell per chain root.
    let mut chain_ref: HashMap<usize, (Matrix3<f64>, String, u64)> = HashMap::new();
    for &i in &order {
        let root = root_of(i);
        if chain_ref.contains_key(&root) {
            continue;
        }
        let chain: Vec<usize> = order
            .iter()
            .copied()
            .filter(|&k| root_of(k) == root)
            .collect();
        let names: Vec<&str> = chain
            .iter()
            .map(|&k| runs[k].report.name.as_str())
            .collect();
        let spec = opts
            .reference
            .iter()
            .find(|r| {
                r.run
                    .as_deref()
                    .map(|n| names.contains(&n))
                    .unwrap_or(false)
            })
            .or_else(|| opts.reference.iter().find(|r| r.run.is_none()));
        let found = match spec {
            None => Some((
                runs[root].cells[0].h(),
                runs[root].report.name.clone(),
                runs[root].steps[0],
            )),
            Some(spec) => chain.iter().find_map(|&k| {
                if let Some(rn) = &spec.run {
                    if &runs[k].report.name != rn && !names.contains(&rn.as_str()) {
                        return None;
                    }
                }
                runs[k]
                    .steps
                    .iter()
                    .position(|&s| s == spec.step)
                    .map(|p| (runs[k].cells[p].h(), runs[k].report.name.clone(), spec.step))
            }),
        };
        let Some(found) = found else {
            let spec = spec.unwrap();
            let avail: Vec<String> = chain
                .iter()
                .map(|&k| {
                    format!(
                        "{}: {}..{}",
                        runs[k].report.name,
                        runs[k].steps[0],
                        runs[k].steps.last().unwrap()
                    )
                })
                .collect();
            return Err(DemError::Argument {
                arg: format!("--reference {}", spec.step),
                msg: format!(
                    "no recorded state at that step (states: {})",
                    avail.join("; ")
                ),
            });
        };
        chain_ref.insert(root, found);
    }
    let mut samples = Vec::new();
    let mut done_refs: HashMap<usize, (Vec<u64>, Vec<RefState>)> = HashMap::new();
    // Steps and (shifted) times of the runs already processed, for restart continuations.
    let mut done_times: HashMap<usize, (Vec<u64>, Vec<f64>)> = HashMap::new();
    for &i in &order {
        let root = root_of(i);
        let (h_ref0, ref_run0, ref_step0) = chain_ref[&root].clone();
        // Per-state references: fixed, or the reset rule along the chain.
        let inherited = parent[i].and_then(|p| {
            let (st, refs) = done_refs.get(&p)?;
            let first = runs[i].steps[0];
            st.iter()
                .rposition(|&x| x <= first)
                .map(|k| refs[k].clone())
        });
        let refs: Vec<RefState> = match opts.reference_density {
            None => vec![(h_ref0, ref_run0.clone(), ref_step0); runs[i].steps.len()],
            Some(rho0) => {
                let mut cur = inherited;
                let rd = &runs[i];
                (0..rd.steps.len())
                    .map(|k| {
                        if rd.mass / rd.cells[k].volume() <= rho0 {
                            cur = Some((rd.cells[k].h(), rd.report.name.clone(), rd.steps[k]));
                        }
                        cur.clone().unwrap_or((h_ref0, ref_run0.clone(), ref_step0))
                    })
                    .collect()
            }
        };
        done_refs.insert(i, (runs[i].steps.clone(), refs.clone()));
        // Continuous time across a restart (LIGGGHTS restarts time at 0).
        let mut t_offset = 0.0;
        if let Some(p) = parent[i] {
            // The parent's last state at or before the restart (this run's first step).
            let at = done_times.get(&p).and_then(|(st, tt)| {
                let first = runs[i].steps[0];
                st.iter().rposition(|&x| x <= first).map(|k| (st[k], tt[k]))
            });
            if let Some((ps, pt)) = at {
                let t0 = runs[i].times[0];
                if t0 < pt {
                    let dt = runs[i]
                        .deck
                        .as_ref()
                        .and_then(|d| d.timestep)
                        .unwrap_or(0.0);
                    t_offset = pt + (runs[i].steps[0] - ps) as f64 * dt - t0;
                    let pname = runs[p].report.name.clone();
                    runs[i].report.notes.push(format!(
                        "time restarts after read_restart: shifted by {t_offset:e} s to \
                         continue '{pname}'"
                    ));
                }
            }
        }
        let rd = &mut runs[i];
        let rho_p = rd.rho_p.unwrap_or(f64::NAN);
        let hs: Vec<Matrix3<f64>> = rd.cells.iter().map(|c| c.h()).collect();
        let times: Vec<f64> = rd.times.iter().map(|t| t + t_offset).collect();
        done_times.insert(i, (rd.steps.clone(), times.clone()));
        if hs.len() < 2 {
            rd.report
                .notes
                .push("a single state: the rate of deformation is unknown and set to 0".into());
        }
        let mut lw_agree = Agreement::default();
        let mut sa_agree = Agreement::default();
        let mut run_samples = Vec::with_capacity(hs.len());
        let mut no_stress = 0usize;
        let mut max_skew = 0.0f64;
        let mut max_p_lw = 0.0f64;
        for k in 0..hs.len() {
            let h = &hs[k];
            let step = rd.steps[k];
            let bad = |what: &str| DemError::Run {
                run: rd.report.name.clone(),
                msg: format!("step {step}: {what}"),
            };
            let f = deformation_gradient(h, &refs[k].0).ok_or_else(|| bad("singular reference"))?;
            let e = almansi(&f).ok_or_else(|| bad("singular cell"))?;
            let l = match cell_rate(&times, &hs, k) {
                Some(hd) => velocity_gradient(&hd, h).ok_or_else(|| bad("singular cell"))?,
                None => Matrix3::zeros(),
            };
            let d = rate_of_deformation(&l);
            let vol = rd.cells[k].volume();
            let r = &rd.recs[k];
            if let Some(v) = r.volume {
                if (v - vol).abs() > 1e-9 * vol {
                    return Err(bad(&format!(
                        "cell volume from lx*ly*lz = {vol:e} disagrees with the engine's vol = \
                         {v:e}"
                    )));
                }
            }
            let rho_b = rd.mass / vol;
            let phi = match rd.solid_volume {
                Some(vs) => vs / vol,
                None => rho_b / rho_p,
            };
            let kinetic = r.moments.as_ref().map(|m| m.stress(&l, vol));
            // Samples carry the symmetric part; engines report the upper triangle of the
            // unsymmetrised sum, so comparisons use that.
            let lw_total =
                r.lw.map(|c| symmetrise(&c) / vol + kinetic.unwrap_or_else(Matrix3::zeros));
            if let Some(c) = r.lw {
                let skew = (c - c.transpose()) * (0.5 / vol);
                max_skew = max_skew.max(skew.abs().max());
                max_p_lw = max_p_lw.max(pressure(&(c / vol)).abs());
            }
            let sa = r
                .stress_atom
                .map(|(s, kin)| (from_stress_atom_sum(s, vol), kin));
            let engine = r.pressure.map(|(p, _)| p).or(sa.map(|(s, _)| s));
            if let (Some(p), Some(c)) = (r.pressure, r.lw) {
                // The virial-only engine tensor against the contact part.
                lw_agree.add(step, &p.0, &upper_as_symmetric(&(c / vol)));
            } else if let (Some((s, _)), Some(c)) = (sa, r.lw) {
                lw_agree.add(step, &s, &upper_as_symmetric(&(c / vol)));
            }
            if let (Some((p, _)), Some((s, _))) = (r.pressure, sa) {
                sa_agree.add(step, &p, &s);
            }
            let Some(s) = engine.or(lw_total) else {
                no_stress += 1;
                continue;
            };
            let mut extra = BTreeMap::new();
            if let (Some(nc), Some(na)) = (r.n_contacts, r.natoms) {
                if na > 0 {
                    extra.insert("Z".to_string(), 2.0 * nc as f64 / na as f64);
                }
            }
            if let Some(kin) = kinetic {
                extra.insert("P_kin".to_string(), pressure(&kin));
            }
            if let Some(lw) = lw_total {
                extra.insert("P_lw".to_string(), pressure(&lw));
            }
            let p = pressure(&s);
            if let Some(dp) = rd.mean_diameter {
                if p > 0.0 {
                    extra.insert("I".to_string(), shear_rate(&d) * dp * (rho_p / p).sqrt());
                }
            }
            run_samples.push(Sample {
                run: rd.report.name.clone(),
                step,
                time: times[k],
                rho_b,
                phi,
                e,
                d,
                s,
                extra,
            });
        }
        if no_stress > 0 {
            rd.report.notes.push(format!(
                "{no_stress} state(s) have a cell but no stress (no pressure column, \
                 stress/atom or contacts at that step): no sample"
            ));
        }
        if max_skew > 0.0 && max_p_lw > 0.0 {
            rd.report.notes.push(format!(
                "contact stress is slightly non-symmetric (tangential forces): largest \
                 |antisymmetric part| = {max_skew:.3e} Pa = {:.2e} of the largest contact \
                 pressure; samples carry the engine's upper-triangle shear components \
                 (sum l_x f_y / V) where it gives them, the symmetric part otherwise",
                max_skew / max_p_lw
            ));
        }
        if run_samples.is_empty() {
            return Err(DemError::Run {
                run: rd.report.name.clone(),
                msg: "no state has a stress: need compute pressure columns in a time series, \
                      stress/atom in an atom dump, or a contact dump"
                    .into(),
            });
        }
        let rep = &mut rd.report;
        rep.n_samples = run_samples.len();
        rep.rho_b = Range::of(run_samples.iter().map(|s| s.rho_b));
        rep.e_norm = Range::of(run_samples.iter().map(|s| frobenius(&s.e)));
        rep.d_norm = Range::of(run_samples.iter().map(|s| frobenius(&s.d)));
        rep.pressure = Range::of(run_samples.iter().map(|s| pressure(&s.s)));
        rep.lw_vs_engine = (lw_agree.n > 0).then_some(lw_agree);
        rep.stress_atom_vs_engine = (sa_agree.n > 0).then_some(sa_agree);
        rep.reference = Some((refs[refs.len() - 1].1.clone(), refs[refs.len() - 1].2));
        if let Some(rho0) = opts.reference_density {
            let distinct: std::collections::BTreeSet<(String, u64)> =
                refs.iter().map(|r| (r.1.clone(), r.2)).collect();
            rep.notes.push(format!(
                "strain measured from the last state with rho_b <= {rho0} kg/m^3 (reset rule): \
                 {} reference state(s) used, the last {}:{}",
                distinct.len(),
                refs[refs.len() - 1].1,
                refs[refs.len() - 1].2
            ));
        }
        samples.extend(run_samples);
    }
    let reports = runs.into_iter().map(|r| r.report).collect();
    Ok((samples, reports))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn restart_names_match_with_wildcard() {
        assert!(restart_matches("../a/tiny.restart", "tiny.restart"));
        assert!(restart_matches("r.*.rst", "r.12000.rst"));
        assert!(!restart_matches("r.*.rst", "r.x.rst"));
    }

    #[test]
    fn reference_spec_parses() {
        assert_eq!(
            ReferenceSpec::parse("iso=500").unwrap(),
            ReferenceSpec {
                run: Some("iso".into()),
                step: 500
            }
        );
        assert!(ReferenceSpec::parse("iso=x").is_err());
    }
}
