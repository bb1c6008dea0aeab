"""Steps per second through Python against the Rust binary on the same scene (a benchmark,
not a test): `python python/bench.py [scene.ron] [steps] [rounds]`. Prints a table of rates
and ratios. The paths are timed in turn, round after round (default 9 rounds), and each
figure is its path's fastest round: on a shared VM another tenant's load only ever adds time,
and it comes and goes in seconds, so separate best-of-3 runs of each path can land in
different weather."""

import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import cotransport
import threading

from cotransport.env import CotransportParallelEnv, CotransportVecEnv

ROOT = Path(__file__).resolve().parents[1]
scene_path = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "scenes" / "paper_point_mass.ron"
steps = int(sys.argv[2]) if len(sys.argv) > 2 else 20000
rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 9
binary = ROOT / "target" / "release" / "cotransport"
scene = cotransport.Scene.load(scene_path)


def timed(f):
    """Seconds per step of one call of `f`, which returns the steps it ran (None: `steps`)."""
    start = time.perf_counter()
    ran = f()
    return (time.perf_counter() - start) / (steps if ran is None else ran)


def cli():
    subprocess.run([str(binary), "--scene", str(scene_path), "--steps", str(steps), "--headless"], check=True,
                   capture_output=True)


def builtin():
    cotransport.Simulation(scene).run(steps)


def builtin_stepwise():
    sim = cotransport.Simulation(scene)
    for _ in range(steps):
        sim.step()


def python_law():
    cotransport.Simulation(scene, controller=cotransport.sliding_mode()).run(steps)


def environment():
    env = CotransportParallelEnv(scene, max_steps=steps + 1)
    env.reset(seed=0)
    action = {a: np.array([0.05, 0.0]) for a in env.possible_agents}
    for _ in range(steps):
        env.step(action)


def two_threads():
    # Two simulations of steps/2 each, in two Python threads: run() releases the GIL.
    threads = [threading.Thread(target=lambda: cotransport.Simulation(scene).run(steps // 2)) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def vectorized(envs, threads):
    # Built once, outside the timing (64 simulations take a quarter of a second to build);
    # every round goes on with the same episodes.
    vec = CotransportVecEnv(scene, num_envs=envs, max_steps=10**12, threads=threads)
    vec.reset(seed=0)
    actions = np.tile([0.05, 0.0], (envs, scene.robots, 1))

    def f():
        for _ in range(steps // envs):
            vec.step(actions)
        return steps // envs * envs

    return f


paths = [
    ("Rust binary (whole process)", cli),
    ("Simulation.run (built-in law)", builtin),
    ("Simulation.step() per step", builtin_stepwise),
    ("two Simulation.run in two Python threads (steps summed)", two_threads),
    ("Python law (numpy sliding_mode)", python_law),
    ("ParallelEnv.step", environment),
    ("CotransportVecEnv, 16 envs, 1 thread (env steps)", vectorized(16, 1)),
    ("CotransportVecEnv, 16 envs, 2 threads (env steps)", vectorized(16, 2)),
    ("CotransportVecEnv, 64 envs, 2 threads (env steps)", vectorized(64, 2)),
    ("CotransportVecEnv, 1,024 envs, 2 threads (env steps)", vectorized(1024, 2)),
    ("CotransportVecEnv, 4,096 envs, 2 threads (env steps)", vectorized(4096, 2)),
]
fastest = [float("inf")] * len(paths)
for _ in range(rounds):
    for k, (_, f) in enumerate(paths):
        fastest[k] = min(fastest[k], timed(f))
rates = [(name, 1.0 / t) for (name, _), t in zip(paths, fastest)]
print(f"{scene.name}, {scene.robots} robots, {steps} steps, fastest of {rounds} interleaved rounds:\n")
print("| path | steps/s | vs the binary |")
print("|---|---:|---:|")
for name, r in rates:
    print(f"| {name} | {r:,.0f} | {r / rates[0][1]:.2f}x |")

# VMAS beside us, when it is installed (not in CI: it pulls PyTorch): its `transport`
# scenario (4 agents push one package; penalty-spring contacts) with zero actions against
# CotransportVecEnv on the paper's scene with zero forces, at the same numbers of
# environments, in this run, each with its own dt.
try:
    import importlib.util

    have_vmas = importlib.util.find_spec("vmas") is not None
except ImportError:  # pragma: no cover
    have_vmas = False
if have_vmas:
    import torch
    import vmas

    torch.set_num_threads(2)
    print("\nVMAS beside cotransport, 2 threads each, env-steps/s (fastest of 3 rounds):\n")
    print("| envs | VMAS transport | its dt | CotransportVecEnv (paper scene) | its dt | ours / VMAS |")
    print("|---:|---:|---:|---:|---:|---:|")
    for envs in (16, 64, 1024, 8192):
        env = vmas.make_env("transport", num_envs=envs, device="cpu", continuous_actions=True, seed=0, n_agents=4)
        env.reset()
        zeros = [torch.zeros(envs, 2) for _ in env.agents]
        k = max(5, 20000 // envs)

        def vmas_steps():
            for _ in range(k):
                env.step(zeros)
            return k * envs

        vec = CotransportVecEnv(scene, num_envs=envs, max_steps=10**12, threads=2)
        vec.reset(seed=0)
        actions = np.zeros((envs, scene.robots, 2))

        def our_steps():
            for _ in range(k):
                vec.step(actions)
            return k * envs

        best_vmas = min(timed(vmas_steps) for _ in range(3))
        best_ours = min(timed(our_steps) for _ in range(3))
        # `timed` divides by the steps the function ran: these are seconds per env-step.
        print(
            f"| {envs} | {1 / best_vmas:,.0f} | {env.world.dt} s | {1 / best_ours:,.0f} | {scene.get('sim.dt')} s "
            f"| {best_vmas / best_ours:.2f}x |"
        )
        del vec, env
