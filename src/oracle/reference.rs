//! The exact reference: the load and its rigidly attached point-mass robots integrated as
//! one rigid body in `f64` with classical Runge–Kutta, independently of Bevy and rapier.
//!
//! The paper's "exact alternative" (Sec. V, eq. 26): robots and load form one rigid body of
//! mass `M = m_o + sum m_i`; about its centre of mass `c = sum m_i r_i / M` (load frame) its
//! inertia is `I_c = I_o + m_o |c|^2 + sum m_i |r_i - c|^2`, and
//!
//! ```text
//! M  pdd_c = sum u_i
//! I_c wd   = sum (R(theta) (r_i - c)) x u_i
//! ```
//!
//! The scene's events (failures, stuck actuators, new commands, pushes, added masses), the
//! load's viscous drag and its Coulomb friction on the floor (`ground_friction`: the force or
//! torque that stops it within the period, and takes it back to where it stuck, when within `mu m_o g` (times the footprint's mean
//! distance from the CG, in closed form here), else the limit against the motion) are applied as the simulation documents them (`crate::sim::events`), each
//! implemented again here. Each robot's command is computed from its velocity
//! `pd_c + w x R (r_i - c)` once per control period `dt` and held over it (the robots' controllers are sampled at the
//! simulation's step); the rigid body's continuous motion over the period is integrated
//! with RK4 in `substeps` sub-steps.
//!
//! **Compliant grasps** are point masses of their own: robot `i` at `x_i` on a spring-damper of
//! rest length zero to its point `a_i` on the body, `m_i xdd_i = u_i + k (p_a - x_i) + c (v_a -
//! xd_i)` and the body the opposite force at `a_i`, integrated with the body in the same RK4
//! (the forces continuous over the period, the commands held); `Release` frees such a robot and
//! `Grasp` takes hold again where it is (at rest), a `breaks_at_n` frees it after the first period
//! whose grip force exceeds it. Every robot's grip force is its own Newton's law over the period,
//! `u_i - m_i (v_i(t + dt) - v_i(t)) / dt`.
//!
//! **Independent on purpose.** Nothing here calls the code it checks: every point-mass law
//! (the sliding-mode law (17)–(20) with the boundary layer, PI with conditional integration,
//! P, the open-loop push, the leader–follower team) with the force limit, the composite mass, CG and
//! inertia, and the uniform plate's moment of inertia (by a triangle fan and the parallel
//! axis theorem, not the simulation's shoelace sums) are implemented again below, so that a
//! mistake in either shows up as a disagreement.

use crate::scene::{ControllerSpec, Role, Scene, ShapeSpec};
use crate::sim::events::{EventSpec, TimedEvent};
use nalgebra::{Rotation2, Vector2};

/// A robot's law as the reference implements it, from the scene's words (never the
/// simulation's code): each maps the robot's velocity (world, m/s), the command in force, its
/// limit (N), its integral `z` (target frame, m) and `dt` (s) to its force (world, N) and
/// `z` for the next step.
#[derive(Debug, Clone, Copy, PartialEq)]
enum RefLaw {
    /// (17)–(20): `u* = -k sat(s / eps)`.
    Sliding { k: [f64; 2], eps: [f64; 2] },
    /// `u* = -(kp s + ki z)`, `z += s dt` unless `|u*| > limit`.
    Pi { kp: f64, ki: f64 },
    /// `u* = -kp s`.
    P { kp: f64 },
    /// `u* = (-k1 sgn s1, -k2 sgn s2)`, (19)–(20) without a boundary layer.
    Sign { k: [f64; 2] },
    /// `min(force, limit)` along `phi`.
    Push { force: f64 },
    /// `min(force, limit)` along the robot's own velocity when `|v| > v_min`.
    Follower { force: f64, v_min: f64 },
    /// An intent-inferring follower: `w += gamma dt (v + tau a - w)`, then (17)–(20) with
    /// `k`, `eps` toward `(|w|, atan2 w)` within `min(force, limit)`, if `|w| > v_min`; its
    /// state `z` holds `w`, and `a` comes from the velocity of the step before.
    Intent { k: f64, eps: f64, gamma: f64, tau: f64, force: f64, v_min: f64 },
}

impl RefLaw {
    fn of(spec: &ControllerSpec) -> Result<RefLaw, String> {
        Ok(match *spec {
            ControllerSpec::SlidingMode(crate::sim::control::SlidingModeGains { k1, k2, eps1, eps2 }) => {
                RefLaw::Sliding { k: [k1, k2], eps: [eps1, eps2] }
            }
            ControllerSpec::PI(crate::sim::control::PiGains { kp, ki }) => RefLaw::Pi { kp, ki },
            ControllerSpec::Proportional(crate::sim::control::ProportionalGains { kp }) => RefLaw::P { kp },
            ControllerSpec::BangBang(crate::sim::control::bang_bang::BangBangGains { k1, k2 }) => {
                RefLaw::Sign { k: [k1, k2] }
            }
            ControllerSpec::ConstantPush(crate::sim::control::ConstantPushGains { force }) => RefLaw::Push { force },
            _ => return Err(format!("the exact reference models point-mass laws, not {}", spec.variant())),
        })
    }

    fn follower_of(spec: &ControllerSpec) -> Option<RefLaw> {
        Some(match *spec {
            ControllerSpec::LeaderFollower(crate::sim::control::LeaderFollowerSpec { force, v_min, .. }) => {
                RefLaw::Follower { force, v_min }
            }
            ControllerSpec::IntentFollower(crate::sim::control::IntentFollowerSpec {
                k,
                eps,
                gamma,
                tau,
                force,
                v_min,
                ..
            }) => RefLaw::Intent { k, eps, gamma, tau, force, v_min },
            _ => return None,
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn force(
        &self,
        v: Vector2<f64>,
        v_prev: Option<Vector2<f64>>,
        speed: f64,
        phi: f64,
        limit: f64,
        z: Vector2<f64>,
        dt: f64,
    ) -> (Vector2<f64>, Vector2<f64>) {
        let (c, s) = (phi.cos(), phi.sin());
        let s1 = c * v.x + s * v.y - speed;
        let s2 = -s * v.x + c * v.y;
        let world = |u1: f64, u2: f64| Vector2::new(c * u1 - s * u2, s * u1 + c * u2);
        let clamp = |u: Vector2<f64>| {
            let n = (u.x * u.x + u.y * u.y).sqrt();
            if n > limit { u * (limit / n) } else { u }
        };
        match *self {
            RefLaw::Sliding { k, eps } => (sliding_mode_law(v, speed, phi, k, eps, limit), z),
            RefLaw::Pi { kp, ki } => {
                let (u1, u2) = (-(kp * s1 + ki * z.x), -(kp * s2 + ki * z.y));
                let saturated = (u1 * u1 + u2 * u2).sqrt() > limit;
                let z_next = if saturated { z } else { z + Vector2::new(s1, s2) * dt };
                (clamp(world(u1, u2)), z_next)
            }
            RefLaw::P { kp } => (clamp(world(-kp * s1, -kp * s2)), z),
            RefLaw::Sign { k } => {
                let sgn = |x: f64| {
                    if x > 0.0 {
                        1.0
                    } else if x < 0.0 {
                        -1.0
                    } else {
                        0.0
                    }
                };
                (clamp(world(-k[0] * sgn(s1), -k[1] * sgn(s2))), z)
            }
            RefLaw::Push { force } => (Vector2::new(c, s) * force.min(limit), z),
            RefLaw::Follower { force, v_min } => {
                let n = (v.x * v.x + v.y * v.y).sqrt();
                (if n > v_min { v * (force.min(limit) / n) } else { Vector2::zeros() }, z)
            }
            RefLaw::Intent { k, eps, gamma, tau, force, v_min } => {
                let a = v_prev.map_or(Vector2::zeros(), |p| (v - p) / dt);
                let w = z + (v + a * tau - z) * (gamma * dt);
                let n = (w.x * w.x + w.y * w.y).sqrt();
                if n <= v_min {
                    return (Vector2::zeros(), w);
                }
                let own = RefLaw::Sliding { k: [k, k], eps: [eps, eps] };
                (own.force(v, None, n, w.y.atan2(w.x), force.min(limit), Vector2::zeros(), dt).0, w)
            }
        }
    }
}

/// The sliding-mode law (17)–(20) with `sat(s / eps)` and the force limit (norm clamped,
/// direction kept), written out in components: velocity (world, m/s) -> force (world, N).
fn sliding_mode_law(v: Vector2<f64>, speed: f64, phi: f64, k: [f64; 2], eps: [f64; 2], limit: f64) -> Vector2<f64> {
    let (c, s) = (phi.cos(), phi.sin());
    let s1 = c * v.x + s * v.y - speed;
    let s2 = -s * v.x + c * v.y;
    let sat = |x: f64| x.clamp(-1.0, 1.0);
    let (u1, u2) = (-k[0] * sat(s1 / eps[0]), -k[1] * sat(s2 / eps[1]));
    let u = Vector2::new(c * u1 - s * u2, s * u1 + c * u2);
    let n = (u.x * u.x + u.y * u.y).sqrt();
    if n > limit { u * (limit / n) } else { u }
}

/// Polar moment of inertia per kg of a uniform plate about its centroid, m², and the
/// centroid, m: a fan of triangles from the first vertex, each with its own centroid and
/// moment `(a^2 + b^2 + c^2) / 36` per kg (sides a, b, c), moved to the plate's centroid.
fn plate_moment_per_kg(shape: &ShapeSpec) -> (f64, Vector2<f64>) {
    let vertices: Vec<Vector2<f64>> = match shape {
        ShapeSpec::Circle(r) => return (r * r / 2.0, Vector2::zeros()),
        ShapeSpec::Box(w, h) => return ((w * w + h * h) / 12.0, Vector2::zeros()),
        ShapeSpec::Polygon(v) => v.iter().map(|&(x, y)| Vector2::new(x, y)).collect(),
    };
    let mut parts = Vec::new();
    for k in 1..vertices.len() - 1 {
        let (a, b, c) = (vertices[0], vertices[k], vertices[k + 1]);
        let area = 0.5 * ((b - a).x * (c - a).y - (b - a).y * (c - a).x); // signed
        let centroid = (a + b + c) / 3.0;
        let sides = (b - a).norm_squared() + (c - b).norm_squared() + (a - c).norm_squared();
        parts.push((area, centroid, sides / 36.0));
    }
    let total: f64 = parts.iter().map(|p| p.0).sum();
    let centroid = parts.iter().map(|p| p.1 * p.0).sum::<Vector2<f64>>() / total;
    let moment = parts.iter().map(|(a, c, j)| a * (j + (c - centroid).norm_squared())).sum::<f64>() / total;
    (moment, centroid)
}

/// The mean distance of a uniform footprint from the load's CG (its frame's origin),
/// `(1/A) int |r| dA`, m: `2 R / 3` for a disc; else a fan of triangles from the origin, each
/// `(a x b) / 3 int_0^1 |a + t (b - a)| dt`, the line integral in closed form
/// (`int sqrt(u^2 + h^2) du = (u sqrt(u^2 + h^2) + h^2 asinh(u / h)) / 2`).
fn footprint_mean_distance(shape: &ShapeSpec) -> f64 {
    let vertices: Vec<Vector2<f64>> = match shape {
        ShapeSpec::Circle(r) => return 2.0 * r / 3.0,
        ShapeSpec::Box(w, h) => {
            let (a, b) = (w / 2.0, h / 2.0);
            vec![Vector2::new(-a, -b), Vector2::new(a, -b), Vector2::new(a, b), Vector2::new(-a, b)]
        }
        ShapeSpec::Polygon(v) => v.iter().map(|&(x, y)| Vector2::new(x, y)).collect(),
    };
    let primitive = |u: f64, h: f64| {
        let root = (u * u + h * h).sqrt();
        (u * root + if h > 0.0 { h * h * (u / h).asinh() } else { 0.0 }) / 2.0
    };
    let (mut moment, mut area) = (0.0, 0.0);
    for k in 0..vertices.len() {
        let (a, b) = (vertices[k], vertices[(k + 1) % vertices.len()]);
        let d = b - a;
        let ab = cross(&a, &b);
        area += ab / 2.0;
        let len = d.norm();
        if len == 0.0 {
            continue;
        }
        // Along the edge, arc length s from a: |a + s d/len| = sqrt((s - s0)^2 + h^2).
        let s0 = -a.dot(&d) / len;
        let h = (ab / len).abs();
        let line = (primitive(len - s0, h) - primitive(-s0, h)) / len;
        moment += ab / 3.0 * line;
    }
    moment / area
}

/// Rigid-body state about the composite centre of mass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidState {
    /// Composite CG position, m.
    pub p: Vector2<f64>,
    /// Orientation, rad.
    pub theta: f64,
    /// Composite CG velocity, m/s.
    pub v: Vector2<f64>,
    /// Angular velocity, rad/s.
    pub omega: f64,
}

/// The exact reference run of a point-mass scene.
#[derive(Debug, Clone)]
pub struct Reference {
    /// Current state.
    pub state: RigidState,
    /// Steps taken.
    pub steps: u64,
    mass: f64,
    inertia: f64,
    /// Attachment points relative to the composite CG, body frame, m.
    arms: Vec<Vector2<f64>>,
    max_force: Vec<f64>,
    /// The load's own CG relative to the composite CG, body frame, m.
    load_cg: Vector2<f64>,
    /// `v_des`, m/s.
    speed: f64,
    /// `phi`, rad.
    phi: f64,
    /// Each robot's law and its state `z` (a PI's integral, m; a follower's estimate, m/s).
    laws: Vec<(RefLaw, Vector2<f64>)>,
    /// Each robot's velocity at the step before (the intent followers' acceleration).
    v_prev: Vec<Option<Vector2<f64>>>,
    /// Each robot's own command `(v_des, phi)` as its receiver holds it.
    targets: Vec<(f64, f64)>,
    /// Which robots have a receiver (a leader–follower team's followers have none).
    receivers: Vec<bool>,
    /// Each robot's bearing bias, rad, when robots measure their own bearings.
    bearings: Option<Vec<f64>>,
    /// The consensus over the radio, if any.
    consensus: Option<RefConsensus>,
    dt: f64,
    substeps: u32,
    /// Viscous drag `(linear N s/m, angular N m s)`, if any.
    drag: Option<(f64, f64)>,
    /// Coulomb friction on the floor `(largest force N, largest torque N m)`, if any.
    floor: Option<(f64, f64)>,
    /// Where the load's CG stuck on the floor and the angle it stuck at (`None`: sliding, turning).
    stuck: (Option<Vector2<f64>>, Option<f64>),
    /// The last period's start (CG velocity, angular velocity) and what the load was given in it
    /// (force, torque about the composite CG).
    floor_last: Option<(Vector2<f64>, f64, Vector2<f64>, f64)>,
    /// The scene's events, `(first step, index, event)`, in the order they take effect.
    events: Vec<(u64, usize, TimedEvent)>,
    next_event: usize,
    /// Each robot: `0` working, `1` failed, `2` stuck; and its last healthy force.
    actuators: Vec<(u8, Vector2<f64>)>,
    /// Pushes: `[from, until)` steps, world force (N), load-frame point (m).
    pushes: Vec<(u64, u64, Vector2<f64>, Vector2<f64>)>,
    /// Each robot's mass, kg.
    robot_mass: Vec<f64>,
    /// Each robot's grip force over the last step, world frame, N (see [`Reference::grip_forces`]).
    grips: Vec<Vector2<f64>>,
    /// Each robot's compliant grasp and its own motion (`None`: rigidly held).
    springs: Vec<Option<RefSpring>>,
}

/// A compliant grasp's robot: a point mass on a spring-damper to its point on the body.
#[derive(Debug, Clone, Copy)]
struct RefSpring {
    /// N/m, N s/m.
    k: f64,
    c: f64,
    /// Its point on the body, from the composite CG, body frame, m.
    anchor: Vector2<f64>,
    /// The robot's position and velocity, world, m and m/s.
    x: Vector2<f64>,
    v: Vector2<f64>,
    /// Whether it holds the load.
    held: bool,
    /// Its `breaks_at_n`, N.
    limit: Option<f64>,
}

/// Average consensus over a lossless radio, implemented again: on every `period`-th step each
/// robot's `x` goes to each neighbour, arriving `delay` steps later; on the same ticks each
/// robot moves `x += eps sum (x_j - x) + beta (m - x)` with what arrived since its last tick.
#[derive(Debug, Clone)]
struct RefConsensus {
    eps: f64,
    beta: f64,
    period: u64,
    delay: u64,
    links: Vec<Vec<usize>>,
    x: Vec<Vector2<f64>>,
    in_flight: Vec<(u64, usize, Vector2<f64>)>,
    inbox: Vec<Vec<Vector2<f64>>>,
}

/// The first step of an event at `at` (s): the first `k` with `k dt >= at - dt / 2`.
fn first_step(at: f64, dt: f64) -> u64 {
    let k = (at / dt - 0.5).ceil();
    if k > 0.0 { k as u64 } else { 0 }
}

fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

impl Reference {
    /// The reference of a scene, with `substeps` RK4 sub-steps per control period.
    ///
    /// # Panics
    /// If the scene is not a point-mass team with a built-in law (see [`Reference::try_new`]).
    pub fn new(scene: &Scene, substeps: u32) -> Reference {
        Reference::try_new(scene, substeps).unwrap_or_else(|e| panic!("{e}"))
    }

    /// The reference of a scene, or why it cannot model it (differential-drive teams, custom
    /// laws).
    pub fn try_new(scene: &Scene, substeps: u32) -> Result<Reference, String> {
        if let Some(i) = scene.robots.iter().position(|r| r.start.is_some()) {
            return Err(format!(
                "the exact reference has no free robots (robots[{i}] starts free and pushes with its body: contacts)"
            ));
        }
        let r: Vec<Vector2<f64>> = scene.robots.iter().map(|s| Vector2::new(s.grip().0, s.grip().1)).collect();
        let compliant: Vec<Option<(f64, f64)>> = scene
            .robots
            .iter()
            .map(|r| match r.grasp {
                crate::scene::GraspSpec::Compliant { stiffness, damping } => Some((stiffness, damping)),
                crate::scene::GraspSpec::Rigid => None,
            })
            .collect();
        let letting_go = |i: usize| {
            scene.robots[i].breaks_at_n.is_some()
                || scene
                    .events
                    .iter()
                    .any(|e| matches!(e.event, EventSpec::Release { robot } | EventSpec::Grasp { robot } if robot == i))
        };
        if (0..scene.robots.len()).any(|i| compliant[i].is_none() && letting_go(i)) {
            return Err("the exact reference lets go of compliant grasps only (a rigid robot that breaks or is released is held by a joint in the simulation)".into());
        }

        let m_o = scene.load.mass;
        let i_o = scene.load.inertia.unwrap_or_else(|| m_o * plate_moment_per_kg(&scene.load.shape).0);
        // The body: the load and its rigidly held robots (a compliant one is a body of its own).
        let carried: Vec<f64> =
            scene.robots.iter().zip(&compliant).map(|(s, k)| if k.is_some() { 0.0 } else { s.mass }).collect();
        let mass = m_o + carried.iter().sum::<f64>();
        let c = carried.iter().zip(&r).map(|(m, ri)| ri * *m).sum::<Vector2<f64>>() / mass;
        let inertia = i_o
            + m_o * c.norm_squared()
            + carried.iter().zip(&r).map(|(m, ri)| m * (ri - c).norm_squared()).sum::<f64>();
        let theta = scene.load.pose.theta_deg.to_radians();
        let p_load = Vector2::new(scene.load.pose.x, scene.load.pose.y);
        let laws = match &scene.controller {
            spec @ (ControllerSpec::LeaderFollower(crate::sim::control::LeaderFollowerSpec { leader, .. })
            | ControllerSpec::IntentFollower(crate::sim::control::IntentFollowerSpec { leader, .. })) => {
                let lead = RefLaw::of(leader)?;
                let follow = RefLaw::follower_of(spec).expect("a follower law");
                scene
                    .robots
                    .iter()
                    .map(|r| (if r.role == Role::Leader { lead } else { follow }, Vector2::zeros()))
                    .collect()
            }
            spec => vec![(RefLaw::of(spec)?, Vector2::zeros()); scene.robots.len()],
        };
        let receivers: Vec<bool> = match &scene.controller {
            ControllerSpec::LeaderFollower(crate::sim::control::LeaderFollowerSpec { .. })
            | ControllerSpec::IntentFollower(crate::sim::control::IntentFollowerSpec { .. }) => {
                scene.robots.iter().map(|r| r.role == Role::Leader).collect()
            }
            _ => vec![true; scene.robots.len()],
        };
        // Each robot's own bearing: the bias drawn as the simulation draws it (the same
        // seeded stream: an input, like the scene's numbers), no noise, no loss.
        let bearings: Option<Vec<f64>> = match &scene.bearing {
            None => None,
            Some(b) if b.noise_deg > 0.0 => return Err("the exact reference models noiseless bearings".into()),
            Some(b) if b.hz.is_some_and(|hz| (hz * scene.sim.dt - 1.0).abs() > 1e-9) => {
                return Err("the exact reference models bearings sampled every step".into());
            }
            Some(b) => Some(
                (0..scene.robots.len())
                    .map(|i| crate::sim::radio::BearingSensor::new(b, scene.sim.seed, i, scene.sim.dt).bias)
                    .collect(),
            ),
        };
        if scene.radio.as_ref().is_some_and(|r| r.loss > 0.0) {
            return Err("the exact reference models a radio without loss".into());
        }
        if scene.robots.iter().any(|r| r.max_force.is_none()) {
            return Err("the exact reference models point-mass teams only".into());
        }
        let phi0 = scene.target.direction_deg.to_radians();
        let consensus = match (&scene.radio, scene.consensus, &bearings) {
            (Some(radio), Some(gains), Some(b)) => {
                let positions: Vec<Vector2<f64>> = r.iter().map(|ri| p_load + Rotation2::new(theta) * ri).collect();
                let period = ((1.0f64 / (radio.rate_hz * scene.sim.dt)).round() as u64).max(1);
                Some(RefConsensus {
                    eps: gains.eps,
                    beta: gains.beta,
                    period,
                    delay: radio.delay_steps,
                    links: (0..r.len())
                        .map(|a| {
                            (0..r.len())
                                .filter(|&b| {
                                    a != b
                                        && match (&radio.graph, radio.range_m) {
                                            (Some(g), _) => {
                                                g.iter().any(|&(i, j)| (i == a && j == b) || (i == b && j == a))
                                            }
                                            (None, Some(range)) => (positions[a] - positions[b]).norm() <= range,
                                            _ => false,
                                        }
                                })
                                .collect()
                        })
                        .collect(),
                    x: b.iter().map(|bi| Vector2::new((phi0 + bi).cos(), (phi0 + bi).sin())).collect(),
                    in_flight: Vec::new(),
                    inbox: vec![Vec::new(); r.len()],
                })
            }
            _ => None,
        };
        Ok(Reference {
            state: RigidState { p: p_load + Rotation2::new(theta) * c, theta, v: Vector2::zeros(), omega: 0.0 },
            steps: 0,
            mass,
            inertia,
            arms: r.iter().map(|ri| ri - c).collect(),
            max_force: scene.robots.iter().map(|s| s.max_force.unwrap_or(0.0)).collect(),
            load_cg: -c,
            speed: scene.target.speed,
            phi: scene.target.direction_deg.to_radians(),
            laws,
            v_prev: vec![None; scene.robots.len()],
            targets: vec![(scene.target.speed, phi0); scene.robots.len()],
            receivers,
            bearings,
            consensus,
            dt: scene.sim.dt,
            substeps,
            drag: scene.load.drag.map(|d| (d.linear, d.angular)),
            stuck: (None, None),
            floor_last: None,
            floor: scene.load.ground_friction.map(|f| {
                let weight = f.mu * scene.load.mass * 9.81;
                (weight, weight * footprint_mean_distance(&scene.load.shape))
            }),
            events: {
                let mut e: Vec<(u64, usize, TimedEvent)> = scene
                    .events
                    .iter()
                    .enumerate()
                    .map(|(i, e)| (first_step(e.at, scene.sim.dt), i, e.clone()))
                    .collect();
                e.sort_by_key(|x| (x.0, x.1));
                e
            },
            next_event: 0,
            actuators: vec![(0, Vector2::zeros()); scene.robots.len()],
            pushes: Vec::new(),
            robot_mass: scene.robots.iter().map(|s| s.mass).collect(),
            grips: vec![Vector2::zeros(); scene.robots.len()],
            springs: compliant
                .iter()
                .zip(&r)
                .zip(&scene.robots)
                .map(|((k, ri), spec)| {
                    k.map(|(stiffness, damping)| RefSpring {
                        k: stiffness,
                        c: damping,
                        anchor: ri - c,
                        x: p_load + Rotation2::new(theta) * ri,
                        v: Vector2::zeros(),
                        held: true,
                        limit: spec.breaks_at_n,
                    })
                })
                .collect(),
        })
    }

    /// Applies the events due at the current step (before its commands are computed).
    fn apply_events(&mut self) {
        while let Some((k, _, e)) = self.events.get(self.next_event).cloned() {
            if k > self.steps {
                break;
            }
            self.next_event += 1;
            match e.event {
                EventSpec::FailRobot { robot } => self.actuators[robot].0 = 1,
                EventSpec::StuckRobot { robot } => self.actuators[robot].0 = 2,
                EventSpec::RecoverRobot { robot } => self.actuators[robot].0 = 0,
                EventSpec::SetTarget { speed, direction_deg, ref robots } => {
                    self.speed = speed;
                    self.phi = direction_deg.to_radians();
                    for (i, t) in self.targets.iter_mut().enumerate() {
                        if self.receivers[i] && robots.as_ref().is_none_or(|list| list.contains(&i)) {
                            *t = (speed, direction_deg.to_radians());
                        }
                    }
                }
                EventSpec::Push { force, point, duration } => {
                    let until = first_step(e.at + duration, self.dt);
                    self.pushes.push((k, until, Vector2::new(force.0, force.1), Vector2::new(point.0, point.1)));
                }
                EventSpec::AddMass { mass: m, point } => {
                    // The new composite CG, `d` from the old one (body frame); the inertia
                    // moved to it by the parallel axis theorem; the state re-expressed there,
                    // every point keeping its velocity.
                    let q = Vector2::new(point.0, point.1) + self.load_cg;
                    let total = self.mass + m;
                    let d = q * (m / total);
                    self.inertia += self.mass * d.norm_squared() + m * (q - d).norm_squared();
                    self.mass = total;
                    for a in &mut self.arms {
                        *a -= d;
                    }
                    self.load_cg -= d;
                    let rd = Rotation2::new(self.state.theta) * d;
                    self.state.p += rd;
                    self.state.v += self.state.omega * Vector2::new(-rd.y, rd.x);
                }
                EventSpec::SensorBias { .. } => {}
                EventSpec::Release { robot } => {
                    if let Some(s) = self.springs[robot].as_mut() {
                        s.held = false;
                    }
                }
                EventSpec::Grasp { robot } => {
                    let (p, theta) = (self.state.p, self.state.theta);
                    if let Some(s) = self.springs[robot].as_mut().filter(|s| !s.held) {
                        s.anchor = Rotation2::new(-theta) * (s.x - p);
                        s.held = true;
                    }
                }
            }
        }
    }

    /// The load's inertia about its own CG that the reference uses, kg m², and the centroid
    /// of its shape, m (the given inertia, or that of a uniform plate).
    pub fn load_inertia_and_centroid(scene: &Scene) -> (f64, Vector2<f64>) {
        let (j, centroid) = plate_moment_per_kg(&scene.load.shape);
        (scene.load.inertia.unwrap_or(scene.load.mass * j), centroid)
    }

    /// Each robot's velocity, m/s: at its attachment point, or its own (a compliant grasp's).
    pub fn robot_velocities(&self) -> Vec<Vector2<f64>> {
        let rot = Rotation2::new(self.state.theta);
        self.arms
            .iter()
            .zip(&self.springs)
            .map(|(a, spring)| match spring {
                Some(s) => s.v,
                None => {
                    let ra = rot * a;
                    self.state.v + self.state.omega * Vector2::new(-ra.y, ra.x)
                }
            })
            .collect()
    }

    /// Advances one control period: the events due, then the commands and the drag from the
    /// current state, held while RK4 integrates the rigid body.
    pub fn step(&mut self) {
        self.apply_events();
        let velocities = self.robot_velocities();
        // Every force on the body: (arm from the composite CG in the body frame, world force).
        let mut applied: Vec<(Vector2<f64>, Vector2<f64>)> = Vec::with_capacity(self.arms.len() + 2);
        // Robots that measure their own bearing steer along it, or along what their consensus
        // makes of it.
        if let Some(biases) = &self.bearings {
            let m: Vec<f64> = biases.iter().map(|b| self.phi + b).collect();
            match &mut self.consensus {
                None => {
                    for (t, mi) in self.targets.iter_mut().zip(&m) {
                        t.1 = *mi;
                    }
                }
                Some(c) => {
                    let k = self.steps;
                    if k.is_multiple_of(c.period) {
                        for a in 0..c.x.len() {
                            for &b in &c.links[a] {
                                c.in_flight.push((k + c.delay, b, c.x[a]));
                            }
                        }
                    }
                    let (due, later): (Vec<_>, Vec<_>) = c.in_flight.drain(..).partition(|m| m.0 <= k);
                    c.in_flight = later;
                    for (_, to, x) in due {
                        c.inbox[to].push(x);
                    }
                    if k.is_multiple_of(c.period) {
                        for ((x, inbox), mi) in c.x.iter_mut().zip(&mut c.inbox).zip(&m) {
                            let pull: Vector2<f64> = inbox.iter().map(|xj| xj - *x).sum();
                            let own = Vector2::new(mi.cos(), mi.sin());
                            *x += pull * c.eps + (own - *x) * c.beta;
                            inbox.clear();
                        }
                    }
                    for (t, x) in self.targets.iter_mut().zip(&c.x) {
                        t.1 = x.y.atan2(x.x);
                    }
                }
            }
        }
        let mut forces = vec![Vector2::zeros(); velocities.len()];
        for (i, v) in velocities.iter().enumerate() {
            // Every robot's controller runs, whatever its actuator does (a PI integrates on).
            let (rule, z) = self.laws[i];
            let (speed, phi) = self.targets[i];
            let (law, z_next) = rule.force(*v, self.v_prev[i], speed, phi, self.max_force[i], z, self.dt);
            self.laws[i].1 = z_next;
            self.v_prev[i] = Some(*v);
            let u = match self.actuators[i].0 {
                0 => {
                    self.actuators[i].1 = law;
                    law
                }
                2 => self.actuators[i].1,
                _ => continue,
            };
            forces[i] = u;
            if self.springs[i].is_none() {
                applied.push((self.arms[i], u));
            }
        }
        let k = self.steps;
        self.pushes.retain(|p| p.1 > k);
        for &(from, _, force, point) in &self.pushes {
            if from <= k {
                applied.push((point + self.load_cg, force));
            }
        }
        let mut torque_extra = 0.0;
        if let Some((linear, angular)) = self.drag {
            let r = Rotation2::new(self.state.theta) * self.load_cg;
            let v_cg = self.state.v + self.state.omega * Vector2::new(-r.y, r.x);
            applied.push((self.load_cg, -linear * v_cg));
            torque_extra = -angular * self.state.omega;
        }
        if let Some((f_max, t_max)) = self.floor {
            // Coulomb friction at the load's CG with its stick state, from the forces of the
            // period so far and what else moved the load over the last one (its momentum change
            // less what it was given: nothing, here, but f64's rounding and the turning of a
            // carried CG). Stuck, it stays so while those forces are within the limit, the
            // force that stops it and takes it back where it stuck within the period, limited;
            // else it slides against its motion at the limit, and sticks again where it next
            // can stop within a period.
            let rot = Rotation2::new(self.state.theta);
            let r = rot * self.load_cg;
            let (p_cg, v_cg) = (self.state.p + r, self.state.v + self.state.omega * Vector2::new(-r.y, r.x));
            let total: Vector2<f64> = applied.iter().map(|(_, f)| f).sum();
            let torque: f64 = applied.iter().map(|(a, f)| cross(&(rot * a), f)).sum::<f64>() + torque_extra;
            let (m, i, dt) = (self.mass, self.inertia, self.dt);
            let (extra, extra_torque) = match self.floor_last {
                Some((v0, w0, f0, t0)) => ((v_cg - v0) * (m / dt) - f0, (self.state.omega - w0) * (i / dt) - t0),
                None => (Vector2::zeros(), 0.0),
            };
            let others = total + extra;
            let halt =
                -(v_cg + total * (dt / m) + self.stuck.0.map_or(Vector2::zeros(), |s| (p_cg - s) / dt)) * (m / dt);
            let holds = if self.stuck.0.is_some() { others.norm() } else { (others + v_cg * (m / dt)).norm() };
            let friction = if holds <= f_max {
                self.stuck.0.get_or_insert(p_cg);
                if halt.norm() > f_max { halt * (f_max / halt.norm()) } else { halt }
            } else {
                self.stuck.0 = None;
                let along = if v_cg.norm() > 0.0 { v_cg } else { others };
                -along / along.norm() * f_max
            };
            applied.push((self.load_cg, friction));
            let others = torque + extra_torque;
            let halt =
                -(self.state.omega + torque * dt / i + self.stuck.1.map_or(0.0, |a| (self.state.theta - a) / dt)) * i
                    / dt;
            let holds = if self.stuck.1.is_some() { others.abs() } else { (others + self.state.omega * i / dt).abs() };
            let spin = if holds <= t_max {
                self.stuck.1.get_or_insert(self.state.theta);
                halt.clamp(-t_max, t_max)
            } else {
                self.stuck.1 = None;
                -(if self.state.omega != 0.0 { self.state.omega } else { others }).signum() * t_max
            };
            torque_extra += spin;
            self.floor_last = Some((v_cg, self.state.omega, total + friction, torque + spin + cross(&r, &friction)));
        }
        self.integrate(&applied, torque_extra, &forces);
        // Each grasp's force on the load over the period, from Newton's law of its robot (eq. 1):
        // its force less its mass times the mean acceleration of its point, from the rigid
        // body's exact motion.
        let after = self.robot_velocities();
        for (i, grip) in self.grips.iter_mut().enumerate() {
            let held = self.springs[i].is_none_or(|s| s.held);
            *grip = if held {
                forces[i] - (after[i] - velocities[i]) * (self.robot_mass[i] / self.dt)
            } else {
                Vector2::zeros()
            };
        }
        // A compliant grasp past its limit lets go.
        for (s, grip) in self.springs.iter_mut().zip(&self.grips) {
            if let Some(s) = s.as_mut()
                && s.held
                && s.limit.is_some_and(|f| grip.norm() > f)
            {
                s.held = false;
            }
        }
        self.steps += 1;
    }

    /// RK4 over the period, in `substeps` sub-steps, of the body and its compliant robots (none
    /// for a rigid team): `applied` the forces on the body (arm from the composite CG in the body
    /// frame, world force), `torque_extra` a torque on it (N m), `forces` every robot's command
    /// (a compliant one's acts on it).
    fn integrate(&mut self, applied: &[(Vector2<f64>, Vector2<f64>)], torque_extra: f64, forces: &[Vector2<f64>]) {
        let h = self.dt / self.substeps as f64;
        // The state: the body, then each compliant robot's position and velocity.
        #[derive(Clone)]
        struct Full {
            body: RigidState,
            robots: Vec<(Vector2<f64>, Vector2<f64>)>,
        }
        let springs: Vec<(usize, RefSpring)> =
            self.springs.iter().enumerate().filter_map(|(i, s)| s.map(|s| (i, s))).collect();
        let (mass, inertia) = (self.mass, self.inertia);
        let deriv = |f: &Full| -> Full {
            let rot = Rotation2::new(f.body.theta);
            let mut total: Vector2<f64> = applied.iter().map(|(_, f)| f).sum();
            let mut torque: f64 = applied.iter().map(|(a, f)| cross(&(rot * a), f)).sum::<f64>() + torque_extra;
            let mut robots = Vec::with_capacity(springs.len());
            for ((i, s), (x, v)) in springs.iter().zip(&f.robots) {
                let mut on_robot = forces[*i];
                if s.held {
                    let ra = rot * s.anchor;
                    let (p_a, v_a) = (f.body.p + ra, f.body.v + f.body.omega * Vector2::new(-ra.y, ra.x));
                    let spring = (p_a - x) * s.k + (v_a - v) * s.c;
                    on_robot += spring;
                    total -= spring;
                    torque -= cross(&ra, &spring);
                }
                robots.push((*v, on_robot / self.robot_mass[*i]));
            }
            Full {
                body: RigidState { p: f.body.v, theta: f.body.omega, v: total / mass, omega: torque / inertia },
                robots,
            }
        };
        let add = |f: &Full, d: &Full, h: f64| Full {
            body: RigidState {
                p: f.body.p + d.body.p * h,
                theta: f.body.theta + d.body.theta * h,
                v: f.body.v + d.body.v * h,
                omega: f.body.omega + d.body.omega * h,
            },
            robots: f.robots.iter().zip(&d.robots).map(|(a, b)| (a.0 + b.0 * h, a.1 + b.1 * h)).collect(),
        };
        let mut state = Full { body: self.state, robots: springs.iter().map(|(_, s)| (s.x, s.v)).collect() };
        for _ in 0..self.substeps {
            let k1 = deriv(&state);
            let k2 = deriv(&add(&state, &k1, h / 2.0));
            let k3 = deriv(&add(&state, &k2, h / 2.0));
            let k4 = deriv(&add(&state, &k3, h));
            let sum = add(&add(&add(&k1, &k2, 2.0), &k3, 2.0), &k4, 1.0);
            state = add(&state, &sum, h / 6.0);
        }
        self.state = state.body;
        for ((i, _), (x, v)) in springs.iter().zip(state.robots) {
            if let Some(s) = self.springs[*i].as_mut() {
                (s.x, s.v) = (x, v);
            }
        }
    }

    /// Each robot's grip force over the last period, `F_i = u_i - m_i (v_i(t+dt) - v_i(t)) / dt`
    /// (eq. 1), world frame, N: what the simulation's grip-force sensor measures.
    pub fn grip_forces(&self) -> &[Vector2<f64>] {
        &self.grips
    }

    /// The load's own CG position in the world, m.
    pub fn load_position(&self) -> Vector2<f64> {
        self.state.p + Rotation2::new(self.state.theta) * self.load_cg
    }

    /// The velocity of the load's own CG, m/s.
    pub fn load_velocity(&self) -> Vector2<f64> {
        let r = Rotation2::new(self.state.theta) * self.load_cg;
        self.state.v + self.state.omega * Vector2::new(-r.y, r.x)
    }

    /// The angular velocity, rad/s.
    pub fn omega(&self) -> f64 {
        self.state.omega
    }

    /// The load's orientation, rad.
    pub fn theta(&self) -> f64 {
        self.state.theta
    }
}
