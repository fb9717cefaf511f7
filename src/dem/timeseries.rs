//! `fix print` and `fix ave/time` (scalar mode) time series: header lines (starting with `#`,
//! or a `fix print` title that does not), then whitespace-separated numeric rows.
//!
//! The reader keeps one row of numbers per recorded state (a few floats each); what each
//! column means is decided by [`super::meaning`].

use super::text::{head_lines, parse_f64, LineReader};
use super::{DemError, Result};
use std::path::{Path, PathBuf};

/// Which fix wrote the file, as far as its header tells.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeriesKind {
    /// `fix ave/time` (header "# Time-averaged data for fix ID").
    AveTime,
    /// `fix print` or anything else with a one-line title.
    Print,
}

/// A time series file in memory.
#[derive(Debug, Clone)]
pub struct TimeSeries {
    /// File.
    pub path: PathBuf,
    /// Kind.
    pub kind: SeriesKind,
    /// Fix ID named in a `fix ave/time` header.
    pub fix_id: Option<String>,
    /// Column names from the last header line, when their number matches the rows.
    pub names: Option<Vec<String>>,
    /// Raw header lines.
    pub header: Vec<String>,
    /// 1-based line of the last header line (0 when none).
    pub header_line: u64,
    /// Number of columns.
    pub ncols: usize,
    /// Rows with their 1-based line numbers.
    pub rows: Vec<(u64, Vec<f64>)>,
}

fn is_numeric_row(line: &str) -> bool {
    let mut any = false;
    for t in line.split_ascii_whitespace() {
        any = true;
        let l = t.to_ascii_lowercase();
        if t.parse::<f64>().is_err() && !l.contains("nan") && !l.contains("inf") {
            return false;
        }
    }
    any
}

/// Does the file look like a time series (header then numeric rows)?
pub fn sniff(path: &Path) -> Result<bool> {
    let Some(lines) = head_lines(path, 12)? else {
        return Ok(false);
    };
    let mut seen_header = false;
    for l in &lines {
        let t = l.trim();
        if t.is_empty() {
            continue;
        }
        if t.starts_with('#') {
            seen_header = true;
            continue;
        }
        if is_numeric_row(t) {
            return Ok(seen_header || lines.len() > 1);
        }
        if seen_header {
            return Ok(false);
        }
        // A fix print title without '#': one non-numeric line, then rows.
        seen_header = true;
    }
    Ok(false)
}

/// Read a whole time series file, checking every value.
pub fn read(path: &Path) -> Result<TimeSeries> {
    let mut lr = LineReader::open(path)?;
    let mut buf = String::new();
    let mut header: Vec<String> = Vec::new();
    let mut header_line = 0;
    let mut rows: Vec<(u64, Vec<f64>)> = Vec::new();
    let mut ncols = 0usize;
    let mut names: Option<Vec<String>> = None;
    let mut cols_for_err: Vec<String> = Vec::new();
    while lr.next_line(&mut buf)? {
        let t = buf.trim();
        if t.is_empty() {
            continue;
        }
        let line = lr.line();
        if rows.is_empty() && (t.starts_with('#') || !is_numeric_row(t)) {
            header.push(t.to_string());
            header_line = line;
            continue;
        }
        if t.starts_with('#') {
            // fix ave/time in vector mode interleaves "# step nrows" blocks; fix print with a
            // title repeated after a restart-append: both are errors rather than guesses.
            return Err(DemError::Format {
                path: path.to_path_buf(),
                line,
                msg: "comment line inside the data (fix ave/time vector mode or concatenated \
                      files are not supported)"
                    .into(),
            });
        }
        if rows.is_empty() {
            ncols = t.split_ascii_whitespace().count();
            let hdr_names: Vec<String> = header
                .last()
                .map(|h| {
                    h.trim_start_matches('#')
                        .split_ascii_whitespace()
                        .map(|s| s.to_string())
                        .collect()
                })
                .unwrap_or_default();
            if hdr_names.len() == ncols {
                names = Some(hdr_names.clone());
                cols_for_err = hdr_names;
            } else {
                cols_for_err = (1..=ncols).map(|k| format!("column {k}")).collect();
            }
            if header.iter().any(|h| h.contains("Number-of-rows")) {
                return Err(DemError::Format {
                    path: path.to_path_buf(),
                    line,
                    msg: "fix ave/time in vector mode is not supported (use scalar mode)".into(),
                });
            }
        }
        let mut vals = Vec::with_capacity(ncols);
        for (k, tok) in t.split_ascii_whitespace().enumerate() {
            if k >= ncols {
                return Err(DemError::Format {
                    path: path.to_path_buf(),
                    line,
                    msg: format!("row has more than {ncols} fields"),
                });
            }
            vals.push(parse_f64(tok, path, line, &cols_for_err[k])?);
        }
        if vals.len() < ncols {
            return Err(DemError::Truncated {
                path: path.to_path_buf(),
                line,
                what: format!("row: {} of {ncols} fields", vals.len()),
            });
        }
        rows.push((line, vals));
    }
    let kind = if header
        .first()
        .map(|h| h.contains("Time-averaged data for fix"))
        .unwrap_or(false)
    {
        SeriesKind::AveTime
    } else {
        SeriesKind::Print
    };
    let fix_id = if kind == SeriesKind::AveTime {
        header[0]
            .split_ascii_whitespace()
            .last()
            .map(|s| s.to_string())
    } else {
        None
    };
    Ok(TimeSeries {
        path: path.to_path_buf(),
        kind,
        fix_id,
        names,
        header,
        header_line,
        ncols,
        rows,
    })
}
