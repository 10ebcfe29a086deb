"""The paper's rules in the highway-env host: goal detection, road-edge and car-car
collisions, every reward branch, termination, success and what a finished car does."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from lanechange.highway_host import LaneChangeEnv

ZERO = (np.zeros(2), np.zeros(2))
GOALS = [(11.0, 2.5), (11.0, 0.5)]  # bottom car's goal, top car's goal
FAR_TOP = (2.0, 3.5, 0.0)
FAR_BOTTOM = (2.0, 0.5, 0.0)


@pytest.mark.parametrize(("distance", "reached"), [(0.39, True), (0.3999, True), (0.41, False), (0.4001, False)])
def test_goal_detection_at_d_below_0_4(
    make_host: Callable[..., LaneChangeEnv], stage, distance: float, reached: bool
) -> None:
    env = make_host("C2-fixed", quiet=True)
    stage(env, [(11.0 - distance, 2.5, 0.0), FAR_TOP], GOALS)
    _, _, terminated, truncated, info = env.step(ZERO)
    assert info["agents_reached"][0] is reached
    assert info["agents_terminated"][0] is reached
    assert info["agents_rewards"][0] == pytest.approx(3.0 if reached else -3.0 * distance / 1000.0)
    assert env.road.objects[0].hit is reached  # the highway-env landmark is marked
    assert not terminated and not truncated  # the top car is still driving


def test_reaching_both_goals_is_success_and_terminates(make_host: Callable[..., LaneChangeEnv], stage) -> None:
    env = make_host("C2", quiet=True)
    stage(env, [(10.8, 2.5, 0.0), (2.0, 0.5, 0.0)], GOALS)
    _, reward, terminated, _, info = env.step(ZERO)
    assert info["agents_reached"] == (True, False) and not terminated
    assert reward == pytest.approx(np.mean([3.0, -3.0 * 9.0 / 1000.0]))
    # the reached car is frozen: it does not move and earns nothing more
    frozen = env.world.state[0, 0].copy()
    env.world.state[0, 1, :2] = (10.9, 0.5)
    _, _, terminated, truncated, info = env.step((np.array([1.0, 1.0]), np.zeros(2)))
    np.testing.assert_array_equal(env.world.state[0, 0], frozen)
    assert info["agents_active"] == (False, True)
    assert info["agents_rewards"] == (0.0, 3.0)
    assert terminated and not truncated
    assert info["success"] is True and info["episode_length"] == 2
    assert info["episode_return"] == pytest.approx((3.0, 3.0 - 0.027))


@pytest.mark.parametrize(
    ("car", "hit"),
    [
        ((5.0, 4.0 - 0.15 + 1e-3, 0.0), True),  # top edge (half width 0.15)
        ((5.0, 4.0 - 0.15 - 1e-3, 0.0), False),
        ((5.0, 0.15 - 1e-3, 0.0), True),  # bottom edge
        ((5.0, 0.15 + 1e-3, 0.0), False),
        ((0.3 - 1e-3, 2.0, 0.0), True),  # left end (half length 0.3)
        ((12.0 - 0.3 + 1e-3, 2.0, 0.0), True),  # right end
        ((12.0 - 0.3 - 1e-3, 2.0, 0.0), False),
        ((5.0, 4.0 - 0.3 + 1e-3, np.pi / 2), True),  # turned across the road: the long side counts
        ((5.0, 4.0 - 0.3 - 1e-3, np.pi / 2), False),
    ],
)
def test_road_edge_collision(make_host: Callable[..., LaneChangeEnv], stage, car: tuple[float, ...], hit: bool) -> None:
    env = make_host("C2", quiet=True)
    stage(env, [FAR_BOTTOM, car], GOALS)
    _, _, _, _, info = env.step(ZERO)
    assert info["agents_broken"] == (False, hit)
    assert info["agents_terminated"][1] is hit
    assert info["crashed"] is hit
    assert info["agents_rewards"][1] == pytest.approx(
        -3.0 if hit else -3.0 * np.hypot(car[0] - 11.0, car[1] - 0.5) / 1000
    )
    assert env.world.broken_course[0, 1] == hit and not env.world.broken_agent[0, 1]
    assert env.road.vehicles[1].crashed is hit


@pytest.mark.parametrize(("gap", "hit"), [(0.59, True), (0.61, False)])
def test_car_car_collision_breaks_both(make_host: Callable[..., LaneChangeEnv], stage, gap: float, hit: bool) -> None:
    env = make_host("C2", quiet=True, reward={"conflict_penalty": 0.5})
    stage(env, [(5.0, 2.0, 0.0), (5.0 + gap, 2.0, 0.0)], GOALS)
    _, _, terminated, _, info = env.step(ZERO)
    assert info["agents_broken"] == (hit, hit)
    assert terminated is hit
    if hit:
        assert info["agents_rewards"] == pytest.approx((-1.5, -1.5))  # conflict penalty 0.5, scale 3
        assert env.world.broken_agent[0].all() and not env.world.broken_course[0].any()
        assert info["success"] is False


def test_road_edge_takes_precedence_over_car_car(make_host: Callable[..., LaneChangeEnv], stage) -> None:
    env = make_host("C2", quiet=True, reward={"collision_penalty": 1.0, "conflict_penalty": 0.5})
    stage(env, [(5.0, 3.9, 0.0), (5.3, 3.7, 0.0)], GOALS)  # overlapping, the first also off the road
    _, _, _, _, info = env.step(ZERO)
    assert info["agents_rewards"] == pytest.approx((-3.0, -1.5))


def test_a_broken_car_is_no_longer_an_obstacle(make_host: Callable[..., LaneChangeEnv], stage) -> None:
    env = make_host("C2", quiet=True)
    stage(env, [(5.0, 0.1, 0.0), (4.0, 0.5, 0.0, 1.0, 0.0)], GOALS)  # bottom car off the road
    env.step(ZERO)
    assert env.world.broken_course[0, 0]
    for _ in range(15):  # the top car drives straight through the frozen wreck
        _, _, _, _, info = env.step(ZERO)
    assert env.world.state[0, 1, 0] > 5.5
    assert not env.world.broken_agent[0].any() and info["agents_broken"] == (True, False)


@pytest.mark.parametrize(("sign", "expected"), [("negative", -1.0), ("paper_literal", 1.0)])
def test_distance_reward_both_signs_and_scale(
    make_host: Callable[..., LaneChangeEnv], stage, sign: str, expected: float
) -> None:
    env = make_host("C2", quiet=True, reward={"distance_sign": sign, "scale": 2.0, "distance_divisor": 100.0})
    stage(env, [(3.0, 2.5, 0.0), (3.0, 0.5, 0.0)], [(11.0, 2.5), (8.0, 3.5)])
    _, _, _, _, info = env.step(ZERO)
    assert info["agents_rewards"] == pytest.approx(
        (expected * 2.0 * 8.0 / 100.0, expected * 2.0 * np.hypot(5.0, 3.0) / 100.0)
    )


def test_truncation_at_max_steps(make_host: Callable[..., LaneChangeEnv], stage) -> None:
    env = make_host("C2-fixed", quiet=True, max_steps=3)
    stage(env, [(2.0, 0.5, 0.0), (2.0, 2.5, 0.0)])
    for t in range(3):
        _, _, terminated, truncated, info = env.step(ZERO)
        assert truncated is (t == 2) and not terminated
    assert info["agents_truncated"] == (True, True) and info["success"] is False


def test_actions_are_clipped_and_bad_actions_rejected(make_host: Callable[..., LaneChangeEnv], stage) -> None:
    env = make_host("C2", quiet=True)
    stage(env, [(2.0, 0.5, 0.0), (2.0, 3.5, 0.0)])
    _, _, _, _, info = env.step((np.array([5.0, 0.0]), np.array([-1.0, 0.0])))
    assert info["clipped_actions"] == 1
    assert env.world.state[0, 0, 2] == pytest.approx(0.1)  # clipped to 1 * max_acceleration * dt
    env.step(np.array([[0.5, 0.0], [0.0, 0.0]]))  # an array [2, 2] works too
    with pytest.raises(ValueError, match="tuple of 2"):
        env.step((np.zeros(2),))
    with pytest.raises(ValueError, match="shape"):
        env.step((np.zeros(3), np.zeros(2)))
    with pytest.raises(ValueError, match="finite"):
        env.step((np.array([np.nan, 0.0]), np.zeros(2)))
