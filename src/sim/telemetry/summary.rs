//! The run's summary: what `summary.json` holds (its printed table is in `printed.rs`).

use super::names::{Name, interned, interned_pair};
use serde::{Deserialize, Serialize};

/// The figures of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Summary {
    /// `"complete"`, or `"interrupted"` when a signal stopped the run at a step boundary (its
    /// files then hold the run up to `completed_steps`).
    #[serde(deserialize_with = "interned")]
    pub status: Name,
    /// An interrupted run that wrote a checkpoint at its signal (`--checkpoint-every`):
    /// `cotransport resume DIR` goes on from it. Written only when true.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub resumable: bool,
    /// Steps run.
    pub completed_steps: u64,
    /// Scene name.
    pub scene: String,
    /// Team size.
    pub robots: usize,
    /// Steps the run was asked for (`--steps`, or the scene's duration): `completed_steps`
    /// unless a signal cut the run short (a run stepped one step at a time, from Python,
    /// asks for none: then the steps it ran).
    pub steps: u64,
    /// Step length, s.
    pub dt: f64,
    /// Simulated time, s.
    pub simulated_s: f64,
    /// The target speed `v_des` in force at the end of the run, m/s.
    pub target_speed_m_s: f64,
    /// The target direction `phi` in force at the end of the run, degrees.
    pub target_direction_deg: f64,
    /// The law the team ran, by its key (`sliding_mode`, `pi`, ..., or a custom law's name).
    pub controller: String,
    /// The team's two sliding variables: `["s1", "s2"]` (point masses, eq. 17–18) or
    /// `["s_h", "s_v"]` (differential drive, eq. 55).
    #[serde(deserialize_with = "interned_pair")]
    pub sliding_variables: [&'static str; 2],
    /// Their boundary layers (m/s, or rad for `s_h`); for a law without any, the band
    /// convergence is judged in (`crate::sim::control::registry::CONVERGENCE_BAND`).
    pub boundary_layers: [f64; 2],
    /// How long a convergence or settling must have held before the end to count, s.
    pub dwell_s: f64,
    /// The paper's convergence (Figs. 4, 8): first time after which every robot's two true
    /// sliding variables stay inside their boundary layers to the end of the run, s; `null`
    /// if never, or if that held for less than `dwell_s` before the end (not established:
    /// then `inside_layers_since_s` says since when).
    pub converged_at_s: Option<f64>,
    /// Since when every robot has been inside its layers to the end, however short, s
    /// (`null`: outside at the end).
    pub inside_layers_since_s: Option<f64>,
    /// First time after which the load CG's speed stays within 2 % of `v_des` and the heading
    /// of its velocity within 1 degree of `phi`, to the end of the run and for at least
    /// `dwell_s`, s; `null` if never or not established (see `crate::sim::telemetry`).
    pub settled_at_s: Option<f64>,
    /// Since when the load has been settled to the end, however short, s (`null`: not
    /// settled at the end).
    pub settled_since_s: Option<f64>,
    /// Largest distance of the load CG from the desired path: the straight line along the
    /// `phi` of the command in force through where the load was when that command was given
    /// (its start, unless the command changed), m.
    pub max_lateral_drift_m: f64,
    /// Largest `|theta - theta0|`, rad.
    pub max_rotation_rad: f64,
    /// Largest excess of the bodies' kinetic energy over its budget (initial energy plus the
    /// work of the external forces), as a fraction of the check's tolerance (1 % of the energy
    /// that has flowed, plus 1e-6 J per kilogram of the bodies): at 1 the run fails; at most 0 when the energy never
    /// exceeded its budget (see `crate::sim::physics::energy`).
    pub max_energy_excess: f64,
    /// Final load CG speed along `phi`, m/s.
    pub final_speed_along_m_s: f64,
    /// Final load CG speed across `phi` (positive to the left), m/s.
    pub final_speed_across_m_s: f64,
    /// Mean over the run's steps of the internal force `sum_i |u_i| - |sum_i u_i|`, N: what the
    /// robots spend pushing against each other through the load.
    pub mean_internal_force_n: f64,
    /// Its largest value, N.
    pub max_internal_force_n: f64,
    /// Mean of the effort `sum_i |u_i|`, N.
    pub mean_effort_n: f64,
    /// Largest grip force `|F_i|` of any robot at any observed step, measured from the physics
    /// (`crate::sim::grasp`), N.
    pub max_grip_force_n: f64,
    /// Mean over the run of the measured internal force `sum_i |F_i| - |sum_i F_i|` of the grip
    /// forces (`load.csv`'s `measured_internal_force`), N.
    pub mean_measured_internal_force_n: f64,
    /// How many grasps broke (`breaks_at_n`).
    pub grasps_broken: usize,
    /// How many times a robot let go by a `Release` event.
    pub released: usize,
    /// The goal's figures (scenes with a `goal`; left out of `summary.json` otherwise).
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub goal: Option<GoalSummary>,
    /// The robots' directions' disagreement `max_ij |phi_i - phi_j|` at the end, deg (0 when
    /// every robot is told `phi`; see `crate::sim::radio`).
    pub final_disagreement_deg: f64,
    /// The time from which the disagreement stays below 1 deg to the end, s (`null`: above
    /// at the end).
    pub agreed_at_s: Option<f64>,
    /// The load velocity's heading error against the true `phi` at the end, deg.
    pub heading_error_final_deg: f64,
    /// Radio messages (copies on links) sent, delivered and lost over the run (0 without a
    /// radio).
    pub messages_sent: u64,
    /// Of them, delivered.
    pub messages_delivered: u64,
    /// Of them, lost.
    pub messages_lost: u64,
    /// Contacts begun: pairs (the load, the robots' bodies, the arena's walls and obstacles)
    /// that touch at a step where they did not at the step before.
    pub contacts: u64,
    /// The largest impulse of one contact pair in one step, N s.
    pub max_contact_impulse_n_s: f64,
    /// The deepest penetration of any contact, m.
    pub max_penetration_m: f64,
    /// Whether anything can touch anything (an arena, or robots with bodies): the printed table
    /// then shows the contacts, even none.
    #[serde(skip)]
    pub colliders: bool,
    /// The radio the robots talked over (`null` without one; figures draw its links).
    pub radio: Option<crate::sim::radio::RadioSpec>,
    /// After each event of the timeline: its time, the team's recovery, the largest speed
    /// error and lateral offset until the next (see `crate::sim::telemetry::timeline`).
    pub events: Vec<super::timeline::EventMetrics>,
    /// The events (their indices in the scene's `events`) that had not taken effect when the
    /// run ended: it ended first (interrupted, or stepped from Python fewer steps than they
    /// need; a command-line run's events are checked against its steps). Empty otherwise.
    pub events_not_reached: Vec<usize>,
    /// The waypoint supervisor's metrics, when the scene has one.
    pub supervisor: Option<super::timeline::SupervisorMetrics>,
    /// Wall-clock time of the stepping loop, s.
    pub wall_s: f64,
    /// Steps per wall-clock second.
    pub steps_per_s: f64,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
}

impl Summary {
    /// The summary as bytes (CBOR: every number exact, NaN and infinities too), for moving it
    /// between processes (a Ray worker's trials, a Python law's comparison row);
    /// [`Summary::from_bytes`] reads it back. The fields `summary.json` leaves out (`colliders`,
    /// the timeline's counters) are not carried.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        ciborium::into_writer(self, &mut out).expect("a summary always serializes");
        out
    }

    /// A summary from [`Summary::to_bytes`]; an error names what is wrong.
    pub fn from_bytes(bytes: &[u8]) -> Result<Summary, String> {
        ciborium::from_reader(bytes).map_err(|e| format!("not a run's summary: {e}"))
    }

    /// `summary.json`'s text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a summary always serializes") + "\n"
    }
}

/// What `summary.json` says of a scene's goal (see `crate::sim::goal`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct GoalSummary {
    /// The scene's goal: its point and radius, m.
    pub goal: crate::sim::goal::GoalSpec,
    /// When the load's CG first came within the goal's radius, s (`null`: never).
    pub goal_reached_at_s: Option<f64>,
    /// Whether it did within the run.
    pub success: bool,
    /// The length of the path the load's CG took, to the goal when it reached it, m.
    pub path_length_m: f64,
    /// The straight distance from its start to where it reached the goal (or ended) over the
    /// path's length (`null`: it never moved).
    pub path_efficiency: Option<f64>,
    /// How long each robot pushed, in index order, s (laws that push, `OcclusionPush`; else
    /// empty).
    pub push_time_s: Vec<f64>,
}
