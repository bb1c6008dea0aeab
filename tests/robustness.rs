//! No silent blow-up: the energy budget (`physics::energy`) never fires on the shipped scenes
//! and fires on a team whose joints explode; heavy Pheeno teams on the paper's 1 kg load hold
//! together once the joints get the Gauss–Seidel iterations their mass ratio needs.

mod common;

use bevy::prelude::*;
use cotransport::CotransportPlugins;
use cotransport::run::app::Simulation;
use cotransport::scene::Scene;
use cotransport::sim::physics::WorldOrigin;
use cotransport::sim::robot::ArmPivot;

/// Steps a simulation `steps` times; returns the largest arm-joint gap seen (m) and the error
/// that stopped it, if any.
fn run(sim: &mut Simulation, steps: u64) -> (f64, Option<String>) {
    let mut gap: f64 = 0.0;
    for _ in 0..steps / 100 {
        if let Err(e) = sim.run(100) {
            return (gap, Some(e.to_string()));
        }
        gap = gap.max(arm_gap(sim));
    }
    (gap, None)
}

/// The largest distance between a robot's centre and its pivot on the load, now, m.
fn arm_gap(sim: &mut Simulation) -> f64 {
    let load = sim.load_state();
    let world = sim.app.world_mut();
    let origin = cotransport::sim::experiment::component::<WorldOrigin>(world).offset;
    let mut q = world.query::<(&Transform, &ArmPivot)>();
    q.iter(world)
        .map(|(t, pivot)| (origin + t.translation.truncate().as_dvec2() - load.body_point_to_world(pivot.0)).length())
        .fold(0.0, f64::max)
}

#[test]
fn the_energy_budget_never_fires_on_the_shipped_scenes() {
    // Every shipped scene for its duration, the paper's three for 120 s. The budget's excess
    // as a fraction of its tolerance (1 fires): measured at most 0.24 (pheeno_mixed_headings;
    // the point-mass scenes 0.001 at most); bound 0.5.
    let mut worst: f64 = 0.0;
    for entry in std::fs::read_dir(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "ron") {
            continue;
        }
        let scene = Scene::load(&path).unwrap();
        let paper = scene.name.starts_with("paper_");
        let steps = if paper { (120.0 / scene.sim.dt) as u64 } else { scene.duration_steps() };
        let mut sim = Simulation::new(&scene);
        let r = sim.run(steps);
        let excess = sim.summary().max_energy_excess;
        println!("{}: {steps} steps, energy excess {excess:.3} of the tolerance", scene.name);
        assert!(r.is_ok(), "{}: {r:?}", scene.name);
        worst = worst.max(excess);
    }
    assert!(worst < 0.5, "worst {worst}");
}

/// The paper's Pheenos with 5 mm bodies that keep their 12.7 cm bodies' yaw inertia: heavy
/// teams of them fit along the load's outline without their bodies touching (these tests are
/// about the arms' joints, not about contacts), with the same dynamics.
fn small_bodied_pheenos() -> Scene {
    let mut base = common::scene("paper_pheeno.ron");
    for r in &mut base.robots {
        let d = r.drive.unwrap_or_default();
        let inertia = d.inertia.unwrap_or(0.5 * r.mass * d.body_radius * d.body_radius);
        r.drive = Some(cotransport::scene::DiffDriveSpec { body_radius: 0.005, inertia: Some(inertia), ..d });
    }
    base
}

#[test]
fn exploding_joints_fail_the_energy_budget_and_iterations_from_the_mass_ratio_hold_them() {
    // 60 Pheenos (6 kg) on the paper's 1 kg load: with rapier's single Gauss–Seidel iteration
    // the arm joints explode within 0.01 s (the load then reaches hundreds of m/s, all finite,
    // far inside the world radius); the energy budget stops the run at once and names it.
    let base = small_bodied_pheenos();
    let scene = cotransport::run::sweep::apply(&base, "robots", 60.0).unwrap();
    let plugins = CotransportPlugins { pgs_iterations: 1, ..CotransportPlugins::for_scene(&scene) };
    let mut sim = Simulation::with_plugins(&scene, plugins);
    let (_, err) = run(&mut sim, 5_000);
    let err = err.expect("the energy budget fires");
    println!("60 Pheenos, 1 iteration: {err}");
    assert!(err.starts_with("simulation failed at step ") && err.contains(": team: kinetic energy "), "{err}");
    let step: u64 = err["simulation failed at step ".len()..].split(':').next().unwrap().parse().unwrap();
    assert!(step < 50, "caught within 0.05 s: step {step}");
    // The README's "stops that run at step 4".
    assert_eq!(step, 4, "{err}");
    // With the iterations chosen from the ratio (the larger of mass and moment) the same team holds: the load
    // moves at the team's 0.0966 m/s (as 5 Pheenos carry it), the arms' joints stay closed to
    // 0.1 mm and the energy stays within its budget.
    for n in [55.0, 60.0, 80.0] {
        let scene = cotransport::run::sweep::apply(&base, "robots", n).unwrap();
        let mut sim = Simulation::new(&scene);
        let (gap, err) = run(&mut sim, 5_000);
        let s = sim.summary();
        println!(
            "{n} Pheenos on 1 kg: gap {gap:.2e} m, speed {:.5} m/s, energy excess {:.3} of the tolerance",
            s.final_speed_along_m_s, s.max_energy_excess
        );
        assert_eq!(err, None, "{n} robots");
        assert!(gap < 1e-4, "{n} robots: the arms open by {gap} m");
        assert!((s.final_speed_along_m_s - 0.0966).abs() < 5e-4, "{n} robots: {s:?}");
        // Measured at most 0.57.
        assert!(s.max_energy_excess < 0.8, "{n} robots: {s:?}");
    }
}

#[test]
fn a_moment_ratio_of_39_holds_and_59_does_not() {
    // 160 Pheenos (16 kg, a moment ratio of 39 about the paper's 0.33 kg m² load) hold with
    // the 64 iterations of the rule (the arms closed to a micrometre, the load at the team's
    // speed, the budget kept); 240 (59, at the cap) do not: the energy budget stops the run
    // within 0.01 s. Measured: 1.3e-7 m, 0.09665 m/s, excess 0.048 of the tolerance at 160;
    // stopped at step 7 at 240.
    let base = small_bodied_pheenos();
    let scene = cotransport::run::sweep::apply(&base, "robots", 160.0).unwrap();
    let ratio = cotransport::sim::robot::joint_mass_ratio(&scene);
    assert!((ratio - 39.3).abs() < 0.1 && cotransport::sim::physics::joint_pgs_iterations(ratio) == 64, "{ratio}");
    let mut sim = Simulation::new(&scene);
    let (gap, err) = run(&mut sim, 2_000);
    let s = sim.summary();
    println!("160 Pheenos: gap {gap:.2e} m, speed {:.5}, excess {:.3}", s.final_speed_along_m_s, s.max_energy_excess);
    assert_eq!(err, None);
    assert!(gap < 1e-6 && (s.final_speed_along_m_s - 0.0966).abs() < 5e-4 && s.max_energy_excess < 0.7, "{s:?}");
    let scene = cotransport::run::sweep::apply(&base, "robots", 240.0).unwrap();
    let mut sim = Simulation::new(&scene);
    let (_, err) = run(&mut sim, 2_000);
    let err = err.expect("ratio 24 does not hold");
    println!("240 Pheenos: {err}");
    assert!(err.contains(": team: kinetic energy "), "{err}");
}

#[test]
fn no_point_of_the_issues_grid_is_ok_with_a_load_faster_than_its_robots() {
    // The grid that exploded before (55 to 80 Pheenos, 1 to 10 kg loads, two steps): every
    // point either holds, its load no faster than the Pheenos drive (their top speed is about
    // 0.3 m/s), or fails with a named error.
    let dir = common::temp_dir("grid");
    let d = dir.display().to_string();
    std::fs::create_dir_all(&dir).unwrap();
    let scene_file = dir.join("small_pheenos.ron");
    std::fs::write(&scene_file, small_bodied_pheenos().to_ron()).unwrap();
    let out = common::bin()
        .args(["sweep", "--scene", scene_file.to_str().unwrap()])
        .args(["--set", "robots=55,80", "--set", "load_mass=1,3,10", "--set", "dt=0.001,0.0005", "--steps", "2000"])
        .args(["--out", &d, "--quiet"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let rows = cotransport::run::sweep::read_rows(&dir.join("sweep.csv")).unwrap();
    assert_eq!(rows.len(), 12);
    for row in &rows {
        let cells: Vec<&str> = row.split(',').collect();
        if cells[5] == "ok" {
            let speed = cells[8].parse::<f64>().unwrap().hypot(cells[9].parse::<f64>().unwrap());
            assert!(speed < 0.3, "{row}");
        } else {
            assert!(row.contains("simulation failed"), "{row}");
        }
    }
    println!("{} of 12 points ok", rows.iter().filter(|r| r.contains(",ok,")).count());
    assert!(rows.iter().all(|r| r.contains(",ok,")), "every point holds: {rows:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
