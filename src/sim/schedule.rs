//! The fixed step: one schedule, [`SimStep`], whose chained sets tell the whole story of a
//! step, and the clock that counts them.
//!
//! ```text
//! Events -> Supervise -> Broadcast -> Sense -> Control -> Record -> Actuate -> Physics -> Advance
//! ```
//! The first six observe the state at `t_k = k dt`: the scene's timeline applies the events
//! due (a failed robot, a new command, a push, a payload change); an outside supervisor
//! (waypoints) may broadcast a new command; the command in force reaches every robot's
//! receiver; each robot reads its sensors and computes its command; telemetry records that
//! state together with the commands computed from it. The last three advance it to
//! `t_{k+1}` (commands become forces, rapier steps, the clock ticks). Running the schedule with [`StepMode::advance`] false performs only the
//! observation: that is how the final state of a run is recorded.
//!
//! An outside controller (a Python loop, a learning agent) can split a step at the sensors:
//! [`split`] gives the schedule two halves, `Events..Sense` and `Control..Advance`, run one
//! at a time as [`StepPart`] says, so that the robots' readings can be handed out and the
//! commands taken back in between (`Simulation::sense` and `act`).
//!
//! Nothing here reads a wall clock: a run is `N` calls of the schedule, so it is
//! deterministic and runs as fast as the machine allows. A window drives the same schedule
//! a whole number of times per frame.

use bevy::ecs::schedule::ScheduleLabel;
use bevy::prelude::*;

/// The schedule of one fixed simulation step.
#[derive(ScheduleLabel, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SimStep;

/// The phases of a step, chained in this order.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SimSystems {
    /// The scene's timeline: the events due at this step take effect.
    Events,
    /// An outside observer of the load (a waypoint supervisor) broadcasts a new command.
    Supervise,
    /// The broadcast command in force reaches every robot's receiver (its own target).
    Broadcast,
    /// Each robot's sensors are written from the physical state.
    Sense,
    /// Each robot's controller turns its own sensor readings into a command.
    Control,
    /// Telemetry: metrics and the recorded rows of the state at `t_k`.
    Record,
    /// Commands become forces on the bodies.
    Actuate,
    /// rapier advances the bodies by `dt`; body states are read back.
    Physics,
    /// The clock ticks.
    Advance,
}

/// The sets that only a step that advances runs (events, supervisor, forces, physics, tick):
/// one run condition ([`advancing`]) on this parent set is evaluated once a step, where one
/// on each of the five was evaluated five times.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Advancing;

/// Which part of a step a run of [`SimStep`] performs, once [`split`] has given the
/// schedule its two halves: an outside controller (a Python loop, a learning agent) reads
/// each robot's sensors between them and supplies the commands.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StepPart {
    /// The whole step.
    #[default]
    Whole,
    /// Events, supervisor, broadcast and sensing: the state at `t_k` as each robot reads it.
    Sensing,
    /// Control, record, forces, physics and the tick: the rest of the step.
    Acting,
}

/// The sets of a step's first half ([`StepPart::Sensing`]).
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BeforeControl;

/// The sets of a step's second half ([`StepPart::Acting`]).
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FromControl;

/// Gives `schedule` (a [`SimStep`]) its two halves, each run only when [`StepPart`] allows
/// it. A schedule that is never split pays nothing for it; a split one runs the same
/// systems in the same order, whether in one run or two.
pub fn split(schedule: &mut Schedule, world: &mut World) {
    world.init_resource::<StepPart>();
    schedule
        .configure_sets(
            (SimSystems::Events, SimSystems::Supervise, SimSystems::Broadcast, SimSystems::Sense).in_set(BeforeControl),
        )
        .configure_sets(
            (SimSystems::Control, SimSystems::Record, SimSystems::Actuate, SimSystems::Physics, SimSystems::Advance)
                .in_set(FromControl),
        )
        .configure_sets(BeforeControl.run_if(|part: Res<StepPart>| *part != StepPart::Acting))
        .configure_sets(FromControl.run_if(|part: Res<StepPart>| *part != StepPart::Sensing));
}

/// Marks an experiment whose step in progress has been sensed while another experiment of its
/// world has not (one put into a batch between the halves of a step): the systems of the
/// step's first half (events, supervisor, broadcast, sensing) skip it, so that the new one is
/// sensed alone (`run::batch::Batch::sense`). No experiment carries it otherwise.
#[derive(Component, Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sensed;

/// Simulated time, counted in whole steps.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimClock {
    /// Completed steps.
    pub step: u64,
    /// Step length, s.
    pub dt: f64,
}

impl SimClock {
    /// Simulated time of the current state, s.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.dt
    }
}

/// Whether a run of [`SimStep`] advances the state or only observes it.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepMode {
    /// `false`: broadcast, sense, control and record only (no event, no supervisor, no forces,
    /// no physics, no tick).
    pub advance: bool,
}

/// Whether this run of the schedule advances the state (a run condition).
pub fn advancing(mode: Res<StepMode>) -> bool {
    mode.advance
}

fn tick(mut clocks: Query<&mut SimClock>) {
    for mut clock in &mut clocks {
        clock.step += 1;
    }
}

/// Creates [`SimStep`] with its chained sets and the clock.
pub struct SchedulePlugin {
    /// Step length, s.
    pub dt: f64,
}

impl Plugin for SchedulePlugin {
    fn build(&self, app: &mut App) {
        let dt = self.dt;
        app.init_schedule(SimStep)
            // Each experiment's clock, from this plugin's step, as it is spawned.
            .add_observer(move |add: On<Add, crate::sim::experiment::Experiment>, mut commands: Commands| {
                commands.entity(add.entity).insert(SimClock { step: 0, dt });
            })
            .insert_resource(StepMode { advance: true })
            .configure_sets(
                SimStep,
                (
                    SimSystems::Events,
                    SimSystems::Supervise,
                    SimSystems::Broadcast,
                    SimSystems::Sense,
                    SimSystems::Control,
                    SimSystems::Record,
                    SimSystems::Actuate,
                    SimSystems::Physics,
                    SimSystems::Advance,
                )
                    .chain(),
            )
            .configure_sets(
                SimStep,
                // The final observation records the state as it is: no event, no supervisor's
                // look, no step.
                (
                    SimSystems::Events,
                    SimSystems::Supervise,
                    SimSystems::Actuate,
                    SimSystems::Physics,
                    SimSystems::Advance,
                )
                    .in_set(Advancing),
            )
            .configure_sets(SimStep, Advancing.run_if(advancing))
            .add_systems(SimStep, tick.in_set(SimSystems::Advance));
    }
}
