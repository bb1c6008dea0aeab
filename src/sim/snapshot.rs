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

use crate::sim::arena::{ContactMetrics, ContactMetricsState, SceneName};
use crate::sim::experiment::{ExperimentLoad, InExperiment, TeamMembers};
use bevy::prelude::*;
use bevy_rapier2d::prelude::*;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// The version of the state's layout: a state of another version is refused.
pub const FORMAT: u32 = 1;

/// One saved value: the index of its entity's role, and its CBOR.
pub type Row = (u32, Vec<u8>);

/// How [`Saved`] reads a value off an entity (the roles' entities, for values that name
/// entities).
type SaveFn = fn(&World, Entity, &[Entity]) -> Option<Vec<u8>>;
/// How [`Saved`] puts a value back on an entity (or takes it off: `None`), with this world's
/// entities of the roles.
type LoadFn = fn(&mut World, Entity, Option<&[u8]>, &[Entity]) -> Result<(), StateError>;

/// One experiment's state (see the module docs).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct ExperimentState {
    /// [`FORMAT`] when it was taken.
    pub format: u32,
    /// The step the experiment had completed.
    pub step: u64,
    /// Taken between the two halves of the next step (after its sensing, before its control:
    /// `Simulation::sense`); set by the simulation that takes it.
    pub mid_step: bool,
    /// The roles of the saved entities, in the order the components' rows name them.
    pub roles: Vec<String>,
    /// Per saved component type (by name, in [`SAVED`]'s order): the rows of the entities
    /// that had it, `(role's index, CBOR of the value)`.
    pub components: Vec<(String, Vec<Row>)>,
    /// The experiment's rapier world (CBOR of [`RapierState`]).
    pub rapier: Vec<u8>,
    /// The recorder's running metrics (CBOR).
    pub recorder: Vec<u8>,
}

/// What a state keeps of rapier: the experiment's whole rapier world, or (when it shares the
/// world's rapier world with other experiments, as a batch's point-mass teams do: bodies with
/// no collider and no joint) its bodies alone, by role.
#[derive(Serialize, Deserialize)]
enum RapierPart {
    /// The whole world, and the handles of the roles' bodies in it.
    World(Box<RapierState>, Vec<(u32, bevy_rapier2d::rapier::dynamics::RigidBodyHandle)>),
    Bodies(Vec<(u32, bevy_rapier2d::rapier::dynamics::RigidBody)>),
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
    save: SaveFn,
    load: LoadFn,
}

fn save_as<T: Component + Serialize>(world: &World, e: Entity, _: &[Entity]) -> Option<Vec<u8>> {
    world.get::<T>(e).map(to_cbor)
}

/// Puts a saved `T` back on `e` (written only where it differs, so that change detection
/// sees what a step would), or takes it off when the state has none.
fn load_as<T: Component<Mutability = bevy::ecs::component::Mutable> + DeserializeOwned + PartialEq>(
    world: &mut World,
    e: Entity,
    bytes: Option<&[u8]>,
    _: &[Entity],
) -> Result<(), StateError> {
    put(world, e, bytes.map(|b| from_cbor::<T>(b, std::any::type_name::<T>())).transpose()?);
    Ok(())
}

/// Puts `value` on `e` (written only where it differs), or takes `T` off when `None`.
fn put<T: Component<Mutability = bevy::ecs::component::Mutable> + PartialEq>(
    world: &mut World,
    e: Entity,
    value: Option<T>,
) {
    match value {
        Some(value) => match world.get_mut::<T>(e) {
            Some(mut now) => {
                if *now != value {
                    *now = value;
                }
            }
            None => {
                world.entity_mut(e).insert(value);
            }
        },
        None => {
            if world.get::<T>(e).is_some() {
                world.entity_mut(e).remove::<T>();
            }
        }
    }
}

/// The arena's contact metrics, their entities by role.
fn save_contacts(world: &World, e: Entity, roles: &[Entity]) -> Option<Vec<u8>> {
    let state = world.get::<ContactMetrics>(e)?.state(|x| roles.iter().position(|r| *r == x).map(|i| i as u32));
    // (A pair with an entity of no role cannot be: every collider's entity has one.)
    Some(to_cbor(&state))
}

fn load_contacts(world: &mut World, e: Entity, bytes: Option<&[u8]>, roles: &[Entity]) -> Result<(), StateError> {
    let value = match bytes {
        Some(bytes) => {
            let state: Option<ContactMetricsState> = from_cbor(bytes, "ContactMetrics")?;
            let state = state.ok_or_else(|| StateError("the state's contacts name an entity of no role".into()))?;
            Some(
                ContactMetrics::from_state(state, |i| roles.get(i as usize).copied())
                    .ok_or_else(|| StateError("the state's contacts name an entity it has not".into()))?,
            )
        }
        None => None,
    };
    put(world, e, value);
    Ok(())
}

/// bevy_rapier's force component (no serde of its own), as saved.
#[derive(Serialize, Deserialize, PartialEq)]
struct SavedForce(Vec2, f32);

fn save_force(world: &World, e: Entity, _: &[Entity]) -> Option<Vec<u8>> {
    world.get::<ExternalForce>(e).map(|f| to_cbor(&SavedForce(f.force, f.torque)))
}

fn load_force(world: &mut World, e: Entity, bytes: Option<&[u8]>, _: &[Entity]) -> Result<(), StateError> {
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

fn save_mass(world: &World, e: Entity, _: &[Entity]) -> Option<Vec<u8>> {
    world.get::<AdditionalMassProperties>(e).map(|m| {
        to_cbor(&match *m {
            AdditionalMassProperties::Mass(m) => SavedMass::Mass(m),
            AdditionalMassProperties::MassProperties(p) => {
                SavedMass::Properties { com: p.local_center_of_mass, mass: p.mass, inertia: p.principal_inertia }
            }
        })
    })
}

fn load_mass(world: &mut World, e: Entity, bytes: Option<&[u8]>, _: &[Entity]) -> Result<(), StateError> {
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

/// The two bevy_rapier components without serde of their own, and the one that names
/// entities.
const SAVED_RAPIER: &[Saved] = &[
    Saved { name: "ContactMetrics", save: save_contacts, load: load_contacts },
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
    // The arena's walls and obstacles, by their names (contacts name them).
    let mut named: Vec<(String, Entity)> = world
        .query::<(Entity, &InExperiment, &SceneName)>()
        .iter(world)
        .filter(|(e, of, _)| of.0 == experiment && !roles.iter().any(|(_, r)| r == e))
        .map(|(e, _, name)| (name.0.clone(), e))
        .collect();
    named.sort();
    roles.extend(named);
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

/// The experiment's bodies in a rapier world it shares, by role.
fn bodies_of(world: &World, roles: &[(String, Entity)], context: Entity) -> Result<RapierPart, StateError> {
    let set = world
        .get::<RapierRigidBodySet>(context)
        .ok_or_else(|| StateError("the experiment's rapier world is incomplete".into()))?;
    let mut bodies = Vec::new();
    for (i, (role, e)) in roles.iter().enumerate() {
        if world.get::<RapierColliderHandle>(*e).is_some() || world.get::<RapierImpulseJointHandle>(*e).is_some() {
            return Err(StateError(format!(
                "{role} has a collider or a joint in a rapier world shared with other experiments"
            )));
        }
        if let Some(handle) = world.get::<RapierRigidBodyHandle>(*e) {
            let body = set
                .bodies
                .get(handle.0)
                .ok_or_else(|| StateError(format!("{role}'s body is not in its rapier world")))?;
            bodies.push((i as u32, body.clone()));
        }
    }
    Ok(RapierPart::Bodies(bodies))
}

/// The experiment's own rapier world, whole (CBOR of a [`RapierPart::World`]).
fn world_of(world: &World, roles: &[(String, Entity)], context: Entity) -> Result<Vec<u8>, StateError> {
    let handles: Vec<(u32, bevy_rapier2d::rapier::dynamics::RigidBodyHandle)> = roles
        .iter()
        .enumerate()
        .filter_map(|(i, (_, e))| world.get::<RapierRigidBodyHandle>(*e).map(|h| (i as u32, h.0)))
        .collect();
    let of = world.entity(context);
    let (Some(simulation), Some(colliders), Some(joints), Some(bodies)) = (
        of.get::<RapierContextSimulation>(),
        of.get::<RapierContextColliders>(),
        of.get::<RapierContextJoints>(),
        of.get::<RapierRigidBodySet>(),
    ) else {
        return Err(StateError("the experiment's rapier world is incomplete".into()));
    };
    // Serialized borrowed, in the layout of `RapierPart::World(RapierState)`.
    #[derive(Serialize)]
    enum PartRef<'a> {
        World(RapierRef<'a>, Vec<(u32, bevy_rapier2d::rapier::dynamics::RigidBodyHandle)>),
    }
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
    Ok(to_cbor(&PartRef::World(
        RapierRef {
            islands: &simulation.islands,
            broad_phase: &simulation.broad_phase,
            narrow_phase: &simulation.narrow_phase,
            ccd_solver: &simulation.ccd_solver,
            bodies: &bodies.bodies,
            colliders: &colliders.colliders,
            impulse_joints: &joints.impulse_joints,
            multibody_joints: &joints.multibody_joints,
        },
        handles,
    )))
}

/// The state of `experiment` now (between two steps), with `recorder` the CBOR of its
/// recorder's running metrics.
pub fn take(world: &mut World, experiment: Entity, recorder: Vec<u8>) -> Result<ExperimentState, StateError> {
    let roles = roles(world, experiment)?;
    let context = context_of(world, experiment)?;
    let shared = shared_with_others(world, experiment, context);
    let entities: Vec<Entity> = roles.iter().map(|(_, e)| *e).collect();
    let mut components = Vec::new();
    for saved in SAVED.iter().chain(SAVED_RAPIER) {
        let rows: Vec<(u32, Vec<u8>)> = roles
            .iter()
            .enumerate()
            .filter_map(|(i, (_, e))| (saved.save)(world, *e, &entities).map(|bytes| (i as u32, bytes)))
            .collect();
        components.push((saved.name.to_string(), rows));
    }
    let step = world
        .get::<crate::sim::schedule::SimClock>(experiment)
        .ok_or_else(|| StateError("the experiment has no clock".into()))?
        .step;
    let rapier = if shared { to_cbor(&bodies_of(world, &roles, context)?) } else { world_of(world, &roles, context)? };
    Ok(ExperimentState {
        format: FORMAT,
        step,
        mid_step: false,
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
    // rapier first: its bodies' handles are the scene's, so the entity maps bevy_rapier keeps
    // beside the sets stay right; the user data (the entities) is this world's.
    match from_cbor(&state.rapier, "the rapier state")? {
        RapierPart::World(saved, handles) => {
            if shared_with_others(world, experiment, context) {
                // (A point-mass team's state from a simulation alone, given to a batch's.)
                if !saved.colliders.is_empty()
                    || !saved.impulse_joints.is_empty()
                    || saved.multibody_joints.iter().next().is_some()
                {
                    return Err(StateError(
                        "the state's bodies collide or are jointed; this experiment shares a rapier world with others"
                            .into(),
                    ));
                }
                let bodies = handles
                    .into_iter()
                    .map(|(i, h)| saved.bodies.get(h).cloned().map(|b| (i, b)))
                    .collect::<Option<Vec<_>>>()
                    .ok_or_else(|| StateError("the state's bodies are not the scene's".into()))?;
                restore_bodies(world, &roles, context, bodies)?
            } else {
                // The handles are the scene's (the world rebuilt alike): checked, never assumed.
                for (i, h) in &handles {
                    let now = roles.get(*i as usize).and_then(|(_, e)| world.get::<RapierRigidBodyHandle>(*e));
                    if now.map(|n| n.0) != Some(*h) {
                        return Err(StateError("the state's bodies are not the scene's".into()));
                    }
                }
                restore_rapier(world, context, *saved)?
            }
        }
        RapierPart::Bodies(bodies) => restore_bodies(world, &roles, context, bodies)?,
    }
    let entities: Vec<Entity> = roles.iter().map(|(_, e)| *e).collect();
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
        for (e, bytes) in entities.iter().zip(by_role) {
            (saved.load)(world, *e, bytes, &entities)?;
        }
    }
    Ok(())
}

/// Gives the experiment's bodies, in a rapier world it may share, their saved state: every
/// field of each body but those that place it in the world's sets (its island and active-set
/// indices, its colliders, its pending changes), which stay the new body's.
fn restore_bodies(
    world: &mut World,
    roles: &[(String, Entity)],
    context: Entity,
    bodies: Vec<(u32, bevy_rapier2d::rapier::dynamics::RigidBody)>,
) -> Result<(), StateError> {
    let mut handles = Vec::new();
    for (i, saved) in bodies {
        let (role, e) =
            roles.get(i as usize).ok_or_else(|| StateError("the state's bodies are not the scene's".into()))?;
        let handle =
            world.get::<RapierRigidBodyHandle>(*e).ok_or_else(|| StateError(format!("{role} has no body here")))?;
        handles.push((handle.0, saved));
    }
    let mut set = world.get_mut::<RapierRigidBodySet>(context).ok_or_else(|| StateError("no rapier world".into()))?;
    for (handle, saved) in handles {
        let now = set.bodies.get_mut(handle).ok_or_else(|| StateError("a body is not in its rapier world".into()))?;
        let keep = ciborium::Value::serialized(&*now).map_err(|e| StateError(e.to_string()))?;
        let mut value = ciborium::Value::serialized(&saved).map_err(|e| StateError(e.to_string()))?;
        let (Some(keep), Some(fields)) = (keep.as_map(), value.as_map_mut()) else {
            return Err(StateError("a rapier body is not a map of fields".into()));
        };
        for (key, field) in fields.iter_mut() {
            if matches!(key.as_text(), Some("ids" | "colliders" | "changes" | "user_data"))
                && let Some((_, kept)) = keep.iter().find(|(k, _)| k == key)
            {
                *field = kept.clone();
            }
        }
        *now = value.deserialized().map_err(|e| StateError(format!("a rapier body: {e}")))?;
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
