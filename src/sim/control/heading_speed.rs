//! The paper's controller for differential-drive robots (Sec. VI-B, eq. 55).
//!
//! A robot reads its heading `varphi` (compass) and its wheel speeds (encoders), and knows
//! its wheel radius `r`. Its sliding variables are `s_H = wrap(varphi - phi)` and
//! `s_V = v - v_des` with `v = r (thd_R + thd_L) / 2`; its commands
//! `tau_H = -k_H sat(s_H / eps_bH)`, `tau_V = -k_V sat(s_V / eps_bV)` become the wheel
//! torques `tau_R = tau_V + tau_H`, `tau_L = tau_V - tau_H` (53). When either exceeds the
//! motor's limit both are scaled down by the same factor, keeping their ratio (and so the
//! balance of turning and driving the law asks for).
//!
//! **Acceleration commands** (the hardware experiment, Sec. VII): with `accel_limit`, the
//! law's outputs are wheel rim accelerations `a_H = -k_H sat(s_H/eps_bH)`,
//! `a_V = -k_V sat(s_V/eps_bV)` (m/s²), per wheel `a_R = a_V + a_H`, `a_L = a_V - a_H`,
//! scaled together into the limit. As on a real motor driver, each wheel's commanded
//! acceleration is integrated into a wheel-speed set-point that a proportional speed loop
//! tracks (`tau = K thd* + k_p (thd* - thd_measured)`, then the motor limit as above), so the
//! wheels reach the commanded accelerations whatever they carry, within the torque the
//! motors have; the set-point is held within the speed error that gives the motor's full
//! torque (anti-windup).
//!
//! The robot's heading and speed come from its [`StateEstimate`]: ideal readings, or the
//! complementary filter over noisy sensors ([`crate::sim::sensors::noise`]).

use super::command::TransportTarget;
use super::law::{Bound, ControlLaw, Defaults, LawParam, LawSpec, LawSystems};
use super::sliding_mode::{SlidingVariables, sat};
use crate::sim::physics::wrap_angle;
use crate::sim::robot::wheels::WheelSpeeds;
use crate::sim::robot::{RobotKind, RobotSpec};
use crate::sim::robot::{WheelTorques, diff_drive::DiffDrive};
use crate::sim::schedule::SimClock;
use crate::sim::sensors::{StateEstimate, WheelEncoders};
use bevy::prelude::*;

/// The heading and speed gains, the same for every robot of a team.
/// The scene writes `HeadingSpeed(k_h: 0.03, k_v: 0.09, eps_h: 0.01, eps_v: 0.1)`.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadingSpeedGains {
    /// Heading gain `k_H`, N m.
    pub k_h: f64,
    /// Speed gain `k_V`, N m.
    pub k_v: f64,
    /// Heading boundary layer `eps_bH`, rad.
    pub eps_h: f64,
    /// Speed boundary layer `eps_bV`, m/s.
    pub eps_v: f64,
    /// `Some`: command wheel rim accelerations within this limit (m/s²), `k_h` and `k_v`
    /// being accelerations too.
    #[serde(default)]
    pub accel_limit: Option<f64>,
}

/// What the law returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingSpeedOutput {
    /// `(s_H, s_V)` as `(s1, s2)`.
    pub s: SlidingVariables,
    /// Right and left wheel torques, N m, each within the limit.
    pub torques: [f64; 2],
}

/// The law (55) with torque commands for one robot: from its own estimate of its heading
/// (rad) and speed (m/s; with ideal sensors `r (thd_R + thd_L) / 2` from its encoders), the
/// broadcast target, the gains and its motor limit (N m).
///
/// ```
/// use cotransport::sim::control::heading_speed::{heading_speed_torques, HeadingSpeedGains};
/// use cotransport::sim::control::TransportTarget;
/// use cotransport::sim::sensors::StateEstimate;
/// let gains = HeadingSpeedGains { k_h: 0.03, k_v: 0.09, eps_h: 0.01, eps_v: 0.1, accel_limit: None };
/// let target = TransportTarget { speed: 0.1, direction: 0.0 };
/// // Facing the target, at rest: s_V = -0.1, both wheels pushed forward by k_V = 0.09 N m.
/// let out = heading_speed_torques(StateEstimate { heading: 0.0, speed: 0.0 }, &target, &gains, 1.0);
/// assert_eq!(out.torques, [0.09, 0.09]);
/// ```
pub fn heading_speed_torques(
    estimate: StateEstimate,
    target: &TransportTarget,
    gains: &HeadingSpeedGains,
    max_torque: f64,
) -> HeadingSpeedOutput {
    let (s, [u_h, u_v]) = sliding_outputs(estimate.heading, estimate.speed, target, gains);
    HeadingSpeedOutput { s, torques: scale_into([u_v + u_h, u_v - u_h], max_torque) }
}

/// `(s_H, s_V)` of (55) for a heading (rad) and forward speed (m/s), as `(s1, s2)`:
/// `s_H = wrap(heading - phi)` (rad), `s_V = speed - v_des` (m/s).
#[inline]
pub fn sliding_variables(heading: f64, speed: f64, target: &TransportTarget) -> SlidingVariables {
    SlidingVariables { s1: wrap_angle(heading - target.direction), s2: speed - target.speed }
}

/// `(s_H, s_V)` and `(-k_H sat(s_H/eps_bH), -k_V sat(s_V/eps_bV))` (55).
fn sliding_outputs(
    heading: f64,
    speed: f64,
    target: &TransportTarget,
    g: &HeadingSpeedGains,
) -> (SlidingVariables, [f64; 2]) {
    let s = sliding_variables(heading, speed, target);
    (s, [-g.k_h * sat(s.s1 / g.eps_h), -g.k_v * sat(s.s2 / g.eps_v)])
}

/// Scales a pair down by one factor so that neither exceeds `limit` in magnitude.
pub fn scale_into(pair: [f64; 2], limit: f64) -> [f64; 2] {
    let largest = pair[0].abs().max(pair[1].abs());
    if largest > limit { pair.map(|t| t * limit / largest) } else { pair }
}

/// A robot's motor driver in acceleration mode: its wheel-speed loop and set-points.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct MotorServo {
    /// Wheel-speed set-points (right, left), rad/s.
    pub setpoint: [f64; 2],
    /// Gain of the speed loop, N m per rad/s: `(A + B) / (2 T)` for encoder period `T`, so
    /// that the sampled loop is well damped (a loop gain of one half per sample).
    pub gain: f64,
}

impl MotorServo {
    /// The driver of a robot whose encoders are read every `period` seconds.
    pub fn tuned(drive: &DiffDrive, period: f64) -> MotorServo {
        MotorServo { setpoint: [0.0; 2], gain: 0.5 * (drive.base.a() + drive.base.b()) / period }
    }
}

/// The law with acceleration commands (Sec. VII) for one robot over a step `dt` (s): from
/// its estimated heading (rad) and speed (m/s), its measured wheel speeds (rad/s), the
/// target, the gains (with `accel_limit`), its own wheels and its motor driver's set-points.
pub fn heading_speed_accel_torques(
    estimate: StateEstimate,
    encoders: WheelSpeeds,
    target: &TransportTarget,
    gains: &HeadingSpeedGains,
    drive: &DiffDrive,
    servo: &mut MotorServo,
    dt: f64,
) -> HeadingSpeedOutput {
    let (s, [a_h, a_v]) = sliding_outputs(estimate.heading, estimate.speed, target, gains);
    let limit = gains.accel_limit.unwrap_or(f64::INFINITY);
    let accel = scale_into([a_v + a_h, a_v - a_h], limit);
    HeadingSpeedOutput { s, torques: servo_torques(accel, encoders, drive, servo, dt) }
}

/// The motor driver in acceleration mode: each wheel's commanded rim acceleration (m/s²)
/// integrated into a wheel-speed set-point that its proportional speed loop tracks, within
/// the motor's limit (N m, right and left).
pub fn servo_torques(
    accel: [f64; 2],
    encoders: WheelSpeeds,
    drive: &DiffDrive,
    servo: &mut MotorServo,
    dt: f64,
) -> [f64; 2] {
    let measured = [encoders.right, encoders.left];
    let r = drive.base.wheel_radius;
    let window = drive.max_torque / servo.gain;
    let mut torques = [0.0; 2];
    for k in 0..2 {
        let set = (servo.setpoint[k] + accel[k] / r * dt).clamp(measured[k] - window, measured[k] + window);
        servo.setpoint[k] = set;
        torques[k] = drive.base.damping * set + servo.gain * (set - measured[k]);
    }
    scale_into(torques, drive.max_torque)
}

type HeadingSpeedData<'a> = (
    &'a StateEstimate,
    &'a WheelEncoders,
    &'a TransportTarget,
    &'a HeadingSpeedGains,
    &'a DiffDrive,
    &'a mut WheelTorques,
    &'a mut SlidingVariables,
    &'a mut MotorServo,
);

/// Each differential-drive robot's controller: its own estimate, encoders, target, gains,
/// wheels and motor driver, its own torques. No load, no other robot; its experiment's clock
/// (found through its `InExperiment`) is the only shared input: the step length, the
/// controller's sample period.
pub fn heading_speed_control(
    clocks: Query<&SimClock>,
    mut robots: Query<(&crate::sim::experiment::InExperiment, HeadingSpeedData)>,
) {
    for (of, (estimate, encoders, target, gains, drive, mut torques, mut s, mut servo)) in &mut robots {
        let Ok(clock) = clocks.get(of.0) else { continue };
        let out = match gains.accel_limit {
            None => heading_speed_torques(*estimate, target, gains, drive.max_torque),
            Some(_) => heading_speed_accel_torques(*estimate, encoders.0, target, gains, drive, &mut servo, clock.dt),
        };
        *torques = WheelTorques { right: out.torques[0], left: out.torques[1] };
        *s = out.s;
    }
}

impl ControlLaw for HeadingSpeedGains {
    fn name(&self) -> String {
        "HeadingSpeed".into()
    }
    fn kind(&self) -> RobotKind {
        RobotKind::DiffDrive
    }
    fn band(&self) -> [f64; 2] {
        [self.eps_h, self.eps_v]
    }
    fn params(&self) -> Vec<LawParam> {
        use crate::sim::spec::ranges::{DRIVE_GAIN, LAYER_ANGLE, LAYER_SPEED};
        let gain = Bound::Positive(DRIVE_GAIN.0, DRIVE_GAIN.1);
        let unit = if self.accel_limit.is_some() { "m/s^2" } else { "N m" };
        let mut p = vec![
            LawParam::new("k_h", self.k_h, unit, gain),
            LawParam::new("k_v", self.k_v, unit, gain),
            LawParam::new("eps_h", self.eps_h, "rad", Bound::Positive(LAYER_ANGLE.0, LAYER_ANGLE.1)),
            LawParam::new("eps_v", self.eps_v, "m/s", Bound::Positive(LAYER_SPEED.0, LAYER_SPEED.1)),
        ];
        if let Some(a) = self.accel_limit {
            p.push(LawParam::new("accel_limit", a, "m/s^2", gain));
        }
        p
    }
    fn systems(&self) -> LawSystems {
        super::law::one_system(heading_speed_control)
    }
    fn equip(&self, robot: &mut EntityCommands, _spec: &RobotSpec) {
        robot.insert(*self);
    }
    fn retune(&self, world: &mut World) {
        super::law::retune_all(world, *self);
    }
}

impl LawSpec for HeadingSpeedGains {
    fn law(&self) -> Box<dyn ControlLaw> {
        Box::new(*self)
    }
    /// The scene's own `HeadingSpeed` gains when it runs that law (torques or accelerations
    /// alike), else the paper's Pheeno gains: `k_H = 0.03 N m`, `k_V = 0.09 N m`,
    /// `eps_bH = 0.01 rad`, `eps_bV = v_des`.
    fn default_for(at: &Defaults<'_>) -> Self {
        at.own::<HeadingSpeedGains>().copied().unwrap_or(HeadingSpeedGains {
            k_h: 0.03,
            k_v: 0.09,
            eps_h: 0.01,
            eps_v: at.v_des(),
            accel_limit: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GAINS: HeadingSpeedGains =
        HeadingSpeedGains { k_h: 0.03, k_v: 0.09, eps_h: 0.01, eps_v: 0.1, accel_limit: None };

    #[test]
    fn heading_error_turns_towards_the_target_the_short_way() {
        // Heading -3.0 rad is 0.283 rad counter-clockwise of phi = 3.0 the short way round
        // (across +-pi): the robot must turn clockwise, right wheel slower than the left.
        let target = TransportTarget { speed: 0.1, direction: 3.0 };
        let out = heading_speed_torques(StateEstimate { heading: -3.0, speed: 0.1 }, &target, &GAINS, 1.0);
        assert!((out.s.s1 - (2.0 * std::f64::consts::PI - 6.0)).abs() < 1e-12, "s_H = {}", out.s.s1);
        assert!(out.s.s2.abs() < 1e-12);
        assert_eq!(out.torques, [-0.03, 0.03]);
    }

    #[test]
    fn inside_the_layers_the_law_is_linear() {
        let target = TransportTarget { speed: 0.1, direction: 0.0 };
        // v = 0.05: s_V = -0.05 (half the layer); s_H = 0.004 (0.4 of the layer).
        let out = heading_speed_torques(StateEstimate { heading: 0.004, speed: 0.05 }, &target, &GAINS, 1.0);
        let tau_v = 0.09 * 0.5;
        let tau_h = -0.03 * 0.4;
        assert!((out.torques[0] - (tau_v + tau_h)).abs() < 1e-12);
        assert!((out.torques[1] - (tau_v - tau_h)).abs() < 1e-12);
    }

    #[test]
    fn the_motor_limit_keeps_the_ratio() {
        let target = TransportTarget { speed: 0.1, direction: 0.0 };
        let out = heading_speed_torques(StateEstimate { heading: 1.0, speed: 0.0 }, &target, &GAINS, 0.06);
        // Free: tau_R = 0.09 - 0.03 = 0.06, tau_L = 0.12: scaled by 0.5.
        assert!((out.torques[0] - 0.03).abs() < 1e-15 && (out.torques[1] - 0.06).abs() < 1e-15, "{:?}", out.torques);
    }
}
