//! Many simulations stepped in one call, on Rust threads: `cotransport._core.Batch`, under
//! `cotransport.env.CotransportVecEnv`. Each worker thread builds and owns its share of the
//! simulations as the experiments of one world (`cotransport::run::batch`: every system runs
//! once a step over all of them; a Bevy world does not move between threads), all of them
//! driven from outside
//! (`controller="external"`): one call hands every worker its robots' commands, each finishes
//! its simulations' steps and senses the next, and the replies come back as `(E, N, ...)`
//! arrays. The GIL is released while the workers run.

use crate::law::{Measured, PythonLaw, row};
use crate::scene::Scene;
use bevy::prelude::*;
use cotransport::run::batch::{Batch as RustBatch, Outcome};
use cotransport::scene::Scene as RustScene;
use cotransport::sim::control::BroadcastCommand;
use cotransport::sim::experiment::TeamMembers;
use cotransport::sim::schedule::SimClock;
use cotransport::sim::telemetry::Recorder;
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
    /// Each robot's grip force over the step that ended (world frame, N), by robot index.
    grips: Vec<[f64; 2]>,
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
    /// The whole state of this simulation, sent back on its own channel.
    Save(usize, Sender<Result<cotransport::sim::snapshot::ExperimentState, String>>),
    /// Put in this slot a simulation of the scene that goes on from the state, and sense.
    Load(usize, Box<RustScene>, Box<cotransport::sim::snapshot::ExperimentState>),
}

/// A worker thread and its share of the simulations (`first..first + count`).
struct Worker {
    jobs: Sender<Job>,
    replies: Receiver<Result<Vec<Report>, String>>,
    first: usize,
    count: usize,
}

/// A worker's share of the simulations: one world ([`RustBatch`], one experiment a simulation)
/// driven from outside (the Python law without a callable: the commands `act` gives).
struct Share {
    batch: RustBatch,
    envs: Vec<Env>,
    /// The robots' rows, its query made once (a query made anew costs more than a paper
    /// team's step).
    robots: QueryState<Measured<'static>>,
}

/// One simulation of a worker's share.
struct Env {
    /// Its failure, if it failed (it stays so until reset).
    failed: Option<String>,
}

/// `scene` driven from outside.
fn external(scene: &RustScene) -> RustScene {
    let mut scene = scene.clone();
    crate::law::use_python_law(&mut scene);
    scene
}

/// A panic while building (a bug) as an error, as `Simulation::try_new` reports it.
fn caught<T>(scene: &RustScene, f: impl FnOnce() -> T) -> Result<T, String> {
    cotransport::lifecycle::set_context(&scene.name);
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|payload| {
        let reason = cotransport::lifecycle::take_panic_message()
            .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".into());
        format!("internal error: {reason} (scene {}, step 0)", scene.name)
    })
}

impl Share {
    /// The world of `scenes` (one shape: the batch checks it), each experiment given its law.
    fn new(scenes: &[RustScene]) -> Result<Share, String> {
        let scenes: Vec<RustScene> = scenes.iter().map(external).collect();
        let first = scenes.first().ok_or("a worker with no simulation")?;
        let mut batch = caught(first, || RustBatch::new(first))?;
        for scene in &scenes {
            if !batch.fits(scene) {
                return Err(format!(
                    "scene {} cannot share a world with scene {} (another step, kind, law, events, supervisor or bearings)",
                    scene.name, first.name
                ));
            }
            let k = caught(scene, || batch.add(scene, None))?;
            let experiment = batch.experiment(k);
            PythonLaw::install_in(batch.world_mut(), experiment, None);
        }
        let envs = scenes.iter().map(|_| Env { failed: None }).collect();
        let robots = batch.world_mut().query::<Measured>();
        Ok(Share { batch, envs, robots })
    }

    /// Puts a new simulation of `scene` in slot `k` (a reset, the world kept).
    fn replace(&mut self, k: usize, scene: &RustScene) -> Result<(), String> {
        let scene = external(scene);
        if let Err(e) = caught(&scene, || self.batch.replace(k, &scene, None)) {
            // (It stays failed, its last state frozen, until a reset that succeeds.)
            self.envs[k].failed = Some(e.clone());
            return Err(e);
        }
        let experiment = self.batch.experiment(k);
        PythonLaw::install_in(self.batch.world_mut(), experiment, None);
        self.envs[k].failed = None;
        Ok(())
    }

    /// Puts in slot `k` a simulation of `scene` that goes on from `state`.
    fn load(
        &mut self,
        k: usize,
        scene: &RustScene,
        state: &cotransport::sim::snapshot::ExperimentState,
    ) -> Result<(), String> {
        let scene = external(scene);
        // (A state refused leaves simulation `k` as it was.)
        caught(&scene, || self.batch.restore(k, &scene, state))?.map_err(|e| e.to_string())?;
        let experiment = self.batch.experiment(k);
        PythonLaw::install_in(self.batch.world_mut(), experiment, None);
        self.envs[k].failed = None;
        Ok(())
    }

    /// Finishes the step begun with `commands` (one `Vec` per simulation; the failed ones'
    /// unused), senses the next, reports.
    fn act(&mut self, commands: Vec<Vec<[f64; 2]>>) -> Vec<Report> {
        for (k, c) in commands.into_iter().enumerate() {
            if self.envs[k].failed.is_none() {
                let experiment = self.batch.experiment(k);
                if let Some(mut law) = self.batch.world_mut().get_mut::<PythonLaw>(experiment) {
                    law.pending = Some(c);
                }
            }
        }
        let stepped = self.batch.act().map_err(|e| e.to_string());
        self.note_failures(stepped.err());
        self.report()
    }

    /// Marks the simulations a step stopped (or all of them, after a panic).
    fn note_failures(&mut self, panic: Option<String>) {
        for (k, env) in self.envs.iter_mut().enumerate() {
            if env.failed.is_none()
                && let Outcome::Failed(e) = self.batch.outcome(k)
            {
                env.failed = Some(panic.clone().unwrap_or_else(|| e.to_string()));
            }
        }
    }

    /// Reports the state the last step ended in, then senses the next step of the running
    /// simulations and adds their rows.
    fn report(&mut self) -> Vec<Report> {
        let mut reports: Vec<Report> = (0..self.envs.len()).map(|k| self.ended(k)).collect();
        let sensed = self.batch.sense().map_err(|e| e.to_string());
        self.note_failures(sensed.err());
        let robots = &mut self.robots;
        robots.update_archetypes(self.batch.world());
        let world = self.batch.world();
        for (k, report) in reports.iter_mut().enumerate() {
            let experiment = self.batch.experiment(k);
            if self.envs[k].failed.is_none()
                && let Some(team) = world.get::<TeamMembers>(experiment)
            {
                report.rows =
                    team.0.iter().map(|&e| robots.get_manual(world, e).map(row).unwrap_or([f64::NAN; 5])).collect();
            }
            report.error = self.envs[k].failed.clone();
        }
        reports
    }

    /// What simulation `k` reports of the step that ended: its load, internal force, command
    /// and steps (as its failure froze them, if it failed).
    fn ended(&self, k: usize) -> Report {
        let world = self.batch.world();
        let experiment = self.batch.experiment(k);
        let running = || {
            Some((
                *world.get::<SimClock>(experiment)?,
                self.batch.load_state(k)?,
                world.get::<Recorder>(experiment).map_or(0.0, |r| r.metrics.last_internal_n),
                world.get::<BroadcastCommand>(experiment)?.0,
            ))
        };
        let frozen = self.batch.frozen(k).map(|f| (f.clock, f.load, f.internal_n, f.command));
        // (Neither: nothing to show; zeros, and its error says why. A failed reset shows the
        // removed episode's last state.)
        let (clock, load, internal_n, command) = frozen.or_else(running).unwrap_or((
            SimClock { step: 0, dt: 0.0 },
            Default::default(),
            0.0,
            cotransport::sim::control::TransportTarget { speed: 0.0, direction: 0.0 },
        ));
        // (A failed simulation's robots are gone or frozen: their grips read as zeros.)
        let grips = match (frozen.is_some(), world.get::<TeamMembers>(experiment)) {
            (false, Some(team)) => team
                .0
                .iter()
                .map(|&e| world.get::<cotransport::sim::grasp::GripForce>(e).map_or([0.0; 2], |g| [g.0.x, g.0.y]))
                .collect(),
            _ => Vec::new(),
        };
        Report {
            rows: Vec::new(),
            grips,
            load: crate::simulation::load_row(clock.time(), &load),
            internal_n,
            command: [command.speed, command.direction],
            steps: clock.step,
            error: None,
        }
    }
}

/// A worker's loop: builds its share of the simulations (one world) and says whether it
/// could (an empty report, or the error), then answers jobs until the batch is dropped.
fn work(scenes: Vec<RustScene>, jobs: Receiver<Job>, replies: Sender<Result<Vec<Report>, String>>) {
    let mut share = match Share::new(&scenes) {
        Ok(share) => {
            if replies.send(Ok(Vec::new())).is_err() {
                return;
            }
            share
        }
        Err(e) => {
            let _ = replies.send(Err(e));
            return;
        }
    };
    while let Ok(job) = jobs.recv() {
        let reply = match job {
            Job::Sense => Ok(share.report()),
            Job::Act(commands) => Ok(share.act(commands)),
            Job::Reset(rebuild) => {
                let mut out = Ok(());
                for (k, scene) in rebuild {
                    if let Err(e) = share.replace(k, &scene) {
                        out = Err(e);
                    }
                }
                // (Reported either way: the ones replaced are sensed, as the others are.)
                let reports = share.report();
                out.map(|_| reports)
            }
            Job::Save(k, reply) => {
                let _ = reply.send(share.batch.state(k).map_err(|e| e.to_string()));
                continue;
            }
            Job::Load(k, scene, state) => {
                let out = share.load(k, &scene, &state);
                let reports = share.report();
                out.map(|_| reports)
            }
        };
        if replies.send(reply).is_err() {
            break;
        }
    }
}

/// `E` simulations of scenes with the same number of robots and of one shape (see
/// `cotransport::run::batch::world_key`), stepped together on threads.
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

    /// The worker of simulation `k`, and its index there.
    fn locate(&self, k: usize) -> PyResult<(usize, usize)> {
        self.workers
            .iter()
            .position(|w| (w.first..w.first + w.count).contains(&k))
            .map(|w| (w, k - self.workers[w].first))
            .ok_or_else(|| PyValueError::new_err(format!("no simulation {k} in a batch of {}", self.scenes.len())))
    }

    fn flat<const K: usize>(&self, f: impl Fn(&Report) -> [f64; K]) -> Vec<f64> {
        self.last.iter().flat_map(f).collect()
    }

    /// A per-robot array of every simulation, `(E, N, K)`, from `rows` of its report (zeros for
    /// a failed simulation, or one whose report lacks its robots).
    fn per_robot<'py, const K: usize>(
        &self,
        py: Python<'py>,
        rows: impl Fn(&Report) -> &Vec<[f64; K]>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        let n = self.robots;
        let flat: Vec<f64> = self
            .last
            .iter()
            .flat_map(|r| {
                let rows = rows(r);
                if r.error.is_some() || rows.len() != n { vec![[0.0; K]; n] } else { rows.clone() }
            })
            .flatten()
            .collect();
        PyArray1::from_vec(py, flat).reshape([self.last.len(), n, K])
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
    /// the cores, at most one per simulation). Every scene must be of the first one's shape
    /// (step, world radius, solver iterations, kind, law, events, supervisor, bearings) and have the same number of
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
        let key = cotransport::run::batch::world_key(&external(first));
        if let Some((k, s)) =
            scenes.iter().enumerate().find(|(_, s)| cotransport::run::batch::world_key(&external(s)) != key)
        {
            return Err(PyValueError::new_err(format!(
                "scenes[{k}] ({}) is not of scenes[0]'s shape ({}): a batch's scenes have the same step, world radius, solver iterations, kind, law, events or none, supervisor or none, and bearings or none",
                s.name, first.name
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

    /// Simulation `k`'s whole state, as `Simulation.snapshot()` gives it (its next step
    /// sensed): `load_state(k, data)` here, in another batch, or `Simulation.restore(data)`
    /// goes on from it exactly as it would.
    fn save_state<'py>(&mut self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
        let (w, local) = self.locate(k)?;
        let (tx, rx) = channel();
        self.workers[w]
            .jobs
            .send(Job::Save(local, tx))
            .map_err(|_| PyRuntimeError::new_err("a batch worker stopped"))?;
        // SAFETY: a channel: nothing tied to the GIL.
        let state = unsafe { crate::simulation::detached(py, rx, |rx| rx.recv()) }
            .map_err(|_| PyRuntimeError::new_err("a batch worker stopped"))?
            .map_err(PyRuntimeError::new_err)?;
        let scene = external(&self.scenes[k]);
        let snapshot = crate::simulation::Snapshot {
            scene: scene.to_ron(),
            name: scene.name.clone(),
            python_law: true,
            external: true,
            state,
        };
        Ok(pyo3::types::PyBytes::new(py, &cotransport::run::checkpoint::seal(&snapshot)))
    }

    /// Puts in slot `k` a simulation that goes on from `data` (a `save_state` or a
    /// `Simulation.snapshot()` of an `"external"` simulation whose scene fits this batch),
    /// and reports it (its next step sensed, as after `reset`).
    fn load_state(&mut self, py: Python<'_>, k: usize, data: &[u8]) -> PyResult<()> {
        let (w, local) = self.locate(k)?;
        let snapshot: crate::simulation::Snapshot = cotransport::run::checkpoint::unseal(data, "the state")
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        if !snapshot.external {
            return Err(PyValueError::new_err(
                "the state is of a simulation whose team ran its own law: a batch's take their commands from outside",
            ));
        }
        let scene = cotransport::scene::Scene::parse(&snapshot.scene, &snapshot.name, None, &crate::law::python_laws())
            .map_err(|e| PyValueError::new_err(format!("the state's scene: {e}")))?;
        let key = cotransport::run::batch::world_key(&external(&scene));
        if key != cotransport::run::batch::world_key(&external(&self.scenes[0])) {
            return Err(PyValueError::new_err(format!(
                "the state's scene {} cannot share this batch's world (another step, kind, law, events, supervisor or bearings)",
                scene.name
            )));
        }
        if scene.robots.len() != self.robots {
            return Err(PyValueError::new_err(format!(
                "the state's scene has {} robots, this batch's {}",
                scene.robots.len(),
                self.robots
            )));
        }
        let mut jobs: Vec<Option<Job>> = (0..self.workers.len()).map(|_| Some(Job::Sense)).collect();
        jobs[w] = Some(Job::Load(local, Box::new(scene.clone()), Box::new(snapshot.state)));
        let mut jobs = jobs.into_iter();
        self.call(py, |_| jobs.next().flatten().unwrap_or(Job::Sense))?;
        self.scenes[k] = scene;
        Ok(())
    }

    /// Each robot's sensor rows for the step begun, `(E, N, 5)`: `vx, vy, heading, v_des,
    /// phi` as `Simulation.measurements` gives them (zeros for a failed simulation).
    fn observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        self.per_robot(py, |r| &r.rows)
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

    /// Each robot's grip force over its simulation's last step, `(E, N, 2)`: `grip_fx, grip_fy`
    /// (world frame, N), the force its grasp put on the load, measured from the physics (zeros
    /// for a failed simulation).
    fn grip_forces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        self.per_robot(py, |r| &r.grips)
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
