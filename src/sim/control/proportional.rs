//! The P-only baseline: `u* = -kp s` on the sliding variables (17)–(18) of the robot's own
//! measured velocity, turned to the world frame and clamped to `max_force` in norm.
//!
//! Under viscous drag `-linear v` it leaves a steady speed error: along the target, the team's
//! `N` robots give `N kp (v_des - v) = linear v`, so `v = v_des N kp / (N kp + linear)` and the
//! error is `v_des - v = v_des linear / (N kp + linear)` (while no robot saturates).

use super::command::{TransportTarget, clamp_norm, to_world};
use super::law::{Bound, ControlLaw, Defaults, LawParam, LawSpec, LawSystems};
use super::sliding_mode::SlidingVariables;
use crate::sim::robot::{ForceCommand, ForceLimit};
use crate::sim::robot::{RobotKind, RobotSpec};
use crate::sim::sensors::VelocitySensor;
use bevy::math::DVec2;
use bevy::prelude::*;

/// The P gain, the same for every robot of a team: `Proportional(kp: 4.0)`.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProportionalGains {
    /// Gain, N/(m/s).
    pub kp: f64,
}

/// The P law for one robot: its measured velocity (world, m/s), the target, the gain and its
/// limit (N) -> the sliding variables and the force (world, N).
///
/// ```
/// use bevy::math::DVec2;
/// use cotransport::sim::control::proportional::{proportional_force, ProportionalGains};
/// use cotransport::sim::control::TransportTarget;
/// let target = TransportTarget { speed: 0.1, direction: 0.0 };
/// let (_, u) = proportional_force(DVec2::new(0.09, 0.0), &target, &ProportionalGains { kp: 4.0 }, 1.0);
/// assert!((u - DVec2::new(0.04, 0.0)).length() < 1e-15);
/// ```
pub fn proportional_force(
    velocity: DVec2,
    target: &TransportTarget,
    gains: &ProportionalGains,
    max_force: f64,
) -> (SlidingVariables, DVec2) {
    let s = super::sliding_mode::sliding_variables(velocity, target);
    let u_star = -gains.kp * DVec2::new(s.s1, s.s2);
    (s, clamp_norm(to_world(u_star, target.direction), max_force))
}

/// Each robot's P controller: its own velocity sensor, target, gain and limit; its own
/// command. Nothing shared.
pub fn proportional_control(
    mut robots: Query<(
        &VelocitySensor,
        &TransportTarget,
        &ProportionalGains,
        &ForceLimit,
        &mut ForceCommand,
        &mut SlidingVariables,
    )>,
) {
    for (velocity, target, gains, limit, mut command, mut s) in &mut robots {
        let (sv, u) = proportional_force(velocity.0, target, gains, limit.0);
        command.0 = u;
        *s = sv;
    }
}

impl ControlLaw for ProportionalGains {
    fn name(&self) -> String {
        "Proportional".into()
    }
    fn kind(&self) -> RobotKind {
        RobotKind::PointMass
    }
    fn band(&self) -> [f64; 2] {
        super::law::default_band(RobotKind::PointMass)
    }
    fn params(&self) -> Vec<LawParam> {
        vec![LawParam::new("kp", self.kp, "N/(m/s)", Bound::Positive(1e-9, 1e9))]
    }
    fn systems(&self) -> LawSystems {
        super::law::one_system(proportional_control)
    }
    fn equip(&self, robot: &mut EntityCommands, _spec: &RobotSpec) {
        robot.insert(*self);
    }
    fn retune(&self, world: &mut World) {
        super::law::retune_all(world, *self);
    }
}

impl LawSpec for ProportionalGains {
    fn law(&self) -> Box<dyn ControlLaw> {
        Box::new(*self)
    }
    /// `kp = f / 0.01 m/s`: full force at the paper's boundary layer.
    fn default_for(at: &Defaults<'_>) -> Self {
        ProportionalGains { kp: at.force_limit() / 0.01 }
    }
}
