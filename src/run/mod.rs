//! Running experiments: one run of a scene ([`app`], the `Simulation` the command line, the
//! window and Python step), repeated trials, parameter sweeps, and `compare` (one scene under
//! several laws).

pub mod app;
pub mod compare;
pub mod plugins;
pub mod sweep;
pub mod trials;
