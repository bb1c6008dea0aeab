//! Your own controller, without touching the project: offer it under a name to the scene's
//! reader (`CustomLaws`, a value: nothing is registered process-wide), name it in a scene (`controller: Custom(name: "velocity_p", params: {"gain": 2.0, "feedforward": 0.0})`),
//! and run the scene. This one is a velocity-error P law with a feedforward push,
//! `u = gain (v_des d - v) + feedforward d` (`d` the unit vector along `phi`), clamped to
//! the robot's `max_force` in norm.
//!
//! Its system runs in `SimSystems::Control` and reads only one robot's own components (its
//! velocity sensor, the target it was told, its force limit) and writes only its own command;
//! the test at the end proves that access set with the library's own check.
//!
//! `cargo run --release --example custom_controller [SECONDS]`;
//! `cargo test --release --example custom_controller`.

use bevy::math::DVec2;
use bevy::prelude::*;
use cotransport::run::app::Simulation;
use cotransport::scene::{RobotKind, Scene};
use cotransport::sim::control::custom::{CustomController, CustomLaws, Params};
use cotransport::sim::control::{ForceCommand, ForceLimit, TransportTarget, clamp_norm};
use cotransport::sim::schedule::{SimStep, SimSystems};
use cotransport::sim::sensors::VelocitySensor;

/// The law, pure: measured velocity (world, m/s), target, gains (N/(m/s), N) and limit (N)
/// -> force (world, N).
fn velocity_p(velocity: DVec2, target: &TransportTarget, gain: f64, feedforward: f64, limit: f64) -> DVec2 {
    let d = DVec2::from_angle(target.direction);
    clamp_norm(gain * (d * target.speed - velocity) + feedforward * d, limit)
}

/// The system: one robot's own components at a time, nothing else.
#[allow(clippy::type_complexity)]
fn velocity_p_system(
    gain: f64,
    feedforward: f64,
) -> impl FnMut(Query<(&VelocitySensor, &TransportTarget, &ForceLimit, &mut ForceCommand)>) {
    move |mut robots| {
        for (v, target, limit, mut command) in &mut robots {
            command.0 = velocity_p(v.0, target, gain, feedforward, limit.0);
        }
    }
}

/// What the library needs to run it.
struct VelocityP;

impl CustomController for VelocityP {
    fn kind(&self) -> RobotKind {
        RobotKind::PointMass
    }
    fn build(&self, app: &mut App, params: &Params) {
        let gain = params.get("gain").copied().unwrap_or(2.0);
        let feedforward = params.get("feedforward").copied().unwrap_or(0.0);
        app.add_systems(SimStep, velocity_p_system(gain, feedforward).in_set(SimSystems::Control));
    }
    fn check(&self, params: &Params) -> Vec<(String, String)> {
        let mut errors: Vec<(String, String)> = params
            .keys()
            .filter(|k| !matches!(k.as_str(), "gain" | "feedforward"))
            .map(|k| (k.clone(), "unknown parameter (velocity_p has gain and feedforward)".into()))
            .collect();
        if params.get("gain").is_some_and(|g| *g < 0.0) {
            errors.push(("gain".into(), "must be >= 0".into()));
        }
        errors
    }
}

/// The laws this program offers its scenes.
fn laws() -> CustomLaws {
    CustomLaws::new().with("velocity_p", VelocityP)
}

/// The paper's scene with this controller.
fn scene(gain: f64) -> Scene {
    let text = cotransport::scene::DEFAULT_SCENE_RON.replace(
        "controller: SlidingMode(k1: 0.4, k2: 0.4, eps1: 0.01, eps2: 0.01)",
        &format!("controller: Custom(name: \"velocity_p\", params: {{\"gain\": {gain:?}, \"feedforward\": 0.0}})"),
    );
    Scene::parse(&text, "paper_point_mass with velocity_p", None, &laws()).unwrap_or_else(|e| panic!("{e}"))
}

fn main() {
    let seconds: f64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(20.0);
    let scene = scene(2.0);
    let mut sim = Simulation::new(&scene);
    sim.run((seconds / scene.sim.dt).round() as u64).unwrap_or_else(|e| panic!("{e}"));
    print!("{}", sim.finish().unwrap_or_else(|e| panic!("{e}")));
}

#[cfg(test)]
mod tests {
    use super::*;
    use cotransport::sim::control::access::check_decentralized;

    #[test]
    fn its_system_reads_only_its_robots_own_components() {
        let mut sim = Simulation::new(&scene(2.0));
        let world = sim.app.world_mut();
        assert_eq!(check_decentralized(world, velocity_p_system(2.0, 0.0), &[]), Ok(()));
        // The check can fail: a law that peeks at the load is caught.
        let peeking = |_load: Query<&cotransport::sim::physics::LoadState>, _q: Query<&mut ForceCommand>| {};
        let e = check_decentralized(world, peeking, &[]).unwrap_err();
        // (Named when Bevy has its `debug` feature, as with the window; else by its id.)
        let load = world.component_id::<cotransport::sim::physics::LoadState>().unwrap();
        let named = ["cotransport::sim::physics::LoadState".to_string(), format!("component {}", load.index())];
        assert!(named.iter().any(|n| e == format!("touches {n} (held by 1 entities that are not robots)")), "{e}");
    }

    #[test]
    fn it_carries_the_load_at_v_des() {
        // No drag: at v_des the P term vanishes and the load keeps it. 5 robots of gain 2 on
        // 1.5 kg: time constant 1.5 / 10 = 0.15 s once the limit lets go.
        let s = scene(2.0);
        let mut sim = Simulation::new(&s);
        sim.run(20_000).unwrap();
        let summary = sim.finish().unwrap();
        assert_eq!(summary.controller, "velocity_p");
        assert!((summary.final_speed_along_m_s - 0.1).abs() < 1e-6, "{summary}");
        // An unknown parameter and an unknown name are one-line errors.
        let bad = cotransport::scene::DEFAULT_SCENE_RON.replace(
            "controller: SlidingMode(k1: 0.4, k2: 0.4, eps1: 0.01, eps2: 0.01)",
            "controller: Custom(name: \"velocity_p\", params: {\"gian\": 2.0})",
        );
        assert_eq!(
            Scene::parse(&bad, "t.ron", None, &laws()).unwrap_err().to_string(),
            "t.ron: invalid scene (1 error): controller.params.gian: unknown parameter (velocity_p has gain and feedforward)"
        );
        // The laws are a value handed in: a reader not offered velocity_p refuses the scene,
        // and says what it was offered.
        assert_eq!(
            Scene::from_ron_str(&bad, "t.ron").unwrap_err().to_string(),
            "t.ron: invalid scene (1 error): controller.name: no controller is registered as \"velocity_p\" (registered: none)"
        );
        let other = CustomLaws::new().with("another", VelocityP);
        assert_eq!(
            Scene::parse(&bad, "t.ron", None, &other).unwrap_err().to_string(),
            "t.ron: invalid scene (1 error): controller.name: no controller is registered as \"velocity_p\" (registered: another)"
        );
    }

    #[test]
    fn compare_and_sweep_points_keep_the_scenes_custom_laws() {
        // `compare` gives the scene each law and reads it again: its own law stays bound.
        let keys = ["velocity_p".to_string(), "pi".to_string()];
        let scenes = cotransport::run::compare::scenes(&scene(2.0), &keys, Some(100)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(scenes[0].1.controller.key(), "velocity_p");
        assert_eq!(scenes[0].1.custom_laws, laws());
        // A sweep's point is changed through serde and read again: its law stays bound too.
        let grid =
            cotransport::run::sweep::Grid { params: vec![cotransport::run::sweep::parse_set("seed=1,2").unwrap()] };
        let point = grid.scene(&scene(2.0), 1, Some(100)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((point.sim.seed, point.controller.key().as_str()), (2, "velocity_p"));
        let mut sim = Simulation::new(&point);
        sim.run(100).unwrap();
        assert!(sim.finish().unwrap().mean_effort_n > 0.0, "the bound law pushes");
    }
}
