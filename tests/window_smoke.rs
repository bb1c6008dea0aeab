//! The window's smoke test: needs a display, so it is ignored by default and run by CI under
//! Xvfb with Mesa's software Vulkan (`xvfb-run cargo test --release --test window_smoke --
//! --ignored`). It plays the default scene in a real window, takes a screenshot, and checks
//! that the load and every robot are drawn where the simulation says they are, that the
//! panel is there, and that the window's run is bit-identical to a headless run of as many
//! steps.

mod common;

use cotransport::run::app::Simulation;
use cotransport::scene::Scene;
use std::process::Command;

/// A decoded screenshot.
struct Picture {
    data: Vec<u8>,
    width: usize,
    height: usize,
    channels: usize,
}

impl Picture {
    fn load(path: &std::path::Path) -> Picture {
        let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut data = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut data).unwrap();
        Picture { data, width: info.width as usize, height: info.height as usize, channels: info.color_type.samples() }
    }

    fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = (y * self.width + x) * self.channels;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Whether some pixel within `r` of `at` is within `tol` (per channel) of `color`.
    fn near(&self, at: [f64; 2], r: i64, color: [u8; 3], tol: i32) -> bool {
        let (cx, cy) = (at[0].round() as i64, at[1].round() as i64);
        (-r..=r).any(|dy| {
            (-r..=r).any(|dx| {
                let (x, y) = (cx + dx, cy + dy);
                x >= 0
                    && y >= 0
                    && (x as usize) < self.width
                    && (y as usize) < self.height
                    && distance(self.pixel(x as usize, y as usize), color) <= tol
            })
        })
    }
}

fn distance(a: [u8; 3], b: [u8; 3]) -> i32 {
    (0..3).map(|k| (a[k] as i32 - b[k] as i32).abs()).max().unwrap()
}

#[test]
#[ignore = "needs a display: CI runs it under xvfb-run"]
fn window_draws_the_simulation_and_matches_headless() {
    let dir = common::temp_dir("window-smoke");
    let out = Command::new(env!("CARGO_BIN_EXE_cotransport"))
        .args(["--window-smoke", dir.to_str().unwrap(), "--smoke-frames", "120"])
        .output()
        .expect("the binary runs");
    assert!(out.status.success(), "window exited with {:?}: {}", out.status, String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("smoke.json")).unwrap()).unwrap();
    assert_eq!(report["screenshot_written"], true);
    println!("smoke report: {report:#}");

    // The picture.
    let img = Picture::load(&dir.join("window.png"));
    let (w, h) = (img.width, img.height);
    let c3 = |v: &serde_json::Value| -> [u8; 3] { [0, 1, 2].map(|k| v[k].as_u64().unwrap() as u8) };
    let xy = |v: &serde_json::Value| -> [f64; 2] { [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()] };
    assert_eq!(
        [w as u64, h as u64],
        [report["window_px"][0].as_u64().unwrap(), report["window_px"][1].as_u64().unwrap()]
    );

    let cg = xy(&report["load_px"]);
    assert!(img.near(cg, 2, c3(&report["cg_color"]), 40), "load CG marker at {cg:?}");
    let robots = report["robots_px"].as_array().unwrap();
    assert_eq!(robots.len(), 5);
    for (i, p) in robots.iter().enumerate() {
        let color = c3(&report["robot_colors"][i]);
        let p = xy(p);
        assert!(img.near(p, 3, color, 40), "robot {i} drawn at {p:?} in {color:?}");
    }
    // Background where nothing is drawn (top-left corner of the view).
    assert!(img.near([6.0, 6.0], 3, c3(&report["background"]), 25), "background at the corner");
    // The panel: a dark strip on the right, where the world's background is light.
    let panel = report["panel_px"].as_f64().unwrap();
    assert!(panel > 200.0, "panel width {panel}");
    let x = w - (panel / 2.0) as usize;
    let dark = (h / 4..3 * h / 4).filter(|&y| img.pixel(x, y).iter().all(|&c| c < 90)).count();
    assert!(dark > h / 4, "the panel's column is mostly dark ({dark} of {} px)", h / 2);

    // The window's simulation is the headless one.
    let steps = report["steps"].as_u64().unwrap();
    assert!(steps >= 1900, "120 frames of 1/60 s: {steps} steps");
    let mut sim = Simulation::new(&Scene::embedded_default());
    sim.run(steps).unwrap();
    let s = sim.load_state();
    assert_eq!(report["load"]["x"].as_f64().unwrap(), s.position.x);
    assert_eq!(report["load"]["y"].as_f64().unwrap(), s.position.y);
    assert_eq!(report["load"]["theta"].as_f64().unwrap(), s.theta);
    std::fs::copy(dir.join("window.png"), std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("window.png"))
        .unwrap();
}
