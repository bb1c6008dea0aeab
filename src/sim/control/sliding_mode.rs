//! The paper's decentralized sliding-mode controller (Sec. IV).
//!
//! In the frame `I_phi` (the world frame turned by the target direction `phi`), a robot's
//! velocity is `(xd*, yd*) = R(-phi) Xd_i`. Its sliding variables are
//! `s1 = xd* - v_des` (17) and `s2 = yd*` (18), and its command
//! `u1* = -k1 sat(s1 / eps1)` (19), `u2* = -k2 sat(s2 / eps2)` (20), where the paper's
//! `sgn` is replaced by the saturation `sat(x) = clamp(x, -1, 1)` with boundary layers
//! `eps1`, `eps2` (Sec. VI) to avoid chattering. The command is turned back to the world
//! frame, `u = R(phi) u*`.
//!
//! **Force limit.** A robot cannot push harder than its actuator allows. When
//! `|u| > max_force` the command is scaled down to norm `max_force`, keeping its direction
//! (clipping each component instead would turn the force away from the one the law asks
//! for). With the paper's `k = 0.4 N` and `0.1 N` limit, the limit is what binds until
//! `|s| < eps / 4`.

use super::command::{TargetFrame, TransportTarget, clamp_norm};
use super::law::{Bound, ControlLaw, Defaults, LawParam, LawSpec, LawSystems};
use crate::sim::robot::{ForceCommand, ForceLimit};
use crate::sim::robot::{RobotKind, RobotSpec};
use crate::sim::sensors::VelocitySensor;
use bevy::math::DVec2;
use bevy::prelude::*;

/// The controller's gains, the same for every robot of a team; the scene writes them
/// `SlidingMode(k1: 0.4, k2: 0.4, eps1: 0.01, eps2: 0.01)`.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlidingModeGains {
    /// Gain along the target direction `k1`, N.
    pub k1: f64,
    /// Gain across the target direction `k2`, N.
    pub k2: f64,
    /// Boundary layer of `s1`, m/s.
    pub eps1: f64,
    /// Boundary layer of `s2`, m/s.
    pub eps2: f64,
}

/// The robot's sliding variables, kept for telemetry.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct SlidingVariables {
    /// `s1 = xd* - v_des` (17), m/s.
    pub s1: f64,
    /// `s2 = yd*` (18), m/s.
    pub s2: f64,
}

/// What the law returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlidingModeOutput {
    /// The sliding variables at this measurement.
    pub s: SlidingVariables,
    /// The force to apply, world frame, norm at most the limit, N.
    pub force: DVec2,
}

/// `sat(x) = clamp(x, -1, 1)`, the boundary-layer replacement of `sgn` (Sec. VI).
#[inline]
pub fn sat(x: f64) -> f64 {
    x.clamp(-1.0, 1.0)
}

/// The sliding variables (17)–(18) of a velocity (world frame, m/s): `s1 = xd* - v_des`,
/// `s2 = yd*` in the frame turned by `phi`.
#[inline]
pub fn sliding_variables(velocity: DVec2, target: &TransportTarget) -> SlidingVariables {
    let v = DVec2::from_angle(-target.direction).rotate(velocity);
    SlidingVariables { s1: v.x - target.speed, s2: v.y }
}

/// [`sliding_variables`] with the target's frame already turned (`frame` is `target`'s).
#[inline]
pub fn sliding_variables_in(velocity: DVec2, target: &TransportTarget, frame: &TargetFrame) -> SlidingVariables {
    let v = frame.to_target.rotate(velocity);
    SlidingVariables { s1: v.x - target.speed, s2: v.y }
}

/// The control law (17)–(20) with `sat`, for one robot: from its own measured velocity
/// (world frame, m/s), the broadcast target, the gains and its force limit (N).
///
/// ```
/// use bevy::math::DVec2;
/// use cotransport::sim::control::{sliding_mode_force, SlidingModeGains, TransportTarget};
/// let gains = SlidingModeGains { k1: 0.4, k2: 0.4, eps1: 0.01, eps2: 0.01 };
/// let target = TransportTarget { speed: 0.1, direction: 0.0 };
/// // At rest: s1 = -0.1, saturated; the 0.4 N the law asks for is clamped to 0.1 N.
/// let out = sliding_mode_force(DVec2::ZERO, &target, &gains, 0.1);
/// assert!((out.s.s1 + 0.1).abs() < 1e-15 && out.s.s2 == 0.0);
/// assert!((out.force - DVec2::new(0.1, 0.0)).length() < 1e-15);
/// ```
#[inline]
pub fn sliding_mode_force(
    velocity: DVec2,
    target: &TransportTarget,
    gains: &SlidingModeGains,
    max_force: f64,
) -> SlidingModeOutput {
    sliding_mode_force_in(velocity, target, &TargetFrame::of(target.direction), gains, max_force)
}

/// [`sliding_mode_force`] with the target's frame already turned (`frame` is `target`'s; see
/// [`TargetFrame`]): the same function of the same inputs, bit for bit.
#[inline]
pub fn sliding_mode_force_in(
    velocity: DVec2,
    target: &TransportTarget,
    frame: &TargetFrame,
    gains: &SlidingModeGains,
    max_force: f64,
) -> SlidingModeOutput {
    let s = sliding_variables_in(velocity, target, frame);
    let u_star = DVec2::new(-gains.k1 * sat(s.s1 / gains.eps1), -gains.k2 * sat(s.s2 / gains.eps2));
    SlidingModeOutput { s, force: clamp_norm(frame.to_world.rotate(u_star), max_force) }
}

/// Each robot's controller. Its query is the decentralization: one robot's own velocity
/// sensor, the target it was told, its gains and force limit, and its own outputs. No load,
/// no other robot, no resource (a test checks this access set).
pub fn sliding_mode_control(
    mut robots: Query<(
        &VelocitySensor,
        &TransportTarget,
        &SlidingModeGains,
        &ForceLimit,
        &mut ForceCommand,
        &mut SlidingVariables,
    )>,
) {
    let mut frame = TargetFrame::of(f64::NAN);
    for (velocity, target, gains, limit, mut command, mut s) in &mut robots {
        let out = sliding_mode_force_in(velocity.0, target, &frame.for_direction(target.direction), gains, limit.0);
        command.0 = out.force;
        *s = out.s;
    }
}

impl ControlLaw for SlidingModeGains {
    fn name(&self) -> String {
        "SlidingMode".into()
    }
    fn kind(&self) -> RobotKind {
        RobotKind::PointMass
    }
    fn band(&self) -> [f64; 2] {
        [self.eps1, self.eps2]
    }
    fn params(&self) -> Vec<LawParam> {
        use crate::sim::spec::ranges::{FORCE, LAYER_SPEED};
        vec![
            LawParam::new("k1", self.k1, "N", Bound::Positive(FORCE.0, FORCE.1)),
            LawParam::new("k2", self.k2, "N", Bound::Positive(FORCE.0, FORCE.1)),
            LawParam::new("eps1", self.eps1, "m/s", Bound::Positive(LAYER_SPEED.0, LAYER_SPEED.1)),
            LawParam::new("eps2", self.eps2, "m/s", Bound::Positive(LAYER_SPEED.0, LAYER_SPEED.1)),
        ]
    }
    fn systems(&self) -> LawSystems {
        super::law::one_system(sliding_mode_control)
    }
    fn equip(&self, robot: &mut EntityCommands, _spec: &RobotSpec) {
        robot.insert(*self);
    }
    fn retune(&self, world: &mut World) {
        super::law::retune_all(world, *self);
    }
}

impl LawSpec for SlidingModeGains {
    fn law(&self) -> Box<dyn ControlLaw> {
        Box::new(*self)
    }
    /// The paper's `k1 = k2 = 4 f` (`f` the team's smallest `max_force`, see
    /// [`Defaults::force_limit`]: full force outside `eps / 4`), `eps1 = eps2 = 0.01 m/s`.
    fn default_for(at: &Defaults<'_>) -> Self {
        let f = at.force_limit();
        SlidingModeGains { k1: 4.0 * f, k2: 4.0 * f, eps1: 0.01, eps2: 0.01 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GAINS: SlidingModeGains = SlidingModeGains { k1: 0.4, k2: 0.3, eps1: 0.01, eps2: 0.02 };

    #[test]
    fn sliding_variables_are_in_the_target_frame() {
        let phi = 30f64.to_radians();
        let target = TransportTarget { speed: 0.1, direction: phi };
        // Exactly the target velocity: both variables vanish, no force.
        let v = DVec2::from_angle(phi) * 0.1;
        let out = sliding_mode_force(v, &target, &GAINS, 10.0);
        assert!(out.s.s1.abs() < 1e-15 && out.s.s2.abs() < 1e-15);
        assert!(out.force.length() < 1e-14);
        // A velocity across the target direction shows up in s2 only.
        let across = DVec2::from_angle(phi + std::f64::consts::FRAC_PI_2) * 0.005;
        let out = sliding_mode_force(v + across, &target, &GAINS, 10.0);
        assert!(out.s.s1.abs() < 1e-15 && (out.s.s2 - 0.005).abs() < 1e-15);
    }

    #[test]
    fn linear_inside_the_boundary_layer_saturated_outside() {
        let target = TransportTarget { speed: 0.1, direction: 0.0 };
        // s1 = +0.005 = eps1 / 2: u1 = -k1 / 2. s2 = -0.04 = -2 eps2: u2 = +k2.
        let out = sliding_mode_force(DVec2::new(0.105, -0.04), &target, &GAINS, 10.0);
        assert!((out.force.x + 0.2).abs() < 1e-12, "{:?}", out.force);
        assert!((out.force.y - 0.3).abs() < 1e-12, "{:?}", out.force);
    }

    #[test]
    fn limit_scales_the_force_keeping_its_direction() {
        let target = TransportTarget { speed: 0.1, direction: 1.0 };
        let v = DVec2::new(-0.3, 0.2);
        let free = sliding_mode_force(v, &target, &GAINS, f64::INFINITY).force;
        let limited = sliding_mode_force(v, &target, &GAINS, 0.1).force;
        assert!((limited.length() - 0.1).abs() < 1e-15);
        assert!(free.normalize().dot(limited.normalize()) > 1.0 - 1e-12);
        // Below the limit the command is untouched.
        let within = sliding_mode_force(v, &target, &GAINS, free.length() + 1e-9).force;
        assert_eq!(within, free);
    }
}
