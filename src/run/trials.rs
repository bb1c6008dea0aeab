//! Repeated trials of one scene with different random seeds (the paper's five hardware
//! trials, Sec. VII, Fig. 11): each trial seeded from the run's seed and its index, run on
//! as many threads as asked, the load's speed, heading and position sampled at the record
//! interval, and their mean and standard deviation over the trials at each time.
//!
//! Results do not depend on the number of threads: every trial is a deterministic,
//! single-threaded simulation of its own seed, and the statistics are taken in trial order.

use crate::run::app::RunError;
use crate::run::batch::{Batch, Outcome};
use crate::scene::Scene;
use crate::sim::sensors::noise::SplitMix64;
use crate::sim::telemetry::{OutputError, Summary};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The seed of trial `k` of a run seeded `seed`.
pub fn trial_seed(seed: u64, k: usize) -> u64 {
    SplitMix64::stream(seed, k as u64).next_u64()
}

/// The seeds of the `count` trials of a run seeded `seed`, in trial order.
pub fn trial_seeds(seed: u64, count: usize) -> Vec<u64> {
    (0..count).map(|k| trial_seed(seed, k)).collect()
}

/// The load's state sampled over one trial.
#[derive(Debug, Clone, PartialEq, Default, Serialize, serde::Deserialize)]
pub struct Series {
    /// Times, s.
    pub t: Vec<f64>,
    /// Speed of the load CG, m/s.
    pub speed: Vec<f64>,
    /// Direction of the load CG's velocity, deg (0 at rest).
    pub heading_deg: Vec<f64>,
    /// Position of the load CG, m.
    pub x: Vec<f64>,
    /// m
    pub y: Vec<f64>,
}

/// Mean and spread over the trials of one quantity at each time: the sample standard
/// deviation (n - 1 in the denominator; 0 for one trial), or for headings the circular mean
/// and circular standard deviation (see `circular_spread`).
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Spread {
    /// Mean at each time.
    pub mean: Vec<f64>,
    /// Standard deviation at each time (0 for one trial).
    pub std: Vec<f64>,
}

fn spread(columns: &[&Vec<f64>]) -> Spread {
    let n = columns.iter().map(|c| c.len()).min().unwrap_or(0);
    let k = columns.len() as f64;
    let mut out = Spread::default();
    for i in 0..n {
        // Identical values: that value, and no spread (not the rounding of their sum).
        if columns.iter().all(|c| c[i].to_bits() == columns[0][i].to_bits()) {
            out.mean.push(columns[0][i]);
            out.std.push(0.0);
            continue;
        }
        let mean = columns.iter().map(|c| c[i]).sum::<f64>() / k;
        let var = if columns.len() > 1 {
            columns.iter().map(|c| (c[i] - mean).powi(2)).sum::<f64>() / (k - 1.0)
        } else {
            0.0
        };
        out.mean.push(mean);
        out.std.push(var.sqrt());
    }
    out
}

/// Circular mean and standard deviation over the trials of an angle (deg) at each time: the
/// mean is the direction of the mean unit vector, the spread `sqrt(-2 ln R)` with `R` its
/// length (the circular standard deviation; 0 for one trial). Headings near +-180 deg then
/// average to +-180, not to 0.
fn circular_spread(columns: &[&Vec<f64>]) -> Spread {
    let n = columns.iter().map(|c| c.len()).min().unwrap_or(0);
    let k = columns.len() as f64;
    let mut out = Spread::default();
    for i in 0..n {
        let (sin, cos) = columns.iter().fold((0.0, 0.0), |(s, c), col| {
            let a = col[i].to_radians();
            (s + a.sin(), c + a.cos())
        });
        // Identical headings: that heading, and no spread (not the rounding of atan2 and of
        // the unit vectors' sum).
        if columns.iter().all(|c| c[i].to_bits() == columns[0][i].to_bits()) {
            out.mean.push(columns[0][i]);
            out.std.push(0.0);
            continue;
        }
        let mean = sin.atan2(cos);
        // R = mean of cos(a - mean), with 1 - R summed as 2 sin^2((a - mean) / 2): headings a
        // few ulps apart have a spread of that size (|mean unit vector| rounded below 1 and
        // gave 1e-6 deg for identical ones). R floored at 1e-12: headings spread evenly round
        // the circle (R = 0) have the largest spread there is, not none.
        let one_less_r =
            columns.iter().map(|col| 2.0 * ((col[i].to_radians() - mean) / 2.0).sin().powi(2)).sum::<f64>() / k;
        let r = (1.0 - one_less_r).clamp(1e-12, 1.0);
        let minus_two_ln_r = -2.0 * (-one_less_r).ln_1p().max(r.ln());
        out.mean.push(mean.to_degrees());
        out.std.push(if columns.len() > 1 && minus_two_ln_r > 0.0 { minus_two_ln_r.sqrt().to_degrees() } else { 0.0 });
    }
    out
}

/// All trials of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Trials {
    /// Each trial's seed.
    pub seeds: Vec<u64>,
    /// Each trial's summary (of the trials that ran, in order: `ran` gives their indices).
    pub summaries: Vec<Summary>,
    /// Each trial's sampled load state (as `summaries`).
    pub series: Vec<Series>,
    /// The indices of the trials that ran (all of them unless an interrupt stopped the run
    /// before some began).
    pub ran: Vec<usize>,
    /// The trials an interrupt cut short (their files are written with status
    /// `interrupted`; the statistics leave them out).
    pub cut: Vec<usize>,
    /// Sample times, s.
    pub t: Vec<f64>,
    /// Speed over the complete trials.
    pub speed: Spread,
    /// Heading over the trials (circular mean and standard deviation, deg).
    pub heading_deg: Spread,
    /// x over the trials.
    pub x: Spread,
    /// y over the trials.
    pub y: Spread,
}

/// The Wilson score interval of a proportion, `k` successes in `n` trials, at the normal
/// quantile `z` (1.96 for 95 %): `(p + z^2/2n -+ z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2/n)`;
/// `(0, 1)` for no trials.
///
/// ```
/// use cotransport::run::trials::wilson_interval;
/// let (lo, hi) = wilson_interval(43, 45, 1.96);
/// assert!((lo - 0.8517).abs() < 1e-4 && (hi - 0.9877).abs() < 1e-4, "{lo} {hi}");
/// ```
pub fn wilson_interval(k: usize, n: usize, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (n, p) = (n as f64, k as f64 / n as f64);
    let centre = p + z * z / (2.0 * n);
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    let scale = 1.0 + z * z / n;
    (((centre - half) / scale).max(0.0), ((centre + half) / scale).min(1.0))
}

/// The success rate of a scene's trials toward its goal (`crate::sim::goal`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SuccessRate {
    /// Trials whose load reached the goal.
    pub successes: usize,
    /// Complete trials.
    pub trials: usize,
    /// `successes / trials` (0 for none).
    pub rate: f64,
    /// The 95 % Wilson score interval of the rate.
    pub wilson_95: [f64; 2],
    /// The mean and standard deviation of the time to the goal over the successes, s.
    pub time_to_goal_s: [f64; 2],
}

impl Trials {
    /// The complete trials' times to the goal (`None` for a trial that never reached it), if the
    /// scene has a goal.
    pub fn goal_times(&self) -> Option<Vec<Option<f64>>> {
        if !self.summaries.iter().any(|s| s.goal.is_some()) {
            return None;
        }
        let complete = self.summaries.iter().filter(|s| s.status == "complete");
        complete.map(|s| s.goal.as_ref().map(|g| g.goal_reached_at_s)).collect()
    }

    /// The success rate with its 95 % Wilson interval (scenes with a goal).
    pub fn success(&self) -> Option<SuccessRate> {
        let times = self.goal_times()?;
        let reached: Vec<f64> = times.iter().flatten().copied().collect();
        let (k, n) = (reached.len(), times.len());
        let (lo, hi) = wilson_interval(k, n, 1.96);
        let mean = if k > 0 { reached.iter().sum::<f64>() / k as f64 } else { 0.0 };
        let sd =
            if k > 1 { (reached.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / (k - 1) as f64).sqrt() } else { 0.0 };
        Some(SuccessRate {
            successes: k,
            trials: n,
            rate: if n > 0 { k as f64 / n as f64 } else { 0.0 },
            wilson_95: [lo, hi],
            time_to_goal_s: [mean, sd],
        })
    }
}

/// A trial's summary and sampled series, or why it has none.
type TrialResult = Result<(Summary, Series), RunError>;

/// Samples a load state into a trial's series at `t` (s).
fn sample(series: &mut Series, t: f64, s: &crate::sim::physics::LoadState) {
    series.t.push(t);
    series.speed.push(s.velocity.length());
    series.heading_deg.push(if s.velocity.length() > 1e-9 {
        s.velocity.y.atan2(s.velocity.x).to_degrees()
    } else {
        0.0
    });
    series.x.push(s.position.x);
    series.y.push(s.position.y);
}

/// Runs the trials `ks` (indices, seeds given) of `scene` in one world ([`Batch`]), each for
/// `steps` steps; writes each one's files under `out/trial_NNN/` if given. A trial that fails
/// stops alone; a panic (a bug) stops them all.
fn run_chunk(
    scene: &Scene,
    steps: u64,
    ks: &[usize],
    seeds: &[u64],
    out: Option<&Path>,
    inject_panic: Option<u64>,
) -> Vec<(usize, TrialResult)> {
    crate::lifecycle::set_context(&scene.name);
    let mut batch = Batch::new(scene);
    let mut failed: Vec<(usize, RunError)> = Vec::new();
    let mut members = Vec::new();
    for &k in ks {
        let mut trial = scene.clone();
        trial.sim.seed = seeds[k];
        let output = match out {
            Some(d) => {
                let dir: PathBuf = d.join(format!("trial_{k:03}"));
                let header = trial.robots_header();
                match crate::sim::telemetry::OutputDir::create(&dir, &header) {
                    Ok(o) => Some(o),
                    Err(e) => {
                        failed.push((k, RunError::Output(e)));
                        continue;
                    }
                }
            }
            None => None,
        };
        members.push((k, batch.add(&trial, output)));
    }
    if let Some(k) = inject_panic {
        batch.inject_panic_at(k);
    }
    let every = scene.record_every_steps();
    let dt = scene.sim.dt;
    let mut series: Vec<Series> = members.iter().map(|_| Series::default()).collect();
    for (j, &(_, slot)) in members.iter().enumerate() {
        if let Some(s) = batch.load_state(slot) {
            sample(&mut series[j], batch.steps(slot) as f64 * dt, &s);
        }
    }
    let mut panicked = None;
    for _ in 0..steps {
        if let Some(signal) = crate::lifecycle::interrupt() {
            batch.mark_interrupted(signal);
            break;
        }
        if let Err(e) = batch.step() {
            panicked = Some(e);
            break;
        }
        for (j, &(_, slot)) in members.iter().enumerate() {
            if matches!(batch.outcome(slot), Outcome::Running)
                && batch.steps(slot).is_multiple_of(every)
                && let Some(s) = batch.load_state(slot)
            {
                sample(&mut series[j], batch.steps(slot) as f64 * dt, &s);
            }
        }
    }
    let results = batch.finish();
    let mut out: Vec<(usize, TrialResult)> = failed.into_iter().map(|(k, e)| (k, Err(e))).collect();
    for ((j, (k, _)), r) in members.iter().enumerate().zip(results) {
        let r = match (&panicked, r) {
            (Some(e), _) => Err(RunError::Sim(e.clone())),
            (None, r) => r.map(|s| (s, std::mem::take(&mut series[j]))),
        };
        out.push((*k, r));
    }
    out
}

/// Runs `count` trials of `scene` for `steps` steps each, seeded from `seed`, on `threads`
/// threads; with `out`, each trial's files go under `out/trial_NNN/`.
pub fn run_trials(
    scene: &Scene,
    steps: u64,
    count: usize,
    seed: u64,
    threads: usize,
    out: Option<&Path>,
) -> Result<Trials, RunError> {
    run_trials_with_progress(scene, steps, count, seed, threads, out, || {}, None)
}

/// [`run_trials`], calling `trial_done` as each trial ends (from the worker threads); with
/// `inject_panic`, every trial panics at that step as a bug would (a testing aid).
#[allow(clippy::too_many_arguments)]
pub fn run_trials_with_progress(
    scene: &Scene,
    steps: u64,
    count: usize,
    seed: u64,
    threads: usize,
    out: Option<&Path>,
    trial_done: impl Fn() + Sync,
    inject_panic: Option<u64>,
) -> Result<Trials, RunError> {
    if let Some(dir) = out {
        crate::sim::telemetry::claim(dir, "trials").map_err(RunError::Output)?;
    }
    let seeds = trial_seeds(seed, count);
    let results: Mutex<Vec<Option<TrialResult>>> = Mutex::new((0..count).map(|_| None).collect());
    // Each thread runs its share of the trials (a contiguous run of indices) in one world.
    let threads = threads.clamp(1, count.max(1));
    let chunks: Vec<Vec<usize>> =
        (0..threads).map(|t| (t * count / threads..(t + 1) * count / threads).collect()).collect();
    std::thread::scope(|s| {
        for ks in &chunks {
            let (seeds, results, trial_done) = (&seeds, &results, &trial_done);
            s.spawn(move || {
                if ks.is_empty() || crate::lifecycle::interrupt().is_some() {
                    return;
                }
                for (k, r) in run_chunk(scene, steps, ks, seeds, out, inject_panic) {
                    results.lock().expect("no panics while holding it")[k] = Some(r);
                    trial_done();
                }
            });
        }
    });
    join(seeds, results.into_inner().expect("threads joined"))
}

/// A share of trials as [`run_trial_chunk`] gives it: each trial's index with its summary and
/// series, or its error's line.
pub type TrialChunk = Vec<(usize, Result<(Summary, Series), String>)>;

/// The trials `ks` of a run of `count` trials seeded `seed` (trial `k` seeded
/// [`trial_seed`]`(seed, k)`), each `steps` steps, side by side in one world on this thread, no
/// files written: each trial's index with its summary and series, or its error's line. A
/// share of [`run_trials`] for a machine of a cluster (Python's `trials(..., backend="ray")`);
/// [`join`] makes the trials of the shares, the same as [`run_trials`]'s.
pub fn run_trial_chunk(scene: &Scene, steps: u64, count: usize, seed: u64, ks: &[usize]) -> TrialChunk {
    let seeds = trial_seeds(seed, count);
    run_chunk(scene, steps, ks, &seeds, None, None)
        .into_iter()
        .map(|(k, r)| (k, r.map_err(|e| e.to_string())))
        .collect()
}

/// The trials of a run from each trial's result (by index; `None`: it never began), seeded
/// `seeds`: the first error if a trial failed, else the statistics over the complete ones.
pub fn join<E>(seeds: Vec<u64>, results: Vec<Option<Result<(Summary, Series), E>>>) -> Result<Trials, E> {
    // Trials an interrupt cut short keep their files (status "interrupted") and are listed;
    // the statistics are over the complete ones.
    let (mut summaries, mut series, mut ran, mut cut) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (k, r) in results.into_iter().enumerate() {
        let Some(r) = r else { continue };
        let (s, x) = r?;
        if s.status != "complete" {
            cut.push(k);
        }
        ran.push(k);
        summaries.push(s);
        series.push(x);
    }
    let complete: Vec<&Series> =
        series.iter().zip(&summaries).filter(|(_, s)| s.status == "complete").map(|(x, _)| x).collect();
    let col = |f: fn(&Series) -> &Vec<f64>| spread(&complete.iter().map(|x| f(x)).collect::<Vec<_>>());
    let t = complete.first().map(|s| s.t.clone()).unwrap_or_default();
    Ok(Trials {
        speed: col(|s| &s.speed),
        heading_deg: circular_spread(&complete.iter().map(|s| &s.heading_deg).collect::<Vec<_>>()),
        x: col(|s| &s.x),
        y: col(|s| &s.y),
        t,
        seeds,
        summaries,
        series,
        ran,
        cut,
    })
}

/// The run-level `summary.json` of a set of trials.
#[derive(Debug, Clone, Serialize)]
pub struct TrialsSummary<'a> {
    /// Scene name.
    pub scene: &'a str,
    /// Number of trials.
    pub trials: usize,
    /// The run's seed.
    pub seed: u64,
    /// Each trial's seed.
    pub seeds: &'a [u64],
    /// Each trial's summary (the trials that ran).
    pub per_trial: &'a [Summary],
    /// `"complete"`, or `"interrupted"` when a signal stopped the trials.
    pub status: &'static str,
    /// The trials that ran to the end: the statistics are over them.
    pub complete: Vec<usize>,
    /// The trials an interrupt cut short.
    pub cut: &'a [usize],
    /// The trials that never began.
    pub not_run: Vec<usize>,
    /// Final load speed: mean and standard deviation over the trials, m/s.
    pub final_speed_m_s: [f64; 2],
    /// Final heading of the load's velocity, deg.
    pub final_heading_deg: [f64; 2],
    /// Final position, m.
    pub final_x_m: [f64; 2],
    /// m
    pub final_y_m: [f64; 2],
    /// Scenes with a goal: how many trials reached it, with the rate's 95 % Wilson interval.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub success: Option<SuccessRate>,
}

impl Trials {
    /// Mean and standard deviation of the last sample.
    fn last(s: &Spread) -> [f64; 2] {
        [s.mean.last().copied().unwrap_or(0.0), s.std.last().copied().unwrap_or(0.0)]
    }

    /// Writes `trials.csv` and `summary.json` under `dir` (temporary names, then renamed).
    pub fn write(&self, dir: &Path, scene: &str, seed: u64) -> Result<(), OutputError> {
        let fail = |path: &Path, action: &'static str| {
            let path = path.to_path_buf();
            move |source| OutputError { path, action, source }
        };
        std::fs::create_dir_all(dir).map_err(fail(dir, "create directory"))?;
        // What an earlier set of trials left that this one does not write: its figures, its
        // trials beyond this one's count (folders named as `trial_NNN` are, each holding a
        // run's summary.json). Only when the folder holds such a set (its trials.csv).
        if crate::sim::telemetry::earlier(dir, "trials") {
            crate::sim::telemetry::clear_figures(dir, "trials")?;
            for k in self.seeds.len().. {
                let old = dir.join(format!("trial_{k:03}"));
                if !old.join("summary.json").is_file() {
                    break;
                }
                std::fs::remove_dir_all(&old).map_err(fail(&old, "remove an earlier trial"))?;
            }
        }
        // With a goal: the share of the trials whose load has reached it by `t`, with its 95 %
        // Wilson interval (its last row is the run's success rate).
        let times = self.goal_times();
        let mut csv = String::from("t,speed_mean,speed_std,heading_mean,heading_std,x_mean,x_std,y_mean,y_std");
        csv.push_str(if times.is_some() { ",success_rate,success_low,success_high\n" } else { "\n" });
        for i in 0..self.t.len().min(self.speed.mean.len()) {
            let cells: Vec<String> = [
                self.speed.mean[i],
                self.speed.std[i],
                self.heading_deg.mean[i],
                self.heading_deg.std[i],
                self.x.mean[i],
                self.x.std[i],
                self.y.mean[i],
                self.y.std[i],
            ]
            .iter()
            .map(|&v| crate::sim::telemetry::fixed(v, 9))
            .collect();
            csv.push_str(&format!("{:.4},{}", self.t[i], cells.join(",")));
            if let Some(times) = &times {
                // Reached by t: at a step of at most t (to the recorded time's rounding).
                let k = times.iter().flatten().filter(|&&r| r <= self.t[i] + 1e-9).count();
                let (lo, hi) = wilson_interval(k, times.len(), 1.96);
                let rate = if times.is_empty() { 0.0 } else { k as f64 / times.len() as f64 };
                csv.push_str(&format!(",{:.6},{lo:.6},{hi:.6}", rate));
            }
            csv.push('\n');
        }
        let summary = TrialsSummary {
            scene,
            trials: self.seeds.len(),
            seed,
            seeds: &self.seeds,
            per_trial: &self.summaries,
            status: if self.ran.len() == self.seeds.len() && self.cut.is_empty() { "complete" } else { "interrupted" },
            complete: self.ran.iter().copied().filter(|k| !self.cut.contains(k)).collect(),
            cut: &self.cut,
            not_run: (0..self.seeds.len()).filter(|k| !self.ran.contains(k)).collect(),
            final_speed_m_s: Self::last(&self.speed),
            final_heading_deg: Self::last(&self.heading_deg),
            final_x_m: Self::last(&self.x),
            final_y_m: Self::last(&self.y),
            success: self.success(),
        };
        let json = serde_json::to_string_pretty(&summary).expect("serializes") + "\n";
        for (name, text) in [("trials.csv", csv), ("summary.json", json)] {
            let temp = dir.join(format!(".{name}.partial"));
            crate::lifecycle::write_through(&temp, &dir.join(name), |t| std::fs::write(t, text.as_bytes()))
                .map_err(|(path, action, source)| OutputError { path, action, source })?;
        }
        Ok(())
    }
}
