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
//! [`crate::robot::diff_drive`]); then the load body carries the load alone.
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

use crate::schedule::{SimClock, SimStep, SimSystems};
use bevy::math::DVec2;
use bevy::prelude::*;
use bevy_rapier2d::plugin::context::RapierRigidBodySet;
use bevy_rapier2d::prelude::*;
use serde::{Deserialize, Serialize};

/// Marks the payload entity.
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct Load;

/// Where the load's own frame and the body's centre of mass sit in the rapier body's frame.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct LoadFrame {
    /// The load's CG in the body frame (whose origin is the initial composite CG), m.
    pub cg_in_body: DVec2,
    /// The body's centre of mass in the body frame, m: zero until an `AddMass` event moves it.
    /// rapier's velocity and forces are those of, and about, this point.
    pub com_in_body: DVec2,
    /// The load's own mass `m_o`, kg.
    pub load_mass: f64,
}

/// Viscous drag on the load (scene field `load.drag`): a force `-linear v` at the load's own
/// CG and a torque `-angular w`, evaluated every step.
#[derive(Component, Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadDrag {
    /// N s/m
    pub linear: f64,
    /// N m s
    pub angular: f64,
}

/// The load's state in the world frame, `f64`, written after every physics step.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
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
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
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
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct ExternalDisturbance {
    /// Force, world frame, N.
    pub force: DVec2,
    /// Point of application in the body frame, m.
    pub at_body: DVec2,
}

/// The world position of the physics world's origin, m: true position = origin + rapier's.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Default)]
pub struct WorldOrigin {
    /// m
    pub offset: DVec2,
}

/// Set when a step produced a non-finite or out-of-bounds state: the run must stop.
#[derive(Resource, Debug, Clone, PartialEq, Default)]
pub struct SimFailure {
    /// The first failure: (step, entity named as in the scene, what happened).
    pub first: Option<(u64, String, String)>,
}

/// Bounds beyond which a body is taken to have blown up.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct WorldBounds {
    /// m
    pub radius: f64,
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

/// The ratio [`joint_pgs_iterations`] needs for a team of separate robot bodies: the larger
/// of the robots' mass over the load's and their moment `sum m_i |r_i|^2` about the load's CG
/// over its inertia, `r_i` the robot's centre (its arm's pivot) in the load frame.
pub fn joint_mass_ratio(scene: &crate::scene::Scene) -> f64 {
    let theta0 = scene.load.pose.theta_deg.to_radians();
    let mass: f64 = scene.robots.iter().map(|r| r.mass).sum();
    let moment: f64 = scene
        .robots
        .iter()
        .map(|r| {
            let arm = r.drive.unwrap_or_default().arm_length;
            let heading = r.heading_deg.map(f64::to_radians).unwrap_or(theta0);
            let centre = DVec2::new(r.attach.0, r.attach.1) - DVec2::from_angle(heading - theta0) * arm;
            r.mass * centre.length_squared()
        })
        .sum();
    (mass / scene.load.mass).max(moment / scene.load_inertia())
}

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
}

impl Plugin for PhysicsPlugin {
    fn build(&self, app: &mut App) {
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
        app.add_plugins(RapierPhysicsPlugin::<NoUserData>::default().in_schedule(SimStep).with_custom_initialization(
            RapierContextInitialization::InitializeDefaultRapierContext {
                integration_parameters,
                rapier_configuration,
            },
        ))
        .insert_resource(TimestepMode::Fixed { dt: self.dt as f32, substeps: 1 })
        .init_resource::<WorldOrigin>()
        .init_resource::<SimFailure>()
        .init_resource::<energy::EnergyBudget>()
        .insert_resource(WorldBounds { radius: self.world_radius })
        .configure_sets(
            SimStep,
            (PhysicsSet::SyncBackend, PhysicsSet::StepSimulation, PhysicsSet::Writeback).in_set(SimSystems::Physics),
        )
        .add_systems(
            SimStep,
            (
                start_load_wrench,
                apply_drag.after(start_load_wrench).before(apply_load_wrench),
                apply_load_wrench.after(start_load_wrench),
            )
                .in_set(SimSystems::Actuate),
        )
        .add_systems(
            SimStep,
            (
                recenter_world.after(PhysicsSet::StepSimulation).before(PhysicsSet::Writeback),
                crate::arena::record_contacts
                    .after(PhysicsSet::StepSimulation)
                    .before(recenter_world)
                    .in_set(SimSystems::Physics)
                    .run_if(resource_exists::<crate::arena::Contacting>),
                energy::probe_bodies.before(PhysicsSet::SyncBackend).in_set(SimSystems::Physics),
                (read_back_load_state, check_health, energy::check_energy)
                    .chain()
                    .after(PhysicsSet::Writeback)
                    .in_set(SimSystems::Physics),
            ),
        );
    }
}

/// Starts the step's load wrench with the outside disturbance (a push), for every kind of
/// team.
pub fn start_load_wrench(load: Single<(&LoadState, &ExternalDisturbance, &mut LoadWrench), With<Load>>) {
    let (state, disturbance, mut wrench) = load.into_inner();
    *wrench = LoadWrench::default();
    wrench.add_at(disturbance.force, DVec2::from_angle(state.theta).rotate(disturbance.at_body));
}

/// Adds the load's viscous drag (if it has one) to the step's wrench, from its state now.
pub fn apply_drag(mut load: Query<(&LoadState, &LoadFrame, &LoadDrag, &mut LoadWrench), With<Load>>) {
    for (state, frame, drag, mut wrench) in &mut load {
        let arm = DVec2::from_angle(state.theta).rotate(frame.cg_in_body);
        wrench.add_at(-drag.linear * state.velocity, arm);
        wrench.torque -= drag.angular * state.omega;
    }
}

/// Hands the step's load wrench to rapier, its torque about the body's centre of mass.
pub fn apply_load_wrench(load: Single<(&LoadState, &LoadFrame, &LoadWrench, &mut ExternalForce), With<Load>>) {
    let (state, frame, wrench, mut external) = load.into_inner();
    let com = DVec2::from_angle(state.theta).rotate(frame.com_in_body);
    let torque = wrench.torque - com.perp_dot(wrench.force);
    *external = ExternalForce { force: wrench.force.as_vec2(), torque: torque as f32 };
}

/// Floating origin: translates every body so that the load body is back at the origin,
/// and adds the shift to [`WorldOrigin`] (in `f64`). Runs right after rapier's step, before
/// the results are written back to the ECS.
pub fn recenter_world(
    mut sets: Query<&mut RapierRigidBodySet>,
    load: Single<&RapierRigidBodyHandle, With<Load>>,
    anchors: Query<(&RapierRigidBodyHandle, &crate::arena::WorldAnchor)>,
    mut origin: ResMut<WorldOrigin>,
) {
    // With an arena the world's fixed bodies stay put (moving them each step leaves rapier's
    // broad phase behind: contacts were found centimetres late): no floating origin then.
    if !anchors.is_empty() {
        return;
    }
    let Ok(mut set) = sets.single_mut() else {
        return;
    };
    let Some(body) = set.bodies.get(load.0) else {
        return;
    };
    let shift = body.translation();
    if shift == Vec2::ZERO {
        return;
    }
    for (_, body) in set.bodies.iter_mut() {
        let t = body.translation();
        body.set_translation(t - shift, false);
    }
    origin.offset += shift.as_dvec2();
}

/// Reads the load body's pose and velocity (rapier, through bevy_rapier's writeback) into
/// [`LoadState`], in `f64` and world coordinates.
pub fn read_back_load_state(
    origin: Res<WorldOrigin>,
    load: Single<(&Transform, &Velocity, &LoadFrame, &mut LoadState), With<Load>>,
) {
    let (transform, velocity, frame, mut state) = load.into_inner();
    let wrapped = yaw_of(transform);
    // Unwrap: the new angle is the one nearest the previous.
    let theta = state.theta + wrap_angle(wrapped - state.theta);
    let body_position = origin.offset + transform.translation.truncate().as_dvec2();
    let omega = velocity.angular as f64;
    let rotation = DVec2::from_angle(theta);
    // rapier's velocity is that of the centre of mass: the origin's follows from it.
    let body_velocity = velocity.linear.as_dvec2() - omega * rotation.rotate(frame.com_in_body).perp();
    let r = rotation.rotate(frame.cg_in_body);
    *state = LoadState {
        position: body_position + r,
        theta,
        velocity: body_velocity + omega * r.perp(),
        omega,
        body_position,
        body_velocity,
    };
}

/// Stops the run at the first non-finite or out-of-bounds load state.
pub fn check_health(
    clock: Res<SimClock>,
    bounds: Res<WorldBounds>,
    load: Single<&LoadState, With<Load>>,
    mut failure: ResMut<SimFailure>,
) {
    if failure.first.is_some() {
        return;
    }
    let s = *load;
    let finite = s.position.is_finite() && s.theta.is_finite() && s.velocity.is_finite() && s.omega.is_finite();
    let step = clock.step + 1;
    if !finite {
        failure.first = Some((step, "load".into(), format!("non-finite state {s:?}")));
    } else if s.position.length() > bounds.radius {
        failure.first = Some((
            step,
            "load".into(),
            format!(
                "left the world: {:.3} m from the origin (sim.world_radius = {} m)",
                s.position.length(),
                bounds.radius
            ),
        ));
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
