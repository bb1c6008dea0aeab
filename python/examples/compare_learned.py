"""The learned policy beside sliding mode, PI and P: ``cotransport.compare`` on the paper scene
and on scenes the training never saw (another load, another N, a payload change, gusts), with
the time after which the load stays within 10 % of ``v_des`` read from each run's
``load.csv``. Prints the Markdown table the README shows.

    python python/examples/compare_learned.py [--policy assets/policies/learned.npz] [--out runs/learned]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

import cotransport

ROOT = Path(__file__).resolve().parents[2]

#: (scene file, what is new to the policy); every robot a point mass.
SCENES = [
    ("paper_point_mass.ron", "the paper's team (the training's base)"),
    ("square_4.ron", "N = 4, a square plate"),
    ("bar_one_end.ron", "N = 3 at one end of a 2 m bar"),
    ("beam_200.ron", "N = 200, a 20 kg beam"),
    ("payload_change.ron", "+0.4 kg off-centre at 10 s"),
    ("gust.ron", "two pushes"),
]

LAWS = ["learned", "sliding_mode", "pi", "proportional"]


def within(load_csv: Path, v_des: float, phi: float, tolerance: float = 0.1):
    """The first time (s) after which the load's velocity stays within ``tolerance * v_des`` of
    ``v_des e_phi`` to the end of the run, and the largest error after 5 s (m/s); ``None`` if
    it never stays."""
    load = pd.read_csv(load_csv)
    err = np.hypot(load["vx"] - v_des * np.cos(phi), load["vy"] - v_des * np.sin(phi))
    outside = np.flatnonzero(err.to_numpy() > tolerance * v_des)
    t = load["t"].to_numpy()
    after5 = float(err[t >= 5.0].max()) if (t >= 5.0).any() else float("nan")
    if len(outside) == 0:
        return 0.0, after5
    if outside[-1] == len(t) - 1:
        return None, after5
    return float(t[outside[-1] + 1]), after5


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default=str(ROOT / "assets" / "policies" / "learned.npz"))
    parser.add_argument("--out", default="runs/learned")
    parser.add_argument("--steps", type=int, default=30_000, help="steps per run (at most the scene's duration)")
    args = parser.parse_args()
    law = cotransport.policy_law(args.policy)
    lines = ["| scene | law | converged (s) | within 10 % of v_des from (s) | max error after 5 s (% of v_des) "
             "| final speed error along (m/s) | max lateral drift (m) | max rotation (rad) "
             "| mean internal force (N) |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for name, new in SCENES:
        scene = cotransport.Scene.load(ROOT / "scenes" / name)
        steps = min(args.steps, scene.duration_steps)
        out = Path(args.out) / name.removesuffix(".ron")
        table = cotransport.compare(scene, [("learned", law), "sliding_mode", "pi", "proportional"], out=out,
                                    steps=steps)
        v_des, phi = scene.get("target.speed"), np.radians(scene.get("target.direction_deg"))
        for i, row in table.iterrows():
            label = f"{name.removesuffix('.ron')}: {new}, {steps / 1000:g} s" if i == 0 else ""
            if row["status"] != "ok":
                lines.append(f"| {label} | {row['controller']} | failed: {row['error']} |||||||")
                continue
            t10, worst = within(out / row["controller"] / "load.csv", v_des, phi)
            conv = "never" if pd.isna(row["converged_at_s"]) else f"{row['converged_at_s']:.3f}"
            lines.append(
                f"| {label} | {row['controller']} | {conv} "
                f"| {'never' if t10 is None else f'{t10:.2f}'} | {100 * worst / v_des:.2f} "
                f"| {row['speed_error_along_m_s']:.2e} | {row['max_lateral_drift_m']:.2e} "
                f"| {row['max_rotation_rad']:.2e} | {row['mean_internal_force_n']:.2e} |")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
