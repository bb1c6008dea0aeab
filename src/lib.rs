//! # cotransport
//!
//! A simulator of decentralized sliding-mode control for collective payload transport: a
//! team of robots grasps one load, each robot measures only its own velocity and heading
//! and knows only the target speed and direction, and every robot runs the same
//! controller; the load must move at the target speed in the target direction.
//!
//! Built on Bevy's ECS (robots, the load and sensors are entities; one plugin per domain)
//! and rapier (the load and its attached robots as one rigid body). The paper it implements
//! is restated, with its equation numbers, in `shared/paper/NOTES.md`.
//!
//! One step of the fixed schedule [`schedule::SimStep`]:
//! `Events -> Supervise -> Broadcast -> Sense -> Control -> Record -> Actuate -> Physics -> Advance`.

pub mod lifecycle;
pub mod oracle;
pub mod run;
pub mod scene;
pub mod sim;
pub mod tools;
pub mod viz;

use bevy::app::{PluginGroup, PluginGroupBuilder};
use sim::{arena, control, events, physics, radio, robot, schedule, sensors, supervisor, telemetry};

/// The simulation's plugins, in the order of their domains.
pub struct CotransportPlugins {
    /// Step length, s.
    pub dt: f64,
    /// See [`physics::WorldBounds`], m.
    pub world_radius: f64,
    /// rapier's solver iterations (see [`physics::PhysicsPlugin`]).
    pub solver_iterations: usize,
    /// rapier's Gauss–Seidel iterations per solver iteration (see [`physics::joint_pgs_iterations`]).
    pub pgs_iterations: usize,
    /// The team's kind: only its sensing and actuation systems are scheduled.
    pub kind: scene::RobotKind,
    /// The team's law: only its control systems are scheduled.
    pub controller: scene::ControllerSpec,
}

impl CotransportPlugins {
    /// The plugins configured for a scene.
    pub fn for_scene(scene: &scene::Scene) -> Self {
        // Contacts and joints need the solver's iterations; a lone body in open space does not.
        let solver_iterations = match scene.robot_kind() {
            scene::RobotKind::PointMass if scene.arena.is_none() => 1,
            _ => 4,
        };
        // Point masses are one body with the load: no joint to converge.
        let pgs_iterations = match scene.robot_kind() {
            scene::RobotKind::PointMass => 1,
            scene::RobotKind::DiffDrive => physics::joint_pgs_iterations(physics::joint_mass_ratio(scene)),
        };
        CotransportPlugins {
            dt: scene.sim.dt,
            world_radius: scene.sim.world_radius,
            solver_iterations,
            pgs_iterations,
            kind: scene.robot_kind(),
            controller: scene.controller.clone(),
        }
    }
}

impl PluginGroup for CotransportPlugins {
    fn build(self) -> PluginGroupBuilder {
        PluginGroupBuilder::start::<Self>()
            .add(schedule::SchedulePlugin { dt: self.dt })
            .add(scene::ScenePlugin)
            .add(physics::PhysicsPlugin {
                dt: self.dt,
                world_radius: self.world_radius,
                solver_iterations: self.solver_iterations,
                pgs_iterations: self.pgs_iterations,
            })
            .add(arena::ArenaPlugin)
            .add(events::EventsPlugin)
            .add(supervisor::SupervisorPlugin)
            .add(robot::RobotPlugin { kind: self.kind })
            .add(sensors::SensorPlugin { kind: self.kind })
            .add(radio::RadioPlugin)
            .add(control::ControlPlugin { controller: self.controller })
            .add(telemetry::TelemetryPlugin)
    }
}

/// The types most users need.
pub mod prelude {
    pub use crate::run::app::{Simulation, build_app};
    pub use crate::scene::Scene;
    pub use crate::sim::control::{ForceCommand, SlidingModeGains, SlidingVariables, TransportTarget};
    pub use crate::sim::physics::{Load, LoadState};
    pub use crate::sim::robot::{Attachment, Robot};
    pub use crate::sim::schedule::{SimStep, SimSystems};
    pub use crate::sim::sensors::{HeadingSensor, VelocitySensor};
    pub use crate::sim::telemetry::Summary;
}
