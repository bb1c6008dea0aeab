"""cotransport from Python: scenes, simulations, Python controllers and a multi-agent
environment, over the Rust simulator (the bindings add no physics).

    import cotransport
    scene = cotransport.Scene.load("scenes/paper_point_mass.ron")
    scene.set("load.mass", 2.0)                # a ValueError names the field if invalid
    sim = cotransport.Simulation(scene)
    sim.run()                                  # the scene's duration
    print(sim.load_state(), sim.summary()["converged_at_s"])

A Python controller gets, each step, an ``(N, 5)`` float64 array whose row ``i`` is robot
``i``'s own measurements and target: ``vx, vy`` (its velocity, m/s), ``heading`` (rad),
``v_des`` (m/s), ``phi`` (rad). It returns an ``(N, 2)`` array: forces (world frame, N) for
point-mass teams, clamped to each robot's ``max_force`` as the Rust laws clamp them; wheel
torques (right, left, N m) for differential-drive teams, each within ``max_torque``. A
decentralized law computes row ``i`` from row ``i`` alone (see ``sliding_mode``).

A row is what the robot's own sensors read, as the Rust laws read them: a point mass's
velocity and heading sensors; a differential-drive robot's state estimate (encoders and
compass, through its complementary filter when the scene's sensors are noisy), given as its
forward speed along its estimated heading. Under a Python law every robot has a receiver
(a scene's ``role: Follower`` is read only by the Rust leader-follower laws).

To drive the team step by step from outside (a learning agent, a notebook), make the
simulation with ``controller="external"`` and alternate ``obs = sim.sense()`` (the first
half of the next step: events, supervisor, broadcast, sensing) and ``sim.act(commands)``
(the rest). Split or whole, a step is the same bit for bit.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ._core import Scene as _Scene
from ._core import Simulation as _Simulation
from ._core import SimulationError

#: The issue's name for it: a failed step, with `.step`, `.entity` and `.internal`.
SimError = SimulationError
from . import _core
from .policy import policy_law

__all__ = [
    "Scene",
    "Simulation",
    "SimulationError",
    "SimError",
    "sliding_mode",
    "OBSERVATION_COLUMNS",
    "trials",
    "sweep",
    "compare",
    "policy_law",
    "analyze",
    "plot",
]

#: A scene's controller once marked ``scene.controller = "external"``.
_PYTHON_LAWS = [{"Custom": {"name": n, "params": {}}} for n in ("python", "python_diff_drive")]

#: The columns of a Python controller's input, one row per robot.
OBSERVATION_COLUMNS = ("vx", "vy", "heading", "v_des", "phi")


def _warn_roles(scene: "Scene") -> None:
    """A Python law reads no roles: say so, naming the fields, when the scene has followers."""
    followers = [i for i, r in enumerate(scene.get("robots")) if r.get("role") == "Follower"]
    if followers:
        fields = ", ".join(f"robots[{i}].role" for i in followers)
        warnings.warn(
            f"{fields}: Follower is read only by the Rust leader-follower laws; under a Python law "
            "every robot has the command",
            stacklevel=3,
        )


class Scene:
    """A validated scene (RON). Invalid values raise ValueError with the command line's
    one-line message and field path."""

    def __init__(self, inner: _Scene):
        self._inner = inner

    @staticmethod
    def load(path) -> "Scene":
        return Scene(_Scene.load(str(path)))

    @staticmethod
    def from_str(text: str, name: str = "<string>") -> "Scene":
        return Scene(_Scene.from_str(text, name))

    @staticmethod
    def default() -> "Scene":
        """The embedded default scene (the paper's Sec. VI-A)."""
        return Scene(_Scene.default())

    def to_ron(self) -> str:
        return self._inner.to_ron()

    def to_dict(self) -> dict:
        return json.loads(self._inner.to_json())

    def get(self, path: str):
        """The value at a dotted field path (``load.mass``, ``robots.0.attach``)."""
        value = self.to_dict()
        for part in path.split("."):
            value = value[int(part)] if isinstance(value, list) else value[part]
        return value

    def set(self, path: str, value) -> None:
        """Sets the field at a dotted path (``robots.*.mass`` for every robot) and validates."""
        self._inner.set_json(path, json.dumps(value))

    @property
    def controller(self):
        return self.get("controller")

    @controller.setter
    def controller(self, value) -> None:
        if value == "external":
            _warn_roles(self)
            self._inner.use_python_controller()
        else:
            self.set("controller", value)

    name = property(lambda self: self._inner.name)
    robots = property(lambda self: self._inner.robots)
    dt = property(lambda self: self._inner.dt)
    duration_steps = property(lambda self: self._inner.duration_steps)
    robot_kind = property(lambda self: self._inner.robot_kind)

    def copy(self) -> "Scene":
        return Scene.from_str(self.to_ron(), self.name)

    def __repr__(self) -> str:
        return repr(self._inner)


def _function_law(controller):
    """``controller`` (a function of the rows, or None) as the Rust side calls a law: its
    commands as contiguous float64 (lists, ints and float32 arrays accepted)."""
    if controller is None:
        return None
    if not callable(controller):
        raise TypeError(f"controller must be a function, got {type(controller).__name__}")

    def law(obs, f=controller):
        return np.ascontiguousarray(f(obs), dtype=np.float64)

    return law


#: A law object's ``kind`` (``policy_law``'s) against the scene's robot kind.
_LAW_KINDS = {"point_mass": "PointMass", "diff_drive": "DiffDrive"}


def _check_law_kind(scene: "Scene", controller) -> None:
    """A law that says which robots it drives (``kind``, as ``policy_law``'s objects do) is
    refused on a team of another kind, with a one-line ValueError."""
    kind = getattr(controller, "kind", None)
    if not isinstance(kind, str) or kind not in _LAW_KINDS:
        return
    kinds = sorted({r["kind"] for r in scene.get("robots")})
    if kinds != [_LAW_KINDS[kind]]:
        raise ValueError(f"controller: this law drives {_LAW_KINDS[kind]} robots; the scene's robots are "
                         f"{', '.join(kinds)}")


class Simulation:
    """A running simulation. ``out``: stream the command line's files into that folder
    (``finish()`` commits them). ``controller``: a Python law (see the module's docs), or
    ``"external"`` for commands given by ``act`` after each ``sense``."""

    def __init__(self, scene: Scene, controller=None, out=None):
        if controller is None and scene.get("controller") in _PYTHON_LAWS:
            controller = "external"  # the scene was marked: scene.controller = "external"
        external = isinstance(controller, str) and controller == "external"
        if isinstance(controller, str) and not external:
            raise ValueError(f"controller={controller!r}: give a function or \"external\"")
        if controller is not None and not external and not callable(controller):
            raise TypeError(f"controller must be a function or \"external\", got {type(controller).__name__}")
        _check_law_kind(scene, controller)
        self.scene = scene
        if controller is not None:
            _warn_roles(scene)
        law = None
        if callable(controller):
            # Lists, ints and float32 arrays are accepted: the Rust side reads float64.
            def law(obs, f=controller):
                return np.ascontiguousarray(f(obs), dtype=np.float64)

        self._inner = _Simulation(scene._inner, law, None if out is None else str(out), external)

    def snapshot(self) -> bytes:
        """The simulation's whole state now (between two steps) as bytes: ``restore`` goes on
        from it exactly as this simulation would, as often as asked (branching). Holds the
        scene; not the rows already written to ``out``, nor a Python law's own state."""
        return self._inner.snapshot()

    @staticmethod
    def restore(data: bytes, out=None, controller=None) -> "Simulation":
        """A simulation that goes on from ``data`` (a ``snapshot()``) exactly as the original
        would. ``out``: its rows from the snapshot's step on go to that folder. A team that ran
        a Python function needs it again (``controller``); an ``"external"`` one steps with
        ``sense``/``act``."""
        law = _function_law(controller)
        sim = Simulation.__new__(Simulation)
        sim._inner = _Simulation.restore(bytes(data), None if out is None else str(out), law)
        sim.scene = Scene(sim._inner.scene)
        return sim

    def step(self, n: int = 1) -> None:
        """Advances ``n`` steps (finishing first a step ``sense`` began). Ctrl-C stops it at
        a step boundary with KeyboardInterrupt; the summary then says "interrupted"."""
        self._inner.step(n)

    def sense(self) -> np.ndarray:
        """Runs the first half of the next step (events due, supervisor, broadcast, sensing)
        and returns the ``(N, 5)`` rows each robot's controller reads at it."""
        return self._inner.sense()

    def act(self, commands) -> None:
        """Finishes the step ``sense`` began with these ``(N, 2)`` commands (forces, N, or
        wheel torques, N m), clamped as a Python law's are."""
        self._inner.act(np.ascontiguousarray(commands, dtype=np.float64))

    mid_step = property(lambda self: self._inner.mid_step, doc="a step begun by sense() awaits act()")

    def run(self, steps: Optional[int] = None) -> None:
        """Runs ``steps`` steps (default: the rest of the scene's duration)."""
        self._inner.run(steps)

    time = property(lambda self: self._inner.time, doc="simulated time, s")
    steps = property(lambda self: self._inner.steps, doc="steps completed")
    robot_columns = property(lambda self: self._inner.robot_columns)

    def load_state(self) -> dict:
        return self._inner.load_state()

    def robot_states(self) -> np.ndarray:
        """``(N, 11)`` float64, row ``i`` robot ``i``; columns in ``robot_columns`` (the last two,
        ``grip_fx, grip_fy``: the force its grasp exerted on the load over the last step, N)."""
        return self._inner.robot_states()

    def camera_readings(self) -> np.ndarray:
        """``(N, 4)``: what each robot's camera read last (scenes with ``vision``):
        ``load_seen`` (1/0), ``load_bearing`` (rad, from its heading), ``load_range`` (m) and
        ``goal_seen`` (1/0: 0 when the load hides the goal); zeros without a camera."""
        return self._inner.camera_readings()

    def measurements(self) -> np.ndarray:
        """``(N, 5)``: what each robot's sensors hold, ``vx, vy, heading, v_des, phi`` (the
        rows a law is given): after ``sense()``, the step begun; after a whole step, the
        readings that step began with."""
        return self._inner.measurements()

    def limits(self) -> list:
        """Each robot's ``max_force`` (N) or, for differential-drive robots, ``max_torque``."""
        return self._inner.limits()

    def internal_force(self) -> float:
        """The internal force of the team's forces in the last step, N (``load.csv``'s)."""
        return self._inner.internal_force()

    def command(self) -> tuple:
        """The broadcast command in force, ``(v_des, phi)`` (m/s, rad)."""
        return self._inner.command()

    def summary(self) -> dict:
        """The same dict as ``summary.json`` (so far)."""
        return json.loads(self._inner.summary_json())

    def write(self, folder) -> dict:
        """The files recorded so far (a simulation made with ``out``) into ``folder``."""
        return json.loads(self._inner.write(str(folder)))

    def finish(self, controller=None) -> dict:
        """Ends the run as the command line does (final observation, files committed) and
        returns the summary. An ``"external"`` simulation has no law to answer its final
        observation: ``controller`` (a function of the rows, as a Python law) gives the
        commands ``robots.csv``'s last row records, so that the files equal a run of that law
        bit for bit; without it they are zeros."""
        law = _function_law(controller)
        return json.loads(self._inner.finish(law))


def sliding_mode(k1: float = 0.4, k2: float = 0.4, eps1: float = 0.01, eps2: float = 0.01) -> Callable:
    """The paper's sliding-mode law (17)-(20) in numpy, one row per robot from that row
    alone: ``s1 = v . e_phi - v_des``, ``s2 = v . e_phi^perp``, ``u* = -(k1 sat(s1/eps1),
    k2 sat(s2/eps2))`` turned back by ``phi``. The Rust side clamps each force to the robot's
    limit."""

    def law(obs: np.ndarray) -> np.ndarray:
        vx, vy, _, v_des, phi = obs.T
        c, s = np.cos(-phi), np.sin(-phi)
        s1 = (c * vx - s * vy) - v_des
        s2 = s * vx + c * vy
        u1 = -k1 * np.clip(s1 / eps1, -1.0, 1.0)
        u2 = -k2 * np.clip(s2 / eps2, -1.0, 1.0)
        cw, sw = np.cos(phi), np.sin(phi)
        return np.stack([cw * u1 - sw * u2, sw * u1 + cw * u2], axis=1)

    law.gains = f"k1={k1}, k2={k2}, eps1={eps1}, eps2={eps2} (numpy)"
    return law


def _folder(out):
    import tempfile

    return Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="cotransport-"))


def _no_python_law(scene: Scene) -> None:
    controller = scene.get("controller")
    if isinstance(controller, dict) and controller.get("Custom", {}).get("name") in ("python", "python_diff_drive"):
        raise ValueError("trials and sweeps run the Rust laws: this scene's controller is 'external' (a Python law)")


_BACKENDS = ("local", "ray")


def _backend(backend: str, threads=None, chunks=None, steps=None) -> str:
    """The backend, with its own parallelism only: ``threads`` for the local one, ``chunks`` for Ray."""
    if backend not in _BACKENDS:
        raise ValueError(f"backend={backend!r}: give \"local\" (this machine's threads) or \"ray\" (a Ray cluster)")
    if backend == "local" and chunks is not None:
        raise ValueError("chunks= is for backend=\"ray\" (the local backend's parallelism is threads=)")
    if backend == "ray" and threads is not None:
        raise ValueError("threads= is for the local backend (on Ray each chunk is one task on one CPU: chunks=)")
    for name, value in (("threads", threads), ("chunks", chunks), ("steps", steps)):
        if value is not None:
            _at_least_one(name, value)
    return backend


def _at_least_one(name: str, value) -> int:
    """``value`` as a count of at least 1, or a one-line ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a whole number of at least 1, got {value!r}")
    return int(value)


def trials(scene: Scene, count: int, out=None, steps=None, seed=None, threads=None, backend="local", chunks=None):
    """``count`` trials of ``scene`` in parallel, as ``cotransport --trials``: the files go
    under ``out`` (a new temporary folder by default). Returns ``(frame, summary)``: the
    ``trials.csv`` statistics over time as a pandas DataFrame, and ``summary.json``.

    ``backend="ray"``: the trials in ``chunks`` Ray tasks (default one per CPU of the cluster),
    each a contiguous run of trials side by side in one world; the same ``trials.csv``, row
    for row, and the same statistics; the trials' own folders are not written (see
    ``cotransport.ray_backend``)."""
    import pandas as pd

    _no_python_law(scene)
    count = _at_least_one("count", count)
    ray = _backend(backend, threads, chunks, steps) == "ray"
    folder = _folder(out)
    if ray:
        from . import ray_backend

        _core.claim_output(str(folder), "trials")
        text = ray_backend.trials(scene, count, folder, steps, seed, chunks)
    else:
        text = _core.trials(scene._inner, count, str(folder), steps, seed, threads)
    return pd.read_csv(folder / "trials.csv"), json.loads(text)


def sweep(scene: Scene, sets, out=None, steps=None, threads=None, backend="local", chunks=None):
    """A sweep, as ``cotransport sweep``: ``sets`` maps names to values
    (``{"k": "0.1:0.5:0.1", "seed": [1, 2]}``) or is a list of ``NAME=VALUES`` texts. Returns
    ``sweep.csv`` (one row per run, in grid order) as a pandas DataFrame; the files stay under
    ``out``.

    ``backend="ray"``: the grid in ``chunks`` shards (default one per CPU of the cluster), each
    a Ray task, as ``--shard I/N``, joined as ``cotransport merge`` joins them: the same frame,
    row for row."""
    import pandas as pd

    _no_python_law(scene)
    if isinstance(sets, dict):
        sets = [f"{k}={v if isinstance(v, str) else ','.join(str(x) for x in v)}" for k, v in sets.items()]
    sets = list(sets)
    ray = _backend(backend, threads, chunks, steps) == "ray"
    folder = _folder(out)
    if ray:
        from . import ray_backend

        _core.claim_output(str(folder), "sweep")
        csv = ray_backend.sweep(scene, sets, folder, steps, chunks)
    else:
        csv = _core.sweep(scene._inner, sets, str(folder), steps, threads)
    # sweep.csv lists rows as runs end; the frame is in grid order.
    return pd.read_csv(csv).sort_values("point").reset_index(drop=True)


def _law_gains(law) -> str:
    """A Python law's words for ``compare.csv``'s gains column."""
    gains = getattr(law, "gains", None)
    if isinstance(gains, str):
        return gains
    # A function's name, or a law object's class (never a repr: it may hold an address).
    return f"python: {getattr(law, '__qualname__', None) or type(law).__qualname__}"


def python_law_row(scene: Scene, name: str, law, trials: int = 1, steps=None, out=None) -> tuple:
    """A comparison's row of the Python law ``law`` on ``scene``: ``trials`` runs (seeds as
    ``compare --trials`` gives them when more than one), ``steps`` steps each (default the
    duration), each run's files under ``out/name/`` (``.../trial_NNN/``) when ``out`` is
    given. ``(name, gains, summaries, error)``, as ``_core.compare_rows`` gives a Rust law's."""
    seed = int(scene.get("sim.seed"))
    runs = []
    for t in range(max(1, trials)):
        run = scene.copy()
        if trials > 1:
            run.set("sim.seed", _core.trial_seed(seed, t))
        folder = None
        if out is not None:
            folder = Path(out) / name / (f"trial_{t:03}" if trials > 1 else "")
        sim = Simulation(run, controller=law, out=folder)
        try:
            sim.run(steps)
            sim.finish()
        except Exception as e:  # the row says why, as a Rust law's failed run's does
            try:
                sim.finish()  # removes what the failed run wrote, as the command line does
            except Exception:
                pass
            return (name, _law_gains(law), [], str(e) if isinstance(e, SimulationError) else f"{type(e).__name__}: {e}")
        runs.append(sim._inner.summary_bytes())
    return (name, _law_gains(law), runs, None)


#: What a result's folder holds by name (a controller's folder named so would be taken for it).
_RESULT_NAMES = ("load.csv", "trials.csv", "sweep.csv", "sweep.json", "compare.csv", "compare.csv.partial",
                 "summary.json", "figures", "checkpoint")


def _compare_entries(controllers) -> list:
    """``controllers`` as ``(name, key_or_law)``: a text is a Rust law's key; ``(name, law)``
    or a dict's item names a Python law (a function of the ``(N, 5)`` rows)."""
    if isinstance(controllers, dict):
        controllers = list(controllers.items())
    if isinstance(controllers, str):
        controllers = [c for c in controllers.split(",")]
    entries = []
    for c in controllers:
        if isinstance(c, str):
            entries.append((c.strip(), c.strip()))
        elif isinstance(c, tuple) and len(c) == 2 and isinstance(c[0], str) and (isinstance(c[1], str) or callable(c[1])):
            entries.append((c[0], c[1].strip() if isinstance(c[1], str) else c[1]))
        else:
            raise TypeError(f"compare: a controller is a Rust law's key or (name, law), got {c!r}")
    names = [n for n, _ in entries]
    if not names:
        raise ValueError("compare: name at least one controller")
    for n in names:
        if names.count(n) > 1:
            raise ValueError(f"compare: {n} is named twice")
        if not n or "/" in n or n in (".", "..") or any(c in n for c in ',"\\') or not n.isprintable():
            raise ValueError(f"compare: {n!r} cannot name a controller (a folder and a cell of compare.csv: "
                             "no '/', ',', '\"', '\\' or control characters)")
        if n in _RESULT_NAMES:
            raise ValueError(f"compare: {n!r} cannot name a controller: it is the name of a result's file or folder")
    for n, law in entries:
        if law in ("python", "python_diff_drive"):
            raise ValueError(f"compare: {law!r} is a Python law's slot: give the law itself, as (name, law)")
        if isinstance(law, str) and law != n:
            raise ValueError(f"compare: a Rust law is named by its key ({law!r}, not {n!r})")
    return entries


def compare(scene: Scene, controllers, out=None, trials: int = 1, steps=None, threads=None, backend="local"):
    """``scene`` run once per controller (its events, drag, noise and seeds), as ``cotransport
    compare``: returns ``compare.csv`` (one row per controller, in the order given) as a pandas
    DataFrame; the files stay under ``out`` (a new temporary folder by default).

    ``controllers``: Rust laws by their keys (``"sliding_mode"``, ``"pi"``, ``"p"``, ...; see
    ``cotransport compare --help``) and Python laws as ``(name, law)`` pairs (or a dict
    ``{name: law}``), side by side: ``[("learned", policy_law(path)), "sliding_mode", "pi"]``.
    ``trials``: runs per controller, seeded as ``--trials`` seeds them; the row is their mean.
    Each run's files go under ``out/<name>/`` on the local backend. ``backend="ray"``: one
    Ray task per controller (a Python law must pickle), the same frame row for row."""
    import pandas as pd

    entries = _compare_entries(controllers)
    trials = _at_least_one("trials", trials)
    ray = _backend(backend, threads, steps=steps) == "ray"
    for _, law in entries:
        _check_law_kind(scene, law)
    rust = [law for _, law in entries if isinstance(law, str)]
    if rust:
        _core.compare_check(scene._inner, rust, steps)
    if ray:
        from . import ray_backend

        ray_backend.check_laws(entries)
    folder = _folder(out)
    _core.claim_output(str(folder), "compare")  # before anything runs or is written
    if ray:
        from . import ray_backend

        rows = ray_backend.compare(scene, entries, trials, steps)
    else:
        rust_rows = iter(_core.compare_rows(scene._inner, rust, str(folder), trials, steps, threads) if rust else [])
        rows = [next(rust_rows) if isinstance(law, str) else python_law_row(scene, name, law, trials, steps, folder)
                for name, law in entries]
    csv = _core.compare_table(scene._inner, rows, str(folder))
    return pd.read_csv(csv, keep_default_na=False, na_values=[""])


def analyze(scene: Scene, margin=(1e-3, 1e-3)) -> dict:
    """The stability analysis of Sec. V (``cotransport analyze --json``) as a dict."""
    return json.loads(_core.analyze(scene._inner, tuple(margin)))


def plot(folder) -> list:
    """Draws the figures of a run's, trials' or sweep's folder into ``folder/figures/``
    (``cotransport plot``); returns the files written."""
    return [Path(p) for p in _core.plot(str(folder))]
