//! Ingest speed benchmark: stream a dump through the reader (every number parsed and checked)
//! and report MB/s of text and of disk bytes. Not a test: run `grainsph bench-ingest FILE`.

use super::dump::{DumpReader, Frame};
use super::Result;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Result of one benchmark.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchReport {
    /// File read.
    pub file: PathBuf,
    /// Frames.
    pub frames: u64,
    /// Rows (atoms or entries) over all frames.
    pub rows: u64,
    /// Numbers parsed.
    pub values: u64,
    /// Uncompressed text bytes.
    pub text_bytes: u64,
    /// Bytes on disk.
    pub disk_bytes: u64,
    /// Wall time, s.
    pub seconds: f64,
}

impl BenchReport {
    /// Text MB/s (1 MB = 1e6 bytes).
    pub fn text_mb_per_s(&self) -> f64 {
        self.text_bytes as f64 / 1e6 / self.seconds
    }

    /// Disk MB/s.
    pub fn disk_mb_per_s(&self) -> f64 {
        self.disk_bytes as f64 / 1e6 / self.seconds
    }
}

impl std::fmt::Display for BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} frames, {} rows, {} values; {:.1} MB text ({:.1} MB on disk) in {:.3} s: \
             {:.1} MB/s text, {:.1} MB/s disk, {:.2e} rows/s",
            self.file.display(),
            self.frames,
            self.rows,
            self.values,
            self.text_bytes as f64 / 1e6,
            self.disk_bytes as f64 / 1e6,
            self.seconds,
            self.text_mb_per_s(),
            self.disk_mb_per_s(),
            self.rows as f64 / self.seconds
        )
    }
}

/// Read every frame of `path` and time it.
pub fn bench_ingest(path: &Path) -> Result<BenchReport> {
    let t0 = Instant::now();
    let mut r = DumpReader::open(path)?;
    let mut f = Frame::default();
    let mut rows = 0u64;
    let mut values = 0u64;
    while r.next_frame(&mut f)? {
        rows += f.n_rows() as u64;
        values += f.data.len() as u64;
    }
    Ok(BenchReport {
        file: path.to_path_buf(),
        frames: r.frames_read(),
        rows,
        values,
        text_bytes: r.text_bytes(),
        disk_bytes: r.disk_bytes(),
        seconds: t0.elapsed().as_secs_f64().max(1e-9),
    })
}
