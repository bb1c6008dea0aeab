//! The load's spec: its outline in its own frame, its mass and inertia, its starting pose
//! and its drag (scene syntax `load: (...)`), and its validation.

pub use super::shape::ShapeSpec;
use super::shape::{Polygon, ShapeProperties};
use serde::{Deserialize, Serialize};

/// The payload: a rigid body held above the ground (no friction).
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
    pub drag: Option<super::LoadDrag>,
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
