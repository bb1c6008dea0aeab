//! Scene validation: every rule a scene must satisfy, checked all at once so that one run
//! reports every problem, each naming its field path and the offending value.

use super::{ControllerSpec, Polygon, RobotKind, Scene, ShapeProperties, ShapeSpec};
use std::fmt;

/// How far outside the load's outline an attachment point may lie and still count as on
/// it, m (1 mm: a grasp on the edge, given with a few digits).
pub const ATTACH_TOLERANCE_M: f64 = 1e-3;

/// How far from the origin the centroid of a shape may lie when its inertia is computed
/// from it, m.
pub const CENTROID_TOLERANCE_M: f64 = 1e-6;

/// One problem in a scene: the field's path (`robots[3].mass`) and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldError {
    /// Path of the field, as written in the file: `load.shape`, `robots[3].mass`.
    pub path: String,
    /// What is wrong, with the value found.
    pub message: String,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path, self.message)
    }
}

struct Check(Vec<FieldError>);

impl Check {
    fn fail(&mut self, path: impl Into<String>, message: impl Into<String>) {
        self.0.push(FieldError { path: path.into(), message: message.into() });
    }
    fn positive(&mut self, path: impl Into<String>, v: f64) {
        if !(v.is_finite() && v > 0.0) {
            self.fail(path, format!("must be > 0, got {v}"));
        }
    }
    fn non_negative(&mut self, path: impl Into<String>, v: f64) {
        if !(v.is_finite() && v >= 0.0) {
            self.fail(path, format!("must be >= 0, got {v}"));
        }
    }
    fn finite(&mut self, path: impl Into<String>, v: f64) {
        if !v.is_finite() {
            self.fail(path, format!("must be a finite number, got {v}"));
        }
    }
}

/// Every problem of the scene (empty when it is valid).
pub fn validate(scene: &Scene) -> Vec<FieldError> {
    let mut c = Check(Vec::new());
    let s = &scene.sim;
    c.positive("sim.dt", s.dt);
    c.positive("sim.duration", s.duration);
    c.positive("sim.record_interval", s.record_interval);
    c.positive("sim.world_radius", s.world_radius);
    if s.dt.is_finite() && s.dt > 0.1 {
        c.fail("sim.dt", format!("must be <= 0.1 s, got {}", s.dt));
    }
    if s.dt > 0.0 && s.record_interval.is_finite() && s.record_interval > 0.0 && s.record_interval < s.dt {
        c.fail("sim.record_interval", format!("must be >= sim.dt ({}), got {}", s.dt, s.record_interval));
    }

    c.non_negative("target.speed", scene.target.speed);
    c.finite("target.direction_deg", scene.target.direction_deg);

    let load = &scene.load;
    c.positive("load.mass", load.mass);
    if let Some(i) = load.inertia {
        c.positive("load.inertia", i);
    }
    c.finite("load.pose.x", load.pose.x);
    c.finite("load.pose.y", load.pose.y);
    c.finite("load.pose.theta_deg", load.pose.theta_deg);
    let shape_ok = validate_shape(&mut c, &load.shape);
    if shape_ok && load.inertia.is_none() {
        let centroid = ShapeProperties::of(&load.shape).centroid;
        if centroid[0].hypot(centroid[1]) > CENTROID_TOLERANCE_M {
            c.fail(
                "load.inertia",
                format!(
                    "omitted, so it would be that of a uniform plate, but the shape's centroid is at ({:.6}, {:.6}) m, not at the origin (the load's CG); give the inertia or centre the shape",
                    centroid[0], centroid[1]
                ),
            );
        }
    }

    if scene.robots.is_empty() {
        c.fail("robots", "must list at least one robot, got none");
    }
    let outline = shape_ok.then(|| scene.load_polygon());
    let kind = scene.robot_kind();
    for (i, r) in scene.robots.iter().enumerate() {
        c.positive(format!("robots[{i}].mass"), r.mass);
        if r.kind != kind {
            c.fail(
                format!("robots[{i}].kind"),
                format!("every robot of a team is of one kind (robots[0] is {}), got {}", kind.name(), r.kind.name()),
            );
        }
        match r.kind {
            RobotKind::PointMass => {
                match r.max_force {
                    Some(f) => c.positive(format!("robots[{i}].max_force"), f),
                    None => c.fail(format!("robots[{i}].max_force"), "required for a PointMass robot"),
                }
                if r.heading_deg.is_some() {
                    c.fail(format!("robots[{i}].heading_deg"), "only a DiffDrive robot has a heading of its own");
                }
                if r.drive.is_some() {
                    c.fail(format!("robots[{i}].drive"), "only a DiffDrive robot has a drive");
                }
            }
            RobotKind::DiffDrive => {
                if r.max_force.is_some() {
                    c.fail(
                        format!("robots[{i}].max_force"),
                        "not used by a DiffDrive robot (its limit is drive.max_torque)",
                    );
                }
                if let Some(h) = r.heading_deg {
                    c.finite(format!("robots[{i}].heading_deg"), h);
                }
                let d = r.drive.unwrap_or_default();
                let p = |f: &str| format!("robots[{i}].drive.{f}");
                c.positive(p("body_radius"), d.body_radius);
                if let Some(j) = d.inertia {
                    c.positive(p("inertia"), j);
                }
                c.positive(p("wheel_radius"), d.wheel_radius);
                c.positive(p("track_width"), d.track_width);
                c.positive(p("wheel_inertia"), d.wheel_inertia);
                c.positive(p("damping"), d.damping);
                c.positive(p("max_torque"), d.max_torque);
                c.positive(p("friction"), d.friction);
                c.non_negative(p("arm_length"), d.arm_length);
            }
        }
        let (x, y) = r.attach;
        if !(x.is_finite() && y.is_finite()) {
            c.fail(format!("robots[{i}].attach"), format!("must be finite, got ({x}, {y})"));
        } else if let Some(poly) = &outline {
            let inside = match load.shape {
                ShapeSpec::Circle(radius) => x.hypot(y) <= radius + ATTACH_TOLERANCE_M,
                _ => poly.contains([x, y], ATTACH_TOLERANCE_M),
            };
            if !inside {
                c.fail(
                    format!("robots[{i}].attach"),
                    format!("({x}, {y}) m lies outside the load's shape (by more than {ATTACH_TOLERANCE_M} m)"),
                );
            }
        }
    }

    match scene.controller {
        ControllerSpec::SlidingMode { k1, k2, eps1, eps2 } => {
            c.positive("controller.k1", k1);
            c.positive("controller.k2", k2);
            c.positive("controller.eps1", eps1);
            c.positive("controller.eps2", eps2);
        }
        ControllerSpec::HeadingSpeed { k_h, k_v, eps_h, eps_v, accel_limit } => {
            c.positive("controller.k_h", k_h);
            c.positive("controller.k_v", k_v);
            c.positive("controller.eps_h", eps_h);
            c.positive("controller.eps_v", eps_v);
            if let Some(a) = accel_limit {
                c.positive("controller.accel_limit", a);
            }
        }
    }
    if let Some(sensors) = &scene.sensors {
        if kind != RobotKind::DiffDrive {
            c.fail(
                "sensors",
                format!("noisy sensors are modelled for DiffDrive teams only, got a {} team", kind.name()),
            );
        }
        c.positive("sensors.counts_per_rev", sensors.counts_per_rev);
        c.positive("sensors.encoder_hz", sensors.encoder_hz);
        let hz = sensors.encoder_hz;
        // (Ideal readings, `noise: false`, read the encoders every step: no rate to check.)
        if sensors.noise && hz.is_finite() && hz > 0.0 && s.dt.is_finite() && s.dt > 0.0 {
            // The encoders are read every whole number of steps: a rate between two would
            // silently run at another one (and the motor servo is tuned to the rate).
            let steps = crate::sensors::noise::encoder_steps(hz, s.dt);
            if steps < 1.0 - 1e-9 {
                c.fail(
                    "sensors.encoder_hz",
                    format!("must be at most 1 / sim.dt = {} Hz (one sample a step), got {hz}", 1.0 / s.dt),
                );
            } else if (steps - steps.round()).abs() > 1e-6 * steps {
                let (lo, hi) = (steps.floor().max(1.0), steps.ceil());
                c.fail(
                    "sensors.encoder_hz",
                    format!(
                        "must make its period a whole number of sim.dt = {} s steps, got {hz} Hz ({steps:.3} steps; {} Hz or {} Hz would do)",
                        s.dt,
                        round_sig(1.0 / (hi * s.dt)),
                        round_sig(1.0 / (lo * s.dt))
                    ),
                );
            }
        }
        c.non_negative("sensors.compass_noise_deg", sensors.compass_noise_deg);
        c.finite("sensors.compass_bias_deg", sensors.compass_bias_deg);
        c.non_negative("sensors.compass_walk_deg_per_sqrt_s", sensors.compass_walk_deg_per_sqrt_s);
        c.non_negative("sensors.compass_disturbance_deg", sensors.compass_disturbance_deg);
        c.positive("sensors.compass_disturbance_period_s", sensors.compass_disturbance_period_s);
        c.non_negative("sensors.accel_noise", sensors.accel_noise);
        c.finite("sensors.accel_bias", sensors.accel_bias);
        c.positive("sensors.tau_heading_s", sensors.tau_heading_s);
        c.positive("sensors.tau_speed_s", sensors.tau_speed_s);
    }
    let needed = match kind {
        RobotKind::PointMass => "SlidingMode",
        RobotKind::DiffDrive => "HeadingSpeed",
    };
    let given = match scene.controller {
        ControllerSpec::SlidingMode { .. } => "SlidingMode",
        ControllerSpec::HeadingSpeed { .. } => "HeadingSpeed",
    };
    if needed != given && !scene.robots.is_empty() {
        c.fail("controller", format!("a {} team runs {needed}, got {given}", kind.name()));
    }
    c.0
}

/// Checks the shape; returns whether it is usable for geometry.
fn validate_shape(c: &mut Check, shape: &ShapeSpec) -> bool {
    let before = c.0.len();
    match shape {
        ShapeSpec::Circle(r) => c.positive("load.shape.Circle.radius", *r),
        ShapeSpec::Box(w, h) => {
            c.positive("load.shape.Box.width", *w);
            c.positive("load.shape.Box.height", *h);
        }
        ShapeSpec::Polygon(v) => {
            if v.len() < 3 {
                c.fail("load.shape", format!("a polygon needs at least 3 vertices, got {}", v.len()));
            } else if let Some(k) = v.iter().position(|(x, y)| !(x.is_finite() && y.is_finite())) {
                c.fail(format!("load.shape[{k}]"), format!("must be finite, got {:?}", v[k]));
            } else {
                let p = Polygon { vertices: v.iter().map(|&(x, y)| [x, y]).collect() };
                let area = p.signed_area().abs();
                if area < 1e-9 {
                    c.fail("load.shape", format!("polygon has no area: {area:.1e} m² (at least 1e-9 m² needed)"));
                } else if p.self_intersects() {
                    c.fail("load.shape", "polygon edges cross each other (it must be simple)");
                }
            }
        }
    }
    c.0.len() == before
}

/// A value to 6 significant digits, for suggestions in messages.
fn round_sig(v: f64) -> f64 {
    let scale = 10f64.powi(5 - v.abs().log10().floor() as i32);
    (v * scale).round() / scale
}
