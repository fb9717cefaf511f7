//! Scene files: the shipped examples load; every class of bad input gives an error naming the
//! file, line or key.

use grainsph::scene::{self, Part, SceneError};
use std::path::{Path, PathBuf};

fn tmp_law() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("grainsph-scene-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("law.json");
    std::fs::write(&p, "{}").unwrap();
    p
}

fn law_override() -> String {
    format!("grains.law=\"{}\"", tmp_law().display())
}

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(name)
}

#[test]
fn shipped_examples_load_with_their_table_1_values() {
    for f in ["hopper.toml", "pile.toml"] {
        let l = scene::load(&example(f), &[law_override()]).unwrap_or_else(|e| panic!("{f}: {e}"));
        // Unit conversion is one multiplication: equal to 1 ulp-level relative error.
        let close = |a: f64, b: f64| ((a - b) / b).abs() < 1e-15;
        assert!(close(l.scene.resolution.h0.unwrap().si, 1.67e-3));
        assert!(close(l.scene.grains.diameter.si, 200e-6));
    }
}

#[test]
fn set_overrides_a_nested_key_and_a_stage_by_name() {
    let l = scene::load(
        &example("hopper.toml"),
        &[
            law_override(),
            "geometry.slit.width=0.008".into(),
            "stages.discharge.duration=\"0.5 s\"".into(),
        ],
    )
    .unwrap();
    match &l.scene.geometry["slit"] {
        Part::SlitFloor(f) => assert_eq!(f.width.si, 0.008),
        p => panic!("slit is {p:?}"),
    }
    assert_eq!(l.scene.stages[1].duration.unwrap().si, 0.5);
}

fn hopper_text() -> String {
    std::fs::read_to_string(example("hopper.toml")).unwrap()
}

fn load_text(text: &str) -> Result<scene::LoadedScene, SceneError> {
    scene::load_str(text, &example("hopper.toml"), &[law_override()])
}

#[test]
fn unknown_key_names_its_line() {
    let text = hopper_text().replace("courant = 0.3", "courant = 0.3\ncourrant = 0.2");
    let line = text
        .lines()
        .position(|l| l.starts_with("courrant"))
        .unwrap()
        + 1;
    match load_text(&text) {
        Err(SceneError::Parse { line: l, msg, .. }) => {
            assert_eq!(l, line);
            assert!(msg.contains("courrant"), "{msg}");
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn wrong_unit_is_rejected_with_the_allowed_ones() {
    let text = hopper_text().replace("width = \"10 mm\"", "width = \"10 ms\"");
    let err = load_text(&text).unwrap_err().to_string();
    assert!(
        err.contains("wrong unit 'ms'") && err.contains("mm"),
        "{err}"
    );
    assert!(err.contains("hopper.toml:"), "{err}");
}

#[test]
fn fill_overlapping_the_floor_is_rejected() {
    let text = hopper_text().replace(
        "min = [0.0, 0.0, \"150 mm\"]",
        "min = [0.0, 0.0, \"140 mm\"]",
    );
    match load_text(&text) {
        Err(SceneError::Invalid { key, msg, .. }) => {
            assert_eq!(key, "sources.bed");
            assert!(msg.contains("geometry.slit"), "{msg}");
        }
        other => panic!("expected an overlap error, got {other:?}"),
    }
}

#[test]
fn missing_law_is_rejected() {
    let err = scene::load(
        &example("hopper.toml"),
        &["grains.law=\"/nonexistent/law.json\"".into()],
    )
    .unwrap_err();
    assert!(
        matches!(&err, SceneError::Invalid { key, .. } if key == "grains.law"),
        "{err}"
    );
}

#[test]
fn override_of_an_absent_table_is_an_error() {
    let err = scene::load(
        &example("hopper.toml"),
        &[law_override(), "geometry.nozzle.width=1".into()],
    )
    .unwrap_err();
    assert!(
        matches!(&err, SceneError::Override { msg, .. } if msg.contains("nozzle")),
        "{err}"
    );
}

#[test]
fn opening_an_ungated_part_is_rejected() {
    let text = hopper_text().replace("gate = true", "gate = false");
    let err = load_text(&text).unwrap_err();
    assert!(
        matches!(&err, SceneError::Invalid { key, .. } if key == "stages.discharge.open"),
        "{err}"
    );
}

/// A fill's `initial_state` takes the listed values only, and `geostatic` (which balances the
/// weight of the layers above along z) refuses a gravity that is not along -z, naming the key.
#[test]
fn fill_initial_state_is_checked() {
    let text = hopper_text().replace(
        "initial_state = \"geostatic\"",
        "initial_state = \"settled\"",
    );
    let err = load_text(&text).unwrap_err().to_string();
    assert!(
        err.contains("settled") && err.contains("geostatic") && err.contains("unstrained"),
        "{err}"
    );
    assert!(hopper_text().contains("initial_state = \"geostatic\""));
    let text = hopper_text().replace(
        "depth_boundary = \"walls\"",
        "depth_boundary = \"walls\"\ngravity = [9.81, 0.0, 0.0]",
    );
    match load_text(&text) {
        Err(SceneError::Invalid { key, msg, .. }) => {
            assert_eq!(key, "sources.bed.initial_state");
            assert!(msg.contains("-z"), "{msg}");
        }
        other => panic!("expected an invalid-scene error, got {other:?}"),
    }
}

#[test]
fn a_settle_energy_that_is_not_a_positive_fraction_is_rejected() {
    for bad in ["0.0", "-1e-6", "nan"] {
        let err = scene::load(
            &example("hopper.toml"),
            &[
                law_override(),
                format!("stages.discharge.settle_energy={bad}"),
            ],
        )
        .unwrap_err();
        assert!(
            matches!(&err, SceneError::Invalid { key, .. } if key == "stages.discharge.settle_energy"),
            "{bad}: {err}"
        );
    }
}

/// Names that become output file names must be plain file names (nothing written outside
/// OUTDIR), and stage times, speeds and intervals must be positive and finite: each rejected
/// before any work, naming the key.
#[test]
fn hostile_names_and_times_are_rejected_naming_the_key() {
    let cases: &[(&str, &str)] = &[
        ("name=\"../victim/keep\"", "name"),
        ("name=\"a/b\"", "name"),
        ("name=\"a\\\\b\"", "name"),
        ("name=\"..\"", "name"),
        ("name=\"\"", "name"),
        ("name=\"bell\\u0007\"", "name"),
        (
            "stages.discharge.duration=\"-1 s\"",
            "stages.discharge.duration",
        ),
        (
            "stages.discharge.duration=\"0 s\"",
            "stages.discharge.duration",
        ),
        (
            "stages.discharge.t_end=\"-0.5 s\"",
            "stages.discharge.t_end",
        ),
        (
            "stages.settle.settle_hold=\"-5 ms\"",
            "stages.settle.settle_hold",
        ),
        (
            "stages.settle.settle_speed=\"-1 mm/s\"",
            "stages.settle.settle_speed",
        ),
        (
            "output.checkpoint_interval=\"0 s\"",
            "output.checkpoint_interval",
        ),
        ("output.interval=\"0 s\"", "output.interval"),
        ("output.interval=\"-1 ms\"", "output.interval"),
        ("stages.discharge.name=\"../x\"", "stages.../x"),
    ];
    for (set, key_want) in cases {
        let err = scene::load(&example("hopper.toml"), &[law_override(), set.to_string()])
            .expect_err(set);
        assert!(
            matches!(&err, SceneError::Invalid { key, .. } if key == key_want),
            "{set}: {err}"
        );
    }
    // A part name that would become heap-NAME-profile.csv.
    let text = hopper_text().replace("[geometry.slit]", "[geometry.\"../slit\"]");
    let err = load_text(&text).unwrap_err();
    assert!(
        matches!(&err, SceneError::Invalid { key, .. } if key == "geometry.../slit"),
        "{err}"
    );
}

/// A pour whose exit lies outside the domain, and a negative snapshot time, are refused naming
/// the key (rather than a run with no IPs that exits 0). A snapshot beyond the stages is not
/// an error (a shortened run is a common quick look): the run notes it and its summary lists
/// it (`scene_run.rs`).
#[test]
fn a_pour_outside_the_domain_and_unreachable_snapshots_are_rejected() {
    let cases: &[(&str, &str)] = &[
        (
            "sources.exit.center=[0.0, 0.0, \"500 mm\"]",
            "sources.exit.center",
        ),
        // Inside at its centre, but the 15 mm disc crosses x = -60 mm.
        (
            "sources.exit.center=[\"-55 mm\", 0.0, \"100 mm\"]",
            "sources.exit.center",
        ),
        ("output.snapshots=[\"-1 s\"]", "output.snapshots"),
    ];
    for (set, key_want) in cases {
        let err =
            scene::load(&example("pile.toml"), &[law_override(), set.to_string()]).expect_err(set);
        assert!(
            matches!(&err, SceneError::Invalid { key, .. } if key == key_want),
            "{set}: {err}"
        );
    }
    scene::load(
        &example("pile.toml"),
        &[law_override(), "output.snapshots=[\"9 s\"]".into()],
    )
    .unwrap();
}
