//! Scenes: the RON description of one transport experiment (its load, its team, its
//! target, its controller and its integration settings), how it is read, checked and
//! turned into entities.
//!
//! A scene file is a RON struct; every type here rejects unknown fields, so a typo in a
//! field name is an error with its line and column, never a silently ignored setting.
//! All quantities are SI: metres, kilograms, seconds, newtons, radians (angles in the file
//! are in degrees where the field name ends in `_deg`).

pub mod generate;
mod mass;
mod shape;
mod spawn;
mod validate;

pub use crate::sim::control::leader_follower::Role;
pub use crate::sim::control::registry::{CompareSpec, ControllerSpec};
pub use mass::TeamMass;
pub use shape::{Polygon, ShapeProperties};
pub use spawn::{ActiveScene, SceneEntity, ScenePlugin, active_scene, spawn_scene};
pub use validate::{FieldError, ranges};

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

/// The payload: a rigid body held above the ground (no friction).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadSpec {
    /// Outline in the load frame B, whose origin is the load's centre of gravity.
    pub shape: ShapeSpec,
    /// Mass `m_o`, kg.
    pub mass: f64,
    /// Moment of inertia about the CG `I_o`, kg m². When omitted, that of a uniform
    /// plate of the shape (which then must have its centroid at the origin).
    #[serde(default)]
    pub inertia: Option<f64>,
    /// Initial pose of the load frame in the world.
    #[serde(default)]
    pub pose: PoseSpec,
    /// Viscous drag: a force `-linear v` at the load's CG (N s/m) and a torque `-angular w`
    /// (N m s). Omitted: none (the paper's load is held above the ground).
    #[serde(default)]
    pub drag: Option<crate::sim::physics::LoadDrag>,
}

/// An outline in the load frame, m.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ShapeSpec {
    /// A simple polygon, vertices in order (either winding), m.
    Polygon(Vec<(f64, f64)>),
    /// A rectangle centred on the origin: full width along x and height along y, m.
    Box(f64, f64),
    /// A disc centred on the origin: radius, m.
    Circle(f64),
}

/// A planar pose.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// m
    #[serde(default)]
    pub x: f64,
    /// m
    #[serde(default)]
    pub y: f64,
    /// Orientation, degrees counter-clockwise.
    #[serde(default)]
    pub theta_deg: f64,
}

/// One robot of the team.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// What kind of robot this is.
    pub kind: RobotKind,
    /// Where it grasps the load: its attachment point `r_i^B` in the load frame, m.
    pub attach: (f64, f64),
    /// Mass `m_i`, kg.
    pub mass: f64,
    /// `PointMass` only (required): largest force it can apply, N (the command's norm is
    /// clamped to it).
    #[serde(default)]
    pub max_force: Option<f64>,
    /// `DiffDrive` only: initial heading, degrees counter-clockwise from the world x axis
    /// (default: the load's orientation).
    #[serde(default)]
    pub heading_deg: Option<f64>,
    /// `DiffDrive` only: its wheels, body and arm (default: a Pheeno, see [`DiffDriveSpec`]).
    #[serde(default)]
    pub drive: Option<DiffDriveSpec>,
    /// Its role in a `LeaderFollower` team (default `Leader`; other laws ignore it).
    #[serde(default)]
    pub role: Role,
    /// `PointMass` only: the radius of its body, a disc at its attachment point that collides
    /// with the arena and the other robots, m (default none: a point, as in the paper). A
    /// `DiffDrive` robot is always a disc of its `drive.body_radius`.
    #[serde(default)]
    pub radius: Option<f64>,
}

impl RobotSpec {
    /// The largest force of a point-mass robot, N (validation requires it of every
    /// point-mass robot; 0 for a robot without one: it cannot push).
    pub fn max_force_n(&self) -> f64 {
        self.max_force.unwrap_or(0.0)
    }
}

/// The robot kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum RobotKind {
    /// A point mass rigidly attached to the load (paper Sec. III), applying a planar force
    /// at its attachment point.
    PointMass,
    /// A differential-drive robot with an arm (the paper's Pheeno, Sec. VI-B): its own body
    /// on two driven wheels, holding the load with a gripper at the end of an arm that yaws
    /// about the robot's centre.
    DiffDrive,
}

impl RobotKind {
    /// The name used in scene files and outputs.
    pub fn name(self) -> &'static str {
        match self {
            RobotKind::PointMass => "PointMass",
            RobotKind::DiffDrive => "DiffDrive",
        }
    }
}

/// A differential-drive robot's wheels, body and arm. Every field has a default, those of a
/// Pheeno-sized robot: its 12.7 cm round body, 3.2 cm wheels about 10 cm apart and a
/// gripper about 10 cm ahead of its centre follow the Pheeno's published size (Wilson et
/// al., "Pheeno, a versatile swarm robotic research and education platform", IEEE RA-L
/// 2016); the wheel inertia, damping, motor torque and tyre friction are assumptions of this
/// project, chosen to give a wheel time constant near 0.1 s, a top speed near 0.3 m/s and a
/// motor too weak to spin its wheels on the ground.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiffDriveSpec {
    /// Radius of the round body, m.
    pub body_radius: f64,
    /// Yaw inertia of the body about its centre, kg m² (default: a uniform disc, `m R^2 / 2`).
    pub inertia: Option<f64>,
    /// Wheel radius `r`, m.
    pub wheel_radius: f64,
    /// Distance between the wheels' contact points `L`, m.
    pub track_width: f64,
    /// Inertia of one wheel with its gearing, seen at the wheel `I_w`, kg m².
    pub wheel_inertia: f64,
    /// Viscous damping of one wheel `K`, N m s/rad.
    pub damping: f64,
    /// Largest motor torque on one wheel, N m.
    pub max_torque: f64,
    /// Tyre friction coefficient `mu`.
    pub friction: f64,
    /// Distance from the robot's centre to its gripper, m.
    pub arm_length: f64,
    /// Whether the arm yaws freely about the robot's centre (`false`: a rigid, no-yaw arm).
    pub arm_yaw: bool,
}

impl Default for DiffDriveSpec {
    fn default() -> Self {
        DiffDriveSpec {
            body_radius: 0.0635,
            inertia: None,
            wheel_radius: 0.016,
            track_width: 0.1,
            wheel_inertia: 2e-6,
            damping: 5e-4,
            max_torque: 0.01,
            friction: 0.8,
            arm_length: 0.1,
            arm_yaw: true,
        }
    }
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
        // `implicit_some`: optional fields are written as plain values (`max_force: 0.1`).
        let options = ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        let scene: Scene = options.from_str(text).map_err(|e| SceneError::Parse {
            path: path.to_string(),
            line: e.span.start.line,
            column: e.span.start.col,
            message: e.code.to_string(),
        })?;
        scene.validated_for_steps(path, steps)
    }

    /// The scene if it is valid for a run of its duration, else every problem (`path` names
    /// it in the error).
    pub fn validated(self, path: &str) -> Result<Scene, SceneError> {
        self.validated_for_steps(path, None)
    }

    /// [`Self::validated`] for a run of `steps` steps (see [`Self::from_ron_str_for_steps`]).
    pub fn validated_for_steps(self, path: &str, steps: Option<u64>) -> Result<Scene, SceneError> {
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
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io { path: shown.clone(), source })?;
        Scene::from_ron_str_for_steps(&text, &shown, steps)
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

    /// The load's outline as a polygon in the load frame (circles are given 64 sides for
    /// drawing and collision; their mass properties stay those of the exact disc).
    pub fn load_polygon(&self) -> Polygon {
        Polygon::from_shape(&self.load.shape)
    }

    /// The load's moment of inertia about its CG, kg m²: the given one, or that of a
    /// uniform plate of its shape.
    pub fn load_inertia(&self) -> f64 {
        self.load.inertia.unwrap_or_else(|| {
            ShapeProperties::of(&self.load.shape).polar_moment_about_centroid_per_kg * self.load.mass
        })
    }

    /// The team's kind (validation makes every robot the same kind).
    pub fn robot_kind(&self) -> RobotKind {
        self.robots.first().map(|r| r.kind).unwrap_or(RobotKind::PointMass)
    }

    /// Whether a run of the scene draws random numbers (so that runs with other seeds
    /// differ): noisy sensors with a random error.
    pub fn is_random(&self) -> bool {
        self.sensors.is_some_and(|s| s.is_random())
    }

    /// Gives the team another law (`compare`, a sweep over `controller`, the window's
    /// picker): under a law that reads no roles every robot runs it, so the robots'
    /// `role`s are reset to `Leader` (validation rejects a `Follower` under such a law).
    pub fn set_controller(&mut self, spec: ControllerSpec) {
        if !spec.reads_roles() {
            for r in &mut self.robots {
                r.role = Role::Leader;
            }
        }
        self.controller = spec;
    }

    /// The target direction `phi`, rad.
    pub fn direction_rad(&self) -> f64 {
        self.target.direction_deg.to_radians()
    }
}
