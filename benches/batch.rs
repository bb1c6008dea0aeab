//! Many experiments on one thread (issue 26): env-steps per second against the number of
//! experiments `E`, for three ways of stepping `E` copies of the paper's point-mass team:
//!
//! - `apps`: today's way, one Bevy `App` (one schedule, one rapier pipeline) per experiment,
//!   each stepped in turn: what `--trials`, sweeps, `compare` and the Python `Batch` do now;
//! - `bare_loops`: one bare rapier2d world per experiment ([`BareLoop`], no ECS);
//! - `one_pipeline`: every experiment in one rapier world ([`BareBatch`], no ECS, loads
//!   without colliders): what one world stepping all experiments costs at the physics level.
//!
//! After criterion's benchmarks, a table of the fastest interleaved rounds gives env-steps/s
//! on one thread for E = 1 ... 4,096, the cost fitted as `t(E) = a + b E` per step over E =
//! 256 ... 4,096 (the fixed cost `a` and the cost of one more experiment `b`), the cost of one
//! more robot (teams of 5 and 20 at E = 64), and the heap each experiment holds (counted by
//! this bench's allocator).
//! `tests/baseline.rs` checks that `BareBatch`'s experiments move bit for bit as each alone.

use cotransport::oracle::baseline::{AttachmentMethod, BareBatch, BareLoop, BatchColliders};
use cotransport::run::app::Simulation;
use cotransport::scene::Scene;
use cotransport::scene::generate::grid_team;
use criterion::{BenchmarkId, Criterion};
use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

fn paper() -> Scene {
    Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join("paper_point_mass.ron")).unwrap()
}

/// One of the three ways, built for `e` experiments of `scene`.
enum Way {
    Apps(Vec<Simulation>),
    BareLoops(Vec<BareLoop>),
    OnePipeline(Box<BareBatch>),
}

impl Way {
    const NAMES: [&'static str; 3] = ["apps", "bare_loops", "one_pipeline"];

    fn build(k: usize, scene: &Scene, e: usize) -> Way {
        match k {
            0 => Way::Apps((0..e).map(|_| Simulation::new(scene)).collect()),
            1 => Way::BareLoops((0..e).map(|_| BareLoop::new(scene, AttachmentMethod::Compound)).collect()),
            _ => Way::OnePipeline(Box::new(BareBatch::new(scene, e, BatchColliders::None))),
        }
    }

    /// One step of every experiment.
    fn step(&mut self) {
        match self {
            Way::Apps(sims) => sims.iter_mut().for_each(|s| black_box(s.step()).unwrap()),
            Way::BareLoops(loops) => loops.iter_mut().for_each(|l| black_box(l).step()),
            Way::OnePipeline(batch) => black_box(batch).step(),
        }
    }
}

const SIZES: [usize; 6] = [1, 16, 64, 256, 1024, 4096];

fn bench_batch(c: &mut Criterion) {
    let scene = paper();
    let mut group = c.benchmark_group("batch");
    for &e in &SIZES[..5] {
        for (k, name) in Way::NAMES.iter().enumerate() {
            let mut way = Way::build(k, &scene, e);
            group.bench_function(BenchmarkId::new(*name, e), |b| b.iter(|| way.step()));
        }
    }
    group.finish();
}

/// The fastest time of one step of all experiments (ns) of each way over interleaved rounds
/// of about 5 ms: on a shared machine another tenant only ever adds time.
fn fastest(ways: &mut [Way]) -> Vec<f64> {
    let timed = |w: &mut Way, k: usize| {
        let start = Instant::now();
        (0..k).for_each(|_| w.step());
        start.elapsed().as_nanos().max(1) as f64 / k as f64
    };
    let rounds: Vec<usize> = ways.iter_mut().map(|w| ((5e6 / timed(w, 3)) as usize).clamp(1, 100_000)).collect();
    let mut best = vec![f64::INFINITY; ways.len()];
    for _ in 0..20 {
        for (k, w) in ways.iter_mut().enumerate() {
            best[k] = best[k].min(timed(w, rounds[k]));
        }
    }
    best
}

/// The system allocator, counting the bytes live on the heap (what an experiment holds).
struct Counting;

static LIVE: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

// SAFETY: every call is forwarded to the system allocator unchanged; the counter only adds.
unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size(), std::sync::atomic::Ordering::Relaxed);
        // SAFETY: the caller's contract, passed on.
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        LIVE.fetch_sub(layout.size(), std::sync::atomic::Ordering::Relaxed);
        // SAFETY: the caller's contract, passed on.
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new_size: usize) -> *mut u8 {
        LIVE.fetch_add(new_size, std::sync::atomic::Ordering::Relaxed);
        LIVE.fetch_sub(layout.size(), std::sync::atomic::Ordering::Relaxed);
        // SAFETY: the caller's contract, passed on.
        unsafe { std::alloc::System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Bytes live on the heap.
fn live() -> f64 {
    LIVE.load(std::sync::atomic::Ordering::Relaxed) as f64
}

/// Least squares `y = a + b x`.
fn line(points: &[(f64, f64)]) -> (f64, f64) {
    let n = points.len() as f64;
    let (mx, my) = (points.iter().map(|p| p.0).sum::<f64>() / n, points.iter().map(|p| p.1).sum::<f64>() / n);
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    let b = sxy / sxx;
    (my - b * mx, b)
}

fn report() {
    let scene = paper();
    println!("\nOne thread, the paper's team of 5; fastest of 20 interleaved rounds of ~5 ms:\n");
    println!("| E | apps: env-steps/s | bare loops | one pipeline | one pipeline / apps |");
    println!("|---:|---:|---:|---:|---:|");
    let mut fits: [Vec<(f64, f64)>; 3] = Default::default();
    for &e in &SIZES {
        let mut ways: Vec<Way> = (0..3).map(|k| Way::build(k, &scene, e)).collect();
        let t = fastest(&mut ways);
        for (k, fit) in fits.iter_mut().enumerate() {
            fit.push((e as f64, t[k]));
        }
        let rate = |ns: f64| e as f64 / (ns * 1e-9);
        println!("| {e} | {:.0} | {:.0} | {:.0} | {:.1}x |", rate(t[0]), rate(t[1]), rate(t[2]), t[0] / t[2]);
    }
    // Past the caches (E >= 256) the cost grows in proportion; below, the fixed part shows.
    println!("\nFitted t(E) = a + b E per step of all experiments over E = 256 ... 4,096 (µs):\n");
    println!("| way | a (fixed) | b (one more experiment) |");
    println!("|---|---:|---:|");
    for (name, fit) in Way::NAMES.iter().zip(&fits) {
        let (a, b) = line(&fit[3..]);
        println!("| {name} | {:.2} | {:.3} |", a / 1e3, b / 1e3);
    }
    // One more robot: teams of 5 and 20 at E = 64.
    let twenty = grid_team(20);
    let mut per_robot = Vec::new();
    for k in 0..3 {
        let mut ways = vec![Way::build(k, &scene, 64), Way::build(k, &twenty, 64)];
        let t = fastest(&mut ways);
        per_robot.push((t[1] - t[0]) / 64.0 / 15.0);
    }
    println!(
        "\nOne more robot in each of 64 experiments (teams of 5 against 20), per experiment-step: apps {:.1} ns, bare loops {:.1} ns, one pipeline {:.1} ns",
        per_robot[0], per_robot[1], per_robot[2]
    );
    // Memory: the heap 256 experiments hold, after a step.
    let mut memory = Vec::new();
    for k in 0..3 {
        let before = live();
        let mut way = Way::build(k, &scene, 256);
        way.step();
        memory.push((live() - before) / 256.0);
        drop(way);
    }
    println!(
        "heap per experiment (256 built and stepped): apps {:.0} kB, bare loops {:.1} kB, one pipeline {:.2} kB",
        memory[0] / 1e3,
        memory[1] / 1e3,
        memory[2] / 1e3
    );
}

fn main() {
    let mut c = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2))
        .configure_from_args();
    bench_batch(&mut c);
    c.final_summary();
    // The table needs the whole bench (not a filtered part of it, nor `cargo test`'s one pass).
    if std::env::args().any(|a| a == "--bench") && std::env::args().skip(1).all(|a| a.starts_with("--")) {
        report();
    }
}
