//! Cost of the tools around the simulation, next to the simulation itself: the stability
//! analysis (`cotransport analyze`) of teams of 5, 50 and 200 against simulating one second
//! of the same scene, and drawing a run's figures (PNG and SVG) against the run that wrote
//! the files.

use cotransport::run::app::Simulation;
use cotransport::scene::Scene;
use cotransport::scene::generate::grid_team;
use cotransport::tools::analysis::{AnalysisOptions, analyze};
use cotransport::tools::figures::{Formats, plot_dir};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;

fn scene_file(name: &str) -> Scene {
    Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name)).unwrap()
}

fn bench_analysis(c: &mut Criterion) {
    let mut group = c.benchmark_group("analysis");
    group.sample_size(10);
    for scene in [scene_file("paper_point_mass.ron"), grid_team(50), scene_file("beam_200.ron")] {
        let n = scene.robots.len();
        group.bench_function(BenchmarkId::new("analyze", n), |b| {
            b.iter(|| black_box(analyze(&scene, &AnalysisOptions::default()).unwrap()))
        });
        // One simulated second (1,000 steps) of the same scene, for the ratio.
        group.bench_function(BenchmarkId::new("simulate_1s", n), |b| {
            b.iter(|| {
                let mut sim = Simulation::new(&scene);
                sim.run(1_000).unwrap();
                black_box(sim.finish().unwrap())
            })
        });
    }
    group.finish();
}

fn bench_figures(c: &mut Criterion) {
    let scene = scene_file("paper_point_mass.ron");
    let dir = std::env::temp_dir().join(format!("cotransport-bench-figures-{}", std::process::id()));
    let mut group = c.benchmark_group("figures");
    group.sample_size(10);
    // The 20-s run that writes the files (20,000 steps, a row every 10 ms).
    group.bench_function("run_20s_with_files", |b| {
        b.iter(|| {
            let mut sim = Simulation::with_output(&scene, &dir).unwrap();
            sim.run(20_000).unwrap();
            black_box(sim.finish().unwrap())
        })
    });
    group.bench_function("plot_20s_run", |b| b.iter(|| black_box(plot_dir(&dir, Formats::default()).unwrap())));
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(3));
    targets = bench_analysis, bench_figures
}
criterion_main!(benches);
