//! The analysis as text for a terminal: what `cotransport analyze` prints without `--json`.

use super::{Analysis, WorstState};
use std::fmt;

fn m2(m: &[[f64; 2]; 2]) -> String {
    format!("[{:.4} {:.4}; {:.4} {:.4}]", m[0][0], m[0][1], m[1][0], m[1][1])
}

fn state(s: &WorstState) -> String {
    let forces: Vec<String> = s.forces_target_frame_n.iter().map(|f| format!("({:+.3},{:+.3})", f[0], f[1])).collect();
    format!(
        "robot {}, psi = {:.2} deg (theta = {:.2} deg), omega = {:.3} rad/s, forces u* (N) = {}",
        s.robot,
        s.psi_deg,
        s.theta_deg,
        s.omega_rad_s,
        forces.join(" ")
    )
}

impl fmt::Display for Analysis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "stability analysis (Sec. V) of '{}': {} point-mass robots", self.scene, self.robots)?;
        writeln!(
            f,
            "load m_o = {} kg, I_o = {} kg m^2; team M = {:.4} kg, composite CG c = ({:.4}, {:.4}) m, I_c = {:.4} kg m^2",
            self.load_mass_kg,
            self.load_inertia_kg_m2,
            self.total_mass_kg,
            self.composite_cg_m[0],
            self.composite_cg_m[1],
            self.composite_inertia_kg_m2
        )?;
        writeln!(
            f,
            "target v_des = {} m/s, phi = {} deg; gains k = ({}, {}) N, boundary layers ({}, {}) m/s; margin b = ({:e}, {:e}) N",
            self.target_speed_m_s,
            self.target_direction_deg,
            self.gains_n[0],
            self.gains_n[1],
            self.boundary_layers_m_s[0],
            self.boundary_layers_m_s[1],
            self.margin_n[0],
            self.margin_n[1]
        )?;
        writeln!(f)?;
        writeln!(
            f,
            "per robot (load frame; G* in the target frame at the initial psi = {:.1} deg), 1/kg or kg:",
            self.initial_psi_deg
        )?;
        writeln!(
            f,
            "{:>3} {:>17} {:>36} {:>19} {:>19} {:>19} {:>36}",
            "i", "r_i m", "P1 (22)", "eig P1 (23)", "eig M_a (5.2)", "eig G", "G*"
        )?;
        for r in &self.per_robot {
            writeln!(
                f,
                "{:>3} {:>17} {:>36} {:>19} {:>19} {:>19} {:>36}",
                r.index,
                format!("({:.3}, {:.3})", r.attach_m[0], r.attach_m[1]),
                m2(&r.p1_per_kg),
                format!("{:.4} {:.4}", r.p1_eigenvalues_per_kg[0], r.p1_eigenvalues_per_kg[1]),
                format!("{:.4} {:.4}", r.m_a_eigenvalues_kg[0], r.m_a_eigenvalues_kg[1]),
                format!("{:.4} {:.4}", r.g_eigenvalues_per_kg[0], r.g_eigenvalues_per_kg[1]),
                m2(&r.g_star_initial_per_kg)
            )?;
        }
        writeln!(
            f,
            "eigenvalues from the matrices agree with the closed forms (23), Prop. 5.2 to {:.1e} (relative)",
            self.closed_form_max_rel_error
        )?;
        writeln!(
            f,
            "g0 = {:.5} 1/kg (smallest diagonal entry of G* over the team and every orientation; {:.5} at the initial one)",
            self.g0_per_kg, self.g0_initial_per_kg
        )?;
        writeln!(f)?;
        let w = &self.omega_bound;
        writeln!(
            f,
            "angular speed (40): beta_eta = {:.4}, beta_zeta = {:.4} 1/s^2 (force components ({:.3}, {:.3}) N), w0 = {} -> |omega| <= {:.4} rad/s",
            w.beta_eta_per_s2,
            w.beta_zeta_per_s2,
            w.force_components_n[0],
            w.force_components_n[1],
            w.omega0_rad_s,
            w.bound_rad_s
        )?;
        writeln!(f)?;
        let h = &self.h_bounds;
        writeln!(f, "bounds on h* over the reachable states ({} orientations + refinement)", h.orientations)?;
        writeln!(f, "  method: {}", h.method)?;
        writeln!(f, "  |h1*| <= {:.5} m/s^2 at {}", h.h1_max_m_s2, state(&h.h1_state))?;
        writeln!(f, "  |h2*| <= {:.5} m/s^2 at {}", h.h2_max_m_s2, state(&h.h2_state))?;
        writeln!(f, "  rho1 = {:.5} N (44) at {}", h.rho_n[0], state(&h.rho1_state))?;
        writeln!(f, "  rho2 = {:.5} N (44) at {}", h.rho_n[1], state(&h.rho2_state))?;
        writeln!(
            f,
            "  without rotation (omega = 0) rho = ({:.5}, {:.5}) N: the teammates' forces alone",
            h.rho_without_rotation_n[0], h.rho_without_rotation_n[1]
        )?;
        writeln!(f)?;
        writeln!(f, "E (44) = {}", m2(&self.e))?;
        writeln!(
            f,
            "  eps11 = max |(T*_ii - G*_i)_11| / g11*, eps12 = max |(T*_ii)_12| / g11* (likewise row 2): robot i's own force"
        )?;
        writeln!(
            f,
            "  moves h* through its teammates' reactions (T_ii: its mobility in the whole rigid team); maxima over robots and orientations"
        )?;
        writeln!(f, "I - E is a nonsingular M-matrix: {}", if self.i_minus_e_is_m_matrix { "yes" } else { "no" })?;
        match self.minimal_gains_n {
            Some(k) => writeln!(f, "minimal gains (51): k1 = {:.5} N, k2 = {:.5} N", k[0], k[1])?,
            None => writeln!(f, "minimal gains (51): none (I - E is not an M-matrix)")?,
        }
        writeln!(
            f,
            "  finite-time estimate (52) from rest with them: |s1(0)| / (g0 b1) = {:.1} s",
            self.verdict.minimal_gains_reaching_time_estimate_s
        )?;
        writeln!(f)?;
        let v = &self.verdict;
        writeln!(
            f,
            "verdict on the scene's gains: {}",
            if v.gains_meet_bounds { "they meet the bounds" } else { "they do NOT meet the bounds" }
        )?;
        writeln!(
            f,
            "  effective gains ({:.4}, {:.4}) N, achieved margin (I - E) k - rho = ({:.4}, {:.4}) N",
            v.effective_gains_n[0], v.effective_gains_n[1], v.achieved_margin_n[0], v.achieved_margin_n[1]
        )?;
        if let Some(t) = v.reaching_time_estimate_s {
            writeln!(f, "  finite-time estimate (52) with them: {t:.2} s")?;
        }
        for finding in &v.findings {
            writeln!(f, "  - {finding}")?;
        }
        Ok(())
    }
}
