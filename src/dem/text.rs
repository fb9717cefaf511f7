//! Line-oriented reading of plain or gzip text with line numbers and a byte counter.

use super::{DemError, Result};
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// Counts bytes pulled from the file (compressed bytes for gzip), for progress bars.
struct Counting<R> {
    inner: R,
    count: Arc<AtomicU64>,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.count.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
}

/// True when the file starts with the gzip magic bytes.
pub fn is_gzip(path: &Path) -> Result<bool> {
    let mut f = File::open(path).map_err(|source| DemError::Io {
        path: path.to_path_buf(),
        cause: source,
    })?;
    let mut magic = [0u8; 2];
    let mut got = 0;
    while got < 2 {
        match f.read(&mut magic[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(source) => {
                return Err(DemError::Io {
                    path: path.to_path_buf(),
                    cause: source,
                })
            }
        }
    }
    Ok(got == 2 && magic == [0x1f, 0x8b])
}

/// A buffered line reader over a plain or gzip file (detected from content, not the name).
pub struct LineReader {
    inner: Box<dyn BufRead + Send>,
    path: PathBuf,
    line: u64,
    bytes: Arc<AtomicU64>,
    uncompressed: u64,
}

impl LineReader {
    /// Open a file; gzip is detected by its magic bytes.
    pub fn open(path: &Path) -> Result<Self> {
        let gz = is_gzip(path)?;
        let f = File::open(path).map_err(|source| DemError::Io {
            path: path.to_path_buf(),
            cause: source,
        })?;
        let bytes = Arc::new(AtomicU64::new(0));
        let counted = Counting {
            inner: f,
            count: bytes.clone(),
        };
        let inner: Box<dyn BufRead + Send> = if gz {
            Box::new(BufReader::with_capacity(
                1 << 16,
                flate2::read::MultiGzDecoder::new(BufReader::with_capacity(1 << 16, counted)),
            ))
        } else {
            Box::new(BufReader::with_capacity(1 << 16, counted))
        };
        Ok(LineReader {
            inner,
            path: path.to_path_buf(),
            line: 0,
            bytes,
            uncompressed: 0,
        })
    }

    /// Read the next line into `buf` (cleared first, trailing newline removed). Returns false
    /// at end of file.
    pub fn next_line(&mut self, buf: &mut String) -> Result<bool> {
        buf.clear();
        let n = self.inner.read_line(buf).map_err(|source| DemError::Io {
            path: self.path.clone(),
            cause: source,
        })?;
        if n == 0 {
            return Ok(false);
        }
        self.uncompressed += n as u64;
        self.line += 1;
        while buf.ends_with('\n') || buf.ends_with('\r') {
            buf.pop();
        }
        Ok(true)
    }

    /// 1-based number of the last line read (0 before the first).
    pub fn line(&self) -> u64 {
        self.line
    }

    /// The file being read.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Bytes read from disk so far (compressed size for gzip).
    pub fn disk_bytes(&self) -> u64 {
        self.bytes.load(Ordering::Relaxed)
    }

    /// A shared handle on the disk byte counter (for a progress bar on another thread).
    pub fn disk_counter(&self) -> Arc<AtomicU64> {
        self.bytes.clone()
    }

    /// Uncompressed text bytes read so far.
    pub fn text_bytes(&self) -> u64 {
        self.uncompressed
    }
}

/// Parse one numeric field; errors name file, line and field, and reject NaN/inf.
pub fn parse_f64(raw: &str, path: &Path, line: u64, field: &str) -> Result<f64> {
    match raw.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(DemError::NonFinite {
            path: path.to_path_buf(),
            line,
            field: field.to_string(),
            value: raw.to_string(),
        }),
        Err(_) => {
            // LAMMPS prints "-nan", "inf", "-inf" for non-finite values: name them as such.
            let l = raw.to_ascii_lowercase();
            if l.contains("nan") || l.contains("inf") {
                Err(DemError::NonFinite {
                    path: path.to_path_buf(),
                    line,
                    field: field.to_string(),
                    value: raw.to_string(),
                })
            } else {
                Err(DemError::NotANumber {
                    path: path.to_path_buf(),
                    line,
                    field: field.to_string(),
                    value: raw.to_string(),
                })
            }
        }
    }
}

/// Parse a timestep (non-negative integer).
pub fn parse_step(raw: &str, path: &Path, line: u64) -> Result<u64> {
    raw.trim().parse::<u64>().map_err(|_| DemError::NotANumber {
        path: path.to_path_buf(),
        line,
        field: "timestep".into(),
        value: raw.to_string(),
    })
}

/// The first `n` lines of a text file (gunzipped when needed), or None when the start of the
/// file is not text (binary restart files, images).
pub fn head_lines(path: &Path, n: usize) -> Result<Option<Vec<String>>> {
    let gz = is_gzip(path)?;
    let f = File::open(path).map_err(|source| DemError::Io {
        path: path.to_path_buf(),
        cause: source,
    })?;
    let mut raw = Vec::with_capacity(8192);
    let res = if gz {
        flate2::read::MultiGzDecoder::new(f)
            .take(8192)
            .read_to_end(&mut raw)
    } else {
        f.take(8192).read_to_end(&mut raw)
    };
    if let Err(e) = res {
        // A file that starts with the gzip magic but does not inflate is a damaged dump, not
        // a binary restart: say so rather than skip it.
        if gz {
            return Err(DemError::Format {
                path: path.to_path_buf(),
                line: 1,
                msg: format!("corrupt gzip stream: {e}"),
            });
        }
        return Ok(None);
    }
    if raw.contains(&0) {
        return Ok(None);
    }
    let text = match std::str::from_utf8(&raw) {
        Ok(t) => t,
        // A multi-byte character cut at the 8 KiB boundary is still text.
        Err(e) if e.valid_up_to() + 4 >= raw.len() && e.valid_up_to() > 0 => {
            std::str::from_utf8(&raw[..e.valid_up_to()]).unwrap_or("")
        }
        Err(_) => return Ok(None),
    };
    Ok(Some(text.lines().take(n).map(|l| l.to_string()).collect()))
}
