//! What stops a run: the first failure a step saw, and the bounds beyond which a body is
//! taken to have blown up.

use bevy::prelude::*;

/// Set when a step produced a non-finite or out-of-bounds state: the run must stop.
#[derive(Component, Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct SimFailure {
    /// The first failure: (step, entity named as in the scene, what happened).
    pub first: Option<(u64, String, String)>,
}

/// Bounds beyond which a body is taken to have blown up.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct WorldBounds {
    /// m
    pub radius: f64,
}
