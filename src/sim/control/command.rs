//! What a robot is told and what it commands: the broadcast command in force and each
//! robot's receiver for it ([`TransportTarget`], [`BroadcastCommand`], [`deliver_broadcast`]),
//! a law's state for telemetry, and the shared arithmetic of the point-mass laws (the norm
//! clamp, the target frame). Every law's file stands on it.

use crate::sim::robot::Robot;
use bevy::math::DVec2;
use bevy::prelude::*;

/// The broadcast command every robot receives: the target speed and direction.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TransportTarget {
    /// Desired speed `v_des`, m/s.
    pub speed: f64,
    /// Desired direction `phi`, rad, counter-clockwise from the world x axis.
    pub direction: f64,
}

/// The command in force: what the operator broadcasts to every robot (`v_des`, `phi`). It
/// belongs to the environment (a resource), not to any robot: [`deliver_broadcast`] puts it
/// into every robot's own [`TransportTarget`] (its receiver) when it changes, and telemetry
/// measures the run against it. The scene sets it; the window's panel changes it.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BroadcastCommand(pub TransportTarget);

/// Who the last command was addressed to: every robot with a receiver (`None`), or these
/// robots' only (a `SetTarget` event's `robots`).
#[derive(Component, Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Addressees(pub Option<Vec<usize>>);

/// Copies the command in force into its addressees' receivers when it changed (a test of
/// the resource's change tick here, not a run condition: a condition is a system of its own,
/// evaluated every step).
pub fn deliver_broadcast(
    experiments: Query<
        (Ref<BroadcastCommand>, &Addressees, &crate::sim::experiment::TeamMembers),
        Without<crate::sim::schedule::Sensed>,
    >,
    mut robots: Query<(&Robot, &mut TransportTarget)>,
) {
    for (command, to, team) in &experiments {
        if !command.is_changed() {
            continue;
        }
        for &e in &team.0 {
            let Ok((robot, mut target)) = robots.get_mut(e) else { continue };
            if to.0.as_ref().is_some_and(|list| !list.contains(&robot.index)) {
                continue;
            }
            if *target != command.0 {
                *target = command.0;
            }
        }
    }
}

/// A law's own state for telemetry (`robots.csv` columns the law declares, e.g. a PI law's
/// integrals), in the law's units.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct LawState(pub [f64; 2]);

/// Scales `force` down to norm `limit` when it is longer, keeping its direction (every
/// point-mass law's force limit), however long it is.
///
/// ```
/// use bevy::math::DVec2;
/// use cotransport::sim::control::clamp_norm;
/// assert_eq!(clamp_norm(DVec2::new(0.03, 0.04), 0.1), DVec2::new(0.03, 0.04));
/// assert!((clamp_norm(DVec2::new(3.0, 4.0), 0.1) - DVec2::new(0.06, 0.08)).length() < 1e-15);
/// // Its norm overflows f64, its direction does not.
/// assert_eq!(clamp_norm(DVec2::new(-1e300, 0.0), 0.1), DVec2::new(-0.1, 0.0));
/// ```
#[inline]
pub fn clamp_norm(force: DVec2, limit: f64) -> DVec2 {
    let norm = force.length();
    if norm.is_infinite() && force.is_finite() {
        // Components past 1e154 square to infinity: scale first (a finite command is never
        // made zero).
        let unit = force / force.abs().max_element();
        return unit * (limit / unit.length());
    }
    if norm > limit { force * (limit / norm) } else { force }
}

/// The two rotations of a target's frame `I_phi`: `R(-phi)` into it, `R(phi)` back out, bit
/// for bit `DVec2::from_angle(-phi)` and `DVec2::from_angle(phi)`.
///
/// A law is a pure function of one robot's measurement and its own target, so each robot
/// turns into and out of its target's frame: two `sin_cos` a robot a step. Robots hold their
/// targets each, so a loop over them cannot hoist the two out as a loop over one shared
/// target would; yet they almost always hold the same one, and the `sin_cos` were a fifth of
/// a 10,000-robot team's step. A control system keeps one frame and renews it only when the
/// next robot's direction differs ([`TargetFrame::for_direction`]): still each robot's own
/// target, the same bits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetFrame {
    direction: f64,
    /// `R(-phi)`, as `(cos, sin)` of `-phi`.
    pub to_target: DVec2,
    /// `R(phi)`, as `(cos, sin)` of `phi`.
    pub to_world: DVec2,
}

impl TargetFrame {
    /// The frame of direction `phi` (rad).
    pub fn of(phi: f64) -> TargetFrame {
        TargetFrame { direction: phi, to_target: DVec2::from_angle(-phi), to_world: DVec2::from_angle(phi) }
    }

    /// This frame if it is that of `phi` (bit for bit), else it becomes `phi`'s.
    #[inline]
    pub fn for_direction(&mut self, phi: f64) -> TargetFrame {
        if self.direction.to_bits() != phi.to_bits() {
            *self = TargetFrame::of(phi);
        }
        *self
    }
}

/// Turns a command from the target frame `I_phi` back to the world frame, `R(phi) u*`.
#[inline]
pub fn to_world(u_star: DVec2, direction: f64) -> DVec2 {
    DVec2::from_angle(direction).rotate(u_star)
}
