//! Many simulations stepped in one call, on Rust threads: `cotransport._core.Batch`, under
//! `cotransport.env.CotransportVecEnv`. Each worker thread builds and owns its share of the
//! simulations (a Bevy `App` does not move between threads), all of them driven from outside
//! (`controller="external"`): one call hands every worker its robots' commands, each finishes
//! its simulations' steps and senses the next, and the replies come back as `(E, N, ...)`
//! arrays. The GIL is released while the workers run.

use crate::law::{Measured, PythonLaw, by_index, row};
use crate::scene::Scene;
use bevy::prelude::*;
use cotransport::run::app::Simulation as RustSimulation;
use cotransport::scene::Scene as RustScene;
use cotransport::sim::physics::{Load, LoadState};
use cotransport::sim::schedule::SimClock;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray3};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::sync::mpsc::{Receiver, Sender, channel};

/// What one simulation reports after a call: its load (`t, x, y, theta, vx, vy, omega`), the
/// internal force of its last step (N), the command that was in force during it (`v_des`,
/// `phi`) and its steps, all taken when that step ended, before the next one is sensed (as
/// `CotransportParallelEnv` takes them); then its robots' sensor rows for the step begun, and
/// its failure, if it failed.
#[derive(Clone)]
struct Report {
    rows: Vec<[f64; 5]>,
    load: [f64; 7],
    internal_n: f64,
    command: [f64; 2],
    steps: u64,
    error: Option<String>,
}

/// A job for a worker; `usize`s are indexes into its own simulations.
enum Job {
    /// Sense the next step of every simulation.
    Sense,
    /// Act with these commands (one `Vec` per simulation), then sense the next step.
    Act(Vec<Vec<[f64; 2]>>),
    /// Rebuild these simulations from their scenes (seeded anew) and sense.
    Reset(Vec<(usize, RustScene)>),
}

/// A worker thread and its share of the simulations (`first..first + count`).
struct Worker {
    jobs: Sender<Job>,
    replies: Receiver<Result<Vec<Report>, String>>,
    first: usize,
    count: usize,
}

/// A simulation made to be driven from outside.
fn external(scene: &RustScene) -> Result<RustSimulation, String> {
    let mut scene = scene.clone();
    crate::law::use_python_law(&mut scene);
    let mut sim = RustSimulation::try_new(&scene).map_err(|e| e.to_string())?;
    PythonLaw::install(&mut sim, None);
    Ok(sim)
}

/// A simulation of the batch, with its queries made once (a query made anew costs more than
/// a paper team's step).
struct Env {
    sim: RustSimulation,
    robots: QueryState<Measured<'static>>,
    load: QueryState<&'static LoadState, With<Load>>,
    /// Robots in index order.
    order: Vec<Entity>,
    /// Its failure, if it failed (it stays so until reset).
    failed: Option<String>,
}

impl Env {
    fn new(scene: &RustScene) -> Result<Env, String> {
        let mut sim = external(scene)?;
        let world = sim.app.world_mut();
        let order = by_index(
            world.query::<(Entity, &cotransport::sim::robot::Robot)>().iter(world).map(|(e, r)| (r.index, e)).collect(),
        );
        let robots = world.query::<Measured>();
        let load = world.query_filtered::<&LoadState, With<Load>>();
        Ok(Env { sim, robots, load, order, failed: None })
    }

    /// Finishes the step begun with `commands` (unless failed), senses the next, reports.
    fn act(&mut self, commands: Vec<[f64; 2]>) -> Report {
        if self.failed.is_none() {
            self.sim.experiment_state_mut::<PythonLaw>().pending = Some(commands);
            self.failed = self.sim.act().err().map(|e| e.to_string());
        }
        self.report()
    }

    /// Reports the state the last step ended in, then senses the next step (unless failed)
    /// and adds its rows.
    fn report(&mut self) -> Report {
        let world = self.sim.app.world();
        let clock = *self.sim.experiment_state::<SimClock>();
        let s = *self.load.single(world).expect("one load");
        let c = self.sim.experiment_state::<cotransport::sim::control::BroadcastCommand>().0;
        let mut report = Report {
            rows: Vec::new(),
            load: crate::simulation::load_row(clock.time(), &s),
            internal_n: self.sim.experiment_state::<cotransport::sim::telemetry::Recorder>().metrics.last_internal_n,
            command: [c.speed, c.direction],
            steps: clock.step,
            error: None,
        };
        if self.failed.is_none() {
            self.failed = self.sim.sense().err().map(|e| e.to_string());
        }
        let world = self.sim.app.world();
        let robots = &mut self.robots;
        report.rows = self.order.iter().map(|&e| robots.get(world, e).map(row).unwrap_or([f64::NAN; 5])).collect();
        report.error = self.failed.clone();
        report
    }
}

/// A worker's loop: builds its simulations and says whether it could (an empty report, or
/// the error), then answers jobs until the batch is dropped.
fn work(scenes: Vec<RustScene>, jobs: Receiver<Job>, replies: Sender<Result<Vec<Report>, String>>) {
    let built: Result<Vec<Env>, String> = scenes.iter().map(Env::new).collect();
    let mut envs = match built {
        Ok(envs) => {
            if replies.send(Ok(Vec::new())).is_err() {
                return;
            }
            envs
        }
        Err(e) => {
            let _ = replies.send(Err(e));
            return;
        }
    };
    while let Ok(job) = jobs.recv() {
        let reply = match job {
            Job::Sense => Ok(envs.iter_mut().map(Env::report).collect()),
            Job::Act(commands) => Ok(envs.iter_mut().zip(commands).map(|(env, c)| env.act(c)).collect()),
            Job::Reset(rebuild) => {
                let mut out = Ok(());
                for (k, scene) in rebuild {
                    match Env::new(&scene) {
                        Ok(env) => envs[k] = env,
                        Err(e) => out = Err(e),
                    }
                }
                out.map(|_| envs.iter_mut().map(Env::report).collect())
            }
        };
        if replies.send(reply).is_err() {
            break;
        }
    }
}

/// `E` simulations of scenes with the same number of robots, stepped together on threads.
#[pyclass(name = "Batch", module = "cotransport._core", unsendable)]
pub struct Batch {
    workers: Vec<Worker>,
    scenes: Vec<RustScene>,
    robots: usize,
    last: Vec<Report>,
}

impl Batch {
    /// Sends each worker its job and gathers the reports in simulation order, with the GIL
    /// released. Every worker that took the job is waited for, so that none is left a reply
    /// ahead.
    fn call(&mut self, py: Python<'_>, mut job: impl FnMut(&Worker) -> Job) -> PyResult<()> {
        let sent: Vec<bool> = self.workers.iter().map(|w| w.jobs.send(job(w)).is_ok()).collect();
        let replies = gather(py, &self.workers, &sent);
        let mut last = Vec::with_capacity(self.scenes.len());
        for r in replies {
            last.extend(r.map_err(PyRuntimeError::new_err)?);
        }
        self.last = last;
        Ok(())
    }

    fn flat<const K: usize>(&self, f: impl Fn(&Report) -> [f64; K]) -> Vec<f64> {
        self.last.iter().flat_map(f).collect()
    }
}

/// One reply from each worker that was `sent` a job (a stopped worker's is an error).
fn gather(py: Python<'_>, workers: &[Worker], sent: &[bool]) -> Vec<Result<Vec<Report>, String>> {
    // SAFETY: channels and flags: nothing tied to the GIL.
    unsafe {
        crate::simulation::detached(py, (workers, sent), |(workers, sent)| {
            let stopped = || Err("a batch worker stopped".to_string());
            workers
                .iter()
                .zip(sent)
                .map(|(w, &sent)| if sent { w.replies.recv().unwrap_or_else(|_| stopped()) } else { stopped() })
                .collect()
        })
    }
}

#[pymethods]
impl Batch {
    /// A batch of simulations of `scenes` (each driven from outside, as
    /// `Simulation(scene, controller="external")`), on `threads` worker threads (default:
    /// the cores, at most one per simulation). Every scene must have the same number of
    /// robots. The first step of each is sensed.
    #[new]
    #[pyo3(signature = (scenes, threads = None))]
    fn new(py: Python<'_>, scenes: Vec<Scene>, threads: Option<usize>) -> PyResult<Batch> {
        let scenes: Vec<RustScene> = scenes.into_iter().map(|s| s.inner).collect();
        let Some(first) = scenes.first() else {
            return Err(PyValueError::new_err("a batch needs at least one scene"));
        };
        let robots = first.robots.len();
        if let Some((k, s)) = scenes.iter().enumerate().find(|(_, s)| s.robots.len() != robots) {
            return Err(PyValueError::new_err(format!(
                "scenes[{k}] ({}) has {} robots, scenes[0] {robots}: a batch's scenes have the same number",
                s.name,
                s.robots.len()
            )));
        }
        let threads = crate::simulation::threads_or_cores(threads).clamp(1, scenes.len());
        let mut workers = Vec::with_capacity(threads);
        let mut first = 0;
        for w in 0..threads {
            // An even share, the first ones one more.
            let count = scenes.len() / threads + usize::from(w < scenes.len() % threads);
            let share = scenes[first..first + count].to_vec();
            let (jobs, job_rx) = channel();
            let (reply_tx, replies) = channel();
            std::thread::Builder::new()
                .name(format!("cotransport-batch-{w}"))
                .spawn(move || work(share, job_rx, reply_tx))
                .map_err(|e| PyRuntimeError::new_err(format!("cannot start a batch worker: {e}")))?;
            workers.push(Worker { jobs, replies, first, count });
            first += count;
        }
        // Each worker says whether its simulations could be built (a scene's error otherwise).
        for r in gather(py, &workers, &vec![true; workers.len()]) {
            r.map_err(PyValueError::new_err)?;
        }
        let mut batch = Batch { workers, scenes, robots, last: Vec::new() };
        batch.call(py, |_| Job::Sense)?;
        Ok(batch)
    }

    /// The number of simulations, `E`.
    fn __len__(&self) -> usize {
        self.scenes.len()
    }

    /// Robots per simulation, `N`.
    #[getter]
    fn robots(&self) -> usize {
        self.robots
    }

    /// Worker threads.
    #[getter]
    fn threads(&self) -> usize {
        self.workers.len()
    }

    /// Finishes every simulation's step with `commands`, an `(E, N, 2)` float64 array (row
    /// `[e, i]`: robot `i` of simulation `e`, its force, N, or wheel torques, N m, clamped as
    /// a Python law's are), then senses each one's next step. A failed simulation stays as it
    /// failed (see `errors`) until `reset`.
    fn act(&mut self, py: Python<'_>, commands: PyReadonlyArray3<'_, f64>) -> PyResult<()> {
        let view = commands.as_array();
        let (e, n) = (self.scenes.len(), self.robots);
        if view.shape() != [e, n, 2] {
            return Err(PyValueError::new_err(format!(
                "the commands must be an array of shape ({e}, {n}, 2), got {:?}",
                view.shape()
            )));
        }
        let per_sim: Vec<Vec<[f64; 2]>> =
            (0..e).map(|k| (0..n).map(|i| [view[[k, i, 0]], view[[k, i, 1]]]).collect()).collect();
        // Refused before any simulation steps: a command must be finite.
        for (k, commands) in per_sim.iter().enumerate() {
            if let Some((robot, c)) = crate::law::non_finite(commands) {
                let step = self.last.get(k).map_or(0, |r| r.steps);
                return Err(crate::law::non_finite_error(&format!("act() (simulation {k})"), robot, step, c));
            }
        }
        self.call(py, |w| Job::Act(per_sim[w.first..w.first + w.count].to_vec()))
    }

    /// Rebuilds the simulations `indexes` from their scenes with these seeds (`sim.seed`),
    /// and senses their first step.
    fn reset(&mut self, py: Python<'_>, indexes: Vec<usize>, seeds: Vec<u64>) -> PyResult<()> {
        if indexes.len() != seeds.len() {
            return Err(PyValueError::new_err("reset: one seed per index"));
        }
        let e = self.scenes.len();
        if let Some(k) = indexes.iter().find(|&&k| k >= e) {
            return Err(PyValueError::new_err(format!("reset: no simulation {k} in a batch of {e}")));
        }
        let mut jobs: Vec<Vec<(usize, RustScene)>> = vec![Vec::new(); self.workers.len()];
        for (&k, &seed) in indexes.iter().zip(&seeds) {
            let scene = &mut self.scenes[k];
            scene.sim.seed = seed;
            let w = self
                .workers
                .iter()
                .position(|w| (w.first..w.first + w.count).contains(&k))
                .expect("every index has a worker");
            jobs[w].push((k - self.workers[w].first, scene.clone()));
        }
        let mut jobs = jobs.into_iter();
        self.call(py, |_| Job::Reset(jobs.next().unwrap_or_default()))
    }

    /// Each robot's sensor rows for the step begun, `(E, N, 5)`: `vx, vy, heading, v_des,
    /// phi` as `Simulation.measurements` gives them (zeros for a failed simulation).
    fn observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        let n = self.robots;
        let flat: Vec<f64> = self
            .last
            .iter()
            .flat_map(|r| if r.error.is_some() || r.rows.len() != n { vec![[0.0; 5]; n] } else { r.rows.clone() })
            .flatten()
            .collect();
        PyArray1::from_vec(py, flat).reshape([self.last.len(), n, 5])
    }

    /// Each simulation's load, `(E, 7)`: `t` (s), `x, y` (m), `theta` (rad), `vx, vy` (m/s),
    /// `omega` (rad/s).
    fn loads<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        PyArray1::from_vec(py, self.flat(|r| r.load)).reshape([self.last.len(), 7])
    }

    /// Each simulation's command in force, `(E, 2)`: `v_des` (m/s), `phi` (rad).
    fn commands<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        PyArray1::from_vec(py, self.flat(|r| r.command)).reshape([self.last.len(), 2])
    }

    /// Each simulation's internal force of its last step, `(E,)`, N (`load.csv`'s).
    fn internal_forces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.flat(|r| [r.internal_n]))
    }

    /// Each simulation's completed steps.
    fn steps(&self) -> Vec<u64> {
        self.last.iter().map(|r| r.steps).collect()
    }

    /// Each simulation's failure (`None` while it runs): the CLI's message.
    fn errors(&self) -> Vec<Option<String>> {
        self.last.iter().map(|r| r.error.clone()).collect()
    }
}
