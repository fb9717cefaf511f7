//! Output round trips: CSV (the fixed schema) and HDF5 (same columns plus provenance) from an
//! ingest of the real fixtures.

use grainsph::dem::cli::{run_ingest, IngestArgs};
use grainsph::samples::{read_csv_file, CSV_COLUMNS};
use std::path::{Path, PathBuf};

fn fx(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/dem/runs")
        .join(p)
}

#[test]
fn hdf5_holds_the_csv_columns_and_provenance() {
    let dir = std::env::temp_dir().join(format!("grainsph-out-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let args = |o: &str| IngestArgs {
        paths: vec![fx("lig_iso"), fx("lig_iso_cont"), fx("lmp_shear")],
        output: dir.join(o),
        reference: vec![],
        reference_density: None,
        map: vec![],
        particle_density: None,
        grain_diameters: vec![],
        quiet: true,
    };
    let summary = run_ingest(&args("s.csv")).unwrap();
    assert!(
        summary.contains("largest Love-Weber vs engine stress difference"),
        "{summary}"
    );
    run_ingest(&args("s.h5")).unwrap();
    let csv = read_csv_file(&dir.join("s.csv")).unwrap();
    let f = hdf5::File::open(dir.join("s.h5")).unwrap();
    let g = f.group("samples").unwrap();
    let cols: Vec<String> = g
        .attr("columns")
        .unwrap()
        .read_raw::<hdf5::types::VarLenUnicode>()
        .unwrap()
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(cols[..23], CSV_COLUMNS.map(|s| s.to_string()));
    // Every numeric column equals the CSV (which round-trips f64 exactly).
    let rho: Vec<f64> = g.dataset("rho_b").unwrap().read_raw().unwrap();
    let sxy: Vec<f64> = g.dataset("S_xy").unwrap().read_raw().unwrap();
    let ezx: Vec<f64> = g.dataset("E_zx").unwrap().read_raw().unwrap();
    let step: Vec<u64> = g.dataset("step").unwrap().read_raw().unwrap();
    let run: Vec<hdf5::types::VarLenUnicode> = g.dataset("run").unwrap().read_raw().unwrap();
    assert_eq!(rho.len(), csv.len());
    for (k, s) in csv.iter().enumerate() {
        assert_eq!(rho[k], s.rho_b);
        assert_eq!(sxy[k], s.s[(0, 1)]);
        assert_eq!(ezx[k], s.e[(2, 0)]);
        assert_eq!(step[k], s.step);
        assert_eq!(run[k].as_str(), s.run);
    }
    // Provenance: engine, grain density and diameters, contact parameters, checksums.
    let r = f.group("runs/lig_iso").unwrap();
    let engine: hdf5::types::VarLenUnicode = r.attr("engine").unwrap().read_scalar().unwrap();
    assert!(engine
        .as_str()
        .starts_with("LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0"));
    let rho_p: f64 = r.attr("particle_density").unwrap().read_scalar().unwrap();
    assert_eq!(rho_p, 2500.0);
    let d: Vec<f64> = r.attr("grain_diameters").unwrap().read_raw().unwrap();
    assert_eq!(d, vec![1.8e-4, 2e-4]);
    let ym: hdf5::types::VarLenUnicode = r
        .attr("contact:youngsModulus")
        .unwrap()
        .read_scalar()
        .unwrap();
    assert_eq!(ym.as_str(), "peratomtype 5e7");
    let files: Vec<hdf5::types::VarLenUnicode> =
        r.dataset("source_files").unwrap().read_raw().unwrap();
    let shas: Vec<hdf5::types::VarLenUnicode> =
        r.dataset("source_sha256").unwrap().read_raw().unwrap();
    let k = files
        .iter()
        .position(|f| f.as_str().ends_with("cell.txt"))
        .unwrap();
    let want = grainsph::output::sha256_file(Path::new(files[k].as_str())).unwrap();
    assert_eq!(shas[k].as_str(), want.sha256);
    assert_eq!(want.sha256.len(), 64);
    let cont = f.group("runs/lig_iso_cont").unwrap();
    let c: hdf5::types::VarLenUnicode = cont.attr("continues").unwrap().read_scalar().unwrap();
    assert_eq!(c.as_str(), "lig_iso");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sha256_of_known_text() {
    // FIPS 180-2 test vector: SHA-256("abc").
    let p = std::env::temp_dir().join(format!("grainsph-sha-{}", std::process::id()));
    std::fs::write(&p, "abc").unwrap();
    let s = grainsph::output::sha256_file(&p).unwrap();
    assert_eq!(
        s.sha256,
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    );
    assert_eq!(s.bytes, 3);
    let _ = std::fs::remove_file(&p);
}
