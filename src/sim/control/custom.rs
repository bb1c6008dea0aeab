//! A researcher's own controller, without touching the project: a program offers it under a
//! name ([`CustomLaws`], handed to the scene's reader), and a scene picks it with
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
use std::sync::Arc;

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

/// The custom laws a program offers its scenes, by name: a value handed to the scene's reader
/// ([`crate::scene::Scene::parse`], [`crate::scene::Scene::load_with`]), which binds a
/// scene's `Custom(name: ..)` to the law of that name and keeps the set for the laws it is
/// given later (`compare --controllers`, the window's picker: [`crate::scene::Scene::set_controller`]
/// and [`crate::scene::Scene::reread`] bind to it; a sweep's points keep it, but a sweep over
/// `controller` names the built-in laws only). Nothing is
/// registered process-wide: two programs, or two scenes of one program, may offer different
/// laws under one name.
#[derive(Clone, Default)]
pub struct CustomLaws(BTreeMap<String, Arc<dyn CustomController>>);

impl CustomLaws {
    /// No custom law (what the command line offers).
    pub fn new() -> CustomLaws {
        CustomLaws::default()
    }

    /// These laws and `controller` under `name` (replacing a law of that name).
    pub fn with(mut self, name: &str, controller: impl CustomController) -> CustomLaws {
        self.0.insert(name.to_string(), Arc::new(controller));
        self
    }

    /// The empty set, for contexts that hold a reference.
    pub fn none() -> &'static CustomLaws {
        static NONE: CustomLaws = CustomLaws(BTreeMap::new());
        &NONE
    }

    /// Whether a law is offered under `name`.
    pub fn contains(&self, name: &str) -> bool {
        self.0.contains_key(name)
    }

    /// The names offered, in order.
    pub fn names(&self) -> Vec<String> {
        self.0.keys().cloned().collect()
    }

    /// The scene's `Custom(name, params)`, bound to the law offered under `name` (if none is,
    /// validation says so and lists the names offered).
    pub fn law(&self, name: &str, params: Params) -> CustomLaw {
        let mut law = CustomLaw { name: name.to_string(), params, binding: Binding::default() };
        self.bind(&mut law);
        law
    }

    /// Binds `law` to the law offered under its name.
    pub fn bind(&self, law: &mut CustomLaw) {
        law.binding = match self.0.get(&law.name) {
            Some(c) => Binding::Bound(c.clone()),
            None => Binding::Missing { offered: self.names() },
        };
    }
}

impl std::fmt::Debug for CustomLaws {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.0.keys()).finish()
    }
}

/// Two sets are equal when they offer the same names (a law is code: it has no equality).
impl PartialEq for CustomLaws {
    fn eq(&self, other: &CustomLaws) -> bool {
        self.0.keys().eq(other.0.keys())
    }
}

/// What a scene's `Custom` law is bound to: the law offered under its name, or nothing (with
/// the names that were offered, for the error).
#[derive(Clone)]
enum Binding {
    Bound(Arc<dyn CustomController>),
    Missing { offered: Vec<String> },
}

impl Default for Binding {
    fn default() -> Binding {
        Binding::Missing { offered: Vec::new() }
    }
}

/// A scene's `Custom` controller: `Custom(name: "my_law", params: {"gain": 0.2})`.
/// Parsed, it is bound to no law; the scene's reader binds it ([`CustomLaws::bind`]).
#[derive(Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CustomLaw {
    /// The name it is offered under.
    pub name: String,
    /// Its parameters, by name.
    #[serde(default)]
    pub params: Params,
    /// The law of that name, once bound.
    #[serde(skip)]
    binding: Binding,
}

impl CustomLaw {
    /// The law it is bound to, if any.
    fn controller(&self) -> Option<&Arc<dyn CustomController>> {
        match &self.binding {
            Binding::Bound(c) => Some(c),
            Binding::Missing { .. } => None,
        }
    }

    /// Whether the law it is bound to reads the robots' roles.
    pub fn reads_roles(&self) -> bool {
        self.controller().is_some_and(|c| c.reads_roles())
    }
}

impl std::fmt::Debug for CustomLaw {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CustomLaw")
            .field("name", &self.name)
            .field("params", &self.params)
            .field("bound", &self.controller().is_some())
            .finish()
    }
}

/// Equal as the scene writes it: the same name and params (bound or not).
impl PartialEq for CustomLaw {
    fn eq(&self, other: &CustomLaw) -> bool {
        self.name == other.name && self.params == other.params
    }
}

impl ControlLaw for CustomLaw {
    fn name(&self) -> String {
        format!("Custom({})", self.name)
    }
    fn kind(&self) -> RobotKind {
        self.controller().map(|c| c.kind()).unwrap_or(RobotKind::PointMass)
    }
    fn kind_known(&self) -> bool {
        self.controller().is_some()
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
        match &self.binding {
            Binding::Missing { offered } => {
                let known = if offered.is_empty() { "none".to_string() } else { offered.join(", ") };
                vec![("name".into(), format!("no controller is registered as \"{}\" (registered: {known})", self.name))]
            }
            Binding::Bound(c) => c.check(&self.params).into_iter().map(|(p, m)| (format!("params.{p}"), m)).collect(),
        }
    }
    /// None declared: a registered law schedules its own ([`CustomController::build`]; its
    /// file's test proves its access, as `examples/custom_controller.rs` does).
    fn systems(&self) -> LawSystems {
        Vec::new()
    }
    fn install(&self, app: &mut App) {
        if let Some(c) = self.controller() {
            c.build(app, &self.params);
        }
    }
    fn equip(&self, robot: &mut EntityCommands, spec: &RobotSpec) {
        if let Some(c) = self.controller() {
            c.equip(robot, spec, &self.params);
        }
    }
    fn retune(&self, world: &mut World) {
        if let Some(c) = self.controller() {
            c.retune(world, &self.params);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Pushes(RobotKind);
    impl CustomController for Pushes {
        fn kind(&self) -> RobotKind {
            self.0
        }
        fn build(&self, _app: &mut App, _params: &Params) {}
    }

    #[test]
    fn the_laws_are_a_value_two_sets_may_offer_two_laws_under_one_name() {
        let points = CustomLaws::new().with("mine", Pushes(RobotKind::PointMass));
        let wheels =
            CustomLaws::new().with("mine", Pushes(RobotKind::DiffDrive)).with("other", Pushes(RobotKind::PointMass));
        assert_eq!(points.law("mine", Params::new()).kind(), RobotKind::PointMass);
        assert_eq!(wheels.law("mine", Params::new()).kind(), RobotKind::DiffDrive);
        // A name a set does not offer is bound to nothing, and the error lists what it offers.
        let missing = points.law("other", Params::new());
        assert!(!missing.kind_known());
        let team = crate::sim::robot::spec::fixtures::paper();
        let team = Team { load: &team.0, robots: &team.1, events: &[] };
        assert_eq!(
            missing.check(team),
            vec![("name".to_string(), "no controller is registered as \"other\" (registered: mine)".to_string())]
        );
        assert!(wheels.law("other", Params::new()).check(team).is_empty());
        // Rebinding follows the set handed in.
        let mut law = points.law("mine", Params::new());
        wheels.bind(&mut law);
        assert_eq!(law.kind(), RobotKind::DiffDrive);
        assert_eq!(format!("{points:?}"), "[\"mine\"]");
    }
}
