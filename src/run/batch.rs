//! Many experiments in one world (issue 26): E scenes of one shape (the same plugins: step,
//! kind, law, events, supervisor, bearings, solver settings; [`world_key`]) spawned side by
//! side in one Bevy world and stepped together, each system running once a step over all of
//! them. Each experiment has its own entity, state, recorder and output files; its bodies are
//! in a rapier world of its own when they have colliders, else in the world's shared one
//! (see `sim::physics::PhysicsContexts`). It runs bit for bit as it would alone
//! (`tests/batch.rs` checks every shipped scene, and experiments put in mid-run).
//!
//! A failure (the energy budget, a load leaving the world) stops and marks that experiment
//! only: its files are removed as a failed run's are, its entities despawned (it costs no more
//! work), and the others go on. A panic inside a step (a bug) cannot be told to one
//! experiment: it stops them all.

use super::app::{RunError, SimError, panic_text, run_facts};
use super::plugins::CotransportPlugins;
use crate::scene::{ActiveScene, Scene};
use crate::sim::experiment::{Experiment, ExperimentLoad, InExperiment};
use crate::sim::physics::{LoadState, SimFailure, WorldOrigin};
use crate::sim::schedule::{SimClock, SimStep, StepMode, StepPart};
use crate::sim::snapshot::{self, ExperimentState, StateError};
use crate::sim::telemetry::{OutputDir, Recorder, Summary};
use bevy::prelude::*;
use std::panic::AssertUnwindSafe;
use std::time::Instant;

/// Where one experiment of a batch stands.
#[derive(Debug)]
pub enum Outcome {
    /// Still stepping.
    Running,
    /// Its physics failed at a step: it was stopped, its files removed.
    Failed(SimError),
    /// Taken out of the batch ([`Batch::remove`]) or its summary taken ([`Batch::finish`]).
    Done,
}

struct Slot {
    experiment: Entity,
    scene: Scene,
    outcome: Outcome,
    asked: Option<u64>,
    /// Its state when a failure stopped it or it was removed (see [`Frozen`]).
    frozen: Option<Frozen>,
    /// It joined after the step in progress was sensed: [`Batch::sense`] senses it alone.
    unsensed: bool,
}

/// An experiment's state when it was stopped (a failure, a removal: its entities are gone):
/// what a caller that keeps reporting it (a learning environment) shows until it is replaced.
#[derive(Debug, Clone, Copy)]
pub struct Frozen {
    /// Its clock.
    pub clock: SimClock,
    /// Its load.
    pub load: LoadState,
    /// The internal force of its last step, N.
    pub internal_n: f64,
    /// The command in force.
    pub command: crate::sim::control::TransportTarget,
}

/// E experiments of one shape in one world.
pub struct Batch {
    app: App,
    /// [`SimStep`], held out of the world's schedules (see `Simulation`'s).
    step_schedule: Schedule,
    plugins_key: String,
    slots: Vec<Slot>,
    wall_s: f64,
    interrupted: Option<i32>,
    /// [`Self::sense`] has run the first half of the step in progress.
    mid_step: bool,
}

/// What a world's plugins are made of: two scenes with the same key can share a world.
pub fn world_key(scene: &Scene) -> String {
    let p = CotransportPlugins::for_scene(scene);
    // A built-in law's systems depend on its key only (its gains are its robots'
    // components); a law that runs another (leader–follower) or a custom one (its build takes
    // its parameters) on the whole spec.
    let law = match &p.controller {
        c if c.reads_roles() || matches!(c, crate::sim::control::ControllerSpec::Custom(_)) => format!("{c:?}"),
        c => c.key(),
    };
    format!(
        "{:?}|{:?}|{}|{}|{:?}|{}|{}|{}|{}|{}|{}|{}|{}|{}",
        p.dt.to_bits(),
        p.world_radius.to_bits(),
        p.solver_iterations,
        p.pgs_iterations,
        p.kind,
        law,
        p.events,
        p.supervisor,
        p.bearings,
        p.grasps_break,
        p.springs,
        p.ground_friction,
        p.vision,
        p.goal
    )
}

impl Batch {
    /// A world for experiments shaped as `scene`, holding none yet.
    pub fn new(scene: &Scene) -> Batch {
        let mut app = App::new();
        app.add_plugins(MinimalPlugins).add_plugins(CotransportPlugins::for_scene(scene));
        app.finish();
        app.cleanup();
        app.update();
        let step_schedule =
            app.world_mut().resource_mut::<Schedules>().remove(SimStep).expect("the schedule plugin adds SimStep");
        Batch {
            app,
            step_schedule,
            plugins_key: world_key(scene),
            slots: Vec::new(),
            wall_s: 0.0,
            interrupted: None,
            mid_step: false,
        }
    }

    /// Whether `scene` can join this world (the same plugins).
    pub fn fits(&self, scene: &Scene) -> bool {
        world_key(scene) == self.plugins_key
    }

    /// Adds an experiment of `scene` (which must [`Self::fits`]), recording into `output` if
    /// given; returns its index in the batch. The world is not rebuilt: the new experiment's
    /// entities and bodies are made beside the others'.
    ///
    /// # Panics
    /// When `scene` does not fit this world.
    pub fn add(&mut self, scene: &Scene, output: Option<OutputDir>) -> usize {
        assert!(self.fits(scene), "scene {} does not fit this batch's world", scene.name);
        let experiment = add_experiment(self.app.world_mut(), scene, output);
        let unsensed = self.mid_step;
        self.slots.push(Slot {
            experiment,
            scene: scene.clone(),
            outcome: Outcome::Running,
            asked: None,
            frozen: None,
            unsensed,
        });
        self.slots.len() - 1
    }

    /// Puts a new experiment of `scene` in slot `k` (a reset: the one there is removed first,
    /// see [`Self::remove`]); the world is not rebuilt. Between the halves of a step (after
    /// [`Self::sense`]) the new one's first step is sensed at the next `sense`, alone.
    ///
    /// # Panics
    /// When `scene` does not fit this world.
    pub fn replace(&mut self, k: usize, scene: &Scene, output: Option<OutputDir>) {
        assert!(self.fits(scene), "scene {} does not fit this batch's world", scene.name);
        self.remove(k);
        let experiment = add_experiment(self.app.world_mut(), scene, output);
        let unsensed = self.mid_step;
        self.slots[k] =
            Slot { experiment, scene: scene.clone(), outcome: Outcome::Running, asked: None, frozen: None, unsensed };
    }

    /// Experiment `k`'s whole state now (`crate::sim::snapshot`): between two steps, or after
    /// [`Self::sense`] sensed it (the state then says so).
    pub fn state(&mut self, k: usize) -> Result<ExperimentState, StateError> {
        let slot = &self.slots[k];
        if !matches!(slot.outcome, Outcome::Running) {
            return Err(StateError(format!("experiment {k} is not running: it has no state to go on from")));
        }
        let (experiment, sensed) = (slot.experiment, self.mid_step && !slot.unsensed);
        let world = self.app.world_mut();
        let recorder =
            world.get::<Recorder>(experiment).map(|r| r.running()).ok_or_else(|| StateError("no recorder".into()))?;
        let mut state = snapshot::take(world, experiment, snapshot::to_cbor(&recorder))?;
        state.mid_step = sensed;
        Ok(state)
    }

    /// Puts in slot `k` a new experiment of `scene` that goes on from `state` (taken from an
    /// experiment of the same scene, here or in another batch or simulation) exactly as that
    /// one would; a state refused leaves slot `k` as it was. A state taken after its step was sensed goes in only between the halves of
    /// a step (after [`Self::sense`]); one taken between steps is then sensed at the next
    /// `sense`, alone.
    pub fn restore(&mut self, k: usize, scene: &Scene, state: &ExperimentState) -> Result<(), StateError> {
        if k >= self.slots.len() {
            return Err(StateError(format!("no experiment {k} in a batch of {}", self.slots.len())));
        }
        if state.mid_step && !self.mid_step {
            return Err(StateError(
                "the state was taken after its step was sensed; the batch is between two steps".into(),
            ));
        }
        if !self.fits(scene) {
            return Err(StateError(format!("scene {} does not fit this batch's world", scene.name)));
        }
        let recorder: crate::sim::telemetry::RecorderRunning =
            snapshot::from_cbor(&state.recorder, "the recorder's metrics")?;
        // Built beside the others and given the state first: a state refused leaves slot `k`
        // as it was.
        let j = self.add(scene, None);
        let experiment = self.slots[j].experiment;
        let world = self.app.world_mut();
        let given = snapshot::restore(world, experiment, state).and_then(|()| {
            world
                .get_mut::<Recorder>(experiment)
                .ok_or_else(|| StateError("no recorder".into()))?
                .set_running(recorder)
                .map_err(StateError)
        });
        if let Err(e) = given {
            self.remove(j);
            self.slots.pop();
            return Err(e);
        }
        self.remove(k);
        self.slots.swap(k, j);
        self.slots.pop();
        self.slots[k].unsensed = self.mid_step && !state.mid_step;
        Ok(())
    }

    /// The world, to change an experiment's components (a law's input).
    pub fn world_mut(&mut self) -> &mut World {
        self.app.world_mut()
    }

    /// Experiment `k`'s state when it was stopped (a failure, a removal).
    pub fn frozen(&self, k: usize) -> Option<&Frozen> {
        self.slots[k].frozen.as_ref()
    }

    /// Experiments in the batch, stopped ones included.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Whether it holds no experiment.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Where experiment `k` stands.
    pub fn outcome(&self, k: usize) -> &Outcome {
        &self.slots[k].outcome
    }

    /// The world (all experiments' entities).
    pub fn world(&self) -> &World {
        self.app.world()
    }

    /// Experiment `k`'s entity.
    pub fn experiment(&self, k: usize) -> Entity {
        self.slots[k].experiment
    }

    /// Steps experiment `k` has completed.
    pub fn steps(&self, k: usize) -> u64 {
        self.app.world().get::<SimClock>(self.slots[k].experiment).map_or(0, |c| c.step)
    }

    /// Experiment `k`'s load state (while it runs).
    pub fn load_state(&self, k: usize) -> Option<LoadState> {
        let world = self.app.world();
        let load = world.get::<ExperimentLoad>(self.slots[k].experiment)?.0;
        world.get::<LoadState>(load).copied()
    }

    /// One step of every running experiment (the rest of it after [`Self::sense`]). A failure
    /// stops its experiment only (its [`Outcome`] says why); a panic (a bug) is returned, and
    /// every experiment is stopped.
    pub fn step(&mut self) -> Result<(), SimError> {
        // An experiment put in between the halves is sensed first, alone.
        if self.mid_step {
            self.sense_newcomers()?;
        }
        let part = if self.mid_step { StepPart::Acting } else { StepPart::Whole };
        self.mid_step = false;
        self.run_part(part)
    }

    /// Runs the first half of the next step of every running experiment (events, supervisor,
    /// broadcast, sensing), as `Simulation::sense` does: each robot's sensor components then
    /// hold what its controller is about to read. [`Self::act`] runs the rest. A second call
    /// before `act` senses only the experiments put in since the first (see
    /// [`Self::replace`]); `act` does so itself when it was not called.
    pub fn sense(&mut self) -> Result<(), SimError> {
        if self.mid_step {
            return self.sense_newcomers();
        }
        if !self.app.world().contains_resource::<StepPart>() {
            crate::sim::schedule::split(&mut self.step_schedule, self.app.world_mut());
        }
        let sensed = self.run_part(StepPart::Sensing);
        self.mid_step = sensed.is_ok();
        for slot in &mut self.slots {
            slot.unsensed = false;
        }
        sensed
    }

    /// Senses, alone, the experiments that joined after the step in progress was sensed: the
    /// others are marked [`crate::sim::schedule::Sensed`] for the run (the first half's
    /// systems skip them), so that each is sensed once.
    fn sense_newcomers(&mut self) -> Result<(), SimError> {
        let running = |s: &Slot| matches!(s.outcome, Outcome::Running);
        if !self.slots.iter().any(|s| running(s) && s.unsensed) {
            return Ok(());
        }
        let sensed: Vec<Entity> =
            self.slots.iter().filter(|s| running(s) && !s.unsensed).map(|s| s.experiment).collect();
        for &e in &sensed {
            self.app.world_mut().entity_mut(e).insert(crate::sim::schedule::Sensed);
        }
        let result = self.run_part(StepPart::Sensing);
        for &e in &sensed {
            if let Ok(mut entity) = self.app.world_mut().get_entity_mut(e) {
                entity.remove::<crate::sim::schedule::Sensed>();
            }
        }
        for slot in &mut self.slots {
            slot.unsensed = false;
        }
        result
    }

    /// Runs the rest of the step [`Self::sense`] began (a whole step if none was begun).
    pub fn act(&mut self) -> Result<(), SimError> {
        self.step()
    }

    fn run_part(&mut self, part: StepPart) -> Result<(), SimError> {
        let start = Instant::now();
        // The step a panic is reported at: the first running experiment's.
        if let Some(slot) = self.slots.iter().find(|s| matches!(s.outcome, Outcome::Running)) {
            crate::lifecycle::set_step(self.app.world().get::<SimClock>(slot.experiment).map_or(0, |c| c.step));
        }
        let world = self.app.world_mut();
        if let Some(mut p) = world.get_resource_mut::<StepPart>() {
            *p = part;
        }
        if let Some(check) = world.check_change_ticks() {
            self.step_schedule.check_change_ticks(check);
        }
        let schedule = &mut self.step_schedule;
        let ran = std::panic::catch_unwind(AssertUnwindSafe(|| schedule.run(world)));
        self.wall_s += start.elapsed().as_secs_f64();
        if let Err(payload) = ran {
            let step =
                self.slots.iter().map(|s| self.app.world().get::<SimClock>(s.experiment).map_or(0, |c| c.step)).max();
            let name = self.slots.first().map(|s| s.scene.name.clone()).unwrap_or_default();
            let error =
                SimError { step: step.unwrap_or(0), entity: name, reason: panic_text(&*payload), internal: true };
            for k in 0..self.slots.len() {
                if matches!(self.slots[k].outcome, Outcome::Running) {
                    self.stop(k, error.clone());
                }
            }
            return Err(error);
        }
        for k in 0..self.slots.len() {
            if !matches!(self.slots[k].outcome, Outcome::Running) {
                continue;
            }
            let failed = self.app.world().get::<SimFailure>(self.slots[k].experiment).and_then(|f| f.first.clone());
            if let Some((step, entity, reason)) = failed {
                self.stop(k, SimError { step, entity, reason, internal: false });
            }
        }
        Ok(())
    }

    /// Steps every running experiment `n` times (fewer if an interrupt arrives: the batch is
    /// then marked interrupted).
    pub fn run(&mut self, n: u64) -> Result<(), SimError> {
        for slot in &mut self.slots {
            slot.asked = Some(slot.asked.unwrap_or(0) + n);
        }
        for _ in 0..n {
            if let Some(signal) = crate::lifecycle::interrupt() {
                self.interrupted = Some(signal);
                break;
            }
            if !self.slots.iter().any(|s| matches!(s.outcome, Outcome::Running)) {
                break;
            }
            self.step()?;
        }
        Ok(())
    }

    /// Whether an interrupt stopped a run of the batch (the signal).
    pub fn interrupted(&self) -> Option<i32> {
        self.interrupted
    }

    /// Records that an interrupt (`signal`) stopped the batch (for loops that step it one
    /// step at a time).
    pub fn mark_interrupted(&mut self, signal: i32) {
        self.interrupted = Some(signal);
    }

    /// Makes every step `k` panic, as a bug would (the command line's hidden `--inject-panic`).
    pub fn inject_panic_at(&mut self, k: u64) {
        super::app::inject_panic(&mut self.step_schedule, k);
    }

    /// Takes experiment `k` out of the batch (a reset: see [`Self::replace`]): its files are
    /// removed, its entities despawned; the world is not rebuilt. One a failure stopped keeps
    /// its failure.
    pub fn remove(&mut self, k: usize) {
        if matches!(self.slots[k].outcome, Outcome::Running) {
            self.stop(
                k,
                SimError {
                    step: self.steps(k),
                    entity: self.slots[k].scene.name.clone(),
                    reason: "removed from the batch".into(),
                    internal: false,
                },
            );
            self.slots[k].outcome = Outcome::Done;
        }
    }

    /// Stops experiment `k` with `error`: its files are removed, its entities despawned.
    fn stop(&mut self, k: usize, error: SimError) {
        let experiment = self.slots[k].experiment;
        let world = self.app.world();
        if let (Some(&clock), Some(load), Some(recorder), Some(command)) = (
            world.get::<SimClock>(experiment),
            self.load_state(k),
            world.get::<Recorder>(experiment),
            world.get::<crate::sim::control::BroadcastCommand>(experiment),
        ) {
            let internal_n = recorder.metrics.last_internal_n;
            self.slots[k].frozen = Some(Frozen { clock, load, internal_n, command: command.0 });
        }
        let world = self.app.world_mut();
        if let Some(mut recorder) = world.entity_mut(experiment).take::<Recorder>()
            && let Some(out) = recorder.output.take()
        {
            out.abort();
        }
        despawn_experiment(world, experiment);
        self.slots[k].outcome = Outcome::Failed(error);
    }

    /// Observes every running experiment's final state (sense, control, record, without
    /// advancing), and returns each experiment's result in order, writing the output files of
    /// those that record: its summary, or the failure that stopped it (or, for one removed,
    /// that it was).
    pub fn finish(mut self) -> Vec<Result<Summary, RunError>> {
        let world = self.app.world_mut();
        // After `sense`, control and record only (as `Simulation`'s final observation).
        if let Some(mut p) = world.get_resource_mut::<StepPart>() {
            *p = if self.mid_step { StepPart::Acting } else { StepPart::Whole };
        }
        world.resource_mut::<StepMode>().advance = false;
        if let Some(check) = world.check_change_ticks() {
            self.step_schedule.check_change_ticks(check);
        }
        self.step_schedule.run(world);
        world.resource_mut::<StepMode>().advance = true;
        let mut results = Vec::with_capacity(self.slots.len());
        for k in 0..self.slots.len() {
            let outcome = std::mem::replace(&mut self.slots[k].outcome, Outcome::Done);
            results.push(match outcome {
                Outcome::Failed(e) => Err(RunError::Sim(e)),
                Outcome::Done => Err(RunError::Sim(SimError {
                    step: 0,
                    entity: self.slots[k].scene.name.clone(),
                    reason: "removed from the batch".into(),
                    internal: false,
                })),
                Outcome::Running => self.commit(k),
            });
        }
        results
    }

    fn commit(&mut self, k: usize) -> Result<Summary, RunError> {
        let slot = &self.slots[k];
        let scene = &slot.scene;
        // Its share of the world's wall-clock time.
        let wall_s = self.wall_s / self.slots.len().max(1) as f64;
        let facts = run_facts(scene, self.interrupted.is_some(), slot.asked, wall_s);
        let experiment = slot.experiment;
        let summary = crate::sim::telemetry::summarize(self.app.world(), experiment, facts);
        let mut recorder =
            self.app.world_mut().entity_mut(experiment).take::<Recorder>().expect("a running experiment's recorder");
        if let Some(out) = recorder.output.take() {
            out.commit(&summary.to_json()).map_err(RunError::Output)?;
        }
        Ok(summary)
    }
}

/// Spawns an experiment of `scene` into a world whose plugins fit it: its entity (its clock,
/// rapier context and the rest of its state, given by the plugins), its load, robots and arena,
/// their bodies, and its member lists. The same steps, in the same order, as the app builder's
/// start-up for the first experiment of a world, but for the bodies: only the new ones are
/// built ([`crate::sim::physics::BuildNewBodies`]), the running experiments' are left alone.
pub fn add_experiment(world: &mut World, scene: &Scene, output: Option<OutputDir>) -> Entity {
    let mut recorder = Recorder::new(scene.record_every_steps(), scene.sim.dt, output);
    recorder.state_columns = scene.controller.law().state_columns().len();
    recorder.vision = scene.vision.is_some();
    recorder.bearings = scene.bearing.is_some();
    let experiment = world.spawn((Experiment, ActiveScene(scene.clone()), recorder)).id();
    world.flush();
    let mut origin = *world.get::<WorldOrigin>(experiment).expect("the physics plugin gives it");
    let contexts = *world.get::<crate::sim::physics::PhysicsContexts>(experiment).expect("the physics plugin gives it");
    {
        let mut commands = world.commands();
        crate::scene::spawn_scene(&mut commands, experiment, &mut origin, &contexts, scene);
    }
    *world.get_mut::<WorldOrigin>(experiment).expect("just read") = origin;
    world.flush();
    world.run_schedule(crate::sim::physics::BuildNewBodies);
    if let Some(arena) = &scene.arena {
        let mut commands = world.commands();
        crate::sim::arena::spawn_arena(&mut commands, experiment, &origin, arena);
        world.flush();
        world.run_schedule(crate::sim::physics::BuildNewBodies);
    }
    crate::scene::index_members(world);
    experiment
}

/// Despawns an experiment and every entity that belongs to it (its rapier context with it).
pub fn despawn_experiment(world: &mut World, experiment: Entity) {
    let members: Vec<Entity> = world
        .query::<(Entity, &InExperiment)>()
        .iter(world)
        .filter(|(_, of)| of.0 == experiment)
        .map(|(e, _)| e)
        .collect();
    for e in members {
        world.despawn(e);
    }
    world.despawn(experiment);
    // Its bodies out of the shared rapier context (a context of its own went with it), then
    // the trackers of removed components cleared: they would grow with every despawn of a
    // world that is never `update`d.
    world.run_schedule(crate::sim::physics::RemoveBodies);
    world.clear_trackers();
}
