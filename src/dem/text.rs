//! Line-oriented reading of plain, gzip or zstd text with line numbers and a byte counter.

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

/// How a file is stored, told from its first bytes (not its name).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// Plain text (or anything that is neither of the others).
    Plain,
    /// gzip (magic 1F 8B), e.g. `dump custom/gz` or a gzipped file.
    Gzip,
    /// zstd (magic 28 B5 2F FD), e.g. LAMMPS `dump custom/zstd`.
    Zstd,
}

impl Compression {
    fn name(self) -> &'static str {
        match self {
            Compression::Plain => "plain",
            Compression::Gzip => "gzip",
            Compression::Zstd => "zstd",
        }
    }
}

/// The compression of a file, from its magic bytes.
pub fn compression(path: &Path) -> Result<Compression> {
    let mut f = File::open(path).map_err(|source| DemError::Io {
        path: path.to_path_buf(),
        cause: source,
    })?;
    let mut magic = [0u8; 4];
    let mut got = 0;
    while got < 4 {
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
    Ok(if got >= 2 && magic[..2] == [0x1f, 0x8b] {
        Compression::Gzip
    } else if got == 4 && magic == [0x28, 0xb5, 0x2f, 0xfd] {
        Compression::Zstd
    } else {
        Compression::Plain
    })
}

/// A decompressing reader over `inner` (a zstd stream that cannot even start is an error
/// naming the file).
fn decoder<R: Read + Send + 'static>(
    inner: R,
    c: Compression,
    path: &Path,
) -> Result<Box<dyn Read + Send>> {
    Ok(match c {
        Compression::Plain => Box::new(inner),
        Compression::Gzip => Box::new(flate2::read::MultiGzDecoder::new(BufReader::with_capacity(
            1 << 16,
            inner,
        ))),
        Compression::Zstd => {
            Box::new(
                zstd::stream::read::Decoder::new(inner).map_err(|e| DemError::Format {
                    path: path.to_path_buf(),
                    line: 1,
                    msg: format!("corrupt zstd stream: {e}"),
                })?,
            )
        }
    })
}

/// The whole text of a (possibly compressed) file; a stream that does not decompress is an
/// error naming the file.
pub fn read_text(path: &Path) -> Result<String> {
    let c = compression(path)?;
    let f = File::open(path).map_err(|source| DemError::Io {
        path: path.to_path_buf(),
        cause: source,
    })?;
    let mut raw = Vec::new();
    decoder(f, c, path)?
        .read_to_end(&mut raw)
        .map_err(|e| DemError::Format {
            path: path.to_path_buf(),
            line: 1,
            msg: format!("corrupt {} stream: {e}", c.name()),
        })?;
    Ok(String::from_utf8_lossy(&raw).into_owned())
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
    /// Open a file; gzip and zstd are detected by their magic bytes.
    pub fn open(path: &Path) -> Result<Self> {
        let comp = compression(path)?;
        let f = File::open(path).map_err(|source| DemError::Io {
            path: path.to_path_buf(),
            cause: source,
        })?;
        let bytes = Arc::new(AtomicU64::new(0));
        let counted = Counting {
            inner: f,
            count: bytes.clone(),
        };
        let inner: Box<dyn BufRead + Send> = match comp {
            Compression::Plain => Box::new(BufReader::with_capacity(1 << 16, counted)),
            c => Box::new(BufReader::with_capacity(
                1 << 16,
                decoder(counted, c, path)?,
            )),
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
    let comp = compression(path)?;
    let f = File::open(path).map_err(|source| DemError::Io {
        path: path.to_path_buf(),
        cause: source,
    })?;
    let mut raw = Vec::with_capacity(8192);
    let res = decoder(f, comp, path)?.take(8192).read_to_end(&mut raw);
    if let Err(e) = res {
        // A file that starts with a compression magic but does not decompress is a damaged
        // dump, not a binary restart: say so rather than skip it.
        if comp != Compression::Plain {
            return Err(DemError::Format {
                path: path.to_path_buf(),
                line: 1,
                msg: format!("corrupt {} stream: {e}", comp.name()),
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
