//! The simulation's plugins for one scene: each domain's plugin configured from the parts of
//! the scene it needs (never the scene itself), in the order of their domains.

use crate::scene;
use crate::sim::{
    arena, control, events, goal, grasp, physics, radio, robot, schedule, sensors, supervisor, telemetry,
};
use bevy::app::{PluginGroup, PluginGroupBuilder};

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
    /// The experiment has events (else the timeline's systems are left out).
    pub events: bool,
    /// It has a supervisor.
    pub supervisor: bool,
    /// Its robots have bearings of their own (the radio's systems).
    pub bearings: bool,
    /// Some robot's grasp can break (`events.csv` records it, even without events).
    pub grasps_break: bool,
    /// Some robot's grasp is compliant (the springs' system).
    pub springs: bool,
    /// The load rubs on the floor (the friction's system).
    pub ground_friction: bool,
    /// The robots have cameras (the vision's system).
    pub vision: bool,
    /// The experiment has a goal (its progress is kept).
    pub goal: bool,
}

impl CotransportPlugins {
    /// The plugins configured for a scene.
    pub fn for_scene(scene: &scene::Scene) -> Self {
        // Contacts and joints need the solver's iterations; a lone body in open space does not.
        let team = scene.team();
        let jointed = (0..scene.robots.len()).any(|i| team.jointed(i));
        let solver_iterations = match scene.robot_kind() {
            scene::RobotKind::PointMass if scene.arena.is_none() && !jointed => 1,
            _ => 4,
        };
        // Rigidly held point masses are one body with the load: no joint to converge.
        let pgs_iterations = if jointed { physics::joint_pgs_iterations(robot::joint_mass_ratio(scene)) } else { 1 };
        CotransportPlugins {
            dt: scene.sim.dt,
            world_radius: scene.sim.world_radius,
            solver_iterations,
            pgs_iterations,
            kind: scene.robot_kind(),
            controller: scene.controller.clone(),
            events: !scene.events.is_empty(),
            supervisor: scene.supervisor.is_some(),
            bearings: scene.bearing.is_some(),
            grasps_break: scene.robots.iter().any(|r| r.breaks_at_n.is_some()),
            springs: scene.robots.iter().any(|r| r.grasp != crate::sim::robot::GraspSpec::Rigid),
            ground_friction: scene.load.ground_friction.is_some(),
            vision: scene.vision.is_some(),
            goal: scene.goal.is_some(),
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
                ground_friction: self.ground_friction,
            })
            .add(arena::ArenaPlugin)
            .add(events::EventsPlugin { enabled: self.events })
            .add(supervisor::SupervisorPlugin { enabled: self.supervisor })
            .add(robot::RobotPlugin { kind: self.kind })
            .add(sensors::SensorPlugin { kind: self.kind, vision: self.vision })
            .add(radio::RadioPlugin { enabled: self.bearings })
            .add(control::ControlPlugin { controller: self.controller })
            .add(grasp::GraspPlugin { events: self.events, springs: self.springs, breaks: self.grasps_break })
            .add(goal::GoalPlugin { enabled: self.goal })
            .add(telemetry::TelemetryPlugin { events: self.events || self.grasps_break, supervisor: self.supervisor })
    }
}
