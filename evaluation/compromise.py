"""Trajectory change: how far each agent's full IATRPO path departs from its SA-only path.

For every evaluation episode the same start and the same noise are played twice: once
with every agent on its full policy (SA + MA module) in the multi-agent world, once with
every agent on its frozen stage-1 single-agent module alone (``sa_only=True``). The
discrete Fréchet distance between an agent's two trajectories measures how much it
changed its behaviour for the others; an agent's *compromise* is its mean distance over
the episodes divided by the sum of all agents' means (the paper's Figure 4 shares).

Same start and noise: both rollouts use the same evaluation seed, and the batched env's
random draws (starts, action noise, observation noise) do not depend on the actions, so
both replays see identical draws step for step; :func:`trajectory_change` checks that the
starts and goals agree.

Where the SA-only replay happens (``sa_world``, a decision the paper leaves open):

* ``"solo"`` (default): every agent alone in its own copy of the world (stage-1
  conditions), so its SA path is the one it would drive without anybody else; the paper's
  dashed SA paths run through the other agents ("the single agent trajectory is in
  collision with the other agent"), which only a world without the others produces. This
  replay runs in ``sa_scenario``, the same scenario with ``solo_goals = "own"``, so that
  solo mode keeps each agent's own goal and draws no extra random numbers.
* ``"shared"``: all agents on their SA modules in the multi-agent world, where collisions
  stop them.

Each trajectory runs until its agent stops (reached, broke, or the time limit); a frozen
agent's later points repeat its last position, which leaves the discrete Fréchet distance
unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from evaluation.frechet import frechet_distance_batch
from evaluation.protocols import Policy
from evaluation.rollout import DEFAULT_BATCH_SIZE, Rollout, run_episodes
from simcore.scenario import Scenario

SA_WORLDS = ("solo", "shared")


@dataclass(frozen=True)
class TrajectoryChange:
    """Paired SA-only and full rollouts of the same episodes and their Fréchet distances."""

    agent_names: tuple[str, ...]
    full: Rollout
    single: Rollout
    distances: np.ndarray  # [E, A]

    @property
    def mean_distance(self) -> np.ndarray:
        """``[A]`` each agent's mean Fréchet distance over the episodes."""
        result: np.ndarray = self.distances.mean(axis=0)
        return result

    @property
    def shares(self) -> np.ndarray:
        """``[A]`` each agent's share of the summed mean distances (NaN if all are zero)."""
        mean = self.mean_distance
        total = mean.sum()
        return mean / total if total > 0 else np.full_like(mean, np.nan)

    def showcase_episode(self) -> int:
        """A telling episode to draw: the largest total change among the episodes where the full
        policies succeed and every SA-only agent reaches its goal too (so the change is the
        agents' adaptation, not an SA failure); failing that, among the full successes; then any.
        """
        total = self.distances.sum(axis=1)
        full = np.asarray(self.full.outcomes.success)
        both = full & np.asarray(self.single.outcomes.reached).all(axis=1)
        for mask in (both, full, np.ones_like(full)):
            if mask.any():
                pool = np.flatnonzero(mask)
                return int(pool[np.argmax(total[pool])])
        raise AssertionError("unreachable: the last mask is all True")


def trajectory_change(
    scenario: Scenario,
    policies: Sequence[Policy],
    episodes: int,
    *,
    seed: int,
    sa_world: str = "solo",
    sa_scenario: Scenario | None = None,
    batch_size: int = DEFAULT_BATCH_SIZE,
) -> TrajectoryChange:
    """Replay ``episodes`` seeded episodes under the full and the SA-only policies (see module docstring).

    ``sa_scenario`` (``sa_world="solo"`` only, required there): ``scenario`` with
    ``solo_goals = "own"``, e.g. ``evaluation.protocols.scenario_of(run, solo_goals="own")``.
    """
    if sa_world not in SA_WORLDS:
        raise ValueError(f"sa_world must be one of {SA_WORLDS}, got {sa_world!r}")
    if sa_world == "solo" and (sa_scenario is None or sa_scenario.solo_goals != "own"
                               or sa_scenario.name != scenario.name):
        raise ValueError("sa_world='solo' needs sa_scenario: the same scenario with solo_goals='own'")
    if sa_world == "shared" and sa_scenario is not None:
        raise ValueError("sa_scenario goes with sa_world='solo' only (the shared replay runs in scenario)")
    full = run_episodes(scenario, policies, episodes, seed=seed, record=True, batch_size=batch_size)
    if sa_world == "solo":
        assert sa_scenario is not None
        single = run_episodes(sa_scenario, policies, episodes, seed=seed, solo=True, sa_only=True,
                              record=True, batch_size=batch_size)
    else:
        single = run_episodes(scenario, policies, episodes, seed=seed, sa_only=True, record=True,
                              batch_size=batch_size)
    assert full.trajectories is not None and single.trajectories is not None
    if not (np.array_equal(full.goals, single.goals)
            and np.array_equal(full.trajectories.positions[:, 0], single.trajectories.positions[:, 0])):
        raise RuntimeError("the SA-only and full replays did not start from the same states and goals; "
                           "the env's random draws must not depend on the actions (simcore.batched_env)")
    e, _, a, _ = full.trajectories.positions.shape

    def flat(tr: Any) -> tuple[np.ndarray, np.ndarray]:
        return tr.positions.transpose(0, 2, 1, 3).reshape(e * a, -1, 2), tr.lengths.reshape(e * a)

    p, p_len = flat(full.trajectories)
    q, q_len = flat(single.trajectories)
    distances = frechet_distance_batch(p, q, p_len, q_len).reshape(e, a)
    return TrajectoryChange(tuple(scenario.agent_names), full, single, distances)
