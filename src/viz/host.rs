//! The simulation a window shows: a headless [`Simulation`] owned by the window's app and
//! stepped a whole number of times per frame. The window never steps the physics any other
//! way, so what it shows is exactly what a headless run of the same steps computes.
//!
//! This file needs no rendering: the frame budget and the sampling are tested headless.

use crate::run::app::{SimError, Simulation};
use crate::scene::Scene;
use crate::sim::physics::LoadState;
use crate::sim::telemetry::{Recorder, Samples};
use std::path::PathBuf;

/// How many fixed steps a frame runs: real time elapsed times the speed, carried over in
/// fractions of a step, and never more than the frame's compute budget allows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepBudget {
    /// Simulated seconds per real second; `None`: as fast as the machine allows.
    pub speed: Option<f64>,
    /// Simulated time owed but not yet stepped, s.
    pub carry_s: f64,
}

impl StepBudget {
    /// Steps owed after `frame_s` real seconds of a simulation with step `dt`, and the
    /// carry left for the next frame. At most `max_steps` (the frame's compute budget).
    pub fn steps_for_frame(&mut self, frame_s: f64, dt: f64, max_steps: u64) -> u64 {
        match self.speed {
            None => max_steps,
            Some(speed) => {
                // A long stall (a dragged window) is not caught up: a quarter second at most.
                self.carry_s += speed * frame_s.min(0.25);
                let owed = (self.carry_s / dt).floor().max(0.0) as u64;
                let steps = owed.min(max_steps);
                self.carry_s -= steps as f64 * dt;
                if owed > max_steps {
                    // The machine cannot keep up: drop the debt rather than spiral.
                    self.carry_s = 0.0;
                }
                steps
            }
        }
    }
}

/// The window's simulation and what it has sampled.
pub struct SimHost {
    /// The running simulation (streaming its CSV rows to `stream_dir`).
    pub sim: Simulation,
    /// Where the scene came from (`None`: the embedded default).
    pub scene_path: Option<PathBuf>,
    /// The first failure, if the simulation stopped.
    pub failure: Option<SimError>,
    stream_dir: PathBuf,
}

impl SimHost {
    /// A fresh run of a scene, streaming its rows under a temporary directory.
    pub fn new(scene: &Scene, scene_path: Option<PathBuf>) -> Result<SimHost, crate::sim::telemetry::OutputError> {
        static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let run = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let stream_dir = std::env::temp_dir().join(format!("cotransport-window-{}-{run}", std::process::id()));
        crate::lifecycle::set_context(&scene.name);
        let mut sim = Simulation::with_output(scene, &stream_dir)?;
        crate::sim::experiment::component_mut::<Recorder>(sim.app.world_mut()).samples = Some(Samples::default());
        Ok(SimHost { sim, scene_path, failure: None, stream_dir })
    }

    /// A fresh run of the scene in `path` (`None`: the embedded default), or the one-line
    /// reason it cannot be run: a bad file, an invalid value, or a panic while building it
    /// (caught: the window goes on with the run it has).
    pub fn open(path: Option<PathBuf>) -> Result<SimHost, String> {
        let scene = match &path {
            Some(p) => Scene::load(p),
            None => Scene::from_ron_str(crate::scene::DEFAULT_SCENE_RON, crate::scene::DEFAULT_SCENE_NAME),
        }
        .map_err(|e| e.to_string())?;
        crate::lifecycle::set_panic_policy(crate::lifecycle::PanicPolicy::Record);
        let built = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| SimHost::new(&scene, path)));
        crate::lifecycle::set_panic_policy(crate::lifecycle::PanicPolicy::Exit);
        match built {
            Ok(host) => host.map_err(|e| e.to_string()),
            Err(_) => Err(crate::lifecycle::internal_error_line(
                &crate::lifecycle::take_panic_message().unwrap_or_else(|| "a panic".into()),
            )),
        }
    }

    /// Runs `n` steps (fewer if the simulation fails); telemetry samples the series at the
    /// record interval.
    pub fn advance(&mut self, n: u64) {
        if self.failure.is_some() {
            return;
        }
        for _ in 0..n {
            if let Err(e) = self.sim.step() {
                self.failure = Some(e);
                return;
            }
        }
    }

    /// The series sampled so far (each sample is the state at its time, as a recorded row).
    pub fn samples(&self) -> &Samples {
        crate::sim::experiment::component::<Recorder>(self.sim.world())
            .samples
            .as_ref()
            .expect("a window's run samples its series")
    }

    /// The load's current state.
    pub fn load(&mut self) -> LoadState {
        self.sim.load_state()
    }
}

impl Drop for SimHost {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.stream_dir);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budget_carries_fractions_and_caps() {
        let mut b = StepBudget { speed: Some(1.0), carry_s: 0.0 };
        // 60 frames of 1/60 s at 1 ms steps: 1000 steps in all, whatever the rounding.
        let total: u64 = (0..60).map(|_| b.steps_for_frame(1.0 / 60.0, 1e-3, 10_000)).sum();
        assert!((999..=1000).contains(&total), "{total}");
        let mut slow = StepBudget { speed: Some(0.1), carry_s: 0.0 };
        let total: u64 = (0..600).map(|_| slow.steps_for_frame(1.0 / 60.0, 1e-3, 10_000)).sum();
        assert!((999..=1000).contains(&total), "{total}");
        let mut capped = StepBudget { speed: Some(100.0), carry_s: 0.0 };
        assert_eq!(capped.steps_for_frame(0.1, 1e-3, 500), 500);
        assert_eq!(capped.carry_s, 0.0, "debt beyond the budget is dropped");
        let mut max = StepBudget { speed: None, carry_s: 0.0 };
        assert_eq!(max.steps_for_frame(0.001, 1e-3, 777), 777);
    }

    #[test]
    fn a_scene_that_cannot_be_run_is_a_message_not_a_panic() {
        let dir = std::env::temp_dir().join(format!("cotransport-host-open-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = [
            ("syntax.ron", "(name: \"x\", sim: (dt: 0.001,".to_string()),
            ("f32.ron", crate::scene::DEFAULT_SCENE_RON.replace("(1.1, -0.5)", "(3.4e39, -0.5)")),
        ];
        for (name, text) in bad {
            let path = dir.join(name);
            std::fs::write(&path, text).unwrap();
            let e = SimHost::open(Some(path.clone())).err().expect("an error");
            assert!(e.starts_with(&path.display().to_string()) && !e.contains('\n'), "{e}");
        }
        assert!(SimHost::open(Some(dir.join("missing.ron"))).err().unwrap().contains("cannot read scene"));
        assert!(SimHost::open(None).is_ok());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_sample_pairs_the_sliding_variables_and_the_load_of_one_time() {
        // The window's series and the recorded rows are the same observation: at every
        // sampled time the sliding variables are those of robots.csv's row at that time.
        let scene = Scene::embedded_default();
        let mut host = SimHost::new(&scene, None).unwrap();
        host.advance(300);
        let dir = std::env::temp_dir().join(format!("cotransport-host-samples-{}", std::process::id()));
        host.sim.snapshot(&dir).unwrap();
        let table = crate::tools::figures::read_csv(&dir.join("robots.csv")).unwrap();
        let (t, robot, s1) = (table.column("t").unwrap(), table.column("robot").unwrap(), table.column("s1").unwrap());
        let samples = host.samples();
        assert!(samples.t.len() >= 30, "{} samples", samples.t.len());
        for (k, &ts) in samples.t.iter().enumerate() {
            let row = (0..t.len()).find(|&r| (t[r] - ts).abs() < 1e-9 && robot[r] == 0.0).expect("a row at that time");
            // Rows carry 9 decimals.
            assert!((samples.s[0][k][0] - s1[row]).abs() < 1e-9, "t = {ts}: {} vs {}", samples.s[0][k][0], s1[row]);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn stepping_in_frame_sized_chunks_matches_stepping_one_by_one() {
        let scene = Scene::embedded_default();
        let mut host = SimHost::new(&scene, None).unwrap();
        let mut budget = StepBudget { speed: Some(3.7), carry_s: 0.0 };
        let mut frames = 0;
        while host.sim.steps() < 2_000 {
            // Frames of uneven length, as a real window has.
            let frame = [0.016, 0.033, 0.008, 0.05][frames % 4];
            let n = budget.steps_for_frame(frame, scene.sim.dt, 2_000 - host.sim.steps());
            host.advance(n);
            frames += 1;
        }
        let windowed = host.load();
        drop(host);
        let mut headless = Simulation::new(&scene);
        headless.run(2_000).unwrap();
        assert_eq!(windowed, headless.load_state(), "bit-identical after {frames} frames");
    }
}
