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
    # Row i: robot i's own target (the broadcast command) and heading.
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
    with pytest.raises(ValueError, match="give the function"):
        cotransport.Simulation(external)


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
    # The observations are ideal (noise-free) and this action ignores them, so another seed
    # replays the same episode too: the seed reaches the scene's sensors, radio and bearings.
    assert episode(4) == first and env.sim.scene.get("sim.seed") == 4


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
    assert sim.robot_columns[7:] == ["tau_r", "tau_l"]
    # Right wheel as asked (half the limit), left clamped to -max_torque: a turn.
    assert np.allclose(torques[:, 0], 0.5 * limits, rtol=1e-12) and np.allclose(torques[:, 1], -limits, rtol=1e-12)
    assert abs(sim.measurements()[0, 2] - scene.get("load.pose.theta_deg") * np.pi / 180) > 1e-3


def test_the_observation_after_a_step_is_what_the_law_is_given_at_the_next():
    for name in ["paper_point_mass.ron", "paper_pheeno.ron"]:
        scene = cotransport.Scene.load(SCENES / name)
        given = []

        def law(obs):
            given.append(obs.copy())
            return np.full((len(obs), 2), 0.002)

        sim = cotransport.Simulation(scene, controller=law)
        after = []
        for _ in range(50):
            sim.step()
            after.append(sim.measurements())
        for k in range(49):
            assert np.array_equal(after[k], given[k + 1]), (name, k)
        assert not np.array_equal(given[0], given[49])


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
