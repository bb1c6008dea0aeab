//! Decentralization: a robot's controller reads only that robot's own sensors, target,
//! gains and limit, and writes only its own command. Proved two ways: by the controller
//! system's declared access, and by perturbing every other entity.

mod common;

use bevy::ecs::component::ComponentId;
use bevy::ecs::system::RunSystemOnce;
use bevy::math::DVec2;
use bevy::prelude::*;
use cotransport::run::app::Simulation;
use cotransport::sim::control::sliding_mode::sliding_mode_control;
use cotransport::sim::control::{
    ForceCommand, ForceLimit, SlidingModeGains, SlidingVariables, TransportTarget, sliding_mode_force,
};
use cotransport::sim::physics::{Load, LoadState};
use cotransport::sim::robot::Robot;
use cotransport::sim::sensors::{HeadingSensor, VelocitySensor};
use std::collections::{BTreeMap, BTreeSet};

/// The ids of the component types a system may touch.
fn ids(names: &[(&str, Option<ComponentId>)]) -> BTreeMap<ComponentId, String> {
    names.iter().map(|(n, id)| (id.unwrap_or_else(|| panic!("{n} is registered")), n.to_string())).collect()
}

#[test]
fn controller_system_accesses_only_its_robots_own_components() {
    let scene = common::scene("paper_point_mass.ron");
    let mut sim = Simulation::new(&scene);
    let world = sim.app.world_mut();
    // Every component and resource (in Bevy 0.19 resources are components too) that the
    // system reads or writes: exactly the robot's own sensor, target, gains, limit and outputs.
    let (touched, written) = common::system_access(world, sliding_mode_control);
    let reads = ids(&[
        ("VelocitySensor", world.component_id::<VelocitySensor>()),
        ("TransportTarget", world.component_id::<TransportTarget>()),
        ("SlidingModeGains", world.component_id::<SlidingModeGains>()),
        ("ForceLimit", world.component_id::<ForceLimit>()),
    ]);
    let writes = ids(&[
        ("ForceCommand", world.component_id::<ForceCommand>()),
        ("SlidingVariables", world.component_id::<SlidingVariables>()),
    ]);
    let name =
        |id: &ComponentId| reads.get(id).or(writes.get(id)).cloned().unwrap_or(format!("other component {id:?}"));
    let expected: BTreeSet<ComponentId> = reads.keys().chain(writes.keys()).copied().collect();
    assert_eq!(touched.iter().map(name).collect::<BTreeSet<_>>(), expected.iter().map(name).collect::<BTreeSet<_>>());
    assert_eq!(written, writes.keys().copied().collect::<BTreeSet<_>>());
    // And what it must not touch is registered (so its absence above means something).
    for id in [
        world.component_id::<LoadState>(),
        world.component_id::<Transform>(),
        world.component_id::<HeadingSensor>(),
        world.component_id::<Robot>(),
    ] {
        assert!(!touched.contains(&id.expect("registered")));
    }
}

#[test]
fn perturbing_every_other_entity_leaves_a_robots_command_unchanged() {
    let scene = common::scene("paper_point_mass.ron");
    let mut sim = Simulation::new(&scene);
    sim.run(150).unwrap(); // mid-transient: every robot has a different, non-zero command
    let world = sim.app.world_mut();
    let commands = |world: &mut World| -> Vec<(usize, DVec2)> {
        let mut q = world.query::<(&Robot, &ForceCommand)>();
        let mut v: Vec<_> = q.iter(world).map(|(r, c)| (r.index, c.0)).collect();
        v.sort_by_key(|x| x.0);
        v
    };
    world.run_system_once(sliding_mode_control).unwrap();
    let before = commands(world);
    let i = 2;
    // Robot i's own inputs, to check the command against the pure law.
    let mut own = world.query::<(&Robot, &VelocitySensor, &TransportTarget, &SlidingModeGains, &ForceLimit)>();
    let (_, v, target, gains, limit) = own.iter(world).find(|r| r.0.index == i).unwrap();
    let expected = sliding_mode_force(v.0, target, gains, limit.0).force;
    assert_eq!(before[i].1, expected);

    // Change everything that is not robot i: the other robots' sensors, targets, gains,
    // limits and variables; the load's state and its rapier components.
    let mut others = world.query::<(
        &Robot,
        &mut VelocitySensor,
        &mut HeadingSensor,
        &mut TransportTarget,
        &mut SlidingModeGains,
        &mut ForceLimit,
        &mut SlidingVariables,
    )>();
    for (robot, mut v, mut h, mut t, mut g, mut l, mut s) in others.iter_mut(world) {
        if robot.index != i {
            v.0 = DVec2::new(-3.0, 7.0) * (robot.index as f64 + 1.0);
            h.0 += 1.0;
            t.speed = 5.0;
            t.direction += 2.0;
            g.k1 *= 3.0;
            g.eps2 *= 0.1;
            l.0 = 42.0;
            s.s1 = 9.0;
        }
    }
    let mut load = world.query_filtered::<(&mut LoadState, &mut Transform), With<Load>>();
    for (mut state, mut transform) in load.iter_mut(world) {
        state.position += DVec2::new(100.0, -50.0);
        state.velocity = DVec2::new(3.0, 3.0);
        state.body_velocity = DVec2::new(3.0, 3.0);
        state.omega = 10.0;
        state.theta += 1.0;
        transform.translation.x += 3.0;
    }
    world.run_system_once(sliding_mode_control).unwrap();
    let after = commands(world);
    assert_eq!(after[i], before[i], "robot {i}'s command must not depend on anything but its own data");
    let changed = (0..after.len()).filter(|&k| k != i && after[k].1 != before[k].1).count();
    assert_eq!(changed, after.len() - 1, "the perturbation does change every other robot's command");
}

/// Runs `system`, changes everything of a differential-drive team that is not robot `i`'s
/// (the others' state estimates, encoders, targets; the load's state), runs it again, and
/// returns how many other robots' wheel torques changed; panics if robot `i`'s did.
fn perturb_diff_drive_but<M>(sim: &mut Simulation, i: usize, system: impl IntoSystem<(), (), M> + Copy) -> usize {
    use cotransport::sim::robot::WheelTorques;
    use cotransport::sim::sensors::{StateEstimate, WheelEncoders};
    let world = sim.app.world_mut();
    let torques = |world: &mut World| -> Vec<(usize, [f64; 2])> {
        let mut q = world.query::<(&Robot, &WheelTorques)>();
        let mut v: Vec<_> = q.iter(world).map(|(r, t)| (r.index, [t.right, t.left])).collect();
        v.sort_by_key(|x| x.0);
        v
    };
    world.run_system_once(system).unwrap();
    let before = torques(world);
    let mut others = world.query::<(&Robot, &mut StateEstimate, &mut WheelEncoders, &mut TransportTarget)>();
    for (robot, mut estimate, mut encoders, mut target) in others.iter_mut(world) {
        if robot.index != i {
            estimate.heading += 1.0 + robot.index as f64;
            estimate.speed = -0.2;
            encoders.0.right += 3.0;
            target.speed = 0.5;
            target.direction += 2.0;
        }
    }
    for mut state in world.query::<&mut LoadState>().iter_mut(world) {
        state.velocity = DVec2::new(3.0, 3.0);
        state.omega = 10.0;
        state.theta += 1.0;
    }
    world.run_system_once(system).unwrap();
    let after = torques(world);
    assert_eq!(after[i], before[i], "robot {i}'s torques depend on its own data only");
    (0..after.len()).filter(|&k| k != i && after[k].1 != before[k].1).count()
}

#[test]
fn perturbing_every_other_pheeno_leaves_each_differential_drive_laws_torques_unchanged() {
    use cotransport::scene::{ControllerSpec, Scene};
    use cotransport::sim::control::heading_speed::heading_speed_control;
    use cotransport::sim::control::heading_speed_pi::heading_speed_pi_control;
    // Mid-transient on the paper's Pheenos (every robot turning toward phi, none saturated
    // alike), the paper's law and the PI law on the same team.
    let scene = common::scene("paper_pheeno.ron");
    let mut sim = Simulation::new(&scene);
    sim.run(300).unwrap();
    assert_eq!(perturb_diff_drive_but(&mut sim, 2, heading_speed_control), 4);
    let mut pi = scene.clone();
    pi.set_controller(ControllerSpec::HeadingSpeedPI(cotransport::sim::control::HeadingSpeedPiGains {
        kp_h: 3.0,
        ki_h: 0.75,
        kp_v: 0.9,
        ki_v: 0.225,
        accel_limit: None,
    }));
    let pi = Scene::from_ron_str(&pi.to_ron(), "pi").unwrap();
    let mut sim = Simulation::new(&pi);
    sim.run(300).unwrap();
    assert_eq!(perturb_diff_drive_but(&mut sim, 2, heading_speed_pi_control), 4);
}

#[test]
fn perturbing_every_other_robot_leaves_an_intent_followers_command_unchanged() {
    use cotransport::sim::control::intent_follower::{IntentEstimate, intent_follower_control};
    let scene = common::scene("intent_followers.ron");
    let mut sim = Simulation::new(&scene);
    sim.run(1_500).unwrap();
    let world = sim.app.world_mut();
    let commands = |world: &mut World| -> Vec<(usize, DVec2)> {
        let mut q = world.query::<(&Robot, &ForceCommand)>();
        let mut v: Vec<_> = q.iter(world).map(|(r, c)| (r.index, c.0)).collect();
        v.sort_by_key(|x| x.0);
        v
    };
    let followers: Vec<usize> = scene
        .robots
        .iter()
        .enumerate()
        .filter(|(_, r)| r.role == cotransport::scene::Role::Follower)
        .map(|(k, _)| k)
        .collect();
    let i = followers[0];
    world.run_system_once(intent_follower_control).unwrap();
    let before = commands(world);
    // Everything that is not follower i: the others' velocity sensors, estimates, limits and
    // targets (leaders have them), the load's state.
    let mut others = world.query::<(&Robot, &mut VelocitySensor, &mut ForceLimit, Option<&mut IntentEstimate>)>();
    for (robot, mut v, mut limit, estimate) in others.iter_mut(world) {
        if robot.index != i {
            v.0 = DVec2::new(0.3, -0.2) * (robot.index as f64 + 1.0);
            limit.0 *= 0.5;
            if let Some(mut e) = estimate {
                *e = IntentEstimate { w: DVec2::new(-0.2, 0.4), v_prev: Some(DVec2::new(0.1, 0.1)), used: None };
            }
        }
    }
    for mut t in world.query::<&mut TransportTarget>().iter_mut(world) {
        t.speed = 0.5;
        t.direction += 1.0;
    }
    for mut state in world.query::<&mut LoadState>().iter_mut(world) {
        state.velocity = DVec2::new(3.0, 3.0);
        state.omega = 10.0;
    }
    world.run_system_once(intent_follower_control).unwrap();
    let after = commands(world);
    assert_eq!(after[i], before[i], "follower {i}'s command depends on its own data only");
    let changed = followers.iter().filter(|&&k| k != i && after[k].1 != before[k].1).count();
    assert_eq!(changed, followers.len() - 1, "the perturbation changes every other follower's command");
}

/// Component types a law's `system` touches that some entity other than a robot carries (the
/// load, the experiment, a resource, a wall) or that no robot carries, less the clock (the
/// sample period and step number: the only shared input a law may read, never write).
fn shared_access(world: &mut World, mut system: bevy::ecs::system::BoxedSystem) -> Vec<String> {
    let (touched, written) = cotransport::sim::control::access::access_of(world, &mut *system);
    let robot = world.component_id::<Robot>().expect("registered");
    // The experiment's clock, and the robot's link to its experiment that finds it: read, never
    // written.
    let clock = cotransport::sim::control::access::the_clock(world).expect("registered");
    let mut shared = Vec::new();
    for id in touched {
        let elsewhere = world.archetypes().iter().any(|a| !a.is_empty() && a.contains(id) && !a.contains(robot));
        let on_robots = world.archetypes().iter().any(|a| !a.is_empty() && a.contains(id) && a.contains(robot));
        let is_clock = clock.contains(&id);
        if (!is_clock && (elsewhere || !on_robots)) || (is_clock && written.contains(&id)) {
            shared.push(world.components().get_info(id).map_or(format!("{id:?}"), |c| c.name().to_string()));
        }
    }
    shared
}

#[test]
fn every_registered_laws_systems_touch_only_their_robots_own_components() {
    use cotransport::scene::{ControllerSpec, Scene};
    use cotransport::sim::control::registry::KEYS;
    use cotransport::sim::robot::RobotKind;
    let point_mass = common::scene("paper_point_mass.ron");
    let pheeno = common::scene("paper_pheeno.ron");
    let with_roles = common::scene("intent_followers.ron");
    let pushers = common::scene("push_box.ron");
    for key in KEYS {
        let spec = ControllerSpec::for_key(key, &point_mass).unwrap();
        let mut scene = match (spec.law().kind(), spec.reads_roles()) {
            (RobotKind::DiffDrive, _) if spec.law().reads_vision() => pushers.clone(),
            (RobotKind::DiffDrive, _) => pheeno.clone(),
            (_, true) => with_roles.clone(),
            _ => point_mass.clone(),
        };
        let spec = ControllerSpec::for_key(key, &scene).unwrap();
        scene.set_controller(spec.clone());
        let scene = Scene::from_ron_str(&scene.to_ron(), key).unwrap_or_else(|e| panic!("{key}: {e}"));
        let mut sim = Simulation::new(&scene);
        sim.run(10).unwrap();
        let systems = spec.law().systems();
        assert!(!systems.is_empty(), "{key} declares its systems");
        for (_, system) in systems {
            let name = system.name().to_string();
            assert_eq!(shared_access(sim.app.world_mut(), system), Vec::<String>::new(), "{key}: {name}");
        }
    }
    // The check sees a law that reads the load, or the command in force, or writes the clock.
    let mut sim = Simulation::new(&point_mass);
    let reads_load = |robots: Query<&mut ForceCommand>, load: Query<&LoadState>| {
        let _ = (robots, load);
    };
    let reads_broadcast = |_: Query<&mut ForceCommand>, _: Single<&cotransport::sim::control::BroadcastCommand>| {};
    let writes_clock = |_: Single<&mut cotransport::sim::schedule::SimClock>| {};
    let reads_a_resource = |_: Query<&mut ForceCommand>, _: Res<Time>| {};
    // A component no entity has (a law whose input nothing provides).
    #[derive(Component)]
    struct Nowhere;
    let reads_nothing_provided = |_: Query<(&Nowhere, &mut ForceCommand)>| {};
    let world = sim.app.world_mut();
    assert_eq!(shared_access(world, Box::new(IntoSystem::into_system(reads_a_resource))).len(), 1);
    assert_eq!(shared_access(world, Box::new(IntoSystem::into_system(reads_nothing_provided))).len(), 1);
    assert_eq!(shared_access(world, Box::new(IntoSystem::into_system(reads_load))).len(), 1);
    assert_eq!(shared_access(world, Box::new(IntoSystem::into_system(reads_broadcast))).len(), 1);
    assert_eq!(shared_access(world, Box::new(IntoSystem::into_system(writes_clock))).len(), 1);
}
