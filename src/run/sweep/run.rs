//! Running a sweep and joining sharded ones: `sweep.json` (what the sweep is: scene, grid,
//! steps, shard) and `sweep.csv` (one row per finished run, written and flushed as each run
//! ends, so an interrupted sweep keeps every finished row and `--resume` runs only the rest).

use super::{Grid, Param, SweepError};
use crate::run::app::{RunStatus, Simulation};
use crate::run::batch::Batch;
use crate::scene::Scene;
use crate::sim::telemetry::Summary;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

pub use crate::sim::telemetry::metrics::{METRIC_COLUMNS, swept_columns};

fn header(grid: &Grid) -> String {
    let mut cols = vec!["point".to_string()];
    cols.extend(grid.params.iter().map(|p| p.name.clone()));
    cols.extend(METRIC_COLUMNS.iter().map(|c| c.to_string()));
    cols.join(",")
}

fn quote(text: &str) -> String {
    format!("\"{}\"", text.replace('"', "\"\"").replace(['\n', '\r'], " "))
}

/// What a sweep is; `sweep.json`. Two directories hold parts of the same sweep when all but
/// `shard` agree.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Scene name.
    pub scene: String,
    /// The scene's full text (RON), as the sweep read it.
    pub scene_ron: String,
    /// Swept parameters and their values, in `--set` order.
    pub params: Vec<(String, Vec<f64>)>,
    /// Steps per run (`None`: each point's own duration).
    pub steps: Option<u64>,
    /// Points of the whole grid.
    pub points: usize,
    /// `(I, N)` when this directory holds shard I of N; `None` for the whole grid.
    pub shard: Option<(usize, usize)>,
}

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Output directory (created if needed).
    pub out: PathBuf,
    /// Steps per run (`None`: each point's scene duration).
    pub steps: Option<u64>,
    /// Worker threads.
    pub threads: usize,
    /// Skip the points already in `sweep.csv`.
    pub resume: bool,
    /// `(I, N)`: run only shard I of N (1-based).
    pub shard: Option<(usize, usize)>,
    /// Progress on stderr (indicatif; hidden when stderr is not a terminal).
    pub progress: bool,
    /// Testing aid: every run panics at this step, as a bug would.
    pub inject_panic: Option<u64>,
}

/// What a sweep did.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepReport {
    /// Points of the whole grid.
    pub points: usize,
    /// Points of this shard.
    pub in_shard: usize,
    /// Points run now (their rows written).
    pub ran: usize,
    /// Points found already done (`--resume`).
    pub skipped: usize,
    /// Runs that failed (their rows say why).
    pub failed: usize,
    /// The CSV file.
    pub csv: PathBuf,
    /// The signal that stopped the sweep before every point ran (its rows are kept;
    /// `--resume` runs the rest).
    pub interrupted: Option<i32>,
}

fn io_err(path: &Path, what: &str, e: std::io::Error) -> SweepError {
    SweepError(format!("{}: cannot {what}: {e}", path.display()))
}

fn write_atomic(path: &Path, text: &str) -> Result<(), SweepError> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let temp = path.with_file_name(format!(".{name}.partial"));
    crate::lifecycle::write_through(&temp, path, |t| std::fs::write(t, text))
        .map_err(|(path, action, e)| io_err(&path, action, e))
}

fn read_manifest(dir: &Path) -> Result<Manifest, SweepError> {
    let path = dir.join("sweep.json");
    let text = std::fs::read_to_string(&path).map_err(|e| io_err(&path, "read", e))?;
    serde_json::from_str(&text).map_err(|e| SweepError(format!("{}: not a sweep manifest: {e}", path.display())))
}

/// The finished rows of a `sweep.csv` (point -> line), after cutting off a last line that an
/// interrupted write left incomplete. Checks the header.
fn finished_rows(path: &Path, expected_header: &str) -> Result<BTreeMap<usize, String>, SweepError> {
    let text = std::fs::read_to_string(path).map_err(|e| io_err(path, "read", e))?;
    let complete = match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    };
    if complete.len() < text.len() {
        // A row cut short by a kill: drop it, it will be run again.
        let f = std::fs::OpenOptions::new().write(true).open(path).map_err(|e| io_err(path, "open", e))?;
        f.set_len(complete.len() as u64).map_err(|e| io_err(path, "truncate", e))?;
    }
    let mut lines = complete.lines();
    match lines.next() {
        Some(h) if h == expected_header => {}
        Some(h) => {
            return Err(SweepError(format!(
                "{}: its header '{h}' is not this sweep's '{expected_header}'",
                path.display()
            )));
        }
        None => return Ok(BTreeMap::new()),
    }
    let mut rows = BTreeMap::new();
    for (k, line) in lines.enumerate() {
        let point = line
            .split(',')
            .next()
            .and_then(|p| p.parse::<usize>().ok())
            .ok_or_else(|| SweepError(format!("{}:{}: no point index", path.display(), k + 2)))?;
        rows.insert(point, line.to_string());
    }
    Ok(rows)
}

/// A number for a CSV cell: shortest round-trip form, scientific when tiny or huge.
fn cell(v: f64) -> String {
    // Twelve significant digits: 2.3 s, not the 2.3000000000000003 that 2300 steps of 1 ms give.
    let v = super::round12(v);
    if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e7) { format!("{v:e}") } else { format!("{v}") }
}

/// The swept values of point `p` as cells (a law's key for `controller`).
fn value_cells(grid: &Grid, p: usize) -> Vec<String> {
    grid.params
        .iter()
        .zip(grid.point(p))
        .map(|(param, v)| super::value_label(&param.name, v).unwrap_or_else(|| cell(v)))
        .collect()
}

/// One run's row (`None`: an interrupt stopped it; it is left for `--resume`). A panic in
/// the run (a bug) is a `failed` row saying so, and the sweep goes on.
fn run_point(grid: &Grid, scene: &Scene, p: usize, options: &SweepOptions) -> Option<(String, bool)> {
    let steps = options.steps.unwrap_or_else(|| scene.duration_steps());
    let team = scene.robots.len().to_string();
    let mut sim = match Simulation::try_new(scene) {
        Ok(sim) => sim,
        Err(e) => return Some((failed_row(grid, p, &team, &e.to_string()), false)),
    };
    if let Some(k) = options.inject_panic {
        sim.inject_panic_at(k);
    }
    let summary = match sim.run(steps) {
        Ok(RunStatus::Interrupted(_)) => return None,
        Ok(RunStatus::Complete) => sim.finish().map_err(|e| e.to_string()),
        Err(e) => Err(e.to_string()),
    };
    Some(row_of(grid, scene, p, summary))
}

/// The row of a run that finished (`Ok`: its summary) or failed.
fn row_of(grid: &Grid, scene: &Scene, p: usize, summary: Result<Summary, String>) -> (String, bool) {
    let team = scene.robots.len().to_string();
    match summary {
        Ok(s) => {
            let mut cells: Vec<String> = vec![p.to_string()];
            cells.extend(value_cells(grid, p));
            cells.push(team);
            cells.push("ok".into());
            for metric in crate::sim::telemetry::metrics::sweep() {
                cells.push(metric.of(&s).map(cell).unwrap_or_default());
            }
            cells.push(String::new());
            (cells.join(","), true)
        }
        Err(e) => (failed_row(grid, p, &team, &e), false),
    }
}

/// Points of one shape: the world's key, the steps, and each point's place in the chunk and
/// scene.
type Group = (String, u64, Vec<(usize, Scene)>);

/// Points run side by side in one world ([`Batch`]) at most.
const BATCH_POINTS: usize = 256;

/// The rows of the points `ps`, in order (`None`: an interrupt stopped that point's run; it
/// is left for `--resume`). Points of one shape (the same plugins, see
/// [`crate::run::batch::world_key`], and the same steps) run side by side in one world; a
/// point alone in its shape, or a group in which something panicked (a bug: each of its
/// points is then run alone, as a failed row says), runs as [`run_point`] runs it.
fn run_points(grid: &Grid, base: &Scene, ps: &[usize], options: &SweepOptions) -> Vec<Option<(String, bool)>> {
    let mut rows: Vec<Option<Option<(String, bool)>>> = vec![None; ps.len()];
    let mut groups: Vec<Group> = Vec::new();
    for (j, &p) in ps.iter().enumerate() {
        match grid.scene(base, p, options.steps) {
            Ok(scene) => {
                let steps = options.steps.unwrap_or_else(|| scene.duration_steps());
                let key = crate::run::batch::world_key(&scene);
                match groups.iter_mut().find(|(k, s, _)| *k == key && *s == steps) {
                    Some(group) => group.2.push((j, scene)),
                    None => groups.push((key, steps, vec![(j, scene)])),
                }
            }
            // Not reached (every point was validated), but a row all the same.
            Err(e) => rows[j] = Some(Some((failed_row(grid, p, "", &e.to_string()), false))),
        }
    }
    for (_, steps, group) in groups {
        let batched = if group.len() > 1 { run_batched(grid, &group, steps, ps, options) } else { None };
        match batched {
            Some(out) => {
                for ((j, _), row) in group.iter().zip(out) {
                    rows[*j] = Some(row);
                }
            }
            None => {
                for (j, scene) in &group {
                    rows[*j] = Some(alone(grid, scene, ps[*j], options));
                }
            }
        }
    }
    rows.into_iter().map(|r| r.flatten()).collect()
}

/// One point run alone, a panic anywhere in it (outside a step too) its failed row.
fn alone(grid: &Grid, scene: &Scene, p: usize, options: &SweepOptions) -> Option<(String, bool)> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_point(grid, scene, p, options))).unwrap_or_else(|_| {
        let message = crate::lifecycle::take_panic_message().unwrap_or_else(|| "a panic".into());
        let line = crate::lifecycle::internal_error_line(&message);
        Some((failed_row(grid, p, &scene.robots.len().to_string(), &line), false))
    })
}

/// The points of one shape (`group`: their index in `ps` and scene) for `steps` steps in one
/// world: their rows, `None` for each when an interrupt stopped them; `None` in all when
/// something panicked (they are then run alone).
fn run_batched(
    grid: &Grid,
    group: &[(usize, Scene)],
    steps: u64,
    ps: &[usize],
    options: &SweepOptions,
) -> Option<Vec<Option<(String, bool)>>> {
    let ran = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        crate::lifecycle::set_context(&group[0].1.name);
        let mut batch = Batch::new(&group[0].1);
        for (_, scene) in group {
            batch.add(scene, None);
        }
        if let Some(k) = options.inject_panic {
            batch.inject_panic_at(k);
        }
        batch.run(steps).ok()?;
        let interrupted = batch.interrupted().is_some();
        let results = batch.finish();
        Some(
            group
                .iter()
                .zip(results)
                .map(|((j, scene), r)| {
                    (!interrupted).then(|| row_of(grid, scene, ps[*j], r.map_err(|e| e.to_string())))
                })
                .collect(),
        )
    }));
    let _ = crate::lifecycle::take_panic_message();
    ran.ok().flatten()
}

/// The row of a run that failed: its parameters, `failed`, no metrics, the error.
fn failed_row(grid: &Grid, p: usize, team_size: &str, error: &str) -> String {
    let mut cells: Vec<String> = vec![p.to_string()];
    cells.extend(value_cells(grid, p));
    cells.push(team_size.to_string());
    cells.push("failed".into());
    cells.extend(std::iter::repeat_n(String::new(), METRIC_COLUMNS.len() - 3));
    cells.push(quote(error));
    cells.join(",")
}

/// Runs a sweep of `base` over `params`.
pub fn run_sweep(base: &Scene, params: Vec<Param>, options: &SweepOptions) -> Result<SweepReport, SweepError> {
    let mut seen = BTreeSet::new();
    for p in &params {
        if !seen.insert(p.name.as_str()) {
            return Err(SweepError(format!("--set {}: set twice", p.name)));
        }
        if p.name == "point" || METRIC_COLUMNS.contains(&p.name.as_str()) {
            return Err(SweepError(format!("--set {}: the name of an output column; use another", p.name)));
        }
    }
    let grid = Grid { params };
    let points = grid.len();
    if points == 0 {
        return Err(SweepError("the grid is empty".into()));
    }
    if let Some((i, n)) = options.shard
        && (n == 0 || i == 0 || i > n)
    {
        return Err(SweepError(format!("--shard {i}/{n}: I must be between 1 and N")));
    }
    let mine: Vec<usize> = match options.shard {
        Some((i, n)) => (0..points).filter(|p| p % n == i - 1).collect(),
        None => (0..points).collect(),
    };
    // Every scene of this shard is validated before anything runs (and made again, the same,
    // by the worker that runs it: a large grid is not held in memory).
    for &p in &mine {
        grid.scene(base, p, options.steps)?;
    }

    let dir = &options.out;
    crate::sim::telemetry::claim(dir, "a sweep").map_err(|e| SweepError(e.to_string()))?;
    // An earlier sweep's figures describe its rows, not these (--plots draws them anew).
    crate::sim::telemetry::clear_figures(dir, "a sweep").map_err(|e| SweepError(e.to_string()))?;
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, "create directory", e))?;
    let manifest = Manifest {
        scene: base.name.clone(),
        scene_ron: base.to_ron(),
        params: grid.params.iter().map(|p| (p.name.clone(), p.values.clone())).collect(),
        steps: options.steps,
        points,
        shard: options.shard,
    };
    let csv = dir.join("sweep.csv");
    let head = header(&grid);
    let mut done = BTreeMap::new();
    if csv.exists() {
        if !options.resume {
            return Err(sweep_exists(&csv));
        }
        let old = read_manifest(dir)?;
        if old != manifest {
            return Err(SweepError(format!(
                "{}: holds a different sweep (scene, --set values, --steps or --shard differ): cannot resume it with these arguments",
                dir.display()
            )));
        }
        done = finished_rows(&csv, &head)?;
    } else {
        write_atomic(&dir.join("sweep.json"), &(serde_json::to_string_pretty(&manifest).expect("serializes") + "\n"))?;
        write_atomic(&csv, &format!("{head}\n"))?;
    }
    let todo: Vec<usize> = mine.iter().copied().filter(|p| !done.contains_key(p)).collect();
    let skipped = mine.len() - todo.len();

    let mut file = std::fs::OpenOptions::new().append(true).open(&csv).map_err(|e| io_err(&csv, "open", e))?;
    let bar = progress_bar(todo.len() as u64, options.progress, "runs");
    let next = AtomicUsize::new(0);
    // Enough points for every thread to have a share, at most BATCH_POINTS in one world.
    let chunk = todo.len().div_ceil(options.threads.max(1)).clamp(1, BATCH_POINTS);
    let (tx, rx) = mpsc::channel::<(String, bool)>();
    let mut failed = 0;
    let mut written = 0;
    let mut write_error = None;
    std::thread::scope(|s| {
        for _ in 0..options.threads.clamp(1, todo.len().max(1)) {
            let tx = tx.clone();
            let (todo, next, grid) = (&todo, &next, &grid);
            s.spawn(move || {
                // A panic in a run is that point's failed row; the sweep goes on.
                crate::lifecycle::set_panic_policy(crate::lifecycle::PanicPolicy::Record);
                // Each worker takes up to BATCH_POINTS points at a time and runs those of one
                // shape in one world.
                'work: loop {
                    if crate::lifecycle::interrupt().is_some() {
                        break;
                    }
                    let k = next.fetch_add(chunk, Ordering::Relaxed);
                    if k >= todo.len() {
                        break;
                    }
                    let ps = &todo[k..(k + chunk).min(todo.len())];
                    for row in run_points(grid, base, ps, options) {
                        let Some(row) = row else { break 'work };
                        if tx.send(row).is_err() {
                            break 'work;
                        }
                    }
                }
            });
        }
        drop(tx);
        for (row, ok) in rx {
            failed += usize::from(!ok);
            written += 1;
            // The row is on disk (in the kernel's cache) once flushed: a killed sweep keeps it.
            if let Err(e) = writeln!(file, "{row}").and_then(|()| file.flush()) {
                write_error.get_or_insert(io_err(&csv, "write", e));
                next.store(usize::MAX / 2, Ordering::Relaxed);
            }
            bar.inc(1);
        }
    });
    bar.finish_and_clear();
    if let Some(e) = write_error {
        return Err(e);
    }
    Ok(SweepReport {
        points,
        in_shard: mine.len(),
        ran: written,
        skipped,
        failed,
        csv,
        // A signal that came after the last point ran interrupted nothing.
        interrupted: crate::lifecycle::interrupt().filter(|_| written < todo.len()),
    })
}

/// A progress bar on stderr with an ETA, hidden unless `show` and stderr is a terminal.
pub fn progress_bar(len: u64, show: bool, unit: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if !show || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::with_draw_target(Some(len), indicatif::ProgressDrawTarget::stderr());
    let template = format!("{{bar:40}} {{pos}}/{{len}} {unit}, {{elapsed}} elapsed, ETA {{eta}}");
    if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
        bar.set_style(style);
    }
    bar
}

/// How to merge.
#[derive(Debug, Clone)]
pub struct MergeOptions {
    /// Where the merged `sweep.csv` and `sweep.json` go.
    pub out: PathBuf,
    /// Write even if some points are in no part.
    pub allow_missing: bool,
}

/// The refusal of a new sweep into a folder whose `sweep.csv` exists (a sweep not resumed).
pub fn sweep_exists(csv: &Path) -> SweepError {
    SweepError(format!("{} exists: pass --resume to finish that sweep, or choose another --out", csv.display()))
}

/// Joins the `sweep.csv` of sharded parts of one sweep into `out/sweep.csv`, rows in point
/// order; returns the number of rows.
pub fn merge(parts: &[PathBuf], options: &MergeOptions) -> Result<usize, SweepError> {
    let first = parts.first().ok_or_else(|| SweepError("merge needs at least one sweep directory".into()))?;
    let reference = read_manifest(first)?;
    let same = |m: &Manifest| Manifest { shard: None, ..m.clone() } == Manifest { shard: None, ..reference.clone() };
    let grid = Grid {
        params: reference
            .params
            .iter()
            .map(|(name, values)| Param { name: name.clone(), values: values.clone() })
            .collect(),
    };
    let head = header(&grid);
    let mut rows: BTreeMap<usize, String> = BTreeMap::new();
    for part in parts {
        let m = read_manifest(part)?;
        if !same(&m) {
            return Err(SweepError(format!(
                "{}: a different sweep from {} (scene, --set values or --steps differ)",
                part.display(),
                first.display()
            )));
        }
        for (p, row) in finished_rows(&part.join("sweep.csv"), &head)? {
            match rows.get(&p) {
                Some(existing) if *existing != row => {
                    return Err(SweepError(format!(
                        "{}: point {p} differs from the same point in another part",
                        part.display()
                    )));
                }
                _ => {
                    rows.insert(p, row);
                }
            }
        }
    }
    let missing: Vec<usize> = (0..reference.points).filter(|p| !rows.contains_key(p)).collect();
    if !missing.is_empty() && !options.allow_missing {
        let shown: Vec<String> = missing.iter().take(8).map(|p| p.to_string()).collect();
        return Err(SweepError(format!(
            "{} of {} points are in no part (first: {}{}): pass --allow-missing to merge anyway",
            missing.len(),
            reference.points,
            shown.join(", "),
            if missing.len() > 8 { ", ..." } else { "" }
        )));
    }
    crate::sim::telemetry::claim(&options.out, "a sweep").map_err(|e| SweepError(e.to_string()))?;
    crate::sim::telemetry::clear_figures(&options.out, "a sweep").map_err(|e| SweepError(e.to_string()))?;
    std::fs::create_dir_all(&options.out).map_err(|e| io_err(&options.out, "create directory", e))?;
    let mut text = format!("{head}\n");
    for row in rows.values() {
        text.push_str(row);
        text.push('\n');
    }
    let manifest = Manifest { shard: None, ..reference };
    write_atomic(
        &options.out.join("sweep.json"),
        &(serde_json::to_string_pretty(&manifest).expect("serializes") + "\n"),
    )?;
    write_atomic(&options.out.join("sweep.csv"), &text)?;
    Ok(rows.len())
}

/// Reads a `sweep.csv` back into its rows (for tests and tools): point -> row.
pub fn read_rows(path: &Path) -> Result<Vec<String>, SweepError> {
    let f = std::fs::File::open(path).map_err(|e| io_err(path, "open", e))?;
    std::io::BufReader::new(f).lines().skip(1).map(|l| l.map_err(|e| io_err(path, "read", e))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_cut_short_is_dropped_and_the_file_truncated() {
        let dir = std::env::temp_dir().join(format!("cotransport-rows-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("sweep.csv");
        std::fs::write(&path, "point,k,team_size\n0,0.1,5\n2,0.3,5\n1,0.2").unwrap();
        let rows = finished_rows(&path, "point,k,team_size").unwrap();
        assert_eq!(rows.keys().copied().collect::<Vec<_>>(), vec![0, 2]);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "point,k,team_size\n0,0.1,5\n2,0.3,5\n");
        let wrong = finished_rows(&path, "point,eps,team_size").unwrap_err();
        assert!(
            wrong.0.ends_with("its header 'point,k,team_size' is not this sweep's 'point,eps,team_size'"),
            "{wrong}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
