//! Experiments on a timeline: robot failures, pushes, payload changes and new commands, each
//! a line in a scene's `events`, applied at a given time in batch runs, trials, sweeps and the
//! window alike.
//!
//! # Semantics
//! - An event takes effect at the first step `k` with `k dt >= at - dt/2` ([`event_step`]);
//!   the commands computed at that step already see it (events are applied in
//!   [`SimSystems::Events`], the first set of a step).
//! - `FailRobot`: the robot's actuator gives no force (or torque) from then on; its sensors
//!   and its mass stay. `StuckRobot`: its actuator repeats the command it computed at its last
//!   healthy step, forever. `RecoverRobot`: it works again (from failed or stuck).
//! - `SetTarget`: a new command in force ([`BroadcastCommand`]), delivered to every robot's
//!   receiver or, with `robots: [..]`, to those robots' only ([`crate::sim::control::Addressees`]).
//! - `Push`: a world-frame force (N) at a load-frame point (m), on the steps whose `t_k` lie in
//!   `[at, at + duration)` with the same rounding (a push may act on no step when its window
//!   holds no step time).
//! - `AddMass`: a point mass (kg) put rigidly on the load at a load-frame point (m), moving
//!   with the load: the body's mass, centre of mass and inertia change, and the velocity of
//!   every point of the load is continuous across the event.
//! - `SensorBias`: a differential-drive robot's compass reads a constant error (deg) from then
//!   on (0 removes it).

pub mod spec;

pub use spec::{EventSpec, TimedEvent};

use crate::sim::control::{BroadcastCommand, TransportTarget};
use crate::sim::experiment::{ExperimentLoad, TeamMembers};
use crate::sim::physics::Polygon;
use crate::sim::physics::energy::{BodyMass, EnergyBudget};
use crate::sim::physics::load::ATTACH_TOLERANCE_M;
use crate::sim::physics::{Load, LoadFrame, LoadState, LoadWrench};
use crate::sim::robot::{Actuator, ActuatorState, Robot};
use crate::sim::robot::{RobotKind, Role, RolesReader, Team};
use crate::sim::schedule::{SimClock, SimStep, SimSystems};
use crate::sim::sensors::CompassBias;
use crate::sim::spec::Check;
use bevy::math::DVec2;
use bevy::prelude::*;
use bevy_rapier2d::prelude::{AdditionalMassProperties, MassProperties, Velocity};

/// The first step at which an event at `at` (s) takes effect with step `dt` (s): the first
/// `k` with `k dt >= at - dt/2`.
pub fn event_step(at: f64, dt: f64) -> u64 {
    (at / dt - 0.5).ceil().max(0.0) as u64
}

/// A push in progress: the steps it acts on, `[from, until)`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ActivePush {
    /// First step, inclusive.
    pub from: u64,
    /// Last step, exclusive.
    pub until: u64,
    /// World-frame force, N.
    pub force: DVec2,
    /// Load-frame point, m.
    pub point: DVec2,
}

/// An event that has taken effect (for telemetry: `events.csv` and the summary's metrics).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AppliedEvent {
    /// Its index in the scene's `events`.
    pub index: usize,
    /// The step it took effect at.
    pub step: u64,
    /// What it was.
    pub event: EventSpec,
    /// What came of it, when the event's own parameters do not say (a `Grasp` refused: why),
    /// written to `events.csv` in place of them.
    pub outcome: Option<String>,
}

/// The scene's timeline, in the order events take effect (ties in scene order).
#[derive(Component, Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Timeline {
    /// `(step, index in the scene, the event)`, sorted.
    pub events: Vec<(u64, usize, TimedEvent)>,
    /// The next event to apply.
    pub next: usize,
    /// Pushes that have started.
    pub pushes: Vec<ActivePush>,
    /// Events applied at the current step (telemetry drains them).
    pub applied: Vec<AppliedEvent>,
}

impl Timeline {
    /// The timeline of a scene's events with step `dt` (s).
    pub fn new(events: &[TimedEvent], dt: f64) -> Timeline {
        let mut list: Vec<(u64, usize, TimedEvent)> =
            events.iter().enumerate().map(|(i, e)| (event_step(e.at, dt), i, e.clone())).collect();
        list.sort_by_key(|e| (e.0, e.1));
        Timeline { events: list, ..Timeline::default() }
    }
}

/// The mass the load's body carries besides the load itself (its point-mass robots and any
/// added masses), in `f64`: what rapier's `AdditionalMassProperties` is made from.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CarriedMass {
    /// kg
    pub mass: f64,
    /// Its centre of mass, body frame, m.
    pub com: DVec2,
    /// Its inertia about `com`, kg m².
    pub inertia: f64,
}

impl CarriedMass {
    /// This and a point mass `m` (kg) at `q` (body frame, m).
    pub fn with_point(self, m: f64, q: DVec2) -> CarriedMass {
        let mass = self.mass + m;
        let com = (self.com * self.mass + q * m) / mass;
        let inertia = self.inertia + self.mass * (self.com - com).length_squared() + m * (q - com).length_squared();
        CarriedMass { mass, com, inertia }
    }

    /// As rapier takes it.
    pub fn rapier(&self) -> AdditionalMassProperties {
        AdditionalMassProperties::MassProperties(MassProperties {
            local_center_of_mass: self.com.as_vec2(),
            mass: self.mass as f32,
            principal_inertia: self.inertia as f32,
        })
    }
}

/// Applies the timeline in [`SimSystems::Events`] (`enabled: false` for an experiment with
/// no events: its systems are left out).
pub struct EventsPlugin {
    /// Whether to schedule the timeline's systems.
    pub enabled: bool,
}

impl Default for EventsPlugin {
    fn default() -> Self {
        EventsPlugin { enabled: true }
    }
}

impl Plugin for EventsPlugin {
    fn build(&self, app: &mut App) {
        app.register_required_components::<crate::sim::experiment::Experiment, Timeline>();
        if !self.enabled {
            return;
        }
        app.add_systems(SimStep, apply_events.in_set(SimSystems::Events))
            .add_systems(SimStep, apply_pushes.in_set(crate::sim::physics::ActuateSystems::Outside));
    }
}

type LoadBody<'a> = (
    &'a mut LoadFrame,
    &'a LoadState,
    &'a mut CarriedMass,
    &'a mut AdditionalMassProperties,
    &'a mut BodyMass,
    &'a mut Velocity,
);

/// Applies the events that take effect at this step.
pub fn apply_events(
    mut experiments: Query<EventExperiment, Without<crate::sim::schedule::Sensed>>,
    mut robots: Query<EventRobot<'static>>,
    mut loads: Query<LoadBody, With<Load>>,
) {
    for (clock, mut timeline, mut command, mut addressees, mut budget, load, team) in &mut experiments {
        let Ok(load) = loads.get_mut(load.0) else { continue };
        let mut team = Members { list: &team.0, robots: &mut robots };
        let experiment = (&mut *timeline, &mut command.0, &mut addressees.0, &mut *budget);
        events_of(clock, experiment, &mut team, load);
    }
}

type EventExperiment<'a> = (
    &'a SimClock,
    &'a mut Timeline,
    &'a mut BroadcastCommand,
    &'a mut crate::sim::control::Addressees,
    &'a mut EnergyBudget,
    &'a ExperimentLoad,
    &'a TeamMembers,
);

/// The load's body as [`apply_events`] gets it (changed only when an event changes it).
type LoadItem<'w> = (
    Mut<'w, LoadFrame>,
    &'w LoadState,
    Mut<'w, CarriedMass>,
    Mut<'w, AdditionalMassProperties>,
    Mut<'w, BodyMass>,
    Mut<'w, Velocity>,
);

type EventRobot<'a> = (&'a Robot, &'a mut Actuator, Option<&'a mut CompassBias>);

/// One experiment's robots, reached through its member list.
struct Members<'l, 'q, 'w, 's> {
    list: &'l [Entity],
    robots: &'q mut Query<'w, 's, EventRobot<'static>>,
}

impl Members<'_, '_, '_, '_> {
    /// Runs `f` on the robot of index `i`.
    fn with(&mut self, i: usize, mut f: impl FnMut(Mut<Actuator>, Option<Mut<CompassBias>>)) {
        for &e in self.list {
            if let Ok((r, a, bias)) = self.robots.get_mut(e)
                && r.index == i
            {
                f(a, bias);
            }
        }
    }
}

/// [`apply_events`] of one experiment: its timeline, command in force, addressees and energy
/// budget, its team and its load.
fn events_of(
    clock: &SimClock,
    experiment: (&mut Timeline, &mut TransportTarget, &mut Option<Vec<usize>>, &mut EnergyBudget),
    robots: &mut Members,
    load: LoadItem,
) {
    let (timeline, command, addressees, budget) = experiment;
    let mut load = Some(load);
    timeline.applied.clear();
    while let Some((step, index, TimedEvent { at, event })) = timeline.events.get(timeline.next).cloned() {
        if step > clock.step {
            break;
        }
        timeline.next += 1;
        let set = |robots: &mut Members, i: usize, state: ActuatorState| robots.with(i, |mut a, _| a.state = state);
        match event {
            EventSpec::FailRobot { robot: i } => set(robots, i, ActuatorState::Failed),
            EventSpec::StuckRobot { robot: i } => set(robots, i, ActuatorState::Stuck),
            EventSpec::RecoverRobot { robot: i } => set(robots, i, ActuatorState::Working),
            EventSpec::SensorBias { robot: i, heading_deg } => robots.with(i, |_, bias| {
                if let Some(mut bias) = bias {
                    bias.0 = heading_deg.to_radians();
                }
            }),
            EventSpec::SetTarget { speed, direction_deg, robots: ref to } => {
                *command = TransportTarget { speed, direction: direction_deg.to_radians() };
                *addressees = to.clone();
            }
            EventSpec::Push { force, point, duration } => {
                // The steps with t_k in [at, at + duration), rounded as the start is.
                let until = event_step(at + duration, clock.dt);
                let (f, p) = (DVec2::new(force.0, force.1), DVec2::new(point.0, point.1));
                timeline.pushes.push(ActivePush { from: step, until, force: f, point: p });
            }
            // The grasp's own system lets go and takes hold (`sim::grasp`), right after this one.
            EventSpec::Release { .. } | EventSpec::Grasp { .. } => {}
            EventSpec::AddMass { mass, point } => {
                if let Some((frame, state, carried, rapier, body, velocity)) = load.as_mut() {
                    let p = DVec2::new(point.0, point.1);
                    let parts = (&mut **frame, *state, &mut **carried, &mut **rapier, &mut **body, &mut **velocity);
                    add_mass(parts, mass, p, budget);
                }
            }
        }
        timeline.applied.push(AppliedEvent { index, step, event, outcome: None });
    }
}

/// Puts a point mass `m` (kg) at the load-frame point `p` (m) on the load's body, moving with
/// it: the carried mass, the body's mass and inertia about its new centre of mass change, and
/// the new centre of mass gets the velocity that point had, so that every point of the load
/// keeps its velocity. The kinetic energy the mass brings is credited to the energy budget.
fn add_mass(body: LoadBody, m: f64, p: DVec2, budget: &mut EnergyBudget) {
    let (frame, state, carried, rapier, mass, velocity) = body;
    let q = p + frame.cg_in_body;
    let old_com = frame.com_in_body;
    let rotation = DVec2::from_angle(state.theta);
    let (v_old, w) = (velocity.linear.as_dvec2(), velocity.angular as f64);
    let energy_before = 0.5 * (mass.mass * v_old.length_squared() + mass.inertia * w * w);
    *carried = carried.with_point(m, q);
    *rapier = carried.rapier();
    let new_com = (frame.cg_in_body * frame.load_mass + carried.com * carried.mass) / (frame.load_mass + carried.mass);
    frame.com_in_body = new_com;
    let inertia = mass.inertia + mass.mass * (old_com - new_com).length_squared() + m * (q - new_com).length_squared();
    *mass = BodyMass { mass: mass.mass + m, inertia };
    let v_new = v_old + w * rotation.rotate(new_com - old_com).perp();
    velocity.linear = v_new.as_vec2();
    let energy_after = 0.5 * (mass.mass * v_new.length_squared() + mass.inertia * w * w);
    budget.credit(energy_after - energy_before);
}

/// Adds every push in progress to the load's wrench.
pub fn apply_pushes(
    mut experiments: Query<(&SimClock, &mut Timeline, &ExperimentLoad)>,
    mut loads: Query<(&LoadState, &LoadFrame, &mut LoadWrench), With<Load>>,
) {
    for (clock, mut timeline, load) in &mut experiments {
        let k = clock.step;
        timeline.pushes.retain(|p| p.until > k);
        if timeline.pushes.is_empty() {
            continue;
        }
        let Ok((state, frame, mut wrench)) = loads.get_mut(load.0) else { continue };
        let rotation = DVec2::from_angle(state.theta);
        for push in timeline.pushes.iter().filter(|p| p.from <= k) {
            wrench.add_at(push.force, rotation.rotate(push.point + frame.cg_in_body));
        }
    }
}

/// The run the events are checked against: its step (s), its length in steps, and whether
/// that length was given (`--steps`) or is the scene's own duration.
#[derive(Debug, Clone, Copy)]
pub struct RunLength {
    /// Step, s.
    pub dt: f64,
    /// Steps the run takes.
    pub steps: u64,
    /// The length was given with the run (`--steps`), not the scene's duration.
    pub given: bool,
}

/// Checks `events: [...]` of a team under `law`, on a load with this outline (when usable),
/// for the run `run`: robot indices in range, times within the run (none at or after its end
/// when it is the scene's own duration: with `--steps` a later event is announced instead),
/// values within their ranges, points on the load, `SetTarget`s that reach a robot,
/// `SensorBias` for differential-drive teams.
pub fn validate(
    c: &mut Check,
    events: &[TimedEvent],
    team: Team<'_>,
    law: RolesReader<'_>,
    outline: Option<&Polygon>,
    run: RunLength,
) {
    use crate::sim::spec::ranges::*;
    let (dt, run_steps, steps_given) = (run.dt, run.steps, run.given);
    let n = team.robots.len();
    for (i, e) in events.iter().enumerate() {
        let p = |f: &str| format!("events[{i}].{f}");
        if !e.at.is_finite() {
            c.fail(p("at"), format!("must be a finite number, got {}", e.at));
        } else if e.at < 0.0 {
            c.fail(p("at"), format!("must be >= 0 s, got {}", e.at));
        } else if e.at > DURATION.1 {
            c.fail(p("at"), format!("must be at most {} s, got {}", DURATION.1, e.at));
        } else if !steps_given && dt > 0.0 && run_steps > 0 && event_step(e.at, dt) >= run_steps {
            // It would take effect at step N (the final state, which no step advances from)
            // or after: the run ends first.
            let end = run_steps as f64 * dt;
            c.fail(
                p("at"),
                format!(
                    "{} s falls at or after the run's end ({run_steps} steps of {dt} s = sim.duration {end} s; it would take effect at step {}, the first with k dt >= at - dt/2): give a time before {} s, or a longer duration",
                    e.at,
                    event_step(e.at, dt),
                    end - dt / 2.0
                ),
            );
        }
        if let Some(r) = e.event.robot()
            && r >= n
        {
            c.fail(p("event.robot"), format!("{r} is out of range ({n} robots)"));
        }
        let point = |c: &mut Check, (x, y): (f64, f64)| {
            if !(x.is_finite() && y.is_finite()) {
                c.fail(p("event.point"), format!("must be finite, got ({x}, {y})"));
            } else if let Some(poly) = outline
                && !crate::sim::physics::load::inside(team.load, poly, (x, y))
            {
                c.fail(
                    p("event.point"),
                    format!("({x}, {y}) m lies outside the load's shape (by more than {ATTACH_TOLERANCE_M} m)"),
                );
            }
        };
        match e.event {
            EventSpec::SetTarget { speed, direction_deg, ref robots } => {
                c.non_negative_within(p("event.speed"), speed, SPEED);
                c.within(p("event.direction_deg"), direction_deg, ANGLE_DEG);
                // It becomes the command the run is measured against: it must reach a robot.
                if robots.as_ref().is_some_and(|r| r.is_empty()) {
                    c.fail(
                        p("event.robots"),
                        "names no robot: the command would reach none, yet the run would be measured against it",
                    );
                }
                for (k, &r) in robots.iter().flatten().enumerate() {
                    if r >= n {
                        c.fail(p(&format!("event.robots[{k}]")), format!("{r} is out of range ({n} robots)"));
                    } else if law.reads_roles && team.robots[r].role == Role::Follower {
                        c.fail(
                            p(&format!("event.robots[{k}]")),
                            format!(
                                "robot {r} is a Follower: under {} it has no receiver, the command cannot reach it",
                                law.variant
                            ),
                        );
                    }
                }
            }
            EventSpec::Push { force, point: at, duration } => {
                c.within(p("event.force.0"), force.0, (-FORCE.1, FORCE.1, "N"));
                c.within(p("event.force.1"), force.1, (-FORCE.1, FORCE.1, "N"));
                point(c, at);
                c.positive_within(p("event.duration"), duration, DURATION);
            }
            EventSpec::AddMass { mass, point: at } => {
                c.positive_within(p("event.mass"), mass, MASS);
                point(c, at);
            }
            EventSpec::SensorBias { heading_deg, .. } => {
                if team.kind() != RobotKind::DiffDrive {
                    c.fail(
                        p("event"),
                        format!("SensorBias biases a DiffDrive robot's compass; this is a {} team", team.kind().name()),
                    );
                }
                c.within(p("event.heading_deg"), heading_deg, (-COMPASS_DEG.1, COMPASS_DEG.1, "deg"));
            }
            EventSpec::FailRobot { .. }
            | EventSpec::StuckRobot { .. }
            | EventSpec::RecoverRobot { .. }
            | EventSpec::Release { .. }
            | EventSpec::Grasp { .. } => {}
        }
    }
}
