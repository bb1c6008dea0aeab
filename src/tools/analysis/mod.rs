//! The stability analysis of Sec. V as a computation: for a point-mass scene, the matrices
//! of Props. 5.1–5.2, the angular-speed bound of Lemma 5.3 (40), bounds `rho` on the
//! unknown term `h*` of (43)–(44), the coupling matrix `E` of (44), the M-matrix test and the
//! smallest gains of (51), and a verdict on the scene's own gains.
//!
//! **The dynamics it bounds.** Robot `i` obeys `Xdd_i = h + G u_i` (2) with `G = M_a^-1`,
//! `M_a = m_i I + P^-1` (15), `h = M_a^-1 P^-1 Q` (14). With every robot rigidly attached,
//! `Xdd_i` is a function of the load's orientation, its angular speed `w` and *all* the
//! robots' forces: the team and the load are one rigid body (26), of mass `M` and inertia
//! `I_c` about its composite CG `c`, so with `q_j = R(theta) (r_j - c)`
//!
//! ```text
//! Xdd_i = sum_j T_ij u_j - w^2 q_i,   T_ij u = u / M + (k x q_i) (q_j x u) / I_c
//! h_i   = Xdd_i - G_i u_i            (exactly: (9), (13)-(15) rearranged)
//! ```
//!
//! `h_i` is linear in the forces, so its largest size over every robot's force anywhere in
//! the disc `|u_j| <= max_force_j` is attained in closed form (the support function of a
//! disc: `max c.u = F |c|`); no sign pattern needs to be enumerated or sampled, for any team
//! size. The load's orientation is scanned on a grid and refined around each maximum; the
//! angular speed is taken at the bound (40) (the centripetal term grows with `w^2`).
//!
//! **How E is obtained (44).** Robot `i`'s own force also enters `h_i`, through the other
//! robots' reactions: `h1* + g12* u2* = rest_1 + (T*_ii - G*_i)_11 u1* + (T*_ii)_12 u2*`,
//! where `rest_1` holds the other robots' forces and the centripetal term. So
//! `rho_1 = max rest_1 / g11*`, `eps_11 = max |(T*_ii - G*_i)_11| / g11*`,
//! `eps_12 = max |(T*_ii)_12| / g11*`, and likewise for the second row; maxima over every
//! robot and orientation (`*`: the target frame `I_phi`).

mod report;

use crate::scene::{ControllerSpec, RobotKind, Scene, TeamMass};
use nalgebra::{Matrix2, Vector2};
use serde::Serialize;
use std::fmt;

/// Settings of an analysis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnalysisOptions {
    /// The margin `b = (b1, b2)` of (50)–(52), N.
    pub margin: [f64; 2],
    /// Load orientations scanned before refinement (0: chosen from the team size).
    pub orientations: usize,
}

impl Default for AnalysisOptions {
    fn default() -> Self {
        AnalysisOptions { margin: [1e-3, 1e-3], orientations: 0 }
    }
}

/// Why a scene cannot be analysed.
#[derive(Debug, Clone, PartialEq)]
pub struct AnalysisError(pub String);

impl fmt::Display for AnalysisError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for AnalysisError {}

/// One robot's matrices (Props. 5.1, 5.2).
#[derive(Debug, Clone, Serialize)]
pub struct RobotAnalysis {
    /// Index in the scene.
    pub index: usize,
    /// Attachment point `r_i^B` (load frame, from the load's CG), m.
    pub attach_m: [f64; 2],
    /// `m_i`, kg.
    pub mass_kg: f64,
    /// Largest force, N.
    pub max_force_n: f64,
    /// `P1` of (22), 1/kg, row-major.
    pub p1_per_kg: [[f64; 2]; 2],
    /// Eigenvalues of `P1` computed from its entries, ascending, 1/kg.
    pub p1_eigenvalues_per_kg: [f64; 2],
    /// The closed form (23): `1/m_o`, `1/m_o + |r|^2 / I_o`, 1/kg.
    pub p1_eigenvalues_closed_form_per_kg: [f64; 2],
    /// `M_a = m_i I + P1^-1` (15) in the load frame, kg.
    pub m_a_kg: [[f64; 2]; 2],
    /// Eigenvalues of `M_a` from its entries, ascending, kg.
    pub m_a_eigenvalues_kg: [f64; 2],
    /// Prop. 5.2: `m_i + 1/(1/m_o + |r|^2/I_o)`, `m_i + m_o`, kg.
    pub m_a_eigenvalues_closed_form_kg: [f64; 2],
    /// `G = M_a^-1` (14) in the load frame, 1/kg.
    pub g_per_kg: [[f64; 2]; 2],
    /// Eigenvalues of `G`, ascending, 1/kg.
    pub g_eigenvalues_per_kg: [f64; 2],
    /// `G*` in the target frame at the scene's initial orientation, 1/kg.
    pub g_star_initial_per_kg: [[f64; 2]; 2],
}

/// Lemma 5.3's bound (40) on the load's angular speed.
#[derive(Debug, Clone, Serialize)]
pub struct OmegaBound {
    /// `beta_eta` of (29): `(u1 sum |r_y| + u2 sum |r_x|) / I_c`, 1/s².
    pub beta_eta_per_s2: f64,
    /// `beta_zeta` of (29): `(u1 sum |r_x| + u2 sum |r_y|) / I_c`, 1/s².
    pub beta_zeta_per_s2: f64,
    /// The force components the law can apply, `min(k_a, max_force)` (the weakest robot), N.
    pub force_components_n: [f64; 2],
    /// The scene's initial angular speed `w0`, rad/s (scenes start at rest).
    pub omega0_rad_s: f64,
    /// `sqrt(4 beta_eta + 4 beta_zeta + w0^2)` (40; `2 w_0 = w0^2`), rad/s.
    pub bound_rad_s: f64,
}

/// A state at which a bound is attained.
#[derive(Debug, Clone, Serialize)]
pub struct WorstState {
    /// The bound's value (units of the quantity).
    pub value: f64,
    /// The robot whose `h*` it is.
    pub robot: usize,
    /// Load orientation relative to the target direction `psi = theta - phi`, degrees.
    pub psi_deg: f64,
    /// Load orientation `theta`, degrees.
    pub theta_deg: f64,
    /// Angular speed, rad/s.
    pub omega_rad_s: f64,
    /// Every robot's force in the target frame `(u1*, u2*)`, N (the robot's own force is
    /// zero in a `rho` state: it enters through `E` instead).
    pub forces_target_frame_n: Vec<[f64; 2]>,
}

/// The bounds on `h*` over the reachable states.
#[derive(Debug, Clone, Serialize)]
pub struct HBounds {
    /// How the states were covered.
    pub method: String,
    /// Orientations on the scan grid (each maximum is then refined locally).
    pub orientations: usize,
    /// The angular speed assumed, the bound (40), rad/s.
    pub omega_max_rad_s: f64,
    /// `max |h1*|` over robots and states, every force included, m/s².
    pub h1_max_m_s2: f64,
    /// `max |h2*|`, m/s².
    pub h2_max_m_s2: f64,
    /// `rho = (rho1, rho2)` of (44): the part of `h*` that robot `i`'s force does not move,
    /// divided by `g11*` (resp. `g22*`), N.
    pub rho_n: [f64; 2],
    /// `rho` with `omega = 0`: what the teammates' forces alone contribute, N.
    pub rho_without_rotation_n: [f64; 2],
    /// Where `h1_max` is attained.
    pub h1_state: WorstState,
    /// Where `h2_max` is attained.
    pub h2_state: WorstState,
    /// Where `rho1` is attained.
    pub rho1_state: WorstState,
    /// Where `rho2` is attained.
    pub rho2_state: WorstState,
}

/// What the analysis concludes about the scene's gains.
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    /// The gains the sgn law actually applies: `(k1, k2)` scaled into the weakest robot's
    /// force limit (the law keeps the direction), N.
    pub effective_gains_n: [f64; 2],
    /// The weakest robot's force limit, N.
    pub force_limit_n: f64,
    /// `b` the scene achieves: `(I - E) k_eff - rho` (48)–(49), N. Both positive: (52) holds.
    pub achieved_margin_n: [f64; 2],
    /// Whether the scene's effective gains satisfy (48) and (49).
    pub gains_meet_bounds: bool,
    /// Whether a robot can apply the minimal gains: `|k_min| <= force limit`.
    pub minimal_gains_deliverable: Option<bool>,
    /// Finite-time estimate (52) of reaching the manifolds from rest with the scene's gains,
    /// `|s1(0)| / (g0 b1) = v_des / (g0 b1)` with the achieved `b1`, s (when they meet the bounds).
    pub reaching_time_estimate_s: Option<f64>,
    /// Finite-time estimate (52) with the minimal gains and the margin `b`, s:
    /// `|s1(0)| / (g0 b1) = v_des / (g0 b1)` for a team starting at rest (`s2(0) = 0`).
    pub minimal_gains_reaching_time_estimate_s: f64,
    /// The conclusions, in words.
    pub findings: Vec<String>,
}

/// The analysis of one point-mass scene.
#[derive(Debug, Clone, Serialize)]
pub struct Analysis {
    /// Scene name.
    pub scene: String,
    /// Robots.
    pub robots: usize,
    /// `m_o`, kg.
    pub load_mass_kg: f64,
    /// `I_o`, kg m².
    pub load_inertia_kg_m2: f64,
    /// `M = m_o + sum m_i`, kg.
    pub total_mass_kg: f64,
    /// Composite CG `c` in the load frame, m.
    pub composite_cg_m: [f64; 2],
    /// `I_c` about `c` (26, exact), kg m².
    pub composite_inertia_kg_m2: f64,
    /// `v_des`, m/s.
    pub target_speed_m_s: f64,
    /// `phi`, degrees.
    pub target_direction_deg: f64,
    /// `(k1, k2)`, N.
    pub gains_n: [f64; 2],
    /// `(eps1, eps2)`, m/s.
    pub boundary_layers_m_s: [f64; 2],
    /// `b`, N.
    pub margin_n: [f64; 2],
    /// Initial `psi = theta0 - phi`, degrees.
    pub initial_psi_deg: f64,
    /// Per robot.
    pub per_robot: Vec<RobotAnalysis>,
    /// Largest relative difference between computed and closed-form eigenvalues (P1, M_a).
    pub closed_form_max_rel_error: f64,
    /// `g0`: smallest diagonal entry of `G*` over the team and every orientation
    /// (= the smallest eigenvalue of any `G`), 1/kg.
    pub g0_per_kg: f64,
    /// Smallest diagonal entry of `G*` over the team at the initial orientation, 1/kg.
    pub g0_initial_per_kg: f64,
    /// Lemma 5.3.
    pub omega_bound: OmegaBound,
    /// Bounds on `h*` and `rho` of (44).
    pub h_bounds: HBounds,
    /// `E` of (44), row-major.
    pub e: [[f64; 2]; 2],
    /// Whether `I - E` is a nonsingular M-matrix.
    pub i_minus_e_is_m_matrix: bool,
    /// `k = (I - E)^-1 (rho + b)` (51), N; `None` when `I - E` is not an M-matrix.
    pub minimal_gains_n: Option<[f64; 2]>,
    /// The verdict on the scene's gains.
    pub verdict: Verdict,
}

/// Eigenvalues of a symmetric 2x2 matrix, ascending, without cancellation: the larger from
/// the quadratic formula, the smaller as `det / larger` (both positive here).
pub fn sym2_eigenvalues(m: &Matrix2<f64>) -> [f64; 2] {
    let (a, b, d) = (m[(0, 0)], 0.5 * (m[(0, 1)] + m[(1, 0)]), m[(1, 1)]);
    let half_trace = 0.5 * (a + d);
    let disc = (0.5 * (a - d)).hypot(b);
    let big = half_trace + disc;
    let small = if big > 0.0 { (a * d - b * b) / big } else { half_trace - disc };
    [small.min(big), small.max(big)]
}

/// `P1` of (22): `[I r^T] M_o^-1 [I; r]` for an attachment point `r` (load frame, m).
pub fn p1_matrix(r: Vector2<f64>, m_o: f64, i_o: f64) -> Matrix2<f64> {
    Matrix2::new(1.0 / m_o + r.y * r.y / i_o, -r.x * r.y / i_o, -r.x * r.y / i_o, 1.0 / m_o + r.x * r.x / i_o)
}

/// `P1^-1`, by Sherman–Morrison on `P1 = I/m_o + w w^T / I_o`, `w = (-r_y, r_x)`: exact and
/// well conditioned for any `|r|`, kg.
pub fn p1_inverse(r: Vector2<f64>, m_o: f64, i_o: f64) -> Matrix2<f64> {
    let w = Vector2::new(-r.y, r.x);
    Matrix2::identity() * m_o - w * w.transpose() * (m_o * m_o / (i_o + m_o * w.norm_squared()))
}

/// `M_a = m_i I + P^-1` (15), in the load frame, kg.
pub fn m_a_matrix(r: Vector2<f64>, m_i: f64, m_o: f64, i_o: f64) -> Matrix2<f64> {
    Matrix2::identity() * m_i + p1_inverse(r, m_o, i_o)
}

/// The closed forms (23) and Prop. 5.2: eigenvalues of `P1` and `M_a`, ascending.
pub fn closed_form_eigenvalues(r: Vector2<f64>, m_i: f64, m_o: f64, i_o: f64) -> ([f64; 2], [f64; 2]) {
    let l1 = 1.0 / m_o;
    let l2 = 1.0 / m_o + r.norm_squared() / i_o;
    ([l1, l2], [m_i + 1.0 / l2, m_i + 1.0 / l1])
}

/// Whether `a` is a nonsingular M-matrix: a Z-matrix (off-diagonal entries <= 0) whose
/// leading principal minors are all positive (equivalently, for `I - E` with `E >= 0`,
/// the spectral radius of `E` is below 1, and `(I - E)^-1 >= 0` entrywise).
pub fn is_nonsingular_m_matrix(a: &Matrix2<f64>) -> bool {
    a[(0, 1)] <= 0.0 && a[(1, 0)] <= 0.0 && a[(0, 0)] > 0.0 && a.determinant() > 0.0
}

/// `(I - E)^-1 (rho + b)` (51), N.
pub fn minimal_gains(e: &Matrix2<f64>, rho: [f64; 2], b: [f64; 2]) -> Option<[f64; 2]> {
    let a = Matrix2::identity() - e;
    if !is_nonsingular_m_matrix(&a) {
        return None;
    }
    let k = a.try_inverse()? * Vector2::new(rho[0] + b[0], rho[1] + b[1]);
    Some([k.x, k.y])
}

fn rot(a: f64) -> Matrix2<f64> {
    let (s, c) = a.sin_cos();
    Matrix2::new(c, -s, s, c)
}

fn rows(m: &Matrix2<f64>) -> [[f64; 2]; 2] {
    [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]]
}

/// The rigid team, ready to be evaluated at any orientation.
#[derive(Debug, Clone)]
pub struct Team {
    /// `M`, kg.
    pub mass: f64,
    /// `I_c`, kg m².
    pub inertia: f64,
    /// `c`, load frame, m.
    pub cg: Vector2<f64>,
    /// `r_j - c`, load frame, m.
    pub arms: Vec<Vector2<f64>>,
    /// `r_j`, load frame, m.
    pub attach: Vec<Vector2<f64>>,
    /// `m_j`, kg.
    pub masses: Vec<f64>,
    /// Force limits, N.
    pub max_force: Vec<f64>,
    /// `G_j` in the load frame, 1/kg.
    pub g: Vec<Matrix2<f64>>,
    /// `m_o`, kg.
    pub load_mass: f64,
    /// `I_o`, kg m².
    pub load_inertia: f64,
}

impl Team {
    /// The team of a point-mass scene.
    pub fn of(scene: &Scene) -> Team {
        let team = TeamMass::of(scene);
        let (m_o, i_o) = (team.load_mass, team.load_inertia);
        let attach: Vec<Vector2<f64>> = scene
            .robots
            .iter()
            .map(|r| {
                let (x, y) = r.grip();
                Vector2::new(x, y)
            })
            .collect();
        let masses: Vec<f64> = scene.robots.iter().map(|r| r.mass).collect();
        let (mass, inertia) = (team.mass, team.inertia);
        let cg = Vector2::new(team.cg.x, team.cg.y);
        let g = attach
            .iter()
            .zip(&masses)
            .map(|(r, m)| m_a_matrix(*r, *m, m_o, i_o).try_inverse().expect("M_a is positive definite (Prop. 5.2)"))
            .collect();
        Team {
            mass,
            inertia,
            cg,
            arms: team.arms.iter().map(|q| Vector2::new(q.x, q.y)).collect(),
            attach,
            masses,
            max_force: scene.robots.iter().map(|r| r.max_force_n()).collect(),
            g,
            load_mass: m_o,
            load_inertia: i_o,
        }
    }
}

/// Maxima at one orientation: for each quantity, its value and the robot attaining it.
#[derive(Debug, Clone, Copy)]
struct AtOrientation {
    /// h1max, h2max, rho1, rho2, e11, e12, e21, e22.
    value: [f64; 8],
    robot: [usize; 8],
}

const QUANTITIES: usize = 8;

fn evaluate(team: &Team, psi: f64, omega_max: f64) -> AtOrientation {
    let r = rot(psi);
    let (m, ic) = (team.mass, team.inertia);
    let q: Vec<Vector2<f64>> = team.arms.iter().map(|a| r * a).collect();
    // n_j = (q_jy, -q_jx): row 1 of T_ij is e1/M + (q_iy/I_c) n_j, row 2 is e2/M - (q_ix/I_c) n_j.
    let mut out = AtOrientation { value: [f64::NEG_INFINITY; QUANTITIES], robot: [0; QUANTITIES] };
    let w2 = omega_max * omega_max;
    for (i, qi) in q.iter().enumerate() {
        let (a1, a2) = (qi.y / ic, -qi.x / ic);
        let (mut rest1, mut rest2) = (w2 * qi.x.abs(), w2 * qi.y.abs());
        for (j, qj) in q.iter().enumerate() {
            if j == i {
                continue;
            }
            let f = team.max_force[j];
            rest1 += f * (1.0 / m + a1 * qj.y).hypot(-a1 * qj.x);
            rest2 += f * (a2 * qj.y).hypot(1.0 / m - a2 * qj.x);
        }
        let gs = r * team.g[i] * r.transpose();
        let t_ii = Matrix2::new(1.0 / m + a1 * qi.y, -a1 * qi.x, a2 * qi.y, 1.0 / m - a2 * qi.x);
        let own = t_ii - gs;
        let f = team.max_force[i];
        let h1 = rest1 + f * own[(0, 0)].hypot(own[(0, 1)]);
        let h2 = rest2 + f * own[(1, 0)].hypot(own[(1, 1)]);
        let (g11, g22) = (gs[(0, 0)], gs[(1, 1)]);
        let values = [
            h1,
            h2,
            rest1 / g11,
            rest2 / g22,
            own[(0, 0)].abs() / g11,
            t_ii[(0, 1)].abs() / g11,
            t_ii[(1, 0)].abs() / g22,
            own[(1, 1)].abs() / g22,
        ];
        for (k, v) in values.into_iter().enumerate() {
            if v > out.value[k] {
                out.value[k] = v;
                out.robot[k] = i;
            }
        }
    }
    out
}

/// The forces that attain a bound's maximum for robot `i` at `psi`: every other robot (and,
/// for `h*`, robot `i` too) pushes with its full force along the gradient, all on the side of
/// the centripetal term.
fn worst_forces(team: &Team, i: usize, psi: f64, row: usize, include_own: bool) -> Vec<Vector2<f64>> {
    let r = rot(psi);
    let q: Vec<Vector2<f64>> = team.arms.iter().map(|a| r * a).collect();
    let (m, ic) = (team.mass, team.inertia);
    let centripetal = -q[i][row];
    let sign = if centripetal < 0.0 { -1.0 } else { 1.0 };
    let gs = r * team.g[i] * r.transpose();
    q.iter()
        .enumerate()
        .map(|(j, qj)| {
            // Row `row` of T_ij: e_row / M + (k x q_i)_row (q_j x .) / I_c.
            let kq = if row == 0 { -q[i].y } else { q[i].x };
            let mut c = Vector2::new(kq * -qj.y / ic, kq * qj.x / ic);
            c[row] += 1.0 / m;
            if j == i {
                if !include_own {
                    return Vector2::zeros();
                }
                c -= Vector2::new(gs[(row, 0)], gs[(row, 1)]);
            }
            let n = c.norm();
            if n == 0.0 { Vector2::zeros() } else { c * (sign * team.max_force[j] / n) }
        })
        .collect()
}

fn refine(team: &Team, omega_max: f64, psi0: f64, step: f64, k: usize) -> (f64, AtOrientation) {
    let (mut best_psi, mut best) = (psi0, evaluate(team, psi0, omega_max));
    let mut half = step;
    for _ in 0..3 {
        let centre = best_psi;
        for s in -5..=5 {
            let psi = centre + half * s as f64 / 5.0;
            let at = evaluate(team, psi, omega_max);
            if at.value[k] > best.value[k] {
                best = at;
                best_psi = psi;
            }
        }
        half /= 5.0;
    }
    (best_psi, best)
}

/// Each quantity's maximum over orientations: a scan of `grid` orientations, then a local
/// refinement around the best one; `(psi, values there)` per quantity.
fn maxima(team: &Team, omega_max: f64, grid: usize) -> [(f64, AtOrientation); QUANTITIES] {
    let step = std::f64::consts::TAU / grid as f64;
    let scan: Vec<AtOrientation> = (0..grid).map(|g| evaluate(team, g as f64 * step, omega_max)).collect();
    std::array::from_fn(|k| {
        let g = (0..grid).max_by(|&a, &b| scan[a].value[k].total_cmp(&scan[b].value[k])).unwrap_or(0);
        refine(team, omega_max, g as f64 * step, step, k)
    })
}

/// Analyses a point-mass scene.
pub fn analyze(scene: &Scene, options: &AnalysisOptions) -> Result<Analysis, AnalysisError> {
    if scene.robot_kind() != RobotKind::PointMass {
        return Err(AnalysisError(format!(
            "analyze covers point-mass teams (Sec. V); scene '{}' is a {} team, whose wheel dynamics (54) the analysis does not model yet",
            scene.name,
            scene.robot_kind().name()
        )));
    }
    let ControllerSpec::SlidingMode(crate::sim::control::SlidingModeGains { k1, k2, eps1, eps2 }) = scene.controller
    else {
        return Err(AnalysisError(format!(
            "analyze covers the SlidingMode law of (19)-(20) only (Sec. V's analysis is of that law: PI, Proportional, ConstantPush, LeaderFollower and custom laws are not analysed); scene '{}' runs {}",
            scene.name,
            scene.controller.variant()
        )));
    };
    if options.margin.iter().any(|b| !(b.is_finite() && *b > 0.0)) {
        return Err(AnalysisError(format!("margin b must be positive and finite, got {:?}", options.margin)));
    }
    let team = Team::of(scene);
    let n = team.arms.len();
    let phi = scene.direction_rad();
    let theta0 = scene.load.pose.theta_deg.to_radians();
    let psi0 = theta0 - phi;

    // Props. 5.1 and 5.2, per robot.
    let mut closed_err: f64 = 0.0;
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(f64::MIN_POSITIVE);
    let per_robot: Vec<RobotAnalysis> = (0..n)
        .map(|i| {
            let r = team.attach[i];
            let p1 = p1_matrix(r, team.load_mass, team.load_inertia);
            let ma = m_a_matrix(r, team.masses[i], team.load_mass, team.load_inertia);
            let (p1_cf, ma_cf) = closed_form_eigenvalues(r, team.masses[i], team.load_mass, team.load_inertia);
            let (p1_ev, ma_ev) = (sym2_eigenvalues(&p1), sym2_eigenvalues(&ma));
            for k in 0..2 {
                closed_err = closed_err.max(rel(p1_ev[k], p1_cf[k])).max(rel(ma_ev[k], ma_cf[k]));
            }
            let g = team.g[i];
            let gs = rot(psi0) * g * rot(psi0).transpose();
            RobotAnalysis {
                index: i,
                attach_m: [r.x, r.y],
                mass_kg: team.masses[i],
                max_force_n: team.max_force[i],
                p1_per_kg: rows(&p1),
                p1_eigenvalues_per_kg: p1_ev,
                p1_eigenvalues_closed_form_per_kg: p1_cf,
                m_a_kg: rows(&ma),
                m_a_eigenvalues_kg: ma_ev,
                m_a_eigenvalues_closed_form_kg: ma_cf,
                g_per_kg: rows(&g),
                g_eigenvalues_per_kg: sym2_eigenvalues(&g),
                g_star_initial_per_kg: rows(&gs),
            }
        })
        .collect();
    let g0 = per_robot.iter().map(|r| r.g_eigenvalues_per_kg[0]).fold(f64::INFINITY, f64::min);
    let g0_initial = per_robot
        .iter()
        .map(|r| r.g_star_initial_per_kg[0][0].min(r.g_star_initial_per_kg[1][1]))
        .fold(f64::INFINITY, f64::min);

    // Lemma 5.3 (27)-(29), (40), with r measured from the composite CG and I_c about it
    // (the paper's (26) is this when sum m_i r_i = 0).
    let f_min = team.max_force.iter().copied().fold(f64::INFINITY, f64::min);
    let u = [k1.min(f_min), k2.min(f_min)];
    let (sx, sy) = team.arms.iter().fold((0.0, 0.0), |(sx, sy), a| (sx + a.x.abs(), sy + a.y.abs()));
    let beta_eta = (u[0] * sy + u[1] * sx) / team.inertia;
    let beta_zeta = (u[0] * sx + u[1] * sy) / team.inertia;
    let omega0 = 0.0;
    let omega_max = (4.0 * beta_eta + 4.0 * beta_zeta + omega0 * omega0).sqrt();
    let omega_bound = OmegaBound {
        beta_eta_per_s2: beta_eta,
        beta_zeta_per_s2: beta_zeta,
        force_components_n: u,
        omega0_rad_s: omega0,
        bound_rad_s: omega_max,
    };

    // Bounds over orientations: scan, then refine each maximum.
    let grid = if options.orientations > 0 {
        options.orientations
    } else {
        ((4.0e7 / (n * n) as f64) as usize).clamp(24, 720)
    };
    let best = maxima(&team, omega_max, grid);
    let at_rest = maxima(&team, 0.0, grid);
    let value = |k: usize| best[k].1.value[k];
    let state = |k: usize, row: usize, own: bool| {
        let (psi, at) = best[k];
        let i = at.robot[k];
        let psi_wrapped = crate::sim::physics::wrap_angle(psi);
        WorstState {
            value: at.value[k],
            robot: i,
            psi_deg: psi_wrapped.to_degrees(),
            theta_deg: crate::sim::physics::wrap_angle(psi + phi).to_degrees(),
            omega_rad_s: omega_max,
            forces_target_frame_n: worst_forces(&team, i, psi, row, own).iter().map(|f| [f.x, f.y]).collect(),
        }
    };
    let h_bounds = HBounds {
        method: "exact over forces: h* is linear in them, so its maximum over every robot's force disc \
                 |u_j| <= max_force_j is attained in closed form (any team size, no sampling); \
                 load orientation scanned and refined; |omega| at the bound (40)"
            .into(),
        orientations: grid,
        omega_max_rad_s: omega_max,
        h1_max_m_s2: value(0),
        h2_max_m_s2: value(1),
        rho_n: [value(2), value(3)],
        rho_without_rotation_n: [at_rest[2].1.value[2], at_rest[3].1.value[3]],
        h1_state: state(0, 0, true),
        h2_state: state(1, 1, true),
        rho1_state: state(2, 0, false),
        rho2_state: state(3, 1, false),
    };
    let e = Matrix2::new(value(4), value(5), value(6), value(7));
    let i_minus_e = Matrix2::identity() - e;
    let m_matrix = is_nonsingular_m_matrix(&i_minus_e);
    let rho = h_bounds.rho_n;
    let k_min = minimal_gains(&e, rho, options.margin);

    // The verdict.
    let scale = (f_min / k1.hypot(k2)).min(1.0);
    let k_eff = [k1 * scale, k2 * scale];
    let achieved = i_minus_e * Vector2::new(k_eff[0], k_eff[1]) - Vector2::new(rho[0], rho[1]);
    let meets = achieved.x > 0.0 && achieved.y > 0.0;
    let deliverable = k_min.map(|k| k[0].hypot(k[1]) <= f_min);
    let speed = scene.target.speed;
    // A team at rest starts at s = (-v_des, 0): only |s1(0)| counts in (52).
    let reaching = meets.then(|| speed / (g0 * achieved.x));
    let minimal_reaching = speed / (g0 * options.margin[0]);
    let mut findings = Vec::new();
    if scale < 1.0 {
        findings.push(format!(
            "the force limit binds: the sgn law asks for |(k1, k2)| = {:.4} N but a robot applies at most {:.4} N, so the effective gains are ({:.4}, {:.4}) N",
            k1.hypot(k2),
            f_min,
            k_eff[0],
            k_eff[1]
        ));
    }
    if !m_matrix {
        findings.push("I - E is not an M-matrix: no positive gains satisfy (50)".into());
    }
    if meets {
        findings.push(format!(
            "the effective gains satisfy (48)-(49) with margin b = ({:.3e}, {:.3e}) N: (52) gives finite-time reaching",
            achieved.x, achieved.y
        ));
    } else {
        findings.push(format!(
            "the effective gains do NOT satisfy (48)-(49): (I - E) k - rho = ({:.4}, {:.4}) N; the analysis does not certify this scene",
            achieved.x, achieved.y
        ));
    }
    if let (Some(k), Some(ok)) = (k_min, deliverable) {
        if ok {
            findings.push(format!("minimal gains ({:.4}, {:.4}) N fit under the force limit {f_min:.4} N", k[0], k[1]));
        } else {
            findings.push(format!(
                "minimal gains ({:.4}, {:.4}) N (norm {:.4} N) exceed the force limit {f_min:.4} N: no gains these robots can deliver satisfy (51)",
                k[0],
                k[1],
                k[0].hypot(k[1])
            ));
        }
    }
    if !meets {
        let still = h_bounds.rho_without_rotation_n[0].max(h_bounds.rho_without_rotation_n[1]);
        findings.push(format!(
            "rho = ({:.4}, {:.4}) N with omega at the bound (40), {omega_max:.3} rad/s; without rotation the teammates' forces alone give ({:.4}, {:.4}) N, {} the force limit",
            rho[0],
            rho[1],
            h_bounds.rho_without_rotation_n[0],
            h_bounds.rho_without_rotation_n[1],
            if still > f_min { "still above" } else { "within" }
        ));
    }
    if n > 1 && !meets {
        findings.push(
            "why: rho counts every other robot pushing against robot i with its full force; each robot would have to \
             overpower its teammates together. In a rigid team that state is not reached in practice (teammates \
             measure nearly the same velocity, so their forces agree), which is why the simulation converges anyway"
                .into(),
        );
    }
    Ok(Analysis {
        scene: scene.name.clone(),
        robots: n,
        load_mass_kg: team.load_mass,
        load_inertia_kg_m2: team.load_inertia,
        total_mass_kg: team.mass,
        composite_cg_m: [team.cg.x, team.cg.y],
        composite_inertia_kg_m2: team.inertia,
        target_speed_m_s: speed,
        target_direction_deg: scene.target.direction_deg,
        gains_n: [k1, k2],
        boundary_layers_m_s: [eps1, eps2],
        margin_n: options.margin,
        initial_psi_deg: psi0.to_degrees(),
        per_robot,
        closed_form_max_rel_error: closed_err,
        g0_per_kg: g0,
        g0_initial_per_kg: g0_initial,
        omega_bound,
        h_bounds,
        e: rows(&e),
        i_minus_e_is_m_matrix: m_matrix,
        minimal_gains_n: k_min,
        verdict: Verdict {
            effective_gains_n: k_eff,
            force_limit_n: f_min,
            achieved_margin_n: [achieved.x, achieved.y],
            gains_meet_bounds: meets,
            minimal_gains_deliverable: deliverable,
            reaching_time_estimate_s: reaching,
            minimal_gains_reaching_time_estimate_s: minimal_reaching,
            findings,
        },
    })
}

impl Analysis {
    /// The report as one JSON object (keys as the fields of [`Analysis`]).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("an analysis always serializes")
    }
}
