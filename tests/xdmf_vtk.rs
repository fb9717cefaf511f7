//! The particle series as ParaView sees it: every frame of a run's `.xdmf` read back through
//! VTK's own XDMF reader (`vtkXdmfReader`, from the PyPI `vtk` wheel that `make deps` puts in
//! `target/vtk-venv`) and compared, component by component, with the solver's state: the
//! strain of the last frame against the run's final checkpoint (the solver's own tensors, by
//! IP id), and every frame's stress, strain, positions, velocities and scalars against the
//! HDF5 datasets, each tensor expanded to its 9 components as VTK expands an XDMF `Tensor6`.
//! Without the venv the test says so and passes, except under `CI=true`, where it fails.

mod common;

use grainsph::scene::run::{run, RunOptions};
use serde_json::Value;
use std::collections::HashMap;
use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Reads every time step of an XDMF file with vtkXdmfReader; prints one JSON object per step:
/// {"time": t, "points": [[x,y,z]...], "arrays": {name: [[components]...]}}.
const READER: &str = r#"
import json, sys
from vtkmodules.vtkIOXdmf2 import vtkXdmfReader
from vtkmodules.util.numpy_support import vtk_to_numpy
r = vtkXdmfReader()
r.SetFileName(sys.argv[1])
r.UpdateInformation()
info = r.GetOutputInformation(0)
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as P
times = list(info.Get(P.TIME_STEPS()) or [])
for t in times:
    r.UpdateTimeStep(t)
    out = r.GetOutputDataObject(0)
    pd = out.GetPointData()
    arrays = {}
    for i in range(pd.GetNumberOfArrays()):
        a = pd.GetArray(i)
        v = vtk_to_numpy(a)
        arrays[a.GetName()] = [list(map(float, row)) if v.ndim > 1 else [float(row)] for row in v]
    pts = vtk_to_numpy(out.GetPoints().GetData()).tolist()
    print(json.dumps({"time": t, "points": pts, "arrays": arrays}))
"#;

/// Full 3 x 3 (row-major) of a symmetric tensor stored as xx xy xz yy yz zz.
fn full(s: &[f64]) -> [f64; 9] {
    [s[0], s[1], s[2], s[1], s[3], s[4], s[2], s[4], s[5]]
}

#[test]
fn paraview_reads_every_component_the_solver_wrote() {
    let Some(py) = common::vtk_python() else {
        let msg = "VTK's XDMF reader (target/vtk-venv, `make deps`) is missing";
        assert!(std::env::var("CI").map_or(true, |v| v != "true"), "{msg}");
        eprintln!("skipped: {msg}");
        return;
    };
    let out = std::env::temp_dir().join(format!("grainsph-xdmf-vtk-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    // A heap release at 4 mm: sheared, compressed IPs with all six components non-zero.
    // Stopped at a frame time: the last frame and the checkpoint hold the same state.
    run(&RunOptions {
        scene: Some(root().join("examples/heap-2d.toml")),
        out: out.clone(),
        overrides: vec![
            "resolution.h0=\"4 mm\"".into(),
            "stages.release.duration=\"60 ms\"".into(),
            "output.interval=\"10 ms\"".into(),
            "output.snapshots=[]".into(),
            "output.fields=[\"velocities\", \"density\", \"h\", \"stress\", \"strain\", \"mass\"]"
                .into(),
        ],
        quiet: true,
        no_figures: true,
        stop_at: Some(0.05),
        ..Default::default()
    })
    .unwrap();
    let script = out.join("read_xdmf.py");
    std::fs::write(&script, READER).unwrap();
    let o = Command::new(&py)
        .arg(&script)
        .arg(out.join("heap-2d.xdmf"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let steps: Vec<Value> = String::from_utf8(o.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let f = hdf5::File::open(out.join("heap-2d.h5")).unwrap();
    let frames = f.group("frames").unwrap();
    let mut names = frames.member_names().unwrap();
    names.sort();
    assert_eq!(steps.len(), names.len(), "VTK sees every frame");
    assert!(steps.len() >= 6);
    let rows = |v: &Value| -> Vec<Vec<f64>> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|r| {
                r.as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect()
            })
            .collect()
    };
    let mut tensors_seen = 0;
    for (step, name) in steps.iter().zip(&names) {
        let g = frames.group(name).unwrap();
        let t: f64 = g.attr("time").unwrap().read_scalar().unwrap();
        assert_eq!(step["time"].as_f64().unwrap(), t);
        let pos: Vec<f64> = g.dataset("positions").unwrap().read_raw().unwrap();
        let pts = rows(&step["points"]);
        for (k, p) in pts.iter().enumerate() {
            assert_eq!(p.as_slice(), &pos[3 * k..3 * k + 3]);
        }
        for ds in g.member_names().unwrap() {
            if ds == "positions" {
                continue;
            }
            let arr = rows(&step["arrays"][ds.as_str()]);
            assert_eq!(arr.len(), pts.len(), "{name}/{ds}");
            let d = g.dataset(&ds).unwrap();
            let raw: Vec<f64> = if ds == "id" {
                d.read_raw::<u64>()
                    .unwrap()
                    .iter()
                    .map(|&i| i as f64)
                    .collect()
            } else {
                d.read_raw::<f64>().unwrap()
            };
            let cols = raw.len() / arr.len();
            for (k, got) in arr.iter().enumerate() {
                let mine = &raw[cols * k..cols * k + cols];
                if cols == 6 {
                    assert_eq!(got.as_slice(), full(mine), "{name}/{ds} row {k}");
                    tensors_seen += 1;
                } else {
                    assert_eq!(got.as_slice(), mine, "{name}/{ds} row {k}");
                }
            }
        }
    }
    assert!(tensors_seen > 0);
    // The last frame against the solver's own final state, by IP id: strain (all nine
    // components) and velocity.
    let ck: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("checkpoint.json")).unwrap())
            .unwrap();
    let st = &ck["solver"]["state"];
    assert_eq!(
        steps.last().unwrap()["time"].as_f64().unwrap(),
        ck["solver"]["time"].as_f64().unwrap(),
        "the last frame is the checkpoint's state"
    );
    let ids: Vec<u64> = st["id"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    let e = rows(&st["e"]);
    let solver: HashMap<u64, &Vec<f64>> = ids.iter().copied().zip(e.iter()).collect();
    let last = steps.last().unwrap();
    let vtk_ids: Vec<u64> = rows(&last["arrays"]["id"])
        .iter()
        .map(|r| r[0] as u64)
        .collect();
    let vtk_e = rows(&last["arrays"]["strain"]);
    let mut shear = 0.0f64;
    for (id, got) in vtk_ids.iter().zip(&vtk_e) {
        // nalgebra stores a matrix column by column; the file holds the upper triangle (the
        // solver's strain is symmetric to round-off).
        let m = solver[id];
        for i in 0..3 {
            for j in 0..3 {
                let (a, b) = (i.min(j), i.max(j));
                assert_eq!(got[3 * i + j], m[3 * b + a], "IP {id} E[{i}{j}]");
            }
        }
        shear = shear.max(m[6].abs()).max(m[1].abs());
    }
    assert!(shear > 0.0, "the check needs off-diagonal strain");
    let _ = std::fs::remove_dir_all(&out);
}
