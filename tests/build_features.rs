//! A fresh clone's second command (`cargo test --release` after `cargo run --release`) must
//! rebuild none of the binary's dependencies: every crate the binary's graph holds is built
//! with the same features whether the dev-dependencies take part or not (a dev-dependency
//! that switches on one more feature of a shared crate rebuilds it and all above it: proptest
//! did so for rand 0.10 under bevy_math, the whole Bevy stack).

use std::collections::BTreeMap;
use std::process::Command;

/// `crate version -> features` of the package's graph with these edge kinds (`cargo tree`).
fn features(edges: &str) -> BTreeMap<String, String> {
    let out = Command::new(env!("CARGO"))
        .args(["tree", "--offline", "--locked", "-p", "cotransport", "-e", edges, "--prefix", "none"])
        .args(["--format", "{p}|{f}"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo runs");
    assert!(out.status.success(), "cargo tree: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .filter_map(|l| l.trim_end_matches(" (*)").split_once('|'))
        .map(|(p, f)| (p.split(" (").next().unwrap_or(p).trim().to_string(), f.to_string()))
        .collect()
}

#[test]
fn the_dev_dependencies_switch_on_no_feature_of_the_binarys_crates() {
    let binary = features("normal,build");
    let tests = features("normal,build,dev");
    assert!(binary.len() > 100, "the binary's graph: {} crates", binary.len());
    let differ: Vec<String> = binary
        .iter()
        .filter(|(p, f)| tests.get(*p).is_some_and(|t| t != *f))
        .map(|(p, f)| format!("{p}: [{f}] for the binary, [{}] with the dev-dependencies", tests[p]))
        .collect();
    assert!(differ.is_empty(), "crates `cargo test` would rebuild:\n{}", differ.join("\n"));
}
