//! Physical claims: the paper's Sec. VI-A results, the match with the exact rigid-body
//! reference, convergence of random teams, determinism.

mod common;

use cotransport::app::Simulation;
use cotransport::reference::Reference;
use cotransport::scene::Scene;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn paper_point_mass_claims() {
    let scene = common::scene("paper_point_mass.ron");
    let mut sim = Simulation::new(&scene);
    sim.run(scene.duration_steps()).unwrap();
    let s = sim.finish().unwrap();
    assert_eq!(s.steps, 120_000);
    let converged = s.converged_at_s.expect("the team converges");
    assert!(converged <= 1.0, "converged at {converged} s (paper: within 1 s)");
    assert!((s.final_speed_along_m_s - 0.1).abs() < 1e-3, "{s:?}");
    assert!(s.final_speed_across_m_s.abs() < 1e-3, "{s:?}");
    assert!(s.max_lateral_drift_m < 1e-4, "drift {} m (paper: about 0.03 mm)", s.max_lateral_drift_m);
    assert!(s.max_rotation_rad < 0.01, "rotation {} rad", s.max_rotation_rad);
    println!("paper scene: {s:?}");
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

/// Steps the Bevy simulation and the exact reference side by side; returns the largest
/// position (m) and orientation (rad) differences of the load.
fn reference_errors(scene: &Scene, steps: u64) -> (f64, f64) {
    let mut sim = Simulation::new(scene);
    let mut reference = Reference::new(scene, 4);
    let (mut dp, mut dtheta) = (0.0f64, 0.0f64);
    for _ in 0..steps {
        sim.step().unwrap();
        reference.step();
        let s = sim.load_state();
        let p = reference.load_position();
        dp = dp.max((s.position.x - p.x).hypot(s.position.y - p.y));
        dtheta = dtheta.max((s.theta - reference.theta()).abs());
    }
    (dp, dtheta)
}

#[test]
fn paper_scene_matches_exact_rigid_body_over_120_s() {
    let scene = common::scene("paper_point_mass.ron");
    let (dp, dtheta) = reference_errors(&scene, scene.duration_steps());
    println!("paper scene vs reference over 120 s: position {dp:.3e} m, orientation {dtheta:.3e} rad");
    assert!(dp < 1e-3, "position error {dp} m");
    assert!(dtheta < 1e-3, "orientation error {dtheta} rad");
}

#[test]
fn beam_200_matches_exact_rigid_body_over_20_s() {
    let scene = common::scene("beam_200.ron");
    assert_eq!(scene.robots.len(), 200);
    let (dp, dtheta) = reference_errors(&scene, 20_000);
    println!("beam_200 vs reference over 20 s: position {dp:.3e} m, orientation {dtheta:.3e} rad");
    assert!(dp < 1e-3, "position error {dp} m");
    assert!(dtheta < 1e-3, "orientation error {dtheta} rad");
}

#[test]
fn twenty_random_teams_converge() {
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let mut worst: f64 = 0.0;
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
        worst = worst.max(t);
    }
    println!("20 random teams: slowest convergence {worst:.3} s");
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
