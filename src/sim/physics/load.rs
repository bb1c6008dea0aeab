//! The load's spec: its outline in its own frame, its mass and inertia, its starting pose
//! and its drag (scene syntax `load: (...)`), and its validation.

pub use super::shape::ShapeSpec;
use super::shape::{Polygon, ShapeProperties};
use crate::sim::spec::{Check, ranges};
use serde::{Deserialize, Serialize};

/// Viscous drag on the load (scene field `load.drag`): a force `-linear v` at the load's own
/// CG and a torque `-angular w`, evaluated every step.
#[derive(bevy::prelude::Component, Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadDrag {
    /// N s/m
    pub linear: f64,
    /// N m s
    pub angular: f64,
}

/// The payload: a rigid body held above the ground (no friction), or sliding on it (`ground_friction`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadSpec {
    /// Outline in the load frame B, whose origin is the load's centre of gravity.
    pub shape: ShapeSpec,
    /// Mass `m_o`, kg.
    pub mass: f64,
    /// Moment of inertia about the CG `I_o`, kg m². When omitted, that of a uniform
    /// plate of the shape (which then must have its centroid at the origin).
    #[serde(default)]
    pub inertia: Option<f64>,
    /// Initial pose of the load frame in the world.
    #[serde(default)]
    pub pose: PoseSpec,
    /// Viscous drag: a force `-linear v` at the load's CG (N s/m) and a torque `-angular w`
    /// (N m s). Omitted: none (the paper's load is held above the ground).
    #[serde(default)]
    pub drag: Option<LoadDrag>,
    /// Coulomb friction of the load on the floor, scene syntax `ground_friction: Some((mu: 0.4))`
    /// (see [`GroundFriction`](super::friction::GroundFriction)). Omitted: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_friction: Option<GroundFrictionSpec>,
}

/// The load's friction on the floor (`load.ground_friction`): Coulomb friction of coefficient
/// `mu` with the load's own weight `m_o g` (g = 9.81 m/s²) as the normal force.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundFrictionSpec {
    /// Coulomb coefficient `mu` of the load on the floor.
    pub mu: f64,
}

/// A planar pose.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// m
    #[serde(default)]
    pub x: f64,
    /// m
    #[serde(default)]
    pub y: f64,
    /// Orientation, degrees counter-clockwise.
    #[serde(default)]
    pub theta_deg: f64,
}

impl LoadSpec {
    /// The outline as a polygon in the load frame (a circle as 64 sides, for drawing and the
    /// checks of a polygon; its collider and its mass properties are the exact disc's).
    pub fn polygon(&self) -> Polygon {
        Polygon::from_shape(&self.shape)
    }

    /// The moment of inertia about the CG, kg m²: the given one, or that of a uniform plate of
    /// the shape.
    pub fn inertia(&self) -> f64 {
        self.inertia.unwrap_or_else(|| ShapeProperties::of(&self.shape).polar_moment_about_centroid_per_kg * self.mass)
    }
}

/// How far outside the load's outline an attachment point may lie and still count as on
/// it, m (1 mm: a grasp on the edge, given with a few digits).
pub const ATTACH_TOLERANCE_M: f64 = 1e-3;

/// How far from the origin the centroid of a shape may lie when its inertia is computed
/// from it, m.
pub const CENTROID_TOLERANCE_M: f64 = 1e-6;

/// Checks `load: (...)` but its drag (`load.mass`, `load.inertia`, `load.pose`, `load.shape`
/// and, without an inertia, the shape's centroid); returns its outline when the shape can be
/// used for geometry (the later checks of points and overlaps need it).
pub fn validate(c: &mut Check, load: &LoadSpec) -> Option<Polygon> {
    use ranges::*;
    c.positive_within("load.mass", load.mass, MASS);
    if let Some(i) = load.inertia {
        c.positive_within("load.inertia", i, INERTIA);
    }
    c.within("load.pose.x", load.pose.x, POSITION);
    c.within("load.pose.y", load.pose.y, POSITION);
    c.within("load.pose.theta_deg", load.pose.theta_deg, ANGLE_DEG);
    let shape_ok = validate_shape(c, &load.shape);
    if shape_ok && load.inertia.is_none() {
        let centroid = ShapeProperties::of(&load.shape).centroid;
        if centroid[0].hypot(centroid[1]) > CENTROID_TOLERANCE_M {
            c.fail(
                "load.inertia",
                format!(
                    "omitted, so it would be that of a uniform plate, but the shape's centroid is at ({:.6}, {:.6}) m, not at the origin (the load's CG); give the inertia or centre the shape",
                    centroid[0], centroid[1]
                ),
            );
        }
    }

    shape_ok.then(|| load.polygon())
}

/// Checks `load.drag` and `load.ground_friction`.
pub fn validate_drag(c: &mut Check, load: &LoadSpec) {
    if let Some(f) = load.ground_friction {
        c.positive_within("load.ground_friction.mu", f.mu, ranges::FRICTION);
    }
    if let Some(d) = load.drag {
        c.non_negative_within("load.drag.linear", d.linear, (0.0, 1e6, "N s/m"));
        c.non_negative_within("load.drag.angular", d.angular, (0.0, 1e6, "N m s"));
    }
}

/// A point of the load frame inside the load's outline (within the attachment tolerance).
pub fn inside(load: &LoadSpec, outline: &Polygon, (x, y): (f64, f64)) -> bool {
    match load.shape {
        ShapeSpec::Circle(radius) => x.hypot(y) <= radius + ATTACH_TOLERANCE_M,
        _ => outline.contains([x, y], ATTACH_TOLERANCE_M),
    }
}

/// Checks the shape; returns whether it is usable for geometry (and for parry: a polygon
/// with a real area, no repeated or collinear vertices, simple).
fn validate_shape(c: &mut Check, shape: &ShapeSpec) -> bool {
    use ranges::{MAX_VERTICES, SHAPE};
    let before = c.0.len();
    match shape {
        ShapeSpec::Circle(r) => c.positive_within("load.shape.Circle.radius", *r, SHAPE),
        ShapeSpec::Box(w, h) => {
            c.positive_within("load.shape.Box.width", *w, (SHAPE.0, 2.0 * SHAPE.1, SHAPE.2));
            c.positive_within("load.shape.Box.height", *h, (SHAPE.0, 2.0 * SHAPE.1, SHAPE.2));
        }
        ShapeSpec::Polygon(v) => {
            if v.len() < 3 {
                c.fail("load.shape", format!("a polygon needs at least 3 vertices, got {}", v.len()));
            } else if v.len() > MAX_VERTICES {
                c.fail("load.shape", format!("a polygon has at most {MAX_VERTICES} vertices, got {}", v.len()));
            } else if let Some(k) = v.iter().position(|(x, y)| !(x.is_finite() && y.is_finite())) {
                c.fail(format!("load.shape[{k}]"), format!("must be finite, got {:?}", v[k]));
            } else if let Some(k) = v.iter().position(|(x, y)| x.abs() > SHAPE.1 || y.abs() > SHAPE.1) {
                c.fail(
                    format!("load.shape[{k}]"),
                    format!("must lie within {} m of the origin on each axis, got {:?}", SHAPE.1, v[k]),
                );
            } else {
                polygon_quality(c, v);
            }
        }
    }
    c.0.len() == before
}

/// A polygon parry can build and that means a plate: no vertex repeating its predecessor, none
/// on the line through its neighbours, a simple outline, an area not negligible against its
/// bounding box. The tolerances are relative to the outline's size.
fn polygon_quality(c: &mut Check, v: &[(f64, f64)]) {
    let p = Polygon { vertices: v.iter().map(|&(x, y)| [x, y]).collect() };
    let (lo, hi) = v.iter().fold(([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]), |(lo, hi), &(x, y)| {
        ([lo[0].min(x), lo[1].min(y)], [hi[0].max(x), hi[1].max(y)])
    });
    let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
    let size = w.hypot(h);
    let area = p.signed_area().abs();
    if area < 1e-9 {
        c.fail("load.shape", format!("polygon has no area: {area:.1e} m² (at least 1e-9 m² needed)"));
        return;
    }
    if w < ranges::SHAPE.0 || h < ranges::SHAPE.0 {
        c.fail(
            "load.shape",
            format!(
                "polygon's bounding box is {w:.3e} m x {h:.3e} m; each side must be at least {} m",
                ranges::SHAPE.0
            ),
        );
        return;
    }
    let n = v.len();
    for k in 0..n {
        let (a, b) = (v[(k + n - 1) % n], v[k]);
        let gap = (b.0 - a.0).hypot(b.1 - a.1);
        if gap <= 1e-6 * size {
            c.fail(format!("load.shape[{k}]"), format!("{b:?} repeats the vertex before it ({gap:.1e} m apart)"));
            return;
        }
    }
    for k in 0..n {
        let (a, b, d) = (v[(k + n - 1) % n], v[k], v[(k + 1) % n]);
        let (ab, bd) = ((b.0 - a.0, b.1 - a.1), (d.0 - b.0, d.1 - b.1));
        let (lab, lbd) = (ab.0.hypot(ab.1), bd.0.hypot(bd.1));
        if (ab.0 * bd.1 - ab.1 * bd.0).abs() <= 1e-9 * lab * lbd {
            c.fail(format!("load.shape[{k}]"), format!("{b:?} lies on the line through its neighbours: drop it"));
            return;
        }
    }
    if area < 1e-3 * w * h {
        c.fail(
            "load.shape",
            format!("polygon's area {area:.3e} m² is negligible against its {w:.3e} m x {h:.3e} m bounding box (at least 1e-3 of it)"),
        );
    } else if p.self_intersects() {
        c.fail("load.shape", "polygon edges cross each other (it must be simple)");
    }
}
