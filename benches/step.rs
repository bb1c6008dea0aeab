//! Cost of one fixed step: the full Bevy app against a bare rapier2d loop of the same body
//! and the same controller, for teams of 5 (the paper's scene), 200, 1,000 and 10,000; and
//! the app alone on the differential-drive teams of 5 and 50.
//!
//! The bare loop is what the app must not be much slower than: one rapier body carrying
//! the robots' masses, each robot's velocity at its point, the same pure control law, the
//! forces summed into the body, one rapier step, the same floating origin. No ECS, no
//! recording.

use cotransport::app::Simulation;
use cotransport::baseline::{AttachmentMethod, BareLoop};
use cotransport::scene::Scene;
use cotransport::scene::generate::grid_team;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;

fn scene_file(name: &str) -> Scene {
    Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name)).unwrap()
}

fn bench_steps(c: &mut Criterion) {
    let scenes = [scene_file("paper_point_mass.ron"), scene_file("beam_200.ron"), grid_team(1_000), grid_team(10_000)];
    let mut group = c.benchmark_group("step");
    for scene in &scenes {
        let n = scene.robots.len();
        let mut sim = Simulation::new(scene);
        sim.run(500).unwrap(); // past start-up and the first transient
        group.bench_function(BenchmarkId::new("bevy_app", n), |b| b.iter(|| black_box(sim.step()).unwrap()));
        let mut bare = BareLoop::new(scene, AttachmentMethod::Compound);
        for _ in 0..500 {
            bare.step();
        }
        group.bench_function(BenchmarkId::new("bare_rapier", n), |b| b.iter(|| bare.step()));
        black_box(bare.origin);
    }
    // Differential-drive teams: robots are bodies of their own held by joints, so there is no
    // bare compound loop to compare with; the app's cost alone.
    for name in ["paper_pheeno.ron", "pheeno_50.ron"] {
        let scene = scene_file(name);
        let mut sim = Simulation::new(&scene);
        sim.run(500).unwrap();
        group.bench_function(BenchmarkId::new("bevy_app_diff_drive", scene.robots.len()), |b| {
            b.iter(|| black_box(sim.step()).unwrap())
        });
    }
    group.finish();

    // Robot bodies (issue 16): the same point-mass teams with 4 cm discs at their grips
    // (colliders of the load's body, with the contact recorder running), against none.
    let mut group = c.benchmark_group("colliders");
    for scene in &scenes[..3] {
        let n = scene.robots.len();
        let mut with = scene.clone();
        for r in &mut with.robots {
            r.radius = Some(0.04);
        }
        for (label, s) in [("points", scene), ("discs", &with)] {
            let mut sim = Simulation::new(s);
            sim.run(500).unwrap();
            group.bench_function(BenchmarkId::new(label, n), |b| b.iter(|| black_box(sim.step()).unwrap()));
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(3));
    targets = bench_steps
}
criterion_main!(benches);
