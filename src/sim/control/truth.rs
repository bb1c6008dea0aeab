//! A robot's sliding variables from its true state (not its sensors'), for telemetry's
//! convergence: the point-mass laws' `(s1, s2)` and the differential-drive laws' `(s_H, s_V)`.

use super::command::{TargetFrame, TransportTarget};
use super::heading_speed;
use super::sliding_mode::{self, SlidingVariables};
use crate::sim::robot::{RobotKind, RobotKinematics};
use bevy::math::DVec2;

/// A robot's two sliding variables computed from its **true** state against `target`:
/// `(s1, s2)` of (17)–(18) at a point mass's attachment point, `(s_H, s_V)` of (55) from a
/// differential-drive robot's true heading and forward speed. Telemetry judges convergence
/// on these (a controller computes its own from what its sensors tell it).
#[inline]
pub fn true_sliding_variables(kind: RobotKind, truth: &RobotKinematics, target: &TransportTarget) -> SlidingVariables {
    true_sliding_variables_in(kind, truth, target, &TargetFrame::of(target.direction))
}

/// [`true_sliding_variables`] with the target's frame already turned ([`TargetFrame`]).
#[inline]
pub fn true_sliding_variables_in(
    kind: RobotKind,
    truth: &RobotKinematics,
    target: &TransportTarget,
    frame: &TargetFrame,
) -> SlidingVariables {
    match kind {
        RobotKind::PointMass => sliding_mode::sliding_variables_in(truth.velocity, target, frame),
        RobotKind::DiffDrive => {
            let forward = DVec2::from_angle(truth.heading).dot(truth.velocity);
            heading_speed::sliding_variables(truth.heading, forward, target)
        }
    }
}
