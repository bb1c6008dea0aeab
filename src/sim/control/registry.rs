//! The controller registry: the scene syntax of every law (`controller: PI(kp: 3.0, ki: 4.0)`),
//! what each law declares about itself ([`ControlLaw`]), and the scene's optional
//! `compare: (...)` gains for `cotransport compare`.
//!
//! **Adding a law.** Write its file in `control/` (its gains component, its pure law, its
//! system, its [`ControlLaw`] impl) and its `pub mod` line in `control/mod.rs`, then register
//! it here: a variant of [`ControllerSpec`] (its scene syntax), its arms in
//! [`ControllerSpec::law`] and [`ControllerSpec::variant`], its key in [`KEYS`], a field of
//! [`CompareSpec`] with its arm in [`CompareSpec::get`], and its arm in [`defaults`] (a test,
//! `keys_are_the_variants_in_snake_case`, fails when a key has no default or entry).
//! Everything else (validation, spawning, sweeps, the window's sliders, `robots.csv`,
//! `compare`) reads what the law declares. A point-mass law also gets its own
//! implementation in `src/reference.rs`, which never calls the code it checks: four files.
//!
//! A researcher's own law needs no change here: see [`super::custom`].

use super::intent_follower::{IntentFollowerGains, IntentGains};
pub use super::law::{Bound, CONVERGENCE_BAND, ControlLaw, LawParam, default_band};
use super::{
    constant_push::ConstantPushGains, custom::CustomLaw, heading_speed::HeadingSpeedGains,
    heading_speed_pi::HeadingSpeedPiGains, leader_follower::LeaderFollowerGains, pi::PiGains,
    proportional::ProportionalGains, sliding_mode::SlidingModeGains,
};
use crate::sim::robot::{RobotKind, RobotSpec, Team};
use crate::sim::spec::Check;
use bevy::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The controller every robot runs (leader–follower teams: every leader).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ControllerSpec {
    /// The sliding-mode controller of Sec. IV, eq. (17)–(20), with `sgn` replaced by
    /// `sat(s / eps)` (Sec. VI).
    SlidingMode {
        /// Gain along the target direction `k1`, N.
        k1: f64,
        /// Gain across the target direction `k2`, N.
        k2: f64,
        /// Boundary layer of `s1`, m/s.
        eps1: f64,
        /// Boundary layer of `s2`, m/s.
        eps2: f64,
    },
    /// Proportional–integral on the sliding variables, `u* = -(kp s + ki z)` with conditional
    /// integration (see [`super::pi`]).
    PI {
        /// Proportional gain, N/(m/s).
        kp: f64,
        /// Integral gain, N/m.
        ki: f64,
    },
    /// Proportional only, `u* = -kp s` (see [`super::proportional`]).
    Proportional {
        /// Gain, N/(m/s).
        kp: f64,
    },
    /// Open loop: every robot pushes `min(force, max_force)` along `phi` (see
    /// [`super::constant_push`]).
    ConstantPush {
        /// Force, N.
        force: f64,
    },
    /// Force amplification: robots with `role: Leader` run the `leader` law, followers push
    /// along their own measured velocity (see [`super::leader_follower`]).
    LeaderFollower {
        /// The leaders' law (a point-mass law other than `LeaderFollower`).
        leader: Box<ControllerSpec>,
        /// A follower's push, N.
        force: f64,
        /// Below this measured speed a follower does not push, m/s.
        v_min: f64,
    },
    /// Followers that infer the leaders' intent from their own velocity and run the
    /// sliding-mode law toward it (see [`super::intent_follower`]); leaders run `leader`.
    IntentFollower {
        /// The leaders' law (a point-mass law other than the leader–follower ones).
        leader: Box<ControllerSpec>,
        /// Followers' sliding-mode gain, N.
        k: f64,
        /// Followers' boundary layer, m/s.
        eps: f64,
        /// Adaptation rate of the estimate, 1/s.
        gamma: f64,
        /// Anticipation, s (default 0).
        #[serde(default)]
        tau: f64,
        /// A follower's largest push, N.
        force: f64,
        /// Below this estimated speed a follower does not push, m/s.
        v_min: f64,
    },
    /// The differential-drive controller of Sec. VI-B, eq. (55): heading and speed sliding
    /// variables `s_H = wrap(heading - phi)`, `s_V = v - v_des`, wheel torques
    /// `tau_H = -k_h sat(s_H / eps_h)`, `tau_V = -k_v sat(s_V / eps_v)`.
    HeadingSpeed {
        /// Heading gain `k_H`, N m.
        k_h: f64,
        /// Speed gain `k_V`, N m.
        k_v: f64,
        /// Heading boundary layer `eps_bH`, rad.
        eps_h: f64,
        /// Speed boundary layer `eps_bV`, m/s.
        eps_v: f64,
        /// As on the hardware (Sec. VII): when given, the law commands wheel accelerations
        /// instead of torques (`k_h`, `k_v` are then rim accelerations, m/s²), each wheel's
        /// within this limit (m/s²), and the motor driver turns them into torques with the
        /// robot's own model (54).
        #[serde(default)]
        accel_limit: Option<f64>,
    },
    /// The differential-drive PI law on `(s_H, s_V)` with conditional integration (see
    /// [`super::heading_speed_pi`]).
    HeadingSpeedPI {
        /// Heading proportional gain, N m/rad (or m/s² per rad).
        kp_h: f64,
        /// Heading integral gain, N m/(rad s) (or m/s³ per rad).
        ki_h: f64,
        /// Speed proportional gain, N m/(m/s) (or 1/s).
        kp_v: f64,
        /// Speed integral gain, N m/m (or 1/s²).
        ki_v: f64,
        /// As for `HeadingSpeed`: wheel acceleration commands within this limit, m/s².
        #[serde(default)]
        accel_limit: Option<f64>,
    },
    /// A law registered by the program that runs the scene (see [`super::custom`]): `name`
    /// picks it, `params` are its numbers.
    Custom {
        /// The name it was registered under.
        name: String,
        /// Its parameters, by name.
        #[serde(default)]
        params: BTreeMap<String, f64>,
    },
}

impl ControllerSpec {
    /// The law this spec describes.
    pub fn law(&self) -> Box<dyn ControlLaw> {
        match self {
            &ControllerSpec::SlidingMode { k1, k2, eps1, eps2 } => Box::new(SlidingModeGains { k1, k2, eps1, eps2 }),
            &ControllerSpec::PI { kp, ki } => Box::new(PiGains { kp, ki }),
            &ControllerSpec::Proportional { kp } => Box::new(ProportionalGains { kp }),
            &ControllerSpec::ConstantPush { force } => Box::new(ConstantPushGains { force }),
            ControllerSpec::LeaderFollower { leader, force, v_min } => {
                Box::new(LeaderFollowerGains { leader: leader.law(), force: *force, v_min: *v_min })
            }
            ControllerSpec::IntentFollower { leader, k, eps, gamma, tau, force, v_min } => {
                Box::new(IntentFollowerGains {
                    leader: leader.law(),
                    follower: IntentGains { k: *k, eps: *eps, gamma: *gamma, tau: *tau, force: *force, v_min: *v_min },
                })
            }
            &ControllerSpec::HeadingSpeed { k_h, k_v, eps_h, eps_v, accel_limit } => {
                Box::new(HeadingSpeedGains { k_h, k_v, eps_h, eps_v, accel_limit })
            }
            &ControllerSpec::HeadingSpeedPI { kp_h, ki_h, kp_v, ki_v, accel_limit } => {
                Box::new(HeadingSpeedPiGains { kp_h, ki_h, kp_v, ki_v, accel_limit })
            }
            ControllerSpec::Custom { name, params } => {
                Box::new(CustomLaw { name: name.clone(), params: params.clone() })
            }
        }
    }

    /// The variant's name as the scene writes it (`PI`, `Custom`).
    pub fn variant(&self) -> &'static str {
        match self {
            ControllerSpec::SlidingMode { .. } => "SlidingMode",
            ControllerSpec::PI { .. } => "PI",
            ControllerSpec::Proportional { .. } => "Proportional",
            ControllerSpec::ConstantPush { .. } => "ConstantPush",
            ControllerSpec::LeaderFollower { .. } => "LeaderFollower",
            ControllerSpec::IntentFollower { .. } => "IntentFollower",
            ControllerSpec::HeadingSpeed { .. } => "HeadingSpeed",
            ControllerSpec::HeadingSpeedPI { .. } => "HeadingSpeedPI",
            ControllerSpec::Custom { .. } => "Custom",
        }
    }

    /// Whether the law reads the robots' `role` (the leader–follower laws: their followers
    /// have no receiver for the command; a registered custom law that says so,
    /// [`super::custom::CustomController::reads_roles`]); every other law gives each robot
    /// the command.
    pub fn reads_roles(&self) -> bool {
        match self {
            ControllerSpec::LeaderFollower { .. } | ControllerSpec::IntentFollower { .. } => true,
            ControllerSpec::Custom { name, .. } => super::custom::reads_roles(name),
            _ => false,
        }
    }

    /// The key `compare` and sweeps name it by: `pi`, `sliding_mode`, or a custom law's name.
    pub fn key(&self) -> String {
        match self {
            ControllerSpec::Custom { name, .. } => name.clone(),
            other => snake(other.variant()),
        }
    }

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
    /// default for the team (see [`CompareSpec`]). Custom laws are found by their registered
    /// name, with no params.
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
        if super::custom::registered(key) {
            return Ok(ControllerSpec::Custom { name: key.to_string(), params: BTreeMap::new() });
        }
        Err(format!("unknown controller '{key}' (known: {})", known_keys().join(", ")))
    }
}

/// The paper's force limit of a robot (Sec. VI-A), N: the point-mass defaults' `f` for a team
/// that gives none.
pub const PAPER_MAX_FORCE_N: f64 = 0.1;

/// `SlidingMode` -> `sliding_mode`, `PI` -> `pi`, `HeadingSpeedPI` -> `heading_speed_pi`.
fn snake(name: &str) -> String {
    let mut out = String::new();
    let chars: Vec<char> = name.chars().collect();
    for (i, &c) in chars.iter().enumerate() {
        if c.is_ascii_uppercase() && i > 0 && chars[i - 1].is_ascii_lowercase() {
            out.push('_');
        }
        out.push(c.to_ascii_lowercase());
    }
    out
}

/// Every built-in key and the custom laws registered so far.
pub fn known_keys() -> Vec<String> {
    let mut keys: Vec<String> = KEYS.iter().map(|k| k.to_string()).collect();
    keys.extend(super::custom::registered_names());
    keys
}

/// The built-in laws' keys, in the order sweeps number them.
pub const KEYS: [&str; 8] = [
    "sliding_mode",
    "pi",
    "proportional",
    "constant_push",
    "leader_follower",
    "heading_speed",
    "heading_speed_pi",
    "intent_follower",
];

/// The gains `cotransport compare` gives each law that the scene does not run, by key:
/// `compare: (pi: (kp: 3.0, ki: 4.0), proportional: (kp: 4.0))`. A law left out gets its
/// default for the scene ([`defaults`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompareSpec {
    /// `SlidingMode`'s gains.
    pub sliding_mode: Option<SlidingModeFields>,
    /// `PI`'s gains.
    pub pi: Option<PiFields>,
    /// `Proportional`'s gain.
    pub proportional: Option<ProportionalFields>,
    /// `ConstantPush`'s force.
    pub constant_push: Option<ConstantPushFields>,
    /// `LeaderFollower`'s leader law, force and threshold.
    pub leader_follower: Option<LeaderFollowerFields>,
    /// `HeadingSpeed`'s gains.
    pub heading_speed: Option<HeadingSpeedFields>,
    /// `HeadingSpeedPI`'s gains.
    pub heading_speed_pi: Option<HeadingSpeedPiFields>,
    /// `IntentFollower`'s leader law and followers' gains.
    pub intent_follower: Option<IntentFollowerFields>,
}

macro_rules! fields {
    ($(#[$doc:meta])* $name:ident => $variant:ident { $($(#[$fdoc:meta])* $field:ident : $ty:ty),* $(,)? }) => {
        $(#[$doc])*
        #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $name { $($(#[$fdoc])* pub $field: $ty),* }
        impl From<$name> for ControllerSpec {
            fn from(f: $name) -> ControllerSpec {
                ControllerSpec::$variant { $($field: f.$field),* }
            }
        }
    };
}

fields!(
    /// `compare.sliding_mode`.
    SlidingModeFields => SlidingMode {
        /// N
        k1: f64,
        /// N
        k2: f64,
        /// m/s
        eps1: f64,
        /// m/s
        eps2: f64
    }
);
fields!(
    /// `compare.pi`.
    PiFields => PI {
        /// N/(m/s)
        kp: f64,
        /// N/m
        ki: f64
    }
);
fields!(
    /// `compare.proportional`.
    ProportionalFields => Proportional {
        /// N/(m/s)
        kp: f64
    }
);
fields!(
    /// `compare.constant_push`.
    ConstantPushFields => ConstantPush {
        /// N
        force: f64
    }
);
fields!(
    /// `compare.leader_follower`.
    LeaderFollowerFields => LeaderFollower {
        /// The leaders' law.
        leader: Box<ControllerSpec>,
        /// N
        force: f64,
        /// m/s
        v_min: f64
    }
);
fields!(
    /// `compare.heading_speed`.
    HeadingSpeedFields => HeadingSpeed {
        /// N m
        k_h: f64,
        /// N m
        k_v: f64,
        /// rad
        eps_h: f64,
        /// m/s
        eps_v: f64,
        /// m/s²
        accel_limit: Option<f64>
    }
);
fields!(
    /// `compare.heading_speed_pi`.
    HeadingSpeedPiFields => HeadingSpeedPI {
        /// N m/rad
        kp_h: f64,
        /// N m/(rad s)
        ki_h: f64,
        /// N m/(m/s)
        kp_v: f64,
        /// N m/m
        ki_v: f64,
        /// m/s²
        accel_limit: Option<f64>
    }
);

fields!(
    /// `compare.intent_follower`.
    IntentFollowerFields => IntentFollower {
        /// The leaders' law.
        leader: Box<ControllerSpec>,
        /// N
        k: f64,
        /// m/s
        eps: f64,
        /// 1/s
        gamma: f64,
        /// s
        tau: f64,
        /// N
        force: f64,
        /// m/s
        v_min: f64
    }
);

impl CompareSpec {
    /// The entry of `key`, as a controller.
    pub fn get(&self, key: &str) -> Option<ControllerSpec> {
        match key {
            "sliding_mode" => self.sliding_mode.clone().map(Into::into),
            "pi" => self.pi.clone().map(Into::into),
            "proportional" => self.proportional.clone().map(Into::into),
            "constant_push" => self.constant_push.clone().map(Into::into),
            "leader_follower" => self.leader_follower.clone().map(Into::into),
            "heading_speed" => self.heading_speed.clone().map(Into::into),
            "heading_speed_pi" => self.heading_speed_pi.clone().map(Into::into),
            "intent_follower" => self.intent_follower.clone().map(Into::into),
            _ => None,
        }
    }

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
}

/// The default gains of a built-in law for an experiment (the README's "Controllers" states
/// them):
/// - `sliding_mode`: the paper's `k1 = k2 = 4 f` (`f` the smallest `max_force`: full force
///   outside `eps / 4`; a team with no force limit, a differential-drive one, takes the
///   paper's 0.1 N: a point-mass law's gains for it only serve to be refused by validation),
///   `eps1 = eps2 = 0.01 m/s`.
/// - `proportional`: `kp = f / 0.01 m/s` (full force at the paper's boundary layer).
/// - `pi`: that `kp` and `ki = N kp^2 / (4 M)`, the team (N robots, M kg with the load)
///   critically damped along the target: `M s'' + N kp s' + N ki s = 0`.
/// - `constant_push`: with drag, the force that holds `v_des` against it, `linear v_des / N`;
///   without, `f / 2`.
/// - `leader_follower`: the `sliding_mode` default leading, followers pushing `f / 2` above
///   `v_des / 5`.
/// - `heading_speed`, `heading_speed_pi`: the scene's own `HeadingSpeed` gains when it runs
///   that law (torques or accelerations alike), else the paper's Pheeno gains (`k_H = 0.03 N m`,
///   `k_V = 0.09 N m`, `eps_bH = 0.01 rad`, `eps_bV = v_des`); PI: `kp_h = k_H / eps_bH`,
///   `kp_v = k_V / eps_bV` (the sliding-mode law's slopes inside its layers), integral gains a
///   quarter of them per second, the same `accel_limit`.
pub fn defaults<'a>(key: &str, at: impl Into<LawContext<'a>>) -> Option<ControllerSpec> {
    let at = at.into();
    let robots = at.team.robots;
    let n = robots.len().max(1) as f64;
    let f = robots.iter().map(RobotSpec::max_force_n).fold(f64::INFINITY, f64::min);
    let f = if f.is_finite() && f > 0.0 { f } else { PAPER_MAX_FORCE_N };
    let mass = at.team.load.mass + robots.iter().map(|r| r.mass).sum::<f64>();
    let eps = 0.01;
    let sliding = ControllerSpec::SlidingMode { k1: 4.0 * f, k2: 4.0 * f, eps1: eps, eps2: eps };
    let kp = f / eps;
    let v_des = at.target_speed.max(1e-3);
    let heading = match at.own {
        ControllerSpec::HeadingSpeed { .. } => at.own.clone(),
        _ => ControllerSpec::HeadingSpeed { k_h: 0.03, k_v: 0.09, eps_h: 0.01, eps_v: v_des, accel_limit: None },
    };
    Some(match key {
        "sliding_mode" => sliding,
        "proportional" => ControllerSpec::Proportional { kp },
        "pi" => ControllerSpec::PI { kp, ki: n * kp * kp / (4.0 * mass) },
        "constant_push" => ControllerSpec::ConstantPush {
            force: at.team.load.drag.map(|d| d.linear * at.target_speed / n).filter(|&x| x > 0.0).unwrap_or(f / 2.0),
        },
        "leader_follower" => {
            ControllerSpec::LeaderFollower { leader: Box::new(sliding.clone()), force: f / 2.0, v_min: v_des / 5.0 }
        }
        "intent_follower" => ControllerSpec::IntentFollower {
            leader: Box::new(sliding.clone()),
            k: 4.0 * f,
            eps,
            gamma: 1.0,
            tau: 0.0,
            force: f,
            v_min: v_des / 5.0,
        },
        "heading_speed" => heading,
        "heading_speed_pi" => {
            let ControllerSpec::HeadingSpeed { k_h, k_v, eps_h, eps_v, accel_limit } = heading else {
                unreachable!("built just above")
            };
            ControllerSpec::HeadingSpeedPI {
                kp_h: k_h / eps_h,
                ki_h: 0.25 * k_h / eps_h,
                kp_v: k_v / eps_v,
                ki_v: 0.25 * k_v / eps_v,
                accel_limit,
            }
        }
        _ => return None,
    })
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

    #[test]
    fn keys_are_the_variants_in_snake_case() {
        assert_eq!(snake("SlidingMode"), "sliding_mode");
        assert_eq!(snake("PI"), "pi");
        assert_eq!(snake("HeadingSpeedPI"), "heading_speed_pi");
        let (load, robots) = crate::sim::robot::spec::fixtures::paper();
        let own = ControllerSpec::SlidingMode { k1: 0.4, k2: 0.4, eps1: 0.01, eps2: 0.01 };
        let at =
            LawContext { team: Team { load: &load, robots: &robots }, target_speed: 0.1, own: &own, compare: None };
        for key in KEYS {
            // Every key has a default, a compare entry and names its own variant.
            assert_eq!(defaults(key, at).unwrap().key(), key);
            let all = CompareSpec {
                sliding_mode: Some(SlidingModeFields { k1: 1.0, k2: 1.0, eps1: 1.0, eps2: 1.0 }),
                pi: Some(PiFields { kp: 1.0, ki: 1.0 }),
                proportional: Some(ProportionalFields { kp: 1.0 }),
                constant_push: Some(ConstantPushFields { force: 1.0 }),
                leader_follower: Some(LeaderFollowerFields {
                    leader: Box::new(ControllerSpec::Proportional { kp: 1.0 }),
                    force: 1.0,
                    v_min: 1.0,
                }),
                heading_speed: Some(HeadingSpeedFields {
                    k_h: 1.0,
                    k_v: 1.0,
                    eps_h: 1.0,
                    eps_v: 1.0,
                    accel_limit: None,
                }),
                heading_speed_pi: Some(HeadingSpeedPiFields {
                    kp_h: 1.0,
                    ki_h: 1.0,
                    kp_v: 1.0,
                    ki_v: 1.0,
                    accel_limit: None,
                }),
                intent_follower: Some(IntentFollowerFields {
                    leader: Box::new(ControllerSpec::Proportional { kp: 1.0 }),
                    k: 1.0,
                    eps: 1.0,
                    gamma: 1.0,
                    tau: 0.0,
                    force: 1.0,
                    v_min: 1.0,
                }),
            };
            assert_eq!(all.get(key).map(|c| c.key()).as_deref(), Some(key));
        }
    }
}
