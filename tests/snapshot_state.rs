//! In-process: the state of every shipped scene's experiment, taken at a step and given to a
//! simulation built afresh from the scene, steps on exactly as the original does (the load at
//! every step, the summary at the end; `tests/checkpoint.rs` compares every output file), and
//! a state survives its bytes.

mod common;

use cotransport::run::app::Simulation;
use cotransport::scene::Scene;

fn summary_without_wall(sim: &Simulation) -> String {
    common::summary_without_wall_clock(sim.summary()).to_json()
}

#[test]
fn every_shipped_scene_steps_on_from_its_state_bit_for_bit() {
    let mut failures = Vec::new();
    for path in common::shipped_scenes() {
        let scene = Scene::load(&path).unwrap();
        let total = scene.duration_steps().min(3000);
        let k = total / 3 + 7;
        let mut original = Simulation::new(&scene);
        original.run(k).unwrap();
        let state = original.state().unwrap();
        let bytes = cotransport::sim::snapshot::to_cbor(&state);
        let back: cotransport::sim::snapshot::ExperimentState =
            cotransport::sim::snapshot::from_cbor(&bytes, "state").unwrap();
        assert_eq!(back, state);
        let mut restored = Simulation::restore(&scene, &back, None).unwrap();
        for step in k..total {
            original.step().unwrap();
            restored.step().unwrap();
            let (a, b) = (original.load_state(), restored.load_state());
            if a != b {
                failures.push(format!("{}: load differs at step {}: {a:?} vs {b:?}", path.display(), step + 1));
                break;
            }
        }
        let (a, b) = (summary_without_wall(&original), summary_without_wall(&restored));
        if a != b {
            failures.push(format!("{}: summaries differ", path.display()));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
