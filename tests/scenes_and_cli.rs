//! Scene validation messages and the command line's errors, exit codes and files.

mod common;

use common::run;

use cotransport::scene::{DEFAULT_SCENE_RON, Scene, SceneError};
use std::path::{Path, PathBuf};

fn scene_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name)
}

fn write_scene(tag: &str, text: &str) -> PathBuf {
    let dir = common::temp_dir(tag);
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("scene.ron");
    std::fs::write(&p, text).unwrap();
    p
}

fn invalid(text: &str) -> Vec<String> {
    match Scene::from_ron_str(text, "t.ron") {
        Err(SceneError::Invalid { errors, .. }) => errors.iter().map(|e| e.to_string()).collect(),
        other => panic!("expected validation errors, got {other:?}"),
    }
}

#[test]
fn every_shipped_scene_is_valid_and_the_default_is_embedded() {
    for entry in std::fs::read_dir(scene_path("")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "ron") {
            Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
        }
    }
    assert_eq!(Scene::embedded_default(), common::scene("paper_point_mass.ron"));
    assert_eq!(DEFAULT_SCENE_RON, std::fs::read_to_string(scene_path("paper_point_mass.ron")).unwrap());
}

#[test]
fn validation_reports_every_error_with_its_field() {
    let text = DEFAULT_SCENE_RON
        .replace("dt: 0.001", "dt: -0.001")
        .replace("mass: 1.0,", "mass: 0.0,")
        .replace("attach: (-0.6, 0.45), mass: 0.1", "attach: (-0.6, 0.45), mass: -0.1")
        .replace("attach: (0.15, -0.5), mass: 0.1, max_force: 0.1", "attach: (3.0, 0.0), mass: 0.1, max_force: 0.0")
        .replace("k2: 0.4", "k2: -1.0");
    assert_eq!(
        invalid(&text),
        vec![
            "sim.dt: must be > 0, got -0.001",
            "load.mass: must be > 0, got 0",
            "robots[2].mass: must be > 0, got -0.1",
            "robots[4].max_force: must be > 0, got 0",
            "robots[4].attach: (3, 0) m lies outside the load's shape (by more than 0.001 m)",
            "controller.k2: must be > 0, got -1",
        ]
    );
}

#[test]
fn validation_of_shapes_and_settings() {
    let base = DEFAULT_SCENE_RON;
    let t = base.replace(
        "Polygon([(-0.9, -0.6), (1.1, -0.5), (1.0, 0.4), (0.2, 0.9), (-0.8, 0.6)])",
        "Polygon([(0.0, 0.0), (3.0, 0.0), (0.0, 1.0), (1.0, 1.0)])",
    );
    assert_eq!(invalid(&t), vec!["load.shape: polygon edges cross each other (it must be simple)"]);
    let t = base.replace(
        "Polygon([(-0.9, -0.6), (1.1, -0.5), (1.0, 0.4), (0.2, 0.9), (-0.8, 0.6)])",
        "Polygon([(0.0, 0.0), (1.0, 1.0)])",
    );
    assert_eq!(invalid(&t), vec!["load.shape: a polygon needs at least 3 vertices, got 2"]);
    let t = base.replace("Polygon([(-0.9, -0.6), (1.1, -0.5), (1.0, 0.4), (0.2, 0.9), (-0.8, 0.6)])", "Circle(-1.0)");
    assert_eq!(invalid(&t), vec!["load.shape.Circle.radius: must be > 0, got -1"]);
    let t = base.replace("Polygon([(-0.9, -0.6), (1.1, -0.5), (1.0, 0.4), (0.2, 0.9), (-0.8, 0.6)])", "Box(2.0, 0.0)");
    assert_eq!(invalid(&t), vec!["load.shape.Box.height: must be > 0, got 0"]);
    let t = base.replace("inertia: Some(0.33)", "inertia: None");
    let e = invalid(&t);
    assert_eq!(e.len(), 1);
    assert!(
        e[0].starts_with(
            "load.inertia: omitted, so it would be that of a uniform plate, but the shape's centroid is at ("
        ),
        "{e:?}"
    );
    let t = base.replace("inertia: Some(0.33)", "inertia: Some(-2.0)");
    assert_eq!(invalid(&t), vec!["load.inertia: must be > 0, got -2"]);
    let t = base.replace("record_interval: 0.01", "record_interval: 0.0001");
    assert_eq!(invalid(&t), vec!["sim.record_interval: must be >= sim.dt (0.001), got 0.0001"]);
    let t = base.replace("speed: 0.1", "speed: -0.1");
    assert_eq!(invalid(&t), vec!["target.speed: must be >= 0, got -0.1"]);
    let t = base.replace("duration: 120.0", "duration: 0.0").replace("dt: 0.001", "dt: 0.5");
    assert_eq!(
        invalid(&t),
        vec![
            "sim.dt: must be <= 0.1 s, got 0.5",
            "sim.duration: must be > 0, got 0",
            "sim.record_interval: must be >= sim.dt (0.5), got 0.01",
        ]
    );
    let t =
        base.replace("direction_deg: 30.0", "direction_deg: inf").replace("attach: (0.9, -0.3)", "attach: (NaN, -0.3)");
    assert_eq!(
        invalid(&t),
        vec![
            "target.direction_deg: must be a finite number, got inf",
            "robots[0].attach: must be finite, got (NaN, -0.3)"
        ]
    );
    let t = base.replace("(0.2, 0.9)", "(0.2, inf)");
    assert_eq!(invalid(&t), vec!["load.shape[3]: must be finite, got (0.2, inf)"]);
    let t = base.replace("(0.2, 0.9), (-0.8, 0.6)", "(2.1, -0.3)").replace("(1.1, -0.5), (1.0, 0.4)", "(0.6, -0.45)");
    assert_eq!(invalid(&t)[0], "load.shape: polygon has no area: 1.1e-16 m² (at least 1e-9 m² needed)");
    let t = base.replace("theta_deg: 0.0", "theta_deg: NaN");
    assert_eq!(invalid(&t), vec!["load.pose.theta_deg: must be a finite number, got NaN"]);
    let robots_start = base.find("robots: [").unwrap();
    let robots_end = base[robots_start..].find("],").unwrap() + robots_start + 2;
    let t = format!("{}robots: [],{}", &base[..robots_start], &base[robots_end..]);
    assert_eq!(invalid(&t), vec!["robots: must list at least one robot, got none"]);
}

#[test]
fn validation_of_robot_kinds_and_their_controllers() {
    let base = DEFAULT_SCENE_RON;
    let t = base.replace("attach: (0.9, -0.3), mass: 0.1, max_force: 0.1", "attach: (0.9, -0.3), mass: 0.1");
    assert_eq!(invalid(&t), vec!["robots[0].max_force: required for a PointMass robot"]);
    let t = base.replace(
        "(kind: PointMass, attach: (0.45, 0.6), mass: 0.1, max_force: 0.1)",
        "(kind: DiffDrive, attach: (0.45, 0.6), mass: 0.1)",
    );
    assert_eq!(
        invalid(&t),
        vec!["robots[1].kind: every robot of a team is of one kind (robots[0] is PointMass), got DiffDrive"]
    );
    let t = base.replace("max_force: 0.1)", "max_force: 0.1, heading_deg: 10.0)");
    assert_eq!(invalid(&t).len(), 5);
    assert_eq!(invalid(&t)[0], "robots[0].heading_deg: only a DiffDrive robot has a heading of its own");
    let pheeno = std::fs::read_to_string(scene_path("paper_pheeno.ron")).unwrap();
    let t = pheeno.replace(
        "HeadingSpeed(k_h: 0.03, k_v: 0.09, eps_h: 0.01, eps_v: 0.1)",
        "SlidingMode(k1: 0.4, k2: 0.4, eps1: 0.01, eps2: 0.01)",
    );
    assert_eq!(invalid(&t), vec!["controller: SlidingMode drives PointMass robots; this team is DiffDrive"]);
    let t = pheeno.replacen(
        "mass: 0.1, heading_deg: 0.0)",
        "mass: 0.1, heading_deg: 0.0, max_force: 1.0, drive: (wheel_radius: -0.01, arm_length: -1.0))",
        1,
    );
    assert_eq!(
        invalid(&t),
        vec![
            "robots[0].max_force: not used by a DiffDrive robot (its limit is drive.max_torque)",
            "robots[0].drive.wheel_radius: must be > 0, got -0.01",
            "robots[0].drive.arm_length: must be >= 0, got -1",
        ]
    );
    let t = pheeno.replace("k_v: 0.09", "k_v: 0.0");
    assert_eq!(invalid(&t), vec!["controller.k_v: must be > 0, got 0"]);
    let t = pheeno.replacen("heading_deg: 0.0)", "heading_deg: 0.0, drive: (wheels: 3))", 1);
    let e = Scene::from_ron_str(&t, "p.ron").unwrap_err().to_string();
    assert!(e.contains("Unexpected field named `wheels` in `DiffDriveSpec`"), "{e}");
}

#[test]
fn parse_errors_name_line_column_and_cause() {
    let line_of = |text: &str, needle: &str| text.lines().position(|l| l.contains(needle)).unwrap() + 1;
    let t = DEFAULT_SCENE_RON.replace("mass: 1.0,", "mass: 1.0, colour: 3,");
    let e = Scene::from_ron_str(&t, "s.ron").unwrap_err().to_string();
    assert!(e.starts_with(&format!("s.ron:{}:", line_of(&t, "colour"))), "{e}");
    assert!(
        e.contains(
            "Unexpected field named `colour` in `LoadSpec`, expected one of `shape`, `mass`, `inertia`, `pose`, `drag`, or `ground_friction`"
        ),
        "{e}"
    );
    let e = Scene::from_ron_str("(name: \"x\",", "s.ron").unwrap_err().to_string();
    assert!(e.starts_with("s.ron:1:"), "{e}");
    let t = DEFAULT_SCENE_RON.replace("kind: PointMass, attach: (0.9, -0.3)", "kind: Hovercraft, attach: (0.9, -0.3)");
    let e = Scene::from_ron_str(&t, "s.ron").unwrap_err().to_string();
    assert!(e.starts_with(&format!("s.ron:{}:", line_of(&t, "Hovercraft"))), "{e}");
    assert!(e.contains("Hovercraft"), "{e}");
}

#[test]
fn cli_runs_and_writes_the_files() {
    let dir = common::temp_dir("cli-ok");
    let (code, stdout, stderr) = run(&[
        "--scene",
        scene_path("square_4.ron").to_str().unwrap(),
        "--steps",
        "100",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("square_4") && stdout.contains("100 x 0.001 s"), "{stdout}");
    let load = std::fs::read_to_string(dir.join("load.csv")).unwrap();
    let lines: Vec<&str> = load.lines().collect();
    assert_eq!(
        lines[0],
        "t,x,y,theta,vx,vy,omega,v_des,phi,internal_force,effort,disagreement_deg,heading_error_deg,measured_internal_force"
    );
    assert_eq!(lines.len(), 1 + 11, "rows at t = 0, 0.01, ..., 0.1");
    assert!(lines[1].starts_with("0.000,"), "{}", lines[1]);
    assert!(lines[11].starts_with("0.100,"), "{}", lines[11]);
    let robots = std::fs::read_to_string(dir.join("robots.csv")).unwrap();
    assert_eq!(robots.lines().next().unwrap(), "t,robot,x,y,vx,vy,heading,s1,s2,ux,uy,grip_fx,grip_fy");
    assert_eq!(robots.lines().count(), 1 + 11 * 4);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["steps"], 100);
    assert_eq!(summary["robots"], 4);
    for key in [
        "converged_at_s",
        "max_lateral_drift_m",
        "max_rotation_rad",
        "final_speed_along_m_s",
        "final_speed_across_m_s",
        "wall_s",
        "steps_per_s",
        "real_time_factor",
        "scene",
        "dt",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    assert!(summary["converged_at_s"].is_null(), "not yet converged after 0.1 s");
    let leftovers: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(leftovers.len(), 5, "only the five result files: {leftovers:?}");
    assert_eq!(std::fs::read_to_string(dir.join("events.csv")).unwrap(), "t,event,robot,details\n", "no events");
    assert_eq!(std::fs::read_to_string(dir.join("contacts.csv")).unwrap(), "t,a,b,impulse_n_s,x,y\n", "no contacts");
    let _ = std::fs::remove_dir_all(&dir);
}

fn assert_one_line_error(args: &[&str], code: i32, expected: &str) {
    let (got, stdout, stderr) = run(args);
    assert_eq!(got, code, "exit code for {args:?}; stderr: {stderr}");
    assert_eq!(stderr.lines().count(), 1, "one line: {stderr:?}");
    assert!(stderr.contains(expected), "{stderr:?} should contain {expected:?}");
    assert!(stdout.is_empty(), "{stdout}");
    assert!(!stderr.contains("panicked"));
}

#[test]
fn cli_bad_input_exits_2_with_one_line() {
    assert_one_line_error(&["--steps", "abc"], 2, "invalid value 'abc' for '--steps <N>'");
    assert_one_line_error(&["--steps=-5"], 2, "invalid value '-5' for '--steps <N>'");
    assert_one_line_error(&["--frobnicate"], 2, "unexpected argument '--frobnicate'");
    assert_one_line_error(
        &["--scene", "/nonexistent/x.ron"],
        2,
        "error: /nonexistent/x.ron: cannot read scene: No such file or directory",
    );
    let bad = write_scene("cli-syntax", "(name: \"x\", sim: (dt: 0.001,");
    assert_one_line_error(&["--scene", bad.to_str().unwrap()], 2, &format!("error: {}:1:", bad.display()));
    let neg = write_scene(
        "cli-neg",
        &DEFAULT_SCENE_RON.replace("attach: (-0.6, 0.45), mass: 0.1", "attach: (-0.6, 0.45), mass: -0.1"),
    );
    assert_one_line_error(&["--scene", neg.to_str().unwrap()], 2, "robots[2].mass: must be > 0, got -0.1");
    let outside = write_scene("cli-out", &DEFAULT_SCENE_RON.replace("attach: (0.9, -0.3)", "attach: (5.0, -0.3)"));
    assert_one_line_error(
        &["--scene", outside.to_str().unwrap()],
        2,
        "robots[0].attach: (5, -0.3) m lies outside the load's shape",
    );
    // An output folder that cannot be created: below a regular file (works as root too).
    let file = write_scene("cli-unwritable", "not a directory");
    let under = file.join("out");
    assert_one_line_error(&["--steps", "10", "--out", under.to_str().unwrap()], 2, "cannot create directory");
}

#[test]
fn cli_runs_trials_and_writes_their_files() {
    let dir = common::temp_dir("cli-trials");
    let scene = scene_path("paper_experiment.ron");
    let args = [
        "--scene",
        scene.to_str().unwrap(),
        "--trials",
        "2",
        "--steps",
        "200",
        "--threads",
        "2",
        "--out",
        dir.to_str().unwrap(),
    ];
    let (code, stdout, stderr) = run(&args);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("final (mean ± std over 2)"), "{stdout}");
    for f in ["trials.csv", "summary.json", "trial_000/load.csv", "trial_001/robots.csv"] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    assert_one_line_error(&["--trials", "0"], 2, "invalid value '0' for '--trials <K>'");
    assert_one_line_error(&["--trials", "2", "--threads", "0"], 2, "invalid value '0' for '--threads <N>'");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cli_simulation_failure_exits_1_and_writes_nothing() {
    // A world smaller than the distance the load travels: it "leaves the world".
    let scene = write_scene("cli-fail", &DEFAULT_SCENE_RON.replace("seed: 1,", "seed: 1, world_radius: 0.001,"));
    let dir = common::temp_dir("cli-fail-out");
    let (code, _, stderr) =
        run(&["--scene", scene.to_str().unwrap(), "--steps", "2000", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 1, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.starts_with("error: simulation failed at step "), "{stderr}");
    assert!(stderr.contains(": load: left the world: "), "{stderr}");
    // No partial result, and not the folder the run made for it (before: an empty folder).
    assert!(!dir.exists(), "the failed run removed the folder it created");
    assert!(!Path::new(&dir.join("load.csv")).exists());
    // A folder that was there before stays, empty, and so do its parents.
    std::fs::create_dir_all(&dir).unwrap();
    let (code, _, _) = run(&["--scene", scene.to_str().unwrap(), "--steps", "2000", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn events_are_checked_against_the_steps_the_run_takes() {
    // gust.ron (20 s) pushes at 8 s and 14 s. Before: --steps 10000 dropped the 14 s push in
    // silence (the summary said "events 1"); a push at 25 s was refused even with --steps 30000.
    let gust = scene_path("gust.ron");
    let dir = common::temp_dir("short-gust");
    let (code, stdout, stderr) =
        run(&["--scene", gust.to_str().unwrap(), "--steps", "10000", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(
        stderr,
        "warning: events[1] (at 14 s) falls after the run's end (10000 steps = 10 s): it will not happen (the summary lists it under events_not_reached)\n"
    );
    assert!(stdout.contains("events not reached  events[1] (the run ended before they took effect)"), "{stdout}");
    let summary = |dir: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
    };
    assert_eq!(summary(&dir)["events_not_reached"], serde_json::json!([1]));
    let (_, _, stderr) = run(&["--scene", gust.to_str().unwrap(), "--steps", "10000", "--quiet"]);
    assert!(stderr.is_empty(), "--quiet: {stderr}");
    // Past the scene's own duration: an error without --steps, a run with enough of them.
    let late = write_scene(
        "late-push",
        &std::fs::read_to_string(&gust).unwrap().replace("(at: 14.0, event: Push", "(at: 25.0, event: Push"),
    );
    assert_one_line_error(
        &["--scene", late.to_str().unwrap()],
        2,
        "events[1].at: 25 s falls at or after the run's end (20000 steps of 0.001 s = sim.duration 20 s; it would take effect at step 25000, the first with k dt >= at - dt/2): give a time before 19.9995 s, or a longer duration",
    );
    let (code, stdout, stderr) =
        run(&["--scene", late.to_str().unwrap(), "--steps", "30000", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.is_empty(), "{stderr}");
    assert!(stdout.contains("events  2 (the team recovered after"), "{stdout}");
    let events = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    assert!(events.lines().nth(2).is_some_and(|l| l.starts_with("25.000,Push")), "{events}");
    assert_eq!(summary(&dir)["events_not_reached"], serde_json::json!([]));
    // Sweeps and compare take the events against their --steps alike.
    for sub in [vec!["sweep", "--set", "k=0.3", "--out"], vec!["compare", "--controllers", "sliding_mode", "--out"]] {
        let out = common::temp_dir("late-sub");
        let mut args = sub.clone();
        args.push(out.to_str().unwrap());
        args.extend(["--scene", late.to_str().unwrap(), "--steps", "30000"]);
        let (code, _, stderr) = run(&args);
        assert_eq!(code, 0, "{args:?}: {stderr}");
        let _ = std::fs::remove_dir_all(&out);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_that_ends_before_an_event_lists_it_in_the_summary() {
    // A run stepped fewer steps than its scene's events need (from Python, or cut by a
    // signal) says which did not happen.
    let mut sim = cotransport::run::app::Simulation::new(&common::scene("gust.ron"));
    sim.run(10_000).unwrap();
    let s = sim.finish().unwrap();
    assert_eq!(s.events.len(), 1);
    assert_eq!(s.events_not_reached, vec![1]);
    assert!(s.to_string().contains("events not reached  events[1] (the run ended before they took effect)"), "{s}");
    let mut sim = cotransport::run::app::Simulation::new(&common::scene("gust.ron"));
    sim.run(20_000).unwrap();
    assert!(sim.finish().unwrap().events_not_reached.is_empty());
}

#[test]
fn a_set_target_must_reach_a_robot_and_roles_need_a_law_that_reads_them() {
    let lf = std::fs::read_to_string(scene_path("leader_follower.ron")).unwrap();
    let with_event =
        |event: &str| lf.replace("    robots: [", &format!("    events: [(at: 5.0, event: {event})],\n    robots: ["));
    // Before: accepted, and the run was scored against a command no robot received.
    assert_eq!(
        invalid(&with_event("SetTarget(speed: 0.05, direction_deg: 90.0, robots: [])")),
        vec![
            "events[0].event.robots: names no robot: the command would reach none, yet the run would be measured against it"
        ]
    );
    assert_eq!(
        invalid(&with_event("SetTarget(speed: 0.05, direction_deg: 90.0, robots: [0, 2, 4])")),
        vec![
            "events[0].event.robots[1]: robot 2 is a Follower: under LeaderFollower it has no receiver, the command cannot reach it",
            "events[0].event.robots[2]: robot 4 is a Follower: under LeaderFollower it has no receiver, the command cannot reach it"
        ]
    );
    assert!(
        Scene::from_ron_str(&with_event("SetTarget(speed: 0.05, direction_deg: 90.0, robots: [0, 3])"), "t").is_ok()
    );
    // A role under a law that reads none. Before: ignored, the same load.csv.
    let paper = DEFAULT_SCENE_RON.replace(
        "attach: (0.45, 0.6), mass: 0.1, max_force: 0.1",
        "attach: (0.45, 0.6), mass: 0.1, max_force: 0.1, role: Follower",
    );
    assert_eq!(
        invalid(&paper),
        vec![
            "robots[1].role: Follower is read only by the LeaderFollower and IntentFollower laws (and custom laws that say they read roles); under SlidingMode every robot runs the law (remove the role, or run a leader-follower law)"
        ]
    );
    // compare and sweeps that give a leader-follower scene another law make every robot run it.
    let s = cotransport::scene::Scene::from_ron_str(&lf, "lf").unwrap();
    let runs = cotransport::run::compare::scenes(&s, &["sliding_mode".into(), "leader_follower".into()], None).unwrap();
    assert!(runs[0].1.robots.iter().all(|r| r.role == cotransport::scene::Role::Leader));
    assert_eq!(runs[1].1.robots, s.robots);
}

#[test]
fn a_run_owns_its_output_folder() {
    let gust = scene_path("gust.ron");
    let dir = common::temp_dir("owned");
    let d = dir.to_str().unwrap();
    let (code, _, stderr) =
        run(&["--scene", gust.to_str().unwrap(), "--steps", "15000", "--out", d, "--plots", "--quiet"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(dir.join("figures/trajectories.png").is_file());
    // Before: paper_pheeno's run kept gust's figures beside its own files.
    let (code, _, stderr) =
        run(&["--scene", scene_path("paper_pheeno.ron").to_str().unwrap(), "--steps", "100", "--out", d, "--quiet"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(!dir.join("figures").exists(), "the earlier run's figures went with its files");
    // A folder of another kind of result is refused, naming what it holds.
    let trials = common::temp_dir("owned-trials");
    let t = trials.to_str().unwrap();
    let (code, _, stderr) = run(&["--trials", "2", "--steps", "50", "--out", t, "--quiet"]);
    assert_eq!(code, 0, "{stderr}");
    assert_one_line_error(
        &["--steps", "10", "--out", t],
        2,
        &format!(
            "error: {t}: cannot write into it: it holds the files of trials (trials.csv); a single run writes into a new folder, one without another result, or one of a single run"
        ),
    );
    assert_one_line_error(
        &["--trials", "2", "--steps", "10", "--out", d, "--quiet"],
        2,
        "it holds the files of a single run (load.csv)",
    );
    assert_one_line_error(
        &["sweep", "--set", "k=0.3", "--steps", "10", "--out", t],
        2,
        "it holds the files of trials (trials.csv)",
    );
    // Trials replace an earlier set's extra trials.
    let (code, _, stderr) = run(&["--trials", "1", "--steps", "50", "--out", t, "--quiet"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(trials.join("trial_000").is_dir() && !trials.join("trial_001").exists());
    // A folder of the user's own (no result in it) keeps what is there, figures/ included.
    let own = common::temp_dir("owned-user");
    std::fs::create_dir_all(own.join("figures")).unwrap();
    std::fs::write(own.join("figures/sketch.png"), b"mine").unwrap();
    std::fs::write(own.join("notes.txt"), b"mine").unwrap();
    let (code, _, stderr) = run(&["--steps", "10", "--out", own.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        own.join("figures/sketch.png").is_file() && own.join("notes.txt").is_file() && own.join("load.csv").is_file()
    );
    // An earlier run's figures go, a file of the user's among them stays.
    std::fs::write(own.join("figures/trajectories.png"), b"old").unwrap();
    std::fs::write(own.join("figures/keep.txt"), b"mine").unwrap();
    let (code, _, stderr) = run(&["--steps", "10", "--out", own.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(!own.join("figures/trajectories.png").exists() && own.join("figures/keep.txt").is_file());
    let _ = std::fs::remove_dir_all(&own);
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&trials);
}

#[test]
fn identical_trials_print_a_spread_of_zero_and_arena_runs_print_their_contacts() {
    // The paper's point-mass team has no random element: its trials are identical. Before:
    // `heading 30.00 ± -0.00`, and trials.csv had -0.000000000 and 8.5e-7 deg of spread.
    let dir = common::temp_dir("same-trials");
    let (code, stdout, stderr) = run(&["--trials", "3", "--steps", "500", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("heading 30.00 ± 0.00 deg") && !stdout.contains("-0.00"), "{stdout}");
    let csv = std::fs::read_to_string(dir.join("trials.csv")).unwrap();
    for line in csv.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        for k in [2, 4, 6, 8] {
            assert_eq!(c[k], "0.000000000", "a spread of identical trials: {line}");
        }
        assert!(!line.contains("-0.000000000"), "{line}");
    }
    let (code, stdout, stderr) = run(&["--scene", scene_path("post_hit.ron").to_str().unwrap(), "--steps", "30000"]);
    assert_eq!(code, 0, "{stderr}");
    let row = stdout.lines().find(|l| l.trim_start().starts_with("contacts")).unwrap_or_else(|| panic!("{stdout}"));
    assert!(row.contains("1 begun; largest impulse ") && row.contains("deepest penetration "), "{row}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cli_without_arguments_runs_the_default_scene() {
    let (code, stdout, stderr) = run(&["--quiet"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.is_empty());
    let (code, stdout, stderr) = run(&[]);
    assert_eq!(code, 0);
    assert!(stdout.contains("paper_point_mass") && stdout.contains("120000 x 0.001 s"), "{stdout}");
    if cfg!(feature = "window") {
        assert_eq!(stderr, "no display (DISPLAY and WAYLAND_DISPLAY are unset): running the scene headless\n");
    }
    let (code, stdout, _) = run(&["--steps", "1000"]);
    assert_eq!(code, 0);
    assert!(stdout.contains("paper_point_mass") && stdout.contains("1000 x 0.001 s"), "{stdout}");
    let (code, _, stderr) = run(&["--window-smoke", "/tmp/x"]);
    assert_eq!((code, stderr.trim()), (2, "error: --window-smoke needs a display (DISPLAY or WAYLAND_DISPLAY)"));
}

#[test]
fn cli_analyze_reports_text_and_json_and_rejects_other_teams() {
    let (code, stdout, stderr) = run(&["analyze"]);
    assert_eq!(code, 0, "{stderr}");
    for expected in ["eig P1 (23)", "g0 = 0.90909 1/kg", "I - E is a nonsingular M-matrix: yes", "minimal gains (51)"] {
        assert!(stdout.contains(expected), "report lacks {expected:?}:\n{stdout}");
    }
    assert!(stdout.contains("they do NOT meet the bounds"), "{stdout}");
    let (code, stdout, _) = run(&["analyze", "--json", "--margin", "0.01,0.02"]);
    assert_eq!(code, 0);
    let json: serde_json::Value = serde_json::from_str(&stdout).expect("one JSON object");
    for key in ["per_robot", "g0_per_kg", "omega_bound", "h_bounds", "e", "i_minus_e_is_m_matrix", "minimal_gains_n"] {
        assert!(json.get(key).is_some(), "JSON lacks {key}");
    }
    assert_eq!(json["margin_n"], serde_json::json!([0.01, 0.02]));
    assert_eq!(json["per_robot"].as_array().unwrap().len(), 5);
    assert_eq!(json["verdict"]["gains_meet_bounds"], serde_json::json!(false));
    let pheeno = scene_path("paper_pheeno.ron");
    assert_one_line_error(
        &["analyze", "--scene", pheeno.to_str().unwrap()],
        2,
        "error: analyze covers point-mass teams (Sec. V); scene 'paper_pheeno' is a DiffDrive team, whose wheel dynamics (54) the analysis does not model yet",
    );
    assert_one_line_error(&["analyze", "--margin", "0"], 2, "invalid value '0' for '--margin <B>'");
    assert_one_line_error(&["analyze", "--steps", "5"], 2, "unexpected argument '--steps'");
}

#[test]
fn cli_seed_sets_a_single_runs_seed_threads_need_trials_and_identical_trials_are_announced() {
    let experiment = scene_path("paper_experiment.ron");
    let scene = experiment.to_str().unwrap();
    let files = |seed: Option<&str>| {
        let dir = common::temp_dir("seed");
        let mut args = vec!["--scene", scene, "--steps", "2000", "--quiet", "--out", dir.to_str().unwrap()];
        if let Some(s) = seed {
            args.extend(["--seed", s]);
        }
        let (code, _, stderr) = run(&args);
        assert_eq!(code, 0, "{stderr}");
        let text = std::fs::read_to_string(dir.join("load.csv")).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        text
    };
    // The scene's own seed is 1: --seed 1 is the same run, --seed 99 another.
    let (own, one, other) = (files(None), files(Some("1")), files(Some("99")));
    assert_eq!(own, one);
    assert_ne!(one, other, "--seed 99 gives another noisy run");
    assert_one_line_error(&["--threads", "2", "--steps", "10"], 2, "--threads needs --trials K");
    let (code, stdout, stderr) = run(&["--trials", "2", "--steps", "100"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("final (mean ± std over 2)"), "{stdout}");
    assert_eq!(
        stderr.trim(),
        "warning: scene 'paper_point_mass' has no random element (no sensor noise): its 2 trials will be identical"
    );
    let (_, _, stderr) = run(&["--scene", scene, "--trials", "2", "--steps", "100"]);
    assert!(stderr.is_empty(), "a noisy scene's trials differ: no warning ({stderr})");
}

#[test]
fn an_encoder_rate_between_whole_steps_is_an_error() {
    let experiment = std::fs::read_to_string(scene_path("paper_experiment.ron")).unwrap();
    let t = experiment.replace("sensors: (noise: true)", "sensors: (noise: true, encoder_hz: 30.0)");
    assert_eq!(
        invalid(&t),
        vec![
            "sensors.encoder_hz: must make its period a whole number of sim.dt = 0.001 s steps, got 30 Hz (33.333 steps; 29.4118 Hz or 30.303 Hz would do)"
        ]
    );
    let t = experiment.replace("sensors: (noise: true)", "sensors: (noise: true, encoder_hz: 2000.0)");
    assert_eq!(
        invalid(&t),
        vec!["sensors.encoder_hz: must be at most 1 / sim.dt = 1000 Hz (one sample a step), got 2000"]
    );
    let t = experiment.replace("sensors: (noise: true)", "sensors: (noise: true, encoder_hz: 40.0)");
    Scene::from_ron_str(&t, "t.ron").expect("25 steps of 1 ms: a whole number");
}

#[test]
fn the_readme_documents_the_files_as_they_are_written() {
    // docs/output-files.md has the run's files, docs/figures-and-sweeps.md the sweep's.
    let docs = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("docs");
    let files = std::fs::read_to_string(docs.join("output-files.md")).unwrap();
    let readme = files.clone() + &std::fs::read_to_string(docs.join("figures-and-sweeps.md")).unwrap();
    use cotransport::sim::telemetry::{DIFF_DRIVE_ROBOTS_HEADER, LOAD_HEADER, ROBOTS_HEADER};
    for header in [LOAD_HEADER, ROBOTS_HEADER, DIFF_DRIVE_ROBOTS_HEADER] {
        assert!(files.contains(&format!("`{header}`")), "docs/output-files.md lacks the header `{header}`");
    }
    let sweep = format!("`point,<param>...,{}`", cotransport::run::sweep::METRIC_COLUMNS.join(","));
    assert!(readme.contains(&sweep), "README lacks the sweep.csv header {sweep}");
}

#[test]
fn values_beyond_what_rapier_or_a_law_can_take_are_one_line_errors() {
    // The three causes a fuzzer found panicking in rapier, parry or a law: each is now a scene
    // error naming its fields, and the binary exits 2 with one line.
    let base = DEFAULT_SCENE_RON;
    let pentagon = "Polygon([(-0.9, -0.6), (1.1, -0.5), (1.0, 0.4), (0.2, 0.9), (-0.8, 0.6)])";
    // 1. Beyond the f32 range (finite in f64, infinite in rapier).
    let t = base.replace("(1.1, -0.5)", "(3.4e39, -0.5)");
    assert_eq!(
        invalid(&t),
        vec!["load.shape[1]: must lie within 1000 m of the origin on each axis, got (3.4e39, -0.5)"]
    );
    // 2. Degenerate outlines: a repeated vertex, a vertex on its neighbours' line, subnormal
    //    coordinates, a sliver.
    let t = base.replace(pentagon, "Polygon([(-0.9, -0.6), (1.1, -0.5), (1.1, -0.5), (1.0, 0.4), (-0.8, 0.6)])");
    assert_eq!(invalid(&t)[0], "load.shape[2]: (1.1, -0.5) repeats the vertex before it (0.0e0 m apart)");
    let t = base.replace(pentagon, "Polygon([(-1.0, -0.6), (0.0, -0.6), (1.0, -0.6), (1.0, 0.6), (-1.0, 0.6)])");
    assert_eq!(invalid(&t)[0], "load.shape[1]: (0.0, -0.6) lies on the line through its neighbours: drop it");
    let t = base.replace(pentagon, "Polygon([(0.0, 0.0), (1e-320, 0.0), (0.0, 1e-320)])");
    assert_eq!(invalid(&t)[0], "load.shape: polygon has no area: 0.0e0 m² (at least 1e-9 m² needed)");
    let t = base.replace(pentagon, "Polygon([(-1.0, -1.0), (1.0, 1.0), (-1.0, -0.999)])");
    assert!(
        invalid(&t)[0].starts_with("load.shape: polygon's area 1.000e-3 m² is negligible against its"),
        "{:?}",
        invalid(&t)
    );
    // 3. Extreme but finite values in a differential-drive scene.
    let pheeno = std::fs::read_to_string(scene_path("paper_pheeno.ron")).unwrap();
    let t = pheeno
        .replace("mass: 1.0,", "mass: 1e308,")
        .replacen("mass: 0.1, heading_deg: 0.0", "mass: 1e-9, heading_deg: -1e308", 1)
        .replace("eps_h: 0.01", "eps_h: 18446744073709551616");
    assert_eq!(
        invalid(&t),
        vec![
            "load.mass: must be between 1e-6 and 1e6 kg, got 1e308",
            "robots[0].mass: must be between 1e-6 and 1e6 kg, got 1e-9",
            "robots[0].heading_deg: must be between -3600 and 3600 deg, got -1e308",
            "controller.eps_h: must be between 1e-9 and 10 rad, got 1.8446744073709552e19",
        ]
    );
    // The binary: one line, exit 2, for each cause.
    for (tag, text) in [
        ("f32", base.replace("(1.1, -0.5)", "(3.4e39, -0.5)")),
        ("degenerate", base.replace(pentagon, "Polygon([(0.0, 0.0), (1e-320, 0.0), (0.0, 1e-320)])")),
        ("extreme", t),
    ] {
        let path = write_scene(tag, &text);
        let dir = common::temp_dir(tag);
        let args = ["--scene", path.to_str().unwrap(), "--steps", "300", "--out", dir.to_str().unwrap()];
        let (code, stdout, stderr) = run(&args);
        assert_eq!((code, stderr.lines().count()), (2, 1), "{tag}: {stderr}");
        assert!(stderr.starts_with(&format!("error: {}: invalid scene", path.display())), "{stderr}");
        assert!(stdout.is_empty() && !dir.exists(), "{tag}: no result");
        let (code, _, stderr) = run(&["analyze", "--scene", path.to_str().unwrap()]);
        assert_eq!((code, stderr.lines().count()), (2, 1), "{tag}: {stderr}");
    }
    // Other ranges, one each.
    let t = base.replace("dt: 0.001", "dt: 1e-9").replace("direction_deg: 30.0", "direction_deg: 1e5");
    assert_eq!(
        invalid(&t),
        vec![
            "sim.dt: must be between 1e-6 and 0.1 s, got 1e-9",
            "sim.duration: is 1.200e11 steps of sim.dt; at most 1e11 are run",
            "target.direction_deg: must be between -3600 and 3600 deg, got 100000",
        ]
    );
}
