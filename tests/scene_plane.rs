//! The `plane` part: a finite wall at any orientation built from a scene file. Its Coulomb
//! friction holds a row of IPs on an incline below atan(mu_w) and lets it slide at
//! g (sin a - mu_w cos a) above; without friction it is a mirror (no crossing, energy kept);
//! where it meets a wall at 30 degrees nothing leaks through the corner; bad geometry is an
//! error naming the key.

use grainsph::scene::{self, SceneError};
use grainsph::sph::testing::StateEquationLaw;
use grainsph::sph::{Boundaries, Dim, Particles, Settings, Solver, Wall};
use nalgebra::Vector3;
use std::path::PathBuf;

const G: f64 = 9.81;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A 2D scene with the given `[geometry]` text (a small fill keeps the scene valid; the tests
/// use only its walls).
fn scene_text(geometry: &str) -> String {
    format!(
        r#"
name = "plane-test"
[grains]
diameter = "200 um"
density = "2500 kg/m3"
law = "calibration/glass-200um.json"
[resolution]
h0 = "1 mm"
[domain]
dimension = "2d"
min = ["-200 mm", "-1 mm", 0.0]
max = ["200 mm", "1 mm", "300 mm"]
{geometry}
[sources.bed]
kind = "fill"
min = ["-200 mm", "-1 mm", "290 mm"]
max = ["-190 mm", "1 mm", "300 mm"]
packing = 0.6
[[stages]]
name = "run"
duration = "0.1 s"
"#
    )
}

fn load(geometry: &str) -> Result<scene::LoadedScene, SceneError> {
    scene::load_str(&scene_text(geometry), &root().join("scene.toml"), &[])
}

/// The walls the scene's parts build (through the runner's set-up).
fn walls_of(geometry: &str) -> Boundaries {
    let l = load(geometry).expect("valid scene");
    grainsph::scene::run::setup(l).expect("set-up").boundaries
}

/// An incline at `deg` through (0, 150 mm) with friction `mu`, in the point form.
fn incline(deg: f64, mu: f64) -> String {
    let a = deg.to_radians();
    format!(
        "[geometry.ramp]\nkind = \"plane\"\npoint = [0.0, 0.0, \"150 mm\"]\nnormal = [{}, 0.0, {}]\nhalf_length = \"150 mm\"\nfriction = {mu}\n",
        -a.sin(),
        a.cos()
    )
}

/// A row of `n` IPs of spacing `dx` resting on `wall` (centres dx/2 above it, along its
/// in-plane direction u around its centre), with the pressure-only test law at rho_0.
fn row_on(wall: &Wall, n: usize, dx: f64) -> (Particles, StateEquationLaw) {
    let law = StateEquationLaw::glass_beads();
    let u = Vector3::y().cross(&wall.normal);
    let mut p = Particles::new();
    for i in 0..n {
        let s = (i as f64 - 0.5 * (n as f64 - 1.0)) * dx;
        p.push(
            wall.point + u * s + wall.normal * (0.5 * dx),
            Vector3::zeros(),
            law.rho_0,
        );
    }
    (p, law)
}

fn settings(dx: f64, law: &StateEquationLaw) -> Settings {
    Settings {
        dim: Dim::Two,
        m0: law.rho_0 * dx * dx,
        alpha: 0.5,
        gravity: Vector3::new(0.0, 0.0, -G),
        ..Settings::default()
    }
}

/// Mean velocity of the IPs down the incline of normal `n` (downhill unit vector
/// -(y x n) for a normal tilted towards -x).
fn downhill(n: &Vector3<f64>) -> Vector3<f64> {
    let u = Vector3::y().cross(n);
    if u.z > 0.0 {
        -u
    } else {
        u
    }
}

/// Slide a row on the incline for `t_end`: the series (t, mean downhill speed) and the solver.
fn slide(deg: f64, mu: f64, t_end: f64) -> (Vec<(f64, f64)>, Solver<StateEquationLaw>) {
    let b = walls_of(&incline(deg, mu));
    let k = b
        .wall_index("ramp")
        .expect("the plane's wall is named after it");
    let dx = 1e-3;
    let (p, law) = row_on(&b.walls[k], 20, dx);
    let d = downhill(&b.walls[k].normal);
    let mut s = Solver::new(p, law, b, settings(dx, &law)).expect("setup");
    let mut series = vec![];
    while s.time() < t_end {
        s.step().expect("step");
        let p = s.particles();
        let vd = p.v.iter().map(|v| v.dot(&d)).sum::<f64>() / p.len() as f64;
        series.push((s.time(), vd));
    }
    (series, s)
}

/// Least-squares slope of (t, v) over t in (t0, t1).
fn slope(series: &[(f64, f64)], t0: f64, t1: f64) -> f64 {
    let pts: Vec<&(f64, f64)> = series.iter().filter(|(t, _)| *t > t0 && *t < t1).collect();
    let n = pts.len() as f64;
    let mt = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let mv = pts.iter().map(|p| p.1).sum::<f64>() / n;
    pts.iter().map(|p| (p.0 - mt) * (p.1 - mv)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mt).powi(2)).sum::<f64>()
}

#[test]
fn a_frictional_incline_holds_below_atan_mu_and_slides_at_the_coulomb_rate_above() {
    let mu: f64 = 0.3; // atan(0.3) = 16.7 deg
                       // Above: 30 deg, a = g (sin a - mu cos a) = 2.36 m/s^2 for every IP of the row (each rests
                       // on the plane, which carries its weight's normal part g cos a).
    let a = 30f64.to_radians();
    let want = G * (a.sin() - mu * a.cos());
    let (series, s) = slide(30.0, mu, 0.06);
    let got = slope(&series, 0.012, 0.06);
    eprintln!("30 deg, mu {mu}: acceleration {got} m/s^2, Coulomb {want}");
    // 5 %: the normal force fluctuates while the row's oscillation across the plane is
    // damped (the same bound as the horizontal floor's test in sph_boundaries.rs).
    assert!(
        (got - want).abs() < 0.05 * want,
        "acceleration down the 30 deg incline {got} vs g (sin a - mu cos a) = {want}"
    );
    assert!(s.diagnostics().eval.slip > 0);
    // Below: 10 deg, tan a = 0.18 < mu: the row sticks. Sliding freely it would reach
    // g sin a t = 85 mm/s and travel g sin a t^2 / 2 = 2.1 mm in 0.05 s; it keeps under 1 % of
    // both (what remains is the row settling onto the plane, across it).
    let (series, s) = slide(10.0, mu, 0.05);
    let free = G * 10f64.to_radians().sin() * 0.05;
    let end = series.last().expect("steps").1;
    assert!(end.abs() < 1e-2 * free, "residual speed {end} on 10 deg");
    let dist: f64 = series.windows(2).map(|w| (w[1].0 - w[0].0) * w[1].1).sum();
    assert!(
        dist.abs() < 1e-2 * 0.5 * free * 0.05,
        "crept {dist} m on 10 deg"
    );
    assert!(s.diagnostics().eval.stick > 0);
}

#[test]
fn a_frictionless_incline_is_a_mirror() {
    // 30 deg without friction: a = g sin a; no IP crosses it (the ghosts alone hold the row:
    // no reflection repair); the energy lost in 0.05 s of sliding is under 1 % of the kinetic
    // energy gained (the artificial viscosity damps the row's small oscillation across the
    // plane as it settles onto it).
    let (deg, t_end) = (30.0f64, 0.05);
    let b = walls_of(&incline(deg, 0.0));
    let k = b.wall_index("ramp").expect("ramp");
    let wall = b.walls[k].clone();
    let dx = 1e-3;
    let (p, law) = row_on(&wall, 20, dx);
    let st = settings(dx, &law);
    let m0 = st.m0;
    let energy = |p: &Particles| -> (f64, f64) {
        let ke: f64 = p.v.iter().map(|v| 0.5 * m0 * v.norm_squared()).sum();
        let pe: f64 = p.x.iter().map(|x| m0 * G * x.z).sum();
        (ke, pe)
    };
    let (_, pe0) = energy(&p);
    let d = downhill(&wall.normal);
    let mut s = Solver::new(p, law, b, st).expect("setup");
    let mut series = vec![];
    while s.time() < t_end {
        s.step().expect("step");
        let p = s.particles();
        assert!(p.x.iter().all(|x| wall.distance(x) > 0.0), "an IP crossed");
        series.push((
            s.time(),
            p.v.iter().map(|v| v.dot(&d)).sum::<f64>() / p.len() as f64,
        ));
    }
    let want = G * deg.to_radians().sin();
    let got = slope(&series, 0.01, t_end);
    eprintln!("frictionless 30 deg: acceleration {got} m/s^2, g sin a {want}");
    assert!(
        (got - want).abs() < 0.01 * want,
        "acceleration {got} vs g sin a = {want}"
    );
    assert_eq!(s.diagnostics().penetrations, 0);
    let (ke, pe) = energy(s.particles());
    eprintln!(
        "frictionless: energy change {} J/m, kinetic {ke} J/m",
        ke + pe - pe0
    );
    assert!(
        (ke + pe - pe0).abs() < 0.01 * ke,
        "energy change {} against kinetic energy {ke}",
        ke + pe - pe0
    );
}

#[test]
fn nothing_leaks_where_an_incline_meets_a_wall_at_30_degrees() {
    // A 60 deg frictional plane (mu 0.2 < tan 60: material slides) rising from the foot of a
    // box's left wall at x = -50 mm: an acute corner of 30 deg between the plane and the wall,
    // the box's floor below the apex. Three rows of IPs released on the plane slide into the
    // corner. The plane is orthogonal to neither the wall nor the floor, so no IP gets a
    // corner image across it (only its mirror): the corner must still hold every IP on the
    // material side of all three walls, and keep them all (none leaves the domain).
    let a = 60f64.to_radians();
    let (x0, len) = (-0.05, 0.1);
    let (x1, z1) = (x0 + len * a.cos(), len * a.sin());
    let geo = format!(
        "[geometry.bin]\nkind = \"box\"\nmin = [{x0}, \"-1 mm\", 0.0]\nmax = [\"200 mm\", \"1 mm\", \"300 mm\"]\nfriction = 0.2\n\
         [geometry.ramp]\nkind = \"plane\"\nfrom = [{x0}, 0.0, 0.0]\nto = [{x1}, 0.0, {z1}]\nnormal = [0.0, 0.0, 1.0]\nfriction = 0.2\n"
    );
    let b = walls_of(&geo);
    let walls: Vec<Wall> = ["ramp", "bin.x-", "bin.floor"]
        .iter()
        .map(|n| b.walls[b.wall_index(n).expect("wall")].clone())
        .collect();
    // Normal of the segment form: the part of (0, 0, 1) across the segment.
    assert!((walls[0].normal - Vector3::new(-a.sin(), 0.0, a.cos())).norm() < 1e-12);
    let dx = 1e-3;
    let law = StateEquationLaw::glass_beads();
    let u = Vector3::new(a.cos(), 0.0, a.sin());
    let mut p = Particles::new();
    for j in 0..3 {
        for i in 0..15 {
            let s = 0.03 + i as f64 * dx;
            let x = Vector3::new(x0, 0.0, 0.0) + u * s + walls[0].normal * ((j as f64 + 0.5) * dx);
            p.push(x, Vector3::zeros(), law.rho_0);
        }
    }
    let n = p.len();
    let apex = Vector3::new(x0, 0.0, 0.0);
    let mut s = Solver::new(p, law, b, settings(dx, &law)).expect("setup");
    let mut closest = f64::INFINITY;
    while s.time() < 0.15 {
        s.step().expect("step");
        let p = s.particles();
        assert_eq!(p.len(), n, "an IP left the domain at t = {}", s.time());
        for x in &p.x {
            for w in &walls {
                if w.covers(x) {
                    assert!(w.distance(x) >= 0.0, "behind {}: {x:?}", w.name);
                }
            }
            closest = closest.min((x - apex).norm());
        }
    }
    // They did reach the corner: an IP touching both walls of a 30 deg wedge (dx/2 from
    // each) sits (dx/2) / sin 15 deg = 1.9 dx from the apex; the closest came within 4 dx.
    let touching = 0.5 * dx / 15f64.to_radians().sin();
    eprintln!(
        "corner: closest IP {closest} m from the apex (touching both walls: {touching}), reflections {}",
        s.diagnostics().penetrations
    );
    assert!(closest < 4.0 * dx, "closest IP {closest} m from the apex");
}

fn invalid_key(geometry: &str) -> (String, String) {
    match load(geometry) {
        Err(SceneError::Invalid { key, msg, .. }) => (key, msg),
        other => panic!("expected an invalid scene, got {other:?}"),
    }
}

#[test]
fn bad_plane_geometry_is_an_error_naming_the_key() {
    let base = "[geometry.ramp]\nkind = \"plane\"\n";
    let cases = [
        (
            "point = [0.0, 0.0, 0.1]\nnormal = [0.0, 0.0, 0.0]\nhalf_length = 0.05\n",
            "geometry.ramp.normal",
        ),
        (
            "point = [0.0, 0.0, 0.1]\nnormal = [0.0, 0.0, 1.0]\nhalf_length = 0.0\n",
            "geometry.ramp.half_length",
        ),
        (
            "from = [0.0, 0.0, 0.1]\nto = [0.0, 0.0, 0.1]\nnormal = [0.0, 0.0, 1.0]\n",
            "geometry.ramp.to",
        ),
        (
            "from = [0.0, 0.0, 0.1]\nto = [0.1, 0.0, 0.1]\nnormal = [1.0, 0.0, 0.0]\n",
            "geometry.ramp.normal",
        ),
        (
            "point = [0.0, 0.0, 0.1]\nnormal = [0.0, 1.0, 1.0]\nhalf_length = 0.05\n",
            "geometry.ramp.normal",
        ),
        (
            "point = [0.0, 0.0, 0.1]\nnormal = [0.0, 0.0, 1.0]\nhalf_length = 0.05\nhalf_width = 0.01\n",
            "geometry.ramp.half_width",
        ),
        // 400 mm long around x = 100 mm: its end at 300 mm lies outside the domain.
        (
            "point = [0.1, 0.0, 0.1]\nnormal = [0.0, 0.0, 1.0]\nhalf_length = 0.2\n",
            "geometry.ramp",
        ),
        ("normal = [0.0, 0.0, 1.0]\n", "geometry.ramp"),
        (
            "point = [0.0, 0.0, 0.1]\nnormal = [0.0, 0.0, 1.0]\nhalf_length = 0.05\nfriction = 3.0\n",
            "geometry.ramp.friction",
        ),
    ];
    for (body, key) in cases {
        let (k, msg) = invalid_key(&format!("{base}{body}"));
        assert_eq!(k, key, "{body}: {msg}");
    }
    // A stage may open a gated plane, not an ungated one.
    let gated = format!(
        "{base}point = [0.0, 0.0, 0.1]\nnormal = [1.0, 0.0, 0.0]\nhalf_length = 0.05\ngate = true\n"
    );
    let text = scene_text(&gated).replace("name = \"run\"", "name = \"run\"\nopen = [\"ramp\"]");
    scene::load_str(&text, &root().join("scene.toml"), &[]).expect("a gated plane opens");
    let text = text.replace("gate = true\n", "");
    match scene::load_str(&text, &root().join("scene.toml"), &[]) {
        Err(SceneError::Invalid { key, .. }) => assert_eq!(key, "stages.run.open"),
        other => panic!("expected stages.run.open, got {other:?}"),
    }
}
