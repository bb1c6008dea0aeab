"""Trains the learned decentralized law (issue 30) by evolution strategies.

One small MLP is shared by every robot; each robot's force is computed from its own
``(5,)`` row alone (``cotransport.policy.forces``: the sliding variables s1, s2 of the
paper's (17)-(18), divided by a speed scale, -> 16 tanh -> 2 tanh, times a force scale,
turned back by phi; no force at s1 = s2 = 0; see docs/learned_policy.md). It is trained
with antithetic OpenAI-ES (centered-rank shaping, Adam) on
``cotransport.env.CotransportVecEnv`` batches of randomized point-mass teams built from
``scenes/paper_point_mass.ron`` (dt 0.001 s, robots of 0.1 kg and 0.1 N): per episode the
number of robots N, the load's box and the attachment points in it, the load's mass and
inertia, the target speed v_des and direction phi are drawn; the robots know none of them.
All candidates of one iteration meet the same teams (common random numbers).

Objective: the mean over the episode's steps and the iteration's teams of the environment's
reward, ``-(|v.e_phi - v_des| + |v.e_phi^perp|) / v_des - 0.1 * internal_force`` (load
velocity v, m/s; internal force, N): 0 is perfect tracking without internal force, -1 a
load at rest.

    /tmp/venv/bin/python python/examples/train.py --seed 0             # full, ~12 min on 2 cores
    /tmp/venv/bin/python python/examples/train.py --quick --out /tmp/q.npz --log /tmp/q.json

Deterministic given ``--seed`` (numpy Generator; the simulator is deterministic).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "python"))  # the live package files when run from a checkout

import cotransport  # noqa: E402
from cotransport.env import CotransportVecEnv  # noqa: E402
from cotransport.policy import forces  # noqa: E402

FEATURES = "s1,s2"
N_FEATURES = 2
HIDDEN = 16
SPEED_SCALE = 0.01  # m/s: the paper's boundary layer eps
FORCE_SCALE = 0.1  # N: the robots' max_force
INTERNAL_WEIGHT = 0.1  # 1/N, the environment's default

# Per-episode randomization (the robots know none of it).
ROBOTS = (3, 8)  # N, inclusive
BOX_W = (0.6, 2.4)  # m
BOX_H = (0.4, 1.6)  # m
LOAD_MASS = (0.5, 3.0)  # kg, log-uniform
LOAD_INERTIA = (0.1, 1.0)  # kg m^2, log-uniform
V_DES = (0.05, 0.2)  # m/s
RANDOMIZATION = (f"N in {ROBOTS[0]}..{ROBOTS[1]}; load a box {BOX_W[0]}-{BOX_W[1]} m x {BOX_H[0]}-{BOX_H[1]} m "
                 f"turned by 0-360 deg, attachment points uniform in it; load mass {LOAD_MASS[0]}-{LOAD_MASS[1]} kg "
                 f"and inertia {LOAD_INERTIA[0]}-{LOAD_INERTIA[1]} kg m^2 (log-uniform); v_des {V_DES[0]}-{V_DES[1]} m/s; "
                 f"phi 0-360 deg; robots 0.1 kg, max_force 0.1 N (the paper's)")

SETTINGS = {
    #            iterations, antithetic pairs, teams per iteration, episode (s)
    "full": dict(iterations=80, pairs=12, teams=12, episode_s=3.0, validation_teams=24),
    "quick": dict(iterations=10, pairs=4, teams=4, episode_s=1.0, validation_teams=4),
}

# The trained parameters. The output bias b2 stays 0 (not trained): with the hidden layer
# taken relative to its value at s1 = s2 = 0 (cotransport.policy.forces), the force is then
# exactly 0 on the sliding manifold, where a load at the target velocity needs none.
SHAPES = [("W1", (N_FEATURES, HIDDEN)), ("b1", (HIDDEN,)), ("W2", (HIDDEN, 2))]
N_PARAMS = sum(int(np.prod(s)) for _, s in SHAPES)


def unpack(theta: np.ndarray) -> dict:
    """``theta`` (``(..., N_PARAMS)``) as the weight arrays (with the same leading axes)."""
    out, k = {}, 0
    for name, shape in SHAPES:
        n = int(np.prod(shape))
        out[name] = theta[..., k:k + n].reshape(theta.shape[:-1] + shape)
        k += n
    out["b2"] = np.zeros(theta.shape[:-1] + (2,))
    return out


def initial_parameters(rng: np.random.Generator) -> np.ndarray:
    p = {"W1": rng.normal(0.0, 1.0, (N_FEATURES, HIDDEN)), "b1": rng.normal(0.0, 0.5, HIDDEN),
         "W2": rng.normal(0.0, 0.5 / np.sqrt(HIDDEN), (HIDDEN, 2))}
    return np.concatenate([p[name].ravel() for name, _ in SHAPES])


def draw_team(base: cotransport.Scene, rng: np.random.Generator) -> cotransport.Scene:
    """A random team on ``base`` (its step, robots' mass and max_force kept)."""
    n = int(rng.integers(ROBOTS[0], ROBOTS[1] + 1))
    w, h = rng.uniform(*BOX_W), rng.uniform(*BOX_H)
    attach = np.column_stack([rng.uniform(-w / 2, w / 2, n), rng.uniform(-h / 2, h / 2, n)]) * 0.98
    mass = float(np.exp(rng.uniform(*np.log(LOAD_MASS))))
    inertia = float(np.exp(rng.uniform(*np.log(LOAD_INERTIA))))
    v_des, phi_deg, theta_deg = rng.uniform(*V_DES), rng.uniform(0.0, 360.0), rng.uniform(0.0, 360.0)
    scene = base.copy()
    robot = scene.get("robots")[0]
    scene.set("robots", [dict(robot, attach=[0.0, 0.0])])  # (each set is validated)
    scene.set("load.shape", {"Box": [float(w), float(h)]})
    scene.set("robots", [dict(robot, attach=[float(x), float(y)]) for x, y in attach])
    scene.set("load.mass", mass)
    scene.set("load.inertia", inertia)
    scene.set("load.pose.theta_deg", float(theta_deg))
    scene.set("target.speed", float(v_des))
    scene.set("target.direction_deg", float(phi_deg))
    scene.controller = "external"
    return scene


def _run_group(thetas: np.ndarray, jobs: list, members: list, steps: int, threads: int | None) -> np.ndarray:
    """The mean reward of the jobs ``members`` (teams of one N), in one ``CotransportVecEnv``."""
    p = unpack(thetas[[jobs[j][0] for j in members]])
    env = CotransportVecEnv(scenes=[jobs[j][1] for j in members], internal_weight=INTERNAL_WEIGHT,
                            max_steps=steps + 1, threads=threads)
    obs, _ = env.reset(seed=0)
    rewards = np.zeros(len(members))
    for _ in range(steps):
        actions = forces(obs, p["W1"], p["b1"], p["W2"], p["b2"], SPEED_SCALE, FORCE_SCALE)
        obs, r, _, _, _ = env.step(actions)
        rewards += r
    env.close()
    return rewards / steps


def evaluate(thetas: np.ndarray, jobs: list, steps: int, threads: int | None, workers: int = 1) -> np.ndarray:
    """The mean reward over ``steps`` steps of each job ``(k, scene)``: parameter vector
    ``thetas[k]`` driving the team ``scene``. Jobs whose teams have the same N share one
    ``CotransportVecEnv`` (every environment runs its own parameters); ``workers`` Python
    threads run the groups side by side (the batch releases the GIL while it steps). The
    result does not depend on ``workers`` or ``threads``."""
    groups: dict = {}
    for j, (_, scene) in enumerate(jobs):
        groups.setdefault(scene.robots, []).append(j)
    # Largest groups first, so that the threads finish together.
    order = sorted(groups.values(), key=len, reverse=True)
    result = np.zeros(len(jobs))
    if workers <= 1:
        for members in order:
            result[members] = _run_group(thetas, jobs, members, steps, threads)
        return result
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = [(members, pool.submit(_run_group, thetas, jobs, members, steps, threads)) for members in order]
        for members, future in futures:
            result[members] = future.result()
    return result


def objectives(thetas: np.ndarray, teams: list, steps: int, threads: int | None, extra: list = (), workers: int = 1):
    """The objective of every row of ``thetas`` on the same ``teams`` (the mean over teams of
    the mean reward), and that of ``thetas[0]`` on the ``extra`` teams (held out)."""
    jobs = [(k, team) for k in range(len(thetas)) for team in teams] + [(0, team) for team in extra]
    r = evaluate(thetas, jobs, steps, threads, workers)
    main = r[:len(thetas) * len(teams)].reshape(len(thetas), len(teams)).mean(axis=1)
    return main, (float(r[len(thetas) * len(teams):].mean()) if extra else None)


def centered_ranks(x: np.ndarray) -> np.ndarray:
    ranks = np.empty(len(x))
    ranks[np.argsort(x, kind="stable")] = np.arange(len(x))
    return ranks / (len(x) - 1) - 0.5


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--iterations", type=int, default=None, help="default: 80 (full), 15 (--quick)")
    parser.add_argument("--quick", action="store_true", help="a small run (well under a minute)")
    parser.add_argument("--out", default=None,
                        help="the policy file (default: assets/policies/learned.npz; --quick needs --out)")
    parser.add_argument("--log", default=None, help="JSON file of the per-iteration objective")
    parser.add_argument("--scene", default=str(ROOT / "scenes" / "paper_point_mass.ron"))
    parser.add_argument("--threads", type=int, default=1, help="Rust threads stepping each batch")
    parser.add_argument("--workers", type=int, default=2, help="Python threads running batches side by side")
    parser.add_argument("--sigma", type=float, default=0.1, help="ES perturbation scale")
    parser.add_argument("--lr", type=float, default=0.05, help="Adam step size (decays linearly to a fifth)")
    args = parser.parse_args(argv)
    if args.out is None:
        if args.quick:
            parser.error("--quick needs --out FILE (the default, assets/policies/learned.npz, is the shipped policy)")
        args.out = str(ROOT / "assets" / "policies" / "learned.npz")
    mode = "quick" if args.quick else "full"
    cfg = dict(SETTINGS[mode])
    if args.iterations is not None:
        cfg["iterations"] = args.iterations
    command = shlex.join(["python", *(sys.argv if argv is None else ["python/examples/train.py", *argv])])

    started = time.monotonic()
    rng = np.random.default_rng(args.seed)
    team_rng, noise_rng = [np.random.default_rng(s) for s in np.random.SeedSequence(args.seed).spawn(2)]
    validation_rng = np.random.default_rng(np.random.SeedSequence([args.seed, 1]))
    base = cotransport.Scene.load(args.scene)
    if "point" not in str(base.robot_kind).lower():
        raise SystemExit(f"{args.scene}: the learned law drives point-mass teams; this scene's robots are {base.robot_kind}")
    dt = base.dt
    steps = int(round(cfg["episode_s"] / dt))
    theta = initial_parameters(rng)
    m, v = np.zeros(N_PARAMS), np.zeros(N_PARAMS)
    beta1, beta2, decay = 0.9, 0.999, 0.005
    validation = [draw_team(base, validation_rng) for _ in range(cfg["validation_teams"])]
    initial_validation = float(objectives(theta[None], validation, steps, args.threads, workers=args.workers)[0][0])
    print(f"{mode}: {cfg['iterations']} iterations, {2 * cfg['pairs']} candidates + centre on {cfg['teams']} teams "
          f"of {cfg['episode_s']} s ({steps} steps); held-out objective of the initial law {initial_validation:.4f}",
          flush=True)
    history = []
    for it in range(cfg["iterations"]):
        t0 = time.monotonic()
        teams = [draw_team(base, team_rng) for _ in range(cfg["teams"])]
        eps = noise_rng.standard_normal((cfg["pairs"], N_PARAMS))
        thetas = np.concatenate([theta[None], theta + args.sigma * eps, theta - args.sigma * eps])
        f, held_out = objectives(thetas, teams, steps, args.threads, validation, args.workers)
        centre, plus, minus = f[0], f[1:1 + cfg["pairs"]], f[1 + cfg["pairs"]:]
        ranks = centered_ranks(np.concatenate([plus, minus]))
        weights = ranks[:cfg["pairs"]] - ranks[cfg["pairs"]:]
        grad = weights @ eps / (2 * cfg["pairs"] * args.sigma) - decay * theta  # ascent direction
        m = beta1 * m + (1 - beta1) * grad
        v = beta2 * v + (1 - beta2) * grad * grad
        lr = args.lr * (1.0 - 0.8 * it / max(cfg["iterations"] - 1, 1))  # linear decay to lr / 5
        step = lr * (m / (1 - beta1 ** (it + 1))) / (np.sqrt(v / (1 - beta2 ** (it + 1))) + 1e-8)
        theta = theta + step
        row = {"iteration": it, "objective": float(centre), "held_out": held_out, "population_mean": float(np.mean(f[1:])),
               "population_best": float(np.max(f[1:])), "teams_robots": [t.robots for t in teams],
               "wall_s": round(time.monotonic() - t0, 3)}
        history.append(row)
        print(f"iter {it:3d}  objective {centre:+.4f}  held-out {held_out:+.4f}  population mean {row['population_mean']:+.4f}  "
              f"best {row['population_best']:+.4f}  |step| {np.linalg.norm(step):.3f}  {row['wall_s']:.1f} s",
              flush=True)
    final_validation = float(objectives(theta[None], validation, steps, args.threads, workers=args.workers)[0][0])
    wall = time.monotonic() - started
    print(f"held-out objective ({cfg['validation_teams']} teams): initial {initial_validation:.4f} -> "
          f"final {final_validation:.4f}; {wall:.1f} s", flush=True)

    weights = unpack(theta)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")  # the whole file or none: renamed once written
    architecture = (f"s1 = v.e_phi - v_des, s2 = v.e_phi^perp (m/s, the robot's own velocity in the target frame) "
                    f"/ speed_scale {SPEED_SCALE} m/s -> {HIDDEN} tanh (less their value at s = 0) -> 2 tanh "
                    f"(output bias b2 = 0: no force on the manifold) -> x force_scale {FORCE_SCALE} N "
                    f"-> turned by phi to the world frame; shared by every robot, row-wise")
    with open(partial, "wb") as f:
        np.savez(f, **weights, speed_scale=np.float64(SPEED_SCALE), force_scale=np.float64(FORCE_SCALE),
             kind=np.str_("point_mass"), features=np.str_(FEATURES), architecture=np.str_(architecture),
             command=np.str_(command), seed=np.int64(args.seed), iterations=np.int64(cfg["iterations"]),
             objective=np.float64(final_validation), initial_objective=np.float64(initial_validation),
             objective_history=np.array([r["objective"] for r in history], dtype=np.float64),
             algorithm=np.str_(f"antithetic OpenAI-ES, centered ranks, Adam lr {args.lr} decaying linearly to {args.lr / 5:g}, sigma {args.sigma}, "
                               f"{2 * cfg['pairs']} candidates, {cfg['teams']} teams/iteration (common random numbers), "
                               f"episodes {cfg['episode_s']} s"),
             objective_description=np.str_(f"mean reward of CotransportVecEnv (internal_weight {INTERNAL_WEIGHT}) over "
                                           f"{cfg['episode_s']} s episodes of {cfg['validation_teams']} held-out teams"),
             randomization=np.str_(RANDOMIZATION), scene=np.str_(Path(args.scene).name),
             wall_s=np.float64(wall), format_version=np.int64(1))
    os.replace(partial, out)
    print(f"wrote {out}")
    if args.log:
        log = {"command": command, "seed": args.seed, "mode": mode, "settings": cfg, "sigma": args.sigma,
               "lr": args.lr, "objective": [r["objective"] for r in history],
               "held_out": [r["held_out"] for r in history], "iterations": history,
               "validation": {"teams": cfg["validation_teams"], "initial": initial_validation,
                              "final": final_validation},
               "wall_s": wall, "out": str(out)}
        log_path = Path(args.log)
        log_path.parent.mkdir(parents=True, exist_ok=True)
        log_partial = log_path.with_name(log_path.name + ".partial")
        log_partial.write_text(json.dumps(log, indent=1))
        os.replace(log_partial, log_path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
