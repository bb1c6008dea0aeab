//! The paper's law as written, before its boundary layer: `u1* = -k1 sgn(s1)` (19),
//! `u2* = -k2 sgn(s2)` (20), on the sliding variables (17)–(18) of the robot's own measured
//! velocity, turned to the world frame and clamped to `max_force` in norm. It chatters: at
//! each step the sign flips about the manifold (Sec. VI replaces `sgn` by `sat`).

use super::command::{TransportTarget, clamp_norm, to_world};
use super::law::{Bound, ControlLaw, Defaults, LawParam, LawSpec, LawSystems};
use super::sliding_mode::{SlidingVariables, sliding_variables};
use crate::sim::robot::{ForceCommand, ForceLimit, RobotKind, RobotSpec};
use crate::sim::sensors::VelocitySensor;
use bevy::math::DVec2;
use bevy::prelude::*;

/// The gains, the same for every robot: `BangBang(k1: 0.1, k2: 0.1)`.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BangBangGains {
    /// Gain along the target, N.
    pub k1: f64,
    /// Gain across the target, N.
    pub k2: f64,
}

/// `sgn(x)`: -1, 0 or 1.
fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The law for one robot: its measured velocity (world, m/s), the target, the gains and its
/// limit (N) -> the sliding variables and the force (world, N).
///
/// ```
/// use bevy::math::DVec2;
/// use cotransport::sim::control::bang_bang::{bang_bang_force, BangBangGains};
/// use cotransport::sim::control::TransportTarget;
/// let target = TransportTarget { speed: 0.1, direction: 0.0 };
/// let (_, u) = bang_bang_force(DVec2::new(0.09, 0.001), &target, &BangBangGains { k1: 0.06, k2: 0.08 }, 1.0);
/// assert_eq!(u, DVec2::new(0.06, -0.08));
/// ```
pub fn bang_bang_force(
    velocity: DVec2,
    target: &TransportTarget,
    gains: &BangBangGains,
    max_force: f64,
) -> (SlidingVariables, DVec2) {
    let s = sliding_variables(velocity, target);
    let u_star = DVec2::new(-gains.k1 * sgn(s.s1), -gains.k2 * sgn(s.s2));
    (s, clamp_norm(to_world(u_star, target.direction), max_force))
}

/// Each robot's law: its own velocity sensor, target, gains and limit; its own command.
pub fn bang_bang_control(
    mut robots: Query<(
        &VelocitySensor,
        &TransportTarget,
        &BangBangGains,
        &ForceLimit,
        &mut ForceCommand,
        &mut SlidingVariables,
    )>,
) {
    for (velocity, target, gains, limit, mut command, mut s) in &mut robots {
        (*s, command.0) = bang_bang_force(velocity.0, target, gains, limit.0);
    }
}

impl ControlLaw for BangBangGains {
    fn name(&self) -> String {
        "BangBang".into()
    }
    fn kind(&self) -> RobotKind {
        RobotKind::PointMass
    }
    fn band(&self) -> [f64; 2] {
        super::law::default_band(RobotKind::PointMass)
    }
    fn params(&self) -> Vec<LawParam> {
        use crate::sim::spec::ranges::FORCE;
        vec![
            LawParam::new("k1", self.k1, "N", Bound::Positive(FORCE.0, FORCE.1)),
            LawParam::new("k2", self.k2, "N", Bound::Positive(FORCE.0, FORCE.1)),
        ]
    }
    fn systems(&self) -> LawSystems {
        super::law::one_system(bang_bang_control)
    }
    fn equip(&self, robot: &mut EntityCommands, _spec: &RobotSpec) {
        robot.insert(*self);
    }
    fn retune(&self, world: &mut World) {
        super::law::retune_all(world, *self);
    }
}

impl LawSpec for BangBangGains {
    fn law(&self) -> Box<dyn ControlLaw> {
        Box::new(*self)
    }
    /// `k1 = k2 = f / sqrt(2)`: both components at full gain stay within the force limit.
    fn default_for(at: &Defaults<'_>) -> Self {
        let k = at.force_limit() / std::f64::consts::SQRT_2;
        BangBangGains { k1: k, k2: k }
    }
}
