//! Running experiments: one run of a scene ([`app`], the `Simulation` the command line, the
//! window and Python step), repeated trials, parameter sweeps, and `compare` (one scene under
//! several laws); [`checkpoint`], a run's checkpoints and their resumption; [`batch`], many experiments of one shape stepped in one world, which
//! trials use.

pub mod app;
pub mod batch;
pub mod checkpoint;
pub mod compare;
pub mod plugins;
pub mod sweep;
pub mod trials;
