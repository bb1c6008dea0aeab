//! `cotransport.Simulation`: a scene's run stepped from Python (a Rust law, a Python
//! callable, or commands from `act`), its state and files.

use crate::law::{
    EXTERNAL, Measured, PythonLaw, by_index, commands_of, non_finite, non_finite_error, row, use_python_law,
};
use crate::scene::Scene;
use bevy::prelude::*;
use cotransport::run::app::{SimError, Simulation as RustSimulation};
use cotransport::scene::{ControllerSpec, RobotKind};
use cotransport::sim::control::{ForceCommand, ForceLimit};
use cotransport::sim::physics::LoadState;
use cotransport::sim::robot::{DiffDrive, Robot, RobotKinematics, WheelTorques};
use cotransport::sim::schedule::SimClock;
use numpy::{PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::path::PathBuf;
pyo3::create_exception!(
    _core,
    SimulationError,
    pyo3::exceptions::PyRuntimeError,
    "A simulation failed: a state became non-finite, left the world, broke its energy budget, or the code panicked."
);

/// The columns of a load's row ([`load_row`]).
pub(crate) const LOAD_COLUMNS: [&str; 7] = ["t", "x", "y", "theta", "vx", "vy", "omega"];

/// The load's row at `t` (s): `t`, its CG `x, y` (m), `theta` (rad), `vx, vy` (m/s),
/// `omega` (rad/s).
pub(crate) fn load_row(t: f64, s: &LoadState) -> [f64; 7] {
    [t, s.position.x, s.position.y, s.theta, s.velocity.x, s.velocity.y, s.omega]
}

/// A `SimulationError` with the failure's `step` and `entity` as attributes, and the CLI's
/// message.
pub(crate) fn sim_error(e: SimError) -> PyErr {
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
pub(crate) fn is_interrupt(e: &PyErr) -> bool {
    Python::attach(|py| e.is_instance_of::<PyKeyboardInterrupt>(py))
}

/// A running simulation of a scene.
#[pyclass(name = "Simulation", module = "cotransport._core", unsendable)]
pub(crate) struct Simulation {
    pub(crate) inner: Option<RustSimulation>,
    pub(crate) kind: RobotKind,
    /// The team runs a Python law (a callable, or commands from `act`).
    pub(crate) python_law: bool,
    /// The commands come from `act` (`controller="external"`), not from a callable.
    pub(crate) external: bool,
    /// A step failed (or the Python law raised): `finish()` removes the output, as the CLI
    /// does, instead of committing it.
    pub(crate) failed: bool,
    /// The summary `finish()` returned (its bytes are `summary_bytes()`'s after it).
    pub(crate) finished: Option<cotransport::sim::telemetry::Summary>,
}

/// Steps run between two looks for Ctrl-C (Python's pending signals) in `run` and `step`.
pub(crate) const SIGNAL_EVERY: u64 = 1_000;

/// Runs `f(value)` with the GIL released, on this thread: `value` (a simulation, a batch's
/// channels) need not be `Send`, because it never leaves the thread.
///
/// # Safety
/// `value` must hold nothing bound to the GIL (no `Python<'_>`, `Bound`, `Borrowed`), and
/// `f` must touch Python objects only after taking the GIL back (`Python::attach`).
pub(crate) unsafe fn detached<T, R: Send>(py: Python<'_>, value: T, f: impl FnOnce(T) -> R + Send) -> R {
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
        self.inner.as_mut()?.experiment_state_mut::<PythonLaw>().error.take()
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
pub(crate) fn array2(py: Python<'_>, rows: Vec<Vec<f64>>, columns: usize) -> PyResult<Bound<'_, PyArray2<f64>>> {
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
        Ok(Simulation { inner: Some(sim), kind, python_law, external, failed: false, finished: None })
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
        sim.experiment_state_mut::<PythonLaw>().pending = Some(commands);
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
        Ok(self.sim()?.experiment_state::<SimClock>().time())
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
        let t = sim.experiment_state::<SimClock>().time();
        let row = load_row(t, &sim.load_state());
        Ok(LOAD_COLUMNS.into_iter().zip(row).collect())
    }

    /// The columns of `robot_states()`.
    #[getter]
    fn robot_columns(&self) -> Vec<&'static str> {
        // `robots.csv`'s names for the same quantities.
        cotransport::sim::telemetry::robot_state_columns(self.kind).to_vec()
    }

    /// The robots' true states, an `(N, 11)` float64 array, row `i` robot `i`: position (m),
    /// velocity (m/s), heading (rad), the sliding variables their laws computed, and their
    /// commands (forces, N, or wheel torques, N m), and the force each one's grasp exerted on the
    /// load over the last step taken (world frame, N: one step later than the same row of
    /// `robots.csv`, whose row at `t_k` has the step that ended at `t_k`). See `robot_columns`. These are the rows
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
                Option<&cotransport::sim::grasp::GripForce>,
            )>()
            .iter(world)
            .map(|(r, k, s, f, tau, grip)| {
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
                    grip.map_or(0.0, |g| g.0.x),
                    grip.map_or(0.0, |g| g.0.y),
                ];
                (r.index, v)
            })
            .collect();
        array2(py, by_index(rows), 11)
    }

    /// What each robot's camera read last (scenes with `vision`), an `(N, 4)` float64 array,
    /// row `i` robot `i`: `load_seen` (1 or 0), `load_bearing` (rad, from its heading),
    /// `load_range` (m, from its centre; both 0 when not seen) and `goal_seen` (1, or 0: the load
    /// hides the goal), `robots.csv`'s camera columns. A robot without a camera reads zeros.
    fn camera_readings<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        use cotransport::sim::sensors::vision::{GoalSeen, LoadSeen};
        let sim = self.sim()?;
        let world = sim.app.world_mut();
        let rows: Vec<(usize, Vec<f64>)> = world
            .query::<(&Robot, Option<(&LoadSeen, &GoalSeen)>)>()
            .iter(world)
            .map(|(r, seen)| {
                let (l, g) = seen.map_or((LoadSeen::default(), false), |(l, g)| (*l, g.0));
                (r.index, vec![l.seen as u8 as f64, l.bearing, l.range, g as u8 as f64])
            })
            .collect();
        array2(py, by_index(rows), 4)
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
        Ok(self.sim()?.experiment_state::<cotransport::sim::telemetry::Recorder>().metrics.last_internal_n)
    }

    /// The command in force, `(v_des, phi)` (m/s, rad): the environment's broadcast.
    fn command(&mut self) -> PyResult<(f64, f64)> {
        let c = self.sim()?.experiment_state::<cotransport::sim::control::BroadcastCommand>().0;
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
                let mut law = sim.experiment_state_mut::<PythonLaw>();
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
        let summary = sim.finish().map_err(|e| SimulationError::new_err(e.to_string()))?;
        let json = summary.to_json();
        self.finished = Some(summary);
        Ok(json)
    }

    /// The summary as bytes, every number exact (`Summary::to_bytes`): the one `finish()`
    /// returned once it has run, else the summary so far. What a comparison's row is made of
    /// (`compare_table`).
    fn summary_bytes<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
        let bytes = match &self.finished {
            Some(summary) => summary.to_bytes(),
            None => self.sim()?.summary().to_bytes(),
        };
        Ok(pyo3::types::PyBytes::new(py, &bytes))
    }

    /// The number of robots.
    #[getter]
    fn robots(&mut self) -> PyResult<usize> {
        Ok(self.sim()?.scene().robots.len())
    }

    /// The simulation's whole state now, between two steps, as bytes: the scene, whether the
    /// team runs a Python law, and everything its future depends on (rapier's bodies, contacts
    /// and joints, every component, every random stream, the running metrics). The rows
    /// already written to `out`, and a Python law's own state, are not in it.
    fn snapshot<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
        let (python_law, external) = (self.python_law, self.external);
        if self.failed {
            return Err(PyRuntimeError::new_err("this simulation failed: its state is not one to go on from"));
        }
        let sim = self.sim()?;
        let state = sim.state().map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let snapshot =
            Snapshot { scene: sim.scene().to_ron(), name: sim.scene().name.clone(), python_law, external, state };
        Ok(pyo3::types::PyBytes::new(py, &cotransport::run::checkpoint::seal(&snapshot)))
    }

    /// A simulation that goes on from `data` (a `snapshot()`) exactly as the one it was taken
    /// from would: built from the snapshot's scene and given its state. `out`: its rows from
    /// the snapshot's step on stream into that folder. A team that ran a Python function
    /// needs it again (`controller`); an `"external"` one takes its commands from `act`.
    #[staticmethod]
    #[pyo3(signature = (data, out = None, controller = None))]
    fn restore(data: &[u8], out: Option<PathBuf>, controller: Option<Py<PyAny>>) -> PyResult<Simulation> {
        let snapshot: Snapshot = cotransport::run::checkpoint::unseal(data, "the snapshot")
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let ran_a_function = snapshot.python_law && !snapshot.external;
        if ran_a_function && controller.is_none() {
            return Err(PyValueError::new_err(
                "this snapshot's team ran a Python function: restore(data, controller=fn) gives it back",
            ));
        }
        if controller.is_some() && !ran_a_function {
            return Err(PyValueError::new_err(
                "restore(controller=...) is for a snapshot of a team that ran a Python function",
            ));
        }
        let mut scene =
            cotransport::scene::Scene::parse(&snapshot.scene, &snapshot.name, None, &crate::law::python_laws())
                .map_err(|e| PyValueError::new_err(format!("the snapshot's scene: {e}")))?;
        if snapshot.python_law {
            use_python_law(&mut scene);
        }
        let mut sim = RustSimulation::restore(&scene, &snapshot.state, None)
            .map_err(|e| PyValueError::new_err(format!("the snapshot: {e}")))?;
        // (The folder only once the state is given: a refused snapshot writes nothing.)
        if let Some(dir) = out {
            let output = cotransport::sim::telemetry::OutputDir::create(&dir, &scene.robots_header())
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            sim.attach_output(output);
        }
        if snapshot.python_law {
            PythonLaw::install(&mut sim, if snapshot.external { None } else { controller });
        }
        Ok(Simulation {
            inner: Some(sim),
            kind: scene.robot_kind(),
            python_law: snapshot.python_law,
            external: snapshot.external,
            failed: false,
            finished: None,
        })
    }

    /// The scene it runs (with a Python law, the scene as that law made it).
    #[getter]
    fn scene(&mut self) -> PyResult<Scene> {
        Ok(Scene { inner: self.sim()?.scene().clone() })
    }
}

/// What `Simulation.snapshot()` holds (sealed as a checkpoint is: `run::checkpoint::seal`).
#[derive(serde::Serialize, serde::Deserialize)]
pub(crate) struct Snapshot {
    /// The scene's RON.
    pub(crate) scene: String,
    /// Its name.
    pub(crate) name: String,
    /// The team ran a Python law.
    pub(crate) python_law: bool,
    /// Its commands came from `act`.
    pub(crate) external: bool,
    /// The experiment's state.
    pub(crate) state: cotransport::sim::snapshot::ExperimentState,
}

/// `threads`, or every core.
pub(crate) fn threads_or_cores(threads: Option<usize>) -> usize {
    threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
}
