//! Figures drawn from a run's files, and parameter sweeps: rows, shards, merge, resume after
//! a kill.

mod common;

use common::{bin, run};

use cotransport::run::app::Simulation;
use cotransport::tools::figures::{Formats, plot_dir, robot_colour};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

fn scene_path(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name).display().to_string()
}

/// A PNG's size and RGB pixels.
fn pixels(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let px = buf[..info.buffer_size()].chunks(channels).map(|c| [c[0], c[1], c[2]]).collect();
    (info.width, info.height, px)
}

fn count(px: &[[u8; 3]], rgb: [u8; 3], tolerance: u8) -> usize {
    px.iter().filter(|p| p.iter().zip(&rgb).all(|(a, b)| a.abs_diff(*b) <= tolerance)).count()
}

fn rgb(i: usize) -> [u8; 3] {
    let c = robot_colour(i);
    [c.0, c.1, c.2]
}

fn check_run_figures(dir: &Path, robots: usize, sliding_label: &str) {
    let written = plot_dir(dir, Formats::default()).unwrap();
    let fig = dir.join("figures");
    let mut names: Vec<String> = written.iter().map(|p| p.file_name().unwrap().to_string_lossy().into()).collect();
    names.sort();
    assert_eq!(
        names,
        [
            "grip_forces.png",
            "grip_forces.svg",
            "rotation_drift.png",
            "rotation_drift.svg",
            "sliding.png",
            "sliding.svg",
            "trajectories.png",
            "trajectories.svg"
        ]
    );
    // One colour per robot, the same in both figures that draw robots.
    for name in ["trajectories.png", "sliding.png"] {
        let (w, h, px) = pixels(&fig.join(name));
        assert_eq!((w, h), (1000, 800), "{name}");
        for i in 0..robots {
            let n = count(&px, rgb(i), 0);
            assert!(n > 100, "{name}: robot {i}'s colour covers {n} pixels");
        }
        let white = count(&px, [255, 255, 255], 0);
        assert!(white > px.len() / 3 && white < px.len(), "{name}: background and ink");
    }
    // The load's path is drawn in black; the rotation and drift lines too.
    let (_, _, px) = pixels(&fig.join("rotation_drift.png"));
    assert!(count(&px, [200, 30, 30], 0) > 500, "the drift line is drawn");
    for (name, labels) in [
        ("trajectories.svg", vec!["x (m)", "y (m)", "load CG", "desired path"]),
        ("sliding.svg", vec!["t (s)", sliding_label]),
        ("rotation_drift.svg", vec!["rotation (rad)", "drift ("]),
    ] {
        let svg = std::fs::read_to_string(fig.join(name)).unwrap();
        for label in labels {
            assert!(svg.contains(label), "{name} lacks {label:?}");
        }
        assert!(svg.matches("<polyline").count() >= robots, "{name}: a line per robot");
    }
    // Nothing half-written is left behind.
    for entry in std::fs::read_dir(&fig).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains("partial"), "{name}");
    }
}

#[test]
fn a_short_run_produces_every_figure() {
    for (scene, steps, label) in [("paper_point_mass.ron", 3000, "s1 (m/s)"), ("paper_pheeno.ron", 2000, "s_h (rad)")] {
        let scene = common::scene(scene);
        let dir = common::temp_dir("figures");
        let mut sim = Simulation::with_output(&scene, &dir).unwrap();
        sim.run(steps).unwrap();
        sim.finish().unwrap();
        check_run_figures(&dir, scene.robots.len(), label);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn a_snapshot_mid_run_is_plotted_as_the_window_does_on_save() {
    let scene = common::scene("square_4.ron");
    let (run_dir, snap) = (common::temp_dir("snap-run"), common::temp_dir("snap"));
    let mut sim = Simulation::with_output(&scene, &run_dir).unwrap();
    sim.run(6000).unwrap();
    sim.snapshot(&snap).unwrap();
    check_run_figures(&snap, scene.robots.len(), "s2 (m/s)");
    sim.abort();
    for d in [run_dir, snap] {
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn trials_produce_the_mean_and_spread_figure() {
    let dir = common::temp_dir("fig-trials");
    let d = dir.display().to_string();
    let (code, _, stderr) = run(&[
        "--scene",
        &scene_path("paper_experiment.ron"),
        "--trials",
        "3",
        "--steps",
        "3000",
        "--out",
        &d,
        "--plots",
        "-q",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let fig = dir.join("figures");
    let (w, h, px) = pixels(&fig.join("trials.png"));
    assert_eq!((w, h), (1000, 1100));
    // The mean line, and the ±1 std band (robot 0's blue at 25 % over white).
    assert!(count(&px, rgb(0), 0) > 1000);
    assert!(count(&px, [199, 221, 236], 2) > 1000, "the band is drawn");
    let svg = std::fs::read_to_string(fig.join("trials.svg")).unwrap();
    for label in ["speed (m/s)", "heading (deg)", "mean", "1 std"] {
        assert!(svg.contains(label), "trials.svg lacks {label:?}");
    }
    // The paths stay within millimetres of the axis over 3 s: y reads in a unit of that size,
    // and no tick label is in scientific notation (5.00e-3 m).
    assert!(svg.contains("y (mm)") || svg.contains("y (µm)"), "y in mm or µm");
    for d in 0..=9 {
        assert!(!svg.contains(&format!("{d}e-")), "a tick label in scientific notation");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn plot_errors_are_one_line() {
    let (code, _, stderr) = run(&["plot", "/nonexistent/run"]);
    assert_eq!((code, stderr.trim()), (2, "error: /nonexistent/run: not a directory"));
    let empty = common::temp_dir("fig-empty");
    std::fs::create_dir_all(&empty).unwrap();
    let (code, _, stderr) = run(&["plot", empty.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert_eq!(
        stderr.trim(),
        format!(
            "error: {}: no run files (load.csv, trials.csv, sweep.csv or compare.csv): nothing to plot",
            empty.display()
        )
    );
    let (code, _, stderr) = run(&["--steps", "10", "--plots"]);
    assert_eq!(
        (code, stderr.trim()),
        (2, "error: --plots needs --out DIR (the figures are drawn from the run's files)")
    );
    let _ = std::fs::remove_dir_all(&empty);
}

/// A sweep's rows (without the header), sorted by point.
fn rows(dir: &Path) -> Vec<String> {
    let mut rows = cotransport::run::sweep::read_rows(&dir.join("sweep.csv")).unwrap();
    rows.sort_by_key(|r| r.split(',').next().unwrap().parse::<usize>().unwrap());
    rows
}

fn sweep(dir: &Path, extra: &[&str]) -> (i32, String, String) {
    let d = dir.display().to_string();
    let mut args = vec![
        "sweep",
        "--set",
        "k=0.2,0.4",
        "--set",
        "speed=0.05,0.1",
        "--steps",
        "3000",
        "--out",
        &d,
        "--threads",
        "2",
    ];
    args.extend_from_slice(extra);
    run(&args)
}

#[test]
fn a_four_point_sweep_gives_four_rows_with_their_parameters() {
    let dir = common::temp_dir("sweep4");
    let (code, stdout, stderr) = sweep(&dir, &["--plots"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.is_empty(), "no progress bar when stderr is not a terminal: {stderr:?}");
    assert!(stdout.contains("sweep of 4 points: 4 run, 0 already done, 0 failed"), "{stdout}");
    let text = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    let header = text.lines().next().unwrap();
    assert_eq!(
        header,
        "point,k,speed,team_size,status,converged_at_s,settled_at_s,final_speed_along_m_s,final_speed_across_m_s,max_lateral_drift_m,max_rotation_rad,mean_internal_force_n,agreed_at_s,final_disagreement_deg,max_grip_force_n,mean_measured_internal_force_n,goal_reached_at_s,grasps_broken,error"
    );
    let rows = rows(&dir);
    assert_eq!(rows.len(), 4);
    let expected = [(0.2, 0.05), (0.2, 0.1), (0.4, 0.05), (0.4, 0.1)];
    for (p, (row, (k, speed))) in rows.iter().zip(expected).enumerate() {
        let cells: Vec<&str> = row.split(',').collect();
        assert_eq!(cells[0], p.to_string());
        assert_eq!((cells[1].parse::<f64>().unwrap(), cells[2].parse::<f64>().unwrap()), (k, speed), "{row}");
        assert_eq!((cells[3], cells[4]), ("5", "ok"), "{row}");
        // The parameter reached the run: the load ends at the swept target speed.
        let along: f64 = cells[7].parse().unwrap();
        assert!((along - speed).abs() < 1e-3, "{row}");
    }
    for name in ["sweep_k.png", "sweep_speed.svg", "sweep_heatmap.png", "sweep_heatmap.svg"] {
        assert!(dir.join("figures").join(name).is_file(), "{name}");
    }
    // An existing sweep is not overwritten.
    let (code, _, stderr) = sweep(&dir, &[]);
    assert_eq!(code, 2);
    assert_eq!(
        stderr.trim(),
        format!(
            "error: {} exists: pass --resume to finish that sweep, or choose another --out",
            dir.join("sweep.csv").display()
        )
    );
    // Resuming a finished sweep runs nothing; resuming with other values is refused.
    let (code, stdout, _) = sweep(&dir, &["--resume"]);
    assert_eq!(code, 0);
    assert!(stdout.contains("0 run, 4 already done"), "{stdout}");
    let (code, _, stderr) =
        run(&["sweep", "--set", "k=0.3", "--steps", "3000", "--out", dir.to_str().unwrap(), "--resume"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("holds a different sweep"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn two_shards_merged_equal_the_unsharded_sweep() {
    let (whole, a, b, merged) =
        (common::temp_dir("whole"), common::temp_dir("shard1"), common::temp_dir("shard2"), common::temp_dir("merged"));
    assert_eq!(sweep(&whole, &[]).0, 0);
    let (code, stdout, _) = sweep(&a, &["--shard", "1/2"]);
    assert_eq!(code, 0);
    assert!(stdout.contains("(shard 1/2: 2 points)"), "{stdout}");
    assert_eq!(sweep(&b, &["--shard", "2/2"]).0, 0);
    assert_eq!(rows(&a).len(), 2);
    assert_eq!(rows(&b).len(), 2);
    // One part alone is incomplete.
    let m = merged.display().to_string();
    let (code, _, stderr) = run(&["merge", a.to_str().unwrap(), "--out", &m]);
    assert_eq!(code, 2);
    assert_eq!(
        stderr.trim(),
        "error: 2 of 4 points are in no part (first: 1, 3): pass --allow-missing to merge anyway"
    );
    let (code, stdout, stderr) = run(&["merge", a.to_str().unwrap(), b.to_str().unwrap(), "--out", &m]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("merged 2 parts: 4 rows"), "{stdout}");
    assert_eq!(rows(&merged), rows(&whole));
    let text = std::fs::read_to_string(merged.join("sweep.csv")).unwrap();
    assert_eq!(text.lines().skip(1).collect::<Vec<_>>(), rows(&whole), "merged rows are in point order");
    // Parts of different sweeps are refused.
    let other = common::temp_dir("other");
    run(&["sweep", "--set", "k=0.3", "--steps", "3000", "--out", other.to_str().unwrap()]);
    let (code, _, stderr) = run(&["merge", a.to_str().unwrap(), other.to_str().unwrap(), "--out", &m]);
    assert_eq!(code, 2);
    assert!(stderr.contains("a different sweep"), "{stderr}");
    let (code, _, stderr) = run(&["sweep", "--set", "k=0.3", "--shard", "3/2", "--out", &m]);
    assert_eq!(code, 2);
    assert!(stderr.contains("invalid value '3/2' for '--shard <I/N>': '3/2': I must be between 1 and N"), "{stderr}");
    for d in [whole, a, b, merged, other] {
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn a_killed_sweep_keeps_its_rows_and_resume_completes_it() {
    // Points of one shape run side by side, up to 256 in one world, on one thread here: the
    // first 256 rows come together, and the kill falls while they are written or among the
    // next 256.
    let (dir, fresh) = (common::temp_dir("killed"), common::temp_dir("unkilled"));
    let total = 512;
    let args = |d: &Path| {
        vec![
            "sweep".to_string(),
            "--set".into(),
            format!("seed=1:{total}"),
            "--steps".into(),
            "5000".into(),
            "--threads".into(),
            "1".into(),
            "--out".into(),
            d.display().to_string(),
        ]
    };
    let mut child = bin().args(args(&dir)).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let csv = dir.join("sweep.csv");
    let start = Instant::now();
    let finished = |csv: &Path| std::fs::read_to_string(csv).map(|t| t.lines().count().saturating_sub(1)).unwrap_or(0);
    while finished(&csv) < 2 {
        assert!(start.elapsed() < Duration::from_secs(120), "the sweep made no progress");
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended before it was killed");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let kept = rows(&dir);
    // (The kill may land while a batch's rows are being written: each row kept is whole.)
    assert!(kept.len() >= 2 && kept.len() < total, "{} rows kept", kept.len());
    for row in &kept {
        assert_eq!(row.split(',').count(), 18, "a whole row: {row}");
    }
    let mut resume = args(&dir);
    resume.push("--resume".into());
    let out = bin().args(&resume).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains(&format!("{} run, {} already done", total - kept.len(), kept.len())), "{stdout}");
    let all = rows(&dir);
    assert_eq!(all.len(), total);
    assert!(kept.iter().all(|r| all.contains(r)), "the rows kept through the kill are unchanged");
    // The same rows as a sweep never interrupted.
    assert!(bin().args(args(&fresh)).output().unwrap().status.success());
    assert_eq!(all, rows(&fresh));
    for d in [dir, fresh] {
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn invalid_sweep_values_name_the_point_and_the_field() {
    let dir = common::temp_dir("bad-sweep");
    let d = dir.display().to_string();
    let (code, _, stderr) = run(&["sweep", "--set", "load_mass=1,-1", "--out", &d]);
    assert_eq!(code, 2);
    assert_eq!(stderr.trim(), "error: point 1 (load_mass=-1): invalid scene (1 error): load.mass: must be > 0, got -1");
    assert!(!dir.join("sweep.csv").exists(), "nothing is written when a point is invalid");
    let (code, _, stderr) = run(&["sweep", "--set", "k=0.1,x", "--out", &d]);
    assert_eq!(code, 2);
    assert!(stderr.contains("invalid value 'k=0.1,x' for '--set <NAME=VALUES>': k: 'x' is not a number"), "{stderr}");
    let (code, _, stderr) = run(&["sweep"]);
    assert_eq!(code, 2);
    assert_eq!(
        stderr.trim(),
        "error: the following required arguments were not provided: --set <NAME=VALUES>, --out <DIR>"
    );
    let (code, _, stderr) = run(&["sweep", "--set", "load.colour=1", "--out", &d]);
    assert_eq!(code, 2);
    assert_eq!(
        stderr.trim(),
        "error: point 0 (load.colour=1): load.colour: no field 'colour' (fields here: drag, inertia, mass, pose, shape)"
    );
}

#[test]
fn a_failed_run_is_a_row_that_says_why_and_the_sweep_goes_on() {
    let dir = common::temp_dir("failed-run");
    let d = dir.display().to_string();
    let (code, stdout, stderr) =
        run(&["sweep", "--set", "sim.world_radius=0.05,100", "--steps", "2000", "--out", &d, "--plots"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("2 run, 0 already done, 1 failed"), "{stdout}");
    let rows = rows(&dir);
    assert_eq!(
        rows[0],
        "0,0.05,5,failed,,,,,,,,,,,,,,\"simulation failed at step 650: load: left the world: 0.050 m from the origin (sim.world_radius = 0.05 m)\""
    );
    assert!(rows[1].starts_with("1,100,5,ok,0.272,"), "{}", rows[1]);
    let svg = std::fs::read_to_string(dir.join("figures").join("sweep_sim_world_radius.svg")).unwrap();
    assert!(svg.contains("(1 run without a value: not established or failed)"), "the figure says a run is missing");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn heatmap_labels_stay_on_the_figure() {
    // Long swept values on the heatmap's y axis: the label area widens to hold them (the
    // leftmost pixel columns of the figure stay blank), and float noise is not shown.
    let dir = common::temp_dir("heatmap-labels");
    std::fs::create_dir_all(&dir).unwrap();
    let mut csv = format!("point,k,load.pose.theta_deg,{}\n", cotransport::run::sweep::METRIC_COLUMNS.join(","));
    let ys = [-0.000123456789, 0.15000000000000002, 0.000987654321];
    for (p, (k, y)) in [0.1, 0.2].iter().flat_map(|k| ys.iter().map(move |y| (*k, *y))).enumerate() {
        csv.push_str(&format!("{p},{k},{y},5,ok,0.3,0.4,0.1,0,1e-6,1e-4,0.001,0,0,0.07,0,,0,\n"));
    }
    std::fs::write(dir.join("sweep.csv"), csv).unwrap();
    plot_dir(&dir, Formats::default()).unwrap();
    let (w, h, px) = pixels(&dir.join("figures").join("sweep_heatmap.png"));
    let left_ink = (0..h as usize)
        .flat_map(|r| (0..3).map(move |c| r * w as usize + c))
        .filter(|&i| px[i] != [255, 255, 255])
        .count();
    assert_eq!(left_ink, 0, "a label runs off the left edge");
    let svg = std::fs::read_to_string(dir.join("figures").join("sweep_heatmap.svg")).unwrap();
    assert!(svg.contains("\n0.15\n") && !svg.contains("0.15000000000000002"), "the value as meant");
    let _ = std::fs::remove_dir_all(&dir);
}
