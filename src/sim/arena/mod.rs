//! The arena around the team: walls and obstacles the load can hit, as fixed rapier bodies,
//! and the contacts as data (`contacts.csv`, and the summary's `contacts`,
//! `max_contact_impulse_n_s`, `max_penetration_m`).
//!
//! ```ron
//!     arena: Some((
//!         walls: Some(Box(8.0, 6.0)),   // a closed boundary, centred on the origin: Box(width, height) (m) or Polygon([(x, y), ...])
//!         obstacles: [
//!             Circle(center: (3.0, 0.5), radius: 0.2),                       // m
//!             Box(center: (5.0, -1.0), size: (0.4, 2.0), angle_deg: 15.0),   // m, m, deg
//!             Polygon([(6.0, 1.0), (7.0, 1.0), (6.5, 2.0)]),                 // m, convex
//!         ],
//!         friction: 0.5,      // contact friction coefficient
//!         restitution: 0.0,   // coefficient of restitution
//!     )),
//! ```
//!
//! **Who collides with what** (rapier collision groups): the load with the walls and the
//! obstacles; every robot's body (a differential-drive robot's disc of `body_radius`, a
//! point mass's optional disc of `radius`) with the walls, the obstacles and the other
//! robots; a robot never with the load it holds (its gripper holds it from below or beside);
//! the world never with itself. Point-mass robots are part of the load's compound body, so
//! their discs move with it. The controllers know nothing of the arena: a robot only feels
//! what its own velocity shows (that is the experiment).
//!
//! **Frames.** With an arena the floating origin is off: the world's fixed bodies must stay
//! where rapier's broad phase has them (moved every step, their contacts were found
//! centimetres late). rapier's f32 coordinates are then world coordinates, less the load
//! body's start: at 10 m from there, adding `v dt` rounds by up to a fifth of a step
//! (`crate::sim::physics`), about a centimetre over 120 s; arena runs are not matched to the exact
//! reference.

use crate::sim::physics::{PhysicsSystems, Polygon, ShapeSpec, WorldAnchor, WorldOrigin};
use crate::sim::robot::Team;
use crate::sim::schedule::SimStep;
use crate::sim::spec::Check;
use bevy::math::DVec2;
use bevy::prelude::*;
use bevy_rapier2d::prelude::*;
use serde::{Deserialize, Serialize};

/// `arena: (...)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArenaSpec {
    /// A closed boundary around everything (default none).
    #[serde(default)]
    pub walls: Option<WallsSpec>,
    /// Fixed obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// Contact friction coefficient (default 0.5).
    #[serde(default = "default_friction")]
    pub friction: f64,
    /// Coefficient of restitution (default 0).
    #[serde(default)]
    pub restitution: f64,
}

fn default_friction() -> f64 {
    0.5
}

/// The walls: a closed outline centred on the world's origin.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum WallsSpec {
    /// A rectangle: full width along x and height along y, m.
    Box(f64, f64),
    /// A simple polygon, vertices in order, world frame, m.
    Polygon(Vec<(f64, f64)>),
}

/// An obstacle, world frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ObstacleSpec {
    /// A post.
    Circle {
        /// Centre, m.
        center: (f64, f64),
        /// Radius, m.
        radius: f64,
    },
    /// A rectangle.
    Box {
        /// Centre, m.
        center: (f64, f64),
        /// Full width and height before turning, m.
        size: (f64, f64),
        /// Turn counter-clockwise, deg (default 0).
        #[serde(default)]
        angle_deg: f64,
    },
    /// A convex polygon, vertices in order, m.
    Polygon(Vec<(f64, f64)>),
}

impl WallsSpec {
    /// The outline's vertices, counter-clockwise for a box, m.
    pub fn vertices(&self) -> Vec<DVec2> {
        match self {
            WallsSpec::Box(w, h) => {
                let (a, b) = (w / 2.0, h / 2.0);
                vec![DVec2::new(-a, -b), DVec2::new(a, -b), DVec2::new(a, b), DVec2::new(-a, b)]
            }
            WallsSpec::Polygon(v) => v.iter().map(|&(x, y)| DVec2::new(x, y)).collect(),
        }
    }
}

impl ObstacleSpec {
    /// The obstacle's outline (a circle as 32 sides), world frame, m.
    pub fn vertices(&self) -> Vec<DVec2> {
        match self {
            ObstacleSpec::Circle { center, radius } => (0..32)
                .map(|k| {
                    DVec2::new(center.0, center.1)
                        + DVec2::from_angle(k as f64 * std::f64::consts::TAU / 32.0) * *radius
                })
                .collect(),
            ObstacleSpec::Box { center, size, angle_deg } => {
                let (a, b) = (size.0 / 2.0, size.1 / 2.0);
                let r = DVec2::from_angle(angle_deg.to_radians());
                [(-a, -b), (a, -b), (a, b), (-a, b)]
                    .iter()
                    .map(|&(x, y)| DVec2::new(center.0, center.1) + r.rotate(DVec2::new(x, y)))
                    .collect()
            }
            ObstacleSpec::Polygon(v) => v.iter().map(|&(x, y)| DVec2::new(x, y)).collect(),
        }
    }

    /// Whether a world point lies inside the obstacle (m).
    pub fn contains(&self, p: DVec2) -> bool {
        match self {
            ObstacleSpec::Circle { center, radius } => (p - DVec2::new(center.0, center.1)).length() < *radius,
            _ => inside_polygon(&self.vertices(), p),
        }
    }
}

/// Whether `p` lies inside the simple polygon `v` (even–odd rule).
pub fn inside_polygon(v: &[DVec2], p: DVec2) -> bool {
    let mut inside = false;
    for k in 0..v.len() {
        let (a, b) = (v[k], v[(k + 1) % v.len()]);
        if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y) {
            inside = !inside;
        }
    }
    inside
}

/// A shape of the plane as the start checks see it, world frame, m: a polygon (the load's
/// outline, a box or polygon obstacle: the vertices of its collider) or a disc (a post).
#[derive(Debug, Clone, PartialEq)]
pub enum Region {
    /// A simple polygon's vertices, in order.
    Polygon(Vec<DVec2>),
    /// A disc: centre and radius.
    Disc(DVec2, f64),
}

impl ObstacleSpec {
    /// The obstacle as its collider is: a disc for a post, else its polygon (m).
    pub fn region(&self) -> Region {
        match self {
            ObstacleSpec::Circle { center, radius } => Region::Disc(DVec2::new(center.0, center.1), *radius),
            _ => Region::Polygon(self.vertices()),
        }
    }
}

/// Where the segments `p1 p2` and `q1 q2` meet (touching counts), if they do.
pub fn segment_crossing(p1: DVec2, p2: DVec2, q1: DVec2, q2: DVec2) -> Option<DVec2> {
    let (r, s) = (p2 - p1, q2 - q1);
    let denom = r.perp_dot(s);
    let qp = q1 - p1;
    if denom != 0.0 {
        let t = qp.perp_dot(s) / denom;
        let u = qp.perp_dot(r) / denom;
        return ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then(|| p1 + r * t);
    }
    // Parallel (or a segment of no length: a repeated vertex): they meet only where an end
    // of one lies on the other.
    let on = |a: DVec2, b: DVec2, c: DVec2| {
        (b - a).perp_dot(c - a) == 0.0
            && c.x >= a.x.min(b.x)
            && c.x <= a.x.max(b.x)
            && c.y >= a.y.min(b.y)
            && c.y <= a.y.max(b.y)
    };
    [(p1, p2, q1), (p1, p2, q2), (q1, q2, p1), (q1, q2, p2)].into_iter().find(|&(a, b, c)| on(a, b, c)).map(|t| t.2)
}

/// The point of the outline `v` nearest `p`, and its distance (m).
pub fn nearest_on_outline(v: &[DVec2], p: DVec2) -> (DVec2, f64) {
    (0..v.len())
        .map(|k| {
            let (a, b) = (v[k], v[(k + 1) % v.len()]);
            let t = ((p - a).dot(b - a) / (b - a).length_squared().max(1e-300)).clamp(0.0, 1.0);
            let q = a + (b - a) * t;
            (q, (p - q).length())
        })
        .fold((p, f64::INFINITY), |best, c| if c.1 < best.1 { c } else { best })
}

/// The first pair of crossing edges of two outlines: where they meet.
fn outlines_cross(a: &[DVec2], b: &[DVec2]) -> Option<DVec2> {
    let edges = |v: &[DVec2]| (0..v.len()).map(|k| (v[k], v[(k + 1) % v.len()])).collect::<Vec<_>>();
    let eb = edges(b);
    edges(a).into_iter().find_map(|(p1, p2)| eb.iter().find_map(|&(q1, q2)| segment_crossing(p1, p2, q1, q2)))
}

impl Region {
    /// A point where the two shapes overlap (or touch), if they do: shape against shape, so
    /// a bar through a load with no vertex of either inside the other is found at an edge
    /// crossing.
    pub fn overlap(&self, other: &Region) -> Option<DVec2> {
        match (self, other) {
            (Region::Polygon(a), Region::Polygon(b)) => outlines_cross(a, b)
                .or_else(|| a.iter().copied().find(|&p| inside_polygon(b, p)))
                .or_else(|| b.iter().copied().find(|&p| inside_polygon(a, p))),
            (Region::Polygon(v), &Region::Disc(c, r)) | (&Region::Disc(c, r), Region::Polygon(v)) => {
                if inside_polygon(v, c) {
                    return Some(c);
                }
                let (q, d) = nearest_on_outline(v, c);
                (d <= r).then_some(q)
            }
            (&Region::Disc(c1, r1), &Region::Disc(c2, r2)) => {
                let d = (c2 - c1).length();
                (d <= r1 + r2).then(|| if d > 0.0 { c1 + (c2 - c1) * (r1 / d).min(1.0) } else { c1 })
            }
        }
    }

    /// A point of this shape on or beyond the closed outline `walls`, if any: an edge that
    /// crosses or touches them, or a vertex (a disc's nearest boundary point) outside.
    pub fn escape(&self, walls: &[DVec2]) -> Option<DVec2> {
        match self {
            Region::Polygon(v) => {
                outlines_cross(v, walls).or_else(|| v.iter().copied().find(|&p| !inside_polygon(walls, p)))
            }
            &Region::Disc(c, r) => {
                let (q, d) = nearest_on_outline(walls, c);
                (!inside_polygon(walls, c) || d <= r).then_some(q)
            }
        }
    }
}

/// The load's collision group.
pub const LOAD_GROUP: Group = Group::GROUP_1;
/// The robots' bodies.
pub const ROBOT_GROUP: Group = Group::GROUP_2;
/// The world's (walls and obstacles).
pub const WORLD_GROUP: Group = Group::GROUP_3;

/// Present when something can touch something (an arena, or robots with bodies): the
/// contacts are then recorded.
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct Contacting;

/// What an entity is called in `contacts.csv`: `load`, `walls`, `obstacles[2]`.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct SceneName(pub String);

/// The run's contacts so far.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct ContactMetrics {
    /// Contacts begun (a pair touching at a step where it did not at the step before).
    pub contacts: u64,
    /// The largest impulse of one pair in one step, N s.
    pub max_impulse_n_s: f64,
    /// The deepest penetration seen, m.
    pub max_penetration_m: f64,
    /// The pairs touching at the last step.
    touching: Vec<(Entity, Entity)>,
    /// Where they touched at the last step, world frame, m (the window flashes them).
    pub last_points: Vec<DVec2>,
    /// The pairs touching at the last step.
    pub rows: Vec<ContactRow>,
}

/// [`ContactMetrics`] as a checkpoint keeps it: its entities named by their index in a list
/// the caller keeps (its roles), so that it can be given to an experiment of other entities.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, PartialEq)]
pub struct ContactMetricsState {
    contacts: u64,
    max_impulse_n_s: f64,
    max_penetration_m: f64,
    touching: Vec<(u32, u32)>,
    last_points: Vec<DVec2>,
    rows: Vec<(u32, u32, f64, DVec2)>,
}

impl ContactMetrics {
    /// Its state, each entity as `index(entity)`; `None` if one has no index.
    pub fn state(&self, index: impl Fn(Entity) -> Option<u32>) -> Option<ContactMetricsState> {
        Some(ContactMetricsState {
            contacts: self.contacts,
            max_impulse_n_s: self.max_impulse_n_s,
            max_penetration_m: self.max_penetration_m,
            touching: self.touching.iter().map(|&(a, b)| Some((index(a)?, index(b)?))).collect::<Option<_>>()?,
            last_points: self.last_points.clone(),
            rows: self
                .rows
                .iter()
                .map(|r| Some((index(r.a)?, index(r.b)?, r.impulse_n_s, r.point)))
                .collect::<Option<_>>()?,
        })
    }

    /// The metrics of a state ([`Self::state`]), each index as `entity(index)`; `None` if one
    /// has no entity.
    pub fn from_state(state: ContactMetricsState, entity: impl Fn(u32) -> Option<Entity>) -> Option<ContactMetrics> {
        Some(ContactMetrics {
            contacts: state.contacts,
            max_impulse_n_s: state.max_impulse_n_s,
            max_penetration_m: state.max_penetration_m,
            touching: state.touching.iter().map(|&(a, b)| Some((entity(a)?, entity(b)?))).collect::<Option<_>>()?,
            last_points: state.last_points,
            rows: state
                .rows
                .into_iter()
                .map(|(a, b, impulse_n_s, point)| Some(ContactRow { a: entity(a)?, b: entity(b)?, impulse_n_s, point }))
                .collect::<Option<_>>()?,
        })
    }
}

/// Header of `contacts.csv` (a pair is in contact when one of its points touches or pushes,
/// not merely within rapier's prediction distance): time (s), the two entities by their scene names (in name order), the pair's
/// total normal impulse in that step (N s) and a contact point (m, world frame).
pub const CONTACTS_HEADER: &str = "t,a,b,impulse_n_s,x,y";

/// The collision groups of a robot's body.
pub fn robot_groups() -> CollisionGroups {
    CollisionGroups::new(ROBOT_GROUP, WORLD_GROUP.union(ROBOT_GROUP))
}

/// The collision groups of the load.
pub fn load_groups() -> CollisionGroups {
    CollisionGroups::new(LOAD_GROUP, WORLD_GROUP)
}

/// The collision groups of a load that free robots push: it meets the robots' bodies too
/// (those that hold it do not meet it: their filter leaves the load out).
pub fn pushed_load_groups() -> CollisionGroups {
    CollisionGroups::new(LOAD_GROUP, WORLD_GROUP.union(ROBOT_GROUP))
}

/// The collision groups of a free robot's body (`start`, no grasp): the walls, the obstacles,
/// the other robots and the load.
pub fn free_robot_groups() -> CollisionGroups {
    CollisionGroups::new(ROBOT_GROUP, WORLD_GROUP.union(ROBOT_GROUP).union(LOAD_GROUP))
}

/// The contact material of an arena (or rapier's default friction 0.5 and restitution 0).
pub fn material(arena: Option<&ArenaSpec>) -> (Friction, Restitution) {
    let (f, r) = arena.map_or((0.5, 0.0), |a| (a.friction, a.restitution));
    (
        Friction { coefficient: f as f32, combine_rule: CoefficientCombineRule::Min },
        Restitution { coefficient: r as f32, combine_rule: CoefficientCombineRule::Min },
    )
}

/// Spawns the arena's walls and obstacles (world-fixed bodies in the world group).
pub fn spawn_arena(commands: &mut Commands, experiment: Entity, origin: &WorldOrigin, arena: &ArenaSpec) {
    let groups = CollisionGroups::new(WORLD_GROUP, LOAD_GROUP.union(ROBOT_GROUP));
    let material = (
        Friction { coefficient: arena.friction as f32, combine_rule: CoefficientCombineRule::Min },
        Restitution { coefficient: arena.restitution as f32, combine_rule: CoefficientCombineRule::Min },
    );
    let at = |p: DVec2| Transform::from_translation((p - origin.offset).as_vec2().extend(0.0));
    if arena.walls.is_some() || !arena.obstacles.is_empty() {
        commands.entity(experiment).insert(crate::sim::physics::Anchored);
    }
    if let Some(walls) = &arena.walls {
        let v: Vec<Vec2> = walls.vertices().iter().map(|p| p.as_vec2()).collect();
        let n = v.len() as u32;
        let edges: Vec<[u32; 2]> = (0..n).map(|i| [i, (i + 1) % n]).collect();
        commands.spawn((
            (
                crate::sim::experiment::InExperiment(experiment),
                RapierContextEntityLink(experiment),
                SceneName("walls".into()),
                WorldAnchor(DVec2::ZERO),
            ),
            (RigidBody::Fixed, at(DVec2::ZERO), Collider::polyline(v, Some(edges)), groups, material),
        ));
    }
    for (i, o) in arena.obstacles.iter().enumerate() {
        let (centre, collider) = match *o {
            ObstacleSpec::Circle { center, radius } => (DVec2::new(center.0, center.1), Collider::ball(radius as f32)),
            ObstacleSpec::Box { center, size, angle_deg } => {
                let c = DVec2::new(center.0, center.1);
                let local: Vec<Vec2> = o.vertices().iter().map(|p| (*p - c).as_vec2()).collect();
                let _ = (size, angle_deg);
                (c, Collider::convex_hull(&local).unwrap_or_else(|| Collider::ball(0.0)))
            }
            ObstacleSpec::Polygon(_) => {
                let v = o.vertices();
                let c = v.iter().sum::<DVec2>() / v.len() as f64;
                let local: Vec<Vec2> = v.iter().map(|p| (*p - c).as_vec2()).collect();
                (c, Collider::convex_hull(&local).unwrap_or_else(|| Collider::ball(0.0)))
            }
        };
        commands.spawn((
            (
                crate::sim::experiment::InExperiment(experiment),
                RapierContextEntityLink(experiment),
                SceneName(format!("obstacles[{i}]")),
                WorldAnchor(centre),
            ),
            (RigidBody::Fixed, at(centre), collider, groups, material),
        ));
    }
}

/// One touching pair of the step: the two colliders' entities (rapier's order), its total
/// normal impulse (N s) and a contact point (world frame, m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactRow {
    /// The first collider's entity.
    pub a: Entity,
    /// The second's.
    pub b: Entity,
    /// Normal impulse over the step, N s.
    pub impulse_n_s: f64,
    /// A contact point, world frame, m.
    pub point: DVec2,
}

/// Reads the step's contacts from rapier, right after its step, into [`ContactMetrics`]: the
/// metrics and the pairs touching now (telemetry writes `contacts.csv` from them).
pub fn observe_contacts(
    mut experiments: Query<
        (
            &WorldOrigin,
            &mut ContactMetrics,
            &bevy_rapier2d::plugin::context::RapierContextSimulation,
            &bevy_rapier2d::plugin::context::RapierContextColliders,
            &bevy_rapier2d::plugin::context::RapierRigidBodySet,
        ),
        With<Contacting>,
    >,
) {
    for (origin, mut metrics, simulation, colliders, bodies) in &mut experiments {
        contacts_of(origin, &mut metrics, simulation.contact_pairs(colliders, bodies));
    }
}

/// [`observe_contacts`] of one experiment's rapier context.
fn contacts_of<'a>(
    origin: &WorldOrigin,
    metrics: &mut ContactMetrics,
    pairs: impl Iterator<Item = bevy_rapier2d::plugin::ContactPairView<'a>>,
) {
    let mut touching = Vec::new();
    let mut rows = Vec::new();
    for pair in pairs {
        if !pair.has_any_active_contact() {
            continue;
        }
        let (Some(a), Some(b)) = (pair.collider1(), pair.collider2()) else { continue };
        let (mut impulse, mut point, mut depth, mut touches) = (0.0f64, None, 0.0f64, false);
        for m in pair.manifolds() {
            for c in m.points() {
                impulse += c.impulse() as f64;
                depth = depth.max(-(c.dist() as f64));
                // rapier keeps predicted contacts for pairs up to its prediction distance
                // apart (2 cm): only a point that touches (or pushes) makes a contact.
                touches |= c.dist() <= 0.0 || c.impulse() > 0.0;
            }
            if point.is_none() {
                point = m.solver_contact(0).map(|s| s.point().as_dvec2() + origin.offset);
            }
        }
        if !touches {
            continue;
        }
        metrics.max_impulse_n_s = metrics.max_impulse_n_s.max(impulse);
        metrics.max_penetration_m = metrics.max_penetration_m.max(depth);
        let key = (a.min(b), a.max(b));
        if !metrics.touching.contains(&key) {
            metrics.contacts += 1;
        }
        touching.push(key);
        rows.push(ContactRow { a, b, impulse_n_s: impulse, point: point.unwrap_or_default() });
    }
    metrics.touching = touching;
    metrics.last_points = rows.iter().map(|r| r.point).collect();
    metrics.rows = rows;
}

/// The arena's state: its contacts, read in [`PhysicsSystems::Contacts`], right after
/// rapier's step.
pub struct ArenaPlugin;

impl Plugin for ArenaPlugin {
    fn build(&self, app: &mut App) {
        app.register_required_components::<crate::sim::experiment::Experiment, ContactMetrics>()
            .add_systems(SimStep, observe_contacts.in_set(PhysicsSystems::Contacts));
    }
}

/// The load at its starting pose as its collider is (a disc is a ball, not the 64-gon inscribed
/// in it), world frame, m: what the start checks hold walls, obstacles and free robots against.
pub fn load_region(team: Team<'_>, outline: &Polygon) -> Region {
    let theta = team.load.pose.theta_deg.to_radians();
    let p0 = DVec2::new(team.load.pose.x, team.load.pose.y);
    match team.load.shape {
        ShapeSpec::Circle(r) => Region::Disc(p0, r),
        _ => Region::Polygon(
            outline.vertices.iter().map(|&[x, y]| p0 + DVec2::from_angle(theta).rotate(DVec2::new(x, y))).collect(),
        ),
    }
}

/// The walls and obstacles, and the load at its start clear of them.
pub fn validate(c: &mut Check, arena: Option<&ArenaSpec>, team: Team<'_>, outline: Option<&Polygon>) {
    use crate::sim::spec::ranges::*;
    use bevy::math::DVec2;
    let Some(arena) = arena else { return };
    c.non_negative_within("arena.friction", arena.friction, (0.0, 10.0, ""));
    c.within("arena.restitution", arena.restitution, (0.0, 1.0, ""));
    let polygon_ok = |c: &mut Check, path: &str, v: &[(f64, f64)]| {
        if v.len() < 3 {
            c.fail(path, format!("needs at least 3 vertices, got {}", v.len()));
            return false;
        }
        let mut ok = true;
        for (k, &(x, y)) in v.iter().enumerate() {
            if !(x.is_finite() && y.is_finite() && x.abs() <= POSITION.1 && y.abs() <= POSITION.1) {
                c.fail(format!("{path}[{k}]"), format!("must be finite and within {} m, got ({x}, {y})", POSITION.1));
                ok = false;
            }
        }
        ok
    };
    let walls = match &arena.walls {
        Some(WallsSpec::Box(w, h)) => {
            c.positive_within("arena.walls.0", *w, POSITION);
            c.positive_within("arena.walls.1", *h, POSITION);
            (w.is_finite() && h.is_finite() && *w > 0.0 && *h > 0.0)
                .then(|| arena.walls.as_ref().expect("some").vertices())
        }
        Some(WallsSpec::Polygon(v)) => {
            polygon_ok(c, "arena.walls", v).then(|| arena.walls.as_ref().expect("some").vertices())
        }
        None => None,
    };
    let mut obstacles = Vec::new();
    for (i, o) in arena.obstacles.iter().enumerate() {
        let p = format!("arena.obstacles[{i}]");
        let ok = match o {
            ObstacleSpec::Circle { center, radius } => {
                c.within(format!("{p}.center.0"), center.0, POSITION);
                c.within(format!("{p}.center.1"), center.1, POSITION);
                c.positive_within(format!("{p}.radius"), *radius, SHAPE);
                center.0.is_finite() && center.1.is_finite() && radius.is_finite() && *radius > 0.0
            }
            ObstacleSpec::Box { center, size, angle_deg } => {
                c.within(format!("{p}.center.0"), center.0, POSITION);
                c.within(format!("{p}.center.1"), center.1, POSITION);
                c.positive_within(format!("{p}.size.0"), size.0, SHAPE);
                c.positive_within(format!("{p}.size.1"), size.1, SHAPE);
                c.within(format!("{p}.angle_deg"), *angle_deg, ANGLE_DEG);
                [center.0, center.1, size.0, size.1, *angle_deg].iter().all(|v| v.is_finite())
                    && size.0 > 0.0
                    && size.1 > 0.0
            }
            ObstacleSpec::Polygon(v) => {
                let ok = polygon_ok(c, &p, v);
                // rapier's collider is the convex hull: the outline must be it.
                let n = v.len();
                let turns: Vec<f64> = (0..n)
                    .map(|k| {
                        let (a, b, q) = (v[k], v[(k + 1) % n], v[(k + 2) % n]);
                        (b.0 - a.0) * (q.1 - b.1) - (b.1 - a.1) * (q.0 - b.0)
                    })
                    .collect();
                let convex = turns.iter().all(|t| *t > 1e-12) || turns.iter().all(|t| *t < -1e-12);
                if ok && !convex {
                    c.fail(
                        p.clone(),
                        "must be convex, with no three vertices in a line (its collider is the convex hull)",
                    );
                }
                ok && convex
            }
        };
        if ok {
            obstacles.push((i, o));
        }
    }
    // Every robot's body at its start inside the walls and clear of every obstacle: its
    // centre's distance to the outline against its radius (inside an obstacle the depth adds):
    // a disc against a shape, exact.
    let edge_distance = |v: &[DVec2], p: DVec2| nearest_on_outline(v, p).1;
    for (i, (centre, radius)) in team.discs().into_iter().enumerate() {
        let r = radius.unwrap_or(0.0);
        if let Some(w) = &walls {
            let d = edge_distance(w, centre);
            let beyond = if inside_polygon(w, centre) { r - d } else { r + d };
            if beyond > 0.0 {
                c.fail(format!("robots[{i}]"), format!("its body starts beyond the walls, by {beyond:.4} m"));
            }
        }
        let Some(radius) = radius else { continue };
        for &(k, o) in &obstacles {
            let depth = match o {
                ObstacleSpec::Circle { center, radius: r } => {
                    r + radius - (centre - DVec2::new(center.0, center.1)).length()
                }
                _ => {
                    let d = edge_distance(&o.vertices(), centre);
                    if o.contains(centre) { radius + d } else { radius - d }
                }
            };
            if depth > 0.0 {
                c.fail(format!("robots[{i}]"), format!("its body starts on arena.obstacles[{k}], by {depth:.4} m"));
            }
        }
    }
    // The load's outline at its starting pose: inside the walls, clear of every obstacle,
    // shape against shape (an edge crossing counts, not only a vertex inside the other).
    let Some(outline) = outline else { return };
    let load = load_region(team, outline);
    if let Some(w) = &walls
        && let Some(v) = load.escape(w)
    {
        c.fail(
            "arena.walls",
            format!("the load's outline at its start reaches outside them, at ({:.4}, {:.4}) m", v.x, v.y),
        );
    }
    for (i, o) in obstacles {
        if let Some(v) = load.overlap(&o.region()) {
            c.fail(
                format!("arena.obstacles[{i}]"),
                format!("overlaps the load at its start, at ({:.4}, {:.4}) m", v.x, v.y),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(c: DVec2, half: f64) -> Region {
        Region::Polygon(vec![
            c + DVec2::new(-half, -half),
            c + DVec2::new(half, -half),
            c + DVec2::new(half, half),
            c + DVec2::new(-half, half),
        ])
    }

    #[test]
    fn shapes_overlap_when_their_edges_cross_with_no_vertex_inside() {
        // A thin bar through a square: no vertex of either lies inside the other.
        let bar = Region::Polygon(vec![
            DVec2::new(-5.0, -0.01),
            DVec2::new(5.0, -0.01),
            DVec2::new(5.0, 0.01),
            DVec2::new(-5.0, 0.01),
        ]);
        let load = square(DVec2::ZERO, 1.0);
        let p = load.overlap(&bar).expect("they cross");
        assert!(p.x.abs() <= 1.0 + 1e-12 && p.y.abs() <= 0.01 + 1e-12, "{p}");
        assert_eq!(bar.overlap(&square(DVec2::new(0.0, 2.0), 0.5)), None);
        // One inside the other, no edge crossing: found by containment.
        assert!(load.overlap(&square(DVec2::ZERO, 0.1)).is_some());
        assert!(square(DVec2::ZERO, 0.1).overlap(&load).is_some());
        // Discs: against a polygon by distance to its outline, and against each other.
        assert_eq!(load.overlap(&Region::Disc(DVec2::new(1.2, 0.0), 0.19)), None);
        assert_eq!(load.overlap(&Region::Disc(DVec2::new(1.2, 0.0), 0.21)), Some(DVec2::new(1.0, 0.0)));
        assert_eq!(Region::Disc(DVec2::ZERO, 1.0).overlap(&Region::Disc(DVec2::new(2.5, 0.0), 1.4)), None);
        assert!(Region::Disc(DVec2::ZERO, 1.0).overlap(&Region::Disc(DVec2::new(2.5, 0.0), 1.6)).is_some());
    }

    #[test]
    fn a_shape_escapes_walls_through_a_slot_between_its_vertices() {
        // Walls with a slot reaching up into a square whose four vertices are all inside.
        let walls = vec![
            DVec2::new(-3.0, -3.0),
            DVec2::new(-0.05, -3.0),
            DVec2::new(-0.05, 0.0),
            DVec2::new(0.05, 0.0),
            DVec2::new(0.05, -3.0),
            DVec2::new(3.0, -3.0),
            DVec2::new(3.0, 3.0),
            DVec2::new(-3.0, 3.0),
        ];
        let load = square(DVec2::ZERO, 1.0);
        if let Region::Polygon(v) = &load {
            assert!(v.iter().all(|&p| inside_polygon(&walls, p)));
        }
        let p = load.escape(&walls).expect("the slot cuts the load");
        assert!((p.y + 1.0).abs() < 1e-12 && p.x.abs() <= 0.05 + 1e-12, "{p}");
        assert_eq!(square(DVec2::new(0.0, 1.5), 1.0).escape(&walls), None);
        assert_eq!(Region::Disc(DVec2::new(0.0, 1.0), 0.9).escape(&walls), None);
        assert!(Region::Disc(DVec2::new(0.0, 1.0), 1.1).escape(&walls).is_some());
        assert!(Region::Disc(DVec2::new(9.0, 0.0), 0.1).escape(&walls).is_some());
    }

    #[test]
    fn segments_meet_at_their_crossing_and_collinear_overlaps_count() {
        let c =
            segment_crossing(DVec2::new(0.0, 0.0), DVec2::new(2.0, 2.0), DVec2::new(0.0, 2.0), DVec2::new(2.0, 0.0));
        assert_eq!(c, Some(DVec2::new(1.0, 1.0)));
        assert_eq!(segment_crossing(DVec2::ZERO, DVec2::X, DVec2::new(0.0, 1.0), DVec2::new(1.0, 1.0)), None);
        assert!(segment_crossing(DVec2::ZERO, DVec2::new(2.0, 0.0), DVec2::X, DVec2::new(3.0, 0.0)).is_some());
        assert_eq!(segment_crossing(DVec2::ZERO, DVec2::X, DVec2::new(2.0, 0.0), DVec2::new(3.0, 0.0)), None);
        // A segment of no length meets another only on it, not anywhere in its bounding box.
        let p = DVec2::new(0.5, 0.1);
        assert_eq!(segment_crossing(p, p, DVec2::ZERO, DVec2::ONE), None);
        assert_eq!(
            segment_crossing(DVec2::splat(0.5), DVec2::splat(0.5), DVec2::ZERO, DVec2::ONE),
            Some(DVec2::splat(0.5))
        );
        assert_eq!(segment_crossing(DVec2::ZERO, DVec2::X, DVec2::new(0.0, 1.0), DVec2::new(1.0, 1.0)), None);
    }
}
