//! The simulation core: one fixed step of one experiment and every domain it is made of,
//! from the bottom up. `schedule` (the step's phases and clock) and `physics` (rapier, the
//! load's body) are the ground; `robot` (the kinds and their actuators), `sensors`, `control`
//! (the laws) stand on them; `grasp` (what each grasp transmits, how it gives, breaks, lets go
//! and takes hold) joins robots to the load; `events`, `supervisor`, `radio` and `arena` act on the team from
//! outside; `telemetry` records it all; `snapshot` takes an experiment's whole state and gives it back (checkpoints). A domain imports only the ones below it, and none
//! imports the scene files that describe an experiment (the scene module gathers and spawns).

pub mod arena;
pub mod control;
pub mod events;
pub mod experiment;
pub mod goal;
pub mod grasp;
pub mod physics;
pub mod radio;
pub mod robot;
pub mod schedule;
pub mod sensors;
pub mod snapshot;
pub mod spec;
pub mod supervisor;
pub mod telemetry;
