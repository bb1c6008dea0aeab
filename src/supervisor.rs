//! A supervisor that steers the team along waypoints: an outside observer (an overhead
//! camera, an operator) that sees only the load's position and broadcasts a new command, as
//! the paper's operator would. The robots stay as they are: their controllers still read only
//! their own components and the broadcast target.
//!
//! Every `1 / (rate_hz dt)` steps (a whole number: validated) it reads the load CG's position
//! as it was `latency_s` ago (a whole number of steps, validated), and broadcasts a command
//! toward the current waypoint: speed `speed`, direction from that position to the waypoint.
//! A waypoint is reached when that position is within `tolerance` of it; the supervisor then
//! heads for the next, and after the last it broadcasts speed 0. It is an entity of its own
//! ([`Supervisor`]) with its own system in [`SimSystems::Supervise`].

use crate::control::{BroadcastCommand, TransportTarget};
use crate::physics::{Load, LoadState};
use crate::schedule::{SimClock, SimStep, SimSystems};
use bevy::math::DVec2;
use bevy::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// The scene's `supervisor`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum SupervisorSpec {
    /// Steer along waypoints.
    Waypoints {
        /// The waypoints, world frame, m, in order.
        points: Vec<(f64, f64)>,
        /// The speed it asks for on the way, m/s.
        speed: f64,
        /// A waypoint is reached within this distance, m.
        tolerance: f64,
        /// How often it looks and broadcasts, Hz.
        rate_hz: f64,
        /// How old the position it sees is, s.
        latency_s: f64,
    },
}

impl SupervisorSpec {
    /// The waypoints, m.
    pub fn points(&self) -> &[(f64, f64)] {
        match self {
            SupervisorSpec::Waypoints { points, .. } => points,
        }
    }

    /// The reach tolerance, m.
    pub fn tolerance(&self) -> f64 {
        match self {
            SupervisorSpec::Waypoints { tolerance, .. } => *tolerance,
        }
    }
}

/// Steps between two looks at `rate_hz` with step `dt` (s); validation requires a whole
/// number.
pub fn period_steps(rate_hz: f64, dt: f64) -> f64 {
    1.0 / (rate_hz * dt)
}

/// The supervisor: its waypoints, where it is on them, and the positions it has seen.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct Supervisor {
    /// Waypoints, world frame, m.
    pub points: Vec<DVec2>,
    /// Speed on the way, m/s.
    pub speed: f64,
    /// Reach distance, m.
    pub tolerance: f64,
    /// Steps between looks.
    pub every: u64,
    /// Steps of latency.
    pub latency: u64,
    /// The waypoint it heads for (`points.len()`: done).
    pub current: usize,
    /// The load CG's positions of the last `latency + 1` steps, oldest first.
    pub seen: VecDeque<DVec2>,
    /// Its latest broadcast and the time it was made, s.
    pub last: Option<(f64, TransportTarget)>,
}

impl Supervisor {
    /// The supervisor of a spec, for a run with step `dt` (s).
    pub fn new(spec: &SupervisorSpec, dt: f64) -> Supervisor {
        let SupervisorSpec::Waypoints { points, speed, tolerance, rate_hz, latency_s } = spec;
        Supervisor {
            points: points.iter().map(|&(x, y)| DVec2::new(x, y)).collect(),
            speed: *speed,
            tolerance: *tolerance,
            every: period_steps(*rate_hz, dt).round().max(1.0) as u64,
            latency: (latency_s / dt).round() as u64,
            current: 0,
            seen: VecDeque::new(),
            last: None,
        }
    }

    /// What it broadcasts after seeing the load at `p` (m): toward the current waypoint, or
    /// speed 0 once the last is reached (keeping the last direction). Advances past reached
    /// waypoints.
    pub fn decide(&mut self, p: DVec2, previous: TransportTarget) -> TransportTarget {
        while self.current < self.points.len() && (self.points[self.current] - p).length() <= self.tolerance {
            self.current += 1;
        }
        match self.points.get(self.current) {
            Some(w) => {
                let d = *w - p;
                TransportTarget { speed: self.speed, direction: d.y.atan2(d.x) }
            }
            None => TransportTarget { speed: 0.0, direction: previous.direction },
        }
    }
}

/// Runs the supervisor in [`SimSystems::Supervise`].
pub struct SupervisorPlugin;

impl Plugin for SupervisorPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(SimStep, supervise.in_set(SimSystems::Supervise));
    }
}

/// The supervisor's look: it reads the load's position (it is an outside observer, not a
/// robot) and writes the broadcast command.
pub fn supervise(
    clock: Res<SimClock>,
    load: Single<&LoadState, With<Load>>,
    mut supervisors: Query<&mut Supervisor>,
    mut command: ResMut<BroadcastCommand>,
) {
    for mut s in &mut supervisors {
        s.seen.push_back(load.position);
        while s.seen.len() as u64 > s.latency + 1 {
            s.seen.pop_front();
        }
        if !clock.step.is_multiple_of(s.every) {
            continue;
        }
        // Before `latency` has passed it sees the oldest position it has (the start).
        let seen = *s.seen.front().expect("pushed above");
        let next = s.decide(seen, command.0);
        if next != command.0 {
            command.0 = next;
        }
        s.last = Some((clock.time(), next));
    }
}

/// The distance from a point to a polyline, m.
pub fn distance_to_polyline(p: DVec2, line: &[DVec2]) -> f64 {
    match line {
        [] => f64::INFINITY,
        [a] => (p - *a).length(),
        _ => line
            .windows(2)
            .map(|w| {
                let (a, b) = (w[0], w[1]);
                let ab = b - a;
                let t = if ab.length_squared() > 0.0 {
                    ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (p - (a + ab * t)).length()
            })
            .fold(f64::INFINITY, f64::min),
    }
}
