"""``C-mix``: every episode one of C2-fixed, C3 and C4 in four car slots (:mod:`simcore.mixture`)."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import lanechange
from simcore.kinematics import Y
from simcore.mixture import MixtureScenario
from simcore.registry import make_batched


def test_c_mix_draws_c2_fixed_c3_and_c4_with_their_own_starts_and_goals() -> None:
    scenario = lanechange.make_scenario("C-mix")
    assert isinstance(scenario, MixtureScenario) and scenario.agent_names == ("car0", "car1", "car2", "car3")
    assert [c.name for c in scenario.components] == ["C2-fixed", "C3", "C4"]
    env = make_batched("C-mix", 600, seed=0)
    env.reset()
    counts = env.present.sum(axis=1)
    assert {2, 3, 4} == set(counts.tolist()) and all(150 < (counts == n).sum() < 250 for n in (2, 3, 4))
    lane = np.round(env.state[..., Y] - 0.5).astype(int)  # lane of each car at the start (1 m lanes)
    goal = np.round(env.goals[..., 1] - 0.5).astype(int)
    c2, c4 = counts == 2, counts == 4
    assert (lane[c2, :2] == [0, 2]).all() and (goal[c2, :2] == [2, 0]).all()  # C2-fixed: lanes 1 and 3 swap
    assert (lane[c4] == [0, 1, 2, 3]).all() and (goal[c4] == [3, 2, 1, 0]).all()  # C4 reverses the lanes
    assert env.layout.num_others == 3  # K = 4 - 1 slots for every episode


def test_c_mix_passes_the_pettingzoo_api_and_seed_tests_and_is_not_drawn() -> None:
    parallel_api_test(lanechange.parallel_env("C-mix"), num_cycles=200)
    parallel_seed_test(lambda: lanechange.parallel_env("C-mix"))
    env = lanechange.parallel_env("C-mix", render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(NotImplementedError, match="no renderer"):
        env.render()
    with pytest.raises(ValueError, match="C-mix is a mixture of tasks and is not drawn"):
        lanechange.parallel_env("C-mix", screen_width=300)


def test_config_overrides_reach_every_component_and_bad_ones_are_named() -> None:
    scenario = lanechange.make_scenario("C-mix", max_steps=150)
    assert scenario.max_steps == 150 and all(c.max_steps == 150 for c in scenario.components)
    with pytest.raises(ValueError, match="lanes"):
        lanechange.make_scenario("C-mix", lanes=2)
