//! The stability analysis (Sec. V) against closed forms, hand-made matrices, an independent
//! computation of `h` through the reaction forces (9)–(15), and the simulation.

mod common;

use bevy::math::DVec2;
use cotransport::run::app::Simulation;
use cotransport::scene::{ControllerSpec, Scene};
use cotransport::sim::control::ForceCommand;
use cotransport::sim::robot::{Attachment, Robot};
use cotransport::tools::analysis::{
    AnalysisOptions, Team, analyze, closed_form_eigenvalues, is_nonsingular_m_matrix, m_a_matrix, minimal_gains,
    p1_inverse, p1_matrix, sym2_eigenvalues,
};
use nalgebra::{Matrix2, Matrix3, Rotation2, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rot(a: f64) -> Matrix2<f64> {
    *Rotation2::new(a).matrix()
}

/// `h_i` (world frame) the paper's way, from robot `i`'s acceleration and force: its reaction
/// force `F_i = u_i - m_i Xdd_i` (1), `Q = Xdd_i - P F_i` (9), `h = M_a^-1 P^-1 Q` (14) with
/// `P = R P1 R^T` (10), `M_a = m_i I + P^-1` (15).
fn h_from_reaction(scene: &Scene, i: usize, theta: f64, xdd: Vector2<f64>, u: Vector2<f64>) -> Vector2<f64> {
    let robot = &scene.robots[i];
    let r = Vector2::new(robot.grip().0, robot.grip().1);
    let (m_o, i_o) = (scene.load.mass, scene.load_inertia());
    let rt = rot(theta);
    let p = rt * p1_matrix(r, m_o, i_o) * rt.transpose();
    let p_inv = p.try_inverse().unwrap();
    let m_a = Matrix2::identity() * robot.mass + p_inv;
    let f = u - xdd * robot.mass;
    let q = xdd - p * f;
    m_a.try_inverse().unwrap() * p_inv * q
}

/// Every robot's acceleration (world frame) from the load-CG form of the rigid-body
/// equations (3), (6), independently of the composite-CG form the analysis uses: unknowns the
/// load CG's acceleration `a_o` and `alpha`, with `Xdd_j = a_o + alpha k x r_j - w^2 r_j`.
fn accelerations(scene: &Scene, theta: f64, omega: f64, forces: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
    let rt = rot(theta);
    let r: Vec<Vector2<f64>> = scene.robots.iter().map(|s| rt * Vector2::new(s.grip().0, s.grip().1)).collect();
    let m: Vec<f64> = scene.robots.iter().map(|s| s.mass).collect();
    let total = scene.load.mass + m.iter().sum::<f64>();
    let s: Vector2<f64> = r.iter().zip(&m).map(|(r, m)| r * *m).sum();
    let j = scene.load_inertia() + r.iter().zip(&m).map(|(r, m)| m * r.norm_squared()).sum::<f64>();
    let a = Matrix3::new(total, 0.0, -s.y, 0.0, total, s.x, -s.y, s.x, j);
    let sum_u: Vector2<f64> = forces.iter().sum();
    let torque: f64 = r.iter().zip(forces).map(|(r, u)| r.x * u.y - r.y * u.x).sum();
    let b = Vector3::new(sum_u.x + omega * omega * s.x, sum_u.y + omega * omega * s.y, torque);
    let x = a.lu().solve(&b).unwrap();
    r.iter().map(|r| Vector2::new(x.x, x.y) + Vector2::new(-r.y, r.x) * x.z - r * omega * omega).collect()
}

/// `h_i*` (target frame) at a state, entirely by the paper's route.
fn h_star_independent(scene: &Scene, i: usize, psi: f64, omega: f64, forces_star: &[[f64; 2]]) -> Vector2<f64> {
    let phi = scene.direction_rad();
    let theta = psi + phi;
    let forces: Vec<Vector2<f64>> = forces_star.iter().map(|f| rot(phi) * Vector2::new(f[0], f[1])).collect();
    let xdd = accelerations(scene, theta, omega, &forces);
    rot(-phi) * h_from_reaction(scene, i, theta, xdd[i], forces[i])
}

#[test]
fn closed_forms_of_p1_and_m_a_on_1000_random_robots() {
    let mut rng = ChaCha8Rng::seed_from_u64(51);
    let mut worst: f64 = 0.0;
    for _ in 0..1000 {
        let r = Vector2::new(rng.random_range(-1.5..1.5), rng.random_range(-1.5..1.5));
        let (m_i, m_o, i_o) = (rng.random_range(0.05..1.0), rng.random_range(0.2..5.0), rng.random_range(0.05..5.0));
        let p1 = p1_matrix(r, m_o, i_o);
        // (22) is [I r^T] M_o^-1 [I; r], and the Sherman–Morrison inverse is its inverse.
        let rhat = nalgebra::Matrix1x2::new(-r.y, r.x);
        let stacked = Matrix2::identity() / m_o + rhat.transpose() * rhat / i_o;
        assert!((p1 - stacked).norm() <= 1e-14 * p1.norm());
        assert!((p1 * p1_inverse(r, m_o, i_o) - Matrix2::identity()).norm() < 1e-12);
        let (p1_cf, ma_cf) = closed_form_eigenvalues(r, m_i, m_o, i_o);
        let p1_ev = sym2_eigenvalues(&p1);
        let ma_ev = sym2_eigenvalues(&m_a_matrix(r, m_i, m_o, i_o));
        for k in 0..2 {
            worst = worst.max(((p1_ev[k] - p1_cf[k]) / p1_cf[k]).abs());
            worst = worst.max(((ma_ev[k] - ma_cf[k]) / ma_cf[k]).abs());
        }
    }
    println!("largest relative difference from (23) / Prop. 5.2 over 1000 robots: {worst:.2e}");
    assert!(worst <= 1e-12, "{worst}");
}

#[test]
fn m_matrix_detection_on_hand_made_e() {
    let good = Matrix2::new(0.3, 0.4, 0.4, 0.3); // spectral radius 0.7
    let bad = Matrix2::new(0.5, 0.6, 0.6, 0.5); // spectral radius 1.1
    let singular = Matrix2::new(0.5, 0.5, 0.5, 0.5); // spectral radius 1
    let diagonal_too_big = Matrix2::new(1.2, 0.0, 0.0, 0.1);
    let asymmetric_good = Matrix2::new(0.0, 2.0, 0.1, 0.0); // spectral radius sqrt(0.2)
    let i = Matrix2::identity();
    assert!(is_nonsingular_m_matrix(&(i - good)));
    assert!(is_nonsingular_m_matrix(&(i - asymmetric_good)));
    assert!(!is_nonsingular_m_matrix(&(i - bad)));
    assert!(!is_nonsingular_m_matrix(&(i - singular)));
    assert!(!is_nonsingular_m_matrix(&(i - diagonal_too_big)));
    // A matrix with a positive off-diagonal entry is not a Z-matrix.
    assert!(!is_nonsingular_m_matrix(&Matrix2::new(1.0, 0.1, 0.0, 1.0)));
    // (51) solves (50): (I - E) k = rho + b, with positive gains.
    let (rho, b) = ([0.2, 0.1], [1e-3, 2e-3]);
    let k = minimal_gains(&good, rho, b).expect("an M-matrix");
    let lhs = (i - good) * Vector2::new(k[0], k[1]);
    assert!((lhs.x - 0.201).abs() < 1e-12 && (lhs.y - 0.102).abs() < 1e-12, "{lhs:?}");
    assert!(k[0] > 0.0 && k[1] > 0.0);
    assert_eq!(minimal_gains(&bad, rho, b), None);
}

#[test]
fn reported_worst_states_attain_the_bounds_and_random_states_stay_below() {
    for name in ["paper_point_mass.ron", "square_4.ron"] {
        let scene = common::scene(name);
        let a = analyze(&scene, &AnalysisOptions::default()).unwrap();
        let h = &a.h_bounds;
        for (state, row, bound) in [(&h.h1_state, 0, h.h1_max_m_s2), (&h.h2_state, 1, h.h2_max_m_s2)] {
            let psi = state.psi_deg.to_radians();
            let got = h_star_independent(&scene, state.robot, psi, state.omega_rad_s, &state.forces_target_frame_n);
            assert!((got[row].abs() - bound).abs() <= 1e-9 * bound, "{name}: {} vs bound {bound}", got[row]);
        }
        // rho1's state: robot i's own force is zero there, the rest is rho1 g11*.
        let s = &h.rho1_state;
        let psi = s.psi_deg.to_radians();
        let got = h_star_independent(&scene, s.robot, psi, s.omega_rad_s, &s.forces_target_frame_n);
        let g = Team::of(&scene).g[s.robot];
        let g11 = (rot(psi) * g * rot(psi).transpose())[(0, 0)];
        assert!((got.x.abs() / g11 - h.rho_n[0]).abs() <= 1e-9 * h.rho_n[0], "{name}: rho1 state");
        // Random states: any orientation, |omega| up to the bound (40), forces anywhere in
        // their discs. None exceeds the bounds; the largest comes within a few % of them.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut largest: f64 = 0.0;
        for _ in 0..5000 {
            let psi = rng.random_range(-3.2..3.2);
            let omega = a.omega_bound.bound_rad_s * rng.random_range(-1.0..1.0f64).cbrt();
            let forces: Vec<[f64; 2]> = scene
                .robots
                .iter()
                .map(|r| {
                    let f = r.max_force.unwrap() * rng.random_range(0.0..1.0f64).sqrt();
                    let dir: f64 = rng.random_range(-3.2..3.2);
                    [f * dir.cos(), f * dir.sin()]
                })
                .collect();
            for i in 0..scene.robots.len() {
                let got = h_star_independent(&scene, i, psi, omega, &forces);
                assert!(got.x.abs() <= h.h1_max_m_s2 * (1.0 + 1e-12), "{name}: {got:?} at psi {psi}");
                assert!(got.y.abs() <= h.h2_max_m_s2 * (1.0 + 1e-12), "{name}: {got:?} at psi {psi}");
                largest = largest.max(got.x.abs() / h.h1_max_m_s2);
            }
        }
        println!("{name}: largest random |h1*| / bound = {largest:.3}");
    }
}

/// The largest ratios simulated / bound over a run: |omega| / (40), |h1*| / h1_max,
/// |h2*| / h2_max, and the two sides of (44) for both rows.
fn simulated_against_bounds(scene: &Scene, steps: u64) -> [f64; 5] {
    let a = analyze(scene, &AnalysisOptions::default()).unwrap();
    let team = Team::of(scene);
    let phi = scene.direction_rad();
    let dt = scene.sim.dt;
    let e = a.e;
    let mut sim = Simulation::new(scene);
    let mut worst = [0.0f64; 5];
    let mut forces = vec![DVec2::ZERO; scene.robots.len()];
    let mut arms = vec![DVec2::ZERO; scene.robots.len()];
    for _ in 0..steps {
        let before = sim.load_state();
        sim.step().unwrap();
        let after = sim.load_state();
        let world = sim.app.world_mut();
        for (robot, command, attachment) in world.query::<(&Robot, &ForceCommand, &Attachment)>().iter(world) {
            forces[robot.index] = command.0;
            arms[robot.index] = attachment.in_body;
        }
        worst[0] = worst[0].max(before.omega.abs() / a.omega_bound.bound_rad_s);
        // The simulated accelerations over the step (rapier integrates v += a dt).
        let a_c = (after.body_velocity - before.body_velocity) / dt;
        let alpha = (after.omega - before.omega) / dt;
        let (theta, w) = (before.theta, before.omega);
        let to_target = rot(-phi);
        for i in 0..forces.len() {
            let q = DVec2::from_angle(theta).rotate(arms[i]);
            let xdd = a_c + alpha * q.perp() - w * w * q;
            let u = Vector2::new(forces[i].x, forces[i].y);
            let h = to_target * h_from_reaction(scene, i, theta, Vector2::new(xdd.x, xdd.y), u);
            worst[1] = worst[1].max(h.x.abs() / a.h_bounds.h1_max_m_s2);
            worst[2] = worst[2].max(h.y.abs() / a.h_bounds.h2_max_m_s2);
            // (44): |(h1* + g12* u2*) / g11*| <= rho1 + eps11 |u1*| + eps12 |u2*|, and row 2.
            let gs = rot(theta - phi) * team.g[i] * rot(theta - phi).transpose();
            let us = to_target * u;
            let lhs1 = ((h.x + gs[(0, 1)] * us.y) / gs[(0, 0)]).abs();
            let rhs1 = a.h_bounds.rho_n[0] + e[0][0] * us.x.abs() + e[0][1] * us.y.abs();
            let lhs2 = ((h.y + gs[(1, 0)] * us.x) / gs[(1, 1)]).abs();
            let rhs2 = a.h_bounds.rho_n[1] + e[1][0] * us.x.abs() + e[1][1] * us.y.abs();
            worst[3] = worst[3].max(lhs1 / rhs1);
            worst[4] = worst[4].max(lhs2 / rhs2);
        }
    }
    worst
}

#[test]
fn simulated_omega_and_h_stay_within_the_bounds() {
    // f32 physics: finite-differenced accelerations carry ~1e-5 m/s^2 of rounding, far below
    // the bounds; the ratios are asserted below 1 with no extra allowance.
    let mut scenes = vec![common::scene("paper_point_mass.ron")];
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    scenes.extend((0..20).map(|_| common::random_scene(&mut rng, 5.0)));
    let mut overall = [0.0f64; 5];
    for (k, scene) in scenes.iter().enumerate() {
        let steps = if k == 0 { 20_000 } else { scene.duration_steps() };
        let worst = simulated_against_bounds(scene, steps);
        for (q, w) in worst.iter().enumerate() {
            assert!(*w < 1.0, "scene {k}: ratio {q} = {w} (omega, h1, h2, (44) row 1, row 2)");
            overall[q] = overall[q].max(*w);
        }
        assert!(worst[1] > 0.0, "scene {k}: h was measured");
    }
    println!(
        "largest simulated/bound over 21 scenes: |omega| {:.2e}, |h1*| {:.3}, |h2*| {:.3}, (44) {:.3} / {:.3}",
        overall[0], overall[1], overall[2], overall[3], overall[4]
    );
    // The README's largest ratios, 0.027, 0.13 and 0.04 (measured 0.0267, 0.134, 0.041), each
    // to half a unit of its last digit.
    for (w, readme, half_digit) in [(overall[0], 0.027, 5e-4), (overall[1], 0.13, 5e-3), (overall[2], 0.04, 5e-3)] {
        assert!((w - readme).abs() <= half_digit, "ratio {w} against the README's {readme}");
    }
}

/// Steps a scene for its duration; returns, for every robot, the largest amount by which its
/// `|s1|` and `|s2|` ever exceeded the (52) envelope `|s(0)| - g0 b t` while outside its
/// boundary layer (<= 0: inside the envelope), m/s, and the summary.
fn envelope_excess(scene: &Scene, g0: f64, b: [f64; 2]) -> ([f64; 2], cotransport::sim::telemetry::Summary) {
    use cotransport::sim::control::SlidingVariables;
    let mut sim = Simulation::new(scene);
    let read = |sim: &mut Simulation| -> Vec<[f64; 2]> {
        let world = sim.app.world_mut();
        let mut v: Vec<(usize, [f64; 2])> =
            world.query::<(&Robot, &SlidingVariables)>().iter(world).map(|(r, s)| (r.index, [s.s1, s.s2])).collect();
        v.sort_by_key(|x| x.0);
        v.into_iter().map(|x| x.1).collect()
    };
    let ControllerSpec::SlidingMode(cotransport::sim::control::SlidingModeGains { eps1, eps2, .. }) = scene.controller
    else {
        unreachable!()
    };
    let mut excess = [f64::NEG_INFINITY; 2];
    sim.step().unwrap();
    let initial = read(&mut sim);
    for k in 1..scene.duration_steps() {
        sim.step().unwrap();
        let t = k as f64 * scene.sim.dt;
        for (s, s0) in read(&mut sim).iter().zip(&initial) {
            for (a, eps) in [(0, eps1), (1, eps2)] {
                if s[a].abs() >= eps {
                    excess[a] = excess[a].max(s[a].abs() - (s0[a].abs() - g0 * b[a] * t));
                }
            }
        }
    }
    (excess, sim.finish().unwrap())
}

#[test]
fn a_lone_robot_at_the_cg_reaches_its_layer_exactly_when_52_says() {
    // One robot at the load's CG: no rotation (every arm is zero), h = 0, E = 0, rho = 0, so
    // (51) asks for k = b, and G = 1 / (m_i + m_o) = g0. The sgn law then decelerates s1 at
    // exactly g0 k: the layer |s1| = eps is reached at (|s1(0)| - eps) / (g0 b), the (52)
    // estimate |s1(0)| / (g0 b) times (1 - eps / |s1(0)|). Measured to within one step.
    let mut scene = common::scene("paper_point_mass.ron");
    scene.robots.truncate(1);
    scene.robots[0].attach = Some((0.0, 0.0));
    scene.load.pose.theta_deg = 10.0;
    let b = 0.05;
    let options = AnalysisOptions { margin: [b, b], ..AnalysisOptions::default() };
    let a = analyze(&scene, &options).unwrap();
    let k = a.minimal_gains_n.expect("E = 0 is an M-matrix");
    assert!((k[0] - b).abs() < 1e-12 && (k[1] - b).abs() < 1e-12, "minimal gains {k:?} = b");
    assert!((a.g0_per_kg - 1.0 / 1.1).abs() < 1e-12, "g0 = 1 / (m_i + m_o): {}", a.g0_per_kg);
    let estimate = a.verdict.minimal_gains_reaching_time_estimate_s;
    assert!((estimate - 0.1 / (a.g0_per_kg * b)).abs() < 1e-9, "(52): |s1(0)| / (g0 b) = {estimate} s");
    scene.controller = ControllerSpec::SlidingMode(cotransport::sim::control::SlidingModeGains {
        k1: k[0],
        k2: k[1],
        eps1: 0.01,
        eps2: 0.01,
    });
    scene.robots[0].max_force = Some(k[0].hypot(k[1]));
    scene.sim.duration = 4.0;
    let mut sim = Simulation::new(&scene);
    sim.run(scene.duration_steps()).unwrap();
    let s = sim.finish().unwrap();
    let reached = s.converged_at_s.expect("inside the layer from then on");
    let predicted = estimate * (1.0 - 0.01 / 0.1);
    println!("lone robot: reached the layer at {reached} s, (52) gives {predicted} s (estimate {estimate} s)");
    assert!((reached - predicted).abs() <= scene.sim.dt, "reached at {reached} s, (52) predicts {predicted} s");
}

#[test]
fn proposed_gains_never_let_s_rise_above_the_envelope_of_52() {
    // Random scenes until six have gains: for some teams I - E is not an M-matrix (a robot far
    // from the others couples its two directions too strongly, eps12 eps21 large), and (51)
    // has no solution; the verdict must say so. With the gains of (51), (52) promises every
    // robot |s(t)| <= |s(0)| - g0 b t while outside its layer: checked at every step until the
    // robots are in their layers. The bound is a worst case (these teams reach their layers
    // within milliseconds, the bound allows minutes), so this checks that |s| never grows; the
    // lone robot above is where (52) is tight.
    let mut rng = ChaCha8Rng::seed_from_u64(52);
    let (mut with_gains, mut without) = (0, 0);
    let b = AnalysisOptions::default().margin;
    for k in 0..40 {
        if with_gains == 6 {
            break;
        }
        let mut scene = common::random_scene(&mut rng, 1.0);
        let a = analyze(&scene, &AnalysisOptions::default()).unwrap();
        let Some(gains) = a.minimal_gains_n else {
            assert!(!a.i_minus_e_is_m_matrix);
            assert!(a.verdict.findings.iter().any(|f| f.contains("not an M-matrix")), "{:?}", a.verdict.findings);
            without += 1;
            continue;
        };
        with_gains += 1;
        let ControllerSpec::SlidingMode(cotransport::sim::control::SlidingModeGains { eps1, eps2, .. }) =
            scene.controller
        else {
            unreachable!()
        };
        scene.controller = ControllerSpec::SlidingMode(cotransport::sim::control::SlidingModeGains {
            k1: gains[0],
            k2: gains[1],
            eps1,
            eps2,
        });
        // A force limit that allows them.
        for r in &mut scene.robots {
            r.max_force = Some(gains[0].hypot(gains[1]) * (1.0 + 1e-9));
        }
        // Gains this high need a step that resolves the boundary layer: the loop gain of the
        // sat law over one step, (k / eps) dt times the team's largest mobility, kept below 0.5.
        let team = Team::of(&scene);
        let reach = team.arms.iter().map(|q| q.norm_squared()).fold(0.0, f64::max);
        let mobility = team.arms.len() as f64 * (1.0 / team.mass + reach / team.inertia);
        scene.sim.dt = (0.5 * eps1.min(eps2) / (gains[0].max(gains[1]) * mobility)).min(1e-3);
        scene.sim.duration = 0.05;
        let (excess, s) = envelope_excess(&scene, a.g0_per_kg, b);
        let t =
            s.inside_layers_since_s.unwrap_or_else(|| panic!("scene {k} with gains {gains:?} never got inside: {s:?}"));
        let estimate = a.verdict.minimal_gains_reaching_time_estimate_s;
        println!(
            "scene {k}: {} robots, gains ({:.3}, {:.3}) N, dt {:.2e} s: inside the boundary layers from {t:.4} s; (52) estimate {estimate:.1} s; largest excess over the envelope ({:.2e}, {:.2e}) m/s",
            scene.robots.len(),
            gains[0],
            gains[1],
            scene.sim.dt,
            excess[0],
            excess[1]
        );
        // f32 velocities carry ~1e-8 m/s of rounding.
        assert!(excess[0] <= 1e-7 && excess[1] <= 1e-7, "scene {k}: |s| rose above the (52) envelope by {excess:?}");
        assert!(t < scene.sim.duration, "scene {k}: the robots reached their layers within the run ({t} s)");
    }
    println!("{with_gains} scenes with gains, {without} where I - E is not an M-matrix");
    assert_eq!(with_gains, 6);
}
