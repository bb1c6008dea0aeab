//! How should the robots hold the load? Runs the four attachment methods of
//! `cotransport::oracle::baseline` in a bare rapier2d world against the exact rigid-body reference,
//! and prints, per team size, the largest load position error, the largest load speed
//! (a blow-up shows there) and the wall time per step.
//!
//! `cargo run --release --example attachment_study [SECONDS]` (default 10 s simulated).

use cotransport::oracle::baseline::{AttachmentMethod, BareLoop};
use cotransport::oracle::reference::Reference;
use cotransport::scene::Scene;
use cotransport::scene::generate::grid_team;
use std::time::Instant;

fn main() {
    let seconds: f64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(10.0);
    let scenes = [Scene::embedded_default(), grid_team(100), grid_team(1000)];
    println!("| team | method | simulated | max position error vs exact | max load speed | wall per step |");
    println!("|---:|---|---:|---:|---:|---:|");
    for scene in &scenes {
        let n = scene.robots.len();
        // Joint solvers are slow on large teams: give them fewer steps there.
        for method in AttachmentMethod::ALL {
            let joints = matches!(method, AttachmentMethod::ImpulseJoints | AttachmentMethod::MultibodyJoints);
            let sim_s = if joints && n >= 1000 { seconds.min(1.0) } else { seconds };
            let steps = (sim_s / scene.sim.dt).round() as u64;
            let mut bare = BareLoop::new(scene, method);
            let mut reference = Reference::new(scene, 4);
            let (mut err, mut vmax) = (0.0f64, 0.0f64);
            let mut wall = 0.0;
            for _ in 0..steps {
                let t = Instant::now();
                bare.step();
                wall += t.elapsed().as_secs_f64();
                reference.step();
                let p = bare.load_position();
                let q = reference.load_position();
                let e = (p.x - q.x).hypot(p.y - q.y);
                err = if e.is_finite() { err.max(e) } else { f64::INFINITY };
                vmax = vmax.max(bare.load_speed());
            }
            println!(
                "| {n} | {:?} | {sim_s} s | {err:.2e} m | {vmax:.3} m/s | {:.1} µs |",
                method,
                wall / steps as f64 * 1e6
            );
        }
    }
}
