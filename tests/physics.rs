//! Physical claims: the paper's Sec. VI-A results, the match with the exact rigid-body
//! reference, convergence of random teams, determinism.

mod common;

use cotransport::oracle::reference::Reference;
use cotransport::run::app::Simulation;
use cotransport::scene::Scene;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn paper_point_mass_claims() {
    // The paper (Sec. VI-A): every s1, s2 inside the 0.01 m/s layer within 1 s; straight
    // parallel paths; negligible rotation and a lateral drift of about 0.03 mm (its geometry is
    // not published; ours is an asymmetric pentagon). Measured here: converged at 0.272 s,
    // settled at 0.295 s, drift 2.28e-6 m, rotation 2.08e-4 rad, final speed 0.1 to 3e-8.
    // Bounds near those values (margins stated), so that another team or law fails.
    let scene = common::scene("paper_point_mass.ron");
    let mut sim = Simulation::new(&scene);
    sim.run(scene.duration_steps()).unwrap();
    let s = sim.finish().unwrap();
    println!("paper scene: {s:?}");
    assert_eq!(s.steps, 120_000);
    let converged = s.converged_at_s.expect("the team converges");
    assert!((converged - 0.272).abs() <= 0.01, "converged at {converged} s (measured 0.272 s; the paper: within 1 s)");
    let settled = s.settled_at_s.expect("the load settles");
    assert!((settled - 0.295).abs() <= 0.01, "settled at {settled} s (measured 0.295 s)");
    // Measured: 2.6e-8 and 2.9e-9 m/s off (f32 velocities); bounds with a 50 % margin.
    assert!((s.final_speed_along_m_s - 0.1).abs() < 4e-8, "{s:?}");
    assert!(s.final_speed_across_m_s.abs() < 4.5e-9, "{s:?}");
    // 10 % margins on the measured drift and rotation.
    assert!((s.max_lateral_drift_m - 2.28e-6).abs() < 2.3e-7, "drift {} m (measured 2.28e-6)", s.max_lateral_drift_m);
    assert!((s.max_rotation_rad - 2.08e-4).abs() < 2.1e-5, "rotation {} rad (measured 2.08e-4)", s.max_rotation_rad);
}

#[test]
fn symmetric_square_translates_without_turning() {
    let scene = common::scene("square_4.ron");
    let mut sim = Simulation::new(&scene);
    sim.run(scene.duration_steps()).unwrap();
    let s = sim.finish().unwrap();
    assert!(s.converged_at_s.unwrap() < 1.0, "{s:?}");
    assert!(s.max_rotation_rad < 1e-9, "{s:?}");
    assert!(s.max_lateral_drift_m < 1e-9, "{s:?}");
}

/// How far the simulation's load is from the exact reference's.
#[derive(Debug)]
struct Errors {
    /// Largest position difference, m.
    position: f64,
    /// Largest orientation difference, rad.
    orientation: f64,
    /// The same with the reference moved half a step ahead (`+ v dt / 2`, `+ w dt / 2`): what
    /// is left once rapier's first-order offset is taken out, m and rad.
    position_corrected: f64,
    orientation_corrected: f64,
    /// Largest rotation of the reference from its start, rad.
    turned: f64,
}

/// Steps the Bevy simulation and the exact reference side by side.
fn reference_errors(scene: &Scene, steps: u64) -> Errors {
    let mut sim = Simulation::new(scene);
    let mut reference = Reference::new(scene, 4);
    let theta0 = reference.theta();
    let h = scene.sim.dt / 2.0;
    let mut e =
        Errors { position: 0.0, orientation: 0.0, position_corrected: 0.0, orientation_corrected: 0.0, turned: 0.0 };
    for _ in 0..steps {
        sim.step().unwrap();
        reference.step();
        let s = sim.load_state();
        let (p, v, w) = (reference.load_position(), reference.load_velocity(), reference.omega());
        let (dx, dy, dth) = (s.position.x - p.x, s.position.y - p.y, s.theta - reference.theta());
        e.position = e.position.max(dx.hypot(dy));
        e.orientation = e.orientation.max(dth.abs());
        e.position_corrected = e.position_corrected.max((dx - v.x * h).hypot(dy - v.y * h));
        e.orientation_corrected = e.orientation_corrected.max((dth - w * h).abs());
        e.turned = e.turned.max((reference.theta() - theta0).abs());
    }
    e
}

/// rapier's symplectic Euler step puts the body `v dt / 2` ahead of the exact motion (a
/// first-order offset that follows the velocity, not an error that grows): 5e-5 m at
/// 0.1 m/s and 1 ms. The position bound is that offset plus 10 %; a simulation that drifted
/// from the exact motion, or integrated another law, would exceed it. With the offset taken
/// out (the reference half a step ahead) what is left is f32 rounding and the sampled
/// controller's response to it, bounded per scene below.
const POSITION_BOUND_M: f64 = 0.1 * 1e-3 / 2.0 * 1.1;

#[test]
fn paper_scene_matches_exact_rigid_body_over_120_s() {
    let scene = common::scene("paper_point_mass.ron");
    let e = reference_errors(&scene, scene.duration_steps());
    println!("paper scene vs reference over 120 s: {e:?}");
    assert!(e.position < POSITION_BOUND_M, "{e:?}");
    // Measured: 2.4e-6 m and 2.1e-10 rad once the offset is out (the scene turns 2.1e-4 rad);
    // bounds with a 50 % margin.
    assert!(e.position_corrected < 3.6e-6, "{e:?}");
    assert!(e.orientation_corrected < 3.2e-10, "{e:?}");
}

#[test]
fn a_bar_pushed_at_one_end_turns_as_the_exact_rigid_body_does() {
    // Three robots on one end of a bar: the team turns by over 0.1 rad, so a simulation that
    // got the torque, the inertia or the arms wrong would show it.
    let scene = common::scene("bar_one_end.ron");
    let e = reference_errors(&scene, scene.duration_steps());
    println!("bar_one_end vs reference over 30 s: {e:?}");
    assert!(e.turned > 0.1, "the bar turns: {e:?}");
    // The README's 0.13 rad (measured 0.129), to half a unit of its last digit.
    assert!((e.turned - 0.13).abs() < 0.005, "the bar turns: {e:?}");
    // Measured: 4.9e-5 m (the offset v dt / 2 and the turn's); 3.8e-5 rad with rapier's
    // offset w dt / 2, 6.1e-6 rad without (the bound: 1e-5 rad).
    assert!(e.position < POSITION_BOUND_M, "{e:?}");
    assert!(e.orientation_corrected < 1e-5, "{e:?}");
}

#[test]
fn beam_200_matches_exact_rigid_body_over_20_s() {
    let scene = common::scene("beam_200.ron");
    assert_eq!(scene.robots.len(), 200);
    let e = reference_errors(&scene, 20_000);
    println!("beam_200 vs reference over 20 s: {e:?}");
    assert!(e.position < POSITION_BOUND_M, "{e:?}");
    // Measured: 3.3e-7 m and 1.4e-8 rad once the offset is out; bounds with a 50 % margin.
    assert!(e.position_corrected < 5e-7 && e.orientation_corrected < 2.2e-8, "{e:?}");
}

#[test]
fn the_reference_and_the_simulation_agree_on_mass_properties_computed_apart() {
    // The reference computes a uniform plate's inertia by a triangle fan and the parallel
    // axis theorem; the simulation by shoelace sums. Random star-shaped polygons, centred.
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..200 {
        let n = rng.random_range(3..12usize);
        // One vertex in each of n equal sectors around the origin: a simple polygon.
        let sector = std::f64::consts::TAU / n as f64;
        let angles: Vec<f64> = (0..n).map(|k| sector * (k as f64 + rng.random_range(0.05..0.95))).collect();
        let vertices: Vec<(f64, f64)> = angles
            .iter()
            .map(|a| {
                let r = rng.random_range(0.2..2.0);
                (r * a.cos(), r * a.sin())
            })
            .collect();
        let mut scene = common::scene("paper_point_mass.ron");
        scene.load.shape = cotransport::scene::ShapeSpec::Polygon(vertices);
        scene.load.inertia = None;
        let (reference, centroid) = Reference::load_inertia_and_centroid(&scene);
        let props = cotransport::scene::ShapeProperties::of(&scene.load.shape);
        assert!((centroid.x - props.centroid[0]).abs() < 1e-12 && (centroid.y - props.centroid[1]).abs() < 1e-12);
        // Inertia about the centroid in both (the scene's validation would ask to centre it).
        let simulation = props.polar_moment_about_centroid_per_kg * scene.load.mass;
        assert!(
            (reference - simulation).abs() < 1e-12 * simulation,
            "{reference} vs {simulation}: {:?}",
            scene.load.shape
        );
    }
}

#[test]
fn twenty_random_teams_converge() {
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let mut worst: f64 = 0.0;
    let mut worst_energy: f64 = 0.0;
    for k in 0..20 {
        let scene = common::random_scene(&mut rng, 20.0);
        let text = scene.to_ron();
        // The generated scene is valid (every robot on the boundary, within tolerance).
        let scene = Scene::from_ron_str(&text, "random").unwrap_or_else(|e| panic!("scene {k}: {e}"));
        let mut sim = Simulation::new(&scene);
        sim.run(scene.duration_steps()).unwrap();
        let s = sim.finish().unwrap();
        let t = s.converged_at_s.unwrap_or_else(|| panic!("scene {k} did not converge: {s:?}\n{text}"));
        assert!((s.final_speed_along_m_s - scene.target.speed).abs() < 1e-3, "scene {k}: {s:?}");
        assert!(s.final_speed_across_m_s.abs() < 1e-3, "scene {k}: {s:?}");
        // The energy budget (1 fires): the compound body closes it to f32 rounding. Measured
        // at most 0.024 over these teams; bound 0.1.
        assert!(s.max_energy_excess < 0.1, "scene {k}: {s:?}");
        worst_energy = worst_energy.max(s.max_energy_excess);
        worst = worst.max(t);
    }
    println!(
        "20 random teams: slowest convergence {worst:.3} s, largest energy excess {worst_energy:.3} of the tolerance"
    );
}

#[test]
fn a_team_too_weak_to_accelerate_in_time_does_not_converge() {
    // The generator's precondition is physical: 5 robots of 1 mN accelerate 1.5 kg at
    // 3.3 mm/s^2, so reaching 0.1 m/s takes 30 s; after 10 s the team is still outside the
    // boundary layer, and the load still too slow.
    let mut scene = common::scene("paper_point_mass.ron");
    for r in &mut scene.robots {
        r.max_force = Some(0.001);
    }
    let mut sim = Simulation::new(&scene);
    sim.run(10_000).unwrap();
    let s = sim.finish().unwrap();
    assert_eq!(s.converged_at_s, None, "{s:?}");
    let expected = 0.005 / 1.5 * 10.0;
    assert!((s.final_speed_along_m_s - expected).abs() < 2e-3, "{s:?}, expected ~{expected}");
}

#[test]
fn same_scene_twice_gives_byte_identical_files() {
    let scene = common::scene("paper_point_mass.ron");
    let dirs = [common::temp_dir("det-a"), common::temp_dir("det-b")];
    for dir in &dirs {
        let mut sim = Simulation::with_output(&scene, dir).unwrap();
        sim.run(3_000).unwrap();
        sim.finish().unwrap();
    }
    for file in ["load.csv", "robots.csv"] {
        let a = std::fs::read(dirs[0].join(file)).unwrap();
        let b = std::fs::read(dirs[1].join(file)).unwrap();
        assert!(a.len() > 1000, "{file} has content");
        assert!(a == b, "{file} differs between two runs of the same scene");
    }
    for dir in &dirs {
        let _ = std::fs::remove_dir_all(dir);
    }
}

#[test]
fn a_step_split_at_the_sensors_gives_the_same_files_as_whole_steps() {
    // An outside controller reads the sensors between `sense` and `act`: noisy sensors (their
    // random streams), a timeline, a supervisor and a radio must come out the same bit for
    // bit, the split starting after 100 whole steps. With nothing due at the last step, a run
    // ended after `sense` records the same final observation as one ended after whole steps.
    let cases = [
        ("paper_experiment.ron", 2_000, true),
        ("fault_one_of_five.ron", 6_000, true),
        ("waypoints.ron", 3_000, false),
        ("consensus_5.ron", 2_000, false),
    ];
    for (name, steps, end_sensed) in cases {
        let scene = common::scene(name);
        let dirs = [common::temp_dir("split-whole"), common::temp_dir("split-halves")];
        let mut whole = Simulation::with_output(&scene, &dirs[0]).unwrap();
        whole.run(steps).unwrap();
        let mut a = whole.finish().unwrap();
        let mut halves = Simulation::with_output(&scene, &dirs[1]).unwrap();
        halves.run(100).unwrap();
        for _ in 100..steps {
            halves.sense().unwrap();
            assert!(halves.mid_step());
            halves.sense().unwrap(); // a second call does nothing
            halves.act().unwrap();
        }
        assert_eq!(halves.steps(), steps);
        if end_sensed {
            halves.sense().unwrap();
        }
        halves.observe_final();
        let refused = halves.step().unwrap_err();
        assert!(refused.reason.contains("final state was observed"), "{refused}");
        let mut b = halves.finish().unwrap();
        for s in [&mut a, &mut b] {
            (s.wall_s, s.steps_per_s, s.real_time_factor) = (0.0, 0.0, 0.0);
        }
        assert_eq!(a.to_json(), b.to_json(), "{name}: summaries differ");
        for file in ["load.csv", "robots.csv", "events.csv"] {
            let a = std::fs::read(dirs[0].join(file)).unwrap();
            let b = std::fs::read(dirs[1].join(file)).unwrap();
            // (paper_experiment and consensus_5 have no timeline: their events.csv is the header.)
            let least = if file == "events.csv" { 10 } else { 500 };
            assert!(a.len() > least, "{name}: {file} has content ({} bytes)", a.len());
            assert!(a == b, "{name}: {file} differs between whole and split steps");
        }
        for dir in &dirs {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

#[test]
fn metrics_follow_the_command_in_force() {
    // Mid-run the operator turns the command from 30 to 120 deg (as the window's panel does):
    // every robot's receiver gets it, the load turns onto the new line, and the summary and
    // load.csv measure against the command in force, not the scene's.
    use cotransport::sim::control::{BroadcastCommand, TransportTarget};
    let scene = common::scene("paper_point_mass.ron");
    let dir = common::temp_dir("live-command");
    let mut sim = Simulation::with_output(&scene, &dir).unwrap();
    sim.run(5_000).unwrap();
    let turned = TransportTarget { speed: 0.05, direction: 120f64.to_radians() };
    *cotransport::sim::experiment::component_mut::<BroadcastCommand>(sim.app.world_mut()) = BroadcastCommand(turned);
    sim.run(15_000).unwrap();
    let world = sim.app.world_mut();
    let targets: Vec<TransportTarget> = world.query::<&TransportTarget>().iter(world).copied().collect();
    assert!(targets.iter().all(|t| *t == turned), "every robot received the new command");
    let s = sim.finish().unwrap();
    println!("after the turn: {s:?}");
    assert!(s.target_speed_m_s == 0.05 && (s.target_direction_deg - 120.0).abs() < 1e-12, "{s:?}");
    assert!((s.final_speed_along_m_s - 0.05).abs() < 1e-6 && s.final_speed_across_m_s.abs() < 1e-6, "{s:?}");
    // Drift is measured from where the load was when the new command came: the turn's
    // transient, not 0.5 m off the old line. The old 0.1 m/s lies across the new direction
    // and the team stops it at most at N f / M = 0.33 m/s^2, so the drift is at least
    // v^2 / (2 a) = 1.5 cm; measured 1.9 cm.
    assert!(
        s.max_lateral_drift_m > 0.015 && s.max_lateral_drift_m < 0.025,
        "drift {} m against the new line",
        s.max_lateral_drift_m
    );
    // Measured: settled at 5.357 s, 0.357 s after the new command (the turn's transient above
    // takes at least 0.3 s); bound 0.3 to 0.45 s after it.
    let settled = s.settled_at_s.expect("the load settles on the new command");
    assert!(settled > 5.3 && settled < 5.45, "settled at {settled} s, after the new command at 5 s");
    let load = std::fs::read_to_string(dir.join("load.csv")).unwrap();
    let row =
        |t: &str| load.lines().find(|l| l.starts_with(t)).unwrap().split(',').map(String::from).collect::<Vec<_>>();
    let (before, after) = (row("4.990,"), row("5.000,"));
    assert_eq!((before[7].as_str(), before[8].as_str()), ("0.100000000", "0.523598776"), "{before:?}");
    assert_eq!((after[7].as_str(), after[8].as_str()), ("0.050000000", "2.094395102"), "{after:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn convergence_needs_its_dwell_before_the_end() {
    // The paper scene is inside its layers from 0.272 s on: a run that ends 0.5 s later has
    // not established it (less than the 1 s dwell), one that ends 1.1 s later has.
    let scene = common::scene("paper_point_mass.ron");
    let summary = |steps: u64| {
        let mut sim = Simulation::new(&scene);
        sim.run(steps).unwrap();
        sim.finish().unwrap()
    };
    let short = summary(772);
    assert_eq!((short.converged_at_s, short.inside_layers_since_s), (None, Some(0.272)), "{short:?}");
    assert!(short.to_string().contains("not established (inside the layers since 0.272 s, less than the 1 s dwell)"));
    let long = summary(1372);
    assert_eq!((long.converged_at_s, long.inside_layers_since_s), (Some(0.272), Some(0.272)), "{long:?}");
}

#[test]
fn the_bang_bang_law_matches_the_exact_rigid_body_while_it_chatters() {
    // The paper's (19)–(20) with sgn: every robot at full force, its sign flipping about the
    // manifold each step. The reference implements sgn itself.
    let mut scene = common::scene("paper_point_mass.ron");
    scene.set_controller(cotransport::scene::ControllerSpec::for_key("bang_bang", &scene).unwrap());
    let e = reference_errors(&scene, 20_000);
    println!("bang_bang vs reference over 20 s: {e:?}");
    assert!(e.position < POSITION_BOUND_M, "{e:?}");
    // Measured: 2.7e-6 m and 1.2e-7 rad once the offset is out; bounds with a 50 % margin.
    assert!(e.position_corrected < 4.1e-6 && e.orientation_corrected < 1.8e-7, "{e:?}");
    // It chatters: every robot pushes its full 0.1 N (k1 = k2 = f / sqrt 2) at every step, the
    // team's effort 5 x 0.1 N (measured 0.5000 N), where the sliding-mode law's is 0.0075 N.
    let mut sim = Simulation::new(&scene);
    sim.run(20_000).unwrap();
    let effort = sim.summary().mean_effort_n;
    assert!((effort - 0.5).abs() < 1e-3, "mean effort {effort} N");
}
