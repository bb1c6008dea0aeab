//! The robots' spec: what each robot of a team is (its kind, its grip on the load, its mass,
//! its body and drive, its role), scene syntax `robots: [...]`, and its validation.

use crate::sim::events::spec::{EventSpec, TimedEvent};
use crate::sim::physics::Polygon;
use crate::sim::physics::load::{ATTACH_TOLERANCE_M, LoadSpec};
use crate::sim::spec::{Check, ranges};
use bevy::math::DVec2;
use serde::{Deserialize, Serialize};

/// A team on its load: what the laws' checks and defaults, the mass properties and the start
/// checks read of a scene (not the whole scene).
#[derive(Clone, Copy, Debug)]
pub struct Team<'a> {
    /// The load the team holds.
    pub load: &'a LoadSpec,
    /// The robots, in index order.
    pub robots: &'a [RobotSpec],
    /// The scene's timeline (which robots let go: see [`Team::own_body`]).
    pub events: &'a [TimedEvent],
}

impl Team<'_> {
    /// Whether robot `i` is a body of its own rather than part of the load's compound body: a
    /// differential-drive robot, a compliant grasp (a spring), and a rigid point mass that can
    /// let go (its grasp can break, or a `Release` event names it), held by a rigid joint (LinX
    /// and LinY locked) that can open.
    pub fn own_body(&self, i: usize) -> bool {
        let r = &self.robots[i];
        r.kind == RobotKind::DiffDrive
            || r.is_free()
            || r.grasp != GraspSpec::Rigid
            || r.breaks_at_n.is_some()
            || self.events.iter().any(|e| matches!(e.event, EventSpec::Release { robot } if robot == i))
    }

    /// Whether robot `i` is held by a rapier joint (whose solver needs iterations): every robot
    /// of its own body with a rigid grasp, and a compliant differential-drive robot on a fixed
    /// arm (its yaw is locked; a compliant grasp's spring is not a joint).
    pub fn jointed(&self, i: usize) -> bool {
        let r = &self.robots[i];
        if r.is_free() {
            return false;
        }
        match r.grasp {
            GraspSpec::Rigid => self.own_body(i),
            GraspSpec::Compliant { .. } => r.kind == RobotKind::DiffDrive && !r.drive.unwrap_or_default().arm_yaw,
        }
    }

    /// The team's kind (validation makes every robot the same kind; a team of none counts as
    /// point masses).
    pub fn kind(&self) -> RobotKind {
        self.robots.first().map(|r| r.kind).unwrap_or(RobotKind::PointMass)
    }

    /// Every robot's body at the start: its centre in the world (m) and its radius (m;
    /// `None`: a point). A free robot sits at its `start`; a point mass at its grip; a differential-drive robot's centre is
    /// `arm_length` behind its grip along its heading.
    pub fn discs(&self) -> Vec<(DVec2, Option<f64>)> {
        let theta = self.load.pose.theta_deg.to_radians();
        let p0 = DVec2::new(self.load.pose.x, self.load.pose.y);
        self.robots
            .iter()
            .map(|s| {
                if let Some(start) = s.start {
                    let r = match s.kind {
                        RobotKind::PointMass => s.radius,
                        RobotKind::DiffDrive => Some(s.drive.unwrap_or_default().body_radius),
                    };
                    return (DVec2::new(start.x, start.y), r);
                }
                let (x, y) = s.grip();
                let grip = p0 + DVec2::from_angle(theta).rotate(DVec2::new(x, y));
                match s.kind {
                    RobotKind::PointMass => (grip, s.radius),
                    RobotKind::DiffDrive => {
                        let d = s.drive.unwrap_or_default();
                        let heading = s.heading_deg.map(f64::to_radians).unwrap_or(theta);
                        (grip - DVec2::from_angle(heading) * d.arm_length, Some(d.body_radius))
                    }
                }
            })
            .collect()
    }
}

/// One robot of the team.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// What kind of robot this is.
    pub kind: RobotKind,
    /// Where it grasps the load: its attachment point `r_i^B` in the load frame, m. Exclusive
    /// with `start`: a robot is either attached (`attach`) or free (`start`); one is required.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attach: Option<(f64, f64)>,
    /// A free robot (no grasp, it pushes the load with its body, `crate::sim::grasp`): where
    /// its centre starts and its heading, world frame (m, m, deg). Exclusive with `attach`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<StartSpec>,
    /// Mass `m_i`, kg.
    pub mass: f64,
    /// `PointMass` only (required): largest force it can apply, N (the command's norm is
    /// clamped to it).
    #[serde(default)]
    pub max_force: Option<f64>,
    /// `DiffDrive` only: initial heading, degrees counter-clockwise from the world x axis
    /// (default: the load's orientation).
    #[serde(default)]
    pub heading_deg: Option<f64>,
    /// `DiffDrive` only: its wheels, body and arm (default: a Pheeno, see [`DiffDriveSpec`]).
    #[serde(default)]
    pub drive: Option<DiffDriveSpec>,
    /// Its role in a `LeaderFollower` team (default `Leader`; other laws ignore it).
    #[serde(default)]
    pub role: Role,
    /// `PointMass` only: the radius of its body, a disc at its attachment point that collides
    /// with the arena and the other robots, m (default none: a point, as in the paper). A
    /// `DiffDrive` robot is always a disc of its `drive.body_radius`.
    #[serde(default)]
    pub radius: Option<f64>,
    /// How it holds the load (default `Rigid`, the paper's grasp): see [`GraspSpec`].
    #[serde(default)]
    pub grasp: GraspSpec,
    /// The grasp breaks at the first step the force it transmits to the load exceeds this, N
    /// (default `None`: never); the robot is free from then on.
    #[serde(default)]
    pub breaks_at_n: Option<f64>,
    /// Errors of its grip-force sensor (default `None`: it reads the grip force exactly).
    #[serde(default)]
    pub grip_sensor: Option<GripSensorSpec>,
}

/// Where a free robot starts, scene syntax `start: (x: -1.0, y: 0.6, heading_deg: -20.0)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    /// Its centre, world frame, m.
    pub x: f64,
    /// m
    pub y: f64,
    /// Its heading, degrees counter-clockwise from the world x axis (default 0).
    #[serde(default)]
    pub heading_deg: f64,
}

/// The errors of a robot's grip-force sensor, scene syntax
/// `grip_sensor: Some((noise_n: 0.005, bias_n: (0.002, 0.0)))`: each reading is the grip force
/// plus the bias plus white noise on each axis (world frame), from the robot's own random
/// stream (seeded by `sim.seed` and its index).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripSensorSpec {
    /// The white noise's standard deviation on each axis, N.
    pub noise_n: f64,
    /// A constant error, world frame, N.
    pub bias_n: (f64, f64),
}

/// How a robot holds the load, scene syntax `grasp: Rigid` or
/// `grasp: Compliant(stiffness: 400.0, damping: 4.0)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum GraspSpec {
    /// Rigid (eq. 3): a point mass is part of the load's compound body, a differential-drive
    /// robot is pinned to it by its arm's joint.
    #[default]
    Rigid,
    /// A spring-damper between the robot's grip and its point on the load, isotropic in the
    /// plane, of rest length zero: the force on the load is `k d + c d'`, `d` the grip's
    /// offset from its point on the load. A point mass becomes a body of its own; a
    /// differential-drive robot's arm keeps its yaw pin, whose point becomes compliant.
    Compliant {
        /// `k`, N/m.
        stiffness: f64,
        /// `c`, N s/m.
        damping: f64,
    },
}

impl RobotSpec {
    /// Its attachment point in the load frame, m: `attach`, or the load's CG `(0, 0)` for a
    /// free robot (which holds nothing: every use of the point is for robots that hold).
    pub fn grip(&self) -> (f64, f64) {
        self.attach.unwrap_or((0.0, 0.0))
    }

    /// Whether it starts free (`start`), holding nothing.
    pub fn is_free(&self) -> bool {
        self.start.is_some()
    }

    /// The largest force of a point-mass robot, N (validation requires it of every
    /// point-mass robot; 0 for a robot without one: it cannot push).
    pub fn max_force_n(&self) -> f64 {
        self.max_force.unwrap_or(0.0)
    }
}

/// The robot kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum RobotKind {
    /// A point mass rigidly attached to the load (paper Sec. III), applying a planar force
    /// at its attachment point.
    PointMass,
    /// A differential-drive robot with an arm (the paper's Pheeno, Sec. VI-B): its own body
    /// on two driven wheels, holding the load with a gripper at the end of an arm that yaws
    /// about the robot's centre.
    DiffDrive,
}

impl RobotKind {
    /// The name used in scene files and outputs.
    pub fn name(self) -> &'static str {
        match self {
            RobotKind::PointMass => "PointMass",
            RobotKind::DiffDrive => "DiffDrive",
        }
    }
}

/// A differential-drive robot's wheels, body and arm. Every field has a default, those of a
/// Pheeno-sized robot: its 12.7 cm round body, 3.2 cm wheels about 10 cm apart and a
/// gripper about 10 cm ahead of its centre follow the Pheeno's published size (Wilson et
/// al., "Pheeno, a versatile swarm robotic research and education platform", IEEE RA-L
/// 2016); the wheel inertia, damping, motor torque and tyre friction are assumptions of this
/// project, chosen to give a wheel time constant near 0.1 s, a top speed near 0.3 m/s and a
/// motor too weak to spin its wheels on the ground.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiffDriveSpec {
    /// Radius of the round body, m.
    pub body_radius: f64,
    /// Yaw inertia of the body about its centre, kg m² (default: a uniform disc, `m R^2 / 2`).
    pub inertia: Option<f64>,
    /// Wheel radius `r`, m.
    pub wheel_radius: f64,
    /// Distance between the wheels' contact points `L`, m.
    pub track_width: f64,
    /// Inertia of one wheel with its gearing, seen at the wheel `I_w`, kg m².
    pub wheel_inertia: f64,
    /// Viscous damping of one wheel `K`, N m s/rad.
    pub damping: f64,
    /// Largest motor torque on one wheel, N m.
    pub max_torque: f64,
    /// Tyre friction coefficient `mu`.
    pub friction: f64,
    /// Distance from the robot's centre to its gripper, m.
    pub arm_length: f64,
    /// Whether the arm yaws freely about the robot's centre (`false`: a rigid, no-yaw arm).
    pub arm_yaw: bool,
}

impl Default for DiffDriveSpec {
    fn default() -> Self {
        DiffDriveSpec {
            body_radius: 0.0635,
            inertia: None,
            wheel_radius: 0.016,
            track_width: 0.1,
            wheel_inertia: 2e-6,
            damping: 5e-4,
            max_torque: 0.01,
            friction: 0.8,
            arm_length: 0.1,
            arm_yaw: true,
        }
    }
}

/// What a robot is in a leader–follower team (a robot field, `role`, default `Leader`; a law
/// that reads no roles refuses a `Follower`: see `ControllerSpec::reads_roles`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Role {
    /// Knows the command and runs the leaders' law.
    #[default]
    Leader,
    /// Knows nothing of the command; pushes along its own velocity.
    Follower,
}

/// What the robots' checks need to know of the law they run: whether it reads roles, and
/// its name in the scene.
#[derive(Debug, Clone, Copy)]
pub struct RolesReader<'a> {
    /// Whether the law reads `role`.
    pub reads_roles: bool,
    /// Its variant as the scene writes it (`SlidingMode`).
    pub variant: &'a str,
}

/// Checks `robots: [...]` on the load (its outline, when usable, for the attachment points):
/// the team's size, each robot's kind (one for the team), mass, force limit or drive, body,
/// role (`law` must read roles for a `Follower`) and grip.
pub fn validate(c: &mut Check, team: Team<'_>, outline: Option<&Polygon>, law: RolesReader<'_>) {
    use ranges::*;
    if team.robots.is_empty() {
        c.fail("robots", "must list at least one robot, got none");
    }
    if team.robots.len() > MAX_ROBOTS {
        c.fail("robots", format!("at most {MAX_ROBOTS} robots, got {}", team.robots.len()));
    }
    let kind = team.kind();
    for (i, r) in team.robots.iter().enumerate() {
        c.positive_within(format!("robots[{i}].mass"), r.mass, MASS);
        if r.kind != kind {
            c.fail(
                format!("robots[{i}].kind"),
                format!("every robot of a team is of one kind (robots[0] is {}), got {}", kind.name(), r.kind.name()),
            );
        }
        if let Some(radius) = r.radius {
            if r.kind == RobotKind::PointMass {
                c.positive_within(format!("robots[{i}].radius"), radius, ROBOT_SIZE);
            } else {
                c.fail(format!("robots[{i}].radius"), "a DiffDrive robot's body is its drive.body_radius");
            }
        }
        match r.kind {
            RobotKind::PointMass => {
                match r.max_force {
                    Some(f) => c.positive_within(format!("robots[{i}].max_force"), f, FORCE),
                    None => c.fail(format!("robots[{i}].max_force"), "required for a PointMass robot"),
                }
                if r.heading_deg.is_some() {
                    c.fail(format!("robots[{i}].heading_deg"), "only a DiffDrive robot has a heading of its own");
                }
                if r.drive.is_some() {
                    c.fail(format!("robots[{i}].drive"), "only a DiffDrive robot has a drive");
                }
            }
            RobotKind::DiffDrive => {
                if r.max_force.is_some() {
                    c.fail(
                        format!("robots[{i}].max_force"),
                        "not used by a DiffDrive robot (its limit is drive.max_torque)",
                    );
                }
                if let Some(h) = r.heading_deg {
                    c.within(format!("robots[{i}].heading_deg"), h, ANGLE_DEG);
                }
                let d = r.drive.unwrap_or_default();
                let p = |f: &str| format!("robots[{i}].drive.{f}");
                c.positive_within(p("body_radius"), d.body_radius, ROBOT_SIZE);
                if let Some(j) = d.inertia {
                    c.positive_within(p("inertia"), j, INERTIA);
                }
                c.positive_within(p("wheel_radius"), d.wheel_radius, ROBOT_SIZE);
                c.positive_within(p("track_width"), d.track_width, ROBOT_SIZE);
                c.positive_within(p("wheel_inertia"), d.wheel_inertia, WHEEL_INERTIA);
                c.positive_within(p("damping"), d.damping, DAMPING);
                c.positive_within(p("max_torque"), d.max_torque, TORQUE);
                c.positive_within(p("friction"), d.friction, FRICTION);
                c.non_negative_within(p("arm_length"), d.arm_length, ARM);
            }
        }
        if r.role == Role::Follower && !law.reads_roles {
            c.fail(
                format!("robots[{i}].role"),
                format!(
                    "Follower is read only by the LeaderFollower and IntentFollower laws (and custom laws that say they read roles); under {} every robot runs the law (remove the role, or run a leader-follower law)",
                    law.variant
                ),
            );
        }
        if let GraspSpec::Compliant { stiffness, damping } = r.grasp {
            c.positive_within(format!("robots[{i}].grasp.stiffness"), stiffness, STIFFNESS);
            c.non_negative_within(format!("robots[{i}].grasp.damping"), damping, GRASP_DAMPING);
        }
        if let Some(f) = r.breaks_at_n {
            c.positive_within(format!("robots[{i}].breaks_at_n"), f, FORCE);
        }
        if let Some(g) = r.grip_sensor {
            c.non_negative_within(format!("robots[{i}].grip_sensor.noise_n"), g.noise_n, (0.0, FORCE.1, "N"));
            c.within(format!("robots[{i}].grip_sensor.bias_n.0"), g.bias_n.0, (-FORCE.1, FORCE.1, "N"));
            c.within(format!("robots[{i}].grip_sensor.bias_n.1"), g.bias_n.1, (-FORCE.1, FORCE.1, "N"));
        }
        match (r.attach, r.start) {
            (Some(_), Some(_)) => c.fail(
                format!("robots[{i}].start"),
                "attach and start are exclusive: an attached robot grasps the load at attach, a free one starts at start (give one)",
            ),
            (None, None) => c.fail(
                format!("robots[{i}].attach"),
                "required (or start, for a free robot that pushes the load with its body)",
            ),
            (None, Some(s)) => {
                c.within(format!("robots[{i}].start.x"), s.x, POSITION);
                c.within(format!("robots[{i}].start.y"), s.y, POSITION);
                c.within(format!("robots[{i}].start.heading_deg"), s.heading_deg, ANGLE_DEG);
                if r.heading_deg.is_some() {
                    c.fail(format!("robots[{i}].heading_deg"), "a free robot's heading is its start.heading_deg");
                }
                if r.kind == RobotKind::PointMass && r.radius.is_none() {
                    c.fail(format!("robots[{i}].radius"), "required for a free PointMass robot (its body, a disc)");
                }
                if r.grasp != GraspSpec::Rigid {
                    c.fail(format!("robots[{i}].grasp"), "a free robot holds nothing: it has no grasp");
                }
                if r.breaks_at_n.is_some() {
                    c.fail(format!("robots[{i}].breaks_at_n"), "a free robot holds nothing: it has no grasp to break");
                }
                if let Some(e) = team.events.iter().find(|e| {
                    matches!(e.event, EventSpec::Release { robot } | EventSpec::Grasp { robot } if robot == i)
                }) {
                    c.fail(
                        format!("robots[{i}].start"),
                        format!("a free robot has no grasp to let go or take hold of, but an event at {} s names it", e.at),
                    );
                }
            }
            (Some(_), None) => {}
        }
        let Some((x, y)) = r.attach else { continue };
        if !(x.is_finite() && y.is_finite()) {
            c.fail(format!("robots[{i}].attach"), format!("must be finite, got ({x}, {y})"));
        } else if let Some(poly) = outline {
            let inside = crate::sim::physics::load::inside(team.load, poly, (x, y));
            if !inside {
                c.fail(
                    format!("robots[{i}].attach"),
                    format!("({x}, {y}) m lies outside the load's shape (by more than {ATTACH_TOLERANCE_M} m)"),
                );
            }
        }
    }
}

/// The largest `2 dt c / mu + dt^2 k / mu` a compliant grasp may have: half the bound past which
/// the explicit step of its spring-damper grows without end (4, for a mass `mu` on a spring
/// stepped as rapier steps bodies, symplectic Euler; `crate::sim::grasp`).
pub const SPRING_STEP_LIMIT: f64 = 2.0;

/// Every compliant grasp is resolved by the step `dt` (s): `2 dt c / mu + dt^2 k / mu` below
/// [`SPRING_STEP_LIMIT`], `mu` the robot's mass with the load's own at its grip, the lightest the
/// spring can meet (`1 / (1 / m_o + |r|^2 / I_o)`, the load alone about its CG, `r` the grip in
/// its frame); and the springs together (the compliant robots moving as one against the load with
/// its rigidly held robots, on the sum of the springs) stay below the stability bound itself, 4.
pub fn validate_springs(c: &mut Check, team: Team<'_>, dt: f64) {
    let (m_o, i_o) = (team.load.mass, team.load.inertia());
    if !(dt > 0.0 && m_o > 0.0 && i_o > 0.0 && dt.is_finite()) {
        return;
    }
    for (i, r) in team.robots.iter().enumerate() {
        let GraspSpec::Compliant { stiffness: k, damping: damp } = r.grasp else { continue };
        let grip = DVec2::from(r.grip()).length_squared();
        let load = 1.0 / (1.0 / m_o + grip / i_o);
        let mu = r.mass * load / (r.mass + load);
        let stiff = 2.0 * dt * damp / mu + dt * dt * k / mu;
        if mu > 0.0 && stiff.is_finite() && stiff >= SPRING_STEP_LIMIT {
            c.fail(
                format!("robots[{i}].grasp"),
                format!(
                    "a spring of {k} N/m and {damp} N s/m on this robot ({} kg; {mu:.4} kg with the load at its grip) is too stiff for sim.dt = {dt} s: 2 dt c / mu + dt^2 k / mu = {stiff:.3} must stay below {SPRING_STEP_LIMIT} (use a smaller dt, a softer or less damped grasp, or Rigid)",
                    r.mass
                ),
            );
        }
    }
    // The springs together: the compliant robots moving as one against the load (its mass with
    // the rigidly held robots'), on the sum of their springs. This mode must be stable: below the
    // bound itself, 4.
    let (mut m, mut k, mut damp) = (0.0, 0.0, 0.0);
    for r in team.robots {
        if let GraspSpec::Compliant { stiffness, damping } = r.grasp {
            (m, k, damp) = (m + r.mass, k + stiffness, damp + damping);
        }
    }
    let body = m_o + team.robots.iter().filter(|r| r.grasp == GraspSpec::Rigid).map(|r| r.mass).sum::<f64>();
    let mu = m * body / (m + body);
    let together = 2.0 * dt * damp / mu + dt * dt * k / mu;
    if m > 0.0 && together.is_finite() && together >= 2.0 * SPRING_STEP_LIMIT {
        c.fail(
            "robots",
            format!(
                "the compliant grasps together ({k} N/m and {damp} N s/m on {m} kg of robots against {body} kg) are too stiff for sim.dt = {dt} s: 2 dt c / mu + dt^2 k / mu = {together:.3} must stay below {} (use a smaller dt, softer or less damped grasps)",
                2.0 * SPRING_STEP_LIMIT
            ),
        );
    }
}

/// No two robots' bodies overlap at the start (pairs found by a sweep along x).
pub fn validate_overlaps(c: &mut Check, team: Team<'_>) {
    let discs = team.discs();
    if discs.iter().any(|(p, r)| !(p.is_finite() && r.is_none_or(|r| r.is_finite() && r > 0.0))) {
        return;
    }
    let widest = discs.iter().filter_map(|d| d.1).fold(0.0, f64::max);
    let mut order: Vec<usize> = (0..discs.len()).filter(|&i| discs[i].1.is_some()).collect();
    order.sort_by(|&a, &b| discs[a].0.x.total_cmp(&discs[b].0.x));
    let mut reported = 0;
    for (k, &a) in order.iter().enumerate() {
        let (pa, ra) = (discs[a].0, discs[a].1.unwrap_or(0.0));
        for &b in &order[k + 1..] {
            let (pb, rb) = (discs[b].0, discs[b].1.unwrap_or(0.0));
            if pb.x - pa.x > ra + widest {
                break;
            }
            let overlap = ra + rb - (pa - pb).length();
            if overlap > 0.0 && reported < 10 {
                let (i, j) = (a.min(b), a.max(b));
                c.fail(
                    format!("robots[{j}]"),
                    format!("its body overlaps robots[{i}]'s by {overlap:.4} m at the start"),
                );
                reported += 1;
            }
        }
    }
}

/// Test fixtures of the domains below the scene files.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::*;
    use crate::sim::physics::{PoseSpec, ShapeSpec};

    /// The paper's point-mass team (Sec. VI-A) on its load, as `scenes/paper_point_mass.ron`
    /// gives it.
    pub fn paper() -> (LoadSpec, Vec<RobotSpec>) {
        let load = LoadSpec {
            shape: ShapeSpec::Polygon(vec![(-0.9, -0.6), (1.1, -0.5), (1.0, 0.4), (0.2, 0.9), (-0.8, 0.6)]),
            mass: 1.0,
            inertia: Some(0.33),
            pose: PoseSpec::default(),
            drag: None,
            ground_friction: None,
        };
        let robots = [(0.9, -0.3), (0.45, 0.6), (-0.6, 0.45), (-0.75, -0.4), (0.15, -0.5)]
            .into_iter()
            .map(|attach| RobotSpec {
                kind: RobotKind::PointMass,
                attach: Some(attach),
                start: None,
                mass: 0.1,
                max_force: Some(0.1),
                heading_deg: None,
                drive: None,
                role: Role::Leader,
                radius: None,
                grasp: GraspSpec::Rigid,
                breaks_at_n: None,
                grip_sensor: None,
            })
            .collect();
        (load, robots)
    }
}
