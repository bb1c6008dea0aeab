//! What the Python package's Ray backend is made of, in-process: a run's summary survives its
//! bytes (`Summary::to_bytes`) on every shipped scene, trials run in chunks and joined equal
//! the trials run at once whatever the chunks, and a comparison's rows do not depend on
//! writing the runs' files.

mod common;

use cotransport::run::compare::{CompareOptions, run_rows, scenes};
use cotransport::run::trials::{Series, TrialChunk, join, run_trial_chunk, run_trials};
use cotransport::scene::Scene;
use cotransport::sim::telemetry::Summary;

#[test]
fn every_shipped_scenes_summary_survives_its_bytes() {
    let mut failures = Vec::new();
    for path in common::shipped_scenes() {
        let scene = Scene::load(&path).unwrap();
        // 25 s: past every shipped scene's events (the last at 20 s), its supervisor's waypoints
        // and goals reached or not.
        let steps = scene.duration_steps().min(25_000);
        let (_, result) = run_trial_chunk(&scene, steps, 2, scene.sim.seed, &[1]).remove(0);
        let (summary, _) = result.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let back = Summary::from_bytes(&summary.to_bytes()).unwrap();
        if back.to_json() != summary.to_json() {
            failures.push(format!("{}: the JSON differs", scene.name));
        }
        // What a comparison's row is made of, from the summary and from its bytes.
        let row = |s: &Summary| cotransport::run::compare::CompareRow {
            controller: "c".into(),
            gains: String::new(),
            runs: vec![s.clone()],
            error: None,
        };
        if row(&back).cells(scene.events.len()) != row(&summary).cells(scene.events.len()) {
            failures.push(format!("{}: the comparison's row differs", scene.name));
        }
        if back.status != summary.status || back.events.len() != summary.events.len() {
            failures.push(format!("{}: status or events differ", scene.name));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
    // What is not a summary is refused, with its cause.
    let e = Summary::from_bytes(b"\x01\x02").unwrap_err();
    assert!(e.starts_with("not a run's summary: "), "{e}");
}

#[test]
fn trials_run_in_chunks_and_joined_equal_the_trials_run_at_once() {
    // Sensor noise: every trial differs, so their order matters.
    let scene = common::scene("paper_experiment.ron");
    let (steps, count, seed) = (2000, 5, 11);
    let at_once = run_trials(&scene, steps, count, seed, 2, None).unwrap();
    for shares in
        [vec![vec![3, 4], vec![0], vec![1, 2]], vec![vec![0, 1, 2, 3, 4]], vec![vec![4], vec![2, 0, 3], vec![1]]]
    {
        let mut results: Vec<Option<Result<(Summary, Series), String>>> = (0..count).map(|_| None).collect();
        for ks in &shares {
            // Through the bytes the Python binding moves between processes.
            let mut bytes = Vec::new();
            ciborium::into_writer(&run_trial_chunk(&scene, steps, count, seed, ks), &mut bytes).unwrap();
            let chunk: TrialChunk = ciborium::from_reader(bytes.as_slice()).unwrap();
            for (k, r) in chunk {
                results[k] = Some(r);
            }
        }
        let joined = join(at_once.seeds.clone(), results).unwrap();
        let strip = |t: &cotransport::run::trials::Trials| {
            let mut t = t.clone();
            t.summaries = t
                .summaries
                .into_iter()
                .map(|s| Summary { colliders: false, ..common::summary_without_wall_clock(s) })
                .collect();
            t
        };
        assert_eq!(strip(&joined), strip(&at_once), "shares {shares:?}");
    }
    assert!(at_once.speed.std.iter().any(|&s| s > 0.0), "the trials differ");
    // A trial that never ran is left out, as an interrupt leaves it.
    let mut results: Vec<Option<Result<(Summary, Series), String>>> = (0..count).map(|_| None).collect();
    for (k, r) in run_trial_chunk(&scene, steps, count, seed, &[0, 1]) {
        results[k] = Some(r);
    }
    let part = join(at_once.seeds.clone(), results).unwrap();
    assert_eq!(part.ran, vec![0, 1]);
    assert_eq!(part.series[..], at_once.series[..2]);
}

#[test]
fn a_comparisons_rows_do_not_depend_on_its_files() {
    let scene = common::scene("gust.ron");
    let options = CompareOptions {
        controllers: vec!["sliding_mode".into(), "pi".into()],
        out: common::temp_dir("compare-rows"),
        trials: 2,
        steps: Some(4000),
        threads: 2,
    };
    let runs = scenes(&scene, &options.controllers, options.steps).unwrap();
    let with_files = run_rows(&runs, options.trials, options.steps, options.threads, Some(&options.out));
    assert!(options.out.join("pi").join("trial_001").join("load.csv").is_file());
    let alone: Vec<_> = runs.iter().map(|r| run_rows(std::slice::from_ref(r), 2, options.steps, 1, None)).collect();
    let cells = |rows: &[cotransport::run::compare::CompareRow]| {
        rows.iter().map(|r| r.cells(scene.events.len())).collect::<Vec<_>>()
    };
    assert_eq!(cells(&with_files), alone.iter().flat_map(|r| cells(r)).collect::<Vec<_>>());
    assert_ne!(cells(&with_files)[0][3..], cells(&with_files)[1][3..], "two laws, two rows");
    let _ = std::fs::remove_dir_all(&options.out);
}
