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
    # Three chunks: not the local backend's split (two threads), and the scene's own seed once.
    for s, count, seed in ((scene, 5, 7), (noisy, 4, None)):
        local, local_summary = cotransport.trials(s, count, out=tmp_path / f"local_{s.name}", steps=2000, seed=seed)
        remote, remote_summary = cotransport.trials(s, count, out=tmp_path / f"ray_{s.name}", steps=2000, seed=seed,
                                                    backend="ray", chunks=3)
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
    # Bearing biases drawn from each trial's seed: a Python law's trials must be seeded as the
    # Rust laws' are for the numpy law's row to equal the Rust one's.
    scene = cotransport.Scene.load(ROOT / "scenes" / "consensus_5.ron")
    law = cotransport.policy_law(ROOT / "assets" / "policies" / "learned.npz")
    controllers = ["sliding_mode", ("numpy_smc", cotransport.sliding_mode()), "pi", "proportional", ("learned", law)]
    local = cotransport.compare(scene, controllers, out=tmp_path / "local", trials=2, steps=3000)
    remote = cotransport.compare(scene, controllers, out=tmp_path / "ray", trials=2, steps=3000, backend="ray")
    pd.testing.assert_frame_equal(local, remote, check_exact=True)
    assert list(local["controller"]) == ["sliding_mode", "numpy_smc", "pi", "proportional", "learned"]
    assert list(local["status"]) == ["ok"] * 5 and list(local["runs"]) == [2] * 5
    assert local.loc[4, "gains"] == "policy learned.npz: s1,s2 / 0.01 m/s -> 16 tanh -> 2 tanh x 0.1 N"
    # The two trials differ (so their seeds matter): one trial alone is another row.
    one = cotransport.compare(scene, ["sliding_mode"], out=tmp_path / "one", trials=1, steps=3000)
    assert one.loc[0, "max_lateral_drift_m"] != local.loc[0, "max_lateral_drift_m"]
    # The numpy sliding-mode law is the Rust one: the same metrics to the file's digits.
    metrics = [c for c in local.columns if c not in ("controller", "status", "runs", "gains", "error")]
    a, b = local.loc[0, metrics], local.loc[1, metrics]
    assert ((a == b) | (a.isna() & b.isna())).all(), (a, b)
    # PI is another law: its row differs.
    assert local.loc[2, "mean_effort_n"] != local.loc[0, "mean_effort_n"]
    assert (tmp_path / "local" / "numpy_smc" / "trial_001" / "summary.json").is_file()
    assert (tmp_path / "local" / "pi" / "trial_000" / "load.csv").is_file()


def _parent(pid: int) -> int:
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return 0


def _worker_running(task: str):
    """The pid of a worker process of this test's Ray (a descendant of this process) now
    running `task` (Ray titles it `ray::<task>`)."""
    me = os.getpid()
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
        except OSError:
            continue
        if cmdline.startswith(f"ray::{task}".encode()):
            p = int(pid)
            while p > 1 and p != me:
                p = _parent(p)
            if p == me:
                return int(pid)
    return None


def test_a_killed_worker_is_retried_and_the_sweep_is_complete_and_equal(local_ray, tmp_path):
    scene = cotransport.Scene.load(PAPER)
    sets = {"k": "0.2:0.5:0.1", "seed": [1, 2]}
    steps = 400_000  # 400 s of the paper scene: a chunk of two points runs for seconds
    local = cotransport.sweep(scene, sets, out=tmp_path / "local", steps=steps)
    killed = []

    def kill_one():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            pid = _worker_running("sweep_shard_task")
            if pid is not None:
                time.sleep(0.2)  # mid-chunk, not at its start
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


def test_backend_and_controller_errors_name_the_cause(local_ray, tmp_path):
    scene = cotransport.Scene.load(PAPER)
    with pytest.raises(ValueError, match=r'^backend=\'dask\': give "local" \(this machine\'s threads\) or "ray" \(a Ray cluster\)$'):
        cotransport.sweep(scene, {"k": [0.4]}, out=tmp_path / "a", backend="dask")
    with pytest.raises(ValueError, match=r"^--controllers: "):
        cotransport.compare(scene, ["sliding_mode", "no_such_law"], out=tmp_path / "b", steps=10)
    assert not (tmp_path / "b").exists()
    with pytest.raises(ValueError, match=r"^compare: 'python' is a Python law's slot: give the law itself, as \(name, law\)$"):
        cotransport.compare(scene, ["python"])
    with pytest.raises(ValueError, match=r"^compare: 'a,b' cannot name a controller \(a folder and a cell of compare.csv"):
        cotransport.compare(scene, [("a,b", cotransport.sliding_mode())], out=tmp_path / "d")
    with pytest.raises(ValueError, match=r"^compare: 'new\\nline' cannot name a controller"):
        cotransport.compare(scene, [("new\nline", cotransport.sliding_mode())], out=tmp_path / "d")
    assert not (tmp_path / "d").exists()
    for bad, name in ((0, "trials"), (-1, "trials"), (2.5, "trials")):
        with pytest.raises(ValueError, match=rf"^{name} must be a whole number of at least 1, got {bad}$"):
            cotransport.compare(scene, ["sliding_mode"], trials=bad)
    for kwargs, message in (({"chunks": 0, "backend": "ray"}, "chunks must be a whole number of at least 1, got 0"),
                            ({"chunks": 2}, 'chunks= is for backend="ray"'),
                            ({"threads": 2, "backend": "ray"}, "threads= is for the local backend"),
                            ({"steps": -5}, "steps must be a whole number of at least 1, got -5")):
        with pytest.raises(ValueError, match="^" + message.replace("(", "\\(")):
            cotransport.sweep(scene, {"k": [0.4]}, out=tmp_path / "e", **kwargs)
        with pytest.raises(ValueError, match="^" + message.replace("(", "\\(")):
            cotransport.trials(scene, 2, out=tmp_path / "e", **kwargs)
    with pytest.raises(ValueError, match=r"^count must be a whole number of at least 1, got 0$"):
        cotransport.trials(scene, 0, out=tmp_path / "e")
    assert not (tmp_path / "e").exists()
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


def test_errors_on_ray_are_the_local_ones_and_the_folder_is_claimed_first(local_ray, tmp_path):
    scene = cotransport.Scene.load(PAPER)
    # A task's error is raised as itself: the local backend's one line.
    for backend in ("local", "ray"):
        with pytest.raises(ValueError) as info:
            cotransport.sweep(scene, {"no_such_param": [1]}, out=tmp_path / backend, steps=100, backend=backend)
        assert "\n" not in str(info.value) and "no_such_param" in str(info.value), str(info.value)
    # A folder of another kind of result is refused before any chunk is sent.
    frame, _ = cotransport.trials(scene, 2, out=tmp_path / "t", steps=100)
    with pytest.raises(ValueError, match=r"it holds the files of trials \(trials.csv\)"):
        cotransport.compare(scene, [("numpy", cotransport.sliding_mode())], out=tmp_path / "t", steps=100,
                            backend="ray")
    with pytest.raises(ValueError, match=r"it holds the files of trials \(trials.csv\)"):
        cotransport.compare(scene, [("numpy", cotransport.sliding_mode())], out=tmp_path / "t", steps=100)
    assert not (tmp_path / "t" / "numpy").exists()
    # An existing sweep is not overwritten on Ray either.
    cotransport.sweep(scene, {"k": [0.4]}, out=tmp_path / "s", steps=100, backend="ray")
    with pytest.raises(ValueError, match=r"sweep.csv exists: pass --resume"):
        cotransport.sweep(scene, {"k": [0.4]}, out=tmp_path / "s", steps=100, backend="ray")
    # A law that does not pickle cannot go to a worker: said in one line, before anything runs.
    import threading as _t
    lock = _t.Lock()

    def unpicklable(obs, lock=lock):
        return np.zeros((len(obs), 2))

    with pytest.raises(ValueError, match=r"^compare: the law 'locked' does not pickle, so it cannot go to a Ray worker"):
        cotransport.compare(scene, [("locked", unpicklable)], out=tmp_path / "u", steps=100, backend="ray")
    assert not (tmp_path / "u").exists()
    with pytest.raises(ValueError, match=r"^compare: 'load.csv' cannot name a controller: it is the name of a result's"):
        cotransport.compare(scene, [("load.csv", cotransport.sliding_mode())], out=tmp_path / "v", steps=100)
    assert not (tmp_path / "v").exists()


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
