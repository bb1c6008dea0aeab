//! The grasp as a part of the model (`cotransport::sim::grasp`): measured grip forces against
//! Newton's law and the exact reference, compliant grasps against the rigid one and against
//! spring theory, grasps that break, robots that let go and take hold again.

mod common;

use bevy::math::DVec2;
use cotransport::oracle::reference::Reference;
use cotransport::run::app::Simulation;
use cotransport::scene::Scene;
use cotransport::sim::grasp::GripForce;
use cotransport::sim::robot::Robot;

/// Every robot's grip force now, by robot index, N.
fn grips(sim: &mut Simulation) -> Vec<DVec2> {
    let world = sim.app.world_mut();
    let mut rows: Vec<(usize, DVec2)> =
        world.query::<(&Robot, &GripForce)>().iter(world).map(|(r, g)| (r.index, g.0)).collect();
    rows.sort_by_key(|r| r.0);
    rows.into_iter().map(|r| r.1).collect()
}

/// Whether robot `i` holds the load now.
fn held(sim: &mut Simulation, i: usize) -> bool {
    let world = sim.app.world_mut();
    world.query::<(&Robot, &cotransport::sim::grasp::Grasp)>().iter(world).any(|(r, g)| r.index == i && g.held)
}

/// Every robot's true velocity now, by robot index, m/s.
fn velocities(sim: &mut Simulation) -> Vec<DVec2> {
    let world = sim.app.world_mut();
    let mut rows: Vec<(usize, DVec2)> = world
        .query::<(&Robot, &cotransport::sim::robot::RobotKinematics)>()
        .iter(world)
        .map(|(r, k)| (r.index, k.velocity))
        .collect();
    rows.sort_by_key(|r| r.0);
    rows.into_iter().map(|r| r.1).collect()
}

/// The paper's point-mass scene with `edit` applied to its text.
fn paper_with(edit: impl Fn(String) -> String) -> Scene {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/paper_point_mass.ron")).unwrap();
    Scene::from_ron_str(&edit(text), "paper_with.ron").unwrap_or_else(|e| panic!("{e}"))
}

fn replace(text: String, from: &str, to: &str) -> String {
    assert!(text.contains(from), "the scene has no {from}");
    text.replacen(from, to, 1)
}

/// The load's own CG velocity, m/s.
fn load_velocity(sim: &mut Simulation) -> DVec2 {
    sim.load_state().velocity
}

/// Newton's law for the load, step by step: the grip forces, the push and the drag of a step
/// add up to the load's own momentum change over it, `m_o (v_o(t+dt) - v_o(t)) / dt`.
/// Returns the largest residual over `steps` steps, N, and the largest force sum, N.
fn newton_residual(scene: &Scene, steps: u64, push: impl Fn(u64) -> DVec2, drag: f64) -> (f64, f64) {
    let m_o = scene.load.mass;
    let dt = scene.sim.dt;
    let mut sim = Simulation::new(scene);
    let (mut worst, mut largest) = (0.0f64, 0.0f64);
    for k in 0..steps {
        let v0 = load_velocity(&mut sim);
        sim.step().unwrap();
        let v1 = load_velocity(&mut sim);
        let sum: DVec2 = grips(&mut sim).iter().sum::<DVec2>() + push(k) - drag * v0;
        let momentum = m_o * (v1 - v0) / dt;
        worst = worst.max((sum - momentum).length());
        largest = largest.max(sum.length());
    }
    (worst, largest)
}

#[test]
fn grip_forces_add_up_to_the_load_momentum_change_every_step() {
    // The paper's team on a dragged load (2 N s/m) with a push at the load's CG from 0.5 s to
    // 1 s, for 2 s; a rigid team (the compound body), a compliant one (each robot its own
    // body on a spring) and a team of Pheenos (arm joints).
    let with_push = |t: String| {
        let t = replace(
            t,
            "pose: (x: 0.0, y: 0.0, theta_deg: 0.0),",
            "pose: (x: 0.0, y: 0.0, theta_deg: 0.0), drag: Some((linear: 2.0, angular: 0.0)),",
        );
        let t = replace(t, "duration: 120.0", "duration: 2.0");
        replace(
            t,
            "    controller:",
            "    events: [(at: 0.5, event: Push(force: (0.05, -0.02), point: (0.0, 0.0), duration: 0.5))],\n    controller:",
        )
    };
    let push = |k: u64| if (500..1000).contains(&k) { DVec2::new(0.05, -0.02) } else { DVec2::ZERO };
    let rigid = paper_with(with_push);
    let (worst, largest) = newton_residual(&rigid, 2000, push, 2.0);
    // Measured: 6.0e-6 N of forces up to 0.33 N, the rounding of rapier's f32 velocities
    // (half an ulp of 0.1 m/s is 3.7e-9 m/s; over dt = 1 ms, times the body's 1.5 kg,
    // 5.6e-6 N per rounding): a bound of 3e-5 N, 5e-5 of the forces.
    println!("rigid: worst residual {worst:.3e} N of forces up to {largest:.3} N");
    assert!(largest > 0.3, "the forces are real: {largest}");
    assert!(worst < 3e-5, "rigid team: residual {worst:.3e} N");

    let compliant = paper_with(|t| {
        with_push(t).replace("max_force: 0.1)", "max_force: 0.1, grasp: Compliant(stiffness: 400.0, damping: 4.0))")
    });
    let (worst, largest) = newton_residual(&compliant, 2000, push, 2.0);
    println!("compliant: worst residual {worst:.3e} N of forces up to {largest:.3} N");
    assert!(largest > 0.3, "the forces are real: {largest}");
    // Measured 4.2e-6 N (the springs' forces are the grip forces, given to both bodies).
    assert!(worst < 3e-5, "compliant team: residual {worst:.3e} N");

    // Pheenos on their arms' pins (rigid, then compliant): their tyres push their own bodies,
    // the pins the load.
    let pheeno = common::scene("paper_pheeno.ron");
    let (worst, largest) = newton_residual(&pheeno, 2000, |_| DVec2::ZERO, 0.0);
    println!("pheenos: worst residual {worst:.3e} N of forces up to {largest:.3} N");
    // Measured 8.0e-5 N: rapier's joint solver moves each body's f32 velocity 8 times a step (4
    // substeps, each a solve and a relaxation) and each move rounds. A bound of 2e-4 N.
    assert!(largest > 0.05 && worst < 2e-4, "Pheenos: residual {worst:.3e} N of {largest}");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/paper_pheeno.ron")).unwrap();
    let text = text.replace("heading_deg: 0.0)", "heading_deg: 0.0, grasp: Compliant(stiffness: 200.0, damping: 2.0))");
    let soft = Scene::from_ron_str(&text, "soft_pheeno.ron").unwrap();
    let (worst, largest) = newton_residual(&soft, 2000, |_| DVec2::ZERO, 0.0);
    println!("compliant pheenos: worst residual {worst:.3e} N of forces up to {largest:.3} N");
    // Measured 1.7e-5 N (springs at their pins, no joint); a bound of 5e-5 N.
    assert!(largest > 0.05 && worst < 5e-5, "compliant Pheenos: residual {worst:.3e} N of {largest}");
}

#[test]
fn rigid_grip_forces_match_the_exact_reference_over_30_s() {
    // The reference computes each grip force from its own robot's Newton's law over its own
    // RK4 motion (f64), `u_i - m_i (v_i(t+dt) - v_i(t)) / dt`.
    let scene = paper_with(|t| replace(t, "duration: 120.0", "duration: 30.0"));
    let mut sim = Simulation::new(&scene);
    let mut reference = Reference::new(&scene, 4);
    let (mut worst, mut largest, mut when) = (0.0f64, 0.0f64, 0);
    for k in 0..30_000 {
        sim.step().unwrap();
        reference.step();
        for (g, r) in grips(&mut sim).iter().zip(reference.grip_forces()) {
            let e = (g.x - r.x).hypot(g.y - r.y);
            if e > worst {
                (worst, when) = (e, k);
            }
            largest = largest.max(r.norm());
        }
    }
    println!("grip forces against the reference: worst {worst:.3e} N (step {when}) of forces up to {largest:.3} N");
    assert!(largest > 0.05, "the forces are real: {largest}");
    // Measured: 1.07e-6 N, at 0.5 s. Two floors add up there: rapier's f32 velocity rounds by
    // up to half an ulp a step (3.7e-9 m/s at 0.1 m/s: 3.7e-7 N on a 0.1 kg robot's m a over
    // 1 ms), and inside the boundary layer the law's 40 N per m/s turns the 1e-8 m/s the f32
    // run is off the f64 one into 4e-7 N of command. Bound 1.3e-6 N (20 % margin).
    assert!(worst < 1.3e-6, "grip forces {worst:.3e} N from the reference's");
}

/// A square load with one heavy robot at its CG and four at its corners, all pushing along x:
/// no torque, so that the heavy robot's grip force is `-4 u m_0 / M` exactly.
fn one_against_four(heavy: &str, extra: &str) -> Scene {
    let text = format!(
        r#"(
    name: "one_against_four",
    sim: (dt: 0.001, duration: 1.0, record_interval: 0.01, seed: 1),
    target: (speed: 0.1, direction_deg: 0.0),
    load: (shape: Box(1.0, 1.0), mass: 1.0),
    robots: [
        (kind: PointMass, attach: (0.0, 0.0), mass: 100.0, max_force: 0.1{heavy}),
        (kind: PointMass, attach: (0.4, 0.4), mass: 0.1, max_force: 0.1),
        (kind: PointMass, attach: (-0.4, 0.4), mass: 0.1, max_force: 0.1),
        (kind: PointMass, attach: (-0.4, -0.4), mass: 0.1, max_force: 0.1),
        (kind: PointMass, attach: (0.4, -0.4), mass: 0.1, max_force: 0.1),
    ],
    events: [(at: 0.0, event: FailRobot(robot: 0)){extra}],
    controller: ConstantPush(force: 0.1),
)"#
    );
    Scene::from_ron_str(&text, "one_against_four.ron").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn a_stuck_robot_holds_against_what_the_four_push() {
    // Robot 0 (100 kg, its actuator off) holds the load against four robots pushing 0.1 N
    // each along x: its grip force is what they push through the load, -4 u m_0 / M with M
    // the whole body's 101.4 kg (-0.3945 N), and each pusher's is `u - m a` (0.0996 N).
    let scene = one_against_four("", "");
    let mut sim = Simulation::new(&scene);
    let m_total = 101.4;
    for _ in 0..500 {
        sim.step().unwrap();
        let g = grips(&mut sim);
        let expected = -0.4 * 100.0 / m_total;
        // rapier's velocities are f32: each step's velocity rounds by up to half an ulp, so the
        // 100 kg robot's `m a` over 1 ms is known to `100 kg x ulp(v) / 1 ms` (2.3e-5 N at the
        // 2 mm/s it reaches after 0.5 s), besides the f32 mass and forces (2e-6 N): the bound,
        // step by step (measured 1.1e-6 N off at 0.5 s).
        let v = velocities(&mut sim)[0].length() as f32;
        let tolerance = 100.0 * (v.next_up() - v) as f64 / 1e-3 + 2e-6;
        assert!((g[0].x - expected).abs() < tolerance && g[0].y.abs() < 1e-9, "held: {} vs {expected}", g[0]);
        let pushed: DVec2 = g[1..].iter().sum();
        // Newton for the load (1 kg, a = 0.4 / M): the held robot's grip and the pushers'
        // differ by the load's own m_o a.
        assert!((g[0].x + pushed.x - 0.4 / m_total).abs() < tolerance, "{} + {} vs load", g[0], pushed);
    }
}

#[test]
fn compliant_grasps_converge_to_the_rigid_run_as_stiffness_grows() {
    // The paper's team with every grasp a spring of stiffness k (critically damped for the
    // robot on a fixed load, c = 2 sqrt(k m)), over 3 s: the load's path against the rigid
    // run over the first 0.5 s (the team's reaching phase: afterwards the load's rotation, which
    // the law leaves free, makes any two runs drift apart linearly). A spring carrying a force
    // F deflects F / k, and the load lags the rigid one by about that much: the error should
    // fall as 1 / k.
    let steps = 500;
    let path = |scene: &Scene| {
        let mut sim = Simulation::new(scene);
        (0..steps)
            .map(|_| {
                sim.step().unwrap();
                sim.load_state().position
            })
            .collect::<Vec<DVec2>>()
    };
    let short = |t: String| replace(t, "duration: 120.0", "duration: 3.0");
    // The rigid run: the compound body (a team of springs has no joint: the same solver).
    let rigid = path(&paper_with(short));
    let mut errors = Vec::new();
    for k in [1e1f64, 1e2, 1e3, 1e4] {
        let c = 2.0 * (k * 0.1).sqrt();
        let scene = paper_with(|t| {
            short(t)
                .replace("max_force: 0.1)", &format!("max_force: 0.1, grasp: Compliant(stiffness: {k}, damping: {c}))"))
        });
        let err = path(&scene).iter().zip(&rigid).map(|(a, b)| (*a - *b).length()).fold(0.0, f64::max);
        println!("k = {k:e} N/m: largest path error {err:.3e} m");
        errors.push((k, err));
    }
    // The rate: the slope of log(error) against log(k), decade by decade. Measured: -0.58 from
    // 10 to 100 N/m (the spring's period, 0.63 s at 10 N/m, is longer than the 0.3 s reaching:
    // not yet the quasi-static F / k), then -1.01 and -1.02 (F / k). (1e5 N/m, critically
    // damped, is past what 1 ms can step: validation refuses it.)
    let slopes: Vec<f64> = errors.windows(2).map(|w| (w[1].1 / w[0].1).log10() / (w[1].0 / w[0].0).log10()).collect();
    println!("slopes {slopes:?}");
    assert!(slopes[0] < -0.4, "the error falls with k: {errors:?}");
    for &s in &slopes[1..] {
        assert!((-1.1..=-0.9).contains(&s), "quasi-static: k^{s:.2}, expected 1/k: {errors:?}");
    }
}

#[test]
fn a_soft_grasp_oscillates_at_the_spring_frequency() {
    // One robot (0.1 kg) at the CG of a 1 kg load, on an undamped spring of k = 100 N/m,
    // pushing 0.1 N: the relative motion is a spring between two masses, of angular frequency
    // sqrt(k / mu), mu = m m_o / (m + m_o) = 0.0909 kg: 33.17 rad/s, a period of 0.1894 s.
    let text = r#"(
    name: "soft_grasp",
    sim: (dt: 0.001, duration: 2.0, record_interval: 0.01, seed: 1),
    target: (speed: 0.1, direction_deg: 0.0),
    load: (shape: Circle(0.3), mass: 1.0, inertia: Some(0.05)),
    robots: [
        (kind: PointMass, attach: (0.0, 0.0), mass: 0.1, max_force: 0.1, grasp: Compliant(stiffness: 100.0, damping: 0.0)),
    ],
    controller: ConstantPush(force: 0.1),
)"#;
    let scene = Scene::from_ron_str(text, "soft_grasp.ron").unwrap_or_else(|e| panic!("{e}"));
    let mut sim = Simulation::new(&scene);
    let mut force = Vec::new();
    for _ in 0..2000 {
        sim.step().unwrap();
        force.push(grips(&mut sim)[0].x);
    }
    // The grip force swings about its mean u m_o / (m + m_o) = 0.0909 N: its upward
    // crossings of the mean, a period apart.
    let mean = 0.1 / 1.1;
    let ups: Vec<f64> = (1..force.len())
        .filter(|&i| force[i - 1] < mean && force[i] >= mean)
        .map(|i| {
            let f = (mean - force[i - 1]) / (force[i] - force[i - 1]);
            (i as f64 + f) * 1e-3
        })
        .collect();
    assert!(ups.len() >= 8, "crossings: {ups:?}");
    let period = (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64;
    let predicted = 2.0 * std::f64::consts::PI / (100.0f64 / (0.1 * 1.0 / 1.1)).sqrt();
    println!("period {period:.5} s, predicted {predicted:.5} s");
    // The step is symplectic Euler: its oscillation runs at (2 / dt) asin(w dt / 2), faster than
    // the spring's w by about (w dt)^2 / 24 = 4.6e-5: a period of 0.189441 s. Measured: that, to
    // 1e-6 of it; a bound of 1e-5 (a fifth of the effect, so its direction is checked).
    let w = (100.0f64 / (0.1 * 1.0 / 1.1)).sqrt();
    let stepped = 2.0 * std::f64::consts::PI / ((2.0 / 1e-3) * (w * 1e-3 / 2.0).asin());
    assert!(period < predicted, "period {period} s, the spring's {predicted} s");
    assert!(
        (period / stepped - 1.0).abs() < 1e-5,
        "period {period} s, the step's {stepped} s, the spring's {predicted} s"
    );
    // Undamped: the swing keeps its size (the symplectic step neither damps nor pumps it).
    let swing =
        |part: &[f64]| part.iter().cloned().fold(f64::MIN, f64::max) - part.iter().cloned().fold(f64::MAX, f64::min);
    let (first, last) = (swing(&force[..400]), swing(&force[1600..]));
    println!("swing {first:.4} N first, {last:.4} N last");
    assert!(first > 0.15 && (last / first - 1.0).abs() < 1e-3, "{first} then {last}");
}

#[test]
fn a_grasp_breaks_at_its_force_and_the_robot_goes_its_own_way() {
    // Robot 0 (100 kg, off) holds a load that pushes of 0.05 N each, one more every 0.1 s,
    // pull away from it; its grasp breaks at 0.22 N: when the fifth push starts (0.25 N) at
    // 0.5 s, not before.
    let pushes: String = (1..=6)
        .map(|i| {
            format!(", (at: {:.1}, event: Push(force: (0.05, 0.0), point: (0.0, 0.0), duration: 0.9))", i as f64 * 0.1)
        })
        .collect();
    let fails: String = (1..=4).map(|i| format!(", (at: 0.0, event: FailRobot(robot: {i}))")).collect();
    let scene = one_against_four(", breaks_at_n: Some(0.22)", &format!("{fails}{pushes}"));
    let dir = common::temp_dir("grasp-breaks");
    let mut sim = Simulation::with_output(&scene, &dir).unwrap();
    let mut history = Vec::new();
    let mut broke_at = None;
    for k in 0..800u64 {
        sim.step().unwrap();
        history.push(grips(&mut sim)[0]);
        if broke_at.is_none() && !held(&mut sim, 0) {
            broke_at = Some(k);
        }
    }
    // The fifth push acts from step 500 (t = 0.5 s): that step's grip force (the 0.25 N pull less
    // the load's own share) breaks the grasp after it, and the step before held 0.2 N.
    assert_eq!(broke_at, Some(500), "broke at step {broke_at:?}");
    let (last_held, breaking) = (history[499].length(), history[500].length());
    println!("grip {last_held:.5} N, then {breaking:.5} N: broke");
    assert!(last_held < 0.22 && breaking > 0.22 && breaking < 0.25, "{last_held} then {breaking}");
    assert_eq!(history[501], DVec2::ZERO, "free: no grip force");
    // Free, failed, alone: it keeps the velocity it had (no force acts on it), while the load
    // goes on accelerating away.
    let v = velocities(&mut sim)[0];
    for _ in 0..100 {
        sim.step().unwrap();
    }
    let v_later = velocities(&mut sim)[0];
    assert!((v_later - v).length() < 1e-9 && v.length() > 0.0, "free robot {v} then {v_later}");
    let s = sim.finish().unwrap();
    assert_eq!(s.grasps_broken, 1);
    let events = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    let row = events.lines().find(|l| l.contains("GraspBroken")).expect("a GraspBroken row");
    assert!(row.starts_with("0.501,GraspBroken,0,\"force (-0.24"), "{row}");
    assert!(events.lines().filter(|l| l.contains("GraspBroken")).count() == 1, "{events}");
}

#[test]
fn release_then_grasp_restores_the_team() {
    // The paper's team on a dragged load: robot 2 lets go at 3 s and takes hold again at 6 s;
    // the team recovers (every working robot back in its layers) after each.
    let scene = paper_with(|t| {
        let t = replace(t, "duration: 120.0", "duration: 12.0");
        let t = replace(
            t,
            "pose: (x: 0.0, y: 0.0, theta_deg: 0.0),",
            "pose: (x: 0.0, y: 0.0, theta_deg: 0.0), drag: Some((linear: 1.0, angular: 0.1)),",
        );
        replace(
            t,
            "    controller:",
            "    events: [(at: 3.0, event: Release(robot: 2)), (at: 6.0, event: Grasp(robot: 2))],\n    controller:",
        )
    });
    let dir = common::temp_dir("grasp-release");
    let mut sim = Simulation::with_output(&scene, &dir).unwrap();
    let mut during = Vec::new();
    let (mut largest, mut measured, mut steps) = (0.0f64, 0.0f64, 0u64);
    let mut free_speed = DVec2::ZERO;
    let grip_stats = |g: &[DVec2], largest: &mut f64, measured: &mut f64| {
        *largest = g.iter().fold(*largest, |m, f| m.max(f.length()));
        let sum: DVec2 = g.iter().sum();
        *measured += (g.iter().map(|f| f.length()).sum::<f64>() - sum.length()).max(0.0);
    };
    grip_stats(&grips(&mut sim), &mut largest, &mut measured);
    for k in 0..12_000u64 {
        sim.step().unwrap();
        let g = grips(&mut sim);
        grip_stats(&g, &mut largest, &mut measured);
        steps += 1;
        if (3100..5900).contains(&k) {
            during.push(g[2]);
        }
        if k == 5800 {
            free_speed = velocities(&mut sim)[2];
        }
    }
    assert!(during.iter().all(|g| *g == DVec2::ZERO), "a free robot's grip force is zero");
    // Free, its law still drives it on its own sensors: it moves at v_des along phi (30 deg).
    let along = free_speed.dot(DVec2::from_angle(30f64.to_radians()));
    assert!((along - 0.1).abs() < 1e-3, "the free robot moves at {free_speed} m/s");
    let held = grips(&mut sim);
    assert!(held[2].length() > 1e-3, "held again, it carries its share of the drag: {}", held[2]);
    let s = sim.finish().unwrap();
    println!("{:?}", s.events);
    assert_eq!(s.released, 1);
    // The summary's grip figures are those of every step (the final state's grips counted
    // twice: the final observation records it again).
    assert!((s.max_grip_force_n - largest).abs() < 1e-12 && largest > 0.05, "{} vs {largest}", s.max_grip_force_n);
    let last = grips(&mut Simulation::new(&scene)).len();
    assert_eq!(last, 5);
    let mean = measured / (steps + 1) as f64;
    assert!(
        (s.mean_measured_internal_force_n - mean).abs() < 1e-4 * mean + 1e-12,
        "{} vs {mean}",
        s.mean_measured_internal_force_n
    );
    for e in &s.events {
        let at = e.recovered_at_s.unwrap_or_else(|| panic!("{} did not recover", e.event));
        assert!(at < e.time_s + 1.0, "{} recovered at {at} s", e.event);
    }
    assert!((s.final_speed_along_m_s - 0.1).abs() < 1e-3, "{s:?}");
    let events = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    assert!(events.contains("6.000,Grasp,2,\"takes hold at ("), "{events}");
}

#[test]
fn a_grasp_off_the_load_is_refused_and_said_why() {
    // Robot 2 lets go and fails at 1 s, and so drifts on at the speed it had while the team
    // turns the load back (210 degrees); at 12 s its grip is off the load: the Grasp is refused.
    let scene = paper_with(|t| {
        let t = replace(t, "duration: 120.0", "duration: 13.0");
        replace(
            t,
            "    controller:",
            "    events: [(at: 1.0, event: Release(robot: 2)), (at: 1.0, event: FailRobot(robot: 2)), (at: 1.5, event: SetTarget(speed: 0.1, direction_deg: 210.0)), (at: 12.0, event: Grasp(robot: 2))],\n    controller:",
        )
    });
    let dir = common::temp_dir("grasp-refused");
    let mut sim = Simulation::with_output(&scene, &dir).unwrap();
    sim.run(scene.duration_steps()).unwrap();
    sim.finish().unwrap();
    let events = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    let row = events.lines().find(|l| l.contains(",Grasp,")).unwrap();
    assert!(row.starts_with("12.000,Grasp,2,\"refused: its grip at ("), "{row}");
    assert!(row.ends_with("m in the load's frame is not on the load\""), "{row}");
}

#[test]
fn bad_grasps_are_refused_with_the_field_named() {
    for (robot, message) in [
        ("grasp: Compliant(stiffness: -1.0, damping: 4.0)", "robots[0].grasp.stiffness: must be"),
        ("grasp: Compliant(stiffness: 10.0, damping: -4.0)", "robots[0].grasp.damping: must be"),
        ("breaks_at_n: Some(0.0)", "robots[0].breaks_at_n: must be"),
        (
            "grasp: Compliant(stiffness: 100000.0, damping: 200.0)",
            "robots[0].grasp: a spring of 100000 N/m and 200 N s/m on this robot (0.1 kg; 0.0728 kg with the load at its grip) is too stiff for sim.dt = 0.001 s: 2 dt c / mu + dt^2 k / mu = 6.864 must stay below 2",
        ),
        ("grasp: Springy", "Unexpected variant named `Springy` in enum `GraspSpec`"),
        ("grip_sensor: Some((noise_n: -0.1))", "robots[0].grip_sensor.noise_n: must be"),
        ("grip_sensor: Some((bias_n: (1e9, 0.0)))", "robots[0].grip_sensor.bias_n.0: must be"),
    ] {
        let text =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/paper_point_mass.ron")).unwrap();
        let text = text.replacen("max_force: 0.1)", &format!("max_force: 0.1, {robot})"), 1);
        let err = Scene::from_ron_str(&text, "bad.ron").expect_err(robot).to_string();
        assert!(err.contains(message), "{robot}: {err}");
    }
}

#[test]
fn the_grip_sensor_reads_the_grip_force_with_its_bias_and_noise() {
    // Robot 1's sensor: white noise of 0.01 N on each axis and a bias of (0.005, -0.002) N;
    // robot 0's is exact. Over 4000 readings the error's mean is the bias (to 3 standard
    // errors, 4.7e-4 N, on each axis) and its spread the noise (to 5 %).
    use cotransport::sim::grasp::GripForceSensor;
    let scene = paper_with(|t| {
        let t = replace(t, "duration: 120.0", "duration: 5.0");
        replace(
            t,
            "(kind: PointMass, attach: (0.45, 0.6), mass: 0.1, max_force: 0.1)",
            "(kind: PointMass, attach: (0.45, 0.6), mass: 0.1, max_force: 0.1, grip_sensor: Some((noise_n: 0.01, bias_n: (0.005, -0.002))))",
        )
    });
    let readings = |scene: &Scene| {
        let mut sim = Simulation::new(scene);
        let mut out = Vec::new();
        // The sensor reads the grip force as it is measured (the next step senses it).
        for _ in 0..4000 {
            sim.step().unwrap();
            let truth = grips(&mut sim);
            let world = sim.app.world_mut();
            let mut read: Vec<(usize, DVec2)> =
                world.query::<(&Robot, &GripForceSensor)>().iter(world).map(|(r, g)| (r.index, g.reading)).collect();
            read.sort_by_key(|r| r.0);
            out.push((read[0].1 - truth[0], read[1].1 - truth[1]));
        }
        out
    };
    let errors = readings(&scene);
    assert!(errors.iter().all(|e| e.0 == DVec2::ZERO), "robot 0 reads exactly");
    let n = errors.len() as f64;
    let mean = errors.iter().map(|e| e.1).sum::<DVec2>() / n;
    let spread = (errors.iter().map(|e| (e.1 - mean).length_squared()).sum::<f64>() / (2.0 * n)).sqrt();
    println!("mean error {mean} N, spread {spread:.5} N");
    let standard_error = 0.01 / n.sqrt();
    let off = mean - DVec2::new(0.005, -0.002);
    assert!(off.x.abs() < 3.0 * standard_error && off.y.abs() < 3.0 * standard_error, "{mean}");
    assert!((spread / 0.01 - 1.0).abs() < 0.05, "{spread}");
    // Its own stream: the same seed, the same readings; another seed, others.
    assert_eq!(readings(&scene)[..50], errors[..50]);
    let mut reseeded = scene.clone();
    reseeded.sim.seed = 2;
    assert_ne!(readings(&reseeded)[..50], errors[..50]);
}

/// A law that reads its own grip-force sensor (pushes back against what it feels).
fn yield_to_the_grip(
    mut robots: bevy::prelude::Query<(
        &cotransport::sim::grasp::GripForceSensor,
        &mut cotransport::sim::robot::ForceCommand,
    )>,
) {
    for (grip, mut command) in &mut robots {
        command.0 = -grip.reading;
    }
}

/// A law that reads another robot's grip force through the load.
fn feel_the_load(
    loads: bevy::prelude::Query<&cotransport::sim::physics::LoadState>,
    mut robots: bevy::prelude::Query<&mut cotransport::sim::robot::ForceCommand>,
) {
    for mut command in &mut robots {
        command.0 = loads.iter().next().map_or(DVec2::ZERO, |l| l.velocity);
    }
}

#[test]
fn a_law_may_read_its_own_grip_force_sensor() {
    use cotransport::sim::control::access::check_decentralized;
    let scene = common::scene("grasp_release.ron");
    let mut sim = Simulation::new(&scene);
    sim.run(10).unwrap();
    let world = sim.app.world_mut();
    assert_eq!(check_decentralized(world, yield_to_the_grip, &[]), Ok(()));
    let err = check_decentralized(world, feel_the_load, &[]).unwrap_err();
    assert!(err.contains("LoadState") || err.contains("that are not robots"), "{err}");
}

#[test]
fn compliant_grasps_that_let_go_break_and_take_hold_match_the_exact_reference() {
    // grasp_release.ron with every grasp compliant (robot 2 lets go at 4 s and takes hold at
    // 6 s, robot 4's breaks under the shove at 8 s), against the reference's own RK4 of the
    // body and the five springs in f64.
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/grasp_release.ron")).unwrap();
    let text = text.replace("max_force: 0.1),", "max_force: 0.1, grasp: Compliant(stiffness: 400.0, damping: 4.0)),");
    let text = text.replace(
        "max_force: 0.1,\n         breaks_at_n",
        "max_force: 0.1, grasp: Compliant(stiffness: 400.0, damping: 4.0),\n         breaks_at_n",
    );
    let scene = Scene::from_ron_str(&text, "all_compliant.ron").unwrap_or_else(|e| panic!("{e}"));
    assert!(scene.robots.iter().all(|r| r.grasp != cotransport::scene::GraspSpec::Rigid));
    let mut sim = Simulation::new(&scene);
    let mut reference = Reference::new(&scene, 4);
    let (mut position, mut grip, mut largest) = (0.0f64, 0.0f64, 0.0f64);
    let mut freed = None;
    for k in 0..scene.duration_steps() {
        sim.step().unwrap();
        reference.step();
        let p = sim.load_state().position;
        let r = reference.load_position();
        position = position.max((p.x - r.x).hypot(p.y - r.y));
        for (g, r) in grips(&mut sim).iter().zip(reference.grip_forces()) {
            grip = grip.max((g.x - r.x).hypot(g.y - r.y));
            largest = largest.max(r.norm());
        }
        if freed.is_none() && !held(&mut sim, 4) {
            freed = Some(k);
        }
    }
    println!(
        "compliant team against the reference: load {position:.3e} m, grip forces {grip:.3e} N of {largest:.3} N; robot 4 free from step {freed:?}"
    );
    assert!(freed.is_some_and(|k| (8000..8100).contains(&k)), "robot 4 broke at {freed:?}");
    // Measured: 5.2e-5 m and 2.0e-3 N (of 0.147 N). The simulation steps a spring explicitly
    // (the force of a step is that of its start), the reference integrates it continuously: over
    // one step of the shove and the releases a spring's force moves by k v dt, about 2e-3 N at
    // 400 N/m. Bounds with a 50 % margin.
    assert!(position < 8e-5, "load {position:.3e} m off the reference");
    assert!(grip < 3e-3, "grip forces {grip:.3e} N off the reference");
}

#[test]
fn a_release_alone_lets_go() {
    // Robot 2 lets go at 1 s and never takes hold again.
    let scene = paper_with(|t| {
        let t = replace(t, "duration: 120.0", "duration: 2.0");
        replace(t, "    controller:", "    events: [(at: 1.0, event: Release(robot: 2))],\n    controller:")
    });
    let mut sim = Simulation::new(&scene);
    sim.run(scene.duration_steps()).unwrap();
    assert!(!held(&mut sim, 2) && held(&mut sim, 1));
    assert_eq!(sim.finish().unwrap().released, 1);
}

#[test]
fn the_sweep_sets_the_grasps() {
    use cotransport::run::sweep::apply;
    use cotransport::scene::GraspSpec;
    let scene = common::scene("paper_point_mass.ron");
    let soft = apply(&scene, "grasp_stiffness", 100.0).unwrap();
    // From rigid: critically damped for the 0.1 kg robot, 2 sqrt(k m) = 6.32 N s/m.
    let critical = 2.0 * (100.0f64 * 0.1).sqrt();
    assert!(soft.robots.iter().all(|r| r.grasp == GraspSpec::Compliant { stiffness: 100.0, damping: critical }));
    let damped = apply(&soft, "grasp_damping", 0.5).unwrap();
    assert!(damped.robots.iter().all(|r| r.grasp == GraspSpec::Compliant { stiffness: 100.0, damping: 0.5 }));
    // Its damping kept when the stiffness changes again; 0 is rigid.
    assert!(
        apply(&damped, "grasp_stiffness", 30.0)
            .unwrap()
            .robots
            .iter()
            .all(|r| r.grasp == GraspSpec::Compliant { stiffness: 30.0, damping: 0.5 })
    );
    assert!(apply(&damped, "grasp_stiffness", 0.0).unwrap().robots.iter().all(|r| r.grasp == GraspSpec::Rigid));
    assert_eq!(
        apply(&scene, "grasp_damping", 0.5).unwrap_err(),
        "grasp_damping: robots[0]'s grasp is Rigid (give it a Compliant grasp in the scene, or --set grasp_stiffness before grasp_damping)"
    );
    let breakable = apply(&scene, "robots.*.breaks_at_n", 0.3).unwrap();
    assert!(breakable.robots.iter().all(|r| r.breaks_at_n == Some(0.3)));
    let stiffer = apply(&soft, "robots.*.grasp.stiffness", 200.0).unwrap();
    assert!(stiffer.robots.iter().all(|r| r.grasp == GraspSpec::Compliant { stiffness: 200.0, damping: critical }));
    // A swept stiffness changes the run: the load settles later on softer grasps.
    let settled = |s: &Scene| {
        let mut sim = Simulation::new(s);
        sim.run(3000).unwrap();
        sim.finish().unwrap().settled_at_s.unwrap()
    };
    let short = |s: Scene| apply(&s, "duration", 3.0).unwrap();
    let (rigid, soft_at) =
        (settled(&short(scene.clone())), settled(&short(apply(&scene, "grasp_stiffness", 10.0).unwrap())));
    assert!(soft_at > rigid + 0.3, "settled at {rigid} s rigid, {soft_at} s at 10 N/m");
}

#[test]
fn a_pheeno_lets_go_drives_on_and_takes_hold_again() {
    // Pheeno 0 lets go at 2 s (its pin's joint opens) and takes hold again at 4 s where its
    // gripper is; a Pheeno on a fixed arm does the same, its yaw held again at its new heading.
    for arm in ["", ", drive: Some((arm_yaw: false))"] {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/paper_pheeno.ron")).unwrap();
        let text = text.replace("duration: 120.0", "duration: 6.0");
        let text = text.replace("heading_deg: 0.0)", &format!("heading_deg: 0.0{arm})"));
        let text = text.replacen(
            "    controller:",
            "    events: [(at: 2.0, event: Release(robot: 0)), (at: 4.0, event: Grasp(robot: 0))],\n    controller:",
            1,
        );
        let scene = Scene::from_ron_str(&text, "pheeno_release.ron").unwrap_or_else(|e| panic!("{e}"));
        let dir = common::temp_dir("pheeno-release");
        let mut sim = Simulation::with_output(&scene, &dir).unwrap();
        let mut free = Vec::new();
        for k in 0..6000u64 {
            sim.step().unwrap();
            if (2100..3900).contains(&k) {
                free.push(grips(&mut sim)[0]);
                assert!(!held(&mut sim, 0));
            }
        }
        assert!(free.iter().all(|g| *g == DVec2::ZERO));
        assert!(held(&mut sim, 0) && grips(&mut sim)[0].length() > 1e-4, "held again: {}", grips(&mut sim)[0]);
        let s = sim.finish().unwrap();
        assert_eq!(s.released, 1, "{arm}");
        // (A team on fixed arms cannot turn to phi: its speed is no test of the grasp.)
        if arm.is_empty() {
            assert!((s.final_speed_along_m_s - 0.1).abs() < 0.01, "{s:?}");
        }
        let events = std::fs::read_to_string(dir.join("events.csv")).unwrap();
        assert!(events.contains("4.000,Grasp,0,\"takes hold at ("), "{events}");
    }
}
