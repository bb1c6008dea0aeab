//! Open loop: every robot pushes `min(force, max_force)` along the broadcast direction `phi`,
//! whatever it measures. It shows why feedback is needed: on a team whose forces do not act
//! through the load's CG the load turns, and with it the direction the pushes move it.

use super::command::TransportTarget;
use super::law::{Bound, ControlLaw, Defaults, LawParam, LawSpec, LawSystems};
use super::sliding_mode::SlidingVariables;
use crate::sim::robot::{ForceCommand, ForceLimit};
use crate::sim::robot::{RobotKind, RobotSpec};
use crate::sim::sensors::VelocitySensor;
use bevy::math::DVec2;
use bevy::prelude::*;

/// The push, the same for every robot of a team.
/// The scene writes `ConstantPush(force: 0.05)`.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstantPushGains {
    /// Force, N.
    pub force: f64,
}

/// The open-loop command: `min(force, max_force)` along `phi` (world frame, N).
///
/// ```
/// use cotransport::sim::control::constant_push::constant_push_force;
/// use cotransport::sim::control::TransportTarget;
/// let u = constant_push_force(&TransportTarget { speed: 0.1, direction: 0.0 }, 0.3, 0.1);
/// assert_eq!(u.x, 0.1);
/// ```
pub fn constant_push_force(target: &TransportTarget, force: f64, max_force: f64) -> DVec2 {
    DVec2::from_angle(target.direction) * force.min(max_force)
}

/// Each robot's push: its own target, push and limit. Its velocity sensor is read only for
/// the sliding variables it reports (telemetry); the command does not use it.
pub fn constant_push_control(
    mut robots: Query<(
        &VelocitySensor,
        &TransportTarget,
        &ConstantPushGains,
        &ForceLimit,
        &mut ForceCommand,
        &mut SlidingVariables,
    )>,
) {
    for (velocity, target, gains, limit, mut command, mut s) in &mut robots {
        command.0 = constant_push_force(target, gains.force, limit.0);
        *s = super::sliding_mode::sliding_variables(velocity.0, target);
    }
}

impl ControlLaw for ConstantPushGains {
    fn name(&self) -> String {
        "ConstantPush".into()
    }
    fn kind(&self) -> RobotKind {
        RobotKind::PointMass
    }
    fn band(&self) -> [f64; 2] {
        super::law::default_band(RobotKind::PointMass)
    }
    fn params(&self) -> Vec<LawParam> {
        use crate::sim::spec::ranges::FORCE;
        vec![LawParam::new("force", self.force, "N", Bound::NonNegative(0.0, FORCE.1))]
    }
    fn systems(&self) -> LawSystems {
        super::law::one_system(constant_push_control)
    }
    fn equip(&self, robot: &mut EntityCommands, _spec: &RobotSpec) {
        robot.insert(*self);
    }
    fn retune(&self, world: &mut World) {
        super::law::retune_all(world, *self);
    }
}

impl LawSpec for ConstantPushGains {
    fn law(&self) -> Box<dyn ControlLaw> {
        Box::new(*self)
    }
    /// With drag, the force that holds `v_des` against it, `linear v_des / N`; without,
    /// `f / 2`.
    fn default_for(at: &Defaults<'_>) -> Self {
        let force = at.team.load.drag.map(|d| d.linear * at.target_speed / at.robots()).filter(|&x| x > 0.0);
        ConstantPushGains { force: force.unwrap_or(at.force_limit() / 2.0) }
    }
}
