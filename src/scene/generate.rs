//! Scenes made in code: large teams for benchmarks and studies.

use super::{ControllerSpec, LoadSpec, PoseSpec, RobotKind, RobotSpec, Scene, ShapeSpec, SimSettings, TargetSpec};

/// `n` point-mass robots (0.1 kg, 0.1 N) on a square grid 0.2 m apart over a uniform
/// square plate of 0.1 kg per robot, carried at 0.1 m/s along x with the paper's gains. Rows
/// are shifted by up to 8 cm so that the team is not symmetric.
pub fn grid_team(n: usize) -> Scene {
    let side = (n as f64).sqrt().ceil() as usize;
    let size = side as f64 * 0.2;
    let robots = (0..n)
        .map(|k| RobotSpec {
            kind: RobotKind::PointMass,
            attach: Some((
                -size / 2.0 + 0.1 + 0.2 * (k % side) as f64,
                -size / 2.0 + 0.1 + 0.2 * (k / side) as f64 + 0.013 * (k % 7) as f64 - 0.04,
            )),
            start: None,
            mass: 0.1,
            max_force: Some(0.1),
            heading_deg: None,
            drive: None,
            role: Default::default(),
            radius: None,
            grasp: Default::default(),
            breaks_at_n: None,
            grip_sensor: None,
        })
        .collect();
    Scene {
        name: format!("grid_{n}"),
        description: format!("{n} point-mass robots on a grid over a {size} m square plate"),
        sim: SimSettings { dt: 1e-3, duration: 20.0, record_interval: 0.05, seed: 0, world_radius: 1e4 },
        target: TargetSpec { speed: 0.1, direction_deg: 0.0 },
        load: LoadSpec {
            shape: ShapeSpec::Box(size, size),
            mass: 0.1 * n as f64,
            inertia: None,
            pose: PoseSpec::default(),
            drag: None,
            ground_friction: None,
        },
        robots,
        controller: ControllerSpec::SlidingMode(crate::sim::control::SlidingModeGains {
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
        custom_laws: Default::default(),
        consensus: None,
        arena: None,
        goal: None,
        vision: None,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn grid_teams_are_valid_scenes() {
        for n in [1, 10, 1000] {
            let s = super::grid_team(n);
            assert_eq!(s.robots.len(), n);
            super::Scene::from_ron_str(&s.to_ron(), "grid").unwrap();
        }
    }
}
