//! The paper's future work: robots that agree on their direction over a radio, and followers
//! that infer the leaders' intent. Each test asserts a physical or protocol claim.

mod common;

use bevy::math::DVec2;
use bevy::prelude::*;
use cotransport::run::app::Simulation;
use cotransport::scene::{Role, Scene};
use cotransport::sim::control::ControllerSpec;
use cotransport::sim::radio::{BearingSensor, OwnDirection, RadioSpec};
use cotransport::sim::robot::Robot;
use cotransport::sim::telemetry::Summary;

fn valid(scene: &Scene) -> Scene {
    Scene::from_ron_str(&scene.to_ron(), "t.ron").unwrap_or_else(|e| panic!("{e}"))
}

fn run(scene: &Scene, steps: u64) -> (Summary, Vec<(usize, f64, f64)>) {
    let mut sim = Simulation::new(scene);
    sim.run(steps).unwrap();
    let estimates = estimates(&mut sim);
    (sim.finish().unwrap(), estimates)
}

/// Every robot's (index, phi_i, m_i), rad.
fn estimates(sim: &mut Simulation) -> Vec<(usize, f64, f64)> {
    let world = sim.app.world_mut();
    let mut q = world.query::<(&Robot, &OwnDirection, &BearingSensor)>();
    let mut v: Vec<_> = q.iter(world).map(|(r, o, b)| (r.index, o.phi, b.reading)).collect();
    v.sort_by_key(|e| e.0);
    v
}

/// The direction of the mean of the unit vectors of `angles` (rad).
fn circular_mean(angles: impl Iterator<Item = f64>) -> f64 {
    let s: DVec2 = angles.map(DVec2::from_angle).sum();
    s.y.atan2(s.x)
}

fn no_consensus(scene: &Scene) -> Scene {
    let mut s = scene.clone();
    s.radio = None;
    s.consensus = None;
    valid(&s)
}

#[test]
fn on_a_connected_graph_the_estimates_agree_on_the_mean_of_the_measurements() {
    // No noise, no loss, no anchor: the update keeps the average of the x_i (the Laplacian is
    // symmetric), so every x_i tends to the mean of the measurements' unit vectors.
    let scene = common::scene("consensus_5.ron");
    let (s, est) = run(&scene, 30_000);
    let mean = circular_mean(est.iter().map(|e| e.2));
    let worst = est.iter().map(|e| (e.1 - mean).abs()).fold(0.0, f64::max);
    println!("{est:?}\nmean {mean}, worst {worst:e} rad; {s}");
    // The README: every phi_i the mean to 2e-16 rad (rounding); bound 1e-14.
    assert!(worst < 1e-14, "{worst}");
    assert!(s.final_disagreement_deg < 1e-7 && s.agreed_at_s.is_some_and(|t| t < 1.0), "{s}");
    // The team heads along that mean: its error is the mean bias, 8.37 deg for this seed
    // (about bias_deg / sqrt N = 4.5 deg in expectation); the load's heading error is it to
    // 0.01 deg (the layers' residue).
    let mean_bias = (mean - scene.direction_rad()).to_degrees();
    assert!((s.heading_error_final_deg - mean_bias).abs() < 0.01, "{} vs {mean_bias}", s.heading_error_final_deg);
    // The README's table, row "consensus": the mean bias -8.37 deg, agreed within 1 deg at
    // 0.2 s, an internal force of 0.0004 N (each to a unit of its last digit).
    assert!((mean_bias + 8.37).abs() < 0.01, "{mean_bias}");
    assert!(s.agreed_at_s.is_some_and(|t| (t - 0.2).abs() < 0.05), "{s}");
    assert!((s.mean_internal_force_n - 0.0004).abs() < 1e-4, "{s}");
    // Without consensus each robot steers along its own bearing: the team pushes against
    // itself (its internal force is most of its effort) and the load heads off by about the
    // mean bias too.
    let (off, _) = run(&no_consensus(&scene), 30_000);
    println!("no consensus: {off}");
    assert!(off.final_disagreement_deg > 10.0 && off.agreed_at_s.is_none(), "{off}");
    assert!(off.mean_internal_force_n > 0.9 * off.mean_effort_n, "{off}");
    assert!(s.mean_internal_force_n < 0.01 * off.mean_internal_force_n, "{s}");
    assert!((off.heading_error_final_deg - mean_bias).abs() < 2.0, "{} vs {mean_bias}", off.heading_error_final_deg);
    // Row "each its own bearing": disagreement 14.0 deg, heading error -9.30 deg, 0.273 N of
    // internal force, 98 % of the effort.
    assert!((off.final_disagreement_deg - 14.0).abs() < 0.05, "{off}");
    assert!((off.heading_error_final_deg + 9.30).abs() < 0.01, "{off}");
    assert!((off.mean_internal_force_n - 0.273).abs() < 1e-3, "{off}");
    assert!((off.mean_internal_force_n / off.mean_effort_n - 0.98).abs() < 0.005, "{off}");
}

#[test]
fn two_components_agree_each_on_their_own_mean_and_the_team_fights() {
    let mut scene = common::scene("consensus_5.ron");
    scene.radio = Some(RadioSpec {
        rate_hz: 10.0,
        range_m: None,
        graph: Some(vec![(0, 1), (1, 2), (3, 4)]),
        loss: 0.0,
        delay_steps: 0,
    });
    let scene = valid(&scene);
    let (s, est) = run(&scene, 30_000);
    let a = circular_mean(est[..3].iter().map(|e| e.2));
    let b = circular_mean(est[3..].iter().map(|e| e.2));
    for e in &est {
        let own = if e.0 < 3 { a } else { b };
        assert!((e.1 - own).abs() < 1e-9, "robot {} at {} not its component's {own}", e.0, e.1);
    }
    println!("components at {:.4} and {:.4} deg: {s}", a.to_degrees(), b.to_degrees());
    assert!((s.final_disagreement_deg - (a - b).abs().to_degrees()).abs() < 1e-6, "{s}");
    // The README's 6.41 deg.
    assert!((s.final_disagreement_deg - 6.41).abs() < 0.005, "{s}");
    // Two sub-teams pulling 1e1 deg apart spend force against each other, which one team
    // does not.
    let (one, _) = run(&scene_with_graph_connected(&scene), 30_000);
    assert!(s.mean_internal_force_n > 10.0 * one.mean_internal_force_n, "{s} vs {one}");
}

fn scene_with_graph_connected(scene: &Scene) -> Scene {
    let mut s = scene.clone();
    if let Some(r) = &mut s.radio {
        r.graph = Some(vec![(0, 1), (1, 2), (2, 3), (3, 4)]);
    }
    valid(&s)
}

#[test]
fn message_counts_follow_the_rate_the_graph_and_the_loss() {
    // consensus_lossy_20: 40 s at 10 Hz is 400 broadcasts; each robot's copies go to its
    // neighbours within 1 m (the directed links of the starting positions: the team is rigid).
    let scene = common::scene("consensus_lossy_20.ron");
    let theta = scene.load.pose.theta_deg.to_radians();
    let positions: Vec<DVec2> =
        scene.robots.iter().map(|r| DVec2::from_angle(theta).rotate(DVec2::new(r.grip().0, r.grip().1))).collect();
    let links: usize =
        cotransport::sim::radio::neighbours(scene.radio.as_ref().unwrap(), &positions).iter().map(Vec::len).sum();
    let (s, _) = run(&scene, 40_000);
    println!("{links} links; {s}");
    // The README's 400 broadcasts x 140 links = 56,000 messages.
    assert_eq!(links, 140);
    assert_eq!(s.messages_sent, 400 * links as u64);
    // The loss: each copy lost with probability 0.3, independently: 3 sigma of the count.
    let n = s.messages_sent as f64;
    let sigma = (n * 0.3 * 0.7).sqrt();
    assert!((s.messages_lost as f64 - 0.3 * n).abs() < 3.0 * sigma, "{} lost of {n}", s.messages_lost);
    // Every copy not lost is delivered (the last broadcast, at 39.9 s, has landed 5 steps
    // later, well before the end: nothing is in flight).
    assert_eq!(s.messages_delivered + s.messages_lost, s.messages_sent);
    // And it agrees even so: in 2.4 s (the README's figure, to half a radio period), 30.0 %
    // lost (this seed's count, to a tenth of a per cent).
    assert!(s.agreed_at_s.is_some_and(|t| (t - 2.4).abs() <= 0.05) && s.final_disagreement_deg < 1e-3, "{s}");
    assert!((s.messages_lost as f64 / n - 0.300).abs() < 5e-4, "{} lost of {n}", s.messages_lost);
}

#[test]
fn loss_and_delay_slow_the_agreement_down() {
    let base = common::scene("consensus_5.ron");
    let with = |loss: f64, delay: u64| {
        let mut s = base.clone();
        let r = s.radio.as_mut().unwrap();
        r.loss = loss;
        r.delay_steps = delay;
        run(&valid(&s), 30_000).0
    };
    let (clean, lossy, late) = (with(0.0, 0), with(0.3, 0), with(0.0, 5));
    let t = |s: &Summary| s.agreed_at_s.unwrap_or(f64::NAN);
    println!("agreed at: lossless {} s, 30 % loss {} s, 5-step delay {} s", t(&clean), t(&lossy), t(&late));
    for s in [&clean, &lossy, &late] {
        assert!(s.agreed_at_s.is_some() && s.final_disagreement_deg < 1e-3, "{s}");
    }
    // The README's 0.2, 0.5 and 0.4 s, to half a radio period (0.05 s at 10 Hz: the agreement
    // is seen at a tick): each lost message, and each message a tick late (5 ms late misses
    // the tick it was sent at and waits for the next), slows the mixing.
    for (s, readme) in [(&clean, 0.2), (&lossy, 0.5), (&late, 0.4)] {
        assert!((t(s) - readme).abs() <= 0.05, "agreed at {} s against the README's {readme} s", t(s));
    }
    assert!(t(&lossy) > t(&clean), "loss slows it");
    assert!(t(&late) > t(&clean), "a delay slows it");
}

#[test]
fn an_anchor_keeps_each_estimate_biased_toward_its_measurement() {
    // With beta > 0 the fixed point is x = (I (eps L + beta))^-1 beta m: each robot stays
    // between its measurement and the others', the more the larger beta / eps.
    // The README's table: disagreement 0.313 / 1.427 / 2.470 deg and mean internal force
    // 0.0256 / 0.1165 / 0.2028 N at beta 0.02 / 0.1 / 0.19 (0 and 0.0004 N without the
    // anchor), each to a unit of its last digit.
    let base = common::scene("consensus_5.ron");
    let mut last = -1.0;
    for (beta, degrees, newtons) in
        [(0.0, 0.0, 0.0004), (0.02, 0.313, 0.0256), (0.1, 1.427, 0.1165), (0.19, 2.470, 0.2028)]
    {
        let mut s = base.clone();
        s.consensus.as_mut().unwrap().beta = beta;
        let (summary, _) = run(&valid(&s), 30_000);
        println!(
            "beta {beta}: disagreement {} deg, internal {} N",
            summary.final_disagreement_deg, summary.mean_internal_force_n
        );
        assert!(summary.final_disagreement_deg > last, "beta {beta}");
        assert!((summary.final_disagreement_deg - degrees).abs() <= 1e-3, "beta {beta}: {summary}");
        assert!((summary.mean_internal_force_n - newtons).abs() <= 1e-4, "beta {beta}: {summary}");
        last = summary.final_disagreement_deg;
    }
}

#[test]
fn runs_with_a_radio_are_deterministic_across_runs_and_threads() {
    let scene = common::scene("consensus_lossy_20.ron");
    let strip = |s: &Summary| {
        let mut v = serde_json::to_value(s).unwrap();
        for k in ["wall_s", "steps_per_s", "real_time_factor"] {
            v.as_object_mut().unwrap().remove(k);
        }
        v
    };
    let one = cotransport::run::trials::run_trials(&scene, 5_000, 3, 1, 1, None).unwrap();
    let two = cotransport::run::trials::run_trials(&scene, 5_000, 3, 1, 2, None).unwrap();
    for (a, b) in one.summaries.iter().zip(&two.summaries) {
        assert_eq!(strip(a), strip(b));
    }
    // Trials differ: their seeds draw other biases and other losses.
    assert_ne!(one.summaries[0].messages_lost, one.summaries[1].messages_lost);
}

#[test]
fn a_robots_consensus_reads_only_its_own_parts_and_the_medium_alone_carries_data() {
    use cotransport::sim::control::access::check_decentralized;
    use cotransport::sim::radio::{consensus_update, own_bearing, radio_medium, sense_bearing, steer_by_own_direction};
    let scene = common::scene("consensus_5.ron");
    let mut sim = Simulation::new(&scene);
    sim.run(250).unwrap();
    let world = sim.app.world_mut();
    let clocks = cotransport::sim::control::access::the_clock(world).unwrap();
    let (clock, link) = (clocks[0], clocks[1]);
    let command = world.component_id::<cotransport::sim::control::BroadcastCommand>().unwrap();
    assert_eq!(check_decentralized(world, consensus_update, &clocks), Ok(()));
    // Exactly: its bearing sensor, gains and radio period read; its inbox, estimate and
    // transmitter written (the inbox emptied); the clock.
    use cotransport::sim::radio::{ConsensusGains, Inbox, RadioPeriod, RadioTx};
    let (touched, written) = cotransport::sim::control::access::system_access(world, consensus_update);
    let id = |w: &World, c: Option<bevy::ecs::component::ComponentId>| c.unwrap_or_else(|| panic!("registered {w:?}"));
    let reads = [
        id(world, world.component_id::<BearingSensor>()),
        id(world, world.component_id::<ConsensusGains>()),
        id(world, world.component_id::<RadioPeriod>()),
        clock,
        link,
    ];
    let writes = [
        id(world, world.component_id::<Inbox>()),
        id(world, world.component_id::<OwnDirection>()),
        id(world, world.component_id::<RadioTx>()),
    ];
    assert_eq!(touched, reads.iter().chain(&writes).copied().collect());
    assert_eq!(written, writes.iter().copied().collect());
    assert_eq!(check_decentralized(world, steer_by_own_direction, &[]), Ok(()));
    assert_eq!(check_decentralized(world, own_bearing, &[]), Ok(()));
    // The bearing sensor reads the true direction (the environment's), as any sensor reads
    // the world.
    assert_eq!(check_decentralized(world, sense_bearing, &[clock, link, command]), Ok(()));
    // The medium is the one system that is not a robot's own: it touches the radio entity.
    assert!(check_decentralized(world, radio_medium, &clocks).is_err());
    // Change robot 3's measurement and estimate: robot 0's update, with its inbox as it is,
    // does not change; only what the medium carries (its inbox) could change it.
    use bevy::ecs::system::RunSystemOnce;
    let own0 = |world: &mut World| {
        let mut q = world.query::<(&Robot, &OwnDirection)>();
        q.iter(world).find(|r| r.0.index == 0).map(|r| *r.1).unwrap()
    };
    let mut snapshot = world.query::<(&Robot, &cotransport::sim::radio::Inbox)>();
    let inbox0 = snapshot.iter(world).find(|r| r.0.index == 0).unwrap().1.clone();
    let before = own0(world);
    for (r, mut b, mut o) in world.query::<(&Robot, &mut BearingSensor, &mut OwnDirection)>().iter_mut(world) {
        if r.index == 3 {
            b.reading += 1.0;
            o.x = DVec2::new(-1.0, 0.0);
        }
    }
    cotransport::sim::experiment::component_mut::<cotransport::sim::schedule::SimClock>(world).step = 300;
    world.run_system_once(consensus_update).unwrap();
    let after = own0(world);
    let inbox_pull: DVec2 = inbox0.0.iter().map(|x| *x - before.x).sum();
    let expected = before.x + 0.2 * inbox_pull;
    assert!((after.x - expected).length() < 1e-15, "robot 0 moved by its own inbox only");
}

#[test]
fn consensus_and_intent_followers_match_the_exact_reference() {
    // The reference implements the bearings (biases drawn from the same seeded streams), the
    // lossless radio with its delays, the consensus, the intent followers and a SetTarget to
    // the leaders only, again.
    let mut late = common::scene("consensus_5.ron");
    late.radio.as_mut().unwrap().delay_steps = 7;
    let mut own = common::scene("consensus_5.ron");
    own.radio = None;
    own.consensus = None;
    for (name, scene, bound) in [
        ("consensus_5", common::scene("consensus_5.ron"), 4e-6),
        ("delayed", valid(&late), 4e-6),
        ("own bearings", valid(&own), 4e-6),
        ("intent_followers", common::scene("intent_followers.ron"), 4e-6),
    ] {
        // Measured 0.9e-6 to 1.24e-6 m (the f32 rounding of rapier over 30 s), 6.9e-6 rad at
        // most (own bearings: the team turns while its robots disagree); bounds about 3x.
        let (dp, dth) = common::reference_errors(&scene, 30_000);
        println!("{name}: {dp:.3e} m, {dth:.3e} rad");
        assert!(dp < bound && dth < 2e-5, "{name}: {dp} m, {dth} rad");
    }
}

fn followers(scene: &Scene, controller: ControllerSpec) -> Scene {
    let mut s = scene.clone();
    s.controller = controller;
    valid(&s)
}

/// How long after `from_s` the load takes to settle on the leaders' new command: its
/// speed within 1 mm/s of where it ends and its heading within 1 deg of `phi_deg`, to the end
/// (s; `None`: not settled at the end).
fn reached(scene: &Scene, from_s: f64, phi_deg: f64) -> Option<f64> {
    let mut sim = Simulation::new(scene);
    let dt = scene.sim.dt;
    let mut trace = Vec::new();
    for k in 0..scene.duration_steps() {
        sim.step().unwrap();
        let v = sim.load_state().velocity;
        trace.push(((k + 1) as f64 * dt, v.length(), v.y.atan2(v.x).to_degrees()));
    }
    let end = trace.last().unwrap().1;
    let off = |&(_, speed, heading): &(f64, f64, f64)| (speed - end).abs() > 1e-3 || (heading - phi_deg).abs() > 1.0;
    if off(trace.last().unwrap()) {
        return None;
    }
    let last_off = trace.iter().filter(|p| p.0 >= from_s).rev().find(|p| off(p)).map(|p| p.0);
    Some(last_off.map_or(0.0, |t| t - from_s))
}

#[test]
fn intent_followers_converge_to_the_leaders_command_and_help_turn() {
    let scene = common::scene("intent_followers.ron");
    // Their estimates reach the velocity the leaders hold, the command less the leaders'
    // layer lag under the drag (0.1 - 0.1/61 = 0.098361 m/s), 5 s after each command: measured
    // within 1.4e-7 m/s and 2.5e-4 deg (the README's figures), bounds 3e-7 m/s and 5e-4 deg.
    let held = 0.1 - 0.1 / 61.0;
    let mut sim = Simulation::new(&scene);
    sim.run(10_000).unwrap();
    let w = |sim: &mut Simulation| -> Vec<DVec2> {
        let world = sim.app.world_mut();
        let mut q = world.query::<&cotransport::sim::control::intent_follower::IntentEstimate>();
        q.iter(world).map(|e| e.w).collect()
    };
    let worst = |ws: &[DVec2], phi_deg: f64| {
        ws.iter().fold((0.0f64, 0.0f64), |(s, a), e| {
            ((e.length() - held).abs().max(s), (e.y.atan2(e.x) - phi_deg.to_radians()).abs().to_degrees().max(a))
        })
    };
    let first = w(&mut sim);
    sim.run(10_000).unwrap();
    let second = w(&mut sim);
    assert_eq!((first.len(), second.len()), (4, 4), "four followers");
    let (a, b) = (worst(&first, 0.0), worst(&second, 45.0));
    println!("estimates 5 s after each command: {:.3e} m/s, {:.3e} deg; {:.3e} m/s, {:.3e} deg", a.0, a.1, b.0, b.1);
    for (speed, angle) in [a, b] {
        assert!(speed < 3e-7 && angle < 5e-4, "{speed} m/s, {angle} deg");
    }
    // The time the load takes to settle on the new command at 15 s, against passive followers
    // (no force) and force-amplifying ones: the README's 2-leader, 1 kg row (0.54, 9.0, 0.68 and
    // 1.03 s), each to 0.02 s (the settling test looks at every step; two 1 ms steps of margin
    // would do, a tenth of the smallest gap between two of them is taken).
    let ControllerSpec::IntentFollower(cotransport::sim::control::IntentFollowerSpec { leader, .. }) =
        scene.controller.clone()
    else {
        unreachable!()
    };
    let passive = followers(
        &scene,
        ControllerSpec::LeaderFollower(cotransport::sim::control::LeaderFollowerSpec {
            leader: leader.clone(),
            force: 0.0,
            v_min: 0.02,
        }),
    );
    let amplify = followers(
        &scene,
        ControllerSpec::LeaderFollower(cotransport::sim::control::LeaderFollowerSpec {
            leader: leader.clone(),
            force: 0.06,
            v_min: 0.02,
        }),
    );
    let mut plain = scene.clone();
    if let ControllerSpec::IntentFollower(cotransport::sim::control::IntentFollowerSpec { tau, .. }) =
        &mut plain.controller
    {
        *tau = 0.0;
    }
    let plain = valid(&plain);
    let times: Vec<(&str, Option<f64>)> =
        [("intent", &scene), ("intent tau=0", &plain), ("passive", &passive), ("amplifying", &amplify)]
            .into_iter()
            .map(|(n, s)| (n, reached(s, 15.0, 45.0)))
            .collect();
    println!("{times:?}");
    let t = |k: usize| times[k].1.unwrap_or(f64::INFINITY);
    for (k, readme) in [(0, 0.54), (1, 9.0), (2, 0.68), (3, 1.03)] {
        assert!((t(k) - readme).abs() < 0.02, "{}: {} s against the README's {readme} s", times[k].0, t(k));
    }
    assert!(t(0) < t(2), "anticipating followers turn the team faster than passive ones");
    assert!(t(1) > t(2), "followers that only filter their velocity resist the turn");
}

#[test]
fn the_runaway_condition_is_a_validation_error() {
    // n_f (k / eps)(tau - 1/gamma) >= M: 4 x 10 x (tau - 0.5) >= 1.6 kg at tau >= 0.54 s.
    let scene = common::scene("intent_followers.ron");
    let at = |tau: f64| {
        let mut s = scene.clone();
        if let ControllerSpec::IntentFollower(cotransport::sim::control::IntentFollowerSpec { tau: t, .. }) =
            &mut s.controller
        {
            *t = tau;
        }
        Scene::from_ron_str(&s.to_ron(), "t.ron")
    };
    // Turning binds first: sum_f (k/eps)(tau - 1/gamma)|r_f - c|^2 >= I_c at tau >= 0.5345 s.
    assert!(at(0.53).is_ok());
    let e = at(0.537).unwrap_err().to_string();
    assert!(
        e.contains("controller.tau: 0.537 s lets the followers chase their own turning")
            && e.contains("take tau < 0.5345"),
        "{e}"
    );
    assert_eq!(
        at(0.55).unwrap_err().to_string(),
        "t.ron: invalid scene (1 error): controller.tau: 0.55 s lets the followers chase their own motion: n_f (k / eps)(tau - 1/gamma) = 2.0000 kg >= the team's 1.6 kg; take tau < 0.540000 s"
    );
    // Past the guard (a scene built without validation), the followers chase their own
    // motion: their anticipation pushes them to their limits along whatever the load does,
    // and the four of them (0.4 N) take the direction over from the two leaders (0.2 N): the
    // load ends heading 29.6 deg off the command, the team fighting itself with 0.33 N of
    // internal force. Within the guard it holds the leaders' 0.09836 m/s along the command.
    let mut past = scene.clone();
    if let ControllerSpec::IntentFollower(cotransport::sim::control::IntentFollowerSpec { tau, .. }) =
        &mut past.controller
    {
        *tau = 3.0;
    }
    past.events.clear();
    let (wild, _) = run_plain(&past, 30_000);
    let mut within = at(0.53).unwrap();
    within.events.clear();
    let (calm, _) = run_plain(&within, 30_000);
    println!("tau 3 s: {} m/s; tau 0.53 s: {} m/s", wild.final_speed_along_m_s, calm.final_speed_along_m_s);
    assert!(wild.heading_error_final_deg.abs() > 20.0 && wild.mean_internal_force_n > 0.3, "{wild}");
    assert!(calm.heading_error_final_deg.abs() < 1e-3 && calm.mean_internal_force_n < 0.01, "{calm}");
    assert!((calm.final_speed_along_m_s - (0.1 - 0.1 / 61.0)).abs() < 1e-5, "{calm}");
}

fn run_plain(scene: &Scene, steps: u64) -> (Summary, ()) {
    let mut sim = Simulation::new(scene);
    sim.run(steps).unwrap();
    (sim.finish().unwrap(), ())
}

#[test]
fn a_set_target_to_some_robots_reaches_those_only() {
    let mut scene = common::scene("consensus_5.ron");
    scene.bearing = None;
    scene.radio = None;
    scene.consensus = None;
    scene.events = vec![cotransport::sim::events::TimedEvent {
        at: 1.0,
        event: cotransport::sim::events::EventSpec::SetTarget {
            speed: 0.05,
            direction_deg: 90.0,
            robots: Some(vec![1, 3]),
        },
    }];
    let scene = valid(&scene);
    let mut sim = Simulation::new(&scene);
    sim.run(1_001).unwrap();
    let world = sim.app.world_mut();
    let mut q = world.query::<(&Robot, &cotransport::sim::control::TransportTarget)>();
    let mut targets: Vec<(usize, f64)> = q.iter(world).map(|(r, t)| (r.index, t.speed)).collect();
    targets.sort_by_key(|t| t.0);
    assert_eq!(targets, vec![(0, 0.1), (1, 0.05), (2, 0.1), (3, 0.05), (4, 0.1)]);
    // Out of range: a one-line error with its path.
    let mut bad = scene.clone();
    bad.events[0].event =
        cotransport::sim::events::EventSpec::SetTarget { speed: 0.05, direction_deg: 90.0, robots: Some(vec![1, 9]) };
    assert_eq!(
        Scene::from_ron_str(&bad.to_ron(), "t.ron").unwrap_err().to_string(),
        "t.ron: invalid scene (1 error): events[0].event.robots[1]: 9 is out of range (5 robots)"
    );
    let _ = Role::Leader;
}

#[test]
fn radio_and_consensus_errors_name_their_fields() {
    let base = std::fs::read_to_string(format!("{}/scenes/consensus_5.ron", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let e = |from: &str, to: &str| Scene::from_ron_str(&base.replace(from, to), "t.ron").unwrap_err().to_string();
    assert_eq!(
        e("consensus: (eps: 0.2)", "consensus: (eps: 0.3)"),
        "t.ron: invalid scene (1 error): consensus.eps: eps max_degree + beta must be < 1 for the update to stay a convex combination (stable): 0.3 x 4 + 0 = 1.2; take eps < 0.25"
    );
    assert_eq!(
        e("radio: (rate_hz: 10.0, range_m: 1.5)", "radio: (rate_hz: 3.0, graph: [(0, 7)])"),
        "t.ron: invalid scene (2 errors): radio.rate_hz: must make its period a whole number (at least 1) of sim.dt = 0.001 s steps, got 3 Hz (333.333 steps); radio.graph[0]: (0, 7): a robot index is out of range (5 robots)"
    );
    assert_eq!(
        e("    consensus: (eps: 0.2),", ""),
        "t.ron: invalid scene (1 error): radio: nothing to send without consensus"
    );
}

#[test]
fn a_sweep_over_loss_and_team_size_maps_the_time_to_agree() {
    // consensus_lossy_20 with eps 0.07 (stable up to 14 links a robot): more loss, later
    // agreement; more robots on the same outline, more links, sooner.
    let mut scene = common::scene("consensus_lossy_20.ron");
    scene.consensus.as_mut().unwrap().eps = 0.07;
    let grid = vec![
        cotransport::run::sweep::parse_set("radio.loss=0,0.6").unwrap(),
        cotransport::run::sweep::parse_set("robots=10,30").unwrap(),
    ];
    let dir = common::temp_dir("consensus-sweep");
    let options = cotransport::run::sweep::SweepOptions {
        out: dir.clone(),
        steps: Some(12_000),
        threads: 2,
        resume: false,
        shard: None,
        progress: false,
        inject_panic: None,
    };
    cotransport::run::sweep::run_sweep(&scene, grid, &options).unwrap();
    let csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    let mut rows: Vec<Vec<String>> = csv.lines().skip(1).map(cotransport::tools::figures::split_csv_line).collect();
    rows.sort_by_key(|r| r[0].parse::<usize>().unwrap());
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "agreed_at_s").unwrap();
    let t: Vec<f64> = rows.iter().map(|r| r[col].parse().unwrap()).collect();
    println!("agreed at (loss 0: 10, 30 robots; loss 0.6: 10, 30) {t:?}");
    // Measured 2.9, 1.1, 6.8, 1.9 s.
    assert!(t[2] > t[0] && t[3] > t[1], "loss delays it: {t:?}");
    assert!(t[1] < t[0] && t[3] < t[2], "a denser team agrees sooner: {t:?}");
    let written = cotransport::tools::figures::plot_dir(&dir, Default::default()).unwrap();
    assert!(written.iter().any(|p| p.ends_with("sweep_heatmap.svg")));
    let svg = std::fs::read_to_string(dir.join("figures").join("sweep_heatmap.svg")).unwrap();
    assert!(svg.contains("agreed within 1 deg at (s)"), "the heatmap has the agreement times");
    let _ = std::fs::remove_dir_all(&dir);
}
