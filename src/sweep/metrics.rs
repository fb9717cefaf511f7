//! What a sweep measures per variant (from the runner's typed `summary.json`,
//! [`crate::scene::summary::Summary`], and its `discharge.csv`),
//! the errors against the finest variant and experiment, the orders, and the tables.

use super::order::{fit_against_finest, three_level, ThreeLevel};
use super::{is_unset, Row};
use crate::scene::summary::{FlankFit, ReposeAngles, Summary};
use std::path::Path;

/// Measured figures of one successful variant.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Metrics {
    /// Wall time of the run, s.
    pub wall_s: f64,
    /// Solver steps.
    pub steps: u64,
    /// IPs in the initial fills plus those poured.
    pub particles: u64,
    /// Sum over steps of the IP count (cost independent of the machine load).
    pub particle_steps: f64,
    /// Law evaluations summed over IPs (particle-steps times the integrator's force
    /// evaluations per step: 1 for leapfrog, 4 for RK4): the machine-independent cost.
    pub particle_evals: f64,
    /// Simulated time / steps, s.
    pub mean_dt_s: f64,
    /// IP spacing, m.
    pub h0_m: f64,
    /// IP mass, kg.
    pub ip_mass_kg: f64,
    /// Mass balance (in + out - initial - poured) / (initial + poured).
    pub mass_balance_rel: f64,
    /// Steady discharge rate, kg/s (slit scenes with a rate fit).
    pub discharge_rate: Option<f64>,
    /// Standard error of the steady discharge rate, kg/s.
    #[serde(default)]
    pub discharge_rate_stderr: Option<f64>,
    /// Mass discharged since the gate opened, kg.
    pub discharged_kg: Option<f64>,
    /// Discharged mass against time since the gate opened (s, kg).
    pub discharge_curve: Vec<(f64, f64)>,
    /// Repose angles, deg: hopper flanks (left, right) and the bin heap (mean of its flanks).
    pub repose_hopper: [Option<f64>; 2],
    /// Bin heap angle, deg.
    pub repose_bin: Option<f64>,
    /// Pile height H, m.
    pub pile_height: Option<f64>,
    /// Pile base radius R, m.
    pub pile_radius: Option<f64>,
    /// sigma / (rho_ba g H) per annular bin of the plate.
    pub plate_profile: Vec<f64>,
    /// Plate force / weight - 1.
    pub plate_balance_rel: Option<f64>,
}

/// A finite number, or None.
fn fin(x: f64) -> Option<f64> {
    Some(x).filter(|x| x.is_finite())
}

impl Metrics {
    /// Read the figures from a run summary; `dir` holds its `discharge.csv`.
    pub fn from_summary(s: &Summary, dir: &Path) -> Metrics {
        let wall = fin(s.wall_time_s).unwrap_or(0.0);
        let steps = s.steps;
        let sim = fin(s.sim_time_s).unwrap_or(0.0);
        let m = &s.mass_kg;
        let total = fin(m.initial).unwrap_or(0.0) + fin(m.poured).unwrap_or(0.0);
        let t_open = s.gate_opened_at_s.and_then(fin);
        let mut curve = vec![];
        if let (Some(t0), Ok(text)) = (t_open, std::fs::read_to_string(dir.join("discharge.csv"))) {
            let mut m_open = None;
            for line in text.lines().skip(1) {
                let mut it = line.split(',').map(|x| x.trim().parse::<f64>());
                if let (Some(Ok(t)), Some(Ok(mk))) = (it.next(), it.next()) {
                    if t >= t0 - 1e-12 {
                        let m0 = *m_open.get_or_insert(mk);
                        curve.push((t - t0, mk - m0));
                    }
                }
            }
        }
        let ra = s.repose_angles_deg.as_ref();
        let flank = |f: fn(&ReposeAngles) -> &FlankFit| {
            ra.and_then(|a| f(a).fit()).and_then(|a| fin(a.angle_deg))
        };
        let pile = s.pile.as_ref();
        let prof: Vec<f64> = pile
            .and_then(|p| p.profile.as_ref())
            .map(|p| p.bins.iter().filter_map(|b| fin(b.sigma_norm)).collect())
            .unwrap_or_default();
        Metrics {
            wall_s: wall,
            steps,
            // IPs in the fills plus the IPs poured (masses are m0 times counts).
            particles: (total / fin(s.m0_kg).unwrap_or(f64::INFINITY)).round() as u64,
            particle_steps: fin(s.particle_steps_per_s).unwrap_or(0.0) * wall,
            particle_evals: s.law.clamps.evaluations as f64,
            mean_dt_s: if steps > 0 {
                sim / steps as f64
            } else {
                f64::NAN
            },
            h0_m: fin(s.h0_m).unwrap_or(f64::NAN),
            ip_mass_kg: fin(s.m0_kg).unwrap_or(0.0),
            mass_balance_rel: fin(m.balance_error).unwrap_or(f64::NAN) / total.max(1e-300),
            discharge_rate: s.discharge_rate_kg_per_s.and_then(fin),
            discharge_rate_stderr: s
                .discharge
                .as_ref()
                .and_then(|d| d.rate.as_ref())
                .and_then(|r| fin(r.stderr_kg_per_s)),
            discharged_kg: s.discharge.as_ref().and_then(|d| fin(d.discharged_kg)),
            discharge_curve: curve,
            repose_hopper: [flank(|a| &a.hopper_left), flank(|a| &a.hopper_right)],
            repose_bin: ra.and_then(|a| a.bin).and_then(|b| fin(b.angle_deg)),
            pile_height: pile.and_then(|p| fin(p.height_m)),
            pile_radius: pile.and_then(|p| fin(p.base_radius_m)),
            plate_profile: prof,
            plate_balance_rel: pile
                .and_then(|p| p.mass_balance.as_ref())
                .and_then(|m| fin(m.rel_error)),
        }
    }

    /// The repose angles present (hopper flanks and bin heap).
    pub fn repose_all(&self) -> Vec<f64> {
        self.repose_hopper
            .iter()
            .chain(std::iter::once(&self.repose_bin))
            .flatten()
            .copied()
            .collect()
    }
}

/// Errors of a variant against the finest variant and against experiment.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Errors {
    /// |q - q_f| / q_f of the steady discharge rate.
    pub discharge_rate_rel: Option<f64>,
    /// RMS over the finest's sample times of (m(t) - m_f(t)), divided by the finest's final
    /// discharged mass (the whole discharge history, not only the steady part).
    pub discharge_curve_rel: Option<f64>,
    /// Mean |angle - angle_f| over the flanks both have, deg.
    pub repose_deg: Option<f64>,
    /// |H - H_f| / H_f.
    pub pile_height_rel: Option<f64>,
    /// RMS over the plate bins of the normalised stress difference.
    pub plate_profile: Option<f64>,
    /// The error used for the Pareto plot: the first present of discharge curve, discharge
    /// rate, plate profile, pile height.
    pub primary: Option<f64>,
    /// Which error `primary` is.
    pub primary_name: Option<String>,
    /// Mean distance of the repose angles from the experimental band 28-30 deg (0 inside).
    pub repose_vs_experiment_deg: Option<f64>,
    /// Mean normalised plate stress minus 1/3 (the value of a uniform-density cone whose
    /// weight rests on its base: the plate-force balance of the profile).
    pub plate_mean_vs_cone: Option<f64>,
}

/// Linear interpolation in a monotone (t, m) curve; None outside its range.
fn interp(c: &[(f64, f64)], t: f64) -> Option<f64> {
    let k = c.partition_point(|p| p.0 < t);
    if k == 0 {
        return c.first().filter(|p| (p.0 - t).abs() < 1e-12).map(|p| p.1);
    }
    let (a, b) = (c[k - 1], *c.get(k)?);
    Some(a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0).max(1e-300))
}

fn rel(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) if b.abs() > 0.0 => Some((a - b).abs() / b.abs()),
        _ => None,
    }
}

impl Errors {
    /// Errors of `m` against the reference `r` (None: experiment only).
    pub fn compute(m: Option<&Metrics>, r: Option<&Metrics>) -> Errors {
        let Some(m) = m else {
            return Errors::default();
        };
        let mut e = Errors::default();
        let exp: Vec<f64> = m
            .repose_all()
            .iter()
            .map(|a| (28.0 - a).max(a - 30.0).max(0.0))
            .collect();
        if !exp.is_empty() {
            e.repose_vs_experiment_deg = Some(exp.iter().sum::<f64>() / exp.len() as f64);
        }
        if !m.plate_profile.is_empty() {
            let mean = m.plate_profile.iter().sum::<f64>() / m.plate_profile.len() as f64;
            e.plate_mean_vs_cone = Some(mean - 1.0 / 3.0);
        }
        let Some(r) = r else {
            return e;
        };
        // A reference that discharged fewer than five IPs has no rate to compare with (the
        // fit then returns round-off around zero).
        let ref_flows = r.discharged_kg.unwrap_or(0.0) > 5.0 * r.ip_mass_kg;
        if ref_flows {
            e.discharge_rate_rel = rel(m.discharge_rate, r.discharge_rate);
        }
        let m_end = r.discharge_curve.last().map(|p| p.1).unwrap_or(0.0);
        if m_end > 0.0 && !m.discharge_curve.is_empty() {
            let d: Vec<f64> = r
                .discharge_curve
                .iter()
                .filter_map(|&(t, mf)| interp(&m.discharge_curve, t).map(|mv| (mv - mf).powi(2)))
                .collect();
            if !d.is_empty() {
                e.discharge_curve_rel =
                    Some((d.iter().sum::<f64>() / d.len() as f64).sqrt() / m_end);
            }
        }
        let pairs: Vec<f64> = m
            .repose_hopper
            .iter()
            .chain(std::iter::once(&m.repose_bin))
            .zip(r.repose_hopper.iter().chain(std::iter::once(&r.repose_bin)))
            .filter_map(|(a, b)| Some((a.as_ref()? - b.as_ref()?).abs()))
            .collect();
        if !pairs.is_empty() {
            e.repose_deg = Some(pairs.iter().sum::<f64>() / pairs.len() as f64);
        }
        e.pile_height_rel = rel(m.pile_height, r.pile_height);
        let n = m.plate_profile.len().min(r.plate_profile.len());
        if n > 0 {
            let s: f64 = (0..n)
                .map(|k| (m.plate_profile[k] - r.plate_profile[k]).powi(2))
                .sum();
            e.plate_profile = Some((s / n as f64).sqrt());
        }
        for (name, v) in [
            ("discharge_curve_rel", e.discharge_curve_rel),
            ("discharge_rate_rel", e.discharge_rate_rel),
            ("plate_profile", e.plate_profile),
            ("pile_height_rel", e.pile_height_rel),
        ] {
            if let Some(v) = v {
                e.primary = Some(v);
                e.primary_name = Some(name.to_string());
                break;
            }
        }
        e
    }
}

/// One observed order: along `axis`, for the variants that share `group` (the other varied
/// keys), of a scalar `metric`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Order {
    /// Varied key refined (resolution.h0 / resolution.ip_count use h0; solver.courant the
    /// Courant number; solver.dt_fixed the mean step).
    pub axis: String,
    /// The other varied keys' values.
    pub group: String,
    /// Metric name.
    pub metric: String,
    /// (h, value) levels, coarse to fine.
    pub levels: Vec<(f64, f64)>,
    /// Three-level estimate from the three finest levels.
    pub three_level: Option<ThreeLevel>,
    /// Fit of |f - f_finest| ~ h^p over all levels.
    pub fit_p: Option<f64>,
}

fn scalar_metrics(m: &Metrics) -> Vec<(&'static str, Option<f64>)> {
    let rep = m.repose_all();
    vec![
        ("discharge_rate", m.discharge_rate),
        ("discharged_kg", m.discharged_kg),
        (
            "repose_mean_deg",
            (!rep.is_empty()).then(|| rep.iter().sum::<f64>() / rep.len() as f64),
        ),
        ("pile_height", m.pile_height),
        (
            "plate_stress_centre",
            m.plate_profile.first().copied().filter(|x| x.is_finite()),
        ),
    ]
}

/// Observed orders for every refinement axis among the varied keys.
pub fn orders(rows: &[Row], vary: &[(String, Vec<String>)]) -> Vec<Order> {
    let mut out = vec![];
    for (axis, _) in vary {
        let level_of = |r: &Row| -> Option<f64> {
            let m = r.metrics.as_ref()?;
            let v = r.variant.values.iter().find(|(k, _)| k == axis)?.1.clone();
            match axis.as_str() {
                "resolution.h0" | "resolution.ip_count" => Some(m.h0_m),
                "solver.dt_fixed" if !is_unset(&v) => Some(m.mean_dt_s),
                "solver.courant" => v.parse().ok(),
                _ => None,
            }
        };
        let group_of = |r: &Row| -> String {
            r.variant
                .values
                .iter()
                .filter(|(k, _)| k != axis)
                .map(|(k, v)| format!("{k}={v}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let mut groups: Vec<String> = rows.iter().map(group_of).collect();
        groups.sort();
        groups.dedup();
        for g in groups {
            let members: Vec<(&Row, f64)> = rows
                .iter()
                .filter(|r| group_of(r) == g)
                .filter_map(|r| level_of(r).map(|h| (r, h)))
                .collect();
            if members.len() < 3 {
                continue;
            }
            let names: Vec<&str> = members[0]
                .0
                .metrics
                .as_ref()
                .map(|m| scalar_metrics(m).iter().map(|x| x.0).collect())
                .unwrap_or_default();
            for (k, name) in names.iter().enumerate() {
                let mut lv: Vec<(f64, f64)> = members
                    .iter()
                    .filter_map(|(r, h)| Some((*h, scalar_metrics(r.metrics.as_ref()?)[k].1?)))
                    .collect();
                lv.sort_by(|a, b| b.0.total_cmp(&a.0));
                lv.dedup_by(|a, b| (a.0 - b.0).abs() <= 1e-12 * b.0.abs());
                if lv.len() < 3 {
                    continue;
                }
                let n = lv.len();
                out.push(Order {
                    axis: axis.clone(),
                    group: g.clone(),
                    metric: name.to_string(),
                    three_level: three_level([lv[n - 3], lv[n - 2], lv[n - 1]]),
                    fit_p: fit_against_finest(&lv),
                    levels: lv,
                });
            }
        }
    }
    out
}

fn o(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.6e}")).unwrap_or_default()
}

fn o_short(v: Option<f64>, prec: usize) -> String {
    v.map(|x| format!("{x:.prec$}"))
        .unwrap_or_else(|| "-".into())
}

const CSV_HEAD: &str = "status,finest,wall_s,steps,particles,particle_steps,particle_evals,mean_dt_s,h0_m,mass_balance_rel,discharge_rate_kg_per_s,discharged_kg,repose_hopper_left_deg,repose_hopper_right_deg,repose_bin_deg,pile_height_m,pile_radius_m,plate_balance_rel,err_discharge_rate_rel,err_discharge_curve_rel,err_repose_deg,err_pile_height_rel,err_plate_profile,err_primary,repose_vs_experiment_deg,plate_mean_vs_cone,diagnosis,failure_checkpoint";

/// `sweep.csv`: one row per variant, the varied keys first.
pub fn csv_table(rows: &[Row], keys: &[String]) -> String {
    let mut w = csv::Writer::from_writer(vec![]);
    let mut head: Vec<String> = vec!["variant".into()];
    head.extend(keys.iter().cloned());
    head.extend(CSV_HEAD.split(',').map(String::from));
    let _ = w.write_record(&head);
    for r in rows {
        let mut rec: Vec<String> = vec![r.variant.name.clone()];
        for k in keys {
            rec.push(
                r.variant
                    .values
                    .iter()
                    .find(|(kk, _)| kk == k)
                    .map(|(_, v)| v.clone())
                    .unwrap_or_default(),
            );
        }
        let m = r.metrics.clone().unwrap_or_default();
        let ok = r.metrics.is_some();
        let e = &r.errors;
        let g = |x: f64| {
            if ok {
                format!("{x:.6e}")
            } else {
                String::new()
            }
        };
        rec.extend([
            r.status.clone(),
            r.finest.to_string(),
            g(m.wall_s),
            if ok {
                m.steps.to_string()
            } else {
                String::new()
            },
            if ok {
                m.particles.to_string()
            } else {
                String::new()
            },
            g(m.particle_steps),
            g(m.particle_evals),
            g(m.mean_dt_s),
            g(m.h0_m),
            g(m.mass_balance_rel),
            o(m.discharge_rate),
            o(m.discharged_kg),
            o(m.repose_hopper[0]),
            o(m.repose_hopper[1]),
            o(m.repose_bin),
            o(m.pile_height),
            o(m.pile_radius),
            o(m.plate_balance_rel),
            o(e.discharge_rate_rel),
            o(e.discharge_curve_rel),
            o(e.repose_deg),
            o(e.pile_height_rel),
            o(e.plate_profile),
            o(e.primary),
            o(e.repose_vs_experiment_deg),
            o(e.plate_mean_vs_cone),
            r.diagnosis.clone(),
            r.failure_checkpoint.clone().unwrap_or_default(),
        ]);
        let _ = w.write_record(&rec);
    }
    String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
}

/// `sweep.md`: the main columns as a markdown table.
pub fn md_table(rows: &[Row], keys: &[String]) -> String {
    let hopper = rows.iter().any(|r| {
        r.metrics
            .as_ref()
            .is_some_and(|m| m.discharged_kg.is_some())
    });
    let mut s = String::from("| variant |");
    for k in keys {
        s += &format!(" {k} |");
    }
    if hopper {
        s += " status | wall s | steps | IPs | particle-evals | mean dt s | mass bal. | rate kg/s | discharged kg | err rate | err curve | repose (hl, hr, bin) deg | err repose deg | repose vs 28-30 |\n";
    } else {
        s += " status | wall s | steps | IPs | particle-evals | mean dt s | mass bal. | H mm | R mm | plate F/W-1 | err H | err profile | mean sigma_n - 1/3 |\n";
    }
    let ncol = keys.len() + if hopper { 15 } else { 13 };
    s += &format!("|{}\n", "---|".repeat(ncol));
    for r in rows {
        s += &format!(
            "| {}{} |",
            r.variant.name,
            if r.finest { " (finest)" } else { "" }
        );
        for k in keys {
            s += &format!(
                " {} |",
                r.variant
                    .values
                    .iter()
                    .find(|(kk, _)| kk == k)
                    .map(|(_, v)| v.as_str())
                    .unwrap_or("")
            );
        }
        let Some(m) = &r.metrics else {
            let diag: String = r.diagnosis.chars().take(160).collect();
            s += &format!(
                " {} | {} |{}\n",
                r.status,
                diag.replace('|', "/"),
                " |".repeat(ncol - keys.len() - 3)
            );
            continue;
        };
        let e = &r.errors;
        s += &format!(
            " ok | {:.1} | {} | {} | {:.2e} | {:.2e} | {:.0e} |",
            m.wall_s, m.steps, m.particles, m.particle_evals, m.mean_dt_s, m.mass_balance_rel
        );
        if hopper {
            let rep = |a: Option<f64>| o_short(a, 1);
            s += &format!(
                " {} | {} | {} | {} | {}, {}, {} | {} | {} |\n",
                o_short(m.discharge_rate, 4),
                o_short(m.discharged_kg, 4),
                o_short(e.discharge_rate_rel, 3),
                o_short(e.discharge_curve_rel, 3),
                rep(m.repose_hopper[0]),
                rep(m.repose_hopper[1]),
                rep(m.repose_bin),
                o_short(e.repose_deg, 1),
                o_short(e.repose_vs_experiment_deg, 1),
            );
        } else {
            s += &format!(
                " {} | {} | {} | {} | {} | {} |\n",
                o_short(m.pile_height.map(|x| x * 1e3), 1),
                o_short(m.pile_radius.map(|x| x * 1e3), 1),
                o_short(m.plate_balance_rel, 3),
                o_short(e.pile_height_rel, 3),
                o_short(e.plate_profile, 3),
                o_short(e.plate_mean_vs_cone, 3),
            );
        }
    }
    s
}

/// The orders as a markdown table.
pub fn md_orders(orders: &[Order]) -> String {
    if orders.is_empty() {
        return "\nNo observed order: no varied refinement axis has three successful levels.\n"
            .into();
    }
    let mut s = String::from(
        "\n### Observed orders\n\n| axis | other keys | metric | levels (h: value), coarse to fine | p (3 finest levels) | monotone | p (fit vs finest) |\n|---|---|---|---|---|---|---|\n",
    );
    for od in orders {
        let lv: Vec<String> = od
            .levels
            .iter()
            .map(|(h, v)| format!("{h:.3e}: {v:.4e}"))
            .collect();
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} |\n",
            od.axis,
            od.group,
            od.metric,
            lv.join("; "),
            o_short(od.three_level.map(|t| t.p), 2),
            od.three_level
                .map(|t| if t.monotone { "yes" } else { "no" })
                .unwrap_or("-"),
            o_short(od.fit_p, 2),
        );
    }
    s
}
