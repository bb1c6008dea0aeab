"""Snapshots from Python: a simulation, a ParallelEnv and a batch's environment saved at a
step and restored go on exactly as the original (run by .ci/run)."""

from pathlib import Path

import numpy as np
import pytest

import cotransport
from cotransport.env import CotransportParallelEnv, CotransportVecEnv

SCENES = Path(__file__).resolve().parents[2] / "scenes"
WALL = ("wall_s", "steps_per_s", "real_time_factor")


def _future(sim, steps):
    """What a simulation does over its next ``steps``: every robot's state and the load's,
    step by step, and its summary less the wall-clock fields."""
    rows = []
    for _ in range(steps):
        sim.step()
        load = sim.load_state()
        rows.append(np.concatenate([sim.robot_states().ravel(), [load[k] for k in sorted(load)]]))
    summary = {k: v for k, v in sim.summary().items() if k not in WALL}
    return np.array(rows), summary


@pytest.mark.parametrize("name", ["paper_point_mass.ron", "pheeno_compass_fault.ron", "consensus_lossy_20.ron", "push_box.ron"])
def test_a_restored_simulation_steps_on_as_the_original_and_twice_alike(name):
    scene = cotransport.Scene.load(SCENES / name)
    k = 700
    sim = cotransport.Simulation(scene)
    sim.run(k)
    data = sim.snapshot()
    assert isinstance(data, bytes)
    original = _future(sim, k)
    first = cotransport.Simulation.restore(data)
    second = cotransport.Simulation.restore(data)
    assert first.steps == k
    for restored in (_future(first, k), _future(second, k)):
        assert np.array_equal(restored[0], original[0])
        assert restored[1] == original[1]
    # And a simulation not given the state does not (the test can fail).
    fresh = cotransport.Simulation(scene)
    fresh.run(k // 2)
    assert not np.array_equal(_future(fresh, k)[0], original[0])


def test_a_python_law_and_an_external_team_restore_with_their_commands():
    scene = cotransport.Scene.load(SCENES / "paper_point_mass.ron")
    law = cotransport.sliding_mode()
    sim = cotransport.Simulation(scene, controller=law)
    sim.run(500)
    data = sim.snapshot()
    with pytest.raises(ValueError, match="restore\\(data, controller=fn\\)"):
        cotransport.Simulation.restore(data)
    original = _future(sim, 300)
    assert np.array_equal(_future(cotransport.Simulation.restore(data, controller=law), 300)[0], original[0])

    ext = cotransport.Simulation(scene, controller="external")
    for _ in range(200):
        ext.act(law(ext.sense()))
    rows = ext.sense()  # a snapshot between the halves of a step
    data = ext.snapshot()
    copy = cotransport.Simulation.restore(data)
    assert copy.mid_step and np.array_equal(copy.measurements(), rows)
    for _ in range(200):
        a, b = ext.sense(), copy.sense()
        assert np.array_equal(a, b)
        ext.act(law(a))
        copy.act(law(b))
    assert ext.load_state() == copy.load_state()


def test_a_bad_snapshot_is_one_line():
    sim = cotransport.Simulation(cotransport.Scene.default())
    sim.run(10)
    data = bytearray(sim.snapshot())
    data[len(data) // 2] ^= 1
    with pytest.raises(ValueError, match="^the snapshot: corrupt: its state does not match its checksum$"):
        cotransport.Simulation.restore(bytes(data))
    with pytest.raises(ValueError, match="^the snapshot: truncated"):
        cotransport.Simulation.restore(bytes(data[: len(data) - 10]))


def test_a_parallel_env_loads_its_saved_state():
    env = CotransportParallelEnv(cotransport.Scene.load(SCENES / "pheeno_compass_fault.ron"), max_steps=900)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    actions = [{a: rng.uniform(-1e-3, 1e-3, 2) for a in env.possible_agents} for _ in range(400)]
    for a in actions[:200]:
        env.step(a)
    state = env.save_state()

    def rollout():
        out = []
        for a in actions[200:]:
            obs, rewards, *_ = env.step(a)
            out.append((np.array([obs[x] for x in env.possible_agents]), rewards[env.possible_agents[0]]))
        return out

    first = rollout()
    env.load_state(state)
    second = rollout()
    assert all(np.array_equal(a[0], b[0]) and a[1] == b[1] for a, b in zip(first, second))


@pytest.mark.parametrize("name", ["paper_point_mass.ron", "paper_pheeno.ron", "post_hit.ron"])
def test_a_batch_environment_loads_its_own_or_anothers_state(name):
    # Point masses share the batch's rapier world; Pheenos have one each; post_hit's load
    # meets an obstacle (contacts name the arena's entities).
    scene = cotransport.Scene.load(SCENES / name)
    vec = CotransportVecEnv(scene, num_envs=3, max_steps=100_000, threads=1)
    vec.reset(seed=5)
    limit = float(vec.single_action_space.high.max())
    rng = np.random.default_rng(1)
    actions = rng.uniform(-0.3 * limit, 0.3 * limit, size=(300, 3, scene.robots, 2))
    for a in actions[:100]:
        vec.step(a)
    state = vec.save_state(1)

    def rollout():
        return np.array([vec.step(a)[0] for a in actions[100:]])

    first = rollout()
    vec.load_state(1, state)
    again = rollout()
    assert np.array_equal(first[:, 1], again[:, 1])
    # Environment 1's state given to environment 0, with environment 1's actions.
    vec.load_state(0, state)
    moved = np.array([vec.step(np.stack([a[1], a[1], a[2]]))[0] for a in actions[100:]])
    assert np.array_equal(moved[:, 0], first[:, 1])
    # And into a single simulation.
    sim = cotransport.Simulation.restore(state["simulation"])
    for a in actions[100:110]:
        sim.act(a[1])
        sim.sense()
    assert np.array_equal(sim.measurements(), first[9, 1])


def test_a_simulations_state_goes_into_a_batch_and_a_refused_one_changes_nothing():
    scene = cotransport.Scene.load(SCENES / "paper_point_mass.ron")
    law = cotransport.sliding_mode()
    sim = cotransport.Simulation(scene, controller="external")
    for _ in range(300):
        sim.act(law(sim.sense()))
    sim.sense()
    data = sim.snapshot()  # a point-mass team alone: its whole rapier world
    vec = CotransportVecEnv(scene, num_envs=2, max_steps=100_000, threads=1)
    vec.reset(seed=9)
    obs = vec.load_state(1, {"simulation": data, "seed": 9})
    assert np.array_equal(obs[1], sim.measurements())
    for _ in range(100):
        a = law(sim.measurements())
        sim.act(a)
        sim.sense()
        obs = vec.step(np.stack([a, a]))[0]
    assert np.array_equal(obs[1], sim.measurements())
    # A state of five Pheenos does not fit this batch: refused, environment 0 left as it was.
    pheeno = cotransport.Simulation(cotransport.Scene.load(SCENES / "paper_pheeno.ron"), controller="external")
    pheeno.sense()
    before = vec._batch.observations()
    with pytest.raises(ValueError):
        vec.load_state(0, {"simulation": pheeno.snapshot(), "seed": 0})
    assert np.array_equal(vec._batch.observations(), before)
