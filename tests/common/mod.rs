//! Helpers shared by the integration tests.
#![allow(dead_code)]

use cotransport::scene::{
    ControllerSpec, LoadSpec, PoseSpec, RobotKind, RobotSpec, Scene, ShapeSpec, SimSettings, TargetSpec,
};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A scene from `scenes/`.
pub fn scene(name: &str) -> Scene {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name);
    Scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// A fresh, empty directory under the system's temporary directory.
pub fn temp_dir(tag: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "cotransport-test-{}-{tag}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The components (and resources: in Bevy 0.19 they are components too) a system reads or
/// writes, and those it writes, once initialized in `world`.
pub fn system_access<M>(
    world: &mut bevy::prelude::World,
    system: impl bevy::prelude::IntoSystem<(), (), M>,
) -> (
    std::collections::BTreeSet<bevy::ecs::component::ComponentId>,
    std::collections::BTreeSet<bevy::ecs::component::ComponentId>,
) {
    use bevy::prelude::System;
    let mut system = bevy::prelude::IntoSystem::into_system(system);
    let access = system.initialize(world);
    let combined = access.combined_access();
    let touched = combined.try_reads_and_writes().expect("bounded access").into_iter().collect();
    let written = combined.try_writes().expect("bounded access").into_iter().collect();
    (touched, written)
}

/// The point at arc length `u` (m) along the outline of a `w` x `h` box centred on the
/// origin, counter-clockwise from its lower-left corner.
pub fn box_boundary_point(w: f64, h: f64, mut u: f64) -> (f64, f64) {
    let (a, b) = (w / 2.0, h / 2.0);
    let corners = [(-a, -b), (a, -b), (a, b), (-a, b)];
    for k in 0..4 {
        let (p, q) = (corners[k], corners[(k + 1) % 4]);
        let len = (q.0 - p.0).hypot(q.1 - p.1);
        if u <= len || k == 3 {
            let t = (u / len).min(1.0);
            return (p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1));
        }
        u -= len;
    }
    unreachable!()
}

/// A random team on a random box-shaped load.
///
/// Physical precondition, stated rather than tuned away: the team must be able to
/// accelerate itself. With `N` robots of force limit `f` carrying a total mass `M`, reaching
/// `v_des` takes at least `M v_des / (N f)`; the generator gives each robot enough force
/// that this is at most a fifth of the run (`f >= 5 M v_des / (N T)`), and never less than
/// the paper's 0.1 N.
pub fn random_scene(rng: &mut ChaCha8Rng, duration: f64) -> Scene {
    let (w, h) = (rng.random_range(0.4..2.0), rng.random_range(0.4..2.0));
    let n = rng.random_range(2..=12usize);
    let mass: f64 = rng.random_range(0.5..5.0);
    let speed = rng.random_range(0.05..0.2);
    let robot_mass = 0.1;
    let total = mass + n as f64 * robot_mass;
    let max_force = (5.0 * total * speed / (n as f64 * duration)).max(0.1);
    let perimeter = 2.0 * (w + h);
    let robots = (0..n)
        .map(|_| {
            let attach = box_boundary_point(w, h, rng.random_range(0.0..perimeter));
            RobotSpec {
                kind: RobotKind::PointMass,
                attach: Some(attach),
                start: None,
                mass: robot_mass,
                max_force: Some(max_force),
                heading_deg: None,
                drive: None,
                role: Default::default(),
                radius: None,
                grasp: Default::default(),
                breaks_at_n: None,
                grip_sensor: None,
            }
        })
        .collect();
    Scene {
        name: "random".into(),
        description: String::new(),
        sim: SimSettings { dt: 1e-3, duration, record_interval: 0.01, seed: 0, world_radius: 1e4 },
        target: TargetSpec { speed, direction_deg: rng.random_range(-180.0..180.0) },
        load: LoadSpec {
            shape: ShapeSpec::Box(w, h),
            mass,
            inertia: Some(rng.random_range(0.1..2.0)),
            pose: PoseSpec { x: 0.0, y: 0.0, theta_deg: rng.random_range(-180.0..180.0) },
            drag: None,
            ground_friction: None,
        },
        robots,
        controller: ControllerSpec::SlidingMode(cotransport::sim::control::SlidingModeGains {
            k1: 0.4,
            k2: 0.4,
            eps1: 0.01,
            eps2: 0.01,
        }),
        sensors: None,
        events: Vec::new(),
        supervisor: None,
        compare: None,
        bearing: None,
        radio: None,
        consensus: None,
        arena: None,
        goal: None,
        vision: None,
        custom_laws: Default::default(),
    }
}

/// The binary, with no display (so that no test opens a window).
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cotransport"));
    c.env_remove("DISPLAY").env_remove("WAYLAND_DISPLAY");
    c
}

/// Runs the CLI; returns (exit code, stdout, stderr).
pub fn run(args: &[&str]) -> (i32, String, String) {
    let out = bin().args(args).output().expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Steps the app and the reference side by side; returns the largest position and orientation
/// differences of the load, with rapier's half-step offset taken out.
pub fn reference_errors(scene: &Scene, steps: u64) -> (f64, f64) {
    let mut sim = cotransport::run::app::Simulation::new(scene);
    let mut reference = cotransport::oracle::reference::Reference::new(scene, 4);
    let h = scene.sim.dt / 2.0;
    let (mut dp, mut dth) = (0.0f64, 0.0f64);
    for _ in 0..steps {
        sim.step().unwrap();
        reference.step();
        let s = sim.load_state();
        let (p, v) = (reference.load_position(), reference.load_velocity());
        dp = dp.max((s.position.x - p.x - v.x * h).hypot(s.position.y - p.y - v.y * h));
        dth = dth.max((s.theta - reference.theta() - reference.omega() * h).abs());
    }
    (dp, dth)
}

/// An output file's bytes as they are compared between runs: a `summary.json` less its
/// wall-clock fields (`wall_s`, `steps_per_s`, `real_time_factor`), any other file as it is.
pub fn without_wall_clock(name: &str, bytes: Vec<u8>) -> Vec<u8> {
    if name != "summary.json" {
        return bytes;
    }
    let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    for k in ["wall_s", "steps_per_s", "real_time_factor"] {
        v.as_object_mut().unwrap().remove(k);
    }
    serde_json::to_vec(&v).unwrap()
}

/// A summary with its wall-clock fields (`wall_s`, `steps_per_s`, `real_time_factor`) zeroed:
/// what two runs of the same experiment share.
pub fn summary_without_wall_clock(mut s: cotransport::sim::telemetry::Summary) -> cotransport::sim::telemetry::Summary {
    s.wall_s = 0.0;
    s.steps_per_s = 0.0;
    s.real_time_factor = 0.0;
    s
}

/// FNV-1a, 64 bits: enough to tell two outputs apart, and stable across builds and machines
/// (the golden hashes').
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

/// The files a single run writes, as the golden hashes name them.
pub const RUN_FILES: [&str; 5] = ["load.csv", "robots.csv", "events.csv", "contacts.csv", "summary.json"];

/// `tests/golden/hashes.txt`: `scene/file -> hash` of every shipped scene's uninterrupted run.
pub fn golden_hashes() -> std::collections::BTreeMap<String, String> {
    std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden/hashes.txt"))
        .unwrap()
        .lines()
        .filter_map(|l| l.split_once(' ').map(|(k, v)| (k.to_string(), v.to_string())))
        .collect()
}

/// The golden hash of a run's file in `dir` (the summary without its wall-clock fields).
pub fn output_hash(dir: &std::path::Path, file: &str) -> String {
    let bytes = without_wall_clock(
        file,
        std::fs::read(dir.join(file)).unwrap_or_else(|e| panic!("{}: {e}", dir.join(file).display())),
    );
    format!("{:016x}", fnv1a(&bytes))
}

/// Every shipped scene file, sorted.
pub fn shipped_scenes() -> Vec<PathBuf> {
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    scenes.sort();
    scenes
}
