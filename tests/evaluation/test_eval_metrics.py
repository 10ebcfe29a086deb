"""Success, per-agent outcomes, first arrival with ties, mean ± std on scripted outcomes."""

from __future__ import annotations

import numpy as np
import pytest

from evaluation.metrics import (
    EpisodeOutcomes,
    aggregate,
    first_arrival,
    mean_std,
    place_shares,
    run_metrics,
)


def outcomes(reach_step: list[list[int]], course: list[list[bool]] | None = None,
             agent: list[list[bool]] | None = None, names: tuple[str, ...] = ("a", "b")) -> EpisodeOutcomes:
    step = np.array(reach_step)
    reached = step >= 0
    course_arr = np.zeros_like(reached) if course is None else np.array(course)
    agent_arr = np.zeros_like(reached) if agent is None else np.array(agent)
    length = np.where(reached, step, 100).max(axis=1)
    return EpisodeOutcomes(names, reached.all(axis=1), reached, course_arr, agent_arr, step, length)


def test_success_and_per_agent_outcomes() -> None:
    # ep0: both reach; ep1: b hits the wall; ep2: a and b collide; ep3: b times out
    o = outcomes(
        [[10, 12], [8, -1], [-1, -1], [20, -1]],
        course=[[False, False], [False, True], [False, False], [False, False]],
        agent=[[False, False], [False, False], [True, True], [False, False]],
    )
    m = run_metrics(o)
    assert m["success"] == 0.25
    assert m["reached/a"] == 0.75 and m["reached/b"] == 0.25
    assert m["collision_course/b"] == 0.25 and m["collision_course/a"] == 0.0
    assert m["collision_agent/a"] == m["collision_agent/b"] == 0.25
    assert m["timeout/b"] == 0.25 and m["timeout/a"] == 0.0
    assert m["collision_course_any"] == 0.25 and m["collision_agent_any"] == 0.25
    assert m["timeout_any"] == 0.25
    assert m["reach_step/a"] == pytest.approx((10 + 8 + 20) / 3)
    assert m["reach_step/b"] == 12.0
    assert m["episode_length"] == pytest.approx((12 + 100 + 100 + 100) / 4)
    for name in ("a", "b"):  # the four outcomes are exclusive and exhaustive
        total = sum(m[f"{k}/{name}"] for k in ("reached", "collision_course", "collision_agent", "timeout"))
        assert total == pytest.approx(1.0)


def test_first_arrival_counts_only_episodes_with_an_arrival() -> None:
    # a first, b first, a alone, nobody: counted 3 episodes
    o = outcomes([[5, 9], [9, 5], [7, -1], [-1, -1]])
    shares, ties, counted = first_arrival(o)
    assert counted == 3 and ties == 0.0
    np.testing.assert_allclose(shares, [2 / 3, 1 / 3])


def test_ties_share_the_first_place() -> None:
    o = outcomes([[5, 5], [4, 6]])
    shares, ties, counted = first_arrival(o)
    np.testing.assert_allclose(shares, [0.75, 0.25])
    assert ties == 0.5 and counted == 2
    assert shares.sum() == pytest.approx(1.0)


def test_place_shares_with_three_agents() -> None:
    names = ("left", "right", "bottom")
    # ep0: bottom 1st, right 2nd, left 3rd; ep1: bottom 1st, left and right tied for 2nd/3rd;
    # ep2: right 1st, left never arrives
    o = outcomes([[30, 20, 10], [15, 15, 3], [-1, 8, 9]], names=names)
    places = place_shares(o)
    np.testing.assert_allclose(places[:, 0], [0, 1 / 3, 2 / 3])
    np.testing.assert_allclose(places[:, 1], [0.5 / 3, 1.5 / 3, 1 / 3])
    np.testing.assert_allclose(places[:, 2], [1.5 / 3, 0.5 / 3, 0])
    np.testing.assert_allclose(places.sum(axis=0)[:2], [1, 1])  # places 1 and 2 always filled here


def test_no_arrival_at_all_is_nan() -> None:
    shares, ties, counted = first_arrival(outcomes([[-1, -1]]))
    assert counted == 0 and np.isnan(shares).all() and np.isnan(ties)


def test_mean_std_is_the_population_std_of_the_paper() -> None:
    mean, std = mean_std([92.3, 92.3, 0.0, 0.0, 0.0])
    assert mean == pytest.approx(36.92) and std == pytest.approx(45.22, abs=0.01)
    assert mean_std([1.0, float("nan"), 3.0]) == (2.0, 1.0)
    assert all(np.isnan(mean_std([])))


def test_aggregate_over_runs() -> None:
    agg = aggregate([{"success": 0.5, "x": 1.0}, {"success": 1.0}])
    assert agg == {"success": (0.75, 0.25)}


def test_inconsistent_arrays_are_rejected() -> None:
    with pytest.raises(ValueError, match="reached must have shape"):
        EpisodeOutcomes(("a",), np.ones(2, bool), np.ones((2, 2), bool), np.zeros((2, 1), bool),
                        np.zeros((2, 1), bool), np.ones((2, 1), int), np.ones(2, int))
    with pytest.raises(ValueError, match="reach_step must be -1 exactly"):
        EpisodeOutcomes(("a",), np.ones(1, bool), np.ones((1, 1), bool), np.zeros((1, 1), bool),
                        np.zeros((1, 1), bool), np.full((1, 1), -1), np.ones(1, int))
