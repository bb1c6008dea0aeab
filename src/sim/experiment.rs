//! One experiment and what belongs to it. Its per-run state (the clock, the command in force,
//! the timeline, the recorder, the energy budget, the contacts, the floating origin, the
//! failure seen) lives as components on its [`Experiment`] entity, not in process-wide
//! resources; its load, robots, arena, supervisor and radio carry [`InExperiment`]. A domain's
//! plugin asks for its per-experiment components with
//! `app.register_required_components::<Experiment, T>()`, so that spawning an experiment gives
//! it all of them.
//!
//! One world may hold several experiments side by side (a batch of trials, sweep points or
//! learning environments): every system runs once a step over all of them, and each
//! experiment's systems read only its own entities, found from its [`ExperimentLoad`] and
//! member lists. Its bodies are in a rapier world of its own (on its entity) when they have
//! colliders, else in the world's shared one, where bodies without colliders meet nothing
//! (`sim::physics::PhysicsContexts`): the physics of two experiments never meet.

use bevy::prelude::*;

/// The entity of one experiment: its per-run state is on it (see the module docs).
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct Experiment;

/// The experiment an entity belongs to (its load, robots, walls, obstacles, supervisor,
/// radio).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct InExperiment(pub Entity);

/// The experiment's load entity.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExperimentLoad(pub Entity);

/// The experiment's robots, in the order every sum over its team runs: by their index in the
/// scene. A sum over a team is then the same bit for bit whether the experiment runs alone or
/// beside others, whatever is spawned or despawned around it, and however Bevy's tables hold
/// its robots (a leader–follower team's leaders and followers sit in two tables).
#[derive(Component, Debug, Clone, Default, PartialEq, Eq)]
pub struct TeamMembers(pub Vec<Entity>);

/// The experiment's bodies whose energy is counted (the load, and robots that are bodies of
/// their own): the load first, then the robots by index. The energy budget's sums run in this
/// order, whatever the tables (it is the order an experiment alone in its world meets them:
/// its load's table is made first, its robots' in index order).
#[derive(Component, Debug, Clone, Default, PartialEq, Eq)]
pub struct BodyMembers(pub Vec<Entity>);

/// The world's one experiment.
///
/// # Panics
/// When the world holds no experiment, or several.
pub fn the_experiment(world: &mut World) -> Entity {
    world.query_filtered::<Entity, With<Experiment>>().single(world).expect("one experiment")
}

/// The experiment's `T` (the world's one experiment), if it has one. It makes a query: for
/// the look-ups of a step, keep the experiment's entity and read it with `World::get`.
pub fn try_component<T: Component>(world: &World) -> Option<&T> {
    let mut query = world.try_query_filtered::<&T, With<Experiment>>()?;
    query.iter(world).next()
}

/// The experiment's `T`.
///
/// # Panics
/// When the world holds no experiment with a `T` (a bug: every experiment has the components
/// its plugins require).
pub fn component<T: Component>(world: &World) -> &T {
    try_component(world).unwrap_or_else(|| panic!("the experiment has no {}", std::any::type_name::<T>()))
}

/// The experiment's `T`, to change.
///
/// # Panics
/// As [`component`].
pub fn component_mut<T: Component<Mutability = bevy::ecs::component::Mutable>>(world: &mut World) -> Mut<'_, T> {
    let entity = world
        .query_filtered::<Entity, (With<T>, With<Experiment>)>()
        .iter(world)
        .next()
        .unwrap_or_else(|| panic!("the experiment has no {}", std::any::type_name::<T>()));
    world.get_mut::<T>(entity).expect("just found")
}

/// Takes `T` off the experiment (its recorder, when the run ends).
pub fn take<T: Component>(world: &mut World) -> Option<T> {
    let entity = world.query_filtered::<Entity, (With<T>, With<Experiment>)>().iter(world).next()?;
    world.entity_mut(entity).take::<T>()
}
