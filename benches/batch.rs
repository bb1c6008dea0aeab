//! Many experiments on one thread (issue 26): env-steps per second against the number of
//! experiments `E`, for five ways of stepping `E` copies of the paper's point-mass team:
//!
//! - `apps`: today's way, one Bevy `App` (one schedule, one rapier pipeline) per experiment,
//!   each stepped in turn: what `--trials`, sweeps, `compare` and the Python `Batch` did
//!   before issue 26;
//! - `bare_loops`: one bare rapier2d world per experiment ([`BareLoop`], no ECS);
//! - `one_pipeline`: every experiment in one rapier world ([`BareBatch`], no ECS, loads
//!   without colliders): what one world stepping all experiments costs at the physics level;
//! - `ecs_one_world`: a prototype of issue 26's design, one Bevy `World` of all experiments'
//!   robots as entities (each with the app's sensor, target, gains, limit, command and
//!   sliding-variable components and its experiment's index) over that one pipeline, and one
//!   schedule of three systems: each robot's velocity at its point from its experiment's body,
//!   the app's own `sliding_mode_control`, each experiment's forces summed into its wrench,
//!   then the rapier step. The report first checks that it moves every experiment bit for
//!   bit as `one_pipeline` does. It has no telemetry, events or failure handling: it bounds
//!   from below what the ECS adds per experiment-step;
//! - `batch`: the simulation's own many-experiments world (`cotransport::run::batch::Batch`:
//!   every plugin, telemetry, events, energy budget and failure handling, the experiments'
//!   loads in one rapier pipeline), what trials, sweeps, `compare` and the Python batch use.
//!
//! After criterion's benchmarks, a table of the fastest interleaved rounds gives env-steps/s
//! on one thread for E = 1 ... 4,096, the cost fitted as `t(E) = a + b E` per step over E =
//! 256 ... 4,096 (the fixed cost `a` and the cost of one more experiment `b`), the cost of one
//! more robot (grid teams of 5 and 20 at E = 64), and the heap each experiment holds (counted by
//! this bench's allocator).
//! `tests/baseline.rs` checks that `BareBatch`'s experiments move bit for bit as each alone.

use bevy::ecs::schedule::SingleThreadedExecutor;
use bevy::math::DVec2;
use bevy::prelude::*;
use cotransport::oracle::baseline::{AttachmentMethod, BareBatch, BareLoop, BatchColliders};
use cotransport::run::app::Simulation;
use cotransport::scene::generate::grid_team;
use cotransport::scene::{ControllerSpec, Scene};
use cotransport::sim::control::sliding_mode::{SlidingVariables, sliding_mode_control};
use cotransport::sim::control::{ForceCommand, ForceLimit, TransportTarget};
use cotransport::sim::sensors::VelocitySensor;
use criterion::{BenchmarkId, Criterion};
use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

#[path = "common/fit.rs"]
mod fit;
use fit::line;

fn paper() -> Scene {
    Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join("paper_point_mass.ron")).unwrap()
}

/// The one rapier pipeline of the ECS prototype.
#[derive(Resource)]
struct Physics(BareBatch);

/// Each experiment's body as its robots sense it (rotation, velocity, angular velocity), and
/// the wrench its team pushes with (N, N m), by experiment index.
#[derive(Resource, Default)]
struct Experiments {
    bodies: Vec<(DVec2, DVec2, f64)>,
    wrenches: Vec<(DVec2, f64)>,
}

/// A robot's experiment and its attachment point (body frame, m).
#[derive(Component)]
struct Member {
    experiment: usize,
    arm: DVec2,
}

fn sense(
    physics: Res<Physics>,
    mut experiments: ResMut<Experiments>,
    mut robots: Query<(&Member, &mut VelocitySensor)>,
) {
    let experiments = &mut *experiments;
    experiments.bodies.clear();
    experiments.bodies.extend((0..physics.0.len()).map(|e| physics.0.body(e)));
    for (m, mut v) in &mut robots {
        let (rotation, velocity, w) = experiments.bodies[m.experiment];
        v.0 = velocity + w * rotation.rotate(m.arm).perp();
    }
}

fn actuate(
    mut physics: ResMut<Physics>,
    mut experiments: ResMut<Experiments>,
    robots: Query<(&Member, &ForceCommand)>,
) {
    let experiments = &mut *experiments;
    experiments.wrenches.clear();
    experiments.wrenches.resize(physics.0.len(), (DVec2::ZERO, 0.0));
    for (m, u) in &robots {
        let ra = experiments.bodies[m.experiment].0.rotate(m.arm);
        let wrench = &mut experiments.wrenches[m.experiment];
        wrench.0 += u.0;
        wrench.1 += ra.perp_dot(u.0);
    }
    for (e, &(force, torque)) in experiments.wrenches.iter().enumerate() {
        physics.0.push(e, force, torque);
    }
    physics.0.integrate();
}

/// The prototype: one world, one schedule, every experiment.
struct OneWorld {
    world: World,
    schedule: Schedule,
}

impl OneWorld {
    fn new(scene: &Scene, e: usize) -> OneWorld {
        let batch = BareBatch::new(scene, e, BatchColliders::None);
        let (arms, limits) = batch.team();
        let (arms, limits) = (arms.to_vec(), limits.to_vec());
        let ControllerSpec::SlidingMode(gains) = scene.controller.clone() else { panic!("the paper's law") };
        let target = TransportTarget { speed: scene.target.speed, direction: scene.direction_rad() };
        let mut world = World::new();
        // Experiment by experiment, each team in index order: each experiment's sums run in
        // the order `BareBatch::step` sums them.
        for experiment in 0..e {
            for (&arm, &limit) in arms.iter().zip(&limits) {
                world.spawn((
                    Member { experiment, arm },
                    VelocitySensor::default(),
                    target,
                    gains,
                    ForceLimit(limit),
                    ForceCommand::default(),
                    SlidingVariables::default(),
                ));
            }
        }
        world.insert_resource(Physics(batch));
        world.insert_resource(Experiments::default());
        let mut schedule = Schedule::default();
        schedule.set_executor(SingleThreadedExecutor::new());
        schedule.add_systems((sense, sliding_mode_control, actuate).chain());
        OneWorld { world, schedule }
    }

    fn step(&mut self) {
        self.schedule.run(&mut self.world);
    }

    fn load(&self, e: usize) -> (DVec2, f64, DVec2, f64) {
        self.world.resource::<Physics>().0.load(e)
    }
}

/// One of the four ways, built for `e` experiments of `scene`.
enum Way {
    Apps(Vec<Simulation>),
    BareLoops(Vec<BareLoop>),
    OnePipeline(Box<BareBatch>),
    EcsOneWorld(Box<OneWorld>),
    Batch(Box<cotransport::run::batch::Batch>),
}

impl Way {
    const NAMES: [&'static str; 5] = ["apps", "bare_loops", "one_pipeline", "ecs_one_world", "batch"];

    fn build(k: usize, scene: &Scene, e: usize) -> Way {
        match k {
            0 => Way::Apps((0..e).map(|_| Simulation::new(scene)).collect()),
            1 => Way::BareLoops((0..e).map(|_| BareLoop::new(scene, AttachmentMethod::Compound)).collect()),
            2 => Way::OnePipeline(Box::new(BareBatch::new(scene, e, BatchColliders::None))),
            3 => Way::EcsOneWorld(Box::new(OneWorld::new(scene, e))),
            _ => {
                let mut batch = cotransport::run::batch::Batch::new(scene);
                for _ in 0..e {
                    batch.add(scene, None);
                }
                Way::Batch(Box::new(batch))
            }
        }
    }

    /// One step of every experiment.
    fn step(&mut self) {
        match self {
            Way::Apps(sims) => sims.iter_mut().for_each(|s| black_box(s.step()).unwrap()),
            Way::BareLoops(loops) => loops.iter_mut().for_each(|l| black_box(l).step()),
            Way::OnePipeline(batch) => black_box(batch).step(),
            Way::EcsOneWorld(world) => black_box(world).step(),
            Way::Batch(batch) => black_box(batch).step().unwrap(),
        }
    }
}

/// The prototype moves every experiment bit for bit as the bare pipeline does, each first
/// kicked its own way (so that a robot reading another experiment's body would show).
fn check_prototype(scene: &Scene) {
    let (mut ecs, mut bare) = (OneWorld::new(scene, 8), BareBatch::new(scene, 8, BatchColliders::None));
    {
        let mut physics = ecs.world.resource_mut::<Physics>();
        for e in 0..8 {
            let (force, torque) = (DVec2::new(0.02 * e as f64, -0.01 * e as f64), 0.002 * e as f64);
            physics.0.push(e, force, torque);
            bare.push(e, force, torque);
        }
        physics.0.integrate();
        bare.integrate();
    }
    for _ in 0..2000 {
        ecs.step();
        bare.step();
    }
    let bits = |(p, theta, v, w): (DVec2, f64, DVec2, f64)| {
        [p.x.to_bits(), p.y.to_bits(), theta.to_bits(), v.x.to_bits(), v.y.to_bits(), w.to_bits()]
    };
    for e in 0..8 {
        assert_eq!(
            bits(ecs.load(e)),
            bits(bare.load(e)),
            "experiment {e}: the prototype left the bare pipeline's path"
        );
    }
    assert_ne!(bits(bare.load(1)), bits(bare.load(2)), "the kicks made them differ");
    assert!(bare.load(0).2.x > 0.05, "and the loads moved");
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

fn report() {
    let scene = paper();
    check_prototype(&scene);
    println!("\nOne thread, the paper's team of 5; fastest of 20 interleaved rounds of ~5 ms:\n");
    println!("| E | apps: env-steps/s | bare loops | one pipeline | ECS one world | batch | batch / apps |");
    println!("|---:|---:|---:|---:|---:|---:|---:|");
    let mut fits: [Vec<(f64, f64)>; 5] = Default::default();
    for &e in &SIZES {
        let mut ways: Vec<Way> = (0..5).map(|k| Way::build(k, &scene, e)).collect();
        let t = fastest(&mut ways);
        for (k, fit) in fits.iter_mut().enumerate() {
            fit.push((e as f64, t[k]));
        }
        let rate = |ns: f64| e as f64 / (ns * 1e-9);
        println!(
            "| {e} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.1}x |",
            rate(t[0]),
            rate(t[1]),
            rate(t[2]),
            rate(t[3]),
            rate(t[4]),
            t[0] / t[4]
        );
    }
    // The marginal cost of an experiment over the large batches (a straight line through
    // three sizes: it is not one for every way, a negative `a` says so).
    println!("\nFitted t(E) = a + b E per step of all experiments over E = 256 ... 4,096 (µs):\n");
    println!("| way | a (fixed) | b (one more experiment) |");
    println!("|---|---:|---:|");
    for (name, fit) in Way::NAMES.iter().zip(&fits) {
        let (a, b) = line(&fit[3..]);
        println!("| {name} | {:.2} | {:.3} |", a / 1e3, b / 1e3);
    }
    // One more robot: teams of 5 and 20 at E = 64, both of the grid generator (the same load
    // density, target and recording).
    let (five, twenty) = (grid_team(5), grid_team(20));
    let mut per_robot = Vec::new();
    for k in 0..5 {
        let mut ways = vec![Way::build(k, &five, 64), Way::build(k, &twenty, 64)];
        let t = fastest(&mut ways);
        per_robot.push((t[1] - t[0]) / 64.0 / 15.0);
    }
    println!(
        "\nOne more robot in each of 64 experiments (teams of 5 against 20), per experiment-step: apps {:.1} ns, bare loops {:.1} ns, one pipeline {:.1} ns, ECS one world {:.1} ns, batch {:.1} ns",
        per_robot[0], per_robot[1], per_robot[2], per_robot[3], per_robot[4]
    );
    // Memory: the heap 256 experiments hold, after a step.
    let mut memory = Vec::new();
    for k in 0..5 {
        let before = live();
        let mut way = Way::build(k, &scene, 256);
        way.step();
        memory.push((live() - before) / 256.0);
        drop(way);
    }
    println!(
        "heap per experiment (256 built and stepped): apps {:.0} kB, bare loops {:.1} kB, one pipeline {:.2} kB, ECS one world {:.2} kB, batch {:.2} kB",
        memory[0] / 1e3,
        memory[1] / 1e3,
        memory[2] / 1e3,
        memory[3] / 1e3,
        memory[4] / 1e3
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
