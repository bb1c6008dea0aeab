//! Point-mass robots (paper Sec. III): a mass `m_i` rigidly attached at `r_i`, applying a
//! planar force `u_i` at that point, `m_i Xdd_i = u_i - F_i` (1). Their mass is part of the
//! load's compound body (see [`crate::sim::physics`]); here their commands are added to the
//! body's force and torque.

use super::components::{Actuator, ActuatorState, Attachment, ForceCommand};
use crate::sim::experiment::{Experiment, ExperimentLoad, TeamMembers};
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

/// Adds the robots' forces `u_i` (world frame) to each load body's wrench: the force and its
/// torque about the body origin (the initial composite CG), `tau = sum (R r_i) x u_i`. A robot whose
/// actuator has failed applies nothing; a stuck one its last healthy force.
///
/// Each experiment's team is summed in the order of its [`TeamMembers`] (by robot index), so
/// that the sum is the same bit for bit alone or beside other experiments.
pub fn apply_point_mass_forces(
    experiments: Query<(&ExperimentLoad, &TeamMembers), With<Experiment>>,
    mut robots: Query<(&Attachment, &ForceCommand, &mut Actuator), With<PointMass>>,
    mut loads: Query<(&LoadState, &mut LoadWrench), With<Load>>,
) {
    for (load, team) in &experiments {
        let Ok((state, mut wrench)) = loads.get_mut(load.0) else { continue };
        let rotation = DVec2::from_angle(state.theta);
        for &e in &team.0 {
            let Ok((attachment, command, mut actuator)) = robots.get_mut(e) else { continue };
            let [x, y] = actuator.actuate([command.0.x, command.0.y]);
            if actuator.state != ActuatorState::Failed {
                wrench.add_at(DVec2::new(x, y), rotation.rotate(attachment.in_body));
            }
        }
    }
}
