//! Decentralization, checked: what a system may touch, from its declared access. Public so
//! that a researcher's own controller (see `examples/custom_controller.rs`) proves the same
//! property as the built-in ones.

use crate::sim::robot::Robot;
use bevy::ecs::component::ComponentId;
use bevy::prelude::*;
use std::collections::BTreeSet;

/// The component ids (resources included: in Bevy 0.19 they are components) a system reads
/// or writes, and those it writes.
///
/// # Panics
/// If the system's access is unbounded (e.g. it takes `&World`): such a system can read
/// anything and no list can describe it.
pub fn system_access<M>(
    world: &mut World,
    system: impl IntoSystem<(), (), M>,
) -> (BTreeSet<ComponentId>, BTreeSet<ComponentId>) {
    access_of(world, &mut IntoSystem::into_system(system))
}

/// [`system_access`] of a built system (a law's [`super::law::LawSystems`]).
pub fn access_of(
    world: &mut World,
    system: &mut dyn System<In = (), Out = ()>,
) -> (BTreeSet<ComponentId>, BTreeSet<ComponentId>) {
    let access = system.initialize(world);
    let combined = access.combined_access();
    let touched = combined.try_reads_and_writes().expect("bounded access").into_iter().collect();
    let written = combined.try_writes().expect("bounded access").into_iter().collect();
    (touched, written)
}

/// What every robot's law may share, in a list for [`check_decentralized`]'s `shared`: its
/// experiment's clock ([`crate::sim::schedule::SimClock`]: the step number and the step
/// length, the controller's sample period) and the link that finds it
/// ([`crate::sim::experiment::InExperiment`], an entity id: the robot's own experiment, not
/// another robot). `None` until the world has registered both.
pub fn the_clock(world: &World) -> Option<Vec<ComponentId>> {
    Some(vec![
        world.component_id::<crate::sim::schedule::SimClock>()?,
        world.component_id::<crate::sim::experiment::InExperiment>()?,
    ])
}

/// Checks that `system` touches only component types that robots alone carry (no load, no
/// environment entity, no resource) besides the resources in `shared` (e.g. the clock).
/// `Err` names what else it touches.
///
/// What it does not prove: that the system handles one robot at a time. A system that
/// iterates every robot's velocity to average them passes it. That half is shown by
/// perturbing every other robot and checking a robot's command does not change
/// (`tests/controllers.rs`, `tests/decentralization.rs`).
pub fn check_decentralized<M>(
    world: &mut World,
    system: impl IntoSystem<(), (), M>,
    shared: &[ComponentId],
) -> Result<(), String> {
    check_system(world, &mut IntoSystem::into_system(system), shared)
}

/// [`check_decentralized`] of a built system (a law's [`super::law::LawSystems`]).
pub fn check_system(
    world: &mut World,
    system: &mut dyn System<In = (), Out = ()>,
    shared: &[ComponentId],
) -> Result<(), String> {
    let (touched, _) = access_of(world, system);
    let robot = world.component_id::<Robot>().ok_or("no robot in this world")?;
    let mut problems = Vec::new();
    for id in touched {
        if shared.contains(&id) {
            continue;
        }
        // Type names need Bevy's `debug` feature, which the lean build leaves out: then the id.
        let name = world
            .components()
            .get_info(id)
            .map(|i| i.name().to_string())
            .filter(|n| !n.contains("debug feature"))
            .unwrap_or_else(|| format!("component {}", id.index()));
        let mut holders = 0;
        let mut strangers = 0;
        for archetype in world.archetypes().iter() {
            if archetype.contains(id) {
                holders += archetype.len();
                if !archetype.contains(robot) {
                    strangers += archetype.len();
                }
            }
        }
        if holders == 0 {
            problems.push(format!("{name} (held by no entity: a resource or an unused component)"));
        } else if strangers > 0 {
            problems.push(format!("{name} (held by {strangers} entities that are not robots)"));
        }
    }
    if problems.is_empty() { Ok(()) } else { Err(format!("touches {}", problems.join(", "))) }
}
