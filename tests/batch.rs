//! Many experiments in one world (issue 26): an experiment's files are byte-identical whether
//! it runs alone or beside others, for every shipped scene; a failure stops its experiment
//! only; an experiment put in mid-run (between steps or between a step's halves) runs as alone,
//! and the others as if it never came.

mod common;

use cotransport::run::app::Simulation;
use cotransport::run::batch::{Batch, Outcome};
use cotransport::scene::Scene;
use cotransport::sim::telemetry::OutputDir;
use std::path::{Path, PathBuf};

const FILES: [&str; 5] = ["load.csv", "robots.csv", "events.csv", "contacts.csv", "summary.json"];

/// A file's bytes, less the wall-clock fields of a summary.
fn comparable(dir: &Path, name: &str) -> Vec<u8> {
    let bytes = std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{}: {e}", dir.join(name).display()));
    common::without_wall_clock(name, bytes)
}

fn output(scene: &Scene, dir: &Path) -> OutputDir {
    OutputDir::create(dir, &scene.robots_header()).unwrap()
}

/// Three variants of a scene that move differently (another seed, target speed and start), so
/// that experiments mixed up in one world would show in their files.
fn variants(scene: &Scene) -> Vec<Scene> {
    (0..3)
        .map(|j| {
            let mut s = scene.clone();
            s.sim.seed = scene.sim.seed.wrapping_add(j);
            s.target.speed = scene.target.speed * (1.0 + 0.05 * j as f64);
            // (A supervisor sets its own speed: a start 1 mm apart tells those apart.)
            s.load.pose.x += 1e-3 * j as f64;
            s
        })
        .collect()
}

fn shipped() -> Vec<(String, Scene)> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    paths.sort();
    paths
        .into_iter()
        .map(|p| (p.file_stem().unwrap().to_string_lossy().into_owned(), Scene::load(&p).unwrap()))
        .collect()
}

/// At most this many steps of each scene (the longest shipped scenes run 60 s at 1 ms).
const MAX_STEPS: u64 = 6_000;

#[test]
fn every_shipped_scene_writes_the_same_files_beside_two_others_as_alone() {
    let root = common::temp_dir("batch-exact");
    let scenes = shipped();
    assert!(scenes.len() >= 20, "the shipped scenes: {}", scenes.len());
    let chunks: Vec<Vec<&(String, Scene)>> =
        vec![scenes.iter().step_by(2).collect(), scenes.iter().skip(1).step_by(2).collect()];
    std::thread::scope(|s| {
        for chunk in chunks {
            let root = root.clone();
            s.spawn(move || {
                for (name, scene) in chunk {
                    let steps = scene.duration_steps().min(MAX_STEPS);
                    let vs = variants(scene);
                    let mut batch = Batch::new(&vs[0]);
                    for (j, v) in vs.iter().enumerate() {
                        assert!(batch.fits(v), "{name}");
                        batch.add(v, Some(output(v, &root.join(format!("{name}-batch-{j}")))));
                    }
                    batch.run(steps).unwrap_or_else(|e| panic!("{name}: {e}"));
                    for r in batch.finish() {
                        r.unwrap_or_else(|e| panic!("{name}: {e}"));
                    }
                    for (j, v) in vs.iter().enumerate() {
                        let alone = root.join(format!("{name}-alone-{j}"));
                        let mut sim = Simulation::with_output(v, &alone).unwrap();
                        sim.run(steps).unwrap();
                        sim.finish().unwrap();
                        let together = root.join(format!("{name}-batch-{j}"));
                        for file in FILES {
                            assert!(
                                comparable(&alone, file) == comparable(&together, file),
                                "{name} variant {j}: {file} differs beside others"
                            );
                        }
                    }
                    // The variants differ (else the test could not see them mixed up).
                    let a = comparable(&root.join(format!("{name}-alone-0")), "load.csv");
                    let b = comparable(&root.join(format!("{name}-alone-2")), "load.csv");
                    assert!(a != b, "{name}: the variants move alike");
                }
            });
        }
    });
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_failure_stops_its_experiment_only_and_the_others_finish_as_alone() {
    // The middle experiment's load starts near the world's edge, heading out: it fails, its
    // files are removed; the other two write what they write alone.
    let root = common::temp_dir("batch-failure");
    let scene = common::scene("paper_point_mass.ron");
    let mut vs = variants(&scene);
    let radius = 0.5;
    for v in &mut vs {
        v.sim.world_radius = radius;
    }
    let out = bevy::math::DVec2::from_angle(scene.target.direction_deg.to_radians()) * (radius - 0.02);
    (vs[1].load.pose.x, vs[1].load.pose.y) = (out.x, out.y);
    let steps = 3_000;
    let mut batch = Batch::new(&vs[0]);
    for (j, v) in vs.iter().enumerate() {
        batch.add(v, Some(output(v, &root.join(format!("batch-{j}")))));
    }
    batch.run(steps).unwrap();
    let failed_at = match batch.outcome(1) {
        Outcome::Failed(e) => {
            assert_eq!(e.entity, "load");
            assert!(e.reason.starts_with("left the world"), "{e}");
            e.step
        }
        other => panic!("the one at the edge left the world: {other:?}"),
    };
    assert!(matches!(batch.outcome(0), Outcome::Running) && matches!(batch.outcome(2), Outcome::Running));
    // It stopped costing work: its entities are gone, and its body is out of the rapier world
    // the three shared (point masses).
    assert!(batch.world().get_entity(batch.experiment(1)).is_err());
    let world = batch.world_mut();
    let sets: Vec<(usize, usize)> = world
        .query::<&bevy_rapier2d::plugin::context::RapierRigidBodySet>()
        .iter(world)
        .map(|set| (set.bodies.len(), set.entity2body().len()))
        .collect();
    // (bevy_rapier's map from entities to bodies too: a reset must leave no trace.)
    assert_eq!(sets, vec![(2, 2)]);
    let results = batch.finish();
    assert!(results[1].is_err() && results[0].is_ok() && results[2].is_ok());
    assert!(!root.join("batch-1/load.csv").exists(), "a failed experiment's files are removed");
    let mut alone = Simulation::new(&vs[1]);
    let e = alone.run(steps).unwrap_err();
    assert_eq!(e.step, failed_at, "it fails at the step it fails at alone");
    for j in [0, 2] {
        let dir = root.join(format!("alone-{j}"));
        let mut sim = Simulation::with_output(&vs[j], &dir).unwrap();
        sim.run(steps).unwrap();
        sim.finish().unwrap();
        for file in FILES {
            assert!(comparable(&dir, file) == comparable(&root.join(format!("batch-{j}")), file), "{j}: {file}");
        }
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn an_experiment_that_replaces_a_removed_one_mid_run_runs_as_alone() {
    // Per-experiment reset without rebuilding the world: two experiments run, one is removed
    // (despawned), a new one joins mid-run; the new one's files are those it writes alone, and
    // the one that ran on beside all this is unchanged.
    // (Pheenos step in rapier worlds of their own; point masses share one.)
    for name in ["paper_experiment.ron", "paper_point_mass.ron"] {
        replaced_mid_run(&common::scene(name));
    }
}

fn replaced_mid_run(scene: &Scene) {
    let root = common::temp_dir("batch-late");
    let vs = variants(scene);
    let mut batch = Batch::new(&vs[0]);
    batch.add(&vs[0], Some(output(&vs[0], &root.join("stays"))));
    let removed = batch.add(&vs[1], None);
    batch.add(&vs[1], None);
    batch.run(500).unwrap();
    // Two ways in: between steps (an experiment removed, a new one added), and between the
    // halves of a step (replaced after the others were sensed, as a learning environment's
    // reset does: the next `sense` senses the new one alone).
    batch.remove(removed);
    let late = batch.add(&vs[2], Some(output(&vs[2], &root.join("late"))));
    batch.run(500).unwrap();
    batch.sense().unwrap();
    batch.replace(2, &vs[2], Some(output(&vs[2], &root.join("replaced"))));
    batch.sense().unwrap();
    for _ in 0..1_000 {
        batch.act().unwrap();
        batch.sense().unwrap();
    }
    assert_eq!((batch.steps(0), batch.steps(late), batch.steps(2)), (2_000, 1_500, 1_000));
    let results = batch.finish();
    assert!(results[0].is_ok() && results[removed].is_err() && results[late].is_ok() && results[2].is_ok());
    // Each as it runs alone (the one that ran on beside all this too).
    for (name, v, steps) in [("stays", &vs[0], 2_000), ("late", &vs[2], 1_500), ("replaced", &vs[2], 1_000)] {
        let dir = root.join(format!("{name}-alone"));
        let mut sim = Simulation::with_output(v, &dir).unwrap();
        sim.run(steps).unwrap();
        sim.finish().unwrap();
        for file in FILES {
            let (a, b) = (comparable(&dir, file), comparable(&root.join(name), file));
            assert!(a == b, "{}: {name}: {file}", scene.name);
        }
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn experiments_in_the_shared_rapier_world_have_no_collider_and_are_never_paired() {
    // 64 paper teams share one rapier world: no collider in it, so its broad phase pairs
    // nothing. 4 arena teams (colliders) each have a world of their own, whose pairs are
    // their own walls, load and obstacles.
    let mut batch = Batch::new(&common::scene("paper_point_mass.ron"));
    for v in variants(&common::scene("paper_point_mass.ron")).iter().cycle().take(64) {
        batch.add(v, None);
    }
    batch.run(200).unwrap();
    let world = batch.world_mut();
    let mut contexts = world.query::<(
        &bevy_rapier2d::plugin::context::RapierContextSimulation,
        &bevy_rapier2d::plugin::context::RapierContextColliders,
        &bevy_rapier2d::plugin::context::RapierRigidBodySet,
    )>();
    let seen: Vec<(usize, usize, usize)> = contexts
        .iter(world)
        .map(|(sim, colliders, set)| {
            (set.bodies.len(), colliders.colliders.len(), sim.narrow_phase.contact_pairs().count())
        })
        .collect();
    assert_eq!(seen, vec![(64, 0, 0)], "one shared world of 64 bodies, no collider, no pair");
    let arena = common::scene("post_hit.ron");
    let mut batch = Batch::new(&arena);
    for v in variants(&arena).iter().cycle().take(4) {
        batch.add(v, None);
    }
    batch.run(200).unwrap();
    let world = batch.world_mut();
    let mut contexts =
        world.query::<(
            &bevy_rapier2d::plugin::context::RapierContextColliders,
            &bevy_rapier2d::plugin::context::RapierRigidBodySet,
        )>();
    let sizes: Vec<(usize, usize)> =
        contexts.iter(world).map(|(colliders, set)| (set.bodies.len(), colliders.colliders.len())).collect();
    // The shared one (empty) and one per experiment, each as big as one experiment's.
    assert_eq!(sizes.len(), 5, "{sizes:?}");
    assert_eq!(sizes.iter().filter(|s| **s == (0, 0)).count(), 1, "{sizes:?}");
    assert!(
        sizes.iter().filter(|s| s.0 > 0).all(|s| *s == sizes.iter().find(|s| s.0 > 0).copied().unwrap()),
        "{sizes:?}"
    );
}

#[test]
fn scenes_of_another_shape_do_not_fit_a_world() {
    let scene = common::scene("paper_point_mass.ron");
    let batch = Batch::new(&scene);
    let mut other = scene.clone();
    other.sim.dt *= 2.0;
    assert!(batch.fits(&scene) && !batch.fits(&other));
    assert!(!batch.fits(&common::scene("paper_pheeno.ron")));
}
