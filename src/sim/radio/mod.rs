//! The paper's first open direction (`docs/paper.md`, its last section): robots that each measure
//! their own bearing to the goal and agree on it over a radio, by average consensus.
//!
//! - **Bearing sensor** (each robot's own component, [`BearingSensor`]): `m_i = phi + b_i + w_i`,
//!   `phi` the true direction to the goal (the command in force), `b_i ~ N(0, bias_deg)`
//!   drawn once, `w_i ~ N(0, noise_deg)` per sample at `hz`, from the robot's own seeded
//!   stream. `v_des` stays broadcast.
//! - **Radio** (an entity of the environment, [`Radio`]: the medium, not any robot's): every
//!   `1 / rate_hz` s each robot broadcasts its estimate `x_i` (its own [`RadioTx`]); a copy
//!   goes to every robot within `range_m` of the sender (between the robots' true positions)
//!   or to its neighbours in the given `graph`; each copy is lost with probability `loss` (the
//!   medium's own stream) and lands in the receiver's [`Inbox`] `delay_steps` steps later. A
//!   message is one copy on one link: `messages_sent = delivered + lost + still in flight when
//!   the run ends`.
//! - **Consensus** ([`ConsensusGains`]): each robot keeps `x_i`, starting at
//!   `(cos m_i, sin m_i)`; on each radio tick
//!   `x_i <- x_i + eps sum_{j in inbox} (x_j - x_i) + beta ((cos m_i, sin m_i) - x_i)`, and its
//!   controller steers along `phi_i = atan2(x_i)` in place of the broadcast `phi`.
//!   **Stability**: the update is `x <- W x + beta m` with `W = (1 - beta) I - eps L` on the
//!   links that delivered; when `eps d_i + beta < 1` for every robot (`d_i` its number of
//!   links), every row of `W` (with the anchor) is a convex combination, so the estimates stay
//!   in the convex hull of the measurements and, on a connected graph with `beta = 0`, no loss
//!   and no delay, converge to their average (`L` symmetric preserves it; a loss or a delay
//!   breaks the symmetry and the team agrees near it).
//! - The robots keep measuring, but with `beta = 0` the consensus has forgotten its
//!   measurements once started: a new direction (a `SetTarget`, the supervisor, the panel)
//!   reaches the estimates only through `beta > 0`. Validation checks
//!   `eps max_i d_i + beta < 1` on the given graph, or on the range graph of the robots'
//!   starting positions (point masses keep it; the grips of differential-drive robots move
//!   by centimetres).
//! - Without `consensus`, each robot steers along its own `m_i` (the team pushes against
//!   itself).
//!
//! Decentralization: a robot's consensus system reads its own bearing sensor, gains and radio
//! period, and writes its own estimate, transmitter and inbox (it empties it); the medium is the only system that carries data
//! from one robot to another (`tests/consensus.rs` proves both).

use crate::sim::control::{BroadcastCommand, TransportTarget};
use crate::sim::experiment::{InExperiment, TeamMembers};
use crate::sim::physics::wrap_angle;
use crate::sim::robot::{Robot, RobotKinematics};
use crate::sim::robot::{RolesReader, Team};
use crate::sim::schedule::{SimClock, SimStep, SimSystems};
use crate::sim::sensors::noise::SplitMix64;
use crate::sim::spec::Check;
use bevy::math::DVec2;
use bevy::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// `bearing: (...)`: every robot's own measurement of the direction to the goal.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BearingSpec {
    /// Standard deviation of each robot's constant bias `b_i`, deg.
    pub bias_deg: f64,
    /// Standard deviation of the white noise of each sample, deg (default 0).
    #[serde(default)]
    pub noise_deg: f64,
    /// Samples per second (its period a whole number of steps; default: every step).
    #[serde(default)]
    pub hz: Option<f64>,
}

/// `radio: (...)`: the medium.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RadioSpec {
    /// Broadcasts per second of every robot (its period a whole number of steps), Hz.
    pub rate_hz: f64,
    /// A message reaches the robots within this distance of the sender, m (or give `graph`).
    #[serde(default)]
    pub range_m: Option<f64>,
    /// Or: the links, undirected, by robot index (`[(0, 1), (1, 2)]`).
    #[serde(default)]
    pub graph: Option<Vec<(usize, usize)>>,
    /// Probability that a message is lost, in [0, 1) (default 0).
    #[serde(default)]
    pub loss: f64,
    /// Steps between sending and delivery (default 0: the same step).
    #[serde(default)]
    pub delay_steps: u64,
}

/// `consensus: (...)`: the protocol.
#[derive(Component, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConsensusGains {
    /// Step size `eps` (dimensionless, per message).
    pub eps: f64,
    /// Anchor `beta` toward the robot's own measurement, in [0, 1) (default 0).
    #[serde(default)]
    pub beta: f64,
}

/// A robot's bearing sensor: its bias, its latest reading and its own random stream.
#[derive(Component, Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BearingSensor {
    /// The constant bias `b_i`, rad.
    pub bias: f64,
    /// The white noise's standard deviation, rad.
    pub noise: f64,
    /// Steps between samples.
    pub period: u64,
    /// The latest reading `m_i`, rad.
    pub reading: f64,
    rng: SplitMix64,
}

/// A robot's own estimate of the direction: `x_i` and `phi_i = atan2(x_i)`.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct OwnDirection {
    /// `x_i` (a unit vector at the start).
    pub x: DVec2,
    /// `phi_i`, rad.
    pub phi: f64,
}

/// What a robot's radio sends: its current `x_i`.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct RadioTx(pub DVec2);

/// What a robot's radio received since its last update: the senders' `x_j`.
#[derive(Component, Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Inbox(pub Vec<DVec2>);

/// Counts of the medium, over the run.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MessageCounts {
    /// Copies put on a link.
    pub sent: u64,
    /// Copies that reached their receiver.
    pub delivered: u64,
    /// Copies lost.
    pub lost: u64,
}

/// The medium: an entity of the environment.
#[derive(Component, Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Radio {
    /// Its settings.
    pub spec: RadioSpec,
    /// Steps between broadcasts.
    pub period: u64,
    /// Messages in flight: (delivery step, receiver, sender's `x`).
    pub in_flight: VecDeque<(u64, usize, DVec2)>,
    /// Counts so far.
    pub counts: MessageCounts,
    /// Each link of the last broadcast, `(sender, receiver, delivered)` (the window draws them).
    pub last_links: Vec<(usize, usize, bool)>,
    rng: SplitMix64,
}

/// Salt of the bearing sensors' streams (apart from the other sensors').
const BEARING_STREAM: u64 = 0xB0A2_1A6E;
/// Salt of the medium's stream.
const RADIO_STREAM: u64 = 0x2AD1_0000;

impl BearingSensor {
    /// Robot `index`'s sensor in a run seeded `seed`: its bias drawn first from its stream.
    pub fn new(spec: &BearingSpec, seed: u64, index: usize, dt: f64) -> BearingSensor {
        let mut rng = SplitMix64::stream(seed ^ BEARING_STREAM, index as u64);
        let bias = spec.bias_deg.to_radians() * rng.gaussian();
        BearingSensor {
            bias,
            noise: spec.noise_deg.to_radians(),
            period: spec.hz.map(|hz| crate::sim::spec::whole_period_steps(hz, dt)).unwrap_or(1),
            reading: 0.0,
            rng,
        }
    }

    /// A reading of the true direction `phi` (rad): `phi + b_i + w_i`. A noise sample is
    /// drawn even when the noise is 0, so that turning it on changes nothing else.
    pub fn sample(&mut self, phi: f64) -> f64 {
        self.reading = phi + self.bias + self.noise * self.rng.gaussian();
        self.reading
    }
}

impl Radio {
    /// The medium of a run seeded `seed`.
    pub fn new(spec: &RadioSpec, seed: u64, dt: f64) -> Radio {
        Radio {
            period: crate::sim::spec::whole_period_steps(spec.rate_hz, dt),
            spec: spec.clone(),
            in_flight: VecDeque::new(),
            counts: MessageCounts::default(),
            last_links: Vec::new(),
            rng: SplitMix64::stream(seed ^ RADIO_STREAM, 0),
        }
    }

    /// Whether `a` and `b` (robot indices at positions `pa`, `pb`, m) are linked.
    pub fn linked(&self, a: usize, b: usize, pa: DVec2, pb: DVec2) -> bool {
        self.spec.linked(a, b, pa, pb)
    }
}

impl RadioSpec {
    /// Whether robots `a` and `b` (at `pa`, `pb`, m) are linked: an edge of the graph, or
    /// within `range_m` of each other.
    pub fn linked(&self, a: usize, b: usize, pa: DVec2, pb: DVec2) -> bool {
        a != b
            && match (&self.graph, self.range_m) {
                (Some(edges), _) => edges.iter().any(|&(i, j)| (i, j) == (a, b) || (j, i) == (a, b)),
                (None, Some(range)) => (pa - pb).length() <= range,
                (None, None) => false,
            }
    }
}

/// The links of a radio over robots at `positions` (m): each robot's neighbours.
pub fn neighbours(spec: &RadioSpec, positions: &[DVec2]) -> Vec<Vec<usize>> {
    let n = positions.len();
    let mut out = vec![Vec::new(); n];
    for (a, links) in out.iter_mut().enumerate() {
        links.extend((0..n).filter(|&b| spec.linked(a, b, positions[a], positions[b])));
    }
    out
}

/// Samples every robot's bearing sensor (at its rate) from the true direction, the command
/// in force.
pub fn sense_bearing(
    experiments: Query<(&SimClock, &BroadcastCommand), Without<crate::sim::schedule::Sensed>>,
    mut robots: Query<(&InExperiment, &mut BearingSensor)>,
) {
    for (of, mut sensor) in &mut robots {
        let Ok((clock, command)) = experiments.get(of.0) else { continue };
        if clock.step.is_multiple_of(sensor.period) {
            sensor.sample(command.0.direction);
        }
    }
}

/// The medium: on a broadcast tick, copies every robot's transmitter to its neighbours'
/// (each copy lost with probability `loss`, delivered `delay_steps` later); every step it
/// delivers what is due. The only system that moves data between robots.
pub fn radio_medium(
    experiments: Query<(&SimClock, &TeamMembers), Without<crate::sim::schedule::Sensed>>,
    mut radios: Query<(&InExperiment, &mut Radio)>,
    mut robots: Query<(&Robot, &RobotKinematics, &RadioTx, &mut Inbox)>,
) {
    for (of, mut radio) in &mut radios {
        let Ok((clock, team)) = experiments.get(of.0) else { continue };
        one_radio(&mut radio, clock.step, team, &mut robots);
    }
}

/// [`radio_medium`] of one experiment's radio over its team.
fn one_radio(
    radio: &mut Radio,
    step: u64,
    team: &TeamMembers,
    robots: &mut Query<(&Robot, &RobotKinematics, &RadioTx, &mut Inbox)>,
) {
    if step.is_multiple_of(radio.period) {
        let mut senders: Vec<(usize, DVec2, DVec2)> = team
            .0
            .iter()
            .filter_map(|&e| robots.get(e).ok())
            .map(|(r, k, tx, _)| (r.index, k.position, tx.0))
            .collect();
        senders.sort_by_key(|s| s.0);
        radio.last_links.clear();
        for &(i, pi, x) in &senders {
            for &(j, pj, _) in &senders {
                if !radio.linked(i, j, pi, pj) {
                    continue;
                }
                radio.counts.sent += 1;
                let lost = radio.spec.loss > 0.0 && radio.rng.uniform() <= radio.spec.loss;
                radio.last_links.push((i, j, !lost));
                if lost {
                    radio.counts.lost += 1;
                } else {
                    radio.in_flight.push_back((step + radio.spec.delay_steps, j, x));
                }
            }
        }
    }
    while radio.in_flight.front().is_some_and(|m| m.0 <= step) {
        let (_, to, x) = radio.in_flight.pop_front().expect("checked");
        radio.counts.delivered += 1;
        for &e in &team.0 {
            if let Ok((r, _, _, mut inbox)) = robots.get_mut(e)
                && r.index == to
            {
                inbox.0.push(x);
            }
        }
    }
}

/// What a robot's consensus reads: its bearing sensor, gains and radio period.
type ConsensusReads<'a> = (&'a BearingSensor, &'a ConsensusGains, &'a RadioPeriod);

/// What it writes: its inbox (emptied), its estimate and its transmitter.
type ConsensusWrites<'a> = (&'a mut Inbox, &'a mut OwnDirection, &'a mut RadioTx);

/// Each robot's consensus: on its radio tick, `x_i` moves toward what its inbox holds and
/// (with `beta`) toward its own measurement; it steers along `phi_i`. Reads only its own
/// sensor, gains and inbox; writes only its own estimate and transmitter. Its experiment's clock
/// (the step, found through its `InExperiment`) is the only shared input.
pub fn consensus_update(
    clocks: Query<&SimClock, Without<crate::sim::schedule::Sensed>>,
    mut robots: Query<(&InExperiment, ConsensusReads, ConsensusWrites)>,
) {
    for (of, (sensor, gains, period), (mut inbox, mut own, mut tx)) in &mut robots {
        let Ok(clock) = clocks.get(of.0) else { continue };
        let m = DVec2::from_angle(sensor.reading);
        if clock.step.is_multiple_of(period.0) {
            let x = own.x;
            let pull: DVec2 = inbox.0.iter().map(|xj| *xj - x).sum();
            own.x = x + gains.eps * pull + gains.beta * (m - x);
            inbox.0.clear();
        }
        own.phi = own.x.y.atan2(own.x.x);
        tx.0 = own.x;
    }
}

/// A robot's copy of the radio's period (steps), so that its consensus needs nothing shared
/// but the clock.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct RadioPeriod(pub u64);

/// Without consensus: each robot steers along its own measurement.
pub fn own_bearing(mut robots: Query<(&BearingSensor, &mut OwnDirection), Without<ConsensusGains>>) {
    for (sensor, mut own) in &mut robots {
        own.x = DVec2::from_angle(sensor.reading);
        own.phi = wrap_angle(sensor.reading);
    }
}

/// Each robot's controller reads its own estimate of the direction in place of the
/// broadcast one (its receiver keeps the broadcast `v_des`).
pub fn steer_by_own_direction(mut robots: Query<(&OwnDirection, &mut TransportTarget)>) {
    for (own, mut target) in &mut robots {
        if target.direction != own.phi {
            target.direction = own.phi;
        }
    }
}

/// The bearing, the medium and the consensus, in [`SimSystems::Sense`], when the step
/// advances (one condition for the set).
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RadioSystems;

/// Schedules the bearing, the medium and the consensus in [`SimSystems::Sense`]
/// (`enabled: false` for an experiment whose robots have no bearings).
pub struct RadioPlugin {
    /// Whether to schedule them.
    pub enabled: bool,
}

impl Default for RadioPlugin {
    fn default() -> Self {
        RadioPlugin { enabled: true }
    }
}

impl Plugin for RadioPlugin {
    fn build(&self, app: &mut App) {
        if !self.enabled {
            return;
        }
        // Not in the final observation of a run (which repeats the last state): the radio's
        // ticks and the sensors' samples belong to the steps that advance.
        app.add_systems(
            SimStep,
            (
                sense_bearing,
                radio_medium.run_if(any_with_component::<Radio>),
                (consensus_update, own_bearing),
                steer_by_own_direction,
            )
                .chain()
                .in_set(RadioSystems),
        )
        .configure_sets(
            SimStep,
            RadioSystems
                .in_set(SimSystems::Sense)
                .after(crate::sim::sensors::SensorSystems)
                .run_if(crate::sim::schedule::advancing),
        );
    }
}

/// What a robot's bearing and radio parts are made from: an experiment's bearing sensors,
/// radio and consensus (each optional), its seed, its step (s) and the target direction
/// `phi` (rad).
#[derive(Debug, Clone, Copy)]
pub struct RadioSetup<'a> {
    /// The robots' bearing sensors (none: every robot is told `phi`).
    pub bearing: Option<&'a BearingSpec>,
    /// The radio.
    pub radio: Option<&'a RadioSpec>,
    /// The consensus over it.
    pub consensus: Option<ConsensusGains>,
    /// The run's seed.
    pub seed: u64,
    /// Step, s.
    pub dt: f64,
    /// The target direction, rad.
    pub phi: f64,
}

/// Gives robot `index` its bearing sensor, estimate and (with consensus) radio parts.
pub fn equip(robot: &mut EntityCommands, setup: &RadioSetup<'_>, index: usize) {
    let Some(bearing) = setup.bearing else { return };
    // Started from a first reading of the scene's direction: x_i = (cos m_i, sin m_i).
    let mut sensor = BearingSensor::new(bearing, setup.seed, index, setup.dt);
    let m = sensor.sample(setup.phi);
    let own = OwnDirection { x: DVec2::from_angle(m), phi: wrap_angle(m) };
    robot.insert((sensor, own));
    if let (Some(gains), Some(radio)) = (setup.consensus, setup.radio) {
        let period = RadioPeriod(crate::sim::spec::whole_period_steps(radio.rate_hz, setup.dt));
        robot.insert((gains, period, RadioTx(own.x), Inbox::default()));
    }
}

/// The disagreement of the team's directions (rad): the spread `max_i d_i - min_i d_i` of
/// `d_i = wrap(phi_i - phi)` about the true `phi` (equal to `max_ij |phi_i - phi_j|` while
/// the directions lie within half a turn of `phi`).
pub fn disagreement(directions: impl IntoIterator<Item = f64>, phi: f64) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for d in directions {
        let d = wrap_angle(d - phi);
        lo = lo.min(d);
        hi = hi.max(d);
    }
    if hi >= lo { hi - lo } else { 0.0 }
}

/// The bearing sensors, the radio and the consensus.
pub fn validate(c: &mut Check, team: Team<'_>, law: RolesReader<'_>, setup: &RadioSetup<'_>) {
    use crate::sim::spec::ranges::*;
    let n = team.robots.len();
    let dt = setup.dt;
    if let Some(b) = setup.bearing {
        c.non_negative_within("bearing.bias_deg", b.bias_deg, COMPASS_DEG);
        c.non_negative_within("bearing.noise_deg", b.noise_deg, COMPASS_DEG);
        if let Some(hz) = b.hz {
            c.whole_steps("bearing.hz", hz, dt);
        }
        if law.reads_roles {
            c.fail(
                "bearing",
                format!(
                    "a {} team's followers have no command to steer by: give bearings to teams whose every robot runs the law",
                    law.variant
                ),
            );
        }
    }
    match (setup.radio, setup.consensus, setup.bearing) {
        (Some(_), None, _) => c.fail("radio", "nothing to send without consensus"),
        (None, Some(_), _) => c.fail("consensus", "needs a radio"),
        (_, Some(_), None) => c.fail("consensus", "needs bearing (each robot's own measurement to agree on)"),
        _ => {}
    }
    if let Some(r) = setup.radio {
        c.whole_steps("radio.rate_hz", r.rate_hz, dt);
        c.within("radio.loss", r.loss, (0.0, 0.99, ""));
        if r.delay_steps > 1_000_000 {
            c.fail("radio.delay_steps", format!("at most 1000000, got {}", r.delay_steps));
        }
        match (&r.graph, r.range_m) {
            (Some(_), Some(_)) => c.fail("radio", "give range_m or graph, not both"),
            (None, None) => c.fail("radio", "give range_m (m) or graph (links by robot index)"),
            (None, Some(range)) => c.positive_within("radio.range_m", range, POSITION),
            (Some(edges), None) => {
                for (k, &(a, b)) in edges.iter().enumerate() {
                    if a >= n || b >= n {
                        c.fail(
                            format!("radio.graph[{k}]"),
                            format!("({a}, {b}): a robot index is out of range ({n} robots)"),
                        );
                    } else if a == b {
                        c.fail(format!("radio.graph[{k}]"), format!("({a}, {b}) links a robot to itself"));
                    }
                }
            }
        }
    }
    if let (Some(g), Some(r)) = (setup.consensus, setup.radio) {
        c.positive_within("consensus.eps", g.eps, (1e-9, 1.0, ""));
        c.within("consensus.beta", g.beta, (0.0, 0.999, ""));
        // Stability (see crate::sim::radio): eps d_i + beta < 1 for every robot's degree d_i, on the
        // graph of the starting positions.
        // Where the medium measures the robots: a point mass at its grip, a differential-drive
        // robot at its centre, `arm_length` behind its grip along its heading.
        let positions: Vec<bevy::math::DVec2> = team.discs().into_iter().map(|d| d.0).collect();
        let valid_graph = r.graph.iter().flatten().all(|&(a, b)| a < n && b < n);
        if valid_graph && g.eps.is_finite() && g.beta.is_finite() {
            let degree = crate::sim::radio::neighbours(r, &positions).iter().map(Vec::len).max().unwrap_or(0);
            if g.eps * degree as f64 + g.beta >= 1.0 {
                c.fail(
                    "consensus.eps",
                    format!(
                        "eps max_degree + beta must be < 1 for the update to stay a convex combination (stable): {} x {degree} + {} = {}; take eps < {}",
                        g.eps,
                        g.beta,
                        g.eps * degree as f64 + g.beta,
                        (1.0 - g.beta) / degree.max(1) as f64
                    ),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bias_is_drawn_once_and_the_noise_per_sample() {
        let spec = BearingSpec { bias_deg: 10.0, noise_deg: 0.0, hz: None };
        let mut a = BearingSensor::new(&spec, 7, 3, 1e-3);
        let first = a.sample(0.5);
        assert_eq!(a.sample(0.5), first, "no noise: the same reading");
        assert_eq!(first - 0.5, a.bias);
        // Another robot, another bias; the same robot and seed, the same.
        assert_ne!(BearingSensor::new(&spec, 7, 4, 1e-3).bias, a.bias);
        assert_eq!(BearingSensor::new(&spec, 7, 3, 1e-3).bias, a.bias);
        let noisy = BearingSpec { noise_deg: 2.0, ..spec };
        let mut b = BearingSensor::new(&noisy, 7, 3, 1e-3);
        assert_eq!(b.bias, a.bias, "the noise does not change the bias drawn");
        assert_ne!(b.sample(0.5), b.sample(0.5));
    }

    #[test]
    fn disagreement_is_the_spread_about_phi_across_the_wrap() {
        let d = disagreement([3.1, -3.1, 3.0], std::f64::consts::PI);
        assert!((d - (2.0 * std::f64::consts::PI - 6.1)).abs() < 1e-12, "{d}");
        assert_eq!(disagreement([0.2, 0.2], 0.0), 0.0);
    }
}
