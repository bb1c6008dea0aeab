//! The window's app: plugins, the per-frame stepping, the visuals kept in step with the
//! simulation, the camera and the mouse and keyboard.

use super::draw::{self, Palette};
use super::host::{SimHost, StepBudget};
use super::panel;
use super::state::*;
use crate::scene::{ControllerSpec, DEFAULT_SCENE_NAME, Scene};
use crate::sim::control::{BroadcastCommand, TransportTarget};
use crate::sim::physics::{ExternalDisturbance, Load, LoadFrame};
use crate::sim::robot::{Actuator, ActuatorState, Attachment, BoundaryLayers, DiffDrive, Robot, RobotKinematics};
use bevy::asset::RenderAssetUsages;
use bevy::camera::{CameraOutputMode, visibility::RenderLayers};
use bevy::input::mouse::{MouseScrollUnit, MouseWheel};
use bevy::math::DVec2;
use bevy::mesh::{Indices, PrimitiveTopology};
use bevy::prelude::*;
use bevy::render::render_resource::BlendState;
use bevy::render::view::screenshot::{Screenshot, save_to_disk};
use bevy::window::{PrimaryWindow, WindowResolution};
use bevy_egui::{EguiGlobalSettings, EguiPlugin, EguiPrimaryContextPass, PrimaryEguiContext, input::EguiWantsInput};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Run the window for a few frames, save a screenshot and what it should show, and exit.
fn scenes_dir() -> PathBuf {
    let here = PathBuf::from("scenes");
    if here.is_dir() { here } else { Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes") }
}

fn scene_list(current: &Option<PathBuf>) -> (Vec<(String, Option<PathBuf>)>, usize) {
    let mut list = vec![(DEFAULT_SCENE_NAME.to_string(), None)];
    let mut files: Vec<PathBuf> = std::fs::read_dir(scenes_dir())
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "ron")).collect()
        })
        .unwrap_or_default();
    if let Some(p) = current
        && !files.iter().any(|f| f.canonicalize().ok() == p.canonicalize().ok())
    {
        files.push(p.clone());
    }
    files.sort();
    let mut selected = 0;
    for f in files {
        if current.as_ref().is_some_and(|p| p.canonicalize().ok() == f.canonicalize().ok()) {
            selected = list.len();
        }
        let label = f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        list.push((label, Some(f)));
    }
    (list, selected)
}

/// Opens the window and runs it until it is closed (or the smoke test ends).
pub fn run_window(options: WindowOptions) -> Result<(), String> {
    let host = SimHost::new(&options.scene, options.scene_path.clone()).map_err(|e| e.to_string())?;
    let (scenes, selected) = scene_list(&options.scene_path);
    let smoke = options.smoke.clone();
    let state = VizState {
        playing: true,
        step_once: false,
        budget: StepBudget { speed: Some(1.0), carry_s: 0.0 },
        speed_log10: 0.0,
        max_speed: false,
        follow: true,
        px_per_m: 150.0,
        center: Vec2::ZERO,
        trails: true,
        broadcast: Broadcast::of(&options.scene),
        last_command: None,
        scenes,
        selected,
        load_request: None,
        controller_request: None,
        applied_controller: options.scene.controller.clone(),
        drag: None,
        frame_s: 1.0 / 60.0,
        real_time_factor: 0.0,
        step_cost_s: 1e-5,
        status: String::new(),
        want_screenshot: false,
        want_csv: false,
        analysis: None,
        panel_px: 0.0,
        grid_m: 1.0,
        smoke,
        smoke_frames: 0,
        smoke_shot: None,
        frame_times: Vec::new(),
    };
    let mut app = App::new();
    app.add_plugins(DefaultPlugins.set(WindowPlugin {
        primary_window: Some(Window {
            title: format!("cotransport: {}", options.scene.name),
            resolution: WindowResolution::new(1280, 800),
            ..default()
        }),
        ..default()
    }))
    .add_plugins(EguiPlugin::default())
    .insert_resource(ClearColor(draw::BACKGROUND))
    .insert_resource(Palette::default())
    .insert_resource(state)
    .insert_non_send(Host(host))
    .add_systems(Startup, (spawn_camera, spawn_visuals))
    .add_systems(
        Update,
        (
            load_requested_scene,
            keyboard,
            mouse,
            drive,
            sync_visuals,
            follow_camera,
            draw::draw_world,
            save_requests,
            smoke_test,
        )
            .chain(),
    )
    .add_systems(EguiPrimaryContextPass, panel::panel);
    match app.run() {
        AppExit::Success => Ok(()),
        AppExit::Error(code) => Err(format!("the window exited with code {code}")),
    }
}

fn spawn_camera(mut commands: Commands, state: Res<VizState>, mut egui_settings: ResMut<EguiGlobalSettings>) {
    // The panel gets a camera of its own over the whole window, drawn after the world's
    // (which the panel then confines to the area left of it).
    egui_settings.auto_create_primary_context = false;
    commands.spawn((
        PrimaryEguiContext,
        Camera2d,
        RenderLayers::none(),
        Camera {
            order: 1,
            output_mode: CameraOutputMode::Write {
                blend_state: Some(BlendState::ALPHA_BLENDING),
                clear_color: ClearColorConfig::None,
            },
            clear_color: ClearColorConfig::Custom(Color::NONE),
            ..default()
        },
    ));
    commands.spawn((
        WorldCamera,
        Camera2d,
        Projection::Orthographic(OrthographicProjection {
            scale: 1.0 / state.px_per_m,
            ..OrthographicProjection::default_2d()
        }),
    ));
}

fn polygon_mesh(vertices: &[[f64; 2]]) -> Mesh {
    let positions: Vec<[f32; 3]> = vertices.iter().map(|&[x, y]| [x as f32, y as f32, 0.0]).collect();
    let n = positions.len() as u32;
    // A fan from the first vertex: exact for convex outlines, the paper's kind of load.
    let mut indices = Vec::new();
    for i in 1..n.saturating_sub(1) {
        indices.extend_from_slice(&[0, i, i + 1]);
    }
    let signed: f64 = (0..vertices.len())
        .map(|i| {
            let (a, b) = (vertices[i], vertices[(i + 1) % vertices.len()]);
            a[0] * b[1] - a[1] * b[0]
        })
        .sum();
    if signed < 0.0 {
        for t in indices.chunks_mut(3) {
            t.swap(1, 2);
        }
    }
    Mesh::new(PrimitiveTopology::TriangleList, RenderAssetUsages::default())
        .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, positions)
        .with_inserted_indices(Indices::U32(indices))
}

fn spawn_visuals(
    commands: Commands,
    host: NonSend<Host>,
    palette: Res<Palette>,
    meshes: ResMut<Assets<Mesh>>,
    materials: ResMut<Assets<ColorMaterial>>,
) {
    spawn_scene_visuals(commands, host.0.sim.scene(), &palette, meshes, materials);
}

fn spawn_scene_visuals(
    mut commands: Commands,
    scene: &Scene,
    palette: &Palette,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<ColorMaterial>>,
) {
    let outline = scene.load_polygon();
    commands.spawn((
        Visual,
        LoadFill,
        Mesh2d(meshes.add(polygon_mesh(&outline.vertices))),
        MeshMaterial2d(materials.add(ColorMaterial::from(draw::LOAD_FILL))),
        Transform::default(),
    ));
    let disc = meshes.add(Circle::new(1.0));
    commands.spawn((
        Visual,
        CgMarker,
        Mesh2d(disc.clone()),
        MeshMaterial2d(materials.add(ColorMaterial::from(draw::CG_COLOR))),
        Transform::from_xyz(0.0, 0.0, 3.0),
    ));
    for i in 0..scene.robots.len() {
        commands.spawn((
            Visual,
            RobotDot(i),
            Mesh2d(disc.clone()),
            MeshMaterial2d(materials.add(ColorMaterial::from(palette.robot(i)))),
            Transform::from_xyz(0.0, 0.0, 2.0),
        ));
    }
}

/// Loads a picked scene or resets the current one (a fresh run, same file).
#[allow(clippy::too_many_arguments)]
fn load_requested_scene(
    mut commands: Commands,
    mut host: NonSendMut<Host>,
    mut state: ResMut<VizState>,
    visuals: Query<Entity, With<Visual>>,
    palette: Res<Palette>,
    meshes: ResMut<Assets<Mesh>>,
    materials: ResMut<Assets<ColorMaterial>>,
    mut windows: Query<&mut Window, With<PrimaryWindow>>,
) {
    let switch = state.controller_request.take();
    let Some(index) = state.load_request.take().or(switch.as_ref().map(|_| state.selected)) else {
        return;
    };
    let (mut label, path) = state.scenes[index].clone();
    // A file that cannot be run: its one-line reason in the panel, and the current run goes on.
    let opened = match switch {
        // Another law on the same scene: a fresh run of it (validated as a file would be).
        Some(spec) => {
            let mut scene = host.0.sim.scene().clone();
            label = format!("{label} with {}", spec.key());
            scene.set_controller(spec);
            scene
                .reread(&label, None)
                .map_err(|e| e.to_string())
                .and_then(|s| SimHost::new(&s, host.0.scene_path.clone()).map_err(|e| e.to_string()))
        }
        None => SimHost::open(path),
    };
    match opened {
        Ok(h) => host.0 = h,
        Err(e) => {
            state.status = e;
            return;
        }
    }
    let scene = host.0.sim.scene().clone();
    for e in &visuals {
        commands.entity(e).despawn();
    }
    spawn_scene_visuals(commands, &scene, &palette, meshes, materials);
    state.selected = index;
    state.broadcast = Broadcast::of(&scene);
    state.applied_controller = scene.controller.clone();
    state.last_command = None;
    state.analysis = None;
    state.budget.carry_s = 0.0;
    state.status = format!("loaded {label}");
    if let Ok(mut w) = windows.single_mut() {
        w.title = format!("cotransport: {}", scene.name);
    }
}

fn keyboard(keys: Res<ButtonInput<KeyCode>>, wants: Res<EguiWantsInput>, mut state: ResMut<VizState>) {
    if wants.wants_keyboard_input() {
        return;
    }
    if keys.just_pressed(KeyCode::Space) {
        state.playing = !state.playing;
    }
    if keys.just_pressed(KeyCode::KeyN) || keys.just_pressed(KeyCode::Period) {
        state.playing = false;
        state.step_once = true;
    }
    if keys.just_pressed(KeyCode::KeyR) {
        state.load_request = Some(state.selected);
    }
    if keys.just_pressed(KeyCode::KeyF) {
        state.follow = !state.follow;
    }
    if keys.just_pressed(KeyCode::KeyP) || keys.just_pressed(KeyCode::F12) {
        state.want_screenshot = true;
    }
    if keys.just_pressed(KeyCode::KeyS) {
        state.want_csv = true;
    }
}

/// Zoom with the wheel; drag on empty space to pan, on the load to push it; click a robot
/// to fail or restore its actuator.
fn mouse(
    mut wheel: MessageReader<MouseWheel>,
    buttons: Res<ButtonInput<MouseButton>>,
    wants: Res<EguiWantsInput>,
    window: Single<&Window, With<PrimaryWindow>>,
    camera: Single<(&Camera, &GlobalTransform), With<WorldCamera>>,
    mut host: NonSendMut<Host>,
    mut state: ResMut<VizState>,
) {
    let over_panel = wants.wants_pointer_input() || wants.is_pointer_over_area();
    for w in wheel.read() {
        if over_panel {
            continue;
        }
        let lines = match w.unit {
            MouseScrollUnit::Line => w.y,
            MouseScrollUnit::Pixel => w.y / 40.0,
        };
        state.px_per_m = (state.px_per_m * 1.15f32.powf(lines)).clamp(2.0, 20_000.0);
    }
    let (camera, camera_transform) = *camera;
    let Some(cursor) = window.cursor_position().and_then(|c| camera.viewport_to_world_2d(camera_transform, c).ok())
    else {
        return;
    };
    let load = host.0.load();
    let world = host.0.sim.app.world_mut();
    if buttons.just_pressed(MouseButton::Left) && !over_panel {
        let px = state.px_per_m as f64;
        let mut robots = world.query::<(&Robot, &Attachment, &mut Actuator, Option<&RobotKinematics>)>();
        let hit = robots
            .iter_mut(world)
            .map(|(_, a, act, k)| {
                let p = k.map(|k| k.position).unwrap_or_else(|| load.body_point_to_world(a.in_body));
                ((p - cursor.as_dvec2()).length() * px, act)
            })
            .filter(|(d, _)| *d <= ROBOT_DOT_PX as f64 + 3.0)
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((_, mut actuator)) = hit {
            actuator.state = if actuator.working() { ActuatorState::Failed } else { ActuatorState::Working };
        } else {
            let in_load = DVec2::from_angle(-load.theta).rotate(cursor.as_dvec2() - load.position);
            let inside = host.0.sim.scene().load_polygon().contains([in_load.x, in_load.y], 0.0);
            let world = host.0.sim.app.world_mut();
            let frame = *world.query::<&LoadFrame>().single(world).expect("one load");
            state.drag = Some(if inside { Drag::Push(in_load + frame.cg_in_body) } else { Drag::Pan(cursor) });
        }
    }
    let world = host.0.sim.app.world_mut();
    match state.drag {
        Some(Drag::Pan(grab)) => {
            state.follow = false;
            let shift = grab - cursor;
            state.center += shift;
        }
        Some(Drag::Push(at_body)) => {
            let grab_world = load.body_point_to_world(at_body);
            let force = (cursor.as_dvec2() - grab_world) * PUSH_N_PER_M;
            for mut d in world.query_filtered::<&mut ExternalDisturbance, With<Load>>().iter_mut(world) {
                *d = ExternalDisturbance { force, at_body };
            }
        }
        None => {}
    }
    if buttons.just_released(MouseButton::Left) {
        if matches!(state.drag, Some(Drag::Push(_))) {
            for mut d in world.query_filtered::<&mut ExternalDisturbance, With<Load>>().iter_mut(world) {
                *d = ExternalDisturbance::default();
            }
        }
        state.drag = None;
    }
}

/// Broadcasts the panel's command (the simulation delivers it to every robot and measures
/// the run against it) and writes the gains into every robot when the panel changed them.
fn broadcast_to_robots(host: &mut SimHost, b: &Broadcast, applied: &mut ControllerSpec) {
    let world = host.sim.app.world_mut();
    let command = BroadcastCommand(TransportTarget { speed: b.speed, direction: b.direction_deg.to_radians() });
    if *crate::sim::experiment::component::<BroadcastCommand>(world) != command {
        *crate::sim::experiment::component_mut::<BroadcastCommand>(world) = command;
        // The panel broadcasts: to every robot.
        *crate::sim::experiment::component_mut::<crate::sim::control::Addressees>(world) =
            crate::sim::control::Addressees(None);
    }
    if *applied == b.controller || b.controller.variant() != applied.variant() {
        return;
    }
    // The same law with new gains: the law puts them into every robot that runs it.
    let law = b.controller.law();
    let layers = BoundaryLayers(law.band());
    for mut l in world.query::<&mut BoundaryLayers>().iter_mut(world) {
        if *l != layers {
            *l = layers;
        }
    }
    law.retune(world);
    *applied = b.controller.clone();
}

/// Steps the simulation by this frame's share of simulated time.
fn drive(mut host: NonSendMut<Host>, mut state: ResMut<VizState>, time: Res<Time<Real>>) {
    let frame_s = time.delta_secs_f64();
    state.frame_s = 0.9 * state.frame_s + 0.1 * frame_s;
    if state.smoke.is_some() {
        state.frame_times.push(frame_s);
    }
    // The command in force may have been changed by the run itself (a SetTarget event, the
    // supervisor): the panel then shows it, rather than sending its old values back.
    let current = crate::sim::experiment::component::<BroadcastCommand>(host.0.sim.world()).0;
    if state.last_command.is_some_and(|c| c != current) {
        state.broadcast.speed = current.speed;
        state.broadcast.direction_deg = crate::sim::telemetry::degrees(current.direction);
    }
    let broadcast = state.broadcast.clone();
    let mut applied = state.applied_controller.clone();
    broadcast_to_robots(&mut host.0, &broadcast, &mut applied);
    state.applied_controller = applied;
    state.last_command = Some(crate::sim::experiment::component::<BroadcastCommand>(host.0.sim.world()).0);
    let dt = host.0.sim.scene().sim.dt;
    let steps = if state.step_once {
        state.step_once = false;
        1
    } else if !state.playing || host.0.failure.is_some() {
        0
    } else if state.smoke.is_some() {
        // Smoke test: a fixed 1/60 s of simulated time a frame, whatever the frame rate.
        StepBudget { speed: Some(1.0), carry_s: 0.0 }.steps_for_frame(1.0 / 60.0 + 1e-9, dt, u64::MAX)
    } else {
        state.budget.speed = (!state.max_speed).then(|| 10f64.powf(state.speed_log10));
        // Leave the frame about 20 ms of stepping.
        let max_steps = ((0.02 / state.step_cost_s) as u64).max(1);
        state.budget.steps_for_frame(frame_s, dt, max_steps)
    };
    if steps == 0 {
        state.real_time_factor *= 0.9;
        return;
    }
    let start = Instant::now();
    host.0.advance(steps);
    let spent = start.elapsed().as_secs_f64();
    host.0.sim.add_wall_time(spent);
    state.step_cost_s = 0.8 * state.step_cost_s + 0.2 * (spent / steps as f64).max(1e-8);
    let rtf = steps as f64 * dt / frame_s.max(1e-6);
    state.real_time_factor = 0.9 * state.real_time_factor + 0.1 * rtf;
    if let Some(e) = &host.0.failure {
        state.status = e.to_string();
        state.playing = false;
    }
}

/// Puts the load's fill, its CG marker and the robots' dots where the simulation has them.
#[allow(clippy::type_complexity)]
fn sync_visuals(
    mut host: NonSendMut<Host>,
    state: Res<VizState>,
    palette: Res<Palette>,
    mut fill: Query<&mut Transform, (With<LoadFill>, Without<CgMarker>, Without<RobotDot>)>,
    mut cg: Query<&mut Transform, (With<CgMarker>, Without<LoadFill>, Without<RobotDot>)>,
    mut dots: Query<
        (&RobotDot, &mut Transform, &MeshMaterial2d<ColorMaterial>),
        (Without<LoadFill>, Without<CgMarker>),
    >,
    mut materials: ResMut<Assets<ColorMaterial>>,
) {
    let load = host.0.load();
    let px = 1.0 / state.px_per_m;
    for mut t in &mut fill {
        t.translation = load.position.as_vec2().extend(0.0);
        t.rotation = Quat::from_rotation_z(load.theta as f32);
    }
    for mut t in &mut cg {
        *t = Transform::from_translation(load.position.as_vec2().extend(3.0)).with_scale(Vec3::splat(CG_DOT_PX * px));
    }
    let world = host.0.sim.app.world_mut();
    let mut robots = world.query::<(&Robot, &Attachment, &Actuator, Option<(&RobotKinematics, &DiffDrive)>)>();
    // Point masses are dots of a fixed size on screen; differential-drive robots are discs
    // of their real size.
    let robots: Vec<(usize, DVec2, bool, f32)> = robots
        .iter(world)
        .map(|(r, a, act, dd)| match dd {
            Some((k, d)) => (r.index, k.position, act.working(), d.body_radius as f32),
            None => (r.index, load.body_point_to_world(a.in_body), act.working(), ROBOT_DOT_PX * px),
        })
        .collect();
    for (dot, mut t, material) in &mut dots {
        if let Some(&(_, p, enabled, radius)) = robots.iter().find(|r| r.0 == dot.0) {
            *t = Transform::from_translation(p.as_vec2().extend(2.0)).with_scale(Vec3::splat(radius));
            if let Some(mut m) = materials.get_mut(&material.0) {
                let color = if enabled { palette.robot(dot.0) } else { draw::DISABLED };
                if m.color != color {
                    m.color = color;
                }
            }
        }
    }
}

fn follow_camera(
    mut host: NonSendMut<Host>,
    mut state: ResMut<VizState>,
    camera: Single<(&mut Transform, &mut Projection), With<WorldCamera>>,
) {
    let (mut transform, mut projection) = camera.into_inner();
    if state.follow {
        state.center = host.0.load().position.as_vec2();
    }
    transform.translation = state.center.extend(transform.translation.z);
    if let Projection::Orthographic(o) = &mut *projection {
        o.scale = 1.0 / state.px_per_m;
    }
}

/// Screenshots and CSV files asked for from the panel or the keyboard.
fn save_requests(mut commands: Commands, mut host: NonSendMut<Host>, mut state: ResMut<VizState>) {
    if std::mem::take(&mut state.want_screenshot) {
        let path = PathBuf::from(format!(
            "cotransport-{}-t{:.3}.png",
            host.0.sim.scene().name,
            host.0.sim.steps() as f64 * host.0.sim.scene().sim.dt
        ));
        state.status = format!("screenshot: {}", path.display());
        commands.spawn(Screenshot::primary_window()).observe(save_to_disk(path));
    }
    if std::mem::take(&mut state.want_csv) {
        let dir = PathBuf::from(format!("cotransport-{}-step{}", host.0.sim.scene().name, host.0.sim.steps()));
        state.status = match host.0.sim.snapshot(&dir) {
            // The run's figures too, drawn from the files just written.
            Ok(_) => match crate::tools::figures::plot_dir(&dir, crate::tools::figures::Formats::default()) {
                Ok(files) => format!(
                    "saved {}/{{load.csv, robots.csv, events.csv, summary.json}} and {} figures in figures/",
                    dir.display(),
                    files.len()
                ),
                Err(e) => {
                    format!(
                        "saved {}/{{load.csv, robots.csv, events.csv, summary.json}}; figures failed: {e}",
                        dir.display()
                    )
                }
            },
            Err(e) => format!("save failed: {e}"),
        };
    }
}

/// The smoke test: play, shoot, describe what should be in the picture, exit.
fn smoke_test(
    mut commands: Commands,
    mut host: NonSendMut<Host>,
    mut state: ResMut<VizState>,
    camera: Single<(&Camera, &GlobalTransform), With<WorldCamera>>,
    window: Single<&Window, With<PrimaryWindow>>,
    palette: Res<Palette>,
    mut exit: MessageWriter<AppExit>,
) {
    let Some(smoke) = state.smoke.clone() else {
        return;
    };
    state.smoke_frames += 1;
    if state.smoke_frames < smoke.frames {
        return;
    }
    if state.smoke_frames == smoke.frames {
        state.playing = false;
        let shot = smoke.dir.join("window.png");
        let _ = std::fs::create_dir_all(&smoke.dir);
        let _ = std::fs::remove_file(&shot);
        commands.spawn(Screenshot::primary_window()).observe(save_to_disk(shot.clone()));
        state.smoke_shot = Some(shot);
        return;
    }
    let shot = state.smoke_shot.clone().expect("requested");
    let written = std::fs::metadata(&shot).map(|m| m.len() > 0).unwrap_or(false);
    if !written && state.smoke_frames < smoke.frames + 600 {
        return;
    }
    let (camera, camera_transform) = *camera;
    let scale = window.scale_factor();
    let to_px = |p: DVec2| {
        camera.world_to_viewport(camera_transform, p.as_vec2().extend(0.0)).map(|v| [v.x * scale, v.y * scale]).ok()
    };
    let load = host.0.load();
    let world = host.0.sim.app.world_mut();
    let mut q = world.query::<(&Robot, &Attachment, &Actuator)>();
    let mut robots: Vec<_> = q.iter(world).map(|(r, a, _)| (r.index, load.body_point_to_world(a.in_body))).collect();
    robots.sort_by_key(|r| r.0);
    let srgb = |c: Color| {
        let s = c.to_srgba();
        [(s.red * 255.0).round() as u8, (s.green * 255.0).round() as u8, (s.blue * 255.0).round() as u8]
    };
    let times = &state.frame_times;
    let report = serde_json::json!({
        "screenshot_written": written,
        "steps": host.0.sim.steps(),
        "scene": host.0.sim.scene().name,
        "load": { "x": load.position.x, "y": load.position.y, "theta": load.theta },
        "load_px": to_px(load.position),
        "cg_color": srgb(draw::CG_COLOR),
        "robots_px": robots.iter().map(|r| to_px(r.1)).collect::<Vec<_>>(),
        "robot_colors": robots.iter().map(|r| srgb(palette.robot(r.0))).collect::<Vec<_>>(),
        "background": srgb(draw::BACKGROUND),
        "window_px": [window.physical_width(), window.physical_height()],
        "panel_px": state.panel_px,
        "frames": times.len(),
        "mean_frame_ms": if times.is_empty() { 0.0 } else { 1e3 * times.iter().sum::<f64>() / times.len() as f64 },
    });
    let _ = std::fs::write(smoke.dir.join("smoke.json"), serde_json::to_string_pretty(&report).unwrap_or_default());
    exit.write(if written { AppExit::Success } else { AppExit::from_code(3) });
}
