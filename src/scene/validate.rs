//! Scene validation: every rule a scene must satisfy, checked all at once so that one run
//! reports every problem, each naming its field path and the offending value.

use super::Scene;
pub use crate::sim::spec::{Check, FieldError, ranges};

/// Every problem of the scene (empty when it is valid) for a run of its `sim.duration`, or
/// of `steps` steps (`--steps`: its events may then fall after the run's end, which does not
/// apply them and says so).
pub fn validate(scene: &Scene, steps: Option<u64>) -> Vec<FieldError> {
    use ranges::*;
    let mut c = Check::default();
    // The name is printed in messages and file names: one line of text.
    if scene.name.is_empty() || scene.name.chars().any(|ch| ch.is_control()) || scene.name.len() > 200 {
        c.fail("name", format!("must be one line of 1 to 200 characters, got {:?}", scene.name));
    }
    let s = &scene.sim;
    if s.dt.is_finite() && s.dt > 0.1 {
        c.fail("sim.dt", format!("must be <= 0.1 s, got {}", s.dt));
    } else {
        c.positive_within("sim.dt", s.dt, DT);
    }
    c.positive_within("sim.duration", s.duration, DURATION);
    c.positive("sim.record_interval", s.record_interval);
    c.positive_within("sim.world_radius", s.world_radius, WORLD_RADIUS);
    if s.dt > 0.0 && s.record_interval.is_finite() && s.record_interval > 0.0 && s.record_interval < s.dt {
        c.fail("sim.record_interval", format!("must be >= sim.dt ({}), got {}", s.dt, s.record_interval));
    } else if s.record_interval.is_finite() && s.record_interval > DURATION.1 {
        c.fail("sim.record_interval", format!("must be at most {} s, got {}", DURATION.1, s.record_interval));
    }
    if s.dt.is_finite() && s.dt > 0.0 && s.duration.is_finite() && s.duration / s.dt > MAX_STEPS {
        c.fail("sim.duration", format!("is {:.3e} steps of sim.dt; at most {MAX_STEPS:e} are run", s.duration / s.dt));
    }

    c.non_negative_within("target.speed", scene.target.speed, SPEED);
    c.within("target.direction_deg", scene.target.direction_deg, ANGLE_DEG);

    let outline = crate::sim::physics::load::validate(&mut c, &scene.load);
    let kind = scene.robot_kind();
    let reader = crate::sim::robot::spec::RolesReader {
        reads_roles: scene.controller.reads_roles(),
        variant: scene.controller.variant(),
    };
    crate::sim::robot::spec::validate(&mut c, scene.team(), outline.as_ref(), reader);

    crate::sim::control::registry::validate(&mut c, scene.team(), "controller", &scene.controller, kind);
    if let Some(compare) = &scene.compare {
        for (key, spec) in compare.entries() {
            crate::sim::control::registry::validate(
                &mut c,
                scene.team(),
                &format!("compare.{key}"),
                &spec,
                spec.law().kind(),
            );
        }
    }
    if let Some(sensors) = &scene.sensors {
        crate::sim::sensors::noise::validate(&mut c, sensors, kind, s.dt);
    }
    crate::sim::physics::load::validate_drag(&mut c, &scene.load);
    crate::sim::events::validate(
        &mut c,
        &scene.events,
        scene.team(),
        reader,
        outline.as_ref(),
        crate::sim::events::RunLength {
            dt: s.dt,
            steps: steps.unwrap_or_else(|| scene.duration_steps()),
            given: steps.is_some(),
        },
    );
    crate::sim::supervisor::validate(&mut c, scene.supervisor.as_ref(), s.dt, s.duration);
    crate::sim::radio::validate(&mut c, scene.team(), reader, &super::spawn::radio_setup(scene));
    crate::sim::arena::validate(&mut c, scene.arena.as_ref(), scene.team(), outline.as_ref());
    crate::sim::robot::spec::validate_overlaps(&mut c, scene.team());
    crate::sim::goal::validate(&mut c, scene.goal.as_ref());
    crate::sim::sensors::vision::validate(&mut c, scene.vision.as_ref(), s.dt);
    if scene.controller.law().reads_vision() {
        let law = scene.controller.variant();
        if scene.vision.is_none() {
            c.fail(
                "vision",
                format!(
                    "required by controller {law}: its robots see the load (vision: Some(()) gives the default camera)"
                ),
            );
        }
        if scene.goal.is_none() {
            c.fail(
                "goal",
                format!("required by controller {law}: its robots look for whether the load hides the goal"),
            );
        }
    }
    if scene.vision.is_some() && !scene.robots.iter().any(|r| r.is_free()) {
        c.fail(
            "vision",
            "cameras cast rays in the world of free robots (start): a team that only holds the load has none to look from (its floating origin moves the world under the rays)",
        );
    }
    free_robots_clear_of_the_load(&mut c, scene, outline.as_ref());
    crate::sim::robot::spec::validate_springs(&mut c, scene.team(), s.dt);
    c.0
}

/// Every free robot's body starts clear of the load (disc against its outline at its pose).
fn free_robots_clear_of_the_load(c: &mut Check, scene: &Scene, outline: Option<&crate::sim::physics::Polygon>) {
    use crate::sim::arena::Region;
    let Some(outline) = outline else { return };
    let load = crate::sim::arena::load_region(scene.team(), outline);
    for (i, (centre, radius)) in scene.team().discs().into_iter().enumerate() {
        let Some(r) = radius.filter(|_| scene.robots[i].is_free()) else { continue };
        if !(centre.is_finite() && r.is_finite() && r > 0.0) {
            continue;
        }
        if let Some(p) = load.overlap(&Region::Disc(centre, r)) {
            c.fail(
                format!("robots[{i}].start"),
                format!("its body starts on the load, at ({:.4}, {:.4}) m (a free robot starts clear of it)", p.x, p.y),
            );
        }
    }
}
