"""A sweep, trials and a comparison on a Ray cluster, from one script.

On the cluster (every node with the same Python, numpy, pandas, ray==2.61.0 and this package
installed: ``pip install ray==2.61.0`` and ``maturin develop --release`` or the built wheel):

    # the head node
    ray start --head --port=6379
    # each worker node
    ray start --address=HEAD_IP:6379
    # then, on any node
    python python/examples/ray_cluster.py --address HEAD_IP:6379 --out results

Without ``--address`` it starts a Ray of this machine alone (``--cpus``), which is how it is
tried before a cluster is booked. Each chunk of points is one Ray task (one CPU) running its
points side by side in one world; a worker that dies has its chunk run again; the frames are
the ones the local backend gives, row for row (``cotransport.ray_backend``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import ray

import cotransport

ROOT = Path(__file__).resolve().parents[2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--address", help="the cluster's head, HOST:PORT (default: a Ray of this machine alone)")
    parser.add_argument("--cpus", type=int, default=2, help="CPUs of the Ray of this machine (without --address)")
    parser.add_argument("--scene", default=str(ROOT / "scenes" / "paper_point_mass.ron"))
    parser.add_argument("--out", default="ray_results", help="folder of the results")
    parser.add_argument("--steps", type=int, default=20_000, help="steps per run (dt = the scene's)")
    parser.add_argument("--chunks", type=int, help="tasks per job (default: one per CPU of the cluster)")
    args = parser.parse_args()

    if args.address:
        ray.init(address=args.address)
    else:
        ray.init(num_cpus=args.cpus, include_dashboard=False)
    cpus = int(ray.cluster_resources().get("CPU", 1))
    print(f"Ray: {len(ray.nodes())} node(s), {cpus} CPUs")
    scene = cotransport.Scene.load(args.scene)
    out = Path(args.out)

    start = time.perf_counter()
    grid = cotransport.sweep(scene, {"k": "0.1:0.8:0.1", "load_mass": "lin(0.5,4,8)"}, out=out / "sweep",
                             steps=args.steps, backend="ray", chunks=args.chunks)
    print(f"sweep: {len(grid)} points in {time.perf_counter() - start:.1f} s -> {out / 'sweep' / 'sweep.csv'}")
    print(grid.pivot(index="k", columns="load_mass", values="converged_at_s").round(3).to_string())

    start = time.perf_counter()
    frame, summary = cotransport.trials(scene, 4 * cpus, out=out / "trials", steps=args.steps, backend="ray",
                                        chunks=args.chunks)
    print(f"trials: {summary['trials']} in {time.perf_counter() - start:.1f} s, final speed "
          f"{summary['final_speed_m_s'][0]:.4f} +- {summary['final_speed_m_s'][1]:.1e} m/s")

    start = time.perf_counter()
    controllers = ["sliding_mode", "pi", "proportional",
                   ("learned", cotransport.policy_law(ROOT / "assets" / "policies" / "learned.npz"))]
    table = cotransport.compare(scene, controllers, out=out / "compare", steps=args.steps, backend="ray")
    print(f"compare: {len(table)} laws in {time.perf_counter() - start:.1f} s")
    print(table[["controller", "status", "converged_at_s", "max_lateral_drift_m", "max_rotation_rad"]].to_string(index=False))
    ray.shutdown()


if __name__ == "__main__":
    main()
