//! Noisy sensors of a differential-drive robot and the complementary filter that turns them
//! into the state estimate its controller reads (the paper's hardware experiment, Sec. VII).
//!
//! # Sensor models (per robot, each with its own seeded random stream)
//! - **Wheel encoders**: `counts_per_rev` counts per wheel revolution, read at `encoder_hz`
//!   (every `1 / (encoder_hz dt)` steps: validation requires a whole number); the measured
//!   wheel speed is the change in (whole) counts over the sample period, held between
//!   samples. Quantization: `2 pi / counts_per_rev / T` rad/s.
//! - **Compass**: true heading + a constant bias + a slowly wandering error + an optional
//!   sinusoidal disturbance (amplitude, period, a random phase per robot) + white noise. The
//!   wandering error is a random walk, each robot its own (the room's magnetic field bends
//!   differently along each path): every step it moves by a normal increment of standard
//!   deviation `compass_walk_deg_per_sqrt_s * sqrt(dt)`, so its variance grows as
//!   `walk^2 t` (1.64 deg of standard deviation after 30 s at the default 0.3 deg/sqrt(s)).
//! - **Accelerometer** (forward axis): true forward acceleration + bias + white noise.
//!
//! Defaults are assumptions of this project (a Pheeno's encoders are quadrature encoders on
//! 100:1 gear motors; its compass/accelerometer is an LSM303-class part): 1200 counts/rev at
//! 50 Hz, compass noise 2 deg, bias 0, a wandering error of 0.3 deg per square-root second
//! (about 1.6 deg after 30 s), no sinusoidal disturbance, accelerometer noise 0.05 m/s^2 and
//! bias 0.01 m/s^2.
//!
//! # Complementary filter
//! Heading: the odometric turn `r (d th_R - d th_L) / L` from the encoders is integrated
//! (high frequencies), and the estimate is pulled towards the compass with time constant
//! `tau_heading` (low frequencies): `h += d_odo; h += dt/(tau+dt) wrap(compass - h)`. A
//! compass disturbance faster than `tau` is attenuated by `1/sqrt(1 + (w tau)^2)`; compass
//! white noise of std `s` leaves about `s sqrt(dt / 2 tau)`; a **constant compass bias passes
//! through in full** (the compass is the only absolute heading reference these sensors have).
//! Speed: the accelerometer is integrated and the estimate pulled towards the encoder speed
//! with time constant `tau_speed`, smoothing the encoders' quantization.

use crate::sim::physics::wrap_angle;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// The sensors and filter of a scene's differential-drive robots (scene field `sensors`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSpec {
    /// Sensor errors on (`false`: ideal readings through the same filter).
    pub noise: bool,
    /// Encoder counts per wheel revolution.
    pub counts_per_rev: f64,
    /// Encoder sample rate, Hz.
    pub encoder_hz: f64,
    /// Compass white noise, standard deviation, deg.
    pub compass_noise_deg: f64,
    /// Compass constant bias, deg.
    pub compass_bias_deg: f64,
    /// Compass wandering error: random-walk intensity, deg per square-root second.
    pub compass_walk_deg_per_sqrt_s: f64,
    /// Compass slow disturbance amplitude, deg.
    pub compass_disturbance_deg: f64,
    /// Compass slow disturbance period, s.
    pub compass_disturbance_period_s: f64,
    /// Accelerometer white noise, standard deviation, m/s².
    pub accel_noise: f64,
    /// Accelerometer bias, m/s².
    pub accel_bias: f64,
    /// Filter time constant of the heading (compass weight), s.
    pub tau_heading_s: f64,
    /// Filter time constant of the speed (encoder weight), s.
    pub tau_speed_s: f64,
}

impl Default for SensorSpec {
    fn default() -> Self {
        SensorSpec {
            noise: true,
            counts_per_rev: 1200.0,
            encoder_hz: 50.0,
            compass_noise_deg: 2.0,
            compass_bias_deg: 0.0,
            compass_walk_deg_per_sqrt_s: 0.3,
            compass_disturbance_deg: 0.0,
            compass_disturbance_period_s: 20.0,
            accel_noise: 0.05,
            accel_bias: 0.01,
            tau_heading_s: 1.0,
            tau_speed_s: 0.2,
        }
    }
}

impl SensorSpec {
    /// Whether the sensors draw random errors (white noise, a random walk, a disturbance of
    /// random phase); biases and quantization are deterministic.
    pub fn is_random(&self) -> bool {
        self.noise
            && (self.compass_noise_deg > 0.0
                || self.compass_walk_deg_per_sqrt_s > 0.0
                || self.compass_disturbance_deg > 0.0
                || self.accel_noise > 0.0)
    }
}

/// SplitMix64: a small, fast, seedable generator (one stream per robot and trial).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The stream of robot `index` in a run seeded `seed`.
    pub fn stream(seed: u64, index: u64) -> SplitMix64 {
        let mut s = SplitMix64(seed ^ 0x9E37_79B9_7F4A_7C15u64.wrapping_mul(index + 1));
        s.next_u64();
        s
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `(0, 1]`.
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller).
    pub fn gaussian(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (TAU * v).cos()
    }
}

/// The filter's state: the estimate the controller reads.
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct ComplementaryFilter {
    /// Estimated heading, rad (unwrapped).
    pub heading: f64,
    /// Estimated forward speed, m/s.
    pub speed: f64,
}

impl ComplementaryFilter {
    /// One update over `dt` (s) from the odometric turn (rad), the encoder speed (m/s), the
    /// compass heading (rad) and the forward acceleration (m/s²).
    pub fn update(&mut self, spec: &SensorSpec, dt: f64, odo_turn: f64, encoder_speed: f64, compass: f64, accel: f64) {
        self.heading += odo_turn;
        self.heading += dt / (spec.tau_heading_s + dt) * wrap_angle(compass - self.heading);
        self.speed += accel * dt;
        self.speed += dt / (spec.tau_speed_s + dt) * (encoder_speed - self.speed);
    }
}

/// One robot's sensors: their state and random stream.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SensorSuite {
    /// Parameters.
    pub spec: SensorSpec,
    rng: SplitMix64,
    /// Phase of the compass disturbance, rad.
    phase: f64,
    /// True wheel angles since the start (right, left), rad.
    angle: [f64; 2],
    /// Counts at the last sample (right, left).
    counts: [f64; 2],
    /// Held measured wheel speeds (right, left), rad/s.
    held: [f64; 2],
    /// Steps between two encoder samples.
    sample_every: u64,
    /// Steps since the last encoder sample.
    since_sample: u64,
    /// Step length, s.
    dt: f64,
    /// Previous true forward speed, m/s (for the accelerometer).
    last_forward: f64,
    /// The compass's wandering error now, rad.
    walk: f64,
}

/// A set of readings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Readings {
    /// Measured wheel speeds (right, left), rad/s.
    pub wheels: [f64; 2],
    /// Change of the measured wheel angles over this step (right, left), rad.
    pub wheel_turn: [f64; 2],
    /// Compass heading, rad.
    pub compass: f64,
    /// Forward acceleration, m/s².
    pub accel: f64,
}

impl SensorSuite {
    /// The sensors of robot `index` in a run seeded `seed`, read every step of `dt` seconds.
    pub fn new(spec: SensorSpec, seed: u64, index: u64, dt: f64) -> SensorSuite {
        let mut rng = SplitMix64::stream(seed, index);
        let phase = TAU * rng.uniform();
        SensorSuite {
            spec,
            rng,
            phase,
            angle: [0.0; 2],
            counts: [0.0; 2],
            held: [0.0; 2],
            sample_every: crate::sim::spec::whole_period_steps(spec.encoder_hz, dt),
            since_sample: 0,
            dt,
            last_forward: 0.0,
            walk: 0.0,
        }
    }

    /// The compass's wandering error now, rad.
    pub fn compass_walk(&self) -> f64 {
        self.walk
    }

    /// The encoder sample period that runs, s (a whole number of steps).
    pub fn encoder_period(&self) -> f64 {
        self.sample_every as f64 * self.dt
    }

    /// Reads the sensors after a step at time `t` (s), from the true wheel speeds (rad/s),
    /// heading (rad) and forward speed (m/s).
    pub fn read(&mut self, t: f64, wheels: [f64; 2], heading: f64, forward: f64) -> Readings {
        let (s, dt) = (self.spec, self.dt);
        let accel_true = (forward - self.last_forward) / dt;
        self.last_forward = forward;
        let before = self.counts;
        let mut turn = [0.0; 2];
        for (angle, w) in self.angle.iter_mut().zip(wheels) {
            *angle += w * dt;
        }
        if !s.noise {
            return Readings {
                wheels,
                wheel_turn: [wheels[0] * dt, wheels[1] * dt],
                compass: heading,
                accel: accel_true,
            };
        }
        let tick = TAU / s.counts_per_rev;
        self.since_sample += 1;
        if self.since_sample >= self.sample_every {
            let period = self.since_sample as f64 * dt;
            for k in 0..2 {
                let counts = (self.angle[k] / tick).floor();
                self.held[k] = (counts - self.counts[k]) * tick / period;
                self.counts[k] = counts;
                turn[k] = (counts - before[k]) * tick;
            }
            self.since_sample = 0;
        }
        // The random walk: an increment of std `walk sqrt(dt)` every step (drawn even when the
        // walk is 0, so that turning it on changes nothing else of the robot's stream).
        self.walk += s.compass_walk_deg_per_sqrt_s.to_radians() * dt.sqrt() * self.rng.gaussian();
        let disturbance =
            s.compass_disturbance_deg.to_radians() * (TAU * t / s.compass_disturbance_period_s + self.phase).sin();
        let compass = heading
            + s.compass_bias_deg.to_radians()
            + self.walk
            + disturbance
            + s.compass_noise_deg.to_radians() * self.rng.gaussian();
        let accel = accel_true + s.accel_bias + s.accel_noise * self.rng.gaussian();
        Readings { wheels: self.held, wheel_turn: turn, compass, accel }
    }
}

/// Checks `sensors: (...)` for a team of `kind` stepped at `dt` (s): differential-drive teams
/// only, every value within its range, the encoders' rate a whole number of steps when noisy.
pub fn validate(c: &mut crate::sim::spec::Check, sensors: &SensorSpec, kind: crate::sim::robot::RobotKind, dt: f64) {
    use crate::sim::robot::RobotKind;
    use crate::sim::spec::{ranges::*, round_sig};
    if kind != RobotKind::DiffDrive {
        c.fail("sensors", format!("noisy sensors are modelled for DiffDrive teams only, got a {} team", kind.name()));
    }
    c.positive_within("sensors.counts_per_rev", sensors.counts_per_rev, COUNTS);
    c.positive_within("sensors.encoder_hz", sensors.encoder_hz, (1.0 / TIME.1, 1e6, "Hz"));
    let hz = sensors.encoder_hz;
    // (Ideal readings, `noise: false`, read the encoders every step: no rate to check.)
    if sensors.noise && hz.is_finite() && hz > 0.0 && dt.is_finite() && dt > 0.0 {
        // The encoders are read every whole number of steps: a rate between two would
        // silently run at another one (and the motor servo is tuned to the rate).
        let steps = crate::sim::spec::period_steps(hz, dt);
        if steps < 1.0 - 1e-9 {
            c.fail(
                "sensors.encoder_hz",
                format!("must be at most 1 / sim.dt = {} Hz (one sample a step), got {hz}", 1.0 / dt),
            );
        } else if (steps - steps.round()).abs() > 1e-6 * steps {
            let (lo, hi) = (steps.floor().max(1.0), steps.ceil());
            c.fail(
                "sensors.encoder_hz",
                format!(
                    "must make its period a whole number of sim.dt = {} s steps, got {hz} Hz ({steps:.3} steps; {} Hz or {} Hz would do)",
                    dt,
                    round_sig(1.0 / (hi * dt)),
                    round_sig(1.0 / (lo * dt))
                ),
            );
        }
    }
    c.non_negative_within("sensors.compass_noise_deg", sensors.compass_noise_deg, COMPASS_DEG);
    c.within("sensors.compass_bias_deg", sensors.compass_bias_deg, (-COMPASS_DEG.1, COMPASS_DEG.1, "deg"));
    c.non_negative_within("sensors.compass_walk_deg_per_sqrt_s", sensors.compass_walk_deg_per_sqrt_s, WALK);
    c.non_negative_within("sensors.compass_disturbance_deg", sensors.compass_disturbance_deg, COMPASS_DEG);
    c.positive_within("sensors.compass_disturbance_period_s", sensors.compass_disturbance_period_s, TIME);
    c.non_negative_within("sensors.accel_noise", sensors.accel_noise, ACCEL);
    c.within("sensors.accel_bias", sensors.accel_bias, (-ACCEL.1, ACCEL.1, "m/s^2"));
    c.positive_within("sensors.tau_heading_s", sensors.tau_heading_s, TIME);
    c.positive_within("sensors.tau_speed_s", sensors.tau_speed_s, TIME);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A robot turning and speeding up along a known trajectory.
    fn truth(t: f64) -> (f64, f64) {
        let heading = 0.5 * (0.3 * t).sin() + 0.1 * t;
        let speed = 0.1 * (1.0 - (-t).exp());
        (heading, speed)
    }

    /// (t, filter heading error, filter speed error, raw compass error, compass walk).
    type Sample = (f64, f64, f64, f64, f64);

    /// The samples of a run.
    fn run(spec: SensorSpec, seconds: f64) -> Vec<Sample> {
        let (dt, r, l) = (1e-3, 0.016, 0.1);
        let mut sensors = SensorSuite::new(spec, 7, 0, dt);
        let (h0, _) = truth(0.0);
        let mut filter = ComplementaryFilter { heading: h0, speed: 0.0 };
        let mut out = Vec::new();
        let mut k = 0u64;
        while (k as f64) * dt < seconds {
            k += 1;
            let t = k as f64 * dt;
            let (h, v) = truth(t);
            let (h_prev, _) = truth(t - dt);
            let w = (h - h_prev) / dt;
            // Wheel speeds of that motion: v = r (R + L)/2, w = r (R - L)/L.
            let wheels = [(v + w * l / 2.0) / r, (v - w * l / 2.0) / r];
            let read = sensors.read(t, wheels, h, v);
            let odo = r * (read.wheel_turn[0] - read.wheel_turn[1]) / l;
            let enc = r * 0.5 * (read.wheels[0] + read.wheels[1]);
            filter.update(&spec, dt, odo, enc, read.compass, read.accel);
            out.push((t, filter.heading - h, filter.speed - v, read.compass - h, sensors.compass_walk()));
        }
        out
    }

    #[test]
    fn the_filter_cuts_the_white_noise_and_passes_the_slow_walk() {
        let spec = SensorSpec { compass_walk_deg_per_sqrt_s: 2.0, ..SensorSpec::default() };
        let errs = run(spec, 60.0);
        let after = |e: &&Sample| e.0 > 5.0;
        // The walk (2 deg/sqrt(s)) is slow against tau = 1 s, so the estimate follows the
        // walking compass: its error is the walk, up to the lag of a first-order filter
        // behind a random walk, whose stationary std is walk sqrt(tau / 2) = 1.41 deg, plus
        // what is left of the white noise and the quantized odometry. Measured
        // with this seed: rms 1.27 deg, 4.0 deg at most. Bounds: rms within 35 % of 1.41 deg
        // (55 s hold ~27 filter time constants: the rms of one run scatters by ~15 %), and
        // 4.5 deg at most. A walk that the filter did not pass, or one it amplified, fails.
        let lag: Vec<f64> = errs.iter().filter(after).map(|e| e.1 - e.4).collect();
        let off_walk = lag.iter().map(|e| e.abs()).fold(0.0, f64::max);
        let rms_lag = (lag.iter().map(|e| e * e).sum::<f64>() / lag.len() as f64).sqrt().to_degrees();
        let walked = errs.iter().map(|e| e.4.abs()).fold(0.0, f64::max);
        println!(
            "estimate - walk: rms {rms_lag} deg, {} deg at most; the walk went {} deg",
            off_walk.to_degrees(),
            walked.to_degrees()
        );
        let expected = 2.0 * (1.0f64 / 2.0).sqrt();
        assert!((rms_lag / expected - 1.0).abs() < 0.35, "rms of estimate - walk {rms_lag} deg, expected {expected}");
        assert!(off_walk < 4.5f64.to_radians(), "estimate - walk: {} deg", off_walk.to_degrees());
        assert!(walked > 5f64.to_radians(), "the walk went {} deg from zero", walked.to_degrees());
        // The white noise alone (no walk): the estimate's error is tiny against the raw
        // compass's 2 deg. Std of the estimate's error: about s sqrt(dt / 2 tau) = 0.045 deg
        // from the noise, plus the quantized odometry; measured 0.075 deg, bound 0.1 deg.
        let quiet = run(SensorSpec { compass_walk_deg_per_sqrt_s: 0.0, ..SensorSpec::default() }, 30.0);
        let rms = |f: &dyn Fn(&Sample) -> f64| {
            let v: Vec<f64> = quiet.iter().filter(|e| e.0 > 5.0).map(f).collect();
            (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt().to_degrees()
        };
        let (est, raw) = (rms(&|e| e.1), rms(&|e| e.3));
        println!("rms error: raw compass {raw} deg, estimate {est} deg");
        assert!((raw - 2.0).abs() < 0.05, "raw compass rms error {raw} deg (2 deg of white noise)");
        assert!(est < 0.1, "filtered rms error {est} deg");
        let speed_worst = quiet.iter().skip(5000).map(|e| e.2.abs()).fold(0.0, f64::max);
        assert!(speed_worst < 0.01, "speed error {speed_worst} m/s");
    }

    #[test]
    fn the_compass_walk_variance_grows_as_walk_squared_t() {
        // 2,000 robots' compasses, each its own stream, with only the walk on: the error's
        // variance over the robots is walk^2 t. The sample variance of n normal draws has a
        // relative standard deviation sqrt(2 / n) = 3.2 %; bound 10 % (3 sigma).
        let walk_deg = 5.0;
        let spec = SensorSpec {
            compass_noise_deg: 0.0,
            compass_walk_deg_per_sqrt_s: walk_deg,
            accel_noise: 0.0,
            accel_bias: 0.0,
            ..SensorSpec::default()
        };
        let dt = 1e-3;
        let n = 2000;
        let mut suites: Vec<SensorSuite> = (0..n).map(|i| SensorSuite::new(spec, 11, i, dt)).collect();
        let mut errors_at = Vec::new();
        for k in 1..=5000u64 {
            let t = k as f64 * dt;
            let errors: Vec<f64> = suites.iter_mut().map(|s| s.read(t, [0.0; 2], 0.3, 0.0).compass - 0.3).collect();
            if k == 1250 || k == 5000 {
                errors_at.push((t, errors));
            }
        }
        for (t, errors) in &errors_at {
            let mean = errors.iter().sum::<f64>() / n as f64;
            let var = errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            let expected = walk_deg.to_radians().powi(2) * t;
            assert!((var / expected - 1.0).abs() < 0.1, "t = {t} s: variance {var} rad^2, walk^2 t = {expected}");
        }
    }

    #[test]
    fn fast_compass_disturbance_is_rejected_constant_bias_passes() {
        // A 5 deg disturbance with a 0.5 s period: a first-order filter with tau = 1 s keeps
        // 1/sqrt(1 + (2 pi / 0.5)^2) = 8 % of it, 0.4 deg.
        let fast = SensorSpec {
            compass_noise_deg: 0.0,
            compass_walk_deg_per_sqrt_s: 0.0,
            compass_disturbance_deg: 5.0,
            compass_disturbance_period_s: 0.5,
            accel_noise: 0.0,
            accel_bias: 0.0,
            ..SensorSpec::default()
        };
        let worst = run(fast, 20.0).iter().skip(5000).map(|e| e.1.abs()).fold(0.0, f64::max);
        assert!(worst < 0.6f64.to_radians(), "heading error {} deg", worst.to_degrees());
        // A constant 3 deg bias: the estimate converges to the biased compass (documented).
        let biased = SensorSpec { compass_bias_deg: 3.0, compass_disturbance_deg: 0.0, compass_noise_deg: 0.0, ..fast };
        let last = run(biased, 20.0).last().unwrap().1;
        assert!((last - 3f64.to_radians()).abs() < 0.2f64.to_radians(), "final error {} deg", last.to_degrees());
    }

    #[test]
    fn streams_are_seeded_and_distinct() {
        let a: Vec<u64> = (0..4).map(|_| SplitMix64::stream(1, 0).next_u64()).collect();
        assert!(a.iter().all(|x| *x == a[0]), "same seed, same stream");
        assert_ne!(SplitMix64::stream(1, 0).next_u64(), SplitMix64::stream(1, 1).next_u64());
        assert_ne!(SplitMix64::stream(1, 0).next_u64(), SplitMix64::stream(2, 0).next_u64());
        let mut g = SplitMix64::stream(3, 0);
        let xs: Vec<f64> = (0..20_000).map(|_| g.gaussian()).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(mean.abs() < 0.03 && (var - 1.0).abs() < 0.05, "mean {mean}, var {var}");
    }
}
