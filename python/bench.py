"""Steps per second through Python against the Rust binary on the same scene (a benchmark,
not a test): `python python/bench.py [scene.ron] [steps]`. Prints a table of rates and
ratios; each figure is the best of 3 runs."""

import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import cotransport
from cotransport.env import CotransportParallelEnv

ROOT = Path(__file__).resolve().parents[1]
scene_path = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "scenes" / "paper_point_mass.ron"
steps = int(sys.argv[2]) if len(sys.argv) > 2 else 20000
binary = ROOT / "target" / "release" / "cotransport"
scene = cotransport.Scene.load(scene_path)


def best(f):
    times = []
    for _ in range(3):
        start = time.perf_counter()
        f()
        times.append(time.perf_counter() - start)
    return steps / min(times)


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


rates = [("Rust binary (whole process)", best(cli))]
for name, f in [("Simulation.run (built-in law)", builtin), ("Simulation.step() per step", builtin_stepwise),
                ("Python law (numpy sliding_mode)", python_law), ("ParallelEnv.step", environment)]:
    rates.append((name, best(f)))
print(f"{scene.name}, {scene.robots} robots, {steps} steps, best of 3:\n")
print("| path | steps/s | vs the binary |")
print("|---|---:|---:|")
for name, r in rates:
    print(f"| {name} | {r:,.0f} | {r / rates[0][1]:.2f}x |")
