//! The window's state: what the user asked for (the broadcast target and gains, a drag on the
//! load, the camera), the hosted run, and the marker components of what is drawn. The
//! window's systems, the drawing and the panel all read it; it reads none of them.

use super::host::{SimHost, StepBudget};
use crate::scene::{ControllerSpec, Scene};
use bevy::math::DVec2;
use bevy::prelude::*;
use std::path::PathBuf;

#[derive(Debug, Clone)]
pub struct SmokeTest {
    /// Where `window.png` and `smoke.json` go.
    pub dir: PathBuf,
    /// Frames to play before the screenshot (each advances 1/60 s of simulated time).
    pub frames: u32,
}

/// What the window starts with.
#[derive(Debug, Clone)]
pub struct WindowOptions {
    /// The scene, and the file it came from (`None`: the embedded default).
    pub scene: Scene,
    /// Its file.
    pub scene_path: Option<PathBuf>,
    /// Smoke-test mode.
    pub smoke: Option<SmokeTest>,
}

/// The broadcast command and gains as the panel edits them (degrees for the direction).
#[derive(Debug, Clone, PartialEq)]
pub struct Broadcast {
    /// m/s
    pub speed: f64,
    /// deg
    pub direction_deg: f64,
    /// The controller and gains every robot runs.
    pub controller: ControllerSpec,
}

impl Broadcast {
    pub(super) fn of(scene: &Scene) -> Broadcast {
        Broadcast {
            speed: scene.target.speed,
            direction_deg: scene.target.direction_deg,
            controller: scene.controller.clone(),
        }
    }
}

/// A mouse drag in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drag {
    /// Panning the view from this world point.
    Pan(Vec2),
    /// Pushing the load at this point of its body frame, m.
    Push(DVec2),
}

/// The window's state.
#[derive(Resource)]
pub struct VizState {
    /// Stepping or paused.
    pub playing: bool,
    /// Run one step on the next frame (while paused).
    pub step_once: bool,
    /// Speed and carried time.
    pub budget: StepBudget,
    /// Slider value: log10 of the speed.
    pub speed_log10: f64,
    /// As fast as the machine allows.
    pub max_speed: bool,
    /// The camera follows the load.
    pub follow: bool,
    /// Zoom, pixels per metre.
    pub px_per_m: f32,
    /// View centre when not following, world, m.
    pub center: Vec2,
    /// Draw trails.
    pub trails: bool,
    /// The broadcast being edited; written to every robot when it changes.
    pub broadcast: Broadcast,
    /// The command in force after the last frame (to see the run change it).
    pub last_command: Option<crate::sim::control::TransportTarget>,
    /// Scenes to pick from: label and file (`None`: the embedded default).
    pub scenes: Vec<(String, Option<PathBuf>)>,
    /// Index into `scenes` of the running one.
    pub selected: usize,
    /// A scene to load on the next frame (picked, or a reset).
    pub load_request: Option<usize>,
    /// Restart the run with this controller (the panel's picker).
    pub controller_request: Option<ControllerSpec>,
    /// The controller and gains the robots run now.
    pub applied_controller: ControllerSpec,
    /// The current drag.
    pub drag: Option<Drag>,
    /// Last frame's duration, s (smoothed).
    pub frame_s: f64,
    /// Simulated seconds per real second (smoothed).
    pub real_time_factor: f64,
    /// Cost of one step, s (smoothed), to size the frame's compute budget.
    pub step_cost_s: f64,
    /// Status line (saved files, errors).
    pub status: String,
    /// Ask for a screenshot / a CSV save on the next frame.
    pub want_screenshot: bool,
    /// Ask for the CSV files.
    pub want_csv: bool,
    /// The last stability analysis (Sec. V) of the scene with the broadcast's gains, as lines.
    pub analysis: Option<Vec<String>>,
    /// Width of the side panel, physical px.
    pub panel_px: f32,
    /// Spacing of the grid and length of the scale bar, m.
    pub grid_m: f32,
    /// The smoke test in progress, if one.
    pub smoke: Option<SmokeTest>,
    /// Frames played so far by the smoke test.
    pub smoke_frames: u32,
    /// The smoke test's screenshot, once asked for.
    pub smoke_shot: Option<PathBuf>,
    /// Wall-clock frame times, s (the smoke test's report).
    pub frame_times: Vec<f64>,
}

/// The simulation, owned by the window's main thread.
pub struct Host(pub SimHost);

/// The camera that shows the world (the panel has its own).
#[derive(Component)]
pub struct WorldCamera;

/// Marks the visuals of the current scene (respawned on reset).
#[derive(Component)]
pub struct Visual;

/// The load's filled outline.
#[derive(Component)]
pub struct LoadFill;

/// The marker of the load's CG.
#[derive(Component)]
pub struct CgMarker;

/// A robot's dot.
#[derive(Component)]
pub struct RobotDot(pub usize);

/// Radius of a robot's dot and of the CG marker on screen, px.
pub const ROBOT_DOT_PX: f32 = 7.0;
/// Radius of the CG marker, px.
pub const CG_DOT_PX: f32 = 5.0;
/// Newtons per metre of drag when pushing the load.
pub const PUSH_N_PER_M: f64 = 0.5;
