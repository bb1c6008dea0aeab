//! The `cotransport` command line: parse, dispatch, map errors to exit codes
//! (0 success, 1 the simulation or its output failed, 2 bad input).

use clap::Parser;
use cotransport::run::app::{RunError, RunStatus, Simulation};
use cotransport::scene::{DEFAULT_SCENE_NAME, DEFAULT_SCENE_RON, Scene};
use std::path::PathBuf;
use std::process::ExitCode;

/// Decentralized sliding-mode control for collective payload transport: run a scene.
///
/// With no arguments, opens a window on the embedded default scene (the paper's point-mass
/// team, Sec. VI-A) when a display is present, and otherwise runs it headless for its
/// duration and prints its summary. `--steps`, `--out` or `--headless` always mean a
/// headless batch run.
#[derive(Parser, Debug)]
#[command(name = "cotransport", version, about, args_conflicts_with_subcommands = true)]
struct Args {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: Cli,
}

#[derive(clap::Subcommand, Debug)]
enum Command {
    /// The stability analysis of Sec. V for a point-mass scene: P1, M_a, G, G*, g0, the
    /// angular-speed bound (40), rho, E (44), the M-matrix test, the minimal gains (51) and a
    /// verdict on the scene's gains.
    Analyze(AnalyzeArgs),
    /// Draw a run's figures (PNG and SVG) into DIR/figures/: a single run's trajectories,
    /// sliding variables and rotation/drift; a trials run's mean and spread; a sweep's metrics
    /// against its parameters.
    Plot(PlotArgs),
    /// Run a scene over a grid of parameter values in parallel, one row per run in
    /// DIR/sweep.csv (written as each run ends).
    Sweep(SweepArgs),
    /// Join the sweep.csv of a sweep's shards (`sweep --shard I/N`) into one.
    Merge(MergeArgs),
    /// Run one scene (events, drag, noise, seeds and all) once per controller, in parallel:
    /// one row per controller in DIR/compare.csv, each run's files under DIR/<controller>/.
    Compare(CompareArgs),
    /// Go on with a run started with `--checkpoint-every` from its last checkpoint in
    /// DIR/checkpoint/ (after SIGKILL, SIGTERM, SIGINT or a machine's crash), appending to its files
    /// from the checkpoint's step: it ends as the uninterrupted run would have, bit for bit.
    Resume(ResumeArgs),
}

#[derive(clap::Args, Debug)]
struct ResumeArgs {
    /// The run's output directory (`--out DIR` of the run).
    #[arg(value_name = "DIR")]
    dir: PathBuf,
    /// Steps to reach, counted from the run's start (default: the run's own, the scene's end
    /// or its `--steps`).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(0..=100_000_000_000))]
    steps: Option<u64>,
    /// Also draw the run's figures into DIR/figures/ when it completes.
    #[arg(long)]
    plots: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    quiet: bool,
    /// Testing aid: the process sends itself SIGNAL (KILL, TERM or INT) at step K.
    #[arg(long, value_name = "SIGNAL@K", hide = true, value_parser = parse_injected_signal)]
    inject_signal: Option<(i32, u64)>,
}

#[derive(clap::Args, Debug)]
struct CompareArgs {
    /// Scene file (RON); the embedded default scene when omitted.
    #[arg(long, value_name = "FILE")]
    scene: Option<PathBuf>,
    #[arg(long, value_name = "KEYS", value_delimiter = ',', required = true, help = controllers_help())]
    controllers: Vec<String>,
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Trials per controller, seeds derived from the scene's sim.seed as --trials does (the
    /// row is their mean).
    #[arg(long, value_name = "K", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    trials: u64,
    /// Steps per run (default: the scene's duration). Events after the run's end do not
    /// happen: a warning names them, and each run's summary lists them.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(0..=100_000_000_000))]
    steps: Option<u64>,
    /// Threads (default: the machine's cores). Results do not depend on it.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1024))]
    threads: Option<u64>,
    /// Also draw the controllers' speed, lateral offset and internal force on shared axes
    /// into DIR/figures/.
    #[arg(long)]
    plots: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(clap::Args, Debug)]
struct PlotArgs {
    /// A run's output directory (load.csv ..., trials.csv ..., or sweep.csv ...).
    #[arg(value_name = "DIR")]
    dir: PathBuf,
    /// Formats to write.
    #[arg(long, value_enum, default_value = "both")]
    format: FigureFormat,
    /// Print nothing but errors.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum FigureFormat {
    Png,
    Svg,
    Both,
}

impl FigureFormat {
    fn formats(self) -> cotransport::tools::figures::Formats {
        cotransport::tools::figures::Formats {
            png: matches!(self, FigureFormat::Png | FigureFormat::Both),
            svg: matches!(self, FigureFormat::Svg | FigureFormat::Both),
        }
    }
}

#[derive(clap::Args, Debug)]
struct SweepArgs {
    /// Scene file (RON); the embedded default scene when omitted.
    #[arg(long, value_name = "FILE")]
    scene: Option<PathBuf>,
    /// A swept parameter, NAME=VALUES (repeat for a grid): values `0.1,0.2`, ranges `2:10` or
    /// `0.1:0.5:0.1`, `lin(A,B,N)`, `log(A,B,N)`. Names: robots, k, eps, controller (law keys:
    /// controller=pi,sliding_mode), the law's parameters (k1, kp, ki, force, v_min, k_h, ...),
    /// speed, direction_deg, load_mass, load_inertia, robot_mass, max_force, noise, dt, seed, or
    /// a scene field path (load.pose.theta_deg).
    #[arg(long = "set", value_name = "NAME=VALUES", required = true, value_parser = cotransport::run::sweep::parse_set)]
    set: Vec<cotransport::run::sweep::Param>,
    /// Output directory for sweep.json and sweep.csv.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Steps per run (default: each point's scene duration). Events after the run's end do
    /// not happen: a warning names them.
    #[arg(long, value_name = "N")]
    steps: Option<u64>,
    /// Threads (default: the machine's cores). Rows do not depend on it.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1024))]
    threads: Option<u64>,
    /// Finish an interrupted sweep in DIR: run only the points not yet in sweep.csv.
    #[arg(long)]
    resume: bool,
    /// Run only part I of N of the grid (points p with p mod N = I - 1), e.g. a job array's index.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
    /// Also draw the sweep's figures into DIR/figures/.
    #[arg(long)]
    plots: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    quiet: bool,
    /// Testing aid: every run panics at step K, as a bug would.
    #[arg(long, value_name = "K", hide = true)]
    inject_panic: Option<u64>,
}

/// A checkpoint period: a positive, finite number of seconds.
fn parse_period(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 => Ok(s),
        _ => Err(format!("'{text}' is not a positive number of seconds")),
    }
}

fn parse_shard(text: &str) -> Result<(usize, usize), String> {
    let (i, n) = text.split_once('/').ok_or_else(|| format!("'{text}': expected I/N, e.g. 1/4"))?;
    let (i, n): (usize, usize) = match (i.trim().parse(), n.trim().parse()) {
        (Ok(i), Ok(n)) => (i, n),
        _ => return Err(format!("'{text}': I and N must be whole numbers")),
    };
    if n == 0 || i == 0 || i > n {
        return Err(format!("'{text}': I must be between 1 and N"));
    }
    Ok((i, n))
}

#[derive(clap::Args, Debug)]
struct MergeArgs {
    /// The shards' output directories.
    #[arg(value_name = "PART", required = true)]
    parts: Vec<PathBuf>,
    /// Where the merged sweep.csv and sweep.json go.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Merge even if some points are in no part.
    #[arg(long)]
    allow_missing: bool,
    /// Also draw the merged sweep's figures.
    #[arg(long)]
    plots: bool,
}

#[derive(clap::Args, Debug)]
struct AnalyzeArgs {
    /// Scene file (RON); the embedded default scene when omitted.
    #[arg(long, value_name = "FILE")]
    scene: Option<PathBuf>,
    /// Print one JSON object instead of the report.
    #[arg(long)]
    json: bool,
    /// The margin b of (50)-(52), N: one value for both, or B1,B2.
    #[arg(long, value_name = "B", default_value = "1e-3", value_parser = parse_margin)]
    margin: [f64; 2],
    /// Load orientations to scan before refining (default: from the team size, at most 720).
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u64).range(4..=100_000))]
    orientations: Option<u64>,
}

fn parse_margin(text: &str) -> Result<[f64; 2], String> {
    let values: Vec<&str> = text.split(',').collect();
    let parse = |v: &str| match v.trim().parse::<f64>() {
        Ok(b) if b.is_finite() && b > 0.0 => Ok(b),
        _ => Err(format!("'{v}' is not a positive number of newtons")),
    };
    match values.as_slice() {
        [b] => parse(b).map(|b| [b, b]),
        [b1, b2] => Ok([parse(b1)?, parse(b2)?]),
        _ => Err("expected B or B1,B2".into()),
    }
}

/// Running a scene (no subcommand).
#[derive(clap::Args, Debug)]
struct Cli {
    /// Scene file (RON); the embedded default scene when omitted.
    #[arg(long, value_name = "FILE")]
    scene: Option<PathBuf>,
    /// Number of fixed steps to run (overrides the scene's duration; at most 1e11). The scene's
    /// events may then fall after the duration; those after the run's end do not happen: a
    /// warning names them before the run and summary.json lists them (`events_not_reached`).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(0..=100_000_000_000))]
    steps: Option<u64>,
    /// Directory for load.csv, robots.csv, events.csv and summary.json (created if needed).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Write a checkpoint into DIR/checkpoint/ every SECONDS of simulated time (needs --out),
    /// and once more when SIGTERM or SIGINT stops the run: `cotransport resume DIR` goes on
    /// from the last one.
    #[arg(long, value_name = "SECONDS", value_parser = parse_period)]
    checkpoint_every: Option<f64>,
    /// Run K trials of the scene with seeds derived from --seed (headless, in parallel).
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u64).range(1..=100_000))]
    trials: Option<u64>,
    /// Seed of the run, replacing the scene's sim.seed; with --trials, the trials' seeds are
    /// derived from it (default: the scene's sim.seed).
    #[arg(long, value_name = "S")]
    seed: Option<u64>,
    /// Threads for the trials (needs --trials; default: the machine's cores). Results do not
    /// depend on it.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1024))]
    threads: Option<u64>,
    /// Also draw the run's figures into DIR/figures/ (needs --out).
    #[arg(long)]
    plots: bool,
    /// Run headless even when a display is present.
    #[arg(long)]
    headless: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    quiet: bool,
    /// Window smoke test: play a few frames, save DIR/window.png and DIR/smoke.json, exit.
    #[arg(long, value_name = "DIR", hide = true)]
    window_smoke: Option<PathBuf>,
    /// Frames the smoke test plays before its screenshot.
    #[arg(long, value_name = "N", default_value_t = 120, hide = true)]
    smoke_frames: u32,
    /// Testing aid: panic at step K, as a bug would.
    #[arg(long, value_name = "K", hide = true)]
    inject_panic: Option<u64>,
    /// Testing aid: the process sends itself SIGNAL (KILL, TERM or INT) at step K.
    #[arg(long, value_name = "SIGNAL@K", hide = true, value_parser = parse_injected_signal)]
    inject_signal: Option<(i32, u64)>,
}

/// `KILL@K`, `TERM@K` or `INT@K`: a signal and a step.
fn parse_injected_signal(text: &str) -> Result<(i32, u64), String> {
    let (name, step) = text.split_once('@').ok_or_else(|| format!("'{text}' is not SIGNAL@STEP"))?;
    let signal = match name {
        "KILL" => 9,
        "TERM" => cotransport::lifecycle::SIGTERM,
        "INT" => cotransport::lifecycle::SIGINT,
        _ => return Err(format!("'{name}' is not KILL, TERM or INT")),
    };
    Ok((signal, step.parse().map_err(|_| format!("'{step}' is not a step"))?))
}

fn main() -> ExitCode {
    // A panic is one line `internal error: ...` and exit 1, leaving no temporary file; the
    // first Ctrl-C or SIGTERM stops a run at a step boundary with its results kept, a second
    // one quits at once (src/lifecycle.rs).
    cotransport::lifecycle::install_panic_hook();
    let args = match Args::try_parse() {
        Ok(args) => args,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            // One line: clap's first line, without its usage block; the missing arguments it
            // lists on the lines below are joined onto it.
            let text = e.render().to_string();
            let mut lines = text.lines();
            let first = lines.next().unwrap_or("error: invalid arguments");
            let listed: Vec<&str> =
                lines.take_while(|l| l.starts_with("  ")).map(str::trim).filter(|l| !l.is_empty()).collect();
            if listed.is_empty() {
                eprintln!("{first}");
            } else {
                eprintln!("{first} {}", listed.join(", "));
            }
            return ExitCode::from(2);
        }
    };
    let result = match args.command {
        Some(Command::Analyze(a)) => analyze(a),
        Some(Command::Plot(a)) => plot(&a.dir, a.format.formats(), a.quiet),
        Some(Command::Sweep(a)) => sweep(a),
        Some(Command::Merge(a)) => merge(a),
        Some(Command::Compare(a)) => compare(a),
        Some(Command::Resume(a)) => resume(a),
        None => run(args.run),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err((code, message)) => {
            eprintln!("error: {message}");
            ExitCode::from(code)
        }
    }
}

#[cfg(feature = "window")]
fn open_window(cli: &Cli, scene: Scene) -> Result<(), (u8, String)> {
    use cotransport::viz::{SmokeTest, WindowOptions, run_window};
    let smoke = cli.window_smoke.clone().map(|dir| SmokeTest { dir, frames: cli.smoke_frames });
    run_window(WindowOptions { scene, scene_path: cli.scene.clone(), smoke }).map_err(|e| (1, e))
}

#[cfg(not(feature = "window"))]
fn open_window(_cli: &Cli, _scene: Scene) -> Result<(), (u8, String)> {
    Err((2, "this build has no window (built without the `window` feature): use --headless".into()))
}

fn run_trials(cli: &Cli, scene: &Scene, count: usize) -> Result<(), (u8, String)> {
    handle_interrupts();
    let steps = cli.steps.unwrap_or_else(|| scene.duration_steps());
    let seed = cli.seed.unwrap_or(scene.sim.seed);
    let threads = threads(cli.threads);
    let created = match &cli.out {
        Some(dir) => {
            cotransport::sim::telemetry::claim(dir, "trials").map_err(|e| (2, e.to_string()))?;
            cotransport::sim::telemetry::create_dir(dir).map_err(|e| (2, e.to_string()))?
        }
        None => None,
    };
    let bar = cotransport::run::sweep::progress_bar(count as u64, !cli.quiet, "trials");
    let trials = cotransport::run::trials::run_trials_with_progress(
        scene,
        steps,
        count,
        seed,
        threads,
        cli.out.as_deref(),
        || bar.inc(1),
        cli.inject_panic,
    )
    .map_err(|e| {
        // A failed trial removes its own files; the folder goes too if this run made it.
        if let Some(dir) = &cli.out {
            cotransport::sim::telemetry::remove_created(dir, created.as_deref());
        }
        (1, e.to_string())
    })?;
    bar.finish_and_clear();
    if let Some(dir) = &cli.out {
        trials.write(dir, &scene.name, seed).map_err(|e| (1, e.to_string()))?;
        if cli.plots {
            plot(dir, Default::default(), cli.quiet)?;
        }
    }
    if !cli.quiet {
        use cotransport::sim::telemetry::fixed;
        use cotransport::sim::telemetry::metrics::{Show, shown_in};
        // The metrics the table of trials shows (the metrics table says which), then the
        // load's final place.
        // (The goal's column only for a scene with a goal.)
        let metrics: Vec<_> =
            shown_in(Show::Trials).filter(|m| m.name != "goal_reached_at_s" || scene.goal.is_some()).collect();
        let widths: Vec<usize> = metrics.iter().map(|m| m.axis().len().max(12)).collect();
        let mut header = format!("{:>6} {:>20}", "trial", "seed");
        for (m, w) in metrics.iter().zip(&widths) {
            header += &format!(" {:>w$}", m.axis());
        }
        println!("{header} {:>12} {:>12}", "x m", "y m");
        for ((&k, s), x) in trials.ran.iter().zip(&trials.summaries).zip(&trials.series) {
            let mut line = format!("{k:>6} {:>20}", trials.seeds[k]);
            for (m, w) in metrics.iter().zip(&widths) {
                let cell = if s.status == "interrupted" { "cut".to_string() } else { m.trial_cell(s) };
                line += &format!(" {cell:>w$}");
            }
            let (xe, ye) = (x.x.last().copied().unwrap_or(0.0), x.y.last().copied().unwrap_or(0.0));
            println!("{line} {:>12} {:>12}", fixed(xe, 4), fixed(ye, 4));
        }
        let last = |v: &[f64]| v.last().copied().unwrap_or(0.0);
        let complete = trials.ran.len() - trials.cut.len();
        println!(
            "final (mean ± std over {complete}): speed {} ± {} m/s, heading {} ± {} deg, y {} ± {} m",
            fixed(last(&trials.speed.mean), 4),
            fixed(last(&trials.speed.std), 4),
            fixed(last(&trials.heading_deg.mean), 2),
            fixed(last(&trials.heading_deg.std), 2),
            fixed(last(&trials.y.mean), 4),
            fixed(last(&trials.y.std), 4)
        );
        if let Some(rate) = trials.success() {
            let time = if rate.successes > 0 {
                format!("time to goal {} ± {} s", fixed(rate.time_to_goal_s[0], 1), fixed(rate.time_to_goal_s[1], 1))
            } else {
                "no trial reached it".to_string()
            };
            println!(
                "goal reached in {} of {} trials: {:.1} % (95 % Wilson interval {:.1} to {:.1} %), {time}",
                rate.successes,
                rate.trials,
                100.0 * rate.rate,
                100.0 * rate.wilson_95[0],
                100.0 * rate.wilson_95[1],
            );
        }
        if let Some(dir) = &cli.out {
            println!("written to {} (trial_NNN/, trials.csv, summary.json)", dir.display());
        }
    }
    match cotransport::lifecycle::interrupt().filter(|_| !trials.cut.is_empty() || trials.ran.len() < count) {
        None => Ok(()),
        Some(signal) => Err((
            cotransport::lifecycle::exit_code(signal),
            format!(
                "interrupted by {}: {} of {count} trials complete, cut {:?}, not begun {}; the results so far are written",
                signal_name(signal),
                trials.ran.len() - trials.cut.len(),
                trials.cut,
                count - trials.ran.len()
            ),
        )),
    }
}

/// Commands that step a simulation stop at a step boundary on the first SIGINT or SIGTERM
/// (the others keep the default: the signal ends them).
fn handle_interrupts() {
    if let Err(e) = cotransport::lifecycle::install_signal_handlers() {
        eprintln!("warning: cannot handle SIGINT and SIGTERM ({e}): an interrupt will lose the run");
    }
}

fn signal_name(signal: i32) -> &'static str {
    match signal {
        cotransport::lifecycle::SIGINT => "SIGINT",
        cotransport::lifecycle::SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

/// The scene, validated for a run of `steps` steps when given (its events may then fall after
/// the run's end: a warning names them, unless `quiet`), else for its `sim.duration` (every
/// event within it).
fn load_scene(path: Option<&std::path::Path>, steps: Option<u64>, quiet: bool) -> Result<Scene, (u8, String)> {
    let scene = match path {
        Some(path) => Scene::load_for_steps(path, steps),
        None => Scene::from_ron_str_for_steps(DEFAULT_SCENE_RON, DEFAULT_SCENE_NAME, steps),
    }
    .map_err(|e| (2, e.to_string()))?;
    if let (Some(n), false) = (steps, quiet) {
        for i in scene.events_after(n) {
            eprintln!(
                "warning: events[{i}] (at {} s) falls after the run's end ({n} steps = {} s): it will not happen (the summary lists it under events_not_reached)",
                scene.events[i].at,
                n as f64 * scene.sim.dt
            );
        }
    }
    Ok(scene)
}

fn plot(dir: &std::path::Path, formats: cotransport::tools::figures::Formats, quiet: bool) -> Result<(), (u8, String)> {
    let written = cotransport::tools::figures::plot_dir(dir, formats)
        .map_err(|e| (if e.output { 1 } else { 2 }, e.to_string()))?;
    if !quiet {
        println!("{} figures written to {}", written.len(), dir.join("figures").display());
    }
    Ok(())
}

fn threads(requested: Option<u64>) -> usize {
    requested.map(|t| t as usize).unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
}

fn sweep(args: SweepArgs) -> Result<(), (u8, String)> {
    use cotransport::run::sweep::{SweepOptions, run_sweep};
    let scene = load_scene(args.scene.as_deref(), args.steps, args.quiet)?;
    let options = SweepOptions {
        out: args.out.clone(),
        steps: args.steps,
        threads: threads(args.threads),
        resume: args.resume,
        shard: args.shard,
        progress: !args.quiet,
        inject_panic: args.inject_panic,
    };
    handle_interrupts();
    let report = run_sweep(&scene, args.set, &options).map_err(|e| (2, e.to_string()))?;
    if !args.quiet {
        let shard = match args.shard {
            Some((i, n)) => format!(" (shard {i}/{n}: {} points)", report.in_shard),
            None => String::new(),
        };
        println!(
            "sweep of {} points{shard}: {} run, {} already done, {} failed; rows in {}",
            report.points,
            report.ran,
            report.skipped,
            report.failed,
            report.csv.display()
        );
    }
    if args.plots {
        plot(&args.out, Default::default(), args.quiet)?;
    }
    match report.interrupted {
        None => Ok(()),
        Some(signal) => Err((
            cotransport::lifecycle::exit_code(signal),
            format!(
                "interrupted by {}: {} rows written to {}; the same command with --resume runs the rest",
                signal_name(signal),
                report.ran,
                report.csv.display()
            ),
        )),
    }
}

fn compare(args: CompareArgs) -> Result<(), (u8, String)> {
    use cotransport::run::compare::{CompareOptions, run_compare, table};
    let scene = load_scene(args.scene.as_deref(), args.steps, args.quiet)?;
    let options = CompareOptions {
        controllers: args.controllers.clone(),
        out: args.out.clone(),
        trials: args.trials as usize,
        steps: args.steps,
        threads: threads(args.threads),
    };
    // Every controller's scene is checked before anything runs or is written.
    cotransport::run::compare::scenes(&scene, &options.controllers, options.steps).map_err(|e| (2, e.to_string()))?;
    handle_interrupts();
    let rows = run_compare(&scene, &options).map_err(|e| (if e.output { 1 } else { 2 }, e.to_string()))?;
    if !args.quiet {
        print!("{}", table(&rows));
        println!("rows in {}", args.out.join("compare.csv").display());
    }
    if args.plots {
        plot(&args.out, Default::default(), args.quiet)?;
    }
    if let Some(signal) = cotransport::lifecycle::interrupt() {
        return Err((cotransport::lifecycle::exit_code(signal), format!("interrupted by {}", signal_name(signal))));
    }
    let failed: Vec<&str> = rows.iter().filter(|r| r.error.is_some()).map(|r| r.controller.as_str()).collect();
    if !failed.is_empty() {
        return Err((1, format!("{} failed (see compare.csv)", failed.join(", "))));
    }
    Ok(())
}

fn merge(args: MergeArgs) -> Result<(), (u8, String)> {
    let options = cotransport::run::sweep::MergeOptions { out: args.out.clone(), allow_missing: args.allow_missing };
    let rows = cotransport::run::sweep::merge(&args.parts, &options).map_err(|e| (2, e.to_string()))?;
    println!("merged {} parts: {rows} rows in {}", args.parts.len(), args.out.join("sweep.csv").display());
    if args.plots {
        plot(&args.out, Default::default(), false)?;
    }
    Ok(())
}

fn analyze(args: AnalyzeArgs) -> Result<(), (u8, String)> {
    use cotransport::tools::analysis::{AnalysisOptions, analyze};
    let scene = load_scene(args.scene.as_deref(), None, true)?;
    let options = AnalysisOptions { margin: args.margin, orientations: args.orientations.unwrap_or(0) as usize };
    let analysis = analyze(&scene, &options).map_err(|e| (2, e.to_string()))?;
    if args.json {
        println!("{}", analysis.to_json());
    } else {
        print!("{analysis}");
    }
    Ok(())
}

fn run(cli: Cli) -> Result<(), (u8, String)> {
    if cli.plots && cli.out.is_none() {
        return Err((2, "--plots needs --out DIR (the figures are drawn from the run's files)".into()));
    }
    if cli.threads.is_some() && cli.trials.is_none() {
        return Err((2, "--threads needs --trials K (a single run steps on one thread)".into()));
    }
    if cli.checkpoint_every.is_some() && cli.out.is_none() {
        return Err((2, "--checkpoint-every needs --out DIR (the checkpoint goes to DIR/checkpoint/)".into()));
    }
    if cli.checkpoint_every.is_some() && cli.trials.is_some() {
        return Err((2, "--checkpoint-every checkpoints a single run, not --trials".into()));
    }
    let mut scene = load_scene(cli.scene.as_deref(), cli.steps, cli.quiet)?;
    if let Some(count) = cli.trials {
        if count > 1 && !scene.is_random() && !cli.quiet {
            eprintln!(
                "warning: scene '{}' has no random element (no sensor noise): its {count} trials will be identical",
                scene.name
            );
        }
        return run_trials(&cli, &scene, count as usize);
    }
    if let Some(seed) = cli.seed {
        scene.sim.seed = seed;
    }
    let batch = cli.steps.is_some() || cli.out.is_some() || cli.headless;
    if !batch || cli.window_smoke.is_some() {
        if cfg!(feature = "window") && cotransport::viz::display_available() {
            return open_window(&cli, scene);
        }
        if cli.window_smoke.is_some() {
            return Err((2, "--window-smoke needs a display (DISPLAY or WAYLAND_DISPLAY)".into()));
        }
        if cfg!(feature = "window") && !cli.quiet {
            eprintln!("no display (DISPLAY and WAYLAND_DISPLAY are unset): running the scene headless");
        }
    }
    let steps = cli.steps.unwrap_or_else(|| scene.duration_steps());
    cotransport::lifecycle::set_context(&scene.name);
    handle_interrupts();
    let checkpointer = match (cli.checkpoint_every, &cli.out) {
        (Some(seconds), Some(dir)) => {
            use cotransport::run::checkpoint::{Checkpointer, SceneSource};
            let source = SceneSource::new(cli.scene.as_deref(), cli.seed, cli.steps).map_err(|e| (2, e))?;
            let every = ((seconds / scene.sim.dt).round() as u64).max(1);
            Some(Checkpointer { dir: dir.clone(), scene: source, every, asked: steps })
        }
        _ => None,
    };
    // (An earlier run's checkpoint in the folder goes with `with_output`.)
    let mut sim = match &cli.out {
        Some(dir) => Simulation::with_output(&scene, dir).map_err(|e| (2, e.to_string()))?,
        None => Simulation::new(&scene),
    };
    if let Some(k) = cli.inject_panic {
        sim.inject_panic_at(k);
    }
    if let Some((signal, k)) = cli.inject_signal {
        sim.inject_signal_at(signal, k);
    }
    drive(sim, steps, checkpointer, cli.out.as_deref(), cli.plots, cli.quiet)
}

use cotransport::run::checkpoint;

/// Steps a single run to `steps` (from the start), checkpointing it if asked, and finishes
/// it: its summary printed, its figures drawn if `plots`, an interrupt's exit code and line.
fn drive(
    mut sim: Simulation,
    steps: u64,
    checkpointer: Option<cotransport::run::checkpoint::Checkpointer>,
    out: Option<&std::path::Path>,
    plots: bool,
    quiet: bool,
) -> Result<(), (u8, String)> {
    let remaining = steps.saturating_sub(sim.steps());
    let bar = cotransport::run::sweep::progress_bar(remaining, !quiet && remaining >= 10_000, "steps");
    let mut save = |sim: &mut Simulation| checkpointer.as_ref().map_or(Ok(()), |c| c.save(sim).map(|_| ()));
    let periodic = checkpointer.as_ref().map(|c| (c.every, &mut save as &mut dyn FnMut(&mut Simulation) -> _));
    let result = sim.run_with_checkpoints(remaining, |done| bar.set_position(done), periodic);
    bar.finish_and_clear();
    let status = match result {
        Ok(status) => status,
        Err(RunError::Output(e)) if checkpointer.as_ref().is_some_and(|c| checkpoint::path(&c.dir).is_file()) => {
            return Err((1, checkpoint_failed(e)));
        }
        Err(e) => {
            // A simulation that fails would fail again from its checkpoint: both go (the
            // checkpoint first, so that a folder the run made can go too).
            if let Some(c) = &checkpointer {
                let _ = checkpoint::remove(&c.dir);
            }
            sim.abort();
            return Err((1, e.to_string()));
        }
    };
    if let (RunStatus::Interrupted(_), Some(c)) = (status, &checkpointer) {
        // The state at the signal, before the final observation (which senses, and draws).
        match c.save(&mut sim) {
            Ok(_) => sim.mark_resumable(),
            Err(e) if checkpoint::path(&c.dir).is_file() => return Err((1, checkpoint_failed(e))),
            Err(e) => {
                sim.abort();
                return Err((1, e.to_string()));
            }
        }
    }
    let summary = sim.finish().map_err(|e| match e {
        RunError::Sim(e) => (1, e.to_string()),
        RunError::Output(e) => (1, e.to_string()),
    })?;
    if !quiet {
        print!("{summary}");
        if let Some(dir) = out {
            println!("{:>20}  {}", "written to", dir.display());
        }
    }
    if let (true, Some(dir)) = (plots, out) {
        plot(dir, Default::default(), quiet)?;
    }
    match status {
        RunStatus::Complete => Ok(()),
        RunStatus::Interrupted(signal) => Err((
            cotransport::lifecycle::exit_code(signal),
            format!(
                "interrupted by {} after {} of {steps} steps; {}",
                signal_name(signal),
                summary.completed_steps,
                match (out, summary.resumable) {
                    (Some(dir), true) => format!(
                        "the run so far is in {} (status: interrupted); `cotransport resume {}` goes on from it",
                        dir.display(),
                        dir.display()
                    ),
                    (Some(dir), false) => format!("the run so far is in {} (status: interrupted)", dir.display()),
                    (None, _) => "nothing was to be written".into(),
                }
            ),
        )),
    }
}

/// A checkpoint that could not be written, with an earlier one in place: the run stops, its
/// files and that checkpoint kept for `resume`.
fn checkpoint_failed(e: cotransport::sim::telemetry::OutputError) -> String {
    format!("{e}; the run stopped, its files and its last checkpoint kept: `cotransport resume` goes on from that one")
}

/// `cotransport resume DIR [--steps N]`: the run in DIR goes on from its checkpoint.
fn resume(args: ResumeArgs) -> Result<(), (u8, String)> {
    use cotransport::run::checkpoint::{Checkpointer, read, scene_of};
    let checkpoint = read(&args.dir).map_err(|e| (2, e.to_string()))?;
    let scene = scene_of(&checkpoint.scene, args.steps).map_err(|e| (2, e.to_string()))?;
    let at = checkpoint.state.step;
    let steps = args.steps.unwrap_or(checkpoint.asked);
    if steps < at {
        return Err((2, format!("--steps {steps} is before the checkpoint's step {at}: the run is already past it")));
    }
    cotransport::lifecycle::set_context(&scene.name);
    let mut sim = Simulation::restore(&scene, &checkpoint.state, None)
        .map_err(|e| (2, format!("{}: {e}", cotransport::run::checkpoint::path(&args.dir).display())))?;
    let output =
        cotransport::sim::telemetry::OutputDir::resume(&args.dir, checkpoint.files).map_err(|e| (2, e.to_string()))?;
    sim.attach_output(output);
    if let Some((signal, k)) = args.inject_signal {
        sim.inject_signal_at(signal, k);
    }
    if !args.quiet {
        eprintln!(
            "resuming {} from step {at} (t = {} s) to step {steps}",
            args.dir.display(),
            at as f64 * scene.sim.dt
        );
    }
    handle_interrupts();
    // The wall-clock time of the run before this process counts in its summary (and so in
    // the next checkpoint's).
    sim.add_wall_time(checkpoint.wall_s);
    let checkpointer =
        Checkpointer { dir: args.dir.clone(), scene: checkpoint.scene.clone(), every: checkpoint.every, asked: steps };
    drive(sim, steps, Some(checkpointer), Some(&args.dir), args.plots, args.quiet)
}

/// `compare --controllers`'s help: the registry's keys, by the kind each drives.
fn controllers_help() -> String {
    use cotransport::sim::control::registry::{KEYS, defaults};
    let scene = cotransport::scene::Scene::embedded_default();
    let kind = |k: &str| defaults(k, &scene).map(|s| s.law().kind().name());
    let of = |name: &str| KEYS.iter().filter(|k| kind(k) == Some(name)).copied().collect::<Vec<_>>().join(", ");
    format!(
        "The controllers, comma-separated: {} (point masses), {} (differential drive), or a registered custom law's name. Gains: the scene's own law, its `compare: (...)` entry, or the law's default",
        of("PointMass"),
        of("DiffDrive")
    )
}
