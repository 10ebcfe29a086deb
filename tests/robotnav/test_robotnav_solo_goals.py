"""Solo-stage goals of R2 / R3: the default goal-set draw (some starts within reach of the
drawn goal) and the opt-in ``solo_min_goal_distance``."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import robotnav
from robotnav.scenario import RobotNavConfig, guaranteed_goal_distance, start_boxes
from simcore.config import ConfigError


def solo_draw(variant: str, count: int, seed: int, **config: object) -> tuple[np.ndarray, np.ndarray, float]:
    env = robotnav.batched_env(variant, count, solo=True, seed=seed, **config)
    env.reset(seed=seed)
    distance = np.linalg.norm(env.state[..., :2] - env.goals, axis=-1)
    return distance, env.goals.copy(), env.scenario.reward.goal_radius


def test_the_default_draw_puts_some_starts_within_reach() -> None:
    assert RobotNavConfig().solo_min_goal_distance == 0.0
    distance, _, radius = solo_draw("R2", 20000, seed=0)
    within = (distance < radius).mean()
    assert 0.12 < within < 0.18  # about 15 %: the goal beside the robot's own start


def test_the_default_draw_is_the_cores() -> None:
    """solo_min_goal_distance = 0 takes the core's draw, bit for bit."""
    default = robotnav.make_scenario("R3")
    explicit = robotnav.make_scenario("R3", solo_min_goal_distance=0.0)
    for solo in (True, False):
        a = default.sample(np.random.default_rng(7), 64, solo)
        b = explicit.sample(np.random.default_rng(7), 64, solo)
        c = super(type(default), default).sample(np.random.default_rng(7), 64, solo)
        for x, y, z in zip(a, b, c, strict=True):
            np.testing.assert_array_equal(x, y)
            np.testing.assert_array_equal(x, z)


@pytest.mark.parametrize("variant", ["R2", "R3"])
def test_a_minimum_distance_draws_only_goals_that_need_driving(variant: str) -> None:
    distance, goals, radius = solo_draw(variant, 20000, seed=1, solo_min_goal_distance=radius_of(variant))
    assert distance.min() >= radius
    goal_set = robotnav.make_scenario(variant).goal_set
    for i in range(goals.shape[1]):  # every goal that can be far enough is still drawn, roughly uniformly
        seen = np.unique(goals[:, i], axis=0)
        assert all((np.abs(goal_set - g).sum(-1) < 1e-12).any() for g in seen)
        assert len(seen) == 3
    left_goal_for_left = (np.abs(goals[:, 0] - goal_set[1]).sum(-1) < 1e-12).mean()
    assert 0.0 < left_goal_for_left < 1 / 3  # the near goal only from starts far enough from it


def radius_of(variant: str) -> float:
    return robotnav.make_scenario(variant).reward.goal_radius


def test_a_large_minimum_leaves_the_far_goals_uniformly() -> None:
    distance, goals, _ = solo_draw("R2", 20000, seed=2, solo_min_goal_distance=1.0)
    assert distance.min() >= 1.0
    top, left, _ = robotnav.make_scenario("R2").goal_set
    left_robot = goals[:, 0]
    assert not (np.abs(left_robot - left).sum(-1) < 1e-12).any()  # never within 1.0 of a left start
    share_top = (np.abs(left_robot - top).sum(-1) < 1e-12).mean()
    assert abs(share_top - 0.5) < 0.02


def test_the_minimum_draw_is_seeded() -> None:
    a = solo_draw("R3", 256, seed=3, solo_min_goal_distance=0.5)[1]
    b = solo_draw("R3", 256, seed=3, solo_min_goal_distance=0.5)[1]
    c = solo_draw("R3", 256, seed=4, solo_min_goal_distance=0.5)[1]
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_the_minimum_leaves_the_multi_agent_task_and_own_goals_alone() -> None:
    for solo, overrides in ((False, {}), (True, {"solo_goals": "own"})):
        plain = robotnav.make_scenario("R3", **overrides).sample(np.random.default_rng(5), 32, solo)
        far = robotnav.make_scenario("R3", solo_min_goal_distance=2.0, **overrides).sample(
            np.random.default_rng(5), 32, solo
        )
        for x, y in zip(plain, far, strict=True):
            np.testing.assert_array_equal(x, y)


def test_no_solo_episode_ends_at_the_first_step_with_the_minimum() -> None:
    env = gymnasium.make("robotnav/R2-solo-v0", solo_min_goal_distance=0.4)
    for seed in range(300):
        env.reset(seed=seed)
        _, _, terminated, _, _ = env.step(np.zeros(2, dtype=np.float32))
        assert not terminated


def test_the_guaranteed_distance_is_the_farthest_goal_of_the_worst_start() -> None:
    config = RobotNavConfig(variant="R2")
    boxes = start_boxes(config)
    np.testing.assert_allclose(boxes[0], [[-1.75, -0.8], [-1.25, 0.8]])  # left robot
    np.testing.assert_allclose(boxes[1], [[1.25, -0.8], [1.75, 0.8]])  # right robot
    assert guaranteed_goal_distance(config) == pytest.approx(1.25 + 1.6)  # the far side goal
    robotnav.make_scenario("R2", solo_min_goal_distance=2.85)  # the bound itself is allowed


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (-0.1, r"RobotNavConfig\.solo_min_goal_distance.*\[0"),
        (2.9, r"'RobotNavConfig\.solo_min_goal_distance' = 2\.9 must be in \[0, 2\.85\]"),
    ],
)
def test_a_bad_minimum_is_a_named_error(value: float, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        robotnav.make_scenario("R2", solo_min_goal_distance=value)
