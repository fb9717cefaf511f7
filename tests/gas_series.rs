//! The gas series of an air run (`NAME-gas.h5` + `NAME-gas.xdmf`) against the solver's own gas
//! state: the air preview (340 IPs, air grid 40 x 2 x 100) run 20 ms of settle and 60 ms of
//! discharge, stopped at four of its frame times and resumed each time. A stop writes a
//! checkpoint at the state of the frame written at that step, so the checkpoint's `air` (the
//! coupling's `AirState`: pressure, voidage and face velocities as the solver holds them) is
//! the gas state that frame must hold. Checked: through the hdf5 crate, every frame's time is
//! the particle frame's, and the stopped frames' pressure and voidage are the solver's bit for
//! bit, their cell-centred velocity the mean of the solver's two face velocities along each
//! axis (to round-off); through VTK's own XDMF reader (ParaView's, from the PyPI `vtk` wheel
//! `make deps` puts in `target/vtk-venv`), every array of every frame is the HDF5 file's, the
//! grid's nodes give the solver's cell centres in the solver's cell order, and the stopped
//! frames hold the solver's state. Without the venv the VTK test says so and passes, except
//! under `CI=true`, where it fails.

mod common;

use grainsph::scene::run::{run, RunOptions};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The solver's gas state at a stop: the checkpoint's solver time and `air` state.
struct Stop {
    time: f64,
    air: Value,
}

/// The run (output folder, scene name) and its stops.
struct Fixture {
    out: PathBuf,
    name: String,
    stops: Vec<Stop>,
}

const STOPS: [f64; 3] = [0.0, 0.04, 0.06];

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let out = std::env::temp_dir().join(format!("grainsph-gas-series-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let base = RunOptions {
            out: out.clone(),
            quiet: true,
            no_figures: true,
            ..Default::default()
        };
        let read_stop = || {
            let ck: Value = serde_json::from_str(
                &std::fs::read_to_string(out.join("checkpoint.json")).unwrap(),
            )
            .unwrap();
            Stop {
                time: ck["solver"]["time"].as_f64().unwrap(),
                air: ck["air"].clone(),
            }
        };
        let mut stops = vec![];
        for (k, &t) in STOPS.iter().enumerate() {
            let o = if k == 0 {
                RunOptions {
                    scene: Some(root().join("examples/hopper-air-preview.toml")),
                    law: Some(root().join("calibration/glass-200um.json")),
                    overrides: vec![
                        "stages.settle.duration=\"20 ms\"".into(),
                        "stages.discharge.duration=\"60 ms\"".into(),
                        "output.interval=\"20 ms\"".into(),
                    ],
                    stop_at: Some(t),
                    ..base.clone()
                }
            } else {
                RunOptions {
                    resume: true,
                    stop_at: Some(t),
                    ..base.clone()
                }
            };
            run(&o).unwrap();
            stops.push(read_stop());
        }
        let s = run(&RunOptions {
            resume: true,
            ..base.clone()
        })
        .unwrap();
        stops.push(read_stop());
        let name = s["scene"].as_str().unwrap().to_string();
        // The summary lists the gas series beside the particle series.
        assert_eq!(
            s["outputs"]["gas_series"].as_str().unwrap(),
            out.join(format!("{name}-gas.h5")).display().to_string()
        );
        assert_eq!(
            s["outputs"]["gas_xdmf"].as_str().unwrap(),
            out.join(format!("{name}-gas.xdmf")).display().to_string()
        );
        Fixture { out, name, stops }
    })
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The solver's cell-centred velocity from its face velocities (`AirState::u`, faces of
/// component a on an (n + e_a) array, axis 0 fastest): the mean of each cell's two faces
/// along each axis, computed here independently of the writer.
fn centred(air: &Value) -> Vec<[f64; 3]> {
    let n: Vec<usize> = air["cells"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    let u: Vec<Vec<f64>> = (0..3).map(|a| floats(&air["u"][a])).collect();
    let mut out = vec![];
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let mut v = [0.0; 3];
                for (a, va) in v.iter_mut().enumerate() {
                    let mut m = [n[0], n[1], n[2]];
                    m[a] += 1;
                    let at = |c: [usize; 3]| c[0] + m[0] * (c[1] + m[1] * c[2]);
                    let mut hi = [i, j, k];
                    hi[a] += 1;
                    *va = 0.5 * (u[a][at([i, j, k])] + u[a][at(hi)]);
                }
                out.push(v);
            }
        }
    }
    out
}

/// One gas frame read back: time, gas time, pressure, voidage, velocity (flat, x y z per cell).
struct GasFrame {
    time: f64,
    gas_time: f64,
    p: Vec<f64>,
    phi: Vec<f64>,
    u: Vec<f64>,
}

/// The frame groups of the series at `h5`, in frame order.
fn frame_groups(h5: &Path) -> Vec<hdf5::Group> {
    let f = hdf5::File::open(h5).unwrap();
    let g = f.group("frames").unwrap();
    let mut names = g.member_names().unwrap();
    names.sort();
    names.iter().map(|n| g.group(n).unwrap()).collect()
}

fn frames(h5: &Path) -> Vec<GasFrame> {
    frame_groups(h5)
        .iter()
        .map(|fr| {
            let ds = |d: &str| fr.dataset(d).unwrap().read_raw::<f64>().unwrap();
            GasFrame {
                time: fr.attr("time").unwrap().read_scalar().unwrap(),
                gas_time: fr.attr("gas_time").unwrap().read_scalar().unwrap(),
                p: ds("pressure"),
                phi: ds("voidage"),
                u: ds("velocity"),
            }
        })
        .collect()
}

fn particle_times(h5: &Path) -> Vec<f64> {
    frame_groups(h5)
        .iter()
        .map(|fr| fr.attr("time").unwrap().read_scalar().unwrap())
        .collect()
}

/// Assert that `got` (flat velocity) is the solver's cell-centred velocity to round-off: the
/// same two-term mean, so at most one rounding of a sum of two doubles apart.
fn assert_velocity(got: &[f64], air: &Value, what: &str) {
    let want = centred(air);
    assert_eq!(got.len(), 3 * want.len(), "{what}");
    let scale = want
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    for (c, w) in want.iter().enumerate() {
        for a in 0..3 {
            let d = (got[3 * c + a] - w[a]).abs();
            assert!(
                d <= 1e-15 * scale,
                "{what}: cell {c} u[{a}] {} against {}",
                got[3 * c + a],
                w[a]
            );
        }
    }
}

#[test]
fn gas_frames_hold_the_solvers_gas_state_at_the_particle_frames() {
    let fx = fixture();
    let gas = frames(&fx.out.join(format!("{}-gas.h5", fx.name)));
    let times = particle_times(&fx.out.join(format!("{}.h5", fx.name)));
    // One gas frame per particle frame, at the same times: t = 0, 20, ..., 80 ms.
    assert_eq!(gas.len(), times.len());
    assert_eq!(gas.len(), 5, "{times:?}");
    for (g, t) in gas.iter().zip(&times) {
        assert_eq!(g.time, *t);
    }
    let mut seen_flow = false;
    for st in &fx.stops {
        let k = gas
            .iter()
            .position(|g| g.time == st.time)
            .unwrap_or_else(|| panic!("no gas frame at the stop t = {}", st.time));
        let g = &gas[k];
        let what = format!("frame {k} (t = {})", g.time);
        assert_eq!(g.p, floats(&st.air["p"]), "{what}: pressure");
        assert_eq!(g.phi, floats(&st.air["phi"]), "{what}: voidage");
        assert_velocity(&g.u, &st.air, &what);
        // The fields belong to the end of the gas interval in progress (the frame time
        // before the first interval).
        let want_gas_time = if st.air["started"].as_bool().unwrap() {
            st.air["t_b"].as_f64().unwrap()
        } else {
            g.time
        };
        assert_eq!(g.gas_time, want_gas_time, "{what}");
        assert!(g.gas_time >= g.time, "{what}");
        if k == 0 {
            // Before the first step: the gas as built, at rest, pressure 0, voidage 1.
            assert!(g.p.iter().all(|&p| p == 0.0) && g.phi.iter().all(|&v| v == 1.0));
        } else {
            // During the discharge: a bed in the voidage, a pressure field, moving gas.
            let pmax = g.p.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let phimin = g.phi.iter().fold(1.0f64, |m, &v| m.min(v));
            let umax = g.u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(
                pmax > 1.0 && phimin < 0.6 && umax > 1e-3,
                "{what}: {pmax} {phimin} {umax}"
            );
            seen_flow = true;
        }
    }
    assert!(seen_flow);
    assert_eq!(fx.stops.last().unwrap().time, gas.last().unwrap().time);
}

/// Reads every time step of an XDMF file with vtkXdmfReader; prints one JSON object per step:
/// {"time", "class", "dims", "x", "y", "z" (node coordinates), "centres" (vtkCellCenters, in
/// VTK's cell order), "cells": {name: [[components]...]}}.
const READER: &str = r#"
import json, sys
from vtkmodules.vtkIOXdmf2 import vtkXdmfReader
from vtkmodules.vtkFiltersCore import vtkCellCenters
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as P
r = vtkXdmfReader()
r.SetFileName(sys.argv[1])
r.UpdateInformation()
times = list(r.GetOutputInformation(0).Get(P.TIME_STEPS()) or [])
for t in times:
    r.UpdateTimeStep(t)
    out = r.GetOutputDataObject(0)
    cd = out.GetCellData()
    cells = {}
    for i in range(cd.GetNumberOfArrays()):
        a = cd.GetArray(i)
        v = vtk_to_numpy(a)
        cells[a.GetName()] = [list(map(float, row)) if v.ndim > 1 else [float(row)] for row in v]
    cc = vtkCellCenters()
    cc.SetInputData(out)
    cc.Update()
    centres = vtk_to_numpy(cc.GetOutput().GetPoints().GetData()).tolist()
    print(json.dumps({"time": t, "class": out.GetClassName(), "dims": list(out.GetDimensions()),
        "x": vtk_to_numpy(out.GetXCoordinates()).tolist(),
        "y": vtk_to_numpy(out.GetYCoordinates()).tolist(),
        "z": vtk_to_numpy(out.GetZCoordinates()).tolist(),
        "centres": centres, "cells": cells}))
"#;

#[test]
fn paraview_reads_the_gas_series_on_the_solvers_grid() {
    let Some(py) = common::vtk_python() else {
        let msg = "VTK's XDMF reader (target/vtk-venv, `make deps`) is missing";
        assert!(std::env::var("CI").map_or(true, |v| v != "true"), "{msg}");
        eprintln!("skipped: {msg}");
        return;
    };
    let fx = fixture();
    let script = fx.out.join("read_gas_xdmf.py");
    std::fs::write(&script, READER).unwrap();
    let o = Command::new(&py)
        .arg(&script)
        .arg(fx.out.join(format!("{}-gas.xdmf", fx.name)))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let steps: Vec<Value> = String::from_utf8(o.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let gas = frames(&fx.out.join(format!("{}-gas.h5", fx.name)));
    assert_eq!(steps.len(), gas.len(), "VTK sees every frame");
    // The solver's grid, from the summary's air report.
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(fx.out.join("summary.json")).unwrap())
            .unwrap();
    let g = &s["air"]["grid"];
    let n: Vec<usize> = g["cells"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    let (lo, d) = (floats(&g["lo_m"]), floats(&g["cell_size_m"]));
    assert_eq!(n, [40, 2, 100]);
    let cells = n[0] * n[1] * n[2];
    let rows = |v: &Value| -> Vec<Vec<f64>> { v.as_array().unwrap().iter().map(floats).collect() };
    for (step, h5) in steps.iter().zip(&gas) {
        assert_eq!(step["time"].as_f64().unwrap(), h5.time);
        assert_eq!(step["class"], "vtkRectilinearGrid");
        let dims: Vec<usize> = step["dims"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        assert_eq!(dims, [n[0] + 1, n[1] + 1, n[2] + 1], "nodes per axis");
        // Node coordinates: lo + i d (to the rounding of that product and sum).
        for (a, key) in ["x", "y", "z"].into_iter().enumerate() {
            let x = floats(&step[key]);
            for (i, xi) in x.iter().enumerate() {
                let want = lo[a] + i as f64 * d[a];
                assert!((xi - want).abs() <= 1e-15 * (lo[a].abs() + n[a] as f64 * d[a]));
            }
        }
        // VTK's cell c is the solver's cell c = i + nx (j + ny k), centred at lo + (i + 1/2) d.
        let centres = rows(&step["centres"]);
        assert_eq!(centres.len(), cells);
        for (c, x) in centres.iter().enumerate() {
            let idx = [c % n[0], (c / n[0]) % n[1], c / (n[0] * n[1])];
            for a in 0..3 {
                let want = lo[a] + (idx[a] as f64 + 0.5) * d[a];
                assert!(
                    (x[a] - want).abs() <= 1e-12 * d[a],
                    "cell {c} axis {a}: {} against {want}",
                    x[a]
                );
            }
        }
        // Every array as VTK reads it is the file's, value for value.
        let p = rows(&step["cells"]["pressure"]);
        let phi = rows(&step["cells"]["voidage"]);
        let u = rows(&step["cells"]["velocity"]);
        assert_eq!((p.len(), phi.len(), u.len()), (cells, cells, cells));
        for c in 0..cells {
            assert_eq!(p[c], [h5.p[c]], "t = {} cell {c} pressure", h5.time);
            assert_eq!(phi[c], [h5.phi[c]], "t = {} cell {c} voidage", h5.time);
            assert_eq!(
                u[c],
                h5.u[3 * c..3 * c + 3],
                "t = {} cell {c} velocity",
                h5.time
            );
        }
        // And at the stops, the solver's own state.
        if let Some(st) = fx.stops.iter().find(|st| st.time == h5.time) {
            let flat = |v: &[Vec<f64>]| -> Vec<f64> { v.iter().flatten().copied().collect() };
            assert_eq!(flat(&p), floats(&st.air["p"]));
            assert_eq!(flat(&phi), floats(&st.air["phi"]));
            assert_velocity(&flat(&u), &st.air, &format!("VTK t = {}", h5.time));
        }
    }
}
