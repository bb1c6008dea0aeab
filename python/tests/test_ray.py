"""Ray beside the local backend: trials, sweeps and comparisons give the same DataFrames row for
row, a killed worker's chunk is retried to the same result, and bad arguments are refused."""

import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import cotransport

ray = pytest.importorskip("ray")

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenes" / "paper_point_mass.ron"


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_trials_on_ray_equal_the_local_trials(local_ray, tmp_path):
    scene = cotransport.Scene.load(PAPER)
    # A noisy scene, so that the trials differ from each other and their order matters.
    noisy = cotransport.Scene.load(ROOT / "scenes" / "paper_experiment.ron")
    for s, count in ((scene, 5), (noisy, 3)):
        local, local_summary = cotransport.trials(s, count, out=tmp_path / f"local_{s.name}", steps=2000, seed=7)
        remote, remote_summary = cotransport.trials(s, count, out=tmp_path / f"ray_{s.name}", steps=2000, seed=7,
                                                    backend="ray", chunks=2)
        pd.testing.assert_frame_equal(local, remote, check_exact=True)
        assert len(local) > 10
        for key in ("final_speed_m_s", "final_heading_deg", "final_x_m", "final_y_m", "seeds", "complete"):
            assert local_summary[key] == remote_summary[key], key
        # The trials' own folders are the local backend's alone.
        assert (tmp_path / f"local_{s.name}" / "trial_000" / "load.csv").is_file()
        assert not (tmp_path / f"ray_{s.name}" / "trial_000").exists()
    # The noisy trials really differ (so the equality above is of something).
    assert remote["speed_std"].max() > 0.0


def test_a_sweep_on_ray_equals_the_local_sweep(local_ray, tmp_path):
    scene = cotransport.Scene.load(PAPER)
    sets = {"k": "0.1:0.4:0.1", "speed": [0.05, 0.1]}
    local = cotransport.sweep(scene, sets, out=tmp_path / "local", steps=3000)
    remote = cotransport.sweep(scene, sets, out=tmp_path / "ray", steps=3000, backend="ray", chunks=3)
    assert len(local) == 8 and list(local["point"]) == list(range(8))
    pd.testing.assert_frame_equal(local, remote, check_exact=True)
    assert local["converged_at_s"].nunique() > 1


def test_compare_on_ray_equals_local_with_python_laws_beside_rust_ones(local_ray, tmp_path):
    scene = cotransport.Scene.load(PAPER)
    controllers = ["sliding_mode", ("numpy_smc", cotransport.sliding_mode()), "pi", "proportional"]
    local = cotransport.compare(scene, controllers, out=tmp_path / "local", trials=2, steps=3000)
    remote = cotransport.compare(scene, controllers, out=tmp_path / "ray", trials=2, steps=3000, backend="ray")
    pd.testing.assert_frame_equal(local, remote, check_exact=True)
    assert list(local["controller"]) == ["sliding_mode", "numpy_smc", "pi", "proportional"]
    assert list(local["status"]) == ["ok"] * 4 and list(local["runs"]) == [2] * 4
    # The numpy sliding-mode law is the Rust one: the same metrics to the file's digits.
    metrics = [c for c in local.columns if c not in ("controller", "status", "runs", "gains", "error")]
    a, b = local.loc[0, metrics], local.loc[1, metrics]
    assert ((a == b) | (a.isna() & b.isna())).all(), (a, b)
    # PI is another law: its row differs.
    assert local.loc[2, "mean_effort_n"] != local.loc[0, "mean_effort_n"]
    assert (tmp_path / "local" / "numpy_smc" / "trial_001" / "summary.json").is_file()
    assert (tmp_path / "local" / "pi" / "trial_000" / "load.csv").is_file()


def _worker_running(task: str):
    """The pid of a Ray worker process now running `task` (Ray titles it `ray::<task>`)."""
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
        except OSError:
            continue
        if cmdline.startswith(f"ray::{task}".encode()):
            return int(pid)
    return None


def test_a_killed_worker_is_retried_and_the_sweep_is_complete_and_equal(local_ray, tmp_path):
    scene = cotransport.Scene.load(PAPER)
    sets = {"k": "0.2:0.5:0.1", "seed": [1, 2]}
    steps = 100_000
    local = cotransport.sweep(scene, sets, out=tmp_path / "local", steps=steps)
    killed = []

    def kill_one():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            pid = _worker_running("sweep_shard_task")
            if pid is not None:
                time.sleep(0.2)  # mid-chunk (a chunk runs about 1 s), not at its start
                if _worker_running("sweep_shard_task") == pid:
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
                    return
            time.sleep(0.005)

    killer = threading.Thread(target=kill_one)
    killer.start()
    remote = cotransport.sweep(scene, sets, out=tmp_path / "ray", steps=steps, backend="ray", chunks=4)
    killer.join()
    assert killed, "no Ray worker was seen running a shard"
    assert not Path(f"/proc/{killed[0]}").exists() or b"zombie" in Path(f"/proc/{killed[0]}/status").read_bytes().lower()
    assert len(remote) == 8
    pd.testing.assert_frame_equal(local, remote, check_exact=True)


def test_backend_and_controller_errors_name_the_cause(tmp_path):
    scene = cotransport.Scene.load(PAPER)
    with pytest.raises(ValueError, match=r'^backend=\'dask\': give "local" \(this machine\'s threads\) or "ray" \(a Ray cluster\)$'):
        cotransport.sweep(scene, {"k": [0.4]}, out=tmp_path / "a", backend="dask")
    with pytest.raises(ValueError, match=r"^--controllers: "):
        cotransport.compare(scene, ["sliding_mode", "no_such_law"], out=tmp_path / "b", steps=10)
    assert not (tmp_path / "b").exists()
    with pytest.raises(ValueError, match=r"^compare: 'python' is a Python law's slot: give the law itself, as \(name, law\)$"):
        cotransport.compare(scene, ["python"])
    with pytest.raises(ValueError, match=r"^compare: numpy is named twice$"):
        cotransport.compare(scene, [("numpy", cotransport.sliding_mode()), ("numpy", cotransport.sliding_mode())])
    with pytest.raises(TypeError, match=r"^compare: a controller is a Rust law's key or \(name, law\), got 3$"):
        cotransport.compare(scene, [3])
    # The learned policy drives point masses: a Pheeno team is refused before anything runs.
    law = cotransport.policy_law(ROOT / "assets" / "policies" / "learned.npz")
    pheenos = cotransport.Scene.load(ROOT / "scenes" / "paper_pheeno.ron")
    message = r"^controller: this law drives PointMass robots; the scene's robots are DiffDrive$"
    with pytest.raises(ValueError, match=message):
        cotransport.compare(pheenos, ["heading_speed", ("learned", law)], out=tmp_path / "c")
    assert not (tmp_path / "c").exists()
    with pytest.raises(ValueError, match=message):
        cotransport.Simulation(pheenos, controller=law)


def test_a_python_law_that_fails_gives_a_failed_row_not_an_exception(tmp_path):
    scene = cotransport.Scene.load(PAPER)

    def bad(obs):
        return np.full((len(obs), 2), np.nan)

    frame = cotransport.compare(scene, ["sliding_mode", ("bad", bad)], out=tmp_path, steps=200)
    assert list(frame["status"]) == ["ok", "failed"]
    assert frame.loc[1, "error"] == (
        "ValueError: the controller gave robot 0 a non-finite command at step 0: [NaN, NaN] (a command must be finite)")
    assert frame.loc[1, "runs"] == 0 and np.isnan(frame.loc[1, "converged_at_s"])
    assert not (tmp_path / "bad" / "load.csv").exists() and (tmp_path / "sliding_mode" / "load.csv").is_file()
