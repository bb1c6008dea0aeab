"""Multi-agent environments over a scene: a PettingZoo ``ParallelEnv`` (one agent per robot)
and a single-agent Gymnasium ``Env`` for the whole team.

Each agent observes only its own robot: ``vx, vy, heading, v_des, phi`` (its velocity, m/s,
its heading, rad, and the target in its receiver, m/s and rad), exactly what its sensors
read at the start of the step its action is for, noise, bias and filter included
(``Simulation.sense``: a point mass's velocity and heading sensors, a differential-drive
robot's state estimate). Its action is its force (world frame, N, each
component within ``max_force``; the Rust side clamps the norm, so the Box's corners act as
its edge) or, for a differential-drive robot, its wheel torques (right, left, N m, within
``max_torque``).

Reward (the same for every agent, the team's): minus the load's speed error along and
across the target, ``-(|v . e_phi - v_des| + |v . e_phi^perp|) / max(|v_des|, 1e-3)``, minus
``internal_weight`` times the internal force of the step's applied forces (the sum of their
norms less the norm of their sum, N, ``load.csv``'s ``internal_force``), against the
broadcast command that was in force during the step. Episodes last the scene's duration
(truncation); a simulation failure terminates them with a reward of -100.
"""

from __future__ import annotations

import functools

import numpy as np

from . import Scene, Simulation, SimulationError, _core

try:
    import gymnasium
    from gymnasium import spaces
except ImportError:  # pragma: no cover
    gymnasium = spaces = None
try:
    from pettingzoo import ParallelEnv
except ImportError:  # pragma: no cover
    ParallelEnv = object


def _rewards(vx, vy, v_des, phi, internal_n, internal_weight: float) -> np.ndarray:
    """The team reward of each environment (arrays of the load's velocity, m/s, the command in
    force, m/s and rad, and the internal force, N): one formula for every environment class."""
    c, s = np.cos(phi), np.sin(phi)
    along = vx * c + vy * s - v_des
    across = -vx * s + vy * c
    scale = np.maximum(np.abs(v_des), 1e-3)
    return -(np.abs(along) + np.abs(across)) / scale - internal_weight * internal_n


def _team_reward(sim: Simulation, internal_weight: float) -> float:
    state = sim.load_state()
    v_des, phi = sim.command()
    r = _rewards(np.array([state["vx"]]), np.array([state["vy"]]), np.array([v_des]), np.array([phi]),
                 np.array([sim.internal_force()]), internal_weight)
    return float(r[0])


class CotransportParallelEnv(ParallelEnv):
    """PettingZoo ``ParallelEnv``: agents ``robot_0 .. robot_{N-1}``."""

    metadata = {"name": "cotransport_v0", "render_modes": []}

    def __init__(self, scene: Scene | None = None, internal_weight: float = 0.1, max_steps: int | None = None):
        self.scene = scene if scene is not None else Scene.default()
        self.internal_weight = internal_weight
        self.max_steps = max_steps if max_steps is not None else self.scene.duration_steps
        self.possible_agents = [f"robot_{i}" for i in range(self.scene.robots)]
        self.agents = []
        self.sim = None
        self._limits = Simulation(self.scene, controller="external").limits()

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return spaces.Box(-np.inf, np.inf, shape=(5,), dtype=np.float64)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        limit = self._limits[self.possible_agents.index(agent)]
        return spaces.Box(-limit, limit, shape=(2,), dtype=np.float64)

    def _observations(self):
        # The first half of the next step: what each robot's controller reads at it.
        obs = self.sim.sense()
        return {a: obs[i].copy() for i, a in enumerate(self.agents)}

    def reset(self, seed=None, options=None):
        scene = self.scene
        if seed is not None:
            scene = scene.copy()
            scene.set("sim.seed", int(seed))
        self.agents = list(self.possible_agents)
        self.sim = Simulation(scene, controller="external")
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions):
        commands = np.array([np.asarray(actions.get(a, (0.0, 0.0)), dtype=np.float64) for a in self.possible_agents])
        terminated = False
        agents = list(self.agents)
        try:
            self.sim.act(commands)
            reward = _team_reward(self.sim, self.internal_weight)
            obs = self._observations()
        except SimulationError:
            terminated, reward = True, -100.0
            obs = {a: np.zeros(5) for a in agents}
        truncated = self.sim.steps >= self.max_steps
        rewards = {a: reward for a in agents}
        terminations = {a: terminated for a in agents}
        truncations = {a: truncated and not terminated for a in agents}
        infos = {a: {} for a in agents}
        if terminated or truncated:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def save_state(self) -> dict:
        """This environment's state: its simulation's ``snapshot()`` (taken where ``step``
        left it, the next step sensed) and its live agents. ``load_state`` goes on from it
        exactly as this environment would, as often as asked."""
        if self.sim is None:
            raise RuntimeError("save_state() before reset(): there is no episode to save")
        return {"simulation": self.sim.snapshot(), "agents": list(self.agents)}

    def load_state(self, state: dict) -> None:
        """Goes on from ``state`` (a ``save_state()`` of an environment of the same scene)."""
        self.sim = Simulation.restore(state["simulation"])
        self.agents = list(state["agents"])


if gymnasium is not None:

    class CotransportTeamEnv(gymnasium.Env):
        """The whole team as one agent: observation ``(N, 5)`` flattened, action ``(N, 2)``
        flattened (each robot's force, N)."""

        metadata = {"render_modes": []}

        def __init__(self, scene: Scene | None = None, internal_weight: float = 0.1, max_steps: int | None = None):
            self._env = CotransportParallelEnv(scene, internal_weight, max_steps)
            n = len(self._env.possible_agents)
            limits = np.repeat(np.asarray(self._env._limits, dtype=np.float64), 2)
            self.observation_space = spaces.Box(-np.inf, np.inf, shape=(5 * n,), dtype=np.float64)
            self.action_space = spaces.Box(-limits, limits, dtype=np.float64)

        def reset(self, seed=None, options=None):
            super().reset(seed=seed)
            obs, _ = self._env.reset(seed=seed, options=options)
            return np.concatenate([obs[a] for a in self._env.possible_agents]), {}

        def step(self, action):
            action = np.asarray(action, dtype=np.float64).reshape(-1, 2)
            actions = {a: action[i] for i, a in enumerate(self._env.possible_agents)}
            obs, rewards, term, trunc, _ = self._env.step(actions)
            a0 = self._env.possible_agents[0]
            flat = np.concatenate([obs[a] for a in self._env.possible_agents])
            return flat, rewards[a0], term[a0], trunc[a0], {}


if gymnasium is not None:
    from gymnasium.vector import AutoresetMode, VectorEnv
    from gymnasium.vector.utils import batch_space
else:  # pragma: no cover
    VectorEnv = object


class CotransportVecEnv(VectorEnv):
    """A Gymnasium 1.x ``VectorEnv`` of ``num_envs`` copies of a scene (or the ``scenes``
    given, all with the same number of robots and of one shape: step, world radius, solver
    iterations (an arena or none; for Pheenos, the load's mass ratio), kind, law, events,
    supervisor, bearings) stepped in one call on Rust threads
    (``cotransport._core.Batch``): ``(E, N, ...)`` arrays instead of dicts.

    ``single_observation_space`` is a robot team's ``(N, 5)`` sensor rows (as the
    ``ParallelEnv`` gives them, ``vx, vy, heading, v_des, phi``), ``single_action_space`` its
    ``(N, 2)`` forces (N) or wheel torques (N m) within each robot's limit;
    ``observation_space`` and ``action_space`` are those batched (``(E, N, 5)``,
    ``(E, N, 2)``). ``reset(seed=s)`` starts environment ``e`` with ``sim.seed = s + e`` (or
    ``seed=[s_0, ..., s_{E-1}]``, one each); ``step(actions)`` returns ``obs, rewards (E,),
    terminations (E,), truncations (E,), infos`` with the ``ParallelEnv``'s reward and
    episode rules, per environment.

    Autoreset is Gymnasium's same-step mode (``metadata["autoreset_mode"]`` is
    ``AutoresetMode.SAME_STEP``): an environment that ends is reset in the same call with its
    seed plus ``E``, the observation returned for it is its new episode's first, and its last
    one is in ``infos["final_obs"]`` (an object array, ``None`` for the environments that go
    on) with the mask ``infos["_final_obs"]``, beside ``infos["final_info"]`` (each
    environment's last info: none here, so an empty dict) and its mask ``infos["_final_info"]``,
    as Gymnasium's own ``SyncVectorEnv`` gives them in that mode. ``max_steps`` defaults to
    the first scene's duration, for every environment.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP if gymnasium is not None else "SameStep",
                "render_modes": []}

    def __init__(self, scene: Scene | None = None, num_envs: int = 8, internal_weight: float = 0.1,
                 max_steps: int | None = None, threads: int | None = None, scenes=None):
        self.scenes = list(scenes) if scenes is not None else [scene if scene is not None else Scene.default()] * num_envs
        if not self.scenes:
            raise ValueError("CotransportVecEnv needs at least one scene")
        self.num_envs = len(self.scenes)
        self.internal_weight = internal_weight
        self.max_steps = max_steps if max_steps is not None else self.scenes[0].duration_steps
        self.threads = threads
        self.num_agents = self.scenes[0].robots
        limits = np.asarray(Simulation(self.scenes[0], controller="external").limits(), dtype=np.float64)
        if spaces is not None:
            self.single_observation_space = spaces.Box(-np.inf, np.inf, shape=(self.num_agents, 5), dtype=np.float64)
            high = np.repeat(limits[:, None], 2, axis=1)
            self.single_action_space = spaces.Box(-high, high, dtype=np.float64)
            self.observation_space = batch_space(self.single_observation_space, self.num_envs)
            self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._batch = None
        self._seeds = None

    def _seeded(self, k: int, seed: int):
        scene = self.scenes[k].copy()
        scene.set("sim.seed", int(seed))
        return scene._inner

    def reset(self, *, seed=None, options=None):
        """Starts every environment (``seed``: an int ``s`` gives environment ``e`` the seed
        ``s + e``; a list gives each its own, ``None`` entries the scene's ``sim.seed + e``),
        or with ``options={"reset_mask": mask}`` only those the ``(E,)`` bool mask names (the
        others go on)."""
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if options:
            raise ValueError(f"reset: unknown options {sorted(options)} (CotransportVecEnv takes reset_mask)")
        default = int(self.scenes[0].get("sim.seed"))
        if isinstance(seed, (list, tuple, np.ndarray)):
            if len(seed) != self.num_envs:
                raise ValueError(f"reset: {len(seed)} seeds for {self.num_envs} environments")
            seeds = [default + k if s is None else int(s) for k, s in enumerate(seed)]
        else:
            base = int(seed) if seed is not None else default
            seeds = [base + k for k in range(self.num_envs)]
        if mask is not None:
            mask = np.asarray(mask, dtype=bool)
            if mask.shape != (self.num_envs,):
                raise ValueError(f"reset: reset_mask has shape {mask.shape}, expected ({self.num_envs},)")
            if self._batch is None:
                raise RuntimeError("reset: a reset_mask needs a reset() of every environment first")
        if VectorEnv is not object and isinstance(seed, (int, np.integer)):
            super().reset(seed=int(seed))
        self.closed = False
        if mask is not None:
            chosen = np.flatnonzero(mask)
            self._seeds[chosen] = np.array(seeds, dtype=np.uint64)[chosen]
            self._batch.reset(chosen.tolist(), [int(s) for s in self._seeds[chosen]])
            return self._batch.observations(), {}
        self._seeds = np.array(seeds, dtype=np.uint64)
        scenes = [self._seeded(k, s) for k, s in enumerate(self._seeds)]
        self._batch = _core.Batch(scenes, self.threads)
        return self._batch.observations(), {}

    def save_state(self, k: int) -> dict:
        """Environment ``k``'s state: its simulation's state (as ``Simulation.snapshot()``
        gives it, the next step sensed) and its seed. ``load_state`` (here, in another
        ``CotransportVecEnv`` of a scene of this shape, or ``Simulation.restore`` of its
        ``"simulation"``) goes on from it exactly as environment ``k`` would."""
        if self._batch is None:
            raise RuntimeError("save_state() before reset(): there is no episode to save")
        return {"simulation": self._batch.save_state(int(k)), "seed": int(self._seeds[k])}

    def load_state(self, k: int, state: dict) -> np.ndarray:
        """Environment ``k`` goes on from ``state`` (a ``save_state``); the others are left as
        they are. Returns the batch's observations (``k``'s the state's)."""
        if self._batch is None:
            raise RuntimeError("load_state() before reset(): reset() builds the environments first")
        self._batch.load_state(int(k), bytes(state["simulation"]))
        self._seeds[k] = state["seed"]
        return self._batch.observations()

    def step(self, actions):
        if self._batch is None:
            raise RuntimeError("call reset() first")
        actions = np.ascontiguousarray(actions, dtype=np.float64).reshape(self.num_envs, self.num_agents, 2)
        batch = self._batch
        batch.act(actions)
        loads, commands = batch.loads(), batch.commands()
        rewards = _rewards(loads[:, 4], loads[:, 5], commands[:, 0], commands[:, 1], batch.internal_forces(),
                           self.internal_weight)
        terminated = np.array([e is not None for e in batch.errors()])
        rewards[terminated] = -100.0
        truncated = (np.array(batch.steps()) >= self.max_steps) & ~terminated
        obs = batch.observations()
        infos = {}
        done = terminated | truncated
        if done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            for e in np.flatnonzero(done):
                final_obs[e] = obs[e].copy()
            infos = {"final_obs": final_obs, "_final_obs": done.copy(), "final_info": {}, "_final_info": done.copy()}
            ended = np.flatnonzero(done)
            self._seeds[ended] += np.uint64(self.num_envs)
            batch.reset(ended.tolist(), [int(s) for s in self._seeds[ended]])
            obs = batch.observations()
        return obs, rewards, terminated, truncated, infos

    def close_extras(self, **kwargs):
        self._batch = None

    if VectorEnv is object:  # pragma: no cover (without gymnasium)

        def close(self, **kwargs):
            self._batch = None


class Sb3VecEnv:
    """A Stable-Baselines3 ``VecEnv`` over a ``CotransportVecEnv`` (``to_sb3(vec)`` builds it
    as a subclass of SB3's ``VecEnv`` when ``stable_baselines3`` is installed; without it,
    this class has the methods SB3's algorithms and wrappers call: ``reset``, ``step_async``,
    ``step_wait``, ``step``, ``seed``, ``set_options``, ``close``, ``get_attr``, ``set_attr``,
    ``has_attr``, ``env_method`` (none), ``env_is_wrapped``; no rendering).

    Its spaces are the single environment's (``(N, 5)`` observations, ``(N, 2)`` actions).
    ``reset()`` returns the observations only; ``step_async(actions)`` then ``step_wait()``
    return ``obs, rewards, dones, infos`` with ``infos`` a list of one dict per environment;
    every ``infos[e]`` has ``"TimeLimit.truncated"`` (True when its step ran out of steps
    rather than failed), and one that ended also ``"terminal_observation"`` (its last
    observation, the returned one being its next episode's first), as SB3's own
    ``DummyVecEnv`` gives them. ``seed(s)`` sets the seeds of the next ``reset()``
    (environment ``e``: ``s + e``; no ``s``: a random one, as SB3 draws).
    """

    def __init__(self, vec: CotransportVecEnv):
        self.venv = vec
        self.num_envs = vec.num_envs
        self.observation_space = vec.single_observation_space
        self.action_space = vec.single_action_space
        self.render_mode = None
        self.metadata = vec.metadata
        self.reset_infos = [{} for _ in range(vec.num_envs)]
        self._next_seed = None
        self._actions = None

    def reset(self):
        obs, _ = self.venv.reset(seed=self._next_seed)
        self._next_seed = None
        return obs

    def step_async(self, actions):
        self._actions = np.asarray(actions, dtype=np.float64)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_async() first")
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        # As DummyVecEnv: every info says whether its step ran out of time; an ended one also
        # holds its last observation.
        out = [{"TimeLimit.truncated": bool(truncated[e] and not terminated[e])} for e in range(self.num_envs)]
        for e in np.flatnonzero(dones):
            out[e]["terminal_observation"] = infos["final_obs"][e]
        return obs, rewards.astype(np.float32), dones, out

    def step(self, actions):
        self.step_async(actions)
        return self.step_wait()

    def seed(self, seed=None):
        # As SB3's VecEnv: no seed draws one; environment e gets seed + e at the next reset.
        if seed is None:
            seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))
        self._next_seed = seed
        return [seed + e for e in range(self.num_envs)]

    def set_options(self, options=None):
        given = options if isinstance(options, (list, tuple)) else [options]
        if any(given):
            raise ValueError("a CotransportVecEnv's environments take no reset options")

    def has_attr(self, attr_name):
        return hasattr(self.venv, attr_name)

    def close(self):
        self.venv.close()

    def _indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices

    def get_attr(self, attr_name, indices=None):
        # One vectorized environment: an attribute of it, the same for every index.
        return [getattr(self.venv, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name, value, indices=None):
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        raise NotImplementedError("the environments of a CotransportVecEnv have no methods of their own")

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._indices(indices)]


def to_sb3(vec: CotransportVecEnv):
    """``vec`` as a Stable-Baselines3 ``VecEnv`` (``stable_baselines3`` needed): an
    ``Sb3VecEnv`` that is also an instance of SB3's ``VecEnv``."""
    from stable_baselines3.common.vec_env import VecEnv as _Sb3VecEnv

    class CotransportSb3VecEnv(Sb3VecEnv, _Sb3VecEnv):
        # The protocol's methods are Sb3VecEnv's (first in the order); SB3's base only adds
        # its own bookkeeping.
        def __init__(self, vec):
            Sb3VecEnv.__init__(self, vec)
            _Sb3VecEnv.__init__(self, vec.num_envs, vec.single_observation_space, vec.single_action_space)
            self.metadata = vec.metadata  # (SB3's own init sets its default)

    return CotransportSb3VecEnv(vec)
