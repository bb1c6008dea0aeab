//! Telemetry: the run's metrics (convergence into the boundary layers, settling of the load,
//! drift, rotation), the recorded rows of `load.csv` and `robots.csv`, the timeline's
//! `events.csv` and each event's recovery (`timeline.rs`), and `summary.json`.
//!
//! Metrics are updated every step; rows are written every `record_every` steps, the first
//! at `t = 0`. Files are written under temporary names and renamed into place only when
//! the run succeeds, so a failed run leaves no partial result.
//!
//! # Which metric answers which question
//! - `converged_at_s` is the paper's claim (Figs. 4, 8): the first time after which every
//!   robot's two sliding variables stay inside their boundary layers to the end of the run.
//!   It is judged on each robot's **true** state (not on what its sensors estimate) against the
//!   command in force, and counts only when it has held for at least [`DWELL_S`] before the
//!   run ends (else it is not established: `null`). It says whether the controllers reached
//!   their manifolds; with wide layers (the Pheenos' `eps_V = v_des`) it says little about
//!   the load.
//! - `settled_at_s` answers "when does the load do what was asked?", independently of any
//!   layer: the first time after which the load CG's speed stays within
//!   [`SETTLED_SPEED_FRACTION`] of `v_des` (at least [`SETTLED_SPEED_FLOOR_M_S`]) and the
//!   heading of its velocity within [`SETTLED_HEADING_DEG`] of `phi`, with the same dwell.
//! - Drift and final speeds are measured against the command in force: the lateral drift is
//!   the largest, over the run, of the distance from the straight line along the `phi` then in
//!   force through where the load was when that command was given (its start, unless the
//!   command changed).

mod names;
mod output;
mod printed;
mod summary;
mod timeline;

pub mod metrics;
pub use output::{
    CHECKPOINT_DIR, LOAD_HEADER, OutputDir, OutputError, claim, clear_figures, create_dir, earlier, remove_checkpoint,
    remove_created,
};
pub use summary::Summary;
pub use timeline::{EVENTS_HEADER, EventMetrics, SupervisorMetrics, TimelineMetrics, record_events, record_supervisor};

use crate::sim::control::{
    BroadcastCommand, ForceCommand, LawState, SlidingVariables, TargetFrame, TransportTarget, true_sliding_variables,
    true_sliding_variables_in,
};
use crate::sim::experiment::{ExperimentLoad, TeamMembers};
use crate::sim::physics::{Load, LoadState, wrap_angle};
use crate::sim::robot::{
    Actuator, ActuatorState, BoundaryLayers, Robot, RobotKinematics, TyreState, WheelTorques, Wheels,
};
use crate::sim::schedule::{SimClock, SimStep, SimSystems};
use bevy::math::DVec2;
use bevy::prelude::*;
use std::io::Write;

/// How long a convergence or settling must hold before the end of the run to count, s.
pub const DWELL_S: f64 = 1.0;
/// The load is settled when its speed is within this fraction of `v_des`...
pub const SETTLED_SPEED_FRACTION: f64 = 0.02;
/// ... or within this many m/s, whichever is larger (so that `v_des = 0` can settle).
pub const SETTLED_SPEED_FLOOR_M_S: f64 = 1e-3;
/// ... and the heading of its velocity within this many degrees of `phi` (not checked when
/// `v_des = 0`).
pub const SETTLED_HEADING_DEG: f64 = 1.0;

/// The team agrees when its directions' disagreement is below this, deg.
pub const AGREED_DEG: f64 = 1.0;
/// Header of `robots.csv` for a point-mass team, long form: one row per robot per recorded
/// time, at its attachment point: position, velocity, heading, sliding variables (17–18),
/// commanded force. [`robots_header`] adds the grip force (`grip_fx, grip_fy`: the force the
/// robot's grasp exerted on the load over the step that ended at `t`, world frame, N, measured
/// from the physics, see `crate::sim::grasp`) and the law's state columns.
pub const ROBOTS_HEADER: &str = "t,robot,x,y,vx,vy,heading,s1,s2,ux,uy";
/// Header of `robots.csv` for a differential-drive team: one row per robot per recorded
/// time, at its centre: position, velocity, heading, sliding variables `s_H`, `s_V` (55) as
/// its controller computed them, true wheel speeds (rad/s), commanded wheel torques (N m),
/// longitudinal slip `r omega - u` (m/s), and the robot's own estimate of its heading (rad)
/// and speed (m/s) (the truth when ideal).
pub const DIFF_DRIVE_ROBOTS_HEADER: &str =
    "t,robot,x,y,vx,vy,heading,s_h,s_v,omega_r,omega_l,tau_r,tau_l,slip_r,slip_l,est_heading,est_speed";

/// `robots.csv`'s columns of what a robot's camera reads (scenes with `vision`, after the grip
/// force): whether it sees the load (1 or 0), its bearing from the robot's heading (rad) and its
/// range from the robot's centre (m) (0 when not seen), and whether it sees the goal (1, or 0:
/// the load hides it); see `crate::sim::sensors::vision`.
pub const VISION_COLUMNS: &str = ",load_seen,load_bearing,load_range,goal_seen";

/// The `robots.csv` header of a team of `kind` (with cameras when `vision`) under a law with these `state_columns` (its
/// kind's columns, then the ones the law declares,
/// [`crate::sim::control::ControlLaw::state_columns`], e.g. a PI law's integrals `z1,z2`).
pub fn robots_header(kind: crate::sim::robot::RobotKind, vision: bool, state_columns: &[&str]) -> String {
    let mut header = match kind {
        crate::sim::robot::RobotKind::PointMass => ROBOTS_HEADER,
        crate::sim::robot::RobotKind::DiffDrive => DIFF_DRIVE_ROBOTS_HEADER,
    }
    .to_string();
    header.push_str(",grip_fx,grip_fy");
    if vision {
        header.push_str(VISION_COLUMNS);
    }
    for column in state_columns {
        header.push(',');
        header.push_str(column);
    }
    header
}

/// The columns of one robot's state as `robots.csv` names them (and Python's
/// `robot_states()` gives them): position, velocity, heading, the two sliding variables of
/// the kind's law (`s1, s2` or `s_h, s_v`), its command (`ux, uy` in N, or `tau_r, tau_l` in
/// N m), and the force its grasp exerted on the load over the last step (`grip_fx, grip_fy`,
/// world frame, N; see `crate::sim::grasp`).
pub fn robot_state_columns(kind: crate::sim::robot::RobotKind) -> [&'static str; 11] {
    match kind {
        crate::sim::robot::RobotKind::PointMass => {
            ["x", "y", "vx", "vy", "heading", "s1", "s2", "ux", "uy", "grip_fx", "grip_fy"]
        }
        crate::sim::robot::RobotKind::DiffDrive => {
            ["x", "y", "vx", "vy", "heading", "s_h", "s_v", "tau_r", "tau_l", "grip_fx", "grip_fy"]
        }
    }
}

/// The team's internal force and effort from the robots' applied forces (world frame, N):
/// `(sum_i |u_i| - |sum_i u_i|, sum_i |u_i|)`. The internal force is what the robots spend
/// pushing against each other through the load: 0 when all push the same way, the whole
/// effort when their forces cancel.
pub fn internal_force(forces: impl IntoIterator<Item = DVec2>) -> (f64, f64) {
    let mut team = TeamForces::default();
    for u in forces {
        team.add(u);
    }
    (team.internal(), team.effort)
}

/// The team's forces of one step, added robot by robot (what [`internal_force`] computes and
/// the recorder adds up, one piece of arithmetic for both).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TeamForces {
    /// `sum_i u_i`, N.
    pub sum: DVec2,
    /// `sum_i |u_i|`, N.
    pub effort: f64,
}

impl TeamForces {
    /// Adds robot `i`'s applied force `u_i` (N).
    #[inline]
    pub fn add(&mut self, u: DVec2) {
        self.sum += u;
        self.effort += u.length();
    }

    /// The internal force `sum_i |u_i| - |sum_i u_i|`, N (never below 0: rounding).
    pub fn internal(&self) -> f64 {
        (self.effort - self.sum.length()).max(0.0)
    }
}

/// Metrics of a run, updated at every observed step.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunMetrics {
    /// The command in force at the last observed step.
    pub command: TransportTarget,
    /// Where the load CG was when that command was given (its start if it never changed), m.
    pub segment_start: DVec2,
    /// The load CG's position and orientation at `t = 0`.
    pub start: Option<(DVec2, f64)>,
    /// The last observed step at which some robot's true sliding variables were outside its
    /// boundary layers.
    pub last_outside_layer: Option<u64>,
    /// The last observed step at which the load was not settled (see the module docs).
    pub last_unsettled: Option<u64>,
    /// The last observed step.
    pub last_step: u64,
    /// Largest distance of the load CG from the line along `phi` through the start of the
    /// command in force, m.
    pub max_lateral_drift_m: f64,
    /// Largest `|theta - theta0|`, rad.
    pub max_rotation_rad: f64,
    /// The load's state at the last observed step.
    pub last_state: LoadState,
    /// The team's boundary layers in force at the last observed step (m/s or rad).
    pub layers: [f64; 2],
    /// Sum over the observed steps of the internal force, N.
    pub internal_sum_n: f64,
    /// Largest internal force, N.
    pub internal_max_n: f64,
    /// The internal force of the last observed step's applied forces, N.
    pub last_internal_n: f64,
    /// Sum over the observed steps of the effort, N.
    pub effort_sum_n: f64,
    /// Observed steps counted in the sums.
    pub force_samples: u64,
    /// Sum over the observed steps of the measured internal force `sum_i |F_i| - |sum_i F_i|`
    /// of the grip forces, N.
    pub measured_internal_sum_n: f64,
    /// Largest grip force `|F_i|` of any robot at any observed step, N.
    pub max_grip_force_n: f64,
    /// The robots' directions' disagreement at the last observed step, deg.
    pub disagreement_deg: f64,
    /// The last observed step at which it was at least [`AGREED_DEG`].
    pub last_disagreed: Option<u64>,
    /// The load velocity's heading error against `phi` at the last observed step, deg (0 at
    /// rest).
    pub heading_error_deg: f64,
    /// Step length, s.
    pub dt: f64,
}

impl RunMetrics {
    fn new(dt: f64) -> Self {
        RunMetrics {
            command: TransportTarget { speed: 0.0, direction: 0.0 },
            segment_start: DVec2::ZERO,
            start: None,
            last_outside_layer: None,
            last_unsettled: None,
            last_step: 0,
            max_lateral_drift_m: 0.0,
            max_rotation_rad: 0.0,
            last_state: LoadState::default(),
            layers: [0.0; 2],
            internal_sum_n: 0.0,
            internal_max_n: 0.0,
            last_internal_n: 0.0,
            effort_sum_n: 0.0,
            force_samples: 0,
            measured_internal_sum_n: 0.0,
            max_grip_force_n: 0.0,
            disagreement_deg: 0.0,
            last_disagreed: None,
            heading_error_deg: 0.0,
            dt,
        }
    }

    /// The time from which the robots' directions agree within [`AGREED_DEG`] to the end of
    /// the run, s (`None`: they disagree at the end).
    pub fn agreed_at_s(&self) -> Option<f64> {
        since_to_end(self.last_disagreed, self.last_step, self.dt)
    }

    /// Mean internal force over the run, N.
    pub fn mean_internal_force_n(&self) -> f64 {
        if self.force_samples == 0 { 0.0 } else { self.internal_sum_n / self.force_samples as f64 }
    }

    /// Mean measured internal force (of the grip forces) over the run, N.
    pub fn mean_measured_internal_force_n(&self) -> f64 {
        if self.force_samples == 0 { 0.0 } else { self.measured_internal_sum_n / self.force_samples as f64 }
    }

    /// Mean effort over the run, N.
    pub fn mean_effort_n(&self) -> f64 {
        if self.force_samples == 0 { 0.0 } else { self.effort_sum_n / self.force_samples as f64 }
    }

    /// The first time after which a condition held to the end, if it held for at least
    /// [`DWELL_S`] (`last_failed`: the last step at which it did not hold).
    fn held_since(&self, last_failed: Option<u64>) -> Option<f64> {
        let since = last_failed.map_or(0, |k| k + 1);
        let dwell = (DWELL_S / self.dt).round() as u64;
        (self.last_step >= since + dwell).then_some(since as f64 * self.dt)
    }

    /// The time from which every robot has stayed inside its boundary layers to the end of
    /// the run, however short, s; `None` if the last observed state is outside.
    pub fn inside_layers_since_s(&self) -> Option<f64> {
        since_to_end(self.last_outside_layer, self.last_step, self.dt)
    }

    /// `converged_at_s` (see the module docs), s.
    pub fn converged_at_s(&self) -> Option<f64> {
        self.held_since(self.last_outside_layer)
    }

    /// `settled_at_s` (see the module docs), s.
    pub fn settled_at_s(&self) -> Option<f64> {
        self.held_since(self.last_unsettled)
    }

    /// The time from which the load has stayed settled to the end, however short, s.
    pub fn settled_since_s(&self) -> Option<f64> {
        since_to_end(self.last_unsettled, self.last_step, self.dt)
    }

    /// Final load CG speed along and across the direction of the command in force, m/s.
    pub fn final_speed_along_across(&self) -> (f64, f64) {
        let v = self.last_state.velocity;
        let d = DVec2::from_angle(self.command.direction);
        (v.dot(d), d.perp_dot(v))
    }
}

/// Since when a condition held to the last step, s (`last_failed`: the last step at which it
/// did not; `None` if that is the last step).
fn since_to_end(last_failed: Option<u64>, last_step: u64, dt: f64) -> Option<f64> {
    match last_failed {
        Some(k) if k >= last_step => None,
        k => Some(k.map_or(0, |k| k + 1) as f64 * dt),
    }
}

/// An angle in degrees, rounded to 1e-9 deg: `30`, not the `29.999999999999996` that
/// converting 30 deg to radians and back gives.
pub fn degrees(radians: f64) -> f64 {
    (radians.to_degrees() * 1e9).round() / 1e9
}

/// `v` with `decimals` decimals, never `-0.000`: a value that rounds to zero is written as
/// zero, whatever its sign.
///
/// ```
/// assert_eq!(cotransport::sim::telemetry::fixed(-1e-12, 3), "0.000");
/// assert_eq!(cotransport::sim::telemetry::fixed(-0.0, 2), "0.00");
/// assert_eq!(cotransport::sim::telemetry::fixed(-0.0051, 2), "-0.01");
/// ```
pub fn fixed(v: f64, decimals: usize) -> String {
    let text = format!("{v:.decimals$}");
    match text.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => text,
    }
}

/// Whether the load does what the command asks (see the module docs).
pub fn load_settled(velocity: DVec2, command: &TransportTarget) -> bool {
    let speed = velocity.length();
    let tolerance = (SETTLED_SPEED_FRACTION * command.speed).max(SETTLED_SPEED_FLOOR_M_S);
    if (speed - command.speed).abs() > tolerance {
        return false;
    }
    command.speed == 0.0
        || (speed > 0.0
            && wrap_angle(velocity.y.atan2(velocity.x) - command.direction).abs() <= SETTLED_HEADING_DEG.to_radians())
}

/// Time series kept in memory for the window's live plots, sampled when rows are recorded
/// (at the record interval, so they do not depend on the frame rate), each sample the state
/// at its time: true sliding variables, the load against the command in force.
#[derive(Debug, Clone, Default)]
pub struct Samples {
    /// Sample times, s.
    pub t: Vec<f64>,
    /// Per robot (by index), its true `(s1, s2)` (or `(s_H, s_V)`) at each sample.
    pub s: Vec<Vec<[f64; 2]>>,
    /// Load CG speed, m/s.
    pub speed: Vec<f64>,
    /// Load CG velocity heading, deg.
    pub heading_deg: Vec<f64>,
    /// Signed distance of the load CG from the desired path of the command in force (left
    /// positive), m.
    pub drift: Vec<f64>,
    /// Trail of the load CG, world frame, m.
    pub load_trail: Vec<DVec2>,
    /// Trails of the robots, world frame, m.
    pub robot_trails: Vec<Vec<DVec2>>,
}

/// Keep at most this many samples of each series (older ones are thinned out by half).
pub const MAX_SAMPLES: usize = 20_000;

impl Samples {
    fn push(&mut self, t: f64, load: &LoadState, start: DVec2, direction: f64, robots: &[(usize, DVec2, [f64; 2])]) {
        if self.t.len() >= MAX_SAMPLES {
            self.thin();
        }
        self.t.push(t);
        self.speed.push(load.velocity.length());
        // At rest the heading of the velocity is undefined: keep the last one (or phi).
        let heading = if load.velocity.length() > 1e-6 {
            load.velocity.y.atan2(load.velocity.x).to_degrees()
        } else {
            self.heading_deg.last().copied().unwrap_or(direction.to_degrees())
        };
        self.heading_deg.push(heading);
        self.drift.push(DVec2::from_angle(direction).perp_dot(load.position - start));
        self.load_trail.push(load.position);
        for &(i, p, s) in robots {
            if self.s.len() <= i {
                self.s.resize(i + 1, Vec::new());
                self.robot_trails.resize(i + 1, Vec::new());
            }
            self.s[i].push(s);
            self.robot_trails[i].push(p);
        }
    }

    fn thin(&mut self) {
        fn half<T: Copy>(v: &mut Vec<T>) {
            *v = v.iter().step_by(2).copied().collect();
        }
        half(&mut self.t);
        half(&mut self.speed);
        half(&mut self.heading_deg);
        half(&mut self.drift);
        half(&mut self.load_trail);
        self.s.iter_mut().for_each(half);
        self.robot_trails.iter_mut().for_each(half);
    }
}

/// The recorder: metrics always, rows when an output directory was given.
#[derive(Component)]
pub struct Recorder {
    /// Steps between recorded rows.
    pub record_every: u64,
    /// Metrics of the run so far.
    pub metrics: RunMetrics,
    /// Where rows go, if anywhere.
    pub output: Option<OutputDir>,
    /// Series kept in memory (the window's live plots), if asked for.
    pub samples: Option<Samples>,
    /// After each event, and the supervisor's (see `timeline`).
    pub timeline: TimelineMetrics,
    /// How many of [`LawState`]'s values `robots.csv` carries (the law's state columns).
    pub state_columns: usize,
    /// Whether `robots.csv` carries the cameras' columns ([`VISION_COLUMNS`]).
    pub vision: bool,
    /// Whether the robots steer by bearings of their own (else their directions cannot
    /// disagree and are not compared every step).
    pub bearings: bool,
    time_decimals: usize,
    /// The robots in index order: `robots.csv` lists each recorded instant's rows by robot
    /// index, whatever order the ECS stores the robots in (which follows the kinds of
    /// robots and laws, and the order of their components' creation).
    row_order: Vec<Entity>,
}

impl Recorder {
    /// A recorder for a run with step `dt` (s).
    pub fn new(record_every: u64, dt: f64, output: Option<OutputDir>) -> Self {
        // Enough decimals to tell two recorded times apart, and one more.
        let time_decimals = (-(dt * record_every as f64).log10()).ceil().max(0.0) as usize + 1;
        Recorder {
            record_every,
            metrics: RunMetrics::new(dt),
            output,
            samples: None,
            timeline: TimelineMetrics::default(),
            state_columns: 0,
            vision: false,
            bearings: false,
            time_decimals,
            row_order: Vec::new(),
        }
    }
}

/// What a [`Recorder`] carries from one step to the next besides its files: its running
/// metrics (kept by a checkpoint).
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, PartialEq)]
pub struct RecorderRunning {
    metrics: RunMetrics,
    timeline: timeline::TimelineMetricsState,
}

impl Recorder {
    /// The running metrics (for a checkpoint).
    pub fn running(&self) -> RecorderRunning {
        RecorderRunning { metrics: self.metrics.clone(), timeline: self.timeline.state() }
    }

    /// Takes back the running metrics a checkpoint kept ([`Self::running`]).
    pub fn set_running(&mut self, running: RecorderRunning) -> Result<(), String> {
        self.timeline = TimelineMetrics::from_state(running.timeline)?;
        self.metrics = running.metrics;
        Ok(())
    }
}

/// Records metrics and rows in [`SimSystems::Record`] (the timeline's and the supervisor's
/// only when the experiment has them).
pub struct TelemetryPlugin {
    /// Whether the experiment has events.
    pub events: bool,
    /// Whether it has a supervisor.
    pub supervisor: bool,
}

impl Default for TelemetryPlugin {
    fn default() -> Self {
        TelemetryPlugin { events: true, supervisor: true }
    }
}

impl Plugin for TelemetryPlugin {
    fn build(&self, app: &mut App) {
        let (events, supervisor) = (self.events, self.supervisor);
        app.add_systems(SimStep, record.in_set(SimSystems::Record)).add_systems(
            SimStep,
            record_contacts.after(crate::sim::physics::PhysicsSystems::Check).in_set(SimSystems::Physics),
        );
        if events {
            app.add_systems(SimStep, record_events.after(record).in_set(SimSystems::Record));
        }
        if supervisor {
            app.add_systems(SimStep, record_supervisor.after(record).after(record_events).in_set(SimSystems::Record));
        }
    }
}

type RobotRow<'a> = (
    (
        &'a Robot,
        &'a RobotKinematics,
        &'a BoundaryLayers,
        &'a SlidingVariables,
        &'a Actuator,
        Option<&'a TransportTarget>,
    ),
    Option<&'a ForceCommand>,
    Option<(&'a Wheels, &'a WheelTorques, &'a TyreState, &'a crate::sim::sensors::StateEstimate)>,
    Option<&'a LawState>,
    Option<&'a crate::sim::grasp::GripForce>,
    Option<(&'a crate::sim::sensors::vision::LoadSeen, &'a crate::sim::sensors::vision::GoalSeen)>,
);

/// The force a robot's grasp exerted on the load over the last step (0 without a grasp), N.
#[inline]
fn grip_force(row: &RobotRow) -> DVec2 {
    row.4.map_or(DVec2::ZERO, |g| g.0)
}

/// The force a robot applies this step: a point mass's command as its actuator passes it
/// (held when stuck, none when failed), or the ground's force on a differential-drive
/// robot's tyres (of the step before: the wheels act in the actuation phase), N.
#[inline]
fn applied_force(row: &RobotRow) -> DVec2 {
    let (_, actuator) = (row.0.0, row.0.4);
    match (row.1, row.2) {
        (Some(u), _) => match actuator.state {
            ActuatorState::Working => u.0,
            ActuatorState::Stuck => DVec2::new(actuator.held[0], actuator.held[1]),
            ActuatorState::Failed => DVec2::ZERO,
        },
        (None, Some((_, _, tyres, _))) => tyres.force,
        (None, None) => DVec2::ZERO,
    }
}

/// Updates the metrics with the state at `t_k` and, every `record_every` steps, writes it.
pub fn record(
    mut experiments: Query<(&SimClock, &BroadcastCommand, &mut Recorder, &ExperimentLoad, &TeamMembers)>,
    loads: Query<&LoadState, With<Load>>,
    robots: Query<RobotRow>,
) {
    for (clock, command, mut recorder, load, team) in &mut experiments {
        let Ok(&state) = loads.get(load.0) else { continue };
        let command = command.0;
        let step = clock.step;
        let recorder = &mut *recorder;
        let rows = || team.0.iter().filter_map(|&e| robots.get(e).ok());
        let row = update_metrics(recorder, step, state, command, rows());
        if !step.is_multiple_of(recorder.record_every) {
            continue;
        }
        sample(recorder, clock.time(), state, command, rows());
        write_rows(recorder, clock.time(), state, command, row, &team.0, |e| robots.get(e).ok());
    }
}

/// The team's figures of one step that `load.csv` writes besides the load's state: the
/// internal force and effort (N), the directions' disagreement and the load's heading error
/// (deg).
#[derive(Clone, Copy)]
struct TeamRow {
    internal: f64,
    effort: f64,
    disagreement: f64,
    heading_error: f64,
    measured: f64,
}

/// The running metrics, with the state at `t_k`: one pass over the team.
fn update_metrics<'a>(
    recorder: &mut Recorder,
    step: u64,
    state: LoadState,
    command: TransportTarget,
    robots: impl Iterator<Item = RobotRow<'a>> + Clone,
) -> TeamRow {
    let bearings = recorder.bearings;
    let m = &mut recorder.metrics;
    let (_, theta0) = *m.start.get_or_insert((state.position, state.theta));
    if step == 0 || m.command != command {
        m.command = command;
        m.segment_start = state.position;
    }
    m.last_step = step;
    m.last_state = state;
    let direction = DVec2::from_angle(command.direction);
    m.max_lateral_drift_m = m.max_lateral_drift_m.max(direction.perp_dot(state.position - m.segment_start).abs());
    m.max_rotation_rad = m.max_rotation_rad.max((state.theta - theta0).abs());
    // One pass over the team: whether any robot is outside its layers, and the forces.
    let mut outside = false;
    let frame = TargetFrame::of(command.direction);
    // (The forces are summed in the team's order, by robot index, as the load's wrench is: see
    // `robot::point_mass::apply_point_mass_forces`.)
    let mut forces = TeamForces::default();
    let mut grips = TeamForces::default();
    let mut largest_grip: f64 = 0.0;
    for row in robots.clone() {
        let ((robot, truth, layers, ..), ..) = row;
        if !outside {
            let s = true_sliding_variables_in(robot.kind, truth, &command, &frame);
            outside = s.s1.abs() >= layers.0[0] || s.s2.abs() >= layers.0[1];
        }
        forces.add(applied_force(&row));
        let grip = grip_force(&row);
        grips.add(grip);
        largest_grip = largest_grip.max(grip.length());
        m.layers = layers.0;
    }
    if outside {
        m.last_outside_layer = Some(step);
    }
    let (internal, effort) = (forces.internal(), forces.effort);
    m.internal_sum_n += internal;
    m.effort_sum_n += effort;
    m.internal_max_n = m.internal_max_n.max(internal);
    m.last_internal_n = internal;
    m.force_samples += 1;
    let measured = grips.internal();
    m.measured_internal_sum_n += measured;
    m.max_grip_force_n = m.max_grip_force_n.max(largest_grip);
    // Only robots with bearings of their own can disagree (the others are all told phi).
    if bearings {
        let directions = robots.filter_map(|row| row.0.5.map(|t| t.direction));
        m.disagreement_deg = crate::sim::radio::disagreement(directions, command.direction).to_degrees();
    }
    if m.disagreement_deg >= AGREED_DEG {
        m.last_disagreed = Some(step);
    }
    m.heading_error_deg = if state.velocity.length() > 1e-6 {
        wrap_angle(state.velocity.y.atan2(state.velocity.x) - command.direction).to_degrees()
    } else {
        0.0
    };
    let (disagreement, heading_error) = (m.disagreement_deg, m.heading_error_deg);
    if !load_settled(state.velocity, &command) {
        m.last_unsettled = Some(step);
    }

    TeamRow { internal, effort, disagreement, heading_error, measured }
}

/// The run's samples for its figures (kept in memory when it was asked to), every row.
fn sample<'a>(
    recorder: &mut Recorder,
    t: f64,
    state: LoadState,
    command: TransportTarget,
    robots: impl Iterator<Item = RobotRow<'a>>,
) {
    let m = &recorder.metrics;
    if let Some(samples) = recorder.samples.as_mut() {
        let mut sampled: Vec<(usize, DVec2, [f64; 2])> = robots
            .map(|((robot, truth, ..), ..)| {
                let s = true_sliding_variables(robot.kind, truth, &command);
                (robot.index, truth.position, [s.s1, s.s2])
            })
            .collect();
        sampled.sort_by_key(|r| r.0);
        samples.push(t, &state, m.segment_start, command.direction, &sampled);
    }
}

/// `load.csv`'s and `robots.csv`'s rows at `t`, s.
fn write_rows<'a>(
    recorder: &mut Recorder,
    t: f64,
    s: LoadState,
    command: TransportTarget,
    row: TeamRow,
    members: &[Entity],
    robot: impl Fn(Entity) -> Option<RobotRow<'a>>,
) {
    let TeamRow { internal, effort, disagreement, heading_error, measured } = row;
    let Some(out) = recorder.output.as_mut() else {
        return;
    };
    let d = recorder.time_decimals;
    out.write_load(|w| {
        writeln!(
            w,
            "{t:.d$},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9}",
            s.position.x,
            s.position.y,
            s.theta,
            s.velocity.x,
            s.velocity.y,
            s.omega,
            command.speed,
            command.direction,
            internal,
            effort,
            disagreement,
            heading_error,
            measured
        )
    });
    let (state_columns, vision) = (recorder.state_columns, recorder.vision);
    if recorder.row_order.is_empty() {
        let mut order: Vec<(usize, Entity)> =
            members.iter().filter_map(|&e| robot(e).map(|row| (row.0.0.index, e))).collect();
        order.sort_unstable();
        recorder.row_order = order.into_iter().map(|(_, e)| e).collect();
    }
    let order = &recorder.row_order;
    out.write_robots(|w| {
        for ((robot, k, _, sv, ..), force, drive, law, grip, seen) in order.iter().filter_map(|&e| robot(e)) {
            match (force, drive) {
                (Some(u), _) => write!(
                    w,
                    "{t:.d$},{},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9}",
                    robot.index,
                    k.position.x,
                    k.position.y,
                    k.velocity.x,
                    k.velocity.y,
                    k.heading,
                    sv.s1,
                    sv.s2,
                    u.0.x,
                    u.0.y
                )?,
                (None, Some((wheels, tau, tyres, est))) => write!(
                    w,
                    "{t:.d$},{},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9}",
                    robot.index,
                    k.position.x,
                    k.position.y,
                    k.velocity.x,
                    k.velocity.y,
                    k.heading,
                    sv.s1,
                    sv.s2,
                    wheels.0.right,
                    wheels.0.left,
                    tau.right,
                    tau.left,
                    tyres.slip[0],
                    tyres.slip[1],
                    est.heading,
                    est.speed
                )?,
                (None, None) => continue,
            }
            let g = grip.map_or(DVec2::ZERO, |g| g.0);
            write!(w, ",{:.9},{:.9}", g.x, g.y)?;
            if vision {
                let (load, goal) = seen.map_or((Default::default(), Default::default()), |(l, g)| (*l, *g));
                write!(w, ",{},{:.9},{:.9},{}", load.seen as u8, load.bearing, load.range, goal.0 as u8)?;
            }
            let z = law.map(|l| l.0).unwrap_or_default();
            for v in &z[..state_columns] {
                write!(w, ",{v:.9}")?;
            }
            writeln!(w)?;
        }
        Ok(())
    });
}

/// Writes the step's touching pairs (as the arena read them after rapier's step) into
/// `contacts.csv` at the record interval: one row per pair, its two entities by their scene
/// names in name order (rapier's order follows its handles).
pub fn record_contacts(
    mut experiments: Query<
        (&SimClock, &crate::sim::arena::ContactMetrics, &mut Recorder),
        With<crate::sim::arena::Contacting>,
    >,
    names: Query<&crate::sim::arena::SceneName>,
) {
    for (clock, metrics, mut recorder) in &mut experiments {
        contacts_of(clock, metrics, &mut recorder, &names);
    }
}

/// [`record_contacts`] of one experiment.
fn contacts_of(
    clock: &SimClock,
    metrics: &crate::sim::arena::ContactMetrics,
    recorder: &mut Recorder,
    names: &Query<&crate::sim::arena::SceneName>,
) {
    // The state after this step is that of t_{k+1}.
    let step = clock.step + 1;
    if !step.is_multiple_of(recorder.record_every) || metrics.rows.is_empty() {
        return;
    }
    let name = |e: Entity| names.get(e).map(|n| n.0.clone()).unwrap_or_else(|_| "?".into());
    let t = step as f64 * clock.dt;
    if let Some(out) = recorder.output.as_mut() {
        out.write_contacts(|w| {
            for row in &metrics.rows {
                let (mut na, mut nb) = (name(row.a), name(row.b));
                if nb < na {
                    std::mem::swap(&mut na, &mut nb);
                }
                writeln!(w, "{t:.6},{na},{nb},{:.9e},{:.6},{:.6}", row.impulse_n_s, row.point.x, row.point.y)?;
            }
            Ok(())
        });
    }
}

/// What a run's summary takes from its driver besides the experiment's components: the run's
/// status, the steps it was asked for, the scene's name, team size, step and law, whether
/// its robots have bearings of their own, its radio, the wall-clock time.
#[derive(Debug, Clone)]
pub struct RunFacts {
    /// `"complete"` or `"interrupted"`.
    pub status: &'static str,
    /// The steps the run was asked for, if it was (a run stepped on from Python: none).
    pub asked: Option<u64>,
    /// The scene's name.
    pub scene: String,
    /// Team size.
    pub robots: usize,
    /// Step length, s.
    pub dt: f64,
    /// The law's key.
    pub controller: String,
    /// The law's two variables' names.
    pub variables: [&'static str; 2],
    /// Whether the robots measure bearings (only then can they disagree, and agree).
    pub bearings: bool,
    /// The radio the team's consensus runs over, if any.
    pub radio: Option<crate::sim::radio::RadioSpec>,
    /// Wall-clock time of the run so far, s.
    pub wall_s: f64,
}

/// The summary of `experiment` up to its last observed state: telemetry's running metrics,
/// with the energy budget's, the contacts', the radio's and the timeline's figures.
pub fn summarize(world: &World, experiment: Entity, facts: RunFacts) -> Summary {
    let of = world.entity(experiment);
    let steps = of.get::<SimClock>().expect("the experiment's clock").step;
    let recorder = of.get::<Recorder>().expect("the experiment's recorder");
    let m = &recorder.metrics;
    let dt = facts.dt;
    let (along, across) = m.final_speed_along_across();
    let contacts = of.get::<crate::sim::arena::ContactMetrics>().cloned().unwrap_or_default();
    let grasps = of.get::<crate::sim::grasp::GraspLog>();
    let counts = world
        .try_query::<(&crate::sim::radio::Radio, &crate::sim::experiment::InExperiment)>()
        .and_then(|mut q| q.iter(world).find(|(_, e)| e.0 == experiment).map(|(r, _)| r.counts))
        .unwrap_or_default();
    let simulated_s = steps as f64 * dt;
    let wall_s = facts.wall_s;
    Summary {
        status: facts.status,
        resumable: false,
        completed_steps: steps,
        // (What a run was asked for; what it ran when it was asked for less, stepped on.)
        steps: facts.asked.unwrap_or(steps).max(steps),
        scene: facts.scene,
        robots: facts.robots,
        dt,
        simulated_s,
        target_speed_m_s: m.command.speed,
        target_direction_deg: degrees(m.command.direction),
        controller: facts.controller,
        sliding_variables: facts.variables,
        boundary_layers: m.layers,
        dwell_s: DWELL_S,
        converged_at_s: m.converged_at_s(),
        inside_layers_since_s: m.inside_layers_since_s(),
        settled_at_s: m.settled_at_s(),
        settled_since_s: m.settled_since_s(),
        max_lateral_drift_m: m.max_lateral_drift_m,
        max_rotation_rad: m.max_rotation_rad,
        max_energy_excess: of
            .get::<crate::sim::physics::energy::EnergyBudget>()
            .expect("the experiment's energy budget")
            .worst_excess_of_tolerance,
        final_speed_along_m_s: along,
        final_speed_across_m_s: across,
        mean_internal_force_n: m.mean_internal_force_n(),
        max_internal_force_n: m.internal_max_n,
        mean_effort_n: m.mean_effort_n(),
        max_grip_force_n: m.max_grip_force_n,
        mean_measured_internal_force_n: m.mean_measured_internal_force_n(),
        grasps_broken: grasps.map_or(0, |g| g.broken.len()),
        goal: goal_summary(world, experiment),
        released: grasps.map_or(0, |g| g.released),
        final_disagreement_deg: m.disagreement_deg,
        // Only robots with bearings of their own can disagree.
        agreed_at_s: m.agreed_at_s().filter(|_| facts.bearings),
        heading_error_final_deg: m.heading_error_deg,
        messages_sent: counts.sent,
        messages_delivered: counts.delivered,
        messages_lost: counts.lost,
        contacts: contacts.contacts,
        max_contact_impulse_n_s: contacts.max_impulse_n_s,
        max_penetration_m: contacts.max_penetration_m,
        colliders: of.contains::<crate::sim::arena::Contacting>(),
        radio: facts.radio,
        events: recorder.timeline.finished(dt),
        events_not_reached: of.get::<crate::sim::events::Timeline>().map_or_else(Vec::new, |t| {
            let mut left: Vec<usize> = t.events[t.next..].iter().map(|e| e.1).collect();
            left.sort_unstable();
            left
        }),
        supervisor: recorder.timeline.supervisor.clone(),
        wall_s,
        steps_per_s: if wall_s > 0.0 { steps as f64 / wall_s } else { 0.0 },
        real_time_factor: if wall_s > 0.0 { simulated_s / wall_s } else { 0.0 },
    }
}

/// The goal's figures of `experiment`, if it has a goal: when the load reached it, the path
/// and its efficiency, and how long each robot pushed (laws that push).
fn goal_summary(world: &World, experiment: Entity) -> Option<summary::GoalSummary> {
    let of = world.entity(experiment);
    let progress = of.get::<crate::sim::goal::GoalProgress>()?;
    let goal = of.get::<crate::sim::goal::Goal>()?.0;
    let dt = of.get::<SimClock>().map_or(0.0, |c| c.dt);
    let team = of.get::<TeamMembers>().map_or(&[][..], |t| &t.0[..]);
    let push_time_s = team
        .iter()
        .filter_map(|&e| world.entity(e).get::<crate::sim::control::occlusion_push::PushTime>().map(|p| p.0))
        .collect();
    Some(summary::GoalSummary {
        goal,
        goal_reached_at_s: progress.reached_step.map(|k| k as f64 * dt),
        success: progress.reached_step.is_some(),
        path_length_m: progress.reached_step.map_or(progress.path_m, |_| progress.path_at_goal_m),
        path_efficiency: progress.efficiency(),
        push_time_s,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_robots_state_columns_are_robots_csv_names() {
        use crate::sim::robot::RobotKind;
        for kind in [RobotKind::PointMass, RobotKind::DiffDrive] {
            let header = robots_header(kind, false, &[]);
            let names: Vec<&str> = header.split(',').collect();
            for c in robot_state_columns(kind) {
                assert!(names.contains(&c), "{c} is not a robots.csv column of a {kind:?} team");
            }
        }
        assert_eq!(robot_state_columns(RobotKind::DiffDrive)[5..7], ["s_h", "s_v"]);
    }

    use super::*;

    #[test]
    fn convergence_counts_only_after_the_dwell() {
        let dt = 1e-3;
        let mut m = RunMetrics::new(dt);
        let dwell = (DWELL_S / dt).round() as u64;
        // Inside from step 500 on (last outside at 499).
        m.last_outside_layer = Some(499);
        m.last_step = 500 + dwell - 1;
        assert_eq!(m.converged_at_s(), None, "one step short of the dwell");
        assert_eq!(m.inside_layers_since_s(), Some(0.5));
        m.last_step = 500 + dwell;
        assert_eq!(m.converged_at_s(), Some(0.5));
        // Outside at the last step: neither.
        m.last_outside_layer = Some(m.last_step);
        assert_eq!((m.converged_at_s(), m.inside_layers_since_s()), (None, None));
        // Never outside, over a run shorter than the dwell: not established.
        let mut short = RunMetrics::new(dt);
        short.last_step = dwell / 2;
        assert_eq!((short.converged_at_s(), short.inside_layers_since_s()), (None, Some(0.0)));
    }

    #[test]
    fn convergence_is_judged_on_the_true_state_not_on_the_controllers_estimate() {
        // A differential-drive robot whose controller believes it is on target (its sliding
        // variables, from its estimate, are zero) while its true heading is 0.1 rad off phi:
        // not converged. With the true heading on phi it is.
        use crate::sim::robot::RobotKind;
        use bevy::ecs::system::RunSystemOnce;
        let command = TransportTarget { speed: 0.1, direction: 0.3 };
        for (offset, converges) in [(0.1, false), (0.0, true)] {
            let mut world = World::new();
            let load =
                world.spawn((Load, LoadState { velocity: DVec2::from_angle(0.3) * 0.1, ..LoadState::default() })).id();
            let heading = 0.3 + offset;
            let robot = world
                .spawn((
                    Robot { index: 0, kind: RobotKind::DiffDrive },
                    RobotKinematics { position: DVec2::ZERO, velocity: DVec2::from_angle(heading) * 0.1, heading },
                    BoundaryLayers([0.01, 0.1]),
                    SlidingVariables { s1: 0.0, s2: 0.0 },
                    Actuator::default(),
                ))
                .id();
            world.spawn((
                crate::sim::experiment::Experiment,
                ExperimentLoad(load),
                TeamMembers(vec![robot]),
                SimClock { step: 0, dt: 1e-3 },
                BroadcastCommand(command),
                Recorder::new(10, 1e-3, None),
            ));
            for _ in 0..1500 {
                world.run_system_once(record).unwrap();
                crate::sim::experiment::component_mut::<SimClock>(&mut world).step += 1;
            }
            let m = &crate::sim::experiment::component::<Recorder>(&world).metrics;
            assert_eq!(m.converged_at_s().is_some(), converges, "true heading {offset} rad off phi");
        }
    }

    #[test]
    fn settling_needs_the_speed_and_the_heading() {
        let command = TransportTarget { speed: 0.1, direction: 0.5 };
        let at = |speed: f64, heading: f64| DVec2::from_angle(heading) * speed;
        assert!(load_settled(at(0.1, 0.5), &command));
        assert!(load_settled(at(0.1019, 0.5), &command));
        assert!(!load_settled(at(0.1021, 0.5), &command), "2 % of v_des");
        assert!(load_settled(at(0.1, 0.5 + 0.99f64.to_radians()), &command));
        assert!(!load_settled(at(0.1, 0.5 - 1.01f64.to_radians()), &command), "1 degree");
        let stop = TransportTarget { speed: 0.0, direction: 0.5 };
        assert!(load_settled(at(0.0009, 2.0), &stop), "at rest: within 1 mm/s, any heading");
        assert!(!load_settled(at(0.0011, 2.0), &stop));
    }
}
