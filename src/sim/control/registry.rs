//! The controller registry: one line per law (below, in `laws!`) makes the law's spec (its
//! file's struct) a variant of the scene's `controller` (`controller: PI(kp: 3.0, ki: 4.0)`),
//! a field of the scene's optional `compare: (...)` (the gains `cotransport compare` and
//! sweeps give it), a key (`pi`, the law's module name) and a default.
//!
//! **Adding a law.** Write its file in `control/`: its gains or spec struct (serde: its
//! fields are its scene syntax), its pure law, its system, its [`ControlLaw`] (what it
//! declares about itself: name, kind, parameters, rules, columns, systems) and its
//! [`LawSpec`] (the law it runs and its defaults for an experiment). Then its `pub mod` line
//! in `control/mod.rs` and its line here. Everything else (validation, spawning, sweeps,
//! `compare`, the window's sliders and law menu, `robots.csv`, the decentralization test)
//! reads what the law declares. A point-mass law also gets its own implementation in
//! `src/oracle/reference.rs`, which never calls the code it checks.
//!
//! A researcher's own law needs no change here: see [`super::custom`].

use super::custom::{CustomLaw, CustomLaws};
use super::law::{AnyLaw, Defaults, LawSpec};
pub use super::law::{Bound, CONVERGENCE_BAND, ControlLaw, LawParam, PAPER_MAX_FORCE_N, default_band};
use super::syntax::{AsStructVariant, Fields, VariantName};
use crate::sim::robot::{RobotKind, Team};
use crate::sim::spec::Check;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::collections::BTreeMap;

/// The registry: the scene's name of each law, and its module and spec. The module's name is
/// the law's key (`compare`, sweeps, `--controllers`), in this order.
macro_rules! laws {
    ($($variant:ident => $module:ident :: $spec:ident $(<$generic:ty>)?),* $(,)?) => {
        /// The controller every robot runs (leader–follower teams: every leader): one variant
        /// per registered law, its fields its spec's, and `Custom`.
        #[derive(Clone, Debug, PartialEq)]
        #[allow(clippy::large_enum_variant)]
        pub enum ControllerSpec {
            $(
                #[doc = concat!("`", stringify!($variant), "(..)`: see [`super::", stringify!($module), "`].")]
                $variant(super::$module::$spec$(<$generic>)?),
            )*
            /// `Custom(name: .., params: {..})`: a law the program that reads the scene offers
            /// it (see [`super::custom::CustomLaws`]).
            Custom(CustomLaw),
        }

        /// The variants' names as the scene writes them.
        const VARIANTS: &[&str] = &[$(stringify!($variant),)* "Custom"];

        /// The built-in laws' keys, in the order sweeps number them.
        pub const KEYS: &[&str] = &[$(stringify!($module)),*];

        $(
            impl From<super::$module::$spec$(<$generic>)?> for ControllerSpec {
                fn from(spec: super::$module::$spec$(<$generic>)?) -> ControllerSpec {
                    ControllerSpec::$variant(spec)
                }
            }
        )*

        impl ControllerSpec {
            /// The law this spec describes.
            pub fn law(&self) -> Box<dyn ControlLaw> {
                match self {
                    $(ControllerSpec::$variant(spec) => LawSpec::law(spec),)*
                    ControllerSpec::Custom(custom) => Box::new(custom.clone()),
                }
            }

            /// The variant's name as the scene writes it (`PI`, `Custom`).
            pub fn variant(&self) -> &'static str {
                match self {
                    $(ControllerSpec::$variant(_) => stringify!($variant),)*
                    ControllerSpec::Custom(_) => "Custom",
                }
            }

            /// The key `compare` and sweeps name it by: `pi`, `sliding_mode`, or a custom law's
            /// name.
            pub fn key(&self) -> String {
                match self {
                    $(ControllerSpec::$variant(_) => stringify!($module).to_string(),)*
                    ControllerSpec::Custom(custom) => custom.name.clone(),
                }
            }

            /// Whether the law reads the robots' `role` ([`LawSpec::reads_roles`]; a
            /// registered custom law that says so,
            /// [`super::custom::CustomController::reads_roles`]); every other law gives each
            /// robot the command.
            pub fn reads_roles(&self) -> bool {
                match self {
                    $(ControllerSpec::$variant(spec) => spec.reads_roles(),)*
                    ControllerSpec::Custom(custom) => custom.reads_roles(),
                }
            }

            /// The spec itself, for a law's defaults to read ([`Defaults::own`]).
            fn spec(&self) -> &dyn std::any::Any {
                match self {
                    $(ControllerSpec::$variant(spec) => spec,)*
                    ControllerSpec::Custom(custom) => custom,
                }
            }
        }

        impl Serialize for ControllerSpec {
            fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                let variant = self.variant();
                let index = VARIANTS.iter().position(|v| *v == variant).expect("a variant") as u32;
                let to = AsStructVariant { inner: serializer, name: "ControllerSpec", index, variant };
                match self {
                    $(ControllerSpec::$variant(spec) => spec.serialize(to),)*
                    ControllerSpec::Custom(custom) => custom.serialize(to),
                }
            }
        }

        impl<'de> Deserialize<'de> for ControllerSpec {
            fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
                struct Spec;
                impl<'de> serde::de::Visitor<'de> for Spec {
                    type Value = ControllerSpec;
                    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                        f.write_str("enum ControllerSpec")
                    }
                    fn visit_enum<A: serde::de::EnumAccess<'de>>(self, data: A) -> Result<ControllerSpec, A::Error> {
                        use serde::de::VariantAccess;
                        let (name, fields) = data.variant_seed(VariantName(VARIANTS))?;
                        $(
                            if name == stringify!($variant) {
                                let expecting = concat!("ControllerSpec::", stringify!($variant));
                                return fields.struct_variant(&[], Fields::<super::$module::$spec$(<$generic>)?>::of(expecting)).map(ControllerSpec::$variant);
                            }
                        )*
                        fields.struct_variant(&[], Fields::<CustomLaw>::of("ControllerSpec::Custom")).map(ControllerSpec::Custom)
                    }
                }
                deserializer.deserialize_enum("ControllerSpec", VARIANTS, Spec)
            }
        }

        /// The gains `cotransport compare` gives each law that the scene does not run, by key:
        /// `compare: (pi: (kp: 3.0, ki: 4.0), proportional: (kp: 4.0))`, each entry the
        /// law's fields. A law left out gets its default for the scene ([`defaults`]).
        #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct CompareSpec {
            $(
                #[doc = concat!("`", stringify!($variant), "`'s fields.")]
                #[serde(skip_serializing_if = "Option::is_none")]
                pub $module: Option<super::$module::$spec$(<$generic>)?>,
            )*
        }

        impl CompareSpec {
            /// The entry of `key`, as a controller.
            pub fn get(&self, key: &str) -> Option<ControllerSpec> {
                match key {
                    $(stringify!($module) => self.$module.clone().map(ControllerSpec::$variant),)*
                    _ => None,
                }
            }
        }

        /// The default gains of a built-in law for an experiment, each law's
        /// [`LawSpec::default_for`] (its doc states them; `docs/controllers.md` lists them).
        pub fn defaults<'a>(key: &str, at: impl Into<LawContext<'a>>) -> Option<ControllerSpec> {
            let at = at.into();
            let at = Defaults { team: at.team, target_speed: at.target_speed, own: at.own.spec() };
            match key {
                $(stringify!($module) => Some(ControllerSpec::$variant(<super::$module::$spec$(<$generic>)? as LawSpec>::default_for(&at))),)*
                _ => None,
            }
        }
    };
}

laws! {
    SlidingMode => sliding_mode::SlidingModeGains,
    PI => pi::PiGains,
    Proportional => proportional::ProportionalGains,
    ConstantPush => constant_push::ConstantPushGains,
    LeaderFollower => leader_follower::LeaderFollowerSpec<ControllerSpec>,
    HeadingSpeed => heading_speed::HeadingSpeedGains,
    HeadingSpeedPI => heading_speed_pi::HeadingSpeedPiGains,
    IntentFollower => intent_follower::IntentFollowerSpec<ControllerSpec>,
    BangBang => bang_bang::BangBangGains,
    OcclusionPush => occlusion_push::OcclusionPushGains,
}

impl AnyLaw for ControllerSpec {
    fn law(&self) -> Box<dyn ControlLaw> {
        ControllerSpec::law(self)
    }
}

impl ControllerSpec {
    /// This controller with the number at `path` (a [`LawParam::path`], `kp` or `leader.k1`)
    /// set to `value`.
    pub fn with_param(&self, path: &str, value: f64) -> Result<ControllerSpec, String> {
        fn set(node: &mut serde_json::Value, segments: &[&str], value: f64) -> bool {
            let Some((first, rest)) = segments.split_first() else {
                *node = serde_json::Value::from(value);
                return true;
            };
            let serde_json::Value::Object(map) = node else { return false };
            if let Some(child) = map.get_mut(*first) {
                return set(child, rest, value);
            }
            // An enum variant (`{"SlidingMode": {...}}`): its fields are addressed directly.
            map.len() == 1 && map.values_mut().next().is_some_and(|inner| set(inner, segments, value))
        }
        let mut tree = serde_json::to_value(self).map_err(|e| e.to_string())?;
        let segments: Vec<&str> = path.split('.').collect();
        if !set(&mut tree, &segments, value) {
            return Err(format!("controller.{path}: no such parameter of {}", self.variant()));
        }
        serde_json::from_value(tree).map_err(|e| format!("controller.{path}: {e}"))
    }

    /// The boundary layers (or convergence band) of the law's two variables.
    pub fn boundary_layers(&self) -> [f64; 2] {
        self.law().band()
    }

    /// The controller `key` for an experiment (a scene gives its own, `for_key(key,
    /// &scene)`): its own law when it runs that one, else its `compare` entry, else the law's
    /// default for the team (see [`CompareSpec`]). Custom laws are found by their name among
    /// the experiment's [`LawContext::custom`], with no params.
    pub fn for_key<'a>(key: &str, at: impl Into<LawContext<'a>>) -> Result<ControllerSpec, String> {
        let at = at.into();
        if at.own.key() == key {
            return Ok(at.own.clone());
        }
        if let Some(spec) = at.compare.and_then(|c| c.get(key)) {
            return Ok(spec);
        }
        if let Some(spec) = defaults(key, at) {
            return Ok(spec);
        }
        if at.custom.contains(key) {
            return Ok(ControllerSpec::Custom(at.custom.law(key, BTreeMap::new())));
        }
        Err(format!("unknown controller '{key}' (known: {})", known_keys(at.custom).join(", ")))
    }
}

/// Every built-in key and the names of `custom`.
pub fn known_keys(custom: &CustomLaws) -> Vec<String> {
    let mut keys: Vec<String> = KEYS.iter().map(|k| k.to_string()).collect();
    keys.extend(custom.names());
    keys
}

impl CompareSpec {
    /// Every entry given, by key.
    pub fn entries(&self) -> Vec<(&'static str, ControllerSpec)> {
        KEYS.iter().filter_map(|k| self.get(k).map(|c| (*k, c))).collect()
    }
}

/// What the choice of a law's gains reads of an experiment: its team on its load, the target
/// speed `v_des` (m/s), the law it runs, its `compare` entries.
#[derive(Clone, Copy, Debug)]
pub struct LawContext<'a> {
    /// The team and its load.
    pub team: Team<'a>,
    /// `v_des`, m/s.
    pub target_speed: f64,
    /// The law the experiment runs.
    pub own: &'a ControllerSpec,
    /// Its `compare: (...)` gains, if any.
    pub compare: Option<&'a CompareSpec>,
    /// The custom laws its scene was read with (a key of theirs runs that law).
    pub custom: &'a CustomLaws,
}

/// A controller's numbers within their ranges, its own rules, and its kind the team's.
pub fn validate(c: &mut Check, team: Team<'_>, path: &str, spec: &ControllerSpec, kind: RobotKind) {
    let law = spec.law();
    for p in law.params() {
        let at = format!("{path}.{}", p.path);
        match p.bound {
            Bound::Positive(lo, hi) => c.positive_within(at, p.value, (lo, hi, p.unit)),
            Bound::NonNegative(lo, hi) => c.non_negative_within(at, p.value, (lo, hi, p.unit)),
            Bound::Within(lo, hi) => c.within(at, p.value, (lo, hi, p.unit)),
        }
    }
    for (p, message) in law.check(team) {
        c.fail(format!("{path}.{p}"), message);
    }
    if law.kind_known() && law.kind() != kind && !team.robots.is_empty() {
        c.fail(path, format!("{} drives {} robots; this team is {}", law.name(), law.kind().name(), kind.name()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper<'a>(
        load: &'a crate::sim::physics::LoadSpec,
        robots: &'a [crate::sim::robot::RobotSpec],
        own: &'a ControllerSpec,
    ) -> LawContext<'a> {
        LawContext {
            team: Team { load, robots, events: &[] },
            target_speed: 0.1,
            own,
            compare: None,
            custom: CustomLaws::none(),
        }
    }

    #[test]
    fn every_key_has_a_default_a_compare_entry_and_names_its_own_variant() {
        let (load, robots) = crate::sim::robot::spec::fixtures::paper();
        let own = ControllerSpec::SlidingMode(super::super::sliding_mode::SlidingModeGains {
            k1: 0.4,
            k2: 0.4,
            eps1: 0.01,
            eps2: 0.01,
        });
        let at = paper(&load, &robots, &own);
        for key in KEYS {
            let spec = defaults(key, at).unwrap();
            assert_eq!(spec.key(), *key);
            // The law names itself as the scene writes it.
            assert_eq!(spec.law().name(), spec.variant());
            // Its compare entry reads its own fields: `compare: (key: (fields))`.
            let ron = Scene::fields_ron(&spec);
            let options = ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
            let compare: CompareSpec = options.from_str(&format!("({key}: {ron})")).unwrap();
            assert_eq!(compare.get(key), Some(spec.clone()), "{key}: {ron}");
            assert_eq!(compare.entries().len(), 1);
        }
    }

    /// What the scene writes for a law: `PI(kp: 3.0, ki: 4.0)`, its fields `(kp: 3.0, ki: 4.0)`.
    struct Scene;
    impl Scene {
        fn fields_ron(spec: &ControllerSpec) -> String {
            let text = ron::to_string(spec).unwrap();
            text[spec.variant().len()..].to_string()
        }
    }

    #[test]
    fn the_scene_syntax_is_the_struct_variants_of_a_derived_enum() {
        let text = "PI(kp: 3.0, ki: 4.0)";
        let spec: ControllerSpec = ron::from_str(text).unwrap();
        assert_eq!(spec, ControllerSpec::PI(super::super::pi::PiGains { kp: 3.0, ki: 4.0 }));
        assert_eq!(ron::to_string(&spec).unwrap(), text.replace(' ', ""));
        assert_eq!(serde_json::to_string(&spec).unwrap(), r#"{"PI":{"kp":3.0,"ki":4.0}}"#);
        let nested =
            "LeaderFollower(leader: SlidingMode(k1: 0.4, k2: 0.4, eps1: 0.01, eps2: 0.01), force: 0.05, v_min: 0.02)";
        let spec: ControllerSpec = ron::from_str(nested).unwrap();
        assert_eq!(ron::to_string(&spec).unwrap(), nested.replace(' ', ""));
        assert_eq!(serde_json::from_str::<ControllerSpec>(&serde_json::to_string(&spec).unwrap()).unwrap(), spec);
        // Defaults of a field, and the errors of a derived enum.
        let spec: ControllerSpec = ron::from_str(
            "IntentFollower(leader: PI(kp: 1.0, ki: 0.0), k: 0.1, eps: 0.01, gamma: 2.0, force: 0.1, v_min: 0.02)",
        )
        .unwrap();
        let ControllerSpec::IntentFollower(f) = spec else { panic!() };
        assert_eq!(f.tau, 0.0);
        let custom: ControllerSpec = ron::from_str(r#"Custom(name: "mine")"#).unwrap();
        assert_eq!(custom.key(), "mine");
        let e = ron::from_str::<ControllerSpec>("PI(kp: 3.0, kq: 4.0)").unwrap_err().to_string();
        assert!(e.contains("Unexpected field named `kq` in `PI`, expected either `kp` or `ki` instead"), "{e}");
        let e = ron::from_str::<ControllerSpec>("PI(kp: 3.0)").unwrap_err().to_string();
        assert!(e.contains("Unexpected missing field named `ki` in `PI`"), "{e}");
        let e = ron::from_str::<ControllerSpec>("Pid(kp: 3.0)").unwrap_err().to_string();
        assert!(
            e.contains("Unexpected variant named `Pid` in enum `ControllerSpec`, expected one of `SlidingMode`"),
            "{e}"
        );
    }
}
