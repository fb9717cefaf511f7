//! `grainsph sweep`: argument parsing, the product of variants, the observed-order formulas
//! on analytic sequences, an end-to-end sweep (thread split independence, a failing variant
//! as a row, the finest variant), and the solver presets.

use grainsph::scene;
use grainsph::sweep::order::{fit_against_finest, three_level};
use grainsph::sweep::{parse_vary, sweep, variants, SweepOptions};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grainsph-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn vary_lists_split_outside_brackets_and_quotes() {
    let (k, v) = parse_vary("solver.courant=0.1, 0.2,0.3").unwrap();
    assert_eq!(k, "solver.courant");
    assert_eq!(v, ["0.1", "0.2", "0.3"]);
    let (_, v) = parse_vary("domain.gravity=[0.0, 0.0, -9.81],[0.0,0.0,-1e6]").unwrap();
    assert_eq!(v, ["[0.0, 0.0, -9.81]", "[0.0,0.0,-1e6]"]);
    let (_, v) = parse_vary("stages.discharge.duration=\"0.1 s\",'a,b'").unwrap();
    assert_eq!(v, ["\"0.1 s\"", "'a,b'"]);
    assert!(parse_vary("solver.courant").is_err());
    assert!(parse_vary("solver.courant=0.1,,0.2").is_err());
}

#[test]
fn the_product_has_one_variant_per_combination_with_distinct_names() {
    let vary = vec![
        parse_vary("resolution.h0=0.005,0.004,0.0033").unwrap(),
        parse_vary("solver.courant=0.1,0.3").unwrap(),
        parse_vary("solver.dt_fixed=none,2e-6").unwrap(),
    ];
    let vs = variants(&vary, &["a.b=1".to_string()]);
    assert_eq!(vs.len(), 3 * 2 * 2);
    let mut names: Vec<&str> = vs.iter().map(|v| v.name.as_str()).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), 12);
    // The first key varies slowest; `none` is no override; fixed overrides come first.
    assert_eq!(
        vs[0].overrides,
        ["a.b=1", "resolution.h0=0.005", "solver.courant=0.1"]
    );
    assert_eq!(vs[1].overrides.last().unwrap(), "solver.dt_fixed=2e-6");
    assert_eq!(vs[11].name, "h0-0.0033_courant-0.3_dt_fixed-2e-6");
}

/// A variant's folder is a plain name inside OUTDIR whatever the key and value say: a
/// separator, `..` or a control character in either becomes `_` or stays inside one name.
#[test]
fn variant_folders_stay_inside_the_output_folder() {
    let out = Path::new("/tmp/grainsph-sweep-out");
    for arg in [
        "x/../../../tmp/evil=1",
        "a.b\\..\\c=2",
        "name=../../victim,/abs,..",
        "s.d\u{7}x=1",
    ] {
        let vary = vec![parse_vary(arg).unwrap()];
        for v in variants(&vary, &[]) {
            let dir = out.join(&v.name);
            assert_eq!(dir.parent(), Some(out), "{arg}: {}", v.name);
            assert!(
                !v.name.contains('/') && !v.name.contains('\\') && v.name != "..",
                "{arg}: {}",
                v.name
            );
            assert!(
                !v.name.chars().any(|c| c.is_control()),
                "{arg}: {:?}",
                v.name
            );
        }
    }
}

/// f = 1 + 0.3 h^2 at h = 4, 2, 1 gives p = 2 exactly, the Richardson value is 1; unequal
/// ratios (Celik's iteration) recover p = 1.5 for f = 2 - h^1.5; alternating differences are
/// flagged as not monotone.
#[test]
fn three_level_orders_of_analytic_sequences() {
    let f = |h: f64| 1.0 + 0.3 * h * h;
    let t = three_level([(4.0, f(4.0)), (2.0, f(2.0)), (1.0, f(1.0))]).unwrap();
    assert!((t.p - 2.0).abs() < 1e-12, "{}", t.p);
    assert!(t.monotone);
    assert!((t.extrapolated.unwrap() - 1.0).abs() < 1e-12);
    let g = |h: f64| 2.0 - h.powf(1.5);
    let t = three_level([(5.0, g(5.0)), (3.3, g(3.3)), (2.5, g(2.5))]).unwrap();
    assert!((t.p - 1.5).abs() < 1e-9, "{}", t.p);
    let t = three_level([(4.0, 1.0), (2.0, 2.0), (1.0, 1.5)]).unwrap();
    assert!(!t.monotone);
    // Levels not refined, or a zero difference: no estimate.
    assert!(three_level([(1.0, 1.0), (2.0, 2.0), (4.0, 3.0)]).is_none());
    assert!(three_level([(4.0, 1.0), (2.0, 1.0), (1.0, 1.0)]).is_none());
}

/// |f - f_finest| = h^2 exactly when the finest level carries the limit: the fit gives 2.
#[test]
fn fit_against_the_finest_recovers_a_power_law() {
    let lv: Vec<(f64, f64)> = [8.0, 4.0, 2.0, 1.0]
        .iter()
        .map(|&h: &f64| (h, 3.0 + h * h))
        .chain(std::iter::once((1e-9, 3.0)))
        .collect();
    assert!((fit_against_finest(&lv).unwrap() - 2.0).abs() < 1e-9);
    assert!(fit_against_finest(&lv[3..]).is_none());
}

const SLIT: &str = r#"
name = "slit"
[grains]
diameter = "200 um"
density = "2500 kg/m3"
law = "LAW"
[resolution]
h0 = "2 mm"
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
width = "8 mm"
gate = true
friction = 0.3
[sources.bed]
kind = "fill"
min = [0.0, 0.0, "10 mm"]
max = ["20 mm", "1 mm", "20 mm"]
packing = 0.6
[solver]
courant = 0.3
[[stages]]
name = "discharge"
open = ["slit"]
duration = "20 ms"
[output]
interval = "5 ms"
"#;

fn slit_scene(dir: &Path) -> PathBuf {
    let law = root().join("calibration/glass-200um.json");
    let p = dir.join("slit.toml");
    std::fs::write(&p, SLIT.replace("LAW", &law.display().to_string())).unwrap();
    p
}

/// Two Courant numbers by two gravities, one of them beyond the watchdog (1e6 m/s^2).
const TWO_BY_TWO: [&str; 2] = [
    "solver.courant=0.3,0.15",
    "domain.gravity=[0.0, 0.0, -9.81],[0.0, 0.0, -1.0e6]",
];

fn opts(scene: PathBuf, out: PathBuf, vary: &[&str], jobs: usize) -> SweepOptions {
    SweepOptions {
        scene,
        vary: vary.iter().map(|v| parse_vary(v).unwrap()).collect(),
        out,
        jobs,
        quiet: true,
        ..Default::default()
    }
}

/// Two Courant numbers and a variant under 1e6 m/s^2 gravity (falling 10 mm through the
/// open slit it would pass 140 m/s, beyond the watchdog's 100 m/s): the failing variant is a row with its
/// diagnosis and checkpoint, the finest is the smaller Courant number, and running two
/// variants at once with one thread each gives the same steps and results as one at a time
/// (the solver is bit-for-bit independent of the thread count).
#[test]
fn a_small_sweep_tabulates_fails_gracefully_and_does_not_depend_on_jobs() {
    let dir = tmp("e2e");
    let sc = slit_scene(&dir);
    let vary = TWO_BY_TWO;
    let a = sweep(&opts(sc.clone(), dir.join("a"), &vary, 1)).unwrap();
    let b = sweep(&opts(sc, dir.join("b"), &vary, 2)).unwrap();
    let rows = |s: &serde_json::Value| s["rows"].as_array().unwrap().clone();
    let (ra, rb) = (rows(&a), rows(&b));
    assert_eq!(ra.len(), 4);
    for (x, y) in ra.iter().zip(&rb) {
        assert_eq!(x["status"], y["status"]);
        assert_eq!(x["metrics"]["steps"], y["metrics"]["steps"]);
        assert_eq!(x["metrics"]["discharged_kg"], y["metrics"]["discharged_kg"]);
        assert_eq!(
            x["metrics"]["discharge_curve"],
            y["metrics"]["discharge_curve"]
        );
    }
    let failed: Vec<&serde_json::Value> = ra.iter().filter(|r| r["status"] == "unstable").collect();
    assert_eq!(failed.len(), 2, "{ra:?}");
    for r in &failed {
        assert!(!r["diagnosis"].as_str().unwrap().is_empty());
        assert!(Path::new(r["failure_checkpoint"].as_str().unwrap()).is_file());
    }
    assert_eq!(
        a["finest"].as_str().unwrap(),
        "courant-0.15_gravity-_0.0_0.0_-9.81_"
    );
    let csv = std::fs::read_to_string(dir.join("a/sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4);
    assert!(dir.join("a/sweep.md").is_file() && dir.join("a/sweep.json").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A sweep whose every variant fails (both under 1e6 m/s^2 gravity) is an error naming the
/// count and the first diagnosis, with the tables still written (not an exit status of 0).
#[test]
fn a_sweep_where_every_variant_fails_is_an_error() {
    let dir = tmp("allfail");
    let sc = slit_scene(&dir);
    let vary = [
        "solver.courant=0.3,0.15",
        "domain.gravity=[0.0, 0.0, -1.0e6]",
    ];
    let err = sweep(&opts(sc, dir.join("a"), &vary, 1)).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, grainsph::sweep::SweepError::AllFailed { n: 2, .. }),
        "{msg}"
    );
    assert!(msg.contains("courant-0.3"), "{msg}");
    assert!(dir.join("a/sweep.json").is_file() && dir.join("a/sweep.csv").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

fn hopper_with(solver: &str, resolution: &str) -> String {
    let text = std::fs::read_to_string(root().join("examples/hopper-preview.toml")).unwrap();
    text.replace("h0 = \"5 mm\"\n", resolution).replace(
        "[solver]\nintegrator = \"leapfrog\"\ncourant = 0.3\n",
        &format!("[solver]\n{solver}"),
    )
}

/// Presets fill the keys the scene does not give; the file's keys and `--set` win.
#[test]
fn presets_apply_below_the_explicit_keys() {
    let dir = tmp("preset");
    let p = root().join("examples/preset-test.toml");
    let load = |text: &str, set: &[&str]| {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        scene::load_str(text, &p, &set)
    };
    let _ = dir;
    // No h0, no courant, no integrator in the file: all from the preset.
    let t = hopper_with("preset = \"publication\"\n", "");
    let l = load(&t, &[]).unwrap();
    assert!((l.scene.resolution.h0.unwrap().si - 1.67e-3).abs() < 1e-12);
    assert_eq!(l.scene.solver.courant, 0.2);
    assert_eq!(l.scene.solver.integrator, scene::Integrator::Leapfrog);
    // The file's courant wins over the preset, --set over both.
    let t = hopper_with("preset = \"publication\"\ncourant = 0.15\n", "");
    assert_eq!(load(&t, &[]).unwrap().scene.solver.courant, 0.15);
    assert_eq!(
        load(&t, &["solver.courant=0.25"])
            .unwrap()
            .scene
            .solver
            .courant,
        0.25
    );
    // An explicit ip_count keeps the preset's h0 out.
    let t = hopper_with("preset = \"preview\"\n", "ip_count = 500\n");
    let l = load(&t, &[]).unwrap();
    assert!(l.scene.resolution.h0.is_none());
    assert_eq!(l.scene.resolution.ip_count, Some(500));
    // A preset given by --set only.
    let t = hopper_with("", "");
    let l = load(&t, &["solver.preset=preview"]).unwrap();
    assert!((l.scene.resolution.h0.unwrap().si - 4e-3).abs() < 1e-12);
    // Unknown names and scenes without a kind are refused, naming the key.
    let e = load(&hopper_with("preset = \"fast\"\n", ""), &[]).unwrap_err();
    assert!(e.to_string().contains("solver.preset") && e.to_string().contains("fast"));
    let block = std::fs::read_to_string(root().join("examples/stability/block.toml")).unwrap();
    let e = load(&block, &["solver.preset=preview"]).unwrap_err();
    assert!(e.to_string().contains("solver.preset"), "{e}");
}

/// A sweep split for a cluster job array: `--list` prints each variant's exact `grainsph run`
/// command; running half of them by those commands and the other half with `--only K`, then
/// `--reuse`, gives the table of a sweep run in one go (same statuses, steps, discharge
/// curves), without running any variant again (each summary.json is left as it was,
/// the unstable ones included).
#[test]
fn a_job_array_of_listed_commands_assembles_the_same_table() {
    use std::process::Command;
    let dir = tmp("array");
    let sc = slit_scene(&dir);
    let vary = TWO_BY_TWO;
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_grainsph"));
    let out = dir.join("array");
    let sweep_cmd = |extra: &[&str]| {
        let mut c = Command::new(&bin);
        c.arg("sweep").arg(&sc).arg("-o").arg(&out).arg("--quiet");
        for v in vary {
            c.args(["--vary", v]);
        }
        c.args(extra);
        c.output().unwrap()
    };
    let listed = sweep_cmd(&["--list"]);
    assert!(listed.status.success());
    let lines: Vec<Vec<String>> = String::from_utf8(listed.stdout)
        .unwrap()
        .lines()
        .map(|l| l.split('\t').map(|s| s.to_string()).collect())
        .collect();
    assert_eq!(lines.len(), 4);
    assert!(!out.join(&lines[0][1]).exists(), "--list runs nothing");
    let path = format!(
        "{}:{}",
        bin.parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    for (k, l) in lines.iter().enumerate() {
        assert_eq!(l[0], k.to_string());
        if k % 2 == 0 {
            // The printed command, as a job script would run it.
            Command::new("bash")
                .args(["-c", &l[2]])
                .env("PATH", &path)
                .status()
                .unwrap();
        } else {
            sweep_cmd(&["--only", &l[0]]);
        }
        assert!(out.join(&l[1]).join("summary.json").is_file(), "{l:?}");
    }
    let stamp = |name: &str| {
        std::fs::metadata(out.join(name).join("summary.json"))
            .unwrap()
            .modified()
            .unwrap()
    };
    let before: Vec<_> = lines.iter().map(|l| stamp(&l[1])).collect();
    let bad = sweep_cmd(&["--only", "4"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("numbered 0 to 3"));
    let assembled = sweep_cmd(&["--reuse"]);
    assert!(
        assembled.status.success(),
        "{}",
        String::from_utf8_lossy(&assembled.stderr)
    );
    let after: Vec<_> = lines.iter().map(|l| stamp(&l[1])).collect();
    assert_eq!(before, after, "--reuse ran a variant again");
    let a: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    let b = sweep(&opts(sc, dir.join("direct"), &vary, 1)).unwrap();
    let rows = |s: &serde_json::Value| s["rows"].as_array().unwrap().clone();
    let (ra, rb) = (rows(&a), rows(&b));
    assert_eq!(ra.len(), 4);
    for (x, y) in ra.iter().zip(&rb) {
        assert_eq!(x["status"], y["status"]);
        assert_eq!(x["metrics"]["steps"], y["metrics"]["steps"]);
        assert_eq!(
            x["metrics"]["discharge_curve"],
            y["metrics"]["discharge_curve"]
        );
    }
    assert_eq!(a["finest"], b["finest"]);
    let _ = std::fs::remove_dir_all(&dir);
}
