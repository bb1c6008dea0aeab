//! A researcher's own controller, without touching the project: a program registers it
//! under a name ([`register_controller`]) before it loads scenes, and a scene picks it with
//! `controller: Custom(name: "my_law", params: {"gain": 0.2})`. An unknown name is a one-line
//! validation error. `examples/custom_controller.rs` is a complete one, with the test that
//! proves its system reads only one robot's own components ([`super::access`]).
//!
//! The law's system runs in [`crate::sim::schedule::SimSystems::Control`]; a point-mass law
//! writes each robot's `ForceCommand` (world frame, N: the force limit is applied by
//! the law, as the built-in ones do, e.g. with `clamp_norm`), a differential-drive
//! law its [`crate::sim::robot::WheelTorques`] (N m).

use super::law::{Bound, ControlLaw, LawParam, LawSystems};
use crate::sim::robot::{RobotKind, RobotSpec, Team};
use bevy::prelude::*;
use std::collections::BTreeMap;
use std::sync::{Arc, OnceLock, RwLock};

/// Parameters of a custom law, by name (the scene's `params`).
pub type Params = BTreeMap<String, f64>;

/// What a custom controller provides.
pub trait CustomController: Send + Sync + 'static {
    /// The robot kind it drives.
    fn kind(&self) -> RobotKind;
    /// Adds its systems to the app (in `SimSystems::Control`), for the scene's `params`.
    fn build(&self, app: &mut App, params: &Params);
    /// Gives a robot the components its system reads (default: none beyond the kind's own:
    /// sensors, target, limit, command).
    fn equip(&self, _robot: &mut EntityCommands, _spec: &RobotSpec, _params: &Params) {}
    /// Problems with `params`: `(parameter name, message)` (default: none).
    fn check(&self, _params: &Params) -> Vec<(String, String)> {
        Vec::new()
    }
    /// Puts changed `params` into the running robots (the window's sliders; default: none,
    /// the change applies on the next reset).
    fn retune(&self, _world: &mut World, _params: &Params) {}
    /// Whether it reads the robots' `role` (in [`Self::equip`]'s `spec`; default no: then a
    /// `role: Follower` in a scene that runs it is a validation error, as for every built-in
    /// law but the leader–follower ones).
    fn reads_roles(&self) -> bool {
        false
    }
}

type Registry = RwLock<BTreeMap<String, Arc<dyn CustomController>>>;

fn registry() -> &'static Registry {
    static REGISTRY: OnceLock<Registry> = OnceLock::new();
    REGISTRY.get_or_init(Default::default)
}

/// Registers `controller` under `name` for this process (a second registration of a name
/// replaces the first).
pub fn register_controller(name: &str, controller: impl CustomController) {
    registry().write().unwrap_or_else(|e| e.into_inner()).insert(name.to_string(), Arc::new(controller));
}

/// Whether a law is registered under `name`.
pub fn registered(name: &str) -> bool {
    lookup(name).is_some()
}

/// Whether the law registered under `name` reads the robots' roles.
pub fn reads_roles(name: &str) -> bool {
    lookup(name).is_some_and(|c| c.reads_roles())
}

/// The names registered so far.
pub fn registered_names() -> Vec<String> {
    registry().read().unwrap_or_else(|e| e.into_inner()).keys().cloned().collect()
}

fn lookup(name: &str) -> Option<Arc<dyn CustomController>> {
    registry().read().unwrap_or_else(|e| e.into_inner()).get(name).cloned()
}

/// A scene's `Custom` controller: `Custom(name: "my_law", params: {"gain": 0.2})`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CustomLaw {
    /// The name it was registered under.
    pub name: String,
    /// Its parameters, by name.
    #[serde(default)]
    pub params: Params,
}

impl ControlLaw for CustomLaw {
    fn name(&self) -> String {
        format!("Custom({})", self.name)
    }
    fn kind(&self) -> RobotKind {
        lookup(&self.name).map(|c| c.kind()).unwrap_or(RobotKind::PointMass)
    }
    fn kind_known(&self) -> bool {
        registered(&self.name)
    }
    fn can_lead(&self) -> bool {
        false
    }
    fn band(&self) -> [f64; 2] {
        super::law::default_band(self.kind())
    }
    fn params(&self) -> Vec<LawParam> {
        self.params
            .iter()
            .map(|(name, &value)| LawParam {
                name: name.clone(),
                path: format!("params.{name}"),
                value,
                unit: "",
                bound: Bound::Within(-1e12, 1e12),
            })
            .collect()
    }
    fn check(&self, _team: Team<'_>) -> Vec<(String, String)> {
        match lookup(&self.name) {
            None => {
                let names = registered_names();
                let known = if names.is_empty() { "none".to_string() } else { names.join(", ") };
                vec![("name".into(), format!("no controller is registered as \"{}\" (registered: {known})", self.name))]
            }
            Some(c) => c.check(&self.params).into_iter().map(|(p, m)| (format!("params.{p}"), m)).collect(),
        }
    }
    /// None declared: a registered law schedules its own ([`CustomController::build`]; its
    /// file's test proves its access, as `examples/custom_controller.rs` does).
    fn systems(&self) -> LawSystems {
        Vec::new()
    }
    fn install(&self, app: &mut App) {
        if let Some(c) = lookup(&self.name) {
            c.build(app, &self.params);
        }
    }
    fn equip(&self, robot: &mut EntityCommands, spec: &RobotSpec) {
        if let Some(c) = lookup(&self.name) {
            c.equip(robot, spec, &self.params);
        }
    }
    fn retune(&self, world: &mut World) {
        if let Some(c) = lookup(&self.name) {
            c.retune(world, &self.params);
        }
    }
}
