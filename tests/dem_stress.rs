//! Stress from DEM outputs against the engines' own virial, on static frames (`run 0`) of
//! real LIGGGHTS 3.8.0 and LAMMPS 2022 runs (tests/fixtures/dem/static/, written by the decks
//! in tests/fixtures/dem/runs/). On a static frame the contact dump, stress/atom and compute
//! pressure are all evaluated from the same positions, velocities and contact histories, so
//! they must agree to floating-point round-off; the engine prints the pressure with 16
//! significant digits and the dumps with 16, so the tolerance is 1e-10 relative to the largest
//! stress component (a few hundred contacts summed, each with ~1e-16 relative error, plus
//! cancellation between off-diagonal terms of order 1e-2 of the diagonal).

use grainsph::dem::dump::{DumpReader, Frame};
use grainsph::dem::kinematics::Cell;
use grainsph::dem::stress::{
    from_pressure_vector, from_stress_atom_sum, love_weber_full, max_abs_diff, min_image,
    upper_as_symmetric,
};
use nalgebra::{Matrix3, Vector3};
use std::path::{Path, PathBuf};

fn fixture(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/dem")
        .join(p)
}

/// The thermo line after the last `Step Atoms Volume Lx Ly Lz [Xy Xz Yz] p[1]..p[6]` header.
fn thermo(log: &str) -> (u64, Cell, f64, [f64; 6]) {
    let text = std::fs::read_to_string(fixture(log)).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let i = lines
        .iter()
        .rposition(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            w.len() > 3 && w[..3] == ["Step", "Atoms", "Volume"]
        })
        .unwrap();
    let names: Vec<&str> = lines[i].split_whitespace().collect();
    let v: Vec<f64> = lines[i + 1]
        .split_whitespace()
        .map(|t| t.parse().unwrap())
        .collect();
    let get = |n: &str| {
        names
            .iter()
            .position(|x| x.eq_ignore_ascii_case(n))
            .map(|k| v[k])
    };
    let mut p = [0.0; 6];
    for (k, pk) in p.iter_mut().enumerate() {
        let name = names
            .iter()
            .position(|x| x.ends_with(&format!("p[{}]", k + 1)))
            .unwrap();
        *pk = v[name];
    }
    let cell = Cell {
        lx: get("Lx").unwrap(),
        ly: get("Ly").unwrap(),
        lz: get("Lz").unwrap(),
        xy: get("Xy").unwrap_or(0.0),
        xz: get("Xz").unwrap_or(0.0),
        yz: get("Yz").unwrap_or(0.0),
    };
    (v[0] as u64, cell, get("Volume").unwrap(), p)
}

fn one_frame(p: &str) -> Frame {
    let mut r = DumpReader::open(&fixture(p)).unwrap();
    let mut f = Frame::default();
    assert!(r.next_frame(&mut f).unwrap());
    f
}

fn scale(m: &Matrix3<f64>) -> f64 {
    m.iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

#[test]
fn liggghts_love_weber_equals_virial_on_static_frame() {
    let (step, cell, vol, p) = thermo("static/lig_static.log");
    let engine = from_pressure_vector(p);
    let f = one_frame("static/lig_static_contacts.dump.gz");
    assert_eq!(f.step, step);
    // pair/gran/local pos id force: x1 y1 z1 x2 y2 z2 id1 id2 periodic fx fy fz; both
    // positions wrapped into the box, so the branch vector needs the minimum image.
    let h = cell.h();
    let hi = h.try_inverse().unwrap();
    let pairs = (0..f.n_rows()).map(|i| {
        let r = f.row(i);
        let l = min_image(
            &Vector3::new(r[0] - r[3], r[1] - r[4], r[2] - r[5]),
            &h,
            &hi,
        );
        (l, Vector3::new(r[9], r[10], r[11]))
    });
    // The engine reports the upper triangle of the unsymmetrised sum l_a f_b.
    let lw = upper_as_symmetric(&love_weber_full(pairs, vol));
    let d = max_abs_diff(&lw, &engine);
    assert!(
        d < 1e-10 * scale(&engine),
        "LW {lw} engine {engine} diff {d}"
    );
    // Minimum image matters: some contacts cross the periodic faces.
    assert!((0..f.n_rows()).any(|i| f.row(i)[8] == 1.0));
}

#[test]
fn liggghts_stress_atom_sign_convention() {
    // compute stress/atom is stress*volume, tension positive: -sum/V = pressure tensor.
    let (_, _, vol, p) = thermo("static/lig_static.log");
    let f = one_frame("static/lig_static_atoms.dump.gz");
    let c0 = f.col("c_s[1]").unwrap();
    let mut sum = [0.0; 6];
    for i in 0..f.n_rows() {
        for (k, s) in sum.iter_mut().enumerate() {
            *s += f.row(i)[c0 + k];
        }
    }
    let s = from_stress_atom_sum(sum, vol);
    let e = from_pressure_vector(p);
    assert!(max_abs_diff(&s, &e) < 1e-10 * scale(&e), "{s} vs {e}");
    assert!(
        s.trace() > 0.0,
        "compressed packing must have positive pressure"
    );
}

/// Rows of a `fix print` file as numbers.
fn series(p: &str) -> Vec<Vec<f64>> {
    std::fs::read_to_string(fixture(p))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split_whitespace().map(|t| t.parse().unwrap()).collect())
        .collect()
}

#[test]
fn lammps_love_weber_matches_virial_in_sheared_tilted_cell() {
    // LAMMPS 2022's compute pair/local lists only part of the contacts at a `run 0` (169 of
    // about 890 here, with and without `cutoff radius`), so the LAMMPS comparison is made on
    // the dump written at the end of the shear run, against the fix print row of the same
    // step written at the end of that run (the later row of that step comes from the next
    // run's setup). pair/local re-evaluates the pair forces from the same positions and
    // contact histories the virial was summed from: equal to round-off (1e-10 as above).
    let f = one_frame("runs/lmp_shear/contacts.dump.gz");
    let rows = series("runs/lmp_shear/cell.txt");
    // cell.txt: step time lx ly lz xy xz yz pxx pyy pzz pxy pxz pyz vol mass natoms; the first
    // row with this step is the end-of-run print.
    let r = rows.iter().find(|r| r[0] as u64 == f.step).unwrap();
    let cell = Cell {
        lx: r[2],
        ly: r[3],
        lz: r[4],
        xy: r[5],
        xz: r[6],
        yz: r[7],
    };
    assert!(
        cell.xy.abs() > 1e-5,
        "the LAMMPS fixture is a tilted (sheared) cell"
    );
    let engine = from_pressure_vector([r[8], r[9], r[10], r[11], r[12], r[13]]);
    let vol = r[14];
    assert!((cell.volume() - vol).abs() < 1e-12 * vol);
    // c_pp[1..2] = patom1 patom2; c_pl[1..9] = fx fy fz (normal force on atom 1),
    // p1 p2 p3 (tangential force on atom 1), p10 p11 p12 (x1 - x2).
    let pairs = (0..f.n_rows()).map(|i| {
        let r = f.row(i);
        let fnrm = Vector3::new(r[2], r[3], r[4]);
        let ft = Vector3::new(r[5], r[6], r[7]);
        (Vector3::new(r[8], r[9], r[10]), fnrm + ft)
    });
    let lw = upper_as_symmetric(&love_weber_full(pairs, vol));
    let d = max_abs_diff(&lw, &engine);
    assert!(
        d < 1e-10 * scale(&engine),
        "LW {lw} engine {engine} diff {d}"
    );
    // Leaving out the tangential force (p1..p3) would be far off: the check has teeth.
    let normal_only = upper_as_symmetric(&love_weber_full(
        (0..f.n_rows()).map(|i| {
            let r = f.row(i);
            (
                Vector3::new(r[8], r[9], r[10]),
                Vector3::new(r[2], r[3], r[4]),
            )
        }),
        vol,
    ));
    assert!(max_abs_diff(&normal_only, &engine) > 1e-2 * scale(&engine));
}

#[test]
fn lammps_branch_vector_equals_triclinic_minimum_image_of_atom_positions() {
    // p10..p12 (the pair style's own x1 - x2) against the minimum image of the atom dump's
    // positions in the tilted cell at the same step: equal to the dump's 16 digits.
    let (_, cell, _, _) = thermo("static/lmp_static.log");
    assert!(cell.xy.abs() > 1e-5);
    let f = one_frame("static/lmp_static_contacts.dump.gz");
    let a = one_frame("static/lmp_static_atoms.dump.gz");
    let (id, x) = (a.col("id").unwrap(), a.col("x").unwrap());
    let pos: std::collections::HashMap<u64, Vector3<f64>> = (0..a.n_rows())
        .map(|i| {
            let r = a.row(i);
            (r[id] as u64, Vector3::new(r[x], r[x + 1], r[x + 2]))
        })
        .collect();
    let h = cell.h();
    let hi = h.try_inverse().unwrap();
    let mut crossing = 0;
    for i in 0..f.n_rows() {
        let r = f.row(i);
        let raw = pos[&(r[0] as u64)] - pos[&(r[1] as u64)];
        let l = min_image(&raw, &h, &hi);
        let want = Vector3::new(r[8], r[9], r[10]);
        assert!(
            (l - want).norm() < 1e-12 * cell.lx,
            "contact {i}: {l} vs {want}"
        );
        if (raw - want).norm() > 1e-6 {
            crossing += 1;
        }
    }
    assert!(crossing > 0, "some contacts cross the periodic faces");
}

#[test]
fn lammps_stress_atom_sign_convention() {
    let (_, _, vol, p) = thermo("static/lmp_static.log");
    let f = one_frame("static/lmp_static_atoms.dump.gz");
    let c0 = f.col("c_s[1]").unwrap();
    let mut sum = [0.0; 6];
    for i in 0..f.n_rows() {
        for (k, s) in sum.iter_mut().enumerate() {
            *s += f.row(i)[c0 + k];
        }
    }
    let s = from_stress_atom_sum(sum, vol);
    let e = from_pressure_vector(p);
    assert!(max_abs_diff(&s, &e) < 1e-10 * scale(&e), "{s} vs {e}");
    assert!(s.trace() > 0.0);
}
