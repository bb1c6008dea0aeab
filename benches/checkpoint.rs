//! Cost of a checkpoint (`--checkpoint-every`): taking the experiment's state and sealing it
//! (CBOR, checksum) alone, and the whole of what the command line does at a checkpoint
//! (`Checkpointer::save`: the run's CSV files flushed and synced, the state taken and sealed,
//! written with the atomic replacement: write, fsync, rename, fsync the folder), for the
//! paper's point-mass team, `pheeno_50`
//! (50 differential-drive robots on joints, rapier's contact and joint state) and a
//! 10,000-robot point-mass team; restoring it (a fresh app built from the scene and given the
//! state) beside. The checkpoint's size and one step's time are printed per team, for the
//! ratio of a checkpoint to a step.

use cotransport::run::app::Simulation;
use cotransport::run::checkpoint::{Checkpoint, Checkpointer, SceneSource, encode};
use cotransport::scene::Scene;
use cotransport::scene::generate::grid_team;
use criterion::{BenchmarkId, Criterion};
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

fn scene_file(name: &str) -> Scene {
    Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name)).unwrap()
}

fn checkpoint_of(sim: &mut Simulation) -> Checkpoint {
    Checkpoint {
        scene: SceneSource { path: None, hash: 0, seed: None, steps: None },
        asked: 0,
        every: 1,
        files: [0; 4],
        wall_s: 0.0,
        state: sim.state().unwrap(),
    }
}

fn bench_checkpoints(c: &mut Criterion) {
    let mut group = c.benchmark_group("checkpoint");
    group.sample_size(10);
    let dir = std::env::temp_dir().join(format!("cotransport-bench-checkpoint-{}", std::process::id()));
    let mut table = Vec::new();
    for (name, scene) in [
        ("paper_point_mass", scene_file("paper_point_mass.ron")),
        ("pheeno_50", scene_file("pheeno_50.ron")),
        ("grid_10000", grid_team(10_000)),
    ] {
        let n = scene.robots.len();
        let run = dir.join(name);
        let mut sim = Simulation::with_output(&scene, &run).unwrap();
        sim.run(500).unwrap();
        group.bench_function(BenchmarkId::new("take_and_seal", name), |b| {
            b.iter(|| black_box(encode(&checkpoint_of(&mut sim))))
        });
        let bytes = encode(&checkpoint_of(&mut sim));
        let checkpointer = Checkpointer {
            dir: run.clone(),
            scene: SceneSource { path: None, hash: 0, seed: None, steps: None },
            every: 1,
            asked: 0,
        };
        group.bench_function(BenchmarkId::new("save", name), |b| b.iter(|| checkpointer.save(&mut sim).unwrap()));
        let state = sim.state().unwrap();
        group.bench_function(BenchmarkId::new("restore", name), |b| {
            b.iter(|| black_box(Simulation::restore(&scene, &state, None).unwrap()))
        });
        let start = Instant::now();
        let steps = if n > 1000 { 20 } else { 2000 };
        sim.run(steps).unwrap();
        let step_s = start.elapsed().as_secs_f64() / steps as f64;
        table.push((name, n, bytes.len(), step_s));
        sim.abort();
    }
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
    println!("\n{:>18} {:>7} {:>14} {:>12}", "team", "robots", "checkpoint, B", "step, us");
    for (name, n, size, step_s) in table {
        println!("{name:>18} {n:>7} {size:>14} {:>12.2}", step_s * 1e6);
    }
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    bench_checkpoints(&mut c);
    c.final_summary();
}
