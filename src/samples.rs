//! Calibration samples: the contract between DEM ingest and calibration.
//!
//! One [`Sample`] is one recorded state of a homogeneously deformed DEM cell: bulk density,
//! Almansi strain `E`, rate of deformation `D` and Cauchy stress `S` (Pa, compression
//! positive). The CSV schema is fixed: [`CSV_COLUMNS`] first, in that order, tensor components
//! (not engineering shear); any extra columns follow and are kept by name.

use nalgebra::Matrix3;
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// The leading CSV columns, in order.
pub const CSV_COLUMNS: [&str; 23] = [
    "run", "step", "time", "rho_b", "phi", "E_xx", "E_yy", "E_zz", "E_xy", "E_yz", "E_zx", "D_xx",
    "D_yy", "D_zz", "D_xy", "D_yz", "D_zx", "S_xx", "S_yy", "S_zz", "S_xy", "S_yz", "S_zx",
];

/// Index pairs of the six independent components of a symmetric tensor, in CSV order
/// (xx, yy, zz, xy, yz, zx).
pub const VOIGT_PAIRS: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (2, 0)];

/// Component suffixes in CSV order.
pub const VOIGT_NAMES: [&str; 6] = ["xx", "yy", "zz", "xy", "yz", "zx"];

/// One calibration sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Name of the DEM run it came from.
    pub run: String,
    /// Engine timestep number.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Bulk density, kg/m^3.
    pub rho_b: f64,
    /// Solid fraction rho_b / rho_p.
    pub phi: f64,
    /// Almansi strain (dimensionless), symmetric.
    pub e: Matrix3<f64>,
    /// Rate of deformation (l + l^T)/2, 1/s, symmetric.
    pub d: Matrix3<f64>,
    /// Cauchy stress, Pa, compression positive, symmetric.
    pub s: Matrix3<f64>,
    /// Extra named values (coordination number, inertial number, ...).
    pub extra: BTreeMap<String, f64>,
}

/// Errors reading or writing sample files.
#[derive(Debug, thiserror::Error)]
pub enum SampleError {
    /// The file could not be opened or read.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        cause: std::io::Error,
    },
    /// The CSV layer failed (malformed quoting, ragged rows).
    #[error("{path}: line {line}: {msg}")]
    Csv {
        /// File.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// What went wrong.
        msg: String,
    },
    /// A required column is missing or out of order.
    #[error("{path}: header: expected column {index} to be '{expected}', found '{found}'")]
    Header {
        /// File.
        path: PathBuf,
        /// 0-based column index.
        index: usize,
        /// Expected name.
        expected: String,
        /// Actual name.
        found: String,
    },
    /// A field could not be parsed or is not finite.
    #[error("{path}: line {line}: field '{field}': {msg} (value '{value}')")]
    Field {
        /// File.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Column name.
        field: String,
        /// Raw text.
        value: String,
        /// What is wrong.
        msg: String,
    },
}

/// Symmetric tensor from the six CSV components.
pub fn sym_from_voigt(c: [f64; 6]) -> Matrix3<f64> {
    Matrix3::new(c[0], c[3], c[5], c[3], c[1], c[4], c[5], c[4], c[2])
}

/// Six CSV components (xx, yy, zz, xy, yz, zx) of a tensor (upper triangle read; callers pass
/// symmetric tensors).
pub fn voigt(m: &Matrix3<f64>) -> [f64; 6] {
    VOIGT_PAIRS.map(|(i, j)| m[(i, j)])
}

/// Write samples as CSV with the fixed schema; `extra` columns are the union of all samples'
/// extra names, sorted, empty where a sample lacks one.
pub fn write_csv<W: Write>(w: W, samples: &[Sample]) -> csv::Result<()> {
    let extras: Vec<String> = {
        let mut set = std::collections::BTreeSet::new();
        for s in samples {
            set.extend(s.extra.keys().cloned());
        }
        set.into_iter().collect()
    };
    let mut wr = csv::Writer::from_writer(w);
    let mut header: Vec<String> = CSV_COLUMNS.iter().map(|s| s.to_string()).collect();
    header.extend(extras.iter().cloned());
    wr.write_record(&header)?;
    for s in samples {
        let mut rec: Vec<String> = vec![s.run.clone(), s.step.to_string(), fmt(s.time)];
        rec.push(fmt(s.rho_b));
        rec.push(fmt(s.phi));
        for m in [&s.e, &s.d, &s.s] {
            rec.extend(voigt(m).iter().map(|&v| fmt(v)));
        }
        for k in &extras {
            rec.push(s.extra.get(k).map(|&v| fmt(v)).unwrap_or_default());
        }
        wr.write_record(&rec)?;
    }
    wr.flush()?;
    Ok(())
}

/// Shortest round-trip representation (Rust's `{}` for f64 is exact on re-parse).
fn fmt(v: f64) -> String {
    format!("{v}")
}

/// Read a sample CSV file.
pub fn read_csv_file(path: &Path) -> Result<Vec<Sample>, SampleError> {
    let f = std::fs::File::open(path).map_err(|source| SampleError::Io {
        path: path.to_path_buf(),
        cause: source,
    })?;
    read_csv(f, path)
}

/// Read samples from CSV text; `path` names the source in errors.
pub fn read_csv<R: Read>(r: R, path: &Path) -> Result<Vec<Sample>, SampleError> {
    let csv_err = |e: csv::Error| SampleError::Csv {
        path: path.to_path_buf(),
        line: e.position().map(|p| p.line()).unwrap_or(0),
        msg: e.to_string(),
    };
    let mut rd = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(r);
    let header = rd.headers().map_err(csv_err)?.clone();
    for (i, want) in CSV_COLUMNS.iter().enumerate() {
        let found = header.get(i).unwrap_or("<missing>");
        if found != *want {
            return Err(SampleError::Header {
                path: path.to_path_buf(),
                index: i,
                expected: want.to_string(),
                found: found.to_string(),
            });
        }
    }
    let mut out = Vec::new();
    // Grain density rho_b / phi implied by each run's first sample: every later sample of the
    // run must agree (one material per run).
    let mut grain: BTreeMap<String, (f64, u64)> = BTreeMap::new();
    for rec in rd.records() {
        let rec = rec.map_err(csv_err)?;
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        let physical = |i: usize, msg: String| SampleError::Field {
            path: path.to_path_buf(),
            line,
            field: header.get(i).unwrap_or("?").to_string(),
            value: rec.get(i).unwrap_or("").to_string(),
            msg,
        };
        let field = |i: usize| -> Result<f64, SampleError> {
            let raw = rec.get(i).unwrap_or("");
            let bad = |msg: &str| SampleError::Field {
                path: path.to_path_buf(),
                line,
                field: header.get(i).unwrap_or("?").to_string(),
                value: raw.to_string(),
                msg: msg.to_string(),
            };
            let v: f64 = raw.parse().map_err(|_| bad("not a number"))?;
            if !v.is_finite() {
                return Err(bad("not finite"));
            }
            Ok(v)
        };
        let step_raw = rec.get(1).unwrap_or("");
        let step: u64 = step_raw.parse().map_err(|_| SampleError::Field {
            path: path.to_path_buf(),
            line,
            field: "step".into(),
            value: step_raw.to_string(),
            msg: "not a non-negative integer".into(),
        })?;
        let tensor = |first: usize| -> Result<Matrix3<f64>, SampleError> {
            let mut c = [0.0; 6];
            for (k, v) in c.iter_mut().enumerate() {
                *v = field(first + k)?;
            }
            Ok(sym_from_voigt(c))
        };
        let mut extra = BTreeMap::new();
        for i in CSV_COLUMNS.len()..header.len() {
            if rec.get(i).map(|s| s.is_empty()).unwrap_or(true) {
                continue;
            }
            extra.insert(header[i].to_string(), field(i)?);
        }
        let (rho_b, phi) = (field(3)?, field(4)?);
        if rho_b <= 0.0 {
            return Err(physical(3, "a bulk density must be positive".into()));
        }
        if !(phi > 0.0 && phi < 1.0) {
            return Err(physical(4, "a solid fraction must lie in (0, 1)".into()));
        }
        let run = rec.get(0).unwrap_or("").to_string();
        // A run's name names its figures (`run_RUN.png` beside a fitted law): a plain name.
        if run.is_empty()
            || run.contains('/')
            || run.contains('\\')
            || run.chars().any(|c| c.is_control())
        {
            return Err(physical(
                0,
                "a run name must be a non-empty plain name (no '/', '\\' or control \
                 characters): it names the run's figures"
                    .into(),
            ));
        }
        let implied = rho_b / phi;
        let (first, first_line) = *grain.entry(run.clone()).or_insert((implied, line));
        if (implied / first - 1.0).abs() > 1e-3 {
            return Err(physical(
                4,
                format!(
                    "rho_b / phi = {implied:.6} kg/m^3 (rho_b {rho_b}) disagrees with the grain \
                     density {first:.6} kg/m^3 of run '{run}' at line {first_line} by more than 0.1 %"
                ),
            ));
        }
        out.push(Sample {
            run,
            step,
            time: field(2)?,
            rho_b,
            phi,
            e: tensor(5)?,
            d: tensor(11)?,
            s: tensor(17)?,
            extra,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(k: f64) -> Sample {
        let mut extra = BTreeMap::new();
        extra.insert("Z".to_string(), 4.5 + k);
        Sample {
            run: "iso".into(),
            step: 100,
            time: 1.0 / 3.0 + k,
            rho_b: 1500.0,
            phi: 0.6,
            e: sym_from_voigt([1e-3, 2e-3, 3e-3, 4e-4, 5e-4, 6e-4]),
            d: sym_from_voigt([0.1, 0.2, 0.3, 0.01, 0.02, 0.03]),
            s: sym_from_voigt([1e4, 2e4, 3e4, 1e3, 2e3, 3e3 + k]),
            extra,
        }
    }

    #[test]
    fn csv_round_trip_is_bit_exact() {
        let s = vec![sample(0.0), sample(std::f64::consts::PI)];
        let mut buf = Vec::new();
        write_csv(&mut buf, &s).unwrap();
        let back = read_csv(&buf[..], Path::new("mem.csv")).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn non_finite_field_is_named() {
        let mut buf = Vec::new();
        write_csv(&mut buf, &[sample(0.0)]).unwrap();
        let text = String::from_utf8(buf).unwrap().replace(",1500,", ",NaN,");
        let err = read_csv(text.as_bytes(), Path::new("x.csv")).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("x.csv") && msg.contains("line 2") && msg.contains("rho_b"),
            "{msg}"
        );
    }

    /// A non-positive bulk density, a solid fraction outside (0, 1), and a bulk density that
    /// disagrees with phi and the run's grain density are refused naming the line and field.
    #[test]
    fn impossible_densities_are_named() {
        let mut buf = Vec::new();
        let mut b = sample(0.0);
        b.rho_b = 1530.0; // phi 0.6 says 1500 for this run's grains (2500 kg/m^3)
        write_csv(&mut buf, &[sample(0.0), b]).unwrap();
        let good = String::from_utf8(buf).unwrap();
        let cases = [
            (good.replacen(",1500,", ",-1500,", 1), "line 2", "rho_b"),
            (good.replacen(",1500,", ",0,", 1), "line 2", "rho_b"),
            (good.replacen(",0.6,", ",1.2,", 1), "line 2", "phi"),
            (good.clone(), "line 3", "phi"),
        ];
        for (text, line, field) in cases {
            let err = read_csv(text.as_bytes(), Path::new("d.csv")).unwrap_err();
            let msg = err.to_string();
            assert!(
                msg.contains("d.csv") && msg.contains(line) && msg.contains(field),
                "{msg}"
            );
        }
        // 0.1 % agreement is enough (hand-written CSVs round phi).
        let mut ok = sample(0.0);
        ok.rho_b = 1500.5;
        let mut buf = Vec::new();
        write_csv(&mut buf, &[sample(0.0), ok]).unwrap();
        read_csv(&buf[..], Path::new("ok.csv")).unwrap();
    }

    /// A run name that is empty or holds a path separator or a control character (it names
    /// the fit's `run_RUN.png`) is refused naming the line and the field.
    #[test]
    fn run_names_that_are_not_plain_are_named() {
        for bad in ["", "../../victim", "a\\b", "bell\u{7}"] {
            let mut s = sample(0.0);
            s.run = bad.into();
            let mut buf = Vec::new();
            write_csv(&mut buf, &[sample(0.0), s]).unwrap();
            let err = read_csv(&buf[..], Path::new("r.csv")).unwrap_err();
            let msg = err.to_string();
            assert!(
                msg.contains("r.csv") && msg.contains("line 3") && msg.contains("field 'run'"),
                "{bad:?}: {msg}"
            );
        }
        let mut s = sample(0.0);
        s.run = "ps60_r200.b-2".into();
        let mut buf = Vec::new();
        write_csv(&mut buf, &[s]).unwrap();
        read_csv(&buf[..], Path::new("ok.csv")).unwrap();
    }

    #[test]
    fn wrong_header_is_rejected() {
        let text = "run,step,time,rho,phi\n";
        let err = read_csv(text.as_bytes(), Path::new("h.csv")).unwrap_err();
        assert!(err.to_string().contains("'rho_b'"), "{err}");
    }
}
