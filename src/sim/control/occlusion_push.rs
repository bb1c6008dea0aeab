//! Occlusion-based pushing (Chen, Gauci, Li and Groß, "Occlusion-based cooperative transport
//! with a swarm of miniature mobile robots", IEEE T-RO 31(2), 2015): free differential-drive
//! robots with no grasp and no communication push a load to a goal none of them is told the place
//! of. Each robot sees only whether, where and how far the load is, and whether the load hides
//! the goal from where it stands ([`crate::sim::sensors::vision`]). From an occluded point of a
//! convex object's boundary a push points roughly toward the goal, so the pushes of the robots
//! that stand where the goal is hidden add up to a net force toward it.
//!
//! **The law, per robot** (its modes, `robots.csv`'s `mode` column):
//! - `0` **search**: a random walk at `speed`: a heading drawn uniformly, held for an
//!   exponentially distributed time of mean `walk_s`, until it sees the load;
//! - `1` **approach**: toward the load's bearing at `speed` until its range is at most `touch_m`
//!   (a pusher whose range grows past `touch_m` approaches again);
//! - `2` **push**: the goal is hidden: it drives into the load at `speed`, straight on while the
//!   load is within 45 degrees of its heading, else turning toward it;
//! - `3` **around**: the goal is in sight: it moves along the load's boundary (the load kept on
//!   one side, drawn at random, at `touch_m`) for at most `around_s`, pushing as soon as the goal
//!   is hidden;
//! - `4` **leave**: it has gone round for `around_s` without finding an occluded point, or it has
//!   been blocked (approaching or going around, within 0.5 rad of its aim and driving at under a
//!   quarter of `speed`)
//!   for `stall_s`: it drives away from the load for `leave_s` (backing away when the way out
//!   lies behind it: it faced the load, and turning round it would stand in the load's way), then walks one leg blind to the
//!   load (a random heading for an exponential time of mean `walk_s`), then searches again.
//!
//! Losing sight of the load (search's condition) sends any mode but leave back to search. A
//! robot turns on the spot when far off its aim: it aims at `speed cos(e)` (0 beyond 90 degrees),
//! `e` its heading error. The commanded heading and speed are tracked by the paper's heading-speed law (55) with this law's
//! gains (`turn_gain` = `k_H`, `speed_gain` = `k_V`, boundary layers `eps_h`, `eps_v`).
//!
//! **Where it departs from Chen et al.** Their e-pucks look with a forward camera and turn on the
//! spot to check the goal; here the goal's occlusion is read all round and the load within the
//! camera's field of view (360 degrees by default, as the e-puck's ring of proximity sensors
//! sees). Their walk's timings are not given here: `walk_s`, `leave_s` and `stall_s` are this
//! project's. Their robots move around the object by following its boundary with proximity
//! sensors; here `around` keeps the load's bearing at +-90 degrees, corrected toward it in
//! proportion to the range error, and it is off by default (`around_s: 0`): a robot that sees the
//! goal leaves at once, as theirs turn away (going round, these pressed the load from the goal's
//! side).

use super::command::TransportTarget;
use super::heading_speed::{HeadingSpeedGains, heading_speed_torques};
use super::law::{Bound, ControlLaw, Defaults, LawParam, LawSpec, LawStream, LawSystems};
use super::sliding_mode::SlidingVariables;
use crate::sim::experiment::InExperiment;
use crate::sim::physics::wrap_angle;
use crate::sim::robot::{RobotKind, RobotSpec, WheelTorques, diff_drive::DiffDrive};
use crate::sim::schedule::SimClock;
use crate::sim::sensors::StateEstimate;
use crate::sim::sensors::vision::{GoalSeen, LoadSeen};
use bevy::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};

/// The law's parameters, the same for every robot. Scene syntax
/// `OcclusionPush(speed: 0.1, turn_gain: 0.004, speed_gain: 0.006, eps_h: 0.3, eps_v: 0.03,
/// walk_s: 3.0, touch_m: 0.08, around_s: 0.0, leave_s: 4.0, stall_s: 2.0)` (every field but `speed` and
/// `turn_gain` has that default).
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OcclusionPushGains {
    /// The forward speed its speed loop aims at in every mode, m/s.
    pub speed: f64,
    /// Heading gain `k_H` of the heading-speed loop, N m.
    pub turn_gain: f64,
    /// Speed gain `k_V` of the heading-speed loop, N m.
    #[serde(default = "default_speed_gain")]
    pub speed_gain: f64,
    /// Heading boundary layer, rad.
    #[serde(default = "default_eps_h")]
    pub eps_h: f64,
    /// Speed boundary layer, m/s.
    #[serde(default = "default_eps_v")]
    pub eps_v: f64,
    /// The random walk's mean time between turns, s.
    #[serde(default = "default_walk_s")]
    pub walk_s: f64,
    /// The range from its centre at which a robot is at the load, m.
    #[serde(default = "default_touch_m")]
    pub touch_m: f64,
    /// The longest it goes around the load with the goal in sight, s.
    #[serde(default = "default_around_s")]
    pub around_s: f64,
    /// How long it drives away from the load before its blind leg of the walk, s.
    #[serde(default = "default_leave_s")]
    pub leave_s: f64,
    /// How long it may be blocked approaching or going around (other robots in its way) before
    /// it leaves, s.
    #[serde(default = "default_stall_s")]
    pub stall_s: f64,
}

fn default_speed_gain() -> f64 {
    0.006
}
fn default_eps_h() -> f64 {
    0.3
}
fn default_eps_v() -> f64 {
    0.03
}
fn default_walk_s() -> f64 {
    3.0
}
fn default_touch_m() -> f64 {
    0.08
}
fn default_around_s() -> f64 {
    0.0
}
fn default_leave_s() -> f64 {
    4.0
}
fn default_stall_s() -> f64 {
    2.0
}

/// Pushing, a robot drives straight on while the load's bearing is within this of its heading,
/// rad (45 degrees); beyond, it turns toward the load.
pub const PUSH_CONE_RAD: f64 = std::f64::consts::FRAC_PI_4;

/// What a robot is doing (see the module docs; the number is `robots.csv`'s `mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Mode {
    /// Random walk.
    #[default]
    Search = 0,
    /// Toward the load.
    Approach = 1,
    /// Into the load (the goal hidden).
    Push = 2,
    /// Along the load (the goal in sight).
    Around = 3,
    /// Away from the load.
    Leave = 4,
}

/// A robot's own state of the law.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct OcclusionState {
    /// Its mode.
    pub mode: Mode,
    /// Time left in the mode's stretch (the walk's leg, around, leave), s.
    pub timer: f64,
    /// The heading it holds (the walk's, leave's), rad.
    pub heading: f64,
    /// The side it keeps the load on going around: +1 left, -1 right.
    pub side: f64,
    /// How long it has been blocked (approach, around: driving forward but slower than a quarter
    /// of `speed`), s.
    pub stalled: f64,
    /// Whether leave is in its second stretch (the walk's leg that ignores the load).
    pub leg: bool,
}

/// How long a robot has pushed so far, s (the summary's `push_time_s`).
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct PushTime(pub f64);

/// The law (see the module docs) for one robot over a step `dt` (s): from its heading (rad) and
/// speed (m/s) estimates, what it sees of the load and whether it sees the goal, its parameters and a source of
/// uniform numbers in `(0, 1]` (its own stream), the heading (rad) and speed (m/s) it aims at now;
/// its state moves on.
///
/// ```
/// use cotransport::sim::control::occlusion_push::{Mode, OcclusionPushGains, OcclusionState, occlusion_push};
/// use cotransport::sim::sensors::{StateEstimate, vision::LoadSeen};
/// let g = OcclusionPushGains { speed: 0.1, turn_gain: 0.004, speed_gain: 0.006, eps_h: 0.3, eps_v: 0.03,
///     walk_s: 3.0, touch_m: 0.06, around_s: 15.0, leave_s: 2.0, stall_s: 2.0 };
/// let mut s = OcclusionState { mode: Mode::Approach, ..Default::default() };
/// // At the load (5 cm), 0.9 rad to its left, the goal hidden: it pushes, turning toward the load.
/// let load = LoadSeen { seen: true, bearing: 0.9, range: 0.05 };
/// let me = StateEstimate { heading: 1.0, speed: 0.1 };
/// let aim = occlusion_push(me, load, false, &g, &mut s, &mut || 0.5, 1e-3);
/// assert_eq!(s.mode, Mode::Push);
/// assert!((aim.direction - 1.9).abs() < 1e-15);
/// ```
pub fn occlusion_push(
    estimate: StateEstimate,
    load: LoadSeen,
    goal_seen: bool,
    g: &OcclusionPushGains,
    s: &mut OcclusionState,
    uniform: &mut dyn FnMut() -> f64,
    dt: f64,
) -> TransportTarget {
    let heading = estimate.heading;
    let toward = heading + load.bearing;
    let at_load = load.seen && load.range <= g.touch_m;
    // Mode changes first, on what it sees now.
    let blocked = s.stalled > g.stall_s && matches!(s.mode, Mode::Approach | Mode::Around);
    let next = match s.mode {
        Mode::Leave if s.timer > 0.0 || !s.leg => Mode::Leave,
        Mode::Leave => Mode::Search,
        _ if blocked => Mode::Leave,
        _ if !load.seen => Mode::Search,
        Mode::Search => Mode::Approach,
        Mode::Approach | Mode::Push | Mode::Around if at_load && !goal_seen => Mode::Push,
        Mode::Approach | Mode::Push if at_load => Mode::Around,
        Mode::Push => Mode::Approach,
        Mode::Around if s.timer <= 0.0 => Mode::Leave,
        Mode::Around => Mode::Around,
        Mode::Approach => Mode::Approach,
    };
    if next != s.mode {
        match next {
            Mode::Search => s.timer = 0.0,
            Mode::Around => {
                s.timer = g.around_s;
                s.side = if uniform() <= 0.5 { 1.0 } else { -1.0 };
            }
            Mode::Leave => {
                s.timer = g.leave_s;
                s.heading = if load.seen { toward + PI } else { heading + PI };
                s.leg = false;
            }
            _ => {}
        }
        s.mode = next;
        s.stalled = 0.0;
    }
    s.timer -= dt;
    if s.mode == Mode::Leave && !s.leg && s.timer <= 0.0 {
        // Away long enough: a leg of the walk, blind to the load, before it searches again.
        s.leg = true;
        s.heading = (2.0 * uniform() - 1.0) * PI;
        s.timer = -g.walk_s * uniform().ln();
    }
    let direction = match s.mode {
        Mode::Search => {
            if s.timer <= 0.0 {
                s.heading = (2.0 * uniform() - 1.0) * PI;
                s.timer = -g.walk_s * uniform().ln();
            }
            s.heading
        }
        Mode::Approach => toward,
        // Pushing, it drives straight on while the load is within 45 degrees of its heading
        // (pressed against a face, with others beside it, it could not turn to the nearest point).
        Mode::Push if load.bearing.abs() < PUSH_CONE_RAD => heading,
        Mode::Push => toward,
        Mode::Around => {
            // The load kept at +-90 degrees, turned toward it by the range error (at most 60
            // degrees in all).
            let closer = ((load.range - g.touch_m) / g.touch_m).clamp(-1.0, 1.0) * (PI / 3.0);
            toward - s.side * (FRAC_PI_2 - closer)
        }
        Mode::Leave => s.heading,
    };
    // It turns on the spot when far off its aim (a robot pushed into a corner by its own forward
    // drive could not turn out of it), and drives slower as it turns.
    let error = wrap_angle(direction - heading);
    if s.mode == Mode::Leave && !s.leg && error.abs() > FRAC_PI_2 {
        // Backing away: the way out lies behind it (it faced the load), so it reverses, facing
        // the load, rather than turning round in the load's way.
        let facing = wrap_angle(error - PI);
        s.stalled = 0.0;
        return TransportTarget { speed: -g.speed * facing.cos().max(0.0), direction: heading + facing };
    }
    let pressing = matches!(s.mode, Mode::Approach | Mode::Around) && error.abs() < 0.5;
    s.stalled = if pressing && estimate.speed < 0.25 * g.speed { s.stalled + dt } else { 0.0 };
    TransportTarget { speed: g.speed * error.cos().max(0.0), direction: heading + error }
}

/// A robot's own data the law reads and writes.
type OcclusionData<'a> = (
    (&'a StateEstimate, &'a LoadSeen, &'a GoalSeen, &'a OcclusionPushGains, &'a DiffDrive),
    (&'a mut OcclusionState, &'a mut LawStream, &'a mut PushTime),
    (&'a mut WheelTorques, &'a mut SlidingVariables, &'a mut super::command::LawState),
);

/// Each robot's law: its own estimate, camera readings, parameters, wheels and state; its own
/// torques. Its experiment's clock is the only shared input (the step).
pub fn occlusion_push_control(clocks: Query<&SimClock>, mut robots: Query<(&InExperiment, OcclusionData)>) {
    for (
        of,
        ((estimate, load, goal, gains, drive), (mut state, mut stream, mut pushed), (mut torques, mut s, mut law)),
    ) in &mut robots
    {
        let Ok(clock) = clocks.get(of.0) else { continue };
        let aim = occlusion_push(*estimate, *load, goal.0, gains, &mut state, &mut || stream.0.uniform(), clock.dt);
        let inner = HeadingSpeedGains {
            k_h: gains.turn_gain,
            k_v: gains.speed_gain,
            eps_h: gains.eps_h,
            eps_v: gains.eps_v,
            accel_limit: None,
        };
        let out = heading_speed_torques(*estimate, &aim, &inner, drive.max_torque);
        *torques = WheelTorques { right: out.torques[0], left: out.torques[1] };
        *s = out.s;
        if state.mode == Mode::Push {
            pushed.0 += clock.dt;
        }
        law.0 = [state.mode as u8 as f64, pushed.0];
    }
}

impl ControlLaw for OcclusionPushGains {
    fn name(&self) -> String {
        "OcclusionPush".into()
    }
    fn kind(&self) -> RobotKind {
        RobotKind::DiffDrive
    }
    fn band(&self) -> [f64; 2] {
        [self.eps_h, self.eps_v]
    }
    fn params(&self) -> Vec<LawParam> {
        use crate::sim::spec::ranges::{DRIVE_GAIN, LAYER_ANGLE, LAYER_SPEED, SPEED, TIME};
        let gain = Bound::Positive(DRIVE_GAIN.0, DRIVE_GAIN.1);
        let time = Bound::Positive(TIME.0, TIME.1);
        vec![
            // Swept as `robot_speed` (`speed` is the target's).
            LawParam {
                name: "robot_speed".into(),
                path: "speed".into(),
                value: self.speed,
                unit: "m/s",
                bound: Bound::Positive(1e-6, SPEED.1),
            },
            LawParam::new("turn_gain", self.turn_gain, "N m", gain),
            LawParam::new("speed_gain", self.speed_gain, "N m", gain),
            LawParam::new("eps_h", self.eps_h, "rad", Bound::Positive(LAYER_ANGLE.0, LAYER_ANGLE.1)),
            LawParam::new("eps_v", self.eps_v, "m/s", Bound::Positive(LAYER_SPEED.0, LAYER_SPEED.1)),
            LawParam::new("walk_s", self.walk_s, "s", time),
            LawParam::new("touch_m", self.touch_m, "m", Bound::Positive(1e-4, 100.0)),
            LawParam::new("around_s", self.around_s, "s", Bound::NonNegative(0.0, TIME.1)),
            LawParam::new("leave_s", self.leave_s, "s", time),
            LawParam::new("stall_s", self.stall_s, "s", time),
        ]
    }
    fn check(&self, team: crate::sim::robot::Team<'_>) -> Vec<(String, String)> {
        // A robot's centre comes no nearer the load than its body's radius: a touch_m within it
        // would never be reached (and it would never push).
        let widest = team.robots.iter().map(|r| r.drive.unwrap_or_default().body_radius).fold(0.0, f64::max);
        if self.touch_m <= widest {
            return vec![(
                "touch_m".into(),
                format!(
                    "must exceed the robots' body radius ({widest} m): a robot's centre comes no nearer the load, got {}",
                    self.touch_m
                ),
            )];
        }
        Vec::new()
    }
    fn state_columns(&self) -> &'static [&'static str] {
        &["mode", "push_time_s"]
    }
    fn systems(&self) -> LawSystems {
        super::law::one_system(occlusion_push_control)
    }
    fn equip(&self, robot: &mut EntityCommands, _spec: &RobotSpec) {
        robot.insert((*self, OcclusionState::default(), PushTime::default(), super::command::LawState::default()));
    }
    fn retune(&self, world: &mut World) {
        super::law::retune_all(world, *self);
    }
    fn can_lead(&self) -> bool {
        false
    }
    fn draws_random(&self) -> bool {
        true
    }
    fn reads_vision(&self) -> bool {
        true
    }
}

impl LawSpec for OcclusionPushGains {
    fn law(&self) -> Box<dyn ControlLaw> {
        Box::new(*self)
    }
    /// The scene's own parameters when it runs this law, else an e-puck's: `speed` the target
    /// speed, `turn_gain = 0.004 N m` and the defaults above.
    fn default_for(at: &Defaults<'_>) -> Self {
        at.own::<OcclusionPushGains>().copied().unwrap_or(OcclusionPushGains {
            speed: at.v_des(),
            turn_gain: 0.004,
            speed_gain: default_speed_gain(),
            eps_h: default_eps_h(),
            eps_v: default_eps_v(),
            walk_s: default_walk_s(),
            touch_m: default_touch_m(),
            around_s: default_around_s(),
            leave_s: default_leave_s(),
            stall_s: default_stall_s(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: OcclusionPushGains = OcclusionPushGains {
        speed: 0.1,
        turn_gain: 0.004,
        speed_gain: 0.006,
        eps_h: 0.3,
        eps_v: 0.03,
        walk_s: 3.0,
        touch_m: 0.06,
        around_s: 15.0,
        leave_s: 2.0,
        stall_s: 2.0,
    };
    const MOVING: StateEstimate = StateEstimate { heading: 0.0, speed: 0.1 };

    #[test]
    fn a_robot_that_sees_the_goal_at_the_load_goes_around_it_and_never_pushes() {
        let mut s = OcclusionState { mode: Mode::Approach, ..Default::default() };
        let load = LoadSeen { seen: true, bearing: 0.0, range: 0.05 };
        for _ in 0..14_000 {
            let aim = occlusion_push(MOVING, load, true, &G, &mut s, &mut || 0.25, 1e-3);
            assert_eq!(s.mode, Mode::Around);
            // The load ahead, kept on its left: it turns right, more than 90 degrees (it is
            // closer than touch_m: turned away a little more).
            assert!(aim.direction < -FRAC_PI_2 && aim.direction > -FRAC_PI_2 - PI / 3.0, "{}", aim.direction);
        }
        // After around_s it leaves, away from the load: backing away (the way out is behind it),
        // for leave_s = 2 s, then one leg of the walk blind to the load, then it searches.
        for _ in 0..1_100 {
            occlusion_push(MOVING, load, true, &G, &mut s, &mut || 0.25, 1e-3);
        }
        assert_eq!(s.mode, Mode::Leave);
        assert_eq!(s.heading, PI);
        for _ in 0..1_890 {
            let aim = occlusion_push(MOVING, load, true, &G, &mut s, &mut || 0.25, 1e-3);
            assert!(aim.speed < 0.0 && !s.leg, "{aim:?}");
        }
        for _ in 0..20 {
            occlusion_push(MOVING, load, true, &G, &mut s, &mut || 0.25, 1e-3);
        }
        // The leg: heading (2 * 0.25 - 1) pi, for -3 ln 0.25 = 4.16 s, blind to the load ahead.
        assert!(s.leg && s.mode == Mode::Leave && s.heading == -0.5 * PI);
        for _ in 0..4_100 {
            occlusion_push(MOVING, load, true, &G, &mut s, &mut || 0.25, 1e-3);
        }
        assert_eq!(s.mode, Mode::Leave);
        // Then it searches, sees the load, comes to it and finds the goal in sight: around again.
        for _ in 0..100 {
            occlusion_push(MOVING, load, true, &G, &mut s, &mut || 0.25, 1e-3);
        }
        assert_eq!(s.mode, Mode::Around);
    }

    #[test]
    fn the_walk_turns_at_exponential_times_and_losing_the_load_ends_a_push() {
        let mut s = OcclusionState { mode: Mode::Push, ..Default::default() };
        let mut draws = [0.75, 0.5].into_iter().cycle();
        let aim = occlusion_push(MOVING, LoadSeen::default(), false, &G, &mut s, &mut || draws.next().unwrap(), 1e-3);
        assert_eq!(s.mode, Mode::Search);
        // Heading (2 * 0.75 - 1) pi, held for -3 ln 0.5 = 2.08 s.
        assert_eq!(aim.direction, 0.5 * PI);
        assert!((s.timer - 3.0 * 2f64.ln()).abs() < 1e-12);
    }
}
