//! A bare rapier2d loop of a point-mass scene, without Bevy: the yardstick of the
//! benchmarks, and the bench on which the ways of attaching robots to the load are
//! compared (`examples/attachment_study.rs`).
//!
//! Each step does what the app does, with no ECS: every robot's velocity at its point, the
//! same pure control law, the forces applied, one rapier step, the same floating origin.
//! The robots can be attached to the load in four ways ([`AttachmentMethod`]).

use crate::scene::{ControllerSpec, Scene, TeamMass};
use crate::sim::control::sliding_mode::sliding_mode_force_in;
use crate::sim::control::{SlidingModeGains, TargetFrame, TransportTarget, sliding_mode_force};
use crate::sim::robot::DriveLayout;
use bevy::math::DVec2;
use bevy_rapier2d::rapier::prelude::*;

/// How the robots hold the load.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AttachmentMethod {
    /// One body: the robots' point masses added to the load's body as one mass-properties
    /// term; forces applied at their points. What the app uses.
    Compound,
    /// One body: each robot a small collider carrying its mass, attached to the load's body.
    CompoundColliders,
    /// Each robot its own body, held by an impulse-based fixed joint.
    ImpulseJoints,
    /// Each robot its own body, held by a multibody (reduced-coordinates) fixed joint.
    MultibodyJoints,
}

impl AttachmentMethod {
    /// All four, in the order above.
    pub const ALL: [AttachmentMethod; 4] = [
        AttachmentMethod::Compound,
        AttachmentMethod::CompoundColliders,
        AttachmentMethod::ImpulseJoints,
        AttachmentMethod::MultibodyJoints,
    ];
}

/// Radius given to a robot's body or collider where rapier needs one, m. Its inertia,
/// `m r^2 / 2`, is what a point mass has in place of none (rapier locks the rotation of a
/// body with zero inertia).
const ROBOT_RADIUS_M: f32 = 0.01;

/// The rapier sets of a bare loop, and its step with the app's floating origin.
struct RapierWorld {
    pipeline: PhysicsPipeline,
    params: IntegrationParameters,
    islands: IslandManager,
    broad_phase: DefaultBroadPhase,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    ccd: CCDSolver,
}

impl RapierWorld {
    fn new(
        params: IntegrationParameters,
        bodies: RigidBodySet,
        colliders: ColliderSet,
        impulse_joints: ImpulseJointSet,
        multibody_joints: MultibodyJointSet,
    ) -> RapierWorld {
        RapierWorld {
            pipeline: PhysicsPipeline::new(),
            params,
            islands: IslandManager::new(),
            broad_phase: DefaultBroadPhase::new(),
            narrow_phase: NarrowPhase::new(),
            bodies,
            colliders,
            impulse_joints,
            multibody_joints,
            ccd: CCDSolver::new(),
        }
    }

    /// One rapier step with no gravity.
    fn step(&mut self) {
        self.pipeline.step(
            Vector::ZERO,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.ccd,
            &(),
            &(),
        );
    }

    /// [`Self::step`], then every body translated so that `load` is back at the origin (the
    /// app's floating origin); returns the shift, m.
    fn step_recentred(&mut self, load: RigidBodyHandle) -> DVec2 {
        self.step();
        let shift = self.bodies[load].translation();
        for (_, body) in self.bodies.iter_mut() {
            let t = body.translation();
            body.set_translation(t - shift, false);
        }
        shift.as_dvec2()
    }
}

/// The wrench a compound body's point-mass team pushes it with: each robot's sliding-mode
/// force for the velocity at its point (`v + w r_i^perp`, with `r_i` its arm rotated by
/// `rotation`), summed in index order, and their torque about the body's origin (N, N m).
fn team_wrench(
    (rotation, v, w): (DVec2, DVec2, f64),
    arms: &[DVec2],
    limits: &[f64],
    target: &TransportTarget,
    gains: &SlidingModeGains,
) -> (DVec2, f64) {
    let frame = TargetFrame::of(target.direction);
    let (mut force, mut torque) = (DVec2::ZERO, 0.0);
    for (arm, &limit) in arms.iter().zip(limits) {
        let ra = rotation.rotate(*arm);
        let u = sliding_mode_force_in(v + w * ra.perp(), target, &frame, gains, limit).force;
        force += u;
        torque += ra.perp_dot(u);
    }
    (force, torque)
}

/// Sets a body's force and torque for the next step (world frame, N and N m).
fn set_wrench(rb: &mut RigidBody, force: DVec2, torque: f64) {
    rb.reset_forces(false);
    rb.reset_torques(false);
    rb.add_force(force.as_vec2(), false);
    rb.add_torque(torque as f32, false);
}

/// A rapier world of one scene.
pub struct BareLoop {
    world: RapierWorld,
    method: AttachmentMethod,
    load: RigidBodyHandle,
    /// One body per robot with joints; empty for the compound methods.
    robot_bodies: Vec<RigidBodyHandle>,
    /// Attachment points relative to the load body's origin, body frame, m.
    arms: Vec<DVec2>,
    limits: Vec<f64>,
    target: TransportTarget,
    gains: SlidingModeGains,
    /// The load's own CG in its body frame, m.
    load_cg: DVec2,
    /// World position of the physics origin, m.
    pub origin: DVec2,
}

impl BareLoop {
    /// Whether the bare loop can run `scene`: a point-mass team with the sliding-mode law.
    pub fn supports(scene: &Scene) -> Result<(), String> {
        match (&scene.controller, scene.robot_kind()) {
            (
                ControllerSpec::SlidingMode(crate::sim::control::SlidingModeGains { .. }),
                crate::scene::RobotKind::PointMass,
            ) => Ok(()),
            (c, kind) => Err(format!(
                "the bare rapier loop runs point-mass teams with the SlidingMode law; this scene is a {} team running {}",
                kind.name(),
                c.variant()
            )),
        }
    }

    /// Builds the rapier world of a point-mass scene.
    ///
    /// # Panics
    /// If the scene is not a point-mass team running the sliding-mode law (the one law the
    /// yardstick implements): see [`BareLoop::supports`].
    pub fn new(scene: &Scene, method: AttachmentMethod) -> BareLoop {
        if let Err(e) = Self::supports(scene) {
            panic!("{e}");
        }
        let r: Vec<DVec2> = scene.robots.iter().map(|s| DVec2::from(s.grip())).collect();
        let team = TeamMass::of(scene);
        let compound = matches!(method, AttachmentMethod::Compound | AttachmentMethod::CompoundColliders);
        // The load body's origin: the composite CG for a compound body, the load's CG otherwise.
        let c = if compound { team.cg } else { DVec2::ZERO };
        let arms: Vec<DVec2> = r.iter().map(|a| *a - c).collect();
        let theta0 = scene.load.pose.theta_deg.to_radians();
        let p0 = DVec2::new(scene.load.pose.x, scene.load.pose.y);
        let rotation0 = DVec2::from_angle(theta0);
        let mut bodies = RigidBodySet::new();
        let mut builder = RigidBodyBuilder::dynamic().can_sleep(false).rotation(theta0 as f32);
        if method == AttachmentMethod::Compound {
            builder = builder.additional_mass_properties(MassProperties::new(
                team.robots_com.as_vec2(),
                team.robots_mass as f32,
                team.robots_inertia as f32,
            ));
        }
        let load = bodies.insert(builder.build());
        let mut colliders = ColliderSet::new();
        let vertices: Vec<Vector> =
            scene.load_polygon().vertices.iter().map(|&[x, y]| (DVec2::new(x, y) - c).as_vec2()).collect();
        let load_collider = ColliderBuilder::convex_hull(&vertices)
            .unwrap_or_else(|| ColliderBuilder::ball(0.1))
            .mass_properties(MassProperties::new((-c).as_vec2(), team.load_mass as f32, team.load_inertia as f32))
            .build();
        colliders.insert_with_parent(load_collider, load, &mut bodies);
        let mut impulse_joints = ImpulseJointSet::new();
        let mut multibody_joints = MultibodyJointSet::new();
        let mut robot_bodies = Vec::new();
        for (spec, arm) in scene.robots.iter().zip(&arms) {
            let m = spec.mass as f32;
            let point = MassProperties::new(Vector::ZERO, m, 0.5 * m * ROBOT_RADIUS_M * ROBOT_RADIUS_M);
            match method {
                AttachmentMethod::Compound => {}
                AttachmentMethod::CompoundColliders => {
                    let collider = ColliderBuilder::ball(ROBOT_RADIUS_M)
                        .translation(arm.as_vec2())
                        .mass_properties(MassProperties::new(Vector::ZERO, m, 0.0))
                        .sensor(true)
                        .build();
                    colliders.insert_with_parent(collider, load, &mut bodies);
                }
                AttachmentMethod::ImpulseJoints | AttachmentMethod::MultibodyJoints => {
                    let at = rotation0.rotate(*arm);
                    let body = bodies.insert(
                        RigidBodyBuilder::dynamic()
                            .can_sleep(false)
                            .translation(at.as_vec2())
                            .rotation(theta0 as f32)
                            .additional_mass_properties(point)
                            .build(),
                    );
                    let joint = FixedJointBuilder::new().local_anchor1(arm.as_vec2()).local_anchor2(Vector::ZERO);
                    if method == AttachmentMethod::ImpulseJoints {
                        impulse_joints.insert(load, body, joint, true);
                    } else {
                        multibody_joints.insert(load, body, joint, true);
                    }
                    robot_bodies.push(body);
                }
            }
        }
        let ControllerSpec::SlidingMode(crate::sim::control::SlidingModeGains { k1, k2, eps1, eps2 }) =
            scene.controller
        else {
            unreachable!("checked by supports")
        };
        BareLoop {
            world: RapierWorld::new(
                IntegrationParameters {
                    dt: scene.sim.dt as f32,
                    // Joints need the solver's iterations; a lone body does not (see physics/mod.rs).
                    num_solver_iterations: if compound { 1 } else { 4 },
                    ..Default::default()
                },
                bodies,
                colliders,
                impulse_joints,
                multibody_joints,
            ),
            method,
            load,
            robot_bodies,
            arms,
            limits: scene.robots.iter().map(|s| s.max_force_n()).collect(),
            target: TransportTarget { speed: scene.target.speed, direction: scene.direction_rad() },
            gains: SlidingModeGains { k1, k2, eps1, eps2 },
            load_cg: -c,
            origin: p0 + rotation0.rotate(c),
        }
    }

    /// One step: sense, control, actuate, rapier, floating origin.
    pub fn step(&mut self) {
        let gains = self.gains;
        let target = self.target;
        if self.robot_bodies.is_empty() {
            let rb = &mut self.world.bodies[self.load];
            let body = (DVec2::from_angle(rb.rotation().angle() as f64), rb.linvel().as_dvec2(), rb.angvel() as f64);
            let (force, torque) = team_wrench(body, &self.arms, &self.limits, &target, &gains);
            set_wrench(rb, force, torque);
        } else {
            for (handle, &limit) in self.robot_bodies.iter().zip(&self.limits) {
                let rb = &mut self.world.bodies[*handle];
                let u = sliding_mode_force(rb.linvel().as_dvec2(), &target, &gains, limit).force;
                rb.reset_forces(false);
                rb.add_force(u.as_vec2(), false);
            }
        }
        self.origin += self.world.step_recentred(self.load);
    }

    /// The method this world uses.
    pub fn method(&self) -> AttachmentMethod {
        self.method
    }

    /// The load's own CG in the world, m.
    pub fn load_position(&self) -> DVec2 {
        let rb = &self.world.bodies[self.load];
        let rotation = DVec2::from_angle(rb.rotation().angle() as f64);
        self.origin + rb.translation().as_dvec2() + rotation.rotate(self.load_cg)
    }

    /// The load CG's speed, m/s.
    pub fn load_speed(&self) -> f64 {
        let rb = &self.world.bodies[self.load];
        let rotation = DVec2::from_angle(rb.rotation().angle() as f64);
        let r = rotation.rotate(self.load_cg);
        (rb.linvel().as_dvec2() + rb.angvel() as f64 * r.perp()).length()
    }
}

/// One differential-drive robot of [`BareDiffDrive`]: its body, wheels and tyre state.
struct BareRobot {
    body: RigidBodyHandle,
    base: crate::sim::robot::wheels::WheelBase,
    max_torque: f64,
    wheels: crate::sim::robot::wheels::WheelSpeeds,
    lateral_drift: f64,
    /// Unwrapped heading, rad.
    heading: f64,
}

/// A bare rapier2d loop of a differential-drive team, without Bevy: the yardstick of the
/// differential-drive benchmarks. The same bodies as the app's (the load's body, one body per
/// robot with its disc collider, its arm's impulse joint), the same solver iterations, each
/// robot's ideal sensors (its encoders and heading), the same pure law (the `HeadingSpeed`
/// torques of eq. 55) and the same wheel model ([`crate::sim::robot::wheels::WheelBase::contact`]),
/// one rapier step and the same floating origin. No ECS, no telemetry, no energy budget.
pub struct BareDiffDrive {
    world: RapierWorld,
    load: RigidBodyHandle,
    robots: Vec<BareRobot>,
    target: TransportTarget,
    gains: crate::sim::control::heading_speed::HeadingSpeedGains,
    dt: f64,
    /// World position of the physics origin, m.
    pub origin: DVec2,
}

impl BareDiffDrive {
    /// Whether the bare loop can run `scene`: a differential-drive team with the
    /// `HeadingSpeed` law commanding torques, ideal sensors, and nothing else acting on it
    /// (no arena, events, drag, supervisor or bearings).
    pub fn supports(scene: &Scene) -> Result<(), String> {
        let ok = scene.robot_kind() == crate::scene::RobotKind::DiffDrive
            && matches!(
                scene.controller,
                ControllerSpec::HeadingSpeed(crate::sim::control::HeadingSpeedGains { accel_limit: None, .. })
            )
            && scene.sensors.is_none()
            && scene.arena.is_none()
            && scene.events.is_empty()
            && scene.load.drag.is_none()
            && scene.supervisor.is_none()
            && scene.bearing.is_none();
        if ok {
            Ok(())
        } else {
            Err("the bare differential-drive loop runs teams with the HeadingSpeed law (torques), ideal sensors (no `sensors`), and no arena, events, drag, supervisor or bearings".into())
        }
    }

    /// Builds the rapier world of a differential-drive scene.
    ///
    /// # Panics
    /// If [`BareDiffDrive::supports`] says no.
    pub fn new(scene: &Scene) -> BareDiffDrive {
        if let Err(e) = Self::supports(scene) {
            panic!("{e}");
        }
        let ControllerSpec::HeadingSpeed(crate::sim::control::HeadingSpeedGains {
            k_h,
            k_v,
            eps_h,
            eps_v,
            accel_limit,
        }) = scene.controller
        else {
            unreachable!("checked by supports")
        };
        let team = TeamMass::of(scene);
        let theta0 = scene.load.pose.theta_deg.to_radians();
        let p0 = DVec2::new(scene.load.pose.x, scene.load.pose.y);
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let load = bodies.insert(RigidBodyBuilder::dynamic().can_sleep(false).rotation(theta0 as f32).build());
        let vertices: Vec<Vector> =
            scene.load_polygon().vertices.iter().map(|&[x, y]| Vector::new(x as f32, y as f32)).collect();
        let load_collider = ColliderBuilder::convex_hull(&vertices)
            .unwrap_or_else(|| ColliderBuilder::ball(0.1))
            .mass_properties(MassProperties::new(Vector::ZERO, team.load_mass as f32, team.load_inertia as f32))
            .collision_groups(crate::sim::arena::load_groups().into())
            .build();
        colliders.insert_with_parent(load_collider, load, &mut bodies);
        let mut impulse_joints = ImpulseJointSet::new();
        let mut robots = Vec::new();
        for spec in &scene.robots {
            let layout = DriveLayout::of(scene, spec);
            let (d, inertia) = (layout.drive, layout.base.inertia);
            let at = DVec2::from_angle(theta0).rotate(layout.centre);
            let body = bodies.insert(
                RigidBodyBuilder::dynamic()
                    .can_sleep(false)
                    .translation(at.as_vec2())
                    .rotation(layout.heading as f32)
                    .additional_mass_properties(MassProperties::new(Vector::ZERO, spec.mass as f32, inertia as f32))
                    .build(),
            );
            let disc = ColliderBuilder::ball(d.body_radius as f32)
                .density(0.0)
                .collision_groups(crate::sim::arena::robot_groups().into())
                .friction(0.5)
                .friction_combine_rule(CoefficientCombineRule::Min)
                .restitution(0.0)
                .restitution_combine_rule(CoefficientCombineRule::Min)
                .build();
            colliders.insert_with_parent(disc, body, &mut bodies);
            // The app's joint, built as the app builds it (bevy_rapier's builders).
            let joint = layout.arm_joint(theta0);
            let joint: &bevy_rapier2d::prelude::GenericJoint = joint.as_ref();
            impulse_joints.insert(load, body, joint.into_rapier(), true);
            robots.push(BareRobot {
                body,
                base: layout.base,
                max_torque: d.max_torque,
                wheels: Default::default(),
                lateral_drift: 0.0,
                heading: layout.heading,
            });
        }
        BareDiffDrive {
            world: RapierWorld::new(
                IntegrationParameters {
                    dt: scene.sim.dt as f32,
                    num_solver_iterations: 4,
                    num_internal_pgs_iterations: crate::sim::physics::joint_pgs_iterations(
                        crate::sim::robot::joint_mass_ratio(scene),
                    ),
                    ..Default::default()
                },
                bodies,
                colliders,
                impulse_joints,
                MultibodyJointSet::new(),
            ),
            load,
            robots,
            target: TransportTarget { speed: scene.target.speed, direction: scene.direction_rad() },
            gains: crate::sim::control::heading_speed::HeadingSpeedGains { k_h, k_v, eps_h, eps_v, accel_limit },
            dt: scene.sim.dt,
            origin: p0,
        }
    }

    /// One step: each robot senses its wheels and heading, runs the law, and its wheels put
    /// the ground's force on its body; rapier; the floating origin.
    pub fn step(&mut self) {
        use crate::sim::control::heading_speed::heading_speed_torques;
        use crate::sim::robot::wheels::BodyVelocity;
        for robot in &mut self.robots {
            let rb = &mut self.world.bodies[robot.body];
            let yaw = rb.rotation().angle() as f64;
            robot.heading += crate::sim::physics::wrap_angle(yaw - robot.heading);
            let body = BodyVelocity { linear: rb.linvel().as_dvec2(), angular: rb.angvel() as f64 };
            let estimate =
                crate::sim::sensors::StateEstimate { heading: robot.heading, speed: robot.base.speed(robot.wheels) };
            let tau = heading_speed_torques(estimate, &self.target, &self.gains, robot.max_torque).torques;
            let c = robot.base.contact(yaw, body, robot.wheels, tau, robot.lateral_drift, self.dt);
            robot.wheels = c.wheels;
            robot.lateral_drift = c.lateral_drift;
            set_wrench(rb, c.force, c.torque);
        }
        self.origin += self.world.step_recentred(self.load);
    }

    /// The load's position (its CG) in the world, m.
    pub fn load_position(&self) -> DVec2 {
        self.origin + self.world.bodies[self.load].translation().as_dvec2()
    }
}

/// How the loads of a [`BareBatch`] carry their polygon.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BatchColliders {
    /// No collider: the load's mass and inertia are its body's own mass properties (a team in
    /// open space needs no shape), so the broad phase has nothing to pair.
    None,
    /// The load's convex polygon as a collider, as the app gives it, every experiment at the
    /// same place (each recentred on its own load): the broad phase pairs every two loads.
    Shared,
}

/// `E` copies of a point-mass scene in **one** rapier pipeline, without Bevy: what one world
/// stepping many experiments costs at the physics level, and whether each experiment moves
/// exactly as it would alone (issue 26's question). Each experiment is the compound body of
/// [`BareLoop`] (`AttachmentMethod::Compound`), its own sliding-mode team and its own floating
/// origin; one `PhysicsPipeline::step` integrates them all.
pub struct BareBatch {
    world: RapierWorld,
    loads: Vec<RigidBodyHandle>,
    /// Each experiment's physics origin in the world, m.
    origins: Vec<DVec2>,
    arms: Vec<DVec2>,
    limits: Vec<f64>,
    target: TransportTarget,
    gains: SlidingModeGains,
    load_cg: DVec2,
}

impl BareBatch {
    /// `experiments` copies of `scene` (see [`BareLoop::supports`]) in one rapier world.
    ///
    /// # Panics
    /// As [`BareLoop::new`].
    pub fn new(scene: &Scene, experiments: usize, colliders: BatchColliders) -> BareBatch {
        if let Err(e) = BareLoop::supports(scene) {
            panic!("{e}");
        }
        let team = TeamMass::of(scene);
        let c = team.cg;
        let arms: Vec<DVec2> = scene.robots.iter().map(|s| DVec2::from(s.grip()) - c).collect();
        let theta0 = scene.load.pose.theta_deg.to_radians();
        let p0 = DVec2::new(scene.load.pose.x, scene.load.pose.y);
        let rotation0 = DVec2::from_angle(theta0);
        let vertices: Vec<Vector> =
            scene.load_polygon().vertices.iter().map(|&[x, y]| (DVec2::new(x, y) - c).as_vec2()).collect();
        let load_mass = MassProperties::new((-c).as_vec2(), team.load_mass as f32, team.load_inertia as f32);
        let robots_mass =
            MassProperties::new(team.robots_com.as_vec2(), team.robots_mass as f32, team.robots_inertia as f32);
        let (mut bodies, mut collider_set) = (RigidBodySet::new(), ColliderSet::new());
        let mut loads = Vec::with_capacity(experiments);
        for _ in 0..experiments {
            let mut builder = RigidBodyBuilder::dynamic().can_sleep(false).rotation(theta0 as f32);
            builder = match colliders {
                BatchColliders::None => builder.additional_mass_properties(load_mass + robots_mass),
                BatchColliders::Shared => builder.additional_mass_properties(robots_mass),
            };
            let load = bodies.insert(builder.build());
            if colliders == BatchColliders::Shared {
                let collider = ColliderBuilder::convex_hull(&vertices)
                    .unwrap_or_else(|| ColliderBuilder::ball(0.1))
                    .mass_properties(load_mass)
                    .build();
                collider_set.insert_with_parent(collider, load, &mut bodies);
            }
            loads.push(load);
        }
        let ControllerSpec::SlidingMode(crate::sim::control::SlidingModeGains { k1, k2, eps1, eps2 }) =
            scene.controller
        else {
            unreachable!("checked by supports")
        };
        BareBatch {
            world: RapierWorld::new(
                IntegrationParameters { dt: scene.sim.dt as f32, num_solver_iterations: 1, ..Default::default() },
                bodies,
                collider_set,
                ImpulseJointSet::new(),
                MultibodyJointSet::new(),
            ),
            loads,
            origins: vec![p0 + rotation0.rotate(c); experiments],
            arms,
            limits: scene.robots.iter().map(|s| s.max_force_n()).collect(),
            target: TransportTarget { speed: scene.target.speed, direction: scene.direction_rad() },
            gains: SlidingModeGains { k1, k2, eps1, eps2 },
            load_cg: -c,
        }
    }

    /// One step of every experiment: each team senses, controls and pushes its own load; one
    /// rapier step; each experiment recentred on its own load.
    pub fn step(&mut self) {
        for e in 0..self.loads.len() {
            let (force, torque) = team_wrench(self.body(e), &self.arms, &self.limits, &self.target, &self.gains);
            self.push(e, force, torque);
        }
        self.integrate();
    }

    /// Experiment `e`'s body as its team senses it: its rotation (as a unit vector), the
    /// velocity of its origin (m/s) and its angular velocity (rad/s).
    pub fn body(&self, e: usize) -> (DVec2, DVec2, f64) {
        let rb = &self.world.bodies[self.loads[e]];
        (DVec2::from_angle(rb.rotation().angle() as f64), rb.linvel().as_dvec2(), rb.angvel() as f64)
    }

    /// The robots' attachment points relative to a body's origin, body frame (m), and their
    /// force limits (N): every experiment's team is the scene's.
    pub fn team(&self) -> (&[DVec2], &[f64]) {
        (&self.arms, &self.limits)
    }

    /// Sets experiment `e`'s wrench for the next [`Self::integrate`]: the team's force (world,
    /// N) and its torque about the body's origin (N m).
    pub fn push(&mut self, e: usize, force: DVec2, torque: f64) {
        set_wrench(&mut self.world.bodies[self.loads[e]], force, torque);
    }

    /// One rapier step of every experiment, each then recentred on its own load.
    pub fn integrate(&mut self) {
        self.world.step();
        for (&load, origin) in self.loads.iter().zip(&mut self.origins) {
            let body = &mut self.world.bodies[load];
            let shift = body.translation();
            body.set_translation(Vector::ZERO, false);
            *origin += shift.as_dvec2();
        }
    }

    /// The number of experiments.
    pub fn len(&self) -> usize {
        self.loads.len()
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.loads.is_empty()
    }

    /// Experiment `e`'s load: its own CG in the world (m), its body's rotation (rad), linear
    /// velocity (m/s) and angular velocity (rad/s), as rapier holds them (f32 widened).
    pub fn load(&self, e: usize) -> (DVec2, f64, DVec2, f64) {
        let rb = &self.world.bodies[self.loads[e]];
        let theta = rb.rotation().angle() as f64;
        let at = self.origins[e] + rb.translation().as_dvec2() + DVec2::from_angle(theta).rotate(self.load_cg);
        (at, theta, rb.linvel().as_dvec2(), rb.angvel() as f64)
    }

    /// The pairs of colliders rapier's broad phase handed to its narrow phase (contact and
    /// intersection pairs alike): the work two experiments that never touch should not make.
    pub fn collider_pairs(&self) -> usize {
        self.world.narrow_phase.contact_pairs().count() + self.world.narrow_phase.intersection_pairs().count()
    }
}
