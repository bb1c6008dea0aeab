//! Scene validation: every rule a scene must satisfy, checked all at once so that one run
//! reports every problem, each naming its field path and the offending value.

use super::{ControllerSpec, Polygon, RobotKind, Role, Scene, ShapeProperties, ShapeSpec};
pub use crate::sim::spec::{Check, FieldError, ranges, round_sig};

/// How far outside the load's outline an attachment point may lie and still count as on
/// it, m (1 mm: a grasp on the edge, given with a few digits).
pub const ATTACH_TOLERANCE_M: f64 = 1e-3;

/// How far from the origin the centroid of a shape may lie when its inertia is computed
/// from it, m.
pub const CENTROID_TOLERANCE_M: f64 = 1e-6;

/// Every problem of the scene (empty when it is valid) for a run of its `sim.duration`, or
/// of `steps` steps (`--steps`: its events may then fall after the run's end, which does not
/// apply them and says so).
pub fn validate(scene: &Scene, steps: Option<u64>) -> Vec<FieldError> {
    use ranges::*;
    let mut c = Check::default();
    // The name is printed in messages and file names: one line of text.
    if scene.name.is_empty() || scene.name.chars().any(|ch| ch.is_control()) || scene.name.len() > 200 {
        c.fail("name", format!("must be one line of 1 to 200 characters, got {:?}", scene.name));
    }
    let s = &scene.sim;
    if s.dt.is_finite() && s.dt > 0.1 {
        c.fail("sim.dt", format!("must be <= 0.1 s, got {}", s.dt));
    } else {
        c.positive_within("sim.dt", s.dt, DT);
    }
    c.positive_within("sim.duration", s.duration, DURATION);
    c.positive("sim.record_interval", s.record_interval);
    c.positive_within("sim.world_radius", s.world_radius, WORLD_RADIUS);
    if s.dt > 0.0 && s.record_interval.is_finite() && s.record_interval > 0.0 && s.record_interval < s.dt {
        c.fail("sim.record_interval", format!("must be >= sim.dt ({}), got {}", s.dt, s.record_interval));
    } else if s.record_interval.is_finite() && s.record_interval > DURATION.1 {
        c.fail("sim.record_interval", format!("must be at most {} s, got {}", DURATION.1, s.record_interval));
    }
    if s.dt.is_finite() && s.dt > 0.0 && s.duration.is_finite() && s.duration / s.dt > MAX_STEPS {
        c.fail("sim.duration", format!("is {:.3e} steps of sim.dt; at most {MAX_STEPS:e} are run", s.duration / s.dt));
    }

    c.non_negative_within("target.speed", scene.target.speed, SPEED);
    c.within("target.direction_deg", scene.target.direction_deg, ANGLE_DEG);

    let load = &scene.load;
    c.positive_within("load.mass", load.mass, MASS);
    if let Some(i) = load.inertia {
        c.positive_within("load.inertia", i, INERTIA);
    }
    c.within("load.pose.x", load.pose.x, POSITION);
    c.within("load.pose.y", load.pose.y, POSITION);
    c.within("load.pose.theta_deg", load.pose.theta_deg, ANGLE_DEG);
    let shape_ok = validate_shape(&mut c, &load.shape);
    if shape_ok && load.inertia.is_none() {
        let centroid = ShapeProperties::of(&load.shape).centroid;
        if centroid[0].hypot(centroid[1]) > CENTROID_TOLERANCE_M {
            c.fail(
                "load.inertia",
                format!(
                    "omitted, so it would be that of a uniform plate, but the shape's centroid is at ({:.6}, {:.6}) m, not at the origin (the load's CG); give the inertia or centre the shape",
                    centroid[0], centroid[1]
                ),
            );
        }
    }

    if scene.robots.is_empty() {
        c.fail("robots", "must list at least one robot, got none");
    }
    if scene.robots.len() > MAX_ROBOTS {
        c.fail("robots", format!("at most {MAX_ROBOTS} robots, got {}", scene.robots.len()));
    }
    let outline = shape_ok.then(|| scene.load_polygon());
    let kind = scene.robot_kind();
    for (i, r) in scene.robots.iter().enumerate() {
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
        if r.role == Role::Follower && !scene.controller.reads_roles() {
            c.fail(
                format!("robots[{i}].role"),
                format!(
                    "Follower is read only by the LeaderFollower and IntentFollower laws (and custom laws that say they read roles); under {} every robot runs the law (remove the role, or run a leader-follower law)",
                    scene.controller.variant()
                ),
            );
        }
        let (x, y) = r.attach;
        if !(x.is_finite() && y.is_finite()) {
            c.fail(format!("robots[{i}].attach"), format!("must be finite, got ({x}, {y})"));
        } else if let Some(poly) = &outline {
            let inside = match load.shape {
                ShapeSpec::Circle(radius) => x.hypot(y) <= radius + ATTACH_TOLERANCE_M,
                _ => poly.contains([x, y], ATTACH_TOLERANCE_M),
            };
            if !inside {
                c.fail(
                    format!("robots[{i}].attach"),
                    format!("({x}, {y}) m lies outside the load's shape (by more than {ATTACH_TOLERANCE_M} m)"),
                );
            }
        }
    }

    validate_controller(&mut c, scene, "controller", &scene.controller, kind);
    if let Some(compare) = &scene.compare {
        for (key, spec) in compare.entries() {
            validate_controller(&mut c, scene, &format!("compare.{key}"), &spec, spec.law().kind());
        }
    }
    if let Some(sensors) = &scene.sensors {
        if kind != RobotKind::DiffDrive {
            c.fail(
                "sensors",
                format!("noisy sensors are modelled for DiffDrive teams only, got a {} team", kind.name()),
            );
        }
        c.positive_within("sensors.counts_per_rev", sensors.counts_per_rev, COUNTS);
        c.positive_within("sensors.encoder_hz", sensors.encoder_hz, (1.0 / TIME.1, 1e6, "Hz"));
        let hz = sensors.encoder_hz;
        // (Ideal readings, `noise: false`, read the encoders every step: no rate to check.)
        if sensors.noise && hz.is_finite() && hz > 0.0 && s.dt.is_finite() && s.dt > 0.0 {
            // The encoders are read every whole number of steps: a rate between two would
            // silently run at another one (and the motor servo is tuned to the rate).
            let steps = crate::sim::spec::period_steps(hz, s.dt);
            if steps < 1.0 - 1e-9 {
                c.fail(
                    "sensors.encoder_hz",
                    format!("must be at most 1 / sim.dt = {} Hz (one sample a step), got {hz}", 1.0 / s.dt),
                );
            } else if (steps - steps.round()).abs() > 1e-6 * steps {
                let (lo, hi) = (steps.floor().max(1.0), steps.ceil());
                c.fail(
                    "sensors.encoder_hz",
                    format!(
                        "must make its period a whole number of sim.dt = {} s steps, got {hz} Hz ({steps:.3} steps; {} Hz or {} Hz would do)",
                        s.dt,
                        round_sig(1.0 / (hi * s.dt)),
                        round_sig(1.0 / (lo * s.dt))
                    ),
                );
            }
        }
        c.non_negative_within("sensors.compass_noise_deg", sensors.compass_noise_deg, COMPASS_DEG);
        c.within("sensors.compass_bias_deg", sensors.compass_bias_deg, (-COMPASS_DEG.1, COMPASS_DEG.1, "deg"));
        c.non_negative_within("sensors.compass_walk_deg_per_sqrt_s", sensors.compass_walk_deg_per_sqrt_s, WALK);
        c.non_negative_within("sensors.compass_disturbance_deg", sensors.compass_disturbance_deg, COMPASS_DEG);
        c.positive_within("sensors.compass_disturbance_period_s", sensors.compass_disturbance_period_s, TIME);
        c.non_negative_within("sensors.accel_noise", sensors.accel_noise, ACCEL);
        c.within("sensors.accel_bias", sensors.accel_bias, (-ACCEL.1, ACCEL.1, "m/s^2"));
        c.positive_within("sensors.tau_heading_s", sensors.tau_heading_s, TIME);
        c.positive_within("sensors.tau_speed_s", sensors.tau_speed_s, TIME);
    }
    validate_timeline(&mut c, scene, outline.as_ref(), steps);
    validate_radio(&mut c, scene);
    validate_arena(&mut c, scene, outline.as_ref());
    validate_robot_overlaps(&mut c, scene);
    c.0
}

/// Every robot's body at the start: its centre in the world (m) and its radius (m; `None`:
/// a point).
fn robot_discs(scene: &Scene) -> Vec<(bevy::math::DVec2, Option<f64>)> {
    use bevy::math::DVec2;
    let theta = scene.load.pose.theta_deg.to_radians();
    let p0 = DVec2::new(scene.load.pose.x, scene.load.pose.y);
    scene
        .robots
        .iter()
        .map(|s| {
            let grip = p0 + DVec2::from_angle(theta).rotate(DVec2::new(s.attach.0, s.attach.1));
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

/// No two robots' bodies overlap at the start (pairs found by a sweep along x).
fn validate_robot_overlaps(c: &mut Check, scene: &Scene) {
    let discs = robot_discs(scene);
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

/// The walls and obstacles, and the load at its start clear of them.
fn validate_arena(c: &mut Check, scene: &Scene, outline: Option<&Polygon>) {
    use crate::sim::arena::{ObstacleSpec, Region, WallsSpec, inside_polygon, nearest_on_outline};
    use bevy::math::DVec2;
    use ranges::*;
    let Some(arena) = &scene.arena else { return };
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
    for (i, (centre, radius)) in robot_discs(scene).into_iter().enumerate() {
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
    let theta = scene.load.pose.theta_deg.to_radians();
    let p0 = DVec2::new(scene.load.pose.x, scene.load.pose.y);
    // As its collider is: a disc is a ball, not the 64-gon inscribed in it.
    let load = match scene.load.shape {
        ShapeSpec::Circle(r) => Region::Disc(p0, r),
        _ => Region::Polygon(
            outline.vertices.iter().map(|&[x, y]| p0 + DVec2::from_angle(theta).rotate(DVec2::new(x, y))).collect(),
        ),
    };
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

/// The bearing sensors, the radio and the consensus.
fn validate_radio(c: &mut Check, scene: &Scene) {
    use ranges::*;
    let n = scene.robots.len();
    let dt = scene.sim.dt;
    if let Some(b) = &scene.bearing {
        c.non_negative_within("bearing.bias_deg", b.bias_deg, COMPASS_DEG);
        c.non_negative_within("bearing.noise_deg", b.noise_deg, COMPASS_DEG);
        if let Some(hz) = b.hz {
            c.whole_steps("bearing.hz", hz, dt);
        }
        if matches!(scene.controller, ControllerSpec::LeaderFollower { .. } | ControllerSpec::IntentFollower { .. }) {
            c.fail(
                "bearing",
                format!(
                    "a {} team's followers have no command to steer by: give bearings to teams whose every robot runs the law",
                    scene.controller.variant()
                ),
            );
        }
    }
    match (&scene.radio, &scene.consensus, &scene.bearing) {
        (Some(_), None, _) => c.fail("radio", "nothing to send without consensus"),
        (None, Some(_), _) => c.fail("consensus", "needs a radio"),
        (_, Some(_), None) => c.fail("consensus", "needs bearing (each robot's own measurement to agree on)"),
        _ => {}
    }
    if let Some(r) = &scene.radio {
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
    if let (Some(g), Some(r)) = (&scene.consensus, &scene.radio) {
        c.positive_within("consensus.eps", g.eps, (1e-9, 1.0, ""));
        c.within("consensus.beta", g.beta, (0.0, 0.999, ""));
        // Stability (see crate::sim::radio): eps d_i + beta < 1 for every robot's degree d_i, on the
        // graph of the starting positions.
        // Where the medium measures the robots: a point mass at its grip, a differential-drive
        // robot at its centre, `arm_length` behind its grip along its heading.
        let positions: Vec<bevy::math::DVec2> = robot_discs(scene).into_iter().map(|d| d.0).collect();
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

/// A controller's numbers within their ranges, its own rules, and its kind the team's.
fn validate_controller(c: &mut Check, scene: &Scene, path: &str, spec: &ControllerSpec, kind: RobotKind) {
    use crate::sim::control::Bound;
    let law = spec.law();
    for p in law.params() {
        let at = format!("{path}.{}", p.path);
        match p.bound {
            Bound::Positive(lo, hi) => c.positive_within(at, p.value, (lo, hi, p.unit)),
            Bound::NonNegative(lo, hi) => c.non_negative_within(at, p.value, (lo, hi, p.unit)),
            Bound::Within(lo, hi) => c.within(at, p.value, (lo, hi, p.unit)),
        }
    }
    for (p, message) in law.check(scene.team()) {
        c.fail(format!("{path}.{p}"), message);
    }
    if law.kind() != kind && !scene.robots.is_empty() {
        c.fail(path, format!("{} drives {} robots; this team is {}", law.name(), law.kind().name(), kind.name()));
    }
}

/// A point of the load frame inside the load's outline (within the attachment tolerance).
fn inside_load(scene: &Scene, outline: &Polygon, (x, y): (f64, f64)) -> bool {
    match scene.load.shape {
        ShapeSpec::Circle(radius) => x.hypot(y) <= radius + ATTACH_TOLERANCE_M,
        _ => outline.contains([x, y], ATTACH_TOLERANCE_M),
    }
}

/// The drag, the events and the supervisor.
fn validate_timeline(c: &mut Check, scene: &Scene, outline: Option<&Polygon>, steps: Option<u64>) {
    use crate::sim::events::EventSpec;
    use ranges::*;
    if let Some(d) = scene.load.drag {
        c.non_negative_within("load.drag.linear", d.linear, (0.0, 1e6, "N s/m"));
        c.non_negative_within("load.drag.angular", d.angular, (0.0, 1e6, "N m s"));
    }
    let n = scene.robots.len();
    // The run's length: `sim.duration`, or the `--steps` a run was given (then an event after
    // the end is not an error: the run says that it did not happen).
    let run_steps = steps.unwrap_or_else(|| scene.duration_steps());
    for (i, e) in scene.events.iter().enumerate() {
        let p = |f: &str| format!("events[{i}].{f}");
        if !e.at.is_finite() {
            c.fail(p("at"), format!("must be a finite number, got {}", e.at));
        } else if e.at < 0.0 {
            c.fail(p("at"), format!("must be >= 0 s, got {}", e.at));
        } else if e.at > DURATION.1 {
            c.fail(p("at"), format!("must be at most {} s, got {}", DURATION.1, e.at));
        } else if steps.is_none()
            && scene.sim.dt > 0.0
            && run_steps > 0
            && crate::sim::events::event_step(e.at, scene.sim.dt) >= run_steps
        {
            // It would take effect at step N (the final state, which no step advances from)
            // or after: the run ends first.
            let dt = scene.sim.dt;
            let end = run_steps as f64 * dt;
            c.fail(
                p("at"),
                format!(
                    "{} s falls at or after the run's end ({run_steps} steps of {dt} s = sim.duration {end} s; it would take effect at step {}, the first with k dt >= at - dt/2): give a time before {} s, or a longer duration",
                    e.at,
                    crate::sim::events::event_step(e.at, dt),
                    end - dt / 2.0
                ),
            );
        }
        if let Some(r) = e.event.robot()
            && r >= n
        {
            c.fail(p("event.robot"), format!("{r} is out of range ({n} robots)"));
        }
        let point = |c: &mut Check, (x, y): (f64, f64)| {
            if !(x.is_finite() && y.is_finite()) {
                c.fail(p("event.point"), format!("must be finite, got ({x}, {y})"));
            } else if let Some(poly) = outline
                && !inside_load(scene, poly, (x, y))
            {
                c.fail(
                    p("event.point"),
                    format!("({x}, {y}) m lies outside the load's shape (by more than {ATTACH_TOLERANCE_M} m)"),
                );
            }
        };
        match e.event {
            EventSpec::SetTarget { speed, direction_deg, ref robots } => {
                c.non_negative_within(p("event.speed"), speed, SPEED);
                c.within(p("event.direction_deg"), direction_deg, ANGLE_DEG);
                // It becomes the command the run is measured against: it must reach a robot.
                if robots.as_ref().is_some_and(|r| r.is_empty()) {
                    c.fail(
                        p("event.robots"),
                        "names no robot: the command would reach none, yet the run would be measured against it",
                    );
                }
                for (k, &r) in robots.iter().flatten().enumerate() {
                    if r >= n {
                        c.fail(p(&format!("event.robots[{k}]")), format!("{r} is out of range ({n} robots)"));
                    } else if scene.controller.reads_roles() && scene.robots[r].role == Role::Follower {
                        c.fail(
                            p(&format!("event.robots[{k}]")),
                            format!(
                                "robot {r} is a Follower: under {} it has no receiver, the command cannot reach it",
                                scene.controller.variant()
                            ),
                        );
                    }
                }
            }
            EventSpec::Push { force, point: at, duration } => {
                c.within(p("event.force.0"), force.0, (-FORCE.1, FORCE.1, "N"));
                c.within(p("event.force.1"), force.1, (-FORCE.1, FORCE.1, "N"));
                point(c, at);
                c.positive_within(p("event.duration"), duration, DURATION);
            }
            EventSpec::AddMass { mass, point: at } => {
                c.positive_within(p("event.mass"), mass, MASS);
                point(c, at);
            }
            EventSpec::SensorBias { heading_deg, .. } => {
                if scene.robot_kind() != RobotKind::DiffDrive {
                    c.fail(
                        p("event"),
                        format!(
                            "SensorBias biases a DiffDrive robot's compass; this is a {} team",
                            scene.robot_kind().name()
                        ),
                    );
                }
                c.within(p("event.heading_deg"), heading_deg, (-COMPASS_DEG.1, COMPASS_DEG.1, "deg"));
            }
            EventSpec::FailRobot { .. } | EventSpec::StuckRobot { .. } | EventSpec::RecoverRobot { .. } => {}
        }
    }
    if let Some(crate::sim::supervisor::SupervisorSpec::Waypoints { points, speed, tolerance, rate_hz, latency_s }) =
        &scene.supervisor
    {
        if points.is_empty() {
            c.fail("supervisor.points", "must list at least one waypoint, got none");
        }
        for (k, &(x, y)) in points.iter().enumerate() {
            c.within(format!("supervisor.points[{k}].0"), x, POSITION);
            c.within(format!("supervisor.points[{k}].1"), y, POSITION);
        }
        c.positive_within("supervisor.speed", *speed, SPEED);
        c.positive_within("supervisor.tolerance", *tolerance, (1e-6, 1e6, "m"));
        let dt = scene.sim.dt;
        if !(rate_hz.is_finite() && *rate_hz > 0.0) {
            c.fail("supervisor.rate_hz", format!("must be > 0, got {rate_hz}"));
        } else if dt.is_finite() && dt > 0.0 {
            let steps = crate::sim::spec::period_steps(*rate_hz, dt);
            if steps < 1.0 - 1e-9 || (steps - steps.round()).abs() > 1e-6 * steps {
                c.fail(
                    "supervisor.rate_hz",
                    format!("must make its period a whole number (at least 1) of sim.dt = {dt} s steps, got {rate_hz} Hz ({steps:.3} steps)"),
                );
            }
        }
        if !(latency_s.is_finite() && *latency_s >= 0.0) {
            c.fail("supervisor.latency_s", format!("must be >= 0, got {latency_s}"));
        } else if dt.is_finite() && dt > 0.0 {
            let steps = latency_s / dt;
            // (Against the scene's own duration: a shorter `--steps` run just sees less.)
            if (steps - steps.round()).abs() > 1e-6 * steps.max(1.0) || *latency_s > scene.sim.duration {
                c.fail(
                    "supervisor.latency_s",
                    format!("must be a whole number of sim.dt = {dt} s steps within the run, got {latency_s} s"),
                );
            }
        }
    }
}

/// Checks the shape; returns whether it is usable for geometry (and for parry: a polygon
/// with a real area, no repeated or collinear vertices, simple).
fn validate_shape(c: &mut Check, shape: &ShapeSpec) -> bool {
    use ranges::{MAX_VERTICES, SHAPE};
    let before = c.0.len();
    match shape {
        ShapeSpec::Circle(r) => c.positive_within("load.shape.Circle.radius", *r, SHAPE),
        ShapeSpec::Box(w, h) => {
            c.positive_within("load.shape.Box.width", *w, (SHAPE.0, 2.0 * SHAPE.1, SHAPE.2));
            c.positive_within("load.shape.Box.height", *h, (SHAPE.0, 2.0 * SHAPE.1, SHAPE.2));
        }
        ShapeSpec::Polygon(v) => {
            if v.len() < 3 {
                c.fail("load.shape", format!("a polygon needs at least 3 vertices, got {}", v.len()));
            } else if v.len() > MAX_VERTICES {
                c.fail("load.shape", format!("a polygon has at most {MAX_VERTICES} vertices, got {}", v.len()));
            } else if let Some(k) = v.iter().position(|(x, y)| !(x.is_finite() && y.is_finite())) {
                c.fail(format!("load.shape[{k}]"), format!("must be finite, got {:?}", v[k]));
            } else if let Some(k) = v.iter().position(|(x, y)| x.abs() > SHAPE.1 || y.abs() > SHAPE.1) {
                c.fail(
                    format!("load.shape[{k}]"),
                    format!("must lie within {} m of the origin on each axis, got {:?}", SHAPE.1, v[k]),
                );
            } else {
                polygon_quality(c, v);
            }
        }
    }
    c.0.len() == before
}

/// A polygon parry can build and that means a plate: no vertex repeating its predecessor, none
/// on the line through its neighbours, a simple outline, an area not negligible against its
/// bounding box. The tolerances are relative to the outline's size.
fn polygon_quality(c: &mut Check, v: &[(f64, f64)]) {
    let p = Polygon { vertices: v.iter().map(|&(x, y)| [x, y]).collect() };
    let (lo, hi) = v.iter().fold(([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]), |(lo, hi), &(x, y)| {
        ([lo[0].min(x), lo[1].min(y)], [hi[0].max(x), hi[1].max(y)])
    });
    let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
    let size = w.hypot(h);
    let area = p.signed_area().abs();
    if area < 1e-9 {
        c.fail("load.shape", format!("polygon has no area: {area:.1e} m² (at least 1e-9 m² needed)"));
        return;
    }
    if w < ranges::SHAPE.0 || h < ranges::SHAPE.0 {
        c.fail(
            "load.shape",
            format!(
                "polygon's bounding box is {w:.3e} m x {h:.3e} m; each side must be at least {} m",
                ranges::SHAPE.0
            ),
        );
        return;
    }
    let n = v.len();
    for k in 0..n {
        let (a, b) = (v[(k + n - 1) % n], v[k]);
        let gap = (b.0 - a.0).hypot(b.1 - a.1);
        if gap <= 1e-6 * size {
            c.fail(format!("load.shape[{k}]"), format!("{b:?} repeats the vertex before it ({gap:.1e} m apart)"));
            return;
        }
    }
    for k in 0..n {
        let (a, b, d) = (v[(k + n - 1) % n], v[k], v[(k + 1) % n]);
        let (ab, bd) = ((b.0 - a.0, b.1 - a.1), (d.0 - b.0, d.1 - b.1));
        let (lab, lbd) = (ab.0.hypot(ab.1), bd.0.hypot(bd.1));
        if (ab.0 * bd.1 - ab.1 * bd.0).abs() <= 1e-9 * lab * lbd {
            c.fail(format!("load.shape[{k}]"), format!("{b:?} lies on the line through its neighbours: drop it"));
            return;
        }
    }
    if area < 1e-3 * w * h {
        c.fail(
            "load.shape",
            format!("polygon's area {area:.3e} m² is negligible against its {w:.3e} m x {h:.3e} m bounding box (at least 1e-3 of it)"),
        );
    } else if p.self_intersects() {
        c.fail("load.shape", "polygon edges cross each other (it must be simple)");
    }
}
