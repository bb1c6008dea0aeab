//! Force amplification by a leader–follower team (after Wang & Schwager's kinematic
//! transport, 2016).
//!
//! Robots with `role: Leader` know the broadcast command and run the `leader` law. Robots
//! with `role: Follower` know nothing of the command (they have no [`TransportTarget`]
//! component: the broadcast never reaches them): each pushes `min(force, max_force)` along its
//! own measured velocity when that velocity's norm exceeds `v_min`, else nothing. The leaders
//! start the motion and steer; the followers amplify whatever motion they feel. Followers
//! compute no sliding variables (their `s1`, `s2` stay 0 in `robots.csv`).

use super::command::TransportTarget;
use super::law::{AnyLaw, Bound, ControlLaw, ControlSystems, Defaults, LawParam, LawSpec, LawSystems};
use super::sliding_mode::SlidingModeGains;
use crate::sim::robot::{ForceCommand, ForceLimit};
use crate::sim::robot::{RobotKind, RobotSpec, Role, Team};
use crate::sim::sensors::VelocitySensor;
use bevy::math::DVec2;
use bevy::prelude::*;

/// The scene syntax, `LeaderFollower(leader: SlidingMode(..), force: 0.05, v_min: 0.02)`
/// (`L` is the registry's `ControllerSpec`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeaderFollowerSpec<L> {
    /// The leaders' law (a point-mass law other than `LeaderFollower`).
    pub leader: Box<L>,
    /// A follower's push, N.
    pub force: f64,
    /// Below this measured speed a follower does not push, m/s.
    pub v_min: f64,
}

impl<L: AnyLaw + From<SlidingModeGains>> LawSpec for LeaderFollowerSpec<L> {
    fn law(&self) -> Box<dyn ControlLaw> {
        Box::new(LeaderFollowerGains { leader: self.leader.law(), force: self.force, v_min: self.v_min })
    }
    /// The `SlidingMode` default leading, followers pushing `f / 2` above `v_des / 5`.
    fn default_for(at: &Defaults<'_>) -> Self {
        LeaderFollowerSpec {
            leader: Box::new(SlidingModeGains::default_for(at).into()),
            force: at.force_limit() / 2.0,
            v_min: at.v_des() / 5.0,
        }
    }
    fn reads_roles(&self) -> bool {
        true
    }
}

/// The leader–follower law: the leaders' law and the followers' push.
pub struct LeaderFollowerGains {
    /// The leaders' law.
    pub leader: Box<dyn ControlLaw>,
    /// A follower's push, N.
    pub force: f64,
    /// A follower pushes only when its measured speed exceeds this, m/s.
    pub v_min: f64,
}

/// A follower's push and threshold.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FollowerGains {
    /// Push, N.
    pub force: f64,
    /// Threshold speed, m/s.
    pub v_min: f64,
}

/// A follower's command: `min(force, max_force)` along its measured velocity (world, m/s)
/// when `|v| > v_min`, else zero (N).
///
/// ```
/// use bevy::math::DVec2;
/// use cotransport::sim::control::leader_follower::{follower_force, FollowerGains};
/// let g = FollowerGains { force: 0.05, v_min: 0.02 };
/// assert_eq!(follower_force(DVec2::new(0.0, 0.03), &g, 0.1), DVec2::new(0.0, 0.05));
/// assert_eq!(follower_force(DVec2::new(0.0, 0.01), &g, 0.1), DVec2::ZERO);
/// ```
pub fn follower_force(velocity: DVec2, gains: &FollowerGains, max_force: f64) -> DVec2 {
    let speed = velocity.length();
    if speed > gains.v_min { velocity * (gains.force.min(max_force) / speed) } else { DVec2::ZERO }
}

/// Each follower: its own velocity sensor, push and limit; its own command. No target, no
/// other robot, nothing shared.
pub fn follower_control(mut robots: Query<(&VelocitySensor, &FollowerGains, &ForceLimit, &mut ForceCommand)>) {
    for (velocity, gains, limit, mut command) in &mut robots {
        command.0 = follower_force(velocity.0, gains, limit.0);
    }
}

/// The leaders' law's parameters, their paths under `leader.` (for a law whose leaders run
/// another law: `LeaderFollower`, `IntentFollower`).
pub fn leader_params(leader: &dyn ControlLaw) -> Vec<LawParam> {
    let mut params = leader.params();
    for p in &mut params {
        p.path = format!("leader.{}", p.path);
    }
    params
}

/// The rules of a leaders' law: a built-in point-mass law (its own rules too), and at least
/// one robot with `role: Leader`.
pub fn check_leader(leader: &dyn ControlLaw, team: Team<'_>) -> Vec<(String, String)> {
    let mut errors = Vec::new();
    if !leader.can_lead() {
        errors.push(("leader".into(), format!("must be a built-in point-mass law, got {}", leader.name())));
    } else if leader.kind() != RobotKind::PointMass {
        errors.push(("leader".into(), format!("{} drives DiffDrive robots, not point masses", leader.name())));
    } else {
        errors.extend(leader.check(team).into_iter().map(|(p, m)| (format!("leader.{p}"), m)));
    }
    if !team.robots.iter().any(|r| r.role == Role::Leader) {
        errors.push(("leader".into(), "no robot has role: Leader (the team would never move)".into()));
    }
    errors
}

impl ControlLaw for LeaderFollowerGains {
    fn name(&self) -> String {
        "LeaderFollower".into()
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
        use crate::sim::spec::ranges::{FORCE, SPEED};
        let mut params = vec![
            LawParam::new("force", self.force, "N", Bound::NonNegative(0.0, FORCE.1)),
            LawParam::new("v_min", self.v_min, "m/s", Bound::NonNegative(0.0, SPEED.1)),
        ];
        params.extend(leader_params(self.leader.as_ref()));
        params
    }
    fn check(&self, team: Team<'_>) -> Vec<(String, String)> {
        check_leader(self.leader.as_ref(), team)
    }
    fn state_columns(&self) -> &'static [&'static str] {
        self.leader.state_columns()
    }
    fn systems(&self) -> LawSystems {
        let mut systems = self.leader.systems();
        systems.push((ControlSystems::Followers, Box::new(IntoSystem::into_system(follower_control))));
        systems
    }
    fn equip(&self, robot: &mut EntityCommands, spec: &RobotSpec) {
        match spec.role {
            Role::Leader => self.leader.equip(robot, spec),
            Role::Follower => {
                robot.remove::<TransportTarget>();
                robot.insert((
                    FollowerGains { force: self.force, v_min: self.v_min },
                    super::command::LawState::default(),
                ));
            }
        }
    }
    fn retune(&self, world: &mut World) {
        self.leader.retune(world);
        for mut g in world.query::<&mut FollowerGains>().iter_mut(world) {
            *g = FollowerGains { force: self.force, v_min: self.v_min };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_follower_pushes_along_its_velocity_at_most_its_limit() {
        let g = FollowerGains { force: 0.3, v_min: 0.02 };
        let u = follower_force(DVec2::new(0.03, 0.04), &g, 0.1);
        assert!((u - DVec2::new(0.06, 0.08)).length() < 1e-15, "{u:?}");
        // At exactly v_min it does not push (strictly above).
        assert_eq!(follower_force(DVec2::new(0.02, 0.0), &g, 0.1), DVec2::ZERO);
    }
}
