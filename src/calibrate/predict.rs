//! `grainsph predict`: evaluate a frozen law on samples, writing the predicted stress next to
//! the DEM one.

use super::config::MissingHistory;
use super::CalibrateError;
use crate::law::{ClampCounts, ConstitutiveLaw, LawFile};
use crate::samples::{Sample, CSV_COLUMNS, VOIGT_NAMES};
use std::path::Path;

/// Predicted stress per sample (Pa) after re-referencing the strain with the law's rho_0
/// (isotropic assumption for histories that never reach it), with the clamp counts.
pub fn predict_samples(
    law: &crate::law::YuuUmekage,
    samples: &[Sample],
) -> Result<(Vec<nalgebra::Matrix3<f64>>, ClampCounts), CalibrateError> {
    let (e_ref, _) = super::reref::rereference(
        samples,
        law.rho_0(),
        MissingHistory::Isotropic,
        &[],
        f64::INFINITY,
    )?;
    let mut cl = ClampCounts::default();
    let out = samples
        .iter()
        .zip(e_ref)
        .map(|(s, e)| law.stress(&e.unwrap_or_default(), &s.d, s.rho_b, &mut cl))
        .collect();
    Ok((out, cl))
}

/// Read `law_path` and `samples_path`, write `out` with the samples' columns plus
/// `S_xx_pred .. S_zx_pred`. Returns a summary line.
pub fn run_predict(
    law_path: &Path,
    samples_path: &Path,
    out: &Path,
) -> Result<String, CalibrateError> {
    let law = LawFile::load_law(law_path)?;
    let samples = crate::samples::read_csv_file(samples_path)?;
    let (pred, cl) = predict_samples(&law, &samples)?;
    let io = |e: std::io::Error| CalibrateError::Io {
        path: out.to_path_buf(),
        cause: e,
    };
    // Write through the samples writer, then append the prediction columns in CSV order.
    let mut buf = Vec::new();
    crate::samples::write_csv(&mut buf, &samples)
        .map_err(|e| io(std::io::Error::other(e.to_string())))?;
    let text = String::from_utf8_lossy(&buf);
    let mut o = String::with_capacity(text.len() * 2);
    for (k, line) in text.lines().enumerate() {
        o.push_str(line);
        if k == 0 {
            for n in VOIGT_NAMES {
                o.push_str(&format!(",S_{n}_pred"));
            }
        } else {
            for v in crate::samples::voigt(&pred[k - 1]) {
                o.push_str(&format!(",{v}"));
            }
        }
        o.push('\n');
    }
    let _ = CSV_COLUMNS;
    crate::output::atomic::write_file(out, o).map_err(io)?;
    Ok(format!(
        "{} samples -> {}; clamped: strain {}, density {}, rate {} of {} evaluations",
        samples.len(),
        out.display(),
        cl.strain,
        cl.density,
        cl.rate,
        cl.evaluations
    ))
}
