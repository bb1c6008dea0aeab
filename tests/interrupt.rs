//! A run cut short by a signal (here asked for as the signal handler would, in a test binary
//! of its own: the request is process-wide) keeps what it did and says what it was asked for.

use cotransport::run::app::{RunStatus, Simulation};

#[test]
fn an_interrupted_run_says_how_many_steps_it_was_asked_for_and_how_many_it_ran() {
    let scene = cotransport::scene::Scene::embedded_default();
    let mut sim = Simulation::new(&scene);
    sim.run(300).unwrap();
    cotransport::lifecycle::request_interrupt(cotransport::lifecycle::SIGTERM);
    let status = sim.run(1_000).unwrap();
    cotransport::lifecycle::clear_interrupt();
    assert_eq!(status, RunStatus::Interrupted(cotransport::lifecycle::SIGTERM));
    let s = sim.summary();
    assert_eq!((s.status, s.completed_steps, s.steps), ("interrupted", 300, 1_300));
    // Once cleared, a run goes on; a complete one ran all it was asked for.
    assert_eq!(sim.run(200).unwrap(), RunStatus::Complete);
    let s = sim.finish().unwrap();
    assert_eq!((s.completed_steps, s.steps), (500, 500));
}
