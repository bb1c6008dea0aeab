//! The step's order is the schedule's, not the scheduler's choice: Bevy's ambiguity detection
//! on `SimStep` finds no two systems with conflicting access and no order between them, for
//! every shipped scene (each schedules the systems its features need).

mod common;

use bevy::ecs::schedule::{LogLevel, ScheduleBuildSettings};
use cotransport::run::app::build_app;
use cotransport::sim::schedule::SimStep;

/// The ambiguities of a scene's step schedule, as Bevy reports them (empty: none).
fn ambiguities(scene: &cotransport::scene::Scene) -> String {
    let mut app = build_app(scene, None);
    let world = app.world_mut();
    let mut schedule = world.resource_mut::<bevy::ecs::schedule::Schedules>().remove(SimStep).expect("SimStep");
    schedule.set_build_settings(ScheduleBuildSettings { ambiguity_detection: LogLevel::Error, ..Default::default() });
    match schedule.initialize(world) {
        Ok(_) => String::new(),
        Err(e) => e.to_string(schedule.graph(), world),
    }
}

#[test]
fn no_two_systems_of_a_step_run_in_an_order_left_to_the_scheduler() {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes")).unwrap() {
        let path = entry.unwrap().path();
        let scene = cotransport::scene::Scene::load(&path).unwrap();
        let report = ambiguities(&scene);
        if !report.is_empty() {
            found.push(format!("{}: {report}", path.display()));
        }
    }
    assert!(found.is_empty(), "{}", found.join("\n\n"));
}
