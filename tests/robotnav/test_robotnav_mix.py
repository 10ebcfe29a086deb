"""``R-mix``: every episode one of R2, R3 and R4 in four robot slots (:mod:`simcore.mixture`)."""

from __future__ import annotations

import numpy as np
from pettingzoo.test import parallel_api_test, parallel_seed_test

import robotnav
from simcore.mixture import MixtureScenario
from simcore.registry import make_batched


def test_r_mix_draws_r2_r3_and_r4_and_its_goals_cover_all_four() -> None:
    scenario = robotnav.make_scenario("R-mix")
    assert isinstance(scenario, MixtureScenario) and [c.name for c in scenario.components] == ["R2", "R3", "R4"]
    assert len(scenario.goal_set) == 4  # top, left, right and R4's bottom goal
    env = make_batched("R-mix", 300, seed=2)
    env.reset()
    counts = env.present.sum(axis=1)
    assert set(counts.tolist()) == {2, 3, 4}
    r4 = robotnav.make_scenario("R4").agent_goals()
    np.testing.assert_array_equal(env.goals[counts == 4], np.broadcast_to(r4, ((counts == 4).sum(), 4, 2)))


def test_r_mix_passes_the_pettingzoo_api_and_seed_tests() -> None:
    parallel_api_test(robotnav.parallel_env("R-mix"), num_cycles=200)
    parallel_seed_test(lambda: robotnav.parallel_env("R-mix"))


def test_each_episode_keeps_its_component_s_solo_rule() -> None:
    # R2, R3 and R4 draw solo goals at least solo_min_goal_distance from the start; the mixture must too
    env = make_batched("R-mix", 400, solo=True, seed=4, solo_min_goal_distance=1.0)
    env.reset()
    gap = np.hypot(*(env.goals - env.state[..., :2]).transpose(2, 0, 1))
    assert (gap[env.present] >= 1.0).all()
    plain = make_batched("R-mix", 400, solo=True, seed=4)
    plain.reset()
    near = np.hypot(*(plain.goals - plain.state[..., :2]).transpose(2, 0, 1))
    assert (near[plain.present] < 1.0).any()  # without the rule some solo goals are that near
