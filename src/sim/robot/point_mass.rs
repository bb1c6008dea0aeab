//! Point-mass robots (paper Sec. III): a mass `m_i` rigidly attached at `r_i`, applying a
//! planar force `u_i` at that point, `m_i Xdd_i = u_i - F_i` (1). Their mass is part of the
//! load's compound body (see [`crate::sim::physics`]); here their commands are added to the
//! body's force and torque. A point mass held by a joint (`crate::sim::grasp`) is a body of its
//! own: its command is its body's force.

use super::components::{Actuator, ActuatorState, Attachment, ForceCommand, Robot};
use crate::sim::experiment::{Experiment, ExperimentLoad, InExperiment, TeamMembers};
use crate::sim::physics::{ActuateSystems, Load, LoadState, LoadWrench};
use crate::sim::schedule::SimStep;
use bevy::math::DVec2;
use bevy::prelude::*;
use bevy_rapier2d::prelude::ExternalForce;

/// A point-mass robot's own physical properties.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PointMass {
    /// Mass `m_i`, kg.
    pub mass_kg: f64,
}

/// Applies every point-mass robot's force at its attachment point.
pub struct PointMassPlugin;

impl Plugin for PointMassPlugin {
    fn build(&self, app: &mut App) {
        app.register_required_components::<Experiment, TeamForceTerms>()
            .add_systems(SimStep, apply_point_mass_forces.in_set(ActuateSystems::Robots));
    }
}

/// Adds the robots' forces `u_i` (world frame) to each load body's wrench: the force and its
/// torque about the body origin (the initial composite CG), `tau = sum (R r_i) x u_i`. A robot whose
/// actuator has failed applies nothing; a stuck one its last healthy force.
///
/// Each experiment's team is summed in the order of its [`TeamMembers`] (by robot index), so
/// that the sum is the same bit for bit alone or beside other experiments.
pub fn apply_point_mass_forces(
    mut experiments: Query<(&ExperimentLoad, &TeamMembers, &mut TeamForceTerms), With<Experiment>>,
    mut robots: Query<PointMassActuator, With<PointMass>>,
    mut loads: Query<(&LoadState, &mut LoadWrench), With<Load>>,
) {
    // Each robot's force (world frame, N) and arm (body frame, m) into its experiment's terms
    // by robot index, the robots in the order Bevy's tables hold them; then each team's terms
    // summed in index order.
    let mut current: Option<(Entity, Option<Mut<TeamForceTerms>>)> = None;
    for (of, robot, attachment, command, mut actuator, own_body) in &mut robots {
        if current.as_ref().is_none_or(|(e, _)| *e != of.0) {
            current = Some((
                of.0,
                experiments.get_mut(of.0).ok().map(|(_, team, mut terms)| {
                    terms.0.resize(team.0.len(), None);
                    terms
                }),
            ));
        }
        let Some((_, Some(terms))) = current.as_mut() else { continue };
        let [x, y] = actuator.actuate([command.0.x, command.0.y]);
        if let Some(mut external) = own_body {
            // A body of its own (held by a joint, or free): its force acts on it.
            let force = if actuator.state == ActuatorState::Failed { Vec2::ZERO } else { DVec2::new(x, y).as_vec2() };
            external.force = force;
            if let Some(term) = terms.0.get_mut(robot.index) {
                *term = None;
            }
            continue;
        }
        if let Some(term) = terms.0.get_mut(robot.index) {
            *term = (actuator.state != ActuatorState::Failed).then_some((DVec2::new(x, y), attachment.in_body));
        }
    }
    for (load, _, terms) in &experiments {
        let Ok((state, mut wrench)) = loads.get_mut(load.0) else { continue };
        let rotation = DVec2::from_angle(state.theta);
        for &(force, arm) in terms.0.iter().flatten() {
            wrench.add_at(force, rotation.rotate(arm));
        }
    }
}

/// A point-mass robot as its actuator reads and writes it (its body's force, if it is a body of
/// its own).
type PointMassActuator<'a> =
    (&'a InExperiment, &'a Robot, &'a Attachment, &'a ForceCommand, &'a mut Actuator, Option<&'a mut ExternalForce>);

/// Each robot's force this step (world frame, N) and its arm (body frame, m) by robot index,
/// `None` for a failed one: the terms of an experiment's wrench, summed in index order.
#[derive(Component, Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TeamForceTerms(pub Vec<Option<(DVec2, DVec2)>>);
