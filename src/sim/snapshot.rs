//! One experiment's state as data, and back: everything its future depends on, so that an
//! experiment rebuilt from its scene and given this state steps on exactly, bit for bit, as
//! the one it was taken from would have (checkpoints of the command line, `snapshot` and
//! `restore` in Python).
//!
//! What is kept:
//! - **rapier's state** of the experiment's rapier world, with rapier's own serialization:
//!   bodies, colliders, impulse and multibody joints, the island manager, the broad phase's
//!   tree, the narrow phase's contact graph with its manifolds (the solver's warm start is in
//!   them) and the CCD solver. rapier's pipeline keeps nothing from one step to the next
//!   that is not in these (its buffers are filled anew each step).
//! - **every component that a step can change**, of the experiment and of its load, robots,
//!   supervisor and radio ([`SAVED`], one list): the clock, the command in force, the
//!   timeline's position, the supervisor's history, the radio's messages in flight and
//!   stream, every sensor's stream and reading, every law's state, the grasps, the energy
//!   budget, the floating origin, the poses and velocities bevy_rapier mirrors, the forces.
//! - the recorder's running metrics ([`crate::sim::telemetry::Recorder`]'s, not its files: the
//!   caller keeps the files' lengths).
//!
//! What is not kept is what the scene rebuilds the same way every time (geometry, gains set
//! at the start, the entity lists): [`restore`] is applied to an experiment just built from
//! the same scene. Entities are matched by role (`experiment`, `load`, `robots[i]`,
//! `supervisor`, `radio`), never by their ids, so a state can be given to another experiment
//! of the same scene (a batch's environment).
//!
//! A state is CBOR (`ciborium`), versioned by [`FORMAT`]; the checkpoint files around it are
//! `crate::run::checkpoint`'s.

use crate::sim::experiment::{ExperimentLoad, InExperiment, TeamMembers};
use bevy::prelude::*;
use bevy_rapier2d::prelude::*;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// The version of the state's layout: a state of another version is refused.
pub const FORMAT: u32 = 1;

/// One experiment's state (see the module docs).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct ExperimentState {
    /// [`FORMAT`] when it was taken.
    pub format: u32,
    /// The step the experiment had completed.
    pub step: u64,
    /// The roles of the saved entities, in the order the components' rows name them.
    pub roles: Vec<String>,
    /// Per saved component type (by name, in [`SAVED`]'s order): the rows of the entities
    /// that had it, `(role's index, CBOR of the value)`.
    pub components: Vec<(String, Vec<(u32, Vec<u8>)>)>,
    /// The experiment's rapier world (CBOR of [`RapierState`]).
    pub rapier: Vec<u8>,
    /// The recorder's running metrics (CBOR).
    pub recorder: Vec<u8>,
}

/// The parts of a rapier world that carry state from one step to the next.
#[derive(Serialize, Deserialize)]
struct RapierState {
    islands: bevy_rapier2d::rapier::dynamics::IslandManager,
    broad_phase: bevy_rapier2d::rapier::geometry::DefaultBroadPhase,
    narrow_phase: bevy_rapier2d::rapier::geometry::NarrowPhase,
    ccd_solver: bevy_rapier2d::rapier::dynamics::CCDSolver,
    bodies: bevy_rapier2d::rapier::dynamics::RigidBodySet,
    colliders: bevy_rapier2d::rapier::geometry::ColliderSet,
    impulse_joints: bevy_rapier2d::rapier::dynamics::ImpulseJointSet,
    multibody_joints: bevy_rapier2d::rapier::dynamics::MultibodyJointSet,
}

/// Why a state could not be taken or given back.
#[derive(Debug, Clone, PartialEq)]
pub struct StateError(pub String);

impl std::fmt::Display for StateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for StateError {}

/// CBOR of a value.
pub fn to_cbor<T: Serialize>(value: &T) -> Vec<u8> {
    let mut bytes = Vec::new();
    ciborium::into_writer(value, &mut bytes).expect("a state serializes to memory");
    bytes
}

/// A value from CBOR; `what` names it in the error.
pub fn from_cbor<T: DeserializeOwned>(bytes: &[u8], what: &str) -> Result<T, StateError> {
    ciborium::from_reader(bytes).map_err(|e| StateError(format!("{what} is corrupt ({e})")))
}

/// A component kept in a state: how to read it off an entity and put it back.
struct Saved {
    name: &'static str,
    save: fn(&World, Entity) -> Option<Vec<u8>>,
    load: fn(&mut World, Entity, Option<&[u8]>) -> Result<(), StateError>,
}

fn save_as<T: Component + Serialize>(world: &World, e: Entity) -> Option<Vec<u8>> {
    world.get::<T>(e).map(to_cbor)
}

/// Puts a saved `T` back on `e` (written only where it differs, so that change detection
/// sees what a step would), or takes it off when the state has none.
fn load_as<T: Component<Mutability = bevy::ecs::component::Mutable> + DeserializeOwned + PartialEq>(
    world: &mut World,
    e: Entity,
    bytes: Option<&[u8]>,
) -> Result<(), StateError> {
    match bytes {
        Some(bytes) => {
            let value: T = from_cbor(bytes, std::any::type_name::<T>())?;
            match world.get_mut::<T>(e) {
                Some(mut now) => {
                    if *now != value {
                        *now = value;
                    }
                }
                None => {
                    world.entity_mut(e).insert(value);
                }
            }
        }
        None => {
            if world.get::<T>(e).is_some() {
                world.entity_mut(e).remove::<T>();
            }
        }
    }
    Ok(())
}

/// bevy_rapier's force component (no serde of its own), as saved.
#[derive(Serialize, Deserialize, PartialEq)]
struct SavedForce(Vec2, f32);

fn save_force(world: &World, e: Entity) -> Option<Vec<u8>> {
    world.get::<ExternalForce>(e).map(|f| to_cbor(&SavedForce(f.force, f.torque)))
}

fn load_force(world: &mut World, e: Entity, bytes: Option<&[u8]>) -> Result<(), StateError> {
    let Some(bytes) = bytes else { return Ok(()) };
    let SavedForce(force, torque) = from_cbor(bytes, "ExternalForce")?;
    if let Some(mut now) = world.get_mut::<ExternalForce>(e) {
        let value = ExternalForce { force, torque };
        if *now != value {
            *now = value;
        }
    }
    Ok(())
}

/// bevy_rapier's added mass (no serde of its own), as saved.
#[derive(Serialize, Deserialize)]
enum SavedMass {
    Mass(f32),
    Properties { com: Vec2, mass: f32, inertia: f32 },
}

fn save_mass(world: &World, e: Entity) -> Option<Vec<u8>> {
    world.get::<AdditionalMassProperties>(e).map(|m| {
        to_cbor(&match *m {
            AdditionalMassProperties::Mass(m) => SavedMass::Mass(m),
            AdditionalMassProperties::MassProperties(p) => {
                SavedMass::Properties { com: p.local_center_of_mass, mass: p.mass, inertia: p.principal_inertia }
            }
        })
    })
}

fn load_mass(world: &mut World, e: Entity, bytes: Option<&[u8]>) -> Result<(), StateError> {
    let Some(bytes) = bytes else { return Ok(()) };
    let value = match from_cbor(bytes, "AdditionalMassProperties")? {
        SavedMass::Mass(m) => AdditionalMassProperties::Mass(m),
        SavedMass::Properties { com, mass, inertia } => AdditionalMassProperties::MassProperties(MassProperties {
            local_center_of_mass: com,
            mass,
            principal_inertia: inertia,
        }),
    };
    if let Some(mut now) = world.get_mut::<AdditionalMassProperties>(e)
        && *now != value
    {
        *now = value;
    }
    Ok(())
}

macro_rules! saved {
    ($($t:ty),* $(,)?) => {
        &[$(Saved { name: stringify!($t), save: save_as::<$t>, load: load_as::<$t> }),*]
    };
}

/// Every component a step can change, and those an event can (gains, limits, attachment
/// points): the one list of what a state keeps of the ECS.
const SAVED: &[Saved] = {
    use crate::sim::arena::ContactMetrics;
    use crate::sim::control::command::{Addressees, BroadcastCommand, LawState, TransportTarget};
    use crate::sim::control::heading_speed::MotorServo;
    use crate::sim::control::intent_follower::{IntentEstimate, IntentGains};
    use crate::sim::control::law::LawStream;
    use crate::sim::control::leader_follower::FollowerGains;
    use crate::sim::control::occlusion_push::{OcclusionState, PushTime};
    use crate::sim::control::pi::PiIntegral;
    use crate::sim::control::sliding_mode::SlidingVariables;
    use crate::sim::events::{CarriedMass, Timeline};
    use crate::sim::goal::GoalProgress;
    use crate::sim::grasp::{Grasp, GraspLog, GraspSpring, GripForce, GripForceSensor, LoadBefore};
    use crate::sim::physics::energy::{BodyMass, EnergyBudget, EnergyProbe};
    use crate::sim::physics::friction::GroundFriction;
    use crate::sim::physics::{ExternalDisturbance, LoadFrame, LoadState, LoadWrench, SimFailure, WorldOrigin};
    use crate::sim::radio::{BearingSensor, Inbox, OwnDirection, Radio, RadioTx};
    use crate::sim::robot::diff_drive::{DiffDrive, TyreState, WheelTorques, Wheels};
    use crate::sim::robot::point_mass::{PointMass, TeamForceTerms};
    use crate::sim::robot::{Actuator, Attachment, BoundaryLayers, ForceCommand, ForceLimit, Robot, RobotKinematics};
    use crate::sim::schedule::{Sensed, SimClock};
    use crate::sim::sensors::vision::{Camera, GoalSeen, LoadSeen};
    use crate::sim::sensors::{CompassBias, HeadingSensor, NoisySensors, StateEstimate, VelocitySensor, WheelEncoders};
    use crate::sim::supervisor::Supervisor;
    saved![
        SimClock,
        Sensed,
        SimFailure,
        BroadcastCommand,
        Addressees,
        Timeline,
        CarriedMass,
        ContactMetrics,
        GraspLog,
        EnergyBudget,
        WorldOrigin,
        GoalProgress,
        LoadState,
        LoadFrame,
        LoadWrench,
        ExternalDisturbance,
        GroundFriction,
        BodyMass,
        EnergyProbe,
        Robot,
        Attachment,
        ForceLimit,
        ForceCommand,
        Actuator,
        BoundaryLayers,
        RobotKinematics,
        PointMass,
        TeamForceTerms,
        DiffDrive,
        Wheels,
        WheelTorques,
        TyreState,
        VelocitySensor,
        HeadingSensor,
        CompassBias,
        WheelEncoders,
        StateEstimate,
        NoisySensors,
        Camera,
        LoadSeen,
        GoalSeen,
        TransportTarget,
        LawState,
        LawStream,
        MotorServo,
        SlidingVariables,
        PiIntegral,
        IntentGains,
        IntentEstimate,
        FollowerGains,
        OcclusionState,
        PushTime,
        Grasp,
        GripForce,
        GripForceSensor,
        GraspSpring,
        LoadBefore,
        BearingSensor,
        OwnDirection,
        RadioTx,
        Inbox,
        Radio,
        Supervisor,
        Transform,
        Velocity,
    ]
};

/// The two bevy_rapier components without serde of their own.
const SAVED_RAPIER: &[Saved] = &[
    Saved { name: "ExternalForce", save: save_force, load: load_force },
    Saved { name: "AdditionalMassProperties", save: save_mass, load: load_mass },
];

/// The experiment's entities that hold state, by role: itself, its load, its robots by
/// index, its supervisor and radio (walls and obstacles hold none: their bodies are rapier's).
fn roles(world: &mut World, experiment: Entity) -> Result<Vec<(String, Entity)>, StateError> {
    let of = world.entity(experiment);
    let load = of.get::<ExperimentLoad>().ok_or_else(|| StateError("the experiment has no load".into()))?.0;
    let team = of.get::<TeamMembers>().map(|t| t.0.clone()).unwrap_or_default();
    let mut roles = vec![("experiment".to_string(), experiment), ("load".to_string(), load)];
    for e in team {
        let index = world.get::<crate::sim::robot::Robot>(e).map_or(usize::MAX, |r| r.index);
        roles.push((format!("robots[{index}]"), e));
    }
    let mut supervisor = world.query_filtered::<(Entity, &InExperiment), With<crate::sim::supervisor::Supervisor>>();
    for (e, of) in supervisor.iter(world) {
        if of.0 == experiment {
            roles.push(("supervisor".into(), e));
        }
    }
    let mut radio = world.query_filtered::<(Entity, &InExperiment), With<crate::sim::radio::Radio>>();
    for (e, of) in radio.iter(world) {
        if of.0 == experiment {
            roles.push(("radio".into(), e));
        }
    }
    Ok(roles)
}

/// The rapier world the experiment's bodies are in (its own, or the world's shared one).
fn context_of(world: &World, experiment: Entity) -> Result<Entity, StateError> {
    let load =
        world.get::<ExperimentLoad>(experiment).ok_or_else(|| StateError("the experiment has no load".into()))?.0;
    world
        .get::<RapierContextEntityLink>(load)
        .map(|l| l.0)
        .ok_or_else(|| StateError("the load has no rapier body yet".into()))
}

/// Whether other experiments' bodies share `context` with `experiment`'s.
fn shared_with_others(world: &mut World, experiment: Entity, context: Entity) -> bool {
    let mut loads =
        world.query_filtered::<(&InExperiment, &RapierContextEntityLink), With<crate::sim::physics::Load>>();
    loads.iter(world).any(|(of, link)| of.0 != experiment && link.0 == context)
}

/// The state of `experiment` now (between two steps), with `recorder` the CBOR of its
/// recorder's running metrics.
pub fn take(world: &mut World, experiment: Entity, recorder: Vec<u8>) -> Result<ExperimentState, StateError> {
    let roles = roles(world, experiment)?;
    let context = context_of(world, experiment)?;
    if shared_with_others(world, experiment, context) {
        return Err(StateError(
            "the experiment's bodies share a rapier world with other experiments' (a batch of point-mass teams): its state cannot be taken alone".into(),
        ));
    }
    let mut components = Vec::new();
    for saved in SAVED.iter().chain(SAVED_RAPIER) {
        let rows: Vec<(u32, Vec<u8>)> = roles
            .iter()
            .enumerate()
            .filter_map(|(i, (_, e))| (saved.save)(world, *e).map(|bytes| (i as u32, bytes)))
            .collect();
        components.push((saved.name.to_string(), rows));
    }
    let step = world
        .get::<crate::sim::schedule::SimClock>(experiment)
        .ok_or_else(|| StateError("the experiment has no clock".into()))?
        .step;
    let of = world.entity(context);
    let (Some(simulation), Some(colliders), Some(joints), Some(bodies)) = (
        of.get::<RapierContextSimulation>(),
        of.get::<RapierContextColliders>(),
        of.get::<RapierContextJoints>(),
        of.get::<RapierRigidBodySet>(),
    ) else {
        return Err(StateError("the experiment's rapier world is incomplete".into()));
    };
    // Serialized field by field, borrowed: rapier's sets implement `Serialize` directly.
    #[derive(Serialize)]
    struct RapierRef<'a> {
        islands: &'a bevy_rapier2d::rapier::dynamics::IslandManager,
        broad_phase: &'a bevy_rapier2d::rapier::geometry::DefaultBroadPhase,
        narrow_phase: &'a bevy_rapier2d::rapier::geometry::NarrowPhase,
        ccd_solver: &'a bevy_rapier2d::rapier::dynamics::CCDSolver,
        bodies: &'a bevy_rapier2d::rapier::dynamics::RigidBodySet,
        colliders: &'a bevy_rapier2d::rapier::geometry::ColliderSet,
        impulse_joints: &'a bevy_rapier2d::rapier::dynamics::ImpulseJointSet,
        multibody_joints: &'a bevy_rapier2d::rapier::dynamics::MultibodyJointSet,
    }
    let rapier = to_cbor(&RapierRef {
        islands: &simulation.islands,
        broad_phase: &simulation.broad_phase,
        narrow_phase: &simulation.narrow_phase,
        ccd_solver: &simulation.ccd_solver,
        bodies: &bodies.bodies,
        colliders: &colliders.colliders,
        impulse_joints: &joints.impulse_joints,
        multibody_joints: &joints.multibody_joints,
    });
    Ok(ExperimentState {
        format: FORMAT,
        step,
        roles: roles.into_iter().map(|(r, _)| r).collect(),
        components,
        rapier,
        recorder,
    })
}

/// Gives `state` to `experiment`, just built from the scene the state was taken from (its
/// bodies made, not yet stepped). The recorder's metrics are the caller's
/// ([`ExperimentState::recorder`]).
pub fn restore(world: &mut World, experiment: Entity, state: &ExperimentState) -> Result<(), StateError> {
    if state.format != FORMAT {
        return Err(StateError(format!(
            "the state's format is version {}, this build reads version {FORMAT}",
            state.format
        )));
    }
    let roles = roles(world, experiment)?;
    let names: Vec<&str> = roles.iter().map(|(r, _)| r.as_str()).collect();
    if names != state.roles.iter().map(String::as_str).collect::<Vec<_>>() {
        return Err(StateError(format!(
            "the state's entities ({}) are not the scene's ({})",
            state.roles.join(", "),
            names.join(", ")
        )));
    }
    let context = context_of(world, experiment)?;
    if shared_with_others(world, experiment, context) {
        return Err(StateError(
            "the experiment's bodies share a rapier world with other experiments' (a batch of point-mass teams): a state cannot be given to it alone".into(),
        ));
    }
    // rapier first: its bodies' handles are the scene's, so the entity maps bevy_rapier keeps
    // beside the sets stay right; the user data (the entities) is this world's.
    let saved: RapierState = from_cbor(&state.rapier, "the rapier state")?;
    restore_rapier(world, context, saved)?;
    let all: Vec<&Saved> = SAVED.iter().chain(SAVED_RAPIER).collect();
    if state.components.len() != all.len() || state.components.iter().zip(&all).any(|((n, _), s)| n != s.name) {
        return Err(StateError("the state's components are not this build's".into()));
    }
    for ((_, rows), saved) in state.components.iter().zip(all) {
        let mut by_role: Vec<Option<&[u8]>> = vec![None; roles.len()];
        for (i, bytes) in rows {
            let slot = by_role
                .get_mut(*i as usize)
                .ok_or_else(|| StateError(format!("{} names an entity the state has not", saved.name)))?;
            *slot = Some(bytes);
        }
        for ((_, e), bytes) in roles.iter().zip(by_role) {
            (saved.load)(world, *e, bytes)?;
        }
    }
    Ok(())
}

fn restore_rapier(world: &mut World, context: Entity, saved: RapierState) -> Result<(), StateError> {
    let mut of = world.entity_mut(context);
    let now_bodies = of.get::<RapierRigidBodySet>().map(|s| s.bodies.len());
    let now_colliders = of.get::<RapierContextColliders>().map(|s| s.colliders.len());
    if now_bodies != Some(saved.bodies.len()) || now_colliders != Some(saved.colliders.len()) {
        return Err(StateError(format!(
            "the state's rapier world has {} bodies and {} colliders, the scene's {} and {}",
            saved.bodies.len(),
            saved.colliders.len(),
            now_bodies.unwrap_or(0),
            now_colliders.unwrap_or(0)
        )));
    }
    let RapierState {
        islands,
        broad_phase,
        narrow_phase,
        ccd_solver,
        mut bodies,
        mut colliders,
        impulse_joints,
        multibody_joints,
    } = saved;
    {
        let set = of.get::<RapierRigidBodySet>().expect("checked");
        for (handle, body) in bodies.iter_mut() {
            let now =
                set.bodies.get(handle).ok_or_else(|| StateError("the state's bodies are not the scene's".into()))?;
            body.user_data = now.user_data;
        }
    }
    {
        let set = of.get::<RapierContextColliders>().expect("checked");
        for (handle, collider) in colliders.iter_mut() {
            let now = set
                .colliders
                .get(handle)
                .ok_or_else(|| StateError("the state's colliders are not the scene's".into()))?;
            collider.user_data = now.user_data;
        }
    }
    let mut impulse_joints = impulse_joints;
    if let Some(set) = of.get::<RapierContextJoints>() {
        for (handle, joint) in impulse_joints.iter_mut() {
            let now = set
                .impulse_joints
                .get(handle)
                .ok_or_else(|| StateError("the state's joints are not the scene's".into()))?;
            joint.data.user_data = now.data.user_data;
        }
    }
    of.get_mut::<RapierRigidBodySet>().expect("checked").bodies = bodies;
    of.get_mut::<RapierContextColliders>().expect("checked").colliders = colliders;
    if let Some(mut joints) = of.get_mut::<RapierContextJoints>() {
        joints.impulse_joints = impulse_joints;
        joints.multibody_joints = multibody_joints;
    }
    let mut simulation =
        of.get_mut::<RapierContextSimulation>().ok_or_else(|| StateError("no rapier simulation".into()))?;
    simulation.islands = islands;
    simulation.broad_phase = broad_phase;
    simulation.narrow_phase = narrow_phase;
    simulation.ccd_solver = ccd_solver;
    Ok(())
}
