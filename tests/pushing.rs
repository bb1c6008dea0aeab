//! Transport without grasps: the load's Coulomb friction on the floor against its law and the
//! exact reference, free robots' cameras against the geometry, the occlusion-based law (a robot
//! that sees the goal never pushes; a lone robot behind a box moves it toward the goal), success
//! within a timeout on the three shapes, and a trial's determinism by its seed.

mod common;

use bevy::math::DVec2;
use cotransport::run::app::Simulation;
use cotransport::scene::Scene;
use cotransport::sim::robot::Robot;
use cotransport::sim::sensors::vision::{GoalSeen, LoadSeen};

/// An e-puck's drive, as the push scenes give it.
const EPUCK: &str = "drive: (body_radius: 0.0375, wheel_radius: 0.0205, track_width: 0.053, wheel_inertia: 2e-6, damping: 9.6e-4, max_torque: 0.006, friction: 0.8, arm_length: 0.0)";

/// A 0.5 m, 0.3 kg box at (-1.25, 0) on a floor of `mu`, the goal at (1.25, 0), these robots.
fn box_scene(mu: f64, robots: &[String], extra: &str) -> Scene {
    let robots = robots.join(",\n");
    let text = format!(
        "(name: \"t\", sim: (dt: 0.001, duration: 30.0, record_interval: 0.1, seed: 3),
          target: (speed: 0.1, direction_deg: 0.0),
          load: (shape: Box(0.5, 0.5), mass: 0.3, pose: (x: -1.25, y: 0.0), ground_friction: Some((mu: {mu}))),
          robots: [{robots}],
          goal: Some((x: 1.25, y: 0.0, radius: 0.25)),
          vision: Some(({extra})),
          controller: OcclusionPush(speed: 0.1, turn_gain: 0.004),
          arena: Some((walls: Some(Box(5.0, 3.0)))))"
    );
    Scene::from_ron_str(&text, "t.ron").unwrap_or_else(|e| panic!("{e}"))
}

/// A free e-puck at `(x, y)` heading `deg`.
fn epuck(x: f64, y: f64, deg: f64) -> String {
    format!("(kind: DiffDrive, start: (x: {x}, y: {y}, heading_deg: {deg}), mass: 0.2, {EPUCK})")
}

/// Robot `i`'s camera readings now.
fn seen(sim: &mut Simulation, i: usize) -> (LoadSeen, bool) {
    let world = sim.app.world_mut();
    let mut q = world.query::<(&Robot, &LoadSeen, &GoalSeen)>();
    q.iter(world).find(|r| r.0.index == i).map(|(_, l, g)| (*l, g.0)).expect("the robot has a camera")
}

/// A 1 kg box held at its centre by one point mass that pushes `force` N along x (open loop) on
/// a floor of `mu`.
fn pushed_box(force: f64, mu: f64) -> Scene {
    let text = format!(
        "(name: \"f\", sim: (dt: 0.001, duration: 3.0),
          target: (speed: 0.1, direction_deg: 0.0),
          load: (shape: Box(0.4, 0.4), mass: 1.0, ground_friction: Some((mu: {mu}))),
          robots: [(kind: PointMass, attach: (0.0, 0.0), mass: 0.1, max_force: 10.0)],
          controller: ConstantPush(force: {force}))"
    );
    Scene::from_ron_str(&text, "f.ron").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn friction_holds_a_load_below_mu_m_g_and_leaves_f_minus_mu_m_g_above() {
    // mu m_o g = 0.2 x 1 kg x 9.81 = 1.962 N (the robot's 0.1 kg bears on its own wheels).
    let below = pushed_box(1.9, 0.2);
    let mut sim = Simulation::new(&below);
    sim.run(3000).unwrap();
    let s = sim.load_state();
    assert!(s.position.length() < 1e-12 && s.velocity.length() < 1e-12, "{:?}", s);
    // Above: a = (F - mu m_o g) / (m_o + m_i) = (3 - 1.962) / 1.1 = 0.94364 m/s^2, to 1 %
    // (measured: to f32's rounding of the velocity).
    let above = pushed_box(3.0, 0.2);
    let mut sim = Simulation::new(&above);
    sim.run(1000).unwrap();
    let v1 = sim.load_state().velocity;
    sim.run(1000).unwrap();
    let v2 = sim.load_state().velocity;
    let a = (v2 - v1).x / 1.0;
    let expected = (3.0 - 0.2 * 9.81) / 1.1;
    assert!((a - expected).abs() < 0.01 * expected, "a = {a}, expected {expected}");
    assert!((a - expected).abs() < 1e-4 * expected, "a = {a} (f32 rounding only), expected {expected}");
    assert!(v2.y.abs() < 1e-9, "{v2}");
}

#[test]
fn the_paper_team_on_a_rough_floor_follows_the_exact_reference() {
    // The paper's point-mass team on a floor of mu = 0.01 (0.098 N against its 0.5 N): the
    // reference implements the friction (and its stick state) by itself. The load starts at rest
    // (it sticks, then slides once the pushes exceed 0.098 N) and slides at v_des.
    let text = cotransport::scene::DEFAULT_SCENE_RON.replacen(
        "mass: 1.0,",
        "mass: 1.0, ground_friction: Some((mu: 0.01)),",
        1,
    );
    let scene = Scene::from_ron_str(&text, "rough.ron").unwrap();
    let (dp, dth) = common::reference_errors(&scene, 20_000);
    // Measured 5.3e-7 m and 1.1e-9 rad over 20 s (f32 rounding, as without friction): bounds
    // three and ten times that.
    assert!(dp < 1.5e-6 && dth < 1e-8, "position {dp:e} m, angle {dth:e} rad");
    // And the friction changes the run: without it the path differs by millimetres.
    let mut smooth = Simulation::new(&Scene::embedded_default());
    let mut rough = Simulation::new(&scene);
    smooth.run(5000).unwrap();
    rough.run(5000).unwrap();
    let gap = (smooth.load_state().position - rough.load_state().position).length();
    assert!(gap > 1e-3, "{gap}");
}

#[test]
fn a_camera_sees_the_box_at_its_bearing_and_range_and_whether_it_hides_the_goal() {
    // Robot 0 behind the box on the goal line, facing it, 0.1 m from its back face; robot 1
    // beside the box (the goal in sight); robot 2 beyond the camera's 2 m range.
    let robots = [epuck(-1.6, 0.0, 0.0), epuck(-1.25, 0.6, 0.0), epuck(2.1, 1.2, 0.0)];
    let scene = box_scene(0.4, &robots, "rays: 36");
    let mut sim = Simulation::new(&scene);
    sim.run(2).unwrap(); // the first reading, after the first step (the robots have moved < 1e-7 m)
    let (load, goal) = seen(&mut sim, 0);
    // 36 rays 10 deg apart, the nearest two at +-5 deg: range 0.1 / cos(5 deg) = 0.10038 m.
    assert!(load.seen && !goal, "{load:?}");
    assert!((load.bearing.abs() - 5f64.to_radians()).abs() < 1e-6, "{load:?}");
    assert!((load.range - 0.1 / 5f64.to_radians().cos()).abs() < 2e-4, "{load:?}");
    let (load, goal) = seen(&mut sim, 1);
    // The box's top face 0.35 m below it, at -90 deg (+-5).
    assert!(load.seen && goal, "{load:?}");
    assert!((load.bearing + 85f64.to_radians()).abs() < 1e-6 || (load.bearing + 95f64.to_radians()).abs() < 1e-6);
    assert!((load.range - 0.35 / 5f64.to_radians().cos()).abs() < 2e-4, "{load:?}");
    let (load, goal) = seen(&mut sim, 2);
    assert!(!load.seen && goal, "{load:?}");
    // A camera that misses every reading sees neither the load nor the goal.
    let blind = box_scene(0.4, &robots, "miss_probability: 1.0");
    let mut sim = Simulation::new(&blind);
    sim.run(2).unwrap();
    for i in 0..3 {
        let (load, goal) = seen(&mut sim, i);
        assert!(!load.seen && !goal);
    }
}

#[test]
fn a_robot_that_sees_the_goal_never_pushes() {
    // Between the box and the goal, facing the box: it reaches the box and finds the goal in sight.
    let scene = box_scene(0.4, &[epuck(-0.75, 0.0, 180.0)], "");
    let dir = common::temp_dir("sees_goal");
    let mut sim = Simulation::with_output(&scene, &dir).unwrap();
    sim.run(30_000).unwrap();
    let summary = sim.finish().unwrap();
    let goal = summary.goal.expect("a goal scene");
    assert_eq!(goal.push_time_s, vec![0.0]);
    let rows = std::fs::read_to_string(dir.join("robots.csv")).unwrap();
    let header: Vec<&str> = rows.lines().next().unwrap().split(',').collect();
    let (mode, range) =
        (header.iter().position(|c| *c == "mode").unwrap(), header.iter().position(|c| *c == "load_range").unwrap());
    let cells: Vec<Vec<f64>> =
        rows.lines().skip(1).map(|l| l.split(',').map(|c| c.parse().unwrap()).collect()).collect();
    // It did come to the box (within touch_m = 0.08 m), and never pushed (mode 2).
    assert!(cells.iter().any(|c| c[range] > 0.0 && c[range] < 0.08), "it never reached the box");
    assert!(cells.iter().all(|c| c[mode] != 2.0));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_lone_robot_behind_a_box_on_the_goal_line_pushes_it_toward_the_goal() {
    // mu = 0.1: 0.294 N of friction against an e-puck's push 2 (tau - K w) / r. Steady, the
    // wheels turn at w with 2 (tau_max - K w) / r = mu m g: w r = 0.0637 m/s; the robot and the
    // box go 1.5 mm/s slower (its tyres' slip under 0.29 N): 0.0622 m/s measured.
    let scene = box_scene(0.1, &[epuck(-1.6, 0.0, 0.0)], "");
    let mut sim = Simulation::new(&scene);
    sim.run(10_000).unwrap();
    let p1 = sim.load_state().position;
    sim.run(10_000).unwrap();
    let s = sim.load_state();
    let v = (s.position - p1) / 10.0;
    let r = 0.0205;
    let w = (2.0 * 0.006 / r - 0.1 * 0.3 * 9.81) * r / (2.0 * 9.6e-4);
    assert!((v.x - w * r).abs() < 0.03 * w * r, "{v} against w r = {}", w * r);
    assert!(v.y.abs() < 1e-3 && s.position.x > -0.9, "{v} {:?}", s.position);
    // On mu = 0.25 (0.736 N, the push scenes' floor) it cannot: the box stays where it stuck,
    // within the contact's give. (Above half the limit: a friction that decided on the force to
    // stop and hold the box counted each push twice and let this one creep.)
    let scene = box_scene(0.25, &[epuck(-1.6, 0.0, 0.0)], "");
    let mut sim = Simulation::new(&scene);
    sim.run(10_000).unwrap();
    let p1 = sim.load_state().position;
    sim.run(10_000).unwrap();
    assert!((sim.load_state().position - p1).length() < 1e-6, "it crept");
    // (The robot's arrival at 0.06 m/s shoves it 1.08 mm: its impact is above the limit.)
    assert!((p1 - DVec2::new(-1.25, 0.0)).length() < 2e-3, "{p1}");
}

#[test]
fn the_swarm_takes_the_three_shapes_to_the_goal_in_most_trials() {
    // Four trials of each shape, seeded from sim.seed = 1 as `--trials 4` seeds them (each
    // deterministic): 3 (box), 4 (cylinder) and 2 (cross) reach the goal within the scenes' 300 s,
    // 9 of 12 (the 45-trial rates are in the README). The test fails if the law or the physics
    // falls to 5 of 12, or to none on a shape.
    let mut total = 0;
    for name in ["push_box.ron", "push_cylinder.ron", "push_cross.ron"] {
        let scene = common::scene(name);
        let trials = cotransport::run::trials::run_trials(&scene, scene.duration_steps(), 4, 1, 2, None).unwrap();
        let rate = trials.success().unwrap();
        assert_eq!(rate.trials, 4);
        assert!(rate.successes >= 1, "{name}: {} of 4", rate.successes);
        total += rate.successes;
    }
    assert!(total >= 6, "{total} of 12");
}

#[test]
fn a_trial_is_the_same_bit_for_bit_by_its_seed_and_another_seed_walks_otherwise() {
    let mut scene = common::scene("push_box.ron");
    let run = |scene: &Scene, tag: &str| {
        let dir = common::temp_dir(tag);
        let mut sim = Simulation::with_output(scene, &dir).unwrap();
        sim.run(20_000).unwrap();
        sim.finish().unwrap();
        let files: Vec<Vec<u8>> = ["robots.csv", "load.csv", "contacts.csv", "summary.json"]
            .iter()
            .map(|f| common::without_wall_clock(f, std::fs::read(dir.join(f)).unwrap()))
            .collect();
        let _ = std::fs::remove_dir_all(&dir);
        files
    };
    let a = run(&scene, "push_a");
    assert_eq!(a, run(&scene, "push_b"));
    scene.sim.seed = 2;
    assert_ne!(a[0], run(&scene, "push_c")[0]);
}

#[test]
fn bad_free_robots_goals_and_cameras_are_refused_with_the_field_named() {
    let invalid = |text: &str| match Scene::from_ron_str(text, "s.ron") {
        Ok(_) => panic!("accepted: {text}"),
        Err(e) => e.to_string(),
    };
    let base = std::fs::read_to_string("scenes/push_box.ron").unwrap();
    let first = base.lines().find(|l| l.contains("start: (")).unwrap().to_string();
    let both = first.replacen("start:", "attach: (0.0, 0.0), start:", 1);
    let e = invalid(&base.replacen(&first, &both, 1));
    assert!(e.contains("robots[0].start: attach and start are exclusive"), "{e}");
    let neither = format!("        (kind: DiffDrive, mass: 0.2, {EPUCK}),");
    let e = invalid(&base.replacen(&first, &neither, 1));
    assert!(e.contains("robots[0].attach: required (or start, for a free robot"), "{e}");
    let on_load = format!("        {},", epuck(-1.25, 0.2, 0.0));
    let e = invalid(&base.replacen(&first, &on_load, 1));
    assert!(e.contains("robots[0].start: its body starts on the load"), "{e}");
    let e =
        invalid(&base.replacen("    vision: Some((fov_deg: 360.0, range: 2.0, rays: 36, rate_hz: 10.0)),\n", "", 1));
    assert!(e.contains("vision: required by controller OcclusionPush"), "{e}");
    let e = invalid(&base.replacen("rate_hz: 10.0", "rate_hz: 300.0", 1));
    assert!(e.contains("vision.rate_hz: must make its period a whole number"), "{e}");
    let e = invalid(&base.replacen("radius: 0.25)", "radius: -1.0)", 1));
    assert!(e.contains("goal.radius: must be > 0, got -1"), "{e}");
    let e = invalid(&base.replacen("mu: 0.25", "mu: -0.5", 1));
    assert!(e.contains("load.ground_friction.mu: must be > 0, got -0.5"), "{e}");
    // A free robot holds nothing and has its heading at its start.
    let with =
        |extra: &str| base.replacen(&first, &first.replacen("mass: 0.2,", &format!("mass: 0.2, {extra},"), 1), 1);
    let e = invalid(&with("heading_deg: Some(10.0)"));
    assert!(e.contains("robots[0].heading_deg: a free robot's heading is its start.heading_deg"), "{e}");
    let e = invalid(&with("grasp: Compliant(stiffness: 100.0, damping: 1.0)"));
    assert!(e.contains("robots[0].grasp: a free robot holds nothing"), "{e}");
    let e = invalid(&with("breaks_at_n: Some(1.0)"));
    assert!(e.contains("robots[0].breaks_at_n: a free robot holds nothing"), "{e}");
    let e = invalid(&base.replacen("    goal:", "    events: [(at: 1.0, event: Release(robot: 0))],\n    goal:", 1));
    assert!(
        e.contains(
            "robots[0].start: a free robot has no grasp to let go or take hold of, but an event at 1 s names it"
        ),
        "{e}"
    );
    let e = invalid(&base.replacen("turn_gain: 0.004)", "turn_gain: 0.004, touch_m: 0.03)", 1));
    assert!(e.contains("controller.touch_m: must exceed the robots' body radius (0.0375 m)"), "{e}");
    // A free point mass needs a body; cameras need free robots to look from.
    let pm = "(name: \"p\", sim: (duration: 1.0), target: (speed: 0.1, direction_deg: 0.0),
        load: (shape: Box(0.5, 0.5), mass: 1.0),
        robots: [(kind: PointMass, start: (x: 1.0, y: 0.0), mass: 0.1, max_force: 0.1)],
        controller: SlidingMode(k1: 0.1, k2: 0.1, eps1: 0.01, eps2: 0.01))";
    let e = invalid(pm);
    assert!(e.contains("robots[0].radius: required for a free PointMass robot"), "{e}");
    let held =
        cotransport::scene::DEFAULT_SCENE_RON.replacen("    controller:", "    vision: Some(()),\n    controller:", 1);
    let e = invalid(&held);
    assert!(e.contains("vision: cameras cast rays in the world of free robots"), "{e}");
}
