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
#[pyo3(signature = (scene, sets, out, steps = None, threads = None))]
fn sweep(
    scene: &Scene,
    sets: Vec<String>,
    out: PathBuf,
    steps: Option<u64>,
    threads: Option<usize>,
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
        shard: None,
        progress: false,
        inject_panic: None,
    };
    cotransport::run::sweep::run_sweep(&scene.inner, params, &options).map_err(value_error)?;
    Ok(out.join("sweep.csv"))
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
    m.add_function(wrap_pyfunction!(plot, m)?)?;
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    Ok(())
}
