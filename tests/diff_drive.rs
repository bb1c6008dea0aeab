//! Differential-drive (Pheeno) teams, paper Sec. VI-B: convergence of the heading and speed
//! sliding variables, the load's motion, larger teams, and decentralization.

mod common;

use bevy::ecs::component::ComponentId;
use bevy::prelude::*;
use cotransport::run::app::Simulation;
use cotransport::scene::Scene;
use cotransport::sim::control::heading_speed::{MotorServo, heading_speed_control};
use cotransport::sim::control::{HeadingSpeedGains, SlidingVariables, TransportTarget};
use cotransport::sim::physics::{LoadState, wrap_angle};
use cotransport::sim::robot::{ArmPivot, DiffDrive, Robot, RobotKinematics, WheelTorques};
use cotransport::sim::schedule::SimClock;
use cotransport::sim::sensors::{HeadingSensor, StateEstimate, VelocitySensor, WheelEncoders};
use std::collections::BTreeSet;

/// Runs a scene; returns the summary and every robot's final heading (rad).
fn run(scene: &Scene, steps: u64) -> (cotransport::sim::telemetry::Summary, Vec<f64>) {
    let mut sim = Simulation::new(scene);
    sim.run(steps).unwrap_or_else(|e| panic!("{e}"));
    let world = sim.app.world_mut();
    let headings: Vec<f64> = world.query::<&RobotKinematics>().iter(world).map(|k| k.heading).collect();
    (sim.finish().unwrap(), headings)
}

#[test]
fn paper_pheeno_team_converges_and_carries_the_load_along_phi() {
    let scene = common::scene("paper_pheeno.ron");
    let (s, headings) = run(&scene, scene.duration_steps());
    println!("paper_pheeno: {s:?}");
    let converged = s.converged_at_s.expect("every robot inside its s_H and s_V layers to the end");
    assert!(converged < 5.0, "converged at {converged} s");
    let phi = scene.direction_rad();
    assert!((s.final_speed_along_m_s - 0.1).abs() < 0.005, "speed along phi {} m/s", s.final_speed_along_m_s);
    assert!(s.final_speed_across_m_s.abs() < 0.005, "speed across {} m/s", s.final_speed_across_m_s);
    for (i, h) in headings.iter().enumerate() {
        assert!(wrap_angle(h - phi).abs() < 0.01, "robot {i} heading {h} rad");
    }
    // The robots start facing 0 and turn to phi = 30 degrees while they speed up: until
    // their headings converge (t_c) the load is pushed partly off the line, at most by
    // v_des t_c sin(30 deg); afterwards it moves parallel to the line. With t_c < 0.3 s that
    // is below 1.5 cm.
    let bound = 0.1 * converged.max(0.3) * 0.5;
    assert!(s.max_lateral_drift_m < bound, "lateral drift {} m (bound {bound} m)", s.max_lateral_drift_m);
}

#[test]
fn mixed_headings_converge() {
    let scene = common::scene("pheeno_mixed_headings.ron");
    let (s, headings) = run(&scene, 20_000);
    println!("mixed headings: {s:?}");
    assert!(s.converged_at_s.is_some_and(|t| t < 10.0), "{s:?}");
    assert!((s.final_speed_along_m_s - 0.1).abs() < 0.005, "{s:?}");
    for h in headings {
        assert!(wrap_angle(h - scene.direction_rad()).abs() < 0.01);
    }
}

#[test]
fn fifty_robot_team_converges_and_stays_stable() {
    let scene = common::scene("pheeno_50.ron");
    assert_eq!(scene.robots.len(), 50);
    let mut sim = Simulation::new(&scene);
    let (mut fastest, mut joint_gap): (f64, f64) = (0.0, 0.0);
    for _ in 0..200 {
        sim.run(100).unwrap();
        let load = sim.load_state();
        fastest = fastest.max(load.velocity.length());
        // The arms hold: every robot's centre stays on its pivot under the load.
        let world = sim.app.world_mut();
        for (k, pivot) in world.query::<(&RobotKinematics, &ArmPivot)>().iter(world) {
            joint_gap = joint_gap.max((k.position - load.body_point_to_world(pivot.0)).length());
        }
    }
    let s = sim.finish().unwrap();
    println!("pheeno_50: {s:?}, fastest load speed {fastest} m/s, largest joint gap {joint_gap} m");
    assert!(joint_gap < 1e-3, "the arms' joints open by {joint_gap} m");
    assert!(s.converged_at_s.is_some_and(|t| t < 15.0), "{s:?}");
    assert!((s.final_speed_along_m_s - 0.1).abs() < 0.005, "{s:?}");
    assert!(fastest < 0.2, "no blow-up: fastest load speed {fastest} m/s");
}

#[test]
fn heading_speed_controller_reads_only_its_robots_own_components() {
    let scene = common::scene("paper_pheeno.ron");
    let mut sim = Simulation::new(&scene);
    let world = sim.app.world_mut();
    let (touched, written) = common::system_access(world, heading_speed_control);
    let id = |c: Option<ComponentId>| c.expect("registered");
    let expected: BTreeSet<ComponentId> = [
        id(world.component_id::<StateEstimate>()),
        id(world.component_id::<WheelEncoders>()),
        id(world.component_id::<TransportTarget>()),
        id(world.component_id::<HeadingSpeedGains>()),
        id(world.component_id::<DiffDrive>()),
        id(world.component_id::<WheelTorques>()),
        id(world.component_id::<SlidingVariables>()),
        id(world.component_id::<MotorServo>()),
        // The step length: the controller's own sample period, nobody's state; and the link
        // to the robot's experiment that finds its clock.
        id(world.component_id::<SimClock>()),
        id(world.component_id::<cotransport::sim::experiment::InExperiment>()),
    ]
    .into_iter()
    .collect();
    assert_eq!(touched, expected);
    let writes: BTreeSet<ComponentId> = [
        id(world.component_id::<WheelTorques>()),
        id(world.component_id::<SlidingVariables>()),
        id(world.component_id::<MotorServo>()),
    ]
    .into_iter()
    .collect();
    assert_eq!(written, writes);
    for other in [
        world.component_id::<LoadState>(),
        world.component_id::<VelocitySensor>(),
        world.component_id::<HeadingSensor>(),
        world.component_id::<RobotKinematics>(),
        world.component_id::<Transform>(),
        world.component_id::<Robot>(),
    ] {
        assert!(!touched.contains(&id(other)));
    }
}

#[test]
fn a_push_on_the_load_acts_on_a_differential_drive_team() {
    // The window's push (ExternalDisturbance) acts on the load whatever the team's kind. The
    // robots' tyres hold the team sideways up to their friction, mu g (sum m_i + m_o) =
    // 0.8 x 9.81 x 1.5 = 11.8 N: a 2 N push across the target direction is held (the load
    // moves less than 0.1 mm), a 20 N one slides the team.
    use cotransport::sim::physics::{ExternalDisturbance, Load, LoadFrame};
    let scene = common::scene("paper_pheeno.ron");
    let across = bevy::math::DVec2::from_angle(scene.direction_rad()).perp();
    let mut quiet = Simulation::new(&scene);
    quiet.run(2_100).unwrap();
    let mut sideways = |force: f64| {
        let mut sim = Simulation::new(&scene);
        sim.run(2_000).unwrap();
        let world = sim.app.world_mut();
        let cg = *world.query_filtered::<&LoadFrame, With<Load>>().single(world).unwrap();
        for mut d in world.query_filtered::<&mut ExternalDisturbance, With<Load>>().iter_mut(world) {
            *d = ExternalDisturbance { force: across * force, at_body: cg.cg_in_body };
        }
        sim.run(100).unwrap();
        across.dot(sim.load_state().position - quiet.load_state().position)
    };
    let (held, slid) = (sideways(2.0), sideways(20.0));
    println!("0.1 s pushes across: 2 N moved the load {held:.3e} m, 20 N {slid:.3e} m");
    assert!(held.abs() < 1e-4, "a push below the friction limit is held: {held} m");
    // 20 N less the 11.8 N of friction on 1.5 kg for 0.1 s: about 2.7 cm.
    assert!(slid > 0.01, "a push beyond it slides the team: {slid} m");
}

#[test]
fn convergence_is_judged_on_the_truth_and_settling_on_the_load() {
    // Every Pheeno starts facing phi: with eps_V = v_des = 0.1 m/s, a robot at rest is already
    // "inside" its speed layer, so the paper's convergence is immediate; the load is still far
    // from 0.1 m/s. settled_at_s says when the load does what was asked.
    let mut scene = common::scene("paper_pheeno.ron");
    for r in &mut scene.robots {
        r.heading_deg = Some(scene.target.direction_deg);
    }
    let (s, _) = run(&scene, 10_000);
    println!("headings at phi: {s:?}");
    let converged = s.converged_at_s.expect("inside the layers from the start");
    // The README's 0.001 s: inside from the first step.
    assert!((converged - 0.001).abs() < 1e-9, "converged at {converged} s");
    // The load runs 3.4 % slow (the eps_V layer's offset): outside the 2 % of settling.
    assert!((s.final_speed_along_m_s - 0.0966).abs() < 5e-4, "{s:?}");
    assert_eq!(s.settled_at_s, None, "the load never does what was asked: {s:?}");
}

#[test]
fn a_recorded_slip_is_that_of_its_own_row() {
    // slip_r + slip_l = r (omega_r + omega_l) - 2 u at the row's own state: check it from the
    // same row's wheel speeds, velocity and heading while the robots accelerate.
    let scene = common::scene("paper_pheeno.ron");
    let dir = common::temp_dir("slip-row");
    let mut sim = Simulation::with_output(&scene, &dir).unwrap();
    sim.run(500).unwrap();
    sim.finish().unwrap();
    let table = cotransport::tools::figures::read_csv(&dir.join("robots.csv")).unwrap();
    let col = |n: &str| table.column(n).unwrap().to_vec();
    let (vx, vy, heading, wr, wl, sr, sl) =
        (col("vx"), col("vy"), col("heading"), col("omega_r"), col("omega_l"), col("slip_r"), col("slip_l"));
    let r = 0.016;
    let mut worst: f64 = 0.0;
    for k in 0..vx.len() {
        let forward = heading[k].cos() * vx[k] + heading[k].sin() * vy[k];
        worst = worst.max((sr[k] + sl[k] - (r * (wr[k] + wl[k]) - 2.0 * forward)).abs());
    }
    // Rows carry 9 decimals: 1e-8 m/s of rounding.
    assert!(worst < 1e-8, "slip differs from its row's state by {worst} m/s");
    let _ = std::fs::remove_dir_all(&dir);
}
