//! Robots: what every robot entity carries, and one file per robot kind with its own
//! actuation (how its command becomes a force on the bodies).

mod components;
pub mod diff_drive;
mod mass;
pub mod point_mass;
pub mod spec;
pub mod wheels;

use bevy::prelude::*;

pub use components::{
    Actuator, ActuatorState, Attachment, BoundaryLayers, ForceCommand, ForceLimit, Robot, RobotKinematics,
};
pub use diff_drive::{
    ArmPivot, DiffDrive, DiffDrivePlugin, DriveLayout, TyreState, WheelTorques, Wheels, joint_mass_ratio,
};
pub use mass::TeamMass;
pub use point_mass::{PointMass, PointMassPlugin};
pub use spec::{DiffDriveSpec, GraspSpec, RobotKind, RobotSpec, Role, RolesReader, Team};

/// The robots' actuation (a team is of one kind).
pub struct RobotPlugin {
    /// The team's kind: only its systems are scheduled.
    pub kind: RobotKind,
}

impl Plugin for RobotPlugin {
    fn build(&self, app: &mut App) {
        match self.kind {
            RobotKind::PointMass => app.add_plugins(PointMassPlugin),
            RobotKind::DiffDrive => app.add_plugins(DiffDrivePlugin),
        };
    }
}
