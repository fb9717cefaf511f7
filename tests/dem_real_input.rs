//! Input decks written the usual way, on small real engine runs (tests/fixtures/dem/vars,
//! tests/fixtures/dem/multi; how they were made: tests/fixtures/dem/README.md): numbers set
//! through variables (with a `-var` override seen through the engine log), zstd dumps,
//! several runs in one folder chained by restart files, continuations without their parent.

mod common;

use grainsph::dem::deck::Deck;
use grainsph::dem::dump::Frame;
use grainsph::dem::homogenise::{discover, ingest, IngestOptions};
use grainsph::samples::Sample;
use std::path::{Path, PathBuf};

fn fx(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/dem")
        .join(p)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir()
        .join(format!("grainsph-real-input-{}", std::process::id()))
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn copy(from: &str, files: &[&str], to: &Path) {
    for f in files {
        std::fs::copy(fx(from).join(f), to.join(f)).unwrap();
    }
}

fn run(paths: &[PathBuf], opts: &IngestOptions) -> Vec<Sample> {
    let src = discover(paths).unwrap();
    ingest(src, opts).unwrap().0
}

/// Every field but the run name, bit for bit.
fn assert_same_values(a: &[Sample], b: &[Sample]) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        let mut y = y.clone();
        y.run = x.run.clone();
        assert_eq!(x, &y, "step {}", x.step);
    }
}

/// The deck setting every number through variables (index, string, equal arithmetic and
/// functions, `$x`, `${name}`, `$(expr)`), run with `-var dt 2.5e-7`, gives the samples of its
/// literal-number twin bit for bit (the engine's outputs are identical too): the time axis is
/// step x dt (no time column), so the override read from the log matters, and so do the
/// density and radii (phi, inertial number).
#[test]
fn a_deck_with_variables_gives_the_samples_of_its_literal_twin() {
    let o = IngestOptions::default();
    let v = run(&[fx("vars/lig_vars")], &o);
    let l = run(&[fx("vars/lig_literal")], &o);
    assert!(v.len() > 10);
    assert_same_values(&v, &l);
    assert!(v.iter().filter(|s| s.extra.contains_key("I")).count() > 10);

    let lit = Deck::read(&fx("vars/lig_literal/in.lig_literal")).unwrap();
    let from_log = Deck::read_log(
        &fx("vars/lig_vars/log.liggghts"),
        Some(&fx("vars/lig_vars/in.lig_vars")),
    )
    .unwrap();
    let deck = Deck::read(&fx("vars/lig_vars/in.lig_vars")).unwrap();
    // The log records the -var override; the deck alone has its index value.
    assert_eq!(from_log.timestep, lit.timestep);
    assert_eq!(lit.timestep, Some(2.5e-7));
    assert_eq!(deck.timestep, Some(5.0e-7));
    assert_eq!(
        from_log.variables.get("dt").map(String::as_str),
        Some("2.5e-7")
    );
    for d in [&deck, &from_log] {
        assert_eq!(d.densities, lit.densities);
        assert_eq!(d.diameters, lit.diameters);
        assert_eq!(d.output_files(), lit.output_files());
    }

    // Without the log the deck's own index value is what ran: times are twice as long.
    let d = tmp("vars_no_log");
    copy("vars/lig_vars", &["in.lig_vars", "cell.txt"], &d);
    let nl = run(&[d], &o);
    for (a, b) in nl.iter().zip(&l) {
        assert_eq!(a.time, b.step as f64 * 5.0e-7);
        assert_eq!(a.rho_b, b.rho_b);
    }
}

/// A number set from a formula of run-time values is not a constant: the error names the
/// deck line and the variable, and says what in it is not constant.
#[test]
fn a_variable_that_is_not_a_constant_is_named() {
    for (deck, what) in [
        ("units si\nvariable h equal lx/2\ntimestep ${h}\n", "'lx'"),
        ("units si\nvariable h equal c_p[1]*2\ntimestep $h\n", "c_p"),
        (
            "units si\nvariable g equal 1\ntimestep ${h}\n",
            "not defined",
        ),
        (
            "units si\nvariable h equal 1e-6/mass(all)\ntimestep $(v_h*2)\n",
            "mass",
        ),
    ] {
        let e = Deck::parse(deck, Path::new("in.bad"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("in.bad") && e.contains("line 3") && e.contains("timestep"),
            "{e}"
        );
        assert!(e.contains("'h'") || e.contains("v_h"), "{e}");
        assert!(e.contains(what), "{e}");
    }
}

/// For every shipped run (dem-data/runs and the test fixtures) the commands read from the
/// engine log interpret the same as its deck: the log is the record of what ran, and reading
/// it must not pick up engine output as commands.
#[test]
fn engine_logs_read_as_their_decks() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut dirs: Vec<PathBuf> = Vec::new();
    for parent in ["dem-data/runs", "tests/fixtures/dem/runs"] {
        for e in std::fs::read_dir(root.join(parent)).unwrap() {
            dirs.push(e.unwrap().path());
        }
    }
    let mut checked = 0;
    for dir in dirs {
        let name = dir.file_name().unwrap().to_str().unwrap().to_string();
        let deck = dir.join(format!("in.{name}"));
        let Some(log) = [
            "log.liggghts",
            "log.liggghts.gz",
            "log.lammps",
            "log.lammps.gz",
        ]
        .iter()
        .map(|l| dir.join(l))
        .find(|l| l.exists()) else {
            continue;
        };
        let a = Deck::read(&deck).unwrap();
        let b = Deck::read_log(&log, Some(&deck)).unwrap();
        assert!(b.has_run_commands(), "{}", log.display());
        let key = |d: &Deck| {
            (
                format!(
                    "{:?}",
                    d.prints
                        .iter()
                        .map(|p| (&p.template, &p.file))
                        .collect::<Vec<_>>()
                ),
                format!(
                    "{:?}",
                    d.dumps
                        .iter()
                        .map(|p| (&p.file, &p.columns))
                        .collect::<Vec<_>>()
                ),
                format!(
                    "{:?}",
                    d.computes
                        .values()
                        .map(|c| (&c.style, &c.args))
                        .collect::<Vec<_>>()
                ),
                format!("{:?} {:?}", d.read_restart, d.write_restarts),
                format!("{:?} {:?} {:?}", d.timestep, d.densities, d.diameters),
                // A deck variable defined from a run-time one (`variable fsc equal ${fs}`,
                // fs = step+125) is only known in the log, which shows its value.
                format!(
                    "{:?} {:?}",
                    d.contact,
                    d.variables
                        .iter()
                        .filter(|(k, _)| a.variables.get(*k).is_some_and(|v| !v.contains('$')))
                        .collect::<Vec<_>>()
                ),
            )
        };
        assert_eq!(key(&a), key(&b), "{}", log.display());
        checked += 1;
    }
    assert!(checked >= 20, "{checked}");
}

fn all_frames(p: &Path) -> Vec<Frame> {
    common::dump_frames(p)
}

/// LAMMPS `dump custom/zstd` (tests/fixtures/dem/multi/atoms.dump.zst) reads like the same
/// dump decompressed; a damaged zstd stream is an error naming the file.
#[test]
fn zstd_dumps_read_like_plain_ones() {
    let zst = fx("multi/atoms.dump.zst");
    let d = tmp("zstd");
    let plain = d.join("atoms.dump");
    let mut out = std::fs::File::create(&plain).unwrap();
    zstd::stream::copy_decode(std::fs::File::open(&zst).unwrap(), &mut out).unwrap();
    let (a, b) = (all_frames(&zst), all_frames(&plain));
    assert_eq!(a.len(), 4);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(
            (x.step, &x.columns, x.n_rows()),
            (y.step, &y.columns, y.n_rows())
        );
        for i in 0..x.n_rows() {
            assert_eq!(x.row(i), y.row(i));
        }
    }

    let bad = tmp("zstd_bad");
    std::fs::copy(
        fx("vars/lig_literal/in.lig_literal"),
        bad.join("in.zstd_bad"),
    )
    .unwrap();
    let mut bytes = std::fs::read(&zst).unwrap();
    bytes.truncate(40);
    bytes.extend_from_slice(&[0xff; 64]);
    std::fs::write(bad.join("atoms.dump.zst"), &bytes).unwrap();
    let err = discover(std::slice::from_ref(&bad))
        .map_err(|e| e.to_string())
        .and_then(|s| ingest(s, &IngestOptions::default()).map_err(|e| e.to_string()))
        .unwrap_err();
    assert!(
        err.contains("atoms.dump.zst") && err.contains("zstd"),
        "{err}"
    );
}

/// Split `multi/` into one folder per deck, as a user running each in its own folder would.
fn separate_folders(tag: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for (name, files) in [
        (
            "comp",
            &["in.comp", "log.comp", "comp.txt", "atoms.dump.zst"][..],
        ),
        ("shear1", &["in.shear1", "log.shear1", "shear1.txt"][..]),
        ("shear2", &["in.shear2", "log.shear2", "shear2.txt"][..]),
    ] {
        let d = tmp(&format!("{tag}/{name}"));
        copy("multi", files, &d);
        out.push(d);
    }
    out
}

/// A folder with a compression deck and two shear decks branching from its restart, each
/// with its own log and `fix print` file: one run per deck, named after it, the shears
/// continuing the compression, and the samples those of the same runs in separate folders
/// (bit for bit, names included).
#[test]
fn several_runs_in_one_folder_are_split_by_deck_and_chained() {
    let o = IngestOptions::default();
    let (s, reports) = ingest(discover(&[fx("multi")]).unwrap(), &o).unwrap();
    let names: Vec<(&str, Option<&str>)> = reports
        .iter()
        .map(|r| (r.name.as_str(), r.continues.as_deref()))
        .collect();
    assert_eq!(
        names,
        [
            ("comp", None),
            ("shear1", Some("comp")),
            ("shear2", Some("comp"))
        ]
    );
    for r in &reports {
        assert!(
            r.sources
                .log
                .as_ref()
                .unwrap()
                .ends_with(format!("log.{}", r.name)),
            "{:?}",
            r.sources.log
        );
    }
    for name in ["shear1", "shear2"] {
        let steps: std::collections::BTreeSet<u64> =
            grainsph::dem::timeseries::read(&fx(&format!("multi/{name}.txt")))
                .unwrap()
                .rows
                .iter()
                .map(|r| r.1[0] as u64)
                .collect();
        let got: Vec<u64> = s.iter().filter(|x| x.run == name).map(|x| x.step).collect();
        assert_eq!(got, steps.into_iter().collect::<Vec<_>>());
    }
    let sep = run(&separate_folders("sep"), &o);
    assert_eq!(s, sep);
}

/// A continuation given without the run it continues: the error names the options; with
/// them, the samples are those of the chained ingest in everything that does not depend on
/// the strain reference or the time origin (rho_b, S bit for bit; phi to 1e-12; D and the
/// inertial number to 1e-9 relative: D is differenced on times shifted by the parent's
/// duration).
#[test]
fn a_continuation_without_its_parent_takes_density_and_sizes_from_options() {
    let dirs = separate_folders("alone");
    let alone = vec![dirs[1].clone()];
    let err = ingest(discover(&alone).unwrap(), &IngestOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("shear1")
            && err.contains("--particle-density")
            && err.contains("comp.restart"),
        "{err}"
    );
    let o = IngestOptions {
        particle_density: Some(2500.0),
        grain_diameters: vec![0.0002, 0.00018],
        ..Default::default()
    };
    let a = run(&alone, &o);
    let chained: Vec<Sample> = run(&dirs, &IngestOptions::default())
        .into_iter()
        .filter(|x| x.run == "shear1")
        .collect();
    assert_eq!(a.len(), chained.len());
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1e-300);
    for (x, y) in a.iter().zip(&chained) {
        assert_eq!((x.step, x.rho_b, x.s), (y.step, y.rho_b, y.s));
        // Chained, phi is grain volume (the parent's dump radii) / cell volume; alone it is
        // rho_b / rho_p: the same number by two roundings.
        assert!(
            (x.phi - y.phi).abs() <= 1e-12 * y.phi,
            "{} {}",
            x.phi,
            y.phi
        );
        for k in 0..9 {
            assert!(
                close(x.d[k], y.d[k]) || (x.d[k] - y.d[k]).abs() < 1e-9,
                "{}",
                x.step
            );
        }
        match (x.extra.get("I"), y.extra.get("I")) {
            (Some(p), Some(q)) => assert!(close(*p, *q), "{p} {q}"),
            (p, q) => assert_eq!(p.is_some(), q.is_some()),
        }
    }
    assert!(a.iter().any(|x| x.extra.contains_key("I")));
    assert_eq!(a[0].e, nalgebra::Matrix3::zeros());
}
