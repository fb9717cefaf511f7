//! Readers and column meanings on real fragments of LIGGGHTS 3.8.0 and LAMMPS 2022 outputs
//! (tests/fixtures/dem/runs/, produced by the decks stored beside them).

mod common;

use grainsph::dem::deck::Deck;
use grainsph::dem::dump::Frame;
use grainsph::dem::homogenise::{discover, ingest, IngestOptions, ReferenceSpec};
use grainsph::dem::meaning::{dump_columns, series_columns, Meaning, UserMap};
use grainsph::dem::timeseries::{self, SeriesKind};
use std::path::{Path, PathBuf};

fn fx(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/dem")
        .join(p)
}

fn rows(p: &str) -> Vec<Vec<f64>> {
    timeseries::read(&fx(p))
        .unwrap()
        .rows
        .into_iter()
        .map(|r| r.1)
        .collect()
}

fn frames(p: &str) -> Vec<Frame> {
    common::dump_frames(&fx(p))
}

#[test]
fn liggghts_gzip_atom_dump_frames_and_box() {
    let fr = frames("runs/lig_iso/atoms.dump.gz");
    assert_eq!(
        fr.iter().map(|f| f.step).collect::<Vec<_>>(),
        vec![5000, 10000]
    );
    let cell = rows("runs/lig_iso/cell.txt");
    for f in &fr {
        assert_eq!(f.n_rows(), 300);
        assert_eq!(f.columns[..4], ["id", "type", "radius", "mass"]);
        // BOX BOUNDS has 6 significant digits: the header cell agrees with the 15-digit
        // fix print cell to 5e-6 relative (half a unit in the 6th digit of lo and hi).
        let (c, _) = f.bounds.cell();
        let row = cell.iter().find(|r| r[0] as u64 == f.step).unwrap();
        assert!(
            (c.lx - row[2]).abs() < 1e-5 * row[2],
            "{} vs {}",
            c.lx,
            row[2]
        );
        assert!(f.bounds.tilt.is_none());
        // Grain mass matches the radius and the deck's density (2500 kg/m^3) to the dump's
        // 16 digits.
        for i in 0..f.n_rows() {
            let r = f.row(i);
            let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * r[2].powi(3);
            assert!((r[3] - m).abs() < 1e-12 * m);
        }
    }
}

#[test]
fn lammps_tilted_dump_bounds_give_the_cell() {
    // BOX BOUNDS xy xz yz: the bounds are the bounding box of the tilted cell; removing the
    // tilt must give the fix print cell (LAMMPS writes 16 digits here).
    let fr = frames("runs/lmp_shear/atoms.dump.gz");
    let cell = rows("runs/lmp_shear/cell.txt");
    let f = fr.last().unwrap();
    assert!(f.bounds.tilt.is_some());
    let (c, _) = f.bounds.cell();
    // The last row of that step (the next run's setup) matches the dump at that step.
    let row = cell.iter().rev().find(|r| r[0] as u64 == f.step).unwrap();
    for (got, want) in [
        (c.lx, row[2]),
        (c.ly, row[3]),
        (c.lz, row[4]),
        (c.xy, row[5]),
    ] {
        assert!((got - want).abs() < 1e-14 * row[2], "{got} vs {want}");
    }
    assert!(c.xy > 0.0);
}

#[test]
fn liggghts_contact_dump_columns_from_deck() {
    let deck = Deck::read(&fx("runs/lig_iso/in.lig_iso")).unwrap();
    let fr = frames("runs/lig_iso/contacts.dump.gz");
    assert_eq!(fr.len(), 2);
    let f = &fr[1];
    let cols = dump_columns(
        &fx("runs/lig_iso/contacts.dump.gz"),
        &f.columns,
        true,
        Some(&deck),
        &UserMap::default(),
    );
    // `compute pair/gran/local force id pos`: the compute fixes the order pos, id, force
    // whatever the keyword order.
    assert_eq!(cols.meanings[0], Some(Meaning::Pos1(0)));
    assert_eq!(cols.meanings[5], Some(Meaning::Pos2(2)));
    assert_eq!(cols.meanings[6], Some(Meaning::ContactId(0)));
    assert_eq!(cols.meanings[8], Some(Meaning::Periodic));
    assert_eq!(cols.meanings[11], Some(Meaning::Force(2)));
    // Only touching pairs are listed: every entry's centre distance (minimum image) is below
    // the sum of the two largest radii.
    let (c, _) = f.bounds.cell();
    for i in 0..f.n_rows() {
        let r = f.row(i);
        let mut d2 = 0.0;
        for k in 0..3 {
            let l = [c.lx, c.ly, c.lz][k];
            let mut d = r[k] - r[k + 3];
            d -= l * (d / l).round();
            d2 += d * d;
        }
        assert!(d2.sqrt() < 2e-4 * (1.0 + 1e-4));
    }
}

#[test]
fn time_series_meanings_from_deck_and_names() {
    let deck = Deck::read(&fx("runs/lig_iso/in.lig_iso")).unwrap();
    let p = fx("runs/lig_iso/cell.txt");
    let ts = timeseries::read(&p).unwrap();
    assert_eq!(ts.kind, SeriesKind::Print);
    assert_eq!(ts.ncols, 17);
    let c = series_columns(
        &p,
        ts.names.as_deref(),
        ts.ncols,
        None,
        Some(&deck),
        &UserMap::default(),
    );
    assert_eq!(c.meanings[0], Some(Meaning::Step));
    assert_eq!(c.meanings[3], Some(Meaning::Cell(1)));
    // From the deck: pxx = c_p[1] with `compute p all pressure tmp virial`: no kinetic term.
    assert_eq!(
        c.meanings[8],
        Some(Meaning::Pressure {
            comp: 0,
            kinetic: false
        })
    );
    assert_eq!(c.meanings[16], Some(Meaning::NAtoms));
    // Without the deck the title names alone say thermo pxx, which includes the kinetic term.
    let c2 = series_columns(
        &p,
        ts.names.as_deref(),
        ts.ncols,
        None,
        None,
        &UserMap::default(),
    );
    assert_eq!(
        c2.meanings[8],
        Some(Meaning::Pressure {
            comp: 0,
            kinetic: true
        })
    );
    // fix ave/time: "# TimeStep c_p[1] ..." resolved through the deck's compute.
    let pa = fx("runs/lig_iso/pressure.avetime");
    let ta = timeseries::read(&pa).unwrap();
    assert_eq!(ta.kind, SeriesKind::AveTime);
    assert_eq!(ta.fix_id.as_deref(), Some("av"));
    let ca = series_columns(
        &pa,
        ta.names.as_deref(),
        ta.ncols,
        ta.fix_id.as_deref(),
        Some(&deck),
        &UserMap::default(),
    );
    assert_eq!(ca.meanings[0], Some(Meaning::Step));
    assert_eq!(
        ca.meanings[6],
        Some(Meaning::Pressure {
            comp: 5,
            kinetic: false
        })
    );
    // The 6-digit ave/time values agree with the 15-digit fix print at the same steps.
    let cell = rows("runs/lig_iso/cell.txt");
    for r in ta.rows.iter().map(|r| &r.1) {
        let c = cell.iter().find(|c| c[0] == r[0]).unwrap();
        assert!((r[1] - c[8]).abs() <= 5e-6 * c[8].abs() + 1e-300);
    }
}

#[test]
fn deck_gives_grains_contacts_and_restarts() {
    let d = Deck::read(&fx("runs/lig_iso/in.lig_iso")).unwrap();
    assert_eq!(d.densities, vec![2500.0, 2500.0]);
    assert_eq!(d.diameters, vec![2e-4, 1.8e-4]);
    assert_eq!(d.timestep, Some(5e-7));
    assert_eq!(
        d.contact.get("youngsModulus").map(|s| s.as_str()),
        Some("peratomtype 5e7")
    );
    assert_eq!(d.write_restarts, vec!["tiny.restart"]);
    let c = Deck::read(&fx("runs/lig_iso_cont/in.lig_iso_cont")).unwrap();
    assert_eq!(c.read_restart.as_deref(), Some("tiny.restart"));
    let l = Deck::read(&fx("runs/lmp_shear/in.lmp_shear")).unwrap();
    assert_eq!(l.engine, Some(grainsph::dem::deck::Engine::Lammps));
    assert_eq!(l.densities, vec![2500.0]);
    assert!(l.contact["pair_coeff * *"].starts_with("hertz/material 5e7"));
}

#[test]
fn lammps_run_ingests_with_engine_and_love_weber_stress() {
    let runs = discover(&[fx("runs/lmp_shear")]).unwrap();
    let (s, rep) = ingest(runs, &IngestOptions::default()).unwrap();
    let r = &rep[0];
    assert!(r.engine.as_deref().unwrap().starts_with("LAMMPS"));
    // Simple shear at erate 50/s after compression: D_xy = 25 1/s in the shear part.
    let last = s.last().unwrap();
    assert!((last.d[(0, 1)] - 25.0).abs() < 1e-6 * 25.0, "{}", last.d);
    assert!(last.e[(0, 1)] > 0.0);
    // Positive shear rate: the Cauchy shear stress sigma_xy resists it (> 0), so the
    // compression-positive S = -sigma has S_xy < 0.
    assert!(last.s[(0, 1)] < 0.0 && last.s.trace() > 0.0);
    // The engine stress of every state equals the fix print's pressure tensor (the first row
    // of a step fix print repeats at the next run's setup).
    let cell = rows("runs/lmp_shear/cell.txt");
    for smp in &s {
        let row = cell.iter().find(|r| r[0] as u64 == smp.step).unwrap();
        assert_eq!(smp.s[(0, 0)], row[8]);
        assert_eq!(smp.s[(0, 1)], row[11]);
        assert_eq!(smp.s[(1, 2)], row[13]);
        assert!((smp.rho_b - row[15] / row[14]).abs() < 1e-12 * smp.rho_b);
    }
    // Love-Weber from the end-of-shear contact dump equals that virial to round-off.
    let a = r.lw_vs_engine.unwrap();
    assert_eq!(a.n, 1);
    assert!(a.max_rel < 1e-10, "{a:?}");
}

#[test]
fn restart_chain_composes_deformation() {
    // lig_iso_cont reads the restart lig_iso wrote: its strain is measured from lig_iso's
    // first state. Both cells are diagonal, so E_zz = (1 - (lz_ref/lz)^2)/2 exactly.
    let runs = discover(&[fx("runs/lig_iso_cont"), fx("runs/lig_iso")]).unwrap();
    let (s, rep) = ingest(runs, &IngestOptions::default()).unwrap();
    let cont = rep.iter().find(|r| r.name == "lig_iso_cont").unwrap();
    assert_eq!(cont.continues.as_deref(), Some("lig_iso"));
    let iso = rows("runs/lig_iso/cell.txt");
    let rc = rows("runs/lig_iso_cont/cell.txt");
    let (lx0, lz0) = (iso[0][2], iso[0][4]);
    let first = s.iter().find(|x| x.run == "lig_iso_cont").unwrap();
    assert_eq!(first.step, rc[0][0] as u64);
    let ezz = 0.5 * (1.0 - (lz0 / rc[0][4]).powi(2));
    let exx = 0.5 * (1.0 - (lx0 / rc[0][2]).powi(2));
    assert!(
        (first.e[(2, 2)] - ezz).abs() < 1e-13,
        "{} vs {ezz}",
        first.e[(2, 2)]
    );
    assert!((first.e[(0, 0)] - exx).abs() < 1e-13);
    // Time continues across the restart (LIGGGHTS restarts time at 0): later than lig_iso's end.
    let last_iso = s
        .iter()
        .filter(|x| x.run == "lig_iso")
        .map(|x| x.time)
        .fold(0.0, f64::max);
    assert!(first.time > last_iso);
    // Uniaxial trate -20 along z: D_zz = -20, D_xx = 0. The first state uses a one-sided
    // difference over 250 steps of 5e-7 s: relative error |r| dt / 2 = 1.25e-3.
    assert!(
        (first.d[(2, 2)] + 20.0).abs() < 1.5e-3 * 20.0,
        "{}",
        first.d
    );
    assert!(first.d[(0, 0)].abs() < 1e-9);
    // Alone, the continuation has no grain density (its deck reads it from the restart) and
    // says so rather than guessing.
    let alone = discover(&[fx("runs/lig_iso_cont")]).unwrap();
    let err = ingest(alone, &IngestOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("lig_iso_cont") && err.contains("particle density"),
        "{err}"
    );
    // A user reference inside the chain.
    let runs = discover(&[fx("runs/lig_iso_cont"), fx("runs/lig_iso")]).unwrap();
    let opts = IngestOptions {
        reference: vec![ReferenceSpec::parse("lig_iso=10000").unwrap()],
        ..Default::default()
    };
    let (s3, _) = ingest(runs, &opts).unwrap();
    let at = s3
        .iter()
        .find(|x| x.run == "lig_iso" && x.step == 10000)
        .unwrap();
    assert!(at.e.abs().max() < 1e-15);
}

#[test]
fn reset_rule_reference_follows_density_along_the_chain() {
    // --reference-density 1000: a state at or below 1000 kg/m^3 has E = 0; later states are
    // strained from the last such state, also in the restart continuation.
    let rho0 = 1000.0;
    let runs = discover(&[fx("runs/lig_iso"), fx("runs/lig_iso_cont")]).unwrap();
    let opts = IngestOptions {
        reference_density: Some(rho0),
        ..Default::default()
    };
    let (s, _) = ingest(runs, &opts).unwrap();
    let iso = rows("runs/lig_iso/cell.txt");
    let last_loose = iso.iter().rfind(|r| r[15] / r[14] <= rho0).unwrap();
    let lref = last_loose[4];
    let mut loose = 0;
    for smp in &s {
        if smp.rho_b <= rho0 {
            loose += 1;
            assert!(smp.e.abs().max() < 1e-15);
        } else if smp.step > last_loose[0] as u64 {
            let row = rows(&format!("runs/{}/cell.txt", smp.run))
                .into_iter()
                .find(|r| r[0] as u64 == smp.step)
                .unwrap();
            let want = 0.5 * (1.0 - (lref / row[4]).powi(2));
            assert!(
                (smp.e[(2, 2)] - want).abs() < 1e-13,
                "{} {}",
                smp.run,
                smp.step
            );
        }
    }
    assert!(loose > 3 && s.iter().any(|x| x.run == "lig_iso_cont"));
}
