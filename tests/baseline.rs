//! The benchmarks' yardsticks (`cotransport::oracle::baseline`): the bare rapier loops must do the
//! app's work, or the ratios `cargo bench` prints mean nothing. Each moves the load as the
//! app does, step for step.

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
    // move bit for bit as one alone, and as the app's own body (to the f64 sums' order).
    let scene = scene("paper_point_mass.ron");
    let mut alone = BareBatch::new(&scene, 1, BatchColliders::None);
    let mut many = BareBatch::new(&scene, 16, BatchColliders::None);
    let mut reference = BareLoop::new(&scene, AttachmentMethod::Compound);
    let mut worst: f64 = 0.0;
    for _ in 0..3000 {
        alone.step();
        many.step();
        reference.step();
        let one = alone.load(0);
        for e in 0..many.len() {
            let (p, theta, v, w) = many.load(e);
            assert_eq!(
                (p.x.to_bits(), p.y.to_bits(), theta.to_bits(), v.x.to_bits(), v.y.to_bits(), w.to_bits()),
                (
                    one.0.x.to_bits(),
                    one.0.y.to_bits(),
                    one.1.to_bits(),
                    one.2.x.to_bits(),
                    one.2.y.to_bits(),
                    one.3.to_bits()
                ),
                "experiment {e} left the lone one's path"
            );
        }
        worst = worst.max((one.0 - reference.load_position()).length());
    }
    // The lone batch's body carries the load's mass as body mass properties, the bare loop's
    // as its collider's: the same sums, the same bits (measured 0 m apart over 3 s).
    assert_eq!(worst, 0.0, "the batch's body left the bare loop's path");
    // It moved: the check is not of bodies at rest.
    assert!(alone.load(0).0.x - many.load(0).0.x == 0.0 && alone.load(0).2.x > 0.05);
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
