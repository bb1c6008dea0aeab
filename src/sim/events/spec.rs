//! The timeline's scene syntax, `events: [(at: 6.0, event: Release(robot: 2)), ...]`: what
//! can happen, and its names and parameters as `events.csv` writes them (the semantics are
//! the module's above). It names nothing of the other domains, so that any of them may read a
//! scene's events (the robots' mass properties read which robots let go).

use serde::{Deserialize, Serialize};

/// One line of a scene's `events`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimedEvent {
    /// When it takes effect, s (see the module docs for the rounding to steps).
    pub at: f64,
    /// What happens.
    pub event: EventSpec,
}

/// What can happen on the timeline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum EventSpec {
    /// The robot's actuator gives no force from now on (its sensors and mass stay).
    FailRobot {
        /// Index in `robots`.
        robot: usize,
    },
    /// The robot's actuator keeps its last healthy command forever.
    StuckRobot {
        /// Index in `robots`.
        robot: usize,
    },
    /// The robot works again (from failed or stuck).
    RecoverRobot {
        /// Index in `robots`.
        robot: usize,
    },
    /// A new command: broadcast to every robot, or (with `robots`) delivered to those only.
    SetTarget {
        /// `v_des`, m/s.
        speed: f64,
        /// `phi`, degrees counter-clockwise from the world x axis.
        direction_deg: f64,
        /// Only these robots receive it (e.g. a leader–follower team's leaders); omitted:
        /// every robot with a receiver. Either way it becomes the command in force that the
        /// run is measured against.
        #[serde(default)]
        robots: Option<Vec<usize>>,
    },
    /// A push on the load.
    Push {
        /// World-frame force, N.
        force: (f64, f64),
        /// Where it acts, in the load frame (origin at the load's own CG), m.
        point: (f64, f64),
        /// For how long, s.
        duration: f64,
    },
    /// A point mass put rigidly on the load.
    AddMass {
        /// kg
        mass: f64,
        /// Where, in the load frame, m.
        point: (f64, f64),
    },
    /// The robot lets go of the load: it is free from now on.
    Release {
        /// Index in `robots`.
        robot: usize,
    },
    /// The robot takes hold of the load again where its grip is, if that point is on the load.
    Grasp {
        /// Index in `robots`.
        robot: usize,
    },
    /// A differential-drive robot's compass reads a constant error from now on.
    SensorBias {
        /// Index in `robots`.
        robot: usize,
        /// The error, deg (0 removes it).
        heading_deg: f64,
    },
}

impl EventSpec {
    /// Every event's name ([`Self::name`]).
    pub const NAMES: [&'static str; 9] =
        ["FailRobot", "StuckRobot", "RecoverRobot", "SetTarget", "Push", "AddMass", "SensorBias", "Release", "Grasp"];

    /// The event's name, as in the scene and `events.csv`.
    pub fn name(&self) -> &'static str {
        match self {
            EventSpec::FailRobot { .. } => "FailRobot",
            EventSpec::StuckRobot { .. } => "StuckRobot",
            EventSpec::RecoverRobot { .. } => "RecoverRobot",
            EventSpec::SetTarget { .. } => "SetTarget",
            EventSpec::Push { .. } => "Push",
            EventSpec::AddMass { .. } => "AddMass",
            EventSpec::SensorBias { .. } => "SensorBias",
            EventSpec::Release { .. } => "Release",
            EventSpec::Grasp { .. } => "Grasp",
        }
    }

    /// The robot the event addresses, if one.
    pub fn robot(&self) -> Option<usize> {
        match *self {
            EventSpec::FailRobot { robot }
            | EventSpec::StuckRobot { robot }
            | EventSpec::RecoverRobot { robot }
            | EventSpec::Release { robot }
            | EventSpec::Grasp { robot }
            | EventSpec::SensorBias { robot, .. } => Some(robot),
            _ => None,
        }
    }

    /// The event's parameters as text (for `events.csv`).
    pub fn details(&self) -> String {
        match *self {
            EventSpec::FailRobot { .. } => "actuator off".into(),
            EventSpec::StuckRobot { .. } => "actuator holds its last command".into(),
            EventSpec::RecoverRobot { .. } => "actuator works".into(),
            EventSpec::SetTarget { speed, direction_deg, ref robots } => match robots {
                None => format!("speed {speed} m/s, direction {direction_deg} deg"),
                Some(r) => format!("speed {speed} m/s, direction {direction_deg} deg, to robots {r:?}"),
            },
            EventSpec::Push { force, point, duration } => {
                format!("force ({}, {}) N at ({}, {}) m for {duration} s", force.0, force.1, point.0, point.1)
            }
            EventSpec::AddMass { mass, point } => format!("{mass} kg at ({}, {}) m", point.0, point.1),
            EventSpec::SensorBias { heading_deg, .. } => format!("compass bias {heading_deg} deg"),
            EventSpec::Release { .. } => "lets go".into(),
            EventSpec::Grasp { .. } => "takes hold".into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::EventSpec;

    #[test]
    fn names_lists_every_events_name_once() {
        let all = [
            EventSpec::FailRobot { robot: 0 },
            EventSpec::StuckRobot { robot: 0 },
            EventSpec::RecoverRobot { robot: 0 },
            EventSpec::SetTarget { speed: 0.1, direction_deg: 0.0, robots: None },
            EventSpec::Push { force: (1.0, 0.0), point: (0.0, 0.0), duration: 1.0 },
            EventSpec::AddMass { mass: 1.0, point: (0.0, 0.0) },
            EventSpec::SensorBias { robot: 0, heading_deg: 1.0 },
            EventSpec::Release { robot: 0 },
            EventSpec::Grasp { robot: 0 },
        ];
        let names: Vec<&str> = all.iter().map(EventSpec::name).collect();
        assert_eq!(names, EventSpec::NAMES);
    }
}
