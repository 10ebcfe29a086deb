"""PettingZoo ``ParallelEnv`` and Gymnasium single-agent views of a batched env.

Both views run one env of :class:`~simcore.batched_env.BatchedMultiAgentEnv` without
autoreset, so their episodes are exactly the batched env's episodes (same draws, same
rules); they add only dict/tuple bookkeeping.

* :class:`ParallelView`: PettingZoo's parallel API. ``agents`` lists the agents still
  active (at reset: every agent, or in a scenario with ``variable_agents`` those present
  in the episode; ``possible_agents`` are then all slots); an agent leaves the list on
  the step it terminates (reached or broken) or is truncated. ``step`` wants an action
  for every agent in ``agents`` and rejects others.
  Each agent's info holds ``reached``, ``broken``, ``collision`` (the kind: ``"course"``,
  ``"traffic"``, ``"agent"`` or ``""``) and, on the episode's last step, ``success``.
  ``entities=`` passes an :class:`~simcore.entities.EntityProvider` (other road users)
  to the world.
* :class:`SingleAgentView`: one agent alone in solo mode (the curriculum's first stage)
  as a ``gymnasium.Env``; its observation is the own-and-goal part of the shared layout,
  which any single-agent library (e.g. stable-baselines3) can train on.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from simcore.batched_env import ACTION_DIM, BatchedMultiAgentEnv, check_seed
from simcore.entities import EntityProvider
from simcore.scenario import Scenario

RenderFn = Callable[[BatchedMultiAgentEnv, list[np.ndarray]], np.ndarray]


def action_space() -> spaces.Box:
    """Normalised (acceleration, angular acceleration) in ``[-1, 1]^2``."""
    return spaces.Box(-1.0, 1.0, shape=(ACTION_DIM,), dtype=np.float32)


def observation_space(size: int, scenario: Scenario) -> spaces.Box:
    """A box that provably holds every observation: coordinates and offsets stay within
    twice the course's largest coordinate (plus one step and noise); the rest is in [-1.2, 1.2]."""
    bound = 2.0 * float(np.max(np.abs(scenario.bounds))) + 1.0
    return spaces.Box(-bound, bound, shape=(size,), dtype=np.float32)


class TrailRecorder:
    """Positions of every agent since the last reset, for drawing trails."""

    def __init__(self) -> None:
        self.points: list[np.ndarray] = []

    def reset(self, env: BatchedMultiAgentEnv) -> None:
        self.points = [env.state[0, :, :2].copy()]

    def record(self, env: BatchedMultiAgentEnv) -> None:
        self.points.append(env.state[0, :, :2].copy())


class ParallelView(ParallelEnv):  # type: ignore[misc]
    """A PettingZoo ``ParallelEnv`` over one env of a scenario (see module docstring)."""

    # a class attribute, as PettingZoo's and Gymnasium's base classes declare it
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "name": "iamarl", "is_parallelizable": True}  # noqa: RUF012

    def __init__(
        self,
        scenario: Scenario,
        *,
        render_mode: str | None = None,
        render_fn: RenderFn | None = None,
        name: str = "iamarl",
        entities: EntityProvider | None = None,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.metadata = {**self.metadata, "name": name}
        self.scenario = scenario
        self.render_mode = render_mode
        self._render_fn = render_fn
        self.batched = BatchedMultiAgentEnv(scenario, 1, autoreset=False, entities=entities)
        self.possible_agents = list(scenario.agent_names)
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._obs_space = observation_space(self.batched.layout.size, scenario)
        self._act_space = action_space()
        self.observation_spaces = {a: self._obs_space for a in self.possible_agents}
        self.action_spaces = {a: self._act_space for a in self.possible_agents}
        self.trails = TrailRecorder()
        self._actions = np.zeros((1, self.batched.num_agents, ACTION_DIM))

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    def _obs_dict(self, obs: np.ndarray, agents: list[str]) -> dict[str, np.ndarray]:
        return {a: obs[0, self._index[a]].astype(np.float32) for a in agents}

    def reset(
        self, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        obs, _ = self.batched.reset(seed=seed)
        present = self.batched.present[0]  # all of them, except in a scenario with variable_agents
        self.agents = [a for a in self.possible_agents if present[self._index[a]]]
        self.trails.reset(self.batched)
        return self._obs_dict(obs, self.agents), {a: {} for a in self.agents}

    def step(self, actions: Mapping[str, Any]) -> tuple[dict[str, Any], ...]:
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        if len(actions) != len(self.agents) or not all(a in actions for a in self.agents):
            unknown = sorted(set(actions) - set(self.agents))
            if unknown:
                raise ValueError(f"actions given for agents not in play: {unknown}; agents in play: {self.agents}")
            raise ValueError(f"missing actions for agents {[a for a in self.agents if a not in actions]}")
        batch = self._actions
        batch[...] = 0.0
        for agent, action in actions.items():
            arr = np.asarray(action, dtype=np.float64)
            if arr.shape != (ACTION_DIM,):
                raise ValueError(f"action for agent '{agent}' must have shape (2,), got {arr.shape}")
            batch[0, self._index[agent]] = arr
        obs, rewards, terminated, truncated, info = self.batched.step(batch)
        self.trails.record(self.batched)
        live = self.agents
        obs_d = self._obs_dict(obs, live)
        rew_d = {a: float(rewards[0, self._index[a]]) for a in live}
        term_d = {a: bool(terminated[0, self._index[a]]) for a in live}
        trunc_d = {a: bool(truncated[0, self._index[a]]) for a in live}
        info_d: dict[str, dict[str, Any]] = {}
        for a in live:
            i = self._index[a]
            kind = self.collision_kind(i) if term_d[a] else ""  # an agent in play has not broken before
            info_d[a] = {"reached": bool(self.batched.reached[0, i]), "broken": bool(kind), "collision": kind}
            if info["done"][0]:
                info_d[a]["success"] = bool(info["success"][0])
        self.agents = [a for a in live if not (term_d[a] or trunc_d[a])]
        return obs_d, rew_d, term_d, trunc_d, info_d

    def collision_kind(self, index: int) -> str:
        """What agent ``index`` broke on in this episode: ``"course"``, ``"traffic"``
        (another road user), ``"agent"`` (another learned agent) or ``""`` (not broken)."""
        for kind, flags in self.batched.broken_by_kind().items():
            if flags[0, index]:
                return kind
        return ""

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._render_fn is None:
            raise NotImplementedError("this scenario has no renderer")
        return self._render_fn(self.batched, self.trails.points)

    def state(self) -> np.ndarray:
        """Global state: every agent's true (x, y, v, w, heading) and goal, flattened."""
        return np.concatenate([self.batched.state[0], self.batched.goals[0]], axis=1).ravel().astype(np.float32)

    def close(self) -> None:
        pass


class SingleAgentView(gymnasium.Env):  # type: ignore[misc]
    """One agent alone (solo mode) as a ``gymnasium.Env`` (see module docstring)."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012

    def __init__(
        self,
        scenario: Scenario,
        agent: str | int = 0,
        *,
        render_mode: str | None = None,
        render_fn: RenderFn | None = None,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        names = list(scenario.agent_names)
        if isinstance(agent, str):
            if agent not in names:
                raise ValueError(f"agent must be one of {names}, got {agent!r}")
            index = names.index(agent)
        else:
            if not 0 <= agent < len(names):
                raise ValueError(f"agent index must be in [0, {len(names) - 1}], got {agent}")
            index = agent
        self.agent = names[index]
        self.batched = BatchedMultiAgentEnv(scenario, 1, solo=True, autoreset=False, agent_indices=(index,))
        self.render_mode = render_mode
        self._render_fn = render_fn
        self._part = self.batched.layout.own_and_goal
        size = self._part.stop - self._part.start
        self.observation_space = observation_space(size, scenario)
        self.action_space = action_space()
        self.trails = TrailRecorder()

    def _obs(self) -> np.ndarray:
        return self.batched.obs[0, 0, self._part].astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        check_seed(seed)
        super().reset(seed=seed)
        if seed is not None or not hasattr(self, "_seeded"):
            self.batched.reset(seed=int(self.np_random.integers(2**63 - 1)))
            self._seeded = True
        else:
            self.batched.reset()
        self.trails.reset(self.batched)
        return self._obs(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.batched.finished[0]:  # (also before the first reset: no agent is active yet)
            raise RuntimeError("step() called before reset() or after the episode ended; call reset() first")
        arr = np.asarray(action, dtype=np.float64)
        if arr.shape != (ACTION_DIM,):
            raise ValueError(f"action must have shape (2,), got {arr.shape}")
        _, rewards, terminated, truncated, info = self.batched.step(arr[None, None, :])
        self.trails.record(self.batched)
        out = {"reached": bool(self.batched.reached[0, 0])}
        if info["done"][0]:
            out["success"] = bool(info["success"][0])
        return self._obs(), float(rewards[0, 0]), bool(terminated[0, 0]), bool(truncated[0, 0]), out

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        if self._render_fn is None:
            raise NotImplementedError("this scenario has no renderer")
        return self._render_fn(self.batched, self.trails.points)
