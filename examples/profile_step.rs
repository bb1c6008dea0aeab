//! Steps one scene a fixed number of times and nothing else: a target for a profiler
//! (`valgrind --tool=callgrind`, `perf record`) when the benches say a step got dearer.
//!
//! `cargo run --release --no-default-features --example profile_step -- <scene.ron | grid:N> [steps] [bare | batch:E]`
//! runs the app (or, with `bare`, the bare rapier loop of `cotransport::oracle::baseline`; with
//! `batch:E`, E experiments of the scene in one world, `cotransport::run::batch`) for `steps`
//! steps (default 20,000) after 500 steps of warm-up.

use cotransport::oracle::baseline::{AttachmentMethod, BareLoop};
use cotransport::run::app::Simulation;
use cotransport::scene::Scene;
use cotransport::scene::generate::grid_team;
use std::path::Path;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let what = args.first().map(String::as_str).unwrap_or("scenes/paper_point_mass.ron");
    let steps: u64 = args.get(1).map(|s| s.parse().expect("steps: a whole number")).unwrap_or(20_000);
    let bare = args.get(2).is_some_and(|s| s == "bare");
    let batch: Option<usize> =
        args.get(2).and_then(|s| s.strip_prefix("batch:")).map(|e| e.parse().expect("batch:E, E a whole number"));
    let scene = match what.strip_prefix("grid:") {
        Some(n) => grid_team(n.parse().expect("grid:N, N a whole number")),
        None => Scene::load(Path::new(what)).unwrap_or_else(|e| panic!("{e}")),
    };
    if let Some(e) = batch {
        let mut batch = cotransport::run::batch::Batch::new(&scene);
        for _ in 0..e {
            batch.add(&scene, None);
        }
        batch.run(500 + steps).unwrap();
        println!("{:?}", batch.load_state(0).map(|s| s.position));
    } else if bare {
        let mut world = BareLoop::new(&scene, AttachmentMethod::Compound);
        for _ in 0..500 + steps {
            world.step();
        }
        println!("{:?}", world.origin);
    } else {
        let mut sim = Simulation::new(&scene);
        sim.run(500 + steps).unwrap();
        println!("{:?}", sim.load_state().position);
    }
}
