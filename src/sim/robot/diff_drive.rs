//! Differential-drive robots with an arm (the paper's Pheeno, Sec. VI-B): each its own
//! rapier body on two driven wheels (the wheel and tyre model is [`super::wheels`]), holding
//! the load at its attachment point with a gripper at the end of an arm. The arm's yaw servo
//! is a revolute joint at the robot's centre, so the robot turns under the load; with
//! `arm_yaw: false` the joint is fixed.

use super::components::Actuator;
use super::spec::Team;
use super::wheels::{BodyVelocity, WheelBase, WheelSpeeds};
use crate::sim::physics::yaw_of;
use crate::sim::schedule::SimStep;
use bevy::math::DVec2;
use bevy::prelude::*;
use bevy_rapier2d::prelude::{ExternalForce, Velocity};

/// A differential-drive robot's own physical parameters.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DiffDrive {
    /// Wheels, body and tyres.
    pub base: WheelBase,
    /// Largest torque of one wheel's motor, N m.
    pub max_torque: f64,
    /// Radius of the round body, m (for drawing).
    pub body_radius: f64,
}

/// Where a differential-drive robot of a scene stands and what it is made of, from its spec:
/// one computation for the spawn, the bare benchmark loop and the joints' mass ratio.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveLayout {
    /// Its initial heading (the spec's, or the load's orientation), rad.
    pub heading: f64,
    /// Its grip (the attachment point), load frame, m.
    pub grip: DVec2,
    /// Its centre (the arm's pivot), load frame, m: the grip less the arm along the heading.
    pub centre: DVec2,
    /// Its centre in the world at the start, m.
    pub centre_world: DVec2,
    /// Wheels, body and tyres; the wheels carry the robot's weight and an equal share of the
    /// load's.
    pub base: WheelBase,
    /// The scene's drive parameters (or their defaults).
    pub drive: super::spec::DiffDriveSpec,
}

impl DriveLayout {
    /// The layout of `spec`, one of `scene`'s robots.
    pub fn of<'a>(team: impl Into<Team<'a>>, spec: &super::spec::RobotSpec) -> DriveLayout {
        let team = team.into();
        let theta0 = team.load.pose.theta_deg.to_radians();
        let p0 = DVec2::new(team.load.pose.x, team.load.pose.y);
        let d = spec.drive.unwrap_or_default();
        let heading = spec.heading_deg.map(f64::to_radians).unwrap_or(theta0);
        let grip = DVec2::from(spec.grip());
        let centre = grip - DVec2::from_angle(heading - theta0) * d.arm_length;
        // A load on the floor (`ground_friction`) bears its own weight; a free robot bears only
        // its own.
        let holders = team.robots.iter().filter(|r| !r.is_free()).count().max(1);
        let on_floor = team.load.ground_friction.is_some() || spec.is_free();
        let share = if on_floor { 0.0 } else { team.load.mass / holders as f64 };
        let base = WheelBase {
            mass: spec.mass,
            inertia: d.inertia.unwrap_or(0.5 * spec.mass * d.body_radius * d.body_radius),
            wheel_radius: d.wheel_radius,
            track_width: d.track_width,
            wheel_inertia: d.wheel_inertia,
            damping: d.damping,
            friction: d.friction,
            // The robot's weight and an equal share of the load's, on two drive wheels.
            wheel_load: (spec.mass + share) * super::wheels::GRAVITY / 2.0,
        };
        if let Some(start) = spec.start {
            // A free robot: its centre and heading where it starts (its "grip" the same point,
            // in the load frame, as nothing holds it).
            let centre_world = DVec2::new(start.x, start.y);
            let centre = DVec2::from_angle(-theta0).rotate(centre_world - p0);
            let heading = start.heading_deg.to_radians();
            return DriveLayout { heading, grip: centre, centre, centre_world, base, drive: d };
        }
        let centre_world = p0 + DVec2::from_angle(theta0).rotate(centre);
        DriveLayout { heading, grip, centre, centre_world, base, drive: d }
    }

    /// The arm's joint to the load (anchored at the centre in the load's frame): revolute
    /// (the arm's yaw servo) or, with `arm_yaw: false`, fixed at the initial heading.
    pub fn arm_joint(&self, theta0: f64) -> bevy_rapier2d::prelude::TypedJoint {
        use bevy_rapier2d::prelude::{FixedJointBuilder, RevoluteJointBuilder};
        if self.drive.arm_yaw {
            RevoluteJointBuilder::new().local_anchor1(self.centre.as_vec2()).local_anchor2(Vec2::ZERO).into()
        } else {
            FixedJointBuilder::new()
                .local_anchor1(self.centre.as_vec2())
                .local_basis1((self.heading - theta0) as f32)
                .local_anchor2(Vec2::ZERO)
                .into()
        }
    }
}

/// Where the arm's yaw joint holds the robot: its centre, in the load frame, m.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct ArmPivot(pub DVec2);

/// The wheels' speeds: state of the robot, integrated by [`apply_wheel_contact`].
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Wheels(pub WheelSpeeds);

/// The motor torques the controller commands, N m.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct WheelTorques {
    /// Right wheel, N m.
    pub right: f64,
    /// Left wheel, N m.
    pub left: f64,
}

/// The tyres: their slip now (for telemetry) and what the ground did in the last step.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct TyreState {
    /// Longitudinal slip `r thd - u` of the right and left wheel at the current state, m/s
    /// (written when the robot is sensed, so that a recorded row holds the slip of its time).
    pub slip: [f64; 2],
    /// Whether each wheel slid at the friction limit in the last step.
    pub sliding: [bool; 2],
    /// The ground's force on the robot, world frame, N.
    pub force: DVec2,
    /// Sideways creep since the tyres last stuck, m (see [`super::wheels`]).
    pub lateral_drift: f64,
}

/// The wheels in contact with the ground.
pub struct DiffDrivePlugin;

impl Plugin for DiffDrivePlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(SimStep, apply_wheel_contact.in_set(crate::sim::physics::ActuateSystems::Robots));
    }
}

type WheelContactData<'a> = (
    &'a DiffDrive,
    &'a Transform,
    &'a Velocity,
    &'a WheelTorques,
    &'a mut Actuator,
    &'a mut Wheels,
    &'a mut ExternalForce,
    &'a mut TyreState,
);

/// Motor torques and the ground's reaction: advances each robot's wheel speeds and puts the
/// ground's force and torque on its body for rapier's step. A failed actuator applies no
/// torque (its wheels still roll); a stuck one its last healthy torques.
pub fn apply_wheel_contact(
    clocks: Query<&crate::sim::schedule::SimClock>,
    mut robots: Query<(&crate::sim::experiment::InExperiment, WheelContactData)>,
) {
    for (of, (drive, transform, velocity, torques, mut actuator, mut wheels, mut external, mut tyres)) in &mut robots {
        let Ok(clock) = clocks.get(of.0) else { continue };
        let dt = clock.dt;
        let tau = actuator.actuate([torques.right, torques.left]);
        let body = BodyVelocity { linear: velocity.linear.as_dvec2(), angular: velocity.angular as f64 };
        let c = drive.base.contact(yaw_of(transform), body, wheels.0, tau, tyres.lateral_drift, dt);
        wheels.0 = c.wheels;
        *external = ExternalForce { force: c.force.as_vec2(), torque: c.torque as f32 };
        *tyres = TyreState { slip: tyres.slip, sliding: c.sliding, force: c.force, lateral_drift: c.lateral_drift };
    }
}

/// The ratio `physics::joint_pgs_iterations` needs for a team of separate robot bodies: the larger
/// of the robots' mass over the load's and their moment `sum m_i |r_i|^2 (+ J_i)` about the
/// load's CG over its inertia, `r_i` the robot's centre (its arm's pivot, a point mass's grip) in
/// the load frame, over the robots held by rapier joints ([`Team::jointed`]: every rigidly held
/// differential-drive robot, point masses that can let go, compliant robots on fixed arms); a rigid arm
/// (`arm_yaw: false`) turns the robot with the load, so its own yaw inertia `J_i` counts too (a
/// property test found a 1 mm robot of 2e10 kg m^2 on a rigid arm, its joint never converging
/// at one iteration).
pub fn joint_mass_ratio<'a>(team: impl Into<Team<'a>>) -> f64 {
    let team = team.into();
    let jointed = || team.robots.iter().enumerate().filter(|&(i, _)| team.jointed(i)).map(|(_, r)| r);
    let mass: f64 = jointed().map(|r| r.mass).sum();
    let moment: f64 = jointed()
        .map(|r| {
            if r.kind == super::spec::RobotKind::PointMass {
                return r.mass * DVec2::from(r.grip()).length_squared();
            }
            let layout = DriveLayout::of(team, r);
            let own = if layout.drive.arm_yaw { 0.0 } else { layout.base.inertia };
            r.mass * layout.centre.length_squared() + own
        })
        .sum();
    (mass / team.load.mass).max(moment / team.load.inertia())
}
