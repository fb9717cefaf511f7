//! Streaming reader for LAMMPS/LIGGGHTS `dump custom` (atoms) and `dump local` (contacts)
//! files: multi-frame, orthogonal or tilted cells, columns named by the header, plain or gzip.
//!
//! A frame is `ITEM: TIMESTEP`, `ITEM: NUMBER OF ATOMS|ENTRIES`, `ITEM: BOX BOUNDS ...`,
//! `ITEM: ATOMS|ENTRIES <names>` and its rows. [`DumpReader::next_frame`] reuses one
//! [`Frame`] buffer, so memory is bounded by the largest frame.

use super::kinematics::Cell;
use super::text::{parse_f64, parse_step, LineReader};
use super::{DemError, Result};
use std::path::{Path, PathBuf};

/// Which kind of dump a file is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DumpKind {
    /// `dump custom`: one row per atom (`ITEM: ATOMS`).
    Atoms,
    /// `dump local`: one row per entry, e.g. contact (`ITEM: ENTRIES`).
    Local,
}

impl DumpKind {
    fn rows_word(self) -> &'static str {
        match self {
            DumpKind::Atoms => "atoms",
            DumpKind::Local => "entries",
        }
    }
}

/// The `BOX BOUNDS` block as written: bounding box plus tilts (zero for orthogonal cells).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BoxBounds {
    /// `xlo_bound ylo_bound zlo_bound` (equal to xlo.. for orthogonal cells).
    pub lo_bound: [f64; 3],
    /// `xhi_bound yhi_bound zhi_bound`.
    pub hi_bound: [f64; 3],
    /// `xy xz yz` tilt factors, when the header had them.
    pub tilt: Option<[f64; 3]>,
}

impl BoxBounds {
    /// The periodic cell (edge lengths and tilts) and its lower corner: LAMMPS writes the
    /// bounding box of a tilted cell, so the tilts are removed from the bounds first.
    pub fn cell(&self) -> (Cell, [f64; 3]) {
        let [xy, xz, yz] = self.tilt.unwrap_or([0.0; 3]);
        let xlo = self.lo_bound[0] - 0f64.min(xy).min(xz).min(xy + xz);
        let xhi = self.hi_bound[0] - 0f64.max(xy).max(xz).max(xy + xz);
        let ylo = self.lo_bound[1] - 0f64.min(yz);
        let yhi = self.hi_bound[1] - 0f64.max(yz);
        let (zlo, zhi) = (self.lo_bound[2], self.hi_bound[2]);
        (
            Cell {
                lx: xhi - xlo,
                ly: yhi - ylo,
                lz: zhi - zlo,
                xy,
                xz,
                yz,
            },
            [xlo, ylo, zlo],
        )
    }
}

/// One frame of a dump file.
#[derive(Debug, Clone, Default)]
pub struct Frame {
    /// Timestep.
    pub step: u64,
    /// Box as written in the frame header (6 significant digits in LIGGGHTS).
    pub bounds: BoxBounds,
    /// Column names from the `ITEM: ATOMS`/`ENTRIES` line.
    pub columns: Vec<String>,
    /// Row-major values, `n_rows() * columns.len()`.
    pub data: Vec<f64>,
    /// 1-based line of the frame's `ITEM: TIMESTEP`.
    pub line: u64,
    /// 1-based line of the column header.
    pub header_line: u64,
}

impl Frame {
    /// Number of rows (atoms or entries).
    pub fn n_rows(&self) -> usize {
        if self.columns.is_empty() {
            0
        } else {
            self.data.len() / self.columns.len()
        }
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        let n = self.columns.len();
        &self.data[i * n..(i + 1) * n]
    }

    /// Index of a column by exact name.
    pub fn col(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }
}

/// Streaming reader of one dump file.
pub struct DumpReader {
    lines: LineReader,
    kind: Option<DumpKind>,
    last_step: Option<u64>,
    first_count: Option<u64>,
    columns: Option<Vec<String>>,
    buf: String,
    pending: Option<String>,
    frames: u64,
}

impl DumpReader {
    /// Open a dump (plain or gzip).
    pub fn open(path: &Path) -> Result<Self> {
        Ok(DumpReader {
            lines: LineReader::open(path)?,
            kind: None,
            last_step: None,
            first_count: None,
            columns: None,
            buf: String::new(),
            pending: None,
            frames: 0,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        self.lines.path()
    }

    /// Kind of dump, known after the first frame.
    pub fn kind(&self) -> Option<DumpKind> {
        self.kind
    }

    /// Frames read so far.
    pub fn frames_read(&self) -> u64 {
        self.frames
    }

    /// Disk bytes read so far (compressed for gzip).
    pub fn disk_bytes(&self) -> u64 {
        self.lines.disk_bytes()
    }

    /// Uncompressed bytes read so far.
    pub fn text_bytes(&self) -> u64 {
        self.lines.text_bytes()
    }

    /// Shared disk byte counter, for progress bars.
    pub fn disk_counter(&self) -> std::sync::Arc<std::sync::atomic::AtomicU64> {
        self.lines.disk_counter()
    }

    fn path_buf(&self) -> PathBuf {
        self.lines.path().to_path_buf()
    }

    fn truncated(&self, what: &str) -> DemError {
        DemError::Truncated {
            path: self.path_buf(),
            line: self.lines.line() + 1,
            what: what.to_string(),
        }
    }

    fn format(&self, msg: String) -> DemError {
        DemError::Format {
            path: self.path_buf(),
            line: self.lines.line(),
            msg,
        }
    }

    /// Next non-empty line into self.buf, honouring a pushed-back line. False at EOF.
    fn advance(&mut self) -> Result<bool> {
        if let Some(p) = self.pending.take() {
            self.buf = p;
            return Ok(true);
        }
        loop {
            if !self.lines.next_line(&mut self.buf)? {
                return Ok(false);
            }
            if !self.buf.trim().is_empty() {
                return Ok(true);
            }
        }
    }

    fn expect_item(&mut self, item: &str, what: &str) -> Result<()> {
        if !self.advance()? {
            return Err(self.truncated(what));
        }
        if !self.buf.trim_start().starts_with(item) {
            return Err(self.format(format!("expected '{item}', found '{}'", self.buf.trim())));
        }
        Ok(())
    }

    /// Read the next frame into `frame`. Returns false at a clean end of file.
    pub fn next_frame(&mut self, frame: &mut Frame) -> Result<bool> {
        if !self.advance()? {
            return Ok(false);
        }
        if self.buf.trim() != "ITEM: TIMESTEP" {
            return Err(self.format(format!(
                "expected 'ITEM: TIMESTEP' (start of a dump frame), found '{}'",
                self.buf.trim()
            )));
        }
        let path = self.path_buf();
        frame.line = self.lines.line();
        if !self.advance()? {
            return Err(self.truncated("frame (no timestep value)"));
        }
        let step = parse_step(&self.buf, &path, self.lines.line())?;
        if let Some(prev) = self.last_step {
            if step < prev {
                return Err(DemError::Backwards {
                    path,
                    line: self.lines.line(),
                    what: "timestep".into(),
                    value: step.to_string(),
                    previous: prev.to_string(),
                });
            }
        }
        frame.step = step;
        self.expect_item("ITEM: NUMBER OF", "frame (no NUMBER OF line)")?;
        let kind = if self.buf.contains("ATOMS") {
            DumpKind::Atoms
        } else if self.buf.contains("ENTRIES") {
            DumpKind::Local
        } else {
            return Err(self.format(format!("unknown item '{}'", self.buf.trim())));
        };
        if let Some(k) = self.kind {
            if k != kind {
                return Err(self.format("dump changes between atoms and entries".into()));
            }
        }
        self.kind = Some(kind);
        if !self.advance()? {
            return Err(self.truncated("frame (no count)"));
        }
        let count_line = self.lines.line();
        let count = self
            .buf
            .trim()
            .parse::<u64>()
            .map_err(|_| DemError::NotANumber {
                path: path.clone(),
                line: count_line,
                field: format!("number of {}", kind.rows_word()),
                value: self.buf.trim().to_string(),
            })?;
        if kind == DumpKind::Atoms {
            // A periodic cell keeps its grains: a changing count means atoms were lost.
            if let Some(n0) = self.first_count {
                if n0 != count {
                    return Err(DemError::CountMismatch {
                        path,
                        line: count_line,
                        step,
                        what: "number of atoms changed from the first frame (atoms lost?)".into(),
                        expected: n0,
                        found: count,
                    });
                }
            }
            self.first_count = Some(count);
        }
        self.expect_item("ITEM: BOX BOUNDS", "frame (no BOX BOUNDS)")?;
        let tilted = self.buf.contains("xy");
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        let mut tilt = [0.0; 3];
        let names = [
            ["xlo", "xhi", "xy"],
            ["ylo", "yhi", "xz"],
            ["zlo", "zhi", "yz"],
        ];
        for d in 0..3 {
            if !self.advance()? {
                return Err(self.truncated("frame (BOX BOUNDS)"));
            }
            let line = self.lines.line();
            let mut it = self.buf.split_ascii_whitespace();
            let need = if tilted { 3 } else { 2 };
            let vals: Vec<&str> = it.by_ref().take(need).collect();
            if vals.len() < need {
                return Err(self.format(format!(
                    "BOX BOUNDS line has {} values, expected {need}",
                    vals.len()
                )));
            }
            lo[d] = parse_f64(vals[0], &path, line, names[d][0])?;
            hi[d] = parse_f64(vals[1], &path, line, names[d][1])?;
            if tilted {
                tilt[d] = parse_f64(vals[2], &path, line, names[d][2])?;
            }
        }
        frame.bounds = BoxBounds {
            lo_bound: lo,
            hi_bound: hi,
            tilt: tilted.then_some(tilt),
        };
        let header = match kind {
            DumpKind::Atoms => "ITEM: ATOMS",
            DumpKind::Local => "ITEM: ENTRIES",
        };
        self.expect_item(header, "frame (no column header)")?;
        frame.header_line = self.lines.line();
        let cols: Vec<String> = self.buf.trim()[header.len()..]
            .split_ascii_whitespace()
            .map(|s| s.to_string())
            .collect();
        if cols.is_empty() {
            return Err(self.format("column header names no columns".into()));
        }
        if let Some(prev) = &self.columns {
            if *prev != cols {
                return Err(self.format(format!(
                    "columns changed between frames: '{}' became '{}'",
                    prev.join(" "),
                    cols.join(" ")
                )));
            }
        } else {
            self.columns = Some(cols.clone());
        }
        if frame.columns != cols {
            frame.columns = cols;
        }
        let ncol = frame.columns.len();
        frame.data.clear();
        // The count is the file's claim: reserve at most 4 Mi values up front and grow with
        // the rows actually read, so a corrupt count (1e14) ends as a truncated-frame error
        // instead of an abort allocating it.
        let want = usize::try_from(count)
            .unwrap_or(usize::MAX)
            .saturating_mul(ncol)
            .min(1 << 22);
        if frame.data.try_reserve(want).is_err() {
            return Err(self.format(format!("cannot allocate {want} values for the frame")));
        }
        for r in 0..count {
            if !self.advance()? {
                return Err(DemError::Truncated {
                    path,
                    line: self.lines.line() + 1,
                    what: format!(
                        "frame at step {step}: {} of {count} {} read",
                        r,
                        kind.rows_word()
                    ),
                });
            }
            if self.buf.starts_with("ITEM:") {
                return Err(DemError::CountMismatch {
                    path,
                    line: self.lines.line(),
                    step,
                    what: format!("number of {} rows in frame", kind.rows_word()),
                    expected: count,
                    found: r,
                });
            }
            let line = self.lines.line();
            let mut n = 0;
            for tok in self.buf.split_ascii_whitespace() {
                if n == ncol {
                    return Err(DemError::Format {
                        path,
                        line,
                        msg: format!("row has more than the {ncol} fields the header names"),
                    });
                }
                let v = match tok.parse::<f64>() {
                    Ok(v) if v.is_finite() => v,
                    _ => return Err(parse_f64(tok, &path, line, &frame.columns[n]).unwrap_err()),
                };
                frame.data.push(v);
                n += 1;
            }
            if n < ncol {
                return Err(DemError::Truncated {
                    path,
                    line,
                    what: format!("row: {n} of {ncol} fields"),
                });
            }
        }
        // A row beyond the declared count would otherwise be read as the next frame's start.
        if self.advance()? {
            if !self.buf.starts_with("ITEM:") {
                return Err(DemError::CountMismatch {
                    path,
                    line: self.lines.line(),
                    step,
                    what: format!(
                        "number of {} rows in frame (extra row found)",
                        kind.rows_word()
                    ),
                    expected: count,
                    found: count + 1,
                });
            }
            self.pending = Some(std::mem::take(&mut self.buf));
        }
        self.last_step = Some(step);
        self.frames += 1;
        Ok(true)
    }
}

/// Peek at a file: is it a dump, and of which kind? Reads only the first few lines; binary
/// files are not dumps.
pub fn sniff(path: &Path) -> Result<Option<DumpKind>> {
    let Some(lines) = super::text::head_lines(path, 4)? else {
        return Ok(None);
    };
    if lines.first().map(|l| l.trim()) != Some("ITEM: TIMESTEP") {
        return Ok(None);
    }
    for t in &lines {
        if t.starts_with("ITEM: NUMBER OF ATOMS") {
            return Ok(Some(DumpKind::Atoms));
        }
        if t.starts_with("ITEM: NUMBER OF ENTRIES") {
            return Ok(Some(DumpKind::Local));
        }
    }
    Ok(None)
}
