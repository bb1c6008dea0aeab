//! The components every robot has, whatever its kind: its index and kind, its attachment,
//! its actuator and command, its force limit, its boundary layers and its true kinematics.

use super::spec::RobotKind;
use bevy::math::DVec2;
use bevy::prelude::*;

/// A point-mass robot's actuator limit: the largest force it can apply, N (its law clamps its
/// command to it).
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ForceLimit(pub f64);

/// The force a point-mass robot commands at its attachment point, world frame, N: what its
/// law writes and its actuator applies.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct ForceCommand(pub DVec2);

/// A robot of the team: its index in the scene (`robots[i]`) and its kind.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Robot {
    /// Index in the scene's `robots` list.
    pub index: usize,
    /// Kind, as in the scene.
    pub kind: RobotKind,
}

/// Where a robot grasps the load.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Attachment {
    /// The attachment point `r_i^B` in the load frame (origin at the load's CG), m.
    pub in_load: DVec2,
    /// The same point in the rapier body frame (origin at the initial composite CG), m.
    pub in_body: DVec2,
}

/// What a robot's actuator does with its controller's command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum ActuatorState {
    /// It applies the command.
    #[default]
    Working,
    /// It applies nothing, whatever the controller commands (sensors and mass stay).
    Failed,
    /// It repeats the command of its last healthy step, forever.
    Stuck,
}

/// A robot's actuator: its state and the command it applied last while working.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Actuator {
    /// Working, failed or stuck.
    pub state: ActuatorState,
    /// The last command applied while working: a point mass's force (N, world frame) or a
    /// differential-drive robot's wheel torques (right, left; N m).
    pub held: [f64; 2],
}

impl Actuator {
    /// Whether it applies its controller's command.
    pub fn working(&self) -> bool {
        self.state == ActuatorState::Working
    }

    /// The command to apply this step given the controller's `command`: the command itself
    /// (kept as the last healthy one), the held one when stuck, zero when failed.
    pub fn actuate(&mut self, command: [f64; 2]) -> [f64; 2] {
        match self.state {
            ActuatorState::Working => {
                self.held = command;
                command
            }
            ActuatorState::Stuck => self.held,
            ActuatorState::Failed => [0.0; 2],
        }
    }
}

/// The boundary layers of the robot's two sliding variables (for telemetry: whether it
/// has converged), m/s or rad as the controller's variables are.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoundaryLayers(pub [f64; 2]);

/// The robot's true pose and velocity (for telemetry and drawing; no controller reads it).
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct RobotKinematics {
    /// Centre, world frame, m.
    pub position: DVec2,
    /// Centre velocity, world frame, m/s.
    pub velocity: DVec2,
    /// Heading, unwrapped, rad.
    pub heading: f64,
}
