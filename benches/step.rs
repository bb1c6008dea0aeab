//! Cost of one fixed step: the full Bevy app against a bare rapier2d loop of the same bodies
//! and the same controller, side by side, and the ratios printed at the end of the run.
//!
//! - Point-mass teams of 5 (the paper's scene), 100, 200 (the beam), 1,000 and 10,000
//!   against [`BareLoop`]: one rapier body carrying the robots' masses, each robot's velocity
//!   at its point, the same pure control law, the forces summed into the body, one rapier
//!   step, the same floating origin. No ECS, no recording.
//! - Differential-drive teams of 5 and 50 against [`BareDiffDrive`]: the same bodies, arm
//!   joints, solver iterations, wheel model and law.
//! - The same point-mass teams with 4 cm discs at their grips (issue 16's collider cost).
//!
//! After criterion's benchmarks, a table measures each app against its bare loop in
//! interleaved rounds (see [`paired`]) and prints the ratios and the exponent `b` of
//! `t = a N^b` fitted over the point-mass teams of 100 to 10,000 robots.
//! `tests/baseline.rs` checks that each bare loop moves the load as the app does.

use cotransport::oracle::baseline::{AttachmentMethod, BareDiffDrive, BareLoop};
use cotransport::run::app::Simulation;
use cotransport::scene::Scene;
use cotransport::scene::generate::grid_team;
use criterion::{BenchmarkGroup, BenchmarkId, Criterion, measurement::WallTime};
use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

#[path = "common/fit.rs"]
mod fit;

fn scene_file(name: &str) -> Scene {
    Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name)).unwrap()
}

/// Benchmarks `step` under criterion.
fn bench(group: &mut BenchmarkGroup<WallTime>, name: &str, n: usize, mut step: impl FnMut()) {
    group.bench_function(BenchmarkId::new(name, n), |b| b.iter(&mut step));
}

fn app(scene: &Scene) -> Simulation {
    let mut sim = Simulation::new(scene);
    sim.run(500).unwrap(); // past start-up and the first transient
    sim
}

fn point_mass_teams() -> Vec<Scene> {
    vec![
        scene_file("paper_point_mass.ron"),
        grid_team(100),
        scene_file("beam_200.ron"),
        grid_team(1_000),
        grid_team(10_000),
    ]
}

fn bench_steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("step");
    for scene in &point_mass_teams() {
        let n = scene.robots.len();
        let mut sim = app(scene);
        bench(&mut group, "bevy_app", n, || black_box(sim.step()).unwrap());
        let mut bare = BareLoop::new(scene, AttachmentMethod::Compound);
        for _ in 0..500 {
            bare.step();
        }
        bench(&mut group, "bare_rapier", n, || bare.step());
        black_box(bare.origin);
    }
    for name in ["paper_pheeno.ron", "pheeno_50.ron"] {
        let scene = scene_file(name);
        let n = scene.robots.len();
        let mut sim = app(&scene);
        bench(&mut group, "bevy_app_diff_drive", n, || black_box(sim.step()).unwrap());
        let mut bare = BareDiffDrive::new(&scene);
        for _ in 0..500 {
            bare.step();
        }
        bench(&mut group, "bare_rapier_diff_drive", n, || bare.step());
        black_box(bare.origin);
    }
    group.finish();

    // Robot bodies (issue 16): the same point-mass teams with 4 cm discs at their grips
    // (colliders of the load's body, with the contact recorder running), against none.
    let mut group = c.benchmark_group("colliders");
    for scene in point_mass_teams().iter().filter(|s| [5, 200, 1000].contains(&s.robots.len())) {
        let n = scene.robots.len();
        let mut with = scene.clone();
        for r in &mut with.robots {
            r.radius = Some(0.04);
        }
        for (label, s) in [("points", scene), ("discs", &with)] {
            let mut sim = app(s);
            bench(&mut group, label, n, || black_box(sim.step()).unwrap());
        }
    }
    group.finish();
}

/// The fastest per-step time (ns) of each of two steppers over interleaved rounds of
/// about 2 ms each: on a shared machine the time another tenant takes only ever adds, so the
/// minimum over rounds that alternate app and bare is the ratio's robust estimate (criterion's
/// medians above can land app and bare in different seconds of a noisy minute).
fn paired(mut a: impl FnMut(), mut b: impl FnMut()) -> (f64, f64) {
    let per_step = |f: &mut dyn FnMut()| {
        let start = Instant::now();
        f();
        start.elapsed().as_nanos().max(1) as f64
    };
    // Steps per round: about 2 ms of the slower of the two (from the slower of 20 steps).
    let one = per_step(&mut || (0..20).for_each(|_| a())).max(per_step(&mut || (0..20).for_each(|_| b()))) / 20.0;
    let k = ((2e6 / one) as usize).clamp(1, 100_000);
    let (mut best_a, mut best_b) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..60 {
        best_a = best_a.min(per_step(&mut || (0..k).for_each(|_| a())) / k as f64);
        best_b = best_b.min(per_step(&mut || (0..k).for_each(|_| b())) / k as f64);
    }
    (best_a, best_b)
}

/// The table: app against bare, interleaved ([`paired`]), and the fitted exponent.
fn report() {
    println!("\nMinimum per-step time over 60 interleaved rounds of ~2 ms (µs):\n");
    println!("| team | Bevy app | bare rapier2d | ratio |");
    println!("|---:|---:|---:|---:|");
    let mut fit = Vec::new();
    for scene in point_mass_teams() {
        let n = scene.robots.len();
        let mut sim = app(&scene);
        let mut bare = BareLoop::new(&scene, AttachmentMethod::Compound);
        for _ in 0..500 {
            bare.step();
        }
        let (a, b) = paired(|| black_box(sim.step()).unwrap(), || black_box(&mut bare).step());
        println!("| {n} point masses | {:.2} | {:.2} | {:.2}x |", a / 1e3, b / 1e3, a / b);
        if n >= 100 {
            fit.push(((n as f64).ln(), a.ln(), b.ln()));
        }
    }
    for name in ["paper_pheeno.ron", "pheeno_50.ron"] {
        let scene = scene_file(name);
        let mut sim = app(&scene);
        let mut bare = BareDiffDrive::new(&scene);
        for _ in 0..500 {
            bare.step();
        }
        let (a, b) = paired(|| black_box(sim.step()).unwrap(), || black_box(&mut bare).step());
        println!("| {} Pheenos | {:.2} | {:.2} | {:.2}x |", scene.robots.len(), a / 1e3, b / 1e3, a / b);
    }
    for scene in point_mass_teams().iter().filter(|s| [5, 200, 1000].contains(&s.robots.len())) {
        let mut with = scene.clone();
        for r in &mut with.robots {
            r.radius = Some(0.04);
        }
        let (mut points, mut discs) = (app(scene), app(&with));
        let (d, p) = paired(|| black_box(discs.step()).unwrap(), || black_box(points.step()).unwrap());
        println!(
            "| {} point masses, 4 cm discs vs none | {:.2} | {:.2} (no discs) | {:.2}x |",
            scene.robots.len(),
            d / 1e3,
            p / 1e3,
            d / p
        );
    }
    // Least-squares slope of ln t against ln N.
    let slope =
        |pick: fn(&(f64, f64, f64)) -> f64| fit::line(&fit.iter().map(|p| (p.0, pick(p))).collect::<Vec<_>>()).1;
    println!(
        "\ncost exponent b of t = a N^b, point-mass teams of 100 to 10,000 robots: app {:.3}, bare {:.3}",
        slope(|p| p.1),
        slope(|p| p.2)
    );
}

fn main() {
    let mut c = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
        .configure_from_args();
    bench_steps(&mut c);
    c.final_summary();
    // The table needs the whole bench (not a filtered part of it, nor `cargo test`'s one pass).
    if std::env::args().any(|a| a == "--bench") && std::env::args().skip(1).all(|a| a.starts_with("--")) {
        report();
    }
}
