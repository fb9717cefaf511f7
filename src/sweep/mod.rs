//! Parameter sweeps (`grainsph sweep`) and the stability map (`grainsph stability`).
//!
//! A sweep runs the Cartesian product of `--vary KEY=V1,V2,...` lists over a scene, each
//! variant through the ordinary scene runner ([`crate::scene::run::run_scene`]) with the variant's
//! values as `--set` overrides, in `OUTDIR/<variant>/`. It then compares every variant with
//! the finest one ([`finest`]) and with experiment, writes `sweep.csv`, `sweep.md`,
//! `sweep.json`, a Pareto figure (error against cost) and the observed orders of
//! convergence ([`order`]). Layout and the measured figures: `docs/sweep.md`.

pub mod beverloo;
pub mod metrics;
pub mod order;
pub mod plots;
pub mod stability;

use crate::scene::run::{run_scene, Outcome, RunError, RunOptions};
use crate::scene::summary::SummaryFile;
use metrics::Metrics;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Errors of a sweep or a stability study (a failing variant is a row, not an error).
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A `--vary` argument is malformed.
    #[error("--vary {arg}: {msg}")]
    Vary {
        /// The argument.
        arg: String,
        /// What is wrong.
        msg: String,
    },
    /// File system failure.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        cause: std::io::Error,
    },
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
    /// The thread pool could not be built.
    #[error("thread pool: {0}")]
    Threads(String),
    /// Every variant failed: nothing was measured (the tables and `sweep.json` are written).
    #[error("every one of the {n} variants failed (see {}); the first: {first}", summary.display())]
    AllFailed {
        /// Number of variants.
        n: usize,
        /// `OUTDIR/sweep.json`.
        summary: PathBuf,
        /// The first variant's name and diagnosis.
        first: String,
    },
    /// `--only K` names no variant.
    #[error("--only {k}: the sweep has {n} variants, numbered 0 to {} (--list shows them)", n.saturating_sub(1))]
    Only {
        /// The index asked for.
        k: usize,
        /// Number of variants.
        n: usize,
    },
    /// The stability study's base scene could not be set up.
    #[error("stability base scene {path}: {msg}")]
    Stability {
        /// Scene file.
        path: PathBuf,
        /// What failed.
        msg: String,
    },
}

pub(crate) fn io(path: &Path) -> impl Fn(std::io::Error) -> SweepError + '_ {
    move |cause| SweepError::Io {
        path: path.to_path_buf(),
        cause,
    }
}

/// Options of `grainsph sweep`.
#[derive(Debug, Clone, Default)]
pub struct SweepOptions {
    /// Scene file.
    pub scene: PathBuf,
    /// Law file replacing the scene's `grains.law` (as `grainsph run --law`).
    pub law: Option<PathBuf>,
    /// Varied keys with their values, in the order given (the first key varies slowest).
    pub vary: Vec<(String, Vec<String>)>,
    /// Fixed overrides applied to every variant before the varied ones.
    pub set: Vec<String>,
    /// Output folder.
    pub out: PathBuf,
    /// Variants run at once; the threads are split evenly between them (results do not
    /// depend on it: the solver is bit-for-bit independent of the thread count).
    pub jobs: usize,
    /// No progress bar.
    pub quiet: bool,
    /// Let each variant draw its own figures (snapshots, discharge, ...).
    pub variant_figures: bool,
    /// Reuse a variant's existing `summary.json` when its overrides match (re-tabulate
    /// without re-running; a variant that stopped unstable is reused as its failed row).
    pub reuse: bool,
    /// Run only the variant of this index (0-based, as [`commands`] lists them) into its
    /// folder, without tables: one task of a cluster job array; `reuse` then assembles.
    pub only: Option<usize>,
}

/// Each variant's index, name and the exact `grainsph run` command that runs it into its
/// folder (what [`sweep`] runs, so a job array of these commands followed by a sweep with
/// `reuse` gives the same table).
pub fn commands(opts: &SweepOptions) -> Vec<(usize, String, String)> {
    let q = |p: &Path| shell_words::quote(&p.display().to_string()).into_owned();
    variants(&opts.vary, &opts.set)
        .into_iter()
        .enumerate()
        .map(|(i, v)| {
            let mut c = format!("grainsph run {}", q(&opts.scene));
            if let Some(l) = &opts.law {
                c.push_str(&format!(" --law {}", q(l)));
            }
            for o in &v.overrides {
                c.push_str(&format!(" --set {}", shell_words::quote(o)));
            }
            c.push_str(&format!(" -o {} --quiet", q(&opts.out.join(&v.name))));
            if !opts.variant_figures {
                c.push_str(" --no-figures");
            }
            (i, v.name, c)
        })
        .collect()
}

/// Parse `KEY=V1,V2,...`: values split at commas outside brackets and quotes. The value
/// `none` (or `default`) leaves the key as the scene has it.
pub fn parse_vary(arg: &str) -> Result<(String, Vec<String>), SweepError> {
    let bad = |msg: &str| SweepError::Vary {
        arg: arg.to_string(),
        msg: msg.to_string(),
    };
    let (k, v) = arg
        .split_once('=')
        .ok_or_else(|| bad("expected KEY=V1,V2,..."))?;
    let k = k.trim();
    if k.is_empty() {
        return Err(bad("empty key"));
    }
    let mut vals = vec![];
    let (mut depth, mut quote, mut cur) = (0i32, None::<char>, String::new());
    for c in v.chars() {
        match (c, quote) {
            ('"' | '\'', None) => {
                quote = Some(c);
                cur.push(c);
            }
            (c2, Some(q)) if c2 == q => {
                quote = None;
                cur.push(c);
            }
            ('[' | '{', None) => {
                depth += 1;
                cur.push(c);
            }
            (']' | '}', None) => {
                depth -= 1;
                cur.push(c);
            }
            (',', None) if depth == 0 => vals.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    vals.push(cur);
    let vals: Vec<String> = vals.into_iter().map(|s| s.trim().to_string()).collect();
    if vals.iter().any(|s| s.is_empty()) {
        return Err(bad("empty value in the list"));
    }
    Ok((k.to_string(), vals))
}

/// One point of the product.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Variant {
    /// Folder name: `<last key segment>-<value>` joined by `_`, file-name safe.
    pub name: String,
    /// (key, value) of each varied key.
    pub values: Vec<(String, String)>,
    /// The overrides passed to the runner (fixed `set` first, then the varied values).
    pub overrides: Vec<String>,
}

/// Is this the "leave as in the scene" value?
pub fn is_unset(v: &str) -> bool {
    matches!(v, "none" | "default")
}

fn safe(s: &str) -> String {
    s.chars()
        .filter(|c| !c.is_whitespace() && *c != '"' && *c != '\'')
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' || c == '+' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The Cartesian product of the varied lists (first key slowest).
pub fn variants(vary: &[(String, Vec<String>)], set: &[String]) -> Vec<Variant> {
    let mut out: Vec<Vec<(String, String)>> = vec![vec![]];
    for (k, vals) in vary {
        out = out
            .into_iter()
            .flat_map(|pre| {
                vals.iter().map(move |v| {
                    let mut p = pre.clone();
                    p.push((k.clone(), v.clone()));
                    p
                })
            })
            .collect();
    }
    out.into_iter()
        .map(|values| {
            let name = if values.is_empty() {
                "base".to_string()
            } else {
                values
                    .iter()
                    .map(|(k, v)| {
                        format!("{}-{}", safe(k.rsplit('.').next().unwrap_or(k)), safe(v))
                    })
                    .collect::<Vec<_>>()
                    .join("_")
            };
            let mut overrides = set.to_vec();
            for (k, v) in &values {
                if !is_unset(v) {
                    overrides.push(format!("{k}={v}"));
                }
            }
            Variant {
                name,
                values,
                overrides,
            }
        })
        .collect()
}

/// The outcome of one variant.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Row {
    /// The variant.
    pub variant: Variant,
    /// `ok`, `unstable` (watchdog) or `error`.
    pub status: String,
    /// Diagnosis or error message (empty when ok).
    pub diagnosis: String,
    /// Failure checkpoint written by the runner (unstable variants).
    pub failure_checkpoint: Option<String>,
    /// Measured figures (None for a failed variant).
    pub metrics: Option<Metrics>,
    /// Comparison with the finest variant and with experiment.
    pub errors: metrics::Errors,
    /// Is this the reference (finest) variant?
    pub finest: bool,
}

fn run_variant(opts: &SweepOptions, v: &Variant, threads: usize) -> Row {
    let dir = opts.out.join(&v.name);
    let mut row = Row {
        variant: v.clone(),
        status: "ok".into(),
        diagnosis: String::new(),
        failure_checkpoint: None,
        metrics: None,
        errors: Default::default(),
        finest: false,
    };
    let mut overrides = v.overrides.clone();
    if let Some(l) = &opts.law {
        // As `grainsph run --law`: an absolute grains.law override (recorded by the runner).
        let abs = std::path::absolute(l).unwrap_or_else(|_| l.clone());
        overrides.push(format!(
            "grains.law={}",
            toml::Value::String(abs.display().to_string())
        ));
    }
    if opts.reuse {
        // A summary this runner cannot read (another version's, or none) is run again.
        match SummaryFile::read(&dir) {
            Ok(SummaryFile::Finished(s)) if s.provenance.overrides == overrides => {
                row.metrics = Some(Metrics::from_summary(&s, &dir));
                return row;
            }
            Ok(SummaryFile::Failed(s)) if s.provenance.overrides == overrides => {
                // The solver is deterministic: a re-run would stop at the same step.
                let f = &s.failure;
                row.status = "unstable".into();
                row.diagnosis = format!("{:?}: {}", f.diagnosis.quantity, f.message);
                row.failure_checkpoint = Some(f.checkpoint.clone());
                return row;
            }
            _ => {}
        }
    }
    let ro = RunOptions {
        scene: Some(opts.scene.clone()),
        law: None,
        out: dir.clone(),
        overrides,
        // A variant beyond the limits is a failed row with the estimate in its diagnosis.
        yes: false,
        checkpoint_wall_s: None,
        quiet: true,
        resume: false,
        stop_at: None,
        no_figures: !opts.variant_figures,
        progress_every: 0.0,
        interrupt: None,
    };
    let res = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| e.to_string())
        .map(|pool| pool.install(|| run_scene(&ro)));
    match res {
        Ok(Ok(Outcome::Finished(summary))) => {
            row.metrics = Some(Metrics::from_summary(&summary, &dir))
        }
        Ok(Ok(Outcome::Stopped { time_s, .. })) => {
            row.status = "error".into();
            row.diagnosis = format!("stopped at t = {time_s} s");
        }
        Ok(Err(RunError::Unstable {
            diagnosis,
            checkpoint,
        })) => {
            row.status = "unstable".into();
            row.diagnosis = format!("{:?}: {diagnosis}", diagnosis.quantity);
            row.failure_checkpoint = Some(checkpoint.display().to_string());
        }
        Ok(Err(e)) => {
            row.status = "error".into();
            row.diagnosis = e.to_string();
        }
        Err(e) => {
            row.status = "error".into();
            row.diagnosis = format!("thread pool: {e}");
        }
    }
    row
}

/// The integrator's order of accuracy (for choosing the finest variant).
fn integrator_order(v: &Variant) -> u32 {
    match v
        .values
        .iter()
        .find(|(k, _)| k == "solver.integrator")
        .map(|(_, v)| v.trim_matches('"'))
    {
        Some("rk4") => 4,
        Some("euler") => 1,
        // The scene default is leapfrog.
        _ => 2,
    }
}

/// Index of the reference ("finest") variant among the successful rows: the smallest h0
/// (as resolved by the runner, so `resolution.ip_count` counts too), then the smallest mean
/// time step (simulated time / steps, which covers both `solver.courant` and
/// `solver.dt_fixed`; steps within 2 % count as equal, since two integrators at the same
/// Courant number take nearly but not exactly the same steps), then the highest-order
/// integrator (RK4 > leapfrog > Euler).
pub fn finest(rows: &[Row]) -> Option<usize> {
    let ok: Vec<(usize, &Metrics)> = rows
        .iter()
        .enumerate()
        .filter_map(|(i, r)| r.metrics.as_ref().map(|m| (i, m)))
        .collect();
    let h_min = ok.iter().map(|(_, m)| m.h0_m).fold(f64::INFINITY, f64::min);
    let at_h: Vec<&(usize, &Metrics)> = ok
        .iter()
        .filter(|(_, m)| m.h0_m <= h_min * (1.0 + 1e-9))
        .collect();
    let dt_min = at_h
        .iter()
        .map(|(_, m)| m.mean_dt_s)
        .fold(f64::INFINITY, f64::min);
    at_h.iter()
        .filter(|(_, m)| m.mean_dt_s <= dt_min * 1.02)
        .max_by(|a, b| {
            integrator_order(&rows[a.0].variant)
                .cmp(&integrator_order(&rows[b.0].variant))
                // Equal order: the smaller step wins.
                .then(b.1.mean_dt_s.total_cmp(&a.1.mean_dt_s))
        })
        .map(|(i, _)| *i)
}

/// Run a sweep: every variant, then the tables, figures and orders. Returns the sweep JSON
/// (also written to `OUT/sweep.json`).
pub fn sweep(opts: &SweepOptions) -> Result<Value, SweepError> {
    std::fs::create_dir_all(&opts.out).map_err(io(&opts.out))?;
    let vs = variants(&opts.vary, &opts.set);
    if let Some(k) = opts.only {
        let v = vs.get(k).ok_or(SweepError::Only { k, n: vs.len() })?;
        let row = run_variant(opts, v, rayon::current_num_threads().max(1));
        let dir = opts.out.join(&v.name).display().to_string();
        return Ok(json!({"only": k, "row": row, "dir": dir}));
    }
    let jobs = opts.jobs.clamp(1, vs.len().max(1));
    let threads_total = rayon::current_num_threads().max(1);
    let threads = (threads_total / jobs).max(1);
    let bar = if opts.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(vs.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} variants | {elapsed} | left {eta} | {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b.enable_steady_tick(std::time::Duration::from_millis(500));
        b
    };
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Row>>> = Mutex::new(vec![None; vs.len()]);
    let t0 = std::time::Instant::now();
    std::thread::scope(|sc| {
        for _ in 0..jobs {
            sc.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= vs.len() {
                    break;
                }
                bar.set_message(format!("running {}", vs[i].name));
                let row = run_variant(opts, &vs[i], threads);
                bar.set_message(format!("{} {}", vs[i].name, row.status));
                bar.inc(1);
                if let Ok(mut r) = results.lock() {
                    r[i] = Some(row);
                }
            });
        }
    });
    bar.finish_and_clear();
    let mut rows: Vec<Row> = results
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .flatten()
        .collect();
    let fi = finest(&rows);
    if let Some(f) = fi {
        rows[f].finest = true;
        let reference = rows[f].metrics.clone();
        for r in rows.iter_mut() {
            r.errors = metrics::Errors::compute(r.metrics.as_ref(), reference.as_ref());
        }
    } else {
        for r in rows.iter_mut() {
            r.errors = metrics::Errors::compute(r.metrics.as_ref(), None);
        }
    }
    let orders = metrics::orders(&rows, &opts.vary);
    let keys: Vec<String> = opts.vary.iter().map(|(k, _)| k.clone()).collect();
    let csv = opts.out.join("sweep.csv");
    crate::output::atomic::write_file(&csv, metrics::csv_table(&rows, &keys)).map_err(io(&csv))?;
    let md = opts.out.join("sweep.md");
    let mut md_text = metrics::md_table(&rows, &keys);
    md_text.push_str(&metrics::md_orders(&orders));
    let bev = beverloo::analyse(opts, &rows);
    if let Some(b) = &bev {
        md_text.push_str(&beverloo::md(b));
    }
    crate::output::atomic::write_file(&md, &md_text).map_err(io(&md))?;
    let mut figures = vec![];
    if let Some(b) = &bev {
        let f = opts.out.join("beverloo.png");
        if beverloo::figure(&f, b)? {
            figures.push(f.display().to_string());
        }
    }
    let pareto = opts.out.join("pareto.png");
    if plots::pareto(&pareto, &rows)? {
        figures.push(pareto.display().to_string());
    }
    let conv = opts.out.join("convergence.png");
    if plots::convergence(&conv, &rows, &keys)? {
        figures.push(conv.display().to_string());
    }
    let summary = json!({
        "scene": opts.scene.display().to_string(),
        "law": opts.law.as_ref().map(|l| l.display().to_string()),
        "vary": opts.vary,
        "set": opts.set,
        "jobs": jobs,
        "threads_per_variant": threads,
        "wall_time_s": t0.elapsed().as_secs_f64(),
        "finest": fi.map(|f| rows[f].variant.name.clone()),
        "finest_rule": "smallest h0, then smallest mean dt (within 2 %), then highest-order integrator",
        "rows": rows,
        "orders": orders,
        "beverloo": bev,
        "tables": {"csv": csv.display().to_string(), "md": md.display().to_string()},
        "figures": figures,
        "code_version": crate::code_version(),
    });
    let js = opts.out.join("sweep.json");
    let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
    crate::output::atomic::write_file(&js, text).map_err(io(&js))?;
    if !rows.is_empty() && rows.iter().all(|r| r.status != "ok") {
        return Err(SweepError::AllFailed {
            n: rows.len(),
            summary: js,
            first: format!("{}: {}", rows[0].variant.name, rows[0].diagnosis),
        });
    }
    Ok(summary)
}

/// A short report of a sweep (what `grainsph sweep` prints): the markdown table.
pub fn report(s: &Value) -> String {
    if let Some(k) = s.get("only") {
        let r = &s["row"];
        return format!(
            "variant {k} ({}): {}{}\nsummary in {}",
            r["variant"]["name"].as_str().unwrap_or(""),
            r["status"].as_str().unwrap_or(""),
            match r["diagnosis"].as_str() {
                Some(d) if !d.is_empty() => format!(" ({d})"),
                _ => String::new(),
            },
            s["dir"].as_str().unwrap_or("")
        );
    }
    let md = s["tables"]["md"].as_str().unwrap_or("");
    let mut r = std::fs::read_to_string(md).unwrap_or_default();
    r.push_str(&format!(
        "\nfinest: {}\nsweep.json, sweep.csv, sweep.md and figures in {}\n",
        s["finest"]
            .as_str()
            .unwrap_or("none (every variant failed)"),
        Path::new(md)
            .parent()
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    ));
    r
}
