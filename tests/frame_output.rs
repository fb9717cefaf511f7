//! What users' own tools read in a run's particle series (`NAME.h5`): every frame has an `id`
//! per row that follows its IP across frames, the derived scalars p = tr(sigma)/3,
//! q = sqrt(3 J2), q/p and speed = |v| agree with the stress and velocity datasets, every dataset has
//! a `units` attribute, no dataset holds a NaN, and every frame, the initial one included,
//! carries the stress evaluated at its state.
use grainsph::scene::run::{run, RunOptions};
use hdf5::types::VarLenUnicode;
use std::collections::HashMap;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn frames_carry_ids_derived_scalars_and_units_without_nan() {
    let out = std::env::temp_dir().join(format!("grainsph-frames-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    run(&RunOptions {
        scene: Some(root().join("examples/heap-2d.toml")),
        law: Some(root().join("calibration/glass-200um-mu-i.json")),
        out: out.clone(),
        overrides: vec![
            "resolution.h0=\"4 mm\"".into(),
            "stages.release.duration=\"0.3 s\"".into(),
            "output.interval=\"20 ms\"".into(),
            "output.snapshots=[]".into(),
        ],
        quiet: true,
        no_figures: true,
        ..Default::default()
    })
    .unwrap();
    let f = hdf5::File::open(out.join("heap-2d.h5")).unwrap();
    let frames = f.group("frames").unwrap();
    let mut names = frames.member_names().unwrap();
    names.sort();
    assert!(names.len() > 10, "{} frames", names.len());
    let mut prev: Option<(f64, HashMap<u64, [f64; 3]>)> = None;
    let mut with_stress = 0;
    for name in &names {
        let g = frames.group(name).unwrap();
        let t: f64 = g.attr("time").unwrap().read_scalar().unwrap();
        let x: Vec<f64> = g.dataset("positions").unwrap().read_raw().unwrap();
        let v: Vec<f64> = g.dataset("velocities").unwrap().read_raw().unwrap();
        let id: Vec<u64> = g.dataset("id").unwrap().read_raw().unwrap();
        let n = id.len();
        assert_eq!(x.len(), 3 * n);
        for ds in g.member_names().unwrap() {
            let d = g.dataset(&ds).unwrap();
            let u: VarLenUnicode = d.attr("units").unwrap().read_scalar().unwrap();
            assert!(!u.as_str().is_empty(), "{name}/{ds}: empty units");
            if ds != "id" {
                let vals: Vec<f64> = d.read_raw().unwrap();
                assert!(vals.iter().all(|z| z.is_finite()), "{name}/{ds} holds NaN");
            }
        }
        let unit = |ds: &str| -> String {
            let u: VarLenUnicode = g
                .dataset(ds)
                .unwrap()
                .attr("units")
                .unwrap()
                .read_scalar()
                .unwrap();
            u.as_str().to_string()
        };
        assert_eq!(unit("positions"), "m");
        assert_eq!(unit("velocities"), "m/s");
        assert_eq!(unit("speed"), "m/s");
        // speed = |v| row by row.
        let sp: Vec<f64> = g.dataset("speed").unwrap().read_raw().unwrap();
        assert_eq!(sp.len(), n);
        for k in 0..n {
            let want = (v[3 * k].powi(2) + v[3 * k + 1].powi(2) + v[3 * k + 2].powi(2)).sqrt();
            assert!(
                (sp[k] - want).abs() <= 1e-12 * (want + 1e-12),
                "{name}: speed {} against |v| {want}",
                sp[k]
            );
        }
        // Ids are unique, and an IP moves between frames no farther than its speeds allow
        // (max of the two frames' speeds x the interval, plus 1 % of h0 for the change of
        // speed within it): row order changes, ids follow the IPs.
        let mut map = HashMap::with_capacity(n);
        let mut vmax: f64 = 0.0;
        for k in 0..n {
            let p = [x[3 * k], x[3 * k + 1], x[3 * k + 2]];
            let s = (v[3 * k].powi(2) + v[3 * k + 1].powi(2) + v[3 * k + 2].powi(2)).sqrt();
            vmax = vmax.max(s);
            assert!(map.insert(id[k], p).is_none(), "{name}: id {} twice", id[k]);
        }
        if let Some((t0, m0)) = &prev {
            let dt = t - t0;
            let mut moved = 0.0f64;
            for (i, p) in &map {
                let q = m0
                    .get(i)
                    .unwrap_or_else(|| panic!("{name}: id {i} not in the frame before"));
                let d =
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                moved = moved.max(d);
            }
            // Speeds at the frame ends bound the path to within the change of speed over the
            // interval (free fall g dt^2 / 2 at most, material falling off the plate).
            let bound = 2.0 * vmax.max(1e-9) * dt + 9.81 * dt * dt + 4e-5;
            assert!(
                moved <= bound,
                "{name}: an IP moved {moved} m in {dt} s (bound {bound})"
            );
        }
        if let Ok(sd) = g.dataset("stress") {
            with_stress += 1;
            let sig: Vec<f64> = sd.read_raw().unwrap();
            let p: Vec<f64> = g.dataset("pressure").unwrap().read_raw().unwrap();
            let q: Vec<f64> = g.dataset("q").unwrap().read_raw().unwrap();
            let r: Vec<f64> = g.dataset("q_over_p").unwrap().read_raw().unwrap();
            assert_eq!(unit("stress"), "Pa");
            assert_eq!(unit("pressure"), "Pa");
            for k in 0..n {
                // xx xy xz yy yz zz
                let s = &sig[6 * k..6 * k + 6];
                let pm = (s[0] + s[3] + s[5]) / 3.0;
                let (a, b, c) = (s[0] - pm, s[3] - pm, s[5] - pm);
                let j2 = 0.5 * (a * a + b * b + c * c) + s[1] * s[1] + s[2] * s[2] + s[4] * s[4];
                let qm = (3.0 * j2).sqrt();
                let tol = 1e-12 * (s.iter().map(|z| z.abs()).fold(0.0, f64::max) + 1.0);
                assert!((p[k] - pm).abs() <= tol && (q[k] - qm).abs() <= 2.0 * tol);
                let want = if pm > 0.0 { qm / pm } else { 0.0 };
                assert!((r[k] - want).abs() <= 1e-12 * (want + 1.0));
            }
        }
        prev = Some((t, map));
    }
    // Every frame has the stress, the initial one too: it is evaluated at the initial state
    // before the frame is written (the first step reuses that evaluation).
    assert_eq!(with_stress, names.len(), "frames with a stress");
    drop(f);
    let _ = std::fs::remove_dir_all(&out);
}
