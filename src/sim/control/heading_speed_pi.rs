//! The PI law for differential-drive robots: the PI of [`super::pi`] on the heading and speed
//! sliding variables of (55), `s_H = wrap(heading - phi)` and `s_V = v - v_des`, from the
//! robot's own estimate.
//!
//! `u_H = -(kp_h s_H + ki_h z_H)`, `u_V = -(kp_v s_V + ki_v z_V)`, per wheel
//! `u_R = u_V + u_H`, `u_L = u_V - u_H` (53), scaled together into the limit as
//! `HeadingSpeed` does. The outputs are wheel torques (N m, limit the motor's `max_torque`),
//! or, with `accel_limit`, rim accelerations (m/s², that limit) that the motor driver tracks
//! (as in [`super::heading_speed`]). Each robot integrates its own `z = (z_H, z_V)`,
//! `z_{k+1} = z_k + s_k dt`, except at a step where the unclamped wheel command exceeds the
//! limit (conditional integration); the command at step `k` uses `z_k`.

use super::command::{LawState, TransportTarget};
use super::heading_speed::{HeadingSpeedGains, MotorServo, scale_into, servo_torques, sliding_variables};
use super::law::{Bound, ControlLaw, Defaults, LawParam, LawSpec, LawSystems};
use super::pi::PiIntegral;
use super::sliding_mode::SlidingVariables;
use crate::sim::robot::{RobotKind, RobotSpec};
use crate::sim::robot::{WheelTorques, diff_drive::DiffDrive};
use crate::sim::schedule::SimClock;
use crate::sim::sensors::{StateEstimate, WheelEncoders};
use bevy::math::DVec2;
use bevy::prelude::*;

/// The heading and speed PI gains, the same for every robot of a team.
/// The scene writes `HeadingSpeedPI(kp_h: 3.0, ki_h: 0.75, kp_v: 0.9, ki_v: 0.225)`.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadingSpeedPiGains {
    /// Heading proportional gain, N m/rad (or m/s² per rad).
    pub kp_h: f64,
    /// Heading integral gain, N m/(rad s).
    pub ki_h: f64,
    /// Speed proportional gain, N m/(m/s).
    pub kp_v: f64,
    /// Speed integral gain, N m/m.
    pub ki_v: f64,
    /// `Some`: rim acceleration commands within this limit, m/s².
    #[serde(default)]
    pub accel_limit: Option<f64>,
}

/// The law's per-wheel command before the driver, the sliding variables and `z_{k+1}`, for an
/// estimate (heading rad, speed m/s), the target, the gains, the limit (N m or m/s²), `z_k`
/// (rad s, m) and `dt` (s).
///
/// ```
/// use bevy::math::DVec2;
/// use cotransport::sim::control::heading_speed_pi::{heading_speed_pi_command, HeadingSpeedPiGains};
/// use cotransport::sim::control::TransportTarget;
/// use cotransport::sim::sensors::StateEstimate;
/// let g = HeadingSpeedPiGains { kp_h: 1.0, ki_h: 0.0, kp_v: 0.5, ki_v: 0.0, accel_limit: None };
/// let t = TransportTarget { speed: 0.1, direction: 0.0 };
/// // On the heading, 0.02 m/s slow: both wheels 0.5 * 0.02 = 0.01 N m.
/// let (_, wheels, _) = heading_speed_pi_command(StateEstimate { heading: 0.0, speed: 0.08 }, &t, &g, 1.0, DVec2::ZERO, 1e-3);
/// assert!((wheels[0] - 0.01).abs() < 1e-15 && wheels == [wheels[0], wheels[0]]);
/// ```
pub fn heading_speed_pi_command(
    estimate: StateEstimate,
    target: &TransportTarget,
    g: &HeadingSpeedPiGains,
    limit: f64,
    z: DVec2,
    dt: f64,
) -> (SlidingVariables, [f64; 2], DVec2) {
    let s = sliding_variables(estimate.heading, estimate.speed, target);
    let u_h = -(g.kp_h * s.s1 + g.ki_h * z.x);
    let u_v = -(g.kp_v * s.s2 + g.ki_v * z.y);
    let wheels = [u_v + u_h, u_v - u_h];
    let saturated = wheels[0].abs().max(wheels[1].abs()) > limit;
    let z_next = if saturated { z } else { z + DVec2::new(s.s1, s.s2) * dt };
    (s, scale_into(wheels, limit), z_next)
}

type Data<'a> = (
    (&'a StateEstimate, &'a WheelEncoders, &'a TransportTarget, &'a HeadingSpeedPiGains, &'a DiffDrive),
    (&'a mut PiIntegral, &'a mut MotorServo, &'a mut WheelTorques, &'a mut SlidingVariables, &'a mut LawState),
);

/// Each differential-drive robot's PI controller: its own estimate, encoders, target, gains,
/// wheels, integral and motor driver; its own torques. Its experiment's clock (found through its `InExperiment`) is the only shared input.
pub fn heading_speed_pi_control(
    clocks: Query<&SimClock>,
    mut robots: Query<(&crate::sim::experiment::InExperiment, Data)>,
) {
    for (of, ((estimate, encoders, target, gains, drive), (mut integral, mut servo, mut torques, mut s, mut state))) in
        &mut robots
    {
        let Ok(clock) = clocks.get(of.0) else { continue };
        let z = match integral.used {
            Some((k, z)) if k == clock.step => z,
            _ => integral.z,
        };
        let limit = gains.accel_limit.unwrap_or(drive.max_torque);
        let (sv, wheels, z_next) = heading_speed_pi_command(*estimate, target, gains, limit, z, clock.dt);
        let out = match gains.accel_limit {
            None => wheels,
            Some(_) => servo_torques(wheels, encoders.0, drive, &mut servo, clock.dt),
        };
        *integral = PiIntegral { z: z_next, used: Some((clock.step, z)) };
        *torques = WheelTorques { right: out[0], left: out[1] };
        *s = sv;
        state.0 = [z.x, z.y];
    }
}

impl ControlLaw for HeadingSpeedPiGains {
    fn name(&self) -> String {
        "HeadingSpeedPI".into()
    }
    fn kind(&self) -> RobotKind {
        RobotKind::DiffDrive
    }
    fn band(&self) -> [f64; 2] {
        super::law::default_band(RobotKind::DiffDrive)
    }
    fn params(&self) -> Vec<LawParam> {
        let p = Bound::Positive(1e-9, 1e6);
        let nn = Bound::NonNegative(0.0, 1e6);
        let mut v = vec![
            LawParam::new("kp_h", self.kp_h, "N m/rad", p),
            LawParam::new("ki_h", self.ki_h, "N m/(rad s)", nn),
            LawParam::new("kp_v", self.kp_v, "N m/(m/s)", p),
            LawParam::new("ki_v", self.ki_v, "N m/m", nn),
        ];
        if let Some(a) = self.accel_limit {
            v.push(LawParam::new("accel_limit", a, "m/s^2", p));
        }
        v
    }
    fn state_columns(&self) -> &'static [&'static str] {
        &["z_h", "z_v"]
    }
    fn systems(&self) -> LawSystems {
        super::law::one_system(heading_speed_pi_control)
    }
    fn equip(&self, robot: &mut EntityCommands, _spec: &RobotSpec) {
        robot.insert((*self, PiIntegral::default(), LawState::default()));
    }
    fn retune(&self, world: &mut World) {
        super::law::retune_all(world, *self);
    }
}

impl LawSpec for HeadingSpeedPiGains {
    fn law(&self) -> Box<dyn ControlLaw> {
        Box::new(*self)
    }
    /// From the `HeadingSpeed` default ([`HeadingSpeedGains`]'s): `kp_h = k_H / eps_bH`,
    /// `kp_v = k_V / eps_bV` (the sliding-mode law's slopes inside its layers), integral gains
    /// a quarter of them per second, the same `accel_limit`.
    fn default_for(at: &Defaults<'_>) -> Self {
        let h = <HeadingSpeedGains as LawSpec>::default_for(at);
        HeadingSpeedPiGains {
            kp_h: h.k_h / h.eps_h,
            ki_h: 0.25 * h.k_h / h.eps_h,
            kp_v: h.k_v / h.eps_v,
            ki_v: 0.25 * h.k_v / h.eps_v,
            accel_limit: h.accel_limit,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_integrates_only_while_the_wheels_are_within_the_limit() {
        let g = HeadingSpeedPiGains { kp_h: 1.0, ki_h: 2.0, kp_v: 0.5, ki_v: 1.0, accel_limit: None };
        let t = TransportTarget { speed: 0.1, direction: 0.0 };
        let slow = StateEstimate { heading: 0.0, speed: 0.0 };
        // 0.5 * 0.1 = 0.05 N m per wheel > 0.01 limit: saturated, z held, both wheels at 0.01.
        let (_, w, z) = heading_speed_pi_command(slow, &t, &g, 0.01, DVec2::new(0.0, -0.3), 1e-3);
        assert_eq!(z, DVec2::new(0.0, -0.3));
        assert!((w[0] - 0.01).abs() < 1e-15 && (w[1] - 0.01).abs() < 1e-15, "{w:?}");
        // Within: z + s dt.
        let near = StateEstimate { heading: 0.001, speed: 0.099 };
        let (s, _, z) = heading_speed_pi_command(near, &t, &g, 1.0, DVec2::ZERO, 1e-3);
        assert!((z - DVec2::new(s.s1, s.s2) * 1e-3).length() < 1e-18);
    }
}
