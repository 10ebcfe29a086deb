"""A mixture of tasks with different agent counts in one batch: presence, absent slots, success, views."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from simcore.adapters import ParallelView
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.kinematics import X, Y
from simcore.mixture import PARK_GAP, mixture
from simcore.observation import OTHER_DIM, PRESENT
from tests.simcore.conftest import NO_NOISE, toy_scenario


def two_and_three(**kwargs: object) -> tuple:
    two, three = toy_scenario(2, noise=NO_NOISE), toy_scenario(3, noise=NO_NOISE)
    return two, three, mixture("toy-mix", [two, three], **kwargs)  # type: ignore[arg-type]


def test_each_episode_is_one_component_and_its_agents_fill_the_first_slots() -> None:
    _, _, mix = two_and_three()
    assert mix.num_agents == 3 and mix.variable_agents and mix.agent_names == ("agent0", "agent1", "agent2")
    env = BatchedMultiAgentEnv(mix, 400, seed=3)
    env.reset()
    counts = env.present.sum(axis=1)
    assert set(counts.tolist()) == {2, 3} and 150 < (counts == 2).sum() < 250  # equal weights
    assert env.present[:, :2].all()  # the 2-agent task takes slots 0 and 1
    assert (env.active == env.present).all()
    absent = ~env.present
    assert np.allclose(env.state[absent][:, X], mix.bounds[0] - PARK_GAP)  # parked left of the course
    # the absent agent is in nobody's others part (present flag 0 in the slot of agent 2)
    flags = env.obs[..., env.layout.others.start + PRESENT::OTHER_DIM]  # [E, N, K]
    two_car = np.flatnonzero(counts == 2)
    assert (flags[two_car, 0, 1] == 0).all() and (flags[two_car, 1, 1] == 0).all()
    assert (flags[two_car, 0, 0] == 1).all()  # agent 1 is seen by agent 0
    three_car = np.flatnonzero(counts == 3)
    assert (flags[three_car, :, :] == 1).all()


def test_an_absent_agent_never_moves_gets_no_reward_and_a_two_agent_episode_succeeds_without_it() -> None:
    _, _, mix = two_and_three(weights=[1.0, 0.0])  # only the 2-agent task
    env = BatchedMultiAgentEnv(mix, 4, seed=0)
    env.reset()
    parked = env.state[:, 2].copy()
    actions = np.ones((4, 3, 2))
    for _ in range(3):
        _, rewards, terminated, _, info = env.step(actions)
        assert (rewards[:, 2] == 0).all() and not terminated[:, 2].any() and not info["active"][:, 2].any()
    assert np.array_equal(env.state[:, 2], parked)
    env.state[:, :2, X] = env.goals[:, :2, 0]  # put the two present agents on their goals
    env.state[:, :2, Y] = env.goals[:, :2, 1]
    _, _, _, _, info = env.step(np.zeros((4, 3, 2)))
    assert info["done"].all() and info["success"].all()
    assert info["present"][:, :2].all() and not info["present"][:, 2].any()


def test_restarted_episodes_draw_their_own_presence() -> None:
    _, _, mix = two_and_three()
    env = BatchedMultiAgentEnv(mix, 64, seed=1)
    env.reset()
    seen = []
    for _ in range(120):  # max_steps 50: every env restarts at least twice
        _, _, _, _, info = env.step(np.zeros((64, 3, 2)))
        seen.append(env.present.sum(axis=1).copy())
        assert (env.active <= env.present).all()
        restarted = np.flatnonzero(info["done"])
        assert (env.active[restarted] == env.present[restarted]).all()
    changed = (np.stack(seen) != seen[0]).any(axis=0)
    assert changed.mean() > 0.5  # most envs drew another task at some restart


def test_the_same_seed_gives_the_same_mixture_and_every_scenario_without_it_is_unchanged() -> None:
    _, three, mix = two_and_three()
    runs = []
    for _ in range(2):
        env = BatchedMultiAgentEnv(mix, 16, seed=7)
        env.reset()
        for _ in range(60):
            env.step(np.full((16, 3, 2), 0.3))
        runs.append((env.present.copy(), env.state.copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
    plain = BatchedMultiAgentEnv(three, 8, seed=0)
    plain.reset()
    assert plain.present.all() and not three.variable_agents
    _, _, _, _, info = plain.step(np.zeros((8, 3, 2)))
    assert "present" not in info


def test_the_parallel_view_lists_the_present_agents_and_passes_the_api_test() -> None:
    _, _, mix = two_and_three(weights=[1.0, 0.0])
    view = ParallelView(mix, name="toy-mix")
    obs, _ = view.reset(seed=0)
    assert view.agents == ["agent0", "agent1"] and set(obs) == {"agent0", "agent1"}
    assert view.possible_agents == ["agent0", "agent1", "agent2"]
    _, _, mix = two_and_three()
    parallel_api_test(ParallelView(mix, name="toy-mix"), num_cycles=100)


def test_components_that_differ_in_a_shared_field_or_bad_weights_and_names_are_named_errors() -> None:
    two, three = toy_scenario(2), toy_scenario(3, max_steps=80)
    with pytest.raises(ValueError, match="must share 'max_steps'"):
        mixture("m", [two, three])
    with pytest.raises(ValueError, match="weights must be 2 finite numbers >= 0"):
        mixture("m", [two, toy_scenario(3)], weights=[1.0, -1.0])
    with pytest.raises(ValueError, match="weights must be 2 finite numbers"):
        mixture("m", [two, toy_scenario(3)], weights=[0.0, 0.0])
    with pytest.raises(ValueError, match="agent_names must be 3 distinct names"):
        mixture("m", [two, toy_scenario(3)], agent_names=["a", "b"])
    with pytest.raises(ValueError, match="one or more Scenario objects"):
        mixture("m", [])
    _, _, mix = two_and_three()
    with pytest.raises(ValueError, match="is itself a mixture"):
        mixture("m", [mix, two])
