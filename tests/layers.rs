//! The crate's layers, held against its code: a file may name (`crate::room`) only its own
//! room and the rooms below it. From the bottom: `lifecycle` (interrupts, panics, temporary
//! files), `sim` (the simulation core: the step, the experiment, every domain), `scene` (the
//! file that gathers the domains' specs, and spawning), then `tools` (analysis, figures) and
//! `oracle` (the exact reference and bare rapier loops, for tests, benches and examples),
//! `run` (the drivers), `viz` (the window); `main.rs` and `lib.rs` sit on top. Comments are
//! not imports and are skipped.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What each room may name besides itself.
fn allowed() -> BTreeMap<&'static str, &'static [&'static str]> {
    BTreeMap::from([
        ("lifecycle", &[][..]),
        ("sim", &["lifecycle"][..]),
        ("scene", &["sim", "lifecycle"][..]),
        ("tools", &["scene", "sim", "lifecycle"][..]),
        ("oracle", &["scene", "sim", "lifecycle"][..]),
        ("run", &["tools", "scene", "sim", "lifecycle"][..]),
        ("viz", &["run", "tools", "scene", "sim", "lifecycle"][..]),
    ])
}

/// The rooms a line of code names (`crate::sim::...` -> `sim`).
fn named(line: &str) -> Vec<&str> {
    let code = line.trim_start();
    if code.starts_with("//") {
        return Vec::new();
    }
    code.match_indices("crate::")
        .map(|(i, _)| {
            let rest = &code[i + "crate::".len()..];
            let end = rest.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).unwrap_or(rest.len());
            &rest[..end]
        })
        .collect()
}

/// The climbs of one file of `room`: `(line number, room named)`.
fn climbs(room: &str, text: &str) -> Vec<(usize, String)> {
    let allowed = allowed();
    let ok = allowed[room];
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate() {
        for other in named(line) {
            if other != room && allowed.contains_key(other) && !ok.contains(&other) {
                out.push((k + 1, other.to_string()));
            }
        }
    }
    out
}

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files(&path, out);
        } else if path.extension().is_some_and(|x| x == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn no_file_names_a_room_above_its_own() {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut all = Vec::new();
    files(&src, &mut all);
    let mut found = Vec::new();
    let mut checked = 0;
    for path in all {
        let rel = path.strip_prefix(&src).unwrap();
        let room = rel.iter().next().unwrap().to_str().unwrap().trim_end_matches(".rs");
        if !allowed().contains_key(room) {
            assert!(["lib", "main"].contains(&room), "{} is in no layer", rel.display());
            continue;
        }
        checked += 1;
        let text = std::fs::read_to_string(&path).unwrap();
        for (line, other) in climbs(room, &text) {
            found.push(format!("src/{}:{line} ({room}) names crate::{other}", rel.display()));
        }
    }
    assert!(checked > 60, "the rooms' files: {checked}");
    assert!(found.is_empty(), "imports that climb:\n{}", found.join("\n"));
}

#[test]
fn a_climb_is_seen_and_a_comment_is_not() {
    assert_eq!(climbs("sim", "use crate::scene::Scene;\nuse crate::sim::physics::Load;"), [(1, "scene".to_string())]);
    assert_eq!(climbs("tools", "    let p = crate::run::sweep::swept_columns(&h);"), [(1, "run".to_string())]);
    assert!(climbs("sim", "/// see [`crate::run::app`]\n    // crate::viz").is_empty());
    assert!(climbs("viz", "use crate::run::app::Simulation; use crate::sim::Load;").is_empty());
}
