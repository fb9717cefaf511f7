//! Particle time series in HDF5 with an XDMF index, so ParaView opens `NAME.xdmf` directly and
//! Python reads `NAME.h5` with h5py.
//!
//! Layout: root attribute `provenance` (JSON: law, scene, code version, parameters); group
//! `/frames/NNNNNN` per output time with attribute `time` (s) and datasets `positions` (N x 3, m),
//! `velocities` (N x 3, m/s), scalar fields (N) and symmetric tensors (N x 6, the upper
//! triangle row by row: xx xy xz yy yz zz, the order in which VTK's XDMF reader, and so
//! ParaView, expands an XDMF `Tensor6`; each tensor dataset says so in a `components` attribute);
//! `id` (N, unsigned) names each row's IP, so a row follows its IP across frames (rows are
//! re-sorted between frames). Every dataset carries a `units` attribute (the frame's `time` in
//! s). N may change between frames (outflow removes particles).

use super::OutputError;
use hdf5::types::VarLenUnicode;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// Column order of the symmetric tensors in a series (XDMF `Tensor6`, as VTK expands it).
pub const TENSOR6_COMPONENTS: &str = "xx xy xz yy yz zz";

/// One output frame; all slices have one entry per particle.
pub struct Frame<'a> {
    /// Simulation time, s.
    pub time: f64,
    /// Positions, m.
    pub positions: &'a [[f64; 3]],
    /// Vector fields (name, values), e.g. velocities.
    pub vectors: Vec<(&'a str, &'a [[f64; 3]])>,
    /// Scalar fields (name, values), e.g. density, h, mass.
    pub scalars: Vec<(&'a str, &'a [f64])>,
    /// Symmetric tensors (name, xx xy xz yy yz zz: XDMF `Tensor6` order), e.g. stress, strain.
    pub tensors: Vec<(&'a str, &'a [[f64; 6]])>,
    /// IP ids, one per row (empty: no `id` dataset).
    pub ids: &'a [u64],
    /// Units of the fields (name, unit), written as each dataset's `units` attribute;
    /// positions are m.
    pub units: &'a [(&'a str, &'a str)],
}

struct FrameIndex {
    time: f64,
    n: usize,
    ids: bool,
    vectors: Vec<String>,
    scalars: Vec<String>,
    tensors: Vec<String>,
}

/// Writes frames to `BASE.h5` and keeps `BASE.xdmf` current after every frame (a run that
/// stops early still leaves a viewable file).
pub struct SeriesWriter {
    file: hdf5::File,
    h5_path: PathBuf,
    xdmf_path: PathBuf,
    index: Vec<FrameIndex>,
}
/// Keep the first `keep` frames of a series' `frames` group and unlink the later ones (a
/// resumed run continues its series; `what` names the series in the error). An error if the
/// group's members are not the frames 0..n with n >= `keep`.
pub(super) fn keep_frames(
    frames: &hdf5::Group,
    keep: usize,
    h5_path: &Path,
    what: &str,
) -> Result<(), OutputError> {
    let e = h5err(h5_path);
    let bad = |msg: String| OutputError::Hdf5 {
        path: h5_path.to_path_buf(),
        msg,
    };
    let mut idx: Vec<usize> = Vec::new();
    for name in frames.member_names().map_err(&e)? {
        idx.push(
            name.parse()
                .map_err(|_| bad(format!("group frames/{name} is not a frame number")))?,
        );
    }
    idx.sort_unstable();
    if idx.len() < keep || idx.iter().take(keep).enumerate().any(|(k, &i)| k != i) {
        return Err(bad(format!(
            "holds frames {} (of {}); the checkpoint counts {keep} written: not this run's {what} (move it aside and resume again: the frames from the checkpoint on then go to a new segment file)",
            match (idx.first(), idx.last()) {
                (Some(a), Some(b)) => format!("{a}..={b}"),
                _ => "none".into(),
            },
            idx.len()
        )));
    }
    for &k in &idx[keep..] {
        frames.unlink(&format!("{k:06}")).map_err(&e)?;
    }
    Ok(())
}

pub(super) fn h5err(path: &Path) -> impl Fn(hdf5::Error) -> OutputError + '_ {
    move |e| OutputError::Hdf5 {
        path: path.to_path_buf(),
        msg: e.to_string(),
    }
}

/// Write the text attribute `name` = `value` on a file, group or dataset.
pub(super) fn text_attr(
    loc: &hdf5::Location,
    name: &str,
    value: &str,
    path: &Path,
) -> Result<(), OutputError> {
    let e = h5err(path);
    let v = VarLenUnicode::from_str(value).map_err(|err| OutputError::Hdf5 {
        path: path.to_path_buf(),
        msg: format!("attribute {name}: {err}"),
    })?;
    loc.new_attr::<VarLenUnicode>()
        .shape(())
        .create(name)
        .map_err(&e)?
        .write_scalar(&v)
        .map_err(&e)
}

impl SeriesWriter {
    /// Create `base.h5` and `base.xdmf` (overwriting), recording `provenance` (JSON text).
    pub fn create(base: &Path, provenance: &str) -> Result<Self, OutputError> {
        let h5_path = base.with_extension("h5");
        let xdmf_path = base.with_extension("xdmf");
        let e = h5err(&h5_path);
        let file = hdf5::File::create(&h5_path).map_err(&e)?;
        text_attr(&file, "provenance", provenance, &h5_path)?;
        file.create_group("frames").map_err(&e)?;
        drop(e);
        Ok(SeriesWriter {
            file,
            h5_path,
            xdmf_path,
            index: Vec::new(),
        })
    }

    /// Reopen the series at `base.h5` to append to it, keeping its first `keep` frames and
    /// dropping any later ones (a run resumed from a checkpoint written after frame `keep`
    /// continues the one series; the frames a run wrote after its last checkpoint, before it
    /// was killed, are written again). HDF5 does not reclaim the dropped frames' space in the
    /// file (`h5repack` does).
    pub fn reopen(base: &Path, keep: usize) -> Result<Self, OutputError> {
        let h5_path = base.with_extension("h5");
        let xdmf_path = base.with_extension("xdmf");
        let e = h5err(&h5_path);
        let bad = |msg: String| OutputError::Hdf5 {
            path: h5_path.clone(),
            msg,
        };
        let file = hdf5::File::open_rw(&h5_path).map_err(&e)?;
        let frames = file
            .group("frames")
            .map_err(|err| bad(format!("not a grainsph particle series: {err}")))?;
        keep_frames(&frames, keep, &h5_path, "series")?;
        let mut index = Vec::with_capacity(keep);
        for k in 0..keep {
            let g = frames.group(&format!("{k:06}")).map_err(&e)?;
            let time: f64 = g.attr("time").and_then(|a| a.read_scalar()).map_err(&e)?;
            let mut fr = FrameIndex {
                time,
                n: 0,
                ids: false,
                vectors: vec![],
                scalars: vec![],
                tensors: vec![],
            };
            for name in g.member_names().map_err(&e)? {
                let shape = g.dataset(&name).map_err(&e)?.shape();
                match (name.as_str(), shape.as_slice()) {
                    ("positions", [n, 3]) => fr.n = *n,
                    ("id", [_]) => fr.ids = true,
                    (_, [_]) => fr.scalars.push(name),
                    (_, [_, 3]) => fr.vectors.push(name),
                    (_, [_, 6]) => fr.tensors.push(name),
                    _ => {
                        return Err(bad(format!(
                            "frames/{k:06}/{name} has shape {shape:?}: not a particle field"
                        )))
                    }
                }
            }
            index.push(fr);
        }
        drop(frames);
        drop(e);
        let w = SeriesWriter {
            file,
            h5_path,
            xdmf_path,
            index,
        };
        w.file.flush().map_err(h5err(&w.h5_path))?;
        w.write_xdmf()?;
        Ok(w)
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.index.len()
    }

    /// Close the file, reporting HDF5's close error (dropping the writer closes it too, but
    /// silently).
    pub fn finish(self) -> Result<(), OutputError> {
        let e = h5err(&self.h5_path);
        self.file.flush().map_err(&e)?;
        self.file.close().map_err(&e)
    }

    /// Path of the HDF5 file.
    pub fn h5_path(&self) -> &Path {
        &self.h5_path
    }

    /// Append a frame.
    pub fn write(&mut self, f: &Frame) -> Result<(), OutputError> {
        let n = f.positions.len();
        let check = |name: &str, got: usize| {
            if got == n {
                Ok(())
            } else {
                Err(OutputError::Shape {
                    time: f.time,
                    field: name.to_string(),
                    got,
                    want: n,
                })
            }
        };
        for (name, v) in &f.vectors {
            check(name, v.len())?;
        }
        for (name, v) in &f.scalars {
            check(name, v.len())?;
        }
        for (name, v) in &f.tensors {
            check(name, v.len())?;
        }
        if !f.ids.is_empty() {
            check("id", f.ids.len())?;
        }
        let e = h5err(&self.h5_path);
        let g = self
            .file
            .group("frames")
            .map_err(&e)?
            .create_group(&format!("{:06}", self.index.len()))
            .map_err(&e)?;
        g.new_attr::<f64>()
            .shape(())
            .create("time")
            .map_err(&e)?
            .write_scalar(&f.time)
            .map_err(&e)?;
        let unit_of = |name: &str| -> &str {
            if name == "positions" {
                return "m";
            }
            f.units
                .iter()
                .find(|(n, _)| *n == name)
                .map_or("1", |(_, u)| *u)
        };
        let label = |ds: &hdf5::Dataset, name: &str| -> Result<(), OutputError> {
            text_attr(ds, "units", unit_of(name), &self.h5_path)
        };
        let put = |name: &str, cols: usize, flat: &[f64]| -> Result<(), OutputError> {
            let ds = g
                .new_dataset::<f64>()
                .shape([n, cols])
                .create(name)
                .map_err(&e)?;
            if n > 0 {
                ds.write_raw(flat).map_err(&e)?;
            }
            label(&ds, name)
        };
        put("positions", 3, f.positions.as_flattened())?;
        for (name, v) in &f.vectors {
            put(name, 3, v.as_flattened())?;
        }
        for (name, v) in &f.scalars {
            let ds = g
                .new_dataset::<f64>()
                .shape([n])
                .create(*name)
                .map_err(&e)?;
            if n > 0 {
                ds.write_raw(v).map_err(&e)?;
            }
            label(&ds, name)?;
        }
        for (name, v) in &f.tensors {
            put(name, 6, v.as_flattened())?;
            let ds = g.dataset(name).map_err(&e)?;
            text_attr(&ds, "components", TENSOR6_COMPONENTS, &self.h5_path)?;
        }
        if !f.ids.is_empty() {
            let ds = g.new_dataset::<u64>().shape([n]).create("id").map_err(&e)?;
            ds.write_raw(f.ids).map_err(&e)?;
            label(&ds, "id")?;
        }
        self.file.flush().map_err(&e)?;
        self.index.push(FrameIndex {
            time: f.time,
            n,
            ids: !f.ids.is_empty(),
            vectors: f.vectors.iter().map(|v| v.0.to_string()).collect(),
            scalars: f.scalars.iter().map(|v| v.0.to_string()).collect(),
            tensors: f.tensors.iter().map(|v| v.0.to_string()).collect(),
        });
        self.write_xdmf()
    }

    fn write_xdmf(&self) -> Result<(), OutputError> {
        let h5 = self
            .h5_path
            .file_name()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let mut x = String::new();
        x.push_str("<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n<Domain>\n");
        x.push_str(
            "<Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n",
        );
        for (k, fr) in self.index.iter().enumerate() {
            let p = format!("{h5}:/frames/{k:06}");
            let item = |name: &str, cols: usize| {
                let dims = if cols == 1 {
                    format!("{}", fr.n)
                } else {
                    format!("{} {cols}", fr.n)
                };
                format!("<DataItem Dimensions=\"{dims}\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">{p}/{name}</DataItem>")
            };
            let _ = writeln!(
                x,
                "<Grid Name=\"t{k}\" GridType=\"Uniform\">\n<Time Value=\"{}\"/>",
                fr.time
            );
            let _ = writeln!(
                x,
                "<Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{}\"/>",
                fr.n
            );
            let _ = writeln!(
                x,
                "<Geometry GeometryType=\"XYZ\">{}</Geometry>",
                item("positions", 3)
            );
            for (names, kind, cols) in [
                (&fr.vectors, "Vector", 3),
                (&fr.scalars, "Scalar", 1),
                (&fr.tensors, "Tensor6", 6),
            ] {
                // By name, as a reopened series reads them back.
                let mut names: Vec<&String> = names.iter().collect();
                names.sort();
                for name in names {
                    let _ = writeln!(
                        x,
                        "<Attribute Name=\"{name}\" AttributeType=\"{kind}\" Center=\"Node\">{}</Attribute>",
                        item(name, cols)
                    );
                }
            }
            if fr.ids {
                let _ = writeln!(
                    x,
                    "<Attribute Name=\"id\" AttributeType=\"Scalar\" Center=\"Node\"><DataItem Dimensions=\"{}\" NumberType=\"UInt\" Precision=\"8\" Format=\"HDF\">{h5}:/frames/{k:06}/id</DataItem></Attribute>",
                    fr.n
                );
            }
            x.push_str("</Grid>\n");
        }
        x.push_str("</Grid>\n</Domain>\n</Xdmf>\n");
        crate::output::atomic::write_file(&self.xdmf_path, x).map_err(|source| OutputError::Io {
            path: self.xdmf_path.clone(),
            cause: source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Written fields read back bit-exactly, with the frame's time and the provenance, and the
    /// XDMF names every dataset it points to.
    #[test]
    fn series_round_trip() {
        let dir = std::env::temp_dir().join(format!("grainsph-h5-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let base = dir.join("run");
        let pos = [[0.0, 1.0, 2.0], [3.0, 4.0, 5.5]];
        let vel = [[0.1, 0.2, 0.3], [-0.1, -0.2, -0.3]];
        let rho = [1500.0, 1510.25];
        let sig = [
            [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            [6.0, 5.0, 4.0, 3.0, 2.0, 1.0],
        ];
        {
            let mut w = SeriesWriter::create(&base, "{\"law\":\"x\"}").unwrap();
            for t in [0.0, 0.01] {
                w.write(&Frame {
                    time: t,
                    positions: &pos,
                    vectors: vec![("velocities", &vel)],
                    scalars: vec![("density", &rho)],
                    tensors: vec![("stress", &sig)],
                    ids: &[7, 3],
                    units: &[("velocities", "m/s"), ("stress", "Pa")],
                })
                .unwrap();
            }
        }
        let f = hdf5::File::open(base.with_extension("h5")).unwrap();
        let prov: VarLenUnicode = f.attr("provenance").unwrap().read_scalar().unwrap();
        assert_eq!(prov.as_str(), "{\"law\":\"x\"}");
        let g = f.group("frames/000001").unwrap();
        assert_eq!(g.attr("time").unwrap().read_scalar::<f64>().unwrap(), 0.01);
        assert_eq!(
            g.dataset("positions").unwrap().read_raw::<f64>().unwrap(),
            pos.as_flattened()
        );
        assert_eq!(
            g.dataset("stress").unwrap().read_raw::<f64>().unwrap(),
            sig.as_flattened()
        );
        assert_eq!(
            g.dataset("density").unwrap().read_raw::<f64>().unwrap(),
            rho
        );
        assert_eq!(g.dataset("id").unwrap().read_raw::<u64>().unwrap(), [7, 3]);
        let unit = |d: &str| -> String {
            let a: VarLenUnicode = g
                .dataset(d)
                .unwrap()
                .attr("units")
                .unwrap()
                .read_scalar()
                .unwrap();
            a.as_str().to_string()
        };
        assert_eq!(unit("positions"), "m");
        assert_eq!(unit("velocities"), "m/s");
        assert_eq!(unit("stress"), "Pa");
        assert_eq!(
            unit("density"),
            "1",
            "a field without a declared unit is dimensionless"
        );
        let x = std::fs::read_to_string(base.with_extension("xdmf")).unwrap();
        assert!(x.contains("run.h5:/frames/000001/id") && x.contains("NumberType=\"UInt\""));
        assert_eq!(x.matches("<Grid Name=\"t").count(), 2);
        assert!(x.contains("run.h5:/frames/000001/stress") && x.contains("Tensor6"));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn ragged_frame_is_rejected() {
        let dir = std::env::temp_dir().join(format!("grainsph-h5r-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut w = SeriesWriter::create(&dir.join("r"), "{}").unwrap();
        let err = w
            .write(&Frame {
                time: 0.5,
                positions: &[[0.0; 3]; 3],
                vectors: vec![],
                scalars: vec![("density", &[1.0, 2.0])],
                tensors: vec![],
                ids: &[],
                units: &[],
            })
            .unwrap_err();
        assert!(
            err.to_string()
                .contains("'density' has 2 entries, expected 3"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
