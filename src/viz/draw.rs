//! What the window draws with gizmos: a metric grid and scale bar, the desired path and
//! target direction, the load's outline and heading, each robot's force arrow, the trails,
//! the grasps (grip forces, compliant springs, free robots, broken grasps), a goal with the robots
//! that push and what their cameras see, and a push on the load.

use super::state::{Drag, Host, VizState, WorldCamera};
use crate::sim::control::{ForceCommand, ForceLimit};
use crate::sim::robot::{Actuator, Attachment, DiffDrive, Robot, RobotKinematics, WheelTorques};
use bevy::math::DVec2;
use bevy::prelude::*;

/// Background, light so that the panel (dark) stands out.
pub const BACKGROUND: Color = Color::srgb(0.96, 0.96, 0.94);
/// The load's fill.
pub const LOAD_FILL: Color = Color::srgb(0.78, 0.84, 0.92);
/// The load's outline.
pub const LOAD_EDGE: Color = Color::srgb(0.20, 0.30, 0.45);
/// The load's CG marker and heading line.
pub const CG_COLOR: Color = Color::srgb(0.0, 0.0, 0.0);
/// A robot whose actuator has failed.
pub const DISABLED: Color = Color::srgb(0.6, 0.6, 0.6);
const GRID: Color = Color::srgba(0.0, 0.0, 0.0, 0.08);
const PATH: Color = Color::srgb(0.85, 0.2, 0.2);
const PUSH: Color = Color::srgb(0.9, 0.1, 0.6);
/// A robot's estimated heading (drawn beside its true heading, black).
pub const ESTIMATE: Color = Color::srgb(1.0, 0.45, 0.0);

/// One colour per robot, the same in the world and in the plots.
#[derive(Resource)]
pub struct Palette(pub Vec<Color>);

impl Default for Palette {
    fn default() -> Self {
        // Tableau 10 without its grey (grey is for failed robots).
        let rgb: [(u8, u8, u8); 9] = [
            (31, 119, 180),
            (255, 127, 14),
            (44, 160, 44),
            (214, 39, 40),
            (148, 103, 189),
            (140, 86, 75),
            (227, 119, 194),
            (188, 189, 34),
            (23, 190, 207),
        ];
        Palette(rgb.iter().map(|&(r, g, b)| Color::srgb_u8(r, g, b)).collect())
    }
}

impl Palette {
    /// Robot `i`'s colour.
    pub fn robot(&self, i: usize) -> Color {
        self.0[i % self.0.len()]
    }
}

/// The goal a pushed load is taken to, and what the cameras see.
const GOAL: Color = Color::srgb(0.15, 0.6, 0.25);
/// A robot that pushes now.
const PUSHING: Color = Color::srgb(0.85, 0.15, 0.15);

/// A grip force on the load, and a compliant grasp's spring.
const GRIP: Color = Color::srgb(0.15, 0.15, 0.15);
/// Length of a grip-force arrow per newton, m/N.
const GRIP_M_PER_N: f64 = 2.0;
/// A contact.
const CONTACT: Color = Color::srgb(0.9, 0.1, 0.1);
/// Walls and obstacles.
const ARENA: Color = Color::srgb(0.35, 0.35, 0.35);
/// A radio link whose last message got through.
const RADIO_OK: Color = Color::srgba(0.1, 0.6, 0.2, 0.6);
/// A radio link whose last message was lost.
const RADIO_LOST: Color = Color::srgba(0.85, 0.1, 0.1, 0.6);

/// Draws the frame's gizmos.
pub fn draw_world(
    mut gizmos: Gizmos,
    mut host: NonSendMut<Host>,
    mut state: ResMut<VizState>,
    palette: Res<Palette>,
    camera: Single<(&Camera, &GlobalTransform), With<WorldCamera>>,
) {
    let (camera, camera_transform) = *camera;
    let Some(view) = camera.logical_viewport_rect() else {
        return;
    };
    let corner = |p: Vec2| camera.viewport_to_world_2d(camera_transform, p).unwrap_or(Vec2::ZERO);
    let (a, b) = (corner(Vec2::new(0.0, view.height())), corner(Vec2::new(view.width(), 0.0)));
    let (lo, hi) = (a.min(b), a.max(b));

    // Grid: 1 m, 0.1 m or 10 m lines, whichever gives 5 to 50 lines across.
    let span = (hi.x - lo.x).max(1e-6);
    let step = 10f32.powf((span / 10.0).log10().round());
    state.grid_m = step;
    let mut x = (lo.x / step).floor() * step;
    while x <= hi.x {
        gizmos.line_2d(Vec2::new(x, lo.y), Vec2::new(x, hi.y), GRID);
        x += step;
    }
    let mut y = (lo.y / step).floor() * step;
    while y <= hi.y {
        gizmos.line_2d(Vec2::new(lo.x, y), Vec2::new(hi.x, y), GRID);
        y += step;
    }
    // Scale bar, one grid step, bottom left.
    let m = 20.0 / state.px_per_m;
    let bar0 = Vec2::new(lo.x + m, lo.y + m);
    gizmos.line_2d(bar0, bar0 + Vec2::X * step, Color::BLACK);
    gizmos.line_2d(bar0, bar0 + Vec2::Y * 4.0 / state.px_per_m, Color::BLACK);
    gizmos.line_2d(bar0 + Vec2::X * step, bar0 + Vec2::new(step, 4.0 / state.px_per_m), Color::BLACK);

    let scene = host.0.sim.scene().clone();
    let start = DVec2::new(scene.load.pose.x, scene.load.pose.y);
    let dir = DVec2::from_angle(state.broadcast.direction_deg.to_radians());
    // Desired path: dashed, through the start along the target direction.
    let far = (hi - lo).length() as f64 + (host.0.load().position - start).length();
    let dash = 8.0 * step as f64 / 10.0 / 2.0;
    let mut s = -far;
    while s < far {
        gizmos.line_2d((start + dir * s).as_vec2(), (start + dir * (s + dash)).as_vec2(), PATH);
        s += 2.0 * dash;
    }
    gizmos.arrow_2d(start.as_vec2(), (start + dir * 0.5).as_vec2(), PATH);

    // The supervisor's waypoints and the path through them from the load's start.
    let world = host.0.sim.app.world_mut();
    let mut supervisors = world.query::<&crate::sim::supervisor::Supervisor>();
    if let Some(sup) = supervisors.iter(world).next() {
        let mut route = vec![start.as_vec2()];
        route.extend(sup.points.iter().map(|p| p.as_vec2()));
        gizmos.linestrip_2d(route, PATH.with_alpha(0.6));
        for (k, p) in sup.points.iter().enumerate() {
            let colour = if k < sup.current { PATH.with_alpha(0.4) } else { PATH };
            gizmos.circle_2d(p.as_vec2(), sup.tolerance.max(0.02) as f32, colour);
        }
    }
    let load = host.0.load();
    if state.trails {
        let samples = host.0.samples();
        gizmos.linestrip_2d(samples.load_trail.iter().map(|p| p.as_vec2()), CG_COLOR.with_alpha(0.5));
        for (i, trail) in samples.robot_trails.iter().enumerate() {
            gizmos.linestrip_2d(trail.iter().map(|p| p.as_vec2()), palette.robot(i).with_alpha(0.45));
        }
    }
    // Outline and heading.
    let rot = DVec2::from_angle(load.theta);
    let outline: Vec<Vec2> = scene
        .load_polygon()
        .vertices
        .iter()
        .chain(scene.load_polygon().vertices.first())
        .map(|&[x, y]| (load.position + rot.rotate(DVec2::new(x, y))).as_vec2())
        .collect();
    gizmos.linestrip_2d(outline, LOAD_EDGE);
    gizmos.line_2d(load.position.as_vec2(), (load.position + rot * 0.25).as_vec2(), CG_COLOR);

    // The arena: walls and obstacles, grey outlines.
    if let Some(arena) = &host.0.sim.scene().arena {
        let mut outlines: Vec<Vec<DVec2>> = arena.obstacles.iter().map(|o| o.vertices()).collect();
        outlines.extend(arena.walls.iter().map(|w| w.vertices()));
        for mut v in outlines {
            v.push(v[0]);
            gizmos.linestrip_2d(v.iter().map(|p| p.as_vec2()), ARENA);
        }
    }
    // Differential-drive robots: heading, wheels, and the arm to the gripper; the arrow is
    // the mean wheel torque along the heading (a robot at its limit gets 0.3 m).
    let world = host.0.sim.app.world_mut();
    let mut pheenos = world.query::<(
        &Robot,
        &Attachment,
        &RobotKinematics,
        &DiffDrive,
        &WheelTorques,
        &Actuator,
        Option<&crate::sim::sensors::StateEstimate>,
    )>();
    for (robot, attachment, k, d, tau, actuator, estimate) in pheenos.iter(world) {
        let (p, f) = (k.position, DVec2::from_angle(k.heading));
        let n = f.perp();
        let color = if actuator.working() { palette.robot(robot.index) } else { DISABLED };
        gizmos.line_2d(p.as_vec2(), (p + f * d.body_radius).as_vec2(), Color::BLACK);
        // What the robot believes its heading is (its filter's estimate), a little longer.
        if let Some(est) = estimate
            && (est.heading - k.heading).abs() > 1e-9
        {
            let e = DVec2::from_angle(est.heading);
            gizmos.line_2d(p.as_vec2(), (p + e * 1.6 * d.body_radius).as_vec2(), ESTIMATE);
        }
        let (half, r) = (0.5 * d.base.track_width, d.base.wheel_radius);
        for side in [-1.0, 1.0] {
            let c = p + n * side * half;
            gizmos.line_2d((c - f * r).as_vec2(), (c + f * r).as_vec2(), Color::BLACK);
        }
        gizmos.line_2d(p.as_vec2(), load.body_point_to_world(attachment.in_body).as_vec2(), LOAD_EDGE);
        let drive = 0.5 * (tau.right + tau.left) / d.max_torque;
        if actuator.working() && drive.abs() > 1e-3 {
            gizmos.arrow_2d(p.as_vec2(), (p + f * drive * 0.3).as_vec2(), color);
        }
    }
    // Point masses' force arrows: a robot at its limit gets a 0.3 m arrow (from the robot: on
    // the load, or where its own body is).
    let mut robots = world.query::<(
        (&Robot, &Attachment, &ForceCommand, &ForceLimit, &Actuator, &RobotKinematics),
        Option<&crate::sim::grasp::Grasp>,
    )>();
    for ((robot, attachment, command, limit, actuator, k), grasp) in robots.iter(world) {
        let p =
            if grasp.is_some_and(|g| g.jointed) { k.position } else { load.body_point_to_world(attachment.in_body) };
        let tip = p + command.0 / limit.0.max(1e-12) * 0.3;
        if actuator.working() && (tip - p).length() > 1e-4 {
            gizmos.arrow_2d(p.as_vec2(), tip.as_vec2(), palette.robot(robot.index));
        }
    }
    // The grasps: each grip force on the load (dark arrows at the grip, 2 m per N); a compliant
    // grasp's spring from the robot to its point on the load; a free robot ringed, and one whose
    // grasp broke crossed in red.
    let broken: Vec<usize> = crate::sim::experiment::try_component::<crate::sim::grasp::GraspLog>(world)
        .map(|log| log.broken.iter().map(|b| b.1).collect())
        .unwrap_or_default();
    let mut grasps =
        world
            .query::<(&Robot, &Attachment, &RobotKinematics, &crate::sim::grasp::Grasp, &crate::sim::grasp::GripForce)>(
            );
    for (robot, attachment, k, grasp, grip) in grasps.iter(world) {
        let on_load = load.body_point_to_world(attachment.in_body);
        if grasp.held {
            if grip.0.length() > 1e-4 {
                gizmos.arrow_2d(on_load.as_vec2(), (on_load + grip.0 * GRIP_M_PER_N).as_vec2(), GRIP);
            }
            if grasp.spec != crate::sim::robot::GraspSpec::Rigid
                && robot.kind == crate::sim::robot::RobotKind::PointMass
            {
                gizmos.line_2d(k.position.as_vec2(), on_load.as_vec2(), GRIP.with_alpha(0.5));
            }
        } else {
            gizmos.circle_2d(k.position.as_vec2(), 0.05, palette.robot(robot.index));
            if broken.contains(&robot.index) {
                let (a, b) = (Vec2::new(0.04, 0.04), Vec2::new(0.04, -0.04));
                let c = k.position.as_vec2();
                gizmos.line_2d(c - a, c + a, CONTACT);
                gizmos.line_2d(c - b, c + b, CONTACT);
            }
        }
    }
    // A goal: its circle and centre (green). Robots that push (`OcclusionPush`) ringed red while
    // they push; every camera's sight of the load, a faint line to where it sees it.
    if let Some(goal) = crate::sim::experiment::try_component::<crate::sim::goal::Goal>(world) {
        let c = goal.0.point().as_vec2();
        gizmos.circle_2d(c, goal.0.radius as f32, GOAL);
        gizmos.line_2d(c - Vec2::X * 0.05, c + Vec2::X * 0.05, GOAL);
        gizmos.line_2d(c - Vec2::Y * 0.05, c + Vec2::Y * 0.05, GOAL);
    }
    let mut pushers = world.query::<(&RobotKinematics, &crate::sim::control::occlusion_push::OcclusionState)>();
    for (k, law) in pushers.iter(world) {
        if law.mode == crate::sim::control::occlusion_push::Mode::Push {
            gizmos.circle_2d(k.position.as_vec2(), 0.03, PUSHING);
        }
    }
    let mut cameras = world.query::<(&RobotKinematics, &crate::sim::sensors::vision::LoadSeen)>();
    for (k, seen) in cameras.iter(world) {
        if seen.seen {
            let to = k.position + DVec2::from_angle(k.heading + seen.bearing) * seen.range;
            gizmos.line_2d(k.position.as_vec2(), to.as_vec2(), GOAL.with_alpha(0.25));
        }
    }
    // Where something touched at the last step: a red ring.
    if let Some(contacts) = crate::sim::experiment::try_component::<crate::sim::arena::ContactMetrics>(world) {
        for p in &contacts.last_points {
            gizmos.circle_2d(p.as_vec2(), 0.04, CONTACT);
        }
    }
    // The radio: each link of the last broadcast, from the sender to halfway, green when its
    // message got through, red when lost (a link lost one way shows both colours); each
    // robot's own direction phi_i as a short line from its position.
    let mut positions: Vec<(usize, DVec2)> =
        world.query::<(&Robot, &RobotKinematics)>().iter(world).map(|(r, k)| (r.index, k.position)).collect();
    positions.sort_by_key(|p| p.0);
    let at = |i: usize| positions.get(i).map(|p| p.1);
    if let Some(radio) = world.query::<&crate::sim::radio::Radio>().iter(world).next() {
        for &(a, b, delivered) in &radio.last_links {
            if let (Some(pa), Some(pb)) = (at(a), at(b)) {
                let colour = if delivered { RADIO_OK } else { RADIO_LOST };
                gizmos.line_2d(pa.as_vec2(), (0.5 * (pa + pb)).as_vec2(), colour);
            }
        }
    }
    for (robot, own) in world.query::<(&Robot, &crate::sim::radio::OwnDirection)>().iter(world) {
        if let Some(p) = at(robot.index) {
            gizmos.line_2d(p.as_vec2(), (p + DVec2::from_angle(own.phi) * 0.2).as_vec2(), palette.robot(robot.index));
        }
    }
    if let Some(Drag::Push(at_body)) = state.drag {
        let p = load.body_point_to_world(at_body);
        let d = world
            .query::<&crate::sim::physics::ExternalDisturbance>()
            .single(world)
            .map(|d| d.force)
            .unwrap_or_default();
        gizmos.arrow_2d(p.as_vec2(), (p + d / super::state::PUSH_N_PER_M).as_vec2(), PUSH);
    }
}
