//! The arena: walls and obstacles the load and the robots' bodies hit, contacts as data, and
//! their validation.

mod common;

use cotransport::run::app::Simulation;
use cotransport::scene::{Scene, ShapeSpec};
use cotransport::sim::arena::{ArenaSpec, ObstacleSpec, WallsSpec};
use cotransport::sim::control::{ForceCommand, ForceLimit};
use cotransport::sim::events::{EventSpec, TimedEvent};

/// Whether every robot commands a force of its limit's norm (to 1e-9 N).
fn every_robot_at_its_limit(sim: &mut Simulation) -> bool {
    let world = sim.app.world_mut();
    let mut q = world.query::<(&ForceCommand, &ForceLimit)>();
    q.iter(world).all(|(u, l)| (u.0.length() - l.0).abs() < 1e-9)
}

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
    let at_limit = every_robot_at_its_limit(&mut sim);
    let s = sim.finish().unwrap();
    println!("{s}; speed at the end {v} m/s");
    // Measured 5.2e-12 m/s (the README's 5e-12); the bound 1e-3, ours 1e-11.
    assert!(v < 1e-11, "at rest: {v} m/s");
    assert!(at_limit, "the robots keep pushing at their limit: they know nothing of the wall");
    assert!(s.max_penetration_m < 1e-3, "{}", s.max_penetration_m);
    let contacts = std::fs::read_to_string(dir.join("contacts.csv")).unwrap();
    let first: Vec<&str> = contacts.lines().nth(1).unwrap().split(',').collect();
    assert_eq!((first[1], first[2]), ("load", "walls"), "{contacts:.200}");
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
    // curve at about 2 mm/s (measured 1.85e-3 m/s), the robots pushing at their limit.
    let scene = common::scene("post_hit.ron");
    let dir = common::temp_dir("post");
    let mut sim = Simulation::with_output(&scene, &dir).unwrap();
    sim.run(scene.duration_steps()).unwrap();
    let v = sim.load_state().velocity.length();
    let at_limit = every_robot_at_its_limit(&mut sim);
    let s = sim.finish().unwrap();
    println!("{s}; speed at the end {v} m/s");
    assert_eq!(s.contacts, 1);
    assert!(at_limit, "the team keeps pushing");
    assert!((s.max_contact_impulse_n_s - 0.15).abs() < 0.01, "{}", s.max_contact_impulse_n_s);
    // Measured 1.848e-3 m/s and 5.66e-5 m (the README's figures); bounds 0.01 mm/s and 1e-7 m.
    assert!((v - 1.85e-3).abs() < 0.01e-3, "creeping round the post at {v} m/s");
    assert!((s.max_penetration_m - 5.66e-5).abs() < 1e-7, "{} m", s.max_penetration_m);
    let json = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    for key in ["\"contacts\": 1", "\"max_contact_impulse_n_s\"", "\"max_penetration_m\""] {
        assert!(json.contains(key), "summary.json lacks {key}");
    }
    let contacts = std::fs::read_to_string(dir.join("contacts.csv")).unwrap();
    let first: Vec<&str> = contacts.lines().nth(1).unwrap().split(',').collect();
    assert_eq!((first[1], first[2]), ("load", "obstacles[0]"));
    // Where: on the post's rim (the first row touches: within 3 mm).
    let (x, y): (f64, f64) = (first[4].parse().unwrap(), first[5].parse().unwrap());
    assert!(((x - 2.5).hypot(y - 0.2) - 0.15).abs() < 3e-3, "({x}, {y})");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_frictionless_inelastic_wall_keeps_the_tangential_velocity_and_removes_the_normal_one() {
    // A 1 m square load, every robot failed, pushed through its CG for 1 s toward
    // (0.3, 0.15) N: it slides at (0.21, 0.11) m/s into the right wall of a 4 m box, flat face
    // first (by 12 s it has not reached the top wall). Restitution 0 and friction 0: the wall takes the normal velocity and leaves the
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
    // Measured: the tangential velocity kept bit for bit and the normal one at 1.4e-20 m/s
    // (the README's figures); bounds 0 and 1e-18.
    assert_eq!(state.velocity.y, before.y);
    assert!(state.velocity.x.abs() < 1e-18, "{}", state.velocity.x);
    assert!(s.max_penetration_m < 1e-3, "{}", s.max_penetration_m);
}

#[test]
fn a_load_outside_the_walls_or_on_an_obstacle_is_a_one_line_error() {
    let base = std::fs::read_to_string(format!("{}/scenes/post_hit.ron", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let e = |from: &str, to: &str| Scene::from_ron_str(&base.replace(from, to), "t.ron").unwrap_err().to_string();
    assert_eq!(
        e("obstacles: [Circle(center: (2.5, 0.2), radius: 0.15)]", "walls: Some(Box(2.0, 2.0)), obstacles: []"),
        "t.ron: invalid scene (1 error): arena.walls: the load's outline at its start reaches outside them, at (1.0000, -0.5050) m"
    );
    assert_eq!(
        e("Circle(center: (2.5, 0.2), radius: 0.15)", "Circle(center: (0.5, 0.2), radius: 0.15)"),
        "t.ron: invalid scene (1 error): arena.obstacles[0]: overlaps the load at its start, at (0.5000, 0.2000) m"
    );
    // Shape against shape: a bar through the load with no vertex of either inside the
    // other (before: accepted, the load thrown 0.58 m sideways at 1.6 m/s in the first steps).
    assert_eq!(
        e("Circle(center: (2.5, 0.2), radius: 0.15)", "Box(center: (0.0, 0.0), size: (5.0, 0.05))"),
        "t.ron: invalid scene (1 error): arena.obstacles[0]: overlaps the load at its start, at (1.0472, -0.0250) m"
    );
    // Walls with a 0.1 m slot reaching into the load between its vertices (before: accepted,
    // then a failure at step 1 with exit 1).
    assert_eq!(
        e(
            "obstacles: [Circle(center: (2.5, 0.2), radius: 0.15)]",
            "walls: Some(Polygon([(-3.0, -3.0), (0.05, -3.0), (0.05, 0.0), (0.15, 0.0), (0.15, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0)])), obstacles: []"
        ),
        "t.ron: invalid scene (1 error): arena.walls: the load's outline at its start reaches outside them, at (0.0500, -0.5525) m"
    );
    // A round load is checked as its ball collider, not as the 64-gon drawn for it: a post
    // overlapping the rim by 0.4 mm between two of the polygon's vertices (whose edge lies
    // 1.2 mm inside the rim there) is found.
    let round = base.replace(
        "shape: Polygon([(-0.9, -0.6), (1.1, -0.5), (1.0, 0.4), (0.2, 0.9), (-0.8, 0.6)])",
        "shape: Circle(1.0)",
    );
    let on_rim = round
        .replace("Circle(center: (2.5, 0.2), radius: 0.15)", "Circle(center: (1.048735, 0.051521), radius: 0.0504)");
    assert_eq!(
        Scene::from_ron_str(&on_rim, "t.ron").unwrap_err().to_string(),
        "t.ron: invalid scene (1 error): arena.obstacles[0]: overlaps the load at its start, at (0.9988, 0.0491) m"
    );
    assert!(Scene::from_ron_str(&on_rim.replace("radius: 0.0504", "radius: 0.0496"), "t.ron").is_ok());
    assert_eq!(
        e("Circle(center: (2.5, 0.2), radius: 0.15)", "Box(center: (3.0, 0.0), size: (-1.0, 1.0))"),
        "t.ron: invalid scene (1 error): arena.obstacles[0].size.0: must be > 0, got -1"
    );
    let _ = ObstacleSpec::Polygon(vec![]);
}

#[test]
fn on_pheeno_50_no_two_robot_bodies_overlap_by_more_than_a_millimetre() {
    // 50 Pheenos (12.7 cm discs) under one load, each swinging on its arm about its grip
    // as it turns from its mixed starting heading to phi: at every recorded step no two
    // centres are closer than 2 r - 1 mm (measured: 5.6 mm clear at the closest), and no two
    // bodies touch (rapier's predicted contacts of neighbours 6 to 17 mm apart do not count).
    let scene = common::scene("pheeno_50.ron");
    let dir = common::temp_dir("pheeno50");
    let mut sim = Simulation::with_output(&scene, &dir).unwrap();
    sim.run(10_000).unwrap();
    let s = sim.finish().unwrap();
    let csv = std::fs::read_to_string(dir.join("robots.csv")).unwrap();
    let mut by_time: std::collections::BTreeMap<String, Vec<(f64, f64)>> = Default::default();
    for line in csv.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        by_time.entry(c[0].to_string()).or_default().push((c[2].parse().unwrap(), c[3].parse().unwrap()));
    }
    let r = 0.0635;
    let mut worst = f64::NEG_INFINITY;
    for pts in by_time.values() {
        for a in 0..pts.len() {
            for b in 0..a {
                let d = (pts[a].0 - pts[b].0).hypot(pts[a].1 - pts[b].1);
                worst = worst.max(2.0 * r - d);
            }
        }
    }
    println!("deepest overlap {worst:e} m over {} recorded steps; {s}", by_time.len());
    assert!(worst < 1e-3, "{worst} m");
    // The README's "5.6 mm clear at the closest", to a tenth of a millimetre.
    assert!((-worst - 5.6e-3).abs() < 0.1e-3, "closest clearance {} m", -worst);
    assert_eq!((s.contacts, s.max_penetration_m), (0, 0.0), "{s}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn robots_whose_bodies_overlap_at_the_start_are_a_one_line_error() {
    let mut scene = common::scene("paper_pheeno.ron");
    scene.robots[1].attach = Some((scene.robots[0].grip().0 + 0.05, scene.robots[0].grip().1));
    scene.robots[1].heading_deg = scene.robots[0].heading_deg;
    let e = Scene::from_ron_str(&scene.to_ron(), "t.ron").unwrap_err().to_string();
    assert_eq!(e, "t.ron: invalid scene (1 error): robots[1]: its body overlaps robots[0]'s by 0.0770 m at the start");
    // A point mass's disc.
    let mut pm = common::scene("post_hit.ron");
    pm.robots[0].radius = Some(0.1);
    pm.robots[4].radius = Some(0.1);
    pm.robots[4].attach = Some((0.8, -0.3));
    let e = Scene::from_ron_str(&pm.to_ron(), "t.ron").unwrap_err().to_string();
    assert_eq!(e, "t.ron: invalid scene (1 error): robots[4]: its body overlaps robots[0]'s by 0.1000 m at the start");
}

#[test]
fn a_point_mass_robots_disc_moves_with_the_load_and_meets_the_walls() {
    // Robot 1 of the paper's team, moved to (1.0, 0.39) on the load's front edge, gets a
    // 0.2 m disc: its rim reaches x = 1.2, past the load's own front (1.1), so carried along x
    // toward the wall at x = 3 it is the robot's disc, not the load, that meets the wall.
    let mut scene = common::scene("post_hit.ron");
    scene.robots[1].attach = Some((1.0, 0.39));
    scene.robots[1].radius = Some(0.2);
    scene.arena =
        Some(ArenaSpec { walls: Some(WallsSpec::Box(6.0, 4.0)), obstacles: vec![], friction: 0.5, restitution: 0.0 });
    scene.sim.duration = 25.0;
    let scene = Scene::from_ron_str(&scene.to_ron(), "t.ron").unwrap();
    let dir = common::temp_dir("disc");
    let mut sim = Simulation::with_output(&scene, &dir).unwrap();
    sim.run(scene.duration_steps()).unwrap();
    let s = sim.finish().unwrap();
    let contacts = std::fs::read_to_string(dir.join("contacts.csv")).unwrap();
    // The first row where the wall pushes (rows start within rapier's prediction distance).
    let first: Vec<&str> = contacts
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<&str>>())
        .find(|c| c[3].parse::<f64>().unwrap() > 0.0)
        .expect("a contact that pushes");
    println!("{s}\n{first:?}");
    assert_eq!((first[1], first[2]), ("robots[1]", "walls"));
    let x: f64 = first[4].parse().unwrap();
    assert!((x - 3.0).abs() < 3e-3, "on the wall at x = 3: {x}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_supervisor_takes_the_team_through_the_door_without_touching_it() {
    // corridor.ron: a 2.2 m door in a wall at x = 4 m; the load, 1.5 m across, passes with
    // 0.35 m to spare each side when it holds the path: no contact, every waypoint reached
    // (measured cross-track error at most 25 mm).
    let scene = common::scene("corridor.ron");
    let mut sim = Simulation::new(&scene);
    sim.run(scene.duration_steps()).unwrap();
    let s = sim.finish().unwrap();
    let m = s.supervisor.clone().unwrap();
    println!("{m:?}; {} contacts", s.contacts);
    assert_eq!(s.contacts, 0, "{s}");
    // The README's 25 mm, to half a millimetre.
    assert!(m.last_reached && (m.max_cross_track_m - 0.025).abs() < 0.5e-3, "{m:?}");
}

#[test]
fn a_team_resized_past_what_fits_is_an_error_not_an_overlap() {
    let scene = common::scene("paper_pheeno.ron");
    // 30 fit; 60 do not (the outline is 6.1 m, but by the corners grips come closer).
    assert!(cotransport::run::sweep::apply(&scene, "robots", 30.0).is_ok());
    assert_eq!(
        cotransport::run::sweep::apply(&scene, "robots", 60.0).unwrap_err(),
        "robots: 60 robots with bodies of 0.127 m cannot fit along the load's 6.100 m outline (two would be 0.0669 m apart)"
    );
}

#[test]
fn a_robot_on_an_obstacle_or_beyond_the_walls_and_a_concave_obstacle_are_errors() {
    let mut scene = common::scene("post_hit.ron");
    scene.robots[0].radius = Some(0.1);
    let arena = scene.arena.as_mut().unwrap();
    arena.walls = Some(WallsSpec::Box(1.9, 1.9));
    arena.obstacles = vec![ObstacleSpec::Circle { center: (0.95, -0.3), radius: 0.1 }];
    scene.load.shape = ShapeSpec::Box(0.2, 0.2);
    scene.load.inertia = None;
    scene.robots.truncate(1);
    scene.robots[0].attach = Some((0.05, 0.0));
    let errors = |s: &Scene| Scene::from_ron_str(&s.to_ron(), "t.ron").unwrap_err().to_string();
    // Its 0.1 m disc at (0.05, 0) is clear; moved to (0.08, 0) with the post at (0.25, 0) of
    // radius 0.1 it overlaps it by 0.03 m; at the walls' x = 0.95 with a 1.9 m box ... .
    let mut on_post = scene.clone();
    on_post.robots[0].attach = Some((0.08, 0.0));
    on_post.arena.as_mut().unwrap().obstacles = vec![ObstacleSpec::Circle { center: (0.25, 0.0), radius: 0.1 }];
    assert_eq!(
        errors(&on_post),
        "t.ron: invalid scene (1 error): robots[0]: its body starts on arena.obstacles[0], by 0.0300 m"
    );
    let mut beyond = scene.clone();
    beyond.arena.as_mut().unwrap().walls = Some(WallsSpec::Box(0.2, 0.2));
    beyond.arena.as_mut().unwrap().obstacles.clear();
    beyond.load.shape = ShapeSpec::Box(0.1, 0.1);
    beyond.robots[0].attach = Some((0.05, 0.0));
    assert_eq!(
        errors(&beyond),
        "t.ron: invalid scene (1 error): robots[0]: its body starts beyond the walls, by 0.0500 m"
    );
    let mut concave = common::scene("post_hit.ron");
    concave.arena.as_mut().unwrap().obstacles =
        vec![ObstacleSpec::Polygon(vec![(3.0, 0.0), (4.0, 0.0), (3.5, 0.2), (4.0, 1.0), (3.0, 1.0)])];
    assert_eq!(
        errors(&concave),
        "t.ron: invalid scene (1 error): arena.obstacles[0]: must be convex, with no three vertices in a line (its collider is the convex hull)"
    );
}

#[test]
fn a_disc_that_touches_nothing_changes_nothing() {
    // A point mass's disc is a massless collider of the load's body, far from the post here.
    // Before, it turned the load-post contact pair round (rapier orders a pair by collider
    // handles, which followed bevy's archetypes, and the disc's `ChildOf` moved the load into
    // a newer one than the post's); computed ball against polygon instead of polygon against
    // ball the contact rounded otherwise in f32, and grew that to a millimetre (post_hit's
    // penetration 5.66e-5 m became 4.43e-5 m).
    let plain = common::scene("post_hit.ron");
    let mut with_disc = plain.clone();
    with_disc.robots[3].radius = Some(0.05);
    let with_disc = Scene::from_ron_str(&with_disc.to_ron(), "disc").unwrap();
    let run = |scene: &Scene| {
        let mut sim = Simulation::new(scene);
        sim.run(20_000).unwrap();
        let state = sim.load_state();
        (state, sim.finish().unwrap())
    };
    let ((a, sa), (b, sb)) = (run(&plain), run(&with_disc));
    assert_eq!(sa.contacts, 1);
    assert_eq!((a.position, a.velocity, a.theta, a.omega), (b.position, b.velocity, b.theta, b.omega));
    assert_eq!(sa.max_penetration_m, sb.max_penetration_m);
    assert_eq!(sa.contacts, sb.contacts);
}
