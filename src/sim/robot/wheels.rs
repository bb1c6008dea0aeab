//! The wheel and tyre model of a differential-drive robot: its wheel speeds are state, each
//! wheel driven by its motor torque and the ground's reaction, the ground's force bounded
//! by friction.
//!
//! # The model
//! Body frame: `x` forward, `y` to the left; the wheels sit at `y = -L/2` (right) and
//! `y = +L/2` (left) on the axle through the centre. Robot mass `m`, yaw inertia `J`, wheel
//! radius `r`, wheel inertia `I_w`, viscous wheel damping `K`. Each wheel obeys
//!
//! ```text
//! I_w thdd_w = tau_w - K thd_w - r F_w
//! ```
//!
//! where `F_w` is the ground's longitudinal force on the robot at that wheel. With the body
//! `m vd = F_R + F_L` and `J wd = (L/2)(F_R - F_L)` and rolling without slip,
//! `v = r (thd_R + thd_L)/2`, `w = 2 r thd_H / L`, eliminating the forces gives the paper's
//! decoupled model (54) in `thd_V = (thd_R + thd_L)/2`, `thd_H = (thd_R - thd_L)/2`:
//!
//! ```text
//! (A + B) thdd_V + K thd_V = tau_V,   A + B = I_w + m r^2 / 2
//! (A - B) thdd_H + K thd_H = tau_H,   A - B = I_w + 2 J r^2 / L^2
//! A = I_w + m r^2 / 4 + J r^2 / L^2,  B = m r^2 / 4 - J r^2 / L^2
//! ```
//!
//! # The contact, one step at a time
//! The ground's impulses over a step are those that make each wheel roll without slipping
//! at the end of the step (longitudinal: rim speed `r thd_w` equal to the contact point's
//! forward speed; lateral: no sideways speed), solved exactly for the robot's own body with
//! the motor torque and implicit damping, then clamped so that each wheel's total impulse is
//! at most `mu N_w dt` (Coulomb friction; `N_w` the normal load on that wheel). Below the
//! limit the wheel rolls; at the limit it slips. Other forces on the body (the arm holding
//! the load) act through rapier in the same step, so the next step's contact sees their
//! effect: without more, a steady side force below the limit would make the robot creep
//! sideways by `F dt / m` a step. The lateral impulse therefore also takes back a part
//! ([`STICK_CORRECTION`]) of the creep accumulated since the tyres last stuck, so that static
//! friction holds the robot where it is; rolling forgets that creep over the tyre's
//! relaxation length ([`RELAXATION_LENGTH_M`]), so a turning robot is not pulled back to
//! where it once stood.

use bevy::math::DVec2;

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.81;

/// A differential-drive robot's physical parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WheelBase {
    /// Robot mass `m`, kg.
    pub mass: f64,
    /// Yaw inertia of the body about its centre `J`, kg m².
    pub inertia: f64,
    /// Wheel radius `r`, m.
    pub wheel_radius: f64,
    /// Distance between the wheels' contact points `L`, m.
    pub track_width: f64,
    /// Inertia of one wheel (with its gearing, seen at the wheel) `I_w`, kg m².
    pub wheel_inertia: f64,
    /// Viscous damping of one wheel `K`, N m s/rad.
    pub damping: f64,
    /// Tyre friction coefficient `mu`.
    pub friction: f64,
    /// Normal load on each drive wheel, N.
    pub wheel_load: f64,
}

/// The state of the two wheels.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct WheelSpeeds {
    /// Right wheel angular speed, rad/s.
    pub right: f64,
    /// Left wheel angular speed, rad/s.
    pub left: f64,
}

/// A planar body's velocity, world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyVelocity {
    /// Centre velocity, m/s.
    pub linear: DVec2,
    /// Yaw rate, rad/s.
    pub angular: f64,
}

/// What the ground does over one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Contact {
    /// Force on the body's centre, world frame, N.
    pub force: DVec2,
    /// Torque on the body about its centre, N m.
    pub torque: f64,
    /// Wheel speeds at the end of the step.
    pub wheels: WheelSpeeds,
    /// Whether each wheel's impulse hit the friction limit (right, left).
    pub sliding: [bool; 2],
    /// Sideways creep of the contact since it last stuck, m (the next step's input).
    pub lateral_drift: f64,
}

/// How much of the sideways creep the next step takes back (Baumgarte factor): static
/// friction holds the wheel where it stuck, not merely at zero speed.
pub const STICK_CORRECTION: f64 = 0.3;

/// Distance a rolling tyre needs to forget a sideways deflection, m (a tyre's relaxation
/// length; about a wheel radius).
pub const RELAXATION_LENGTH_M: f64 = 0.01;

impl WheelBase {
    /// `A` of (54), kg m².
    pub fn a(&self) -> f64 {
        let r2 = self.wheel_radius * self.wheel_radius;
        self.wheel_inertia + self.mass * r2 / 4.0 + self.inertia * r2 / (self.track_width * self.track_width)
    }

    /// `B` of (54), kg m².
    pub fn b(&self) -> f64 {
        let r2 = self.wheel_radius * self.wheel_radius;
        self.mass * r2 / 4.0 - self.inertia * r2 / (self.track_width * self.track_width)
    }

    /// Forward speed from the wheel speeds (rolling), m/s.
    pub fn speed(&self, w: WheelSpeeds) -> f64 {
        self.wheel_radius * 0.5 * (w.right + w.left)
    }

    /// Longitudinal slip `r thd_w - u_w` of each wheel (right, left), m/s: its rim speed less
    /// the forward speed of the body at that wheel, for a heading (rad), the body's velocity
    /// and the wheel speeds at one instant.
    pub fn slip(&self, heading: f64, body: BodyVelocity, wheels: WheelSpeeds) -> [f64; 2] {
        let (r, half) = (self.wheel_radius, 0.5 * self.track_width);
        let forward = DVec2::from_angle(heading).dot(body.linear);
        [r * wheels.right - (forward + half * body.angular), r * wheels.left - (forward - half * body.angular)]
    }

    /// The ground's impulses over a step `dt` (s) for motor torques `tau` (right, left; N m),
    /// heading `heading` (rad) and the body's velocity at the start of the step.
    /// `lateral_drift` is the previous step's [`Contact::lateral_drift`] (0 to start).
    pub fn contact(
        &self,
        heading: f64,
        body: BodyVelocity,
        wheels: WheelSpeeds,
        tau: [f64; 2],
        lateral_drift: f64,
        dt: f64,
    ) -> Contact {
        let (r, half) = (self.wheel_radius, 0.5 * self.track_width);
        let f = DVec2::from_angle(heading);
        let n = f.perp();
        let forward = f.dot(body.linear);
        let lateral = n.dot(body.linear);
        // Wheel speeds the motors and damping alone would give (implicit in the damping).
        let c = 1.0 + dt * self.damping / self.wheel_inertia;
        let free = |w: f64, t: f64| w + dt * t / self.wheel_inertia;
        let (a_r, a_l) = (free(wheels.right, tau[0]), free(wheels.left, tau[1]));
        let (a_v, a_h) = (0.5 * (a_r + a_l), 0.5 * (a_r - a_l));
        let wheel_term = r * r / (self.wheel_inertia * c);
        // No-slip impulses in sum and difference form (see the module docs).
        let p_v = (r * a_v / c - forward) / (2.0 / self.mass + wheel_term);
        let p_h = (r * a_h / c - half * body.angular)
            / (self.track_width * self.track_width / (2.0 * self.inertia) + wheel_term);
        // Rolling relaxes the tyre's sideways deflection over its relaxation length (a wheel
        // that rolls on forgets where it stuck); at rest nothing relaxes: static friction.
        let relax = (-forward.abs() * dt / RELAXATION_LENGTH_M).exp();
        let drift = lateral_drift * relax + lateral * dt;
        let limit = self.friction * self.wheel_load * dt;
        // A wheel slides when the impulse that stops it exceeds friction; when it holds, the
        // take-back of the creep uses what friction has left.
        let q_stop = -0.5 * self.mass * lateral;
        let q_back = -0.5 * self.mass * STICK_CORRECTION * drift / dt;
        let clamp = |p: f64| {
            let norm = p.hypot(q_stop);
            if norm > limit {
                (p * limit / norm, q_stop * limit / norm, true)
            } else {
                let room = (limit * limit - p * p).max(0.0).sqrt();
                (p, (q_stop + q_back).clamp(-room, room), false)
            }
        };
        let (p_r, q_r, slide_r) = clamp(p_v + p_h);
        let (p_l, q_l, slide_l) = clamp(p_v - p_h);
        let wheels_out = WheelSpeeds {
            right: (a_r - r * p_r / self.wheel_inertia) / c,
            left: (a_l - r * p_l / self.wheel_inertia) / c,
        };
        Contact {
            force: (f * (p_r + p_l) + n * (q_r + q_l)) / dt,
            torque: half * (p_r - p_l) / dt,
            wheels: wheels_out,
            sliding: [slide_r, slide_l],
            lateral_drift: if slide_r || slide_l { 0.0 } else { drift },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Pheeno-sized robot (see `DiffDriveSpec`'s defaults).
    fn pheeno() -> WheelBase {
        WheelBase {
            mass: 0.32,
            inertia: 6.5e-4,
            wheel_radius: 0.016,
            track_width: 0.1,
            wheel_inertia: 2e-6,
            damping: 5e-4,
            friction: 0.8,
            wheel_load: 0.32 * GRAVITY / 2.0,
        }
    }

    /// A free robot on the ground, integrated by semi-implicit Euler.
    struct Free {
        base: WheelBase,
        pos: DVec2,
        heading: f64,
        body: BodyVelocity,
        wheels: WheelSpeeds,
        drift: f64,
    }

    impl Free {
        fn new(base: WheelBase) -> Free {
            Free {
                base,
                pos: DVec2::ZERO,
                heading: 0.3,
                body: BodyVelocity::default(),
                wheels: WheelSpeeds::default(),
                drift: 0.0,
            }
        }
        fn step(&mut self, tau: [f64; 2], push: DVec2, dt: f64) -> Contact {
            let c = self.base.contact(self.heading, self.body, self.wheels, tau, self.drift, dt);
            self.wheels = c.wheels;
            self.drift = c.lateral_drift;
            self.body.linear += (c.force + push) / self.base.mass * dt;
            self.body.angular += c.torque / self.base.inertia * dt;
            self.pos += self.body.linear * dt;
            self.heading += self.body.angular * dt;
            c
        }
    }

    #[test]
    fn constant_torque_gives_the_steady_speed_and_time_constant_of_54() {
        let base = pheeno();
        let dt = 1e-4;
        let tau = 1e-3; // N m on each wheel: tau_V = 1e-3, tau_H = 0
        let steady = base.wheel_radius * tau / base.damping; // v = r thd_V, thd_V = tau_V / K
        let time_constant = (base.a() + base.b()) / base.damping;
        let mut robot = Free::new(base);
        let mut t = 0.0;
        let mut t63 = None;
        while t < 10.0 * time_constant {
            robot.step([tau, tau], DVec2::ZERO, dt);
            t += dt;
            if t63.is_none() && base.speed(robot.wheels) >= (1.0 - (-1.0f64).exp()) * steady {
                t63 = Some(t);
            }
        }
        let v = robot.body.linear.length();
        assert!((v - steady).abs() / steady < 1e-3, "steady speed {v} m/s, (54) predicts {steady}");
        assert!((base.speed(robot.wheels) - v).abs() < 1e-6, "rolling without slip");
        let t63 = t63.unwrap();
        assert!(
            (t63 - time_constant).abs() / time_constant < 0.02,
            "time constant {t63} s, (54) predicts {time_constant} s"
        );
        // It went straight along its heading.
        assert!((robot.heading - 0.3).abs() < 1e-12 && robot.pos.perp_dot(DVec2::from_angle(0.3)).abs() < 1e-9);
    }

    #[test]
    fn a_turning_torque_gives_the_yaw_time_constant_of_54() {
        // tau_R = -tau_L: (A - B) thdd_H + K thd_H = tau_H, so the yaw rate w = 2 r thd_H / L
        // rises with time constant (A - B) / K: the turning inertia J r^2 / L^2 (twice, with
        // the wheel's) and not the mass. A robot with a heavier body (J four times) turns four
        // times slower to start; its steady yaw rate is the same. Measured within 0.3 % of
        // (54) at dt = 0.1 ms (the 63 % crossing is found to a step); bound 2 %.
        for inertia in [6.5e-4, 2.6e-3] {
            let base = WheelBase { inertia, ..pheeno() };
            let dt = 1e-4;
            let tau = 1e-3;
            let steady = 2.0 * base.wheel_radius * (tau / base.damping) / base.track_width;
            let time_constant = (base.a() - base.b()) / base.damping;
            assert!(
                (base.a() - base.b() - (base.wheel_inertia + 2.0 * inertia * 0.016f64.powi(2) / 0.01)).abs() < 1e-15,
                "A - B = I_w + 2 J r^2 / L^2"
            );
            let mut robot = Free::new(base);
            let (mut t, mut t63) = (0.0, None);
            while t < 8.0 * time_constant {
                robot.step([tau, -tau], DVec2::ZERO, dt);
                t += dt;
                if t63.is_none() && robot.body.angular >= (1.0 - (-1.0f64).exp()) * steady {
                    t63 = Some(t);
                }
            }
            let t63 = t63.expect("reaches 63 %");
            println!("J = {inertia}: yaw time constant {t63} s, (54): {time_constant} s");
            assert!(
                (t63 - time_constant).abs() / time_constant < 0.02,
                "J = {inertia}: yaw time constant {t63} s, (54) predicts {time_constant} s"
            );
            assert!((robot.body.angular - steady).abs() / steady < 1e-3, "steady yaw rate {}", robot.body.angular);
        }
    }

    #[test]
    fn a_side_push_below_friction_does_not_slide_above_it_does() {
        let base = pheeno();
        let dt = 1e-3;
        let limit = 2.0 * base.friction * base.wheel_load; // both wheels, N
        for (fraction, slides) in [(0.8, false), (1.2, true)] {
            let mut robot = Free::new(base);
            let side = DVec2::from_angle(robot.heading).perp() * fraction * limit;
            let mut sliding = false;
            for _ in 0..1000 {
                let c = robot.step([0.0, 0.0], side, dt);
                sliding |= c.sliding[0] || c.sliding[1];
            }
            let moved = robot.pos.length();
            if slides {
                assert!(sliding && moved > 0.1, "push {fraction} x limit: slid {moved} m");
            } else {
                assert!(!sliding && moved < 1e-3, "push {fraction} x limit: moved {moved} m");
            }
        }
    }

    #[test]
    fn turning_in_place_keeps_the_centre() {
        let base = pheeno();
        let dt = 1e-3;
        let mut robot = Free::new(base);
        for _ in 0..3000 {
            robot.step([1e-3, -1e-3], DVec2::ZERO, dt);
        }
        // Right wheel forward, left back: counter-clockwise.
        assert!(robot.body.angular > 0.5, "it turns counter-clockwise: {} rad/s", robot.body.angular);
        assert!(robot.pos.length() < 1e-9, "centre moved {} m", robot.pos.length());
        // Steady yaw rate from (54): thd_H = tau_H / K, w = 2 r thd_H / L.
        let expected = 2.0 * base.wheel_radius * (1e-3 / base.damping) / base.track_width;
        assert!((robot.body.angular - expected).abs() / expected.abs() < 1e-3, "{} vs {expected}", robot.body.angular);
    }
}
