//! The grasp as a part of the model: what each robot's grasp transmits to the load (measured
//! from the physics every step), grasps that give (compliant), break (`breaks_at_n`), let go
//! (`Release`) and take hold again (`Grasp`).
//!
//! # How a robot holds the load
//! - A rigidly held point mass that can never let go is part of the load's compound body
//!   (eq. 26, [`crate::sim::physics`]): today's model, unchanged.
//! - Every other robot is a rapier body of its own held by a joint to the load's body
//!   ([`crate::sim::robot::Team::own_body`]): a differential-drive robot by its arm's pin (a
//!   revolute joint at its centre, or a fixed one), a point mass by a joint at its grip (a
//!   point mass's body does not turn: its rotation is locked). A rigid grasp locks the joint's
//!   two linear axes; a compliant one frees them and puts rapier's force-based motors on both,
//!   a spring-damper of rest length zero, `F = k d + c d'` (N), isotropic in the plane; a
//!   Pheeno's arm keeps its yaw pin (free yaw, or locked for `arm_yaw: false`).
//! - A robot that lets go (a `Release` event) or whose grasp breaks is **free**: its joint is
//!   disabled, and it moves as its own body under its own actuator (a point mass pushes
//!   itself, a Pheeno drives on its wheels), its law still running on its own sensors. It
//!   meets what its body meets: a point mass with a `radius` is a disc in the arena's
//!   robot group (walls, obstacles, other robots, never the load), one without is a point.
//!   A `Grasp` event joins it again where its grip is now (a compliant grasp at rest), if
//!   that point is on the load's outline; else `events.csv` says why not.
//!
//! # The grip force
//! [`GripForce`] is the force robot `i`'s grasp exerted on the load over the last step (world
//! frame, N; 0 when free), `F_i = u_i - m_i a_i` (eq. 1), `u_i` what acts on the robot besides
//! the grasp and `a_i` its acceleration over the step:
//! - for a point mass of the compound body, `u_i` is its applied force and `a_i` the change of
//!   its grip point's velocity over the step, `(v_p(t_{k+1}) - v_p(t_k)) / dt`, from the load
//!   body's velocities and orientations before and after rapier's step;
//! - for a robot of its own body, `u_i` is the force given to its body (a point mass's
//!   command, a Pheeno's tyre force) and `a_i` the change of its body's velocity: the joint's
//!   impulse over the step, exactly (rapier writes back only its last substep's impulse). A
//!   contact of the robot's body with a wall in that step would count as grip force.
//!
//! Summed with the other forces on the load (pushes, drag) they equal the load's momentum
//! change over the step, to f32 rounding (`tests/grasp.rs`). A row recorded at `t_k` carries
//! the force of the step that ended at `t_k` (0 at `t_0`), as the tyres' force is.

use crate::sim::experiment::{ExperimentLoad, InExperiment, TeamMembers};
use crate::sim::physics::energy::{BodyMass, EnergyProbe};
use crate::sim::physics::{Load, LoadFrame, LoadState, PhysicsSystems, WorldOrigin};
use crate::sim::robot::point_mass::TeamForceTerms;
use crate::sim::robot::spec::GraspSpec;
use crate::sim::robot::{Attachment, PointMass, Robot};
use crate::sim::schedule::{SimClock, SimStep, SimSystems};
use bevy::math::DVec2;
use bevy::prelude::*;
use bevy_rapier2d::plugin::context::RapierContextJoints;
use bevy_rapier2d::prelude::*;

/// How a robot holds the load now.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct Grasp {
    /// Its grasp, as the scene gives it.
    pub spec: GraspSpec,
    /// The force at which it breaks, N (`None`: never).
    pub breaks_at_n: Option<f64>,
    /// Whether it holds the load now.
    pub held: bool,
    /// Whether it is a body of its own held by a joint (else part of the load's compound
    /// body, and never free).
    pub jointed: bool,
    /// From the body's centre (where its joint holds it) to its grip, m: a Pheeno's arm
    /// length, 0 for a point mass.
    pub arm_m: f64,
}

/// The force the robot's grasp exerted on the load over the last step, world frame, N (0 when
/// free, and at the start): the truth, from the physics (see the module docs).
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct GripForce(pub DVec2);

/// The robot's own grip-force sensor: what a law may read of its grasp (its own only), world
/// frame, N. Ideal: the [`GripForce`].
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct GripForceSensor(pub DVec2);

/// The load's state before rapier's step (for the grip points' accelerations).
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct LoadBefore(pub LoadState);

/// What an experiment's grasps did: the rows `events.csv` gets besides the timeline's (a grasp
/// that broke), and the counts the summary reports.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct GraspLog {
    /// `(step, robot, force)` of each grasp that broke, N: the robot is free from `step` on.
    pub broken: Vec<(u64, usize, DVec2)>,
    /// How many times a robot let go by a `Release` event.
    pub released: usize,
}

/// Measures every grip force after rapier's step, breaks the grasps that exceed their limit,
/// and applies the timeline's `Release` and `Grasp` events.
pub struct GraspPlugin {
    /// Whether the experiment has events (else `Release` and `Grasp` have nothing to apply).
    pub events: bool,
}

impl Plugin for GraspPlugin {
    fn build(&self, app: &mut App) {
        app.register_required_components::<crate::sim::experiment::Experiment, GraspLog>()
            .register_required_components::<Load, LoadBefore>()
            .add_systems(SimStep, remember_load_state.in_set(PhysicsSystems::Probe))
            .add_systems(
                SimStep,
                (measure_grip_forces, break_grasps)
                    .chain()
                    .after(PhysicsSystems::WriteBack)
                    .before(PhysicsSystems::Check)
                    .in_set(SimSystems::Physics),
            )
            .add_systems(SimStep, read_grip_sensors.in_set(crate::sim::sensors::SensorSystems));
        if self.events {
            app.add_systems(
                SimStep,
                apply_grasp_events.after(crate::sim::events::apply_events).in_set(SimSystems::Events),
            );
        }
    }
}

/// Keeps each load's state before rapier's step.
pub fn remember_load_state(mut loads: Query<(&LoadState, &mut LoadBefore), With<Load>>) {
    for (state, mut before) in &mut loads {
        before.0 = *state;
    }
}

/// A robot's part in [`measure_grip_forces`].
type GripRobot<'a> = (
    &'a InExperiment,
    &'a Robot,
    &'a Grasp,
    &'a Attachment,
    Option<&'a PointMass>,
    Option<(&'a Velocity, &'a EnergyProbe, &'a BodyMass)>,
    &'a mut GripForce,
);

/// Every robot's [`GripForce`] of the step just taken (see the module docs).
pub fn measure_grip_forces(
    experiments: Query<(&SimClock, &ExperimentLoad, Option<&TeamForceTerms>)>,
    loads: Query<(&LoadState, &LoadBefore), With<Load>>,
    mut robots: Query<GripRobot>,
) {
    for (of, robot, grasp, attachment, point_mass, body, mut grip) in &mut robots {
        let Ok((clock, load, terms)) = experiments.get(of.0) else { continue };
        let dt = clock.dt;
        grip.0 = if !grasp.held {
            DVec2::ZERO
        } else if let Some((velocity, probe, mass)) = body {
            // Its own body: the joint's impulse over the step.
            probe.force - mass.mass * (velocity.linear.as_dvec2() - probe.velocity) / dt
        } else {
            let (Some(pm), Ok((after, before))) = (point_mass, loads.get(load.0)) else { continue };
            let u = terms.and_then(|t| t.0.get(robot.index).copied().flatten()).map_or(DVec2::ZERO, |(u, _)| u);
            let a =
                (after.body_point_velocity(attachment.in_body) - before.0.body_point_velocity(attachment.in_body)) / dt;
            u - pm.mass_kg * a
        };
    }
}

/// Each robot's grip-force sensor reads its own grip force (ideal).
pub fn read_grip_sensors(mut robots: Query<(&GripForce, &mut GripForceSensor)>) {
    for (truth, mut sensor) in &mut robots {
        sensor.0 = truth.0;
    }
}

/// The joints of rapier's worlds and the robots' bodies, as letting go and taking hold change
/// them.
type JointRobot<'a> = (
    &'a InExperiment,
    &'a Robot,
    &'a mut Grasp,
    &'a mut Attachment,
    &'a RapierImpulseJointHandle,
    &'a RapierContextEntityLink,
    &'a Transform,
);

/// Breaks every grasp whose grip force exceeds its limit in the step just taken: the robot is
/// free from the next step on (logged with it).
pub fn break_grasps(
    mut experiments: Query<(&SimClock, &mut GraspLog)>,
    mut robots: Query<(JointRobot, &GripForce)>,
    mut joints: Query<&mut RapierContextJoints>,
) {
    for ((of, robot, mut grasp, _, handle, link, ..), grip) in &mut robots {
        let Some(limit) = grasp.breaks_at_n else { continue };
        if !grasp.held || grip.0.length() <= limit {
            continue;
        }
        let Ok((clock, mut log)) = experiments.get_mut(of.0) else { continue };
        if let Ok(mut set) = joints.get_mut(link.0) {
            set_joint(&mut set, handle, false);
        }
        grasp.held = false;
        log.broken.push((clock.step + 1, robot.index, grip.0));
    }
}

/// Enables or disables a robot's joint in its rapier world.
fn set_joint(joints: &mut RapierContextJoints, handle: &RapierImpulseJointHandle, enabled: bool) {
    if let Some(joint) = joints.impulse_joints.get_mut(handle.0, true) {
        joint.data.set_enabled(enabled);
    }
}

/// The load as taking hold reads it: where it is, and its outline (in its own frame).
type GraspedLoad<'a> = (&'a LoadState, &'a LoadFrame, &'a LoadOutline);

/// The load's outline in its own frame (origin at its CG), for the check that a robot takes
/// hold of a point on it.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct LoadOutline {
    /// The load's spec (its shape).
    pub load: crate::sim::physics::LoadSpec,
    /// Its outline as a polygon.
    pub polygon: crate::sim::physics::Polygon,
}

/// The timeline's `Release` and `Grasp` events of this step: the robot lets go (its joint is
/// disabled), or takes hold where its grip is (its joint enabled again, anchored there), if that
/// point is on the load: else the event's row in `events.csv` says why not.
pub fn apply_grasp_events(
    mut experiments: Query<
        (&mut crate::sim::events::Timeline, &mut GraspLog, &ExperimentLoad, &TeamMembers, &WorldOrigin),
        Without<crate::sim::schedule::Sensed>,
    >,
    loads: Query<GraspedLoad, With<Load>>,
    mut robots: Query<JointRobot>,
    mut joints: Query<&mut RapierContextJoints>,
) {
    use crate::sim::events::EventSpec;
    for (mut timeline, mut log, load, team, origin) in &mut experiments {
        if timeline.applied.is_empty() {
            continue;
        }
        let Ok((state, frame, outline)) = loads.get(load.0) else { continue };
        for applied in timeline.applied.iter_mut() {
            let (i, take) = match applied.event {
                EventSpec::Release { robot } => (robot, false),
                EventSpec::Grasp { robot } => (robot, true),
                _ => continue,
            };
            let Some(&e) = team.0.get(i) else { continue };
            let Ok((_, _, mut grasp, mut attachment, handle, link, transform)) = robots.get_mut(e) else {
                continue;
            };
            if !grasp.jointed {
                applied.outcome = Some("refused: the robot is part of the load's rigid body".into());
                continue;
            }
            let Ok(mut set) = joints.get_mut(link.0) else { continue };
            if !take {
                if grasp.held {
                    set_joint(&mut set, handle, false);
                    grasp.held = false;
                    log.released += 1;
                } else {
                    applied.outcome = Some("already free".into());
                }
                continue;
            }
            if grasp.held {
                applied.outcome = Some("already holding".into());
                continue;
            }
            // Where its grip is now: a point mass's body, a Pheeno's gripper at the end of its
            // arm; the joint is anchored at the body's centre (a Pheeno's pin).
            let centre = origin.offset + transform.translation.truncate().as_dvec2();
            let heading = crate::sim::physics::yaw_of(transform);
            let grip = centre + DVec2::from_angle(heading) * grasp.arm_m;
            let to_body = |p: DVec2| DVec2::from_angle(-state.theta).rotate(p - state.body_position);
            let grip_load = to_body(grip) - frame.cg_in_body;
            if !crate::sim::physics::load::inside(&outline.load, &outline.polygon, (grip_load.x, grip_load.y)) {
                applied.outcome = Some(format!(
                    "refused: its grip at ({:.4}, {:.4}) m in the load's frame is not on the load",
                    grip_load.x, grip_load.y
                ));
                continue;
            }
            if let Some(joint) = set.impulse_joints.get_mut(handle.0, true) {
                let anchor = to_body(centre);
                joint.data.set_local_anchor1(anchor.as_vec2());
                // A fixed arm is held at the heading it has now (a free pin needs no alignment).
                if joint.data.locked_axes.contains(bevy_rapier2d::rapier::dynamics::JointAxesMask::ANG_X) {
                    let mut frame1 = joint.data.local_frame1;
                    frame1.rotation = bevy_rapier2d::rapier::math::Rotation::from_angle((heading - state.theta) as f32);
                    joint.data.set_local_frame1(frame1);
                }
                joint.data.set_enabled(true);
                joint.impulses = Default::default();
            }
            grasp.held = true;
            attachment.in_body = to_body(grip);
            attachment.in_load = grip_load;
            applied.outcome =
                Some(format!("takes hold at ({:.4}, {:.4}) m in the load's frame", grip_load.x, grip_load.y));
        }
    }
}

/// The joint that holds a robot of its own body to the load's body: anchored at `anchor1` on
/// the load's body (body frame, m) and at the robot's centre; `lock_yaw` with `basis1`, the
/// robot's heading relative to the load (rad), for a fixed arm. Rigid: both linear axes
/// locked; compliant: both free, with rapier's force-based motors as the spring-damper.
pub fn grasp_joint(spec: GraspSpec, anchor1: DVec2, lock_yaw: Option<f64>) -> TypedJoint {
    let mut locked = match spec {
        GraspSpec::Rigid => JointAxesMask::LIN_AXES,
        GraspSpec::Compliant { .. } => JointAxesMask::empty(),
    };
    if lock_yaw.is_some() {
        locked |= JointAxesMask::ANG_X;
    }
    let mut joint = GenericJointBuilder::new(locked).local_anchor1(anchor1.as_vec2()).local_anchor2(Vec2::ZERO);
    if let Some(basis) = lock_yaw {
        joint = joint.local_basis1(basis as f32);
    }
    if let GraspSpec::Compliant { stiffness, damping } = spec {
        for axis in [JointAxis::LinX, JointAxis::LinY] {
            joint = joint.motor_model(axis, MotorModel::ForceBased).motor_position(
                axis,
                0.0,
                stiffness as f32,
                damping as f32,
            );
        }
    }
    TypedJoint::GenericJoint(joint.build())
}
