//! The controllers beside the sliding-mode law: each against a physical claim, against the
//! exact reference, for its decentralization, and through `compare` and sweeps.

mod common;

use bevy::prelude::*;
use cotransport::run::app::Simulation;
use cotransport::scene::{Role, Scene};
use cotransport::sim::control::access::check_decentralized;
use cotransport::sim::control::{ControllerSpec, LawState};
use cotransport::sim::events::{EventSpec, TimedEvent};
use cotransport::sim::robot::Robot;

fn with(scene: &Scene, controller: ControllerSpec) -> Scene {
    let mut s = scene.clone();
    s.controller = controller;
    Scene::from_ron_str(&s.to_ron(), "t.ron").unwrap_or_else(|e| panic!("{e}"))
}

fn run(scene: &Scene, steps: u64) -> cotransport::sim::telemetry::Summary {
    let mut sim = Simulation::new(scene);
    sim.run(steps).unwrap();
    sim.finish().unwrap()
}

/// compare_drag without its push: the steady state of each law under 3 N s/m of drag.
fn dragged() -> Scene {
    let mut s = common::scene("compare_drag.ron");
    s.events.clear();
    s
}

#[test]
fn under_drag_pi_has_no_steady_error_and_p_and_the_layer_leave_the_predicted_one() {
    // Along phi at steady state (every robot at the same velocity v), N robots each give
    // u = g (v_des - v) and the drag takes `linear v`: N g (v_des - v) = linear v, so the
    // error is v_des - v = v_des linear / (N g + linear), where g = kp for P and
    // g = k1 / eps1 for the sliding-mode law inside its layer (its linear part). PI's integral
    // holds the drag's share with s = 0.
    let scene = dragged();
    let (n, linear, v_des) = (5.0, 3.0, 0.1);
    let sm = run(&scene, 30_000);
    let p = run(
        &with(&scene, ControllerSpec::Proportional(cotransport::sim::control::ProportionalGains { kp: 4.0 })),
        30_000,
    );
    let pi = run(&with(&scene, ControllerSpec::PI(cotransport::sim::control::PiGains { kp: 3.0, ki: 4.0 })), 30_000);
    let error = |s: &cotransport::sim::telemetry::Summary| v_des - s.final_speed_along_m_s;
    let predicted = |g: f64| v_des * linear / (n * g + linear);
    println!(
        "SM {:.6e} (predicted {:.6e}), P {:.6e} ({:.6e}), PI {:.3e}",
        error(&sm),
        predicted(40.0),
        error(&p),
        predicted(4.0),
        error(&pi)
    );
    // Measured: SM 1.482e-3 vs 1.478e-3 and P 1.3074e-2 vs 1.3043e-2 (the load still turns
    // slowly towards its drag-balanced orientation: 0.3 % and 0.24 %), the README's figures,
    // each to a unit of its last digit.
    assert!((error(&sm) / predicted(40.0) - 1.0).abs() < 0.01, "SM {}", error(&sm));
    assert!((error(&p) / predicted(4.0) - 1.0).abs() < 0.01, "P {}", error(&p));
    assert!((error(&sm) - 1.482e-3).abs() < 1e-6 && (error(&p) - 1.3074e-2).abs() < 1e-6, "{sm} {p}");
    // PI: measured 5.5e-9 m/s after 30 s (the README's 5e-9); bound 1e-8.
    assert!(error(&pi).abs() < 1e-8, "PI {}", error(&pi));
    assert_eq!(
        (sm.controller.as_str(), p.controller.as_str(), pi.controller.as_str()),
        ("sliding_mode", "proportional", "pi")
    );
}

#[test]
fn every_point_mass_law_matches_the_exact_reference_over_30_s() {
    // The reference implements each law again (with the drag and the push of compare_drag):
    // the bound is 1 mm. Measured: 2.7e-7 m (sliding mode), 2.5e-7 (PI), 3.4e-6 (P),
    // 1.1e-5 m and 2.9e-5 rad (the open-loop push, which turns the load 0.72 rad), 2.5e-6
    // (leader-follower); each bound about 3x its measure.
    let scene = common::scene("compare_drag.ron");
    let lf = common::scene("leader_follower.ron");
    let cases = [
        ("sliding_mode", scene.clone(), 1e-6),
        ("pi", with(&scene, ControllerSpec::PI(cotransport::sim::control::PiGains { kp: 3.0, ki: 4.0 })), 1e-6),
        (
            "proportional",
            with(&scene, ControllerSpec::Proportional(cotransport::sim::control::ProportionalGains { kp: 4.0 })),
            1e-5,
        ),
        (
            "constant_push",
            with(&scene, ControllerSpec::ConstantPush(cotransport::sim::control::ConstantPushGains { force: 0.06 })),
            3e-5,
        ),
        ("leader_follower", lf, 1e-5),
    ];
    for (name, s, bound) in cases {
        let (dp, dth) = common::reference_errors(&s, 30_000);
        println!("{name}: {dp:.3e} m, {dth:.3e} rad");
        assert!(dp < 1e-3 && dth < 1e-3, "{name}: {dp} m, {dth} rad");
        assert!(dp < bound && dth < 3.0 * bound, "{name}: near what is measured: {dp} m, {dth} rad");
    }
}

#[test]
fn the_open_loop_push_turns_an_asymmetric_team() {
    // Five equal pushes along phi at the paper's irregular points: their torque about the
    // composite CG is sum (r_i - c) x f, and nothing feeds back. At the start the load turns
    // with angular acceleration tau / I_c (from the scene's mass properties), so
    // theta(t) = tau t^2 / (2 I_c) while it has hardly turned; the sliding-mode team holds
    // its orientation (max rotation 2e-4 rad, Fig. 5).
    let scene = with(
        &common::scene("paper_point_mass.ron"),
        ControllerSpec::ConstantPush(cotransport::sim::control::ConstantPushGains { force: 0.1 }),
    );
    let m = cotransport::scene::TeamMass::of(&scene);
    let phi = scene.direction_rad();
    let f = bevy::math::DVec2::from_angle(phi) * 0.1;
    let tau: f64 =
        scene.robots.iter().map(|r| (bevy::math::DVec2::new(r.grip().0, r.grip().1) - m.cg).perp_dot(f)).sum();
    let mut sim = Simulation::new(&scene);
    sim.run(500).unwrap();
    let theta = sim.load_state().theta;
    let predicted = tau * 0.25 / (2.0 * m.inertia);
    println!("theta(0.5 s) = {theta:.6e} rad, predicted {predicted:.6e}");
    // Measured 0.19 % off (the turn itself changes the arms a little: the README's figure);
    // bound 0.3 %.
    assert!((theta / predicted - 1.0).abs() < 0.003, "{theta} vs {predicted}");
    sim.run(19_500).unwrap();
    let s = sim.finish().unwrap();
    let sm = run(&common::scene("paper_point_mass.ron"), 20_000);
    println!(
        "after 20 s: open loop {} rad, drift {} m; sliding mode {} rad",
        s.max_rotation_rad, s.max_lateral_drift_m, sm.max_rotation_rad
    );
    assert!(
        s.max_rotation_rad > 0.5 && sm.max_rotation_rad < 1e-3,
        "{} vs {}",
        s.max_rotation_rad,
        sm.max_rotation_rad
    );
    // The README's 2.5 rad in 20 s and 2e-4 rad, each to half a unit of its last digit.
    assert!((s.max_rotation_rad - 2.5).abs() < 0.05 && (sm.max_rotation_rad - 2e-4).abs() < 0.5e-4, "{s} {sm}");
}

#[test]
fn a_leader_follower_team_needs_two_leaders_of_six_against_four_followers() {
    // leader_follower.ron: drag 1 N s/m, followers push 0.06 N, leaders at most 0.1 N. At
    // v_des = 0.1 the drag takes 0.1 N. Two leaders: the four followers give 0.24 N, the
    // leaders brake the rest, inside their layer: 0.24 - 2 (k1 / eps1) s1 = linear (0.1 + s1),
    // s1 = 0.14 / 61 = 2.295 mm/s: the load runs at 0.102295 m/s. One leader: the
    // five followers' 0.3 N beat its 0.1 N brake and the load runs at (0.3 - 0.1) / 1 =
    // 0.2 m/s.
    let two = common::scene("leader_follower.ron");
    let mut one = two.clone();
    one.robots[3].role = Role::Follower;
    let (s2, s1) = (run(&two, 30_000), run(&one, 30_000));
    println!("two leaders {} m/s, one leader {} m/s", s2.final_speed_along_m_s, s1.final_speed_along_m_s);
    // Measured 0.1022950 against 0.1022951 and 0.199988 (its followers' 0.3 N at 0.2 m/s are
    // not all along x yet): the README's figures, bounds 1e-7 and 2e-5 m/s.
    assert!((s2.final_speed_along_m_s - (0.1 + 0.14 / 61.0)).abs() < 1e-7, "{s2}");
    assert!((s1.final_speed_along_m_s - 0.2).abs() < 2e-5, "{s1}");
    // The leaders brake against the followers: with the followers' 0.24 N one way and the
    // leaders' 0.24 - linear v the other, internal = 2 (0.24 - v) N at the end (measured
    // 0.2754 at v = 0.1023).
    let v = s2.final_speed_along_m_s;
    assert!((s2.max_internal_force_n - 2.0 * (0.24 - v)).abs() < 1e-4, "{s2}");
    // With v_min above any speed the team reaches, the followers never push: the two leaders
    // alone hold -2 (k1 / eps1) s1 = linear (0.1 + s1), s1 = -0.1 / 61, and nobody pushes
    // against anybody.
    let mut idle = two.clone();
    if let ControllerSpec::LeaderFollower(cotransport::sim::control::LeaderFollowerSpec { v_min, .. }) =
        &mut idle.controller
    {
        *v_min = 1.0;
    }
    let s0 = run(&idle, 30_000);
    println!("followers idle: {} m/s, internal {} N", s0.final_speed_along_m_s, s0.max_internal_force_n);
    assert!((s0.final_speed_along_m_s - (0.1 - 0.1 / 61.0)).abs() < 1e-5, "{s0}");
    assert!(s0.max_internal_force_n < 1e-3, "{s0}");
    // The followers know nothing of the command: they have no receiver, so a new one never
    // reaches them.
    let mut sim = Simulation::new(&two);
    let world = sim.app.world_mut();
    let mut q = world.query::<(&Robot, Option<&cotransport::sim::control::TransportTarget>)>();
    let mut receivers: Vec<(usize, bool)> = q.iter(world).map(|(r, t)| (r.index, t.is_some())).collect();
    receivers.sort();
    assert_eq!(receivers, vec![(0, true), (1, false), (2, false), (3, true), (4, false), (5, false)]);
}

#[test]
fn conditional_integration_holds_the_integral_while_the_actuators_saturate() {
    // A command the team cannot meet: 0.5 m/s against 3 N s/m needs 1.5 N of the five robots'
    // 0.5 N, so every robot saturates for 10 s and its integral must not move. Then the command
    // drops back to 0.1 m/s: a wound-up integral (10 s of s = -0.4 m/s would be z = -4 m, 16 N
    // at ki = 4) would push the load far past it; held, the team comes back within its layer.
    let mut scene = dragged();
    scene.controller = ControllerSpec::PI(cotransport::sim::control::PiGains { kp: 3.0, ki: 4.0 });
    scene.events = vec![
        TimedEvent { at: 5.0, event: EventSpec::SetTarget { speed: 0.5, direction_deg: 30.0, robots: None } },
        TimedEvent { at: 15.0, event: EventSpec::SetTarget { speed: 0.1, direction_deg: 30.0, robots: None } },
    ];
    let scene = Scene::from_ron_str(&scene.to_ron(), "t.ron").unwrap();
    let integrals = |sim: &mut Simulation| -> Vec<[f64; 2]> {
        let world = sim.app.world_mut();
        let mut q = world.query::<(&Robot, &LawState)>();
        let mut v: Vec<(usize, [f64; 2])> = q.iter(world).map(|(r, z)| (r.index, z.0)).collect();
        v.sort_by_key(|x| x.0);
        v.into_iter().map(|x| x.1).collect()
    };
    let mut sim = Simulation::new(&scene);
    sim.run(6_000).unwrap();
    let early = integrals(&mut sim);
    sim.run(8_999).unwrap();
    let late = integrals(&mut sim);
    assert_eq!(early, late, "held for the 9 s the robots saturate");
    let mut peak: f64 = 0.0;
    let mut speeds = Vec::new();
    for _ in 0..15_000 {
        sim.run(1).unwrap();
        let v = sim.load_state().velocity.length();
        speeds.push(v);
    }
    // After the drop the load decelerates from 0.1667 m/s (0.5 N / 3 N s/m) to 0.1 m/s.
    for v in speeds.iter().skip(3_000) {
        peak = peak.max((v - 0.1).abs());
    }
    let end = speeds.last().copied().unwrap();
    println!("integrals {early:?}; speed 3 s after the drop within {peak:.3e} of v_des; at the end {end}");
    assert!((end - 0.1).abs() < 1e-5, "{end}");
    // Measured 1.7e-4 m/s from 3 s after the drop.
    assert!(peak < 3e-4, "{peak}");
}

#[test]
fn the_internal_force_is_what_the_robots_spend_against_each_other() {
    use cotransport::sim::telemetry::internal_force;
    let v = bevy::math::DVec2::new;
    // By hand: two opposite 0.1 N pushes cancel: 0.2 N internal, all of the effort.
    assert_eq!(internal_force([v(0.1, 0.0), v(-0.1, 0.0)]), (0.2, 0.2));
    // Pushing the same way wastes nothing; at right angles, 0.2 - 0.1 sqrt 2.
    assert_eq!(internal_force([v(0.0, 0.1), v(0.0, 0.1)]), (0.0, 0.2));
    let (i, e) = internal_force([v(0.1, 0.0), v(0.0, 0.1)]);
    assert!((i - (0.2 - 0.1 * 2f64.sqrt())).abs() < 1e-15 && (e - 0.2).abs() < 1e-15);
    // In a run: five open-loop pushes of 0.1 N along phi. Robot 0 sticks at 1 s (holding its
    // push along 30 deg) and at 2 s the command turns to 210 deg: the other four push
    // 0.4 N the other way, so internal = 0.5 - |0.4 - 0.1| = 0.2 N and effort 0.5 N exactly.
    let mut scene = with(
        &common::scene("paper_point_mass.ron"),
        ControllerSpec::ConstantPush(cotransport::sim::control::ConstantPushGains { force: 0.1 }),
    );
    scene.events = vec![
        TimedEvent { at: 1.0, event: EventSpec::StuckRobot { robot: 0 } },
        TimedEvent { at: 2.0, event: EventSpec::SetTarget { speed: 0.1, direction_deg: 210.0, robots: None } },
    ];
    scene.sim.duration = 3.0;
    let dir = common::temp_dir("internal");
    let mut sim = Simulation::with_output(&scene, &dir).unwrap();
    sim.run(3_000).unwrap();
    let s = sim.finish().unwrap();
    let load = std::fs::read_to_string(dir.join("load.csv")).unwrap();
    let rows: Vec<Vec<f64>> =
        load.lines().skip(1).map(|l| l.split(',').map(|c| c.parse().unwrap()).collect()).collect();
    for r in &rows {
        let (t, internal, effort) = (r[0], r[9], r[10]);
        let expected = if t < 2.0 - 1e-9 { 0.0 } else { 0.2 };
        assert!((internal - expected).abs() < 1e-9 && (effort - 0.5).abs() < 1e-9, "t = {t}: {internal} {effort}");
    }
    // Over the run: a third of the steps at 0.2 N.
    assert!((s.mean_internal_force_n - 0.2 * 1_001.0 / 3_001.0).abs() < 1e-9, "{s}");
    assert!((s.max_internal_force_n - 0.2).abs() < 1e-12 && (s.mean_effort_n - 0.5).abs() < 1e-12);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_registered_laws_systems_pass_the_librarys_decentralization_check() {
    // The check a researcher's own law is held to (`check_decentralized`), on every law the
    // registry names, each on a team it drives (the registry's list, not one kept here).
    use cotransport::sim::control::access::check_system;
    use cotransport::sim::control::registry::KEYS;
    use cotransport::sim::robot::RobotKind;
    let point = common::scene("compare_drag.ron");
    let pheeno = common::scene("paper_pheeno.ron");
    let with_roles = common::scene("intent_followers.ron");
    let pushers = common::scene("push_box.ron");
    let clock = |w: &mut World| cotransport::sim::control::access::the_clock(w).unwrap();
    // The clock (the sample period, the step) is the one input a law may share: the rule of
    // `tests/decentralization.rs` too; without it among the shared the PI law fails (below).
    for key in KEYS {
        let spec = ControllerSpec::for_key(key, &point).unwrap();
        let base = match (spec.law().kind(), spec.reads_roles()) {
            (RobotKind::DiffDrive, _) if spec.law().reads_vision() => &pushers,
            (RobotKind::DiffDrive, _) => &pheeno,
            (_, true) => &with_roles,
            _ => &point,
        };
        let spec = ControllerSpec::for_key(key, base).unwrap();
        let mut sim = Simulation::new(&with(base, spec.clone()));
        let world = sim.app.world_mut();
        let shared = clock(world);
        let systems = spec.law().systems();
        assert!(!systems.is_empty(), "{key} declares its systems");
        for (_, mut system) in systems {
            let name = system.name().to_string();
            assert_eq!(check_system(world, &mut *system, &shared), Ok(()), "{key}: {name}");
        }
    }
    // Without the clock among the shared resources the PI law is caught reading it: the check
    // can fail.
    let pi_scene = with(&point, ControllerSpec::PI(cotransport::sim::control::PiGains { kp: 3.0, ki: 4.0 }));
    let mut sim = Simulation::new(&pi_scene);
    assert!(check_decentralized(sim.app.world_mut(), cotransport::sim::control::pi::pi_control, &[]).is_err());
}

#[test]
fn a_pheeno_team_runs_the_pi_law_to_v_des() {
    // HeadingSpeedPI on the paper's Pheenos: the sliding-mode law's eps_V = v_des layer lets
    // the load run 3.4 % slow (Fig. 7); the integral on s_V removes that.
    let pheeno = common::scene("paper_pheeno.ron");
    let spec = ControllerSpec::for_key("heading_speed_pi", &pheeno).unwrap();
    let s = run(&with(&pheeno, spec), 60_000);
    let hs = run(&pheeno, 60_000);
    println!("PI {} m/s, HeadingSpeed {} m/s", s.final_speed_along_m_s, hs.final_speed_along_m_s);
    // Measured 0.10000003 m/s.
    assert!((s.final_speed_along_m_s - 0.1).abs() < 1e-5, "{s}");
    assert!(0.1 - hs.final_speed_along_m_s > 3e-3, "{hs}");
    // The README's 0.0966 m/s, to half a unit of its last digit.
    assert!((hs.final_speed_along_m_s - 0.0966).abs() < 5e-5, "{hs}");
}

#[test]
fn compare_runs_every_law_on_one_scene_and_writes_a_row_each() {
    let dir = common::temp_dir("compare");
    let (code, stdout, stderr) = common::run(&[
        "compare",
        "--scene",
        &format!("{}/scenes/compare_drag.ron", env!("CARGO_MANIFEST_DIR")),
        "--controllers",
        "sliding_mode,pi,proportional,constant_push",
        "--steps",
        "20000",
        "--out",
        dir.to_str().unwrap(),
        "--plots",
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let csv = std::fs::read_to_string(dir.join("compare.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "controller,status,runs,converged_at_s,settled_at_s,speed_error_along_m_s,speed_error_across_m_s,max_lateral_drift_m,max_rotation_rad,mean_internal_force_n,max_internal_force_n,mean_effort_n,max_grip_force_n,mean_measured_internal_force_n,goal_reached_at_s,grasps_broken,gains,recovery_0_Push_s,error"
    );
    assert_eq!(lines.len(), 5, "{csv}");
    let cell = |row: usize, col: usize| cotransport::tools::figures::split_csv_line(lines[row])[col].clone();
    assert_eq!((cell(1, 0), cell(2, 0), cell(2, 16)), ("sliding_mode".into(), "pi".into(), "kp=3, ki=4".into()));
    // Each row is its own run's summary: 5 s after the push PI's error is the smallest
    // (measured 1.6e-5 m/s, against the layer's 1.48e-3 and P's 1.31e-2).
    let err = |row: usize| cell(row, 5).parse::<f64>().unwrap().abs();
    assert!(err(2) < 5e-5 && err(1) > 1e-3 && err(3) > 1e-2, "{csv}");
    for key in ["sliding_mode", "pi", "proportional", "constant_push"] {
        let summary = std::fs::read_to_string(dir.join(key).join("summary.json")).unwrap();
        assert!(summary.contains(&format!("\"controller\": \"{key}\"")), "{key}");
    }
    assert!(dir.join("figures").join("compare.png").is_file());
    // A law the team cannot run and an unknown one: one line, exit 2, nothing run.
    let (code, _, stderr) =
        common::run(&["compare", "--controllers", "pi,heading_speed", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("HeadingSpeed drives DiffDrive robots; this team is PointMass"), "{stderr}");
    let (code, _, stderr) = common::run(&["compare", "--controllers", "pid", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(stderr.contains("unknown controller 'pid' (known: sliding_mode, pi, proportional"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sweeps_set_the_controller_by_name_and_its_gains_by_theirs() {
    let scene = dragged();
    let grid = vec![
        cotransport::run::sweep::parse_set("controller=pi,proportional").unwrap(),
        cotransport::run::sweep::parse_set("kp=2,4").unwrap(),
    ];
    let dir = common::temp_dir("sweep-controllers");
    let options = cotransport::run::sweep::SweepOptions {
        out: dir.clone(),
        steps: Some(20_000),
        threads: 2,
        resume: false,
        shard: None,
        progress: false,
        inject_panic: None,
    };
    let report = cotransport::run::sweep::run_sweep(&scene, grid, &options).unwrap();
    assert_eq!((report.points, report.failed), (4, 0));
    let csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    let mut rows: Vec<Vec<String>> = csv.lines().skip(1).map(cotransport::tools::figures::split_csv_line).collect();
    rows.sort_by_key(|r| r[0].parse::<usize>().unwrap());
    let labels: Vec<(&str, &str)> = rows.iter().map(|r| (r[1].as_str(), r[2].as_str())).collect();
    assert_eq!(labels, vec![("pi", "2"), ("pi", "4"), ("proportional", "2"), ("proportional", "4")]);
    // P's steady error is v_des linear / (N kp + linear): 0.1 * 3 / 13 and 0.1 * 3 / 23.
    let along = |r: &Vec<String>| r[7].parse::<f64>().unwrap();
    for (row, kp) in [(&rows[2], 2.0), (&rows[3], 4.0)] {
        let predicted = 0.1 - 0.3 / (5.0 * kp + 3.0);
        assert!((along(row) / predicted - 1.0).abs() < 0.01, "{row:?}");
    }
    assert!((along(&rows[0]) - 0.1).abs() < 1e-5 && (along(&rows[1]) - 0.1).abs() < 1e-5, "{rows:?}");
    // Its figures number the laws on their axis and say which is which.
    let written = cotransport::tools::figures::plot_dir(&dir, Default::default()).unwrap();
    let names: Vec<String> = written.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
    for f in ["sweep_controller.svg", "sweep_kp.svg", "sweep_heatmap.svg"] {
        assert!(names.contains(&f.to_string()), "{names:?}");
    }
    let svg = std::fs::read_to_string(dir.join("figures").join("sweep_controller.svg")).unwrap();
    assert!(svg.contains("controller (0 = pi, 1 = proportional)"), "the axis names the laws");
    // P never converges (its steady error is outside the band): 2 runs without a time, no more.
    assert!(svg.contains("(2 runs without a value") && !svg.contains("(4 runs without"), "only P's times are missing");
    // A gain of another law is an error that says whose it is.
    assert_eq!(
        cotransport::run::sweep::apply(&scene, "kp", 1.0).unwrap_err(),
        "kp: not a parameter of this scene's SlidingMode law (its parameters: k1, k2, eps1, eps2)"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn scene_syntax_and_errors_of_the_laws() {
    let base = cotransport::scene::DEFAULT_SCENE_RON;
    let sm = "controller: SlidingMode(k1: 0.4, k2: 0.4, eps1: 0.01, eps2: 0.01)";
    let parse = |controller: &str| Scene::from_ron_str(&base.replace(sm, controller), "t.ron");
    for (text, spec) in [
        (
            "controller: PI(kp: 3.0, ki: 4.0)",
            ControllerSpec::PI(cotransport::sim::control::PiGains { kp: 3.0, ki: 4.0 }),
        ),
        (
            "controller: Proportional(kp: 4.0)",
            ControllerSpec::Proportional(cotransport::sim::control::ProportionalGains { kp: 4.0 }),
        ),
        (
            "controller: ConstantPush(force: 0.1)",
            ControllerSpec::ConstantPush(cotransport::sim::control::ConstantPushGains { force: 0.1 }),
        ),
    ] {
        let scene = parse(text).unwrap();
        assert_eq!(scene.controller, spec);
        // And back: to_ron writes what parses to the same.
        assert_eq!(Scene::from_ron_str(&scene.to_ron(), "back").unwrap().controller, spec);
    }
    let lf = parse(
        "controller: LeaderFollower(leader: SlidingMode(k1: 0.3, k2: 0.3, eps1: 0.01, eps2: 0.01), force: 0.05, v_min: 0.02)",
    )
    .unwrap();
    assert!(matches!(
        lf.controller,
        ControllerSpec::LeaderFollower(cotransport::sim::control::LeaderFollowerSpec { force: 0.05, .. })
    ));
    let errors = |controller: &str| parse(controller).unwrap_err().to_string();
    assert_eq!(
        errors("controller: PI(kp: -3.0, ki: 4.0)"),
        "t.ron: invalid scene (1 error): controller.kp: must be > 0, got -3"
    );
    assert_eq!(
        errors("controller: LeaderFollower(leader: ConstantPush(force: 0.1), force: -0.05, v_min: 0.02)"),
        "t.ron: invalid scene (1 error): controller.force: must be >= 0, got -0.05"
    );
    assert_eq!(
        errors(
            "controller: LeaderFollower(leader: HeadingSpeed(k_h: 0.03, k_v: 0.09, eps_h: 0.01, eps_v: 0.1), force: 0.05, v_min: 0.02)"
        ),
        "t.ron: invalid scene (1 error): controller.leader: HeadingSpeed drives DiffDrive robots, not point masses"
    );
    assert_eq!(
        errors("controller: Custom(name: \"nobody\", params: {\"gain\": 1.0})"),
        "t.ron: invalid scene (1 error): controller.name: no controller is registered as \"nobody\" (registered: none)"
    );
    // On a differential-drive team too: an unregistered law drives no kind, so the name is the
    // one error (before: a second one, "Custom(nobody) drives PointMass robots").
    let pheeno = std::fs::read_to_string(format!("{}/scenes/paper_pheeno.ron", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let start = pheeno.find("controller: HeadingSpeed").unwrap();
    let end = start + pheeno[start..].find("),").unwrap() + 1;
    let nobody = format!("{}controller: Custom(name: \"nobody\"){}", &pheeno[..start], &pheeno[end..]);
    assert_eq!(
        Scene::from_ron_str(&nobody, "t.ron").unwrap_err().to_string(),
        "t.ron: invalid scene (1 error): controller.name: no controller is registered as \"nobody\" (registered: none)"
    );
    let followers = base
        .replace(sm, "controller: LeaderFollower(leader: PI(kp: 3.0, ki: 4.0), force: 0.05, v_min: 0.02)")
        .replace("max_force: 0.1)", "max_force: 0.1, role: Follower)");
    assert_eq!(
        Scene::from_ron_str(&followers, "t.ron").unwrap_err().to_string(),
        "t.ron: invalid scene (1 error): controller.leader: no robot has role: Leader (the team would never move)"
    );
    assert!(
        errors("controller: PI(kp: 3.0)").contains("Unexpected missing field named `ki` in `PI`"),
        "{}",
        errors("controller: PI(kp: 3.0)")
    );
    // The Sec. V analysis says which law it covers.
    let e =
        cotransport::tools::analysis::analyze(&parse("controller: PI(kp: 3.0, ki: 4.0)").unwrap(), &Default::default())
            .unwrap_err();
    assert!(e.to_string().starts_with("analyze covers the SlidingMode law of (19)-(20) only"), "{e}");
}

/// Runs `system` on the world, changes everything that is not robot `i` (the other robots'
/// sensors, targets and limits, the load's state), runs it again, and returns how many other
/// robots' commands changed; panics if robot `i`'s did.
fn perturb_all_but<M>(sim: &mut Simulation, i: usize, system: impl IntoSystem<(), (), M> + Copy) -> usize {
    use bevy::ecs::system::RunSystemOnce;
    use cotransport::sim::control::{ForceCommand, ForceLimit, TransportTarget};
    use cotransport::sim::sensors::VelocitySensor;
    let world = sim.app.world_mut();
    let commands = |world: &mut World| -> Vec<(usize, bevy::math::DVec2)> {
        let mut q = world.query::<(&Robot, &ForceCommand)>();
        let mut v: Vec<_> = q.iter(world).map(|(r, c)| (r.index, c.0)).collect();
        v.sort_by_key(|x| x.0);
        v
    };
    world.run_system_once(system).unwrap();
    let before = commands(world);
    let mut others = world.query::<(&Robot, &mut VelocitySensor, Option<&mut TransportTarget>, &mut ForceLimit)>();
    for (robot, mut v, target, mut limit) in others.iter_mut(world) {
        if robot.index != i {
            v.0 = bevy::math::DVec2::new(0.3, -0.2) * (robot.index as f64 + 1.0);
            if let Some(mut t) = target {
                t.speed = 0.5;
                t.direction += 1.0;
            }
            limit.0 *= 0.5;
        }
    }
    for mut state in world.query::<&mut cotransport::sim::physics::LoadState>().iter_mut(world) {
        state.velocity = bevy::math::DVec2::new(3.0, 3.0);
        state.omega = 10.0;
    }
    world.run_system_once(system).unwrap();
    let after = commands(world);
    assert_eq!(after[i], before[i], "robot {i}'s command depends on its own data only");
    (0..after.len()).filter(|&k| k != i && after[k].1 != before[k].1).count()
}

#[test]
fn perturbing_every_other_robot_leaves_each_laws_command_unchanged() {
    use cotransport::sim::control::{constant_push, leader_follower, pi, proportional};
    let point = dragged();
    let mut sim =
        Simulation::new(&with(&point, ControllerSpec::PI(cotransport::sim::control::PiGains { kp: 3.0, ki: 4.0 })));
    sim.run(150).unwrap();
    assert_eq!(perturb_all_but(&mut sim, 2, pi::pi_control), 4);
    let mut sim = Simulation::new(&with(
        &point,
        ControllerSpec::Proportional(cotransport::sim::control::ProportionalGains { kp: 4.0 }),
    ));
    sim.run(150).unwrap();
    assert_eq!(perturb_all_but(&mut sim, 2, proportional::proportional_control), 4);
    let mut sim = Simulation::new(&with(
        &point,
        ControllerSpec::ConstantPush(cotransport::sim::control::ConstantPushGains { force: 0.06 }),
    ));
    sim.run(150).unwrap();
    assert_eq!(perturb_all_but(&mut sim, 2, constant_push::constant_push_control), 4);
    // Robot 2 of leader_follower.ron is a follower; the other three followers' commands change.
    let mut sim = Simulation::new(&common::scene("leader_follower.ron"));
    sim.run(1_500).unwrap();
    assert_eq!(perturb_all_but(&mut sim, 2, leader_follower::follower_control), 3);
}

#[test]
fn compare_with_trials_runs_each_law_on_every_seed_and_rows_their_mean() {
    // The noisy hardware experiment: two seeds per law, each in its own directory; the row is
    // the mean of the two runs, which differ (their sensors' noise does).
    let dir = common::temp_dir("compare-trials");
    let (code, stdout, stderr) = common::run(&[
        "compare",
        "--scene",
        &format!("{}/scenes/paper_experiment.ron", env!("CARGO_MANIFEST_DIR")),
        "--controllers",
        "heading_speed,heading_speed_pi",
        "--trials",
        "2",
        "--steps",
        "5000",
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let csv = std::fs::read_to_string(dir.join("compare.csv")).unwrap();
    let rows: Vec<Vec<String>> = csv.lines().skip(1).map(cotransport::tools::figures::split_csv_line).collect();
    for (row, key) in rows.iter().zip(["heading_speed", "heading_speed_pi"]) {
        assert_eq!((row[0].as_str(), row[2].as_str()), (key, "2"));
        let along: Vec<f64> = (0..2)
            .map(|t| {
                let text =
                    std::fs::read_to_string(dir.join(key).join(format!("trial_{t:03}")).join("summary.json")).unwrap();
                let v: serde_json::Value = serde_json::from_str(&text).unwrap();
                v["final_speed_along_m_s"].as_f64().unwrap() - v["target_speed_m_s"].as_f64().unwrap()
            })
            .collect();
        assert!(along[0] != along[1], "{key}: the seeds differ");
        let mean: f64 = row[5].parse().unwrap();
        assert!((mean - (along[0] + along[1]) / 2.0).abs() < 1e-6, "{key}: {mean} vs {along:?}");
    }
    // The PI law's robots.csv carries its integrals.
    let robots = std::fs::read_to_string(dir.join("heading_speed_pi").join("trial_000").join("robots.csv")).unwrap();
    assert!(robots.lines().next().unwrap().ends_with(",est_heading,est_speed,grip_fx,grip_fy,z_h,z_v"));
    let _ = std::fs::remove_dir_all(&dir);
}
