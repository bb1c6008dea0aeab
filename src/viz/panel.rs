//! The side panel: scenes, playback, the broadcast command and gains, the robots'
//! actuators, live plots, saving, and the frame time and real-time factor.

use super::draw::Palette;
use super::state::{Host, VizState, WorldCamera};
use crate::scene::ControllerSpec;
use crate::sim::robot::{Actuator, ActuatorState, Robot};
use crate::sim::sensors::NoisySensors;
use bevy::camera::Viewport;
use bevy::prelude::*;
use bevy::window::PrimaryWindow;
use bevy_egui::{EguiContexts, egui};
use egui_plot::{HLine, Legend, Line, Plot, PlotPoints, VLine};

/// Width of the panel, logical px.
pub const PANEL_WIDTH: f32 = 360.0;

fn color32(c: Color) -> egui::Color32 {
    let s = c.to_srgba();
    egui::Color32::from_rgb((s.red * 255.0) as u8, (s.green * 255.0) as u8, (s.blue * 255.0) as u8)
}

/// Draws the panel and keeps the world's camera out from under it.
pub fn panel(
    mut contexts: EguiContexts,
    mut host: NonSendMut<Host>,
    mut state: ResMut<VizState>,
    palette: Res<Palette>,
    mut camera: Single<&mut Camera, With<WorldCamera>>,
    window: Single<&Window, With<PrimaryWindow>>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let mut root = egui::Ui::new(
        ctx.clone(),
        "viewport".into(),
        egui::UiBuilder::new().layer_id(egui::LayerId::background()).max_rect(ctx.viewport_rect()),
    );
    let width = egui::Panel::right("cotransport_panel")
        .resizable(false)
        .exact_size(PANEL_WIDTH)
        .show(&mut root, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| contents(ui, &mut host.0, &mut state, &palette));
        })
        .response
        .rect
        .width();
    let panel_px = width * window.scale_factor();
    state.panel_px = panel_px;
    let size =
        UVec2::new(window.physical_width().saturating_sub(panel_px as u32).max(1), window.physical_height().max(1));
    camera.viewport = Some(Viewport { physical_position: UVec2::ZERO, physical_size: size, ..default() });
    Ok(())
}

fn contents(ui: &mut egui::Ui, host: &mut super::host::SimHost, state: &mut VizState, palette: &Palette) {
    let scene = host.sim.scene().clone();
    ui.heading("cotransport");
    ui.label(egui::RichText::new(&scene.description).small());
    let mut picked = state.selected;
    egui::ComboBox::from_label("scene").selected_text(state.scenes[state.selected].0.clone()).show_ui(ui, |ui| {
        for (i, (label, _)) in state.scenes.iter().enumerate() {
            ui.selectable_value(&mut picked, i, label);
        }
    });
    if picked != state.selected {
        state.load_request = Some(picked);
    }
    ui.horizontal(|ui| {
        if ui.button(if state.playing { "⏸ pause" } else { "▶ play" }).clicked() {
            state.playing = !state.playing;
        }
        if ui.button("step").clicked() {
            state.playing = false;
            state.step_once = true;
        }
        if ui.button("reset").clicked() {
            state.load_request = Some(state.selected);
        }
    });
    ui.horizontal(|ui| {
        ui.add_enabled(!state.max_speed, egui::Slider::new(&mut state.speed_log10, -1.0..=2.0).text("log10 speed"));
        ui.checkbox(&mut state.max_speed, "max");
    });
    ui.horizontal(|ui| {
        ui.checkbox(&mut state.follow, "follow load (F)");
        ui.checkbox(&mut state.trails, "trails");
    });
    let t = host.sim.steps() as f64 * scene.sim.dt;
    let speed = if state.max_speed { "max".to_string() } else { format!("x{:.2}", 10f64.powf(state.speed_log10)) };
    ui.monospace(format!("t = {t:.3} s   step {}   speed {speed}", host.sim.steps()));
    ui.monospace(format!("grid and scale bar (bottom left): {} m", state.grid_m));
    ui.monospace(format!(
        "frame {:.1} ms   real-time factor {:.1}x   {:.1} µs/step",
        state.frame_s * 1e3,
        state.real_time_factor,
        state.step_cost_s * 1e6
    ));

    ui.separator();
    ui.label("Broadcast command (every robot):");
    if let Some(spec) = broadcast_editor(ui, &mut state.broadcast, &scene) {
        state.controller_request = Some(spec);
    }
    analysis(ui, host, state);
    if scene.sensors.is_some() {
        let world = host.sim.app.world_mut();
        let mut q = world.query::<&mut NoisySensors>();
        let mut noise = q.iter(world).any(|n| n.suite.spec.noise);
        if ui.checkbox(&mut noise, "sensor noise (orange: each robot's estimated heading)").changed() {
            for mut n in q.iter_mut(world) {
                n.suite.spec.noise = noise;
            }
        }
    } else {
        ui.label(egui::RichText::new("Sensors: ideal in this scene (no noise to switch)").small());
    }

    ui.separator();
    ui.label("Actuators (click a robot in the view, or here); drag the load to push it:");
    let world = host.sim.app.world_mut();
    let mut robots: Vec<(usize, bool)> =
        world.query::<(&Robot, &Actuator)>().iter(world).map(|(r, a)| (r.index, a.working())).collect();
    robots.sort();
    let mut toggled = None;
    ui.horizontal_wrapped(|ui| {
        for &(i, enabled) in robots.iter().take(60) {
            let mut on = enabled;
            let text = egui::RichText::new(format!("{i}")).color(color32(palette.robot(i)));
            if ui.checkbox(&mut on, text).changed() {
                toggled = Some(i);
            }
        }
        if robots.len() > 60 {
            ui.label(format!("… {} more", robots.len() - 60));
        }
    });
    if let Some(i) = toggled {
        for (r, mut a) in world.query::<(&Robot, &mut Actuator)>().iter_mut(world) {
            if r.index == i {
                a.state = if a.working() { ActuatorState::Failed } else { ActuatorState::Working };
            }
        }
    }

    ui.separator();
    timeline(ui, host);
    plots(ui, host, state, palette);

    ui.separator();
    ui.horizontal(|ui| {
        if ui.button("screenshot (P)").clicked() {
            state.want_screenshot = true;
        }
        if ui.button("save CSV (S)").clicked() {
            state.want_csv = true;
        }
    });
    if !state.status.is_empty() {
        ui.label(egui::RichText::new(&state.status).small());
    }
}

/// The broadcast command and the gains, editable, and a controller picker. The scene's values
/// are shown as they are (no range clamps what is not edited); a drag or an entry stays in the
/// values validation accepts (`v_des >= 0`, each gain within its law's declared bound).
/// Returns the law picked, if another was (the window restarts the run with it).
pub(super) fn broadcast_editor(
    ui: &mut egui::Ui,
    b: &mut super::state::Broadcast,
    scene: &crate::scene::Scene,
) -> Option<ControllerSpec> {
    use crate::sim::control::Bound;
    fn value(v: &mut f64, step: f64, lo: f64, hi: f64) -> egui::DragValue<'_> {
        egui::DragValue::new(v).speed(step).range(lo..=hi).clamp_existing_to_range(false)
    }
    let mut picked = None;
    let current = b.controller.key();
    let kind = scene.robot_kind();
    egui::ComboBox::from_label("controller").selected_text(current.clone()).show_ui(ui, |ui| {
        for key in crate::sim::control::registry::known_keys(&scene.custom_laws) {
            let Ok(spec) = ControllerSpec::for_key(&key, scene) else { continue };
            if spec.law().kind() != kind {
                continue;
            }
            if ui.selectable_label(key == current, &key).clicked() && key != current {
                picked = Some(spec);
            }
        }
    });
    egui::Grid::new("broadcast").num_columns(4).show(ui, |ui| {
        ui.label("v_des m/s");
        ui.add(value(&mut b.speed, 0.005, 0.0, f64::INFINITY));
        ui.label("phi °");
        ui.add(egui::DragValue::new(&mut b.direction_deg).speed(1.0));
        ui.end_row();
        // The law's own numbers, as it declares them, two a row.
        for (i, p) in b.controller.law().params().into_iter().enumerate() {
            let (lo, hi) = match p.bound {
                Bound::Positive(lo, hi) | Bound::NonNegative(lo, hi) | Bound::Within(lo, hi) => (lo, hi),
            };
            let mut v = p.value;
            let step = if v != 0.0 { v.abs() * 0.01 } else { 1e-3 };
            ui.label(format!("{} {}", p.path, p.unit));
            if ui.add(value(&mut v, step, lo, hi)).changed()
                && let Ok(spec) = b.controller.with_param(&p.path, v)
            {
                b.controller = spec;
            }
            if i % 2 == 1 {
                ui.end_row();
            }
        }
        ui.end_row();
    });
    picked
}

/// The stability analysis of Sec. V for the scene with the broadcast's target and gains, on
/// demand (it costs milliseconds for small teams, about a second for 200 robots).
fn analysis(ui: &mut egui::Ui, host: &super::host::SimHost, state: &mut VizState) {
    egui::CollapsingHeader::new("Stability analysis (Sec. V)").show(ui, |ui| {
        if host.sim.scene().robot_kind() != crate::scene::RobotKind::PointMass {
            ui.label(egui::RichText::new("covers point-mass teams only").small());
            return;
        }
        if ui.button("analyze with these gains").clicked() {
            let mut scene = host.sim.scene().clone();
            scene.target.speed = state.broadcast.speed;
            scene.target.direction_deg = state.broadcast.direction_deg;
            scene.controller = state.broadcast.controller.clone();
            state.analysis = Some(match crate::tools::analysis::analyze(&scene, &Default::default()) {
                Ok(a) => {
                    let v = &a.verdict;
                    let mut lines = vec![
                        format!(
                            "{}: margin (I-E)k-rho = ({:.3}, {:.3}) N",
                            if v.gains_meet_bounds { "certified" } else { "NOT certified" },
                            v.achieved_margin_n[0],
                            v.achieved_margin_n[1]
                        ),
                        format!("effective gains ({:.4}, {:.4}) N", v.effective_gains_n[0], v.effective_gains_n[1]),
                        format!("|omega| <= {:.3} rad/s (40); g0 = {:.4} 1/kg", a.omega_bound.bound_rad_s, a.g0_per_kg),
                        format!("rho = ({:.4}, {:.4}) N (44)", a.h_bounds.rho_n[0], a.h_bounds.rho_n[1]),
                        format!("E = [{:.3} {:.3}; {:.3} {:.3}]", a.e[0][0], a.e[0][1], a.e[1][0], a.e[1][1]),
                    ];
                    lines.push(match a.minimal_gains_n {
                        Some(k) => format!("minimal gains (51): ({:.4}, {:.4}) N", k[0], k[1]),
                        None => "I - E is not an M-matrix: no gains".into(),
                    });
                    lines.push("full report: cotransport analyze --scene FILE".into());
                    lines
                }
                Err(e) => vec![e.to_string()],
            });
        }
        for line in state.analysis.iter().flatten() {
            ui.label(egui::RichText::new(line).small());
        }
    });
}

/// The scene's timeline: every event with its time, what has happened and what comes next;
/// and the supervisor's latest broadcast.
fn timeline(ui: &mut egui::Ui, host: &super::host::SimHost) {
    let scene = host.sim.scene();
    let world = host.sim.world();
    if !scene.events.is_empty() {
        let timeline = crate::sim::experiment::component::<crate::sim::events::Timeline>(world);
        ui.label("Timeline (the scene's events):");
        for (k, (step, _, e)) in timeline.events.iter().enumerate() {
            let mark = if k < timeline.next {
                "done"
            } else if k == timeline.next {
                "next"
            } else {
                ""
            };
            let robot = e.event.robot().map(|r| format!(" robot {r}")).unwrap_or_default();
            let t = *step as f64 * scene.sim.dt;
            let line = format!("{t:>7.3} s  {:<12}{robot}: {}  {mark}", e.event.name(), e.event.details());
            ui.label(egui::RichText::new(line).small().monospace());
        }
    }
    let mut q = world.try_query::<&crate::sim::supervisor::Supervisor>();
    if let Some(sup) = q.as_mut().and_then(|q| q.iter(world).next()) {
        let line = match sup.last {
            Some((t, c)) => format!(
                "Supervisor: at {t:.2} s broadcast {:.3} m/s along {:.1} deg; waypoint {} of {}",
                c.speed,
                c.direction.to_degrees(),
                (sup.current + 1).min(sup.points.len()),
                sup.points.len()
            ),
            None => "Supervisor: no broadcast yet".into(),
        };
        ui.label(egui::RichText::new(line).small());
    }
}

/// The event times of the scene, s (for the plots' vertical lines).
fn event_times(host: &super::host::SimHost) -> Vec<(f64, String)> {
    let scene = host.sim.scene();
    let timeline = crate::sim::experiment::component::<crate::sim::events::Timeline>(host.sim.world());
    timeline.events.iter().map(|(step, _, e)| (*step as f64 * scene.sim.dt, e.event.name().to_string())).collect()
}

fn plots(ui: &mut egui::Ui, host: &super::host::SimHost, state: &VizState, palette: &Palette) {
    let s = host.samples();
    let events = event_times(host);
    let marks = |p: &mut egui_plot::PlotUi| {
        for (t, name) in &events {
            p.vline(VLine::new(name.clone(), *t).color(egui::Color32::DARK_GRAY));
        }
    };
    let eps = state.broadcast.controller.boundary_layers();
    // At most ~1000 points a line, and at most 20 robots' lines, to keep frames short.
    let stride = (s.t.len() / 1000).max(1);
    let names = state.broadcast.controller.law().variables().map(|(n, unit)| format!("{n} ({unit})"));
    for (k, name) in names.iter().enumerate() {
        ui.label(name);
        Plot::new(format!("s{k}")).height(110.0).include_y(eps[k] * 1.5).include_y(-eps[k] * 1.5).show(ui, |p| {
            for (i, series) in s.s.iter().enumerate().take(20) {
                let pts: PlotPoints = s.t.iter().zip(series).step_by(stride).map(|(t, v)| [*t, v[k]]).collect();
                p.line(Line::new(format!("robot {i}"), pts).color(color32(palette.robot(i))));
            }
            p.hline(HLine::new("+eps", eps[k]).color(egui::Color32::GRAY));
            p.hline(HLine::new("-eps", -eps[k]).color(egui::Color32::GRAY));
            marks(p);
        });
    }
    let line = |v: &Vec<f64>| -> PlotPoints { s.t.iter().zip(v).step_by(stride).map(|(t, y)| [*t, *y]).collect() };
    ui.label("load speed (m/s) and v_des");
    Plot::new("speed").height(90.0).include_y(0.0).show(ui, |p| {
        p.line(Line::new("speed", line(&s.speed)));
        p.hline(HLine::new("v_des", state.broadcast.speed).color(egui::Color32::RED));
        marks(p);
    });
    ui.label("load heading (°) and phi");
    Plot::new("heading").height(90.0).show(ui, |p| {
        p.line(Line::new("heading", line(&s.heading_deg)));
        // The samples are headings in (-180, 180]: phi is drawn there too, whatever its turns.
        let phi = crate::sim::physics::wrap_angle(state.broadcast.direction_deg.to_radians()).to_degrees();
        p.hline(HLine::new("phi", phi).color(egui::Color32::RED));
        marks(p);
    });
    ui.label("lateral drift from the desired path (m)");
    Plot::new("drift").height(90.0).legend(Legend::default()).show(ui, |p| {
        p.line(Line::new("drift", line(&s.drift)));
        marks(p);
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::viz::state::Broadcast;

    #[test]
    fn the_editor_shows_the_scenes_values_as_they_are() {
        // Values beyond any range the panel once had: 5 m/s, 720 deg, gains of 500, layers of
        // 1e-7. Drawing the editor (no input) must leave every one of them as it is.
        for controller in [
            ControllerSpec::SlidingMode(crate::sim::control::SlidingModeGains {
                k1: 500.0,
                k2: 250.0,
                eps1: 1e-7,
                eps2: 2e-7,
            }),
            ControllerSpec::HeadingSpeed(crate::sim::control::HeadingSpeedGains {
                k_h: 500.0,
                k_v: 300.0,
                eps_h: 1e-7,
                eps_v: 3e-7,
                accel_limit: None,
            }),
        ] {
            let scene =
                if matches!(controller, ControllerSpec::SlidingMode(crate::sim::control::SlidingModeGains { .. })) {
                    crate::scene::Scene::embedded_default()
                } else {
                    crate::scene::Scene::from_ron_str(include_str!("../../scenes/paper_pheeno.ron"), "paper_pheeno")
                        .unwrap()
                };
            let before = Broadcast { speed: 5.0, direction_deg: 720.0, controller };
            let mut shown = before.clone();
            let ctx = egui::Context::default();
            ctx.set_fonts(egui::FontDefinitions::empty());
            for _ in 0..2 {
                let output = ctx.run_ui(Default::default(), |ui| {
                    assert!(broadcast_editor(ui, &mut shown, &scene).is_none());
                });
                output.drop_without_applying_deltas();
            }
            assert_eq!(shown, before);
        }
    }
}
