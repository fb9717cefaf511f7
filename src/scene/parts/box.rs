//! `kind = "box"`: an open-topped rectangular container.

use super::{rect, si3, Aabb, BuildCtx, CheckCtx, PartError, PartKind};
use crate::scene::schema::Dimensionality;
use crate::scene::units::Length;
use crate::sph::Boundaries;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// An open-topped rectangular container (side walls and a floor) occupying [min, max]: walls
/// `NAME.x-`, `NAME.x+` (and `NAME.y-`, `NAME.y+` in 3D; in a slab the front and back are the
/// domain's) and `NAME.floor`, unless its bottom is at the height of a slit or orifice floor
/// (that floor is its bottom). With `gate`, a stage that opens it removes its side walls at
/// once and keeps its floor (a released block: the fixed-base repose test; material flows off
/// the floor's edges).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BoxPart {
    /// Lower corner.
    pub min: [Length; 3],
    /// Upper corner.
    pub max: [Length; 3],
    /// Wall friction.
    #[serde(default)]
    pub friction: f64,
    /// Side walls removed by a stage's `open`.
    #[serde(default)]
    pub gate: bool,
}

impl PartKind for BoxPart {
    fn bounds(&self, _key: &str, _cx: &CheckCtx) -> Result<Aabb, PartError> {
        Ok((si3(&self.min).into(), si3(&self.max).into()))
    }

    fn friction(&self) -> f64 {
        self.friction
    }

    fn build(&self, name: &str, cx: &BuildCtx, b: &mut Boundaries) {
        let (ex, ey, ez) = (Vector3::x(), Vector3::y(), Vector3::z());
        let friction = self.friction;
        let (a, c) = (si3(&self.min), si3(&self.max));
        let m = 0.5 * (a + c);
        let half = 0.5 * (c - a);
        let (yc, yh) = if cx.two_d() {
            (0.0, 1.0)
        } else {
            (m.y, half.y)
        };
        b.add_wall(rect(
            &format!("{name}.x-"),
            Vector3::new(a.x, yc, m.z),
            ex,
            ez,
            half.z,
            yh,
            friction,
        ));
        b.add_wall(rect(
            &format!("{name}.x+"),
            Vector3::new(c.x, yc, m.z),
            -ex,
            ez,
            half.z,
            yh,
            friction,
        ));
        if cx.dimension == Dimensionality::ThreeD {
            b.add_wall(rect(
                &format!("{name}.y-"),
                Vector3::new(m.x, a.y, m.z),
                ey,
                ez,
                half.z,
                half.x,
                friction,
            ));
            b.add_wall(rect(
                &format!("{name}.y+"),
                Vector3::new(m.x, c.y, m.z),
                -ey,
                ez,
                half.z,
                half.x,
                friction,
            ));
        }
        // A box standing on a slit or orifice floor has that floor as its bottom.
        if !cx.floor_heights.iter().any(|z| (z - a.z).abs() < 1e-9) {
            b.add_wall(rect(
                &format!("{name}.floor"),
                Vector3::new(m.x, yc, a.z),
                ez,
                ex,
                half.x,
                yh,
                friction,
            ));
        }
    }

    fn gated(&self) -> bool {
        self.gate
    }

    /// A gated box opens by losing its side walls (those it built).
    fn gate_walls(&self, name: &str) -> Vec<String> {
        ["x-", "x+", "y-", "y+"]
            .iter()
            .map(|sfx| format!("{name}.{sfx}"))
            .collect()
    }

    fn released_block(&self) -> Option<(Vector3<f64>, Vector3<f64>)> {
        self.gate.then(|| (si3(&self.min), si3(&self.max)))
    }
}
