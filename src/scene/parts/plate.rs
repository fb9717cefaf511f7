//! `kind = "plate"`: a circular horizontal plate.

use super::slit_floor::horizontal_cut;
use super::{rect, si3, Aabb, BuildCtx, CheckCtx, PartError, PartKind, PlateSite};
use crate::scene::units::Length;
use crate::sph::{Boundaries, Wall, WallExtent};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A circular horizontal plate (material falls off its edge): a disc wall `NAME` (a segment
/// in 2D). The first plate of a scene is the pile measurements' plate.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Plate {
    /// Centre of the top face.
    pub center: [Length; 3],
    /// Diameter.
    pub diameter: Length,
    /// Wall friction.
    #[serde(default)]
    pub friction: f64,
}

impl PartKind for Plate {
    fn bounds(&self, _key: &str, _cx: &CheckCtx) -> Result<Aabb, PartError> {
        let r = self.diameter.si / 2.0;
        let c = si3(&self.center);
        Ok(([c[0] - r, c[1] - r, c[2]], [c[0] + r, c[1] + r, c[2]]))
    }

    fn friction(&self) -> f64 {
        self.friction
    }

    fn validate(&self, key: &str, cx: &CheckCtx) -> Result<(), PartError> {
        cx.positive(&format!("{key}.diameter"), self.diameter.si)
    }

    fn cuts(&self, fill: &Aabb, cx: &CheckCtx) -> bool {
        horizontal_cut(&self.bounds("", cx).expect("a plate has bounds"), fill)
    }

    fn build(&self, name: &str, cx: &BuildCtx, b: &mut Boundaries) {
        let (ex, ez) = (Vector3::x(), Vector3::z());
        let c = si3(&self.center);
        if cx.two_d() {
            b.add_wall(rect(
                name,
                Vector3::new(c.x, 0.0, c.z),
                ez,
                ex,
                self.diameter.si / 2.0,
                1.0,
                self.friction,
            ));
        } else {
            b.add_wall(
                Wall::plane(name, c, ez)
                    .with_extent(WallExtent::Disc {
                        radius: self.diameter.si / 2.0,
                    })
                    .with_friction(self.friction),
            );
        }
    }

    fn plate(&self) -> Option<PlateSite> {
        Some(PlateSite {
            center: si3(&self.center),
            radius: self.diameter.si / 2.0,
        })
    }
}
