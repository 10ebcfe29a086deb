"""Who goes first against the start: binning, ties, fixed against situational conventions; a
team's success and failures by kind per bin."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from evaluation_fakes import fake_runs

from evaluation.conventions import arrival_order, goal_distance, run_team_outcomes, team_outcomes, x_offset
from evaluation.cross_play import cross_play
from evaluation.metrics import EpisodeOutcomes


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


def _outcomes(success: list[bool], course: list[list[bool]], agent: list[list[bool]],
              reach: list[list[int]]) -> EpisodeOutcomes:
    return EpisodeOutcomes(agent_names=("bottom", "top"), success=np.array(success),
                           reached=np.array(reach) >= 0, broken_course=np.array(course),
                           broken_agent=np.array(agent), reach_step=np.array(reach),
                           episode_length=np.full(len(success), 100))


def test_team_outcomes_split_each_bin_into_success_and_failures_by_kind() -> None:
    offsets = np.array([-0.5, -0.5, -0.5, -0.5, 0.5, 0.5])
    outcomes = _outcomes(
        success=[True, True, False, False, True, False],
        course=[[False, False], [False, False], [True, False], [False, False], [False, False], [False, True]],
        agent=[[False, False], [False, False], [False, False], [True, True], [False, False], [False, False]],
        reach=[[10, 20], [10, 20], [-1, 15], [-1, -1], [20, 10], [12, -1]],
    )
    team = team_outcomes(starts_with_offsets(offsets), outcomes, x_offset(0, 1), 0, 1, [-1, 0, 1])
    assert team.success.tolist() == [0.5, 0.5]
    assert team.broken_course.tolist() == [[0.25, 0.0], [0.0, 0.5]]  # bin 0: bottom off once in 4; bin 1: top
    assert team.broken_agent.tolist() == [0.25, 0.0]
    assert team.timeout.tolist() == [0.0, 0.0]
    assert team.order.first_share.tolist() == [1.0, 0.0] and team.order.both_arrived.tolist() == [2, 1]


def test_an_episode_in_which_nothing_broke_and_not_all_arrived_is_a_timeout_and_empty_bins_are_nan() -> None:
    outcomes = _outcomes(success=[False, True], course=[[False, False]] * 2, agent=[[False, False]] * 2,
                         reach=[[10, -1], [10, 20]])
    team = team_outcomes(starts_with_offsets(np.array([-0.5, -0.5])), outcomes, x_offset(0, 1), 0, 1, [-1, 0, 1])
    assert team.timeout[0] == 0.5 and team.success[0] == 0.5
    assert np.isnan(team.success[1]) and np.isnan(team.timeout[1]) and team.order.episodes.tolist() == [2, 0]


def test_a_team_of_two_runs_plays_the_cross_play_cell_on_the_same_episodes(tmp_path: Path) -> None:
    runs = fake_runs(tmp_path, "R2", ("left", "right"), "iatrpo", range(2))
    team = run_team_outcomes(runs[0], runs[1], 30, x_offset(0, 1), 0, 1, [-1, 0, 1], seed=2)
    _, outcomes = cross_play(runs, 30, seed=2)
    cell = outcomes[0][1]
    assert team.order.episodes.sum() == 30
    assert np.nansum(team.success * team.order.episodes) == pytest.approx(cell.success.sum())
