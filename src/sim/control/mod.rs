//! Control: what each robot is told (the broadcast target), what it commands, and one file
//! per controller, each a pure law plus a thin system that moves one robot's own data
//! through it. [`registry`] lists the laws and what each declares about itself; the robot's
//! kind (what it is: sensors, body, actuation) is separate from its law (how it decides).

pub mod access;
pub mod bang_bang;
pub mod command;
pub mod constant_push;
pub mod custom;
pub mod heading_speed;
pub mod heading_speed_pi;
pub mod intent_follower;
pub mod law;
pub mod leader_follower;
pub mod occlusion_push;
pub mod pi;
pub mod proportional;
pub mod registry;
pub mod sliding_mode;
pub mod syntax;
pub mod truth;

pub use crate::sim::robot::{ForceCommand, ForceLimit};
use crate::sim::schedule::{SimStep, SimSystems};
use bevy::prelude::*;

pub use command::{
    Addressees, BroadcastCommand, LawState, TargetFrame, TransportTarget, clamp_norm, deliver_broadcast, to_world,
};
pub use constant_push::ConstantPushGains;
pub use custom::CustomLaw;
pub use heading_speed::{HeadingSpeedGains, heading_speed_torques};
pub use heading_speed_pi::HeadingSpeedPiGains;
pub use intent_follower::IntentFollowerSpec;
pub use law::{Bound, ControlLaw, LawParam};
pub use leader_follower::LeaderFollowerSpec;
pub use pi::PiGains;
pub use proportional::ProportionalGains;
pub use registry::{CompareSpec, ControllerSpec};
pub use sliding_mode::{SlidingModeGains, SlidingModeOutput, SlidingVariables, sliding_mode_force};
pub use truth::{true_sliding_variables, true_sliding_variables_in};

/// The team's controller: delivers the broadcast and schedules the scene's law.
pub struct ControlPlugin {
    /// The law the team runs.
    pub controller: ControllerSpec,
}

impl Plugin for ControlPlugin {
    fn build(&self, app: &mut App) {
        app.register_required_components::<crate::sim::experiment::Experiment, Addressees>()
            .add_systems(SimStep, deliver_broadcast.in_set(SimSystems::Broadcast))
            .configure_sets(
                SimStep,
                (law::ControlSystems::Laws, law::ControlSystems::Followers).chain().in_set(SimSystems::Control),
            );
        self.controller.law().install(app);
    }
}
