//! The Python module `cotransport._core` (PyO3): scenes, simulations and Python controllers
//! over the Rust library, which stays the one source of truth (the bindings add no physics).
//! The package `cotransport` (python/cotransport/) wraps it with the environments and the
//! DataFrame helpers.
//!
//! A Python controller is a registered custom law (`controller: Custom(name: "python")` for
//! point-mass teams, `"python_diff_drive"` for differential-drive ones) whose system, in
//! `SimSystems::Control`, hands Python an `(N, 5)` array whose row `i` is robot `i`'s own
//! measurements and target (`vx, vy, heading, v_des, phi`: m/s, m/s, rad, m/s, rad) and
//! takes back an `(N, 2)` array: forces (world frame, N) clamped to each robot's
//! `max_force` as the Rust laws clamp them, or wheel torques (right, left, N m) clamped to
//! `max_torque`. A simulation driven from outside (`external`) has no function: its step is
//! split at the sensors (`Simulation::sense`, then `act` with the commands), the way the
//! environments and [`batch`] step it.

use bevy::math::DVec2;
use bevy::prelude::*;
use cotransport::run::app::{SimError, Simulation as RustSimulation};
use cotransport::scene::{ControllerSpec, RobotKind, Scene as RustScene};
use cotransport::sim::control::custom::{CustomController, Params, register_controller};
use cotransport::sim::control::{ForceCommand, ForceLimit, SlidingVariables, TransportTarget, clamp_norm};
use cotransport::sim::physics::LoadState;
use cotransport::sim::robot::{DiffDrive, Robot, RobotKinematics, WheelTorques};
use cotransport::sim::schedule::{SimClock, SimStep, SimSystems};
use cotransport::sim::sensors::{HeadingSensor, StateEstimate, VelocitySensor};
use numpy::{PyArray2, PyArrayMethods, PyReadonlyArray2};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::path::PathBuf;

mod batch;

pyo3::create_exception!(
    _core,
    SimulationError,
    pyo3::exceptions::PyRuntimeError,
    "A simulation failed: a state became non-finite, left the world, broke its energy budget, or the code panicked."
);

/// The registered name of the Python law for a team of `kind`.
fn law_name(kind: RobotKind) -> &'static str {
    match kind {
        RobotKind::PointMass => "python",
        RobotKind::DiffDrive => "python_diff_drive",
    }
}

/// Makes `scene`'s team run the Python law of its kind.
fn use_python_law(scene: &mut RustScene) {
    // (A Python law reads no roles: every robot gets the command, as the scene's robots all
    // become leaders.)
    scene.set_controller(ControllerSpec::Custom(cotransport::sim::control::CustomLaw {
        name: law_name(scene.robot_kind()).into(),
        params: Params::new(),
    }));
}

/// The columns of a load's row ([`load_row`]).
const LOAD_COLUMNS: [&str; 7] = ["t", "x", "y", "theta", "vx", "vy", "omega"];

/// The load's row at `t` (s): `t`, its CG `x, y` (m), `theta` (rad), `vx, vy` (m/s),
/// `omega` (rad/s).
fn load_row(t: f64, s: &LoadState) -> [f64; 7] {
    [t, s.position.x, s.position.y, s.theta, s.velocity.x, s.velocity.y, s.omega]
}

/// A scene: parsed, validated, editable by field path.
#[pyclass(name = "Scene", module = "cotransport._core", from_py_object)]
#[derive(Clone)]
struct Scene {
    inner: RustScene,
}

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Walks `segments` of a JSON tree (object keys, list indexes; `*` for every list item).
fn set_json(
    tree: &mut serde_json::Value,
    segments: &[&str],
    value: &serde_json::Value,
    path: &str,
) -> Result<(), String> {
    let Some((head, rest)) = segments.split_first() else {
        *tree = value.clone();
        return Ok(());
    };
    match tree {
        serde_json::Value::Object(map) => match map.get_mut(*head) {
            Some(child) => set_json(child, rest, value, path),
            None => Err(format!(
                "{path}: no field '{head}' (fields: {})",
                map.keys().cloned().collect::<Vec<_>>().join(", ")
            )),
        },
        serde_json::Value::Array(items) if *head == "*" => {
            items.iter_mut().try_for_each(|item| set_json(item, rest, value, path))
        }
        serde_json::Value::Array(items) => {
            let n = items.len();
            let child = head.parse::<usize>().ok().and_then(|i| items.get_mut(i));
            match child {
                Some(child) => set_json(child, rest, value, path),
                None => Err(format!("{path}: '{head}' is not an index of a list of {n}")),
            }
        }
        _ => Err(format!("{path}: '{head}' goes below a value")),
    }
}

#[pymethods]
impl Scene {
    /// Reads, parses and validates a scene file (RON).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Scene> {
        RustScene::load(&path).map(|inner| Scene { inner }).map_err(value_error)
    }

    /// Parses and validates a scene from RON text.
    #[staticmethod]
    #[pyo3(signature = (text, name = "<string>"))]
    fn from_str(text: &str, name: &str) -> PyResult<Scene> {
        RustScene::from_ron_str(text, name).map(|inner| Scene { inner }).map_err(value_error)
    }

    /// The embedded default scene (the paper's Sec. VI-A).
    #[staticmethod]
    fn default() -> Scene {
        Scene { inner: RustScene::embedded_default() }
    }

    /// The scene as RON text.
    fn to_ron(&self) -> String {
        self.inner.to_ron()
    }

    /// The scene as JSON text (the same fields as the RON).
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.inner).map_err(value_error)
    }

    /// Sets the field at a dotted path (`load.mass`, `robots.2.attach`, `robots.*.mass`) to a
    /// value given as JSON text, then validates: an invalid value is a ValueError with the
    /// command line's message and field path, and the scene is left as it was.
    fn set_json(&mut self, path: &str, value: &str) -> PyResult<()> {
        let value: serde_json::Value = serde_json::from_str(value).map_err(value_error)?;
        let mut tree = serde_json::to_value(&self.inner).map_err(value_error)?;
        let segments: Vec<&str> = path.split('.').collect();
        set_json(&mut tree, &segments, &value, path).map_err(PyValueError::new_err)?;
        let scene: RustScene = serde_json::from_value(tree).map_err(|e| value_error(format!("{path}: {e}")))?;
        // Through the RON text, as a file would be: the same validation and messages.
        let checked = RustScene::from_ron_str(&scene.to_ron(), &self.inner.name).map_err(value_error)?;
        self.inner = checked;
        Ok(())
    }

    /// The scene's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// The number of robots.
    #[getter]
    fn robots(&self) -> usize {
        self.inner.robots.len()
    }

    /// Steps in the scene's duration.
    #[getter]
    fn duration_steps(&self) -> u64 {
        self.inner.duration_steps()
    }

    /// Step length, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.sim.dt
    }

    /// `"PointMass"` or `"DiffDrive"`.
    #[getter]
    fn robot_kind(&self) -> &'static str {
        self.inner.robot_kind().name()
    }

    /// Makes the team run a Python controller (`Simulation(scene, controller=fn)`).
    fn use_python_controller(&mut self) {
        use_python_law(&mut self.inner);
    }

    fn __repr__(&self) -> String {
        format!("Scene({:?}, {} robots)", self.inner.name, self.inner.robots.len())
    }
}

/// A simulation's Python controller: the callable (none for an `"external"` team, whose
/// commands come from `act`), the commands `act` gave for the step in progress, and the
/// first error the callable raised.
#[derive(Component)]
struct PythonLaw {
    callback: Option<Py<PyAny>>,
    pending: Option<Vec<[f64; 2]>>,
    error: Option<PyErr>,
    /// Robots in index order (filled at the first call).
    order: Vec<Entity>,
}

impl PythonLaw {
    /// Gives `sim` (built with the Python law) its law: `callback`, or none for commands
    /// from `act`.
    fn install(sim: &mut RustSimulation, callback: Option<Py<PyAny>>) {
        let world = sim.app.world_mut();
        let experiment = world
            .query_filtered::<Entity, With<cotransport::sim::experiment::Experiment>>()
            .single(world)
            .expect("one experiment");
        world.entity_mut(experiment).insert(PythonLaw { callback, pending: None, error: None, order: Vec::new() });
    }
}

/// A point-mass team's Python law.
struct PointMassLaw;
/// A differential-drive team's Python law.
struct DiffDriveLaw;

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
type Measured<'a> =
    (&'a Robot, &'a VelocitySensor, &'a HeadingSensor, Option<&'a StateEstimate>, Option<&'a TransportTarget>);

/// A robot's row, `vx, vy, heading, v_des, phi`: what it measured (m/s, m/s, rad) and the
/// target its receiver holds (m/s, rad; NaN for a robot with none, which under a Python
/// law does not happen: only the Rust leader–follower laws remove followers' receivers). A point mass gives its velocity and heading sensors; a differential-drive
/// robot its [`StateEstimate`], what the Rust laws read: its forward speed along its
/// estimated heading.
fn row((_, v, h, estimate, target): Measured<'_>) -> [f64; 5] {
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
const EXTERNAL: &str =
    "this simulation's commands come from outside (controller=\"external\"): step it with sense() and act(commands)";

/// Calls the Python law on the rows; `None` when it raised (the error is kept).
fn call_law(law: &mut PythonLaw, rows: Vec<[f64; 5]>) -> Option<Vec<[f64; 2]>> {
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
fn commands_of(out: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<[f64; 2]>> {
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
fn by_index<T>(mut rows: Vec<(usize, T)>) -> Vec<T> {
    rows.sort_by_key(|r| r.0);
    rows.into_iter().map(|r| r.1).collect()
}

/// The first robot whose command is not finite (NaN or infinite), with that command.
fn non_finite(commands: &[[f64; 2]]) -> Option<(usize, [f64; 2])> {
    commands.iter().position(|c| !(c[0].is_finite() && c[1].is_finite())).map(|i| (i, commands[i]))
}

/// The error of a non-finite command: `who` gave it, for `robot` at `step` (counted from 0).
fn non_finite_error(who: &str, robot: usize, step: u64, command: [f64; 2]) -> PyErr {
    PyValueError::new_err(format!(
        "{who} gave robot {robot} a non-finite command at step {step}: [{}, {}] (a command must be finite)",
        command[0], command[1]
    ))
}

/// The team's commands for this step (`step`, counted from 0): those `act` gave, or the
/// Python law's answer to the rows (zeros when it raised, or when it answered a non-finite
/// command: that is its error, naming the robot and the step); and the rows. Row `k` is for
/// the `k`-th robot of `law.order` (robot index order).
fn ask_law(law: &mut PythonLaw, robots: &Query<(Entity, Measured)>, step: u64) -> (Vec<[f64; 5]>, Vec<[f64; 2]>) {
    if law.order.is_empty() {
        law.order = by_index(robots.iter().map(|(e, (r, ..))| (r.index, e)).collect());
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
fn row_target(r: &[f64; 5]) -> Option<TransportTarget> {
    r[3].is_finite().then(|| TransportTarget { speed: r[3], direction: r[4] })
}

/// The Python law of a point-mass team: forces, clamped to each robot's limit; and, for
/// telemetry, the paper's sliding variables (10) of the row it was given.
fn point_mass_python(
    clock: Single<&SimClock>,
    mut law: Single<&mut PythonLaw>,
    robots: Query<(Entity, Measured)>,
    mut commands: Query<(&ForceLimit, &mut ForceCommand, &mut SlidingVariables)>,
) {
    let (rows, forces) = ask_law(&mut law, &robots, clock.step);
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
fn diff_drive_python(
    clock: Single<&SimClock>,
    mut law: Single<&mut PythonLaw>,
    robots: Query<(Entity, Measured)>,
    mut torques: Query<(&DiffDrive, &mut WheelTorques, &mut SlidingVariables)>,
) {
    let (rows, out) = ask_law(&mut law, &robots, clock.step);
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

/// A `SimulationError` with the failure's `step` and `entity` as attributes, and the CLI's
/// message.
fn sim_error(e: SimError) -> PyErr {
    let err = SimulationError::new_err(e.to_string());
    Python::attach(|py| {
        let value = err.value(py);
        let _ = value.setattr("step", e.step);
        let _ = value.setattr("entity", e.entity.clone());
        let _ = value.setattr("internal", e.internal);
    });
    err
}

/// Whether a Python exception is a KeyboardInterrupt (Ctrl-C).
fn is_interrupt(e: &PyErr) -> bool {
    Python::attach(|py| e.is_instance_of::<PyKeyboardInterrupt>(py))
}

/// A running simulation of a scene.
#[pyclass(name = "Simulation", module = "cotransport._core", unsendable)]
struct Simulation {
    inner: Option<RustSimulation>,
    kind: RobotKind,
    /// The team runs a Python law (a callable, or commands from `act`).
    python_law: bool,
    /// The commands come from `act` (`controller="external"`), not from a callable.
    external: bool,
    /// A step failed (or the Python law raised): `finish()` removes the output, as the CLI
    /// does, instead of committing it.
    failed: bool,
}

/// Steps run between two looks for Ctrl-C (Python's pending signals) in `run` and `step`.
const SIGNAL_EVERY: u64 = 1_000;

/// Runs `f(value)` with the GIL released, on this thread: `value` (a simulation, a batch's
/// channels) need not be `Send`, because it never leaves the thread.
///
/// # Safety
/// `value` must hold nothing bound to the GIL (no `Python<'_>`, `Bound`, `Borrowed`), and
/// `f` must touch Python objects only after taking the GIL back (`Python::attach`).
unsafe fn detached<T, R: Send>(py: Python<'_>, value: T, f: impl FnOnce(T) -> R + Send) -> R {
    struct SameThread<T>(T);
    // SAFETY: `detach` runs its closure on the calling thread, so the value does not cross
    // threads; the caller vouches that it holds nothing tied to the GIL.
    unsafe impl<T> Send for SameThread<T> {}
    let value = SameThread(value);
    py.detach(move || {
        let value = value;
        f(value.0)
    })
}

impl Simulation {
    fn sim(&mut self) -> PyResult<&mut RustSimulation> {
        self.inner.as_mut().ok_or_else(|| PyRuntimeError::new_err("this simulation is finished (finish() was called)"))
    }

    fn take_law_error(&mut self) -> Option<PyErr> {
        if !self.python_law {
            return None;
        }
        cotransport::sim::experiment::component_mut::<PythonLaw>(self.inner.as_mut()?.app.world_mut()).error.take()
    }

    /// The outcome of a step (or part of one): the law's error first, then the simulation's;
    /// either marks the run failed.
    ///
    /// A Ctrl-C that lands inside the Python law (a KeyboardInterrupt it raised) is an
    /// interruption, not a failure: that step ran with zero commands, the run stops after it.
    fn outcome(&mut self, r: Result<(), SimError>) -> PyResult<()> {
        let result = match self.take_law_error() {
            Some(e) if is_interrupt(&e) => {
                // (A failure of the same step still counts.)
                self.failed |= r.is_err();
                self.sim()?.mark_interrupted(2);
                return Err(e);
            }
            Some(e) => Err(e),
            None => r.map_err(sim_error),
        };
        self.failed |= result.is_err();
        result
    }

    /// Looks for Ctrl-C: raises KeyboardInterrupt (or what another Python signal handler
    /// raised), the run stopped at a step boundary. The summary says "interrupted" from then
    /// on, even if the run is stepped again.
    fn signals(&mut self, py: Python<'_>) -> PyResult<()> {
        if let Err(e) = py.check_signals() {
            self.sim()?.mark_interrupted(2);
            return Err(e);
        }
        Ok(())
    }

    /// Runs `n` steps, looking for Ctrl-C: an interrupt stops at a step boundary (the
    /// summary says "interrupted") and raises KeyboardInterrupt. A Rust law's steps run in
    /// chunks with the GIL released, the look between chunks; a Python law's one by one with
    /// it held (the law needs it every step), the look before each.
    fn advance(&mut self, py: Python<'_>, n: u64) -> PyResult<()> {
        if self.external {
            return Err(PyRuntimeError::new_err(EXTERNAL));
        }
        let start = std::time::Instant::now();
        let mut result = Ok(());
        if self.python_law {
            for _ in 0..n {
                result = self.signals(py).and_then(|_| {
                    let r = self.sim()?.step();
                    self.outcome(r)
                });
                if result.is_err() {
                    break;
                }
            }
        } else {
            let mut done = 0;
            while done < n && result.is_ok() {
                let chunk = (n - done).min(SIGNAL_EVERY);
                // SAFETY: a Rust law's simulation holds no Python object (no PythonLaw).
                let r = unsafe { detached(py, self.sim()?, move |sim| (0..chunk).try_for_each(|_| sim.step())) };
                done += chunk;
                result = self.outcome(r).and_then(|_| self.signals(py));
            }
        }
        // Wall time of stepping, for the summary's steps_per_s.
        self.sim()?.add_wall_time(start.elapsed().as_secs_f64());
        result
    }
}

/// An `(rows, columns)` float64 array over the rows' values, laid end to end in one buffer
/// that numpy takes over (no copy into numpy's own memory).
fn array2(py: Python<'_>, rows: Vec<Vec<f64>>, columns: usize) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let n = rows.len();
    let flat: Vec<f64> = rows.into_iter().flatten().collect();
    numpy::PyArray1::from_vec(py, flat).reshape([n, columns])
}

#[pymethods]
impl Simulation {
    /// A simulation of `scene`; with `out`, it streams the command line's files into that
    /// folder (committed by `finish()`); with `controller`, the team runs that Python function
    /// (see the module's docs); with `external`, it takes the team's commands from `act`.
    #[new]
    #[pyo3(signature = (scene, controller = None, out = None, external = false))]
    fn new(scene: &Scene, controller: Option<Py<PyAny>>, out: Option<PathBuf>, external: bool) -> PyResult<Simulation> {
        let mut scene = scene.inner.clone();
        let python_law = controller.is_some() || external;
        if python_law {
            use_python_law(&mut scene);
        } else if let ControllerSpec::Custom(cotransport::sim::control::CustomLaw { name, .. }) = &scene.controller
            && (name == "python" || name == "python_diff_drive")
        {
            return Err(PyValueError::new_err(format!(
                "the scene's controller is Custom(name: \"{name}\"): give the function, Simulation(scene, controller=fn), or step it yourself with Simulation(scene, controller=\"external\")"
            )));
        }
        let kind = scene.robot_kind();
        let mut sim = match out {
            Some(dir) => RustSimulation::with_output(&scene, &dir).map_err(|e| PyValueError::new_err(e.to_string()))?,
            None => RustSimulation::try_new(&scene).map_err(sim_error)?,
        };
        if python_law {
            PythonLaw::install(&mut sim, if external { None } else { controller });
        }
        Ok(Simulation { inner: Some(sim), kind, python_law, external, failed: false })
    }

    /// Advances `n` fixed steps (the first from its control on, after `sense()`); stops at
    /// the first failure, raising SimulationError, or at Ctrl-C (KeyboardInterrupt).
    #[pyo3(signature = (n = 1))]
    fn step(&mut self, py: Python<'_>, n: u64) -> PyResult<()> {
        self.advance(py, n)
    }

    /// Runs `steps` steps (default: the rest of the scene's duration).
    #[pyo3(signature = (steps = None))]
    fn run(&mut self, py: Python<'_>, steps: Option<u64>) -> PyResult<()> {
        let sim = self.sim()?;
        let n = steps.unwrap_or_else(|| sim.scene().duration_steps().saturating_sub(sim.steps()));
        self.advance(py, n)
    }

    /// Runs the first half of the next step (the events due, the supervisor, the broadcast,
    /// every robot's sensing) and returns what each robot's controller reads at it: the
    /// `(N, 5)` rows of `measurements()`. `act(commands)` finishes the step (or, with a
    /// function law or a Rust one, `step()`). A second call before `act` senses nothing new.
    fn sense<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let sim = self.sim()?;
        let start = std::time::Instant::now();
        let r = sim.sense();
        sim.add_wall_time(start.elapsed().as_secs_f64());
        self.outcome(r)?;
        self.measurements(py)
    }

    /// Finishes the step `sense()` began with these commands, `(N, 2)` (row `i` robot `i`:
    /// its force, N, or wheel torques, N m), clamped as a Python law's are. Needs a Python
    /// controller (`controller=fn`, whose answer it replaces for this step, or `"external"`).
    fn act(&mut self, commands: &Bound<'_, PyAny>) -> PyResult<()> {
        if !self.python_law {
            return Err(PyRuntimeError::new_err(
                "act() needs a Python controller: Simulation(scene, controller=\"external\") or controller=fn",
            ));
        }
        let n = self.sim()?.scene().robots.len();
        let commands = commands_of(commands, n)?;
        let sim = self.sim()?;
        if !sim.mid_step() {
            return Err(PyRuntimeError::new_err("act() finishes the step sense() began: call sense() first"));
        }
        if let Some((robot, c)) = non_finite(&commands) {
            // Refused before the step: the simulation stays where sense() left it.
            return Err(non_finite_error("act()", robot, sim.steps(), c));
        }
        cotransport::sim::experiment::component_mut::<PythonLaw>(sim.app.world_mut()).pending = Some(commands);
        let start = std::time::Instant::now();
        let r = sim.act();
        sim.add_wall_time(start.elapsed().as_secs_f64());
        self.outcome(r)
    }

    /// Whether `sense()` has begun a step that `act()` has not finished.
    #[getter]
    fn mid_step(&mut self) -> PyResult<bool> {
        Ok(self.sim()?.mid_step())
    }

    /// Simulated time, s.
    #[getter]
    fn time(&mut self) -> PyResult<f64> {
        Ok(cotransport::sim::experiment::component::<SimClock>(self.sim()?.app.world()).time())
    }

    /// Steps completed.
    #[getter]
    fn steps(&mut self) -> PyResult<u64> {
        Ok(self.sim()?.steps())
    }

    /// The load's state: `t` (s), `x`, `y` (its CG, m), `theta` (rad), `vx`, `vy` (m/s),
    /// `omega` (rad/s).
    fn load_state(&mut self) -> PyResult<std::collections::BTreeMap<&'static str, f64>> {
        let sim = self.sim()?;
        let t = cotransport::sim::experiment::component::<SimClock>(sim.app.world()).time();
        let row = load_row(t, &sim.load_state());
        Ok(LOAD_COLUMNS.into_iter().zip(row).collect())
    }

    /// The columns of `robot_states()`.
    #[getter]
    fn robot_columns(&self) -> Vec<&'static str> {
        // `robots.csv`'s names for the same quantities.
        cotransport::sim::telemetry::robot_state_columns(self.kind).to_vec()
    }

    /// The robots' true states, an `(N, 9)` float64 array, row `i` robot `i`: position (m),
    /// velocity (m/s), heading (rad), the sliding variables their laws computed, and their
    /// commands (forces, N, or wheel torques, N m). See `robot_columns`. These are the rows
    /// `robots.csv` records: the state as the last sensing saw it (the start of the last
    /// whole step, `time - dt`, or the step `sense()` began), with the commands computed
    /// from it; `load_state()` is the load now.
    fn robot_states<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let kind = self.kind;
        let sim = self.sim()?;
        let world = sim.app.world_mut();
        let rows: Vec<(usize, Vec<f64>)> = world
            .query::<(
                &Robot,
                &RobotKinematics,
                &cotransport::sim::control::SlidingVariables,
                Option<&ForceCommand>,
                Option<&WheelTorques>,
            )>()
            .iter(world)
            .map(|(r, k, s, f, tau)| {
                let command = match (kind, f, tau) {
                    (RobotKind::PointMass, Some(f), _) => [f.0.x, f.0.y],
                    (RobotKind::DiffDrive, _, Some(t)) => [t.right, t.left],
                    _ => [0.0, 0.0],
                };
                let v = vec![
                    k.position.x,
                    k.position.y,
                    k.velocity.x,
                    k.velocity.y,
                    k.heading,
                    s.s1,
                    s.s2,
                    command[0],
                    command[1],
                ];
                (r.index, v)
            })
            .collect();
        array2(py, by_index(rows), 9)
    }

    /// What each robot's sensors hold, an `(N, 5)` float64 array `vx, vy, heading, v_des,
    /// phi` (row `i` robot `i`): the rows a Python law is given. After `sense()`, the readings
    /// of the step begun (the state at `time`); after a whole step, those that step began
    /// with (one step old). A point mass reads its velocity (m/s) and heading (rad) sensors; a
    /// differential-drive robot its state estimate (encoders and compass, filtered when the
    /// scene's sensors are noisy): its forward speed along its estimated heading. The target
    /// is its receiver's (m/s, rad; every robot has one under a Python law).
    fn measurements<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let world = self.sim()?.app.world_mut();
        let rows: Vec<(usize, Vec<f64>)> =
            world.query::<Measured>().iter(world).map(|m| (m.0.index, row(m).to_vec())).collect();
        array2(py, by_index(rows), 5)
    }

    /// Each robot's limit: its `max_force` (N) for point masses, `max_torque` (N m) for
    /// differential-drive robots, in robot order.
    fn limits(&mut self) -> PyResult<Vec<f64>> {
        let world = self.sim()?.app.world_mut();
        let rows: Vec<(usize, f64)> = world
            .query::<(&Robot, Option<&ForceLimit>, Option<&DiffDrive>)>()
            .iter(world)
            .map(|(r, f, d)| (r.index, d.map(|d| d.max_torque).or(f.map(|f| f.0)).unwrap_or(0.0)))
            .collect();
        Ok(by_index(rows))
    }

    /// The internal force of the forces the team applied in the last step, N (`load.csv`'s
    /// `internal_force`: the robots' applied force norms summed, less the norm of their sum).
    fn internal_force(&mut self) -> PyResult<f64> {
        Ok(cotransport::sim::experiment::component::<cotransport::sim::telemetry::Recorder>(self.sim()?.app.world())
            .metrics
            .last_internal_n)
    }

    /// The command in force, `(v_des, phi)` (m/s, rad): the environment's broadcast.
    fn command(&mut self) -> PyResult<(f64, f64)> {
        let c = cotransport::sim::experiment::component::<cotransport::sim::control::BroadcastCommand>(
            self.sim()?.app.world(),
        )
        .0;
        Ok((c.speed, c.direction))
    }

    /// The summary so far, as JSON text (the fields of `summary.json`).
    fn summary_json(&mut self) -> PyResult<String> {
        Ok(self.sim()?.summary().to_json())
    }

    /// Writes the files recorded so far and the summary up to now into `dir` (a simulation
    /// made with `out`); the run goes on.
    fn write(&mut self, dir: PathBuf) -> PyResult<String> {
        let sim = self.sim()?;
        sim.snapshot(&dir).map(|s| s.to_json()).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Ends the run as the command line does: observes the final state (after `sense()`,
    /// the state it sensed), commits the files (with `out`) and returns the summary as JSON
    /// text. An `"external"` team has no law to answer that observation: `controller`, a
    /// function of the rows as a Python law is, gives the commands `robots.csv`'s final row
    /// records (so that the files equal, bit for bit, a run with that law); without it they
    /// are zeros. An error the Python law raises at that observation is raised here and the
    /// output removed. The simulation is closed after it.
    #[pyo3(signature = (controller = None))]
    fn finish(&mut self, controller: Option<Py<PyAny>>) -> PyResult<String> {
        if controller.is_some() && !self.external {
            return Err(PyValueError::new_err(
                "finish(controller) is for an \"external\" simulation: this one's law answers its final observation",
            ));
        }
        let mut law_error = None;
        if !self.failed {
            let external = self.external;
            let sim = self.sim().map_err(|_| PyRuntimeError::new_err("this simulation is already finished"))?;
            if external {
                let n = sim.scene().robots.len();
                let mut law = cotransport::sim::experiment::component_mut::<PythonLaw>(sim.app.world_mut());
                match controller {
                    Some(f) => law.callback = Some(f),
                    None => law.pending = Some(vec![[0.0; 2]; n]),
                }
            }
            sim.observe_final();
            law_error = self.take_law_error();
        }
        let mut sim =
            self.inner.take().ok_or_else(|| PyRuntimeError::new_err("this simulation is already finished"))?;
        if let Some(e) = law_error {
            if is_interrupt(&e) {
                // Ctrl-C at the final observation: the run is kept, as interrupted.
                sim.mark_interrupted(2);
                sim.finish().map_err(|e| SimulationError::new_err(e.to_string()))?;
            } else {
                sim.abort();
            }
            return Err(e);
        }
        if self.failed {
            sim.abort();
            return Err(PyRuntimeError::new_err(
                "this simulation failed: its output was removed, as the command line does",
            ));
        }
        sim.finish().map(|s| s.to_json()).map_err(|e| SimulationError::new_err(e.to_string()))
    }

    /// The number of robots.
    #[getter]
    fn robots(&mut self) -> PyResult<usize> {
        Ok(self.sim()?.scene().robots.len())
    }
}

fn threads_or_cores(threads: Option<usize>) -> usize {
    threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
}

/// Runs `count` trials of `scene` (seeds derived from `seed`, default the scene's) for `steps`
/// steps each (default its duration) on `threads` threads, writing `trials.csv`,
/// `summary.json` and each trial's files under `out`, as `cotransport --trials` does.
/// Returns the summary JSON.
#[pyfunction]
#[pyo3(signature = (scene, count, out, steps = None, seed = None, threads = None))]
fn trials(
    scene: &Scene,
    count: usize,
    out: PathBuf,
    steps: Option<u64>,
    seed: Option<u64>,
    threads: Option<usize>,
) -> PyResult<String> {
    let scene = &scene.inner;
    let steps = steps.unwrap_or_else(|| scene.duration_steps());
    let seed = seed.unwrap_or(scene.sim.seed);
    let result = cotransport::run::trials::run_trials(scene, steps, count, seed, threads_or_cores(threads), Some(&out))
        .map_err(|e| SimulationError::new_err(e.to_string()))?;
    result.write(&out, &scene.name, seed).map_err(|e| PyValueError::new_err(e.to_string()))?;
    std::fs::read_to_string(out.join("summary.json")).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Runs a sweep of `scene` over `sets` (each `NAME=VALUES`, as `cotransport sweep --set`)
/// into `out/sweep.csv` and `sweep.json`; returns the path of `sweep.csv`.
#[pyfunction]
#[pyo3(signature = (scene, sets, out, steps = None, threads = None))]
fn sweep(
    scene: &Scene,
    sets: Vec<String>,
    out: PathBuf,
    steps: Option<u64>,
    threads: Option<usize>,
) -> PyResult<PathBuf> {
    let params = sets
        .iter()
        .map(|s| cotransport::run::sweep::parse_set(s).map_err(|e| PyValueError::new_err(format!("--set {s}: {e}"))))
        .collect::<PyResult<Vec<_>>>()?;
    let options = cotransport::run::sweep::SweepOptions {
        out: out.clone(),
        steps,
        threads: threads_or_cores(threads),
        resume: false,
        shard: None,
        progress: false,
        inject_panic: None,
    };
    cotransport::run::sweep::run_sweep(&scene.inner, params, &options).map_err(value_error)?;
    Ok(out.join("sweep.csv"))
}

/// The stability analysis of Sec. V of a point-mass scene, as the JSON `cotransport analyze`
/// prints.
#[pyfunction]
#[pyo3(signature = (scene, margin = (1e-3, 1e-3)))]
fn analyze(scene: &Scene, margin: (f64, f64)) -> PyResult<String> {
    let options = cotransport::tools::analysis::AnalysisOptions { margin: [margin.0, margin.1], ..Default::default() };
    let analysis = cotransport::tools::analysis::analyze(&scene.inner, &options).map_err(value_error)?;
    Ok(analysis.to_json())
}

/// Draws a run's, trials' or sweep's figures (PNG and SVG) into `dir/figures/`, as
/// `cotransport plot` does; returns the files written.
#[pyfunction]
fn plot(dir: PathBuf) -> PyResult<Vec<PathBuf>> {
    cotransport::tools::figures::plot_dir(&dir, cotransport::tools::figures::Formats::default()).map_err(value_error)
}

/// `cotransport._core`.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    register_controller("python", PointMassLaw);
    register_controller("python_diff_drive", DiffDriveLaw);
    m.add_class::<Scene>()?;
    m.add_class::<Simulation>()?;
    m.add_class::<batch::Batch>()?;
    m.add_function(wrap_pyfunction!(trials, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(analyze, m)?)?;
    m.add_function(wrap_pyfunction!(plot, m)?)?;
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    Ok(())
}
