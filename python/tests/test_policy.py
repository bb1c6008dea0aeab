"""The learned law (issue 30): cotransport.policy.policy_law, the shipped
assets/policies/learned.npz and python/examples/train.py."""

import json
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cotransport
from cotransport.policy import PolicyLaw, forces, policy_law

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "assets" / "policies" / "learned.npz"
TRAIN = ROOT / "python" / "examples" / "train.py"
PAPER = ROOT / "scenes" / "paper_point_mass.ron"


def random_rows(rng, n):
    """``n`` plausible sensor rows: vx, vy (m/s), heading (rad), v_des (m/s), phi (rad)."""
    return np.column_stack([rng.normal(0.0, 0.1, n), rng.normal(0.0, 0.1, n), rng.uniform(-np.pi, np.pi, n),
                            rng.uniform(0.05, 0.2, n), rng.uniform(-np.pi, np.pi, n)])


# 1. The shipped policy loads; bad files give one clear line.

def test_shipped_policy_loads_and_pickles():
    law = policy_law(POLICY)
    assert isinstance(law, PolicyLaw) and law.kind == "point_mass"
    meta = law.metadata
    for key in ("command", "seed", "iterations", "objective", "architecture", "features"):
        assert key in meta, f"{POLICY} lacks the metadata array {key!r}"
    assert "train.py" in meta["command"] and "--quick" not in meta["command"], meta["command"]
    assert int(meta["iterations"]) >= 20 and np.isfinite(meta["objective"])
    rows = random_rows(np.random.default_rng(0), 7)
    u = law(rows)
    assert u.shape == (7, 2) and u.dtype == np.float64 and np.all(np.isfinite(u))
    assert np.all(np.hypot(u[:, 0], u[:, 1]) <= np.sqrt(2) * law.force_scale + 1e-12)
    again = pickle.loads(pickle.dumps(law))
    assert np.array_equal(again(rows), u)
    cloudpickle = pytest.importorskip("cloudpickle")
    assert np.array_equal(cloudpickle.loads(cloudpickle.dumps(law))(rows), u)


def _error(path) -> str:
    with pytest.raises(ValueError) as info:
        policy_law(path)
    message = str(info.value)
    assert "\n" not in message, f"not one line: {message!r}"
    assert str(path) in message, f"the message does not name the path: {message!r}"
    return message


def _save_good_except(path, **changes):
    good = dict(np.load(POLICY, allow_pickle=False))
    good.update(changes)
    for key in [k for k, v in changes.items() if v is None]:
        del good[key]
    np.savez(path, **good)
    return path


def test_bad_policy_files_give_a_clear_error(tmp_path):
    assert "no such policy file" in _error(tmp_path / "absent.npz")
    assert "a folder, not a policy file" in _error(tmp_path)
    np.save(tmp_path / "single.npy", np.zeros(3))
    assert "not an archive of named arrays" in _error(tmp_path / "single.npy")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"these are not the arrays you are looking for")
    assert "not a policy .npz file" in _error(junk)
    msg = _error(_save_good_except(tmp_path / "no_w2.npz", W2=None))
    assert "missing array(s) W2" in msg, msg
    msg = _error(_save_good_except(tmp_path / "shape.npz", W1=np.zeros((3, 16))))
    assert "W1 has shape (3, 16)" in msg, msg
    msg = _error(_save_good_except(tmp_path / "b2.npz", b2=np.zeros(3)))
    assert "b2 has shape (3,)" in msg, msg
    msg = _error(_save_good_except(tmp_path / "nan.npz", b1=np.full(16, np.nan)))
    assert "b1 is not finite" in msg, msg
    msg = _error(_save_good_except(tmp_path / "kind.npz", kind=np.str_("diff_drive")))
    assert "point-mass" in msg and "'diff_drive'" in msg, msg
    msg = _error(_save_good_except(tmp_path / "scale.npz", speed_scale=np.float64(-1.0)))
    assert "must be > 0" in msg, msg


# 2. Decentralization: robot i's command depends on row i alone, bit for bit.

def _rows_that_leak(law, rng, n, robots):
    """The robots among ``robots`` whose command changes when every other row changes."""
    rows = random_rows(rng, n)
    base = law(rows)
    leaks = []
    for i in robots:
        for _ in range(3):
            other = random_rows(rng, n)
            other[i] = rows[i]
            if not np.array_equal(law(other)[i], base[i]):
                leaks.append(i)
                break
    return leaks


@pytest.mark.parametrize("n", [2, 3, 5, 8, 31])
def test_command_depends_on_own_row_only(n):
    law = policy_law(POLICY)
    rng = np.random.default_rng(n)
    robots = sorted({0, n // 2, n - 1})
    assert _rows_that_leak(law, rng, n, robots) == []
    # The row alone (a team of one) gives the same command, bit for bit.
    rows = random_rows(rng, n)
    full = law(rows)
    for i in robots:
        assert np.array_equal(law(rows[i:i + 1])[0], full[i])

    # The check catches a law that mixes rows, even by 1e-12 N.
    def mixing(obs):
        return law(obs) + 1e-12 * np.mean(obs[:, :2], axis=0)

    assert _rows_that_leak(mixing, np.random.default_rng(n), n, robots) == robots


def test_training_evaluates_the_shipped_function():
    """train.py evaluates a population with forces() on (E, N, 5) batches and per-environment
    weights; the shipped law on each team's rows gives the same forces, bit for bit."""
    law = policy_law(POLICY)
    rng = np.random.default_rng(3)
    obs = np.stack([random_rows(rng, 6) for _ in range(4)])  # 4 environments of 6 robots
    stack = lambda a: np.repeat(a[None], 4, axis=0)
    batched = forces(obs, stack(law.W1), stack(law.b1), stack(law.W2), stack(law.b2), law.speed_scale,
                     law.force_scale)
    for e in range(4):
        assert np.array_equal(batched[e], law(obs[e]))


# 3. On the paper's scene the load's velocity stays within 10 % of v_des after 5 s.

def test_paper_scene_tracks_within_ten_percent(tmp_path):
    scene = cotransport.Scene.load(PAPER)
    law = policy_law(POLICY)
    sim = cotransport.Simulation(scene, controller=law, out=tmp_path)
    sim.run(int(round(20.0 / scene.dt)))  # 20 s
    state = sim.load_state()
    summary = sim.finish()
    assert summary["status"] == "complete"
    import pandas as pd

    load = pd.read_csv(tmp_path / "load.csv")
    assert load["t"].iloc[-1] == pytest.approx(20.0)
    v_des, phi = load["v_des"].to_numpy(), load["phi"].to_numpy()
    vx, vy = load["vx"].to_numpy(), load["vy"].to_numpy()
    error = np.hypot(vx - v_des * np.cos(phi), vy - v_des * np.sin(phi)) / v_des
    speed_error = np.abs(np.hypot(vx, vy) - v_des) / v_des
    after = load["t"].to_numpy() > 5.0
    worst, worst_speed = error[after].max(), speed_error[after].max()
    report = (f"max |v_load - v_des e_phi| / v_des after 5 s: {worst:.2e}; max | |v_load| - v_des | / v_des: "
              f"{worst_speed:.2e}; final {error[-1]:.2e} ({after.sum()} rows after 5 s)")
    assert worst <= 0.1, report  # the bound
    assert worst_speed <= 0.1, report
    # What the shipped law reaches: 5.0e-7 (speed only 3.1e-7); a margin of 20.
    assert worst <= 1e-5 and worst_speed <= 1e-5, report
    # The recorder and the simulation agree on the last state.
    assert state["vx"] == pytest.approx(vx[-1], abs=1e-8) and state["vy"] == pytest.approx(vy[-1], abs=1e-8)
    print(report)


def test_policy_drives_the_vector_environment():
    """``law(obs)`` on every team's rows as the actions of a CotransportVecEnv: after 2 s the
    team reward (0 is perfect) is near 0 on the paper's scene and on a heavier one."""
    from cotransport.env import CotransportVecEnv

    law = policy_law(POLICY)
    heavy = cotransport.Scene.load(PAPER)
    heavy.set("load.mass", 2.0)
    heavy.set("target.direction_deg", -120.0)
    env = CotransportVecEnv(scenes=[cotransport.Scene.load(PAPER), heavy], max_steps=5000)
    obs, _ = env.reset(seed=0)
    for _ in range(2000):
        e, n, _ = obs.shape
        obs, rewards, terminated, truncated, _ = env.step(law(obs.reshape(e * n, 5)).reshape(e, n, 2))
        assert not terminated.any()
    assert np.all(rewards > -0.1), rewards
    # Measured about -1e-6 on both; a margin of 100.
    assert np.all(rewards > -1e-4), rewards


# 4. train.py --quick finishes within 120 s and learns.

def test_quick_training_improves(tmp_path):
    out, log = tmp_path / "quick.npz", tmp_path / "quick.json"
    subprocess.run([sys.executable, str(TRAIN), "--quick", "--seed", "3", "--out", str(out), "--log", str(log)],
                   check=True, timeout=120, cwd=ROOT, capture_output=True)
    data = json.loads(log.read_text())
    objective = np.array(data["objective"])  # the centre's, on each iteration's teams
    held_out = np.array(data["held_out"])  # the centre's, on the same held-out teams every iteration
    n = len(objective)
    assert n == data["settings"]["iterations"] >= 8 and len(held_out) == n
    quarter = max(n // 4, 2)
    # On the iteration's own (changing) teams: the last quarter beats the first iteration.
    assert objective[-quarter:].mean() > objective[0], objective
    # On fixed teams, the trend is up and the gain large: a script drawing random parameters
    # each iteration would have no trend (rank correlation near 0) and no gain on average.
    gain = held_out[-quarter:].mean() - held_out[0]
    ranks = np.argsort(np.argsort(held_out))
    trend = np.corrcoef(ranks, np.arange(n))[0, 1]
    assert gain > 0.1 and trend > 0.6, f"held-out objective {held_out}: gain {gain:.3f}, rank correlation {trend:.2f}"
    assert data["validation"]["final"] > data["validation"]["initial"] + 0.1
    law = policy_law(out)
    assert law.metadata["objective"] == pytest.approx(data["validation"]["final"])
    assert "--quick" in law.metadata["command"] and int(law.metadata["seed"]) == 3
