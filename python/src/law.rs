//! The Python law: a custom law the package offers its scenes ([`python_laws`]), whose system hands Python each robot's own row
//! (`vx, vy, heading, v_des, phi`) and applies the `(N, 2)` commands it gives back, or the
//! commands `act` gave (an `external` team).

use bevy::math::DVec2;
use bevy::prelude::*;
use cotransport::run::app::Simulation as RustSimulation;
use cotransport::scene::{ControllerSpec, RobotKind, Scene as RustScene};
use cotransport::sim::control::custom::{CustomController, CustomLaws, Params};
use cotransport::sim::control::{ForceCommand, ForceLimit, SlidingVariables, TransportTarget, clamp_norm};
use cotransport::sim::experiment::TeamMembers;
use cotransport::sim::robot::{DiffDrive, Robot, WheelTorques};
use cotransport::sim::schedule::{SimClock, SimStep, SimSystems};
use cotransport::sim::sensors::{HeadingSensor, StateEstimate, VelocitySensor};
use numpy::{PyArray2, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// The name the Python law of a team of `kind` is offered under.
pub(crate) fn law_name(kind: RobotKind) -> &'static str {
    match kind {
        RobotKind::PointMass => "python",
        RobotKind::DiffDrive => "python_diff_drive",
    }
}

/// Makes `scene`'s team run the Python law of its kind.
pub(crate) fn use_python_law(scene: &mut RustScene) {
    // (A Python law reads no roles: every robot gets the command, as the scene's robots all
    // become leaders.)
    scene.custom_laws = python_laws();
    let law = scene.custom_laws.law(law_name(scene.robot_kind()), Params::new());
    scene.set_controller(ControllerSpec::Custom(law));
}

/// The laws the Python package offers its scenes: `Custom(name: "python")` and
/// `Custom(name: "python_diff_drive")`.
pub(crate) fn python_laws() -> CustomLaws {
    CustomLaws::new().with("python", PointMassLaw).with("python_diff_drive", DiffDriveLaw)
}

/// A simulation's Python controller: the callable (none for an `"external"` team, whose
/// commands come from `act`), the commands `act` gave for the step in progress, and the
/// first error the callable raised.
#[derive(Component)]
pub(crate) struct PythonLaw {
    pub(crate) callback: Option<Py<PyAny>>,
    pub(crate) pending: Option<Vec<[f64; 2]>>,
    pub(crate) error: Option<PyErr>,
    /// Its experiment's robots in index order (filled at the first call).
    pub(crate) order: Vec<Entity>,
}

impl PythonLaw {
    /// Gives `sim` (built with the Python law) its law: `callback`, or none for commands
    /// from `act`.
    pub(crate) fn install(sim: &mut RustSimulation, callback: Option<Py<PyAny>>) {
        let experiment = sim.experiment();
        PythonLaw::install_in(sim.app.world_mut(), experiment, callback);
    }

    /// Gives `experiment` of `world` (built with the Python law) its law.
    pub(crate) fn install_in(world: &mut World, experiment: Entity, callback: Option<Py<PyAny>>) {
        world.entity_mut(experiment).insert(PythonLaw { callback, pending: None, error: None, order: Vec::new() });
    }
}

/// A point-mass team's Python law.
pub(crate) struct PointMassLaw;
/// A differential-drive team's Python law.
pub(crate) struct DiffDriveLaw;

impl CustomController for PointMassLaw {
    fn kind(&self) -> RobotKind {
        RobotKind::PointMass
    }
    fn build(&self, app: &mut App, _params: &Params) {
        app.add_systems(SimStep, point_mass_python.in_set(SimSystems::Control));
    }
}

impl CustomController for DiffDriveLaw {
    fn kind(&self) -> RobotKind {
        RobotKind::DiffDrive
    }
    fn build(&self, app: &mut App, _params: &Params) {
        app.add_systems(SimStep, diff_drive_python.in_set(SimSystems::Control));
    }
}

/// Each robot's own sensor components and target: the velocity and heading sensors of a
/// point mass, the state estimate (encoders and compass, filtered when noisy) of a
/// differential-drive robot.
pub(crate) type Measured<'a> =
    (&'a Robot, &'a VelocitySensor, &'a HeadingSensor, Option<&'a StateEstimate>, Option<&'a TransportTarget>);

/// A robot's row, `vx, vy, heading, v_des, phi`: what it measured (m/s, m/s, rad) and the
/// target its receiver holds (m/s, rad; NaN for a robot with none, which under a Python
/// law does not happen: only the Rust leader–follower laws remove followers' receivers). A point mass gives its velocity and heading sensors; a differential-drive
/// robot its [`StateEstimate`], what the Rust laws read: its forward speed along its
/// estimated heading.
pub(crate) fn row((_, v, h, estimate, target): Measured<'_>) -> [f64; 5] {
    let (v_des, phi) = target.map_or((f64::NAN, f64::NAN), |t| (t.speed, t.direction));
    match estimate {
        Some(e) => {
            let v = e.speed * DVec2::from_angle(e.heading);
            [v.x, v.y, e.heading, v_des, phi]
        }
        None => [v.0.x, v.0.y, h.0, v_des, phi],
    }
}

/// Why an `"external"` simulation cannot step by itself.
pub(crate) const EXTERNAL: &str =
    "this simulation's commands come from outside (controller=\"external\"): step it with sense() and act(commands)";

/// Calls the Python law on the rows; `None` when it raised (the error is kept).
pub(crate) fn call_law(law: &mut PythonLaw, rows: Vec<[f64; 5]>) -> Option<Vec<[f64; 2]>> {
    if law.error.is_some() {
        return None;
    }
    let Some(callback) = &law.callback else {
        law.error = Some(PyRuntimeError::new_err(EXTERNAL));
        return None;
    };
    Python::attach(|py| {
        let result = (|| -> PyResult<Vec<[f64; 2]>> {
            let obs = PyArray2::from_vec2(py, &rows.iter().map(|r| r.to_vec()).collect::<Vec<_>>())
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            let out = callback.bind(py).call1((obs,))?;
            commands_of(&out, rows.len())
        })();
        match result {
            Ok(v) => Some(v),
            Err(e) => {
                law.error = Some(e);
                None
            }
        }
    })
}

/// Reads an `(n, 2)` float64 array of commands.
pub(crate) fn commands_of(out: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<[f64; 2]>> {
    let array: PyReadonlyArray2<f64> = out.extract().map_err(|_| {
        PyValueError::new_err(format!(
            "the controller must return a float64 array of shape ({n}, 2), got {}",
            out.repr().map(|r| r.to_string()).unwrap_or_default()
        ))
    })?;
    let view = array.as_array();
    if view.shape() != [n, 2] {
        return Err(PyValueError::new_err(format!(
            "the controller must return an array of shape ({n}, 2), got {:?}",
            view.shape()
        )));
    }
    Ok(view.rows().into_iter().map(|r| [r[0], r[1]]).collect())
}

/// Rows keyed by robot index, in index order.
pub(crate) fn by_index<T>(mut rows: Vec<(usize, T)>) -> Vec<T> {
    rows.sort_by_key(|r| r.0);
    rows.into_iter().map(|r| r.1).collect()
}

/// The first robot whose command is not finite (NaN or infinite), with that command.
pub(crate) fn non_finite(commands: &[[f64; 2]]) -> Option<(usize, [f64; 2])> {
    commands.iter().position(|c| !(c[0].is_finite() && c[1].is_finite())).map(|i| (i, commands[i]))
}

/// The error of a non-finite command: `who` gave it, for `robot` at `step` (counted from 0).
pub(crate) fn non_finite_error(who: &str, robot: usize, step: u64, command: [f64; 2]) -> PyErr {
    PyValueError::new_err(format!(
        "{who} gave robot {robot} a non-finite command at step {step}: [{}, {}] (a command must be finite)",
        command[0], command[1]
    ))
}

/// The team's commands for this step (`step`, counted from 0): those `act` gave, or the
/// Python law's answer to the rows (zeros when it raised, or when it answered a non-finite
/// command: that is its error, naming the robot and the step); and the rows. Row `k` is for
/// the `k`-th robot of `law.order` (robot index order).
pub(crate) fn ask_law(
    law: &mut PythonLaw,
    team: &TeamMembers,
    robots: &Query<(Entity, Measured)>,
    step: u64,
) -> (Vec<[f64; 5]>, Vec<[f64; 2]>) {
    if law.order.is_empty() {
        // (The experiment's own robots, in index order.)
        law.order = team.0.clone();
    }
    // Every robot of the team has the query's components: row k is law.order[k].
    let rows: Vec<[f64; 5]> =
        law.order.iter().map(|&e| row(robots.get(e).expect("a robot keeps its sensors").1)).collect();
    let n = rows.len();
    let commands = match law.pending.take() {
        Some(commands) => Some(commands),
        None => call_law(law, rows.clone()).and_then(|commands| match non_finite(&commands) {
            None => Some(commands),
            Some((k, c)) => {
                let robot = robots.get(law.order[k]).map(|(_, (r, ..))| r.index).unwrap_or(k);
                law.error = Some(non_finite_error("the controller", robot, step, c));
                None
            }
        }),
    };
    (rows, commands.unwrap_or_else(|| vec![[0.0; 2]; n]))
}

/// The target a row carries, if its robot has a receiver.
pub(crate) fn row_target(r: &[f64; 5]) -> Option<TransportTarget> {
    r[3].is_finite().then(|| TransportTarget { speed: r[3], direction: r[4] })
}

/// The Python law of a point-mass team: forces, clamped to each robot's limit; and, for
/// telemetry, the paper's sliding variables (10) of the row it was given.
pub(crate) fn point_mass_python(
    mut experiments: Query<(&SimClock, &TeamMembers, &mut PythonLaw)>,
    robots: Query<(Entity, Measured)>,
    mut commands: Query<(&ForceLimit, &mut ForceCommand, &mut SlidingVariables)>,
) {
    for (clock, team, mut law) in &mut experiments {
        point_mass_python_of(clock, team, &mut law, &robots, &mut commands);
    }
}

/// [`point_mass_python`] of one experiment.
fn point_mass_python_of(
    clock: &SimClock,
    team: &TeamMembers,
    law: &mut PythonLaw,
    robots: &Query<(Entity, Measured)>,
    commands: &mut Query<(&ForceLimit, &mut ForceCommand, &mut SlidingVariables)>,
) {
    let (rows, forces) = ask_law(law, team, robots, clock.step);
    for ((&e, u), r) in law.order.iter().zip(forces).zip(rows) {
        let Ok((limit, mut command, mut s)) = commands.get_mut(e) else { continue };
        let u = DVec2::new(u[0], u[1]);
        // (Finite: ask_law answers a non-finite command with zeros and the law's error.)
        command.0 = clamp_norm(u, limit.0);
        if let Some(target) = row_target(&r) {
            *s = cotransport::sim::control::sliding_mode::sliding_variables(DVec2::new(r[0], r[1]), &target);
        }
    }
}

/// The Python law of a differential-drive team: wheel torques, each within `max_torque`;
/// and, for telemetry, the heading and speed errors of the estimate it was given.
pub(crate) fn diff_drive_python(
    mut experiments: Query<(&SimClock, &TeamMembers, &mut PythonLaw)>,
    robots: Query<(Entity, Measured)>,
    mut torques: Query<(&DiffDrive, &mut WheelTorques, &mut SlidingVariables)>,
) {
    for (clock, team, mut law) in &mut experiments {
        diff_drive_python_of(clock, team, &mut law, &robots, &mut torques);
    }
}

/// [`diff_drive_python`] of one experiment.
fn diff_drive_python_of(
    clock: &SimClock,
    team: &TeamMembers,
    law: &mut PythonLaw,
    robots: &Query<(Entity, Measured)>,
    torques: &mut Query<(&DiffDrive, &mut WheelTorques, &mut SlidingVariables)>,
) {
    let (rows, out) = ask_law(law, team, robots, clock.step);
    for ((&e, [right, left]), r) in law.order.iter().zip(out).zip(rows) {
        let Ok((drive, mut tau, mut s)) = torques.get_mut(e) else { continue };
        let clamp = |x: f64| x.clamp(-drive.max_torque, drive.max_torque);
        *tau = WheelTorques { right: clamp(right), left: clamp(left) };
        if let Some(target) = row_target(&r) {
            // The row's velocity is the forward speed along the estimated heading.
            let speed = DVec2::new(r[0], r[1]).dot(DVec2::from_angle(r[2]));
            *s = cotransport::sim::control::heading_speed::sliding_variables(r[2], speed, &target);
        }
    }
}
