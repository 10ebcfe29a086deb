"""Who goes first, and on what it depends: a run's order of arrival against the state at the start.

Two agents that both reach their goals arrive in some order. For a run (a team of its own
policies) this module plays seeded episodes, records each episode's start and outcome, and
bins the episodes by a start feature: the signed x offset between two agents (``x[b] - x[a]``,
the lane change's "who is ahead") or any other function of the start positions. Per bin it
reports how often agent ``a`` arrived first among the episodes in which both arrived.

A *fixed convention* is a share near 0 or 1 in every bin (the same agent always goes first,
whatever the start); a *situational* one follows the feature (the agent ahead goes first).
Mixed teams of seeds with different fixed conventions collide, which is the diagnosis of the
mixed-team results in ``results/paper-reproduction/NOTES.md``.

:func:`team_outcomes` bins a team's episodes the same way and adds, per bin, its success and
its failures by kind (an agent off the course, a collision between agents, a timeout): for a
mixed team (one run's agent beside another run's), where two runs that agree on who goes
first in self-play still fail together.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from evaluation.cross_play import check_runs, team
from evaluation.metrics import EpisodeOutcomes
from evaluation.protocols import Run, scenario_of
from evaluation.rollout import run_episodes

StartFeature = Callable[[np.ndarray], np.ndarray]
"""Maps the start positions ``[E, N, 2]`` to one value per episode ``[E]``."""


def x_offset(a: int, b: int) -> StartFeature:
    """The start feature ``x[b] - x[a]`` (positive: ``b`` starts ahead of ``a``)."""
    def feature(starts: np.ndarray) -> np.ndarray:
        return starts[:, b, 0] - starts[:, a, 0]

    return feature


def goal_distance(a: int, b: int, goals: np.ndarray) -> StartFeature:
    """The start feature ``|p[b] - g[b]| - |p[a] - g[a]|`` for fixed goals ``[N, 2]`` (positive:
    ``a`` starts nearer its goal than ``b``; the robots' "who is ahead", whose goals are fixed)."""
    goals = np.asarray(goals, dtype=float)

    def feature(starts: np.ndarray) -> np.ndarray:
        return np.hypot(*(starts[:, b] - goals[b]).T) - np.hypot(*(starts[:, a] - goals[a]).T)

    return feature


@dataclass(frozen=True)
class ArrivalOrder:
    """Per bin of the start feature: the episodes, those in which both agents arrived, and
    the share of those in which agent ``a`` arrived first (NaN where none)."""

    edges: np.ndarray  # [B + 1]
    episodes: np.ndarray  # [B]
    both_arrived: np.ndarray  # [B]
    first_share: np.ndarray  # [B]
    overall: float  # agent a first, over every episode in which both arrived

    def is_fixed(self, margin: float = 0.1) -> bool:
        """Every bin with arrivals has the same agent first at least ``1 - margin`` of the time."""
        shares = self.first_share[~np.isnan(self.first_share)]
        return bool(shares.size) and bool((shares >= 1 - margin).all() or (shares <= margin).all())


def arrival_order(
    starts: np.ndarray, reach_step: np.ndarray, feature: StartFeature, a: int, b: int, edges: Sequence[float]
) -> ArrivalOrder:
    """Bin episodes by ``feature(starts)`` and count who of ``a``/``b`` arrived first.

    ``starts [E, N, 2]`` start positions; ``reach_step [E, N]`` the step each agent reached
    (-1: never). Ties (the same step) count as half a first arrival each. A value beyond
    the edges counts in the outer bin on its side (the outer bins are open-ended).
    """
    edges_arr, index = _bin_index(feature(starts), edges)
    both = (reach_step[:, a] >= 0) & (reach_step[:, b] >= 0)
    first = np.where(reach_step[:, a] < reach_step[:, b], 1.0, np.where(reach_step[:, a] == reach_step[:, b], 0.5, 0.0))
    bins = edges_arr.size - 1
    episodes = np.bincount(index, minlength=bins)
    arrived = np.bincount(index[both], minlength=bins)
    firsts = np.bincount(index[both], weights=first[both], minlength=bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(arrived > 0, firsts / np.maximum(arrived, 1), np.nan)
    overall = float(first[both].mean()) if both.any() else float("nan")
    return ArrivalOrder(edges_arr, episodes, arrived, share, overall)


def _bin_index(values: np.ndarray, edges: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """The edges as an array and each value's bin (the outer bins open-ended); edges that do
    not increase are a ``ValueError``."""
    edges_arr = np.asarray(edges, dtype=float)
    if edges_arr.ndim != 1 or edges_arr.size < 2 or (np.diff(edges_arr) <= 0).any():
        raise ValueError(f"edges must be at least two increasing values, got {list(edges)}")
    return edges_arr, np.clip(np.searchsorted(edges_arr, values, side="right") - 1, 0, edges_arr.size - 2)


@dataclass(frozen=True)
class TeamOutcomes:
    """Per bin of the start feature: who arrived first (:class:`ArrivalOrder`), and the share
    of the bin's episodes that succeeded, in which each agent broke on the course, in which
    agents collided with each other, and that ran out of time (NaN where a bin is empty)."""

    order: ArrivalOrder
    agent_names: tuple[str, ...]
    success: np.ndarray  # [B]
    broken_course: np.ndarray  # [B, A]
    broken_agent: np.ndarray  # [B]
    timeout: np.ndarray  # [B]


def team_outcomes(
    starts: np.ndarray, outcomes: EpisodeOutcomes, feature: StartFeature, a: int, b: int, edges: Sequence[float]
) -> TeamOutcomes:
    """:func:`arrival_order` of ``outcomes`` (episodes starting at ``starts [E, N, 2]``) with
    each bin's success and failures by kind. A timeout is an episode in which nothing broke
    and not every agent arrived."""
    order = arrival_order(starts, np.asarray(outcomes.reach_step), feature, a, b, edges)
    _, index = _bin_index(feature(starts), edges)
    bins = order.edges.size - 1
    counts = np.bincount(index, minlength=bins).astype(float)
    course = np.asarray(outcomes.broken_course, dtype=float)
    collided: np.ndarray = np.any(outcomes.broken_agent, axis=1)
    broke: np.ndarray = collided | np.any(outcomes.broken_course, axis=1)
    if outcomes.broken_traffic is not None:
        broke |= np.any(outcomes.broken_traffic, axis=1)
    timeout: np.ndarray = np.logical_not(np.asarray(outcomes.success) | broke)

    def share(values: np.ndarray) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.bincount(index, weights=values.astype(float), minlength=bins) / counts

    return TeamOutcomes(
        order=order, agent_names=tuple(outcomes.agent_names), success=share(np.asarray(outcomes.success)),
        broken_course=np.stack([share(course[:, i]) for i in range(course.shape[1])], axis=1),
        broken_agent=share(collided), timeout=share(timeout),
    )


def run_team_outcomes(
    run: Run, partner: Run, episodes: int, feature: StartFeature, a: int, b: int, edges: Sequence[float],
    seed: int = 0,
) -> TeamOutcomes:
    """:func:`team_outcomes` of the cross-play cell ``(run, partner)``: ``run``'s agent 0
    beside ``partner``'s other agents, over ``episodes`` seeded episodes."""
    rollout = run_episodes(check_runs([run, partner]), team(run, partner), episodes, seed=seed, record=True)
    assert rollout.trajectories is not None
    return team_outcomes(rollout.trajectories.positions[:, 0], rollout.outcomes, feature, a, b, edges)


def run_arrival_order(
    run: Run, episodes: int, feature: StartFeature, a: int, b: int, edges: Sequence[float], seed: int = 0
) -> ArrivalOrder:
    """:func:`arrival_order` of ``run``'s own team over ``episodes`` seeded episodes."""
    rollout = run_episodes(scenario_of(run), run.policies, episodes, seed=seed, record=True)
    assert rollout.trajectories is not None
    starts = rollout.trajectories.positions[:, 0]
    return arrival_order(starts, np.asarray(rollout.outcomes.reach_step), feature, a, b, edges)

