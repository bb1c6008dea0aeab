//! Turning a scene into entities: the load as one compound rapier body, and one entity per
//! robot with its sensors, its target, its controller and its command.

use super::{RobotKind, Scene, ShapeSpec, TeamMass};
use crate::sim::control::heading_speed::MotorServo;
use crate::sim::control::{BroadcastCommand, ControlLaw, ForceCommand, ForceLimit, SlidingVariables, TransportTarget};
use crate::sim::events::{CarriedMass, Timeline};
use crate::sim::experiment::{BodyMembers, Experiment, InExperiment, TeamMembers};
use crate::sim::physics::energy::{BodyMass, EnergyProbe};
use crate::sim::physics::{ExternalDisturbance, Load, LoadFrame, LoadState, LoadWrench, WorldOrigin};
use crate::sim::robot::{
    Actuator, ArmPivot, Attachment, BoundaryLayers, DiffDrive, DriveLayout, PointMass, Robot, RobotKinematics,
    TyreState, WheelTorques, Wheels,
};
use crate::sim::sensors::noise::{ComplementaryFilter, SensorSuite};
use crate::sim::sensors::{CompassBias, HeadingSensor, NoisySensors, StateEstimate, VelocitySensor, WheelEncoders};
use crate::sim::supervisor::Supervisor;
use bevy::math::DVec2;
use bevy::prelude::*;
use bevy_rapier2d::prelude::*;

/// The scene the app runs.
#[derive(Component, Debug, Clone)]
pub struct ActiveScene(pub Scene);

/// Spawns the [`ActiveScene`] at start-up.
pub struct ScenePlugin;

impl Plugin for ScenePlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(Startup, spawn_active_scene);
    }
}

fn spawn_active_scene(
    mut commands: Commands,
    experiment: Single<(Entity, &ActiveScene, &mut WorldOrigin, &crate::sim::physics::PhysicsContexts)>,
) {
    let (entity, scene, mut origin, contexts) = experiment.into_inner();
    spawn_scene(&mut commands, entity, &mut origin, contexts, &scene.0);
}

/// Spawns the load and the robots of a (validated) scene into `experiment` (each entity
/// [`InExperiment`], the experiment given its command, timeline and contact flag), and puts
/// the world origin at the load body's initial position.
pub fn spawn_scene(
    commands: &mut Commands,
    experiment: Entity,
    origin: &mut WorldOrigin,
    contexts: &crate::sim::physics::PhysicsContexts,
    scene: &Scene,
) {
    let load = &scene.load;
    // Point masses are part of the load's body; differential-drive robots are bodies of their
    // own (then the body is the load alone: `c = 0`).
    let mass = TeamMass::of(scene);
    // Composite CG in the load frame: the rapier body's origin.
    let c = mass.cg;
    let theta0 = load.pose.theta_deg.to_radians();
    let p0 = DVec2::new(load.pose.x, load.pose.y);
    let body0 = p0 + DVec2::from_angle(theta0).rotate(c);
    origin.offset = body0;

    // A load that nothing can touch (no arena, no robot body) has no collider: its mass is
    // given to rapier with the carried one (see `LoadOwnMass`).
    let touchable = scene.arena.is_some()
        || scene.robots.iter().any(|r| r.kind == RobotKind::DiffDrive || r.radius.is_some() || r.is_free());
    let pushed = scene.robots.iter().any(|r| r.is_free());
    let context = contexts.for_experiment(commands, experiment, touchable);
    let own = MassProperties {
        local_center_of_mass: (-c).as_vec2(),
        mass: mass.load_mass as f32,
        principal_inertia: mass.load_inertia as f32,
    };
    let carried = CarriedMass { mass: mass.robots_mass, com: mass.robots_com, inertia: mass.robots_inertia };
    let state0 = LoadState {
        position: p0,
        theta: theta0,
        velocity: DVec2::ZERO,
        omega: 0.0,
        body_position: body0,
        body_velocity: DVec2::ZERO,
    };
    let load_entity = commands
        .spawn((
            (
                Load,
                InExperiment(experiment),
                RigidBody::Dynamic,
                Sleeping::disabled(),
                RapierContextEntityLink(context),
            ),
            Transform::from_rotation(Quat::from_rotation_z(theta0 as f32)),
            Velocity::zero(),
            ExternalForce::default(),
            // The robots' point masses, as one mass-properties term of the body (body frame).
            carried.rapier(),
            carried,
            LoadFrame { cg_in_body: -c, com_in_body: DVec2::ZERO, load_mass: mass.load_mass },
            (ExternalDisturbance::default(), LoadWrench::default()),
            (BodyMass { mass: mass.mass, inertia: mass.inertia }, EnergyProbe::default()),
            (state0, crate::sim::grasp::LoadBefore(state0)),
        ))
        .id();
    if touchable {
        commands.entity(load_entity).insert((load_collider(scene, -c), ColliderMassProperties::MassProperties(own)));
    } else {
        commands.entity(load_entity).insert(crate::sim::physics::LoadOwnMass(own));
    }
    if let Some(drag) = load.drag {
        commands.entity(load_entity).insert(drag);
    }
    if let Some(f) = load.ground_friction {
        let friction = crate::sim::physics::friction::GroundFriction::of(f.mu, load.mass, &load.shape);
        commands.entity(load_entity).insert(friction);
    }
    if scene.events.iter().any(|e| matches!(e.event, crate::sim::events::EventSpec::Grasp { .. })) {
        let outline = crate::sim::grasp::LoadOutline { load: scene.load.clone(), polygon: scene.load_polygon() };
        commands.entity(load_entity).insert(outline);
    }
    // The load meets the world's walls and obstacles, never the robots that hold it (free
    // robots' bodies push it). With free robots the floating origin is off, as with an arena:
    // their sensors cast rays in rapier's world between steps, and an origin moved after the
    // step would leave its colliders a step behind.
    let groups = if pushed { crate::sim::arena::pushed_load_groups() } else { crate::sim::arena::load_groups() };
    if pushed {
        commands.entity(experiment).insert(crate::sim::physics::Anchored);
    }
    commands.entity(load_entity).insert((
        crate::sim::arena::SceneName("load".into()),
        groups,
        crate::sim::arena::material(scene.arena.as_ref()),
    ));
    if touchable {
        commands.entity(experiment).insert(crate::sim::arena::Contacting);
    }

    let target = TransportTarget { speed: scene.target.speed, direction: scene.direction_rad() };
    if let Some(goal) = scene.goal {
        let progress = crate::sim::goal::GoalProgress::new(p0);
        commands.entity(experiment).insert((crate::sim::goal::Goal(goal), progress));
    }
    commands.entity(experiment).insert((
        BroadcastCommand(target),
        Timeline::new(&scene.events, scene.sim.dt),
        crate::sim::experiment::ExperimentLoad(load_entity),
    ));
    if let Some(spec) = &scene.supervisor {
        commands.spawn((InExperiment(experiment), Supervisor::new(spec, scene.sim.dt)));
    }
    if let (Some(spec), Some(_)) = (&scene.radio, &scene.consensus) {
        commands.spawn((InExperiment(experiment), crate::sim::radio::Radio::new(spec, scene.sim.seed, scene.sim.dt)));
    }
    // The kind makes the robot (body, sensors, actuator, receiver); the law equips it with
    // what its own system reads.
    let law = scene.controller.law();
    let layers = BoundaryLayers(law.band());
    if scene.robot_kind() == RobotKind::DiffDrive {
        spawn_diff_drive_team(commands, experiment, scene, load_entity, origin, target, layers, law.as_ref());
    } else {
        let at = (load_entity, context, origin.offset);
        spawn_point_mass_team(commands, experiment, scene, at, &mass, target, layers, law.as_ref());
    }
    // The arena comes after the team's colliders exist: see [`spawn_arena_of`].
}

/// Spawns the experiment's walls and obstacles, once the team's bodies and colliders are in
/// rapier (the app builder runs the body building again after it). rapier orders a contact
/// pair's colliders by their handles, and a pair taken the other way round (ball against
/// polygon, not polygon against ball) rounds otherwise in f32, which a contact grows to a
/// millimetre. Handles were given in the order of Bevy's tables, which anything can shift (a
/// point mass's disc did: post_hit's penetration went from 5.66e-5 to 4.43e-5 m with a disc
/// far from anything): made in two passes, every wall and obstacle comes after the load and
/// the robots, whatever the tables.
pub fn spawn_arena_of(world: &mut World) {
    let mut experiments = world.query::<(Entity, &ActiveScene, &WorldOrigin)>();
    let arenas: Vec<(Entity, crate::sim::arena::ArenaSpec, WorldOrigin)> = experiments
        .iter(world)
        .filter_map(|(e, scene, origin)| scene.0.arena.clone().map(|a| (e, a, *origin)))
        .collect();
    let mut commands = world.commands();
    for (experiment, arena, origin) in &arenas {
        crate::sim::arena::spawn_arena(&mut commands, *experiment, origin, arena);
    }
    world.flush();
}

/// Point masses: parts of the load's body (their masses are in its [`CarriedMass`]), each
/// with its sensors and actuator, and its disc when it has a `radius`; or, held by a joint
/// ([`crate::sim::robot::Team::own_body`]), bodies of their own.
#[allow(clippy::too_many_arguments)]
fn spawn_point_mass_team(
    commands: &mut Commands,
    experiment: Entity,
    scene: &Scene,
    (load_entity, context, offset): (Entity, Entity, DVec2),
    mass: &TeamMass,
    target: TransportTarget,
    layers: BoundaryLayers,
    law: &dyn ControlLaw,
) {
    let theta0 = scene.load.pose.theta_deg.to_radians();
    let p0 = DVec2::new(scene.load.pose.x, scene.load.pose.y);
    for (index, (spec, arm)) in scene.robots.iter().zip(&mass.arms).enumerate() {
        let a = DVec2::from(spec.grip());
        let mut position = p0 + DVec2::from_angle(theta0).rotate(a);
        let mut heading = theta0;
        if let Some(start) = spec.start {
            (position, heading) = (DVec2::new(start.x, start.y), start.heading_deg.to_radians());
        }
        let mut robot = commands.spawn((
            (InExperiment(experiment), Robot { index, kind: spec.kind }, PointMass { mass_kg: spec.mass }),
            (Attachment { in_load: a, in_body: *arm }, RobotKinematics { position, velocity: DVec2::ZERO, heading }),
            (VelocitySensor::default(), HeadingSensor(heading)),
            (target, ForceLimit(spec.max_force_n()), layers),
            (ForceCommand::default(), SlidingVariables::default(), Actuator::default()),
            crate::sim::arena::SceneName(format!("robots[{index}]")),
        ));
        crate::sim::radio::equip(&mut robot, &radio_setup(scene), index);
        law.equip(&mut robot, spec);
        equip_camera_and_stream(&mut robot, scene, index, law);
        let jointed = scene.team().own_body(index);
        robot.insert(grasp_parts(scene, index, jointed, 0.0));
        if jointed {
            // A body of its own at its grip, that does not turn, held by its grasp's joint.
            robot.insert((
                (
                    RigidBody::Dynamic,
                    Sleeping::disabled(),
                    LockedAxes::ROTATION_LOCKED,
                    RapierContextEntityLink(context),
                ),
                (Velocity::zero(), ExternalForce::default()),
                (BodyMass { mass: spec.mass, inertia: 0.0 }, EnergyProbe::default()),
                Transform::from_translation((position - offset).as_vec2().extend(0.0))
                    .with_rotation(Quat::from_rotation_z(heading as f32)),
                AdditionalMassProperties::MassProperties(MassProperties {
                    local_center_of_mass: Vec2::ZERO,
                    mass: spec.mass as f32,
                    principal_inertia: 0.0,
                }),
            ));
            let groups =
                if spec.is_free() { crate::sim::arena::free_robot_groups() } else { crate::sim::arena::robot_groups() };
            if let Some(joint) = crate::sim::grasp::grasp_joint(spec.grasp, *arm, None).filter(|_| !spec.is_free()) {
                robot.insert(ImpulseJoint::new(load_entity, joint));
            }
            if let Some(spring) = crate::sim::grasp::grasp_spring(spec.grasp, *arm) {
                robot.insert(spring);
            }
            if let Some(radius) = spec.radius {
                robot.insert((
                    Collider::ball(radius as f32),
                    ColliderMassProperties::Density(0.0),
                    groups,
                    crate::sim::arena::material(scene.arena.as_ref()),
                ));
            }
            continue;
        }
        if let Some(radius) = spec.radius {
            // Its disc: a collider of the load's compound body (a child of the load entity)
            // carrying no mass (its mass is the body's already). Exactly none: parry adds a
            // collider's mass properties, moved to where it sits on the body, to the body's
            // unless they are zero with their centre at the body's origin; a massless ball at
            // the grip keeps its centre there and runs the sum `com = (c m + 0 c') / m` in
            // f32, which may round. So the collider sits at the body's origin with zero mass
            // properties, its ball offset inside its shape.
            let massless = MassProperties { local_center_of_mass: Vec2::ZERO, mass: 0.0, principal_inertia: 0.0 };
            commands.spawn((
                (
                    InExperiment(experiment),
                    RapierContextEntityLink(experiment),
                    crate::sim::arena::SceneName(format!("robots[{index}]")),
                ),
                Transform::IDENTITY,
                (
                    Collider::compound(vec![(arm.as_vec2(), 0.0, Collider::ball(radius as f32))]),
                    ColliderMassProperties::MassProperties(massless),
                ),
                (crate::sim::arena::robot_groups(), crate::sim::arena::material(scene.arena.as_ref())),
                ChildOf(load_entity),
            ));
        }
    }
}

/// Differential-drive robots: each its own body, its centre `arm_length` behind its
/// gripper along its initial heading, joined to the load by a revolute joint there (the
/// arm's yaw servo) or a fixed one (`arm_yaw: false`).
#[allow(clippy::too_many_arguments)]
fn spawn_diff_drive_team(
    commands: &mut Commands,
    experiment: Entity,
    scene: &Scene,
    load: Entity,
    origin: &WorldOrigin,
    target: TransportTarget,
    layers: BoundaryLayers,
    law: &dyn ControlLaw,
) {
    let theta0 = scene.load.pose.theta_deg.to_radians();
    for (index, spec) in scene.robots.iter().enumerate() {
        let layout = DriveLayout::of(scene, spec);
        let DriveLayout { heading, grip, centre, centre_world, base, drive: d } = layout;
        let inertia = base.inertia;
        // A compliant grasp: a spring at the pin (the load's body frame is its own here), and a
        // joint that locks the yaw of a fixed arm.
        let (joint, spring) = match spec.grasp {
            _ if spec.is_free() => (None, None),
            crate::sim::robot::spec::GraspSpec::Rigid => (Some(layout.arm_joint(theta0)), None),
            compliant => {
                let lock_yaw = (!d.arm_yaw).then_some(heading - theta0);
                let joint = crate::sim::grasp::grasp_joint(compliant, centre, lock_yaw);
                (joint, crate::sim::grasp::grasp_spring(compliant, centre))
            }
        };
        let drive = DiffDrive { base, max_torque: d.max_torque, body_radius: d.body_radius };
        let sensors = scene.sensors.map(|spec| NoisySensors {
            suite: SensorSuite::new(spec, scene.sim.seed, index as u64, scene.sim.dt),
            filter: ComplementaryFilter { heading, speed: 0.0 },
        });
        // The motor driver's speed loop is tuned to the period its encoders are read at.
        let encoder_period = match &sensors {
            Some(n) if n.suite.spec.noise => n.suite.encoder_period(),
            _ => scene.sim.dt,
        };
        let mut robot = commands.spawn((
            (
                InExperiment(experiment),
                Robot { index, kind: spec.kind },
                Attachment { in_load: grip, in_body: grip },
                ArmPivot(centre),
            ),
            (RigidBody::Dynamic, Sleeping::disabled(), Velocity::zero(), ExternalForce::default()),
            RapierContextEntityLink(experiment),
            (BodyMass { mass: spec.mass, inertia }, EnergyProbe::default()),
            Transform::from_translation((centre_world - origin.offset).as_vec2().extend(0.0))
                .with_rotation(Quat::from_rotation_z(heading as f32)),
            AdditionalMassProperties::MassProperties(MassProperties {
                local_center_of_mass: Vec2::ZERO,
                mass: spec.mass as f32,
                principal_inertia: inertia as f32,
            }),
            (drive, Wheels::default(), MotorServo::tuned(&drive, encoder_period)),
            (WheelEncoders::default(), HeadingSensor(heading), VelocitySensor::default(), CompassBias::default()),
            StateEstimate { heading, speed: 0.0 },
            RobotKinematics { position: centre_world, velocity: DVec2::ZERO, heading },
            // Its body: a disc that meets the arena and the other robots (carrying no mass:
            // its mass is given above), never the load it holds.
            (
                Collider::ball(d.body_radius as f32),
                ColliderMassProperties::Density(0.0),
                if spec.is_free() { crate::sim::arena::free_robot_groups() } else { crate::sim::arena::robot_groups() },
                crate::sim::arena::material(scene.arena.as_ref()),
                crate::sim::arena::SceneName(format!("robots[{index}]")),
            ),
            (target, layers),
            (WheelTorques::default(), SlidingVariables::default(), Actuator::default(), TyreState::default()),
        ));
        if let Some(sensors) = sensors {
            robot.insert(sensors);
        }
        robot.insert(grasp_parts(scene, index, true, d.arm_length));
        if let Some(joint) = joint {
            robot.insert(ImpulseJoint::new(load, joint));
        }
        if let Some(spring) = spring {
            robot.insert(spring);
        }
        crate::sim::radio::equip(&mut robot, &radio_setup(scene), index);
        law.equip(&mut robot, spec);
        equip_camera_and_stream(&mut robot, scene, index, law);
    }
}

/// Robot `index`'s camera (when the scene has `vision`) and its law's random stream (when the
/// law draws random numbers).
fn equip_camera_and_stream(robot: &mut EntityCommands, scene: &Scene, index: usize, law: &dyn ControlLaw) {
    use crate::sim::sensors::vision::{Camera, GoalSeen, LoadSeen};
    if let Some(spec) = scene.vision {
        let goal = scene.goal.map(|g| g.point());
        let camera = Camera::new(spec, goal, scene.sim.seed, index, scene.sim.dt);
        robot.insert((camera, LoadSeen::default(), GoalSeen::default()));
    }
    if law.draws_random() {
        robot.insert(crate::sim::control::law::LawStream::new(scene.sim.seed, index));
    }
}

/// Robot `index`'s grasp (held at the start, unless it starts free) and its grip-force sensor.
fn grasp_parts(
    scene: &Scene,
    index: usize,
    jointed: bool,
    arm_m: f64,
) -> (crate::sim::grasp::Grasp, crate::sim::grasp::GripForce, crate::sim::grasp::GripForceSensor) {
    use crate::sim::grasp::{Grasp, GripForceSensor};
    let spec = &scene.robots[index];
    let held = !spec.is_free();
    let grasp = Grasp { spec: spec.grasp, breaks_at_n: spec.breaks_at_n, held, jointed, arm_m };
    (grasp, Default::default(), GripForceSensor::new(spec.grip_sensor, scene.sim.seed, index))
}

/// The load's collider in the body frame, whose origin is the composite CG: the load's own
/// frame shifted by `offset` (= -c).
fn load_collider(scene: &Scene, offset: DVec2) -> Collider {
    if let ShapeSpec::Circle(r) = scene.load.shape {
        return Collider::compound(vec![(offset.as_vec2(), 0.0, Collider::ball(r as f32))]);
    }
    let polygon = scene.load_polygon();
    let vertices: Vec<Vec2> = polygon.vertices.iter().map(|&[x, y]| (DVec2::new(x, y) + offset).as_vec2()).collect();
    let convex = if polygon.is_convex() { Collider::convex_hull(&vertices) } else { None };
    convex.unwrap_or_else(|| {
        let n = vertices.len() as u32;
        let edges: Vec<[u32; 2]> = (0..n).map(|i| [i, (i + 1) % n]).collect();
        Collider::convex_decomposition(&vertices, &edges)
    })
}

/// The bearing and radio parts of a scene's robots are made from.
pub(super) fn radio_setup(scene: &Scene) -> crate::sim::radio::RadioSetup<'_> {
    crate::sim::radio::RadioSetup {
        bearing: scene.bearing.as_ref(),
        radio: scene.radio.as_ref(),
        consensus: scene.consensus,
        seed: scene.sim.seed,
        dt: scene.sim.dt,
        phi: scene.direction_rad(),
    }
}

/// Gives the member lists ([`TeamMembers`], [`BodyMembers`] of `sim::experiment`) to every experiment that has none
/// yet. Run once an experiment's entities exist (the
/// app builder runs it after the bodies are built).
pub fn index_members(world: &mut World) {
    let fresh: Vec<Entity> =
        world.query_filtered::<Entity, (With<Experiment>, Without<TeamMembers>)>().iter(world).collect();
    if fresh.is_empty() {
        return;
    }
    let mut team: std::collections::HashMap<Entity, Vec<(usize, Entity)>> =
        fresh.iter().map(|&e| (e, Vec::new())).collect();
    let mut bodies = team.clone();
    for (e, of, robot) in world.query::<(Entity, &InExperiment, &Robot)>().iter(world) {
        if let Some(list) = team.get_mut(&of.0) {
            list.push((robot.index, e));
        }
    }
    let mut with_mass = world.query_filtered::<(Entity, &InExperiment, Option<&Robot>), With<BodyMass>>();
    for (e, of, robot) in with_mass.iter(world) {
        if let Some(list) = bodies.get_mut(&of.0) {
            // The load (no robot index) first.
            list.push((robot.map_or(0, |r| r.index + 1), e));
        }
    }
    for experiment in fresh {
        let mut robots = team.remove(&experiment).unwrap_or_default();
        robots.sort_unstable();
        let robots = robots.into_iter().map(|(_, e)| e).collect();
        let mut bodies = bodies.remove(&experiment).unwrap_or_default();
        bodies.sort_unstable();
        let bodies = bodies.into_iter().map(|(_, e)| e).collect();
        world.entity_mut(experiment).insert((TeamMembers(robots), BodyMembers(bodies)));
    }
}
