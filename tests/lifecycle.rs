//! How a run ends: a panic is one line and exit 1 with no result files; Ctrl-C (SIGINT) or
//! SIGTERM stops at a step boundary and keeps a valid result (`"status": "interrupted"`, exit
//! 130 or 143); a second signal quits at once; no `.partial` file is ever left behind.

mod common;

use common::bin;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

fn scene_path(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name).display().to_string()
}

fn signal(child: &Child, name: &str) {
    let status = std::process::Command::new("kill").args([&format!("-{name}"), &child.id().to_string()]).status();
    assert!(status.unwrap().success(), "kill -{name}");
}

/// Every file under `dir`, recursively.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries {
            let p = e.unwrap().path();
            if p.is_dir() {
                out.extend(files(&p));
            } else {
                out.push(p);
            }
        }
    }
    out
}

fn no_partials(dir: &Path) {
    let left: Vec<_> = files(dir).into_iter().filter(|p| p.to_string_lossy().contains("partial")).collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
}

/// Starts a child, waits until `ready` holds (or 60 s), signals it, and waits for its exit.
fn interrupt_when(mut child: Child, ready: impl Fn() -> bool, name: &str) -> (i32, String) {
    let start = Instant::now();
    while !ready() {
        assert!(start.elapsed() < Duration::from_secs(60), "never got going");
        assert!(child.try_wait().unwrap().is_none(), "ended before the signal");
        std::thread::sleep(Duration::from_millis(20));
    }
    signal(&child, name);
    let out = child.wait_with_output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn spawn(args: &[&str]) -> Child {
    bin().env_remove("RUST_BACKTRACE").args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap()
}

#[test]
fn a_panic_is_one_line_exit_1_and_no_result() {
    for trials in [false, true] {
        let dir = common::temp_dir("panic");
        let d = dir.display().to_string();
        let mut args = vec!["--steps", "500", "--out", &d, "--inject-panic", "200"];
        if trials {
            args.extend(["--scene", "scenes/paper_experiment.ron", "--trials", "2"]);
        }
        let out =
            bin().env_remove("RUST_BACKTRACE").current_dir(env!("CARGO_MANIFEST_DIR")).args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{stderr}");
        assert_eq!(stderr.lines().count(), 1, "one line, no backtrace: {stderr:?}");
        let scene = if trials { "paper_experiment" } else { "paper_point_mass" };
        assert!(
            stderr.starts_with("internal error: injected panic at step 200 at src/run/app.rs:")
                && stderr.trim_end().ends_with(&format!("(scene {scene}, step 200)")),
            "{stderr}"
        );
        assert!(files(&dir).is_empty(), "no result files: {:?}", files(&dir));
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn a_panicking_sweep_point_is_a_failed_row_and_the_sweep_goes_on() {
    let dir = common::temp_dir("sweep-panic");
    let d = dir.display().to_string();
    let out = bin()
        .env_remove("RUST_BACKTRACE")
        .args(["sweep", "--set", "k=0.2,0.4", "--steps", "300", "--out", &d, "--inject-panic", "100"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let rows = cotransport::run::sweep::read_rows(&dir.join("sweep.csv")).unwrap();
    assert_eq!(rows.len(), 2);
    for row in rows {
        assert!(row.contains(",failed,") && row.contains("\"internal error: injected panic at step 100"), "{row}");
    }
    no_partials(&dir);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigterm_and_ctrl_c_keep_a_valid_interrupted_run() {
    for (name, code) in [("TERM", 143), ("INT", 130)] {
        let dir = common::temp_dir("interrupt");
        let d = dir.display().to_string();
        let scene = scene_path("pheeno_50.ron");
        let child = spawn(&["--scene", &scene, "--steps", "2000000", "--out", &d]);
        // Going: the streamed rows have reached the disk.
        let partial = dir.join(".load.csv.partial");
        let ready = || std::fs::metadata(&partial).map(|m| m.len() > 100_000).unwrap_or(false);
        let (got, stderr) = interrupt_when(child, ready, name);
        assert_eq!(got, code, "{stderr}");
        let signal = if name == "TERM" { "SIGTERM" } else { "SIGINT" };
        assert!(stderr.trim_end().ends_with("(status: interrupted)"), "{stderr}");
        assert!(stderr.contains(&format!("error: interrupted by {signal} after ")), "{stderr}");
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["status"], "interrupted");
        let done = summary["completed_steps"].as_u64().unwrap();
        assert!(done > 1000 && done < 2_000_000, "{done}");
        // A consistent result: the last row is at most one record interval before the last step.
        let load = std::fs::read_to_string(dir.join("load.csv")).unwrap();
        let last: f64 = load.lines().last().unwrap().split(',').next().unwrap().parse().unwrap();
        assert!((last - done as f64 * 1e-3).abs() <= 0.05 + 1e-9, "last row at {last} s, {done} steps");
        no_partials(&dir);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn a_second_signal_quits_at_once_leaving_no_temporary_file() {
    // One signal asks for a graceful stop (summary.json written); a second right after it,
    // before the run could finish its files, quits at once: no summary.json and no temporary
    // file. (Two signals of one kind sent together may arrive as one; two kinds do not.)
    let dir = common::temp_dir("twice");
    let d = dir.display().to_string();
    let scene = scene_path("pheeno_50.ron");
    let mut child = spawn(&["--scene", &scene, "--steps", "2000000", "--out", &d]);
    let partial = dir.join(".load.csv.partial");
    let start = Instant::now();
    while !std::fs::metadata(&partial).map(|m| m.len() > 0).unwrap_or(false) {
        assert!(start.elapsed() < Duration::from_secs(60));
        std::thread::sleep(Duration::from_millis(20));
    }
    // Both from one shell, microseconds apart: the run has no time to finish its files.
    let pid = child.id().to_string();
    let both = std::process::Command::new("sh").args(["-c", &format!("kill -TERM {pid}; kill -INT {pid}")]).status();
    assert!(both.unwrap().success());
    let status = child.wait().unwrap();
    // Pending signals are read in signal-number order: either may count as the second.
    assert!(matches!(status.code(), Some(130 | 143)), "{status:?}");
    assert!(!dir.join("summary.json").exists(), "it quit before finishing its files");
    no_partials(&dir);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn interrupted_trials_keep_their_files_and_say_which_were_cut() {
    let dir = common::temp_dir("trials-int");
    let d = dir.display().to_string();
    let scene = scene_path("paper_experiment.ron");
    // 6 trials of 2,000 s on one thread: they run side by side in one world (a batch), so a
    // stop during them cuts all six, each with its files.
    let child = spawn(&["--scene", &scene, "--trials", "6", "--threads", "1", "--steps", "2000000", "--out", &d]);
    let first = dir.join("trial_000").join(".load.csv.partial");
    let ready = || std::fs::metadata(&first).map(|m| m.len() > 10_000).unwrap_or(false);
    let (code, stderr) = interrupt_when(child, ready, "INT");
    assert_eq!(code, 130, "{stderr}");
    assert!(
        stderr.contains("interrupted by SIGINT: 0 of 6 trials complete, cut [0, 1, 2, 3, 4, 5], not begun 0"),
        "{stderr}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "interrupted");
    assert_eq!(summary["cut"], serde_json::json!([0, 1, 2, 3, 4, 5]));
    assert_eq!(summary["not_run"], serde_json::json!([]));
    for k in 0..6 {
        let path = dir.join(format!("trial_{k:03}")).join("summary.json");
        let trial: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        assert_eq!(trial["status"], "interrupted");
    }
    no_partials(&dir);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_interrupted_sweep_keeps_its_rows_and_exits_130() {
    let dir = common::temp_dir("sweep-int");
    let d = dir.display().to_string();
    // (Points of one shape run side by side, up to 256 in one world: the first 256 rows come
    // together, and the signal falls among the next.)
    let child = spawn(&["sweep", "--set", "seed=1:1000", "--steps", "20000", "--threads", "1", "--out", &d]);
    let csv = dir.join("sweep.csv");
    let ready = || std::fs::read_to_string(&csv).map(|t| t.lines().count() >= 3).unwrap_or(false);
    let (code, stderr) = interrupt_when(child, ready, "INT");
    assert_eq!(code, 130, "{stderr}");
    assert!(stderr.contains("interrupted by SIGINT: ") && stderr.contains("--resume runs the rest"), "{stderr}");
    let rows = cotransport::run::sweep::read_rows(&csv).unwrap();
    assert!(rows.len() >= 2 && rows.len() < 1000, "{} rows", rows.len());
    assert!(rows.iter().all(|r| r.contains(",ok,")), "only finished runs are rows");
    no_partials(&dir);
    let _ = std::fs::remove_dir_all(&dir);
}
