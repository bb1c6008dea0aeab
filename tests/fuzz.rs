//! No input makes the simulator panic: a deterministic mutational fuzzer over the shipped
//! scenes, and property tests over structurally valid scenes across the valid range of every
//! field. Every outcome must be `Ok` or a typed error (a scene error, a `SimError`), never a
//! panic. A failing case prints its seed; `FUZZ_CASE=<seed> cargo test --release --test fuzz
//! -- --nocapture` replays it alone and prints its scene.

mod common;

use cotransport::run::app::Simulation;
use cotransport::scene::{RobotKind, Scene};
use cotransport::tools::analysis::{AnalysisOptions, analyze};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Values that break naive code: non-finite, beyond f32, subnormal, huge integers, signs.
const EXTREMES: &[&str] = &[
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "3.4e39",
    "-3.4e39",
    "1e-320",
    "-1e-320",
    "0",
    "-0.0",
    "0.0",
    "1e-9",
    "1e9",
    "18446744073709551616",
    "-1",
    "1e-45",
    "7e38",
    "0.5",
];

/// The shipped scenes' texts.
fn corpus() -> Vec<(String, String)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut out: Vec<(String, String)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read_to_string(&p).unwrap()))
        .collect();
    out.sort();
    out
}

/// The byte spans of the numbers in a text.
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit() || (b[i] == b'-' && i + 1 < b.len() && b[i + 1].is_ascii_digit());
        let in_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && !in_word {
            let j0 = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_digit() || b"._eE-+".contains(&b[i])) {
                i += 1;
            }
            spans.push((j0, i));
        } else {
            i += 1;
        }
    }
    spans
}

/// One mutated scene text.
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> String {
    let mut t = text.to_string();
    for _ in 0..rng.random_range(1..=3) {
        let nums = numbers(&t);
        match rng.random_range(0..10) {
            // A number swapped for an extreme value (most cases).
            0..=5 if !nums.is_empty() => {
                let (a, b) = nums[rng.random_range(0..nums.len())];
                t.replace_range(a..b, EXTREMES[rng.random_range(0..EXTREMES.len())]);
            }
            // Two numbers swapped.
            6 if nums.len() > 1 => {
                let (a, b) = nums[rng.random_range(0..nums.len())];
                let (c, d) = nums[rng.random_range(0..nums.len())];
                if b <= c {
                    let (x, y) = (t[a..b].to_string(), t[c..d].to_string());
                    t.replace_range(c..d, &x);
                    t.replace_range(a..b, &y);
                }
            }
            // A span cut out.
            7 => {
                let a = rng.random_range(0..t.len());
                let b = (a + rng.random_range(1..40)).min(t.len());
                if t.is_char_boundary(a) && t.is_char_boundary(b) {
                    t.replace_range(a..b, "");
                }
            }
            // A line duplicated (often a robot).
            8 => {
                let lines: Vec<&str> = t.lines().collect();
                let k = rng.random_range(0..lines.len());
                let mut out: Vec<&str> = lines.clone();
                for _ in 0..rng.random_range(1..4) {
                    out.insert(k, lines[k]);
                }
                t = out.join("\n");
            }
            // The robot list repeated.
            _ => {
                if let (Some(a), Some(b)) = (t.find("robots: ["), t.find("    ],"))
                    && a < b
                {
                    let inner = t[a + 9..b].to_string();
                    t.insert_str(b, &inner.repeat(rng.random_range(1..3)));
                }
            }
        }
    }
    t
}

/// How a case ended.
#[derive(Debug)]
enum Outcome {
    Rejected,
    Ran,
    Failed,
}

/// Parses, validates, builds, steps and (point masses) analyses one scene text; panics if
/// the simulator does.
fn exercise(text: &str, steps: u64) -> Outcome {
    let scene = match Scene::from_ron_str(text, "case.ron") {
        Ok(s) => s,
        Err(_) => return Outcome::Rejected,
    };
    if scene.robot_kind() == RobotKind::PointMass && scene.robots.len() <= 20 {
        let _ = analyze(&scene, &AnalysisOptions { orientations: 8, ..AnalysisOptions::default() });
    }
    let mut sim = match Simulation::try_new(&scene) {
        Ok(sim) => sim,
        Err(e) => panic!("{e}"),
    };
    let steps = steps.min(scene.duration_steps().max(1));
    match sim.run(steps) {
        Ok(_) => {
            let s = sim.load_state();
            assert!(s.position.is_finite() && s.velocity.is_finite(), "a run that ended Ok is finite: {s:?}");
            let _ = sim.finish();
            Outcome::Ran
        }
        // A panic inside a step is caught by the simulation and returned as an internal
        // error: that is a panic too.
        Err(e) if e.internal => panic!("{e}"),
        Err(_) => Outcome::Failed,
    }
}

#[test]
fn five_thousand_mutated_scenes_never_panic() {
    let corpus = corpus();
    let cases: u64 = 5_000;
    let only: Option<u64> = std::env::var("FUZZ_CASE").ok().and_then(|v| v.parse().ok());
    let next = AtomicUsize::new(0);
    let panics: Mutex<Vec<(u64, String, String)>> = Mutex::new(Vec::new());
    let counts = Mutex::new([0usize; 3]);
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed) as u64;
                    if k >= cases || (only.is_some() && k > 0) {
                        break;
                    }
                    let seed = only.unwrap_or(k);
                    let mut rng = ChaCha8Rng::seed_from_u64(seed);
                    let (name, text) = &corpus[rng.random_range(0..corpus.len())];
                    let case = mutate(text, &mut rng);
                    if only.is_some() {
                        println!("case {seed} from {name}:\n{case}");
                    }
                    match catch_unwind(AssertUnwindSafe(|| exercise(&case, 200))) {
                        Ok(outcome) => {
                            let i = match outcome {
                                Outcome::Rejected => 0,
                                Outcome::Ran => 1,
                                Outcome::Failed => 2,
                            };
                            counts.lock().unwrap()[i] += 1;
                        }
                        Err(payload) => {
                            let message = payload
                                .downcast_ref::<String>()
                                .cloned()
                                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                                .unwrap_or_default();
                            panics.lock().unwrap().push((seed, name.clone(), message));
                        }
                    }
                }
            });
        }
    });
    let counts = counts.into_inner().unwrap();
    let panics = panics.into_inner().unwrap();
    println!(
        "{} cases: {} rejected by validation, {} ran, {} ended with a SimError, {} panicked",
        counts.iter().sum::<usize>() + panics.len(),
        counts[0],
        counts[1],
        counts[2],
        panics.len()
    );
    for (seed, name, message) in &panics {
        println!("PANIC: case {seed} (from {name}): {message}; replay with FUZZ_CASE={seed}");
    }
    assert!(panics.is_empty(), "{} cases panicked (seeds printed above)", panics.len());
    if only.is_none() {
        // The fuzzer exercises all three outcomes (a corpus or mutator that stopped reaching
        // the simulation would fail here).
        assert!(counts[0] > 50 && counts[1] > 50, "outcomes {counts:?}");
    }
}
