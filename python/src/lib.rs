//! The Python module `cotransport._core` (PyO3): scenes, simulations and Python controllers
//! over the Rust library, which stays the one source of truth (the bindings add no physics).
//! The package `cotransport` (python/cotransport/) wraps it with the environments and the
//! DataFrame helpers.
//!
//! A Python controller is a custom law the package offers its scenes (`law::python_laws`; `controller: Custom(name: "python")` for
//! point-mass teams, `"python_diff_drive"` for differential-drive ones) whose system, in
//! `SimSystems::Control`, hands Python an `(N, 5)` array whose row `i` is robot `i`'s own
//! measurements and target (`vx, vy, heading, v_des, phi`: m/s, m/s, rad, m/s, rad) and
//! takes back an `(N, 2)` array: forces (world frame, N) clamped to each robot's
//! `max_force` as the Rust laws clamp them, or wheel torques (right, left, N m) clamped to
//! `max_torque`. A simulation driven from outside (`external`) has no function: its step is
//! split at the sensors (`Simulation::sense`, then `act` with the commands), the way the
//! environments and [`batch`] step it.

use bevy::prelude::*;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::path::PathBuf;

mod batch;
mod law;
mod scene;
mod simulation;

use scene::{Scene, value_error};
use simulation::{Simulation, SimulationError, threads_or_cores};

/// Runs `count` trials of `scene` (seeds derived from `seed`, default the scene's) for `steps`
/// steps each (default its duration) on `threads` threads, writing `trials.csv`,
/// `summary.json` and each trial's files under `out`, as `cotransport --trials` does.
/// Returns the summary JSON.
#[pyfunction]
#[pyo3(signature = (scene, count, out, steps = None, seed = None, threads = None))]
fn trials(
    scene: &Scene,
    count: usize,
    out: PathBuf,
    steps: Option<u64>,
    seed: Option<u64>,
    threads: Option<usize>,
) -> PyResult<String> {
    let scene = &scene.inner;
    let steps = steps.unwrap_or_else(|| scene.duration_steps());
    let seed = seed.unwrap_or(scene.sim.seed);
    let result = cotransport::run::trials::run_trials(scene, steps, count, seed, threads_or_cores(threads), Some(&out))
        .map_err(|e| SimulationError::new_err(e.to_string()))?;
    result.write(&out, &scene.name, seed).map_err(|e| PyValueError::new_err(e.to_string()))?;
    std::fs::read_to_string(out.join("summary.json")).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Runs a sweep of `scene` over `sets` (each `NAME=VALUES`, as `cotransport sweep --set`)
/// into `out/sweep.csv` and `sweep.json`; returns the path of `sweep.csv`.
#[pyfunction]
#[pyo3(signature = (scene, sets, out, steps = None, threads = None, shard = None))]
fn sweep(
    scene: &Scene,
    sets: Vec<String>,
    out: PathBuf,
    steps: Option<u64>,
    threads: Option<usize>,
    shard: Option<(usize, usize)>,
) -> PyResult<PathBuf> {
    let params = sets
        .iter()
        .map(|s| cotransport::run::sweep::parse_set(s).map_err(|e| PyValueError::new_err(format!("--set {s}: {e}"))))
        .collect::<PyResult<Vec<_>>>()?;
    let options = cotransport::run::sweep::SweepOptions {
        out: out.clone(),
        steps,
        threads: threads_or_cores(threads),
        resume: false,
        shard,
        progress: false,
        inject_panic: None,
    };
    cotransport::run::sweep::run_sweep(&scene.inner, params, &options).map_err(value_error)?;
    Ok(out.join("sweep.csv"))
}

/// Joins the sweep folders `parts` (shards of one sweep, as `cotransport merge`) into
/// `out/sweep.csv` and `sweep.json`; returns the number of rows.
#[pyfunction]
fn merge(parts: Vec<PathBuf>, out: PathBuf) -> PyResult<usize> {
    let options = cotransport::run::sweep::MergeOptions { out, allow_missing: false };
    cotransport::run::sweep::merge(&parts, &options).map_err(value_error)
}

/// Makes `out` the folder of a result of `kind` (`"trials"`, `"sweep"` or `"compare"`) before
/// anything runs, as the local functions do: a folder of another kind of result is refused, an
/// existing sweep too; a comparison's earlier figures are removed. For the Ray backend, which
/// writes only once every chunk is back.
#[pyfunction]
fn claim_output(out: PathBuf, kind: &str) -> PyResult<()> {
    match kind {
        "trials" => cotransport::sim::telemetry::claim(&out, "trials").map_err(value_error),
        "compare" => cotransport::run::compare::prepare(&out).map_err(value_error),
        "sweep" => {
            cotransport::sim::telemetry::claim(&out, "a sweep").map_err(value_error)?;
            let csv = out.join("sweep.csv");
            match csv.exists() {
                true => Err(value_error(cotransport::run::sweep::sweep_exists(&csv))),
                false => Ok(()),
            }
        }
        other => Err(PyValueError::new_err(format!("claim_output: unknown kind {other:?} (trials, sweep, compare)"))),
    }
}

/// The seed of trial `k` of a run seeded `seed` (as `--trials` seeds its trials).
#[pyfunction]
fn trial_seed(seed: u64, k: usize) -> u64 {
    cotransport::run::trials::trial_seed(seed, k)
}

/// One share of `count` trials of `scene` seeded from `seed` (default the scene's): the trials
/// `ks`, each `steps` steps (default the duration), in one world on this thread, no files
/// written. Returns bytes (each trial's summary and sampled load, or its error) that
/// `trials_join` makes into the trials' files, the same as `trials` writes.
#[pyfunction]
#[pyo3(signature = (scene, count, ks, steps = None, seed = None))]
fn trial_chunk<'py>(
    py: Python<'py>,
    scene: &Scene,
    count: usize,
    ks: Vec<usize>,
    steps: Option<u64>,
    seed: Option<u64>,
) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
    if count == 0 {
        return Err(PyValueError::new_err("trials: count must be at least 1, got 0"));
    }
    if let Some(k) = ks.iter().find(|&&k| k >= count) {
        return Err(PyValueError::new_err(format!("trial {k} of {count} trials: the trials are 0 to {}", count - 1)));
    }
    let scene = &scene.inner;
    let steps = steps.unwrap_or_else(|| scene.duration_steps());
    let seed = seed.unwrap_or(scene.sim.seed);
    let results = py.detach(|| cotransport::run::trials::run_trial_chunk(scene, steps, count, seed, &ks));
    let mut bytes = Vec::new();
    ciborium::into_writer(&results, &mut bytes).map_err(value_error)?;
    Ok(pyo3::types::PyBytes::new(py, &bytes))
}

/// The trials of `trial_chunk` shares (every trial of `0..count` in one of them) as `trials`
/// writes them: `trials.csv` and `summary.json` under `out` (no trial folders: the shares ran
/// elsewhere). Returns the summary JSON; a trial's failure is raised as `trials` raises it.
#[pyfunction]
#[pyo3(signature = (scene, count, chunks, out, seed = None))]
fn trials_join(scene: &Scene, count: usize, chunks: Vec<Vec<u8>>, out: PathBuf, seed: Option<u64>) -> PyResult<String> {
    let scene = &scene.inner;
    let seed = seed.unwrap_or(scene.sim.seed);
    let mut results: Vec<Option<Result<_, String>>> = (0..count).map(|_| None).collect();
    for bytes in &chunks {
        let chunk: cotransport::run::trials::TrialChunk = ciborium::from_reader(bytes.as_slice())
            .map_err(|e| PyValueError::new_err(format!("not a share of trials (trial_chunk's bytes): {e}")))?;
        for (k, r) in chunk {
            let slot = results
                .get_mut(k)
                .ok_or_else(|| PyValueError::new_err(format!("a share holds trial {k} of {count} trials")))?;
            *slot = Some(r);
        }
    }
    if let Some(k) = results.iter().position(Option::is_none) {
        return Err(PyValueError::new_err(format!("trial {k} is in no share: every trial of 0..{count} must be")));
    }
    let seeds = cotransport::run::trials::trial_seeds(seed, count);
    let trials = cotransport::run::trials::join(seeds, results).map_err(SimulationError::new_err)?;
    cotransport::sim::telemetry::claim(&out, "trials").map_err(value_error)?;
    trials.write(&out, &scene.name, seed).map_err(value_error)?;
    std::fs::read_to_string(out.join("summary.json")).map_err(value_error)
}

/// A comparison's row as Python holds it: the controller's name, its gains in one line, each
/// trial's summary (`Summary::to_bytes`) and the error, if its runs failed.
type Row = (String, String, Vec<Vec<u8>>, Option<String>);

/// The rows of the Rust laws `controllers` (registry keys, as `cotransport compare
/// --controllers`) on `scene`: `trials` trials each, `steps` steps (default the duration), on
/// `threads` threads; each run's files under `out/<controller>/` when `out` is given.
#[pyfunction]
#[pyo3(signature = (scene, controllers, out = None, trials = 1, steps = None, threads = None))]
fn compare_rows(
    py: Python<'_>,
    scene: &Scene,
    controllers: Vec<String>,
    out: Option<PathBuf>,
    trials: usize,
    steps: Option<u64>,
    threads: Option<usize>,
) -> PyResult<Vec<Row>> {
    use cotransport::run::compare;
    let runs = compare::scenes(&scene.inner, &controllers, steps).map_err(value_error)?;
    if let Some(out) = &out {
        compare::prepare(out).map_err(value_error)?;
    }
    let threads = threads_or_cores(threads);
    let rows = py.detach(|| compare::run_rows(&runs, trials, steps, threads, out.as_deref()));
    Ok(rows
        .into_iter()
        .map(|r| (r.controller, r.gains, r.runs.iter().map(|s| s.to_bytes()).collect(), r.error))
        .collect())
}

/// Checks the Rust laws `controllers` for `scene` (runs of `steps` steps) as `compare_rows`
/// would, running nothing: a ValueError names the first bad one.
#[pyfunction]
#[pyo3(signature = (scene, controllers, steps = None))]
fn compare_check(scene: &Scene, controllers: Vec<String>, steps: Option<u64>) -> PyResult<()> {
    cotransport::run::compare::scenes(&scene.inner, &controllers, steps).map(|_| ()).map_err(value_error)
}

/// Writes `out/compare.csv` of `rows` (`compare_rows`' and Python laws' alike), in their
/// order, as `cotransport compare` writes it; returns its path.
#[pyfunction]
fn compare_table(scene: &Scene, rows: Vec<Row>, out: PathBuf) -> PyResult<PathBuf> {
    use cotransport::run::compare;
    let rows = rows
        .into_iter()
        .map(|(controller, gains, runs, error)| {
            let runs = runs
                .iter()
                .map(|b| cotransport::sim::telemetry::Summary::from_bytes(b))
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| PyValueError::new_err(format!("{controller}: {e}")))?;
            let runs = if error.is_some() { Vec::new() } else { runs };
            Ok(compare::CompareRow { controller, gains, runs, error })
        })
        .collect::<PyResult<Vec<_>>>()?;
    compare::prepare(&out).map_err(value_error)?;
    compare::write_table(&scene.inner, &rows, &out).map_err(value_error)?;
    Ok(out.join("compare.csv"))
}

/// The stability analysis of Sec. V of a point-mass scene, as the JSON `cotransport analyze`
/// prints.
#[pyfunction]
#[pyo3(signature = (scene, margin = (1e-3, 1e-3)))]
fn analyze(scene: &Scene, margin: (f64, f64)) -> PyResult<String> {
    let options = cotransport::tools::analysis::AnalysisOptions { margin: [margin.0, margin.1], ..Default::default() };
    let analysis = cotransport::tools::analysis::analyze(&scene.inner, &options).map_err(value_error)?;
    Ok(analysis.to_json())
}

/// Draws a run's, trials' or sweep's figures (PNG and SVG) into `dir/figures/`, as
/// `cotransport plot` does; returns the files written.
#[pyfunction]
fn plot(dir: PathBuf) -> PyResult<Vec<PathBuf>> {
    cotransport::tools::figures::plot_dir(&dir, cotransport::tools::figures::Formats::default()).map_err(value_error)
}

/// `cotransport._core`.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scene>()?;
    m.add_class::<Simulation>()?;
    m.add_class::<batch::Batch>()?;
    m.add_function(wrap_pyfunction!(trials, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(analyze, m)?)?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add_function(wrap_pyfunction!(claim_output, m)?)?;
    m.add_function(wrap_pyfunction!(trial_seed, m)?)?;
    m.add_function(wrap_pyfunction!(trial_chunk, m)?)?;
    m.add_function(wrap_pyfunction!(trials_join, m)?)?;
    m.add_function(wrap_pyfunction!(compare_rows, m)?)?;
    m.add_function(wrap_pyfunction!(compare_table, m)?)?;
    m.add_function(wrap_pyfunction!(compare_check, m)?)?;
    m.add_function(wrap_pyfunction!(plot, m)?)?;
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    Ok(())
}
