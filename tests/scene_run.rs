//! `grainsph run` end to end on small scenes with the shipped law (calibration/glass-200um.json):
//! every shipped example runs, a bed settles, a slit
//! discharge conserves mass at a steady rate, and a resumed run equals the uninterrupted one.

mod common;

use grainsph::scene::run::{run, RunOptions};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn law() -> PathBuf {
    root().join("calibration/glass-200um.json")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grainsph-run-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn opts(scene: &Path, out: &Path, set: &[&str]) -> RunOptions {
    RunOptions {
        scene: Some(scene.to_path_buf()),
        law: Some(law()),
        out: out.to_path_buf(),
        overrides: set.iter().map(|s| s.to_string()).collect(),
        quiet: true,
        no_figures: true,
        ..Default::default()
    }
}

/// Options resuming the run in `out` (quiet, no figures).
fn resume_opts(out: &Path) -> RunOptions {
    RunOptions {
        out: out.to_path_buf(),
        resume: true,
        quiet: true,
        no_figures: true,
        ..Default::default()
    }
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// Every shipped example builds and takes at least one step, with the mass balance exact
/// (masses are m0 times integer counts).
#[test]
fn every_shipped_example_runs_a_step() {
    let cases: [(&str, &[&str]); 15] = [
        (
            "hopper-2d.toml",
            &[
                "stages.settle.duration=\"10 us\"",
                "stages.discharge.duration=\"10 us\"",
            ],
        ),
        (
            "hopper.toml",
            &[
                "stages.settle.duration=\"10 us\"",
                "stages.discharge.duration=\"10 us\"",
            ],
        ),
        (
            "hopper-preview.toml",
            &[
                "stages.settle.duration=\"20 us\"",
                "stages.discharge.duration=\"20 us\"",
            ],
        ),
        ("pile.toml", &["stages.pour.t_end=\"0.1 ms\""]),
        ("pile-preview.toml", &["stages.pour.t_end=\"5 ms\""]),
        ("pile-2d.toml", &["stages.pour.t_end=\"2 ms\""]),
        ("pile-2d-dem.toml", &["stages.pour.t_end=\"2 ms\""]),
        (
            "pile-2d-freeze.toml",
            &[
                "stages.pour.t_end=\"2 ms\"",
                "stages.freeze.t_end=\"3 ms\"",
                "stages.rest.t_end=\"4 ms\"",
            ],
        ),
        (
            "heap-2d.toml",
            &[
                "stages.settle.duration=\"20 us\"",
                "stages.release.duration=\"20 us\"",
            ],
        ),
        (
            "silo-janssen.toml",
            &[
                "stages.settle.duration=\"20 us\"",
                "stages.rest.duration=\"20 us\"",
            ],
        ),
        (
            "silo-beverloo.toml",
            &[
                "stages.settle.duration=\"20 us\"",
                "stages.discharge.duration=\"20 us\"",
            ],
        ),
        (
            "drum-2d.toml",
            &[
                "stages.settle.duration=\"20 us\"",
                "stages.slow.duration=\"20 us\"",
                "stages.fast.duration=\"20 us\"",
            ],
        ),
        (
            "wedge-hopper.toml",
            &[
                "stages.settle.duration=\"20 us\"",
                "stages.discharge.duration=\"20 us\"",
            ],
        ),
        (
            "heap-cylinder.toml",
            &[
                "stages.settle.duration=\"20 us\"",
                "stages.release.duration=\"20 us\"",
            ],
        ),
        (
            "silo-cone.toml",
            &[
                "stages.settle.duration=\"20 us\"",
                "stages.discharge.duration=\"20 us\"",
            ],
        ),
    ];
    for (name, set) in cases {
        let out = tmp(name);
        let s = run(&opts(&root().join("examples").join(name), &out, set))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(s["steps"].as_u64().unwrap() >= 1, "{name}");
        let m = &s["mass_kg"];
        let total = f(&m["initial"]) + f(&m["poured"]);
        assert!(total > 0.0);
        assert!(f(&m["balance_error"]).abs() <= 1e-12 * total, "{name}: {m}");
        assert!(out.join("summary.json").is_file() && out.join("checkpoint.json").is_file());
        let _ = std::fs::remove_dir_all(&out);
    }
}

const SLIT: &str = r#"
name = "slit"
[grains]
diameter = "200 um"
density = "2500 kg/m3"
law = "law.json"
[resolution]
h0 = "1 mm"
[domain]
dimension = "2d"
min = [0.0, 0.0, 0.0]
max = ["20 mm", "1 mm", "30 mm"]
[geometry.hopper]
kind = "box"
min = [0.0, 0.0, "10 mm"]
max = ["20 mm", "1 mm", "30 mm"]
friction = 0.3
[geometry.slit]
kind = "slit_floor"
z = "10 mm"
x_min = 0.0
x_max = "20 mm"
center = "10 mm"
width = "6 mm"
gate = true
friction = 0.3
[sources.bed]
kind = "fill"
min = [0.0, 0.0, "10 mm"]
max = ["20 mm", "1 mm", "20 mm"]
packing = 0.6
[solver]
viscosity = { alpha = 0.1, beta = 0.0 }
[[stages]]
name = "discharge"
open = ["slit"]
duration = "60 ms"
[output]
interval = "5 ms"
fields = ["positions", "velocities", "density", "h", "stress", "strain", "mass"]
"#;

fn scene_file(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("scene.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// A 2D bed of 200 IPs over an open 6 mm slit: mass in the domain plus mass out equals the
/// initial mass exactly (masses are integer counts times m0), at every stage of the run.
#[test]
fn slit_scene_conserves_mass_exactly() {
    let dir = tmp("slit");
    let sc = scene_file(&dir, SLIT);
    let s = run(&opts(
        &sc,
        &dir.join("out"),
        &["stages.discharge.duration=\"5 ms\""],
    ))
    .unwrap();
    let m = &s["mass_kg"];
    let init = f(&m["initial"]);
    assert!(init > 0.0);
    assert!(
        (f(&m["in_domain"]) + f(&m["out"]) - init).abs() <= 1e-12 * init,
        "{m}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The same bed drains: material leaves, and over the middle of the discharge (20-80 % of the
/// discharged mass) the discharged mass is a straight line in time (R^2 > 0.95: a steady
/// rate, as a hopper's is by Beverloo's argument).
///
/// Regression: without the solver's tension cutoff (`sph::Tension::Cutoff`) the law's
/// tensile stress held the bed as an arch over the slit and 0 kg left.
#[test]
fn slit_discharge_is_steady() {
    let dir = tmp("slit-rate");
    let sc = scene_file(&dir, SLIT);
    let s = run(&opts(&sc, &dir.join("out"), &[])).unwrap();
    let init = f(&s["mass_kg"]["initial"]);
    let out = f(&s["discharge"]["discharged_kg"]);
    assert!(out > 0.2 * init, "only {out} of {init} kg discharged");
    let r = &s["discharge"]["rate"];
    assert!(f(&s["discharge_rate_kg_per_s"]) > 0.0);
    assert!(f(&r["r2"]) > 0.95, "{r}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run stopped at a checkpoint and resumed ends in exactly the state of the uninterrupted
/// run (bitwise: the solver's checkpoint restores everything, the runner its own counters).
#[test]
fn resumed_run_equals_uninterrupted() {
    let dir = tmp("resume");
    let sc = scene_file(&dir, SLIT);
    let set = ["stages.discharge.duration=\"4 ms\""];
    let a = dir.join("a");
    run(&opts(&sc, &a, &set)).unwrap();
    let b = dir.join("b");
    let mut o = opts(&sc, &b, &set);
    o.stop_at = Some(0.002);
    let stop = run(&o).unwrap();
    assert!(stop.get("stopped_at").is_some());
    run(&resume_opts(&b)).unwrap();
    let state = |d: &Path| -> Value {
        let v: Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("checkpoint.json")).unwrap())
                .unwrap();
        v["solver"]["state"].clone()
    };
    assert_eq!(state(&a), state(&b));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A checkpoint whose fields cannot belong to the scene's run is refused on `--resume` with
/// an error naming the checkpoint file and the field, before any work: a stage past the last
/// one, per-particle arrays of the wrong length, a wall list of another length, a negative
/// time, a snapshot list of another length, a duplicated particle id.
#[test]
fn a_corrupt_checkpoint_is_refused_naming_its_field() {
    let dir = tmp("badck");
    let sc = scene_file(&dir, SLIT);
    let b = dir.join("b");
    let mut o = opts(&sc, &b, &["stages.discharge.duration=\"4 ms\""]);
    o.stop_at = Some(0.002);
    run(&o).unwrap();
    let good: Value =
        serde_json::from_str(&std::fs::read_to_string(b.join("checkpoint.json")).unwrap()).unwrap();
    type Edit = fn(&mut Value);
    let cases: [(&str, Edit); 7] = [
        ("stage = 7", |v| v["stage"] = 7.into()),
        ("beyond any run's simulated time", |v| {
            v["solver"]["time"] = 1e300.into()
        }),
        ("d_prev has", |v| {
            v["solver"]["d_prev"].as_array_mut().unwrap().pop();
        }),
        ("walls_enabled has", |v| {
            v["solver"]["walls_enabled"]
                .as_array_mut()
                .unwrap()
                .push(true.into());
        }),
        ("time = -1", |v| v["solver"]["time"] = (-1.0).into()),
        ("snapshots_done has", |v| {
            v["snapshots_done"]
                .as_array_mut()
                .unwrap()
                .push(false.into());
        }),
        ("appears twice", |v| {
            let id0 = v["solver"]["state"]["id"][0].clone();
            v["solver"]["state"]["id"][1] = id0;
        }),
    ];
    for (want, edit) in cases {
        let mut v = good.clone();
        edit(&mut v);
        std::fs::write(
            b.join("checkpoint.json"),
            serde_json::to_string(&v).unwrap(),
        )
        .unwrap();
        let r = run(&resume_opts(&b));
        let e = r.expect_err(want).to_string();
        assert!(
            e.contains(want) && e.contains("checkpoint.json"),
            "{want}: {e}"
        );
    }
    // Far-behind bookkeeping (a fuzz_checkpoint case): a late time with the sample, frame and
    // checkpoint clocks at 0 is accepted, caught up at once (not one interval at a time), and
    // the run ends.
    let mut v = good.clone();
    v["solver"]["time"] = 1e8.into();
    for k in ["next_sample", "next_output", "next_checkpoint"] {
        v[k] = 0.0.into();
    }
    std::fs::write(b.join("checkpoint.json"), v.to_string()).unwrap();
    let s = run(&resume_opts(&b)).unwrap();
    assert!(f(&s["sim_time_s"]) >= 1e8, "{}", s["sim_time_s"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A small 2D bed on a floor settles: the stage ends because every IP stays slower than
/// 100 um/s for 5 ms (not at its cap), and the settled packing is the initial 0.60 within
/// 0.5 %. Why the initial one: the law carries no stress at E = 0, so the lattice is an
/// equilibrium whatever its density (above rho_0 = 0.559 rho_p of the shipped law); gravity adds the
/// strain that carries the overburden, rho g H ~ 150 Pa against a small-strain modulus of the
/// order of MPa (P(0.6) a / e0), a density change of order 1e-4.
#[test]
fn small_bed_settles_at_its_initial_packing() {
    let dir = tmp("settle");
    let text = SLIT
        .replace("gate = true", "gate = false")
        .replace(
            "[[stages]]\nname = \"discharge\"\nopen = [\"slit\"]\nduration = \"60 ms\"",
            "[[stages]]\nname = \"settle\"\nsettle_speed = \"100 um/s\"\nsettle_hold = \"5 ms\"\nduration = \"0.5 s\"",
        )
        .replace("width = \"6 mm\"", "width = \"6 mm\"\n");
    // A closed floor: no slit gap, so give the slit floor a gate kept closed.
    let text = text.replace("gate = false", "gate = true");
    let sc = scene_file(&dir, &text);
    let s = run(&opts(
        &sc,
        &dir.join("out"),
        &[
            "solver.viscosity={alpha = 1.0, beta = 0.0}",
            "output.snapshots=[\"0.45 s\"]",
        ],
    ))
    .unwrap();
    let t_end = f(&s["stages"][0]["end_time_s"]);
    // A snapshot the stages allow but the settled run never reached is said, not dropped.
    assert!(t_end < 0.45, "the bed settled only at {t_end} s");
    let missed = s["snapshots_missed"].as_array().unwrap();
    assert_eq!(missed.len(), 1, "{missed:?}");
    assert!(
        missed[0].as_str().unwrap().contains("0.45 s"),
        "{}",
        missed[0]
    );
    assert!(
        t_end < 0.5 - 1e-9,
        "hit the cap: max speed {}",
        s["solver"]["max_speed_final_m_per_s"]
    );
    assert!(f(&s["solver"]["max_speed_final_m_per_s"]) <= 1e-4);
    let ck: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/checkpoint.json")).unwrap())
            .unwrap();
    let rho: Vec<f64> = ck["solver"]["state"]["rho"]
        .as_array()
        .unwrap()
        .iter()
        .map(f)
        .collect();
    let packing = rho.iter().sum::<f64>() / rho.len() as f64 / 2500.0;
    assert!((packing / 0.60 - 1.0).abs() < 0.005, "packing {packing}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run's snapshot panels round-trip: the JSON next to each snapshot PNG holds one centre and
/// one h per IP of the run at that time, and `compare` lays two runs side by side as a PNG;
/// a folder without panels is an error that names it.
#[test]
fn snapshots_round_trip_into_a_side_by_side_figure() {
    let dir = tmp("compare");
    let text = SLIT.replace("[output]\n", "[output]\nsnapshots = [\"1 ms\"]\n");
    let sc = scene_file(&dir, &text);
    let mut o = opts(&sc, &dir.join("a"), &["stages.discharge.duration=\"2 ms\""]);
    o.no_figures = false;
    let s = run(&o).unwrap();
    let panel: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("a/snapshot-0.001s.json")).unwrap())
            .unwrap();
    let n = s["particles"].as_u64().unwrap() as usize;
    assert_eq!(panel["xz"].as_array().unwrap().len(), n);
    assert_eq!(panel["h"].as_array().unwrap().len(), n);
    let out = dir.join("cmp.png");
    grainsph::scene::run::compare(&[dir.join("a"), dir.join("a")], &out, "a twice").unwrap();
    assert_eq!(&std::fs::read(&out).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
    std::fs::create_dir_all(dir.join("empty")).unwrap();
    let e = grainsph::scene::run::compare(&[dir.join("empty")], &out, "").unwrap_err();
    assert!(e.to_string().contains("empty"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A small 2D pile poured onto a plate: averaged over the last 0.05 s (after a damped rest),
/// the plate's load (ghost forces plus the impulse of the IPs it reflects) equals the weight
/// of the material on the plate within 3 %. At rest this is exact; what is left is the pile's
/// momentum change over the window (creep of ~1 cm/s: M dv / (T W) ~ 0.01 / (9.81 x 0.05),
/// about 2 %).
#[test]
fn a_small_poured_pile_loads_the_plate_with_its_weight() {
    let dir = tmp("pile");
    let text = r#"
name = "pile2d"
seed = 3
[grains]
diameter = "200 um"
density = "2500 kg/m3"
law = "law.json"
[resolution]
h0 = "1.5 mm"
[domain]
dimension = "2d"
min = ["-40 mm", 0.0, 0.0]
max = ["40 mm", "1 mm", "60 mm"]
[geometry.plate]
kind = "plate"
center = [0.0, "0.5 mm", "20 mm"]
diameter = "40 mm"
friction = 0.5
[sources.exit]
kind = "pour"
center = [0.0, "0.5 mm", "35 mm"]
diameter = "6 mm"
speed = "0.4 m/s"
mass_rate = "3.6 kg/s"
packing = 0.6
stop = "0.06 s"
[[stages]]
name = "pour"
t_end = "0.12 s"
[[stages]]
name = "rest"
damping_time = "5 ms"
t_end = "0.2 s"
[[stages]]
name = "final"
t_end = "0.25 s"
"#;
    let sc = scene_file(&dir, text);
    // Frames every row period of the source (h0 / speed), as the pour emits its rows.
    let s = run(&opts(
        &sc,
        &dir.join("out"),
        &["output.interval=\"3.75 ms\""],
    ))
    .unwrap();
    let mb = &s["pile"]["mass_balance"];
    assert!(f(&s["pile"]["particles_on_plate"]) > 30.0, "{}", s["pile"]);
    assert!((f(&mb["mean_over_s"]) - 0.05).abs() < 1e-9, "{mb}");
    assert!(f(&mb["rel_error_mean"]).abs() < 0.03, "{mb}");
    // The radial surface the flank is fitted on is written for overlays: its top is the
    // pile's height H (both the top of the highest IP on the plate: its centre plus half its
    // spacing (m0/rho)^(1/d)/2), its radii are the
    // centres of h0 bins from the axis, the last one (partly past the plate's 20 mm edge)
    // within h0/2 of the edge.
    let csv = std::fs::read_to_string(s["pile"]["profile_csv"].as_str().unwrap()).unwrap();
    let rows: Vec<(f64, f64)> = csv
        .lines()
        .skip(1)
        .map(|l| {
            let (r, z) = l.split_once(',').unwrap();
            (r.parse().unwrap(), z.parse().unwrap())
        })
        .collect();
    assert!(
        csv.starts_with("r_m,z_surface_m\n") && rows.len() > 5,
        "{csv}"
    );
    let top = rows.iter().map(|x| x.1).fold(f64::MIN, f64::max);
    assert!(
        (top - f(&s["pile"]["height_m"])).abs() < 1e-12,
        "{top} vs {}",
        s["pile"]
    );
    assert!(
        rows.iter().all(|x| (0.0..=0.02 + 0.75e-3).contains(&x.0)),
        "{csv}"
    );
    // Every frame's stress is the evaluated state's, also in the frames written right after
    // the pour added IPs (the solver is rebuilt then): wherever IPs are compressed past
    // rho_0, some carry pressure. (A frame of unevaluated stress would be all zeros.)
    let rho0 = {
        use grainsph::law::ConstitutiveLaw;
        grainsph::law::LawFile::load_law(&law()).unwrap().rho_0()
    };
    let frames = series_frames(&dir.join("out/pile2d.h5"));
    let mut checked = 0;
    for (time, data) in &frames {
        let get = |n: &str| data.iter().find(|(d, _, _)| d == n).map(|x| &x.2);
        let (Some(rho), Some(p)) = (get("density"), get("pressure")) else {
            continue;
        };
        let compressed = rho.iter().filter(|r| **r > 1.001 * rho0).count();
        if compressed >= 5 {
            checked += 1;
            let loaded = p.iter().filter(|x| **x > 0.0).count();
            assert!(
                loaded > 0,
                "t = {time}: {compressed} IPs past rho_0, none loaded"
            );
        }
    }
    assert!(checked >= 20, "{checked} frames with compressed IPs");
    // H is the top of the highest IP on the plate: its centre plus half its own spacing
    // sqrt(m0/rho)/2 (the IPs carry the stream's packing in m0, so that is not h0/2 once they
    // have settled at the deposit's density: h0/2 would be 30-60 um off here). The last frame
    // precedes the end state by less than one output interval of a pile at rest (drift ~1 um),
    // hence 5 um.
    let (_, last) = frames.last().unwrap();
    let get = |n: &str| &last.iter().find(|(d, _, _)| d == n).unwrap().2;
    let (x, rho) = (get("positions"), get("density"));
    let m0 = f(&s["m0_kg"]);
    let top = (0..rho.len())
        .filter(|&i| x[3 * i].abs() <= 0.02 && x[3 * i + 2] >= 0.02)
        .map(|i| x[3 * i + 2] + 0.5 * (m0 / rho[i]).sqrt())
        .fold(f64::MIN, f64::max);
    assert!(
        (top - 0.02 - f(&s["pile"]["height_m"])).abs() < 5e-6,
        "{top} against H {}",
        s["pile"]["height_m"]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Bottom-row mean sigma_zz and the largest IP speed of every frame after t = 0 of a run's
/// HDF5 series.
fn bottom_stress_and_speed(h5: &Path) -> Vec<(f64, f64)> {
    let f = hdf5::File::open(h5).unwrap();
    let frames = f.group("frames").unwrap();
    let mut names = frames.member_names().unwrap();
    names.sort();
    let mut out = vec![];
    for n in names.iter().skip(1) {
        let g = frames.group(n).unwrap();
        let x: Vec<f64> = g.dataset("positions").unwrap().read_raw().unwrap();
        let v: Vec<f64> = g.dataset("velocities").unwrap().read_raw().unwrap();
        let s: Vec<f64> = g.dataset("stress").unwrap().read_raw().unwrap();
        let zmin = x.chunks(3).map(|p| p[2]).fold(f64::INFINITY, f64::min);
        let row: Vec<usize> = (0..x.len() / 3)
            .filter(|&i| x[3 * i + 2] < zmin + 1e-4)
            .collect();
        // Tensors as xx xy xz yy yz zz: zz is the sixth.
        let szz = row.iter().map(|&i| s[6 * i + 5]).sum::<f64>() / row.len() as f64;
        let vmax = v
            .chunks(3)
            .map(|c| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt())
            .fold(0.0, f64::max);
        out.push((szz, vmax));
    }
    out
}

/// A geostatic fill (`initial_state = "geostatic"`) starts at rest in the law's own state: a
/// closed 2D bed of 10 layers (20 x 10 mm, 200 IPs, the same IPs and mass as the lattice
/// fill) carries its weight at the floor from the first output on, sigma_zz of the bottom
/// row = g m0 (10 - 1/2) / dx within 5 % (the SPH floor row: the static column test's 2.3 %
/// holds away from the ends) at every frame of 20 ms without damping, and moves at least 3x
/// slower than the unstrained lattice fill, which must first strain under its weight and
/// rings (its floor stress swings by about +-12 % over the same frames).
#[test]
fn a_geostatic_fill_starts_at_rest_carrying_its_weight() {
    let dir = tmp("geostatic");
    let rest = SLIT.replace(
        "[[stages]]\nname = \"discharge\"\nopen = [\"slit\"]\nduration = \"60 ms\"",
        "[[stages]]\nname = \"rest\"\nduration = \"20 ms\"",
    );
    let geo = rest.replace(
        "packing = 0.6",
        "packing = 0.6\ninitial_state = \"geostatic\"",
    );
    assert_ne!(geo, rest);
    let mut res = vec![];
    for (name, text) in [("unstrained", &rest), ("geostatic", &geo)] {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        let sc = scene_file(&d, text);
        let s = run(&opts(&sc, &d.join("out"), &[])).unwrap();
        assert_eq!(f(&s["particles"]), 200.0);
        // Same IPs of the same m0 (kg per metre of depth in 2D) in both states.
        let m = f(&s["mass_kg"]["initial"]);
        assert!((m - 200.0 * 0.6 * 2500.0 * 1e-6).abs() < 1e-12, "mass {m}");
        res.push(bottom_stress_and_speed(&d.join("out/slit.h5")));
    }
    // 2D: m0 per metre of depth = packing rho_p dx dz, dx = dz = 1 mm.
    let m0 = 0.6 * 2500.0 * 1e-3 * 1e-3;
    let weight = 9.81 * m0 * 9.5 / 1e-3;
    let (u, g) = (&res[0], &res[1]);
    assert!(g.len() >= 4, "frames: {}", g.len());
    for (k, &(szz, _)) in g.iter().enumerate() {
        assert!(
            (szz / weight - 1.0).abs() < 0.05,
            "frame {k}: floor stress {szz} Pa against the weight {weight} Pa"
        );
    }
    let vmax = |r: &[(f64, f64)]| r.iter().map(|p| p.1).fold(0.0, f64::max);
    assert!(
        vmax(u) > 3.0 * vmax(g),
        "unstrained {} m/s, geostatic {} m/s",
        vmax(u),
        vmax(g)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A fill thinner than two IP spacings along an axis (h0 = 150 mm on a 100 mm x 40 mm block)
/// is refused before any work, naming the scene file and the source (not one IP of the
/// whole block's mass).
#[test]
fn a_fill_under_two_spacings_is_refused_naming_the_source() {
    let dir = tmp("tinyfill");
    let err = run(&opts(
        &root().join("examples/heap-2d.toml"),
        &dir.join("out"),
        &["resolution.h0=\"150 mm\""],
    ))
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("heap-2d.toml") && err.contains("sources.bed") && err.contains("h0"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The cost is estimated from the checked scene before anything is allocated: a resolution
/// no machine holds is refused outright (not a "capacity overflow" panic or an abort
/// allocating 1e12 bytes), a step count beyond the limit (a fixed step of 1e-15 s: 3e14 steps)
/// needs `--yes` and leaves no OUTDIR without it, and with it the run starts; every summary
/// carries the estimate.
#[test]
fn the_cost_is_estimated_and_beyond_the_limits_needs_consent() {
    let dir = tmp("estimate");
    let pile = root().join("examples/pile-preview.toml");
    let err = run(&opts(&pile, &dir.join("a"), &["resolution.h0=\"10 um\""]))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("pile-preview.toml") && err.contains("resolution") && err.contains("IPs"),
        "{err}"
    );
    let set = ["solver.dt_fixed=\"1e-15 s\""];
    let err = run(&opts(&pile, &dir.join("b"), &set)).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, grainsph::scene::run::RunError::TooLarge { .. })
            && msg.contains("3.00e14 steps")
            && msg.contains("--yes"),
        "{msg}"
    );
    assert!(!dir.join("b").exists());
    let mut o = opts(&pile, &dir.join("c"), &set);
    o.yes = true;
    o.stop_at = Some(1e-14);
    let s = run(&o).unwrap();
    assert!(s["stopped_at"].as_f64().is_some(), "{s}");
    // An ordinary run records its estimate: the preview's 0.106 kg/s for 0.15 s.
    let s = run(&opts(
        &pile,
        &dir.join("d"),
        &["stages.pour.t_end=\"2 ms\""],
    ))
    .unwrap();
    let e = &s["estimate"];
    let m0 = f(&s["m0_kg"]);
    let want = 0.106 * 0.15 / m0;
    assert!(
        (f(&e["ips_max"]) / want - 1.0).abs() < 0.05,
        "{e} vs {want}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Extreme sizes, each refused from the estimate before anything is allocated and
/// leaving no OUTDIR (not a "capacity overflow" panic in the lattice fill, nor an abort
/// allocating 1e12 bytes): a fill at h0 = 1 nm and `ip_count = 1e12` are beyond any machine,
/// and a `duration` of 1e9 s is a step count that needs `--yes`.
#[test]
fn extreme_sizes_are_refused_before_anything_is_allocated() {
    let dir = tmp("sizes");
    let heap = root().join("examples/heap-2d.toml");
    for (k, set) in [
        "resolution.h0=1e-9",
        "resolution={ ip_count = 1000000000000 }",
        "stages.release.duration=\"1e9 s\"",
    ]
    .iter()
    .enumerate()
    {
        let out = dir.join(format!("o{k}"));
        let err = run(&opts(&heap, &out, &[set])).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("heap-2d.toml"), "{set}: {msg}");
        if k < 2 {
            assert!(msg.contains("IPs"), "{set}: {msg}");
        } else {
            assert!(
                matches!(err, grainsph::scene::run::RunError::TooLarge { .. })
                    && msg.contains("steps")
                    && msg.contains("--yes"),
                "{set}: {msg}"
            );
        }
        assert!(!out.exists(), "{set}: OUTDIR created");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A scene without `output.checkpoint_interval` still checkpoints on a wall-time clock while
/// it runs (10 min by default; every step here), so a killed run is resumable: the checkpoint
/// appears before the run ends, and the interrupted run resumes to the end.
#[test]
fn a_run_without_an_interval_checkpoints_on_the_wall_clock() {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let dir = tmp("wallck");
    let out = dir.join("out");
    let mut o = opts(&root().join("examples/pile-preview.toml"), &out, &[]);
    let stop = Arc::new(AtomicBool::new(false));
    o.interrupt = Some(stop.clone());
    o.checkpoint_wall_s = Some(0.0);
    let h = std::thread::spawn(move || run(&o));
    let ck = out.join("checkpoint.json");
    let t0 = std::time::Instant::now();
    while !ck.exists() && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    stop.store(true, Ordering::Relaxed);
    let r = h.join().unwrap();
    assert!(
        matches!(r, Err(grainsph::scene::run::RunError::Interrupted { .. })),
        "the run ended before its first checkpoint: {r:?}"
    );
    let mut o = opts(&root().join("examples/pile-preview.toml"), &out, &[]);
    o.scene = None;
    o.resume = true;
    let s = run(&o).unwrap();
    assert!(
        (f(&s["sim_time_s"]) - 0.3).abs() < 1e-9,
        "{}",
        s["sim_time_s"]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// One frame of a series: its time and (dataset, shape, values) by dataset name.
type SeriesFrame = (f64, Vec<(String, Vec<usize>, Vec<f64>)>);

/// Every frame of the series at `h5`, in frame order.
fn series_frames(h5: &Path) -> Vec<SeriesFrame> {
    common::series_frame_groups(h5)
        .iter()
        .map(|fr| {
            let t: f64 = fr.attr("time").unwrap().read_scalar().unwrap();
            let mut ds = fr.member_names().unwrap();
            ds.sort();
            let data = ds
                .into_iter()
                .map(|d| {
                    let x = fr.dataset(&d).unwrap();
                    let v: Vec<f64> = if d == "id" {
                        x.read_raw::<u64>()
                            .unwrap()
                            .into_iter()
                            .map(|i| i as f64)
                            .collect()
                    } else {
                        x.read_raw::<f64>().unwrap()
                    };
                    (d, x.shape(), v)
                })
                .collect();
            (t, data)
        })
        .collect()
}

/// The summary with what legitimately differs between two runs of one scene removed: wall
/// times and what derives from them, the output folder in paths, the segment count.
fn comparable(mut s: Value, dir: &Path) -> Value {
    s.as_object_mut().unwrap().remove("particle_steps_per_s");
    s["provenance"]
        .as_object_mut()
        .unwrap()
        .remove("resumed_segments");
    fn strip_wall(v: &mut Value) {
        if let Some(o) = v.as_object_mut() {
            o.retain(|k, _| !k.starts_with("wall_") && !k.contains("wall_s"));
            o.values_mut().for_each(strip_wall);
        }
    }
    strip_wall(&mut s);
    let text = serde_json::to_string(&s)
        .unwrap()
        .replace(&dir.display().to_string(), "OUT");
    serde_json::from_str(&text).unwrap()
}

/// A run interrupted twice and resumed, the second time from an older checkpoint than the
/// series has frames for (a run killed after writing frames past its last checkpoint), then
/// resumed once more after it finished, writes the summary of the uninterrupted run (wall
/// times aside: stream frames, clamp, rebuild and penetration counters cover the whole run)
/// and one series holding the uninterrupted run's frames bit for bit: no overlapping or
/// empty segments. With and without air: with air the gas series beside it likewise holds
/// the uninterrupted run's gas frames (count, times, values) bit for bit; without air no gas
/// file is written.
#[test]
fn a_resumed_run_writes_the_uninterrupted_summary_and_series() {
    let cases: [(&str, &[&str], [f64; 2]); 2] = [
        (
            "hopper-preview.toml",
            &[
                "stages.settle.duration=\"20 ms\"",
                "stages.discharge.duration=\"0.1 s\"",
            ],
            [0.06, 0.09],
        ),
        (
            "hopper-air-preview.toml",
            &[
                "stages.settle.duration=\"20 ms\"",
                "stages.discharge.duration=\"60 ms\"",
            ],
            [0.045, 0.07],
        ),
    ];
    for (file, set, stops) in cases {
        let dir = tmp(&format!("resume-all-{file}"));
        let sc = root().join("examples").join(file);
        let a = dir.join("a");
        let sa = run(&opts(&sc, &a, set)).unwrap();
        let b = dir.join("b");
        let mut o = opts(&sc, &b, set);
        o.stop_at = Some(stops[0]);
        run(&o).unwrap();
        let older = std::fs::read(b.join("checkpoint.json")).unwrap();
        let resume = |stop: Option<f64>| {
            run(&RunOptions {
                stop_at: stop,
                ..resume_opts(&b)
            })
            .unwrap()
        };
        resume(Some(stops[1]));
        // Killed after frames past its checkpoint: the older checkpoint is the last one.
        std::fs::write(b.join("checkpoint.json"), &older).unwrap();
        let sb = resume(None);
        let name = sa["scene"].as_str().unwrap().to_string();
        let frames_a = series_frames(&a.join(format!("{name}.h5")));
        assert!(frames_a.len() >= 4, "{file}: {} frames", frames_a.len());
        assert!(sa["stream"]["frames"].as_u64().unwrap() >= 2, "{file}");
        // Where the wall time went, over all segments: every stage, and the frames,
        // checkpoints and snapshots inside them.
        for s in [&sa, &sb] {
            let ws = &s["wall_split_s"];
            let st = ws["stages"].as_object().unwrap();
            let names: Vec<&str> = s["stages"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x["name"].as_str().unwrap())
                .collect();
            assert_eq!(
                st.keys().map(|k| k.as_str()).collect::<Vec<_>>().len(),
                names.len()
            );
            assert!(names.iter().all(|n| st.contains_key(*n)), "{ws}");
            let in_stages: f64 = st.values().map(f).sum();
            let parts = f(&ws["output"]) + f(&ws["checkpoint"]) + f(&ws["snapshots"]);
            assert!(parts >= 0.0 && parts <= in_stages, "{ws}");
            assert!(
                in_stages <= f(&s["wall_time_s"]) * (1.0 + 1e-9),
                "{ws} {}",
                s["wall_time_s"]
            );
            let fr: f64 = s["wall_fractions"]["stages"]
                .as_object()
                .unwrap()
                .values()
                .map(f)
                .sum();
            assert!(fr > 0.0 && fr <= 1.0 + 1e-9, "{}", s["wall_fractions"]);
        }
        assert_eq!(comparable(sa.clone(), &a), comparable(sb, &b), "{file}");
        let again = resume(None);
        assert_eq!(comparable(sa.clone(), &a), comparable(again, &b), "{file}");
        // One particle series, and with air one gas series beside it (none without air:
        // no gas file of any kind, nor a gas entry in the outputs).
        let air = sa.get("air").is_some();
        for dir in [&a, &b] {
            let mut files: Vec<_> = std::fs::read_dir(dir)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
                .filter(|n| n.ends_with(".h5") || n.ends_with(".xdmf"))
                .collect();
            files.sort();
            let want = if air {
                vec![
                    format!("{name}-gas.h5"),
                    format!("{name}-gas.xdmf"),
                    format!("{name}.h5"),
                    format!("{name}.xdmf"),
                ]
            } else {
                vec![format!("{name}.h5"), format!("{name}.xdmf")]
            };
            assert_eq!(files, want, "{file}");
        }
        assert_eq!(sa["outputs"].get("gas_series").is_some(), air, "{file}");
        let mut series = vec![String::new()];
        if air {
            series.push("-gas".into());
        }
        for sfx in series {
            // The resumed run's series (particles; with air the gas too) holds the
            // uninterrupted run's frames bit for bit: the same count, times and values.
            let h5 = format!("{name}{sfx}.h5");
            let fa = series_frames(&a.join(&h5));
            let fb = series_frames(&b.join(&h5));
            assert_eq!(fa.len(), frames_a.len(), "{file} {h5}");
            assert_eq!(
                fa.iter().map(|f| f.0).collect::<Vec<_>>(),
                fb.iter().map(|f| f.0).collect::<Vec<_>>(),
                "{file} {h5}: frame times"
            );
            assert!(fa == fb, "{file} {h5}");
            let xdmf = format!("{name}{sfx}.xdmf");
            assert_eq!(
                std::fs::read_to_string(a.join(&xdmf)).unwrap(),
                std::fs::read_to_string(b.join(&xdmf)).unwrap(),
                "{file} {xdmf}"
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// The typed summary: a `summary.json` written by a real short run reads into `Summary`
/// (through `SummaryFile`, as the sweep reads it) and writes back the same JSON value; the
/// run's own `Outcome` is that summary. A slit scene (stream, discharge, repose angles), a
/// plate scene (pile) and a released block (heaps), so every optional section is present in
/// one of them.
#[test]
fn a_written_summary_reads_back_as_the_typed_summary() {
    use grainsph::scene::run::{run_scene, Outcome};
    use grainsph::scene::summary::{Summary, SummaryFile};
    let cases: [(&str, &[&str], &str); 3] = [
        (
            "hopper-preview.toml",
            &[
                "stages.settle.duration=\"5 ms\"",
                "stages.discharge.duration=\"30 ms\"",
            ],
            "discharge",
        ),
        (
            "pile-preview.toml",
            &["stages.pour.t_end=\"20 ms\""],
            "pile",
        ),
        (
            "heap-2d.toml",
            &[
                "resolution.h0=\"5 mm\"",
                "stages.settle.duration=\"1 ms\"",
                "stages.release.duration=\"5 ms\"",
            ],
            "heaps",
        ),
    ];
    for (name, set, section) in cases {
        let out = tmp(&format!("typed-{name}"));
        let o = run_scene(&opts(&root().join("examples").join(name), &out, set))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let Outcome::Finished(ran) = o else {
            panic!("{name}: the run stopped early")
        };
        let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
        let written: Value = serde_json::from_str(&text).unwrap();
        assert!(written.get(section).is_some(), "{name}: no {section}");
        let typed = Summary::from_value(written.clone())
            .unwrap_or_else(|e| panic!("{name}: not a Summary: {e}"));
        assert_eq!(
            typed.to_value(),
            written,
            "{name}: the round trip changed the JSON"
        );
        assert_eq!(ran.to_value(), written, "{name}");
        match SummaryFile::read(&out).unwrap() {
            SummaryFile::Finished(s) => assert_eq!(*s, typed, "{name}"),
            SummaryFile::Failed(_) => panic!("{name}: read as a failure"),
        }
        let _ = std::fs::remove_dir_all(&out);
    }
}
