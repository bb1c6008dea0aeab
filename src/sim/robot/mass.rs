//! The mass properties of a scene's rigid team, computed once for the whole simulation:
//! the physics (the compound rapier body), the stability analysis and the bare rapier loop
//! all read them from here. The exact reference (the oracle module's) keeps its own
//! implementation on purpose, so that a mistake here cannot cancel out in the tests.
//!
//! Point-mass robots are rigidly attached (eq. 3): with them the load forms one rigid body
//! (eq. 26) of mass `M = m_o + sum m_i`, whose composite centre of mass in the load frame is
//! `c = sum m_i r_i / M` (the load's own CG is the origin), and whose inertia about `c` is
//! `I_c = I_o + m_o |c|^2 + sum m_i |r_i - c|^2`. Robots that are bodies of their own
//! (differential-drive robots, and point masses with a compliant grasp) are not part of it: a
//! team of them only leaves the load alone (`M = m_o`, `c = 0`, `I_c = I_o`).

use super::spec::Team;
use bevy::math::DVec2;

/// Mass properties of the load with its rigidly attached robots.
#[derive(Debug, Clone, PartialEq)]
pub struct TeamMass {
    /// The load's own mass `m_o`, kg.
    pub load_mass: f64,
    /// The load's own inertia about its CG `I_o`, kg m².
    pub load_inertia: f64,
    /// Mass of the robots carried by the load's body (0 for a differential-drive team), kg.
    pub robots_mass: f64,
    /// `M`, the body's total mass, kg.
    pub mass: f64,
    /// `c`, the composite CG in the load frame, m.
    pub cg: DVec2,
    /// `I_c`, the body's inertia about `c`, kg m².
    pub inertia: f64,
    /// `r_i - c` for every robot, load frame, m.
    pub arms: Vec<DVec2>,
    /// The carried robots' own centre of mass, from `c`, load frame, m (0 without robots).
    pub robots_com: DVec2,
    /// The carried robots' inertia about their own centre of mass, kg m².
    pub robots_inertia: f64,
}

impl TeamMass {
    /// The mass properties of a (validated) team on its load (a scene gives its own,
    /// `TeamMass::of(&scene)`).
    pub fn of<'a>(team: impl Into<Team<'a>>) -> TeamMass {
        let team = team.into();
        let load_mass = team.load.mass;
        let load_inertia = team.load.inertia();
        let attach: Vec<DVec2> = team.robots.iter().map(|r| DVec2::from(r.grip())).collect();
        // Rigidly held point masses are part of the body; robots of their own (differential
        // drive, compliant grasps) are not.
        let masses: Vec<f64> =
            team.robots.iter().enumerate().map(|(i, r)| if team.own_body(i) { 0.0 } else { r.mass }).collect();
        let robots_mass: f64 = masses.iter().sum();
        let mass = load_mass + robots_mass;
        let cg = masses.iter().zip(&attach).map(|(m, a)| *m * *a).sum::<DVec2>() / mass;
        let arms: Vec<DVec2> = attach.iter().map(|a| *a - cg).collect();
        let robots_com = if robots_mass > 0.0 {
            masses.iter().zip(&arms).map(|(m, q)| *m * *q).sum::<DVec2>() / robots_mass
        } else {
            DVec2::ZERO
        };
        let robots_inertia = masses.iter().zip(&arms).map(|(m, q)| m * (*q - robots_com).length_squared()).sum();
        let inertia = load_inertia
            + load_mass * cg.length_squared()
            + masses.iter().zip(&arms).map(|(m, q)| m * q.length_squared()).sum::<f64>();
        TeamMass { load_mass, load_inertia, robots_mass, mass, cg, inertia, arms, robots_com, robots_inertia }
    }
}

impl Team<'_> {
    /// The mass properties of the load with its rigidly attached robots.
    pub fn mass(&self) -> TeamMass {
        TeamMass::of(*self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_robots_term_and_the_load_term_add_up_to_the_composite_inertia() {
        let (load, robots) = super::super::spec::fixtures::paper();
        let m = TeamMass::of(Team { load: &load, robots: &robots, events: &[] });
        assert!((m.mass - 1.5).abs() < 1e-15);
        // Parallel axis: the load about c plus the robots' term about their own centre
        // moved to c gives I_c.
        let recomposed = m.load_inertia
            + m.load_mass * m.cg.length_squared()
            + m.robots_inertia
            + m.robots_mass * m.robots_com.length_squared();
        assert!((recomposed - m.inertia).abs() < 1e-12, "{recomposed} vs {}", m.inertia);
        // The arms are measured from the composite CG: the mass-weighted sum with the load's
        // own CG at -c is zero.
        let first_moment = m.arms.iter().map(|q| 0.1 * *q).sum::<DVec2>() - m.load_mass * m.cg;
        assert!(first_moment.length() < 1e-15, "{first_moment}");
    }
}
