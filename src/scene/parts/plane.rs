//! `kind = "plane"`: a finite rectangular wall at any orientation.

use super::{rect, si3, Aabb, BuildCtx, CheckCtx, PartError, PartKind};
use crate::scene::schema::Dimensionality;
use crate::scene::units::Length;
use crate::sph::Boundaries;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A finite rectangular one-sided wall `NAME` at any orientation, material on the side its
/// normal points to. Given either by its centre `point`, its inward `normal`, an in-plane
/// direction `along` and the half-widths `half_length` (along `along`) and `half_width`
/// (along normal x along), or, in 2D and slab scenes, as the segment `from` -> `to` in the
/// x-z plane with `normal` giving the material side (its part across the segment is taken).
/// In 2D and slab scenes the wall spans the depth (its normal and `along` lie in the x-z
/// plane; `half_width` is not given). With `gate`, a stage's `open = ["NAME"]` removes it (a
/// dam-break release).
///
/// Where it meets another wall at a non-right angle the solver makes no corner images (it
/// composes mirrors only across mutually orthogonal walls, `sph::Boundaries::images`): a
/// particle near such a corner sees each wall's single mirror image, so its kernel sum lacks
/// the corner's part, and a particle that crosses either wall in a step is reflected back
/// (`docs/scenes.md`, "Walls").
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlanePart {
    /// Centre of the rectangle (point form).
    #[serde(default)]
    pub point: Option<[Length; 3]>,
    /// Normal pointing into the material (dimensionless; normalised). In the segment form
    /// only its part across the segment counts.
    pub normal: [f64; 3],
    /// In-plane direction of `half_length` (point form; its part along the normal is
    /// dropped). In 2D and slab scenes it defaults to the in-plane direction in x-z.
    #[serde(default)]
    pub along: Option<[f64; 3]>,
    /// Half-width along `along` (point form).
    #[serde(default)]
    pub half_length: Option<Length>,
    /// Half-width along normal x along (point form, 3D only).
    #[serde(default)]
    pub half_width: Option<Length>,
    /// Segment start in the x-z plane (segment form, 2D and slab; y is ignored).
    #[serde(default)]
    pub from: Option<[Length; 3]>,
    /// Segment end in the x-z plane (segment form).
    #[serde(default)]
    pub to: Option<[Length; 3]>,
    /// Wall friction.
    #[serde(default)]
    pub friction: f64,
    /// Removed by a stage's `open`.
    #[serde(default)]
    pub gate: bool,
}

/// A plane part's rectangle in SI: centre, unit normal, unit in-plane direction u and the
/// half-widths along u and n x u.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneRect {
    /// Centre, m.
    pub center: Vector3<f64>,
    /// Unit normal into the material.
    pub normal: Vector3<f64>,
    /// Unit in-plane direction.
    pub u: Vector3<f64>,
    /// Half-width along u, m.
    pub half_u: f64,
    /// Half-width along n x u, m.
    pub half_v: f64,
}

impl PlaneRect {
    /// The four corners, m.
    pub fn corners(&self) -> [Vector3<f64>; 4] {
        let v = self.normal.cross(&self.u);
        let (a, b) = (self.u * self.half_u, v * self.half_v);
        [
            self.center - a - b,
            self.center + a - b,
            self.center + a + b,
            self.center - a + b,
        ]
    }
}

/// Unit vector of `v`, or None when it has no finite, non-zero length.
fn unit(v: Vector3<f64>) -> Option<Vector3<f64>> {
    let n = v.norm();
    (n.is_finite() && n > 1e-12).then(|| v / n)
}

impl PlanePart {
    /// Its rectangle in a scene of `dimension` whose depth (y) range is centred at `ymid`
    /// with half-depth `yhalf`; `Err` naming the key below `key` for bad geometry.
    pub fn rect(
        &self,
        key: &str,
        dimension: Dimensionality,
        ymid: f64,
        yhalf: f64,
    ) -> Result<PlaneRect, PartError> {
        let k = |s: &str| format!("{key}.{s}");
        let ey = Vector3::y();
        let depth = dimension != Dimensionality::ThreeD;
        let n0 = Vector3::from(self.normal);
        let mut n = unit(n0).ok_or_else(|| {
            (
                k("normal"),
                format!(
                    "{:?} has zero length (or is not finite): a plane needs a direction",
                    self.normal
                ),
            )
        })?;
        if depth && n.y.abs() > 1e-9 {
            return Err((
                k("normal"),
                format!(
                    "{:?} has a y component: in 2D and slab scenes a plane spans the depth, its normal lies in the x-z plane",
                    self.normal
                ),
            ));
        }
        let point_form = self.point.is_some() || self.half_length.is_some() || self.along.is_some();
        let segment_form = self.from.is_some() || self.to.is_some();
        match (point_form, segment_form) {
            (true, true) => {
                return Err((
                    key.to_string(),
                    "give either point (with half_length, along) or from and to, not both".into(),
                ))
            }
            (false, false) => {
                return Err((
                    key.to_string(),
                    "give point, normal and half_length (and along, half_width in 3D), or from, to and normal (2D, slab)".into(),
                ))
            }
            _ => {}
        }
        if segment_form {
            if !depth {
                return Err((
                    k("from"),
                    "the segment form is for 2D and slab scenes; in 3D give point, normal, along, half_length and half_width".into(),
                ));
            }
            let (Some(a), Some(b)) = (self.from, self.to) else {
                return Err((
                    k(if self.from.is_none() { "from" } else { "to" }),
                    "the segment form needs both from and to".into(),
                ));
            };
            let (mut a, mut b) = (si3(&a), si3(&b));
            a.y = 0.0;
            b.y = 0.0;
            let u = unit(b - a).ok_or_else(|| {
                (
                    k("to"),
                    "equals from: a segment of zero length has no extent".to_string(),
                )
            })?;
            n = unit(n - u * n.dot(&u)).ok_or_else(|| {
                (
                    k("normal"),
                    "is parallel to the segment: it must say which side the material is on"
                        .to_string(),
                )
            })?;
            let c = 0.5 * (a + b);
            return Ok(PlaneRect {
                center: Vector3::new(c.x, ymid, c.z),
                normal: n,
                u,
                half_u: 0.5 * (b - a).norm(),
                half_v: yhalf,
            });
        }
        let Some(p) = self.point else {
            return Err((
                k("point"),
                "the point form needs point (the rectangle's centre)".into(),
            ));
        };
        let Some(hl) = self.half_length else {
            return Err((k("half_length"), "the point form needs half_length".into()));
        };
        if !(hl.si > 0.0 && hl.si.is_finite()) {
            return Err((
                k("half_length"),
                format!(
                    "must be positive (a plane of zero extent acts nowhere), got {}",
                    hl.si
                ),
            ));
        }
        let mut c = si3(&p);
        if depth {
            if self.half_width.is_some() {
                return Err((
                    k("half_width"),
                    "in 2D and slab scenes a plane spans the depth: leave half_width out".into(),
                ));
            }
            // The in-plane direction in x-z is y x n (or its opposite: the same rectangle).
            let u = ey.cross(&n);
            if let Some(al) = self.along {
                let al = Vector3::from(al);
                if unit(al).is_none() || al.dot(&u).abs() < 1e-9 * al.norm() {
                    return Err((
                        k("along"),
                        format!(
                            "{:?} does not lie along the plane in the x-z plane",
                            self.along.unwrap_or_default()
                        ),
                    ));
                }
            }
            c.y = ymid;
            return Ok(PlaneRect {
                center: c,
                normal: n,
                u,
                half_u: hl.si,
                half_v: yhalf,
            });
        }
        let Some(al) = self.along else {
            return Err((
                k("along"),
                "a 3D plane needs along, the direction of half_length".into(),
            ));
        };
        let u = unit(Vector3::from(al) - n * Vector3::from(al).dot(&n)).ok_or_else(|| {
            (
                k("along"),
                format!("{al:?} is zero or parallel to the normal: it must lie in the plane"),
            )
        })?;
        let Some(hw) = self.half_width else {
            return Err((k("half_width"), "a 3D plane needs half_width".into()));
        };
        if !(hw.si > 0.0 && hw.si.is_finite()) {
            return Err((
                k("half_width"),
                format!(
                    "must be positive (a plane of zero extent acts nowhere), got {}",
                    hw.si
                ),
            ));
        }
        Ok(PlaneRect {
            center: c,
            normal: n,
            u,
            half_u: hl.si,
            half_v: hw.si,
        })
    }

    fn rect_in(&self, key: &str, cx: &CheckCtx) -> Result<PlaneRect, PartError> {
        let s = cx.scene;
        let (lo, hi) = (cx.dom.0, cx.dom.1);
        let (ymid, yhalf) = if cx.two_d {
            (0.0, 1.0)
        } else {
            (0.5 * (lo[1] + hi[1]), 0.5 * (hi[1] - lo[1]))
        };
        self.rect(key, s.domain.dimension, ymid, yhalf)
    }
}

impl PartKind for PlanePart {
    fn bounds(&self, key: &str, cx: &CheckCtx) -> Result<Aabb, PartError> {
        let r = self.rect_in(key, cx)?;
        let cs = r.corners();
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for c in cs {
            for a in 0..3 {
                lo[a] = lo[a].min(c[a]);
                hi[a] = hi[a].max(c[a]);
            }
        }
        Ok((lo, hi))
    }

    fn friction(&self) -> f64 {
        self.friction
    }

    fn cuts(&self, fill: &Aabb, cx: &CheckCtx) -> bool {
        let Ok(r) = self.rect_in("", cx) else {
            return false;
        };
        let wall = rect("", r.center, r.normal, r.u, r.half_u, r.half_v, 0.0);
        let tol = 1e-9;
        let mut sides = (false, false);
        let mut covered = false;
        for m in 0..8 {
            let mut x = Vector3::zeros();
            for a in 0..3 {
                x[a] = if m & (1 << a) == 0 {
                    fill.0[a]
                } else {
                    fill.1[a]
                };
            }
            if cx.two_d {
                x.y = 0.0;
            }
            let d = wall.distance(&x);
            sides.0 |= d < -tol;
            sides.1 |= d > tol;
            covered |= wall.covers(&x);
        }
        sides.0 && sides.1 && covered
    }

    fn build(&self, name: &str, cx: &BuildCtx, b: &mut Boundaries) {
        let r = self
            .rect(name, cx.dimension, cx.ymid, cx.yhalf)
            .expect("a validated plane has a rectangle");
        b.add_wall(rect(
            name,
            r.center,
            r.normal,
            r.u,
            r.half_u,
            r.half_v,
            self.friction,
        ));
    }

    fn gated(&self) -> bool {
        self.gate
    }
}
