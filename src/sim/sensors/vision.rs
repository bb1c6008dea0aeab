//! What a robot sees of the load and the goal, each robot its own (no communication, no global
//! state), from ray casts in rapier's query pipeline against the load's collider only:
//!
//! - [`LoadSeen`]: whether, at what bearing (from its heading) and at what range (from its
//!   centre) the load lies within its field of view and range: `rays` rays fanned evenly over the
//!   field of view from its centre, the nearest hit;
//! - [`GoalSeen`]: whether the straight line from its centre to the goal is clear of the load
//!   (`false`: the load occludes the goal), one ray to the goal. Any direction (the goal's light
//!   is seen all round: Chen et al.'s robots turn to look; here no field of view limits it).
//!
//! Scene syntax (every field has a default):
//!
//! ```ron
//!     vision: Some((
//!         fov_deg: 360.0,          // field of view, centred on the heading, deg
//!         range: 2.0,              // m
//!         rays: 36,                // rays over the field of view
//!         rate_hz: 10.0,           // readings per second (a whole number of steps)
//!         miss_probability: 0.0,   // each reading of the load and of the goal is missed (not seen) with this probability
//!         range_noise_m: 0.0,      // white noise on the range, m
//!         bearing_noise_deg: 0.0,  // white noise on the bearing, deg
//!     )),
//! ```
//!
//! A missed reading of the goal reads as occluded (the robot does not see it). Readings are held
//! between samples, the first taken after the first step (rapier's scene queries know where the
//! colliders are once it has stepped: at step 0 a robot sees nothing), then every period; the noise comes from the robot's own stream, seeded by `sim.seed` and its
//! index.

use super::noise::SplitMix64;
use crate::sim::experiment::InExperiment;
use crate::sim::physics::{WorldOrigin, wrap_angle};
use crate::sim::robot::RobotKinematics;
use crate::sim::schedule::SimClock;
use crate::sim::spec::{Check, whole_period_steps};
use bevy::math::DVec2;
use bevy::prelude::*;
use bevy_rapier2d::plugin::context::{RapierContextColliders, RapierContextSimulation, RapierRigidBodySet};
use bevy_rapier2d::prelude::*;
use serde::{Deserialize, Serialize};

/// `vision: Some((...))`: the robots' camera (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VisionSpec {
    /// Field of view, centred on the robot's heading, deg.
    pub fov_deg: f64,
    /// How far it sees, from its centre, m.
    pub range: f64,
    /// Rays cast over the field of view.
    pub rays: u32,
    /// Readings per second, Hz (its period a whole number of steps).
    pub rate_hz: f64,
    /// The probability that a reading misses the load (and, apart, the goal).
    pub miss_probability: f64,
    /// White noise on the load's range, m.
    pub range_noise_m: f64,
    /// White noise on the load's bearing, deg.
    pub bearing_noise_deg: f64,
}

impl Default for VisionSpec {
    fn default() -> Self {
        VisionSpec {
            fov_deg: 360.0,
            range: 2.0,
            rays: 36,
            rate_hz: 10.0,
            miss_probability: 0.0,
            range_noise_m: 0.0,
            bearing_noise_deg: 0.0,
        }
    }
}

impl VisionSpec {
    /// Whether its readings draw random numbers.
    pub fn is_random(&self) -> bool {
        self.miss_probability > 0.0 || self.range_noise_m > 0.0 || self.bearing_noise_deg > 0.0
    }
}

/// Checks `vision`.
pub fn validate(c: &mut Check, vision: Option<&VisionSpec>, dt: f64) {
    let Some(v) = vision else { return };
    c.positive_within("vision.fov_deg", v.fov_deg, (1e-3, 360.0, "deg"));
    c.positive_within("vision.range", v.range, (1e-3, 1e4, "m"));
    if !(1..=3600).contains(&v.rays) {
        c.fail("vision.rays", format!("must be between 1 and 3600, got {}", v.rays));
    }
    c.whole_steps("vision.rate_hz", v.rate_hz, dt);
    c.within("vision.miss_probability", v.miss_probability, (0.0, 1.0, ""));
    c.non_negative_within("vision.range_noise_m", v.range_noise_m, (0.0, 1e3, "m"));
    c.non_negative_within("vision.bearing_noise_deg", v.bearing_noise_deg, (0.0, 180.0, "deg"));
}

/// What the robot sees of the load at its last reading.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct LoadSeen {
    /// Whether it sees it.
    pub seen: bool,
    /// Its bearing from the robot's heading, counter-clockwise, rad (0 when not seen).
    pub bearing: f64,
    /// Its distance from the robot's centre, m (0 when not seen).
    pub range: f64,
}

/// Whether the robot sees the goal at its last reading (`false`: the load hides it, or the
/// reading missed it).
#[derive(Component, Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct GoalSeen(pub bool);

/// A robot's camera: its spec, its period in steps, the goal it looks for and its random stream.
#[derive(Component, Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Camera {
    /// The scene's `vision`.
    pub spec: VisionSpec,
    /// Steps between readings.
    pub period: u64,
    /// The goal's point, world frame, m (`None`: no goal in the scene; it is never seen).
    pub goal: Option<DVec2>,
    /// Its stream of noise and misses.
    pub stream: SplitMix64,
}

impl Camera {
    /// Robot `index`'s camera in a run seeded `seed` with step `dt` (s).
    pub fn new(spec: VisionSpec, goal: Option<DVec2>, seed: u64, index: usize, dt: f64) -> Camera {
        let stream = SplitMix64::stream(seed ^ 0x7669_7369_6f6e_0000, index as u64);
        Camera { spec, period: whole_period_steps(spec.rate_hz, dt), goal, stream }
    }
}

/// The rapier world a robot's rays are cast in.
type RaySpace<'a> = (&'a RapierContextSimulation, &'a RapierContextColliders, &'a RapierRigidBodySet);

/// Every robot with a camera reads it at its rate: the load's nearest ray hit within its field
/// of view and range, and the line to the goal, against the load's collider only (the load's
/// collision group).
pub fn sense_vision(
    experiments: Query<(&WorldOrigin, &SimClock)>,
    spaces: Query<RaySpace>,
    mut robots: Query<(
        &InExperiment,
        &RapierContextEntityLink,
        &RobotKinematics,
        &mut Camera,
        &mut LoadSeen,
        &mut GoalSeen,
    )>,
) {
    let load_only = QueryFilter::new().groups(CollisionGroups::new(Group::ALL, crate::sim::arena::LOAD_GROUP));
    for (of, link, pose, mut camera, mut load, mut goal) in &mut robots {
        let Ok((origin, clock)) = experiments.get(of.0) else { continue };
        // Rapier's scene queries know where the colliders are once it has stepped: the first
        // reading comes after the first step (at step 1), then every period.
        if clock.step == 0 || !(clock.step - 1).is_multiple_of(camera.period) {
            continue;
        }
        let Ok((simulation, colliders, bodies)) = spaces.get(link.0) else { continue };
        let at = pose.position - origin.offset;
        let spec = camera.spec;
        let (nearest, occluded) = RapierQueryPipeline::new_scoped(
            &simulation.broad_phase,
            colliders,
            bodies,
            &load_only,
            &bevy_rapier2d::parry::query::DefaultQueryDispatcher,
            |pipeline| {
                let fov = spec.fov_deg.to_radians();
                let mut nearest: Option<(f64, f64)> = None;
                for k in 0..spec.rays {
                    let bearing = -fov / 2.0 + fov * (k as f64 + 0.5) / spec.rays as f64;
                    let dir = DVec2::from_angle(pose.heading + bearing).as_vec2();
                    if let Some((_, toi)) = pipeline.cast_ray(at.as_vec2(), dir, spec.range as f32, true) {
                        let toi = toi as f64;
                        if nearest.is_none_or(|(_, r)| toi < r) {
                            nearest = Some((bearing, toi));
                        }
                    }
                }
                let occluded = camera.goal.map(|g| {
                    let to = g - pose.position;
                    let d = to.length();
                    d > 0.0 && pipeline.cast_ray(at.as_vec2(), (to / d).as_vec2(), d as f32, true).is_some()
                });
                (nearest, occluded)
            },
        );
        let p = spec.miss_probability;
        let missed_load = p > 0.0 && camera.stream.uniform() <= p;
        let missed_goal = p > 0.0 && camera.stream.uniform() <= p;
        *load = match nearest {
            Some((bearing, range)) if !missed_load => {
                let mut noise = |sd: f64| if sd > 0.0 { camera.stream.gaussian() * sd } else { 0.0 };
                let b = wrap_angle(bearing + noise(spec.bearing_noise_deg.to_radians()));
                LoadSeen { seen: true, bearing: b, range: (range + noise(spec.range_noise_m)).max(0.0) }
            }
            _ => LoadSeen::default(),
        };
        goal.0 = occluded == Some(false) && !missed_goal;
    }
}
