//! Physics: the load as one rapier rigid body that carries its robots, a floating origin
//! that keeps f32 positions exact over long runs, and the load's state read back each step.
//!
//! # The attachment
//! The paper assumes the robots are rigidly attached (eq. 3). Here the load and its
//! point-mass robots are **one compound rigid body** in rapier: the load's own mass
//! properties sit on its collider, and the robots' point masses `m_i` at `r_i` are added to
//! the same body as [`AdditionalMassProperties`]. Its total mass is `m_o + sum m_i` and its
//! inertia about the load CG `I_o + sum m_i |r_i|^2` (eq. 26): exact by construction, with no
//! joint to drift or to solve. Each robot's force `u_i` is applied at its attachment point
//! (force plus torque about the body's centre of mass). The robots stay entities of their
//! own, each with its sensors and controller. `examples/attachment_study.rs` measures this
//! against a compound body with one collider per robot, impulse fixed joints and multibody
//! fixed joints (all within a millimetre of the exact motion on grid teams; joints 5 to 90
//! times dearer); `tests/physics.rs` checks the app against the exact equations.
//!
//! Differential-drive robots are bodies of their own, each held by its arm's joint (see
//! [`crate::sim::robot::diff_drive`]); then the load body carries the load alone.
//!
//! # Frames and precision
//! rapier's state is `f32`. Two choices keep it exact enough to match the `f64` reference
//! to well under a millimetre over 120 s:
//! - the body's origin is the **composite** centre of mass `c` (load plus robots) at the
//!   start, so rapier's local centre of mass is zero and its integration adds `v dt` to a
//!   small number; the load's own CG sits at `-c` in the body frame ([`LoadFrame`]). An
//!   `AddMass` event moves the centre of mass off the origin (by 0.07 m in
//!   `payload_change.ron`): rapier then integrates about it, and the f32 rounding of that arm
//!   each step adds up to 1.1e-5 m against the reference over that scene's 20 s, 1.2e-4 m run on
//!   to 120 s (2.4e-6 m over 120 s
//!   without the event; `tests/timeline.rs`);
//! - a **floating origin**: after every step all bodies are translated back so that the
//!   load body sits at the origin, and the shift is accumulated in `f64` ([`WorldOrigin`]).
//!   Without it, adding `0.1 m/s * 1 ms` to an f32 coordinate near 10 m rounds by up to a
//!   fifth of its step, every step, in the same direction: about 11 mm after 120 s.

pub mod energy;
mod failure;
pub mod friction;
pub mod load;
pub mod shape;

pub use failure::{SimFailure, WorldBounds};
pub use load::{LoadDrag, LoadSpec, PoseSpec};
pub use shape::{Polygon, ShapeProperties, ShapeSpec};

use crate::sim::experiment::{Experiment, ExperimentLoad, InExperiment};
use crate::sim::schedule::{SimClock, SimStep, SimSystems};
use bevy::math::DVec2;
use bevy::prelude::*;
use bevy_rapier2d::plugin::context::{
    RapierContextColliders, RapierContextEntityLink, RapierContextJoints, RapierContextSimulation, RapierRigidBodySet,
};
use bevy_rapier2d::prelude::*;

/// Marks the payload entity.
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct Load;

/// The load's own mass properties (body frame), on a load body that has no collider to carry
/// them: a load nothing can touch (no arena, no robot body) has none, so that its experiment
/// can share one rapier pipeline with others (bodies without colliders meet nothing in the
/// broad phase). rapier is given `own + carried` as the body's additional mass, the sum it
/// makes of a collider's mass and the additional one (parry's sum, in its order): the body's
/// mass is the same bit for bit.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct LoadOwnMass(pub MassProperties);

/// Where the load's own frame and the body's centre of mass sit in the rapier body's frame.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoadFrame {
    /// The load's CG in the body frame (whose origin is the initial composite CG), m.
    pub cg_in_body: DVec2,
    /// The body's centre of mass in the body frame, m: zero until an `AddMass` event moves it.
    /// rapier's velocity and forces are those of, and about, this point.
    pub com_in_body: DVec2,
    /// The load's own mass `m_o`, kg.
    pub load_mass: f64,
}

/// The load's state in the world frame, `f64`, written after every physics step.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct LoadState {
    /// Position of the load's own CG, m.
    pub position: DVec2,
    /// Orientation, unwrapped (continuous across turns), rad.
    pub theta: f64,
    /// Velocity of the load's own CG, m/s.
    pub velocity: DVec2,
    /// Angular velocity, rad/s.
    pub omega: f64,
    /// Position of the body origin (the initial composite CG), m.
    pub body_position: DVec2,
    /// Velocity of the body origin, m/s.
    pub body_velocity: DVec2,
}

impl LoadState {
    /// A point given in the body frame, in the world, m.
    pub fn body_point_to_world(&self, p_body: DVec2) -> DVec2 {
        self.body_position + DVec2::from_angle(self.theta).rotate(p_body)
    }

    /// Velocity of a point given in the body frame, m/s: `v_c + w x R p`.
    pub fn body_point_velocity(&self, p_body: DVec2) -> DVec2 {
        let r = DVec2::from_angle(self.theta).rotate(p_body);
        self.body_velocity + self.omega * r.perp()
    }
}

/// The force and torque on the load's body this step, accumulated in `f64` during
/// [`SimSystems::Actuate`]: [`start_load_wrench`] puts the outside disturbance in, each robot
/// kind adds what acts on the body, and [`apply_load_wrench`] hands the sum to rapier.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct LoadWrench {
    /// Force, world frame, N.
    pub force: DVec2,
    /// Torque about the body's origin (the initial composite CG), N m; [`apply_load_wrench`]
    /// moves it to the centre of mass.
    pub torque: f64,
}

impl LoadWrench {
    /// Adds a world-frame force (N) applied at a point given relative to the body's origin in
    /// the world frame (m).
    pub fn add_at(&mut self, force: DVec2, arm: DVec2) {
        self.force += force;
        self.torque += arm.perp_dot(force);
    }
}

/// A force from outside the team on the load (a push by hand in the window), world frame.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct ExternalDisturbance {
    /// Force, world frame, N.
    pub force: DVec2,
    /// Point of application in the body frame, m.
    pub at_body: DVec2,
}

/// The world position of the physics world's origin, m: true position = origin + rapier's.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct WorldOrigin {
    /// m
    pub offset: DVec2,
}

/// Gauss–Seidel iterations the arm joints need: impulse joints that hold robots heavier
/// together than the load they hold converge slowly, and a team of Pheenos on the paper's
/// 1 kg load explodes (hundreds of m/s within 0.01 s) from a robots-to-load mass ratio of
/// about 3 with rapier's default single iteration (more solver iterations, substeps or
/// warm-started joints do not help; these do). What counts is the larger of two ratios: the
/// robots' mass to the load's, and their moment about the load's CG (`sum m_i |r_i|^2`) to the
/// load's inertia (55 Pheenos on a 10 kg load of the paper's 0.33 kg m² explode too: a mass
/// ratio of 0.55 but a moment ratio of 10). Measured with the paper's Pheenos: a ratio up to 2
/// holds with 1; 4 needs 4; 6 needs 8 to 16; 8 needs 16; so 1 up to a ratio of 2, then
/// `2 x ratio`, at most 64. Then 160 Pheenos on 1 kg (a moment ratio of 39) hold, the arms
/// closed to 2e-7 m; 240 (59, at the cap) do not: the energy budget stops the run.
/// `tests/robustness.rs` checks both, and the grid of team sizes, load masses and steps that
/// exploded.
pub fn joint_pgs_iterations(ratio: f64) -> usize {
    if ratio <= 2.0 { 1 } else { (2.0 * ratio).ceil().min(64.0) as usize }
}

/// Creates the rapier bodies, colliders and joints of the entities spawned: bevy_rapier's
/// synchronisation set (transform propagation, then bodies, colliders, joints), run once by
/// the app builder after the scene is spawned. Nothing spawns or removes a body of a running
/// experiment after that, so [`SimStep`] does not carry these systems (an experiment put into
/// a batch later is built by [`BuildNewBodies`]).
#[derive(bevy::ecs::schedule::ScheduleLabel, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BuildBodies;

/// Creates the rapier bodies, colliders and joints of an experiment put into a world whose
/// others already step (a batch, `run::batch`): transform propagation and bevy_rapier's
/// creation systems only. Without [`BuildBodies`]' systems that hand rapier the changes made
/// to existing bodies since its last run (poses, velocities, masses), which would reset the
/// running experiments' bodies from their components (a lossy round trip of their rotation,
/// and a load's carried mass without its own, see [`LoadOwnMass`]).
#[derive(bevy::ecs::schedule::ScheduleLabel, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BuildNewBodies;

/// Takes the bodies, colliders and joints of despawned entities out of their rapier contexts
/// (bevy_rapier's own removal, with its maps from entities to handles): run after an
/// experiment of a batch is despawned, so that the world's shared context keeps no trace of
/// it.
#[derive(bevy::ecs::schedule::ScheduleLabel, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RemoveBodies;

/// rapier in [`SimStep`], with no gravity (the plane is horizontal; the load is held above
/// the ground, so nothing rubs on it) and a fixed step.
pub struct PhysicsPlugin {
    /// Step length, s.
    pub dt: f64,
    /// rapier's solver iterations per step: 1 for a lone compound body, more with joints.
    pub solver_iterations: usize,
    /// rapier's Gauss-Seidel iterations within each solver iteration: more when the robots
    /// held by joints outweigh the load (see [`joint_pgs_iterations`]).
    pub pgs_iterations: usize,
    /// See [`WorldBounds`], m.
    pub world_radius: f64,
    /// Whether the load rubs on the floor ([`friction`]: its system is scheduled).
    pub ground_friction: bool,
}

impl Plugin for PhysicsPlugin {
    fn build(&self, app: &mut App) {
        let radius = self.world_radius;
        let integration_parameters = bevy_rapier2d::rapier::dynamics::IntegrationParameters {
            dt: self.dt as f32,
            // A lone compound body has no contact and no joint: solver iterations would only
            // split each step's force increment into sub-steps, and in f32 a quarter of a
            // small increment can fall below half an ulp of the velocity and be lost (a
            // steady speed error of ~1e-7 m/s was measured with the default 4). Teams held
            // by joints need the iterations.
            num_solver_iterations: self.solver_iterations,
            num_internal_pgs_iterations: self.pgs_iterations,
            ..Default::default()
        };
        let mut rapier_configuration = RapierConfiguration::new(1.0);
        rapier_configuration.gravity = Vec2::ZERO;
        let shared = app.world_mut().spawn(rapier_context(integration_parameters, rapier_configuration)).id();
        // Without bevy_rapier's default system set: of its ~20 systems a step, a scene whose
        // colliders, joints and body types never change needs three (forces and velocities in,
        // the step, poses and velocities out). The rest (transform propagation, creation of
        // bodies, colliders and joints) runs once, in [`BuildBodies`], before the first step.
        app.add_plugins(
            RapierPhysicsPlugin::<NoUserData>::default()
                .in_schedule(SimStep)
                .with_default_system_setup(false)
                // Each experiment gets its own context, on its entity (below): no default one.
                .with_custom_initialization(RapierContextInitialization::NoAutomaticRapierContext),
        )
        .init_schedule(BuildBodies)
        .add_systems(BuildBodies, RapierPhysicsPlugin::<NoUserData>::get_systems(PhysicsSet::SyncBackend))
        .init_schedule(RemoveBodies)
        .add_systems(RemoveBodies, bevy_rapier2d::plugin::systems::sync_removals)
        .init_schedule(BuildNewBodies)
        .add_systems(
            BuildNewBodies,
            (
                bevy::transform::systems::sync_simple_transforms,
                bevy::transform::systems::propagate_parent_transforms,
                bevy_rapier2d::plugin::systems::on_add_entity_with_parent,
                bevy_rapier2d::plugin::systems::init_rigid_bodies,
                bevy_rapier2d::plugin::systems::init_colliders,
                bevy_rapier2d::plugin::systems::init_joints,
            )
                .chain(),
        )
        .register_required_components::<Experiment, WorldOrigin>()
        .register_required_components::<Experiment, SimFailure>()
        .register_required_components::<Experiment, energy::EnergyBudget>()
        // (A value of this plugin's: given to each experiment as it is spawned. Required
        // placeholders replaced in place would spare the experiment two table moves, about
        // 280 instructions a step, but shift the order in which rapier's bodies are made:
        // pheeno_50's energy figure moved in its last digit.)
        // And where its bodies go: see [`PhysicsContexts`].
        .add_observer(move |add: On<Add, Experiment>, mut commands: Commands| {
            let contexts = PhysicsContexts { shared, integration_parameters, rapier_configuration };
            commands.entity(add.entity).insert((WorldBounds { radius }, contexts));
        })
        .configure_sets(
            SimStep,
            (
                ActuateSystems::StartWrench,
                ActuateSystems::Robots,
                ActuateSystems::Outside,
                ActuateSystems::Friction,
                ActuateSystems::ApplyWrench,
            )
                .chain()
                .in_set(SimSystems::Actuate),
        )
        .add_systems(SimStep, start_load_wrench.in_set(ActuateSystems::StartWrench))
        .add_systems(SimStep, apply_load_wrench.in_set(ActuateSystems::ApplyWrench))
        .configure_sets(
            SimStep,
            (
                PhysicsSystems::Probe,
                PhysicsSystems::Step,
                PhysicsSystems::Contacts,
                PhysicsSystems::WriteBack,
                PhysicsSystems::Check,
            )
                .chain()
                .in_set(SimSystems::Physics),
        )
        .add_systems(SimStep, energy::probe_bodies.in_set(PhysicsSystems::Probe))
        .add_systems(SimStep, step_bodies.in_set(PhysicsSystems::Step))
        .add_systems(SimStep, write_back_bodies.in_set(PhysicsSystems::WriteBack))
        .add_systems(SimStep, energy::check_energy.in_set(PhysicsSystems::Check));
        if self.ground_friction {
            app.add_systems(SimStep, apply_ground_friction.in_set(ActuateSystems::Friction));
        }
    }
}

/// The rapier world of bodies that touch nothing: every experiment whose bodies have no
/// collider (a point-mass team with no arena and no robot bodies) steps in it, beside the
/// others of the world, in one pipeline (bodies without colliders meet nothing in the broad
/// phase: it pairs none of them). An experiment with colliders has a rapier world of its own
/// on its entity (collision groups could not keep apart more than a few dozen experiments).
/// Either way an experiment's bodies move bit for bit as they do alone (`tests/batch.rs`).
#[derive(Component, Debug, Clone, Copy)]
pub struct PhysicsContexts {
    /// The entity of the world's shared rapier context.
    pub shared: Entity,
    /// The step's integration parameters, for a context of the experiment's own.
    pub integration_parameters: bevy_rapier2d::rapier::dynamics::IntegrationParameters,
    /// rapier's configuration (no gravity), for a context of its own.
    pub rapier_configuration: RapierConfiguration,
}

impl PhysicsContexts {
    /// The context an experiment's bodies go to: the shared one when none of them has a
    /// collider (`touchable` false), else one of its own, given to `experiment` here.
    pub fn for_experiment(&self, commands: &mut Commands, experiment: Entity, touchable: bool) -> Entity {
        if !touchable {
            return self.shared;
        }
        commands.entity(experiment).insert(rapier_context(self.integration_parameters, self.rapier_configuration));
        experiment
    }
}

/// A rapier context's components: its simulation (the rest it requires), with these
/// parameters and configuration.
fn rapier_context(
    integration_parameters: bevy_rapier2d::rapier::dynamics::IntegrationParameters,
    rapier_configuration: RapierConfiguration,
) -> (RapierContextSimulation, RapierConfiguration) {
    let mut simulation = RapierContextSimulation::default();
    simulation.integration_parameters = integration_parameters;
    (simulation, rapier_configuration)
}

/// The stages of [`SimSystems::Actuate`], in order: the load's wrench starts (the outside
/// disturbance, the drag), the robots add theirs (point masses' forces, differential-drive
/// robots' tyres), the timeline's pushes add theirs, the wrench goes to rapier. The sum's order
/// is fixed, so a run is the same bit for bit whatever the scheduler prefers.
#[derive(bevy::ecs::schedule::SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ActuateSystems {
    /// [`start_load_wrench`].
    StartWrench,
    /// The robots' actuators.
    Robots,
    /// Forces from outside the team (pushes).
    Outside,
    /// The load's friction on the floor ([`friction`]), against all of the above.
    Friction,
    /// [`apply_load_wrench`].
    ApplyWrench,
}

/// The stages of [`SimSystems::Physics`], in order: the energy budget's look before the step,
/// rapier's step, the contacts read from it (the arena's), the bodies written back (and the
/// floating origin moved), the energy budget's check. Other domains put their systems in these
/// sets or order against them, never against a function of this module.
#[derive(bevy::ecs::schedule::SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PhysicsSystems {
    /// Each body's velocity and applied wrench before the step.
    Probe,
    /// rapier's step.
    Step,
    /// The contacts of the step, read before the origin moves.
    Contacts,
    /// Bodies' poses and velocities back into their components.
    WriteBack,
    /// The energy budget's check, the failures of the step.
    Check,
}

/// Marks a fixed body placed in the world (an arena's wall or obstacle), at its world
/// position, m: with such bodies the floating origin stays put (see [`write_back_bodies`]).
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct WorldAnchor(pub DVec2);

type LoadWrenchStart<'a> =
    (&'a LoadState, &'a LoadFrame, &'a ExternalDisturbance, Option<&'a LoadDrag>, &'a mut LoadWrench);

/// Starts the step's load wrench with the outside disturbance (a push), for every kind of
/// team, and the load's viscous drag (if it has one) from its state now.
pub fn start_load_wrench(mut loads: Query<LoadWrenchStart, With<Load>>) {
    for (state, frame, disturbance, drag, mut wrench) in &mut loads {
        *wrench = LoadWrench::default();
        let rotation = DVec2::from_angle(state.theta);
        wrench.add_at(disturbance.force, rotation.rotate(disturbance.at_body));
        if let Some(drag) = drag {
            wrench.add_at(-drag.linear * state.velocity, rotation.rotate(frame.cg_in_body));
            wrench.torque -= drag.angular * state.omega;
        }
    }
}

/// A load as [`apply_ground_friction`] reads and writes it.
type FrictionLoad<'a> = (
    &'a LoadState,
    &'a LoadFrame,
    &'a energy::BodyMass,
    &'a mut friction::GroundFriction,
    &'a InExperiment,
    &'a mut LoadWrench,
);

/// Adds the load's friction on the floor ([`friction::ground_friction`]) to the step's wrench,
/// against every force already in it.
pub fn apply_ground_friction(mut loads: Query<FrictionLoad, With<Load>>, clocks: Query<&SimClock>) {
    for (state, frame, mass, mut limits, of, mut wrench) in &mut loads {
        let Ok(clock) = clocks.get(of.0) else { continue };
        let rotation = DVec2::from_angle(state.theta);
        let com = rotation.rotate(frame.com_in_body);
        let torque = wrench.torque - com.perp_dot(wrench.force);
        let motion = friction::Motion {
            position: state.position,
            velocity: state.velocity,
            theta: state.theta,
            omega: state.omega,
            arm: rotation.rotate(frame.cg_in_body) - com,
        };
        let (f, t) =
            friction::ground_friction(motion, wrench.force, torque, mass.mass, mass.inertia, clock.dt, &mut limits);
        wrench.add_at(f, rotation.rotate(frame.cg_in_body));
        wrench.torque += t;
    }
}

/// Hands the step's load wrench to rapier, its torque about the body's centre of mass.
pub fn apply_load_wrench(mut loads: Query<(&LoadState, &LoadFrame, &LoadWrench, &mut ExternalForce), With<Load>>) {
    for (state, frame, wrench, mut external) in &mut loads {
        let com = DVec2::from_angle(state.theta).rotate(frame.com_in_body);
        let torque = wrench.torque - com.perp_dot(wrench.force);
        *external = ExternalForce { force: wrench.force.as_vec2(), torque: torque as f32 };
    }
}

/// The bodies of the rapier world, as bevy_rapier keeps them on its context entity.
type RapierWorld<'a> = (
    &'a mut RapierContextSimulation,
    &'a mut RapierContextColliders,
    &'a mut RapierContextJoints,
    &'a mut RapierRigidBodySet,
);

/// Hands rapier what the step changed on the bodies, and steps it by `dt`.
///
/// The changes: the forces (every step), and the velocities and added masses an event set
/// (a payload change), as bevy_rapier's `apply_rigid_body_user_changes` applies them (in its
/// order, with the same calls) without its fourteen queries for what this simulation never
/// changes (body types, poses, locked axes, damping, sleeping, ...). Velocities equal to the
/// body's own (the ones [`write_back_bodies`] wrote) are not set again.
///
/// The step: rapier's pipeline with the context's integration parameters (`dt` fixed at
/// start-up, one substep) and no gravity, as bevy_rapier's `step_simulation` calls it in
/// `TimestepMode::Fixed`, without collision events (nothing reads them: contacts are read
/// from the narrow phase by the arena, in [`PhysicsSystems::Contacts`]) or physics hooks.
pub fn step_bodies(
    mut worlds: Query<RapierWorld>,
    velocities: Query<(&RapierContextEntityLink, &RapierRigidBodyHandle, &Velocity), Changed<Velocity>>,
    masses: Query<
        (&RapierContextEntityLink, &RapierRigidBodyHandle, &AdditionalMassProperties, Option<&LoadOwnMass>),
        Changed<AdditionalMassProperties>,
    >,
    forces: Query<(&RapierContextEntityLink, &RapierRigidBodyHandle, &ExternalForce), Changed<ExternalForce>>,
) {
    for (link, handle, v) in &velocities {
        if let Ok((.., mut set)) = worlds.get_mut(link.0)
            && let Some(rb) = set.bodies.get_mut(handle.0)
            && (rb.linvel() != v.linear || rb.angvel() != v.angular)
        {
            rb.set_linvel(v.linear, true);
            rb.set_angvel(v.angular, true);
        }
    }
    for (link, handle, m, own) in &masses {
        if let Ok((.., mut set)) = worlds.get_mut(link.0)
            && let Some(rb) = set.bodies.get_mut(handle.0)
        {
            match (m, own) {
                (AdditionalMassProperties::MassProperties(m), None) => {
                    rb.set_additional_mass_properties(m.into_rapier(), true)
                }
                (AdditionalMassProperties::MassProperties(m), Some(own)) => {
                    rb.set_additional_mass_properties(own.0.into_rapier() + m.into_rapier(), true)
                }
                (AdditionalMassProperties::Mass(m), _) => rb.set_additional_mass(*m, true),
            }
        }
    }
    for (link, handle, f) in &forces {
        if let Ok((.., mut set)) = worlds.get_mut(link.0)
            && let Some(rb) = set.bodies.get_mut(handle.0)
        {
            rb.reset_forces(true);
            rb.reset_torques(true);
            rb.add_force(f.force, true);
            rb.add_torque(f.torque, true);
        }
    }
    for (mut simulation, mut colliders, mut joints, mut set) in &mut worlds {
        let simulation = &mut *simulation;
        let joints = &mut *joints;
        simulation.pipeline.step(
            Vec2::ZERO,
            &simulation.integration_parameters,
            &mut simulation.islands,
            &mut simulation.broad_phase,
            &mut simulation.narrow_phase,
            &mut set.bodies,
            &mut colliders.colliders,
            &mut joints.impulse_joints,
            &mut joints.multibody_joints,
            &mut simulation.ccd_solver,
            &(),
            &(),
        );
    }
}

/// An experiment's state that [`write_back_bodies`] reads and writes.
type WriteBackExperiment<'a> = (
    &'a ExperimentLoad,
    &'a crate::sim::experiment::BodyMembers,
    Has<Anchored>,
    &'a mut WorldOrigin,
    &'a SimClock,
    &'a WorldBounds,
    &'a mut SimFailure,
);

/// A body, as [`write_back_bodies`] reads and writes it.
type WriteBackBody<'a> = (&'a RapierContextEntityLink, &'a RapierRigidBodyHandle, &'a mut Transform, &'a mut Velocity);

/// After rapier's step: the floating origin, the bodies' poses and velocities back into their
/// `Transform` and `Velocity` (as bevy_rapier's writeback computes them, for bodies without a
/// parent, which all of a scene's are), each load's state, and the health check.
///
/// Floating origin: every body of an experiment is translated so that its load body is back at
/// the origin, and the shift is added to its [`WorldOrigin`] (in `f64`). With an arena the
/// world's fixed bodies stay put (moving them each step leaves rapier's broad phase behind:
/// contacts were found centimetres late), so such an experiment ([`Anchored`]) has no floating
/// origin.
pub fn write_back_bodies(
    mut experiments: Query<WriteBackExperiment>,
    mut sets: Query<&mut RapierRigidBodySet>,
    mut bodies: Query<WriteBackBody, With<RigidBody>>,
    mut loads: Query<(&LoadFrame, &mut LoadState), With<Load>>,
) {
    for (load, members, anchored, mut origin, ..) in &mut experiments {
        if anchored {
            continue;
        }
        let Ok((link, load_handle, ..)) = bodies.get(load.0) else { continue };
        let Ok(mut set) = sets.get_mut(link.0) else { continue };
        let Some(shift) = set.bodies.get(load_handle.0).map(|b| b.translation()) else { continue };
        if shift != Vec2::ZERO {
            for &e in &members.0 {
                if let Ok((_, handle, ..)) = bodies.get(e)
                    && let Some(body) = set.bodies.get_mut(handle.0)
                {
                    let t = body.translation();
                    body.set_translation(t - shift, false);
                }
            }
            origin.offset += shift.as_dvec2();
        }
    }
    for (link, handle, mut transform, mut velocity) in &mut bodies {
        let Ok(set) = sets.get(link.0) else { continue };
        let Some(rb) = set.bodies.get(handle.0) else { continue };
        let translation = rb.translation().extend(transform.translation.z);
        let rotation = Quat::from_rotation_z(rb.rotation().angle());
        if transform.translation != translation || transform.rotation != rotation {
            transform.translation = translation;
            transform.rotation = rotation;
        }
        let v = Velocity { linear: rb.linvel(), angular: rb.angvel() };
        if *velocity != v {
            *velocity = v;
        }
    }
    for (load, _, _, origin, clock, bounds, mut failure) in &mut experiments {
        let Ok((frame, mut state)) = loads.get_mut(load.0) else { continue };
        let Ok((_, _, transform, velocity)) = bodies.get(load.0) else { continue };
        *state = load_state_from(&state, transform, velocity, frame, origin.offset);
        if failure.first.is_none()
            && let Some(reason) = unhealthy(&state, bounds.radius, clock.dt)
        {
            failure.first = Some((clock.step + 1, "load".into(), reason));
        }
    }
}

/// Marks an experiment with fixed bodies placed in its world (an arena's walls or obstacles,
/// each a [`WorldAnchor`]): its floating origin stays put (see [`write_back_bodies`]).
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct Anchored;

/// The load's state from its body's pose and velocity (rapier's, as written back), in `f64`
/// and world coordinates; `previous` unwraps the angle.
pub fn load_state_from(
    previous: &LoadState,
    transform: &Transform,
    velocity: &Velocity,
    frame: &LoadFrame,
    origin: DVec2,
) -> LoadState {
    let wrapped = yaw_of(transform);
    // Unwrap: the new angle is the one nearest the previous.
    let theta = previous.theta + wrap_angle(wrapped - previous.theta);
    let body_position = origin + transform.translation.truncate().as_dvec2();
    let omega = velocity.angular as f64;
    let rotation = DVec2::from_angle(theta);
    // rapier's velocity is that of the centre of mass: the origin's follows from it.
    let body_velocity = velocity.linear.as_dvec2() - omega * rotation.rotate(frame.com_in_body).perp();
    let r = rotation.rotate(frame.cg_in_body);
    LoadState {
        position: body_position + r,
        theta,
        velocity: body_velocity + omega * r.perp(),
        omega,
        body_position,
        body_velocity,
    }
}

/// The most a load may turn in one step, rad: beyond it the step cannot resolve its rotation
/// (rapier integrates the rotation in f32 as one increment of `omega dt`), and what follows,
/// the energy budget's accounting too, is rounding (a property test found a 1e-12 kg m^2 load
/// under 4 N m spun to 4e10 rad/s in two steps of 9 ms).
pub const MAX_TURN_PER_STEP_RAD: f64 = 1.0;

/// Why a load state stops the run, if it does: non-finite, beyond the world's radius (m), or
/// turning more than [`MAX_TURN_PER_STEP_RAD`] in a step of `dt` (s).
pub fn unhealthy(s: &LoadState, radius: f64, dt: f64) -> Option<String> {
    let finite = s.position.is_finite() && s.theta.is_finite() && s.velocity.is_finite() && s.omega.is_finite();
    if !finite {
        Some(format!("non-finite state {s:?}"))
    } else if s.position.length() > radius {
        Some(format!("left the world: {:.3} m from the origin (sim.world_radius = {} m)", s.position.length(), radius))
    } else if (s.omega * dt).abs() > MAX_TURN_PER_STEP_RAD {
        Some(format!(
            "turns {:.3e} rad in one step (omega {:.3e} rad/s, sim.dt {dt} s; at most {MAX_TURN_PER_STEP_RAD} rad): the step is too long for the load's rotation",
            (s.omega * dt).abs(),
            s.omega
        ))
    } else {
        None
    }
}

/// The yaw of a planar body's transform, `(-pi, pi]`, rad.
pub fn yaw_of(transform: &Transform) -> f64 {
    let q = transform.rotation;
    2.0 * (q.z as f64).atan2(q.w as f64)
}

/// Wraps an angle to `(-pi, pi]`, rad.
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w == -PI { PI } else { w }
}
