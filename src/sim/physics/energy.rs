//! The energy budget: a check of the physics that needs no knowledge of the controllers.
//!
//! On a horizontal plane with no gravity, the kinetic energy of the rapier bodies (the load,
//! with its point-mass robots, and every differential-drive robot's body) can only change by
//! the work of the forces applied to them from outside: the robots' forces, the ground's
//! force at each wheel (which carries the motors' work and the tyres' losses), pushes on the
//! load. The arm joints between the load and the robots are internal: an ideal constraint
//! does no work. So at every step `k`
//!
//! ```text
//! E(k) <= E(0) + W(k) + tolerance,    W(k) = sum_j F_j . (v_j + v_j') / 2 dt + tau_j (w_j + w_j') / 2 dt
//! ```
//!
//! with `E = sum_j (m_j |v_j|^2 + I_j w_j^2) / 2` over the bodies, `F_j`, `tau_j` the external
//! force and torque applied to body `j` over the step and `v_j`, `v_j'` its velocity before and
//! after. For a rigid body with a constant force the trapezoid `F (v + v') / 2 dt` equals the
//! change of `m v^2 / 2` exactly, so the budget closes to rounding; a solver that injects
//! energy (impulse joints that explode when the robots outweigh the load) breaks it.
//!
//! **Tolerance.** The excess `E(k) - E(0) - W(k)` may not exceed [`RELATIVE_TOLERANCE`] of the
//! energy that has flowed (`E(0) + sum |dW|`, and at least the largest `E` seen) plus
//! [`ABSOLUTE_TOLERANCE_J`] per kilogram of the bodies (at least once). It covers f32 rounding and the joints' constraint stabilisation:
//! measured on the shipped scenes (the paper's over 120 s, the others over their duration) at
//! most 0.24 of it (2.4e-3 of the flow, `pheeno_mixed_headings`), and on heavy teams that hold
//! 0.57 (`tests/robustness.rs`). The absolute term covers the first milliseconds, when the
//! joints take up the robots' first forces (1e-9 J over 1e-8 J on the experiment's Pheenos),
//! and the joints' correction of f32 positions on heavy, far-flung teams (the property tests
//! draw masses from 1e-6 to 1e6 kg and arms up to 100 m); a team whose start-up energies are a
//! thousand times larger per kilogram could exceed it. A violation is
//! a [`super::SimFailure`] naming the step, the energy and the budget.

use super::failure::SimFailure;
use crate::sim::schedule::SimClock;
use bevy::math::DVec2;
use bevy::prelude::*;
use bevy_rapier2d::prelude::{ExternalForce, Velocity};

/// Largest excess of kinetic energy over its budget, as a fraction of the energy that has
/// flowed through the bodies.
pub const RELATIVE_TOLERANCE: f64 = 0.01;
/// Plus this much per kilogram of the bodies (and at least this much), J/kg: in the first
/// milliseconds of a run, while the joints take up the robots' first forces, the energy runs
/// 1e-9 J over its budget on energies of 1e-8 J; and rapier's f32 positions, corrected by the
/// joints, put in energy in proportion to the mass they move (1.5e-9 J/kg a step for a
/// 12-tonne load held by 48 m arms at 1 us steps).
pub const ABSOLUTE_TOLERANCE_J: f64 = 1e-6;

/// A rapier body's mass and its inertia about its centre of mass (rapier's velocities are
/// those of that point), for the energy budget; an `AddMass` event updates both.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BodyMass {
    /// kg
    pub mass: f64,
    /// About the centre of mass, kg m².
    pub inertia: f64,
}

/// A body's velocity and the external force on it at the start of a step.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct EnergyProbe {
    /// m/s
    pub velocity: DVec2,
    /// rad/s
    pub omega: f64,
    /// N
    pub force: DVec2,
    /// N m
    pub torque: f64,
}

/// The run's energy account.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct EnergyBudget {
    /// Kinetic energy at the start, J.
    pub initial_j: f64,
    /// Work of the external forces so far, J.
    pub work_j: f64,
    /// Energy that has flowed: the initial energy, the work's absolute increments and the
    /// largest kinetic energy, J (the scale of the tolerance).
    pub flow_j: f64,
    /// Kinetic energy now, J.
    pub kinetic_j: f64,
    /// The bodies' mass, kg (the absolute tolerance scales with it).
    pub mass_kg: f64,
    /// Largest excess `E - E0 - W` seen, as a fraction of the tolerance then in force
    /// (`RELATIVE_TOLERANCE flow + ABSOLUTE_TOLERANCE_J`): 1 fires the check; 0 or less
    /// when the energy never exceeded its budget.
    pub worst_excess_of_tolerance: f64,
    started: bool,
}

impl EnergyBudget {
    /// Credits energy brought in from outside other than by a force (a mass put on moving), J.
    pub fn credit(&mut self, j: f64) {
        self.work_j += j;
        self.flow_j += j.abs();
    }

    /// The budget now: `E(0) + W`, J.
    pub fn budget_j(&self) -> f64 {
        self.initial_j + self.work_j
    }
}

fn kinetic(mass: &BodyMass, v: DVec2, w: f64) -> f64 {
    0.5 * (mass.mass * v.length_squared() + mass.inertia * w * w)
}

/// Before rapier's step: every body's velocity and the force it is given.
pub fn probe_bodies(mut bodies: Query<(&Velocity, &ExternalForce, &mut EnergyProbe)>) {
    for (v, f, mut probe) in &mut bodies {
        *probe = EnergyProbe {
            velocity: v.linear.as_dvec2(),
            omega: v.angular as f64,
            force: f.force.as_dvec2(),
            torque: f.torque as f64,
        };
    }
}

/// After rapier's step: the work done, the kinetic energy, and the check.
pub fn check_energy(
    mut experiments: Query<(&SimClock, &mut EnergyBudget, &mut SimFailure, &crate::sim::experiment::BodyMembers)>,
    bodies: Query<(&Velocity, &BodyMass, &EnergyProbe)>,
) {
    for (clock, mut budget, mut failure, members) in &mut experiments {
        let members = members.0.iter().filter_map(|&e| bodies.get(e).ok());
        energy_of(clock, &mut budget, &mut failure, members);
    }
}

/// [`check_energy`] of one experiment's bodies.
fn energy_of<'a>(
    clock: &SimClock,
    budget: &mut EnergyBudget,
    failure: &mut SimFailure,
    bodies: impl Iterator<Item = (&'a Velocity, &'a BodyMass, &'a EnergyProbe)>,
) {
    let dt = clock.dt;
    let (mut before, mut after, mut work, mut total_mass) = (0.0, 0.0, 0.0, 0.0);
    for (v, mass, probe) in bodies {
        total_mass += mass.mass;
        let (v1, w1) = (v.linear.as_dvec2(), v.angular as f64);
        before += kinetic(mass, probe.velocity, probe.omega);
        after += kinetic(mass, v1, w1);
        work += probe.force.dot(probe.velocity + v1) * 0.5 * dt + probe.torque * (probe.omega + w1) * 0.5 * dt;
    }
    let b = budget;
    if !b.started {
        b.started = true;
        b.initial_j = before;
        b.flow_j = before;
    }
    b.work_j += work;
    b.flow_j += work.abs();
    b.flow_j = b.flow_j.max(after);
    b.kinetic_j = after;
    b.mass_kg = total_mass;
    let excess = after - b.budget_j();
    let tolerance = RELATIVE_TOLERANCE * b.flow_j + ABSOLUTE_TOLERANCE_J * b.mass_kg.max(1.0);
    b.worst_excess_of_tolerance = b.worst_excess_of_tolerance.max(excess / tolerance);
    if failure.first.is_none() && excess > tolerance {
        failure.first = Some((
            clock.step + 1,
            "team".into(),
            format!(
                "kinetic energy {after:.4e} J exceeds its budget {:.4e} J (initial energy and the work of the robots, the ground and pushes) by {excess:.3e} J: the solver put energy in (joints that could not hold the team, or a contact it resolved?)",
                b.budget_j()
            ),
        ));
    }
}
