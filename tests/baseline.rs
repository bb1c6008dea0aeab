//! The benchmarks' yardsticks (`cotransport::oracle::baseline`): the bare rapier loops must do the
//! app's work, or the ratios `cargo bench` prints mean nothing. Each moves the load as the
//! app does, step for step.

use bevy::math::DVec2;
use cotransport::oracle::baseline::{AttachmentMethod, BareBatch, BareDiffDrive, BareLoop, BatchColliders};
use cotransport::run::app::Simulation;
use cotransport::scene::Scene;
use std::path::Path;

fn scene(name: &str) -> Scene {
    Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name)).unwrap()
}

#[test]
fn the_bare_point_mass_loop_moves_the_load_as_the_app_does() {
    let scene = scene("paper_point_mass.ron");
    let mut sim = Simulation::new(&scene);
    let mut bare = BareLoop::new(&scene, AttachmentMethod::Compound);
    let mut worst: f64 = 0.0;
    for _ in 0..3000 {
        sim.step().unwrap();
        bare.step();
        worst = worst.max((sim.load_state().position - bare.load_position()).length());
    }
    // Measured 1.1e-14 m: the same f32 body, the same f64 law; only the order of the f64
    // sums differs.
    assert!(worst < 1e-13, "the bare loop left the app's path by {worst} m");
}

#[test]
fn the_bare_differential_drive_loop_moves_the_load_as_the_app_does() {
    for name in ["paper_pheeno.ron", "pheeno_50.ron"] {
        let scene = scene(name);
        let mut sim = Simulation::new(&scene);
        let mut bare = BareDiffDrive::new(&scene);
        let mut worst: f64 = 0.0;
        let mut travelled = 0.0;
        let start = sim.load_state().position;
        for _ in 0..3000 {
            sim.step().unwrap();
            bare.step();
            worst = worst.max((sim.load_state().position - bare.load_position()).length());
            travelled = (sim.load_state().position - start).length();
        }
        assert!(travelled > 0.25, "{name}: the team must move the load ({travelled} m)");
        // Measured 1.07e-6 m (paper_pheeno) and 2.6e-7 m (pheeno_50) over 0.26-0.29 m: the
        // app reads a robot's heading through its f32 quaternion (`Transform`), the bare loop
        // from rapier's rotation, an f32 rounding apart.
        assert!(worst < 2e-6, "{name}: the bare loop left the app's path by {worst} m");
    }
}

#[test]
fn the_bare_loops_name_what_they_cannot_run() {
    assert_eq!(
        BareDiffDrive::supports(&scene("paper_point_mass.ron")).unwrap_err(),
        "the bare differential-drive loop runs teams with the HeadingSpeed law (torques), ideal sensors (no `sensors`), and no arena, events, drag, supervisor or bearings"
    );
    assert!(BareLoop::supports(&scene("paper_pheeno.ron")).is_err());
    // Its compass bias events would be ignored by the bare loop.
    assert!(BareDiffDrive::supports(&scene("pheeno_compass_fault.ron")).is_err());
}

#[test]
fn experiments_in_one_rapier_pipeline_move_exactly_as_each_alone() {
    // Issue 26's premise at the physics level: E paper teams integrated by one rapier step
    // each move bit for bit as the same experiment alone. Each is first kicked its own way (a
    // wrench of its own for one step), so that a team reading another's load, or two loads
    // mixed up, would show.
    let scene = scene("paper_point_mass.ron");
    let kick = |e: usize| (DVec2::new(0.02 * e as f64, -0.01 * e as f64), 0.002 * e as f64);
    let n = 16;
    let mut many = BareBatch::new(&scene, n, BatchColliders::None);
    let mut alone: Vec<BareBatch> = (0..n).map(|_| BareBatch::new(&scene, 1, BatchColliders::None)).collect();
    for (e, one) in alone.iter_mut().enumerate() {
        let (force, torque) = kick(e);
        many.push(e, force, torque);
        one.push(0, force, torque);
        one.integrate();
    }
    many.integrate();
    let bits = |(p, theta, v, w): (DVec2, f64, DVec2, f64)| {
        [p.x.to_bits(), p.y.to_bits(), theta.to_bits(), v.x.to_bits(), v.y.to_bits(), w.to_bits()]
    };
    for _ in 0..3000 {
        many.step();
        for (e, one) in alone.iter_mut().enumerate() {
            one.step();
            assert_eq!(bits(many.load(e)), bits(one.load(0)), "experiment {e} left its lone run's path");
        }
    }
    // The kicks made them differ: the check is not of copies.
    assert_ne!(bits(many.load(1)), bits(many.load(2)));
    assert!(many.load(0).2.x > 0.05, "and they moved");
    // An unkicked one moves as the bare loop's body: the same position, bit for bit (the load's
    // mass as body mass properties or as its collider's gives the same sums).
    let mut batch = BareBatch::new(&scene, 1, BatchColliders::None);
    let mut reference = BareLoop::new(&scene, AttachmentMethod::Compound);
    for _ in 0..3000 {
        batch.step();
        reference.step();
        assert_eq!(batch.load(0).0, reference.load_position());
    }
}

#[test]
fn loads_without_colliders_give_the_broad_phase_nothing_and_shared_polygons_pair_every_two() {
    let scene = scene("paper_point_mass.ron");
    for e in [1usize, 2, 8] {
        let mut none = BareBatch::new(&scene, e, BatchColliders::None);
        let mut shared = BareBatch::new(&scene, e, BatchColliders::Shared);
        for _ in 0..3 {
            none.step();
            shared.step();
        }
        assert_eq!(none.collider_pairs(), 0, "{e} experiments, no colliders");
        // Every experiment recentred on its own load: the polygons all overlap.
        assert_eq!(shared.collider_pairs(), e * (e - 1) / 2, "{e} experiments, one polygon each at one place");
    }
}
