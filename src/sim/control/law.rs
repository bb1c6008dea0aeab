//! What a control law declares about itself ([`ControlLaw`]), so that the rest of the
//! program (validation, spawning, sweeps, the window's sliders, `robots.csv`, `compare`) can
//! run it without knowing it: its name, its kind, its variables and band, its parameters
//! with their ranges ([`LawParam`], [`Bound`]), its rules, its columns and its systems. Every
//! law's file implements it; the registry above them gives each its scene syntax.

use crate::sim::robot::{RobotKind, RobotSpec, Team};
use bevy::prelude::*;

/// How a law's parameter may range (validation, the window's sliders).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// `> 0` and within `(lo, hi)`.
    Positive(f64, f64),
    /// `>= 0` and within `(lo, hi)`.
    NonNegative(f64, f64),
    /// Any finite value within `(lo, hi)`.
    Within(f64, f64),
}

/// One number a law declares: what sweeps set, validation checks and the window's panel
/// shows as a slider.
#[derive(Debug, Clone, PartialEq)]
pub struct LawParam {
    /// Its short name (`kp`): the sweep's `--set kp=...` and the panel's label.
    pub name: String,
    /// Its path inside `controller` as the scene writes it (`kp`, `leader.k1`,
    /// `params.gain`): validation messages say `controller.<path>`.
    pub path: String,
    /// Its value, in `unit`.
    pub value: f64,
    /// Its unit.
    pub unit: &'static str,
    /// Its accepted range.
    pub bound: Bound,
}

impl LawParam {
    /// A parameter at the top of the law's fields.
    pub fn new(name: &str, value: f64, unit: &'static str, bound: Bound) -> LawParam {
        LawParam { name: name.into(), path: name.into(), value, unit, bound }
    }
}

/// What a law declares about itself: enough for the rest of the program to run it without
/// knowing it.
pub trait ControlLaw: Send + Sync {
    /// The name the scene writes (`PI`).
    fn name(&self) -> String;
    /// The robot kind it drives.
    fn kind(&self) -> RobotKind;
    /// Whether [`Self::kind`] is known: a custom law's name may be one nobody registered, and
    /// then it drives no kind (validation says so by the name alone; its `kind` answers
    /// `PointMass` only so that the question has an answer).
    fn kind_known(&self) -> bool {
        true
    }
    /// The names of the two variables it drives to zero, as `robots.csv` heads them and the
    /// plots label them, with units.
    fn variables(&self) -> [(&'static str, &'static str); 2] {
        match self.kind() {
            RobotKind::PointMass => [("s1", "m/s"), ("s2", "m/s")],
            RobotKind::DiffDrive => [("s_h", "rad"), ("s_v", "m/s")],
        }
    }
    /// The band around zero within which a robot counts as converged, per variable: the
    /// boundary layers of a sliding-mode law, [`CONVERGENCE_BAND`] for a law without any.
    fn band(&self) -> [f64; 2];
    /// Its numbers, with their ranges.
    fn params(&self) -> Vec<LawParam>;
    /// Rules beyond the ranges of its numbers, for the team it drives: `(path inside
    /// controller, message)`.
    fn check(&self, _team: Team<'_>) -> Vec<(String, String)> {
        Vec::new()
    }
    /// Extra columns of `robots.csv` it fills from `LawState` (at most two).
    fn state_columns(&self) -> &'static [&'static str] {
        &[]
    }
    /// Schedules its systems (in [`crate::sim::schedule::SimSystems::Control`]).
    fn install(&self, app: &mut App);
    /// Gives a robot the components its system reads (its gains, its state).
    fn equip(&self, robot: &mut EntityCommands, spec: &RobotSpec);
    /// Puts its (changed) gains into every robot that runs it (the window's live sliders).
    fn retune(&self, world: &mut World);
    /// Whether a leader–follower team's leaders may run it: a built-in point-mass law (not a
    /// law of leaders itself, nor a custom one).
    fn can_lead(&self) -> bool {
        true
    }
}

/// The convergence band of laws without boundary layers: the paper's `eps = 0.01 m/s` on
/// each point-mass variable; `(0.05 rad, 0.01 m/s)` for `(s_H, s_V)`.
pub const CONVERGENCE_BAND: [[f64; 2]; 2] = [[0.01, 0.01], [0.05, 0.01]];

/// The band of a kind (see [`CONVERGENCE_BAND`]).
pub fn default_band(kind: RobotKind) -> [f64; 2] {
    match kind {
        RobotKind::PointMass => CONVERGENCE_BAND[0],
        RobotKind::DiffDrive => CONVERGENCE_BAND[1],
    }
}

/// The stages of [`crate::sim::schedule::SimSystems::Control`]: every law's robots (the
/// leaders of a leader–follower team), then a leader–follower law's followers. The two write
/// the same component on different robots; the order only makes that plain to the scheduler.
#[derive(bevy::ecs::schedule::SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControlSystems {
    /// A law's robots.
    Laws,
    /// The followers of a leader–follower law.
    Followers,
}
