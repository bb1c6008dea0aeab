//! The load's Coulomb friction on the floor (`load.ground_friction: Some((mu: 0.4))`), for
//! every kind of team: a force at the load's own CG and a torque, with the load's own weight
//! `m_o g` (g = 9.81 m/s²) as the normal force (the robots carry their own weight on their
//! wheels), and a stick state, so that a load at rest under a push it cannot overcome stays at
//! rest.
//!
//! **The law, per step `dt`** (explicit, as the simulation's other forces: computed from the
//! state at the step's start and the forces already on the load that step, `F`, `tau`):
//! - what else pushes the load is estimated from the last step: its momentum change less what it
//!   was given, `C = M (v - v_prev) / dt - (F_prev + f_prev)` (contacts of free robots, joints of
//!   held ones: forces rapier's solver finds within its step, after the friction is set);
//!   `P = F + C` is every force on the load but friction, as known or estimated (`M` the body's
//!   mass, the load's with the robots it carries);
//! - a load that **sticks** (held at `p_s`, where it stuck) goes on sticking while `|P| <=
//!   F_max = mu m_o g`: friction is the force that stops it and takes it back to `p_s` within
//!   the step, `-M (v + F dt / M + (p - p_s) / dt) / dt`, within `F_max`; a load that slides (or
//!   starts) sticks, at the point it is, once `|P + M v / dt| <= F_max` (it would stop within the
//!   step);
//! - else it **slides**: friction is `-F_max v / |v|` (along `P` when `v = 0`), so a load at rest
//!   pushed by `F > F_max` accelerates at `(F - F_max) / M`.
//! - rotation: the same with torques and `I` (the body's inertia), held at the angle it stuck
//!   at, and the largest friction torque `T_max = mu m_o g rho`, `rho` the mean distance of the
//!   load's footprint from its CG, `(1/A) int |r| dA` (uniform pressure under the load; `2 R / 3`
//!   for a disc, 0.3826 a for a square of side a).
//!
//! Why the estimate and the hold: a push by a contact shows a step late, in the velocity and in
//! the displacement. A friction that only stopped the velocity let an e-puck's 0.6 N creep a
//! 1.18 N-friction box at `F dt / M` (2 mm/s at 1 ms); one that decided stick or slide on the
//! force it takes to stop and hold the load counted a new push twice (its velocity and its
//! displacement) and let anything above `F_max / 2` creep. Deciding on `P` and holding within
//! `F_max` leaves neither.
//! Translation and rotation are treated apart: a load that slides and turns at once meets the
//! full `F_max` and the full `T_max` (a patch's true friction shares them out; the coupling is
//! left out). The exact reference
//! (`src/oracle/reference.rs`) implements the same law for point-mass teams.

use super::shape::{Polygon, ShapeSpec};
use bevy::math::DVec2;
use bevy::prelude::*;

/// Gravity's acceleration the normal force is computed with, m/s².
pub const G: f64 = 9.81;

/// The load's friction on the floor: its limits and its stick state (see the module docs).
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GroundFriction {
    /// `F_max = mu m_o g`, N.
    pub max_force: f64,
    /// `T_max = mu m_o g rho`, N m.
    pub max_torque: f64,
    /// Where its CG stuck (`None`: it slides), world frame, m.
    pub stuck_at: Option<DVec2>,
    /// The angle it stuck at (`None`: it turns), rad.
    pub stuck_theta: Option<f64>,
    /// What the last step began with and was given (`None` before the first).
    pub last: Option<Given>,
}

/// A step's start and what the load was given in it, for the next step's estimate of the forces
/// rapier's solver added (contacts, joints).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Given {
    /// The CG's velocity at the step's start, m/s.
    pub velocity: DVec2,
    /// The angular velocity then, rad/s.
    pub omega: f64,
    /// The force given (the step's known forces and the friction), N.
    pub force: DVec2,
    /// The torque given, N m.
    pub torque: f64,
}

impl GroundFriction {
    /// The friction of a load of mass `m_o` (kg) and this shape on a floor of coefficient `mu`.
    pub fn of(mu: f64, load_mass: f64, shape: &ShapeSpec) -> GroundFriction {
        let max_force = mu * load_mass * G;
        let max_torque = max_force * mean_distance_from_cg(shape);
        GroundFriction { max_force, max_torque, stuck_at: None, stuck_theta: None, last: None }
    }
}

/// `rho = (1/A) int |r| dA` over the shape, its CG at the load frame's origin, m: exact for a
/// disc (`2 R / 3`); for a polygon the fan of triangles from the origin, each
/// `(a x b) / 3 int_0^1 |a + t (b - a)| dt` (signed, so a concave outline counts right), the
/// line integral by 16-point Gauss–Legendre on either side of its point nearest the origin.
pub fn mean_distance_from_cg(shape: &ShapeSpec) -> f64 {
    if let ShapeSpec::Circle(r) = shape {
        return 2.0 * r / 3.0;
    }
    let polygon = Polygon::from_shape(shape);
    let v: Vec<DVec2> = polygon.vertices.iter().map(|&[x, y]| DVec2::new(x, y)).collect();
    let (mut moment, mut area) = (0.0, 0.0);
    for k in 0..v.len() {
        let (a, b) = (v[k], v[(k + 1) % v.len()]);
        let cross = a.perp_dot(b);
        area += cross / 2.0;
        let d = b - a;
        let t0 = if d.length_squared() > 0.0 { (-a.dot(d) / d.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
        let line =
            gauss_legendre(|t| (a + d * t).length(), 0.0, t0) + gauss_legendre(|t| (a + d * t).length(), t0, 1.0);
        moment += cross / 3.0 * line;
    }
    if area.abs() > 0.0 { moment / area } else { 0.0 }
}

/// `int_lo^hi f` by 16-point Gauss–Legendre.
fn gauss_legendre(f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> f64 {
    const NODES: [(f64, f64); 8] = [
        (0.0950125098376374, 0.1894506104550685),
        (0.2816035507792589, 0.1826034150449236),
        (0.4580167776572274, 0.1691565193950025),
        (0.6178762444026438, 0.1495959888165767),
        (0.755404408355003, 0.1246289712555339),
        (0.8656312023878318, 0.0951585116824928),
        (0.9445750230732326, 0.0622535239386479),
        (0.9894009349916499, 0.0271524594117541),
    ];
    let (mid, half) = ((lo + hi) / 2.0, (hi - lo) / 2.0);
    NODES.iter().map(|&(x, w)| w * (f(mid + half * x) + f(mid - half * x))).sum::<f64>() * half
}

/// The load's motion at a step's start as the friction reads it: its CG's position (m) and
/// velocity (m/s), its angle (rad) and angular velocity (rad/s), world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// m
    pub position: DVec2,
    /// m/s
    pub velocity: DVec2,
    /// rad
    pub theta: f64,
    /// rad/s
    pub omega: f64,
    /// The CG from the body's centre of mass, world frame, m (0 unless the body carries robots):
    /// the friction's force at the CG turns the body by `arm x f` too.
    pub arm: DVec2,
}

/// The step's friction force (N, world frame, at the load's CG) and torque (N m) from the load's
/// motion at the step's start, the force and torque (about the centre of mass) already on the
/// body this step, its mass (kg) and inertia (kg m²) and the step `dt` (s); the stick state in
/// `limits` moves on.
///
/// ```
/// use bevy::math::DVec2;
/// use cotransport::sim::physics::friction::{GroundFriction, Motion, ground_friction};
/// let mut limits = GroundFriction { max_force: 3.924, max_torque: 0.3, stuck_at: None, stuck_theta: None, last: None };
/// // At rest under 2 N: it sticks, friction cancels the push.
/// let (f, _) = ground_friction(Motion::default(), DVec2::new(2.0, 0.0), 0.0, 1.0, 0.1, 1e-3, &mut limits);
/// assert!((f + DVec2::new(2.0, 0.0)).length() < 1e-12);
/// assert_eq!(limits.stuck_at, Some(DVec2::ZERO));
/// // Under 5 N it slides: friction is the whole 3.924 N against the push.
/// let (f, _) = ground_friction(Motion::default(), DVec2::new(5.0, 0.0), 0.0, 1.0, 0.1, 1e-3, &mut limits);
/// assert_eq!(f, DVec2::new(-3.924, 0.0));
/// assert_eq!(limits.stuck_at, None);
/// ```
pub fn ground_friction(
    m: Motion,
    force: DVec2,
    torque: f64,
    mass: f64,
    inertia: f64,
    dt: f64,
    limits: &mut GroundFriction,
) -> (DVec2, f64) {
    // What else pushed the load over the last step (contacts, joints: forces rapier's solver
    // found): its momentum change less the forces it was given.
    let (unseen, unseen_torque) = limits.last.map_or((DVec2::ZERO, 0.0), |l| {
        ((m.velocity - l.velocity) * (mass / dt) - l.force, (m.omega - l.omega) * (inertia / dt) - l.torque)
    });
    let pushed = force + unseen;
    let hold = limits.stuck_at.map_or(DVec2::ZERO, |p| (m.position - p) / dt);
    let stop = -(m.velocity + force * (dt / mass) + hold) * (mass / dt);
    let sticks = match limits.stuck_at {
        Some(_) => pushed.length() <= limits.max_force,
        None => (pushed + m.velocity * (mass / dt)).length() <= limits.max_force,
    };
    let f = if sticks {
        limits.stuck_at.get_or_insert(m.position);
        clamp(stop, limits.max_force)
    } else {
        limits.stuck_at = None;
        let along = if m.velocity != DVec2::ZERO { m.velocity } else { pushed };
        -along.normalize_or_zero() * limits.max_force
    };
    let pushed = torque + unseen_torque;
    let hold = limits.stuck_theta.map_or(0.0, |a| (m.theta - a) / dt);
    let stop = -(m.omega + torque * dt / inertia + hold) * inertia / dt;
    let sticks = match limits.stuck_theta {
        Some(_) => pushed.abs() <= limits.max_torque,
        None => (pushed + m.omega * inertia / dt).abs() <= limits.max_torque,
    };
    let t = if sticks {
        limits.stuck_theta.get_or_insert(m.theta);
        stop.clamp(-limits.max_torque, limits.max_torque)
    } else {
        limits.stuck_theta = None;
        let along = if m.omega != 0.0 { m.omega } else { pushed };
        -along.signum() * limits.max_torque
    };
    let given = torque + t + m.arm.perp_dot(f);
    limits.last = Some(Given { velocity: m.velocity, omega: m.omega, force: force + f, torque: given });
    (f, t)
}

/// `v` scaled down to norm `limit` if longer.
fn clamp(v: DVec2, limit: f64) -> DVec2 {
    if v.length() > limit { v * (limit / v.length()) } else { v }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mean_distance_of_a_square_and_a_disc_from_their_centre() {
        // A square of side a: rho = a (sqrt 2 + ln(1 + sqrt 2)) / 6 = 0.382598 a.
        let exact = (2f64.sqrt() + (1.0 + 2f64.sqrt()).ln()) / 6.0;
        let rho = mean_distance_from_cg(&ShapeSpec::Box(2.0, 2.0));
        assert!((rho - 2.0 * exact).abs() < 1e-12, "{rho}");
        assert!((mean_distance_from_cg(&ShapeSpec::Circle(0.3)) - 0.2).abs() < 1e-15);
    }

    #[test]
    fn a_sliding_load_stops_without_reversing_and_a_stuck_one_is_held_where_it_stuck() {
        let mut limits =
            GroundFriction { max_force: 1.0, max_torque: 1.0, stuck_at: None, stuck_theta: None, last: None };
        // 0.5 mm/s is stopped within a 1 ms step by 0.5 N < 1 N: stick, v back to 0 exactly.
        let m = Motion { velocity: DVec2::new(5e-4, 0.0), ..Default::default() };
        let (f, _) = ground_friction(m, DVec2::ZERO, 0.0, 1.0, 1.0, 1e-3, &mut limits);
        assert_eq!(m.velocity + f * 1e-3, DVec2::ZERO);
        // Moved 1 um off where it stuck (a contact's push within the step): taken back, 1 N m/s/dt.
        let m = Motion { position: DVec2::new(1e-6, 0.0), ..Default::default() };
        let (f, _) = ground_friction(m, DVec2::ZERO, 0.0, 1.0, 1.0, 1e-3, &mut limits);
        assert!((f - DVec2::new(-1.0, 0.0)).length() < 1e-12, "{f}");
        // 1 m/s slides: the whole 1 N against it.
        let m = Motion { velocity: DVec2::new(0.0, 1.0), omega: -2.0, ..Default::default() };
        let (f, t) = ground_friction(m, DVec2::ZERO, 0.0, 1.0, 1.0, 1e-3, &mut limits);
        assert_eq!((f, t), (DVec2::new(0.0, -1.0), 1.0));
        assert_eq!((limits.stuck_at, limits.stuck_theta), (None, None));
    }
}
