//! Checkpoints from the command line: every shipped scene, killed with SIGKILL at a random
//! step after its first checkpoint, resumed, stopped by SIGTERM at another random step (its
//! checkpoint written at the signal), resumed again, ends with every output file and the
//! summary (less its wall-clock fields) byte for byte those of its uninterrupted run (the
//! golden hashes of `tests/golden/hashes.txt`, which `tests/golden.rs` checks against a run
//! made now). And each way a checkpoint can be wrong is one line and exit 2.

mod common;

use cotransport::scene::Scene;
use rand::{Rng, SeedableRng};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};

fn args(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// One scene through kill, resume, terminate, resume: the differences from its golden run.
fn interrupted_twice(path: &Path, golden: &std::collections::BTreeMap<String, String>) -> Vec<String> {
    let name = path.file_stem().unwrap().to_string_lossy().into_owned();
    let scene = Scene::load(path).unwrap();
    let total = scene.duration_steps();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(common::fnv1a(name.as_bytes()));
    // About six checkpoints a run; the kill after the first, the signal after the kill.
    let every = (total / 6).max(1);
    let seconds = format!("{}", every as f64 * scene.sim.dt);
    let kill = rng.random_range(every + 1..total * 4 / 5);
    // (The signal is seen at a step boundary a little after it is raised: a tenth of the run
    // is left for it.)
    let term = rng.random_range(kill + 1..total - total / 10);
    let dir = common::temp_dir(&format!("ckpt-{name}"));
    let d = dir.display().to_string();
    let killed = common::bin()
        .args(args(&["--scene", &path.display().to_string(), "--out", &d, "--checkpoint-every", &seconds, "--quiet"]))
        .args(["--inject-signal".to_string(), format!("KILL@{kill}")])
        .output()
        .unwrap();
    let mut wrong = Vec::new();
    if killed.status.signal() != Some(9) {
        wrong.push(format!("{name}: the run was not killed at step {kill}: {:?}", killed.status));
        return wrong;
    }
    assert!(!dir.join("summary.json").exists(), "{name}: a killed run wrote a summary");
    let terminated = common::bin()
        .args(args(&["resume", &d, "--quiet"]))
        .args(["--inject-signal".to_string(), format!("TERM@{term}")])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&terminated.stderr);
    if terminated.status.code() != Some(143) {
        wrong.push(format!(
            "{name}: the first resume was not stopped by SIGTERM at {term}: {:?} {stderr}",
            terminated.status
        ));
        return wrong;
    }
    let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    if summary["status"] != "interrupted" || summary["resumable"] != true {
        wrong.push(format!(
            "{name}: the SIGTERM'd run's summary: status {} resumable {}",
            summary["status"], summary["resumable"]
        ));
    }
    // The checkpoint is the one written at the signal, not the last periodic one.
    let at = cotransport::run::checkpoint::read(&dir).map(|c| c.state.step);
    if at.as_ref().ok() != summary["completed_steps"].as_u64().as_ref() {
        wrong.push(format!(
            "{name}: the checkpoint after SIGTERM is at {at:?}, the run stopped at {}",
            summary["completed_steps"]
        ));
    }
    let done = common::bin().args(args(&["resume", &d, "--quiet"])).output().unwrap();
    if !done.status.success() {
        wrong.push(format!("{name}: the second resume failed: {}", String::from_utf8_lossy(&done.stderr)));
        return wrong;
    }
    for file in common::RUN_FILES {
        let key = format!("{name}/{file}");
        if golden.get(&key) != Some(&common::output_hash(&dir, file)) {
            wrong.push(format!("{key} differs from the uninterrupted run's (killed at {kill}, terminated at {term})"));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    wrong
}

#[test]
fn every_shipped_scene_killed_terminated_and_resumed_twice_writes_its_uninterrupted_outputs() {
    let golden = common::golden_hashes();
    let scenes = common::shipped_scenes();
    // Two at a time (the machine's cores).
    let wrong: Vec<String> = std::thread::scope(|s| {
        let halves = [scenes.iter().step_by(2).collect::<Vec<_>>(), scenes.iter().skip(1).step_by(2).collect()];
        let handles: Vec<_> = halves
            .into_iter()
            .map(|half| {
                let golden = &golden;
                s.spawn(move || half.into_iter().flat_map(|p| interrupted_twice(p, golden)).collect::<Vec<_>>())
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// A run of `scene` (a path) with checkpoints, killed at `kill`: its folder.
fn killed_run(scene: &Path, every_s: &str, kill: u64) -> PathBuf {
    let dir = common::temp_dir("ckpt-bad");
    let status = common::bin()
        .args(["--scene".to_string(), scene.display().to_string(), "--out".into(), dir.display().to_string()])
        .args(["--checkpoint-every", every_s, "--quiet"])
        .args(["--inject-signal".to_string(), format!("KILL@{kill}")])
        .status()
        .unwrap();
    assert_eq!(status.signal(), Some(9));
    dir
}

/// `resume DIR`'s exit code and its one line of error.
fn resume_error(dir: &Path) -> (i32, String) {
    let (code, _, stderr) = common::run(&["resume", &dir.display().to_string()]);
    assert_eq!(stderr.lines().count(), 1, "not one line: {stderr}");
    (code, stderr.trim().to_string())
}

#[test]
fn a_truncated_corrupted_foreign_or_other_versions_checkpoint_and_a_changed_scene_are_one_line_errors() {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/paper_point_mass.ron");
    let dir = killed_run(&scene, "1", 3500);
    let file = dir.join("checkpoint/state.cbor");
    let good = std::fs::read(&file).unwrap();
    let header = "cotransport checkpoint\n".len();

    std::fs::write(&file, &good[..good.len() / 2]).unwrap();
    let (code, line) = resume_error(&dir);
    assert_eq!(code, 2);
    assert!(line.contains("truncated") && line.contains(&file.display().to_string()), "{line}");

    let mut flipped = good.clone();
    let at = header + 28 + (good.len() - header - 28) / 2;
    flipped[at] ^= 0x10;
    std::fs::write(&file, &flipped).unwrap();
    let (code, line) = resume_error(&dir);
    assert_eq!((code, line.ends_with("corrupt: its state does not match its checksum")), (2, true), "{line}");

    let mut other = good.clone();
    other[header + 4] ^= 0xff; // the build's identity
    std::fs::write(&file, &other).unwrap();
    let (code, line) = resume_error(&dir);
    assert_eq!(code, 2);
    assert!(line.contains("written by another version of cotransport"), "{line}");

    let mut format = good.clone();
    format[header] = 99;
    std::fs::write(&file, &format).unwrap();
    let (code, line) = resume_error(&dir);
    assert!(code == 2 && line.contains("checkpoint format 99"), "{line}");

    std::fs::write(&file, &good[..10]).unwrap();
    assert_eq!(
        resume_error(&dir),
        (2, format!("error: {}: truncated: 10 bytes, shorter than the header", file.display()))
    );

    std::fs::write(&file, b"{\"not\": \"a checkpoint\"}").unwrap();
    assert_eq!(resume_error(&dir), (2, format!("error: {}: not a cotransport checkpoint", file.display())));

    std::fs::remove_dir_all(dir.join("checkpoint")).unwrap();
    assert_eq!(
        resume_error(&dir),
        (2, format!("error: {}: no checkpoint (was the run started with --checkpoint-every?)", file.display()))
    );
    let _ = std::fs::remove_dir_all(&dir);

    // The scene file edited after the checkpoint: a resume would not be the same run.
    let copy = common::temp_dir("ckpt-scene").with_extension("ron");
    std::fs::copy(&scene, &copy).unwrap();
    let dir = killed_run(&copy, "1", 2500);
    let before = std::fs::read(dir.join(".load.csv.partial")).unwrap();
    std::fs::write(&copy, std::fs::read_to_string(&copy).unwrap() + "// edited after the checkpoint\n").unwrap();
    let (code, line) = resume_error(&dir);
    assert_eq!(
        (code, line),
        (
            2,
            format!(
                "error: {}: the scene file changed since the checkpoint was written: resuming would not go on from the same run",
                std::fs::canonicalize(&copy).unwrap().display()
            )
        )
    );
    // The files of the killed run are as they were (a refused resume touches nothing).
    assert_eq!(std::fs::read(dir.join(".load.csv.partial")).unwrap(), before);
    assert!(!dir.join("load.csv").exists());
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(&copy);
}

#[test]
fn checkpoint_options_are_checked() {
    let (code, _, stderr) = common::run(&["--steps", "10", "--checkpoint-every", "1"]);
    assert_eq!(
        (code, stderr.trim()),
        (2, "error: --checkpoint-every needs --out DIR (the checkpoint goes to DIR/checkpoint/)")
    );
    for bad in ["0", "-1", "abc", "inf"] {
        let (code, _, stderr) =
            common::run(&["--steps", "10", "--out", "/tmp/x", &format!("--checkpoint-every={bad}")]);
        assert_eq!(code, 2);
        assert!(stderr.contains(&format!("'{bad}' is not a positive number of seconds")), "{stderr}");
    }
    let dir = common::temp_dir("ckpt-steps");
    let (code, _, stderr) =
        common::run(&["--steps", "3000", "--out", &dir.display().to_string(), "--checkpoint-every", "1", "--quiet"]);
    assert_eq!((code, stderr.as_str()), (0, ""));
    // The checkpoint at 3000 steps stays: asking for fewer steps than it is refused; asking for
    // more extends the run, and equals a run asked for them from the start.
    let (code, _, stderr) = common::run(&["resume", &dir.display().to_string(), "--steps", "1500"]);
    assert_eq!(
        (code, stderr.trim()),
        (2, "error: --steps 1500 is before the checkpoint's step 3000: the run is already past it")
    );
    let (code, _, stderr) = common::run(&["resume", &dir.display().to_string(), "--steps", "5000", "--quiet"]);
    assert_eq!((code, stderr.as_str()), (0, ""));
    let fresh = common::temp_dir("ckpt-5000");
    let (code, ..) = common::run(&["--steps", "5000", "--out", &fresh.display().to_string(), "--quiet"]);
    assert_eq!(code, 0);
    for file in common::RUN_FILES {
        assert_eq!(common::output_hash(&dir, file), common::output_hash(&fresh, file), "{file}");
    }
    // A new run into the folder, without checkpoints, takes the old checkpoint away: it is
    // not this run's, and resuming it would splice two runs.
    let (code, ..) = common::run(&["--steps", "100", "--out", &dir.display().to_string(), "--quiet"]);
    assert_eq!(code, 0);
    assert!(!dir.join("checkpoint").exists());
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&fresh);
}

#[test]
fn a_second_signal_after_a_checkpoint_keeps_the_files_and_resume_ends_the_run() {
    // Two SIGTERMs in a row: the second quits at once, as the command line does, but once a
    // checkpoint exists it removes none of the run's files: `resume` ends the run as an
    // uninterrupted one.
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/pheeno_50.ron");
    let (dir, fresh) = (common::temp_dir("ckpt-twice"), common::temp_dir("ckpt-twice-fresh"));
    let mut child = common::bin()
        .args(["--scene".to_string(), scene.display().to_string(), "--out".into(), dir.display().to_string()])
        .args(["--steps", "40000", "--checkpoint-every", "2", "--quiet"])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let file = dir.join("checkpoint/state.cbor");
    while !file.exists() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before its first checkpoint");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    for _ in 0..2 {
        std::process::Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    }
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(143), "{status:?}");
    let (code, _, stderr) = common::run(&["resume", &dir.display().to_string(), "--quiet"]);
    assert_eq!((code, stderr.as_str()), (0, ""));
    let (code, ..) = common::run(&[
        "--scene",
        &scene.display().to_string(),
        "--steps",
        "40000",
        "--out",
        &fresh.display().to_string(),
        "--quiet",
    ]);
    assert_eq!(code, 0);
    for f in common::RUN_FILES {
        assert_eq!(common::output_hash(&dir, f), common::output_hash(&fresh, f), "{f}");
    }
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&fresh);
}
