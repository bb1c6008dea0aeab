//! The vocabulary every domain's scene validation speaks: a problem with its field path
//! ([`FieldError`]), the accepted ranges of the values that reach rapier, parry or a law
//! ([`ranges`]), and [`Check`], which collects the problems of a whole scene so that one run
//! reports them all. Each domain validates its own spec types with it; the scene module calls
//! them in the order of the scene's fields.

use std::fmt;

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

/// The accepted range of every value that reaches rapier (f32), parry or a control law: each
/// wide enough for any physical experiment and narrow enough that the products the
/// simulation forms stay finite in f32 (rapier) and meaningful (a heading of 1e308 degrees
/// is not a heading). `(lowest, highest, unit)`; `docs/scenes.md` lists them.
pub mod ranges {
    /// `sim.dt`, s.
    pub const DT: (f64, f64, &str) = (1e-6, 0.1, "s");
    /// `sim.duration`, s.
    pub const DURATION: (f64, f64, &str) = (1e-6, 1e7, "s");
    /// Steps a run may take (`duration / dt`).
    pub const MAX_STEPS: f64 = 1e11;
    /// `sim.world_radius`, m.
    pub const WORLD_RADIUS: (f64, f64, &str) = (1e-3, 1e7, "m");
    /// Speeds (`target.speed`), m/s.
    pub const SPEED: (f64, f64, &str) = (0.0, 100.0, "m/s");
    /// Angles in degrees (directions, headings, orientations): ten turns either way.
    pub const ANGLE_DEG: (f64, f64, &str) = (-3600.0, 3600.0, "deg");
    /// Positions (`load.pose`), m.
    pub const POSITION: (f64, f64, &str) = (-1e6, 1e6, "m");
    /// Sizes of the load's outline (radius, sides), m; its coordinates lie within +- the top.
    pub const SHAPE: (f64, f64, &str) = (1e-3, 1e3, "m");
    /// Masses (load and robots), kg.
    pub const MASS: (f64, f64, &str) = (1e-6, 1e6, "kg");
    /// Moments of inertia, kg m².
    pub const INERTIA: (f64, f64, &str) = (1e-12, 1e12, "kg m^2");
    /// Forces (`max_force`), N, and the point-mass gains `k1`, `k2`, N.
    pub const FORCE: (f64, f64, &str) = (1e-9, 1e6, "N");
    /// Boundary layers of speeds, m/s.
    pub const LAYER_SPEED: (f64, f64, &str) = (1e-9, 1e3, "m/s");
    /// Boundary layer of a heading, rad.
    pub const LAYER_ANGLE: (f64, f64, &str) = (1e-9, 10.0, "rad");
    /// Differential-drive gains (torques N m, or accelerations m/s²) and limits.
    pub const DRIVE_GAIN: (f64, f64, &str) = (1e-9, 1e4, "N m (or m/s^2)");
    /// A robot's body, wheel and track sizes, m.
    pub const ROBOT_SIZE: (f64, f64, &str) = (1e-3, 10.0, "m");
    /// Arm length, m.
    pub const ARM: (f64, f64, &str) = (0.0, 100.0, "m");
    /// A wheel's inertia, kg m².
    pub const WHEEL_INERTIA: (f64, f64, &str) = (1e-12, 1e3, "kg m^2");
    /// A wheel's damping, N m s/rad.
    pub const DAMPING: (f64, f64, &str) = (1e-9, 1e3, "N m s/rad");
    /// Motor torque, N m.
    pub const TORQUE: (f64, f64, &str) = (1e-9, 1e4, "N m");
    /// A compliant grasp's stiffness, N/m.
    pub const STIFFNESS: (f64, f64, &str) = (1e-6, 1e9, "N/m");
    /// A compliant grasp's damping, N s/m.
    pub const GRASP_DAMPING: (f64, f64, &str) = (0.0, 1e6, "N s/m");
    /// Tyre friction coefficient.
    pub const FRICTION: (f64, f64, &str) = (1e-3, 10.0, "");
    /// Robots in a team.
    pub const MAX_ROBOTS: usize = 100_000;
    /// Vertices of a polygon.
    pub const MAX_VERTICES: usize = 10_000;
    /// Encoder counts per revolution.
    pub const COUNTS: (f64, f64, &str) = (1.0, 1e9, "counts");
    /// Compass errors (noise, bias, disturbance), deg.
    pub const COMPASS_DEG: (f64, f64, &str) = (0.0, 180.0, "deg");
    /// Compass random walk, deg per sqrt(s).
    pub const WALK: (f64, f64, &str) = (0.0, 1e3, "deg/sqrt(s)");
    /// Accelerometer errors, m/s².
    pub const ACCEL: (f64, f64, &str) = (0.0, 1e4, "m/s^2");
    /// Time constants and periods, s.
    pub const TIME: (f64, f64, &str) = (1e-4, 1e7, "s");
}

/// The problems found so far, each with its field path; the checks below add to it.
#[derive(Debug, Default)]
pub struct Check(pub Vec<FieldError>);

/// `(lowest, highest, unit)` of an accepted range.
pub type Range = (f64, f64, &'static str);

/// A number as a message shows it: scientific when huge or tiny (`1e308`, `1e-9`).
pub fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && (v.abs() >= 1e6 || v.abs() < 1e-4) { format!("{v:e}") } else { format!("{v}") }
}

/// A number with its unit.
pub fn with_unit(v: f64, unit: &str) -> String {
    if unit.is_empty() { num(v) } else { format!("{} {unit}", num(v)) }
}

impl Check {
    /// A problem at `path`.
    pub fn fail(&mut self, path: impl Into<String>, message: impl Into<String>) {
        self.0.push(FieldError { path: path.into(), message: message.into() });
    }
    /// `> 0` (finite).
    pub fn positive(&mut self, path: impl Into<String>, v: f64) {
        if !(v.is_finite() && v > 0.0) {
            self.fail(path, format!("must be > 0, got {v}"));
        }
    }
    /// Within `range` (non-finite values and those outside are errors).
    pub fn within(&mut self, path: impl Into<String>, v: f64, (lo, hi, unit): Range) {
        if !v.is_finite() {
            self.fail(path, format!("must be a finite number, got {v}"));
        } else if v < lo || v > hi {
            self.fail(path, format!("must be between {} and {}, got {}", num(lo), with_unit(hi, unit), num(v)));
        }
    }
    /// `> 0` and within `range` (its lower end the smallest meaningful value).
    pub fn positive_within(&mut self, path: impl Into<String>, v: f64, range: Range) {
        let path = path.into();
        if !(v.is_finite() && v > 0.0) {
            self.fail(path, format!("must be > 0, got {v}"));
        } else {
            self.within(path, v, range);
        }
    }
    /// `>= 0` and within `range`.
    pub fn non_negative_within(&mut self, path: impl Into<String>, v: f64, range: Range) {
        let path = path.into();
        if !(v.is_finite() && v >= 0.0) {
            self.fail(path, format!("must be >= 0, got {v}"));
        } else {
            self.within(path, v, range);
        }
    }
    /// A rate whose period is a whole number of steps: `hz` must give `1 / (hz dt)` within 1e-6 of a whole number >= 1.
    pub fn whole_steps(&mut self, path: &str, hz: f64, dt: f64) {
        self.positive_within(path, hz, (1e-6, 1e6, "Hz"));
        if hz.is_finite() && hz > 0.0 && dt.is_finite() && dt > 0.0 {
            let steps = period_steps(hz, dt);
            if steps < 1.0 - 1e-9 || (steps - steps.round()).abs() > 1e-6 * steps {
                self.fail(path, format!("must make its period a whole number (at least 1) of sim.dt = {dt} s steps, got {hz} Hz ({steps:.3} steps)"));
            }
        }
    }
}

/// A rate's period in steps of `dt`: `1 / (hz dt)` (a whole number for every rate a scene
/// may give: the sensors' encoders, the radio, the bearings, the supervisor).
pub fn period_steps(hz: f64, dt: f64) -> f64 {
    1.0 / (hz * dt)
}

/// A rate's period as a whole number of steps (at least 1), for a validated rate.
pub fn whole_period_steps(hz: f64, dt: f64) -> u64 {
    (period_steps(hz, dt).round() as u64).max(1)
}

/// A value to 6 significant digits, for suggestions in messages.
pub fn round_sig(v: f64) -> f64 {
    let scale = 10f64.powi(5 - v.abs().log10().floor() as i32);
    (v * scale).round() / scale
}
