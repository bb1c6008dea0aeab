//! What the simulation is checked against: the exact rigid-body reference (f64, RK4, every
//! law implemented again) and bare rapier loops without Bevy (for the attachment study and
//! the benchmarks).

pub mod baseline;
pub mod reference;
