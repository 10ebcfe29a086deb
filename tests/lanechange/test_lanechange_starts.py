"""Start regions and goal pairs of C2 and C2-fixed, as the highway-env host places them."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

import lanechange
from lanechange.highway_host import LaneChangeEnv
from lanechange.scenario import goal_pairs


def host_starts(env: LaneChangeEnv, episodes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """States [E, 2, 5] and goals [E, 2, 2] from the world, and landmark positions in paper units."""
    states, goals, marks = [], [], []
    for seed in range(episodes):
        env.reset(seed=seed)
        states.append(env.world.state[0].copy())
        goals.append(env.world.goals[0].copy())
        marks.append([env.frame.paper_position(g.position) for g in env.road.objects])
    return np.stack(states), np.stack(goals), np.array(marks)


def test_c2_starts_in_the_left_quarters_at_rest(make_host: Callable[..., LaneChangeEnv]) -> None:
    env = make_host("C2")
    state, goals, marks = host_starts(env, 150)
    x, y = state[..., 0], state[..., 1]
    assert np.all(state[..., 2:] == 0.0)  # v = w = heading = 0
    assert np.all((x >= 0.5) & (x <= 6.0 - 0.3))  # left half, the car's nose short of the middle
    assert np.all((y[:, 0] >= 0.25) & (y[:, 0] <= 2.0 - 0.25))  # bottom car: bottom-left quarter
    assert np.all((y[:, 1] >= 2.0 + 0.25) & (y[:, 1] <= 4.0 - 0.25))  # top car: top-left quarter
    assert x.std(axis=0).min() > 1.0 and y.std(axis=0).min() > 0.3  # random in both directions
    np.testing.assert_allclose(marks, goals, atol=1e-12)  # the landmarks sit on the goals


def test_c2_goal_pairs_are_random_non_adjacent_bottom_car_to_the_upper(make_host: Callable[..., LaneChangeEnv]) -> None:
    env = make_host("C2")
    _, goals, _ = host_starts(env, 150)
    assert np.all(goals[..., 0] == 11.0)
    lanes = goals[..., 1] - 0.5  # lane centres (lane width 1)
    bottom_lane, top_lane = lanes[:, 0], lanes[:, 1]
    assert np.all(bottom_lane - top_lane >= 2)  # non-adjacent, bottom car to the upper goal
    seen = {(int(lo), int(hi)) for lo, hi in zip(top_lane, bottom_lane, strict=True)}
    assert seen == {tuple(p) for p in goal_pairs(4).tolist()} == {(0, 2), (0, 3), (1, 3)}


def test_c2_goal_pairs_with_more_lanes_cover_every_pair() -> None:
    scenario = lanechange.make_scenario("C2", lanes=6)
    _, goals = scenario.sample_starts(np.random.default_rng(0), 4000)
    lanes = np.rint(goals[..., 1] - 0.5).astype(int)
    seen = {(lo, hi) for hi, lo in lanes.tolist()}
    assert seen == {(i, j) for i in range(6) for j in range(i + 2, 6)}
    counts = np.unique(lanes[:, 0] * 10 + lanes[:, 1], return_counts=True)[1]
    assert counts.min() > 0.7 * counts.mean()  # roughly uniform over the 10 pairs


def test_c2_fixed_goals_on_lanes_1_and_3_and_randomness_only_along_x(make_host: Callable[..., LaneChangeEnv]) -> None:
    env = make_host("C2-fixed")
    state, goals, _ = host_starts(env, 100)
    np.testing.assert_array_equal(goals[:, 0], np.broadcast_to([11.0, 2.5], (100, 2)))  # bottom car -> lane 3
    np.testing.assert_array_equal(goals[:, 1], np.broadcast_to([11.0, 0.5], (100, 2)))  # top car -> lane 1
    assert np.all(state[:, 0, 1] == 0.5) and np.all(state[:, 1, 1] == 2.5)  # they swap lanes
    x = state[..., 0]
    assert np.all((x >= 0.5) & (x <= 1.5)) and x.std(axis=0).min() > 0.2
    assert not np.allclose(x[:, 0], x[:, 1])  # independent draws per car
    assert np.all(state[..., 2:] == 0.0)


@pytest.mark.parametrize("variant", ["C2", "C2-fixed"])
def test_landmarks_and_cars_are_in_the_cars_colours(make_host: Callable[..., LaneChangeEnv], variant: str) -> None:
    env = make_host(variant)
    from lanechange.highway_host import rgb

    expected = [rgb(lanechange.AGENT_COLOURS[a]) for a in ("bottom", "top")]
    assert [v.color for v in env.road.vehicles] == expected
    assert [g.color for g in env.road.objects] == expected
    # the bottom car is drawn at the bottom of the screen (larger highway-env y)
    assert env.road.vehicles[0].position[1] > env.road.vehicles[1].position[1]
