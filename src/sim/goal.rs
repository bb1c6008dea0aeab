//! The goal a pushed load is taken to (`goal: Some((x: 4.0, y: 0.0, radius: 0.3))`), and the
//! load's progress toward it: the path its CG has covered, when it reached the goal (its CG
//! within `radius` of the goal), and the path's efficiency. No robot knows where the goal is:
//! robots only see whether the load hides it (`crate::sim::sensors::vision`).

use crate::sim::experiment::ExperimentLoad;
use crate::sim::physics::{Load, LoadState, PhysicsSystems};
use crate::sim::schedule::{SimClock, SimStep, SimSystems};
use crate::sim::spec::{Check, ranges};
use bevy::math::DVec2;
use bevy::prelude::*;
use serde::{Deserialize, Serialize};

/// `goal: Some((x, y, radius))`: a point of the world and how near the load's CG must come, m.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalSpec {
    /// m
    pub x: f64,
    /// m
    pub y: f64,
    /// The load's CG within this distance of `(x, y)` has reached the goal, m.
    pub radius: f64,
}

impl GoalSpec {
    /// The goal's point, world frame, m.
    pub fn point(&self) -> DVec2 {
        DVec2::new(self.x, self.y)
    }
}

/// Checks `goal`.
pub fn validate(c: &mut Check, goal: Option<&GoalSpec>) {
    let Some(g) = goal else { return };
    c.within("goal.x", g.x, ranges::POSITION);
    c.within("goal.y", g.y, ranges::POSITION);
    c.positive_within("goal.radius", g.radius, ranges::SHAPE);
}

/// An experiment's goal (on its entity).
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct Goal(pub GoalSpec);

/// The load's progress toward the goal so far (on the experiment's entity).
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct GoalProgress {
    /// The load's CG at the start, m.
    pub start: DVec2,
    /// Its CG after the last step, m.
    pub last: DVec2,
    /// The length of the path its CG has covered, summed step by step, m.
    pub path_m: f64,
    /// The step count at which its CG first came within the goal's radius (`None`: not yet).
    pub reached_step: Option<u64>,
    /// The path's length when it reached the goal, m.
    pub path_at_goal_m: f64,
    /// Its CG when it reached the goal, m.
    pub at_goal: DVec2,
}

impl GoalProgress {
    /// The progress of a load whose CG starts at `start`.
    pub fn new(start: DVec2) -> GoalProgress {
        GoalProgress { start, last: start, ..Default::default() }
    }

    /// The straight distance between the load's CG at the start and where it reached the goal
    /// (else where it is now) over the length of the path it took there; `None` before the load
    /// has moved.
    pub fn efficiency(&self) -> Option<f64> {
        let (end, path) = match self.reached_step {
            Some(_) => (self.at_goal, self.path_at_goal_m),
            None => (self.last, self.path_m),
        };
        (path > 0.0).then(|| ((end - self.start).length() / path).min(1.0))
    }
}

/// Keeps every experiment's [`GoalProgress`] after each step.
pub struct GoalPlugin {
    /// Whether the experiment has a goal (else nothing to keep).
    pub enabled: bool,
}

impl Plugin for GoalPlugin {
    fn build(&self, app: &mut App) {
        if !self.enabled {
            return;
        }
        app.add_systems(
            SimStep,
            track_goal.after(PhysicsSystems::WriteBack).before(PhysicsSystems::Check).in_set(SimSystems::Physics),
        );
    }
}

/// Adds the step's move of the load's CG to its path and notes when it first reaches the goal.
pub fn track_goal(
    mut experiments: Query<(&Goal, &mut GoalProgress, &ExperimentLoad, &SimClock)>,
    loads: Query<&LoadState, With<Load>>,
) {
    for (goal, mut progress, load, clock) in &mut experiments {
        let Ok(state) = loads.get(load.0) else { continue };
        let p = state.position;
        progress.path_m += (p - progress.last).length();
        progress.last = p;
        if progress.reached_step.is_none() && (p - goal.0.point()).length() <= goal.0.radius {
            progress.reached_step = Some(clock.step + 1);
            progress.path_at_goal_m = progress.path_m;
            progress.at_goal = p;
        }
    }
}
