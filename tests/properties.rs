//! Property tests: structurally valid scenes drawn across the whole valid range of every field
//! (`scene::validate::ranges`), with events, an arena, bearings with a radio and consensus, and
//! a waypoint supervisor drawn too, are accepted by validation, build, and step without a
//! panic, ending either finite or with a named `SimError`. proptest prints the failing scene
//! (shrunk) when one is found.

use cotransport::run::app::Simulation;
use cotransport::scene::{
    ControllerSpec, DiffDriveSpec, LoadSpec, PoseSpec, RobotKind, RobotSpec, Scene, ShapeSpec, SimSettings, TargetSpec,
};
use cotransport::sim::arena::{ArenaSpec, ObstacleSpec, WallsSpec};
use cotransport::sim::events::{EventSpec, TimedEvent};
use cotransport::sim::radio::{BearingSpec, ConsensusGains, RadioSpec};
use cotransport::sim::sensors::noise::SensorSpec;
use cotransport::sim::supervisor::SupervisorSpec;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// Log-uniform over `[lo, hi]`.
fn log(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (0.0..=1.0f64).prop_map(move |u| (lo.ln() + u * (hi.ln() - lo.ln())).exp().clamp(lo, hi))
}

/// A load shape and its inscribed radius about the origin (robots are placed inside it).
fn shape() -> impl Strategy<Value = (ShapeSpec, f64)> {
    prop_oneof![
        (log(1e-3, 2e3), log(1e-3, 2e3)).prop_map(|(w, h)| (ShapeSpec::Box(w, h), 0.5 * w.min(h))),
        log(1e-3, 1e3).prop_map(|r| (ShapeSpec::Circle(r), r * 0.99)),
        (3usize..12, log(0.01, 500.0), prop::collection::vec(0.7..1.0f64, 12)).prop_map(|(n, r, jitter)| {
            // A star-shaped polygon: one vertex per sector, radius jittered.
            let v: Vec<(f64, f64)> = (0..n)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / n as f64;
                    (r * jitter[k] * a.cos(), r * jitter[k] * a.sin())
                })
                .collect();
            (ShapeSpec::Polygon(v), 0.7 * r * (std::f64::consts::PI / n as f64).cos())
        }),
    ]
}

fn drive() -> impl Strategy<Value = DiffDriveSpec> {
    (
        (log(1e-3, 10.0), prop::option::of(log(1e-12, 1e12)), log(1e-3, 10.0), log(1e-3, 10.0), log(1e-12, 1e3)),
        (log(1e-9, 1e3), log(1e-9, 1e4), log(1e-3, 10.0), 0.0..100.0f64, any::<bool>()),
    )
        .prop_map(
            |(
                (body_radius, inertia, wheel_radius, track_width, wheel_inertia),
                (damping, max_torque, friction, arm, yaw),
            )| {
                DiffDriveSpec {
                    body_radius,
                    inertia,
                    wheel_radius,
                    track_width,
                    wheel_inertia,
                    damping,
                    max_torque,
                    friction,
                    arm_length: arm,
                    arm_yaw: yaw,
                }
            },
        )
}

/// Noisy sensors, the encoders read every `1..10_000` steps of the scene's `dt`.
fn sensors() -> impl Strategy<Value = (SensorSpec, u32)> {
    (
        (any::<bool>(), log(1.0, 1e9), 1u32..10_000, 0.0..180.0f64, -180.0..180.0f64, 0.0..1e3f64),
        (0.0..180.0f64, log(1e-4, 1e7), 0.0..1e4f64, -1e4..1e4f64, log(1e-4, 1e7), log(1e-4, 1e7)),
    )
        .prop_map(|((noise, counts, every, cn, cb, walk), (dist, period, an, ab, th, ts))| {
            let spec = SensorSpec {
                noise,
                counts_per_rev: counts,
                encoder_hz: 1.0, // set from the scene's dt below
                compass_noise_deg: cn,
                compass_bias_deg: cb,
                compass_walk_deg_per_sqrt_s: walk,
                compass_disturbance_deg: dist,
                compass_disturbance_period_s: period,
                accel_noise: an,
                accel_bias: ab,
                tau_heading_s: th,
                tau_speed_s: ts,
            };
            (spec, every)
        })
}

/// One robot's own values: where (a fraction of the inscribed radius, an angle), its mass,
/// its force limit, its heading and its drive.
type RobotDraw = (f64, f64, f64, f64, f64, DiffDriveSpec);

fn robot() -> impl Strategy<Value = RobotDraw> {
    (0.0..1.0f64, 0.0..std::f64::consts::TAU, log(1e-6, 1e6), log(1e-9, 1e6), -3600.0..3600.0f64, drive())
}

/// One event's draws: its time (a fraction of the run), its kind, a robot (a fraction of the
/// team), and three numbers for its values.
type EventDraw = (f64, usize, f64, f64, f64, f64);

/// A supervisor's draws: its waypoints, its speed and tolerance (unit draws), its period and
/// latency in steps.
type SupervisorDraw = (Vec<(f64, f64)>, f64, f64, u64, u64);

/// What a scene may have besides its team: events, an arena, bearings with a radio and
/// consensus, a supervisor (each drawn on or off, with its numbers as unit draws).
#[derive(Debug, Clone)]
struct Extras {
    events: Vec<EventDraw>,
    arena: Option<(f64, f64, f64)>,
    radio: Option<(f64, f64, f64, u64, u64, f64)>,
    supervisor: Option<SupervisorDraw>,
}

fn extras() -> impl Strategy<Value = Extras> {
    let event = (0.0..0.95f64, 0usize..7, 0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64);
    (
        prop::collection::vec(event, 0..5),
        prop::option::of((0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64)),
        prop::option::of((0.0..180.0f64, 0.0..180.0f64, 0.0..0.9f64, 1u64..20, 0u64..10, 0.0..1.0f64)),
        prop::option::of((
            prop::collection::vec((-1e3..1e3f64, -1e3..1e3f64), 1..4),
            0.0..1.0f64,
            0.0..1.0f64,
            1u64..50,
            0u64..100,
        )),
    )
        .prop_map(|(events, arena, radio, supervisor)| Extras { events, arena, radio, supervisor })
}

/// Puts the extras into a valid scene: every drawn value within its range, and the arena
/// drawn around everything (walls beyond the farthest robot body, a post between them).
fn with_extras(mut scene: Scene, x: Extras) -> Scene {
    let n = scene.robots.len();
    let dt = scene.sim.dt;
    let diff_drive = scene.robot_kind() == RobotKind::DiffDrive;
    let log = |u: f64, lo: f64, hi: f64| (lo.ln() + u * (hi.ln() - lo.ln())).exp().clamp(lo, hi);
    for (at, kind, who, a, b, c) in x.events {
        let robot = ((who * n as f64) as usize).min(n - 1);
        let point = scene.robots[robot].grip();
        let event = match kind {
            0 => EventSpec::FailRobot { robot },
            1 => EventSpec::StuckRobot { robot },
            2 => EventSpec::RecoverRobot { robot },
            3 => EventSpec::SetTarget { speed: 100.0 * a, direction_deg: 7200.0 * b - 3600.0, robots: None },
            4 => EventSpec::Push {
                force: (log(a, 1e-6, 1e3) * (c - 0.5).signum(), log(b, 1e-6, 1e3)),
                point,
                duration: log(c, 1e-6, 1e7),
            },
            5 => EventSpec::AddMass { mass: log(a, 1e-6, 1e6), point },
            _ if diff_drive => EventSpec::SensorBias { robot, heading_deg: 360.0 * a - 180.0 },
            _ => EventSpec::RecoverRobot { robot },
        };
        scene.events.push(TimedEvent { at: at * scene.sim.duration, event });
    }
    if let Some((bias, noise, loss, every, delay, eps)) = x.radio {
        scene.bearing = Some(BearingSpec { bias_deg: bias, noise_deg: noise, hz: None });
        scene.radio = Some(RadioSpec {
            rate_hz: 1.0 / (every as f64 * dt),
            range_m: Some(1e6),
            graph: None,
            loss,
            delay_steps: delay,
        });
        // eps max_degree + beta < 1 on any graph of n robots (degree at most n - 1).
        scene.consensus = Some(ConsensusGains { eps: (0.99 * eps / n as f64).max(1e-9), beta: 0.0 });
    }
    if let Some((points, speed, tolerance, every, latency)) = x.supervisor {
        scene.supervisor = Some(SupervisorSpec::Waypoints {
            points,
            speed: log(speed, 1e-3, 100.0),
            tolerance: log(tolerance, 1e-6, 1e3),
            rate_hz: 1.0 / (every as f64 * dt),
            latency_s: latency as f64 * dt,
        });
    }
    if let Some((margin, post, friction)) = x.arena {
        // Everything within `reach` of the origin: the load (moved to it) and the robots' bodies.
        scene.load.pose.x = 0.0;
        scene.load.pose.y = 0.0;
        let t = scene.load.pose.theta_deg.to_radians();
        let load = scene.load_polygon().vertices.iter().map(|v| v[0].hypot(v[1])).fold(0.0, f64::max);
        let bodies = scene
            .robots
            .iter()
            .map(|r| {
                let grip = (t.cos() * r.grip().0 - t.sin() * r.grip().1, t.sin() * r.grip().0 + t.cos() * r.grip().1);
                match r.drive {
                    Some(d) => {
                        let h = r.heading_deg.unwrap_or(scene.load.pose.theta_deg).to_radians();
                        (grip.0 - d.arm_length * h.cos()).hypot(grip.1 - d.arm_length * h.sin()) + d.body_radius
                    }
                    None => grip.0.hypot(grip.1),
                }
            })
            .fold(0.0, f64::max);
        let reach = load.max(bodies);
        let gap = reach * (0.01 + margin) + 1e-3;
        let r = (reach * 0.2 * post).max(1e-3);
        let centre = reach + gap + r;
        let half = centre + r + gap;
        scene.arena = Some(ArenaSpec {
            walls: Some(WallsSpec::Box(2.0 * half, 2.0 * half)),
            obstacles: vec![ObstacleSpec::Circle { center: (centre, 0.0), radius: r }],
            friction: 2.0 * friction,
            restitution: friction,
        });
    }
    scene
}

fn scene() -> impl Strategy<Value = Scene> {
    (base_scene(), extras()).prop_map(|(s, x)| with_extras(s, x))
}

fn base_scene() -> impl Strategy<Value = Scene> {
    (
        (log(1e-6, 0.1), 1u64..50, log(1.0, 1e7), 0.0..100.0f64, -3600.0..3600.0f64, any::<u64>()),
        (shape(), log(1e-6, 1e6), prop::option::of(log(1e-12, 1e12)), -1e6..1e6f64, -1e6..1e6f64, -3600.0..3600.0f64),
        (any::<bool>(), prop::collection::vec(robot(), 1..12)),
        (
            log(1e-9, 1e6),
            log(1e-9, 1e6),
            log(1e-9, 1e3),
            log(1e-9, 1e3),
            log(1e-9, 10.0),
            prop::option::of(log(1e-9, 1e4)),
        ),
        (log(1e-9, 1e4), log(1e-9, 1e4), prop::option::of(sensors())),
    )
        .prop_map(|(sim, load, team, gains, dd)| {
            let (dt, record_every, world_radius, speed, direction, seed) = sim;
            let ((shape, inscribed), mass, inertia, x, y, theta) = load;
            let (diff_drive, draws) = team;
            let (k1, k2, e1, e2, eh, accel) = gains;
            let (k_h, k_v, sensor) = dd;
            // A uniform plate's inertia needs the shape's centroid at the origin: every shape
            // here is centred except the jittered polygon, which then gets one.
            let inertia = match shape {
                ShapeSpec::Polygon(_) => Some(inertia.unwrap_or(1.0)),
                _ => inertia,
            };
            let kind = if diff_drive { RobotKind::DiffDrive } else { RobotKind::PointMass };
            let robots: Vec<RobotSpec> = draws
                .iter()
                .map(|&(u, a, m, max_force, heading, d)| {
                    let r = inscribed * u.sqrt();
                    RobotSpec {
                        kind,
                        attach: Some((r * a.cos(), r * a.sin())),
                        start: None,
                        mass: m,
                        max_force: (!diff_drive).then_some(max_force),
                        heading_deg: diff_drive.then_some(heading),
                        drive: diff_drive.then_some(d),
                        role: Default::default(),
                        radius: None,
                        grasp: Default::default(),
                        breaks_at_n: None,
                        grip_sensor: None,
                    }
                })
                .collect();
            // Differential-drive robots are discs that must not overlap at the start (a
            // validation rule): keep those clear of the ones kept before them.
            let robots: Vec<RobotSpec> = {
                let centre = |r: &RobotSpec| {
                    let t = theta.to_radians();
                    let (gx, gy) = (
                        x + t.cos() * r.grip().0 - t.sin() * r.grip().1,
                        y + t.sin() * r.grip().0 + t.cos() * r.grip().1,
                    );
                    let d = r.drive.unwrap_or_default();
                    let h = r.heading_deg.unwrap_or(theta).to_radians();
                    (gx - d.arm_length * h.cos(), gy - d.arm_length * h.sin(), d.body_radius)
                };
                let mut kept: Vec<RobotSpec> = Vec::new();
                for r in robots {
                    let (cx, cy, cr) = centre(&r);
                    let clear = !diff_drive
                        || kept.iter().all(|k| {
                            let (kx, ky, kr) = centre(k);
                            (cx - kx).hypot(cy - ky) > cr + kr + 1e-9
                        });
                    if clear {
                        kept.push(r);
                    }
                }
                kept
            };
            let controller = if diff_drive {
                ControllerSpec::HeadingSpeed(cotransport::sim::control::HeadingSpeedGains {
                    k_h,
                    k_v,
                    eps_h: eh,
                    eps_v: e2,
                    accel_limit: accel,
                })
            } else {
                ControllerSpec::SlidingMode(cotransport::sim::control::SlidingModeGains { k1, k2, eps1: e1, eps2: e2 })
            };
            Scene {
                name: "property".into(),
                description: String::new(),
                sim: SimSettings {
                    dt,
                    duration: 100.0 * dt,
                    record_interval: record_every as f64 * dt,
                    seed,
                    world_radius,
                },
                target: TargetSpec { speed, direction_deg: direction },
                load: LoadSpec {
                    shape,
                    mass,
                    inertia,
                    pose: PoseSpec { x, y, theta_deg: theta },
                    drag: None,
                    ground_friction: None,
                },
                robots,
                controller,
                sensors: if diff_drive {
                    sensor.map(|(s, every)| SensorSpec { encoder_hz: 1.0 / (every as f64 * dt), ..s })
                } else {
                    None
                },
                events: Vec::new(),
                supervisor: None,
                compare: None,
                bearing: None,
                radio: None,
                consensus: None,
                arena: None,
                goal: None,
                vision: None,
                custom_laws: Default::default(),
            }
        })
}

proptest! {
    // A fixed seed: a failure replays as it is, and proptest prints the shrunk scene.
    #![proptest_config(ProptestConfig {
        cases: 500,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(2026),
        ..ProptestConfig::default()
    })]

    #[test]
    fn valid_scenes_run_without_panicking(scene in scene()) {
        let text = scene.to_ron();
        let parsed = Scene::from_ron_str(&text, "property.ron");
        prop_assert!(parsed.is_ok(), "a scene within every range is valid: {:?}\n{}", parsed.err(), text);
        let scene = parsed.unwrap();
        let mut sim = Simulation::try_new(&scene).map_err(|e| TestCaseError::fail(e.to_string()))?;
        match sim.run(100) {
            Ok(_) => {
                let s = sim.load_state();
                prop_assert!(s.position.is_finite() && s.velocity.is_finite() && s.omega.is_finite(), "{s:?}");
            }
            Err(e) => {
                prop_assert!(!e.internal, "a named SimError, not a caught panic: {e}");
                // Joints that one Gauss–Seidel iteration holds do not break the energy budget:
                // there it would be a false alarm. Contacts can (rapier's contact solver
                // corrects penetration with velocity, and a wall 2 mm away is hit at 0.5 m/s in
                // a drawn scene): after a contact the budget's alarm is a named failure like
                // another.
                let touched = sim.summary().contacts > 0;
                let light = !touched
                    && (scene.robot_kind() == RobotKind::PointMass
                        || cotransport::sim::robot::joint_mass_ratio(&scene) <= 2.0);
                prop_assert!(!(light && e.reason.contains("kinetic energy")), "{e}\n{text}");
            }
        }
    }
}
