//! The golden test: every shipped scene, run by the binary for its whole duration, writes the
//! same files as when `tests/golden/hashes.txt` was made (a hash of each of `load.csv`,
//! `robots.csv`, `events.csv`, `contacts.csv`, and `summary.json` without its wall-clock
//! fields). A refactor must leave them all as they are; a change that means to change an
//! output says which files changed and why, and `GOLDEN_BLESS=1 cargo test --release --test
//! golden` writes the new hashes.

mod common;

use common::fnv1a;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command;

const FILES: [&str; 5] = ["load.csv", "robots.csv", "events.csv", "contacts.csv", "summary.json"];

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `scene file -> hash` lines for every shipped scene's outputs.
fn hashes() -> BTreeMap<String, String> {
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(repo().join("scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    scenes.sort();
    let out = std::env::temp_dir().join(format!("cotransport-golden-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    // Two at a time (the machine's cores); each run is single-threaded.
    let results: Vec<BTreeMap<String, String>> = std::thread::scope(|s| {
        let chunks: Vec<Vec<PathBuf>> =
            vec![scenes.iter().step_by(2).cloned().collect(), scenes.iter().skip(1).step_by(2).cloned().collect()];
        let handles: Vec<_> = chunks
            .into_iter()
            .map(|chunk| {
                let out = out.clone();
                s.spawn(move || {
                    let mut map = BTreeMap::new();
                    for scene in chunk {
                        let name = scene.file_stem().unwrap().to_string_lossy().into_owned();
                        let dir = out.join(&name);
                        let run = Command::new(env!("CARGO_BIN_EXE_cotransport"))
                            .args(["--scene", &scene.display().to_string(), "--out", &dir.display().to_string()])
                            .arg("--quiet")
                            .output()
                            .unwrap();
                        assert!(run.status.success(), "{name}: {}", String::from_utf8_lossy(&run.stderr));
                        for file in FILES {
                            let bytes = common::without_wall_clock(file, std::fs::read(dir.join(file)).unwrap());
                            map.insert(format!("{name}/{file}"), format!("{:016x}", fnv1a(&bytes)));
                        }
                    }
                    map
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let _ = std::fs::remove_dir_all(&out);
    results.into_iter().flatten().collect()
}

#[test]
fn every_shipped_scene_writes_the_golden_outputs() {
    let path = repo().join("tests/golden/hashes.txt");
    let now = hashes();
    if std::env::var_os("GOLDEN_BLESS").is_some() {
        let text: String = now.iter().map(|(k, v)| format!("{k} {v}\n")).collect();
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, text).unwrap();
        return;
    }
    let stored: BTreeMap<String, String> = std::fs::read_to_string(&path)
        .unwrap()
        .lines()
        .filter_map(|l| l.split_once(' ').map(|(k, v)| (k.to_string(), v.to_string())))
        .collect();
    let changed: Vec<&String> = now.keys().filter(|k| stored.get(*k) != now.get(*k)).collect();
    let gone: Vec<&String> = stored.keys().filter(|k| !now.contains_key(*k)).collect();
    assert!(
        changed.is_empty() && gone.is_empty(),
        "outputs differ from tests/golden/hashes.txt: changed {changed:?}, no longer written {gone:?} (a change that means it: GOLDEN_BLESS=1 and say why in the commit)"
    );
    assert_eq!(now.len(), stored.len());
}

#[test]
fn the_hash_tells_outputs_apart_and_ignores_only_the_wall_clock() {
    assert_ne!(fnv1a(b"t,x\n0,1\n"), fnv1a(b"t,x\n0,2\n"));
    let a = common::without_wall_clock(
        "summary.json",
        br#"{"steps": 10, "wall_s": 0.5, "steps_per_s": 20.0, "real_time_factor": 1.0}"#.to_vec(),
    );
    let b = common::without_wall_clock(
        "summary.json",
        br#"{"steps": 10, "wall_s": 0.7, "steps_per_s": 14.0, "real_time_factor": 0.7}"#.to_vec(),
    );
    let c = common::without_wall_clock(
        "summary.json",
        br#"{"steps": 11, "wall_s": 0.5, "steps_per_s": 20.0, "real_time_factor": 1.0}"#.to_vec(),
    );
    assert_eq!(a, b);
    assert_ne!(fnv1a(&a), fnv1a(&c));
}
