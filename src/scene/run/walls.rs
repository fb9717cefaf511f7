//! Walls from the scene's parts ([`crate::scene::parts`]), and the parts the measurements use
//! (the first slit floor, the first plate).

use super::RunError;
use crate::scene::parts::BuildCtx;
use crate::scene::schema::*;
use crate::sph::{Boundaries, Outflow, Periodic, Wall};
use nalgebra::Vector3;

/// Walls from the geometry: each part's own (`PartKind::build`, in the order of the parts'
/// names); front/back walls or a periodic depth for slabs; outflow outside the domain.
pub(super) fn build_walls(s: &Scene, h0: f64) -> Result<Boundaries, RunError> {
    let mut b = Boundaries::none();
    let cx = BuildCtx::new(s);
    let (lo, hi) = (cx.lo, cx.hi);
    let two_d = s.domain.dimension == Dimensionality::TwoD;
    let slab = s.domain.dimension == Dimensionality::Slab;
    let ey = Vector3::y();
    if slab {
        match s.domain.depth_boundary {
            DepthBoundary::Walls => {
                let mu = s.domain.front_back_friction;
                b.add_wall(Wall::plane("front", lo, ey).with_friction(mu));
                b.add_wall(Wall::plane("back", hi, -ey).with_friction(mu));
            }
            DepthBoundary::Periodic => b.periodic.push(Periodic {
                axis: 1,
                lo: lo.y,
                hi: hi.y,
            }),
        }
    }
    for (name, p) in &s.geometry {
        p.kind().build(name, &cx, &mut b);
    }
    let _ = h0;
    let big = 1e3;
    // y is unbounded for the outflow in 2D (y = 0) and with a periodic depth (wrapped).
    let (olo, ohi) = if two_d || (slab && s.domain.depth_boundary == DepthBoundary::Periodic) {
        (
            Vector3::new(lo.x, -big, lo.z),
            Vector3::new(hi.x, big, hi.z),
        )
    } else {
        (lo, hi)
    };
    b.outflow.push(Outflow::OutsideBox { lo: olo, hi: ohi });
    Ok(b)
}

/// The scene's first slit floor: name, z, x_min, x_max, centre x, width (m).
pub(super) fn slit_of(s: &Scene) -> Option<(String, f64, f64, f64, f64, f64)> {
    s.geometry.iter().find_map(|(n, p)| {
        p.kind()
            .slit()
            .map(|o| (n.clone(), o.z, o.x_min, o.x_max, o.center, o.width))
    })
}

/// The height of the floor the scene drains through, m: its first slit floor's, else its
/// first floor with an opening (a round orifice); `None` when it has neither.
pub(super) fn drain_floor_of(s: &Scene) -> Option<f64> {
    slit_of(s)
        .map(|o| o.1)
        .or_else(|| s.geometry.values().find_map(|p| p.kind().floor_height()))
}

/// The scene's first plate (the pile measurements' plate): name, centre, radius.
pub(super) fn first_plate(scene: &Scene) -> Option<(String, Vector3<f64>, f64)> {
    scene
        .geometry
        .iter()
        .find_map(|(n, p)| p.kind().plate().map(|q| (n.clone(), q.center, q.radius)))
}
