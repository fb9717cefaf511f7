//! Walls from the scene's geometry, and the parts the measurements use (the first slit floor,
//! the first plate).

use super::{si3, RunError};
use crate::scene::schema::*;
use crate::sph::{Boundaries, Outflow, Periodic, Wall, WallExtent};
use nalgebra::Vector3;

fn rect(
    name: &str,
    c: Vector3<f64>,
    n: Vector3<f64>,
    u: Vector3<f64>,
    hu: f64,
    hv: f64,
    mu: f64,
) -> Wall {
    Wall::plane(name, c, n)
        .with_extent(WallExtent::Rect {
            u,
            half_u: hu,
            half_v: hv,
        })
        .with_friction(mu)
}

/// Walls from the geometry: box side walls and floor (rectangles), slit floors as two floor
/// segments plus the gate over the slit (a wall named after the part), orifice floors as four
/// rectangles around a square hole of the orifice's area (the solver has no annulus extent),
/// plates as discs; front/back walls or a periodic depth for slabs; outflow outside the domain.
pub(super) fn build_walls(s: &Scene, h0: f64) -> Result<Boundaries, RunError> {
    let mut b = Boundaries::none();
    let lo = si3(&s.domain.min);
    let hi = si3(&s.domain.max);
    let two_d = s.domain.dimension == Dimensionality::TwoD;
    let slab = s.domain.dimension == Dimensionality::Slab;
    let (ex, ey, ez) = (Vector3::x(), Vector3::y(), Vector3::z());
    // Depth half-width of floors: the domain's (2D: any, y is 0).
    let ymid = if two_d { 0.0 } else { 0.5 * (lo.y + hi.y) };
    let yhalf = if two_d { 1.0 } else { 0.5 * (hi.y - lo.y) };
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
    let floor_heights: Vec<f64> = s
        .geometry
        .values()
        .filter_map(|p| match p {
            Part::SlitFloor { z, .. } | Part::OrificeFloor { z, .. } => Some(z.si),
            _ => None,
        })
        .collect();
    for (name, p) in &s.geometry {
        match p {
            Part::Box {
                min, max, friction, ..
            } => {
                let (a, c) = (si3(min), si3(max));
                let m = 0.5 * (a + c);
                let half = 0.5 * (c - a);
                let (yc, yh) = if two_d { (0.0, 1.0) } else { (m.y, half.y) };
                b.add_wall(rect(
                    &format!("{name}.x-"),
                    Vector3::new(a.x, yc, m.z),
                    ex,
                    ez,
                    half.z,
                    yh,
                    *friction,
                ));
                b.add_wall(rect(
                    &format!("{name}.x+"),
                    Vector3::new(c.x, yc, m.z),
                    -ex,
                    ez,
                    half.z,
                    yh,
                    *friction,
                ));
                if s.domain.dimension == Dimensionality::ThreeD {
                    b.add_wall(rect(
                        &format!("{name}.y-"),
                        Vector3::new(m.x, a.y, m.z),
                        ey,
                        ez,
                        half.z,
                        half.x,
                        *friction,
                    ));
                    b.add_wall(rect(
                        &format!("{name}.y+"),
                        Vector3::new(m.x, c.y, m.z),
                        -ey,
                        ez,
                        half.z,
                        half.x,
                        *friction,
                    ));
                }
                // A box standing on a slit or orifice floor has that floor as its bottom.
                if !floor_heights.iter().any(|z| (z - a.z).abs() < 1e-9) {
                    b.add_wall(rect(
                        &format!("{name}.floor"),
                        Vector3::new(m.x, yc, a.z),
                        ez,
                        ex,
                        half.x,
                        yh,
                        *friction,
                    ));
                }
            }
            Part::SlitFloor {
                z,
                x_min,
                x_max,
                center,
                width,
                gate,
                friction,
            } => {
                let (z, c, w2) = (z.si, center.si, width.si / 2.0);
                let (l0, l1) = (x_min.si, c - w2);
                let (r0, r1) = (c + w2, x_max.si);
                if l1 > l0 {
                    b.add_wall(rect(
                        &format!("{name}.left"),
                        Vector3::new(0.5 * (l0 + l1), ymid, z),
                        ez,
                        ex,
                        0.5 * (l1 - l0),
                        yhalf,
                        *friction,
                    ));
                }
                if r1 > r0 {
                    b.add_wall(rect(
                        &format!("{name}.right"),
                        Vector3::new(0.5 * (r0 + r1), ymid, z),
                        ez,
                        ex,
                        0.5 * (r1 - r0),
                        yhalf,
                        *friction,
                    ));
                }
                if *gate {
                    b.add_wall(rect(
                        name,
                        Vector3::new(c, ymid, z),
                        ez,
                        ex,
                        w2,
                        yhalf,
                        *friction,
                    ));
                }
            }
            Part::OrificeFloor {
                z,
                center,
                diameter,
                gate,
                friction,
            } => {
                let (z, cx, cy) = (z.si, center[0].si, center[1].si);
                // Square hole of the orifice's area: side a = sqrt(pi) D / 2.
                let a2 = 0.25 * std::f64::consts::PI.sqrt() * diameter.si;
                let (x0, x1, y0, y1) = (lo.x, hi.x, lo.y, hi.y);
                let pieces = [
                    ("x-", (x0, cx - a2), (y0, y1)),
                    ("x+", (cx + a2, x1), (y0, y1)),
                    ("y-", (cx - a2, cx + a2), (y0, cy - a2)),
                    ("y+", (cx - a2, cx + a2), (cy + a2, y1)),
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
                            *friction,
                        ));
                    }
                }
                if *gate {
                    b.add_wall(rect(
                        name,
                        Vector3::new(cx, cy, z),
                        ez,
                        ex,
                        a2,
                        a2,
                        *friction,
                    ));
                }
            }
            Part::Plate {
                center,
                diameter,
                friction,
            } => {
                let c = si3(center);
                if two_d {
                    b.add_wall(rect(
                        name,
                        Vector3::new(c.x, 0.0, c.z),
                        ez,
                        ex,
                        diameter.si / 2.0,
                        1.0,
                        *friction,
                    ));
                } else {
                    b.add_wall(
                        Wall::plane(name, c, ez)
                            .with_extent(WallExtent::Disc {
                                radius: diameter.si / 2.0,
                            })
                            .with_friction(*friction),
                    );
                }
            }
        }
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
    s.geometry.iter().find_map(|(n, p)| match p {
        Part::SlitFloor {
            z,
            x_min,
            x_max,
            center,
            width,
            ..
        } => Some((n.clone(), z.si, x_min.si, x_max.si, center.si, width.si)),
        _ => None,
    })
}

/// The scene's first plate (the pile measurements' plate): name, centre, radius.
pub(super) fn first_plate(scene: &Scene) -> Option<(String, Vector3<f64>, f64)> {
    scene.geometry.iter().find_map(|(n, p)| match p {
        Part::Plate {
            center, diameter, ..
        } => Some((n.clone(), si3(center), diameter.si / 2.0)),
        _ => None,
    })
}
