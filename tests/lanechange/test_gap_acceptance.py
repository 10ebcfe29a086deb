"""Tests of lanechange.gap_acceptance: the scripted driver reaches its goals, waits for gaps, refuses other roads."""

from __future__ import annotations

import numpy as np
import pytest

from lanechange.gap_acceptance import GapAcceptanceDriver
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.kinematics import V, X, Y
from simcore.registry import make_batched, make_scenario


def _episodes(env: BatchedMultiAgentEnv, **rule: float) -> tuple[np.ndarray, np.ndarray]:
    """One episode per env; (every car reached, the lowest speed each car drove after 2 s)."""
    env.reset(seed=0)
    driver = GapAcceptanceDriver(env, **rule)
    slowest = np.full((env.num_envs, env.num_agents), np.inf)
    for t in range(env.scenario.max_steps):
        env.step(driver.act())
        if t > 20:
            slowest = np.where(env.active, np.minimum(slowest, env.state[..., V]), slowest)
        if not env.active.any():
            break
    return env.reached.all(axis=1), slowest


@pytest.mark.parametrize("name", ["C2-fixed", "C2"])
def test_on_the_empty_road_both_cars_reach_their_goals(name: str) -> None:
    reached, _ = _episodes(BatchedMultiAgentEnv(make_scenario(name, traffic="none"), 64, seed=0, autoreset=False))
    assert reached.mean() >= (1.0 if name == "C2-fixed" else 0.9)


def test_in_traffic_it_waits_for_gaps_and_that_avoids_collisions() -> None:
    scenario = make_scenario("C2-fixed", traffic="medium")
    waiting = BatchedMultiAgentEnv(scenario, 128, seed=0, autoreset=False)
    reached, slowest = _episodes(waiting)
    assert np.mean(slowest < 0.6) > 0.1  # cars slow down to wait
    hasty = BatchedMultiAgentEnv(scenario, 128, seed=0, autoreset=False)  # the same episodes, no gap checks
    hasty_reached, _ = _episodes(hasty, back_time=0.0, front_time=0.0, wait_speed=1.0)
    assert reached.mean() > hasty_reached.mean() + 0.1
    assert waiting.broken_traffic.mean() < hasty.broken_traffic.mean()


def test_running_late_lets_cars_that_start_far_along_cross_three_lanes_in_time() -> None:
    scenario = make_scenario("C2", traffic="none")
    env = BatchedMultiAgentEnv(scenario, 400, seed=0, autoreset=False)
    env.reset(seed=0)
    lanes_to_cross = np.abs(np.floor(env.goals[..., 1]) - np.floor(env.state[..., Y]))
    hard = np.any((lanes_to_cross == 3) & (env.state[..., X] > 4.5), axis=1)  # late starts, three lanes
    assert hard.sum() >= 10
    plain, _ = _episodes(BatchedMultiAgentEnv(scenario, 400, seed=0, autoreset=False))
    late, _ = _episodes(BatchedMultiAgentEnv(scenario, 400, seed=0, autoreset=False), late_slope=0.45, hurry_x=12.0)
    assert plain[hard].mean() < 0.8  # at 0.5 rad of heading they run out of road
    assert late[hard].mean() >= 0.95
    assert late.mean() >= 0.98


@pytest.mark.parametrize("field", ["back_time", "front_time", "wait_speed", "late_slope"])
def test_negative_settings_are_named_errors(field: str) -> None:
    with pytest.raises(ValueError, match=f"{field} must be a finite number >= 0"):
        GapAcceptanceDriver(make_batched("C2-fixed", 2, seed=0), **{field: -0.1})


@pytest.mark.parametrize(("name", "message"), [("R2", "lane changes only"), ("merge", "straight roads")])
def test_other_roads_are_a_named_error(name: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        GapAcceptanceDriver(make_batched(name, 2, seed=0))
