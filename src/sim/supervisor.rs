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

use crate::sim::control::{BroadcastCommand, TransportTarget};
use crate::sim::physics::{Load, LoadState};
use crate::sim::schedule::{SimClock, SimStep, SimSystems};
use crate::sim::spec::Check;
use bevy::math::DVec2;
use bevy::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// The scene's `supervisor`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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

/// The supervisor: its waypoints, where it is on them, and the positions it has seen.
#[derive(Component, Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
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
            every: crate::sim::spec::whole_period_steps(*rate_hz, dt),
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

/// Runs the supervisor in [`SimSystems::Supervise`] (`enabled: false` for an experiment
/// without one: a system costs a step a few hundred instructions even with nothing to do).
pub struct SupervisorPlugin {
    /// Whether to schedule it.
    pub enabled: bool,
}

impl Default for SupervisorPlugin {
    fn default() -> Self {
        SupervisorPlugin { enabled: true }
    }
}

impl Plugin for SupervisorPlugin {
    fn build(&self, app: &mut App) {
        if !self.enabled {
            return;
        }
        app.add_systems(SimStep, supervise.in_set(SimSystems::Supervise));
    }
}

/// The supervisor's look: it reads the load's position (it is an outside observer, not a
/// robot) and writes the broadcast command.
pub fn supervise(
    mut experiments: Query<
        (
            &SimClock,
            &crate::sim::experiment::ExperimentLoad,
            &mut BroadcastCommand,
            &mut crate::sim::control::Addressees,
        ),
        Without<crate::sim::schedule::Sensed>,
    >,
    loads: Query<&LoadState, With<Load>>,
    mut supervisors: Query<(&crate::sim::experiment::InExperiment, &mut Supervisor)>,
) {
    for (of, mut s) in &mut supervisors {
        let Ok((clock, load, mut command, mut to)) = experiments.get_mut(of.0) else { continue };
        let Ok(load) = loads.get(load.0) else { continue };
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
            // A broadcast: it reaches every robot.
            to.0 = None;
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

/// Checks `supervisor: (...)` for a scene stepped at `dt` (s) for `duration` (s): waypoints
/// given and within range, a positive speed and tolerance, a rate whose period is a whole
/// number of steps, a latency of whole steps within the scene's duration.
pub fn validate(c: &mut Check, spec: Option<&SupervisorSpec>, dt: f64, duration: f64) {
    use crate::sim::spec::ranges::*;
    if let Some(SupervisorSpec::Waypoints { points, speed, tolerance, rate_hz, latency_s }) = spec {
        if points.is_empty() {
            c.fail("supervisor.points", "must list at least one waypoint, got none");
        }
        for (k, &(x, y)) in points.iter().enumerate() {
            c.within(format!("supervisor.points[{k}].0"), x, POSITION);
            c.within(format!("supervisor.points[{k}].1"), y, POSITION);
        }
        c.positive_within("supervisor.speed", *speed, SPEED);
        c.positive_within("supervisor.tolerance", *tolerance, (1e-6, 1e6, "m"));
        c.whole_steps("supervisor.rate_hz", *rate_hz, dt);
        if !(latency_s.is_finite() && *latency_s >= 0.0) {
            c.fail("supervisor.latency_s", format!("must be >= 0, got {latency_s}"));
        } else if dt.is_finite() && dt > 0.0 {
            let steps = latency_s / dt;
            // (Against the scene's own duration: a shorter `--steps` run just sees less.)
            if (steps - steps.round()).abs() > 1e-6 * steps.max(1.0) || *latency_s > duration {
                c.fail(
                    "supervisor.latency_s",
                    format!("must be a whole number of sim.dt = {dt} s steps within the run, got {latency_s} s"),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bevy::ecs::system::RunSystemOnce;

    /// A supervisor at `rate_hz` with `latency_s` on 0.01 s steps, the load at (0, k) m at
    /// step k, a waypoint far along +x: the direction it broadcasts tells which position it
    /// saw, `y_seen = -1000 tan(direction)`.
    fn run(rate_hz: f64, latency_s: f64, steps: u64) -> Vec<(u64, f64)> {
        let spec =
            SupervisorSpec::Waypoints { points: vec![(1000.0, 0.0)], speed: 0.1, tolerance: 0.01, rate_hz, latency_s };
        let mut world = World::new();
        let load = world.spawn((Load, LoadState::default())).id();
        let experiment = world
            .spawn((
                crate::sim::experiment::Experiment,
                crate::sim::experiment::ExperimentLoad(load),
                SimClock { step: 0, dt: 0.01 },
                BroadcastCommand(TransportTarget { speed: 0.0, direction: 0.0 }),
                crate::sim::control::Addressees::default(),
            ))
            .id();
        world.spawn((crate::sim::experiment::InExperiment(experiment), Supervisor::new(&spec, 0.01)));
        let mut looks = Vec::new();
        for k in 0..steps {
            crate::sim::experiment::component_mut::<SimClock>(&mut world).step = k;
            let mut q = world.query_filtered::<&mut LoadState, With<Load>>();
            q.single_mut(&mut world).unwrap().position = DVec2::new(0.0, k as f64);
            world.run_system_once(supervise).unwrap();
            let mut s = world.query::<&Supervisor>();
            if let Some((t, target)) = s.single(&world).unwrap().last
                && (t / 0.01).round() as u64 == k
            {
                looks.push((k, -1000.0 * target.direction.tan()));
            }
        }
        looks
    }

    #[test]
    fn it_looks_every_period_at_the_position_latency_old() {
        // 10 Hz on 0.01 s steps: every 10 steps; 0.05 s: 5 steps old (the start before that).
        let looks = run(10.0, 0.05, 41);
        let expected = [(0, 0.0), (10, 5.0), (20, 15.0), (30, 25.0), (40, 35.0)];
        assert_eq!(looks.len(), expected.len(), "{looks:?}");
        for ((k, y), (ek, ey)) in looks.iter().zip(expected) {
            assert_eq!(*k, ek);
            assert!((y - ey).abs() < 1e-9, "step {k}: saw y = {y}, expected {ey}");
        }
        // No latency, 25 Hz: every 4 steps, the position now.
        let looks = run(25.0, 0.0, 9);
        assert_eq!(looks.iter().map(|l| l.0).collect::<Vec<_>>(), [0, 4, 8]);
        assert!(looks.iter().all(|(k, y)| (y - *k as f64).abs() < 1e-9), "{looks:?}");
    }

    #[test]
    fn it_passes_reached_waypoints_and_stops_after_the_last() {
        let spec = SupervisorSpec::Waypoints {
            points: vec![(1.0, 0.0), (1.02, 0.0), (1.0, 1.0)],
            speed: 0.1,
            tolerance: 0.05,
            rate_hz: 10.0,
            latency_s: 0.0,
        };
        let mut s = Supervisor::new(&spec, 0.01);
        let heading = TransportTarget { speed: 0.1, direction: 0.3 };
        // Within 0.05 m of the first two at once: it heads straight for the third, +y.
        let next = s.decide(DVec2::new(1.0, 0.01), heading);
        assert_eq!(s.current, 2);
        assert!((next.direction - std::f64::consts::FRAC_PI_2).abs() < 1e-12 && next.speed == 0.1, "{next:?}");
        // 0.06 m from the last: not reached yet; at 0.04 m: reached, speed 0, direction kept.
        assert_eq!(s.decide(DVec2::new(1.0, 0.94), next).speed, 0.1);
        let stop = s.decide(DVec2::new(1.0, 0.96), next);
        assert_eq!((s.current, stop), (3, TransportTarget { speed: 0.0, direction: next.direction }));
    }
}
