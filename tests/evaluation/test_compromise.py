"""Trajectory change: same starts and noise in both replays, distances, shares."""

from __future__ import annotations

import numpy as np
import pytest
from evaluation_fakes import GoalSeeker, replay

from evaluation.compromise import trajectory_change
from evaluation.frechet import frechet_distance
from simcore.registry import make_scenario


def test_solo_and_full_replays_share_starts_and_noise() -> None:
    policies = [GoalSeeker("left", cruise=0.7), GoalSeeker("right", cruise=0.8)]
    change = replay("R2", policies, 60, seed=4)
    full, single = change.full.trajectories, change.single.trajectories
    assert full is not None and single is not None
    np.testing.assert_array_equal(full.positions[:, 0], single.positions[:, 0])
    # the distances are the Fréchet distances of the recorded paths
    for e in (0, 17, 59):
        for a in (0, 1):
            want = frechet_distance(full.path(e, a), single.path(e, a))
            assert change.distances[e, a] == pytest.approx(want, abs=1e-12)
    assert (change.distances > 0).any()
    assert change.shares.sum() == pytest.approx(1.0)
    shown = change.showcase_episode()
    assert change.full.outcomes.success[shown] and change.single.outcomes.reached[shown].all()
    both = np.asarray(change.full.outcomes.success) & np.asarray(change.single.outcomes.reached).all(axis=1)
    assert change.distances[shown].sum() == change.distances[both].sum(axis=1).max()


def test_a_policy_without_a_multi_agent_part_does_not_change_alone() -> None:
    # yield_factor 1: the full policy equals its SA module; while both robots drive, the
    # noise streams and actions are identical, so any change comes from the others
    # (collisions in the shared world), never from the replay itself
    policies = [GoalSeeker(a, yield_factor=1.0) for a in ("left", "right")]
    change = replay("R2", policies, 40, seed=0, sa_world="shared")
    np.testing.assert_array_equal(change.distances, 0.0)
    solo = replay("R2", policies, 40, seed=0)
    collided = np.asarray(solo.full.outcomes.broken_agent).any(axis=1)
    np.testing.assert_array_equal(solo.distances[~collided], 0.0)
    assert (solo.distances[collided] > 0).all()


def test_the_yielding_agent_changes_more() -> None:
    # only the right robot slows down for the other: it carries the compromise
    policies = [GoalSeeker("left", yield_factor=1.0), GoalSeeker("right", yield_factor=0.1, yield_radius=1.5)]
    for world in ("solo", "shared"):
        change = replay("R2", policies, 100, seed=1, sa_world=world)
        assert change.shares[1] > change.shares[0]


def test_bad_sa_world_is_named() -> None:
    with pytest.raises(ValueError, match="sa_world must be one of"):
        replay("R2", [GoalSeeker("left"), GoalSeeker("right")], 2, seed=0, sa_world="alone")


def test_the_solo_replay_needs_its_own_goal_scenario() -> None:
    policies = [GoalSeeker("left"), GoalSeeker("right")]
    with pytest.raises(ValueError, match="needs sa_scenario"):
        trajectory_change(make_scenario("R2"), policies, 2, seed=0)
    with pytest.raises(ValueError, match="needs sa_scenario"):
        trajectory_change(make_scenario("R2"), policies, 2, seed=0, sa_scenario=make_scenario("R2"))
    with pytest.raises(ValueError, match="sa_world='solo' only"):
        trajectory_change(make_scenario("R2"), policies, 2, seed=0, sa_world="shared",
                          sa_scenario=make_scenario("R2", solo_goals="own"))
