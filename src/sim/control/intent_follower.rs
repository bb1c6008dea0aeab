//! Followers that infer the leaders' intent (the second open direction of the paper, `docs/paper.md`):
//! robots with `role: Follower` know nothing of the command; each estimates the velocity the
//! leaders are driving the load at from its own measured velocity, and runs the sliding-mode
//! law toward its estimate. Leaders run the `leader` law as in [`super::leader_follower`].
//!
//! **The estimator** (an adaptive reference estimate, in the spirit of Culbertson & Schwager,
//! "Decentralized adaptive control for collaborative manipulation", ICRA 2018, where each
//! robot adapts its own estimates from its own measurements with no communication): follower
//! `i` keeps `w_i` (m/s, world frame), the velocity it believes the team is asked for, and at
//! each step `k`, from its measured velocity `v_k` and acceleration
//! `a_k = (v_k - v_{k-1}) / dt` (0 at the first step),
//!
//! ```text
//! w_{k+1} = w_k + gamma dt (v_k + tau a_k - w_k)
//! u_k     = SM(v_k; |w_{k+1}|, atan2 w_{k+1}; k, eps), norm <= min(force, max_force)   if |w_{k+1}| > v_min
//!         = 0                                                                         otherwise
//! ```
//!
//! `SM` is the paper's law (17)–(20) with gains `k1 = k2 = k` and layers `eps`.
//!
//! **What the followers add.** While the team accelerates steadily at `a`, the estimate
//! (a first-order filter of `v + tau a` with time constant `1 / gamma`) sits at
//! `w = v + (tau - 1/gamma) a`, so inside its layer each follower pushes
//! `(k / eps)(tau - 1/gamma) a` along the acceleration: the team's `n_f` followers act on the
//! load as a mass `n_f (k / eps)(1/gamma - tau)` added to the team's `M`. With `tau = 0`
//! (a plain filter) they resist every change the leaders make, as extra inertia; at
//! `tau = 1/gamma` they are neutral; beyond, they help (the load responds as a lighter one).
//! Once the motion is steady `w = v` and they push nothing.
//!
//! The same holds for turning: the followers add `sum_f (k / eps)(1/gamma - tau) |r_f - c|^2`
//! to the team's moment of inertia `I_c` about its centre of mass `c`.
//!
//! **Runaway.** When `n_f (k / eps)(tau - 1/gamma) >= M` (`M` the team's mass, load and
//! robots), or its turning counterpart reaches `I_c`, the followers' response to an
//! acceleration is at least what caused it: the team's net inertia is not positive and the
//! followers can chase their own motion. Validation rejects such a scene (the guard; the
//! followers themselves cannot know `M`, `I_c` or `n_f`). The guard is conservative: the
//! drag and the leaders' own damping (`c`, N s/m) stabilise a little beyond it (a linear
//! analysis gives `n_f (k/eps)(tau - 1/gamma) >= M + c / gamma` for the translation); a test
//! runs a scene past it (built without validation) and watches the load run away.
//!
//! What velocity alone cannot tell: at steady state every follower force is consistent with
//! the same motion (the leaders take up the rest), so these followers carry no steady share of
//! a drag; a follower that did (a steady push along its motion) is the force amplification of
//! `LeaderFollower`, with its own runaway (one leader of six: `leader_follower.ron` runs at
//! twice `v_des`).

use super::command::{LawState, TransportTarget};
use super::law::{AnyLaw, Bound, ControlLaw, ControlSystems, Defaults, LawParam, LawSpec, LawSystems};
use super::sliding_mode::SlidingVariables;
use super::sliding_mode::{SlidingModeGains, sliding_mode_force};
use crate::sim::robot::{ForceCommand, ForceLimit};
use crate::sim::robot::{RobotKind, RobotSpec, Role, Team};
use crate::sim::schedule::SimClock;
use crate::sim::sensors::VelocitySensor;
use bevy::math::DVec2;
use bevy::prelude::*;

/// The scene syntax, `IntentFollower(leader: SlidingMode(..), k: 0.1, eps: 0.01, gamma: 2.0,
/// tau: 0.5, force: 0.1, v_min: 0.02)` (`L` is the registry's `ControllerSpec`; the
/// followers' numbers are [`IntentGains`]'s).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntentFollowerSpec<L> {
    /// The leaders' law (a point-mass law other than the leader–follower ones).
    pub leader: Box<L>,
    /// Followers' sliding-mode gain, N.
    pub k: f64,
    /// Followers' boundary layer, m/s.
    pub eps: f64,
    /// Adaptation rate of the estimate, 1/s.
    pub gamma: f64,
    /// Anticipation, s (default 0).
    #[serde(default)]
    pub tau: f64,
    /// A follower's largest push, N.
    pub force: f64,
    /// Below this estimated speed a follower does not push, m/s.
    pub v_min: f64,
}

impl<L: AnyLaw + From<SlidingModeGains>> LawSpec for IntentFollowerSpec<L> {
    fn law(&self) -> Box<dyn ControlLaw> {
        let &IntentFollowerSpec { k, eps, gamma, tau, force, v_min, .. } = self;
        Box::new(IntentFollowerGains {
            leader: self.leader.law(),
            follower: IntentGains { k, eps, gamma, tau, force, v_min },
        })
    }
    /// The `SlidingMode` default leading; followers with its gain `4 f` and layer
    /// `0.01 m/s`, `gamma = 1/s`, `tau = 0`, pushing at most `f` above `v_des / 5`.
    fn default_for(at: &Defaults<'_>) -> Self {
        let f = at.force_limit();
        IntentFollowerSpec {
            leader: Box::new(SlidingModeGains::default_for(at).into()),
            k: 4.0 * f,
            eps: 0.01,
            gamma: 1.0,
            tau: 0.0,
            force: f,
            v_min: at.v_des() / 5.0,
        }
    }
    fn reads_roles(&self) -> bool {
        true
    }
}

/// The intent-inferring team: the leaders' law and the followers' estimator and law.
pub struct IntentFollowerGains {
    /// The leaders' law.
    pub leader: Box<dyn ControlLaw>,
    /// The followers' estimator and law.
    pub follower: IntentGains,
}

/// A follower's estimator and law (see the module docs).
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IntentGains {
    /// Sliding-mode gain `k`, N.
    pub k: f64,
    /// Boundary layer `eps`, m/s.
    pub eps: f64,
    /// Adaptation rate `gamma`, 1/s.
    pub gamma: f64,
    /// Anticipation `tau`, s.
    pub tau: f64,
    /// Largest push, N.
    pub force: f64,
    /// Below this estimated speed the follower does not push, m/s.
    pub v_min: f64,
}

/// A follower's estimate: `w_k` (m/s), the last velocity it measured, and the step it was last
/// updated at with the values it started from (an observation that repeats a step does not
/// adapt twice).
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct IntentEstimate {
    /// `w`, world frame, m/s.
    pub w: DVec2,
    /// `v_{k-1}`, m/s (`None` before the first step).
    pub v_prev: Option<DVec2>,
    /// `(k, w_k, v_{k-1})` of the last update.
    pub used: Option<(u64, DVec2, Option<DVec2>)>,
}

/// One step of a follower: `(w_{k+1}, its command)` from `w_k`, its measured velocity `v`, the
/// previous one, its gains, its limit (N) and `dt` (s).
///
/// ```
/// use bevy::math::DVec2;
/// use cotransport::sim::control::intent_follower::{intent_step, IntentGains};
/// let g = IntentGains { k: 0.1, eps: 0.01, gamma: 1.0, tau: 0.0, force: 0.1, v_min: 0.02 };
/// // Moving at 0.1 m/s along x with an estimate still at 0.05: the estimate grows by
/// // gamma dt (0.1 - 0.05) and the follower brakes (it is faster than it believes it is asked).
/// let (w, u) = intent_step(DVec2::new(0.05, 0.0), DVec2::new(0.1, 0.0), Some(DVec2::new(0.1, 0.0)), &g, 0.1, 1e-3);
/// assert!((w.x - 0.05005).abs() < 1e-12 && u.x < 0.0);
/// ```
pub fn intent_step(
    w: DVec2,
    v: DVec2,
    v_prev: Option<DVec2>,
    g: &IntentGains,
    max_force: f64,
    dt: f64,
) -> (DVec2, DVec2) {
    let a = v_prev.map_or(DVec2::ZERO, |p| (v - p) / dt);
    let w_next = w + g.gamma * dt * (v + g.tau * a - w);
    let speed = w_next.length();
    if speed <= g.v_min {
        return (w_next, DVec2::ZERO);
    }
    let target = TransportTarget { speed, direction: w_next.y.atan2(w_next.x) };
    let gains = SlidingModeGains { k1: g.k, k2: g.k, eps1: g.eps, eps2: g.eps };
    (w_next, sliding_mode_force(v, &target, &gains, g.force.min(max_force)).force)
}

/// Each follower: its own velocity sensor, gains, limit and estimate; its own command. No
/// target (it has no receiver), no other robot; its experiment's clock (found through its `InExperiment`) is the only shared input.
pub fn intent_follower_control(
    clocks: Query<&SimClock>,
    mut robots: Query<(
        &crate::sim::experiment::InExperiment,
        &VelocitySensor,
        &IntentGains,
        &ForceLimit,
        &mut IntentEstimate,
        &mut ForceCommand,
        &mut LawState,
    )>,
) {
    for (of, v, gains, limit, mut est, mut command, mut state) in &mut robots {
        let Ok(clock) = clocks.get(of.0) else { continue };
        let (w, v_prev) = match est.used {
            Some((k, w, p)) if k == clock.step => (w, p),
            _ => (est.w, est.v_prev),
        };
        let (w_next, u) = intent_step(w, v.0, v_prev, gains, limit.0, clock.dt);
        *est = IntentEstimate { w: w_next, v_prev: Some(v.0), used: Some((clock.step, w, v_prev)) };
        command.0 = u;
        state.0 = [w_next.length(), w_next.y.atan2(w_next.x)];
    }
}

impl ControlLaw for IntentFollowerGains {
    fn name(&self) -> String {
        "IntentFollower".into()
    }
    fn kind(&self) -> RobotKind {
        RobotKind::PointMass
    }
    fn can_lead(&self) -> bool {
        false
    }
    fn band(&self) -> [f64; 2] {
        self.leader.band()
    }
    fn params(&self) -> Vec<LawParam> {
        use crate::sim::spec::ranges::{FORCE, LAYER_SPEED, SPEED};
        let f = &self.follower;
        let mut params = vec![
            LawParam::new("k", f.k, "N", Bound::Positive(FORCE.0, FORCE.1)),
            LawParam::new("eps", f.eps, "m/s", Bound::Positive(LAYER_SPEED.0, LAYER_SPEED.1)),
            LawParam::new("gamma", f.gamma, "1/s", Bound::Positive(1e-6, 1e6)),
            LawParam::new("tau", f.tau, "s", Bound::NonNegative(0.0, 1e3)),
            LawParam::new("force", f.force, "N", Bound::NonNegative(0.0, FORCE.1)),
            LawParam::new("v_min", f.v_min, "m/s", Bound::NonNegative(0.0, SPEED.1)),
        ];
        params.extend(super::leader_follower::leader_params(self.leader.as_ref()));
        params
    }
    fn check(&self, team: Team<'_>) -> Vec<(String, String)> {
        let mut errors = super::leader_follower::check_leader(self.leader.as_ref(), team);
        // The guard against runaway (module docs): n_f (k / eps)(tau - 1/gamma) < M.
        let f = &self.follower;
        let followers = team.robots.iter().filter(|r| r.role == Role::Follower).count() as f64;
        let mass = team.load.mass + team.robots.iter().map(|r| r.mass).sum::<f64>();
        if f.eps > 0.0 && f.gamma > 0.0 && followers > 0.0 {
            let pull = followers * f.k / f.eps * (f.tau - 1.0 / f.gamma);
            if pull >= mass {
                errors.push((
                    "tau".into(),
                    format!(
                        "{} s lets the followers chase their own motion: n_f (k / eps)(tau - 1/gamma) = {pull:.4} kg >= the team's {mass} kg; take tau < {:.6} s",
                        f.tau,
                        1.0 / f.gamma + mass * f.eps / (followers * f.k)
                    ),
                ));
            }
            // Turning: sum_f (k / eps)(tau - 1/gamma) |r_f - c|^2 < I_c.
            let masses = team.mass();
            let arms: f64 = team
                .robots
                .iter()
                .filter(|r| r.role == Role::Follower)
                .map(|r| (DVec2::from(r.grip()) - masses.cg).length_squared())
                .sum();
            let turn = f.k / f.eps * (f.tau - 1.0 / f.gamma) * arms;
            if pull < mass && turn >= masses.inertia {
                errors.push((
                    "tau".into(),
                    format!(
                        "{} s lets the followers chase their own turning: sum_f (k / eps)(tau - 1/gamma) |r_f - c|^2 = {turn:.4} kg m^2 >= the team's {:.4} kg m^2; take tau < {:.6} s",
                        f.tau,
                        masses.inertia,
                        1.0 / f.gamma + masses.inertia * f.eps / (f.k * arms)
                    ),
                ));
            }
        }
        errors
    }
    fn state_columns(&self) -> &'static [&'static str] {
        // Followers: their estimate's speed (m/s) and direction (rad); leaders: their law's.
        &["w_speed", "w_direction"]
    }
    fn systems(&self) -> LawSystems {
        let mut systems = self.leader.systems();
        systems.push((ControlSystems::Followers, Box::new(IntoSystem::into_system(intent_follower_control))));
        systems
    }
    fn equip(&self, robot: &mut EntityCommands, spec: &RobotSpec) {
        match spec.role {
            Role::Leader => {
                self.leader.equip(robot, spec);
                robot.insert(LawState::default());
            }
            Role::Follower => {
                robot.remove::<TransportTarget>();
                robot.insert((
                    self.follower,
                    IntentEstimate::default(),
                    LawState::default(),
                    SlidingVariables::default(),
                ));
            }
        }
    }
    fn retune(&self, world: &mut World) {
        self.leader.retune(world);
        for mut g in world.query::<&mut IntentGains>().iter_mut(world) {
            *g = self.follower;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_is_a_filter_of_the_velocity_ahead_by_tau() {
        let g = IntentGains { k: 0.1, eps: 0.01, gamma: 2.0, tau: 0.5, force: 0.1, v_min: 0.02 };
        // v went from 0.09 to 0.1 in 1 ms: a = 10 m/s^2, v + tau a = 5.1 m/s.
        let (w, _) = intent_step(DVec2::ZERO, DVec2::new(0.1, 0.0), Some(DVec2::new(0.09, 0.0)), &g, 0.1, 1e-3);
        assert!((w.x - 2.0 * 1e-3 * 5.1).abs() < 1e-12, "{w:?}");
        // Below v_min: no push.
        let (_, u) = intent_step(DVec2::new(0.01, 0.0), DVec2::new(0.01, 0.0), None, &g, 0.1, 1e-3);
        assert_eq!(u, DVec2::ZERO);
    }
}
