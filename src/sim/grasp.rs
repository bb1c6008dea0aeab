//! The grasp as a part of the model: what each robot's grasp transmits to the load (measured
//! from the physics every step), grasps that give (compliant), break (`breaks_at_n`), let go
//! (`Release`) and take hold again (`Grasp`).
//!
//! # How a robot holds the load
//! - A rigidly held point mass that can never let go is part of the load's compound body
//!   (eq. 26, [`crate::sim::physics`]): today's model, unchanged.
//! - Every other robot is a rapier body of its own
//!   ([`crate::sim::robot::Team::own_body`]) (a point mass's body does not turn: its rotation is
//!   locked). A rigid grasp is a rapier joint to the load's body: a differential-drive robot's arm pin (a revolute
//!   joint at its centre, or a fixed one), a point mass's joint at its grip locking both linear
//!   axes. A compliant grasp is a spring-damper of rest length zero between the robot's centre
//!   (a Pheeno's pin) and its point on the load, isotropic in the plane: the load gets
//!   `F = -(k d + c d')` (N) at that point and the robot the opposite, `d` the point's offset
//!   from the robot, integrated in `f64` from the bodies' velocities ([`GraspSpring`]). It is
//!   explicit (the force of a step is that of its start), so validation asks the step to resolve
//!   it (`2 dt c / mu + dt^2 k / mu < 2`, `mu` the robot's mass with the load's at its grip, and
//!   below 4 for the springs together: `robot::spec::validate_springs`); a
//!   fixed arm (`arm_yaw: false`) keeps a joint that locks the yaw alone. (rapier's own
//!   force-based joint motors were tried first: its solver's position correction leaves the
//!   bodies' velocities off their motion, by 1.1e-4 m/s at 1e4 N/m, and the robots, which sense
//!   those velocities, pushed against each other through the springs.)
//! - A robot that lets go (a `Release` event) or whose grasp breaks is **free**: its joint is
//!   disabled (its spring no longer acts), and it moves as its own body under its own actuator (a point mass pushes
//!   itself, a Pheeno drives on its wheels), its law still running on its own sensors. It
//!   meets what its body meets: a point mass with a `radius` is a disc in the arena's
//!   robot group (walls, obstacles, other robots, never the load), one without is a point.
//!   A `Grasp` event joins it again where its grip is now (a compliant grasp at rest), if
//!   that point is inside the load's shape (within 1 mm); else `events.csv` says why not.
//!
//! # The grip force
//! [`GripForce`] is the force robot `i`'s grasp exerted on the load over the last step (world
//! frame, N; 0 when free), `F_i = u_i - m_i a_i` (eq. 1), `u_i` what acts on the robot besides
//! the grasp and `a_i` its acceleration over the step:
//! - for a point mass of the compound body, `u_i` is its applied force and `a_i` the change of
//!   its grip point's velocity over the step, `(v_p(t_{k+1}) - v_p(t_k)) / dt`, from the load
//!   body's velocities and orientations before and after rapier's step;
//! - for a robot held by a joint, `u_i` is the force given to its body (a point mass's command, a
//!   Pheeno's tyre force) and `a_i` the change of its body's velocity: the joint's impulse over
//!   the step, exactly (rapier writes back only its last substep's impulse). A contact of the
//!   robot's body with a wall in that step would count as grip force;
//! - for a compliant grasp, the spring-damper's force of the step (what the load was given).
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
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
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
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct GripForce(pub DVec2);

/// The robot's own grip-force sensor: what a law may read of its grasp (its own only), world
/// frame, N: the [`GripForce`] of the step before the one it senses in (read as it is measured,
/// [`measure_grip_forces`]), plus its errors when the robot has a `grip_sensor`.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct GripForceSensor {
    /// The reading, world frame, N.
    pub reading: DVec2,
    /// Its errors and their random stream (`None`: exact).
    pub errors: Option<(crate::sim::robot::spec::GripSensorSpec, crate::sim::sensors::noise::SplitMix64)>,
}

impl GripForceSensor {
    /// The sensor of robot `index` in a run seeded `seed`, with these errors (if any).
    pub fn new(spec: Option<crate::sim::robot::spec::GripSensorSpec>, seed: u64, index: usize) -> GripForceSensor {
        // Its own stream, apart from the robot's other sensors' (another seed word).
        let stream = |s| crate::sim::sensors::noise::SplitMix64::stream(seed ^ 0x6772_6970_5f66_6f72, index as u64 + s);
        GripForceSensor { reading: DVec2::ZERO, errors: spec.map(|g| (g, stream(0))) }
    }

    /// Reads the grip force `truth` (N) as it is measured, for the next step to sense: exactly,
    /// or with its bias and white noise (one draw per axis).
    pub fn read(&mut self, truth: DVec2) {
        self.reading = match &mut self.errors {
            None => truth,
            Some((spec, stream)) => {
                let noise = DVec2::new(stream.gaussian(), stream.gaussian()) * spec.noise_n;
                truth + DVec2::new(spec.bias_n.0, spec.bias_n.1) + noise
            }
        };
    }
}

/// A compliant grasp's spring-damper: where it holds the load, and how far the robot is from
/// that point.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GraspSpring {
    /// Its point on the load, in the load body's frame, m.
    pub anchor: DVec2,
    /// `d`, the point's offset from the robot's centre, world frame, m (0 when it takes hold;
    /// integrated from the velocities after every step).
    pub offset: DVec2,
    /// `k`, N/m.
    pub stiffness: f64,
    /// `c`, N s/m.
    pub damping: f64,
}

/// The load's state before rapier's step (for the grip points' accelerations): spawned with the
/// load's initial state, and the state a step ends in kept by [`measure_grip_forces`] for the
/// next (nothing between two steps changes the velocity of a point of the load: an `AddMass`
/// keeps every point's).
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct LoadBefore(pub LoadState);

/// What an experiment's grasps did: the rows `events.csv` gets besides the timeline's (a grasp
/// that broke), and the counts the summary reports.
#[derive(Component, Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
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
    /// Whether some robot's grasp is compliant (else no spring to apply).
    pub springs: bool,
    /// Whether some robot's grasp can break (else no limit to check).
    pub breaks: bool,
}

/// The grasps' work after rapier's step: the grip forces measured, then the grasps past their
/// limits broken (before the energy budget's check).
#[derive(bevy::ecs::schedule::SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct GraspSystems;

impl Plugin for GraspPlugin {
    fn build(&self, app: &mut App) {
        app.register_required_components::<crate::sim::experiment::Experiment, GraspLog>()
            .configure_sets(
                SimStep,
                GraspSystems.after(PhysicsSystems::WriteBack).before(PhysicsSystems::Check).in_set(SimSystems::Physics),
            )
            .add_systems(SimStep, measure_grip_forces.in_set(GraspSystems));
        if self.breaks {
            app.add_systems(SimStep, break_grasps.after(measure_grip_forces).in_set(GraspSystems));
        }
        if self.springs {
            app.add_systems(
                SimStep,
                apply_grasp_springs
                    .before(crate::sim::events::apply_pushes)
                    .in_set(crate::sim::physics::ActuateSystems::Outside),
            );
        }
        if self.events {
            app.add_systems(
                SimStep,
                apply_grasp_events.after(crate::sim::events::apply_events).in_set(SimSystems::Events),
            );
        }
    }
}

/// A robot of the load's compound body, as [`measure_grip_forces`] reads and writes it.
type CompoundRobot<'a> =
    (&'a InExperiment, &'a Robot, &'a Grasp, &'a Attachment, &'a PointMass, &'a mut GripForce, &'a mut GripForceSensor);

/// A robot of its own body, as [`measure_grip_forces`] reads and writes it.
type BodyRobot<'a> = (
    (&'a InExperiment, &'a Grasp),
    (&'a Velocity, &'a EnergyProbe, &'a BodyMass),
    &'a mut GripForce,
    Option<&'a mut GraspSpring>,
    &'a mut GripForceSensor,
);

/// An experiment as [`measure_grip_forces`] reads it.
type GripExperiment<'a> = (&'a SimClock, &'a ExperimentLoad, Option<&'a TeamForceTerms>);

/// Every robot's [`GripForce`] of the step just taken (see the module docs), and its exact
/// sensor's reading.
pub fn measure_grip_forces(
    experiments: Query<GripExperiment>,
    mut loads: Query<(&LoadState, &mut LoadBefore), With<Load>>,
    mut compound: Query<CompoundRobot, Without<Velocity>>,
    mut bodies: Query<BodyRobot, With<Robot>>,
) {
    let seen = |of: Entity| experiments.get(of).ok().map(|(clock, load, terms)| (clock.dt, load.0, terms));
    {
        let loads = loads.as_readonly();
        // The robots in the order Bevy's tables hold them, an experiment's together: its step,
        // its load's states after and before the step (with their `R(theta)`, made once: a sine
        // and a cosine per robot and state cost a fifth of the paper team's step) and its
        // robots' forces are looked up when the experiment changes.
        type Seen<'w> = (f64, &'w LoadState, &'w LoadBefore, [DVec2; 2], Option<&'w TeamForceTerms>);
        let mut current: Option<(Entity, Option<Seen>)> = None;
        for (of, robot, grasp, attachment, pm, mut grip, mut sensor) in &mut compound {
            if current.is_none_or(|(e, _)| e != of.0) {
                let found = seen(of.0).and_then(|(dt, load, terms)| {
                    let (after, before) = loads.get(load).ok()?;
                    Some((
                        dt,
                        after,
                        before,
                        [DVec2::from_angle(after.theta), DVec2::from_angle(before.0.theta)],
                        terms,
                    ))
                });
                current = Some((of.0, found));
            }
            let Some((_, Some((dt, after, before, [r_after, r_before], terms)))) = current else { continue };
            grip.0 = if grasp.held {
                // `u_i - m_i a_i`, `a_i` the grip point's velocity change over the step.
                let u = terms.and_then(|t| t.0.get(robot.index).copied().flatten()).map_or(DVec2::ZERO, |(u, _)| u);
                let q = attachment.in_body;
                let a = (point_velocity(after, r_after, q) - point_velocity(&before.0, r_before, q)) / dt;
                u - pm.mass_kg * a
            } else {
                DVec2::ZERO
            };
            sensor.read(grip.0);
        }
        for ((of, grasp), (velocity, probe, mass), mut grip, spring, mut sensor) in &mut bodies {
            let Some((dt, load, _)) = seen(of.0) else { continue };
            grip.0 = if !grasp.held {
                DVec2::ZERO
            } else if let Some(mut spring) = spring {
                // The spring's force of the step, given at its start; its stretch moves on with
                // the velocities the step ended with (the same symplectic step rapier takes).
                if let Ok((after, _)) = loads.get(load) {
                    let v_anchor = after.body_point_velocity(spring.anchor);
                    spring.offset += (v_anchor - velocity.linear.as_dvec2()) * dt;
                }
                grip.0
            } else {
                // Held by a joint: the joint's impulse over the step.
                probe.force - mass.mass * (velocity.linear.as_dvec2() - probe.velocity) / dt
            };
            sensor.read(grip.0);
        }
    }
    // The state this step ended in is the next one's start.
    for (state, mut before) in &mut loads {
        before.0 = *state;
    }
}

/// A robot with a compliant grasp, as [`apply_grasp_springs`] reads and writes it.
type SpringRobot<'a> = (&'a Grasp, &'a GraspSpring, &'a Velocity, &'a mut ExternalForce, &'a mut GripForce);

/// Every held compliant grasp's spring-damper force of the step, from the state at its start:
/// the robot gets `k d + c d'` (added to what its actuator gives its body), the load the
/// opposite at the grasp's point (its grip force). A team's springs add to the load's wrench in
/// the order of its robots' indices.
pub fn apply_grasp_springs(
    experiments: Query<(&ExperimentLoad, &TeamMembers)>,
    mut loads: Query<(&LoadState, &mut crate::sim::physics::LoadWrench), With<Load>>,
    mut robots: Query<SpringRobot>,
) {
    for (load, team) in &experiments {
        let Ok((state, mut wrench)) = loads.get_mut(load.0) else { continue };
        let rotation = DVec2::from_angle(state.theta);
        for &e in &team.0 {
            let Ok((grasp, spring, velocity, mut external, mut grip)) = robots.get_mut(e) else { continue };
            if !grasp.held {
                continue;
            }
            let rate = state.body_point_velocity(spring.anchor) - velocity.linear.as_dvec2();
            let on_robot = spring.offset * spring.stiffness + rate * spring.damping;
            external.force += on_robot.as_vec2();
            wrench.add_at(-on_robot, rotation.rotate(spring.anchor));
            grip.0 = -on_robot;
        }
    }
}

/// The velocity of a body-frame point `q` (m) of the load's body in `state`, `rotation` its
/// `R(theta)`: `state.body_point_velocity(q)` without the sine and cosine, m/s.
#[inline]
fn point_velocity(state: &LoadState, rotation: DVec2, q: DVec2) -> DVec2 {
    state.body_velocity + state.omega * rotation.rotate(q).perp()
}

/// The joints of rapier's worlds and the robots' bodies, as letting go and taking hold change
/// them.
type JointRobot<'a> = (
    (&'a InExperiment, &'a Robot, &'a mut Grasp, &'a mut Attachment),
    (Option<&'a RapierImpulseJointHandle>, Option<&'a RapierContextEntityLink>),
    Option<&'a Transform>,
    Option<&'a mut GraspSpring>,
);

/// Breaks every grasp whose grip force exceeds its limit in the step just taken: the robot is
/// free from the next step on (logged with it).
pub fn break_grasps(
    mut experiments: Query<(&SimClock, &mut GraspLog)>,
    mut robots: Query<(JointRobot, &GripForce)>,
    mut joints: Query<&mut RapierContextJoints>,
) {
    for (((of, robot, mut grasp, _), (handle, link), ..), grip) in &mut robots {
        let Some(limit) = grasp.breaks_at_n else { continue };
        if !grasp.held || grip.0.length() <= limit {
            continue;
        }
        let Ok((clock, mut log)) = experiments.get_mut(of.0) else { continue };
        if let (Some(handle), Some(link)) = (handle, link)
            && let Ok(mut set) = joints.get_mut(link.0)
        {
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

/// The load as taking hold reads it: where it is, and its outline (in its own frame; a scene
/// with `Grasp` events gives its load one).
type GraspedLoad<'a> = (&'a LoadState, &'a LoadFrame, Option<&'a LoadOutline>);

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
            let Ok(((_, _, mut grasp, mut attachment), (handle, link), transform, spring)) = robots.get_mut(e) else {
                continue;
            };
            let Some(transform) = transform.filter(|_| grasp.jointed) else {
                applied.outcome = Some("refused: the robot is part of the load's rigid body".into());
                continue;
            };
            let mut joint_set = link.and_then(|l| joints.get_mut(l.0).ok());
            if !take {
                if grasp.held {
                    if let (Some(set), Some(handle)) = (joint_set.as_mut(), handle) {
                        set_joint(set, handle, false);
                    }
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
            // arm; the grasp holds the body's centre (a Pheeno's pin).
            let centre = origin.offset + transform.translation.truncate().as_dvec2();
            let heading = crate::sim::physics::yaw_of(transform);
            let grip = centre + DVec2::from_angle(heading) * grasp.arm_m;
            let to_body = |p: DVec2| DVec2::from_angle(-state.theta).rotate(p - state.body_position);
            let grip_load = to_body(grip) - frame.cg_in_body;
            let on_load = outline
                .is_some_and(|o| crate::sim::physics::load::inside(&o.load, &o.polygon, (grip_load.x, grip_load.y)));
            if !on_load {
                applied.outcome = Some(format!(
                    "refused: its grip at ({:.4}, {:.4}) m in the load's frame is not on the load",
                    grip_load.x, grip_load.y
                ));
                continue;
            }
            if let (Some(set), Some(handle)) = (joint_set.as_mut(), handle)
                && let Some(joint) = set.impulse_joints.get_mut(handle.0, true)
            {
                joint.data.set_local_anchor1(to_body(centre).as_vec2());
                // A fixed arm is held at the heading it has now (a free pin needs no alignment).
                if joint.data.locked_axes.contains(bevy_rapier2d::rapier::dynamics::JointAxesMask::ANG_X) {
                    let mut frame1 = joint.data.local_frame1;
                    frame1.rotation = bevy_rapier2d::rapier::math::Rotation::from_angle((heading - state.theta) as f32);
                    joint.data.set_local_frame1(frame1);
                }
                joint.data.set_enabled(true);
                joint.impulses = Default::default();
            }
            if let Some(mut spring) = spring {
                // At rest where it takes hold.
                spring.anchor = to_body(centre);
                spring.offset = DVec2::ZERO;
            }
            grasp.held = true;
            attachment.in_body = to_body(grip);
            attachment.in_load = grip_load;
            applied.outcome =
                Some(format!("takes hold at ({:.4}, {:.4}) m in the load's frame", grip_load.x, grip_load.y));
        }
    }
}

/// The rapier joint that holds a robot of its own body to the load's body, if its grasp has one:
/// anchored at `anchor1` on the load's body (body frame, m) and at the robot's centre; with
/// `lock_yaw`, the robot's heading relative to the load (rad), a fixed arm. Rigid: both linear
/// axes locked (and the yaw for a fixed arm); compliant: the yaw of a fixed arm alone (the
/// spring is [`GraspSpring`]), none for a free one.
pub fn grasp_joint(spec: GraspSpec, anchor1: DVec2, lock_yaw: Option<f64>) -> Option<TypedJoint> {
    let mut locked = match spec {
        GraspSpec::Rigid => JointAxesMask::LIN_AXES,
        GraspSpec::Compliant { .. } => JointAxesMask::empty(),
    };
    if lock_yaw.is_some() {
        locked |= JointAxesMask::ANG_X;
    }
    if locked.is_empty() {
        return None;
    }
    let mut joint = GenericJointBuilder::new(locked).local_anchor1(anchor1.as_vec2()).local_anchor2(Vec2::ZERO);
    if let Some(basis) = lock_yaw {
        joint = joint.local_basis1(basis as f32);
    }
    Some(TypedJoint::GenericJoint(joint.build()))
}

/// A compliant grasp's spring-damper at its point on the load (body frame, m), at rest (none
/// for a rigid grasp).
pub fn grasp_spring(spec: GraspSpec, anchor: DVec2) -> Option<GraspSpring> {
    match spec {
        GraspSpec::Rigid => None,
        GraspSpec::Compliant { stiffness, damping } => {
            Some(GraspSpring { anchor, offset: DVec2::ZERO, stiffness, damping })
        }
    }
}
