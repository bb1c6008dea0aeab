//! The arena: walls and obstacles the load hits, contacts as data, and their validation.
//! (Robot colliders are not built yet: see `crate::arena`.)

mod common;

use cotransport::app::Simulation;
use cotransport::arena::{ArenaSpec, ObstacleSpec, WallsSpec};
use cotransport::control::{ForceCommand, ForceLimit};
use cotransport::events::{EventSpec, TimedEvent};
use cotransport::scene::{Scene, ShapeSpec};

#[test]
fn a_load_pushed_into_a_wall_comes_to_rest_against_it_with_the_robots_at_their_limit() {
    // square_4's team carries its 1 m square at 0.1 m/s along x into the right wall of a
    // 4 m box, flat face first (friction 0.5, restitution 0): it hits at about 15 s and stays.
    let mut scene = common::scene("square_4.ron");
    scene.target.direction_deg = 0.0;
    scene.arena =
        Some(ArenaSpec { walls: Some(WallsSpec::Box(4.0, 4.0)), obstacles: vec![], friction: 0.5, restitution: 0.0 });
    scene.sim.duration = 30.0;
    let scene = Scene::from_ron_str(&scene.to_ron(), "t.ron").unwrap();
    let dir = common::temp_dir("wall");
    let mut sim = Simulation::with_output(&scene, &dir).unwrap();
    sim.run(scene.duration_steps()).unwrap();
    let v = sim.load_state().velocity.length();
    let world = sim.app.world_mut();
    let mut q = world.query::<(&ForceCommand, &ForceLimit)>();
    let at_limit = q.iter(world).all(|(u, l)| (u.0.length() - l.0).abs() < 1e-9);
    let s = sim.finish().unwrap();
    println!("{s}; speed at the end {v} m/s");
    assert!(v < 1e-3, "at rest: {v} m/s");
    assert!(at_limit, "the robots keep pushing at their limit: they know nothing of the wall");
    assert!(s.max_penetration_m < 1e-3, "{}", s.max_penetration_m);
    let contacts = std::fs::read_to_string(dir.join("contacts.csv")).unwrap();
    let first: Vec<&str> = contacts.lines().nth(1).unwrap().split(',').collect();
    assert_eq!((first[1], first[2]), ("walls", "load"), "{contacts:.200}");
    // Deterministic: a second run writes the same contacts.
    let again = common::temp_dir("wall-again");
    let mut sim = Simulation::with_output(&scene, &again).unwrap();
    sim.run(scene.duration_steps()).unwrap();
    sim.finish().unwrap();
    assert_eq!(std::fs::read(dir.join("contacts.csv")).unwrap(), std::fs::read(again.join("contacts.csv")).unwrap());
    let _ = (std::fs::remove_dir_all(&dir), std::fs::remove_dir_all(&again));
}

#[test]
fn a_post_stops_the_load_where_it_hits() {
    // post_hit: the post stands in the load's way: one contact, whose first step takes the
    // load's momentum (1.5 kg at 0.1 m/s = 0.15 N s); the load then creeps round the post's
    // curve at about 2 mm/s (measured 1.9e-3 m/s), the robots pushing at their limit.
    let scene = common::scene("post_hit.ron");
    let dir = common::temp_dir("post");
    let mut sim = Simulation::with_output(&scene, &dir).unwrap();
    sim.run(scene.duration_steps()).unwrap();
    let v = sim.load_state().velocity.length();
    let s = sim.finish().unwrap();
    println!("{s}; speed at the end {v} m/s");
    assert_eq!(s.contacts, 1);
    assert!((s.max_contact_impulse_n_s - 0.15).abs() < 0.01, "{}", s.max_contact_impulse_n_s);
    assert!(v < 5e-3 && s.max_penetration_m < 1e-3, "{v} m/s, {} m", s.max_penetration_m);
    let contacts = std::fs::read_to_string(dir.join("contacts.csv")).unwrap();
    let first: Vec<&str> = contacts.lines().nth(1).unwrap().split(',').collect();
    assert_eq!((first[1], first[2]), ("obstacles[0]", "load"));
    // Where: on the post's rim (within the contact prediction distance, 2 mm).
    let (x, y): (f64, f64) = (first[4].parse().unwrap(), first[5].parse().unwrap());
    assert!(((x - 2.5).hypot(y - 0.2) - 0.15).abs() < 3e-3, "({x}, {y})");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_frictionless_inelastic_wall_keeps_the_tangential_velocity_and_removes_the_normal_one() {
    // A 1 m square load, every robot failed, pushed through its CG for 1 s toward
    // (0.3, 0.15) N: it slides at (0.21, 0.11) m/s into the right wall of a 4 m x 8 m box,
    // flat face first. Restitution 0 and friction 0: the wall takes the normal velocity and leaves the
    // tangential one.
    let mut scene = common::scene("square_4.ron");
    scene.load.shape = ShapeSpec::Box(1.0, 1.0);
    scene.arena =
        Some(ArenaSpec { walls: Some(WallsSpec::Box(4.0, 4.0)), obstacles: vec![], friction: 0.0, restitution: 0.0 });
    let n = scene.robots.len();
    let cg = cotransport::scene::TeamMass::of(&scene).cg;
    scene.events = (0..n).map(|r| TimedEvent { at: 0.0, event: EventSpec::FailRobot { robot: r } }).collect();
    scene.events.push(TimedEvent {
        at: 0.0,
        event: EventSpec::Push { force: (0.3, 0.15), point: (cg.x, cg.y), duration: 1.0 },
    });
    scene.sim.duration = 15.0;
    let scene = Scene::from_ron_str(&scene.to_ron(), "t.ron").unwrap();
    let mut sim = Simulation::new(&scene);
    sim.run(2_000).unwrap();
    let before = sim.load_state().velocity;
    sim.run(10_000).unwrap();
    let state = sim.load_state();
    let s = sim.finish().unwrap();
    println!("before {before:?}, after {:?}, x {}; {s}", state.velocity, state.position.x);
    assert!(s.contacts >= 1 && (state.position.x - 1.5).abs() < 1e-3, "against the wall at x = 2 - 0.5");
    // Measured: the tangential velocity kept to 1e-7 m/s, the normal one below 1e-6 m/s
    // (rapier's contact solver in f32); bounds 1e-5.
    assert!((state.velocity.y - before.y).abs() < 1e-5, "{} vs {}", state.velocity.y, before.y);
    assert!(state.velocity.x.abs() < 1e-5, "{}", state.velocity.x);
    assert!(s.max_penetration_m < 1e-3, "{}", s.max_penetration_m);
}

#[test]
fn a_load_outside_the_walls_or_on_an_obstacle_is_a_one_line_error() {
    let base = std::fs::read_to_string(format!("{}/scenes/post_hit.ron", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let e = |from: &str, to: &str| Scene::from_ron_str(&base.replace(from, to), "t.ron").unwrap_err().to_string();
    assert_eq!(
        e("obstacles: [Circle(center: (2.5, 0.2), radius: 0.15)]", "walls: Some(Box(2.0, 2.0)), obstacles: []"),
        "t.ron: invalid scene (1 error): arena.walls: the load's outline at its start reaches outside them, at (1.1000, -0.5000) m"
    );
    assert_eq!(
        e("Circle(center: (2.5, 0.2), radius: 0.15)", "Circle(center: (0.5, 0.2), radius: 0.15)"),
        "t.ron: invalid scene (1 error): arena.obstacles[0]: overlaps the load at its start, at (0.6500, 0.2000) m"
    );
    assert_eq!(
        e("Circle(center: (2.5, 0.2), radius: 0.15)", "Box(center: (3.0, 0.0), size: (-1.0, 1.0))"),
        "t.ron: invalid scene (1 error): arena.obstacles[0].size.0: must be > 0, got -1"
    );
    let _ = ObstacleSpec::Polygon(vec![]);
}
