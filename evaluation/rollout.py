"""Seeded, batched evaluation episodes: exactly N episodes in one batch, optionally recorded.

:func:`run_episodes` builds a :class:`~simcore.batched_env.BatchedMultiAgentEnv` with
``autoreset=False`` and ``num_envs`` = the number of episodes (in chunks of at most
``batch_size``), resets it once with the evaluation seed and steps until every env has
finished: each env plays exactly one episode, so N episodes are exactly N, with no
bias towards short episodes (autoreset would over-sample them within a step budget).
The policies are called once per agent and step on all still-running envs at once.

Each env's episode summary is captured on the step its episode ends (with autoreset off
an env reports ``done`` exactly once, on that step).

Seeding: chunk ``c`` of an evaluation with seed ``s`` uses the env seed
:func:`evaluation.seeding.derived_seed` ``(s, c)``; the episode set depends only on ``(s, episodes, batch_size)``,
so two runs evaluated with the same arguments meet exactly the same starts and noise.
The env's random draws do not depend on the actions (see the draw order in
:mod:`simcore.batched_env`), which is what lets :mod:`evaluation.compromise`
replay the same episodes under two different policies.

Recording keeps every agent's position after every step; an agent that has stopped
(reached, broke) is frozen, so its trajectory is its recorded points up to
``lengths[e, a]`` and the rest repeats its last position.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from evaluation.metrics import EpisodeOutcomes
from evaluation.protocols import Policy
from evaluation.seeding import derived_seed
from simcore.batched_env import ACTION_DIM, BatchedMultiAgentEnv
from simcore.kinematics import X, Y
from simcore.scenario import Scenario

DEFAULT_BATCH_SIZE = 1000


@dataclass(frozen=True)
class Trajectories:
    """Recorded positions of every agent.

    Attributes:
        positions: ``[E, T + 1, A, 2]`` x, y at reset and after every step (frozen agents
            repeat their last position).
        lengths: ``[E, A]`` valid points of each agent's trajectory: 1 + the steps it moved.
    """

    positions: np.ndarray
    lengths: np.ndarray

    def path(self, episode: int, agent: int) -> np.ndarray:
        """``[L, 2]`` one agent's trajectory in one episode."""
        return self.positions[episode, : self.lengths[episode, agent], agent]


@dataclass(frozen=True)
class Rollout:
    """The result of :func:`run_episodes`."""

    outcomes: EpisodeOutcomes
    goals: np.ndarray  # [E, A, 2]
    trajectories: Trajectories | None


def chunk_seed(seed: int, chunk: int) -> int:
    """Env seed of evaluation chunk ``chunk`` (see the module docstring)."""
    return derived_seed(seed, chunk)


def _check_policies(policies: Sequence[Policy], env: BatchedMultiAgentEnv) -> None:
    if len(policies) != env.num_agents:
        raise ValueError(f"got {len(policies)} policies for {env.num_agents} agents {env.agent_names}")
    for i, (policy, name) in enumerate(zip(policies, env.agent_names, strict=True)):
        if not callable(getattr(policy, "act", None)):
            raise TypeError(f"policy {i} ({name}) has no act(obs) method")


def _act(policy: Policy, obs: np.ndarray, deterministic: bool, sa_only: bool, name: str) -> np.ndarray:
    actions = np.asarray(policy.act(obs, deterministic=deterministic, sa_only=sa_only), dtype=np.float64)
    if actions.shape != (len(obs), ACTION_DIM):
        raise ValueError(f"policy of agent {name!r} returned shape {actions.shape}, expected ({len(obs)}, 2)")
    return actions


def _run_chunk(
    scenario: Scenario,
    policies: Sequence[Policy],
    episodes: int,
    seed: int,
    solo: bool,
    sa_only: bool,
    record: bool,
    deterministic: bool,
) -> tuple[dict[str, np.ndarray], np.ndarray, Trajectories | None]:
    env = BatchedMultiAgentEnv(scenario, episodes, solo=solo, seed=seed, autoreset=False)
    _check_policies(policies, env)
    obs, _ = env.reset()
    n, horizon = env.num_agents, scenario.max_steps
    goals = env.goals.copy()
    summary = {
        "success": np.zeros(episodes, dtype=bool),
        "episode_length": np.zeros(episodes, dtype=np.int64),
        "reach_step": np.full((episodes, n), -1, dtype=np.int64),
        "reached": np.zeros((episodes, n), dtype=bool),
        "broken_course": np.zeros((episodes, n), dtype=bool),
        "broken_agent": np.zeros((episodes, n), dtype=bool),
    }
    if env.provider.capacity:  # a world with other road users: its summary has broken_traffic
        summary["broken_traffic"] = np.zeros((episodes, n), dtype=bool)
    finished = np.zeros(episodes, dtype=bool)
    positions = np.empty((episodes, horizon + 1, n, 2)) if record else None
    lengths = np.ones((episodes, n), dtype=np.int64)
    if positions is not None:
        positions[:, 0] = env.state[..., [X, Y]]
    actions = np.zeros((episodes, n, ACTION_DIM))
    t = 0
    while not finished.all():
        if t >= horizon:  # the env truncates at max_steps; this guards the contract
            raise RuntimeError(f"episodes still running after max_steps = {horizon}")
        running = np.flatnonzero(~finished)
        actions[finished] = 0.0
        for i, (policy, name) in enumerate(zip(policies, env.agent_names, strict=True)):
            actions[running, i] = _act(policy, obs[running, i], deterministic, sa_only, name)
        obs, _, _, _, info = env.step(actions)
        t += 1
        lengths += info["active"]
        if positions is not None:
            positions[:, t] = env.state[..., [X, Y]]
        new = info["done"]
        if new.any():
            for key, values in summary.items():
                values[new] = info[key][new]
            finished |= new
    traj = None if positions is None else Trajectories(positions[:, : t + 1].copy(), lengths)
    return summary, goals, traj


def run_episodes(
    scenario: Scenario,
    policies: Sequence[Policy],
    episodes: int,
    *,
    seed: int,
    solo: bool = False,
    sa_only: bool = False,
    record: bool = False,
    deterministic: bool = True,
    batch_size: int = DEFAULT_BATCH_SIZE,
) -> Rollout:
    """Play exactly ``episodes`` seeded episodes of ``scenario`` with one policy per agent.

    Args:
        scenario: the task (``simcore.registry.make_scenario(name, **env_config)``).
        policies: one per agent, in agent-index order.
        episodes: number of episodes (>= 1).
        seed: evaluation seed (see the module docstring).
        solo: every agent alone in its own copy of the world (stage-1 conditions).
        sa_only: ask the policies for their single-agent module only (IATRPO).
        record: keep the trajectories.
        deterministic: act with the policy mean (the default for evaluation).
        batch_size: most episodes stepped in one batch (memory bound).
    """
    for name, value, low in (("episodes", episodes, 1), ("batch_size", batch_size, 1)):
        if not isinstance(value, int) or isinstance(value, bool) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    parts = [
        _run_chunk(scenario, policies, min(batch_size, episodes - start), chunk_seed(seed, c),
                   solo, sa_only, record, deterministic)
        for c, start in enumerate(range(0, episodes, batch_size))
    ]
    summary = {k: np.concatenate([p[0][k] for p in parts]) for k in parts[0][0]}
    outcomes = EpisodeOutcomes(
        agent_names=tuple(scenario.agent_names),
        success=summary["success"],
        reached=summary["reached"],
        broken_course=summary["broken_course"],
        broken_agent=summary["broken_agent"],
        reach_step=summary["reach_step"],
        episode_length=summary["episode_length"],
        broken_traffic=summary.get("broken_traffic"),
    )
    goals = np.concatenate([p[1] for p in parts])
    recorded = [p[2] for p in parts if p[2] is not None]
    trajectories = None
    if recorded:  # chunks may last different numbers of steps: pad with the frozen end
        horizon = max(tr.positions.shape[1] for tr in recorded)
        positions = np.concatenate([
            np.concatenate([tr.positions, np.repeat(tr.positions[:, -1:], horizon - tr.positions.shape[1], axis=1)],
                           axis=1)
            for tr in recorded
        ])
        trajectories = Trajectories(positions, np.concatenate([tr.lengths for tr in recorded]))
    return Rollout(outcomes, goals, trajectories)
