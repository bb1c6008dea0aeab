//! # cotransport
//!
//! A simulator of decentralized sliding-mode control for collective payload transport: a
//! team of robots grasps one load, each robot measures only its own velocity and heading
//! and knows only the target speed and direction, and every robot runs the same
//! controller; the load must move at the target speed in the target direction.
//!
//! Built on Bevy's ECS (robots, the load and sensors are entities; one plugin per domain)
//! and rapier (the load and its attached robots as one rigid body). The paper it implements
//! is restated, with its equation numbers, in `docs/paper.md`.
//!
//! One step of the fixed schedule [`schedule::SimStep`]:
//! `Events -> Supervise -> Broadcast -> Sense -> Control -> Record -> Actuate -> Physics -> Advance`.

pub mod lifecycle;
pub mod oracle;
pub mod run;
pub mod scene;
pub mod sim;
pub mod tools;
pub mod viz;

pub use run::plugins::CotransportPlugins;

/// The types most users need.
pub mod prelude {
    pub use crate::run::app::{Simulation, build_app};
    pub use crate::scene::Scene;
    pub use crate::sim::control::{ForceCommand, SlidingModeGains, SlidingVariables, TransportTarget};
    pub use crate::sim::physics::{Load, LoadState};
    pub use crate::sim::robot::{Attachment, Robot};
    pub use crate::sim::schedule::{SimStep, SimSystems};
    pub use crate::sim::sensors::{HeadingSensor, VelocitySensor};
    pub use crate::sim::telemetry::Summary;
}
