"""Every view refuses a step after its episode ended and a seed that is not an integer.

Gymnasium leaves a step after ``terminated``/``truncated`` undefined; returning reward 0
with both flags False (as these views once did) hides a missing ``reset`` in a user's
loop, so every view raises, as the PettingZoo views always did. ``True`` is not a seed.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
import pytest

import lanechange
import robotnav


def solo_robot() -> Any:
    return gymnasium.make("robotnav/R2-solo-v0", agent="left", disable_env_checker=True).unwrapped


def solo_car() -> Any:
    return gymnasium.make("lanechange/C2-solo-v0", agent="top", disable_env_checker=True).unwrapped


def highway_c2() -> Any:
    return gymnasium.make("lanechange/C2-v0", disable_env_checker=True).unwrapped


def run_to_the_end(env: Any, action: Any) -> None:
    env.reset(seed=0)
    for _ in range(1000):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            return
    raise AssertionError("the episode should end")


@pytest.mark.parametrize(
    ("make", "action"),
    [(solo_robot, np.array([1.0, 0.3])), (solo_car, np.array([1.0, 0.5])), (highway_c2, ((1.0, 0.5), (1.0, -0.5)))],
)
def test_gymnasium_views_refuse_a_step_after_the_episode_ended(make: Callable[[], Any], action: Any) -> None:
    env = make()
    run_to_the_end(env, action)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(action)
    env.reset(seed=1)
    env.step(action)  # a reset makes it steppable again


def test_a_solo_view_refuses_a_step_before_reset() -> None:
    with pytest.raises(RuntimeError, match="before reset"):
        solo_robot().step(np.zeros(2))


@pytest.mark.parametrize("seed", [True, -1, 1.5, "3"])
@pytest.mark.parametrize(
    "make",
    [
        lambda: robotnav.batched_env("R2", 2),
        lambda: robotnav.parallel_env("R3"),
        lambda: lanechange.parallel_env("C2"),
        solo_robot,
        highway_c2,
    ],
)
def test_reset_refuses_a_seed_that_is_not_a_non_negative_integer(make: Callable[[], Any], seed: Any) -> None:
    with pytest.raises(ValueError, match="seed must be None or an integer >= 0"):
        make().reset(seed=seed)
