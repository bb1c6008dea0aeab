//! What belongs to one experiment: every entity a scene spawns carries [`SceneEntity`], so
//! that a run can be taken down (the window's reset) without touching anything else.

use bevy::prelude::*;

/// Marks every entity a scene spawned (to despawn them on reset).
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct SceneEntity;
