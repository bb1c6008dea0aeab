//! Experiments on a timeline: failures, stuck actuators, new commands, pushes, payload changes
//! and a waypoint supervisor, each checked against a physical claim, against the exact
//! reference, and for its errors.

mod common;

use bevy::ecs::system::RunSystemOnce;
use bevy::math::DVec2;
use bevy::prelude::*;
use cotransport::run::app::Simulation;
use cotransport::scene::{Scene, SceneError};
use cotransport::sim::events::{EventSpec, TimedEvent};
use cotransport::sim::physics::energy::BodyMass;
use cotransport::sim::physics::{Load, LoadDrag, LoadFrame, LoadState};
use cotransport::sim::robot::{Actuator, Robot};

fn ev(at: f64, event: EventSpec) -> TimedEvent {
    TimedEvent { at, event }
}

fn paper() -> Scene {
    common::scene("paper_point_mass.ron")
}

/// The load CG's speed now, m/s.
fn speed(sim: &mut Simulation) -> f64 {
    sim.load_state().velocity.length()
}

#[test]
fn one_of_five_failed_the_team_still_reaches_v_des_when_the_rest_suffices() {
    // On a dragged load (1.5 N s/m) the team needs linear x v_des = 0.15 N along phi. With
    // robot 1 failed the other four have 0.4 N. Inside the layer each pushes
    // k1 (v_des - v) / eps1 = 40 N s/m x (0.1 - v), so the four hold 160 (0.1 - v) = 1.5 v:
    // v = 16 / 161.5 = 0.09907 m/s (all five would hold 20 / 201.5 = 0.09926 m/s, so the bound
    // tells four from five). With four failed, the one left has 0.1 N < 0.15 N: the load can
    // reach at most 0.1 / 1.5 = 0.0667 m/s (measured 0.06667).
    let mut scene = paper();
    scene.load.drag = Some(LoadDrag { linear: 1.5, angular: 0.3 });
    scene.sim.duration = 20.0;
    let one = Scene { events: vec![ev(5.0, EventSpec::FailRobot { robot: 1 })], ..scene.clone() };
    let mut sim = Simulation::new(&one);
    sim.run(20_000).unwrap();
    let s = sim.finish().unwrap();
    println!("one of five failed: {:?} {:?}", s.final_speed_along_m_s, s.events);
    let four_hold = 16.0 / 161.5;
    assert!((s.final_speed_along_m_s - four_hold).abs() < 5e-5, "{s:?}, expected {four_hold}");
    // The four stay inside their layers throughout (measured: recovered at once, 5.0 s).
    assert!(s.events[0].recovered_at_s.is_some_and(|t| t < 6.0), "{:?}", s.events);
    let four = Scene { events: (1..5).map(|r| ev(5.0, EventSpec::FailRobot { robot: r })).collect(), ..scene };
    let mut sim = Simulation::new(&four);
    sim.run(20_000).unwrap();
    let v = speed(&mut sim);
    println!("four of five failed: {v} m/s");
    // Its force over the drag, 0.1 / 1.5 = 0.0667 m/s (the README's figure; measured 0.06667).
    assert!((v - 0.1 / 1.5).abs() < 1e-4, "{v} m/s, 0.0667 m/s");
}

#[test]
fn a_stuck_robots_force_is_constant() {
    // Robot 2 sticks at 0.2 s, mid-transient: from then on it applies the force it commanded
    // at its last healthy step (t = 0.199 s), while its controller's command keeps changing.
    let scene = Scene { events: vec![ev(0.2, EventSpec::StuckRobot { robot: 2 })], ..paper() };
    let mut sim = Simulation::new(&scene);
    let robot2 = |sim: &mut Simulation| {
        let world = sim.app.world_mut();
        let mut q = world.query::<(&Robot, &Actuator, &cotransport::sim::control::ForceCommand)>();
        q.iter(world).find(|r| r.0.index == 2).map(|(_, a, c)| (a.held, c.0)).unwrap()
    };
    // What robot 2 put on the load this step: the load's force (no drag, no push here) less
    // the other four's commands, which their working actuators apply as they are.
    let applied_by_2 = |sim: &mut Simulation| {
        let world = sim.app.world_mut();
        let total =
            world.query_filtered::<&cotransport::sim::physics::LoadWrench, With<Load>>().single(world).unwrap().force;
        let mut q = world.query::<(&Robot, &cotransport::sim::control::ForceCommand)>();
        total - q.iter(world).filter(|r| r.0.index != 2).map(|r| r.1.0).sum::<DVec2>()
    };
    sim.run(200).unwrap();
    let (_, last_healthy) = robot2(&mut sim);
    assert!((applied_by_2(&mut sim) - last_healthy).length() < 1e-15, "healthy, it applies its command");
    let mut commanded = Vec::new();
    for _ in 0..300 {
        sim.run(1).unwrap();
        let (held, command) = robot2(&mut sim);
        assert_eq!(held, [last_healthy.x, last_healthy.y], "the held force stays that of step 199");
        let applied = applied_by_2(&mut sim);
        assert!((applied - last_healthy).length() < 1e-15, "applied {applied}, held {last_healthy}");
        commanded.push(command);
    }
    assert!(commanded.windows(2).any(|w| w[0] != w[1]), "the controller's command changes meanwhile");
}

#[test]
fn add_mass_matches_the_composite_body_and_keeps_every_point_moving() {
    // 0.4 kg at (0.3, -0.2) m at 10 s on the paper's load and team.
    let scene = common::scene("payload_change.ron");
    let mut sim = Simulation::new(&scene);
    sim.run(10_000).unwrap();
    let before = sim.load_state();
    let points = [DVec2::new(1.0, 0.4), DVec2::new(-0.8, 0.6), DVec2::ZERO];
    let point_velocity = |s: &LoadState, p: DVec2, frame: &LoadFrame| s.body_point_velocity(p + frame.cg_in_body);
    let world = sim.app.world_mut();
    let frame0 = *world.query_filtered::<&LoadFrame, With<Load>>().single(world).unwrap();
    let v_before: Vec<DVec2> = points.iter().map(|p| point_velocity(&before, *p, &frame0)).collect();
    // The event takes effect at step 10,000, before its commands: apply it alone.
    world.run_system_once(cotransport::sim::events::apply_events).unwrap();
    let (frame, mass, velocity) = {
        let mut q = world.query_filtered::<(&LoadFrame, &BodyMass, &bevy_rapier2d::prelude::Velocity), With<Load>>();
        let (f, m, v) = q.single(world).unwrap();
        (*f, *m, *v)
    };
    // Closed form: robots and load and the new mass as one rigid body (load frame).
    let parts: Vec<(f64, DVec2)> = scene
        .robots
        .iter()
        .map(|r| (r.mass, DVec2::new(r.grip().0, r.grip().1)))
        .chain([(1.0, DVec2::ZERO), (0.4, DVec2::new(0.3, -0.2))])
        .collect();
    let total: f64 = parts.iter().map(|p| p.0).sum();
    let cg = parts.iter().map(|p| p.1 * p.0).sum::<DVec2>() / total;
    let inertia = 0.33 + parts.iter().map(|(m, r)| m * (*r - cg).length_squared()).sum::<f64>();
    assert!((mass.mass - 1.9).abs() < 1e-12 && (total - 1.9).abs() < 1e-12);
    let com_load = frame.com_in_body - frame.cg_in_body;
    assert!((com_load - cg).length() < 1e-12, "CG {com_load} vs {cg}");
    assert!((mass.inertia - inertia).abs() < 1e-12, "inertia {} vs {inertia}", mass.inertia);
    // Every point keeps its velocity (f32 velocities: 1e-7 m/s).
    let (v_com, w) = (velocity.linear.as_dvec2(), velocity.angular as f64);
    let rotation = DVec2::from_angle(before.theta);
    for (p, v0) in points.iter().zip(&v_before) {
        let v1 = v_com + w * rotation.rotate(*p + frame.cg_in_body - frame.com_in_body).perp();
        assert!((v1 - *v0).length() < 1e-7, "point {p}: {v0} before, {v1} after");
    }
    // And rapier's body, once it has taken the new mass properties in (its next step), has
    // the same mass, centre of mass and inertia, to f32 precision (1e-6 relative).
    let mut sim = Simulation::new(&scene);
    sim.run(10_001).unwrap();
    let world = sim.app.world_mut();
    let handle =
        world.query_filtered::<&bevy_rapier2d::prelude::RapierRigidBodyHandle, With<Load>>().single(world).unwrap().0;
    let mut sets = world.query::<&bevy_rapier2d::plugin::context::RapierRigidBodySet>();
    let body = sets.single(world).unwrap().bodies.get(handle).unwrap();
    let local_com = body.local_center_of_mass();
    let rapier_inertia = body.mass_properties().local_mprops.principal_inertia() as f64;
    println!("rapier: {} kg, COM {local_com}, {rapier_inertia} kg m^2", body.mass());
    assert!((body.mass() as f64 - 1.9).abs() < 2e-6, "{}", body.mass());
    let com = frame.com_in_body;
    assert!((local_com.x as f64 - com.x).hypot(local_com.y as f64 - com.y) < 1e-6, "{local_com} vs {com}");
    assert!((rapier_inertia - inertia).abs() < 1e-6 * inertia, "{rapier_inertia} vs {inertia}");
}

#[test]
fn a_push_on_a_dragged_load_decays_with_m_over_linear() {
    // Every robot failed: only the drag acts after the push, so the load's speed decays as
    // exp(-t / tau), tau = M / linear = 1.5 kg / 1.5 N s/m = 1 s (the robots' mass rides
    // along). The push is through the CG, so it does not turn the load.
    let mut scene = paper();
    scene.load.drag = Some(LoadDrag { linear: 1.5, angular: 0.3 });
    let cg = cotransport::scene::TeamMass::of(&scene).cg;
    scene.events = (0..5).map(|r| ev(0.0, EventSpec::FailRobot { robot: r })).collect();
    scene.events.push(ev(1.0, EventSpec::Push { force: (0.3, 0.1), point: (cg.x, cg.y), duration: 0.5 }));
    let mut sim = Simulation::new(&scene);
    sim.run(1_500).unwrap();
    let v0 = speed(&mut sim);
    sim.run(1_000).unwrap();
    let v1 = speed(&mut sim);
    let ratio = v1 / v0;
    println!("after the push: {v0} m/s, 1 s later {v1} m/s: ratio {ratio} (exp(-1) = {})", (-1.0f64).exp());
    assert!(v0 > 0.05, "the push moved the load: {v0} m/s");
    // Explicit Euler at 1 ms: (1 - dt / tau)^1000 = 0.36770 against e^-1 = 0.36788; 0.1 %.
    assert!((ratio - (-1.0f64).exp()).abs() < 1e-3, "{ratio}");
    // The README's 0.3676, to a unit of its last digit.
    assert!((ratio - 0.3676).abs() < 1e-4, "{ratio}");
}

#[test]
fn set_target_is_followed_within_the_converge_time() {
    // A new command at 10 s: 0.06 m/s along 120 deg, 90 deg from the old 0.1 m/s along 30 deg.
    // The velocity must change by |dv| = hypot(0.1, 0.06) = 0.1166 m/s, and the team's five
    // 0.1 N forces can change the 1.5 kg body's by at most 0.5 N / 1.5 kg: no team can do it in
    // less than |dv| M / (N f) = 0.350 s, or reach its layers (within eps = 0.01 m/s of the
    // command on each axis) in less than (|dv| - sqrt 2 eps) M / (N f) = 0.308 s. Measured: inside
    // its layers 0.341 s after, settled 0.368 s after; the bound is 10 % over the minimum.
    let scene = Scene {
        events: vec![ev(10.0, EventSpec::SetTarget { speed: 0.06, direction_deg: 120.0, robots: None })],
        sim: cotransport::scene::SimSettings { duration: 15.0, ..paper().sim },
        ..paper()
    };
    let mut sim = Simulation::new(&scene);
    sim.run(scene.duration_steps()).unwrap();
    let s = sim.finish().unwrap();
    let e = &s.events[0];
    println!("{e:?}; settled {:?}", s.settled_at_s);
    assert_eq!((e.event, e.time_s), ("SetTarget", 10.0));
    let dv = 0.1f64.hypot(0.06);
    let minimum = dv * 1.5 / 0.5;
    let into_layers = (dv - 2f64.sqrt() * 0.01) * 1.5 / 0.5;
    let recovered = e.recovered_at_s.expect("back inside the layers") - 10.0;
    assert!(
        recovered >= into_layers && recovered <= 1.1 * minimum,
        "{recovered} s, {into_layers} to {}",
        1.1 * minimum
    );
    let settled = s.settled_at_s.expect("settled on the new command") - 10.0;
    assert!(settled >= into_layers && settled <= 1.1 * minimum, "settled {settled} s after");
    assert!((s.final_speed_along_m_s - 0.06).abs() < 1e-4 && s.target_direction_deg == 120.0, "{s:?}");
}

#[test]
fn the_supervisor_reaches_every_waypoint_close_to_the_path() {
    let scene = common::scene("waypoints.ron");
    let mut sim = Simulation::new(&scene);
    sim.run(scene.duration_steps()).unwrap();
    let s = sim.finish().unwrap();
    let m = s.supervisor.clone().expect("a supervisor");
    println!("{m:?}");
    assert!(m.last_reached && m.reached_at_s.iter().all(|r| r.is_some()), "{m:?}");
    // Each 2 m side at 0.1 m/s takes 20 s, plus the turns.
    let times: Vec<f64> = m.reached_at_s.iter().map(|r| r.unwrap()).collect();
    for (k, w) in times.windows(2).enumerate() {
        assert!(w[1] - w[0] > 19.0 && w[1] - w[0] < 23.0, "leg {k}: {times:?}");
    }
    // Measured: 6.8 mm at most (at the corners: the turn, 0.25 s late), rms 1.9 mm.
    assert!(m.max_cross_track_m < 0.01 && m.rms_cross_track_m < 0.003, "{m:?}");
    // At the end it asks for speed 0 and the load stops there.
    assert!(m.last_broadcast.is_some_and(|b| b[1] == 0.0) && s.final_speed_along_m_s.abs() < 1e-3, "{s:?}");
}

#[test]
fn every_event_and_the_drag_match_the_exact_reference() {
    // A failure, a stuck actuator, a recovery, a new command, two pushes and an added mass on
    // a dragged load: the app against the reference, which implements each again, over 30 s.
    let mut scene = paper();
    scene.sim.duration = 30.0;
    scene.load.drag = Some(LoadDrag { linear: 0.8, angular: 0.2 });
    scene.events = vec![
        ev(3.0, EventSpec::FailRobot { robot: 1 }),
        ev(5.0, EventSpec::StuckRobot { robot: 3 }),
        ev(9.0, EventSpec::RecoverRobot { robot: 3 }),
        ev(11.0, EventSpec::SetTarget { speed: 0.07, direction_deg: -45.0, robots: None }),
        ev(13.0, EventSpec::Push { force: (0.2, -0.1), point: (0.5, 0.3), duration: 0.7 }),
        ev(16.0, EventSpec::AddMass { mass: 0.5, point: (-0.4, 0.3) }),
        ev(18.0, EventSpec::RecoverRobot { robot: 1 }),
        ev(21.0, EventSpec::Push { force: (-0.05, 0.15), point: (-0.6, -0.2), duration: 2.0 }),
    ];
    let scene = Scene::from_ron_str(&scene.to_ron(), "events.ron").unwrap();
    let (dp, dth) = common::reference_errors(&scene, scene.duration_steps());
    println!("all events vs reference over 30 s: {dp:.3e} m, {dth:.3e} rad");
    // The bounds, 1 mm and 1 mrad; measured 1.8e-5 m and 4.1e-7 rad.
    assert!(dp < 1e-3 && dth < 1e-3, "{dp} m, {dth} rad");
    assert!(dp < 3e-5 && dth < 1e-6, "near what is measured: {dp} m, {dth} rad");
}

#[test]
fn event_runs_are_deterministic_and_write_events_csv() {
    let scene = common::scene("gust.ron");
    let dirs = [common::temp_dir("ev-a"), common::temp_dir("ev-b")];
    for dir in &dirs {
        let mut sim = Simulation::with_output(&scene, dir).unwrap();
        sim.run(16_000).unwrap();
        sim.finish().unwrap();
    }
    for f in ["load.csv", "robots.csv", "events.csv"] {
        let (a, b) = (std::fs::read(dirs[0].join(f)).unwrap(), std::fs::read(dirs[1].join(f)).unwrap());
        assert!(a == b, "{f} differs");
    }
    // The summaries too, but for the wall-clock fields.
    let summary_without_wall = |dir: &std::path::Path| {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
        let fields = v.as_object_mut().unwrap();
        for wall in ["wall_s", "steps_per_s", "real_time_factor"] {
            assert!(fields.remove(wall).is_some(), "{wall}");
        }
        v
    };
    assert_eq!(summary_without_wall(&dirs[0]), summary_without_wall(&dirs[1]));
    // Both pushes are marked on the figures, labelled.
    cotransport::tools::figures::plot_dir(&dirs[0], cotransport::tools::figures::Formats::default()).unwrap();
    let svg = std::fs::read_to_string(dirs[0].join("figures").join("rotation_drift.svg")).unwrap();
    assert_eq!(svg.matches("\nPush\n").count(), 2 * 3, "a labelled line per push on each of the 3 panels");
    let events = std::fs::read_to_string(dirs[0].join("events.csv")).unwrap();
    assert_eq!(
        events,
        "t,event,robot,details\n8.000,Push,,\"force (0.15, -0.05) N at (0.4, 0.2) m for 0.5 s\"\n14.000,Push,,\"force (-0.1, 0.2) N at (-0.5, 0) m for 1 s\"\n"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dirs[0].join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["events"].as_array().unwrap().len(), 2);
    assert_eq!(summary["events"][1]["time_s"], 14.0);
    for d in &dirs {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn an_event_takes_effect_at_the_step_that_rounds_to_its_time() {
    // at = 0.0105 s with dt = 1 ms: the first k with k dt >= at - dt / 2 = 0.01 s is k = 10.
    assert_eq!(cotransport::sim::events::event_step(0.0105, 1e-3), 10);
    assert_eq!(cotransport::sim::events::event_step(0.0104, 1e-3), 10);
    assert_eq!(cotransport::sim::events::event_step(0.0106, 1e-3), 11);
    assert_eq!(cotransport::sim::events::event_step(0.0, 1e-3), 0);
    // A push of 0.5 s from 8 s acts on the 500 steps 8000..8499.
    let scene = Scene {
        events: vec![ev(8.0, EventSpec::Push { force: (1.0, 0.0), point: (0.0, 0.0), duration: 0.5 })],
        ..paper()
    };
    let mut sim = Simulation::new(&scene);
    let wrench = |sim: &mut Simulation| {
        let world = sim.app.world_mut();
        world.query_filtered::<&cotransport::sim::physics::LoadWrench, With<Load>>().single(world).unwrap().force
    };
    sim.run(8_000).unwrap();
    let quiet = wrench(&mut sim);
    let mut pushed = Vec::new();
    for step in 8_000..8_600u64 {
        sim.run(1).unwrap();
        if (wrench(&mut sim) - quiet).x > 0.5 {
            pushed.push(step);
        }
    }
    assert_eq!((pushed.len(), pushed.first(), pushed.last()), (500, Some(&8_000), Some(&8_499)), "{pushed:?}");
    assert!(pushed.windows(2).all(|w| w[1] == w[0] + 1), "one unbroken window");
}

#[test]
fn events_and_the_supervisor_are_swept_by_path_and_bad_ones_are_one_line_errors() {
    let scene = common::scene("fault_one_of_five.ron");
    let s = cotransport::run::sweep::apply(&scene, "events.0.at", 7.5).unwrap();
    assert_eq!(s.events[0].at, 7.5);
    let s = cotransport::run::sweep::apply(&scene, "events.1.event.robot", 3.0).unwrap();
    assert_eq!(s.events[1].event, EventSpec::RecoverRobot { robot: 3 });
    let payload = common::scene("payload_change.ron");
    let s = cotransport::run::sweep::apply(&payload, "events.0.event.mass", 0.8).unwrap();
    assert_eq!(s.events[0].event, EventSpec::AddMass { mass: 0.8, point: (0.3, -0.2) });
    let invalid = |events: &str| -> Vec<String> {
        let text = cotransport::scene::DEFAULT_SCENE_RON
            .replace("controller: SlidingMode", &format!("events: [{events}],\n    controller: SlidingMode"));
        match Scene::from_ron_str(&text, "t.ron") {
            Err(SceneError::Invalid { errors, .. }) => errors.iter().map(|e| e.to_string()).collect(),
            other => panic!("{other:?}"),
        }
    };
    assert_eq!(
        invalid("(at: 1.0, event: FailRobot(robot: 7))"),
        vec!["events[0].event.robot: 7 is out of range (5 robots)"]
    );
    assert_eq!(
        invalid("(at: 1.0, event: FailRobot(robot: 0)), (at: 500.0, event: StuckRobot(robot: 1))"),
        vec![
            "events[1].at: 500 s falls at or after the run's end (120000 steps of 0.001 s = sim.duration 120 s; it would take effect at step 500000, the first with k dt >= at - dt/2): give a time before 119.9995 s, or a longer duration"
        ]
    );
    assert_eq!(invalid("(at: -1.0, event: FailRobot(robot: 0))"), vec!["events[0].at: must be >= 0 s, got -1"]);
    assert_eq!(
        invalid("(at: 2.0, event: AddMass(mass: -1.0, point: (5.0, 0.0)))"),
        vec![
            "events[0].event.mass: must be > 0, got -1",
            "events[0].event.point: (5, 0) m lies outside the load's shape (by more than 0.001 m)"
        ]
    );
    assert_eq!(
        invalid("(at: 2.0, event: Push(force: (NaN, 0.0), point: (0.0, 0.0), duration: 0.0))"),
        vec![
            "events[0].event.force.0: must be a finite number, got NaN",
            "events[0].event.duration: must be > 0, got 0"
        ]
    );
    assert_eq!(
        invalid("(at: 2.0, event: SensorBias(robot: 0, heading_deg: 5.0))"),
        vec!["events[0].event: SensorBias biases a DiffDrive robot's compass; this is a PointMass team"]
    );
    let text = cotransport::scene::DEFAULT_SCENE_RON.replace(
        "controller: SlidingMode",
        "supervisor: Some(Waypoints(points: [], speed: 0.1, tolerance: 0.05, rate_hz: 3.0, latency_s: 0.25)),\n    controller: SlidingMode",
    );
    let e = Scene::from_ron_str(&text, "t.ron").unwrap_err().to_string();
    // The supervisor's fields are swept by path too.
    let s = cotransport::run::sweep::apply(&common::scene("waypoints.ron"), "supervisor.latency_s", 0.5).unwrap();
    assert!(
        matches!(s.supervisor, Some(cotransport::sim::supervisor::SupervisorSpec::Waypoints { latency_s, .. }) if latency_s == 0.5)
    );
    // An event in the last half step would fall on the final state: no step applies it.
    assert_eq!(
        invalid("(at: 119.9996, event: FailRobot(robot: 0))"),
        vec![
            "events[0].at: 119.9996 s falls at or after the run's end (120000 steps of 0.001 s = sim.duration 120 s; it would take effect at step 120000, the first with k dt >= at - dt/2): give a time before 119.9995 s, or a longer duration"
        ]
    );
    // Unknown fields are errors with their place, in events, supervisor and controller alike.
    for (from, to, message) in [
        (
            "controller: SlidingMode",
            "events: [(at: 1.0, event: FailRobot(robot: 0, force: 1.0))],\n    controller: SlidingMode",
            "Unexpected field named `force`",
        ),
        (
            "controller: SlidingMode",
            "events: [(at: 1.0, when: 2.0, event: FailRobot(robot: 0))],\n    controller: SlidingMode",
            "Unexpected field named `when`",
        ),
        (
            "controller: SlidingMode",
            "supervisor: Some(Waypoints(points: [(1.0, 0.0)], speed: 0.1, tolerance: 0.05, rate_hz: 2.0, latency_s: 0.25, gain: 1.0)),\n    controller: SlidingMode",
            "Unexpected field named `gain`",
        ),
        ("eps2: 0.01)", "eps2: 0.01, eps3: 0.01)", "Unexpected field named `eps3`"),
    ] {
        let text = cotransport::scene::DEFAULT_SCENE_RON.replace(from, to);
        let e = Scene::from_ron_str(&text, "t.ron").unwrap_err().to_string();
        assert!(e.starts_with("t.ron:") && e.contains(message) && !e.contains('\n'), "{e}");
    }
    assert_eq!(
        e,
        "t.ron: invalid scene (2 errors): supervisor.points: must list at least one waypoint, got none; supervisor.rate_hz: must make its period a whole number (at least 1) of sim.dt = 0.001 s steps, got 3 Hz (333.333 steps)"
    );
}

#[test]
fn trials_apply_the_events_in_every_trial() {
    let scene = common::scene("pheeno_compass_fault.ron");
    let trials = cotransport::run::trials::run_trials(&scene, 12_000, 2, 1, 2, None).unwrap();
    for s in &trials.summaries {
        assert_eq!(s.events.len(), 1);
        assert_eq!((s.events[0].event, s.events[0].robot, s.events[0].time_s), ("SensorBias", Some(0), 10.0));
    }
}

#[test]
fn the_cli_sweeps_an_events_time() {
    // gust.ron's first push, (0.15, -0.05) N for 0.5 s, at 4 s or at 11.5 s of a 12 s run. At 4 s
    // it is long over at the end: the load holds 20 / 201.5 = 0.09926 m/s (five robots'
    // 40 N s/m layers against 1.5 N s/m of drag). At 11.5 s it still acts at the end: the layers
    // hold it off quasi-statically (their time constant is 1.5 kg / 201.5 N s/m = 7 ms), so the
    // load ends faster by its component along phi over 201.5 N s/m, 0.105 / 201.5 = 5.2e-4 m/s,
    // and across by -0.118 / 201.5 = -5.9e-4 m/s (measured 5.39e-4 and -5.83e-4: the load's
    // turn adds 3 %; bounds 6 %).
    let dir = common::temp_dir("sweep-events");
    let scene = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes").join("gust.ron");
    let (code, stdout, stderr) = common::run(&[
        "sweep",
        "--scene",
        scene.to_str().unwrap(),
        "--set",
        "events.0.at=4,11.5",
        "--steps",
        "12000",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let text = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    let mut lines = text.lines();
    assert!(lines.next().unwrap().starts_with("point,events.0.at,team_size,status,"), "{text}");
    let mut rows: Vec<Vec<String>> = lines.map(|l| l.split(',').map(str::to_string).collect()).collect();
    rows.sort_by_key(|r| r[0].parse::<usize>().unwrap());
    assert_eq!(rows.len(), 2, "{text}");
    assert_eq!((rows[0][1].as_str(), rows[1][1].as_str(), rows[1][3].as_str()), ("4", "11.5", "ok"), "{text}");
    let cell = |r: &Vec<String>, k: usize| r[k].parse::<f64>().unwrap();
    let (phi, force) = (30f64.to_radians(), DVec2::new(0.15, -0.05));
    let (along, across) = (force.dot(DVec2::from_angle(phi)) / 201.5, force.dot(DVec2::from_angle(phi).perp()) / 201.5);
    assert!((cell(&rows[0], 6) - 20.0 / 201.5).abs() < 1e-5, "{text}");
    let (d_along, d_across) = (cell(&rows[1], 6) - cell(&rows[0], 6), cell(&rows[1], 7) - cell(&rows[0], 7));
    println!("pushed at the end: {d_along:.3e} along ({along:.3e}), {d_across:.3e} across ({across:.3e}) m/s");
    assert!((d_along / along - 1.0).abs() < 0.06 && (d_across / across - 1.0).abs() < 0.06, "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every robot's (index, heading reading - true heading, true heading), rad.
fn compass_errors(sim: &mut Simulation) -> Vec<(usize, f64, f64)> {
    let world = sim.app.world_mut();
    let mut q =
        world.query::<(&Robot, &cotransport::sim::sensors::HeadingSensor, &cotransport::sim::robot::RobotKinematics)>();
    let mut v: Vec<_> = q.iter(world).map(|(r, h, k)| (r.index, h.0 - k.heading, k.heading)).collect();
    v.sort_by_key(|e| e.0);
    v
}

#[test]
fn a_compass_bias_turns_its_robot_and_a_zero_bias_takes_it_back() {
    // Robot 0's compass reads 10 deg more from 10 s and right again from 20 s (ideal sensors
    // otherwise): its reading is its heading + 10 deg exactly in between, its controller
    // turns it to phi - 10 deg (it swivels on its arm's pivot) while the others hold phi, and
    // from 20 s it turns back to phi.
    let mut scene = common::scene("pheeno_compass_fault.ron");
    scene.events.push(ev(20.0, EventSpec::SensorBias { robot: 0, heading_deg: 0.0 }));
    let phi = 30f64.to_radians();
    let mut sim = Simulation::new(&scene);
    sim.run(9_999).unwrap();
    let before = compass_errors(&mut sim);
    sim.run(10_000).unwrap();
    let biased = compass_errors(&mut sim);
    sim.run(10_001).unwrap();
    let after = compass_errors(&mut sim);
    println!("before {before:?}\nbiased {biased:?}\nafter {after:?}");
    for (i, error, _) in &before {
        assert_eq!(*error, 0.0, "robot {i} before the bias");
    }
    for (i, error, _) in &biased {
        let expected = if *i == 0 { 10f64.to_radians() } else { 0.0 };
        assert!((error - expected).abs() < 1e-12, "robot {i}: reading - truth = {error} rad");
    }
    let turned = biased[0].2 - phi;
    let others = biased[1..].iter().map(|e| (e.2 - phi).abs()).fold(0.0, f64::max);
    println!("robot 0 at 19.999 s: {} deg off phi; others at most {} deg", turned.to_degrees(), others.to_degrees());
    // Measured: 1.4e-5 deg off phi - 10 deg, the others within 7.5e-5 deg of phi (the
    // README's figures); bounds 2e-5 and 1e-4 deg.
    assert!(
        (turned + 10f64.to_radians()).abs() < 2e-5f64.to_radians(),
        "robot 0 on phi - 10 deg: {} deg",
        turned.to_degrees()
    );
    assert!(others < 1e-4f64.to_radians(), "the others hold phi: {} deg", others.to_degrees());
    for (i, error, heading) in &after {
        assert_eq!(*error, 0.0, "robot {i} after the bias is removed");
        assert!(
            (heading - phi).abs() < 0.5f64.to_radians(),
            "robot {i} back on phi: {} deg",
            (heading - phi).to_degrees()
        );
    }
}

#[test]
fn a_failed_or_stuck_pheeno_applies_no_or_its_held_torques() {
    // Robot 2 of the paper's Pheeno team sticks at 5 s: its held wheel torques stay those of
    // step 4999 while its controller's keep changing. With all five failed at 5 s, no motor
    // drives: the rolling team slows down under its wheels' damping alone.
    let mut scene = common::scene("paper_pheeno.ron");
    scene.events = vec![ev(5.0, EventSpec::StuckRobot { robot: 2 })];
    let robot2 = |sim: &mut Simulation| {
        let world = sim.app.world_mut();
        let mut q = world.query::<(&Robot, &Actuator, &cotransport::sim::robot::WheelTorques)>();
        q.iter(world).find(|r| r.0.index == 2).map(|(_, a, t)| (a.held, [t.right, t.left])).unwrap()
    };
    let mut sim = Simulation::new(&scene);
    sim.run(5_000).unwrap();
    let (held, last_healthy) = robot2(&mut sim);
    assert_eq!(held, last_healthy);
    let mut commanded = Vec::new();
    for _ in 0..2_000 {
        sim.run(1).unwrap();
        let (held, command) = robot2(&mut sim);
        assert_eq!(held, last_healthy, "held at step 4999's torques");
        commanded.push(command);
    }
    assert!(commanded.windows(2).any(|w| w[0] != w[1]), "its controller's torques change meanwhile");

    let mut speeds = Vec::new();
    for failed in [false, true] {
        let mut scene = common::scene("paper_pheeno.ron");
        if failed {
            scene.events = (0..5).map(|r| ev(5.0, EventSpec::FailRobot { robot: r })).collect();
        }
        let mut sim = Simulation::new(&scene);
        sim.run(5_000).unwrap();
        let v0 = speed(&mut sim);
        sim.run(5_000).unwrap();
        speeds.push((v0, speed(&mut sim)));
    }
    println!("working: {:?}; all failed: {:?}", speeds[0], speeds[1]);
    assert!((speeds[0].0 - speeds[1].0).abs() < 1e-12, "the same until 5 s");
    // Working, the team keeps its speed (0.0966 m/s: the layer of eps_v = 0.1 m/s);
    // failed, the wheels' damping stops it within 5 s (measured 1.4e-7 m/s left).
    assert!((speeds[0].1 - speeds[0].0).abs() < 1e-4 && speeds[0].1 > 0.09, "{:?}", speeds[0]);
    assert!(speeds[1].1 < 1e-6, "failed, it stops: {:?}", speeds[1]);
}

#[test]
fn an_added_mass_matches_the_exact_reference_over_120_s() {
    // payload_change.ron: 0.4 kg at (0.3, -0.2) m at 10 s. From then rapier integrates about a
    // centre of mass 0.07 m off the body's origin, and the f32 rounding of that arm each step
    // adds up: measured 1.2e-4 m over 120 s (1.1e-5 m over the scene's own 20 s; the paper
    // scene without the event: 2.4e-6 m over 120 s) and 2.1e-10 rad, with rapier's half-step
    // offset out; bounds with a 50 % margin.
    let scene = common::scene("payload_change.ron");
    let (dp, dth) = common::reference_errors(&scene, 120_000);
    println!("payload_change vs reference over 120 s: {dp:.3e} m, {dth:.3e} rad");
    assert!(dp < 1.8e-4 && dth < 3.2e-10, "{dp} m, {dth} rad");
    // Over the scene's own 20 s (the README's 1.1e-5 m), with the same margin.
    let (dp20, _) = common::reference_errors(&scene, 20_000);
    println!("over 20 s: {dp20:.3e} m");
    assert!(dp20 < 1.65e-5, "{dp20} m");
}
