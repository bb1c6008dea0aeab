"""Multi-agent environments over a scene: a PettingZoo ``ParallelEnv`` (one agent per robot)
and a single-agent Gymnasium ``Env`` for the whole team.

Each agent observes only its own robot: ``vx, vy, heading, v_des, phi`` (its velocity, m/s,
its heading, rad, and the target in its receiver, m/s and rad) at the state the step ended
in, as ideal sensors read them (``Simulation.measurements``: with ideal sensors, what a
Python law is given at the next step). Its action is its force (world frame, N, each
component within ``max_force``; the Rust side clamps the norm, so the Box's corners act as
its edge) or, for a differential-drive robot, its wheel torques (right, left, N m, within
``max_torque``).

Reward (the same for every agent, the team's): minus the load's speed error along and
across the target, ``-(|v . e_phi - v_des| + |v . e_phi^perp|) / v_des`` (1/s scale), minus
``internal_weight`` times the internal force of the step's applied forces (the sum of their
norms less the norm of their sum, N, ``load.csv``'s ``internal_force``), against the
broadcast command in force. Episodes last the scene's duration
(truncation); a simulation failure terminates them with a reward of -100.
"""

from __future__ import annotations

import functools

import numpy as np

from . import Scene, Simulation, SimulationError

try:
    import gymnasium
    from gymnasium import spaces
except ImportError:  # pragma: no cover
    gymnasium = None
try:
    from pettingzoo import ParallelEnv
except ImportError:  # pragma: no cover
    ParallelEnv = object


def _team_reward(sim: Simulation, internal_weight: float) -> float:
    state = sim.load_state()
    v_des, phi = sim.command()
    e = np.array([np.cos(phi), np.sin(phi)])
    v = np.array([state["vx"], state["vy"]])
    along = v @ e - v_des
    across = v @ np.array([-e[1], e[0]])
    scale = max(abs(v_des), 1e-3)
    return float(-(abs(along) + abs(across)) / scale - internal_weight * sim.internal_force())


class CotransportParallelEnv(ParallelEnv):
    """PettingZoo ``ParallelEnv``: agents ``robot_0 .. robot_{N-1}``."""

    metadata = {"name": "cotransport_v0", "render_modes": []}

    def __init__(self, scene: Scene | None = None, internal_weight: float = 0.1, max_steps: int | None = None):
        self.scene = scene if scene is not None else Scene.default()
        self.internal_weight = internal_weight
        self.max_steps = max_steps if max_steps is not None else self.scene.duration_steps
        self.possible_agents = [f"robot_{i}" for i in range(self.scene.robots)]
        self.agents = []
        self._actions = None
        self.sim = None
        probe = Simulation(self.scene, controller=lambda obs: np.zeros((len(obs), 2)))
        self._limits = probe.limits()

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return spaces.Box(-np.inf, np.inf, shape=(5,), dtype=np.float64)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        limit = self._limits[self.possible_agents.index(agent)]
        return spaces.Box(-limit, limit, shape=(2,), dtype=np.float64)

    def _law(self, obs):
        return self._actions

    def _observations(self):
        obs = self.sim.measurements()
        return {a: obs[i].copy() for i, a in enumerate(self.agents)}

    def reset(self, seed=None, options=None):
        scene = self.scene
        if seed is not None:
            scene = scene.copy()
            scene.set("sim.seed", int(seed))
        self.agents = list(self.possible_agents)
        self._actions = np.zeros((len(self.agents), 2))
        self.sim = Simulation(scene, controller=self._law)
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions):
        self._actions = np.array([np.asarray(actions.get(a, (0.0, 0.0)), dtype=np.float64) for a in self.possible_agents])
        terminated = False
        try:
            self.sim.step()
            reward = _team_reward(self.sim, self.internal_weight)
        except SimulationError:
            terminated, reward = True, -100.0
        truncated = self.sim.steps >= self.max_steps
        agents = list(self.agents)
        obs = {a: np.zeros(5) for a in agents} if terminated else self._observations()
        rewards = {a: reward for a in agents}
        terminations = {a: terminated for a in agents}
        truncations = {a: truncated and not terminated for a in agents}
        infos = {a: {} for a in agents}
        if terminated or truncated:
            self.agents = []
        return obs, rewards, terminations, truncations, infos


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
