//! Building an App from a scene and stepping it: the one place where the plugins are put
//! together, used alike by the CLI, the tests and the benchmarks.

use super::plugins::CotransportPlugins;
use crate::scene::{ActiveScene, Scene};
use crate::sim::physics::{LoadState, SimFailure};
use crate::sim::schedule::{SimClock, SimStep, StepMode, StepPart};
use crate::sim::snapshot::{self, ExperimentState, StateError};
use crate::sim::telemetry::{OutputDir, OutputError, Recorder, Summary};
use bevy::prelude::*;
use std::fmt;
use std::panic::AssertUnwindSafe;
use std::path::Path;
use std::time::Instant;

/// Builds the headless app of a validated scene: MinimalPlugins and the simulation's
/// plugins, with the scene spawned. Nothing has been stepped yet.
pub fn build_app(scene: &Scene, output: Option<OutputDir>) -> App {
    build_app_with(scene, output, CotransportPlugins::for_scene(scene))
}

/// [`build_app`] with the simulation's plugins configured by hand (solver studies).
pub fn build_app_with(scene: &Scene, output: Option<OutputDir>, plugins: CotransportPlugins) -> App {
    let mut app = App::new();
    let mut recorder = Recorder::new(scene.record_every_steps(), scene.sim.dt, output);
    recorder.state_columns = scene.controller.law().state_columns().len();
    recorder.vision = scene.vision.is_some();
    recorder.bearings = scene.bearing.is_some();
    app.add_plugins(MinimalPlugins).add_plugins(plugins);
    // The experiment: its scene and recorder, and (required by the plugins) the rest of its
    // per-run state.
    app.world_mut().spawn((crate::sim::experiment::Experiment, ActiveScene(scene.clone()), recorder));
    app.finish();
    app.cleanup();
    // Runs the start-up schedules: the rapier context, then the scene's entities; their
    // bodies, then the arena's (after them: see `spawn_arena_of`).
    app.update();
    app.world_mut().run_schedule(crate::sim::physics::BuildBodies);
    crate::scene::spawn_arena_of(app.world_mut());
    app.world_mut().run_schedule(crate::sim::physics::BuildBodies);
    crate::scene::index_members(app.world_mut());
    app
}

/// Adds to `schedule` (a [`SimStep`]) a system that panics when an experiment reaches step
/// `k`, as a bug would (`Simulation::inject_panic_at`, `Batch::inject_panic_at`).
pub(crate) fn inject_panic(schedule: &mut Schedule, k: u64) {
    schedule.add_systems(
        (move |clocks: Query<&SimClock>| {
            if clocks.iter().any(|clock| clock.step == k) {
                panic!("injected panic at step {k}");
            }
        })
        .in_set(crate::sim::schedule::SimSystems::Control),
    );
}

/// What a run's summary takes from its driver for `scene`: whether an interrupt stopped it,
/// the steps it was asked for, its wall-clock time (s).
pub(crate) fn run_facts(
    scene: &Scene,
    interrupted: bool,
    asked: Option<u64>,
    wall_s: f64,
) -> crate::sim::telemetry::RunFacts {
    crate::sim::telemetry::RunFacts {
        status: if interrupted { "interrupted" } else { "complete" },
        asked,
        scene: scene.name.clone(),
        robots: scene.robots.len(),
        dt: scene.sim.dt,
        controller: scene.controller.key(),
        variables: scene.controller.law().variables().map(|v| v.0),
        bearings: scene.bearing.is_some(),
        radio: scene.radio.clone().filter(|_| scene.consensus.is_some()),
        wall_s,
    }
}

/// The simulation failed: a state became non-finite, left the world or broke its energy
/// budget, or the code panicked (a bug: `internal`).
#[derive(Debug, Clone, PartialEq)]
pub struct SimError {
    /// The step at whose end the failure was seen.
    pub step: u64,
    /// The entity, named as in the scene (`load`, `robots[3]`, `team`); for an internal error,
    /// the scene's name.
    pub entity: String,
    /// What happened.
    pub reason: String,
    /// A panic caught at a step (a bug, not a physical failure).
    pub internal: bool,
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.internal {
            write!(f, "internal error: {} (scene {}, step {})", self.reason, self.entity, self.step)
        } else {
            write!(f, "simulation failed at step {}: {}: {}", self.step, self.entity, self.reason)
        }
    }
}

impl std::error::Error for SimError {}

/// A panic's payload as text.
pub(crate) fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    crate::lifecycle::take_panic_message().unwrap_or_else(|| {
        payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".into())
    })
}

/// How a run of steps ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunStatus {
    /// Every step asked for ran.
    Complete,
    /// A signal (`SIGINT` 2, `SIGTERM` 15) stopped it at a step boundary.
    Interrupted(i32),
}

/// Why a run produced no result.
#[derive(Debug)]
pub enum RunError {
    /// The physics failed (exit code 1).
    Sim(SimError),
    /// The results could not be written (exit code 1: the input was fine).
    Output(OutputError),
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunError::Sim(e) => e.fmt(f),
            RunError::Output(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for RunError {}

/// What [`Simulation::run_with_checkpoints`] calls to write a checkpoint.
pub type CheckpointHook<'a> = dyn FnMut(&mut Simulation) -> Result<(), OutputError> + 'a;

/// A scene's app and the stepping of it.
pub struct Simulation {
    /// The Bevy app; its world holds every entity of the scene.
    pub app: App,
    /// [`SimStep`], held here rather than in the world's `Schedules`: `World::run_schedule`
    /// takes a schedule out of its map and puts it back on every call (about 1,900
    /// instructions, a third of the paper team's whole fixed cost at the time).
    step_schedule: Schedule,
    scene: Scene,
    wall_s: f64,
    interrupted: Option<i32>,
    /// The steps [`Self::run_with_progress`] was asked to reach, counted from the start.
    asked: Option<u64>,
    /// [`Self::sense`] has run the first half of the step in progress.
    mid_step: bool,
    /// [`Self::observe_final`] has run: [`Self::finish`] does not observe again.
    observed: bool,
    /// An interrupt's checkpoint was written: the summary says the run is resumable.
    resumable: bool,
    /// The experiment's entity: its per-run components are read from it directly (a query
    /// made for each look-up cost a third of the paper team's step).
    experiment: Entity,
}

impl Simulation {
    /// A simulation built with any panic in its start-up (a bug) caught and returned as an
    /// internal error, recording nothing to disk.
    pub fn try_new(scene: &Scene) -> Result<Simulation, SimError> {
        crate::lifecycle::set_context(&scene.name);
        std::panic::catch_unwind(AssertUnwindSafe(|| Simulation::new(scene))).map_err(|payload| SimError {
            step: 0,
            entity: scene.name.clone(),
            reason: panic_text(&*payload),
            internal: true,
        })
    }

    /// A simulation that records nothing to disk.
    pub fn new(scene: &Scene) -> Simulation {
        Simulation::from_app(build_app(scene, None), scene)
    }

    fn from_app(mut app: App, scene: &Scene) -> Simulation {
        let step_schedule =
            app.world_mut().resource_mut::<Schedules>().remove(SimStep).expect("the schedule plugin adds SimStep");
        let experiment = crate::sim::experiment::the_experiment(app.world_mut());
        Simulation {
            experiment,
            app,
            step_schedule,
            scene: scene.clone(),
            wall_s: 0.0,
            interrupted: None,
            asked: None,
            mid_step: false,
            observed: false,
            resumable: false,
        }
    }

    /// A simulation with its plugins configured by hand (solver studies), recording nothing.
    pub fn with_plugins(scene: &Scene, plugins: CotransportPlugins) -> Simulation {
        Simulation::from_app(build_app_with(scene, None, plugins), scene)
    }

    /// A simulation that streams its rows under `dir` (created if needed).
    /// An earlier run's checkpoint in `dir` is removed: it is not this run's.
    pub fn with_output(scene: &Scene, dir: &Path) -> Result<Simulation, OutputError> {
        let output = OutputDir::create(dir, &scene.robots_header())?;
        Ok(Simulation::from_app(build_app(scene, Some(output)), scene))
    }

    /// The scene being run.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The world, to query entities.
    pub fn world(&self) -> &World {
        self.app.world()
    }

    /// The experiment's entity (its per-run components are on it).
    pub fn experiment(&self) -> Entity {
        self.experiment
    }

    /// The experiment's `T`, read straight from its entity (a step's look-ups: no query is
    /// made, as [`crate::sim::experiment::component`] makes one).
    ///
    /// # Panics
    /// When the experiment has no `T` (its plugins give it every component they require).
    pub fn experiment_state<T: Component>(&self) -> &T {
        self.app
            .world()
            .get::<T>(self.experiment)
            .unwrap_or_else(|| panic!("the experiment has no {}", std::any::type_name::<T>()))
    }

    /// The experiment's `T`, to change.
    ///
    /// # Panics
    /// As [`Self::experiment_state`].
    pub fn experiment_state_mut<T: Component<Mutability = bevy::ecs::component::Mutable>>(&mut self) -> Mut<'_, T> {
        self.app
            .world_mut()
            .get_mut::<T>(self.experiment)
            .unwrap_or_else(|| panic!("the experiment has no {}", std::any::type_name::<T>()))
    }

    /// Steps completed.
    pub fn steps(&self) -> u64 {
        self.experiment_state::<SimClock>().step
    }

    /// The load's current state.
    pub fn load_state(&mut self) -> LoadState {
        let load = self.experiment_state::<crate::sim::experiment::ExperimentLoad>().0;
        *self.app.world().get::<LoadState>(load).expect("a scene has one load")
    }

    /// Advances one fixed step (the rest of it after [`Self::sense`]). A panic inside it (a
    /// bug) is caught and returned as an internal [`SimError`] (the command line's panic hook
    /// reports it and exits first).
    pub fn step(&mut self) -> Result<(), SimError> {
        if self.mid_step {
            return self.act();
        }
        self.run_part(StepPart::Whole)
    }

    /// Runs the first half of the next step: the events due, the supervisor, the broadcast
    /// and every robot's sensing, so that each robot's sensor components hold what its
    /// controller is about to read (at `t_k`). [`Self::act`] (or [`Self::step`]) runs the
    /// rest. Split or whole, a step runs the same systems in the same order: the results are
    /// the same bit for bit. A second call before `act` does nothing.
    pub fn sense(&mut self) -> Result<(), SimError> {
        if self.mid_step {
            return Ok(());
        }
        if !self.app.world().contains_resource::<StepPart>() {
            crate::sim::schedule::split(&mut self.step_schedule, self.app.world_mut());
        }
        let sensed = self.run_part(StepPart::Sensing);
        self.mid_step = sensed.is_ok();
        sensed
    }

    /// Runs the rest of the step [`Self::sense`] began: control, record, forces, physics, the
    /// tick (a whole step if none was begun).
    pub fn act(&mut self) -> Result<(), SimError> {
        if !self.mid_step {
            return self.run_part(StepPart::Whole);
        }
        self.mid_step = false;
        self.run_part(StepPart::Acting)
    }

    /// Whether a step has been begun by [`Self::sense`] and not finished.
    pub fn mid_step(&self) -> bool {
        self.mid_step
    }

    fn run_part(&mut self, part: StepPart) -> Result<(), SimError> {
        if self.observed {
            return Err(SimError {
                step: self.steps(),
                entity: self.scene.name.clone(),
                reason: "the run is over: its final state was observed (observe_final)".into(),
                internal: false,
            });
        }
        let world = self.app.world_mut();
        if let Some(mut p) = world.get_resource_mut::<StepPart>() {
            *p = part;
        }
        let step = world.get::<SimClock>(self.experiment).expect("the experiment's clock").step;
        crate::lifecycle::set_step(step);
        let schedule = &mut self.step_schedule;
        // A schedule outside `Schedules` is not reached by the world's periodic clamp of old
        // change ticks: hand it over here, or change detection breaks after ~2^32 ticks.
        if let Some(check) = world.check_change_ticks() {
            schedule.check_change_ticks(check);
        }
        if let Err(payload) = std::panic::catch_unwind(AssertUnwindSafe(|| schedule.run(world))) {
            // The step as the panic hook names it: the one being run, counted from 0.
            return Err(SimError {
                step,
                entity: self.scene.name.clone(),
                reason: panic_text(&*payload),
                internal: true,
            });
        }
        match &world.get::<SimFailure>(self.experiment).expect("the experiment's failure record").first {
            None => Ok(()),
            Some((step, entity, reason)) => {
                Err(SimError { step: *step, entity: entity.clone(), reason: reason.clone(), internal: false })
            }
        }
    }

    /// Advances `n` fixed steps, calling `progress(done)` now and then (every 1% or so), and
    /// stopping at a step boundary when an interrupt ([`crate::lifecycle::interrupt`]) arrives.
    pub fn run_with_progress(&mut self, n: u64, progress: impl FnMut(u64)) -> Result<RunStatus, SimError> {
        self.run_with_checkpoints(n, progress, None).map_err(|e| match e {
            RunError::Sim(e) => e,
            RunError::Output(e) => unreachable!("no checkpoint was asked for: {e}"),
        })
    }

    /// [`Self::run_with_progress`], calling `checkpoint` (when given, with its period in steps)
    /// after every step whose number is a multiple of the period; its error ends the run.
    pub fn run_with_checkpoints(
        &mut self,
        n: u64,
        mut progress: impl FnMut(u64),
        mut checkpoint: Option<(u64, &mut CheckpointHook<'_>)>,
    ) -> Result<RunStatus, RunError> {
        self.asked = Some(self.steps() + n);
        let mut start = Instant::now();
        let every = (n / 100).max(1);
        let mut result = Ok(RunStatus::Complete);
        for k in 0..n {
            if let Some(signal) = crate::lifecycle::interrupt() {
                self.interrupted = Some(signal);
                result = Ok(RunStatus::Interrupted(signal));
                break;
            }
            if let Err(e) = self.step() {
                result = Err(RunError::Sim(e));
                break;
            }
            if (k + 1).is_multiple_of(every) {
                progress(k + 1);
            }
            if let Some((period, save)) = checkpoint.as_mut()
                && self.steps().is_multiple_of(*period)
            {
                // (The stepping's wall-clock time, without the checkpoint's.)
                self.wall_s += start.elapsed().as_secs_f64();
                let saved = save(self);
                start = Instant::now();
                if let Err(e) = saved {
                    result = Err(RunError::Output(e));
                    break;
                }
            }
        }
        self.wall_s += start.elapsed().as_secs_f64();
        result
    }

    /// Makes the run panic at step `k`, as a bug would (for the tests of what a panic does:
    /// the command line's hidden `--inject-panic K`).
    pub fn inject_panic_at(&mut self, k: u64) {
        inject_panic(&mut self.step_schedule, k);
    }

    /// Makes the process send itself `signal` at step `k` (the tests of checkpoints: the
    /// command line's hidden `--inject-signal`; SIGKILL kills it where it stands).
    pub fn inject_signal_at(&mut self, signal: i32, k: u64) {
        self.step_schedule.add_systems(
            (move |clocks: Query<&SimClock>| {
                if clocks.iter().any(|clock| clock.step == k) {
                    let _ = signal_hook::low_level::raise(signal);
                }
            })
            .in_set(crate::sim::schedule::SimSystems::Control),
        );
    }

    /// Records that an interrupt (`signal`) stopped this run (for loops that step it one
    /// step at a time).
    pub fn mark_interrupted(&mut self, signal: i32) {
        self.interrupted = Some(signal);
    }

    /// Whether an interrupt stopped a run of this simulation (the signal).
    pub fn interrupted(&self) -> Option<i32> {
        self.interrupted
    }

    /// Advances `n` fixed steps (fewer if interrupted).
    pub fn run(&mut self, n: u64) -> Result<RunStatus, SimError> {
        self.run_with_progress(n, |_| {})
    }

    /// The run's figures so far (up to the last observed state), as telemetry gathers them.
    pub fn summary(&self) -> Summary {
        let facts = run_facts(&self.scene, self.interrupted.is_some(), self.asked, self.wall_s);
        let mut summary = crate::sim::telemetry::summarize(self.app.world(), self.experiment, facts);
        summary.resumable = self.resumable && self.interrupted.is_some();
        summary
    }

    /// Runs the observation half of a step (sense, control, record) without advancing; after
    /// [`Self::sense`], control and record only. That final observation is then of the step
    /// sensed, whose first half ran in full: the events due at it, the supervisor's look and
    /// the radio's round have happened, where the command line's final observation (after
    /// whole steps) has none of them.
    fn observe(&mut self) {
        let world = self.app.world_mut();
        if let Some(mut p) = world.get_resource_mut::<StepPart>() {
            *p = if self.mid_step { StepPart::Acting } else { StepPart::Whole };
        }
        world.resource_mut::<StepMode>().advance = false;
        if let Some(check) = world.check_change_ticks() {
            self.step_schedule.check_change_ticks(check);
        }
        self.step_schedule.run(world);
        world.resource_mut::<StepMode>().advance = true;
    }

    /// Observes the final state (sense, control, record, without advancing), as
    /// [`Self::finish`] does first: for a caller that checks the observation (an outside
    /// controller's error) before the files are committed. Once only: the run cannot step
    /// after it.
    pub fn observe_final(&mut self) {
        if !self.observed {
            self.observed = true;
            self.observe();
        }
    }

    /// Observes the final state (sense, control, record, without advancing; unless
    /// [`Self::observe_final`] did), and returns the run's summary, writing the output files
    /// if there are any.
    pub fn finish(mut self) -> Result<Summary, RunError> {
        self.observe_final();
        let summary = self.summary();
        let experiment = self.experiment;
        let mut recorder = self.app.world_mut().entity_mut(experiment).take::<Recorder>().expect("the recorder exists");
        if let Some(out) = recorder.output.take() {
            out.commit(&summary.to_json()).map_err(RunError::Output)?;
        }
        Ok(summary)
    }

    /// Writes what has been recorded so far, with the summary up to now, under `dest`; the
    /// run goes on. Needs a simulation made [`Self::with_output`].
    pub fn snapshot(&mut self, dest: &Path) -> Result<Summary, OutputError> {
        let summary = self.summary();
        let mut recorder = self.experiment_state_mut::<Recorder>();
        match recorder.output.as_mut() {
            Some(out) => out.snapshot(dest, &summary.to_json()).map(|_| summary),
            None => Err(OutputError {
                path: dest.to_path_buf(),
                action: "save (this run records nothing)",
                source: std::io::Error::other("no output stream"),
            }),
        }
    }

    /// Adds wall-clock time spent stepping outside [`Self::run`] (a window's frames), s.
    pub fn add_wall_time(&mut self, seconds: f64) {
        self.wall_s += seconds;
    }

    /// The experiment's whole state now (`crate::sim::snapshot`): what a checkpoint holds, and
    /// Python's `Simulation.snapshot()`. Between two steps, or after [`Self::sense`] (the state
    /// then says so: the restored simulation goes on with [`Self::act`]).
    pub fn state(&mut self) -> Result<ExperimentState, StateError> {
        if self.observed {
            return Err(StateError("the run is over: its final state was observed (observe_final)".into()));
        }
        let recorder = self.experiment_state::<Recorder>().running();
        let experiment = self.experiment;
        let mut state = snapshot::take(self.app.world_mut(), experiment, snapshot::to_cbor(&recorder))?;
        state.mid_step = self.mid_step;
        Ok(state)
    }

    /// A simulation of `scene` that goes on from `state` (taken from a simulation of the same
    /// scene by [`Self::state`]) exactly as the one it was taken from would: built from the
    /// scene, then given the state. Its rows go to `output` (a checkpoint's resumed files), if
    /// any.
    pub fn restore(
        scene: &Scene,
        state: &ExperimentState,
        output: Option<OutputDir>,
    ) -> Result<Simulation, StateError> {
        let mut sim = Simulation::from_app(build_app(scene, output), scene);
        let experiment = sim.experiment;
        snapshot::restore(sim.app.world_mut(), experiment, state)?;
        let running = snapshot::from_cbor(&state.recorder, "the recorder's metrics")?;
        sim.experiment_state_mut::<Recorder>().set_running(running).map_err(StateError)?;
        if state.mid_step {
            crate::sim::schedule::split(&mut sim.step_schedule, sim.app.world_mut());
            sim.mid_step = true;
        }
        Ok(sim)
    }

    /// Gives the simulation its output files (a resumed run's, [`OutputDir::resume`]), in place
    /// of none.
    pub fn attach_output(&mut self, output: OutputDir) {
        self.experiment_state_mut::<Recorder>().output = Some(output);
    }

    /// Marks an interrupted run as resumable (its checkpoint was written at the signal).
    pub fn mark_resumable(&mut self) {
        self.resumable = true;
    }

    /// Wall-clock time spent stepping so far, s (a checkpoint keeps it for the resumed run).
    pub fn wall_s(&self) -> f64 {
        self.wall_s
    }

    /// The recorder's output files' lengths now, flushed and synced to disk, bytes (what a
    /// checkpoint is to resume from), if the run records to disk.
    pub fn sync_output(&mut self) -> Result<Option<[u64; 4]>, OutputError> {
        let mut recorder = self.experiment_state_mut::<Recorder>();
        match recorder.output.as_mut() {
            Some(out) => out.sync().map(Some),
            None => Ok(None),
        }
    }

    /// Abandons the run, removing any partial output.
    pub fn abort(mut self) {
        let experiment = self.experiment;
        if let Some(mut recorder) = self.app.world_mut().entity_mut(experiment).take::<Recorder>()
            && let Some(out) = recorder.output.take()
        {
            out.abort();
        }
    }
}
