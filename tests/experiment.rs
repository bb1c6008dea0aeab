//! The hardware experiment in simulation (paper Sec. VII): noisy sensors, a complementary
//! filter, acceleration commands, repeated trials with mean and spread.

mod common;

use cotransport::run::app::Simulation;
use cotransport::run::trials::run_trials;
use cotransport::scene::Scene;

fn experiment() -> Scene {
    common::scene("paper_experiment.ron")
}

#[test]
fn noise_off_matches_the_ideal_differential_drive_run() {
    // Same scene, sensors ideal but still read through the filter, against no sensors at
    // all (the controller reads the truth): the estimate then only lags the truth by the
    // filter's speed blend, and the load's path agrees within 1 mm over the 30 s.
    let mut off = experiment();
    off.sensors.as_mut().unwrap().noise = false;
    let mut ideal = experiment();
    ideal.sensors = None;
    let (mut a, mut b) = (Simulation::new(&off), Simulation::new(&ideal));
    let mut worst: f64 = 0.0;
    for _ in 0..300 {
        a.run(100).unwrap();
        b.run(100).unwrap();
        worst = worst.max((a.load_state().position - b.load_state().position).length());
    }
    println!("noise off vs ideal: largest load position difference {worst:.3e} m over 30 s");
    assert!(worst < 1e-3, "{worst} m");
    assert!((a.load_state().velocity.x - 0.1).abs() < 1e-3);
}

#[test]
fn ten_noisy_trials_keep_their_means_on_target_and_spread_with_time() {
    let scene = experiment();
    let trials = run_trials(&scene, scene.duration_steps(), 10, 2026, 2, None).unwrap();
    let t = &trials.t;
    let after = |s: f64| t.iter().position(|&x| x >= s).unwrap();
    let (i5, i10, i20, end) = (after(5.0), after(10.0), after(20.0), t.len() - 1);
    for ((time, speed), heading) in t.iter().zip(&trials.speed.mean).zip(&trials.heading_deg.mean).skip(i5) {
        assert!((speed - 0.1).abs() < 0.02, "mean speed {speed} m/s at t = {time} s");
        assert!(heading.abs() < 5.0, "mean heading {heading} deg at t = {time} s");
    }
    // Each trial's load wanders off the x axis differently (the robots' heading estimates
    // follow their compasses' wandering errors), and the spread of y grows with time
    // (Fig. 11). Measured with this seed: 4.47, 11.99 and 28.98 mm at 10, 20 and 30 s (the
    // README's 4.5, 12.0 and 29.0 mm, asserted to half a unit of their last digit).
    let (y10, y20, y30) = (trials.y.std[i10], trials.y.std[i20], trials.y.std[end]);
    println!(
        "std of y: {y10:.5} m at 10 s, {y20:.5} m at 20 s, {y30:.5} m at 30 s; final speed {:.4} ± {:.4} m/s, heading {:.3} ± {:.3} deg",
        trials.speed.mean[end], trials.speed.std[end], trials.heading_deg.mean[end], trials.heading_deg.std[end]
    );
    assert!(y20 > 1.5 * y10 && y30 > 1.5 * y20, "spread of y: {y10}, {y20}, {y30} m at 10, 20, 30 s");
    for (y, readme) in [(y10, 4.5e-3), (y20, 12.0e-3), (y30, 29.0e-3)] {
        assert!((y - readme).abs() <= 0.05e-3, "spread of y {y} m against the README's {readme} m");
    }
    // The compass's random walk is what spreads them: without it (the same seeds, every
    // other error as it was) the spread at 30 s is a fraction of it. Measured: 3.08 mm, 0.11
    // of it (the README's 3.1 mm).
    let mut still = scene.clone();
    still.sensors.as_mut().unwrap().compass_walk_deg_per_sqrt_s = 0.0;
    let without = run_trials(&still, still.duration_steps(), 10, 2026, 2, None).unwrap();
    let y30_still = without.y.std[end];
    println!("std of y at 30 s without the compass walk: {y30_still:.5} m ({:.2} of it with)", y30_still / y30);
    // Bound: half of it (measured 0.11).
    assert!(y30_still < 0.5 * y30, "without the walk {y30_still} m, with it {y30} m");
    assert!((y30_still - 3.1e-3).abs() <= 0.05e-3, "without the walk {y30_still} m against the README's 3.1 mm");
}

#[test]
fn trials_average_headings_on_the_circle() {
    // Carried towards 180 deg: each trial's heading is near +180 or -180; their arithmetic mean
    // would be near 0 with a spread near 180 deg. The circular mean is near 180 deg and the
    // spread a few degrees.
    let mut scene = experiment();
    scene.target.direction_deg = 180.0;
    for r in &mut scene.robots {
        r.heading_deg = Some(180.0);
        r.attach = Some((-r.grip().0, r.grip().1));
    }
    let trials = run_trials(&scene, 5_000, 4, 3, 2, None).unwrap();
    let end = trials.t.len() - 1;
    let finals: Vec<f64> = trials.series.iter().map(|s| s.heading_deg[end]).collect();
    let (mean, std) = (trials.heading_deg.mean[end], trials.heading_deg.std[end]);
    println!("final headings {finals:?} deg: circular mean {mean} deg, std {std} deg");
    assert!(finals.iter().any(|h| *h > 0.0) && finals.iter().any(|h| *h < 0.0), "both sides of 180: {finals:?}");
    // Measured: mean -179.92 deg, spread 0.31 deg (an arithmetic mean: about 0, spread 180).
    assert!((mean.abs() - 180.0).abs() < 1.0, "mean heading {mean} deg");
    assert!(std < 1.0, "spread {std} deg");
}

#[test]
fn trials_are_bit_identical_for_one_and_two_threads_and_differ_between_seeds() {
    let scene = experiment();
    let one = run_trials(&scene, 3_000, 3, 7, 1, None).unwrap();
    let two = run_trials(&scene, 3_000, 3, 7, 2, None).unwrap();
    assert_eq!(one.series, two.series);
    assert_eq!(one.y, two.y);
    let other = run_trials(&scene, 3_000, 3, 8, 2, None).unwrap();
    assert_ne!(one.series[0].y, other.series[0].y, "another seed, another run");
    assert_ne!(one.series[0].y, one.series[1].y, "trials of one run differ");
}

#[test]
fn trials_write_their_files() {
    let scene = experiment();
    let dir = common::temp_dir("trials");
    let trials = run_trials(&scene, 1_000, 2, 1, 2, Some(&dir)).unwrap();
    trials.write(&dir, &scene.name, 1).unwrap();
    for k in 0..2 {
        assert!(dir.join(format!("trial_{k:03}")).join("load.csv").is_file());
    }
    let csv = std::fs::read_to_string(dir.join("trials.csv")).unwrap();
    assert_eq!(
        csv.lines().next().unwrap(),
        "t,speed_mean,speed_std,heading_mean,heading_std,x_mean,x_std,y_mean,y_std"
    );
    assert_eq!(csv.lines().count(), 1 + 21, "rows at t = 0, 0.05, ..., 1.0");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["trials"], 2);
    assert_eq!(summary["per_trial"].as_array().unwrap().len(), 2);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_noisy_run_is_judged_on_its_true_state() {
    // 10 s of the noisy experiment: judged on the robots' true headings (the compass's errors
    // keep them outside the 0.01 rad layer), the team never converges. (Judged on their
    // estimates, as before, it was reported converged at 9.979 s; the dwell rule is tested
    // in tests/physics.rs.)
    let scene = experiment();
    let mut sim = Simulation::new(&scene);
    sim.run(10_000).unwrap();
    let s = sim.finish().unwrap();
    println!("10 s of the experiment: {s:?}");
    assert_eq!((s.converged_at_s, s.inside_layers_since_s), (None, None), "{s:?}");
}
