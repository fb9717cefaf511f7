//! The typed `summary.json` of a run: what the runner ([`super::run`]) writes and what the
//! sweep ([`crate::sweep`]) and [`super::run::report`] read back, so a renamed key is a
//! compile error in every reader. Keys and their meaning: `docs/scenes.md`, "summary.json".
//!
//! The file is written through a `serde_json::Value` (its keys in alphabetical order). A key
//! that only some scenes have (`discharge`, `stream`, `pile`, ...) is an `Option` left out when
//! absent; a key every summary has whose value may be unknown (`gate_opened_at_s`) is an
//! `Option` written as `null`. Non-finite numbers are written as `null` (JSON has no NaN) and
//! read back as NaN.
//!
//! A run the watchdog stopped writes a [`FailureSummary`] instead; [`SummaryFile`] reads
//! either.

use super::estimate::Estimate;
use crate::law::ClampCounts;
use crate::measure::{
    f64_or_nan, DischargeRate, FlowVerdict, PlateProfile, ReposeAngle, StreamSlice, WallFlow,
    WallStressBin,
};
use crate::sph::Diagnosis;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// `summary.json` of a finished run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scene name.
    pub scene: String,
    /// Wall time of the run (all segments of a resumed run), s.
    #[serde(deserialize_with = "f64_or_nan")]
    pub wall_time_s: f64,
    /// Where the wall time went, s (all segments).
    pub wall_split_s: WallSplit,
    /// [`Summary::wall_split_s`] as fractions of [`Summary::wall_time_s`], 1.
    pub wall_fractions: WallSplit,
    /// Solver steps.
    pub steps: u64,
    /// IPs in the domain at the end.
    pub particles: usize,
    /// IPs of the initial fills.
    pub particles_initial: usize,
    /// Simulated time at the end, s.
    #[serde(deserialize_with = "f64_or_nan")]
    pub sim_time_s: f64,
    /// Sum over steps of the IP count, divided by [`Summary::wall_time_s`], 1/s.
    #[serde(deserialize_with = "f64_or_nan")]
    pub particle_steps_per_s: f64,
    /// Initial IP spacing, m.
    pub h0_m: f64,
    /// IP mass, kg (kg per metre of depth in 2D).
    pub m0_kg: f64,
    /// The mass balance, kg (kg/m in 2D).
    pub mass_kg: MassBalance,
    /// Each finished stage.
    pub stages: Vec<StageEnd>,
    /// Time the first gate opened, s (null: no gate opened).
    pub gate_opened_at_s: Option<f64>,
    /// The law file and its counters.
    pub law: LawReport,
    /// Where the run came from.
    pub provenance: Provenance,
    /// Solver counters at the end.
    pub solver: SolverReport,
    /// Output files.
    pub outputs: Outputs,
    /// One sentence per `output.snapshots` time the run ended before.
    pub snapshots_missed: Vec<String>,
    /// The cost estimated before step 0.
    pub estimate: Estimate,
    /// The air coupling's report (air scenes; its keys: `docs/air.md`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub air: Option<Value>,
    /// The falling stream below the slit (slit scenes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stream: Option<Stream>,
    /// The discharge history and its steady rate (slit scenes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub discharge: Option<Discharge>,
    /// The steady discharge rate, kg/s (slab: per slab depth as simulated; 2D: kg/s per
    /// metre), when the rate fit succeeded (slit scenes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub discharge_rate_kg_per_s: Option<f64>,
    /// Repose angles of the hopper's and the bin's heaps in the final state (slit scenes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repose_angles_deg: Option<ReposeAngles>,
    /// The experiment's band of repose angles, deg (slit scenes): [28, 30].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repose_experiment_deg: Option<[f64; 2]>,
    /// The heap left on the floor of each gated box, by box name (scenes with gated boxes).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub heaps: BTreeMap<String, Heap>,
    /// The pile on the first plate (plate scenes, final state).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pile: Option<Pile>,
    /// The declared wall-stress measurements (`[[measure]]` with `kind = "wall_stress"`), by
    /// measurement name (final state).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub wall_stress: BTreeMap<String, WallStress>,
    /// The declared drum measurements (`[[measure]]` with `kind = "drum_angle"`), by
    /// measurement name.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub drum_angle: BTreeMap<String, DrumAngle>,
    /// The declared flow-pattern measurements (`[[measure]]` with `kind = "flow_pattern"`),
    /// by measurement name (over the frames of each one's window).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub flow_pattern: BTreeMap<String, FlowPatternReport>,
    /// Paths of the PNG figures written.
    pub figures: Vec<String>,
}

/// The dynamic angle of repose in a turning drum (`[[measure]]` `kind = "drum_angle"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DrumAngle {
    /// The drum (a `cylinder` part).
    pub drum: String,
    /// `drum-angle-NAME.csv`: every frame's surface while the drum turned.
    pub csv: String,
    /// Drum radius, m.
    pub radius_m: f64,
    /// One entry per stage in which the drum turned, in order.
    pub stages: Vec<DrumStageAngle>,
}

/// The drum's surface angle over one turning stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DrumStageAngle {
    /// Stage name.
    pub stage: String,
    /// Angular velocity, rad/s (right-handed about +y).
    pub omega_rad_per_s: f64,
    /// The same in revolutions per minute.
    pub rpm: f64,
    /// Froude number omega^2 R / g (rolling regime about 1e-4 to 1e-2).
    pub froude: f64,
    /// Mean surface angle over the window, degrees.
    #[serde(deserialize_with = "crate::measure::f64_or_nan")]
    pub angle_deg: f64,
    /// Standard deviation of the frames' angles over the window, degrees (a slumping bed's
    /// avalanches make it large).
    #[serde(deserialize_with = "crate::measure::f64_or_nan")]
    pub angle_std_deg: f64,
    /// Smallest and largest frame angle over the window, degrees (a slumping drum: the angle
    /// after an avalanche and the maximum angle of stability; NaN without frames).
    #[serde(deserialize_with = "crate::measure::f64_pair_or_nan")]
    pub angle_range_deg: [f64; 2],
    /// Window: the stage's second half, from no earlier than the drum's first radian of
    /// turning in the stage, s (simulation time).
    pub window_s: [f64; 2],
    /// Frames in the window.
    pub frames: usize,
    /// +1 when the surface rises towards +x, -1 towards -x (majority over the window).
    pub rises_towards_x: f64,
    /// Why there is no angle (the drum turned less than 1 rad in the stage, or no surface
    /// could be fitted).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// Mass or funnel flow of a discharging hopper (`[[measure]]` `kind = "flow_pattern"`,
/// `measure::FlowPatternGrid`), over the particle frames of its window. Heights are above
/// the outlet, m; speeds m/s; ratios 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlowPatternReport {
    /// The walls judged, in order.
    pub walls: Vec<String>,
    /// `flow-pattern-NAME.csv`.
    pub csv: String,
    /// Distance from a wall, and from the centre line, of the IPs that count as at it, m.
    pub band_m: f64,
    /// Bin length along each wall, m.
    pub bin_m: f64,
    /// What the window is: `"last stage"` or `"from .. to .. s after the gate opened"`.
    pub window: String,
    /// Times of the first and last frame in the window, s since the first gate opened
    /// (since t = 0 without gates); absent when no frame fell in it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames_time_s: Option<[f64; 2]>,
    /// Frames in the window.
    pub frames: usize,
    /// The wall-to-centre speed ratio at and above which a wall bin moves, 1
    /// (`measure::MASS_FLOW_RATIO`).
    pub threshold: f64,
    /// `mass_flow` or `funnel_flow` (absent with `error`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verdict: Option<FlowVerdict>,
    /// Upper height of the highest stagnant bin on any wall, m above the outlet (funnel
    /// flow).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stagnant_top_m: Option<f64>,
    /// Lower height of the lowest stagnant bin on any wall, m above the outlet (funnel
    /// flow).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stagnant_bottom_m: Option<f64>,
    /// Per wall (in the order of `walls`): its covered bins (`height_m`,
    /// `height_range_m`, `wall_samples`, `centre_samples`, `wall_speed_m_per_s`,
    /// `centre_speed_m_per_s`, `ratio`), `min_ratio`, `stagnant_top_m` and
    /// `stagnant_bottom_m`.
    pub per_wall: Vec<WallFlow>,
    /// Why there is no verdict (no frame in the window, too few IPs at the walls).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// A wall's normal and shear stress against depth (`[[measure]]` `kind = "wall_stress"`,
/// final state). Stresses in Pa; in 2D forces are per metre of depth and so are the areas.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WallStress {
    /// The wall's name.
    pub wall: String,
    /// `wall-stress-NAME.csv`.
    pub csv: String,
    /// Height of the depth origin: the highest IP touching the wall plus h0/2, m (along
    /// -gravity).
    pub surface_m: f64,
    /// Depth bin, m.
    pub bin_m: f64,
    /// Wall area per unit depth, m (1 for a vertical wall in 2D, per metre).
    pub area_per_depth_m: f64,
    /// The profile (`measure::wall_stress_profile`), top bin first (bins without a contact
    /// left out).
    pub bins: Vec<WallStressBin>,
    /// Total normal force of the wall on the material, N (N/m in 2D).
    pub normal_force_n: f64,
    /// Total shear force holding the material up, N (N/m in 2D).
    pub shear_force_n: f64,
    /// The comparison with Janssen's solution (`janssen = true`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub janssen: Option<JanssenComparison>,
    /// Why the profile (no IP touches the wall) or the Janssen comparison (no vertical
    /// stress to take K from) could not be made.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// A wall stress profile against Janssen's plane-strain solution
/// sigma_w(z) = rho g D / (2 mu_w) (1 - exp(-2 mu_w K z / D)) (`measure::janssen_wall_stress`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JanssenComparison {
    /// Slot width D: the distance to the facing wall, m.
    pub width_m: f64,
    /// Wall friction mu_w of the measured wall.
    pub mu_w: f64,
    /// The material's own stress ratio K = sum sigma_nn / sum sigma_zz over the IPs at depths
    /// in `k_depth_range_m` (n the wall's normal, z vertical; compression positive).
    #[serde(deserialize_with = "f64_or_nan")]
    pub k: f64,
    /// Depth range of the IPs K and rho are taken over, m: [D/2, H - D/2], H the deepest IP.
    pub k_depth_range_m: [f64; 2],
    /// Their mean density rho, kg/m^3.
    #[serde(deserialize_with = "f64_or_nan")]
    pub rho_kg_per_m3: f64,
    /// |g|, m/s^2.
    pub g_m_per_s2: f64,
    /// Janssen's deep limit rho g D / (2 mu_w), Pa.
    pub saturation_pa: f64,
    /// Per bin of the profile: Janssen's sigma_w at the bin's depth, Pa.
    pub janssen_pa: Vec<f64>,
    /// Per bin: the frictionless (hydrostatic) wall stress K rho g z, Pa.
    pub hydrostatic_pa: Vec<f64>,
    /// Depth range of the bins compared, m (bin centres in `k_depth_range_m`).
    pub compared_depth_m: [f64; 2],
    /// RMS of sigma_w(SPH) - sigma_w(Janssen) over the compared bins, Pa.
    #[serde(deserialize_with = "f64_or_nan")]
    pub rms_deviation_pa: f64,
    /// Largest |sigma_w(SPH) - sigma_w(Janssen)| over the compared bins, Pa.
    #[serde(deserialize_with = "f64_or_nan")]
    pub max_abs_deviation_pa: f64,
    /// `rms_deviation_pa` / `saturation_pa`, 1.
    #[serde(deserialize_with = "f64_or_nan")]
    pub rms_deviation_rel: f64,
}

/// Where a run's wall time went, in s (`wall_split_s`) or as fractions of the run's wall
/// time (`wall_fractions`, 1).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WallSplit {
    /// Each stage by name (its particle frames, checkpoints and snapshots included).
    pub stages: BTreeMap<String, f64>,
    /// Particle frames: fields, HDF5 write, stream widths.
    pub output: f64,
    /// Checkpoint writes.
    pub checkpoint: f64,
    /// Snapshot figures.
    pub snapshots: f64,
}

/// Masses, kg (kg/m in 2D): m0 times IP counts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MassBalance {
    /// In the initial fills, kg.
    pub initial: f64,
    /// Poured during the run, kg.
    pub poured: f64,
    /// In the domain at the end, kg.
    pub in_domain: f64,
    /// Left through the outflow, kg.
    pub out: f64,
    /// in_domain + out - initial - poured, kg (0 up to round-off).
    pub balance_error: f64,
}

/// One finished stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageEnd {
    /// Stage name.
    pub name: String,
    /// Simulated time at its end, s.
    pub end_time_s: f64,
    /// Solver step count at its end.
    pub end_step: u64,
}

/// The law the run used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LawReport {
    /// Law file.
    pub path: String,
    /// SHA-256 of the law file, hex.
    pub sha256: String,
    /// The law file's `status` (`fitted` / `handwritten`).
    pub status: String,
    /// The law's clamp counters (counts of evaluations).
    pub clamps: ClampCounts,
    /// Particle-steps whose density the solver clamped below rho_max (count).
    pub density_clamps: u64,
    /// Projections that capped a stored strain at the law's fitted range (count).
    pub strain_caps: u64,
}

/// Where a run came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// Scene file.
    pub scene: String,
    /// SHA-256 of the scene text, hex.
    pub scene_sha256: String,
    /// `key=value` overrides (the `--law` override included).
    pub overrides: Vec<String>,
    /// [`crate::code_version`].
    pub code_version: String,
    /// Segments after the first (resumes), count.
    pub resumed_segments: usize,
}

/// Solver counters at the end of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolverReport {
    /// Neighbour-list builds (count).
    pub rebuilds: u64,
    /// Wall crossings repaired by reflection (count).
    pub penetrations: u64,
    /// Steps whose fixed dt was reduced to the limit (count).
    pub dt_reductions: u64,
    /// The solver's first messages.
    pub messages: Vec<String>,
    /// Largest IP speed in the final state, m/s.
    #[serde(deserialize_with = "f64_or_nan")]
    pub max_speed_final_m_per_s: f64,
}

/// Output files of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outputs {
    /// The particle series (HDF5).
    pub series: String,
    /// Its XDMF.
    pub xdmf: String,
    /// The gas series at the same frames (air runs: `NAME-gas.h5`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gas_series: Option<String>,
    /// Its XDMF (`NAME-gas.xdmf`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gas_xdmf: Option<String>,
    /// `checkpoint.json`.
    pub checkpoint: String,
}

/// The falling stream below the slit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stream {
    /// Simulated time of `slices` (the end), s.
    pub time_s: f64,
    /// Height of each band, m (2 h0).
    pub band_m: f64,
    /// The bands in the final state (`measure::stream_width`).
    pub slices: Vec<StreamSlice>,
    /// Output frames after the gate opened (count).
    pub frames: usize,
    /// Count-weighted mean of those frames' bands (`measure::mean_stream`).
    pub mean_over_frames: Vec<StreamSlice>,
}

/// The discharge of a slit scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Discharge {
    /// `discharge.csv` (`time_s,discharged_kg`).
    pub csv: String,
    /// What the times of the fit are measured from ("gate opening").
    pub time_origin: String,
    /// Mass discharged since the gate opened, kg (kg/m in 2D).
    pub discharged_kg: f64,
    /// The steady rate over 20-80 % of the discharged mass (`measure::steady_discharge_rate`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<DischargeRate>,
    /// Why there is no rate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_error: Option<String>,
}

/// A flank's fitted repose angle, or why it could not be fitted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FlankFit {
    /// The fit (`measure::repose_angle`; angles in deg).
    Fit(ReposeAngle),
    /// The fit failed.
    Failed {
        /// Why (too few points).
        error: String,
    },
    /// The flank has no meaning in this scene (no floor beside a wedge hopper's outlet).
    NotMeasured {
        /// Why.
        not_measured: String,
    },
}

impl FlankFit {
    /// The fit, if there is one.
    pub fn fit(&self) -> Option<&ReposeAngle> {
        match self {
            FlankFit::Fit(a) => Some(a),
            FlankFit::Failed { .. } | FlankFit::NotMeasured { .. } => None,
        }
    }
}

/// Repose angles of a slit scene's heaps (final state; `measure::repose_angle` over 15-85 % of
/// each flank's height range).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReposeAngles {
    /// The flank left of the slit, in the hopper.
    pub hopper_left: FlankFit,
    /// The flank right of the slit, in the hopper.
    pub hopper_right: FlankFit,
    /// The bin heap's left flank.
    pub bin_left: FlankFit,
    /// The bin heap's right flank.
    pub bin_right: FlankFit,
    /// The bin heap: the mean of its two flanks (when both were fitted).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bin: Option<BinAngle>,
}

/// The bin heap's angle, deg.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BinAngle {
    /// Mean of the two flanks' angles, deg.
    #[serde(deserialize_with = "f64_or_nan")]
    pub angle_deg: f64,
    /// Their standard errors combined, deg.
    #[serde(deserialize_with = "f64_or_nan")]
    pub stderr_deg: f64,
}

/// The heap left on the floor of a gated box (the released block).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Heap {
    /// `heap-NAME-profile.csv` (`x_m,z_surface_m`).
    pub profile_csv: String,
    /// What the profile's heights are.
    pub surface: String,
    /// Mass of the resting IPs on the floor, kg (kg/m in 2D).
    pub mass_on_floor_kg: f64,
    /// IPs slower than this are at rest, m/s.
    pub rest_speed_m_per_s: f64,
    /// The left flank's fit (angles in deg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left: Option<ReposeAngle>,
    /// The right flank's fit (angles in deg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right: Option<ReposeAngle>,
    /// Mean of the two flanks' angles, deg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_deg: Option<f64>,
    /// Their standard errors combined, deg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_stderr_deg: Option<f64>,
    /// x of the crest, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crest_x_m: Option<f64>,
    /// Height of the crest above the floor, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_m: Option<f64>,
    /// Why the flanks could not be fitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The pile on the first plate (final state).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pile {
    /// Plate name.
    pub plate: String,
    /// IPs on the plate (count).
    pub particles_on_plate: usize,
    /// Their mass, kg (kg/m in 2D).
    pub mass_on_plate_kg: f64,
    /// Pile height H (the top of the highest IP above the plate: its centre plus half its
    /// spacing (m0/rho)^(1/d)/2), m.
    pub height_m: f64,
    /// Base radius R (the outer edge of the outermost IP of the bottom layer, at most the
    /// plate radius), m.
    pub base_radius_m: f64,
    /// rho_ba, the mean IP density on the plate, kg/m^3.
    #[serde(deserialize_with = "f64_or_nan")]
    pub mean_bulk_density_kg_per_m3: f64,
    /// Mass / (pi R^2 H / 3), kg/m^3; absent while no IP rests on the plate (no base).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cone_volume_density_kg_per_m3: Option<f64>,
    /// The pile's slope: its radial surface (the top of the highest IP in each h0 bin of
    /// distance from the plate's axis; in 2D both flanks folded together) fitted over 20-80 %
    /// of its height H above the plate, the DEM heaps' convention
    /// (`measure::repose_angle_above`, degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flank: Option<ReposeAngle>,
    /// Why there is no flank fit (too few surface points).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flank_error: Option<String>,
    /// The normal stress on the plate (`measure::plate_stress_profile`: radii in m, stresses
    /// in Pa, forces in N).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<PlateProfile>,
    /// Why there is no profile.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile_error: Option<String>,
    /// `pile-PLATE-profile.csv` (`r_m,z_surface_m`): the radial surface the flank is fitted
    /// on, the top of the highest IP of each h0 bin (centre plus half its spacing) above the plate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile_csv: Option<String>,
    /// Plate force against weight (with a profile).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_balance: Option<PlateBalance>,
}

/// The plate's force against the weight on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlateBalance {
    /// Plate force at the end state (ghost forces only), N (N/m in 2D).
    #[serde(deserialize_with = "f64_or_nan")]
    pub plate_force_n: f64,
    /// Weight of the IPs on the plate, N (N/m in 2D).
    #[serde(deserialize_with = "f64_or_nan")]
    pub weight_n: f64,
    /// plate_force_n / weight_n - 1, 1.
    #[serde(deserialize_with = "f64_or_nan")]
    pub rel_error: f64,
    /// Plate force averaged over the final stage, reflections' impulse included, N (N/m in
    /// 2D; null: the stage took no step).
    pub plate_force_mean_n: Option<f64>,
    /// plate_force_mean_n / weight_n - 1, 1.
    pub rel_error_mean: Option<f64>,
    /// Span of the average, s.
    pub mean_over_s: f64,
    /// The stage averaged over (the last).
    pub mean_over_stage: Option<String>,
}

/// `summary.json` of a run the watchdog stopped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailureSummary {
    /// Scene name.
    pub scene: String,
    /// What stopped it.
    pub failure: Failure,
    /// Where the run came from.
    pub provenance: FailureProvenance,
}

/// The watchdog's stop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// The watchdog's diagnosis (SI units: time s, position m).
    #[serde(deserialize_with = "diagnosis_with_nan")]
    pub diagnosis: Diagnosis,
    /// The diagnosis in words.
    pub message: String,
    /// `failure-checkpoint.json` (the last good state).
    pub checkpoint: String,
}

/// Provenance of a failed run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailureProvenance {
    /// `key=value` overrides (the `--law` override included).
    pub overrides: Vec<String>,
    /// [`crate::code_version`].
    pub code_version: String,
}

/// A diagnosis as written: its value and position may be non-finite (written as null).
fn diagnosis_with_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Diagnosis, D::Error> {
    #[derive(Deserialize)]
    struct Written {
        particle: usize,
        id: u64,
        quantity: crate::sph::Quantity,
        #[serde(deserialize_with = "f64_or_nan")]
        value: f64,
        position: [Option<f64>; 3],
        #[serde(deserialize_with = "f64_or_nan")]
        time: f64,
        step: u64,
        cause: String,
    }
    let w = Written::deserialize(d)?;
    let p = w.position.map(|x| x.unwrap_or(f64::NAN));
    Ok(Diagnosis {
        particle: w.particle,
        id: w.id,
        quantity: w.quantity,
        value: w.value,
        position: nalgebra::Vector3::new(p[0], p[1], p[2]),
        time: w.time,
        step: w.step,
        cause: w.cause,
    })
}

/// Either kind of `summary.json`.
#[derive(Debug, Clone, PartialEq)]
pub enum SummaryFile {
    /// A finished run.
    Finished(Box<Summary>),
    /// A run the watchdog stopped.
    Failed(Box<FailureSummary>),
}

/// Why a summary could not be read.
#[derive(Debug, thiserror::Error)]
pub enum SummaryError {
    /// The file could not be read.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        cause: std::io::Error,
    },
    /// Not a summary of this version's runner.
    #[error("{path}: not a grainsph run summary: {cause}")]
    Format {
        /// File.
        path: PathBuf,
        /// Cause.
        cause: serde_json::Error,
    },
}

impl Summary {
    /// The summary as the JSON value written to `summary.json`.
    pub fn to_value(&self) -> Value {
        serde_json::to_value(self).expect("a summary is plain data")
    }

    /// Read a summary from its JSON value.
    pub fn from_value(v: Value) -> Result<Summary, serde_json::Error> {
        serde_json::from_value(v)
    }

    /// Total mass of the run, kg: the initial fills plus what was poured.
    pub fn mass_total_kg(&self) -> f64 {
        self.mass_kg.initial + self.mass_kg.poured
    }

    /// A short human report (what `grainsph run` prints).
    pub fn report(&self) -> String {
        // Numbers printed as JSON prints them, as in the file.
        let j = |x: f64| Value::from(x);
        let mut r = format!(
            "{}: {} steps, {:.4} s simulated in {:.1} s wall ({:.3e} particle-steps/s), {} IPs; mass in {:.6e} kg + out {:.6e} kg",
            self.scene,
            self.steps,
            self.sim_time_s,
            self.wall_time_s,
            self.particle_steps_per_s,
            self.particles,
            self.mass_kg.in_domain,
            self.mass_kg.out,
        );
        if let Some(q) = self.discharge_rate_kg_per_s {
            r += &format!("\ndischarge rate {} kg/s", j(q));
        }
        if let Some(a) = &self.repose_angles_deg {
            // In the file's (alphabetical) order.
            let flanks = [
                ("bin", a.bin.map(|b| (b.angle_deg, b.stderr_deg))),
                (
                    "bin_left",
                    a.bin_left.fit().map(|f| (f.angle_deg, f.stderr_deg)),
                ),
                (
                    "bin_right",
                    a.bin_right.fit().map(|f| (f.angle_deg, f.stderr_deg)),
                ),
                (
                    "hopper_left",
                    a.hopper_left.fit().map(|f| (f.angle_deg, f.stderr_deg)),
                ),
                (
                    "hopper_right",
                    a.hopper_right.fit().map(|f| (f.angle_deg, f.stderr_deg)),
                ),
            ];
            for (k, v) in flanks {
                if let Some((deg, se)) = v {
                    r += &format!("\nrepose {k}: {deg:.1} +- {se:.1} deg");
                }
            }
        }
        if let Some(p) = &self.pile {
            r += &format!(
                "\npile: H = {:.4} m, R = {:.4} m, rho_ba = {:.0} kg/m3, plate force / weight - 1 = {}",
                p.height_m,
                p.base_radius_m,
                p.mean_bulk_density_kg_per_m3,
                p.mass_balance
                    .as_ref()
                    .map_or(Value::Null, |m| j(m.rel_error))
            );
        }
        for (name, f) in &self.flow_pattern {
            r += &format!("\nflow pattern {name}: ");
            match (&f.verdict, &f.error) {
                (Some(v), _) => {
                    let min = f
                        .per_wall
                        .iter()
                        .map(|w| w.min_ratio)
                        .fold(f64::NAN, f64::min);
                    r += &format!(
                        "{} (smallest wall/centre speed ratio {min:.3}, threshold {}",
                        match v {
                            FlowVerdict::MassFlow => "mass flow",
                            FlowVerdict::FunnelFlow => "funnel flow",
                        },
                        f.threshold
                    );
                    if let (Some(lo), Some(hi)) = (f.stagnant_bottom_m, f.stagnant_top_m) {
                        r += &format!(
                            "; stagnant bins from {:.1} to {:.1} mm above the outlet",
                            1e3 * lo,
                            1e3 * hi
                        );
                    }
                    r += ")";
                }
                (None, Some(e)) => r += e,
                (None, None) => r += "no verdict",
            }
        }
        if let Some(g) = &self.outputs.gas_series {
            r += &format!("\ngas series {g}");
        }
        for x in &self.figures {
            r += &format!("\nfigure {x}");
        }
        r += &format!(
            "\nsummary in {}",
            Path::new(&self.outputs.series)
                .with_file_name("summary.json")
                .display()
        );
        r
    }
}

impl FailureSummary {
    /// The summary as the JSON value written to `summary.json`.
    pub fn to_value(&self) -> Value {
        serde_json::to_value(self).expect("a failure summary is plain data")
    }
}

impl SummaryFile {
    /// Read `DIR/summary.json`.
    pub fn read(dir: &Path) -> Result<SummaryFile, SummaryError> {
        let path = dir.join("summary.json");
        let text = std::fs::read_to_string(&path).map_err(|cause| SummaryError::Io {
            path: path.clone(),
            cause,
        })?;
        SummaryFile::from_json(&text).map_err(|cause| SummaryError::Format { path, cause })
    }

    /// Parse the text of a `summary.json`: a failure summary when it has a `failure` key.
    pub fn from_json(text: &str) -> Result<SummaryFile, serde_json::Error> {
        let v: Value = serde_json::from_str(text)?;
        if v.get("failure").is_some() {
            serde_json::from_value(v).map(|s| SummaryFile::Failed(Box::new(s)))
        } else {
            serde_json::from_value(v).map(|s| SummaryFile::Finished(Box::new(s)))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A non-finite number is written as null and read back as NaN.
    #[test]
    fn non_finite_numbers_read_back_as_nan() {
        let b = BinAngle {
            angle_deg: f64::NAN,
            stderr_deg: 1.5,
        };
        let text = serde_json::to_string(&b).unwrap();
        assert_eq!(text, r#"{"angle_deg":null,"stderr_deg":1.5}"#);
        let r: BinAngle = serde_json::from_str(&text).unwrap();
        assert!(r.angle_deg.is_nan() && r.stderr_deg == 1.5);
    }

    /// A flank is its fit or the reason it has none, in the same key set as written.
    #[test]
    fn a_flank_reads_as_fit_or_error() {
        let f: FlankFit = serde_json::from_str(r#"{"error":"too few"}"#).unwrap();
        assert!(f.fit().is_none());
        let f: FlankFit = serde_json::from_str(
            r#"{"angle_deg":30.0,"stderr_deg":1.0,"slope":0.5,"x_range":[0.0,1.0],"points":5,"r2":0.9}"#,
        )
        .unwrap();
        assert_eq!(f.fit().map(|a| a.points), Some(5));
    }
}
