//! What a control law declares about itself ([`ControlLaw`]), so that the rest of the
//! program (validation, spawning, sweeps, the window's sliders, `robots.csv`, `compare`) can
//! run it without knowing it: its name, its kind, its variables and band, its parameters
//! with their ranges ([`LawParam`], [`Bound`]), its rules, its columns and its systems. Every
//! law's file implements it, and declares its scene syntax and its defaults ([`LawSpec`]);
//! the registry names each law in one line.
//!
//! **The shape of a law's file** (`proportional.rs` is the smallest): its gains (a component,
//! and with serde its scene syntax: the struct's fields are the variant's), its pure law, the
//! one system that moves a robot's own data through it, its [`ControlLaw`] (its systems are
//! [`one_system`], its `retune` [`retune_all`]) and its [`LawSpec`] (the law and its defaults).

use crate::sim::robot::{RobotKind, RobotSpec, Team};
use crate::sim::schedule::SimStep;
use bevy::ecs::component::Mutable;
use bevy::ecs::system::BoxedSystem;
use bevy::prelude::*;
use std::any::Any;

/// The paper's force limit of a robot (Sec. VI-A), N: the point-mass defaults' `f` for a team
/// that gives none.
pub const PAPER_MAX_FORCE_N: f64 = 0.1;

/// A law's scene syntax: the struct its file declares (`PiGains`, serde's fields are the
/// variant's: `PI(kp: 3.0, ki: 4.0)`), what it runs, and its defaults for an experiment.
/// The registry's one line per law (`PI => pi::PiGains`) makes it a variant of the
/// scene's `controller`, a field of `compare`, a key of sweeps and of `compare`.
pub trait LawSpec: Sized {
    /// The law this spec describes.
    fn law(&self) -> Box<dyn ControlLaw>;
    /// Its gains for an experiment that gives none (`compare`, sweeps, the window's law
    /// menu); the doc of each implementation states them.
    fn default_for(at: &Defaults<'_>) -> Self;
    /// Whether the law reads the robots' `role` (the leader–follower laws: their followers
    /// have no receiver for the command); every other law gives each robot the command.
    fn reads_roles(&self) -> bool {
        false
    }
}

/// A spec that names a law of any kind (the registry's `ControllerSpec`): what a law whose
/// leaders run another law holds as its `leader`.
pub trait AnyLaw {
    /// The law it describes.
    fn law(&self) -> Box<dyn ControlLaw>;
}

/// What the choice of a law's default gains reads of an experiment: its team on its load,
/// the target speed `v_des` (m/s), and the spec of the law it runs.
#[derive(Clone, Copy)]
pub struct Defaults<'a> {
    /// The team and its load.
    pub team: Team<'a>,
    /// `v_des`, m/s.
    pub target_speed: f64,
    /// The spec of the law the experiment runs (read with [`Defaults::own`]).
    pub own: &'a dyn Any,
}

impl Defaults<'_> {
    /// The experiment's own law, when it runs a `T`.
    pub fn own<T: 'static>(&self) -> Option<&T> {
        self.own.downcast_ref()
    }
    /// `f`, the smallest `max_force` of the team (N); a team with no force limit (a
    /// differential-drive one) takes the paper's 0.1 N: a point-mass law's gains for it only
    /// serve to be refused by validation.
    pub fn force_limit(&self) -> f64 {
        let f = self.team.robots.iter().map(RobotSpec::max_force_n).fold(f64::INFINITY, f64::min);
        if f.is_finite() && f > 0.0 { f } else { PAPER_MAX_FORCE_N }
    }
    /// `N`, the team's robots (at least 1).
    pub fn robots(&self) -> f64 {
        self.team.robots.len().max(1) as f64
    }
    /// `M`, the load's and the robots' mass, kg.
    pub fn mass(&self) -> f64 {
        self.team.load.mass + self.team.robots.iter().map(|r| r.mass).sum::<f64>()
    }
    /// `v_des`, at least 1 mm/s (a layer or threshold scaled by it never vanishes).
    pub fn v_des(&self) -> f64 {
        self.target_speed.max(1e-3)
    }
}

/// A law's systems: each with the stage of [`ControlSystems`] it runs in.
pub type LawSystems = Vec<(ControlSystems, BoxedSystem)>;

/// The systems of a law that runs one system over its robots (every simple law).
pub fn one_system<M>(system: impl IntoSystem<(), (), M>) -> LawSystems {
    vec![(ControlSystems::Laws, Box::new(IntoSystem::into_system(system)))]
}

/// Puts `gains` into every robot that carries a `G` (a simple law's `retune`).
pub fn retune_all<G: Component<Mutability = Mutable> + Copy>(world: &mut World, gains: G) {
    for mut g in world.query::<&mut G>().iter_mut(world) {
        *g = gains;
    }
}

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
    /// Its systems, each in its stage: what [`Self::install`] schedules, and what the
    /// decentralization test checks (each may read only its robot's own components).
    fn systems(&self) -> LawSystems;
    /// Schedules its systems (in [`crate::sim::schedule::SimSystems::Control`]).
    fn install(&self, app: &mut App) {
        for (stage, system) in self.systems() {
            app.add_systems(SimStep, system.in_set(stage));
        }
    }
    /// Gives a robot the components its system reads (its gains, its state).
    fn equip(&self, robot: &mut EntityCommands, spec: &RobotSpec);
    /// Puts its (changed) gains into every robot that runs it (the window's live sliders).
    fn retune(&self, world: &mut World);
    /// Whether a leader–follower team's leaders may run it: a built-in point-mass law (not a
    /// law of leaders itself, nor a custom one).
    fn can_lead(&self) -> bool {
        true
    }
    /// Whether it draws random numbers: each robot then gets its own [`LawStream`], seeded by
    /// `sim.seed` and its index (and runs with other seeds differ).
    fn draws_random(&self) -> bool {
        false
    }
    /// Whether it reads the robots' cameras (`crate::sim::sensors::vision`): the scene must then
    /// give `vision` and `goal`.
    fn reads_vision(&self) -> bool {
        false
    }
}

/// A robot's own random stream for its law (laws that [`ControlLaw::draws_random`]).
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LawStream(pub crate::sim::sensors::noise::SplitMix64);

impl LawStream {
    /// Robot `index`'s stream in a run seeded `seed` (apart from its sensors' streams).
    pub fn new(seed: u64, index: usize) -> LawStream {
        LawStream(crate::sim::sensors::noise::SplitMix64::stream(seed ^ 0x6c61_775f_7374_7265, index as u64))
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
