//! Figures from a run's files, as the paper draws them: `cotransport plot DIR` (and `--plots`
//! on a batch run, trials or sweep) reads what a run wrote and draws PNG and SVG files into
//! `DIR/figures/`:
//!
//! - a single run (`load.csv`, `robots.csv`, `summary.json`): `trajectories` (the load's and
//!   robots' paths with the desired path, Figs. 3, 7, 10), `sliding` (every robot's two
//!   sliding variables over the first seconds with the boundary layers, Figs. 4, 8),
//!   `rotation_drift` (the load's rotation and lateral drift, Fig. 5), `pushing` (runs of robots
//!   that push: the load's path to the goal, the robots coloured by pushing or moving, how many
//!   pushed over time), `grip_forces` (every
//!   robot's grip force and the internal force, measured and from the commands);
//! - trials (`trials.csv`): `trials`, the mean with a ±1 std band of the load's speed,
//!   heading and path (Fig. 11);
//! - a sweep (`sweep.csv`): `sweep_<param>` (converged and settled times and drift against
//!   each swept parameter, one line per combination of the others) and, for two parameters,
//!   `sweep_heatmap`.
//!
//! Axes are in SI units and labelled; robot `i` has the same colour in every figure.

pub mod chart;
mod data;

pub use chart::{Formats, robot_colour};
pub use data::{CsvTable, read_csv, read_text_csv, split_csv_line};

use bevy::math::DVec2;
use chart::{Band, Figure, Heatmap, Line, Panel, save, thin, value_label};
use plotters::style::RGBColor;
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

const BLACK: RGBColor = RGBColor(0, 0, 0);
const RED: RGBColor = RGBColor(200, 30, 30);
/// Most points drawn per line (longer series are thinned evenly).
const MAX_POINTS: usize = 4000;

/// Why figures could not be drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureError {
    /// One line naming the file and the cause.
    pub message: String,
    /// `false`: the run's files are missing or malformed (bad input); `true`: the figures
    /// could not be written.
    pub output: bool,
}

impl fmt::Display for FigureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for FigureError {}

fn err(e: impl fmt::Display) -> FigureError {
    FigureError { message: e.to_string(), output: false }
}

fn output_err(e: impl fmt::Display) -> FigureError {
    FigureError { message: e.to_string(), output: true }
}

/// What a run's `summary.json` says that the figures need.
#[derive(Debug, Clone)]
struct RunInfo {
    scene: String,
    sliding: [String; 2],
    layers: [f64; 2],
    speed: f64,
    direction_deg: f64,
    converged_at: Option<f64>,
    inside_since: Option<f64>,
    settled_at: Option<f64>,
    settled_since: Option<f64>,
    dwell_s: f64,
    simulated_s: f64,
}

fn read_info(path: &Path) -> Result<RunInfo, FigureError> {
    let text = std::fs::read_to_string(path).map_err(|e| err(format!("{}: cannot read: {e}", path.display())))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| err(format!("{}: not a run summary: {e}", path.display())))?;
    let num = |key: &str| {
        v.get(key)
            .and_then(|x| x.as_f64())
            .ok_or_else(|| err(format!("{}: no number '{key}' (written by an older version?)", path.display())))
    };
    let pair = |key: &str| -> Result<[f64; 2], FigureError> {
        let a = v.get(key).and_then(|x| x.as_array()).ok_or_else(|| err(format!("{}: no '{key}'", path.display())))?;
        Ok([a.first().and_then(|x| x.as_f64()).unwrap_or(0.0), a.get(1).and_then(|x| x.as_f64()).unwrap_or(0.0)])
    };
    let names = v.get("sliding_variables").and_then(|x| x.as_array());
    let name = |k: usize| names.and_then(|a| a.get(k)).and_then(|x| x.as_str()).unwrap_or("s").to_string();
    Ok(RunInfo {
        scene: v.get("scene").and_then(|x| x.as_str()).unwrap_or("run").to_string(),
        sliding: [name(0), name(1)],
        layers: pair("boundary_layers")?,
        speed: num("target_speed_m_s")?,
        direction_deg: num("target_direction_deg")?,
        converged_at: v.get("converged_at_s").and_then(|x| x.as_f64()),
        inside_since: v.get("inside_layers_since_s").and_then(|x| x.as_f64()),
        settled_at: v.get("settled_at_s").and_then(|x| x.as_f64()),
        settled_since: v.get("settled_since_s").and_then(|x| x.as_f64()),
        dwell_s: v.get("dwell_s").and_then(|x| x.as_f64()).unwrap_or(0.0),
        simulated_s: num("simulated_s")?,
    })
}

/// The unit of a sliding variable, from its name.
fn sliding_unit(name: &str) -> &'static str {
    if name == "s_h" { "rad" } else { "m/s" }
}

/// Draws every figure the files in `dir` allow, into `dir/figures/`; returns the files.
pub fn plot_dir(dir: &Path, formats: Formats) -> Result<Vec<PathBuf>, FigureError> {
    if !dir.is_dir() {
        return Err(err(format!("{}: not a directory", dir.display())));
    }
    let figures = if dir.join("compare.csv").is_file() {
        compare_figures(dir)?
    } else if dir.join("sweep.csv").is_file() {
        sweep_figures(dir)?
    } else if dir.join("trials.csv").is_file() {
        trials_figures(dir)?
    } else if dir.join("load.csv").is_file() {
        run_figures(dir)?
    } else {
        return Err(err(format!(
            "{}: no run files (load.csv, trials.csv, sweep.csv or compare.csv): nothing to plot",
            dir.display()
        )));
    };
    let out = dir.join("figures");
    std::fs::create_dir_all(&out)
        .map_err(|e| output_err(format!("{}: cannot create directory: {e}", out.display())))?;
    let mut written = Vec::new();
    for fig in &figures {
        written.extend(save(fig, &out, formats).map_err(output_err)?);
    }
    Ok(written)
}

/// A comparison (`compare.csv`): every controller's load speed, lateral offset from the
/// desired path and internal force on shared axes (the first trial's run of each).
fn compare_figures(dir: &Path) -> Result<Vec<Figure>, FigureError> {
    let table = read_text_csv(&dir.join("compare.csv"))?;
    let names: Vec<String> = table.text("controller").iter().map(|s| s.to_string()).collect();
    let status = table.text("status");
    let mut panels = vec![
        Panel { title: "load speed".into(), x_label: "t (s)".into(), y_label: "|v| (m/s)".into(), ..Panel::default() },
        Panel {
            title: "lateral offset from the desired path".into(),
            x_label: "t (s)".into(),
            y_label: "offset (m)".into(),
            ..Panel::default()
        },
        Panel {
            title: "internal force sum|u_i| - |sum u_i|".into(),
            x_label: "t (s)".into(),
            y_label: "force (N)".into(),
            ..Panel::default()
        },
    ];
    let mut events = Vec::new();
    for (i, name) in names.iter().enumerate() {
        if status.get(i).is_some_and(|s| *s != "ok") {
            continue;
        }
        let run = [dir.join(name), dir.join(name).join("trial_000")]
            .into_iter()
            .find(|d| d.join("load.csv").is_file())
            .ok_or_else(|| err(format!("{}: no load.csv for controller {name}", dir.display())))?;
        let load = read_csv(&run.join("load.csv"))?;
        let (t, x, y) = (load.column("t")?, load.column("x")?, load.column("y")?);
        let (vx, vy) = (load.column("vx")?, load.column("vy")?);
        let (v_des, phi, internal) = (load.column("v_des")?, load.column("phi")?, load.column("internal_force")?);
        if events.is_empty() {
            events = read_events(&run)?;
        }
        let mut offset = Vec::with_capacity(t.len());
        let mut start = (x.first().copied().unwrap_or(0.0), y.first().copied().unwrap_or(0.0));
        for k in 0..t.len() {
            if k > 0 && (v_des[k] != v_des[k - 1] || phi[k] != phi[k - 1]) {
                start = (x[k], y[k]);
            }
            let (dx, dy) = (x[k] - start.0, y[k] - start.1);
            offset.push((t[k], phi[k].cos() * dy - phi[k].sin() * dx));
        }
        let colour = robot_colour(i);
        let label = Some(name.clone());
        let speed: Vec<(f64, f64)> = (0..t.len()).map(|k| (t[k], vx[k].hypot(vy[k]))).collect();
        let force: Vec<(f64, f64)> = t.iter().copied().zip(internal.iter().copied()).collect();
        panels[0].lines.push(Line::solid(thin(speed, MAX_POINTS), colour, 2, label.clone()));
        panels[1].lines.push(Line::solid(thin(offset, MAX_POINTS), colour, 2, label.clone()));
        panels[2].lines.push(Line::solid(thin(force, MAX_POINTS), colour, 2, label));
    }
    for p in &mut panels {
        p.vlines = events.clone();
    }
    Ok(vec![Figure {
        name: "compare".into(),
        caption: format!("{} controllers on one scene ({})", names.len(), names.join(", ")),
        size: (1000, 1200),
        grid: (3, 1),
        panels,
        heatmap: None,
    }])
}

/// The event times of a run (`events.csv`, if there is one): `(t, label)`.
fn read_events(dir: &Path) -> Result<Vec<(f64, String)>, FigureError> {
    let path = dir.join("events.csv");
    if !path.is_file() {
        return Ok(Vec::new());
    }
    let table = read_text_csv(&path)?;
    let (t, name, robot) = (table.text("t"), table.text("event"), table.text("robot"));
    Ok(t.iter()
        .zip(&name)
        .zip(&robot)
        .filter(|((_, n), _)| **n != "Supervisor")
        .filter_map(|((t, n), r)| {
            let label = if r.is_empty() { n.to_string() } else { format!("{n} {r}") };
            t.parse::<f64>().ok().map(|t| (t, label))
        })
        .collect())
}

/// The radio of a run's `summary.json`, if it had one.
fn read_radio(path: &Path) -> Option<crate::sim::radio::RadioSpec> {
    let text = std::fs::read_to_string(path).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    serde_json::from_value(v.get("radio")?.clone()).ok()
}

/// The supervisor's waypoints in a run's `summary.json`, m.
fn read_waypoints(path: &Path) -> Vec<(f64, f64)> {
    let Ok(text) = std::fs::read_to_string(path) else { return Vec::new() };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else { return Vec::new() };
    v.pointer("/supervisor/waypoints")
        .and_then(|w| w.as_array())
        .map(|a| a.iter().filter_map(|p| Some((p.get(0)?.as_f64()?, p.get(1)?.as_f64()?))).collect())
        .unwrap_or_default()
}

fn run_figures(dir: &Path) -> Result<Vec<Figure>, FigureError> {
    let run = RunFiles::read(dir)?;
    let mut figures = vec![trajectories(&run, dir)?, sliding(&run)?, rotation_drift(&run)?];
    figures.extend(grip_forces(&run)?);
    figures.extend(disagreement(&run)?);
    figures.extend(pushing(&run, dir)?);
    Ok(figures)
}

/// One run's files, read once for its figures: its summary, events and waypoints, its two
/// CSV tables, the command in force at each row of `load.csv`, and `robots.csv`'s rows of
/// each robot.
struct RunFiles {
    info: RunInfo,
    events: Vec<(f64, String)>,
    waypoints: Vec<(f64, f64)>,
    load: CsvTable,
    robots: CsvTable,
    /// `(v_des, phi)` in force at each row of `load.csv` (m/s, rad).
    commands: Vec<(f64, f64)>,
    /// The rows of `robots.csv` of each robot, by index.
    per_robot: BTreeMap<usize, Vec<usize>>,
}

impl RunFiles {
    fn read(dir: &Path) -> Result<RunFiles, FigureError> {
        let info = read_info(&dir.join("summary.json"))?;
        let events = read_events(dir)?;
        let waypoints = read_waypoints(&dir.join("summary.json"));
        let load = read_csv(&dir.join("load.csv"))?;
        let robots = read_csv(&dir.join("robots.csv"))?;
        let t = load.column("t")?;
        if t.is_empty() {
            return Err(err(format!("{}: no rows", dir.join("load.csv").display())));
        }
        // The command in force at each row (older files without it: the summary's target).
        let commands: Vec<(f64, f64)> = match (load.column("v_des"), load.column("phi")) {
            (Ok(v), Ok(p)) => v.iter().copied().zip(p.iter().copied()).collect(),
            _ => vec![(info.speed, info.direction_deg.to_radians()); t.len()],
        };
        // Robots' series, by index.
        let mut per_robot: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for (row, &i) in robots.column("robot")?.iter().enumerate() {
            per_robot.entry(i as usize).or_default().push(row);
        }
        Ok(RunFiles { info, events, waypoints, load, robots, commands, per_robot })
    }

    /// Robot `i`'s legend entry (none for teams of more than 12).
    fn label(&self, i: usize) -> Option<String> {
        (self.per_robot.len() <= 12).then(|| format!("robot {i}"))
    }

    /// When the robots entered their layers and the load settled, for the captions.
    fn established(&self) -> (String, String) {
        let info = &self.info;
        let established = |at: Option<f64>, since: Option<f64>, what: &str| match (at, since) {
            (Some(t), _) => format!("{what} from {t:.3} s"),
            (None, Some(t)) => format!("{what} since {t:.3} s, not established (dwell {} s)", info.dwell_s),
            (None, None) => format!("{what}: never"),
        };
        (
            established(info.converged_at, info.inside_since, "inside the layers"),
            established(info.settled_at, info.settled_since, "load settled"),
        )
    }
}

/// The load's and robots' paths with the desired path, the waypoints and the radio's links
/// (Figs. 3, 7, 10).
fn trajectories(run: &RunFiles, dir: &Path) -> Result<Figure, FigureError> {
    let (info, waypoints, commands, per_robot) = (&run.info, &run.waypoints, &run.commands, &run.per_robot);
    let (t, x, y) = (run.load.column("t")?, run.load.column("x")?, run.load.column("y")?);
    let (rt, rx, ry) = (run.robots.column("t")?, run.robots.column("x")?, run.robots.column("y")?);
    let (x0, y0) = (x[0], y[0]);
    let label = |i: usize| run.label(i);
    let t_end = *t.last().expect("not empty");
    let mut paths = Panel {
        title: format!("paths over {t_end:.1} s (dots: starts)"),
        x_label: "x (m)".into(),
        y_label: "y (m)".into(),
        equal_aspect: true,
        ..Panel::default()
    };
    for (&i, rows) in per_robot {
        let pts: Vec<(f64, f64)> = rows.iter().map(|&r| (rx[r], ry[r])).collect();
        if let Some(&p) = pts.first() {
            paths.markers.push((p.0, p.1, robot_colour(i)));
        }
        paths.lines.push(Line::solid(thin(pts, MAX_POINTS), robot_colour(i), 1, label(i)));
    }
    let load_path: Vec<(f64, f64)> = x.iter().zip(y).map(|(&a, &b)| (a, b)).collect();
    paths.markers.push((x0, y0, BLACK));
    paths.lines.push(Line::solid(thin(load_path, MAX_POINTS), BLACK, 3, Some("load CG".into())));
    // On top: the load follows it closely. The path the commands ask for, from the start:
    // `v_des` along `phi`, a corner wherever the command changed.
    let desired = desired_path((x0, y0), t, commands);
    let changed = commands.windows(2).any(|w| w[0] != w[1]);
    let desired_label = if changed {
        "desired path (the commands in force)".to_string()
    } else {
        format!("desired path ({} m/s, {} deg)", value_label(commands[0].0), value_label(commands[0].1.to_degrees()))
    };
    paths.lines.push(Line::dashed(desired, RGBColor(255, 200, 0), Some(desired_label)));
    if !waypoints.is_empty() {
        // The supervisor's path: from the load's start through its waypoints.
        let mut route = vec![(x0, y0)];
        route.extend(waypoints);
        paths.lines.push(Line::dashed(route, RGBColor(120, 120, 120), Some("waypoints".into())));
        paths.markers.extend(waypoints.iter().map(|&(x, y)| (x, y, RGBColor(120, 120, 120))));
    }
    // The radio's links between the robots at the start, halfway and at the end.
    if let Some(radio) = read_radio(&dir.join("summary.json")) {
        let times: Vec<f64> = {
            let mut v: Vec<f64> = rt.to_vec();
            v.dedup();
            let n = v.len();
            if n == 0 { Vec::new() } else { vec![v[0], v[n / 2], v[n - 1]] }
        };
        let mut labelled = false;
        for &tk in &times {
            let at: Vec<DVec2> = per_robot
                .values()
                .filter_map(|rows| rows.iter().find(|&&r| (rt[r] - tk).abs() < 1e-9).map(|&r| DVec2::new(rx[r], ry[r])))
                .collect();
            if at.len() != per_robot.len() {
                continue;
            }
            for (a, list) in crate::sim::radio::neighbours(&radio, &at).iter().enumerate() {
                for &b in list.iter().filter(|&&b| b > a) {
                    let label = (!labelled).then(|| {
                        let when: Vec<String> = times.iter().map(|t| format!("{t:.1}")).collect();
                        format!("radio links at t = {} s", when.join(", "))
                    });
                    labelled = true;
                    paths.lines.push(Line::solid(
                        vec![(at[a].x, at[a].y), (at[b].x, at[b].y)],
                        RGBColor(60, 160, 80),
                        1,
                        label,
                    ));
                }
            }
        }
    }
    Ok(Figure {
        name: "trajectories".into(),
        caption: format!("{}: trajectories of the load and the robots", info.scene),
        size: (1000, 800),
        grid: (1, 1),
        panels: vec![paths],
        heatmap: None,
    })
}

/// Every robot's two sliding variables over the first seconds, with the boundary layers
/// (Figs. 4, 8).
fn sliding(run: &RunFiles) -> Result<Figure, FigureError> {
    let (info, events, per_robot) = (&run.info, &run.events, &run.per_robot);
    let rt = run.robots.column("t")?;
    let (s1, s2) = (run.robots.column(&info.sliding[0])?, run.robots.column(&info.sliding[1])?);
    let t_end = *run.load.column("t")?.last().expect("not empty");
    let label = |i: usize| run.label(i);
    let last_event = events.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max);
    let window = match info.converged_at {
        Some(tc) => (2.5 * tc).max(1.0),
        None => 10.0,
    }
    .max(last_event + 3.0)
    .min(info.simulated_s.max(t_end));
    let sliding_panel = |k: usize, s: &[f64]| {
        let name = &info.sliding[k];
        let unit = sliding_unit(name);
        let eps = info.layers[k];
        let mut p = Panel {
            title: format!("{name} of every robot, boundary layer ±{eps} {unit} dashed"),
            x_label: "t (s)".into(),
            y_label: format!("{name} ({unit})"),
            ..Panel::default()
        };
        for (&i, rows) in per_robot {
            let pts: Vec<(f64, f64)> = rows.iter().filter(|&&r| rt[r] <= window).map(|&r| (rt[r], s[r])).collect();
            p.lines.push(Line::solid(thin(pts, MAX_POINTS), robot_colour(i), 2, label(i)));
        }
        for sign in [-1.0, 1.0] {
            p.lines.push(Line::dashed(vec![(0.0, sign * eps), (window, sign * eps)], BLACK, None));
        }
        p.vlines = events.clone();
        p
    };
    let (converged, settled) = run.established();
    Ok(Figure {
        name: "sliding".into(),
        caption: format!("{}: sliding variables, first {window:.2} s ({converged}; {settled})", info.scene),
        size: (1000, 800),
        grid: (2, 1),
        panels: vec![sliding_panel(0, s1), sliding_panel(1, s2)],
        heatmap: None,
    })
}

/// The load's rotation, its drift off the desired path of the command in force, and its
/// speed (Fig. 5).
fn rotation_drift(run: &RunFiles) -> Result<Figure, FigureError> {
    let (info, events, commands, load) = (&run.info, &run.events, &run.commands, &run.load);
    let (t, x, y, theta) = (load.column("t")?, load.column("x")?, load.column("y")?, load.column("theta")?);
    let (x0, y0, theta0) = (x[0], y[0], theta[0]);
    let (_, settled) = run.established();
    // Rotation and lateral drift (Fig. 5): the drift off the desired path of the command in
    // force, from where the load was when it was given.
    let rotation: Vec<(f64, f64)> = t.iter().zip(theta).map(|(&t, &th)| (t, th - theta0)).collect();
    let mut start = (x0, y0);
    let drift_m: Vec<(f64, f64)> = (0..t.len())
        .map(|k| {
            if k > 0 && commands[k] != commands[k - 1] {
                start = (x[k], y[k]);
            }
            let (dx, dy) = (commands[k].1.cos(), commands[k].1.sin());
            (t[k], dx * (y[k] - start.1) - dy * (x[k] - start.0))
        })
        .collect();
    let span = drift_m.iter().map(|p| p.1.abs()).fold(0.0, f64::max);
    let (scale, unit) = chart::length_unit(span);
    let drift: Vec<(f64, f64)> = drift_m.iter().map(|&(t, d)| (t, d * scale)).collect();
    let (vx, vy) = (load.column("vx")?, load.column("vy")?);
    let speed: Vec<(f64, f64)> = t.iter().zip(vx.iter().zip(vy)).map(|(&t, (&a, &b))| (t, a.hypot(b))).collect();
    let v_des: Vec<(f64, f64)> = t.iter().zip(commands).map(|(&t, c)| (t, c.0)).collect();
    Ok(Figure {
        name: "rotation_drift".into(),
        caption: format!("{}: rotation, drift off the desired path and speed of the load ({settled})", info.scene),
        size: (1000, 1100),
        grid: (3, 1),
        panels: vec![
            Panel {
                title: "load rotation theta - theta0".into(),
                x_label: "t (s)".into(),
                y_label: "rotation (rad)".into(),
                lines: vec![Line::solid(thin(rotation, MAX_POINTS), BLACK, 2, None)],
                vlines: events.clone(),
                ..Panel::default()
            },
            Panel {
                title: "lateral drift of the load CG (left of the desired path positive)".into(),
                x_label: "t (s)".into(),
                y_label: format!("drift ({unit})"),
                lines: vec![Line::solid(thin(drift, MAX_POINTS), RED, 2, None)],
                vlines: events.clone(),
                ..Panel::default()
            },
            Panel {
                title: "speed of the load CG and the v_des in force".into(),
                x_label: "t (s)".into(),
                y_label: "speed (m/s)".into(),
                lines: vec![
                    Line::solid(thin(speed, MAX_POINTS), BLACK, 2, Some("speed".into())),
                    Line::dashed(thin(v_des, MAX_POINTS), RGBColor(255, 200, 0), Some("v_des".into())),
                ],
                vlines: events.clone(),
                ..Panel::default()
            },
        ],
        heatmap: None,
    })
}

/// The grasps: every robot's grip force `|F_i|` over time, and the team's internal force, measured
/// from the grip forces beside the one computed from the commands (none for files without grip
/// forces, written before they were measured).
fn grip_forces(run: &RunFiles) -> Result<Option<Figure>, FigureError> {
    let (info, events, load) = (&run.info, &run.events, &run.load);
    let (Ok(fx), Ok(fy), Ok(measured)) =
        (run.robots.column("grip_fx"), run.robots.column("grip_fy"), load.column("measured_internal_force"))
    else {
        return Ok(None);
    };
    let rt = run.robots.column("t")?;
    let mut each = Panel {
        title: "grip force |F_i| of every robot (the force its grasp puts on the load)".into(),
        x_label: "t (s)".into(),
        y_label: "|F_i| (N)".into(),
        vlines: events.clone(),
        ..Panel::default()
    };
    for (&i, rows) in &run.per_robot {
        let pts: Vec<(f64, f64)> = rows.iter().map(|&r| (rt[r], fx[r].hypot(fy[r]))).collect();
        each.lines.push(Line::solid(thin(pts, MAX_POINTS), robot_colour(i), 2, run.label(i)));
    }
    let t = load.column("t")?;
    let computed = load.column("internal_force")?;
    let series = |v: &[f64]| -> Vec<(f64, f64)> { t.iter().copied().zip(v.iter().copied()).collect() };
    let internal = Panel {
        title: "internal force: measured sum|F_i| - |sum F_i| and from the commands sum|u_i| - |sum u_i|".into(),
        x_label: "t (s)".into(),
        y_label: "force (N)".into(),
        lines: vec![
            Line::solid(thin(series(measured), MAX_POINTS), BLACK, 2, Some("measured (grip forces)".into())),
            Line::dashed(thin(series(computed), MAX_POINTS), RED, Some("from the commands".into())),
        ],
        vlines: events.clone(),
        ..Panel::default()
    };
    Ok(Some(Figure {
        name: "grip_forces".into(),
        caption: format!("{}: grip forces and internal force", info.scene),
        size: (1000, 800),
        grid: (2, 1),
        panels: vec![each, internal],
        heatmap: None,
    }))
}

/// A run of robots that push (`robots.csv` has `OcclusionPush`'s `mode`, the summary a goal): the
/// load's path to the goal with every robot's sampled places coloured by what it was doing
/// (red pushing, grey moving), and how many pushed and how far the load was from the goal over
/// time.
fn pushing(run: &RunFiles, dir: &Path) -> Result<Option<Figure>, FigureError> {
    let Ok(mode) = run.robots.column("mode") else { return Ok(None) };
    let text = std::fs::read_to_string(dir.join("summary.json")).map_err(err)?;
    let summary: serde_json::Value = serde_json::from_str(&text).map_err(err)?;
    let goal = &summary["goal"];
    let (Some(gx), Some(gy), Some(gr)) = (goal["x"].as_f64(), goal["y"].as_f64(), goal["radius"].as_f64()) else {
        return Ok(None);
    };
    let (rt, rx, ry) = (run.robots.column("t")?, run.robots.column("x")?, run.robots.column("y")?);
    let (t, x, y) = (run.load.column("t")?, run.load.column("x")?, run.load.column("y")?);
    const PUSHING: RGBColor = RGBColor(220, 40, 40);
    const MOVING: RGBColor = RGBColor(170, 170, 170);
    let mut paths = Panel {
        title: "the load's path (black) to the goal (green); robots where they were: red pushing, grey moving".into(),
        x_label: "x (m)".into(),
        y_label: "y (m)".into(),
        equal_aspect: true,
        ..Panel::default()
    };
    // At most ~6,000 dots: every k-th recorded row of each robot.
    let every = (rt.len() / 6000).max(1);
    for rows in run.per_robot.values() {
        for &r in rows.iter().step_by(every) {
            paths.markers.push((rx[r], ry[r], if mode[r] == 2.0 { PUSHING } else { MOVING }));
        }
    }
    let circle: Vec<(f64, f64)> = (0..=64)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 64.0;
            (gx + gr * a.cos(), gy + gr * a.sin())
        })
        .collect();
    paths.lines.push(Line::solid(circle, RGBColor(40, 160, 60), 2, Some("goal".into())));
    let load_path: Vec<(f64, f64)> = x.iter().zip(y).map(|(&a, &b)| (a, b)).collect();
    paths.markers.push((x[0], y[0], BLACK));
    paths.lines.push(Line::solid(thin(load_path, MAX_POINTS), BLACK, 3, Some("load CG".into())));
    // How many pushed, and the load's distance to the goal, at each recorded time.
    let mut count: BTreeMap<u64, usize> = BTreeMap::new();
    for (r, &m) in mode.iter().enumerate() {
        *count.entry((rt[r] * 1e6).round() as u64).or_default() += (m == 2.0) as usize;
    }
    let pushers: Vec<(f64, f64)> = count.iter().map(|(&k, &n)| (k as f64 / 1e6, n as f64)).collect();
    let distance: Vec<(f64, f64)> =
        t.iter().zip(x.iter().zip(y)).map(|(&tk, (&a, &b))| (tk, (a - gx).hypot(b - gy))).collect();
    let reached = summary["goal_reached_at_s"].as_f64();
    let over_time = Panel {
        title: match reached {
            Some(at) => {
                format!("robots pushing (red) and the load's distance to the goal (m, black): reached at {at:.1} s")
            }
            None => "robots pushing (red) and the load's distance to the goal (m, black): not reached".into(),
        },
        x_label: "t (s)".into(),
        y_label: "robots / m".into(),
        lines: vec![
            Line::solid(thin(pushers, MAX_POINTS), PUSHING, 2, Some("robots pushing".into())),
            Line::solid(thin(distance, MAX_POINTS), BLACK, 2, Some("distance to the goal (m)".into())),
            Line::dashed(
                vec![(t[0], gr), (*t.last().expect("rows"), gr)],
                RGBColor(40, 160, 60),
                Some("goal radius".into()),
            ),
        ],
        vlines: run.events.clone(),
        ..Panel::default()
    };
    Ok(Some(Figure {
        name: "pushing".into(),
        caption: format!("{}: occlusion-based transport", run.info.scene),
        size: (1000, 1000),
        grid: (2, 1),
        panels: vec![paths, over_time],
        heatmap: None,
    }))
}

/// Robots that steer by their own bearings: how far their directions disagree, and how far
/// the load heads off the goal, over time (none for a team told one direction).
fn disagreement(run: &RunFiles) -> Result<Option<Figure>, FigureError> {
    let (info, events, load) = (&run.info, &run.events, &run.load);
    let t = load.column("t")?;
    let t_end = *t.last().expect("not empty");
    if let (Ok(dis), Ok(err)) = (load.column("disagreement_deg"), load.column("heading_error_deg"))
        && dis.iter().any(|d| *d > 0.0)
    {
        let series = |c: &[f64]| thin(t.iter().copied().zip(c.iter().copied()).collect(), MAX_POINTS);
        let mut a = Panel {
            title: "disagreement of the robots' directions, max_ij |phi_i - phi_j|".into(),
            x_label: "t (s)".into(),
            y_label: "disagreement (deg)".into(),
            vlines: events.clone(),
            ..Panel::default()
        };
        a.lines.push(Line::solid(series(dis), BLACK, 2, None));
        a.lines.push(Line::dashed(vec![(t[0], 1.0), (t_end, 1.0)], RED, Some("1 deg".into())));
        let mut b = Panel {
            title: "heading error of the load's velocity against phi".into(),
            x_label: "t (s)".into(),
            y_label: "error (deg)".into(),
            vlines: events.clone(),
            ..Panel::default()
        };
        b.lines.push(Line::solid(series(err), BLACK, 2, None));
        return Ok(Some(Figure {
            name: "disagreement".into(),
            caption: format!("{}: agreement on the direction", info.scene),
            size: (1000, 800),
            grid: (2, 1),
            panels: vec![a, b],
            heatmap: None,
        }));
    }
    Ok(None)
}

/// The path the recorded commands ask for from `start`: `v_des` along `phi` over each row's
/// interval, with a point wherever the command changed (and at both ends).
fn desired_path(start: (f64, f64), t: &[f64], commands: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut p = start;
    let mut out = vec![p];
    for k in 1..t.len() {
        let (v, phi) = commands[k - 1];
        let h = t[k] - t[k - 1];
        p = (p.0 + v * h * phi.cos(), p.1 + v * h * phi.sin());
        if k + 1 == t.len() || commands[k] != commands[k - 1] {
            out.push(p);
        }
    }
    out
}

/// An angle series (deg) made continuous: each value the one of its turns nearest the
/// previous (the first nearest `reference`), so that a heading near 180 deg does not jump.
fn unwrap_deg(values: &[f64], reference: f64) -> Vec<f64> {
    let mut last = reference;
    values
        .iter()
        .map(|&v| {
            let u = v + 360.0 * ((last - v) / 360.0).round();
            last = u;
            u
        })
        .collect()
}

fn trials_figures(dir: &Path) -> Result<Vec<Figure>, FigureError> {
    let table = read_csv(&dir.join("trials.csv"))?;
    let summary_path = dir.join("summary.json");
    let text = std::fs::read_to_string(&summary_path)
        .map_err(|e| err(format!("{}: cannot read: {e}", summary_path.display())))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| err(format!("{}: not a trials summary: {e}", summary_path.display())))?;
    let first = v.get("per_trial").and_then(|a| a.get(0));
    let field = |k: &str| first.and_then(|s| s.get(k)).and_then(|x| x.as_f64());
    let (speed, direction) = (field("target_speed_m_s"), field("target_direction_deg"));
    let trials = v.get("trials").and_then(|x| x.as_u64()).unwrap_or(0);
    let scene = v.get("scene").and_then(|x| x.as_str()).unwrap_or("trials");
    let t = table.column("t")?;
    // The trials share their scene's events: the first trial's.
    let events = read_events(&dir.join("trial_000"))?;
    let band = |mean: &[f64], std: &[f64], xs: &[f64]| -> Vec<(f64, f64, f64)> {
        xs.iter().zip(mean.iter().zip(std)).map(|(&x, (&m, &s))| (x, m - s, m + s)).collect()
    };
    let line = |xs: &[f64], ys: &[f64]| -> Vec<(f64, f64)> { xs.iter().copied().zip(ys.iter().copied()).collect() };
    let blue = robot_colour(0);
    let t_end = t.last().copied().unwrap_or(0.0);
    let mut panels = Vec::new();
    for (key, title, unit, target) in [
        ("speed", "speed of the load CG", "m/s", speed),
        ("heading", "heading of the load CG's velocity", "deg", direction),
    ] {
        let (mean, std) = (table.column(&format!("{key}_mean"))?, table.column(&format!("{key}_std"))?);
        // Headings are circular means: drawn continuous, near the target.
        let unwrapped;
        let mean = if key == "heading" {
            unwrapped = unwrap_deg(mean, target.unwrap_or(0.0));
            &unwrapped[..]
        } else {
            mean
        };
        let mut p = Panel {
            title: format!("{title}: mean ± 1 std over {trials} trials"),
            x_label: "t (s)".into(),
            y_label: format!("{key} ({unit})"),
            bands: vec![Band { points: band(mean, std, t), colour: blue, label: Some("± 1 std".into()) }],
            lines: vec![Line::solid(line(t, mean), blue, 2, Some("mean".into()))],
            vlines: events.clone(),
            ..Panel::default()
        };
        if let Some(target) = target {
            let shown = value_label(target);
            p.lines.push(Line::dashed(vec![(0.0, target), (t_end, target)], BLACK, Some(format!("target {shown}"))));
        }
        panels.push(p);
    }
    let (xm, ym_m, ys_m) = (table.column("x_mean")?, table.column("y_mean")?, table.column("y_std")?);
    // y in a unit that reads (millimetres when the paths stay within centimetres of the axis).
    let y_extent = ym_m.iter().zip(ys_m).map(|(m, s)| m.abs() + s).fold(0.0, f64::max);
    let (scale, unit) = chart::length_unit(y_extent);
    let ym: Vec<f64> = ym_m.iter().map(|v| v * scale).collect();
    let ys: Vec<f64> = ys_m.iter().map(|v| v * scale).collect();
    let (ym, ys) = (&ym[..], &ys[..]);
    let mut path = Panel {
        title: format!("path of the load CG: mean ± 1 std of y over {trials} trials"),
        x_label: "x (m)".into(),
        y_label: format!("y ({unit})"),
        bands: vec![Band { points: band(ym, ys, xm), colour: blue, label: Some("± 1 std of y".into()) }],
        lines: vec![Line::solid(line(xm, ym), blue, 2, Some("mean".into()))],
        ..Panel::default()
    };
    if let (Some(v), Some(d), Some(&x0), Some(&y0)) = (speed, direction, xm.first(), ym_m.first()) {
        let (c, s) = (d.to_radians().cos(), d.to_radians().sin());
        let len = v * t_end;
        let end = (x0 + len * c, (y0 + len * s) * scale);
        path.lines.push(Line::dashed(vec![(x0, y0 * scale), end], BLACK, Some("desired path".into())));
    }
    panels.push(path);
    Ok(vec![Figure {
        name: "trials".into(),
        caption: format!("{scene}: {trials} trials, mean and spread (Fig. 11)"),
        size: (1000, 1100),
        grid: (3, 1),
        panels,
        heatmap: None,
    }])
}

/// A swept parameter's axis label, with its unit when the name is a known one.
fn param_label(name: &str) -> String {
    let unit = match name.rsplit('.').next().unwrap_or(name) {
        "robots" => "count",
        "k" | "k1" | "k2" | "max_force" => "N",
        "eps" | "eps1" | "eps2" | "eps_v" | "speed" => "m/s",
        "eps_h" => "rad",
        "compass_noise_deg" | "compass_bias_deg" | "direction_deg" | "theta_deg" => "deg",
        "accel_limit" | "accel_noise" | "accel_bias" => "m/s^2",
        "load_mass" | "robot_mass" | "mass" => "kg",
        "load_inertia" | "inertia" => "kg m^2",
        "dt" | "duration" | "record_interval" => "s",
        "noise" => "x default noise",
        _ => return name.to_string(),
    };
    format!("{name} ({unit})")
}

fn sweep_figures(dir: &Path) -> Result<Vec<Figure>, FigureError> {
    let path = dir.join("sweep.csv");
    let table = read_text_csv(&path)?;
    let params = crate::sim::telemetry::metrics::swept_columns(&table.header);
    if params.is_empty() {
        return Err(err(format!("{}: no parameter columns", path.display())));
    }
    let numeric = |name: &str| -> Vec<Option<f64>> { table.text(name).iter().map(|s| s.parse::<f64>().ok()).collect() };
    // A parameter whose values are names (`controller`) is numbered in the order its names
    // first appear in point order (rows are written as their runs end, in any order), and its
    // axis says which number is which.
    let point: Vec<usize> = table.text("point").iter().map(|t| t.parse().unwrap_or(usize::MAX)).collect();
    let mut in_point_order: Vec<usize> = (0..point.len()).collect();
    in_point_order.sort_by_key(|&r| point[r]);
    let mut categories: Vec<Vec<String>> = vec![Vec::new(); params.len()];
    let columns: Vec<Vec<Option<f64>>> = params
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let text = table.text(p);
            if text.iter().all(|t| t.is_empty() || t.parse::<f64>().is_ok()) {
                return numeric(p);
            }
            let names = &mut categories[k];
            for &r in &in_point_order {
                if let Some(t) = text.get(r)
                    && !names.iter().any(|n| n == t)
                {
                    names.push(t.to_string());
                }
            }
            text.iter().map(|t| names.iter().position(|n| n == t).map(|i| i as f64)).collect()
        })
        .collect();
    let axis_label = |k: usize| {
        let names = &categories[k];
        if names.is_empty() {
            param_label(&params[k])
        } else {
            let list: Vec<String> = names.iter().enumerate().map(|(i, n)| format!("{i} = {n}")).collect();
            format!("{} ({})", params[k], list.join(", "))
        }
    };
    let texts: Vec<Vec<&str>> = params.iter().map(|p| table.text(p)).collect();
    // The metrics table says which metrics a sweep draws; teams that steer by bearings (their
    // directions disagreed, or agreed late) also get theirs (agreement times).
    use crate::sim::telemetry::metrics::{Show, shown_in};
    let bearings = table.header.iter().any(|h| h == "agreed_at_s")
        && numeric("final_disagreement_deg")
            .iter()
            .flatten()
            .chain(numeric("agreed_at_s").iter().flatten())
            .any(|v| *v > 0.0);
    let mut metrics: Vec<(&str, String)> = shown_in(Show::SweepFigure).map(|m| (m.name, m.axis())).collect();
    if bearings {
        metrics.extend(shown_in(Show::SweepFigureWithBearings).map(|m| (m.name, m.axis())));
    }
    let mut figures = Vec::new();
    for (k, param) in params.iter().enumerate() {
        let mut panels = Vec::new();
        for (metric, label) in &metrics {
            let values = numeric(metric);
            // One line per combination of the other parameters.
            let mut groups: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
            let mut missing = 0;
            for row in 0..values.len() {
                let key: Vec<String> = params
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| j != k)
                    .map(|(j, p)| format!("{p}={}", texts[j][row]))
                    .collect();
                match (columns[k][row], values[row]) {
                    (Some(x), Some(y)) => groups.entry(key.join(", ")).or_default().push((x, y)),
                    _ => missing += 1,
                }
            }
            let many = groups.len() > 10;
            let mut panel = Panel {
                title: if missing > 0 {
                    let runs = if missing == 1 { "run" } else { "runs" };
                    format!("{label} against {param} ({missing} {runs} without a value: not established or failed)")
                } else {
                    format!("{label} against {param}")
                },
                x_label: axis_label(k),
                y_label: label.into(),
                ..Panel::default()
            };
            for (g, (key, mut pts)) in groups.into_iter().enumerate() {
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let colour = robot_colour(g);
                panel.markers.extend(pts.iter().map(|&(x, y)| (x, y, colour)));
                let label = (!many && !key.is_empty()).then_some(key);
                panel.lines.push(Line::solid(pts, colour, 2, label));
            }
            panels.push(panel);
        }
        figures.push(Figure {
            name: format!("sweep_{}", param.replace(['.', '/', ' '], "_")),
            caption: format!(
                "sweep over {}: converged and settled times and drift against {param}",
                params.join(" x ")
            ),
            size: (1000, 370 * metrics.len() as u32),
            grid: (metrics.len(), 1),
            panels,
            heatmap: None,
        });
    }
    if params.len() == 2 {
        let axis = |c: &Vec<Option<f64>>| {
            let mut v: Vec<f64> = c.iter().flatten().copied().collect();
            v.sort_by(|a, b| a.total_cmp(b));
            v.dedup();
            v
        };
        let (xs, ys) = (axis(&columns[0]), axis(&columns[1]));
        let maps = metrics
            .iter()
            .map(|(metric, label)| {
                let values = numeric(metric);
                let mut grid = vec![vec![None; xs.len()]; ys.len()];
                for row in 0..values.len() {
                    if let (Some(x), Some(y)) = (columns[0][row], columns[1][row]) {
                        let c = xs.iter().position(|v| *v == x).expect("on the axis");
                        let r = ys.iter().position(|v| *v == y).expect("on the axis");
                        grid[r][c] = values[row];
                    }
                }
                Heatmap {
                    title: format!("{label} (grey: none)"),
                    x: (axis_label(0), xs.clone()),
                    y: (axis_label(1), ys.clone()),
                    values: grid,
                }
            })
            .collect();
        figures.push(Figure {
            name: "sweep_heatmap".into(),
            caption: format!("sweep over {} x {}", params[0], params[1]),
            size: (1000, 470 * metrics.len() as u32),
            grid: (metrics.len(), 1),
            panels: Vec::new(),
            heatmap: Some(maps),
        });
    }
    Ok(figures)
}
