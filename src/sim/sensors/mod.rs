//! Sensors: what each robot measures of itself, and nothing else, written from the physical
//! state every step. Point masses: the velocity of their own attachment point and their
//! heading (ideal). Differential-drive robots: wheel encoders and a compass, ideal or noisy
//! ([`noise`]), and the [`StateEstimate`] their controller reads (the truth when ideal, the
//! complementary filter's output when noisy).

pub mod noise;
pub mod vision;

use crate::sim::experiment::{ExperimentLoad, InExperiment};
use crate::sim::physics::{Load, LoadState, WorldOrigin, wrap_angle, yaw_of};
use crate::sim::robot::RobotKind;
use crate::sim::robot::wheels::{BodyVelocity, WheelSpeeds};
use crate::sim::robot::{Attachment, DiffDrive, PointMass, RobotKinematics, TyreState, Wheels};
use crate::sim::schedule::{SimStep, SimSystems};
use bevy::math::DVec2;
use bevy::prelude::*;
use bevy_rapier2d::prelude::Velocity;

/// The robot's own velocity, world frame, m/s.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct VelocitySensor(pub DVec2);

/// The robot's own heading, counter-clockwise from the world x axis, rad. A rigidly
/// attached point-mass robot turns with the load.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct HeadingSensor(pub f64);

/// A constant error of a differential-drive robot's compass, rad (a `SensorBias` event sets
/// it; 0 by default): its heading reading, ideal or noisy, is off by this much.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct CompassBias(pub f64);

/// A differential-drive robot's wheel encoders: its wheel speeds, rad/s.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct WheelEncoders(pub WheelSpeeds);

/// What a differential-drive robot's controller reads: its heading and forward speed as
/// its sensors (and, with noisy sensors, its complementary filter) estimate them.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct StateEstimate {
    /// Heading, rad (unwrapped).
    pub heading: f64,
    /// Forward speed, m/s.
    pub speed: f64,
}

/// A robot's noisy sensors and its filter (scenes with `sensors`).
#[derive(Component, Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NoisySensors {
    /// The sensors and their random stream.
    pub suite: noise::SensorSuite,
    /// The filter.
    pub filter: noise::ComplementaryFilter,
}

/// Writes every robot's sensors (the systems of the team's kind only).
pub struct SensorPlugin {
    /// The team's kind.
    pub kind: RobotKind,
    /// Whether the robots have cameras ([`vision`]).
    pub vision: bool,
}

impl Plugin for SensorPlugin {
    fn build(&self, app: &mut App) {
        app.configure_sets(SimStep, SensorSystems.in_set(SimSystems::Sense));
        match self.kind {
            RobotKind::PointMass => app.add_systems(SimStep, sense_attached_robots.in_set(SensorSystems)),
            RobotKind::DiffDrive => app.add_systems(SimStep, sense_diff_drive.in_set(SensorSystems)),
        };
        if self.vision {
            app.add_systems(SimStep, vision::sense_vision.after(SensorSystems).in_set(SimSystems::Sense));
        }
    }
}

/// Every robot's own sensors written from the physical state, in [`SimSystems::Sense`]; what
/// else senses (the bearings, the radio) comes after it.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SensorSystems;

/// A rigidly attached robot moves with the load's body: its velocity is
/// `v_c + w x (R r_i)` and its heading the load's orientation (ideal sensors); a point mass of
/// its own body (`crate::sim::grasp`) reads its body's velocity and keeps its initial heading (it
/// does not turn). Its true pose is kept for telemetry.
pub fn sense_attached_robots(
    experiments: Query<(&ExperimentLoad, &WorldOrigin), Without<crate::sim::schedule::Sensed>>,
    loads: Query<&LoadState, With<Load>>,
    mut robots: Query<PointMassSensing, With<PointMass>>,
) {
    // The robots in the order Bevy's tables hold them, an experiment's together: its load (its
    // state, `R(theta)`, the world origin) is looked up when the experiment changes.
    let mut current: Option<(Entity, Option<LoadSeen>)> = None;
    for ((of, attachment, mut velocity, mut heading, mut truth), own_body) in &mut robots {
        if current.is_none_or(|(e, _)| e != of.0) {
            let state = experiments.get(of.0).ok().and_then(|(load, o)| loads.get(load.0).ok().map(|s| (s, o)));
            current = Some((of.0, state.map(|(s, o)| (*s, DVec2::from_angle(s.theta), o.offset))));
        }
        let Some((_, Some((state, rotation, origin)))) = &current else { continue };
        *truth = match own_body {
            // A body of its own (held by a joint, or free): its body's motion; it does not turn.
            Some((transform, v)) => body_kinematics(*origin, transform, v, truth.heading),
            None => attached_kinematics(state, *rotation, attachment.in_body),
        };
        velocity.0 = truth.velocity;
        heading.0 = truth.heading;
    }
}

/// An experiment's load as its point masses' sensing looks it up: its state, `R(theta)` and the
/// world origin (m).
type LoadSeen = (LoadState, DVec2, DVec2);

/// A point-mass robot as its sensing reads and writes it (its body, if it is one of its own).
type PointMassSensing<'a> = (
    (&'a InExperiment, &'a Attachment, &'a mut VelocitySensor, &'a mut HeadingSensor, &'a mut RobotKinematics),
    Option<(&'a Transform, &'a Velocity)>,
);

/// The true pose and velocity of a point rigidly attached to the load at `in_body` (body
/// frame, m), `rotation` being `R(theta)` of `state`: what an attached robot's ideal sensors
/// read.
#[inline]
pub fn attached_kinematics(state: &LoadState, rotation: DVec2, in_body: DVec2) -> RobotKinematics {
    let arm = rotation.rotate(in_body);
    let v = state.body_velocity + state.omega * arm.perp();
    RobotKinematics { position: state.body_position + arm, velocity: v, heading: state.theta }
}

/// The true pose and velocity of a robot body from its written-back `Transform` and
/// `Velocity`, the heading unwrapped to the one nearest `previous` (rad).
pub fn body_kinematics(origin: DVec2, transform: &Transform, velocity: &Velocity, previous: f64) -> RobotKinematics {
    RobotKinematics {
        position: origin + transform.translation.truncate().as_dvec2(),
        velocity: velocity.linear.as_dvec2(),
        heading: previous + wrap_angle(yaw_of(transform) - previous),
    }
}

/// A differential-drive robot senses its own body: wheel encoders and a heading sensor,
/// ideal or noisy; with noisy sensors its complementary filter gives the estimate. Its true
/// pose is kept for telemetry.
#[allow(clippy::type_complexity)]
pub fn sense_diff_drive(
    experiments: Query<(&WorldOrigin, &crate::sim::schedule::SimClock), Without<crate::sim::schedule::Sensed>>,
    mut robots: Query<(
        (&InExperiment, &Transform, &Velocity, &Wheels, &DiffDrive),
        (&mut WheelEncoders, &mut HeadingSensor, &mut VelocitySensor, &mut StateEstimate),
        (&mut RobotKinematics, &mut TyreState, &CompassBias),
        Option<&mut NoisySensors>,
    )>,
) {
    for (
        (of, transform, velocity, wheels, drive),
        (mut encoders, mut heading, mut v, mut estimate),
        (mut truth, mut tyres, bias),
        noisy,
    ) in &mut robots
    {
        let Ok((origin, clock)) = experiments.get(of.0) else { continue };
        let (t, dt) = (clock.time(), clock.dt);
        // Unwrapped: the new heading is the one nearest the previous.
        *truth = body_kinematics(origin.offset, transform, velocity, truth.heading);
        let yaw = truth.heading;
        v.0 = truth.velocity;
        let body = BodyVelocity { linear: v.0, angular: velocity.angular as f64 };
        tyres.slip = drive.base.slip(yaw, body, wheels.0);
        let r = drive.base.wheel_radius;
        match noisy {
            None => {
                encoders.0 = wheels.0;
                heading.0 = yaw + bias.0;
                *estimate = StateEstimate { heading: heading.0, speed: r * 0.5 * (wheels.0.right + wheels.0.left) };
            }
            Some(mut n) => {
                let forward = DVec2::from_angle(yaw).dot(v.0);
                let read = n.suite.read(t, [wheels.0.right, wheels.0.left], yaw, forward);
                encoders.0 = WheelSpeeds { right: read.wheels[0], left: read.wheels[1] };
                heading.0 = read.compass + bias.0;
                let odo = r * (read.wheel_turn[0] - read.wheel_turn[1]) / drive.base.track_width;
                let encoder_speed = r * 0.5 * (read.wheels[0] + read.wheels[1]);
                let spec = n.suite.spec;
                n.filter.update(&spec, dt, odo, encoder_speed, heading.0, read.accel);
                *estimate = StateEstimate { heading: n.filter.heading, speed: n.filter.speed };
            }
        }
    }
}
