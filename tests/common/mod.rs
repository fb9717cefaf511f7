//! Helpers shared by the integration tests.
use nalgebra::Matrix3;

/// Deterministic uniform numbers in [-1, 1) (a 64-bit LCG: no dependency, reproducible).
pub struct Lcg(pub u64);

impl Lcg {
    /// The next number in [-1, 1).
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    /// A random symmetric tensor: entries `scale` x U[-1, 1), `bias` added on the diagonal.
    #[allow(dead_code)] // not every test crate that includes this module draws tensors
    pub fn sym(&mut self, scale: f64, bias: f64) -> Matrix3<f64> {
        let mut m = Matrix3::zeros();
        for i in 0..3 {
            for j in i..3 {
                let v = scale * self.next() + if i == j { bias } else { 0.0 };
                m[(i, j)] = v;
                m[(j, i)] = v;
            }
        }
        m
    }
}

/// Every frame of a LAMMPS/LIGGGHTS dump, in file order.
#[allow(dead_code)] // not every test crate that includes this module reads dumps
pub fn dump_frames(p: &std::path::Path) -> Vec<grainsph::dem::dump::Frame> {
    let mut r = grainsph::dem::dump::DumpReader::open(p).unwrap();
    let mut out = Vec::new();
    let mut f = grainsph::dem::dump::Frame::default();
    while r.next_frame(&mut f).unwrap() {
        out.push(f.clone());
    }
    out
}

/// The Python with VTK's XDMF reader (ParaView's) that `make deps` installs in
/// target/vtk-venv, or `GRAINSPH_VTK_PYTHON`; None when it cannot import the reader.
#[allow(dead_code)]
pub fn vtk_python() -> Option<std::path::PathBuf> {
    let p = std::env::var_os("GRAINSPH_VTK_PYTHON")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/vtk-venv/bin/python")
        });
    let ok = std::process::Command::new(&p)
        .args(["-c", "import vtkmodules.vtkIOXdmf2"])
        .output()
        .is_ok_and(|o| o.status.success());
    ok.then_some(p)
}

/// The frame groups of a run's particle series `h5` (`NAME.h5`), in frame order.
#[allow(dead_code)]
pub fn series_frame_groups(h5: &std::path::Path) -> Vec<hdf5::Group> {
    let f = hdf5::File::open(h5).unwrap();
    let g = f.group("frames").unwrap();
    let mut names = g.member_names().unwrap();
    names.sort();
    names.iter().map(|n| g.group(n).unwrap()).collect()
}

/// The positions of every frame of a run's particle series `h5` (`NAME.h5`), in frame order.
#[allow(dead_code)]
pub fn series_positions(h5: &std::path::Path) -> Vec<Vec<[f64; 3]>> {
    series_frame_groups(h5)
        .iter()
        .map(|fr| {
            let x: Vec<f64> = fr.dataset("positions").unwrap().read_raw().unwrap();
            x.chunks(3).map(|p| [p[0], p[1], p[2]]).collect()
        })
        .collect()
}

/// The validation error (`key: message`) of the shipped scene `example` (a path below the
/// crate's root) with `overrides`; panics when the scene loads or fails otherwise.
#[allow(dead_code)]
pub fn scene_error(example: &str, overrides: &[&str]) -> String {
    use grainsph::scene::{self, SceneError};
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(example);
    match scene::load(&path, &o) {
        Err(SceneError::Invalid { key, msg, .. }) => format!("{key}: {msg}"),
        Err(e) => panic!("not a validation error: {e}"),
        Ok(_) => panic!("accepted: {overrides:?}"),
    }
}

/// Run the shipped scene `example` (a path below the crate's root) with `overrides` into a
/// fresh temporary folder named after `tag` (quiet, no figures): the summary and the folder.
/// Panics when the run fails or stops early.
#[allow(dead_code)]
pub fn run_example(
    example: &str,
    tag: &str,
    overrides: &[String],
) -> (grainsph::scene::summary::Summary, std::path::PathBuf) {
    use grainsph::scene::run::{run_scene, Outcome, RunOptions};
    let out = std::env::temp_dir().join(format!("grainsph-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let opts = RunOptions {
        scene: Some(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(example)),
        out: out.clone(),
        overrides: overrides.to_vec(),
        quiet: true,
        no_figures: true,
        ..Default::default()
    };
    let Outcome::Finished(s) = run_scene(&opts).expect("run") else {
        panic!("{example}: the run stopped early")
    };
    (*s, out)
}

/// The (first column, z) points of a DEM heap's shipped `profile.csv` (x_m or r_m,
/// z_surface_m, ...), as the SPH surface fits take them.
#[allow(dead_code)] // only the DEM heap tests read profiles
pub fn surface_profile(p: &std::path::Path) -> Vec<grainsph::measure::SurfacePoint> {
    let text = std::fs::read_to_string(p).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let mut it = l.split(',').map(|v| v.trim().parse::<f64>().unwrap());
            grainsph::measure::SurfacePoint {
                x: it.next().unwrap(),
                z: it.next().unwrap(),
            }
        })
        .collect()
}

/// Mean and sample standard deviation (n - 1) of `v`, as the DEM reductions report their
/// series.
#[allow(dead_code)] // only the DEM heap tests average series
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt(),
    )
}
