//! `kind = "orifice_floor"`: a horizontal floor with an orifice.

use super::slit_floor::horizontal_cut;
use super::{rect, Aabb, BuildCtx, CheckCtx, PartError, PartKind};
use crate::scene::units::Length;
use crate::sph::Boundaries;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A horizontal floor at height `z` over the whole domain with a circular orifice, built as
/// four rectangles `NAME.x-`, `NAME.x+`, `NAME.y-`, `NAME.y+` around a **square** hole of the
/// orifice's area (the solver has no annulus extent), and with `gate` a square gate `NAME`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OrificeFloor {
    /// Height.
    pub z: Length,
    /// Orifice centre (x, y).
    pub center: [Length; 2],
    /// Orifice diameter.
    pub diameter: Length,
    /// Closed until opened by a stage.
    #[serde(default)]
    pub gate: bool,
    /// Wall friction.
    #[serde(default)]
    pub friction: f64,
}

impl PartKind for OrificeFloor {
    fn bounds(&self, _key: &str, cx: &CheckCtx) -> Result<Aabb, PartError> {
        let dom = &cx.dom;
        Ok((
            [dom.0[0], dom.0[1], self.z.si],
            [dom.1[0], dom.1[1], self.z.si],
        ))
    }

    fn friction(&self) -> f64 {
        self.friction
    }

    fn validate(&self, key: &str, cx: &CheckCtx) -> Result<(), PartError> {
        cx.positive(&format!("{key}.diameter"), self.diameter.si)
    }

    fn cuts(&self, fill: &Aabb, cx: &CheckCtx) -> bool {
        horizontal_cut(
            &self.bounds("", cx).expect("an orifice floor has bounds"),
            fill,
        )
    }

    fn build(&self, name: &str, cx: &BuildCtx, b: &mut Boundaries) {
        let ez = Vector3::z();
        let ex = Vector3::x();
        let friction = self.friction;
        let (z, cx_, cy) = (self.z.si, self.center[0].si, self.center[1].si);
        // Square hole of the orifice's area: side a = sqrt(pi) D / 2.
        let a2 = 0.25 * std::f64::consts::PI.sqrt() * self.diameter.si;
        let (x0, x1, y0, y1) = (cx.lo.x, cx.hi.x, cx.lo.y, cx.hi.y);
        let pieces = [
            ("x-", (x0, cx_ - a2), (y0, y1)),
            ("x+", (cx_ + a2, x1), (y0, y1)),
            ("y-", (cx_ - a2, cx_ + a2), (y0, cy - a2)),
            ("y+", (cx_ - a2, cx_ + a2), (cy + a2, y1)),
        ];
        for (tag, (xa, xb), (ya, yb)) in pieces {
            if xb > xa && yb > ya {
                b.add_wall(rect(
                    &format!("{name}.{tag}"),
                    Vector3::new(0.5 * (xa + xb), 0.5 * (ya + yb), z),
                    ez,
                    ex,
                    0.5 * (xb - xa),
                    0.5 * (yb - ya),
                    friction,
                ));
            }
        }
        if self.gate {
            b.add_wall(rect(
                name,
                Vector3::new(cx_, cy, z),
                ez,
                ex,
                a2,
                a2,
                friction,
            ));
        }
    }

    fn gated(&self) -> bool {
        self.gate
    }

    fn floor_height(&self) -> Option<f64> {
        Some(self.z.si)
    }
}
