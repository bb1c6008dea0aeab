//! Scenes: the RON description of one transport experiment (its load, its team, its
//! target, its controller and its integration settings), how it is read, checked and
//! turned into entities.
//!
//! A scene file is a RON struct; every type here rejects unknown fields, so a typo in a
//! field name is an error with its line and column, never a silently ignored setting.
//! All quantities are SI: metres, kilograms, seconds, newtons, radians (angles in the file
//! are in degrees where the field name ends in `_deg`).

pub mod generate;
mod spawn;
mod validate;

// The domains' own spec types, gathered here under the names a scene file's reader knows.
pub use crate::sim::control::custom::CustomLaws;
pub use crate::sim::control::registry::{CompareSpec, ControllerSpec};
pub use crate::sim::physics::{LoadSpec, Polygon, PoseSpec, ShapeProperties, ShapeSpec};
pub use crate::sim::robot::{DiffDriveSpec, GraspSpec, RobotKind, RobotSpec, Role, Team, TeamMass};
pub use crate::sim::spec::{FieldError, ranges};
pub use spawn::{ActiveScene, ScenePlugin, index_members, spawn_arena_of, spawn_scene};

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;

/// The default scene, embedded in the binary: the paper's point-mass team (Sec. VI-A).
pub const DEFAULT_SCENE_RON: &str = include_str!("../../scenes/paper_point_mass.ron");
/// The file name the embedded default scene is reported under.
pub const DEFAULT_SCENE_NAME: &str = "<embedded>/paper_point_mass.ron";

/// One transport experiment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Short identifier, reported in the summary.
    pub name: String,
    /// Free text: where the scene comes from, what it shows.
    #[serde(default)]
    pub description: String,
    /// Integration and recording settings.
    pub sim: SimSettings,
    /// What every robot is told: the target speed and direction.
    pub target: TargetSpec,
    /// The payload.
    pub load: LoadSpec,
    /// The team, in the order of their indices (`robots[i]` is robot `i`).
    pub robots: Vec<RobotSpec>,
    /// The controller every robot runs (the same for all; a leader–follower team's
    /// followers run the followers' push). See [`crate::sim::control::registry`].
    pub controller: ControllerSpec,
    /// `cotransport compare`'s gains for the laws the scene does not run, by key
    /// (`compare: (pi: (kp: 3.0, ki: 4.0))`). Omitted: each law's default for the scene.
    #[serde(default)]
    pub compare: Option<CompareSpec>,
    /// `DiffDrive` teams only: noisy sensors and the complementary filter whose estimate the
    /// controller reads (Sec. VII). Omitted: ideal heading and wheel-speed readings.
    #[serde(default)]
    pub sensors: Option<crate::sim::sensors::noise::SensorSpec>,
    /// The timeline: failures, pushes, payload changes, new commands (see
    /// [`crate::sim::events`]). Omitted: none. In any order.
    #[serde(default)]
    pub events: Vec<crate::sim::events::TimedEvent>,
    /// An outside observer that steers the team by broadcasting commands (see
    /// [`crate::sim::supervisor`]). Omitted: none.
    #[serde(default)]
    pub supervisor: Option<crate::sim::supervisor::SupervisorSpec>,
    /// Each robot's own bearing to the goal, in place of the broadcast direction (see
    /// [`crate::sim::radio`]). Omitted: every robot is told `phi`.
    #[serde(default)]
    pub bearing: Option<crate::sim::radio::BearingSpec>,
    /// The radio the robots talk over (needs `bearing` and `consensus`). Omitted: none.
    #[serde(default)]
    pub radio: Option<crate::sim::radio::RadioSpec>,
    /// Average consensus on the bearings over the radio. Omitted: each robot steers along its
    /// own bearing.
    #[serde(default)]
    pub consensus: Option<crate::sim::radio::ConsensusGains>,
    /// Walls and obstacles the load can hit (see [`crate::sim::arena`]). Omitted: open space.
    #[serde(default)]
    pub arena: Option<crate::sim::arena::ArenaSpec>,
    /// Where the load is to be taken (see [`crate::sim::goal`]): the summary reports when it got
    /// there. Omitted: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal: Option<crate::sim::goal::GoalSpec>,
    /// The robots' cameras: what each sees of the load and the goal (see
    /// [`crate::sim::sensors::vision`]). Omitted: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vision: Option<crate::sim::sensors::vision::VisionSpec>,
    /// The custom laws it was read with ([`Scene::parse`]; not part of the file): its
    /// `Custom(name: ..)` controller and the laws it is given later are bound to these.
    #[serde(skip)]
    pub custom_laws: CustomLaws,
}

/// Integration and recording settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSettings {
    /// Fixed step of the whole schedule (sensing, control and physics), s. Default 1 ms.
    #[serde(default = "default_dt")]
    pub dt: f64,
    /// Simulated time of a run when no `--steps` is given, s.
    pub duration: f64,
    /// Time between two recorded rows of the CSV files, s (rounded to a whole number of
    /// steps, at least one). Default 10 ms.
    #[serde(default = "default_record_interval")]
    pub record_interval: f64,
    /// Seed of every random stream of the run (none is used by ideal sensors).
    #[serde(default)]
    pub seed: u64,
    /// A body farther than this from the world origin means the simulation blew up, m.
    #[serde(default = "default_world_radius")]
    pub world_radius: f64,
}

fn default_dt() -> f64 {
    1e-3
}
fn default_record_interval() -> f64 {
    1e-2
}
fn default_world_radius() -> f64 {
    1e4
}

/// The broadcast target: the only thing the robots are told.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSpec {
    /// Desired speed of the load `v_des`, m/s.
    pub speed: f64,
    /// Desired direction `phi`, degrees counter-clockwise from the world x axis.
    pub direction_deg: f64,
}

/// Why a scene could not be used. Its `Display` is one line per problem.
#[derive(Debug)]
pub enum SceneError {
    /// The file could not be read.
    Io { path: String, source: std::io::Error },
    /// The text is not a valid scene: RON syntax, a missing or unknown field, a wrong type.
    Parse { path: String, line: usize, column: usize, message: String },
    /// The scene parsed but some values are not acceptable.
    Invalid { path: String, errors: Vec<FieldError> },
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SceneError::Io { path, source } => write!(f, "{path}: cannot read scene: {source}"),
            SceneError::Parse { path, line, column, message } => write!(f, "{path}:{line}:{column}: {message}"),
            SceneError::Invalid { path, errors } => {
                let n = errors.len();
                write!(f, "{path}: invalid scene ({n} error{}): ", if n == 1 { "" } else { "s" })?;
                for (i, e) in errors.iter().enumerate() {
                    if i > 0 {
                        f.write_str("; ")?;
                    }
                    write!(f, "{e}")?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for SceneError {}

impl<'a> From<&'a Scene> for crate::sim::control::registry::LawContext<'a> {
    fn from(scene: &'a Scene) -> Self {
        crate::sim::control::registry::LawContext {
            team: scene.team(),
            target_speed: scene.target.speed,
            own: &scene.controller,
            compare: scene.compare.as_ref(),
            custom: &scene.custom_laws,
        }
    }
}

impl<'a> From<&'a Scene> for Team<'a> {
    fn from(scene: &'a Scene) -> Team<'a> {
        scene.team()
    }
}

impl Scene {
    /// Parses and validates a scene from RON text; `path` names it in errors.
    pub fn from_ron_str(text: &str, path: &str) -> Result<Scene, SceneError> {
        Scene::from_ron_str_for_steps(text, path, None)
    }

    /// Parses a scene from RON text and validates it for a run of `steps` steps in place of
    /// its `sim.duration` (what `--steps` means): its events may then fall anywhere, even
    /// after the duration; those after the run's end do not happen, and the run says so
    /// ([`Self::events_after`], the summary's `events_not_reached`). `None`: a run of its
    /// duration, every event of which must fall within it.
    pub fn from_ron_str_for_steps(text: &str, path: &str, steps: Option<u64>) -> Result<Scene, SceneError> {
        Scene::parse(text, path, steps, &CustomLaws::new())
    }

    /// [`Self::from_ron_str_for_steps`] with the custom laws a `Custom(name: ..)` controller
    /// may name (the scene keeps them, [`Self::custom_laws`]).
    pub fn parse(text: &str, path: &str, steps: Option<u64>, custom: &CustomLaws) -> Result<Scene, SceneError> {
        // `implicit_some`: optional fields are written as plain values (`max_force: 0.1`).
        let options = ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        let mut scene: Scene = options.from_str(text).map_err(|e| SceneError::Parse {
            path: path.to_string(),
            line: e.span.start.line,
            column: e.span.start.col,
            message: e.code.to_string(),
        })?;
        scene.custom_laws = custom.clone();
        scene.validated_for_steps(path, steps)
    }

    /// The scene written out and read again as a file would be (the same validation and
    /// messages; `path` names it in errors), with its own [`Self::custom_laws`]: what a
    /// changed scene (another law, a sweep's point) goes through before it runs.
    pub fn reread(&self, path: &str, steps: Option<u64>) -> Result<Scene, SceneError> {
        Scene::parse(&self.to_ron(), path, steps, &self.custom_laws)
    }

    /// The scene if it is valid for a run of its duration, else every problem (`path` names
    /// it in the error).
    pub fn validated(self, path: &str) -> Result<Scene, SceneError> {
        self.validated_for_steps(path, None)
    }

    /// [`Self::validated`] for a run of `steps` steps (see [`Self::from_ron_str_for_steps`]).
    pub fn validated_for_steps(mut self, path: &str, steps: Option<u64>) -> Result<Scene, SceneError> {
        if let ControllerSpec::Custom(law) = &mut self.controller {
            self.custom_laws.bind(law);
        }
        let errors = validate::validate(&self, steps);
        if errors.is_empty() { Ok(self) } else { Err(SceneError::Invalid { path: path.to_string(), errors }) }
    }

    /// The events (their indices) that a run of `steps` steps ends before: each takes effect
    /// at a step of at least `steps` ([`crate::sim::events::event_step`]), so it does not happen.
    pub fn events_after(&self, steps: u64) -> Vec<usize> {
        (0..self.events.len())
            .filter(|&i| crate::sim::events::event_step(self.events[i].at, self.sim.dt) >= steps)
            .collect()
    }

    /// Reads, parses and validates a scene file.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        Scene::load_for_steps(path, None)
    }

    /// Reads and parses a scene file and validates it for a run of `steps` steps (see
    /// [`Self::from_ron_str_for_steps`]).
    pub fn load_for_steps(path: &Path, steps: Option<u64>) -> Result<Scene, SceneError> {
        Scene::load_with(path, steps, &CustomLaws::new())
    }

    /// [`Self::load_for_steps`] with the custom laws its controller may name (see
    /// [`Self::parse`]).
    pub fn load_with(path: &Path, steps: Option<u64>, custom: &CustomLaws) -> Result<Scene, SceneError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io { path: shown.clone(), source })?;
        Scene::parse(&text, &shown, steps, custom)
    }

    /// The embedded default scene (the paper's Sec. VI-A).
    pub fn embedded_default() -> Scene {
        Scene::from_ron_str(DEFAULT_SCENE_RON, DEFAULT_SCENE_NAME)
            .expect("the embedded default scene is valid (checked by a test)")
    }

    /// Serializes the scene back to RON (used for generated scenes).
    pub fn to_ron(&self) -> String {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default().struct_names(false))
            .expect("a scene always serializes")
    }

    /// Number of whole fixed steps in `sim.duration` (rounded to the nearest step).
    pub fn duration_steps(&self) -> u64 {
        (self.sim.duration / self.sim.dt).round().max(0.0) as u64
    }

    /// Steps between recorded rows (at least one).
    pub fn record_every_steps(&self) -> u64 {
        ((self.sim.record_interval / self.sim.dt).round() as u64).max(1)
    }

    /// The load's outline as a polygon in the load frame (see [`LoadSpec::polygon`]).
    pub fn load_polygon(&self) -> Polygon {
        self.load.polygon()
    }

    /// The load's moment of inertia about its CG, kg m² (see [`LoadSpec::inertia`]).
    pub fn load_inertia(&self) -> f64 {
        self.load.inertia()
    }

    /// The team on its load, as the domains read it.
    pub fn team(&self) -> Team<'_> {
        Team { load: &self.load, robots: &self.robots, events: &self.events }
    }

    /// The team's kind (validation makes every robot the same kind).
    pub fn robot_kind(&self) -> RobotKind {
        self.team().kind()
    }

    /// Whether a run of the scene draws random numbers (so that runs with other seeds
    /// differ): noisy sensors with a random error, noisy cameras, a law that draws random
    /// numbers (a random walk).
    pub fn is_random(&self) -> bool {
        self.sensors.is_some_and(|s| s.is_random())
            || self.vision.is_some_and(|v| v.is_random())
            || self.controller.law().draws_random()
    }

    /// Gives the team another law (`compare`, a sweep over `controller`, the window's
    /// picker): under a law that reads no roles every robot runs it, so the robots'
    /// `role`s are reset to `Leader` (validation rejects a `Follower` under such a law).
    /// A `Custom` law is bound to the scene's own [`Self::custom_laws`].
    pub fn set_controller(&mut self, mut spec: ControllerSpec) {
        if let ControllerSpec::Custom(law) = &mut spec {
            self.custom_laws.bind(law);
        }
        if !spec.reads_roles() {
            for r in &mut self.robots {
                r.role = Role::Leader;
            }
        }
        self.controller = spec;
    }

    /// The header of its `robots.csv`: its kind's columns, its cameras' (with `vision`), its
    /// law's state columns.
    pub fn robots_header(&self) -> String {
        let law = self.controller.law();
        crate::sim::telemetry::robots_header(self.robot_kind(), self.vision.is_some(), law.state_columns())
    }

    /// The target direction `phi`, rad.
    pub fn direction_rad(&self) -> f64 {
        self.target.direction_deg.to_radians()
    }
}
