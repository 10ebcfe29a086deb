"""Episode outcomes and the numbers the paper reports from them.

:class:`EpisodeOutcomes` holds one evaluation's per-episode arrays (as the batched env's
episode summary gives them); the functions here turn them into rates, all fractions in
``[0, 1]`` (the report prints percentages):

* **success**: every agent reached its goal (``d < goal_radius`` at some step; a reached
  agent is frozen there), the paper's success;
* **per agent**: reached, broke on the course (``collision_course``), broke on another
  agent (``collision_agent``), or neither before the episode's time limit (``timeout``);
  the three are exclusive and, with ``reached``, sum to one;
* **episode level**: any course collision, any agent-agent collision, mean episode length
  (steps until the last agent stopped or the time limit), mean reach step per agent over
  the episodes where it reached;
* **first arrival** (the paper's level of interaction, Figure 5): the share of episodes in
  which each agent reached its goal first. Only episodes where at least one agent reached
  count (the denominator); agents that reach on the same step share the first place
  equally (two tied agents get half an episode each), so the shares of all agents sum to
  one. The tie rate is reported beside the shares. :func:`place_shares` generalises this to
  every place (second, third) with the same tie rule.

Across runs (training seeds) :func:`mean_std` gives the mean and the *population*
standard deviation (``ddof=0``): the paper's R2 MATRPO entry, 36.92 ± 45.22 over 5 seeds,
is exactly two seeds at 92.3 % and three at 0 with ``ddof=0`` (``ddof=1`` gives 50.56).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

NOT_REACHED = -1
"""``reach_step`` of an agent that never reached its goal (as in the batched env)."""


@dataclass(frozen=True)
class EpisodeOutcomes:
    """Per-episode results of one evaluation (``E`` episodes, ``A`` agents).

    Attributes:
        agent_names: the ``A`` agent names, in index order.
        success: ``[E]`` every agent reached its goal.
        reached: ``[E, A]`` the agent reached its goal.
        broken_course: ``[E, A]`` the agent collided with the course.
        broken_agent: ``[E, A]`` the agent collided with another agent.
        reach_step: ``[E, A]`` step on which it reached (1-based), ``-1`` if never.
        episode_length: ``[E]`` steps the episode lasted.
        broken_traffic: ``[E, A]`` the agent collided with a traffic vehicle (other road
            users); None for a world without them.
    """

    agent_names: tuple[str, ...]
    success: np.ndarray
    reached: np.ndarray
    broken_course: np.ndarray
    broken_agent: np.ndarray
    reach_step: np.ndarray
    episode_length: np.ndarray
    broken_traffic: np.ndarray | None = None

    def __post_init__(self) -> None:
        e, a = len(self.success), len(self.agent_names)
        names = ("reached", "broken_course", "broken_agent", "reach_step")
        for name in (*names, "broken_traffic") if self.broken_traffic is not None else names:
            shape = np.shape(getattr(self, name))
            if shape != (e, a):
                raise ValueError(f"EpisodeOutcomes.{name} must have shape ({e}, {a}), got {shape}")
        if np.shape(self.episode_length) != (e,):
            raise ValueError(f"EpisodeOutcomes.episode_length must have shape ({e},)")
        if e == 0:
            raise ValueError("EpisodeOutcomes needs at least one episode")
        if (np.asarray(self.reached) != (np.asarray(self.reach_step) != NOT_REACHED)).any():
            raise ValueError("EpisodeOutcomes.reach_step must be -1 exactly where reached is False")

    @property
    def num_episodes(self) -> int:
        return len(self.success)

    @property
    def num_agents(self) -> int:
        return len(self.agent_names)

    @property
    def timeout(self) -> np.ndarray:
        """``[E, A]`` neither reached nor broke: still going at the time limit."""
        ended = np.asarray(self.reached) | self.broken_course | self.broken_agent
        return ~(ended | self.broken_traffic) if self.broken_traffic is not None else ~ended


def first_arrival(outcomes: EpisodeOutcomes) -> tuple[np.ndarray, float, int]:
    """Each agent's share of first arrivals (see the module docstring for the tie rule).

    Returns:
        ``shares [A]`` (summing to 1, or all NaN when no agent ever reached), the fraction
        of counted episodes whose first place was tied, and the number of counted episodes.
    """
    places = place_shares(outcomes)
    counted = int(np.asarray(outcomes.reached).any(axis=1).sum())
    step = np.where(outcomes.reached, outcomes.reach_step, np.iinfo(np.int64).max)
    first = step.min(axis=1, keepdims=True)
    winners = (step == first) & np.asarray(outcomes.reached)
    tie_rate = float((winners.sum(axis=1) > 1).sum() / counted) if counted else float("nan")
    return places[:, 0], tie_rate, counted


def place_shares(outcomes: EpisodeOutcomes) -> np.ndarray:
    """``[A, A]``: ``[i, p]`` is the share of counted episodes where agent i finished in place p + 1.

    An agent's place is one plus the number of agents that reached strictly earlier; ``k``
    agents tied on one step split the ``k`` places they occupy evenly (``1/k`` each). An
    agent that never reached gets no place. Counted episodes: at least one agent reached.
    """
    reached = np.asarray(outcomes.reached, dtype=bool)
    step = np.where(reached, outcomes.reach_step, np.iinfo(np.int64).max)
    earlier = (step[:, None, :] < step[:, :, None]).sum(axis=2)  # [E, A] agents strictly before i
    tied = (step[:, None, :] == step[:, :, None]).sum(axis=2)  # [E, A] including i itself
    a = outcomes.num_agents
    place = np.arange(a)[None, None, :]  # [1, 1, P]
    occupies = (place >= earlier[..., None]) & (place < (earlier + tied)[..., None])
    weight = np.where(reached[..., None] & occupies, 1.0 / tied[..., None], 0.0)  # [E, A, P]
    counted = reached.any(axis=1)
    if not counted.any():
        return np.full((a, a), np.nan)
    shares: np.ndarray = weight[counted].sum(axis=0) / counted.sum()
    return shares


def run_metrics(outcomes: EpisodeOutcomes) -> dict[str, float]:
    """Every scalar the evaluation reports for one run, keyed by a flat name.

    Keys: ``success``, ``collision_course_any``, ``collision_agent_any``, ``timeout_any``
    (``collision_traffic_any`` and per agent ``collision_traffic`` too in a world with traffic),
    ``episode_length``, ``first_arrival_ties``, ``episodes``, and per agent ``<key>/<agent>``
    for ``reached``, ``collision_course``, ``collision_agent``, ``timeout``, ``reach_step``
    (mean over the episodes it reached; NaN if never) and ``first_arrival``.
    """
    reached = np.asarray(outcomes.reached, dtype=bool)
    course = np.asarray(outcomes.broken_course, dtype=bool)
    agent = np.asarray(outcomes.broken_agent, dtype=bool)
    timeout = outcomes.timeout
    shares, ties, _ = first_arrival(outcomes)
    out: dict[str, float] = {
        "episodes": float(outcomes.num_episodes),
        "success": float(np.mean(outcomes.success)),
        "collision_course_any": float(course.any(axis=1).mean()),
        "collision_agent_any": float(agent.any(axis=1).mean()),
        "timeout_any": float(timeout.any(axis=1).mean()),
        "episode_length": float(np.mean(outcomes.episode_length)),
        "first_arrival_ties": ties,
    }
    if outcomes.broken_traffic is not None:  # worlds with other road users only (keeps the paper's columns)
        out["collision_traffic_any"] = float(np.asarray(outcomes.broken_traffic, dtype=bool).any(axis=1).mean())
    count = reached.sum(axis=0)
    step_sum = np.where(reached, outcomes.reach_step, 0).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        reach_step = np.where(count > 0, step_sum / np.maximum(count, 1), np.nan)
    per_agent = {
        "reached": reached.mean(axis=0),
        "collision_course": course.mean(axis=0),
        "collision_agent": agent.mean(axis=0),
        "timeout": timeout.mean(axis=0),
        "reach_step": reach_step,
        "first_arrival": shares,
    }
    if outcomes.broken_traffic is not None:
        per_agent["collision_traffic"] = np.asarray(outcomes.broken_traffic, dtype=bool).mean(axis=0)
    for key, values in per_agent.items():
        for name, value in zip(outcomes.agent_names, values, strict=True):
            out[f"{key}/{name}"] = float(value)
    return out


def mean_std(values: Iterable[float]) -> tuple[float, float]:
    """Mean and population standard deviation (``ddof=0``, as the paper's tables), ignoring NaN.

    Returns ``(nan, nan)`` when no finite value is given.
    """
    arr = np.asarray(list(values), dtype=np.float64)
    arr = arr[np.isfinite(arr)]
    if arr.size == 0:
        return float("nan"), float("nan")
    return float(arr.mean()), float(arr.std())


def aggregate(per_run: Sequence[Mapping[str, float]]) -> dict[str, tuple[float, float]]:
    """``{key: (mean, std)}`` over runs for every key present in all of them."""
    if not per_run:
        return {}
    keys = [k for k in per_run[0] if all(k in row for row in per_run)]
    return {k: mean_std(row[k] for row in per_run) for k in keys}
