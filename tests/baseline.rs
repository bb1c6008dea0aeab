//! The benchmarks' yardsticks (`cotransport::oracle::baseline`): the bare rapier loops must do the
//! app's work, or the ratios `cargo bench` prints mean nothing. Each moves the load as the
//! app does, step for step.

use cotransport::oracle::baseline::{AttachmentMethod, BareDiffDrive, BareLoop};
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
