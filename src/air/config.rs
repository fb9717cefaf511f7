//! The `[air]` table of a scene: gas properties, grid, drag law and boundary conditions.
//! Quantities accept units (`crate::scene::units`); defaults are air at 1 atm and 20 C.

use serde::{Deserialize, Serialize};

use crate::scene::units::{Density, Length, Pressure, Speed, Time, Viscosity};

/// Voidage function xi(Phi) of the drag law (Eq. 12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum VoidageFunction {
    /// Wen & Yu (1966): xi = Phi^-2.65 (default).
    #[default]
    WenYu,
    /// Di Felice (1994): xi = Phi^-beta, beta = 3.7 - 0.65 exp(-(1.5 - log10 Re_p)^2 / 2).
    DiFelice,
}

/// Preconditioner of the CG pressure solve (`air.pressure_solver`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PressureSolver {
    /// A symmetric geometric-multigrid V-cycle (`super::multigrid`; default): iterations per
    /// solve independent of the grid size.
    #[default]
    Multigrid,
    /// Modified incomplete Cholesky, MIC(0) (Bridson 2008): iterations grow with the grid.
    Mic0,
}

/// Boundary condition of one face of the gas box.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FaceBc {
    /// No-slip wall: zero normal and tangential velocity.
    Wall,
    /// Free-slip wall (symmetry plane): zero normal velocity, zero tangential stress.
    Slip,
    /// Open to a reservoir at gauge pressure `pressure` (relative to the ambient
    /// `air.pressure`): the gas flows in or out as the pressure field demands.
    Open {
        /// Gauge pressure of the reservoir (default 0: the ambient).
        #[serde(default = "zero_pressure")]
        pressure: Pressure,
    },
    /// Gas blown in with a uniform `velocity` along the inward normal (no-slip tangentially).
    Inflow {
        /// Inward normal speed.
        velocity: Speed,
    },
}

fn zero_pressure() -> Pressure {
    Pressure::new(0.0)
}

impl FaceBc {
    /// Whether the normal velocity on this face is fixed (wall, slip, inflow).
    pub fn fixed_normal(&self) -> bool {
        !matches!(self, FaceBc::Open { .. })
    }
}

/// Boundary conditions of the six faces of the gas box (the scene's domain box).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Faces {
    /// Face x = x_min.
    #[serde(default = "wall")]
    pub x_min: FaceBc,
    /// Face x = x_max.
    #[serde(default = "wall")]
    pub x_max: FaceBc,
    /// Face y = y_min (a slab's back).
    #[serde(default = "wall")]
    pub y_min: FaceBc,
    /// Face y = y_max (a slab's front).
    #[serde(default = "wall")]
    pub y_max: FaceBc,
    /// Face z = z_min (the floor).
    #[serde(default = "wall")]
    pub z_min: FaceBc,
    /// Face z = z_max (the top; open by default).
    #[serde(default = "open")]
    pub z_max: FaceBc,
}

fn wall() -> FaceBc {
    FaceBc::Wall
}
fn open() -> FaceBc {
    FaceBc::Open {
        pressure: zero_pressure(),
    }
}

impl Default for Faces {
    fn default() -> Self {
        Faces {
            x_min: wall(),
            x_max: wall(),
            y_min: wall(),
            y_max: wall(),
            z_min: wall(),
            z_max: open(),
        }
    }
}

impl Faces {
    /// The face on `axis` (0 x, 1 y, 2 z), low side (`hi = false`) or high side.
    pub fn get(&self, axis: usize, hi: bool) -> FaceBc {
        match (axis, hi) {
            (0, false) => self.x_min,
            (0, true) => self.x_max,
            (1, false) => self.y_min,
            (1, true) => self.y_max,
            (2, false) => self.z_min,
            _ => self.z_max,
        }
    }

    /// All faces the same.
    pub fn all(bc: FaceBc) -> Self {
        Faces {
            x_min: bc,
            x_max: bc,
            y_min: bc,
            y_max: bc,
            z_min: bc,
            z_max: bc,
        }
    }
}

/// Gas-phase settings (the `[air]` table). Only a scene with `physics.air = true` builds
/// anything from it.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AirConfig {
    /// Ambient (absolute) pressure; the solver works with the gauge pressure above it.
    #[serde(default = "one_atm")]
    pub pressure: Pressure,
    /// Grid cell size (1.25 mm in the paper's hopper); each axis of the domain box must be
    /// a whole number of cells (to 1e-6 relative).
    pub cell: Length,
    /// Air density rho_a (incompressible gas).
    #[serde(default = "air_density")]
    pub density: Density,
    /// Dynamic viscosity mu.
    #[serde(default = "air_viscosity")]
    pub viscosity: Viscosity,
    /// Voidage function xi(Phi) of the drag law.
    #[serde(default)]
    pub voidage: VoidageFunction,
    /// Floor of the voidage used in the gas equations and the drag law (a cell can never
    /// be fuller than random close packing; the floor keeps the drag finite where the
    /// kernel transfer overshoots). Cells at the floor are counted in the report.
    #[serde(default = "min_voidage")]
    pub min_voidage: f64,
    /// Gravity acts on the gas (hydrostatic air pressure, hence buoyancy on the grains).
    #[serde(default = "yes")]
    pub gravity: bool,
    /// Courant number of the gas step: dt_gas (sum |u|/dx + 2 nu sum 1/dx^2) <= cfl, and
    /// grains move at most cfl cells per gas step.
    #[serde(default = "cfl")]
    pub cfl: f64,
    /// Upper bound of the gas step.
    #[serde(default = "dt_max")]
    pub dt_max: Time,
    /// Preconditioner of the pressure CG: `"multigrid"` (default) or `"mic0"`.
    #[serde(default)]
    pub pressure_solver: PressureSolver,
    /// Relative residual at which the pressure solve (preconditioned CG) stops.
    #[serde(default = "tolerance")]
    pub tolerance: f64,
    /// Iteration cap of the pressure solve (a solve that hits it is an error).
    #[serde(default = "max_iterations")]
    pub max_iterations: usize,
    /// Support radius of the IP-to-grid transfer kernel in units of max(IP spacing, cell).
    #[serde(default = "transfer_support")]
    pub transfer_support: f64,
    /// Boundary conditions of the six faces.
    #[serde(default)]
    pub faces: Faces,
}

fn one_atm() -> Pressure {
    Pressure::new(101_325.0)
}
fn air_density() -> Density {
    Density::new(1.205)
}
fn air_viscosity() -> Viscosity {
    Viscosity::new(1.81e-5)
}
fn min_voidage() -> f64 {
    0.3
}
fn yes() -> bool {
    true
}
fn cfl() -> f64 {
    0.5
}
fn dt_max() -> Time {
    Time::new(1e-3)
}
fn tolerance() -> f64 {
    1e-8
}
fn max_iterations() -> usize {
    5000
}
fn transfer_support() -> f64 {
    2.0
}

impl AirConfig {
    /// Air at 1 atm and 20 C on cells of `cell` m, default faces.
    pub fn air(cell: f64) -> Self {
        AirConfig {
            pressure: one_atm(),
            cell: Length::new(cell),
            density: air_density(),
            viscosity: air_viscosity(),
            voidage: VoidageFunction::WenYu,
            min_voidage: min_voidage(),
            gravity: true,
            cfl: cfl(),
            dt_max: dt_max(),
            pressure_solver: PressureSolver::default(),
            tolerance: tolerance(),
            max_iterations: max_iterations(),
            transfer_support: transfer_support(),
            faces: Faces::default(),
        }
    }

    /// Cells per axis and cell size for the box [lo, hi] (in 2D the y axis is one cell of
    /// the whole extent); each other axis must be a whole number of cells (1e-6 relative).
    pub fn cells(
        &self,
        lo: [f64; 3],
        hi: [f64; 3],
        two_d: bool,
    ) -> Result<([usize; 3], [f64; 3]), (String, String)> {
        let h = self.cell.si;
        let mut n = [0usize; 3];
        let mut d = [0.0; 3];
        for a in 0..3 {
            let len = hi[a] - lo[a];
            if two_d && a == 1 {
                n[a] = 1;
                d[a] = len;
                continue;
            }
            let m = (len / h).round();
            if !(m >= 1.0 && (m * h - len).abs() <= 1e-6 * len) {
                return Err((
                    "air.cell".into(),
                    format!(
                        "the domain's {} extent {len} m is not a whole number of cells of {h} m",
                        ["x", "y", "z"][a]
                    ),
                ));
            }
            n[a] = m as usize;
            d[a] = len / m;
        }
        Ok((n, d))
    }

    /// Check every field; the error names the key (`air.<field>`) and what is allowed.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn validate(&self) -> Result<(), (String, String)> {
        let bad = |k: &str, m: String| Err((format!("air.{k}"), m));
        let pos = |k: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err((
                    format!("air.{k}"),
                    format!("must be positive and finite, got {v}"),
                ))
            }
        };
        pos("cell", self.cell.si)?;
        pos("density", self.density.si)?;
        pos("viscosity", self.viscosity.si)?;
        pos("dt_max", self.dt_max.si)?;
        pos("tolerance", self.tolerance)?;
        if !(self.pressure.si >= 0.0 && self.pressure.si.is_finite()) {
            return bad(
                "pressure",
                format!("must be >= 0, got {}", self.pressure.si),
            );
        }
        if !(self.min_voidage > 0.0 && self.min_voidage < 1.0) {
            return bad(
                "min_voidage",
                format!("must be in (0, 1), got {}", self.min_voidage),
            );
        }
        if !(self.cfl > 0.0 && self.cfl <= 1.0) {
            return bad("cfl", format!("must be in (0, 1], got {}", self.cfl));
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", "must be at least 1".into());
        }
        if !(self.transfer_support >= 1.0 && self.transfer_support <= 4.0) {
            return bad(
                "transfer_support",
                format!("must be in [1, 4], got {}", self.transfer_support),
            );
        }
        for (axis, name) in ["x", "y", "z"].iter().enumerate() {
            for hi in [false, true] {
                if let FaceBc::Inflow { velocity } = self.faces.get(axis, hi) {
                    if !velocity.si.is_finite() {
                        return bad(
                            &format!("faces.{name}_{}", if hi { "max" } else { "min" }),
                            "inflow velocity must be finite".into(),
                        );
                    }
                }
            }
        }
        Ok(())
    }
}
