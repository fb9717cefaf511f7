//! The gas fields of an air run as a cell-centred series in HDF5 with an XDMF index on a
//! rectilinear grid, written beside the particle series at its frames: ParaView opens
//! `NAME-gas.xdmf` directly, Python reads `NAME-gas.h5` with h5py.
//!
//! Layout: root attributes `provenance` (JSON: the particle series' own), `ambient_pressure`
//! (Pa, the absolute pressure the gauge pressure is measured from) and `pressure_reference`
//! (text); group `/grid` with the node coordinates `x` (nx + 1), `y` (ny + 1), `z` (nz + 1), m,
//! and attribute `cells` (nx, ny, nz); group `/frames/NNNNNN` per particle frame with
//! attributes `time` (s, the particle frame's time) and `gas_time` (s, the time the gas
//! fields belong to) and datasets `pressure` (nz x ny x nx, Pa, gauge), `voidage`
//! (nz x ny x nx, 1) and `velocity` (nz x ny x nx x 3, m/s, x y z). Arrays are row-major with
//! x fastest: element (k, j, i) is the cell with lower corner (x_i, y_j, z_k). Every dataset
//! carries a `units` attribute.
//!
//! The XDMF index has one `3DRectMesh` grid per frame (`Dimensions` nz+1 ny+1 nx+1 nodes,
//! `VXVYVZ` geometry from `/grid`), its attributes `Center="Cell"`.

use super::particles::{h5err, keep_frames, text_attr};
use super::OutputError;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A rectilinear grid of `n[0] x n[1] x n[2]` cells of size `d` from the corner `lo`, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellGrid {
    /// Cells per axis.
    pub n: [usize; 3],
    /// Cell size per axis, m.
    pub d: [f64; 3],
    /// Lower corner, m.
    pub lo: [f64; 3],
}

impl CellGrid {
    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    /// Node coordinates along axis `a` (`n[a] + 1` of them), m.
    pub fn nodes(&self, a: usize) -> Vec<f64> {
        (0..=self.n[a])
            .map(|i| self.lo[a] + i as f64 * self.d[a])
            .collect()
    }
}

/// One frame of gas fields; each slice has one entry per cell, in cell order (x fastest,
/// then y, then z).
pub struct GasFrame<'a> {
    /// The particle frame's time, s.
    pub time: f64,
    /// The time the gas fields belong to, s (the end of the gas interval in progress).
    pub gas_time: f64,
    /// Gauge pressure, Pa.
    pub pressure: &'a [f64],
    /// Voidage (gas volume fraction).
    pub voidage: &'a [f64],
    /// Gas velocity at the cell centres, m/s.
    pub velocity: &'a [[f64; 3]],
}

/// Writes gas frames to `BASE.h5` and keeps `BASE.xdmf` current after every frame.
pub struct GasSeriesWriter {
    file: hdf5::File,
    h5_path: PathBuf,
    xdmf_path: PathBuf,
    grid: CellGrid,
    times: Vec<f64>,
}

impl GasSeriesWriter {
    /// Create `base.h5` and `base.xdmf` (overwriting) for fields on `grid`, recording
    /// `provenance` (JSON text) and the ambient pressure `ambient_pa` (Pa) the gauge
    /// pressure is measured from.
    pub fn create(
        base: &Path,
        grid: CellGrid,
        provenance: &str,
        ambient_pa: f64,
    ) -> Result<Self, OutputError> {
        let h5_path = base.with_extension("h5");
        let xdmf_path = base.with_extension("xdmf");
        let e = h5err(&h5_path);
        let file = hdf5::File::create(&h5_path).map_err(&e)?;
        text_attr(&file, "provenance", provenance, &h5_path)?;
        file.new_attr::<f64>()
            .shape(())
            .create("ambient_pressure")
            .map_err(&e)?
            .write_scalar(&ambient_pa)
            .map_err(&e)?;
        text_attr(
            &file,
            "pressure_reference",
            &format!("gauge: the datasets' pressure is above the ambient {ambient_pa} Pa"),
            &h5_path,
        )?;
        let g = file.create_group("grid").map_err(&e)?;
        let cells: Vec<u64> = grid.n.iter().map(|&k| k as u64).collect();
        g.new_attr::<u64>()
            .shape(3)
            .create("cells")
            .map_err(&e)?
            .write_raw(&cells)
            .map_err(&e)?;
        for (a, name) in ["x", "y", "z"].into_iter().enumerate() {
            let v = grid.nodes(a);
            let ds = g
                .new_dataset::<f64>()
                .shape(v.len())
                .create(name)
                .map_err(&e)?;
            ds.write_raw(&v).map_err(&e)?;
            text_attr(&ds, "units", "m", &h5_path)?;
        }
        file.create_group("frames").map_err(&e)?;
        file.flush().map_err(&e)?;
        drop((g, e));
        let w = GasSeriesWriter {
            file,
            h5_path,
            xdmf_path,
            grid,
            times: Vec::new(),
        };
        w.write_xdmf()?;
        Ok(w)
    }

    /// Reopen the gas series at `base.h5` to append to it, keeping its first `keep` frames
    /// and dropping any later ones (as [`super::particles::SeriesWriter::reopen`] does for
    /// the particle series); the file's grid must be `grid`. HDF5 does not reclaim the
    /// dropped frames' space (`h5repack` does).
    pub fn reopen(base: &Path, grid: CellGrid, keep: usize) -> Result<Self, OutputError> {
        let h5_path = base.with_extension("h5");
        let xdmf_path = base.with_extension("xdmf");
        let e = h5err(&h5_path);
        let bad = |msg: String| OutputError::Hdf5 {
            path: h5_path.clone(),
            msg,
        };
        let file = hdf5::File::open_rw(&h5_path).map_err(&e)?;
        let (frames, g) = match (file.group("frames"), file.group("grid")) {
            (Ok(f), Ok(g)) => (f, g),
            _ => return Err(bad("not a grainsph gas series (no /frames or /grid)".into())),
        };
        for (a, name) in ["x", "y", "z"].into_iter().enumerate() {
            let v: Vec<f64> = g.dataset(name).and_then(|d| d.read_raw()).map_err(&e)?;
            if v != grid.nodes(a) {
                return Err(bad(format!(
                    "grid/{name} is not the scene's air grid ({} nodes from {} m by {} m)",
                    grid.n[a] + 1,
                    grid.lo[a],
                    grid.d[a]
                )));
            }
        }
        keep_frames(&frames, keep, &h5_path, "gas series")?;
        let mut times = Vec::with_capacity(keep);
        for k in 0..keep {
            let fr = frames.group(&format!("{k:06}")).map_err(&e)?;
            times.push(fr.attr("time").and_then(|a| a.read_scalar()).map_err(&e)?);
        }
        file.flush().map_err(&e)?;
        drop((frames, g, e));
        let w = GasSeriesWriter {
            file,
            h5_path,
            xdmf_path,
            grid,
            times,
        };
        w.write_xdmf()?;
        Ok(w)
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.times.len()
    }

    /// Path of the HDF5 file.
    pub fn h5_path(&self) -> &Path {
        &self.h5_path
    }

    /// Path of the XDMF index.
    pub fn xdmf_path(&self) -> &Path {
        &self.xdmf_path
    }

    /// Close the file, reporting HDF5's close error.
    pub fn finish(self) -> Result<(), OutputError> {
        let e = h5err(&self.h5_path);
        self.file.flush().map_err(&e)?;
        self.file.close().map_err(&e)
    }

    /// Append a frame.
    pub fn write(&mut self, f: &GasFrame) -> Result<(), OutputError> {
        let n = self.grid.cells();
        for (field, got) in [
            ("pressure", f.pressure.len()),
            ("voidage", f.voidage.len()),
            ("velocity", f.velocity.len()),
        ] {
            if got != n {
                return Err(OutputError::Shape {
                    time: f.time,
                    field: field.into(),
                    got,
                    want: n,
                });
            }
        }
        let e = h5err(&self.h5_path);
        let g = self
            .file
            .group("frames")
            .map_err(&e)?
            .create_group(&format!("{:06}", self.times.len()))
            .map_err(&e)?;
        for (name, v) in [("time", f.time), ("gas_time", f.gas_time)] {
            g.new_attr::<f64>()
                .shape(())
                .create(name)
                .map_err(&e)?
                .write_scalar(&v)
                .map_err(&e)?;
        }
        let [nx, ny, nz] = self.grid.n;
        let put = |name: &str, shape: &[usize], flat: &[f64], units: &str| {
            let ds = g
                .new_dataset::<f64>()
                .shape(shape)
                .create(name)
                .map_err(&e)?;
            ds.write_raw(flat).map_err(&e)?;
            text_attr(&ds, "units", units, &self.h5_path)?;
            Ok::<_, OutputError>(ds)
        };
        put("pressure", &[nz, ny, nx], f.pressure, "Pa")?;
        put("voidage", &[nz, ny, nx], f.voidage, "1")?;
        let ds = put(
            "velocity",
            &[nz, ny, nx, 3],
            f.velocity.as_flattened(),
            "m/s",
        )?;
        text_attr(&ds, "components", "x y z", &self.h5_path)?;
        self.file.flush().map_err(&e)?;
        drop((ds, g, e));
        self.times.push(f.time);
        self.write_xdmf()
    }

    fn write_xdmf(&self) -> Result<(), OutputError> {
        let h5 = self
            .h5_path
            .file_name()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let [nx, ny, nz] = self.grid.n;
        let mut x = String::new();
        x.push_str("<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n<Domain>\n");
        x.push_str("<Grid Name=\"gas\" GridType=\"Collection\" CollectionType=\"Temporal\">\n");
        let item = |dims: String, path: String| {
            format!("<DataItem Dimensions=\"{dims}\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">{h5}:{path}</DataItem>")
        };
        for (k, t) in self.times.iter().enumerate() {
            let _ = writeln!(
                x,
                "<Grid Name=\"t{k}\" GridType=\"Uniform\">\n<Time Value=\"{t}\"/>"
            );
            let _ = writeln!(
                x,
                "<Topology TopologyType=\"3DRectMesh\" Dimensions=\"{} {} {}\"/>",
                nz + 1,
                ny + 1,
                nx + 1
            );
            let _ = writeln!(
                x,
                "<Geometry GeometryType=\"VXVYVZ\">\n{}\n{}\n{}\n</Geometry>",
                item(format!("{}", nx + 1), "/grid/x".into()),
                item(format!("{}", ny + 1), "/grid/y".into()),
                item(format!("{}", nz + 1), "/grid/z".into())
            );
            for (name, kind, dims) in [
                ("pressure", "Scalar", format!("{nz} {ny} {nx}")),
                ("velocity", "Vector", format!("{nz} {ny} {nx} 3")),
                ("voidage", "Scalar", format!("{nz} {ny} {nx}")),
            ] {
                let _ = writeln!(
                    x,
                    "<Attribute Name=\"{name}\" AttributeType=\"{kind}\" Center=\"Cell\">{}</Attribute>",
                    item(dims, format!("/frames/{k:06}/{name}"))
                );
            }
            x.push_str("</Grid>\n");
        }
        x.push_str("</Grid>\n</Domain>\n</Xdmf>\n");
        crate::output::atomic::write_file(&self.xdmf_path, x).map_err(|cause| OutputError::Io {
            path: self.xdmf_path.clone(),
            cause,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hdf5::types::VarLenUnicode;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("grainsph-gas-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    const GRID: CellGrid = CellGrid {
        n: [3, 2, 4],
        d: [0.01, 0.02, 0.005],
        lo: [0.0, -0.5, 0.1],
    };

    fn fields(s: f64) -> (Vec<f64>, Vec<f64>, Vec<[f64; 3]>) {
        let n = GRID.cells();
        let p = (0..n).map(|i| s * i as f64 - 3.5).collect();
        let phi = (0..n).map(|i| 0.4 + 0.01 * i as f64).collect();
        let u = (0..n).map(|i| [s * i as f64, -(i as f64), 0.5]).collect();
        (p, phi, u)
    }

    /// Written fields read back bit-exactly in the documented layout (x fastest), with the
    /// grid's node coordinates, both times, the provenance and a unit on every dataset; a
    /// reopened series keeps the first frames, drops the rest and appends after them.
    #[test]
    fn gas_series_round_trip_and_reopen() {
        let d = dir("rt");
        let base = d.join("run-gas");
        {
            let mut w = GasSeriesWriter::create(&base, GRID, "{\"law\":\"x\"}", 101325.0).unwrap();
            for (k, t) in [0.0, 0.02, 0.04].into_iter().enumerate() {
                let (p, phi, u) = fields(k as f64);
                w.write(&GasFrame {
                    time: t,
                    gas_time: t + 1e-4,
                    pressure: &p,
                    voidage: &phi,
                    velocity: &u,
                })
                .unwrap();
            }
            w.finish().unwrap();
        }
        let f = hdf5::File::open(base.with_extension("h5")).unwrap();
        let prov: VarLenUnicode = f.attr("provenance").unwrap().read_scalar().unwrap();
        assert_eq!(prov.as_str(), "{\"law\":\"x\"}");
        let z: Vec<f64> = f.dataset("grid/z").unwrap().read_raw().unwrap();
        assert_eq!(z.len(), 5);
        assert!((z[4] - 0.12).abs() < 1e-15);
        let g = f.group("frames/000002").unwrap();
        assert_eq!(g.attr("time").unwrap().read_scalar::<f64>().unwrap(), 0.04);
        assert_eq!(
            g.attr("gas_time").unwrap().read_scalar::<f64>().unwrap(),
            0.04 + 1e-4
        );
        let (p, phi, u) = fields(2.0);
        let ds = g.dataset("pressure").unwrap();
        assert_eq!(ds.shape(), [4, 2, 3]);
        assert_eq!(ds.read_raw::<f64>().unwrap(), p);
        assert_eq!(
            g.dataset("voidage").unwrap().read_raw::<f64>().unwrap(),
            phi
        );
        let v = g.dataset("velocity").unwrap();
        assert_eq!(v.shape(), [4, 2, 3, 3]);
        assert_eq!(v.read_raw::<f64>().unwrap(), u.as_flattened());
        // Element (k, j, i) of the 3-D array is cell i + nx (j + ny k).
        let a = ds.read_dyn::<f64>().unwrap();
        assert_eq!(a[[3usize, 1, 2].as_slice()], p[2 + 3 * (1 + 2 * 3)]);
        for (name, unit) in [("pressure", "Pa"), ("voidage", "1"), ("velocity", "m/s")] {
            let s: VarLenUnicode = g
                .dataset(name)
                .unwrap()
                .attr("units")
                .unwrap()
                .read_scalar()
                .unwrap();
            assert_eq!(s.as_str(), unit);
        }
        drop((a, ds, v, g, f));
        let x = std::fs::read_to_string(base.with_extension("xdmf")).unwrap();
        assert_eq!(
            x.matches("TopologyType=\"3DRectMesh\" Dimensions=\"5 3 4\"")
                .count(),
            3
        );
        assert!(x.contains("run-gas.h5:/frames/000002/velocity"));
        // Reopen keeping 2 frames, append one: frames 0, 1 and the new one.
        let mut w = GasSeriesWriter::reopen(&base, GRID, 2).unwrap();
        assert_eq!(w.frames(), 2);
        let (p, phi, u) = fields(9.0);
        w.write(&GasFrame {
            time: 0.05,
            gas_time: 0.05,
            pressure: &p,
            voidage: &phi,
            velocity: &u,
        })
        .unwrap();
        w.finish().unwrap();
        let f = hdf5::File::open(base.with_extension("h5")).unwrap();
        let mut names = f.group("frames").unwrap().member_names().unwrap();
        names.sort();
        assert_eq!(names, ["000000", "000001", "000002"]);
        let g = f.group("frames/000002").unwrap();
        assert_eq!(g.attr("time").unwrap().read_scalar::<f64>().unwrap(), 0.05);
        assert_eq!(g.dataset("pressure").unwrap().read_raw::<f64>().unwrap(), p);
        drop((g, f));
        // Another grid is refused, naming the axis.
        let mut other = GRID;
        other.n[1] = 3;
        let err = GasSeriesWriter::reopen(&base, other, 1).err().unwrap();
        assert!(err.to_string().contains("grid/y"), "{err}");
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn a_field_of_the_wrong_length_is_refused() {
        let d = dir("len");
        let mut w = GasSeriesWriter::create(&d.join("g"), GRID, "{}", 0.0).unwrap();
        let (p, _, u) = fields(1.0);
        let err = w
            .write(&GasFrame {
                time: 0.1,
                gas_time: 0.1,
                pressure: &p,
                voidage: &[0.5; 5],
                velocity: &u,
            })
            .unwrap_err();
        assert!(
            err.to_string()
                .contains("'voidage' has 5 entries, expected 24"),
            "{err}"
        );
        std::fs::remove_dir_all(&d).ok();
    }
}
