//! A proportional–integral law on the sliding variables, with conditional integration
//! (after Farivarnejad & Berman, ACC 2018).
//!
//! In the target frame `I_phi`, with `s = (s1, s2)` of (17)–(18) from the robot's own
//! measured velocity, the command is `u* = -(kp s_k + ki z_k)`, turned to the world frame and
//! clamped to `max_force` in norm (direction kept). Each robot integrates its own variables,
//! `z_{k+1} = z_k + s_k dt`, **except** at a step where the unclamped command
//! `|-(kp s_k + ki z_k)|` exceeds `max_force` (conditional integration: no windup while the
//! actuator saturates). The command at step `k` uses `z_k`.
//!
//! Under viscous drag `-linear v` the integral supplies the force that holds `v_des`, so the
//! steady speed error is zero where a P law (or the sliding-mode law's boundary layer)
//! leaves one.

use super::command::{LawState, TransportTarget, clamp_norm, to_world};
use super::law::{Bound, ControlLaw, Defaults, LawParam, LawSpec, LawSystems};
use super::sliding_mode::SlidingVariables;
use crate::sim::robot::{ForceCommand, ForceLimit};
use crate::sim::robot::{RobotKind, RobotSpec};
use crate::sim::schedule::SimClock;
use crate::sim::sensors::VelocitySensor;
use bevy::math::DVec2;
use bevy::prelude::*;

/// The PI gains, the same for every robot of a team.
/// The scene writes `PI(kp: 3.0, ki: 4.0)`.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PiGains {
    /// Proportional gain, N/(m/s).
    pub kp: f64,
    /// Integral gain, N/m.
    pub ki: f64,
}

/// A robot's integrator: `z_k` in the target frame (m), and the step it was last used at
/// (an observation that repeats a step does not integrate twice).
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct PiIntegral {
    /// The integral to use at the next new step, `(z1, z2)`, m.
    pub z: DVec2,
    /// The step the last command was computed at, and the integral it used.
    pub used: Option<(u64, DVec2)>,
}

/// What the law returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiOutput {
    /// The sliding variables at this measurement, m/s.
    pub s: SlidingVariables,
    /// The force to apply, world frame, norm at most the limit, N.
    pub force: DVec2,
    /// `z_{k+1}`: `z_k + s_k dt`, or `z_k` when the unclamped command saturated, m.
    pub z_next: DVec2,
    /// Whether the unclamped command exceeded the limit (and so `z` was held).
    pub saturated: bool,
}

/// The PI law for one robot at one step: its measured velocity (world, m/s), the target, the
/// gains, its limit (N), its integral `z_k` (target frame, m) and the step `dt` (s).
///
/// ```
/// use bevy::math::DVec2;
/// use cotransport::sim::control::pi::{pi_force, PiGains};
/// use cotransport::sim::control::TransportTarget;
/// let target = TransportTarget { speed: 0.1, direction: 0.0 };
/// let g = PiGains { kp: 3.0, ki: 4.0 };
/// // 1 mm/s slow with z = 0: u = 3 * 0.001 = 3 mN along x, within the limit: z grows by s dt.
/// let out = pi_force(DVec2::new(0.099, 0.0), &target, &g, 0.1, DVec2::ZERO, 1e-3);
/// assert!((out.force.x - 0.003).abs() < 1e-12 && !out.saturated);
/// assert!((out.z_next.x + 1e-6).abs() < 1e-15);
/// ```
pub fn pi_force(
    velocity: DVec2,
    target: &TransportTarget,
    gains: &PiGains,
    max_force: f64,
    z: DVec2,
    dt: f64,
) -> PiOutput {
    let s = super::sliding_mode::sliding_variables(velocity, target);
    let sv = DVec2::new(s.s1, s.s2);
    let u_star = -(gains.kp * sv + gains.ki * z);
    let saturated = u_star.length() > max_force;
    let z_next = if saturated { z } else { z + sv * dt };
    PiOutput { s, force: clamp_norm(to_world(u_star, target.direction), max_force), z_next, saturated }
}

type PiData<'a> = (
    &'a VelocitySensor,
    &'a TransportTarget,
    &'a PiGains,
    &'a ForceLimit,
    &'a mut PiIntegral,
    &'a mut ForceCommand,
    &'a mut SlidingVariables,
    &'a mut LawState,
);

/// Each robot's PI controller: its own velocity sensor, target, gains, limit and integral;
/// its own command. Its experiment's clock (the step number and `dt`, found through its `InExperiment`) is the only shared input.
pub fn pi_control(clocks: Query<&SimClock>, mut robots: Query<(&crate::sim::experiment::InExperiment, PiData)>) {
    for (of, (velocity, target, gains, limit, mut integral, mut command, mut s, mut state)) in &mut robots {
        let Ok(clock) = clocks.get(of.0) else { continue };
        let z = match integral.used {
            Some((k, z)) if k == clock.step => z,
            _ => integral.z,
        };
        let out = pi_force(velocity.0, target, gains, limit.0, z, clock.dt);
        *integral = PiIntegral { z: out.z_next, used: Some((clock.step, z)) };
        command.0 = out.force;
        *s = out.s;
        state.0 = [z.x, z.y];
    }
}

impl ControlLaw for PiGains {
    fn name(&self) -> String {
        "PI".into()
    }
    fn kind(&self) -> RobotKind {
        RobotKind::PointMass
    }
    fn band(&self) -> [f64; 2] {
        super::law::default_band(RobotKind::PointMass)
    }
    fn params(&self) -> Vec<LawParam> {
        vec![
            LawParam::new("kp", self.kp, "N/(m/s)", Bound::Positive(1e-9, 1e9)),
            LawParam::new("ki", self.ki, "N/m", Bound::NonNegative(0.0, 1e9)),
        ]
    }
    fn state_columns(&self) -> &'static [&'static str] {
        &["z1", "z2"]
    }
    fn systems(&self) -> LawSystems {
        super::law::one_system(pi_control)
    }
    fn equip(&self, robot: &mut EntityCommands, _spec: &RobotSpec) {
        robot.insert((*self, PiIntegral::default(), LawState::default()));
    }
    fn retune(&self, world: &mut World) {
        super::law::retune_all(world, *self);
    }
}

impl LawSpec for PiGains {
    fn law(&self) -> Box<dyn ControlLaw> {
        Box::new(*self)
    }
    /// The P law's `kp = f / 0.01 m/s` and `ki = N kp^2 / (4 M)`: the team (N robots, M kg
    /// with the load) critically damped along the target, `M s'' + N kp s' + N ki s = 0`.
    fn default_for(at: &Defaults<'_>) -> Self {
        let kp = at.force_limit() / 0.01;
        PiGains { kp, ki: at.robots() * kp * kp / (4.0 * at.mass()) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TARGET: TransportTarget = TransportTarget { speed: 0.1, direction: 0.0 };

    #[test]
    fn the_integral_holds_while_the_command_saturates() {
        let g = PiGains { kp: 3.0, ki: 4.0 };
        // At rest: |kp s| = 0.3 N > 0.1 N: saturated, z held, the force is the limit along x.
        let out = pi_force(DVec2::ZERO, &TARGET, &g, 0.1, DVec2::new(0.01, 0.0), 1e-3);
        assert!(out.saturated && out.z_next == DVec2::new(0.01, 0.0));
        assert!((out.force - DVec2::new(0.1, 0.0)).length() < 1e-15, "{:?}", out.force);
        // Unsaturated: u* = -(kp s + ki z) exactly, z + s dt.
        let z = DVec2::new(-0.005, 0.002);
        let out = pi_force(DVec2::new(0.095, 0.01), &TARGET, &g, 1.0, z, 1e-3);
        let s = DVec2::new(-0.005, 0.01);
        let expected = -(3.0 * s + 4.0 * z);
        assert!(!out.saturated && (out.force - expected).length() < 1e-15, "{:?}", out.force);
        assert!((out.z_next - (z + s * 1e-3)).length() < 1e-18);
    }

    #[test]
    fn the_command_is_turned_to_the_world_and_clamped_in_norm() {
        let phi = 1.0;
        let target = TransportTarget { speed: 0.1, direction: phi };
        let g = PiGains { kp: 3.0, ki: 0.0 };
        let v = DVec2::from_angle(phi) * 0.05 + DVec2::from_angle(phi).perp() * 0.02;
        let out = pi_force(v, &target, &g, 0.1, DVec2::ZERO, 1e-3);
        // s = (-0.05, 0.02): u* = (0.15, -0.06), |u*| = 0.1616 > 0.1: scaled to 0.1.
        let u_star = DVec2::new(0.15, -0.06);
        assert!((out.force.length() - 0.1).abs() < 1e-15);
        assert!((out.force.normalize() - DVec2::from_angle(phi).rotate(u_star).normalize()).length() < 1e-12);
    }
}
