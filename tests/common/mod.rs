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
