//! Parameter sweeps: a grid of scenes made from one scene by setting parameters to lists of
//! values (`--set PARAM=VALUES`), run in parallel, one tidy row per run in `sweep.csv`.
//!
//! **Values.** A comma-separated list of items, each a number (`0.4`), an inclusive range
//! `A:B` (step 1) or `A:B:STEP`, `lin(A,B,N)` (N evenly spaced values from A to B) or
//! `log(A,B,N)` (N log-spaced): `k=0.1,0.2,0.4`, `robots=2:10`, `load_mass=lin(0.5,2,4)`,
//! `eps=log(1e-3,1e-1,5)`.
//!
//! **Parameters.** Short names: `robots` (team size: a new team of that many robots evenly
//! spaced along the load's outline, each a copy of robot 0), `k` (both gains `k1 = k2` of the
//! point-mass law), `eps` (both boundary layers), `controller` (the law, by key:
//! `controller=pi,sliding_mode`; see [`crate::sim::control::registry`]), any parameter of the
//! scene's law by its name (`k1`, `kp`, `ki`, `force`, `v_min`, `k_h`, `accel_limit`, ...: a
//! leader–follower team's leader law's too), `speed` and `direction_deg`
//! (the target), `load_mass`, `load_inertia`, `robot_mass` and `max_force` (every robot),
//! `grasp_stiffness` (every robot's grasp `Compliant` with this stiffness, N/m: its damping kept,
//! or `2 sqrt(k m_i)` for a rigid one; `0` is `Rigid`) and `grasp_damping` (every compliant
//! grasp's damping, N s/m), `breaks_at_n` by its path (`robots.*.breaks_at_n`),
//! `noise` (a factor on every sensor error of a scene with `sensors`: the compass's noise,
//! bias, walk and disturbance, the accelerometer's noise and bias, and the encoders'
//! quantization step, not their sample rate; `0` is ideal sensors, `noise: false`), `dt`,
//! `seed`; and any field of the scene by its path, e.g. `load.pose.theta_deg`,
//! `sensors.compass_walk_deg_per_sqrt_s`, `robots.0.mass`, `robots.*.max_force`. Every
//! point's scene is validated before anything runs; an invalid one is an error naming the
//! point, the parameter and the field.
//!
//! **The grid.** The Cartesian product of the `--set` lists; point `p` counts in mixed
//! radix, the last `--set` varying fastest. `--shard I/N` runs the points with
//! `p mod N = I - 1` (round robin, so shards take about equally long).

mod run;

pub use run::{
    METRIC_COLUMNS, Manifest, MergeOptions, SweepOptions, SweepReport, merge, progress_bar, read_rows, run_sweep,
    sweep_exists, swept_columns,
};

use crate::scene::{ControllerSpec, RobotSpec, Scene};
use serde_json::Value;
use std::fmt;

/// A swept parameter and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// Its name as given (`k`, `load.mass`, ...).
    pub name: String,
    /// Its values, in order.
    pub values: Vec<f64>,
}

/// A bad `--set`, `--shard` or sweep directory.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepError(pub String);

impl fmt::Display for SweepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SweepError {}

fn number(text: &str) -> Result<f64, String> {
    let t = text.trim();
    match t.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("'{t}' is not a number")),
    }
}

/// Splits on commas outside parentheses.
fn items(text: &str) -> Vec<&str> {
    let (mut depth, mut start, mut out) = (0i32, 0, Vec::new());
    for (i, c) in text.char_indices() {
        match c {
            '(' => depth += 1,
            ')' => depth -= 1,
            ',' if depth == 0 => {
                out.push(&text[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(&text[start..]);
    out
}

/// Parses a list of values (see the module's docs).
pub fn parse_values(text: &str) -> Result<Vec<f64>, String> {
    let mut values = Vec::new();
    for item in items(text) {
        let item = item.trim();
        if item.is_empty() {
            return Err("an empty value".into());
        }
        if let Some(inner) = item.strip_prefix("lin(").or_else(|| item.strip_prefix("log(")) {
            let log = item.starts_with("log(");
            let inner = inner.strip_suffix(')').ok_or_else(|| format!("'{item}': missing ')'"))?;
            let args: Vec<&str> = inner.split(',').collect();
            let [a, b, n] = args.as_slice() else {
                return Err(format!("'{item}': expected {}(START,STOP,COUNT)", if log { "log" } else { "lin" }));
            };
            let (a, b) = (number(a)?, number(b)?);
            let n: usize = n
                .trim()
                .parse()
                .ok()
                .filter(|&n| n >= 1)
                .ok_or_else(|| format!("'{item}': COUNT must be a whole number >= 1"))?;
            if log && (a <= 0.0 || b <= 0.0) {
                return Err(format!("'{item}': log needs positive bounds"));
            }
            // The decimals meant: lin(0.05,0.2,4) gives 0.15, not 0.15000000000000002, and
            // lin(-1.8,0.6,5) gives 0, not -2.2e-16 (rounded to the step's precision).
            for k in 0..n {
                let f = if n == 1 { 0.0 } else { k as f64 / (n - 1) as f64 };
                values.push(if log {
                    round12((a.ln() + f * (b.ln() - a.ln())).exp())
                } else {
                    round_to_step(a + f * (b - a), (b - a).abs() / (n.max(2) - 1) as f64)
                });
            }
        } else if item.contains(':') {
            let parts: Vec<&str> = item.split(':').collect();
            let (a, b, step) = match parts.as_slice() {
                [a, b] => (number(a)?, number(b)?, 1.0),
                [a, b, s] => (number(a)?, number(b)?, number(s)?),
                _ => return Err(format!("'{item}': expected START:STOP or START:STOP:STEP")),
            };
            if step <= 0.0 {
                return Err(format!("'{item}': STEP must be positive"));
            }
            if b < a {
                return Err(format!("'{item}': STOP is below START"));
            }
            let count = ((b - a) / step + 1e-9).floor() as usize + 1;
            if count > 1_000_000 {
                return Err(format!("'{item}': {count} values is too many"));
            }
            // Rounded to the step's precision: 0.1:0.3:0.1 gives 0.3, not 0.30000000000000004,
            // and -0.3:0.3:0.1 gives 0, not 5.6e-17.
            values.extend((0..count).map(|k| round_to_step(a + k as f64 * step, step)));
        } else {
            values.push(number(item)?);
        }
    }
    Ok(values)
}

/// A value of a grid with spacing `step`, rounded to nine decimals finer than the step (and
/// to 12 significant digits): float noise gone, every value the user meant kept.
fn round_to_step(v: f64, step: f64) -> f64 {
    if !(step > 0.0 && step.is_finite()) {
        return round12(v);
    }
    let decimals = ((-step.log10()).ceil() + 9.0).clamp(0.0, 17.0) as usize;
    let r: f64 = format!("{v:.decimals$}").parse().unwrap_or(v);
    if r == 0.0 { 0.0 } else { round12(r) }
}

pub(crate) fn round12(v: f64) -> f64 {
    if v == 0.0 {
        return 0.0;
    }
    let digits = 11 - v.abs().log10().floor() as i32;
    let scale = 10f64.powi(digits);
    let r = (v * scale).round() / scale;
    if r.is_finite() { r } else { v }
}

/// Parses one `--set NAME=VALUES`.
pub fn parse_set(text: &str) -> Result<Param, String> {
    let (name, values) = text.split_once('=').ok_or_else(|| format!("'{text}': expected NAME=VALUES"))?;
    let name = name.trim();
    if name.is_empty() {
        return Err(format!("'{text}': empty parameter name"));
    }
    if name == "controller" {
        // Names, numbered by their place in [`controller_keys`].
        let keys = controller_keys();
        let values = items(values)
            .iter()
            .map(|k| {
                let k = k.trim();
                keys.iter()
                    .position(|known| known == k)
                    .map(|i| i as f64)
                    .ok_or_else(|| format!("controller: unknown controller '{k}' (known: {})", keys.join(", ")))
            })
            .collect::<Result<Vec<f64>, String>>()?;
        return Ok(Param { name: name.to_string(), values });
    }
    let values = parse_values(values).map_err(|e| format!("{name}: {e}"))?;
    Ok(Param { name: name.to_string(), values })
}

/// Whether `name` is a parameter of some built-in law (so that naming it on a scene that runs
/// another law is an error that says so).
fn is_law_param(name: &str, scene: &Scene) -> bool {
    crate::sim::control::registry::KEYS.iter().any(|k| {
        crate::sim::control::registry::defaults(k, scene)
            .is_some_and(|c| c.law().params().iter().any(|p| p.name == name))
    })
}

/// The laws a sweep's `controller` parameter can name, in the order its values number them:
/// the built-in keys (a custom law needs the program that offers it, which a sweep's
/// `sweep.json` cannot name, so a sweep runs the built-in laws only).
pub fn controller_keys() -> Vec<String> {
    crate::sim::control::registry::KEYS.iter().map(|k| k.to_string()).collect()
}

/// A swept value as `sweep.csv` writes it: the law's key for `controller`, else the number.
pub fn value_label(name: &str, value: f64) -> Option<String> {
    (name == "controller").then(|| controller_keys().get(value as usize).cloned().unwrap_or_else(|| value.to_string()))
}

/// The grid of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// The parameters, in `--set` order.
    pub params: Vec<Param>,
}

impl Grid {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.params.iter().map(|p| p.values.len()).product()
    }

    /// Whether the grid has no point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The parameter values of point `p` (the last parameter varies fastest).
    pub fn point(&self, mut p: usize) -> Vec<f64> {
        let mut out = vec![0.0; self.params.len()];
        for (k, param) in self.params.iter().enumerate().rev() {
            let n = param.values.len();
            out[k] = param.values[p % n];
            p /= n;
        }
        out
    }

    /// The scene of point `p`, validated for runs of `steps` steps when given (its events
    /// must fall within them), else for its duration.
    pub fn scene(&self, base: &Scene, p: usize, steps: Option<u64>) -> Result<Scene, SweepError> {
        let values = self.point(p);
        let mut scene = base.clone();
        for (param, &v) in self.params.iter().zip(&values) {
            scene = apply(&scene, &param.name, v)
                .map_err(|e| SweepError(format!("point {p} ({}={v}): {e}", param.name)))?;
        }
        let assignments: Vec<String> = self
            .params
            .iter()
            .zip(&values)
            .map(|(q, &v)| format!("{}={}", q.name, value_label(&q.name, v).unwrap_or_else(|| v.to_string())))
            .collect();
        let shown = format!("point {p} ({})", assignments.join(", "));
        scene.reread(&shown, steps).map_err(|e| SweepError(e.to_string()))
    }
}

/// Sets one parameter of a scene (see the module's docs for the names).
pub fn apply(scene: &Scene, name: &str, value: f64) -> Result<Scene, String> {
    match name {
        "robots" => return resize_team(scene, value),
        "noise" => return scale_noise(scene, value),
        "grasp_stiffness" | "grasp_damping" => return set_grasps(scene, name, value),
        _ => {}
    }
    let law = scene.controller.law();
    let params = law.params();
    let sliding = matches!(scene.controller, ControllerSpec::SlidingMode(crate::sim::control::SlidingModeGains { .. }));
    let paths: Vec<String> = match name {
        "controller" => {
            let key = usize::try_from(value as i64)
                .ok()
                .filter(|&k| value.fract() == 0.0 && k < controller_keys().len())
                .map(|k| controller_keys()[k].clone())
                .ok_or_else(|| format!("controller: no law numbered {value}"))?;
            let mut out = scene.clone();
            out.set_controller(ControllerSpec::for_key(&key, scene)?);
            return Ok(out);
        }
        // A law with its own `k` or `eps` (IntentFollower's followers) takes them by name.
        short @ ("k" | "eps") if !sliding && params.iter().any(|p| p.name == short) => {
            params.iter().filter(|p| p.name == short).map(|p| format!("controller.{}", p.path)).collect()
        }
        "k" | "eps" if !sliding => {
            return Err(format!(
                "'{name}' sets both gains of the SlidingMode law; this scene runs {}: its parameters are {}",
                law.name(),
                params.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(", ")
            ));
        }
        "k" => vec!["controller.k1".into(), "controller.k2".into()],
        "eps" => vec!["controller.eps1".into(), "controller.eps2".into()],
        // Optional on the differential-drive laws: sweeping it turns acceleration commands on.
        "accel_limit"
            if matches!(
                scene.controller,
                ControllerSpec::HeadingSpeed(crate::sim::control::HeadingSpeedGains { .. })
                    | ControllerSpec::HeadingSpeedPI(crate::sim::control::HeadingSpeedPiGains { .. })
            ) =>
        {
            vec!["controller.accel_limit".into()]
        }
        short if params.iter().any(|p| p.name == short) => {
            params.iter().filter(|p| p.name == short).map(|p| format!("controller.{}", p.path)).collect()
        }
        other if is_law_param(other, scene) => {
            return Err(format!(
                "{other}: not a parameter of this scene's {} law (its parameters: {})",
                law.name(),
                params.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(", ")
            ));
        }
        "speed" | "direction_deg" => vec![format!("target.{name}")],
        "load_mass" => vec!["load.mass".into()],
        "load_inertia" => vec!["load.inertia".into()],
        "robot_mass" => vec!["robots.*.mass".into()],
        "max_force" => vec!["robots.*.max_force".into()],
        "dt" | "seed" | "duration" | "record_interval" => vec![format!("sim.{name}")],
        path => vec![path.to_string()],
    };
    let mut tree = serde_json::to_value(scene).map_err(|e| e.to_string())?;
    for path in &paths {
        let segments: Vec<&str> = path.split('.').collect();
        set_path(&mut tree, &segments, value, path)?;
    }
    let mut changed: Scene = serde_json::from_value(tree).map_err(|e| format!("{name}: {e}"))?;
    // (Not part of the file: the laws it was read with go on with it.)
    changed.custom_laws = scene.custom_laws.clone();
    Ok(changed)
}

fn set_path(node: &mut Value, segments: &[&str], value: f64, path: &str) -> Result<(), String> {
    let Some((&first, rest)) = segments.split_first() else {
        let number = match node {
            Value::Bool(_) => Value::Bool(value != 0.0),
            Value::Number(n) if n.is_u64() || n.is_i64() => {
                if value.fract() != 0.0 {
                    return Err(format!("{path}: a whole number is needed, got {value}"));
                }
                if n.is_u64() && value < 0.0 {
                    return Err(format!("{path}: must be >= 0, got {value}"));
                }
                if value < 0.0 { Value::from(value as i64) } else { Value::from(value as u64) }
            }
            Value::Number(_) | Value::Null => Value::from(value),
            _ => return Err(format!("{path}: not a number field")),
        };
        *node = number;
        return Ok(());
    };
    match node {
        Value::Array(items) if first == "*" => items.iter_mut().try_for_each(|item| set_path(item, rest, value, path)),
        Value::Array(items) => {
            let n = items.len();
            let i: usize = first.parse().map_err(|_| format!("{path}: '{first}' is not an index"))?;
            let item = items.get_mut(i).ok_or_else(|| format!("{path}: index {i} out of range (0..{n})"))?;
            set_path(item, rest, value, path)
        }
        Value::Object(map) => {
            if map.contains_key(first) {
                return set_path(map.get_mut(first).expect("checked"), rest, value, path);
            }
            // An enum variant (`{"SlidingMode": {...}}`): its fields are addressed directly.
            if map.len() == 1 {
                let (variant, inner) = map.iter_mut().next().expect("one entry");
                if variant.starts_with(|c: char| c.is_ascii_uppercase()) && inner.is_object() {
                    if inner.get(first).is_some() {
                        return set_path(inner.get_mut(first).expect("checked"), rest, value, path);
                    }
                    return Err(format!("{path}: {variant} has no field '{first}'"));
                }
            }
            let known: Vec<&str> = map.keys().map(|k| k.as_str()).collect();
            Err(format!("{path}: no field '{first}' (fields here: {})", known.join(", ")))
        }
        Value::Null => Err(format!("{path}: '{first}' is under a field the scene does not set")),
        _ => Err(format!("{path}: '{first}' is not a field")),
    }
}

/// `grasp_stiffness`: every robot's grasp `Compliant` with this stiffness (N/m), keeping its
/// damping if it had one, else critically damped for the robot on a fixed load
/// (`2 sqrt(k m_i)`, N s/m); 0 makes every grasp `Rigid`. `grasp_damping`: every compliant
/// grasp's damping (N s/m); an error on a rigid one (set `grasp_stiffness` before it).
fn set_grasps(scene: &Scene, name: &str, value: f64) -> Result<Scene, String> {
    use crate::scene::GraspSpec;
    let mut out = scene.clone();
    for (i, robot) in out.robots.iter_mut().enumerate() {
        robot.grasp = match (name, robot.grasp) {
            ("grasp_stiffness", _) if value == 0.0 => GraspSpec::Rigid,
            ("grasp_stiffness", GraspSpec::Compliant { damping, .. }) => {
                GraspSpec::Compliant { stiffness: value, damping }
            }
            ("grasp_stiffness", GraspSpec::Rigid) => {
                GraspSpec::Compliant { stiffness: value, damping: 2.0 * (value * robot.mass).abs().sqrt() }
            }
            (_, GraspSpec::Compliant { stiffness, .. }) => GraspSpec::Compliant { stiffness, damping: value },
            (_, GraspSpec::Rigid) => {
                return Err(format!(
                    "grasp_damping: robots[{i}]'s grasp is Rigid (give it a Compliant grasp in the scene, or --set grasp_stiffness before grasp_damping)"
                ));
            }
        };
    }
    Ok(out)
}

/// A team of `n` copies of robot 0, evenly spaced along the load's outline (by arc length,
/// the first half a spacing from the first vertex).
fn resize_team(scene: &Scene, n: f64) -> Result<Scene, String> {
    if scene.controller.reads_roles() {
        return Err(format!(
            "robots: a {} team's roles cannot be made up by a resize; write the team (each robot's role) in the scene",
            scene.controller.variant()
        ));
    }
    if scene.robots.iter().any(|r| r.is_free()) {
        return Err(
            "robots: a resize puts copies of robot 0 on the load's outline as grasps; free robots (start) have no place there: write the team in the scene"
                .into(),
        );
    }
    if scene.radio.as_ref().is_some_and(|r| r.graph.is_some()) {
        return Err(
            "robots: the radio's graph names robots by index; a resized team needs its own graph (or use range_m)"
                .into(),
        );
    }
    if n.fract() != 0.0 || !(1.0..=1e6).contains(&n) {
        return Err(format!("robots: a whole number from 1 is needed, got {n}"));
    }
    let n = n as usize;
    let template: RobotSpec = scene.robots.first().cloned().ok_or("robots: the scene has no robot to copy")?;
    let outline = scene.load_polygon();
    let edges: Vec<([f64; 2], [f64; 2])> = outline.edges().collect();
    let lengths: Vec<f64> = edges.iter().map(|(a, b)| (b[0] - a[0]).hypot(b[1] - a[1])).collect();
    let perimeter: f64 = lengths.iter().sum();
    let mut out = scene.clone();
    out.robots = (0..n)
        .map(|k| {
            let mut u = (k as f64 + 0.5) / n as f64 * perimeter;
            let mut at = edges[0].0;
            for (e, len) in edges.iter().zip(&lengths) {
                if u <= *len {
                    let f = if *len > 0.0 { u / len } else { 0.0 };
                    at = [e.0[0] + f * (e.1[0] - e.0[0]), e.0[1] + f * (e.1[1] - e.0[1])];
                    break;
                }
                u -= len;
            }
            RobotSpec { attach: Some((at[0], at[1])), start: None, ..template.clone() }
        })
        .collect();
    // Bodies that would overlap: say so rather than make a team that cannot exist (copies of
    // robot 0 share its heading, so their bodies are as far apart as their grips).
    let body = match template.kind {
        crate::scene::RobotKind::DiffDrive => Some(template.drive.unwrap_or_default().body_radius),
        crate::scene::RobotKind::PointMass => template.radius,
    };
    if let Some(r) = body {
        let grips: Vec<(f64, f64)> = out.robots.iter().map(|r| r.grip()).collect();
        let closest = (0..n)
            .flat_map(|a| ((a + 1)..n).map(move |b| (a, b)))
            .take(2_000_000)
            .map(|(a, b)| (grips[a].0 - grips[b].0).hypot(grips[a].1 - grips[b].1))
            .fold(f64::INFINITY, f64::min);
        if closest < 2.0 * r {
            return Err(format!(
                "robots: {n} robots with bodies of {} m cannot fit along the load's {perimeter:.3} m outline (two would be {closest:.4} m apart)",
                2.0 * r
            ));
        }
    }
    Ok(out)
}

/// Scales every sensor error of the scene by `factor`: the compass's white noise, bias,
/// random walk and disturbance amplitudes, the accelerometer's noise and bias, and the
/// encoders' quantization step (`counts_per_rev` divided by the factor). The encoders' sample
/// rate and the filter stay as they are (so a small factor is not ideal sensors: the
/// encoders still sample and hold at `encoder_hz`); `0` gives ideal sensors (`noise: false`:
/// true readings, every step, through the same filter).
fn scale_noise(scene: &Scene, factor: f64) -> Result<Scene, String> {
    if factor.is_nan() || factor < 0.0 {
        return Err(format!("noise: a factor >= 0 is needed, got {factor}"));
    }
    let mut out = scene.clone();
    let s = out.sensors.as_mut().ok_or("noise: the scene has no sensors (a DiffDrive scene with `sensors: (...)`)")?;
    if factor == 0.0 {
        s.noise = false;
        return Ok(out);
    }
    for amplitude in [
        &mut s.compass_noise_deg,
        &mut s.compass_bias_deg,
        &mut s.compass_walk_deg_per_sqrt_s,
        &mut s.compass_disturbance_deg,
        &mut s.accel_noise,
        &mut s.accel_bias,
    ] {
        *amplitude *= factor;
    }
    s.counts_per_rev /= factor;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_lists_ranges_lin_log() {
        assert_eq!(parse_values("0.1,0.2, 0.4").unwrap(), vec![0.1, 0.2, 0.4]);
        assert_eq!(parse_values("2:5").unwrap(), vec![2.0, 3.0, 4.0, 5.0]);
        assert_eq!(parse_values("0.1:0.3:0.1").unwrap(), vec![0.1, 0.2, 0.3]);
        assert_eq!(parse_values("lin(0,1,3)").unwrap(), vec![0.0, 0.5, 1.0]);
        // The decimals the user meant, not float noise (0.05 + 2 * 0.05 = 0.15000000000000002).
        assert_eq!(parse_values("lin(0.05,0.2,4)").unwrap(), vec![0.05, 0.1, 0.15, 0.2]);
        assert_eq!(parse_values("log(1e-3,1e-1,3)").unwrap(), vec![1e-3, 1e-2, 1e-1]);
        assert_eq!(parse_values("log(1,1000,4)").unwrap(), vec![1.0, 10.0, 100.0, 1000.0]);
        // Through zero: 0, not 5.6e-17 or -2.2e-16.
        assert_eq!(parse_values("-0.3:0.3:0.1").unwrap(), vec![-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3]);
        assert_eq!(parse_values("lin(-1.8,0.6,5)").unwrap(), vec![-1.8, -1.2, -0.6, 0.0, 0.6]);
        assert_eq!(parse_values("lin(-90,90,7)").unwrap(), vec![-90.0, -60.0, -30.0, 0.0, 30.0, 60.0, 90.0]);
        assert!(parse_values("-0.3:0.3:0.1").unwrap()[3].is_sign_positive());
        assert_eq!(parse_values("1,lin(2,3,2),4:5").unwrap(), vec![1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(parse_values("0.1,abc").unwrap_err(), "'abc' is not a number");
        assert_eq!(parse_values("3:1").unwrap_err(), "'3:1': STOP is below START");
        assert_eq!(parse_values("lin(1,2)").unwrap_err(), "'lin(1,2)': expected lin(START,STOP,COUNT)");
        assert_eq!(parse_set("k").unwrap_err(), "'k': expected NAME=VALUES");
    }

    #[test]
    fn grid_points_count_in_mixed_radix() {
        let grid = Grid {
            params: vec![
                Param { name: "a".into(), values: vec![1.0, 2.0] },
                Param { name: "b".into(), values: vec![10.0, 20.0, 30.0] },
            ],
        };
        assert_eq!(grid.len(), 6);
        assert_eq!(grid.point(0), vec![1.0, 10.0]);
        assert_eq!(grid.point(1), vec![1.0, 20.0]);
        assert_eq!(grid.point(5), vec![2.0, 30.0]);
    }

    #[test]
    fn parameters_set_the_scene() {
        let scene = Scene::embedded_default();
        let s = apply(&scene, "k", 0.3).unwrap();
        assert_eq!(
            s.controller,
            ControllerSpec::SlidingMode(crate::sim::control::SlidingModeGains {
                k1: 0.3,
                k2: 0.3,
                eps1: 0.01,
                eps2: 0.01
            })
        );
        let s = apply(&scene, "max_force", 0.2).unwrap();
        assert!(s.robots.iter().all(|r| r.max_force == Some(0.2)));
        let s = apply(&scene, "load.pose.theta_deg", 15.0).unwrap();
        assert_eq!(s.load.pose.theta_deg, 15.0);
        let s = apply(&scene, "seed", 7.0).unwrap();
        assert_eq!(s.sim.seed, 7);
        assert_eq!(apply(&scene, "seed", 1.5).unwrap_err(), "sim.seed: a whole number is needed, got 1.5");
        let s = apply(&scene, "robots", 8.0).unwrap();
        assert_eq!(s.robots.len(), 8);
        Scene::from_ron_str(&s.to_ron(), "resized").expect("the resized team is valid");
        assert_eq!(
            apply(&scene, "load.colour", 1.0).unwrap_err(),
            "load.colour: no field 'colour' (fields here: drag, inertia, mass, pose, shape)"
        );
        assert_eq!(
            apply(&scene, "k_h", 1.0).unwrap_err(),
            "k_h: not a parameter of this scene's SlidingMode law (its parameters: k1, k2, eps1, eps2)"
        );
        assert!(apply(&scene, "noise", 2.0).unwrap_err().starts_with("noise: the scene has no sensors"));
        // noise scales every sensor error, the encoders' quantization step included; 0 is ideal.
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/paper_experiment.ron");
        let experiment = Scene::load(&path).unwrap();
        let base = experiment.sensors.unwrap();
        let doubled = apply(&experiment, "noise", 2.0).unwrap().sensors.unwrap();
        assert_eq!(doubled.compass_walk_deg_per_sqrt_s, 2.0 * base.compass_walk_deg_per_sqrt_s);
        assert_eq!(doubled.counts_per_rev, base.counts_per_rev / 2.0);
        assert!(doubled.noise);
        let ideal = apply(&experiment, "noise", 0.0).unwrap().sensors.unwrap();
        assert_eq!(ideal, crate::sim::sensors::noise::SensorSpec { noise: false, ..base });
    }
}
