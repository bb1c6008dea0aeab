//! `cotransport compare`: the same scene (its events, drag, noise and seeds) run once per
//! controller, in parallel, with one row per controller in `DIR/compare.csv` and each run's
//! files under `DIR/<controller>/` (with `--trials K`, `DIR/<controller>/trial_NNN/`, and the
//! row the mean over the trials).
//!
//! A controller is named by its key (a registered law's module name: `sliding_mode`, `pi`, ...,
//! see [`crate::sim::control::registry::KEYS`]; or a registered custom law's name). Its gains: the scene's own controller when it is that law, else the scene's
//! `compare: (...)` entry, else the law's default for the scene
//! ([`crate::sim::control::registry::defaults`]).

use crate::run::app::{RunStatus, Simulation};
use crate::scene::Scene;
use crate::sim::control::ControllerSpec;
use crate::sim::telemetry::Summary;
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// What to compare and where.
#[derive(Debug, Clone)]
pub struct CompareOptions {
    /// The controllers' keys, in the order of the rows.
    pub controllers: Vec<String>,
    /// Output directory.
    pub out: PathBuf,
    /// Trials per controller (seeds `trial_seed(seed, k)`, as `--trials`); 1: one run with the
    /// scene's seed.
    pub trials: usize,
    /// Steps per run (default: the scene's duration).
    pub steps: Option<u64>,
    /// Worker threads.
    pub threads: usize,
}

/// A bad `compare` request, or its output could not be written.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareError {
    /// One line.
    pub message: String,
    /// `true`: writing the results failed (exit 1); `false`: bad input (exit 2).
    pub output: bool,
}

impl fmt::Display for CompareError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for CompareError {}

fn input(message: String) -> CompareError {
    CompareError { message, output: false }
}

/// One controller's row.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareRow {
    /// Its key (or a Python law's name).
    pub controller: String,
    /// The law's gains as it ran, in one line ([`gains_text`]; a Python law's own words).
    pub gains: String,
    /// The summaries of its runs (one per trial), in trial order; empty when it failed.
    pub runs: Vec<Summary>,
    /// Why its runs failed, if they did.
    pub error: Option<String>,
}

/// The columns of `compare.csv` before the per-event recovery columns.
pub static COMPARE_COLUMNS: std::sync::LazyLock<Vec<&'static str>> = std::sync::LazyLock::new(|| {
    let mut columns = vec!["controller", "status", "runs"];
    columns.extend(crate::sim::telemetry::metrics::compare().map(|m| m.name));
    columns.push("gains");
    columns
});

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let v: Vec<f64> = values.collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// A time over trials: the mean when every trial has one, else none.
fn mean_all(values: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let v: Option<Vec<f64>> = values.collect();
    v.and_then(|v| mean(v.into_iter()))
}

fn cell(v: Option<f64>) -> String {
    match v {
        None => String::new(),
        Some(v) if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e7) => format!("{v:.6e}"),
        Some(v) => format!("{v:.6}"),
    }
}

fn quote(text: &str) -> String {
    format!("\"{}\"", text.replace('"', "'"))
}

impl CompareRow {
    /// The row's cells, with one recovery cell per event of `event_names`.
    pub fn cells(&self, events: usize) -> Vec<String> {
        let r = &self.runs;
        let mut cells = vec![
            self.controller.clone(),
            if self.error.is_some() { "failed".into() } else { "ok".into() },
            r.len().to_string(),
        ];
        cells.extend(crate::sim::telemetry::metrics::compare().map(|metric| cell(metric.mean(r))));
        cells.push(quote(&self.gains));
        for k in 0..events {
            cells.push(cell(mean_all(
                r.iter().map(|s| s.events.get(k).and_then(|e| e.recovered_at_s.map(|t| t - e.time_s))),
            )));
        }
        cells.push(self.error.as_deref().map(quote).unwrap_or_default());
        cells
    }
}

/// The law's gains in one line: `kp=10, ki=83.3`.
pub fn gains_text(spec: &ControllerSpec) -> String {
    spec.law().params().iter().map(|p| format!("{}={}", p.path, p.value)).collect::<Vec<_>>().join(", ")
}

/// `compare.csv`'s header for a scene with these events.
pub fn header(scene: &Scene) -> String {
    let mut cols: Vec<String> = COMPARE_COLUMNS.iter().map(|c| c.to_string()).collect();
    for (i, e) in scene.events.iter().enumerate() {
        cols.push(format!("recovery_{i}_{}_s", e.event.name()));
    }
    cols.push("error".into());
    cols.join(",")
}

/// The scene each controller runs, validated as a scene file would be (for runs of `steps`
/// steps when given, see [`Scene::from_ron_str_for_steps`]).
pub fn scenes(scene: &Scene, controllers: &[String], steps: Option<u64>) -> Result<Vec<(String, Scene)>, CompareError> {
    if controllers.is_empty() {
        return Err(input("--controllers: name at least one controller".into()));
    }
    let mut out: Vec<(String, Scene)> = Vec::new();
    for key in controllers {
        let key = key.trim().to_string();
        if out.iter().any(|(k, _)| *k == key) {
            return Err(input(format!("--controllers: {key} is named twice")));
        }
        let spec = ControllerSpec::for_key(&key, scene).map_err(|e| input(format!("--controllers: {e}")))?;
        let mut s = scene.clone();
        s.set_controller(spec);
        let s =
            s.reread(&format!("{} with {key}", scene.name), steps).map_err(|e| input(format!("--controllers: {e}")))?;
        out.push((key, s));
    }
    Ok(out)
}

fn io(path: &Path, e: std::io::Error) -> CompareError {
    CompareError { message: format!("{}: {e}", path.display()), output: true }
}

/// Makes `out` a comparison's folder: claimed (not another kind of run's), an earlier
/// comparison's figures removed (they show its rows, not these; `--plots` draws them anew).
pub fn prepare(out: &Path) -> Result<(), CompareError> {
    crate::sim::telemetry::claim(out, "a comparison").map_err(|e| input(e.to_string()))?;
    crate::sim::telemetry::clear_figures(out, "a comparison")
        .map_err(|e| CompareError { message: e.to_string(), output: true })?;
    std::fs::create_dir_all(out).map_err(|e| io(out, e))
}

/// Runs the comparison; writes `compare.csv` (and each run's files) under `options.out`.
pub fn run_compare(scene: &Scene, options: &CompareOptions) -> Result<Vec<CompareRow>, CompareError> {
    let runs = scenes(scene, &options.controllers, options.steps)?;
    let out = &options.out;
    prepare(out)?;
    let rows = run_rows(&runs, options.trials, options.steps, options.threads, Some(out));
    write_table(scene, &rows, out)?;
    Ok(rows)
}

/// The rows of `runs` (each controller's key and scene, from [`scenes`]): `trials` trials each
/// (seeds [`crate::run::trials::trial_seed`]`(seed, t)` when more than one), `steps` steps (default
/// the scene's duration), on `threads` threads; with `out`, each run's files under
/// `out/<controller>/` (`.../trial_NNN/` with trials). A controller's trials run side by side
/// in one world; its row does not depend on `threads` or on the other controllers.
pub fn run_rows(
    runs: &[(String, Scene)],
    trials: usize,
    steps: Option<u64>,
    threads: usize,
    out: Option<&Path>,
) -> Vec<CompareRow> {
    let trials = trials.max(1);
    // Every (controller, trial) is one run; a job is a controller's share of its trials (as
    // many shares as threads), run side by side in one world. The workers take jobs in turn.
    let jobs: Vec<(usize, usize)> = (0..runs.len()).flat_map(|c| (0..trials).map(move |t| (c, t))).collect();
    let threads = threads.max(1);
    let share = trials.div_ceil(threads).max(1);
    let chunks: Vec<(usize, Vec<usize>)> = (0..runs.len())
        .flat_map(|c| (0..trials).step_by(share).map(move |t0| (c, (t0..(t0 + share).min(trials)).collect())))
        .collect();
    type Outcome = Option<Result<Summary, String>>;
    let results: Mutex<Vec<Outcome>> = Mutex::new(vec![None; jobs.len()]);
    let next = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..threads.clamp(1, chunks.len()) {
            s.spawn(|| {
                crate::lifecycle::set_panic_policy(crate::lifecycle::PanicPolicy::Record);
                loop {
                    if crate::lifecycle::interrupt().is_some() {
                        break;
                    }
                    let j = next.fetch_add(1, Ordering::Relaxed);
                    let Some((c, ts)) = chunks.get(j) else { break };
                    let (key, base) = &runs[*c];
                    let trial = |t: usize| {
                        let mut scene = base.clone();
                        if trials > 1 {
                            scene.sim.seed = crate::run::trials::trial_seed(base.sim.seed, t);
                        }
                        let dir = out.map(|out| {
                            if trials > 1 { out.join(key).join(format!("trial_{t:03}")) } else { out.join(key) }
                        });
                        (scene, dir)
                    };
                    let runs: Vec<(Scene, Option<PathBuf>)> = ts.iter().map(|&t| trial(t)).collect();
                    let steps = steps.unwrap_or_else(|| runs[0].0.duration_steps());
                    let outcomes = run_batched(&runs, steps).unwrap_or_else(|| {
                        // Something panicked (a bug): each trial alone, a panic its error.
                        runs.iter()
                            .map(|(scene, dir)| {
                                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                                    run_one(scene, steps, dir.as_deref())
                                }))
                                .unwrap_or_else(|_| {
                                    let message =
                                        crate::lifecycle::take_panic_message().unwrap_or_else(|| "a panic".into());
                                    Err(crate::lifecycle::internal_error_line(&message))
                                })
                            })
                            .collect()
                    });
                    let mut results = results.lock().unwrap_or_else(|e| e.into_inner());
                    for (&t, r) in ts.iter().zip(outcomes) {
                        results[c * trials + t] = Some(r);
                    }
                }
            });
        }
    });
    let results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    let mut rows = Vec::new();
    for (c, (key, s)) in runs.iter().enumerate() {
        let mut row =
            CompareRow { controller: key.clone(), gains: gains_text(&s.controller), runs: Vec::new(), error: None };
        for (j, &(jc, _)) in jobs.iter().enumerate() {
            if jc != c {
                continue;
            }
            match &results[j] {
                Some(Ok(summary)) => row.runs.push(summary.clone()),
                Some(Err(e)) => {
                    row.error.get_or_insert_with(|| e.clone());
                }
                None => {
                    row.error.get_or_insert_with(|| "interrupted before it ran".into());
                }
            }
        }
        if row.error.is_some() {
            row.runs.clear();
        }
        rows.push(row);
    }
    rows
}

/// Writes `compare.csv` of `rows` (of `scene`'s runs: its events give the recovery columns)
/// under `out`, whole or not at all (a temporary name, then renamed).
pub fn write_table(scene: &Scene, rows: &[CompareRow], out: &Path) -> Result<(), CompareError> {
    let path = out.join("compare.csv");
    let mut text = header(scene) + "\n";
    for row in rows {
        text += &(row.cells(scene.events.len()).join(",") + "\n");
    }
    let partial = out.join("compare.csv.partial");
    std::fs::File::create(&partial)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .and_then(|()| std::fs::rename(&partial, &path))
        .map_err(|e| io(&path, e))
}

/// The trials `runs` (scene, output folder) of one law side by side in one world
/// ([`crate::run::batch::Batch`]), each for `steps` steps: their summaries or errors, `None`
/// when something panicked (a bug: they are then run alone).
fn run_batched(runs: &[(Scene, Option<PathBuf>)], steps: u64) -> Option<Vec<Result<Summary, String>>> {
    let ran = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        crate::lifecycle::set_context(&runs[0].0.name);
        let mut batch = crate::run::batch::Batch::new(&runs[0].0);
        let mut slots = Vec::with_capacity(runs.len());
        for (scene, dir) in runs {
            let header = scene.robots_header();
            slots.push(match dir.as_deref().map(|dir| crate::sim::telemetry::OutputDir::create(dir, &header)) {
                None => Ok(batch.add(scene, None)),
                Some(Ok(output)) => Ok(batch.add(scene, Some(output))),
                Some(Err(e)) => Err(e.to_string()),
            });
        }
        if batch.is_empty() {
            return Some(slots.into_iter().map(|s| s.map(|_| unreachable!("no slot"))).collect());
        }
        batch.run(steps).ok()?;
        let mut results: Vec<Option<Result<Summary, String>>> =
            batch.finish().into_iter().map(|r| Some(r.map_err(|e| e.to_string()))).collect();
        Some(slots.into_iter().map(|s| s.and_then(|k| results[k].take().expect("one result a slot"))).collect())
    }));
    let _ = crate::lifecycle::take_panic_message();
    ran.ok().flatten()
}

fn run_one(scene: &Scene, steps: u64, dir: Option<&Path>) -> Result<Summary, String> {
    crate::lifecycle::set_context(&scene.name);
    let mut sim = match dir {
        Some(dir) => Simulation::with_output(scene, dir).map_err(|e| e.to_string())?,
        None => Simulation::new(scene),
    };
    match sim.run(steps).map_err(|e| e.to_string())? {
        RunStatus::Complete | RunStatus::Interrupted(_) => sim.finish().map_err(|e| e.to_string()),
    }
}

/// The comparison as a table for people: a column per metric of `compare.csv` (the metrics
/// table's labels; times in s, "never" when a trial never got there; the rest with their
/// units).
pub fn table(rows: &[CompareRow]) -> String {
    use crate::sim::telemetry::metrics::{self, Read};
    let metrics: Vec<_> = metrics::compare().collect();
    let mut lines: Vec<Vec<String>> =
        vec![std::iter::once("controller".to_string()).chain(metrics.iter().map(|m| m.label.to_string())).collect()];
    let mut failures = Vec::new();
    for row in rows {
        if let Some(e) = &row.error {
            failures.push(format!("{} failed: {e}", row.controller));
            continue;
        }
        let mut cells = vec![row.controller.clone()];
        for m in &metrics {
            cells.push(match (m.read, m.mean(&row.runs)) {
                (Read::Time(_) | Read::Established { .. }, Some(t)) => format!("{t:.3} s"),
                (Read::Time(_) | Read::Established { .. }, None) => "never".into(),
                // Means of laws side by side: three significant digits, whatever their size.
                (Read::Value(_), Some(v)) => format!("{v:.3e} {}", m.unit),
                (Read::Value(_), None) => String::new(),
            });
        }
        lines.push(cells);
    }
    let widths: Vec<usize> =
        (0..lines[0].len()).map(|k| lines.iter().map(|l| l[k].chars().count()).max().unwrap_or(0)).collect();
    let mut out = String::new();
    for line in &lines {
        let cells: Vec<String> = line
            .iter()
            .zip(&widths)
            .enumerate()
            .map(|(k, (c, w))| if k == 0 { format!("{c:<w$}") } else { format!("{c:>w$}") })
            .collect();
        out += cells.join("  ").trim_end();
        out += "\n";
    }
    for f in failures {
        out += &f;
        out += "\n";
    }
    out
}
