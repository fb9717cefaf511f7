//! Fuzz targets, one per parser: atom dump, local (contact) dump with the ingest that joins it
//! to the atoms, time series, deck and engine log, samples CSV, law file (loaded, then evaluated), scene TOML
//! and run checkpoint (`--resume`). Each mutates a real input (tests/fixtures, calibration/,
//! examples/, a checkpoint the runner writes) in 1-4 places (lines deleted, duplicated,
//! swapped, truncated, a word or a JSON leaf replaced by a hostile value: 0, -1, 1e300, nan,
//! 99999999999999, an empty word, a `${var}` reference) and asserts that the parser returns a
//! value or an error, never a panic, an abort or a hang.
//!
//! `make test` runs 48 cases per target with a fixed seed (a few seconds). Longer runs:
//! `make fuzz` (PROPTEST_CASES=2000, random seed; time per target in the README "Reliability").
//! proptest prints the smallest failing input and its seed.

use grainsph::dem::dump::{DumpReader, Frame};
use grainsph::dem::homogenise::{discover, ingest, IngestOptions};
use grainsph::law::{AnyLaw, ClampCounts, ConstitutiveLaw};
use grainsph::scene::run::{run, RunOptions};
use nalgebra::Matrix3;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use serde_json::Value;
use std::io::Read;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn fixture(name: &str) -> String {
    let p = root().join("tests/fixtures/dem/runs/lig_iso").join(name);
    let mut s = String::new();
    if name.ends_with(".gz") {
        flate2::read::GzDecoder::new(std::fs::File::open(&p).unwrap())
            .read_to_string(&mut s)
            .unwrap();
    } else {
        s = std::fs::read_to_string(&p).unwrap();
    }
    s
}

/// The first `n` frames of a dump's text (frames start at `ITEM: TIMESTEP`).
fn first_frames(text: &str, n: usize) -> String {
    let mut out = String::new();
    let mut seen = 0;
    for l in text.lines() {
        if l.starts_with("ITEM: TIMESTEP") {
            seen += 1;
            if seen > n {
                break;
            }
        }
        out.push_str(l);
        out.push('\n');
    }
    out
}

fn scratch(target: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grainsph-fuzz-{}-{target}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// 48 cases with a fixed seed unless PROPTEST_CASES / PROPTEST_RNG_SEED say otherwise.
fn runner() -> TestRunner {
    let mut c = Config::default();
    if std::env::var_os("PROPTEST_CASES").is_none() {
        c.cases = 48;
    }
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        c.rng_seed = RngSeed::Fixed(20261217);
    }
    c.failure_persistence = None;
    TestRunner::new(c)
}

const HOSTILE: [&str; 16] = [
    "0",
    "-1",
    "1e300",
    "-1e300",
    "nan",
    "inf",
    "99999999999999",
    "18446744073709551616",
    "",
    "x",
    "1.5",
    "-0",
    "${dt}",
    "ITEM:",
    "1e-300",
    "\u{0}",
];

/// One text mutation: (what, which line, which word or byte, which hostile value).
type Edit = (u8, u32, u32, u8);

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop::collection::vec((0u8..7, any::<u32>(), any::<u32>(), 0u8..16), 1..5)
}

/// Apply text mutations; a quarter of them aim at header lines (`ITEM:` lines and the line
/// after each, table and key lines), where the parsers' decisions are.
fn mutate_text(text: &str, eds: &[Edit]) -> String {
    let mut lines: Vec<String> = text.lines().map(|l| l.to_string()).collect();
    for &(op, li, wi, hv) in eds {
        if lines.is_empty() {
            break;
        }
        let headers: Vec<usize> = (0..lines.len())
            .filter(|&k| {
                let h = |s: &str| {
                    s.starts_with("ITEM")
                        || s.starts_with('[')
                        || s.starts_with('#')
                        || s.contains('=')
                };
                h(&lines[k]) || (k > 0 && h(&lines[k - 1]))
            })
            .collect();
        let k = if li % 4 == 0 && !headers.is_empty() {
            headers[(li / 4) as usize % headers.len()]
        } else {
            li as usize % lines.len()
        };
        let hostile = HOSTILE[hv as usize % HOSTILE.len()];
        match op {
            0 => {
                lines.remove(k);
            }
            1 => {
                let l = lines[k].clone();
                lines.insert(k, l);
            }
            2 => {
                let mut w: Vec<String> = lines[k].split(' ').map(|s| s.to_string()).collect();
                let j = wi as usize % w.len();
                w[j] = hostile.to_string();
                lines[k] = w.join(" ");
            }
            3 => {
                lines.truncate(k + 1);
                let l = &mut lines[k];
                let mut cut = wi as usize % (l.len() + 1);
                while !l.is_char_boundary(cut) {
                    cut -= 1;
                }
                l.truncate(cut);
            }
            4 => {
                let l = &mut lines[k];
                if !l.is_empty() {
                    let mut b = l.clone().into_bytes();
                    let j = wi as usize % b.len();
                    b[j] = b[j].wrapping_add((hv + 1) * 7) & 0x7f;
                    *l = String::from_utf8_lossy(&b).to_string();
                }
            }
            5 => {
                if k + 1 < lines.len() {
                    lines.swap(k, k + 1);
                }
            }
            _ => lines.insert(k, hostile.to_string()),
        }
    }
    lines.join("\n") + "\n"
}

/// Replace, remove or duplicate one leaf or element of a JSON value, on a path chosen by `at`.
fn mutate_json(v: &mut Value, at: &[u32], hv: u8, op: u8) {
    let mut cur = v;
    for (depth, &a) in at.iter().enumerate() {
        let last = depth + 1 == at.len();
        let n = match cur {
            Value::Object(o) => o.len(),
            Value::Array(x) => x.len(),
            _ => 0,
        };
        if n == 0 {
            break;
        }
        let j = a as usize % n;
        let stop = last || {
            let child = match &*cur {
                Value::Object(o) => o.values().nth(j),
                Value::Array(x) => x.get(j),
                _ => None,
            };
            !matches!(child, Some(Value::Object(_)) | Some(Value::Array(_)))
        };
        if stop {
            let hostile = match hv % 8 {
                0 => Value::from(0),
                1 => Value::from(-1),
                2 => Value::from(1e300),
                3 => Value::from(-1e300),
                4 => Value::from(99999999999999u64),
                5 => Value::Null,
                6 => Value::from("x"),
                _ => Value::from(7),
            };
            match cur {
                Value::Object(o) => {
                    let key = o.keys().nth(j).unwrap().clone();
                    match op % 3 {
                        0 => {
                            o.remove(&key);
                        }
                        _ => {
                            o.insert(key, hostile);
                        }
                    }
                }
                Value::Array(x) => match op % 3 {
                    0 => {
                        x.remove(j);
                    }
                    1 => {
                        let e = x[j].clone();
                        x.push(e);
                    }
                    _ => x[j] = hostile,
                },
                _ => {}
            }
            return;
        }
        cur = match cur {
            Value::Object(o) => o.values_mut().nth(j).unwrap(),
            Value::Array(x) => &mut x[j],
            _ => unreachable!(),
        };
    }
}

fn json_edits() -> impl Strategy<Value = Vec<(Vec<u32>, u8, u8)>> {
    prop::collection::vec(
        (prop::collection::vec(any::<u32>(), 1..7), 0u8..8, 0u8..3),
        1..4,
    )
}

/// Read every frame of the dump at `p` (an error ends it).
fn read_dump(p: &Path) {
    if let Ok(mut r) = DumpReader::open(p) {
        let mut f = Frame::default();
        while let Ok(true) = r.next_frame(&mut f) {
            let _ = (f.n_rows(), f.col("x"));
        }
    }
}

#[test]
fn fuzz_atom_dump() {
    let d = scratch("atoms");
    let seed = first_frames(&fixture("atoms.dump.gz"), 2);
    runner()
        .run(&edits(), |eds| {
            let p = d.join("atoms.dump");
            std::fs::write(&p, mutate_text(&seed, &eds)).unwrap();
            read_dump(&p);
            Ok(())
        })
        .unwrap();
    let _ = std::fs::remove_dir_all(&d);
}

/// The contact dump read on its own, and ingested with the atoms and the deck (the join by
/// step and atom id, Love-Weber).
#[test]
fn fuzz_local_dump_and_ingest() {
    let d = scratch("contacts");
    let seed = first_frames(&fixture("contacts.dump.gz"), 2);
    let atoms = first_frames(&fixture("atoms.dump.gz"), 2);
    let deck = fixture("in.lig_iso");
    runner()
        .run(&edits(), |eds| {
            let run_dir = d.join("lig_iso");
            let _ = std::fs::remove_dir_all(&run_dir);
            std::fs::create_dir_all(&run_dir).unwrap();
            let p = run_dir.join("contacts.dump");
            std::fs::write(&p, mutate_text(&seed, &eds)).unwrap();
            read_dump(&p);
            std::fs::write(run_dir.join("atoms.dump"), &atoms).unwrap();
            std::fs::write(run_dir.join("in.lig_iso"), &deck).unwrap();
            if let Ok(src) = discover(std::slice::from_ref(&run_dir)) {
                let _ = ingest(src, &IngestOptions::default());
            }
            Ok(())
        })
        .unwrap();
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn fuzz_time_series() {
    let d = scratch("ts");
    let seed = fixture("pressure.avetime");
    runner()
        .run(&edits(), |eds| {
            let p = d.join("pressure.avetime");
            std::fs::write(&p, mutate_text(&seed, &eds)).unwrap();
            let _ = grainsph::dem::timeseries::read(&p);
            Ok(())
        })
        .unwrap();
    let _ = std::fs::remove_dir_all(&d);
}

/// Decks (one with variables, `$x`, `${name}`, `$(expr)` and equal-style arithmetic) and the
/// engine log that echoes a deck's commands (read in its place when present).
#[test]
fn fuzz_deck() {
    let vars = root().join("tests/fixtures/dem/vars/lig_vars");
    let seeds = [
        fixture("in.lig_iso"),
        std::fs::read_to_string(vars.join("in.lig_vars")).unwrap(),
    ];
    let log = std::fs::read_to_string(vars.join("log.liggghts")).unwrap();
    let path = Path::new("in.fuzz");
    runner()
        .run(&(0usize..3, edits()), |(k, eds)| {
            if k < 2 {
                let _ = grainsph::dem::deck::Deck::parse(&mutate_text(&seeds[k], &eds), path);
            } else {
                let _ = grainsph::dem::deck::Deck::parse_log(
                    &mutate_text(&log, &eds),
                    Path::new("log.liggghts"),
                    Some(&seeds[1]),
                );
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn fuzz_samples_csv() {
    let text = std::fs::read_to_string(root().join("dem-data/samples.csv")).unwrap();
    let seed: String = text.lines().take(60).map(|l| format!("{l}\n")).collect();
    let path = Path::new("samples.csv");
    runner()
        .run(&edits(), |eds| {
            let m = mutate_text(&seed, &eds);
            let _ = grainsph::samples::read_csv(m.as_bytes(), path);
            Ok(())
        })
        .unwrap();
}

/// Law files of each kind, mutated as JSON (a leaf replaced or removed) and as text; a file
/// that loads is evaluated over compressed, sheared and loose states.
#[test]
fn fuzz_law_file() {
    let d = scratch("law");
    let seeds: Vec<String> = [
        "calibration/glass-200um.json",
        "calibration/glass-200um-monotonic.json",
        "calibration/glass-200um-mu-i.json",
    ]
    .iter()
    .map(|f| std::fs::read_to_string(root().join(f)).unwrap())
    .collect();
    let strategy = (0usize..3, json_edits(), edits(), any::<bool>());
    runner()
        .run(&strategy, |(k, jeds, teds, as_text)| {
            let text = if as_text {
                mutate_text(&seeds[k], &teds)
            } else {
                let mut v: Value = serde_json::from_str(&seeds[k]).unwrap();
                for (at, hv, op) in &jeds {
                    mutate_json(&mut v, at, *hv, *op);
                }
                serde_json::to_string(&v).unwrap()
            };
            let p = d.join("law.json");
            std::fs::write(&p, text).unwrap();
            if let Ok(law) = AnyLaw::load(&p) {
                let mut c = ClampCounts::default();
                for (eps, rho) in [
                    (0.0, 1200.0),
                    (-0.02, 1500.0),
                    (0.3, 1600.0),
                    (-1.0, 2000.0),
                ] {
                    let mut e = Matrix3::zeros();
                    e[(2, 2)] = eps;
                    e[(0, 2)] = 0.5 * eps;
                    e[(2, 0)] = 0.5 * eps;
                    let dd = Matrix3::identity() * 10.0;
                    let _ = law.stress(&e, &dd, rho, &mut c);
                    let _ = (law.pressure(rho), law.sound_speed(rho));
                }
            }
            Ok(())
        })
        .unwrap();
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn fuzz_scene_toml() {
    let seeds: Vec<(PathBuf, String)> =
        ["hopper-preview.toml", "pile-preview.toml", "heap-2d.toml"]
            .iter()
            .map(|f| {
                let p = root().join("examples").join(f);
                let t = std::fs::read_to_string(&p).unwrap();
                (p, t)
            })
            .collect();
    runner()
        .run(&(0usize..3, edits()), |(k, eds)| {
            let (p, t) = &seeds[k];
            let _ = grainsph::scene::load_str(&mutate_text(t, &eds), p, &[]);
            Ok(())
        })
        .unwrap();
}

/// A checkpoint of the hopper preview during its discharge, mutated as JSON, resumed: refused
/// with an error or resumed to its next step (`stop_at` 0 stops there).
#[test]
fn fuzz_checkpoint() {
    let d = scratch("ck");
    let out = d.join("run");
    let scene = root().join("examples/hopper-preview.toml");
    let base = RunOptions {
        scene: Some(scene),
        law: Some(root().join("calibration/glass-200um.json")),
        out: out.clone(),
        overrides: vec![
            "stages.settle.duration=\"5 ms\"".into(),
            "stages.discharge.duration=\"10 ms\"".into(),
        ],
        quiet: true,
        no_figures: true,
        stop_at: Some(0.008),
        ..Default::default()
    };
    run(&base).unwrap();
    let seed: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("checkpoint.json")).unwrap())
            .unwrap();
    // The series too: a resume truncates it to the checkpoint's frame count.
    let h5 = out.join("hopper-preview.h5");
    let h5_seed = std::fs::read(&h5).unwrap();
    runner()
        .run(&json_edits(), |jeds| {
            std::fs::write(&h5, &h5_seed).unwrap();
            let mut v = seed.clone();
            for (at, hv, op) in &jeds {
                mutate_json(&mut v, at, *hv, *op);
            }
            std::fs::write(out.join("checkpoint.json"), v.to_string()).unwrap();
            let _ = run(&RunOptions {
                out: out.clone(),
                resume: true,
                quiet: true,
                no_figures: true,
                stop_at: Some(0.0),
                ..Default::default()
            });
            Ok(())
        })
        .unwrap();
    let _ = std::fs::remove_dir_all(&d);
}
