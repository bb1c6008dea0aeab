//! Point-mass robots (paper Sec. III): a mass `m_i` rigidly attached at `r_i`, applying a
//! planar force `u_i` at that point, `m_i Xdd_i = u_i - F_i` (1). Their mass is part of the
//! load's compound body (see [`crate::sim::physics`]); here their commands are added to the
//! body's force and torque.

use super::components::{Actuator, ActuatorState, Attachment, ForceCommand};
use crate::sim::physics::{ActuateSystems, Load, LoadState, LoadWrench};
use crate::sim::schedule::SimStep;
use bevy::math::DVec2;
use bevy::prelude::*;

/// A point-mass robot's own physical properties.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct PointMass {
    /// Mass `m_i`, kg.
    pub mass_kg: f64,
}

/// Applies every point-mass robot's force at its attachment point.
pub struct PointMassPlugin;

impl Plugin for PointMassPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(SimStep, apply_point_mass_forces.in_set(ActuateSystems::Robots));
    }
}

/// Adds the robots' forces `u_i` (world frame) to the load body's wrench: the force and its
/// torque about the body origin (the initial composite CG), `tau = sum (R r_i) x u_i`. A robot whose
/// actuator has failed applies nothing; a stuck one its last healthy force.
///
/// The sum is taken in the order Bevy's tables hold the robots: the spawn order within a
/// table, the tables in the order they were made (a leader–follower team's leaders and
/// followers sit in two). Summing the team in index order instead, here and in telemetry,
/// cost +9 % a step on 1,000 robots (callgrind); the order is the same on every run of a
/// scene.
pub fn apply_point_mass_forces(
    mut robots: Query<(&Attachment, &ForceCommand, &mut Actuator), With<PointMass>>,
    load: Single<(&LoadState, &mut LoadWrench), With<Load>>,
) {
    let (state, mut wrench) = load.into_inner();
    let rotation = DVec2::from_angle(state.theta);
    for (attachment, command, mut actuator) in &mut robots {
        let [x, y] = actuator.actuate([command.0.x, command.0.y]);
        if actuator.state != ActuatorState::Failed {
            wrench.add_at(DVec2::new(x, y), rotation.rotate(attachment.in_body));
        }
    }
}
