"""Who goes first against the start: binning, ties, fixed against situational conventions."""

from __future__ import annotations

import numpy as np
import pytest

from evaluation.conventions import arrival_order, goal_distance, x_offset


def starts_with_offsets(offsets: np.ndarray) -> np.ndarray:
    starts = np.zeros((len(offsets), 2, 2))
    starts[:, 1, 0] = offsets  # agent 1 starts offset ahead of agent 0
    return starts


def test_a_situational_convention_follows_the_offset_and_a_fixed_one_does_not() -> None:
    offsets = np.array([-0.8, -0.4, 0.4, 0.8])
    ahead_first = np.array([[10, 20], [10, 20], [20, 10], [20, 10]])  # whoever starts ahead arrives first
    order = arrival_order(starts_with_offsets(offsets), ahead_first, x_offset(0, 1), 0, 1, [-1, 0, 1])
    assert order.first_share.tolist() == [1.0, 0.0] and order.overall == 0.5 and not order.is_fixed()
    always_zero = np.array([[10, 20]] * 4)
    fixed = arrival_order(starts_with_offsets(offsets), always_zero, x_offset(0, 1), 0, 1, [-1, 0, 1])
    assert fixed.first_share.tolist() == [1.0, 1.0] and fixed.is_fixed()


def test_ties_count_half_and_episodes_without_both_arrivals_are_left_out() -> None:
    reach = np.array([[5, 5], [5, -1], [-1, -1]])
    order = arrival_order(starts_with_offsets(np.zeros(3)), reach, x_offset(0, 1), 0, 1, [-1, 1])
    assert order.episodes.tolist() == [3] and order.both_arrived.tolist() == [1] and order.first_share[0] == 0.5


def test_edges_must_increase() -> None:
    with pytest.raises(ValueError, match="increasing"):
        arrival_order(starts_with_offsets(np.zeros(1)), np.array([[1, 2]]), x_offset(0, 1), 0, 1, [1, 0])


def test_goal_distance_is_positive_when_the_first_agent_starts_nearer_its_goal() -> None:
    goals = np.array([[2.0, 0.0], [-2.0, 0.0]])  # R2-like: left robot goes right, right robot goes left
    starts = np.array([[[-1.0, 0.0], [1.5, 0.0]],   # a: 3.0 from its goal, b: 3.5 -> +0.5
                       [[-1.5, 0.0], [1.0, 0.0]]])  # a: 3.5, b: 3.0 -> -0.5
    assert np.allclose(goal_distance(0, 1, goals)(starts), [0.5, -0.5])
    assert np.allclose(goal_distance(1, 0, goals)(starts), [-0.5, 0.5])
