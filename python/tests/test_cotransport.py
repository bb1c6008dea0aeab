"""The Python package against the Rust binary and the Rust laws (run by .ci/run)."""

import filecmp
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import cotransport
from cotransport.env import CotransportParallelEnv, CotransportTeamEnv

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"
BINARY = Path(os.environ.get("COTRANSPORT_BIN", ROOT / "target" / "release" / "cotransport"))


def test_a_python_run_of_the_paper_scene_writes_the_cli_files_bit_for_bit(tmp_path):
    steps = 2000
    cli, py = tmp_path / "cli", tmp_path / "py"
    subprocess.run(
        [str(BINARY), "--scene", str(SCENES / "paper_point_mass.ron"), "--steps", str(steps), "--out", str(cli)],
        check=True,
        capture_output=True,
    )
    sim = cotransport.Simulation(cotransport.Scene.load(SCENES / "paper_point_mass.ron"), out=py)
    sim.run(steps)
    summary = sim.finish()
    for name in ["load.csv", "robots.csv", "events.csv"]:
        assert filecmp.cmp(cli / name, py / name, shallow=False), name
    cli_summary = json.loads((cli / "summary.json").read_text())
    for key in ["wall_s", "steps_per_s", "real_time_factor"]:  # wall-clock figures
        cli_summary.pop(key, None)
        summary.pop(key, None)
    assert summary == cli_summary


def test_the_grip_forces_carry_the_drag_once_the_load_is_steady():
    # The paper's team on a load dragged at 2 N s/m: at a steady speed the load's momentum does
    # not change, so the grip forces (robot_states' last two columns, measured from the physics)
    # add up to the drag's pull, -c v; robot 2 lets go at 4 s: its grip force is zero after.
    scene = cotransport.Scene.load(SCENES / "grasp_release.ron")
    scene.set("load.drag.linear", 2.0)
    sim = cotransport.Simulation(scene)
    assert sim.robot_columns[-2:] == ["grip_fx", "grip_fy"]
    sim.step(3000)
    grips = sim.robot_states()[:, 9:11]
    load = sim.load_state()
    drag = -2.0 * np.array([load["vx"], load["vy"]])
    assert np.linalg.norm(drag) > 0.15
    assert np.allclose(grips.sum(axis=0), -drag, atol=2e-3), (grips.sum(axis=0), drag)
    sim.step(2000)  # robot 2 let go at 4 s
    assert np.all(sim.robot_states()[2, 9:11] == 0.0)


def test_a_batch_reports_each_robots_grip_force_as_a_simulation_does():
    # Two simulations of one scene in a batch, pushed the same way: each one's grip forces are a
    # lone Simulation's, robot by robot (the Simulation with a Python law that pushes the same).
    scene = cotransport.Scene.load(SCENES / "grasp_release.ron")
    batch = cotransport._core.Batch([scene._inner] * 2)
    push = np.tile([0.08, 0.02], (5, 1))
    alone = cotransport.Simulation(scene, controller=lambda obs: push)
    for _ in range(300):
        batch.act(np.stack([push, push]))
        alone.step()
    grips = batch.grip_forces()
    assert grips.shape == (2, 5, 2)
    assert np.abs(grips).max() > 0.01
    assert np.array_equal(grips[0], grips[1])
    assert np.array_equal(grips[0], alone.robot_states()[:, 9:11])


def test_the_numpy_sliding_mode_law_reproduces_the_rust_law():
    scene = cotransport.Scene.load(SCENES / "paper_point_mass.ron")
    rust = cotransport.Simulation(scene)
    python = cotransport.Simulation(scene, controller=cotransport.sliding_mode(k1=0.4, k2=0.4, eps1=0.01, eps2=0.01))
    assert scene.controller == {"SlidingMode": {"k1": 0.4, "k2": 0.4, "eps1": 0.01, "eps2": 0.01}}
    worst = 0.0
    for _ in range(3000):
        rust.step()
        python.step()
        a, b = rust.load_state(), python.load_state()
        worst = max(worst, abs(a["x"] - b["x"]), abs(a["y"] - b["y"]), abs(a["theta"] - b["theta"]))
    # numpy's cos/sin and libm's sin_cos may differ in the last bit: measured 0 here.
    assert worst < 1e-9, worst
    moved = np.hypot(rust.load_state()["x"] - scene.get("load.pose.x"), rust.load_state()["y"] - scene.get("load.pose.y"))
    assert moved > 0.2


def test_a_python_controller_is_clamped_to_each_robots_limit_and_sees_only_rows():
    scene = cotransport.Scene.default()
    seen = []

    scene.set("robots.0.max_force", 0.05)

    def push_hard(obs):
        seen.append(obs.copy())
        return np.tile([100.0, 100.0], (len(obs), 1))

    sim = cotransport.Simulation(scene, controller=push_hard)
    sim.step(3)
    forces = sim.robot_states()[:, 7:9]
    limits = np.array(sim.limits())
    assert limits[0] == 0.05 and limits[1] == 0.1
    # The norm is clamped (not each component), to each robot's own limit, along (1, 1).
    assert np.allclose(np.linalg.norm(forces, axis=1), limits, rtol=1e-12)
    assert np.allclose(forces[:, 0], forces[:, 1], rtol=1e-12)
    assert seen[0].shape == (scene.robots, 5)
    # Row i: robot i's own target (the broadcast command).
    assert np.allclose(seen[0][:, 3], scene.get("target.speed"))


def test_errors_map_to_exceptions_with_the_cli_messages(tmp_path):
    scene = cotransport.Scene.default()
    with pytest.raises(ValueError) as e:
        scene.set("load.mass", -2.0)
    text = str(e.value)
    assert "load.mass" in text and "invalid scene" in text
    bad = tmp_path / "bad.ron"
    bad.write_text(scene.to_ron().replace("mass: 1.0", "mass: -2.0", 1))
    cli = subprocess.run([str(BINARY), "--scene", str(bad), "--steps", "1"], capture_output=True, text=True)
    assert cli.returncode != 0
    with pytest.raises(ValueError) as e:
        cotransport.Scene.load(bad)
    assert str(e.value) in cli.stderr, (str(e.value), cli.stderr)
    with pytest.raises(ValueError, match="no field 'nope'"):
        scene.set("load.nope", 1.0)
    scene.set("load.mass", 2.0)
    assert scene.get("load.mass") == 2.0

    def wrong(obs):
        return np.zeros((1, 3))

    with pytest.raises(ValueError, match=r"shape \(5, 2\)"):
        cotransport.Simulation(scene, controller=wrong).step()
    # A list of ints is read as float64.
    listed = cotransport.Simulation(scene, controller=lambda obs: [[0, 0]] * len(obs))
    listed.step()
    assert np.all(listed.robot_states()[:, 7:9] == 0.0)
    external = scene.copy()
    external.controller = "external"
    with pytest.raises(ValueError, match="external"):
        cotransport.trials(external, 2)
    # A scene marked "external" is stepped from outside: sense(), then act(commands).
    outside = cotransport.Simulation(external)
    with pytest.raises(RuntimeError, match=r"controller=\"external\"\): step it with sense\(\) and act\(commands\)"):
        outside.step()
    with pytest.raises(RuntimeError, match=r"call sense\(\) first"):
        outside.act(np.zeros((5, 2)))
    outside.sense()
    with pytest.raises(ValueError, match=r"shape \(5, 2\)"):
        outside.act(np.zeros((4, 2)))
    with pytest.raises(RuntimeError, match=r"act\(\) needs a Python controller"):
        rust = cotransport.Simulation(scene)
        rust.sense()
        rust.act(np.zeros((5, 2)))
    with pytest.raises(ValueError, match="give a function or"):
        cotransport.Simulation(scene, controller="sliding")


def test_a_simulation_failure_is_a_simulation_error_naming_step_and_entity():
    scene = cotransport.Scene.default()
    scene.set("sim.world_radius", 0.05)
    sim = cotransport.Simulation(scene, controller=lambda obs: np.tile([1e3, 0.0], (len(obs), 1)))
    with pytest.raises(cotransport.SimError, match=r"step \d+.*load") as e:
        sim.run(5000)
    assert e.value.entity == "load" and e.value.step > 0 and not e.value.internal
    # A failed run's files are removed, as the command line removes them.
    with pytest.raises(RuntimeError, match="failed"):
        sim.finish()


def test_the_parallel_env_passes_pettingzoo_api_test():
    from pettingzoo.test import parallel_api_test

    env = CotransportParallelEnv(max_steps=50)
    parallel_api_test(env, num_cycles=60)


def test_the_team_env_passes_gymnasium_check_env():
    from gymnasium.utils.env_checker import check_env

    check_env(CotransportTeamEnv(max_steps=50), skip_render_check=True)


def test_reset_with_a_seed_replays_an_episode():
    env = CotransportParallelEnv(cotransport.Scene.load(SCENES / "paper_experiment.ron"), max_steps=30)

    def episode(seed):
        env.reset(seed=seed)
        rewards = []
        for _ in range(30):
            _, r, _, _, _ = env.step({a: np.array([0.05, 0.0]) for a in env.agents})
            rewards.append(r["robot_0"])
        return rewards

    first = episode(3)
    assert env.sim.scene.get("sim.seed") == 3
    assert episode(3) == first
    first_obs, _ = env.reset(seed=3)
    again, _ = env.reset(seed=3)
    other, _ = env.reset(seed=4)
    assert all(np.array_equal(first_obs[a], again[a]) for a in env.agents)
    # The observations are the noisy sensors' readings: another seed, other readings.
    assert not any(np.array_equal(first_obs[a][:3], other[a][:3]) for a in env.agents)


def test_trials_sweeps_analyze_and_plot_are_the_cli_s(tmp_path):
    scene = cotransport.Scene.load(SCENES / "paper_experiment.ron")
    frame, summary = cotransport.trials(scene, 3, out=tmp_path / "py", steps=500, seed=7, threads=2)
    cli = tmp_path / "cli"
    subprocess.run(
        [str(BINARY), "--scene", str(SCENES / "paper_experiment.ron"), "--trials", "3", "--steps", "500",
         "--seed", "7", "--out", str(cli)],
        check=True,
        capture_output=True,
    )
    assert (tmp_path / "py" / "trials.csv").read_bytes() == (cli / "trials.csv").read_bytes()
    assert list(frame.columns)[:3] == ["t", "speed_mean", "speed_std"] and len(frame) > 1

    rows = cotransport.sweep(cotransport.Scene.default(), {"k": [0.2, 0.4]}, out=tmp_path / "sw", steps=300)
    assert list(rows["k"]) == [0.2, 0.4] and list(rows["status"]) == ["ok", "ok"]
    cli_rows = tmp_path / "sw_cli"
    subprocess.run([str(BINARY), "sweep", "--set", "k=0.2,0.4", "--steps", "300", "--out", str(cli_rows)],
                   check=True, capture_output=True)
    # Rows are written as runs end, in either order: the same rows.
    lines = lambda d: sorted((d / "sweep.csv").read_text().splitlines())
    assert lines(tmp_path / "sw") == lines(cli_rows)

    report = cotransport.analyze(cotransport.Scene.default())
    cli_report = subprocess.run([str(BINARY), "analyze", "--json"], check=True, capture_output=True, text=True).stdout
    assert report == json.loads(cli_report)
    with pytest.raises(ValueError):
        cotransport.analyze(cotransport.Scene.load(SCENES / "paper_pheeno.ron"))

    written = cotransport.plot(cli)
    assert any(p.suffix == ".png" for p in written) and all(p.exists() for p in written)


def test_a_python_law_drives_a_differential_drive_team_within_its_torque_limit():
    scene = cotransport.Scene.load(SCENES / "paper_pheeno.ron")
    limits = np.array(cotransport.Simulation(scene).limits())
    asked = np.array([0.5, -2.0]) * limits[0]
    sim = cotransport.Simulation(scene, controller=lambda obs: np.tile(asked, (len(obs), 1)))
    sim.step(200)
    torques = sim.robot_states()[:, 7:9]
    assert sim.robot_columns[5:] == ["s_h", "s_v", "tau_r", "tau_l", "grip_fx", "grip_fy"]  # robots.csv's names
    # Right wheel as asked (half the limit), left clamped to -max_torque: a turn.
    assert np.allclose(torques[:, 0], 0.5 * limits, rtol=1e-12) and np.allclose(torques[:, 1], -limits, rtol=1e-12)
    assert abs(sim.measurements()[0, 2] - scene.get("load.pose.theta_deg") * np.pi / 180) > 1e-3


def test_sense_then_act_gives_each_robot_what_its_law_reads_and_the_same_run():
    # A law called by the simulation and the same law driven from outside, through
    # sense()/act(): the rows sensed are the rows the law is given, noise and filter included,
    # and the two runs are the same bit for bit.
    for name in ["paper_point_mass.ron", "paper_experiment.ron"]:
        scene = cotransport.Scene.load(SCENES / name)
        given = []

        def law(obs):
            given.append(obs.copy())
            return np.column_stack([0.002 + 0.01 * obs[:, 2], np.full(len(obs), 0.002)])

        inside = cotransport.Simulation(scene, controller=law)
        inside.step(60)
        outside = cotransport.Simulation(scene, controller="external")
        for k in range(60):
            obs = outside.sense()
            assert outside.mid_step
            assert np.array_equal(obs, given[k]), (name, k)
            outside.act(np.column_stack([0.002 + 0.01 * obs[:, 2], np.full(len(obs), 0.002)]))
        assert outside.load_state() == inside.load_state()
        assert np.array_equal(outside.robot_states(), inside.robot_states())
        assert not np.array_equal(given[0], given[59])
    # paper_experiment's sensors are noisy: a robot's row heading is its filtered compass,
    # not its true heading (both of the step sensed: robot_states are recorded at sensing).
    outside.sense()
    truth = outside.robot_states()
    assert np.all(np.abs(outside.measurements()[:, 2] - truth[:, 4]) > 1e-6)
    # A function law's simulation: step() finishes a step sense() began, the same as a whole one.
    whole = cotransport.Simulation(scene, controller=law)
    whole.step(3)
    split = cotransport.Simulation(scene, controller=law)
    split.step(2)
    split.sense()
    split.step()
    assert split.steps == 3 and split.load_state() == whole.load_state() and not split.mid_step


def test_a_differential_drive_row_is_the_state_estimate_and_its_sliding_variables_are_recorded(tmp_path):
    import pandas as pd

    scene = cotransport.Scene.load(SCENES / "paper_experiment.ron")
    given = []

    def law(obs):
        given.append(obs.copy())
        return np.full((len(obs), 2), 0.002)

    sim = cotransport.Simulation(scene, controller=law, out=tmp_path / "run")
    sim.step(400)
    sim.finish()
    rows = pd.read_csv(tmp_path / "run" / "robots.csv")
    every = round(scene.get("sim.record_interval") / scene.dt)
    checked = 0
    for step in range(0, 400, every):
        obs = given[step]
        recorded = rows[np.isclose(rows["t"], step * scene.dt)].sort_values("robot")
        speed = obs[:, 0] * np.cos(obs[:, 2]) + obs[:, 1] * np.sin(obs[:, 2])
        # The row is what robots.csv records as the estimate (printed to 9 decimals: 5e-10).
        assert np.allclose(recorded["est_heading"], obs[:, 2], rtol=0, atol=6e-10)
        assert np.allclose(recorded["est_speed"], speed, rtol=0, atol=6e-10)
        # s1, s2: the heading and speed errors of that estimate against the target.
        assert np.allclose(recorded["s_h"], np.angle(np.exp(1j * (obs[:, 2] - obs[:, 4]))), rtol=0, atol=6e-10)
        assert np.allclose(recorded["s_v"], speed - obs[:, 3], rtol=0, atol=6e-10)
        checked += 1
    assert checked >= 4 and np.abs(rows["est_speed"]).max() > 1e-3


def test_the_sliding_variables_of_a_python_point_mass_law_are_the_papers():
    scene = cotransport.Scene.default()
    rust = cotransport.Simulation(scene)
    python = cotransport.Simulation(scene, controller=cotransport.sliding_mode(k1=0.4, k2=0.4, eps1=0.01, eps2=0.01))
    for _ in range(20):
        rust.step(10)
        python.step(10)
        a, b = rust.robot_states()[:, 5:7], python.robot_states()[:, 5:7]
        assert np.allclose(a, b, rtol=0, atol=1e-12), (a, b)
    assert np.abs(a).max() > 1e-3


def test_a_snapshot_the_summary_so_far_and_paths_with_a_star(tmp_path):
    scene = cotransport.Scene.default()
    scene.set("robots.*.mass", 0.2)
    assert [scene.get(f"robots.{i}.mass") for i in range(scene.robots)] == [0.2] * scene.robots
    scene.set("robots.1.max_force", 0.3)
    assert scene.get("robots.1.max_force") == 0.3 and scene.get("robots.0.max_force") != 0.3
    with pytest.raises(ValueError, match=r"robots.9.mass: '9' is not an index of a list of 5"):
        scene.set("robots.9.mass", 1.0)
    sim = cotransport.Simulation(scene, out=tmp_path / "run")
    sim.run(500)
    so_far = sim.summary()
    assert so_far["completed_steps"] == 500 and so_far["status"] == "complete"
    written = sim.write(tmp_path / "snap")
    assert written["completed_steps"] == 500
    lines = (tmp_path / "snap" / "load.csv").read_text().splitlines()
    assert float(lines[-1].split(",")[0]) <= 500 * scene.dt + 1e-12 and len(lines) > 10
    assert json.loads((tmp_path / "snap" / "summary.json").read_text())["completed_steps"] == 500
    sim.run(500)
    final = sim.finish()
    assert final["completed_steps"] == 1000 and (tmp_path / "run" / "summary.json").exists()
    with pytest.raises(RuntimeError, match="finished"):
        sim.step()


def _raising_at(call: int, error: Exception):
    """A law of zero forces that raises `error` at its `call`-th call."""
    calls = []

    def law(obs):
        calls.append(1)
        if len(calls) == call:
            raise error
        return np.zeros((len(obs), 2))

    return law


def test_an_exception_inside_the_law_is_raised_and_the_output_removed(tmp_path):
    law = _raising_at(4, ZeroDivisionError("the law's own bug"))
    sim = cotransport.Simulation(cotransport.Scene.default(), controller=law, out=tmp_path / "a")
    with pytest.raises(ZeroDivisionError, match="the law's own bug"):
        sim.step(10)
    assert sim.steps == 4  # the step whose control raised still ran, with zero commands
    with pytest.raises(RuntimeError, match="failed"):
        sim.finish()
    assert not (tmp_path / "a" / "summary.json").exists()

    # Raised at finish()'s final observation (the 6th call after 5 steps): reported, and the
    # files not committed.
    late = _raising_at(6, KeyError("at the final observation"))
    sim = cotransport.Simulation(cotransport.Scene.default(), controller=late, out=tmp_path / "b")
    sim.step(5)
    with pytest.raises(KeyError, match="at the final observation"):
        sim.finish()
    assert not (tmp_path / "b" / "summary.json").exists()


def test_ctrl_c_stops_a_long_run_at_a_step_boundary_with_the_gil_released(tmp_path):
    import signal
    import threading

    # Python's own Ctrl-C handler, whatever the launcher left (a shell that starts a job in
    # the background without job control makes it ignore SIGINT, and then Python installs none).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        ctrl_c_stops_a_long_run(tmp_path, signal, threading)
    finally:
        signal.signal(signal.SIGINT, previous)


def ctrl_c_stops_a_long_run(tmp_path, signal, threading):
    sim = cotransport.Simulation(cotransport.Scene.default())
    # The timer's thread runs only if run() releases the GIL; the interrupt is seen only if
    # run() looks for pending signals. (A run that ends first cancels its timer: no SIGINT
    # after the test.)
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            sim.run(3_000_000)
    finally:
        timer.cancel()
    timer.join()
    assert 0 < sim.steps < 3_000_000
    summary = sim.summary()
    assert summary["status"] == "interrupted" and summary["completed_steps"] == sim.steps
    # Under a Python law the interrupt mostly lands inside the law: still an interruption
    # (not a failure), and the run's files are committed.
    out = tmp_path / "law"
    law = cotransport.Simulation(cotransport.Scene.default(), controller=cotransport.sliding_mode(), out=out)
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            law.run(3_000_000)
    finally:
        timer.cancel()
    timer.join()
    assert 0 < law.steps < 3_000_000
    final = law.finish()
    assert final["status"] == "interrupted" and (out / "summary.json").exists()


def test_an_external_simulation_finishes_with_zero_final_commands(tmp_path):
    sim = cotransport.Simulation(cotransport.Scene.default(), controller="external", out=tmp_path / "run")
    for _ in range(10):
        sim.sense()
        sim.act(np.full((5, 2), 0.05))
    summary = sim.finish()
    assert summary["completed_steps"] == 10 and summary["controller"] == "python"
    lines = (tmp_path / "run" / "robots.csv").read_text().splitlines()
    header = lines[0].split(",")
    first, last = lines[1].split(","), lines[-1].split(",")
    ux = header.index("ux")
    assert float(first[ux]) == 0.05 and float(last[ux]) == 0.0 and float(last[0]) == pytest.approx(0.01)


def test_an_external_run_finished_with_its_law_writes_the_files_of_that_laws_run_bit_for_bit(tmp_path):
    # The noisy hardware experiment over 3,000 steps: a law called by the simulation, and the
    # same law through sense/act with finish(law) answering the final observation, write the
    # same files (before, robots.csv's last row held zero torques for the external run).
    scene = cotransport.Scene.load(SCENES / "paper_experiment.ron")

    def law(obs):  # a heading-and-speed push from each robot's own row
        err = np.angle(np.exp(1j * (obs[:, 2] - obs[:, 4])))
        speed = np.hypot(obs[:, 0], obs[:, 1])
        tau_v = -0.005 * np.clip((speed - obs[:, 3]) / 0.05, -1, 1)
        tau_h = -0.003 * np.clip(err / 0.1, -1, 1)
        return np.stack([tau_v + tau_h, tau_v - tau_h], axis=1)

    called = cotransport.Simulation(scene, controller=law, out=tmp_path / "called")
    called.step(3000)
    called.finish()
    external = cotransport.Simulation(scene, controller="external", out=tmp_path / "external")
    for _ in range(3000):
        external.act(law(external.sense()))
    external.finish(law)
    for name in ["load.csv", "robots.csv", "events.csv", "contacts.csv"]:
        assert filecmp.cmp(tmp_path / "called" / name, tmp_path / "external" / name, shallow=False), name
    with pytest.raises(ValueError, match="external"):
        cotransport.Simulation(scene, controller=law).finish(law)


def test_a_non_finite_command_is_an_error_naming_the_robot_and_the_step(tmp_path):
    # Before: NaN became zero force, and a run of 2,000 steps ended "complete" at rest.
    def nan_from_step_3(obs, calls=[]):
        calls.append(1)
        u = np.full((len(obs), 2), 0.05)
        if len(calls) > 3:
            u[2, 1] = np.nan
        return u

    sim = cotransport.Simulation(cotransport.Scene.default(), controller=nan_from_step_3, out=tmp_path / "a")
    with pytest.raises(ValueError, match=r"the controller gave robot 2 a non-finite command at step 3: \[0.05, NaN\]"):
        sim.step(2000)
    assert sim.steps == 4
    with pytest.raises(RuntimeError, match="failed"):
        sim.finish()
    assert not (tmp_path / "a").exists(), "a failed run removes the folder it made"
    ext = cotransport.Simulation(cotransport.Scene.default(), controller="external")
    ext.sense()
    bad = np.zeros((5, 2))
    bad[4, 0] = np.inf
    with pytest.raises(ValueError, match=r"act\(\) gave robot 4 a non-finite command at step 0: \[inf, 0\]"):
        ext.act(bad)
    ext.act(np.zeros((5, 2)))  # refused before the step: it goes on from where sense() left it
    assert ext.steps == 1
    batch = cotransport._core.Batch([cotransport.Scene.default()._inner] * 2)
    cmds = np.zeros((2, 5, 2))
    cmds[1, 3, 1] = np.nan
    with pytest.raises(ValueError, match=r"act\(\) \(simulation 1\) gave robot 3 a non-finite command at step 0"):
        batch.act(cmds)


def test_a_run_refuses_a_folder_of_another_kind_and_replaces_its_own_kinds_figures(tmp_path):
    scene = cotransport.Scene.default()
    cotransport.trials(scene, 2, out=tmp_path / "trials", steps=50)
    with pytest.raises(ValueError, match=r"it holds the files of trials \(trials.csv\)"):
        cotransport.Simulation(scene, out=tmp_path / "trials")
    run = tmp_path / "run"
    sim = cotransport.Simulation(scene, out=run)
    sim.step(50)
    sim.finish()
    cotransport.plot(run)
    assert (run / "figures").is_dir()
    again = cotransport.Simulation(scene, out=run)
    again.step(20)
    again.finish()
    assert not (run / "figures").exists(), "the earlier run's figures are gone with it"


def test_the_team_reward_uses_the_applied_internal_force():
    env = CotransportParallelEnv(cotransport.Scene.default(), internal_weight=1.0, max_steps=5)
    env.reset()
    # Robots pulling apart along x: the internal force is their force norms' sum.
    _, r_apart, *_ = env.step({a: np.array([0.1 if i % 2 else -0.1, 0.0]) for i, a in enumerate(env.agents)})
    assert env.sim.internal_force() > 0.39
    env.reset()
    _, r_together, *_ = env.step({a: np.array([0.1, 0.0]) for a in env.agents})
    assert env.sim.internal_force() < 1e-12
    assert r_apart["robot_0"] < r_together["robot_0"] - 0.39


def first_rows(scene, seed):
    """The team's first observation rows, ``(N, 5)``, from a ``ParallelEnv`` reset with ``seed``."""
    return np.stack(list(CotransportParallelEnv(scene, max_steps=3).reset(seed=seed)[0].values()))


def test_the_vectorized_env_steps_like_separate_envs_and_resets_what_ends():
    from cotransport.env import CotransportVecEnv

    # A command that changes at 10 ms (the reward is taken against the command in force
    # during the step) and a world so small that environment 0, pushed hard, leaves it.
    scene = cotransport.Scene.default()
    scene.set("events", [{"at": 0.01, "event": {"SetTarget": {"speed": 0.05, "direction_deg": 90.0}}}])
    scene.set("sim.world_radius", 0.05)
    e, steps = 3, 800
    vec = CotransportVecEnv(scene, num_envs=e, max_steps=steps, threads=2)
    singles = [CotransportParallelEnv(scene, max_steps=steps) for _ in range(e)]
    obs, _ = vec.reset(seed=10)
    single_obs = [env.reset(seed=10 + k)[0] for k, env in enumerate(singles)]
    assert obs.shape == (e, 5, 5) and vec._batch.threads == 2
    stacked = lambda k: np.stack([single_obs[k][a] for a in singles[k].possible_agents])
    limit = vec.single_action_space.high
    actions = np.zeros((e,) + limit.shape)
    actions[0, :, 0] = limit[:, 0]
    ended_at = None
    for step in range(steps):
        for k in range(e):
            assert np.array_equal(obs[k], stacked(k)), (step, k)
        obs, rewards, terminated, truncated, infos = vec.step(actions)
        if step == 20:
            assert np.allclose(vec._batch.commands()[:, 1], np.pi / 2)
        for k, env in enumerate(singles):
            o, r, term, trunc, _ = env.step({a: actions[k, i] for i, a in enumerate(env.possible_agents)})
            assert (rewards[k], terminated[k], truncated[k]) == (r["robot_0"], term["robot_0"], trunc["robot_0"]), (step, k)
            single_obs[k] = o
        if terminated[0]:
            # Environment 0 left the world: -100, zero observations kept, reset with seed 10 + E
            # while the others go on.
            assert ended_at is None and rewards[0] == -100.0 and list(infos["_final_obs"]) == [True, False, False]
            assert np.array_equal(infos["final_obs"][0], stacked(0)) and all(o is None for o in infos["final_obs"][1:])
            ended_at = step
            single_obs[0] = singles[0].reset(seed=10 + e)[0]
            assert vec._batch.steps()[0] == 0 and vec._batch.steps()[1] == step + 1
    assert ended_at is not None and 100 < ended_at < steps - 1
    # The last step truncated environments 1 and 2 (steps) and not 0 (restarted).
    assert list(truncated) == [False, True, True] and list(infos["_final_obs"]) == [False, True, True]
    assert np.array_equal(infos["final_obs"][2], stacked(2))
    fresh = CotransportParallelEnv(scene, max_steps=steps).reset(seed=10 + 2 + e)[0]
    assert np.array_equal(obs[2], np.stack([fresh[a] for a in fresh]))
    with pytest.raises(ValueError, match=r"shape \(3, 5, 2\)"):
        vec._batch.act(np.zeros((3, 5, 3)))
    with pytest.raises(ValueError, match="reset: no simulation 7 in a batch of 3"):
        vec._batch.reset([0, 7], [1, 2])
    with pytest.raises(ValueError, match="same number"):
        cotransport._core.Batch([scene._inner, cotransport.Scene.load(SCENES / "paper_experiment.ron")._inner])


def test_the_vectorized_env_is_a_gymnasium_vector_env_with_same_step_autoreset():
    from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv
    from gymnasium.vector.utils import batch_space
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    from cotransport.env import CotransportTeamEnv, CotransportVecEnv

    # Noisy sensors: the observations depend on the seeds.
    scene = cotransport.Scene.load(SCENES / "paper_experiment.ron")
    n = scene.robots
    vec = CotransportVecEnv(scene, num_envs=2, max_steps=3, threads=1)
    assert isinstance(vec, VectorEnv) and vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert vec.observation_space == batch_space(vec.single_observation_space, 2)
    assert vec.action_space == batch_space(vec.single_action_space, 2) and vec.action_space.shape == (2, n, 2)
    # Gymnasium's own vector env in the same mode, over the team as one Env with the same
    # seeds: the same observations, rewards, ends and infos, step for step, to an episode's end.
    sync = SyncVectorEnv([lambda: CotransportTeamEnv(scene, max_steps=3)] * 2, autoreset_mode=AutoresetMode.SAME_STEP)
    obs, _ = vec.reset(seed=[4, 9])
    expected, _ = sync.reset(seed=[4, 9])
    assert not np.array_equal(obs[0], obs[1]), "two seeds, two noise draws"
    push = np.zeros(vec.action_space.shape)
    push[:, :, 0] = 0.01
    for step in range(3):
        assert np.array_equal(obs.reshape(2, -1), expected), step
        obs, rewards, terminated, truncated, infos = vec.step(push)
        expected, r, te, tr, sync_infos = sync.step(push.reshape(2, -1))
        assert np.array_equal(rewards, r) and np.array_equal(terminated, te) and np.array_equal(truncated, tr), step
        if step < 2:
            assert infos == {} and sync_infos == {}, step
    assert truncated.all() and set(infos) == set(sync_infos) == {"final_obs", "_final_obs", "final_info", "_final_info"}
    assert infos["final_obs"].dtype == sync_infos["final_obs"].dtype == object
    assert all(np.array_equal(infos["final_obs"][e].reshape(-1), sync_infos["final_obs"][e]) for e in range(2))
    assert infos["final_info"] == sync_infos["final_info"] and infos["_final_info"].all()
    # Then each starts its next episode with its seed plus E (Gymnasium's reset draws none).
    rows = lambda seed: first_rows(scene, seed)
    assert np.array_equal(obs[0], rows(6)) and np.array_equal(obs[1], rows(11))
    # A reset of one environment only: the other goes on.
    before = obs[1].copy()
    obs, _ = vec.reset(seed=[20, None], options={"reset_mask": np.array([True, False])})
    assert np.array_equal(obs[0], rows(20)) and np.array_equal(obs[1], before)
    with pytest.raises(ValueError, match="reset_mask has shape"):
        vec.reset(options={"reset_mask": [True]})
    with pytest.raises(ValueError, match=r"unknown options \['other'\]"):
        vec.reset(options={"other": 1})
    with pytest.raises(ValueError, match="3 seeds for 2 environments"):
        vec.reset(seed=[1, 2, 3])
    # Gymnasium's vector wrappers take it as one of theirs.
    stats = RecordEpisodeStatistics(CotransportVecEnv(scene, num_envs=2, max_steps=3, threads=1))
    stats.reset(seed=0)
    returns = np.zeros(2)
    for _ in range(3):
        _, rewards, _, _, infos = stats.step(push)
        returns += rewards
    assert list(infos["episode"]["l"]) == [3, 3] and np.allclose(infos["episode"]["r"], returns) and returns[0] < 0
    vec.close()
    assert vec.closed and vec._batch is None
    # An int seed seeds the vector env's own generator too; a reset reopens a closed one.
    obs, _ = vec.reset(seed=3)
    assert vec.np_random_seed == 3 and not vec.closed and np.array_equal(obs[1], rows(4))
    # A None among the seeds is the scene's own seed plus the index.
    obs, _ = vec.reset(seed=[None, 30])
    seed = scene.get("sim.seed")
    assert np.array_equal(obs[0], rows(seed)) and np.array_equal(obs[1], rows(30))


def test_the_stable_baselines3_adapter_speaks_its_vec_env_protocol():
    from cotransport.env import CotransportVecEnv, Sb3VecEnv

    scene = cotransport.Scene.load(SCENES / "paper_experiment.ron")
    sb = Sb3VecEnv(CotransportVecEnv(scene, num_envs=2, max_steps=3, threads=1))
    direct = CotransportVecEnv(scene, num_envs=2, max_steps=3, threads=1)
    assert sb.observation_space.shape == (4, 5) and sb.action_space.shape == (4, 2) and sb.num_envs == 2
    assert sb.seed(5) == [5, 6]
    obs = sb.reset()
    want, _ = direct.reset(seed=5)
    rows = lambda seed: first_rows(scene, seed)
    assert np.array_equal(obs, want) and np.array_equal(obs[0], rows(5)) and np.array_equal(obs[1], rows(6))
    actions = np.full((2, 4, 2), 0.001)
    for step in range(3):
        before = obs
        obs, rewards, dones, infos = sb.step(actions)
        _, r, *_ = direct.step(actions)
        assert rewards.dtype == np.float32 and np.array_equal(rewards, r.astype(np.float32)) and dones.dtype == bool
        if step < 2:
            assert not dones.any() and infos == [{"TimeLimit.truncated": False}] * 2, step
    assert dones.all() and all(i["TimeLimit.truncated"] for i in infos)
    assert all(i["terminal_observation"].shape == (4, 5) for i in infos)
    assert not np.array_equal(infos[0]["terminal_observation"], before[0])
    assert np.array_equal(obs[0], rows(7)) and np.array_equal(obs[1], rows(8))
    assert sb.get_attr("num_agents") == [4, 4] and sb.has_attr("num_agents") and not sb.has_attr("nothing")
    drawn = sb.seed()
    assert sb.env_is_wrapped(object) == [False, False] and drawn[1] == drawn[0] + 1 and isinstance(drawn[0], int)
    sb.set_options([{}, {}])
    with pytest.raises(ValueError, match="take no reset options"):
        sb.set_options({"x": 1})
    with pytest.raises(RuntimeError, match="step_async"):
        sb.step_wait()


def test_the_stable_baselines3_adapter_is_one_of_its_vec_envs():
    sb3 = pytest.importorskip(
        "stable_baselines3", reason="Stable-Baselines3 pulls PyTorch (about 1 GB), which CI does not install"
    )
    from cotransport.env import CotransportVecEnv, to_sb3

    vec = to_sb3(CotransportVecEnv(cotransport.Scene.default(), num_envs=2, max_steps=3, threads=1))
    assert isinstance(vec, sb3.common.vec_env.VecEnv)
    monitored = sb3.common.vec_env.VecMonitor(vec)
    monitored.reset()
    for _ in range(3):
        *_, infos = monitored.step(np.zeros((2, 5, 2)))
    assert all(i["episode"]["l"] == 3 for i in infos)


def test_the_vectorized_env_seeds_environment_e_with_seed_plus_e_and_restarts_with_plus_e():
    from cotransport.env import CotransportVecEnv

    # Noisy sensors: the first readings depend on the seed.
    scene = cotransport.Scene.load(SCENES / "paper_experiment.ron")
    vec = CotransportVecEnv(scene, num_envs=2, max_steps=3, threads=1)
    obs, _ = vec.reset(seed=5)
    rows = lambda seed: first_rows(scene, seed)
    assert np.array_equal(obs[0], rows(5)) and np.array_equal(obs[1], rows(6))
    assert not np.array_equal(obs[0][:, :3], obs[1][:, :3])
    for _ in range(3):
        obs, _, _, truncated, _ = vec.step(np.zeros((2, 4, 2)))
    assert truncated.all()
    assert np.array_equal(obs[0], rows(7)) and np.array_equal(obs[1], rows(8))
    with pytest.raises(TypeError, match="got int"):
        cotransport.Simulation(scene, controller=3)


def test_under_a_python_law_every_robot_has_the_broadcast_target_whatever_its_role():
    # Roles are read by the Rust leader-follower laws only (they remove followers' receivers):
    # a Python law says so, naming the fields.
    scene = cotransport.Scene.load(SCENES / "intent_followers.ron")
    assert scene.get("robots.1.role") == "Follower"
    with pytest.warns(UserWarning, match=r"robots\[1\].role, robots\[2\].role.*: Follower is read only"):
        sim = cotransport.Simulation(scene, controller="external")
    rows = sim.sense()
    assert np.all(rows[:, 3] == scene.get("target.speed")) and np.all(rows[:, 4] == 0.0)


def test_the_readme_python_examples_run(tmp_path, monkeypatch):
    # Every ```python block of the README, docs/python.md, docs/checkpoints.md, docs/clusters.md (a local
    # Ray) and docs/learned_policy.md, in order, in one namespace (a later block uses what an earlier one made), from a folder with the
    # repository's scenes; figures off screen.
    import re

    pytest.importorskip("matplotlib")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scenes").symlink_to(SCENES)
    (tmp_path / "assets").symlink_to(ROOT / "assets")
    # The README's example, then the pages', in order.
    blocks = [
        (name, block)
        for name in ("README.md", "docs/python.md", "docs/checkpoints.md", "docs/clusters.md", "docs/learned_policy.md")
        for block in re.findall(r"```python\n(.*?)```", (ROOT / name).read_text(), flags=re.S)
    ]
    assert [name for name, _ in blocks].count("README.md") == 1 and len(blocks) >= 4
    namespace = {}
    import importlib.util

    for name, block in blocks:
        if "import ray" in block and importlib.util.find_spec("ray") is None:
            continue  # Ray is optional: docs/clusters.md's block runs where it is installed (CI)
        exec(compile(block, name, "exec"), namespace)
    assert (tmp_path / "runs" / "py" / "summary.json").exists()
    assert (tmp_path / "runs" / "trials" / "trials.csv").exists()


def test_a_push_scene_from_python_writes_the_cli_files_and_reads_its_cameras(tmp_path):
    steps = 3000
    cli, py = tmp_path / "cli", tmp_path / "py"
    scene_path = SCENES / "push_box.ron"
    subprocess.run(
        [str(BINARY), "--scene", str(scene_path), "--steps", str(steps), "--out", str(cli)],
        check=True,
        capture_output=True,
    )
    sim = cotransport.Simulation(cotransport.Scene.load(scene_path), out=py)
    sim.run(steps)
    cams = sim.camera_readings()
    summary = sim.finish()
    assert filecmp.cmp(cli / "robots.csv", py / "robots.csv", shallow=False)
    assert summary["success"] is False and len(summary["push_time_s"]) == 20
    # The camera's columns are robots.csv's at the last recorded row (3 s: 3000 steps, the
    # readings then held since step 2901).
    assert cams.shape == (20, 4)
    header = (py / "robots.csv").read_text().splitlines()[0].split(",")
    last = [l.split(",") for l in (py / "robots.csv").read_text().splitlines()[-20:]]
    cols = [header.index(c) for c in ("load_seen", "load_bearing", "load_range", "goal_seen")]
    recorded = np.array([[float(r[c]) for c in cols] for r in last])
    assert np.allclose(cams, recorded, atol=1e-8)
    assert cams[:, 0].sum() > 0 and set(np.unique(cams[:, 3])) <= {0.0, 1.0}
