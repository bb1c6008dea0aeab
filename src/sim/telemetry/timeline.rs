//! Telemetry of the timeline: `events.csv` (one row per event as it takes effect), how the
//! team recovered after each event, and the waypoint supervisor's metrics.
//!
//! **After an event**, until the next one (or the end of the run): `recovered_at_s`, the
//! first time after which every *working* robot's true sliding variables stay inside their
//! boundary layers to the end of that window (`null` if they never do, or if no robot works:
//! no dwell is asked for); the largest load
//! speed error `| |v| - v_des |` against the command in force (m/s); and the largest lateral
//! offset of the load CG from the desired path of the command in force (m, as
//! `max_lateral_drift_m`). Events that take effect at the same step share their window.
//!
//! **The supervisor**: the cross-track error, the distance of the load CG from the polyline
//! through its start and the waypoints (largest and root-mean-square over the run's steps, m);
//! the time each waypoint is reached (the load CG within the supervisor's tolerance of it,
//! in order); whether the last was reached; the supervisor's latest broadcast.

use super::Recorder;
use crate::sim::control::{BroadcastCommand, true_sliding_variables};
use crate::sim::events::Timeline;
use crate::sim::experiment::{ExperimentLoad, InExperiment, TeamMembers};
use crate::sim::physics::{Load, LoadState};
use crate::sim::robot::{Actuator, BoundaryLayers, Robot, RobotKinematics};
use crate::sim::schedule::SimClock;
use crate::sim::supervisor::{Supervisor, distance_to_polyline};
use bevy::math::DVec2;
use bevy::prelude::*;
use serde::Serialize;
use std::io::Write;

/// Header of `events.csv`.
pub const EVENTS_HEADER: &str = "t,event,robot,details";

/// How the team did after one event (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct EventMetrics {
    /// The event's index in the scene's `events`.
    pub index: usize,
    /// Its name (`FailRobot`, ...).
    #[serde(deserialize_with = "super::names::interned")]
    pub event: super::names::Name,
    /// The robot it addresses, if one.
    pub robot: Option<usize>,
    /// When it took effect, s.
    pub time_s: f64,
    /// First time after which every working robot stayed inside its layers to the end of the
    /// window, s; `null` if never.
    pub recovered_at_s: Option<f64>,
    /// Largest `| |v| - v_des |` in the window, m/s.
    pub max_speed_error_m_s: f64,
    /// Largest lateral offset from the desired path in the window, m.
    pub max_lateral_offset_m: f64,
    #[serde(skip)]
    from_step: u64,
    #[serde(skip)]
    last_step: u64,
    #[serde(skip)]
    last_outside: Option<u64>,
    #[serde(skip)]
    open: bool,
}

impl EventMetrics {
    fn close(&mut self, dt: f64) {
        self.open = false;
        self.recovered_at_s = match self.last_outside {
            None => Some(self.from_step as f64 * dt),
            Some(k) if k >= self.last_step => None,
            Some(k) => Some((k + 1) as f64 * dt),
        };
    }
}

/// The supervisor's metrics (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize, Default)]
pub struct SupervisorMetrics {
    /// The waypoints, m.
    pub waypoints: Vec<[f64; 2]>,
    /// When each was reached, s (`null`: not reached).
    pub reached_at_s: Vec<Option<f64>>,
    /// Whether the last waypoint was reached.
    pub last_reached: bool,
    /// Largest distance of the load CG from the polyline start -> waypoints, m.
    pub max_cross_track_m: f64,
    /// Its root mean square over the steps, m.
    pub rms_cross_track_m: f64,
    /// The supervisor's latest broadcast: time (s), speed (m/s), direction (deg).
    pub last_broadcast: Option<[f64; 3]>,
    #[serde(skip)]
    polyline: Vec<DVec2>,
    #[serde(skip)]
    logged: Option<(f64, f64)>,
    #[serde(skip)]
    sum_squares: f64,
    #[serde(skip)]
    samples: u64,
}

/// What the timeline's telemetry keeps.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TimelineMetrics {
    /// One entry per event that took effect, in order.
    pub events: Vec<EventMetrics>,
    /// The supervisor's, if the scene has one.
    pub supervisor: Option<SupervisorMetrics>,
}

/// Everything an [`EventMetrics`] holds, its running counters too (a checkpoint's).
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, PartialEq)]
struct EventMetricsState(usize, String, Option<usize>, f64, Option<f64>, f64, f64, u64, u64, Option<u64>, bool);

/// Everything a [`SupervisorMetrics`] holds, its running sums too (a checkpoint's).
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, PartialEq)]
#[allow(clippy::type_complexity)]
struct SupervisorMetricsState(
    Vec<[f64; 2]>,
    Vec<Option<f64>>,
    bool,
    f64,
    f64,
    Option<[f64; 3]>,
    Vec<DVec2>,
    Option<(f64, f64)>,
    f64,
    u64,
);

/// [`TimelineMetrics`] as a checkpoint keeps it: every field, the hidden ones too.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, PartialEq)]
pub struct TimelineMetricsState {
    events: Vec<EventMetricsState>,
    supervisor: Option<SupervisorMetricsState>,
}

impl TimelineMetrics {
    /// Its whole state (a checkpoint's).
    pub fn state(&self) -> TimelineMetricsState {
        TimelineMetricsState {
            events: self
                .events
                .iter()
                .map(|e| {
                    EventMetricsState(
                        e.index,
                        e.event.to_string(),
                        e.robot,
                        e.time_s,
                        e.recovered_at_s,
                        e.max_speed_error_m_s,
                        e.max_lateral_offset_m,
                        e.from_step,
                        e.last_step,
                        e.last_outside,
                        e.open,
                    )
                })
                .collect(),
            supervisor: self.supervisor.as_ref().map(|s| {
                SupervisorMetricsState(
                    s.waypoints.clone(),
                    s.reached_at_s.clone(),
                    s.last_reached,
                    s.max_cross_track_m,
                    s.rms_cross_track_m,
                    s.last_broadcast,
                    s.polyline.clone(),
                    s.logged,
                    s.sum_squares,
                    s.samples,
                )
            }),
        }
    }

    /// The metrics of a state ([`Self::state`]); an event name this build does not know is an
    /// error.
    pub fn from_state(state: TimelineMetricsState) -> Result<TimelineMetrics, String> {
        let mut events = Vec::new();
        for EventMetricsState(index, name, robot, time_s, recovered_at_s, speed, lateral, from, last, outside, open) in
            state.events
        {
            let event = crate::sim::events::EventSpec::NAMES
                .iter()
                .find(|n| **n == name)
                .ok_or_else(|| format!("unknown event {name:?} in the timeline's metrics"))?;
            events.push(EventMetrics {
                index,
                event,
                robot,
                time_s,
                recovered_at_s,
                max_speed_error_m_s: speed,
                max_lateral_offset_m: lateral,
                from_step: from,
                last_step: last,
                last_outside: outside,
                open,
            });
        }
        let supervisor = state.supervisor.map(
            |SupervisorMetricsState(
                waypoints,
                reached_at_s,
                last_reached,
                max,
                rms,
                last_broadcast,
                polyline,
                logged,
                sum,
                n,
            )| {
                SupervisorMetrics {
                    waypoints,
                    reached_at_s,
                    last_reached,
                    max_cross_track_m: max,
                    rms_cross_track_m: rms,
                    last_broadcast,
                    polyline,
                    logged,
                    sum_squares: sum,
                    samples: n,
                }
            },
        );
        Ok(TimelineMetrics { events, supervisor })
    }

    /// The event metrics with the windows still open closed at the last observed step.
    pub fn finished(&self, dt: f64) -> Vec<EventMetrics> {
        let mut out = self.events.clone();
        for e in out.iter_mut().filter(|e| e.open) {
            e.close(dt);
        }
        out
    }
}

/// Decimals that tell two steps of `dt` (s) apart, for event times.
fn step_decimals(dt: f64) -> usize {
    // The fewest decimals that write every multiple of dt exactly (0.0025 s: 4), at most 9.
    (0..9).find(|&d| ((dt * 10f64.powi(d as i32)).round() - dt * 10f64.powi(d as i32)).abs() < 1e-9).unwrap_or(9)
}

type EventRobot<'a> = (&'a Robot, &'a RobotKinematics, &'a BoundaryLayers, &'a Actuator);

/// An experiment as [`record_events`] reads it (its grasps' log, for the grasps that broke).
type EventExperiment<'a> = (
    (&'a SimClock, &'a Timeline, &'a BroadcastCommand, &'a mut Recorder, &'a ExperimentLoad, &'a TeamMembers),
    Option<&'a crate::sim::grasp::GraspLog>,
);

/// Writes `events.csv`'s rows and updates the metrics after each event.
pub fn record_events(
    mut experiments: Query<EventExperiment>,
    loads: Query<&LoadState, With<Load>>,
    robots: Query<EventRobot>,
) {
    for ((clock, timeline, command, mut recorder, load, team), grasps) in &mut experiments {
        let Ok(load) = loads.get(load.0) else { continue };
        if let Some(log) = grasps {
            broken_grasps(clock, log, &mut recorder);
        }
        let team = team.0.iter().filter_map(|&e| robots.get(e).ok());
        events_of(clock, timeline, command, &mut recorder, load, team);
    }
}

/// [`record_events`] of one experiment.
fn events_of<'a>(
    clock: &SimClock,
    timeline: &Timeline,
    command: &BroadcastCommand,
    recorder: &mut Recorder,
    load: &LoadState,
    robots: impl Iterator<Item = EventRobot<'a>> + Clone,
) {
    let step = clock.step;
    let dt = clock.dt;
    // Only those applied at this very step: the final observation repeats the last step's
    // state without applying events, and must not record them again.
    let applied: Vec<_> = timeline.applied.iter().filter(|a| a.step == step).collect();
    if !applied.is_empty() {
        for e in recorder.timeline.events.iter_mut().filter(|e| e.open) {
            e.close(dt);
        }
        for a in &applied {
            recorder.timeline.events.push(EventMetrics {
                index: a.index,
                event: a.event.name(),
                robot: a.event.robot(),
                time_s: step as f64 * dt,
                recovered_at_s: None,
                max_speed_error_m_s: 0.0,
                max_lateral_offset_m: 0.0,
                from_step: step,
                last_step: step,
                last_outside: None,
                open: true,
            });
        }
        if let Some(out) = recorder.output.as_mut() {
            let t = step as f64 * dt;
            let d = step_decimals(dt);
            out.write_events(|w| {
                for a in &applied {
                    let robot = a.event.robot().map(|r| r.to_string()).unwrap_or_default();
                    let details = a.outcome.clone().unwrap_or_else(|| a.event.details());
                    writeln!(w, "{t:.d$},{},{robot},\"{}\"", a.event.name(), details.replace('"', "'"))?;
                }
                Ok(())
            });
        }
    }
    if !recorder.timeline.events.iter().any(|e| e.open) {
        return;
    }
    let c = command.0;
    // A team with no working robot cannot recover: that counts as outside.
    let working = robots.clone().any(|(.., actuator)| actuator.working());
    let outside = !working
        || robots.clone().any(|(robot, truth, layers, actuator)| {
            let s = true_sliding_variables(robot.kind, truth, &c);
            actuator.working() && (s.s1.abs() >= layers.0[0] || s.s2.abs() >= layers.0[1])
        });
    let speed_error = (load.velocity.length() - c.speed).abs();
    let m = &recorder.metrics;
    let offset = DVec2::from_angle(c.direction).perp_dot(load.position - m.segment_start).abs();
    for e in recorder.timeline.events.iter_mut().filter(|e| e.open) {
        e.last_step = step;
        if outside {
            e.last_outside = Some(step);
        }
        e.max_speed_error_m_s = e.max_speed_error_m_s.max(speed_error);
        e.max_lateral_offset_m = e.max_lateral_offset_m.max(offset);
    }
}

/// `events.csv`'s rows of the grasps that broke in the step that ended now (`GraspBroken`,
/// with the force that broke it, N).
fn broken_grasps(clock: &SimClock, log: &crate::sim::grasp::GraspLog, recorder: &mut Recorder) {
    let step = clock.step;
    let Some(out) = recorder.output.as_mut() else { return };
    let broken = log.broken.iter().rev().take_while(|b| b.0 >= step).filter(|b| b.0 == step);
    let mut rows: Vec<_> = broken.collect();
    if rows.is_empty() {
        return;
    }
    rows.reverse();
    let (t, d) = (step as f64 * clock.dt, step_decimals(clock.dt));
    out.write_events(|w| {
        for (_, robot, f) in &rows {
            writeln!(w, "{t:.d$},GraspBroken,{robot},\"force ({:.6}, {:.6}) N, |F| {:.6} N\"", f.x, f.y, f.length())?;
        }
        Ok(())
    });
}

/// Updates the supervisor's metrics.
pub fn record_supervisor(
    mut experiments: Query<(&SimClock, &mut Recorder, &ExperimentLoad)>,
    loads: Query<&LoadState, With<Load>>,
    supervisors: Query<(&InExperiment, &Supervisor)>,
) {
    for (of, s) in &supervisors {
        let Ok((clock, mut recorder, load)) = experiments.get_mut(of.0) else { continue };
        let Ok(load) = loads.get(load.0) else { continue };
        supervisor_of(clock, &mut recorder, load, s);
    }
}

/// [`record_supervisor`] of one experiment's supervisor.
fn supervisor_of(clock: &SimClock, recorder: &mut Recorder, load: &LoadState, s: &Supervisor) {
    let p = load.position;
    let m = recorder.timeline.supervisor.get_or_insert_with(|| {
        let mut polyline = vec![p];
        polyline.extend(&s.points);
        SupervisorMetrics {
            waypoints: s.points.iter().map(|w| [w.x, w.y]).collect(),
            reached_at_s: vec![None; s.points.len()],
            polyline,
            ..SupervisorMetrics::default()
        }
    });
    let d = distance_to_polyline(p, &m.polyline);
    m.max_cross_track_m = m.max_cross_track_m.max(d);
    m.sum_squares += d * d;
    m.samples += 1;
    m.rms_cross_track_m = (m.sum_squares / m.samples as f64).sqrt();
    if let Some(next) = m.reached_at_s.iter().position(|r| r.is_none())
        && (p - s.points[next]).length() <= s.tolerance
    {
        m.reached_at_s[next] = Some(clock.time());
    }
    m.last_reached = m.reached_at_s.last().is_some_and(|r| r.is_some());
    m.last_broadcast = s.last.map(|(t, c)| [t, c.speed, crate::sim::telemetry::degrees(c.direction)]);
    // Its broadcasts in events.csv, when they differ from the one logged last.
    if let Some((t, c)) = s.last
        && t == clock.time()
        && m.logged != Some((c.speed, c.direction))
    {
        m.logged = Some((c.speed, c.direction));
        let d = step_decimals(clock.dt);
        if let Some(out) = recorder.output.as_mut() {
            out.write_events(|w| {
                writeln!(
                    w,
                    "{t:.d$},Supervisor,,\"speed {} m/s, direction {} deg\"",
                    c.speed,
                    crate::sim::telemetry::degrees(c.direction)
                )
            });
        }
    }
}
