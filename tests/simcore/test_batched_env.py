"""The batched env contract: shapes, errors, rules, seeding, solo mode, autoreset, batching."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from simcore.batched_env import BatchedMultiAgentEnv
from simcore.geometry import ShapeConfig
from simcore.kinematics import HEADING, V, X, Y
from simcore.rules import NoiseConfig

Make = Callable[..., Any]


def test_reset_and_step_shapes(make_toy: Make) -> None:
    env = BatchedMultiAgentEnv(make_toy(3), 5, seed=0)
    obs, info = env.reset()
    assert obs.shape == (5, 3, env.layout.size) == (5, 3, 24)
    assert info["active"].all()
    obs, rew, term, trunc, info = env.step(np.zeros((5, 3, 2)))
    assert obs.shape == (5, 3, 24) and rew.shape == term.shape == trunc.shape == (5, 3)
    assert info["done"].shape == (5,) and info["final_obs"].shape == obs.shape
    assert np.isfinite(obs).all()


@pytest.mark.parametrize("shape", [(4, 3), (4, 2, 2), (3, 3, 2), (4, 3, 2, 1)])
def test_wrong_action_shape_names_expected_shape(quiet_env: BatchedMultiAgentEnv, shape: tuple[int, ...]) -> None:
    with pytest.raises(ValueError, match=r"actions must have shape \(4, 3, 2\) \(num_envs, num_agents, 2\), got"):
        quiet_env.step(np.zeros(shape))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_names_value_and_index(quiet_env: BatchedMultiAgentEnv, bad: float) -> None:
    actions = np.zeros((4, 3, 2))
    actions[2, 1, 0] = bad
    with pytest.raises(ValueError, match=rf"actions must be finite; got {bad} at index \(2, 1, 0\)"):
        quiet_env.step(actions)


def test_bad_constructor_arguments(make_toy: Make) -> None:
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        BatchedMultiAgentEnv(make_toy(2), 0)
    with pytest.raises(ValueError, match="agent_indices must be distinct"):
        BatchedMultiAgentEnv(make_toy(2), 1, agent_indices=(0, 0))
    with pytest.raises(ValueError, match=r"num_observed_others must be in \[0, 1\]"):
        BatchedMultiAgentEnv(make_toy(2, num_observed_others=2), 1)


def test_actions_are_clipped_and_counted(quiet_env: BatchedMultiAgentEnv) -> None:
    twin = BatchedMultiAgentEnv(quiet_env.scenario, 4, seed=0)
    twin.reset()
    big = np.full((4, 3, 2), 7.0)
    big[0, 0, 0] = 0.5
    _, _, _, _, info = quiet_env.step(big)
    assert info["clipped_actions"] == 23
    _, _, _, _, info = twin.step(np.clip(big, -1, 1))
    assert info["clipped_actions"] == 0
    np.testing.assert_array_equal(quiet_env.state, twin.state)


def test_straight_drive_matches_kinematics_and_distance_reward(quiet_env: BatchedMultiAgentEnv) -> None:
    env = quiet_env
    x0 = env.state[..., X].copy()
    actions = np.zeros((4, 3, 2))
    actions[..., 0] = 1.0
    _, rew, term, trunc, info = env.step(actions)
    np.testing.assert_allclose(env.state[..., V], 0.1)
    np.testing.assert_allclose(env.state[..., X], x0 + 0.01)
    np.testing.assert_allclose(rew, -3.0 * (3.0 - env.state[..., X]) / 1000.0)
    assert not term.any() and not trunc.any() and not info["done"].any()


def test_course_collision_breaks_and_freezes(quiet_env: BatchedMultiAgentEnv) -> None:
    env = quiet_env
    env.state[0, 0, X] = 5.0 - 0.15 - 0.05
    env.state[0, 0, V] = 1.0  # one step moves 0.1: crosses the wall
    _, rew, term, _, info = env.step(np.zeros((4, 3, 2)))
    assert term[0, 0] and rew[0, 0] == -3.0
    assert env.broken_course[0, 0] and not env.broken_agent[0, 0] and not env.active[0, 0]
    frozen = env.state[0, 0].copy()
    obs, rew, term, _, info = env.step(np.ones((4, 3, 2)))
    assert not info["active"][0, 0] and rew[0, 0] == 0.0 and not term[0, 0]
    np.testing.assert_array_equal(env.state[0, 0], frozen)
    # a broken agent leaves the world: the others no longer see it
    assert (obs[0, 1, 10:17] == 0).all()


def test_agent_collision_breaks_both(quiet_env: BatchedMultiAgentEnv) -> None:
    env = quiet_env
    env.state[1, 1, [X, Y]] = env.state[1, 0, [X, Y]] + [0.2, 0.0]
    _, rew, term, _, _ = env.step(np.zeros((4, 3, 2)))
    np.testing.assert_array_equal(term[1], [True, True, False])
    np.testing.assert_array_equal(rew[1, :2], [-3.0, -3.0])
    assert env.broken_agent[1, :2].all() and not env.broken_course[1].any()
    assert not term[[0, 2, 3]].any()


def test_course_collision_takes_precedence_over_agent_collision(quiet_env: BatchedMultiAgentEnv) -> None:
    env = quiet_env
    env.state[2, 0, [X, Y]] = [-4.9, 0.0]
    env.state[2, 1, [X, Y]] = [-4.7, 0.0]
    _, _, term, _, _ = env.step(np.zeros((4, 3, 2)))
    assert term[2, 0] and term[2, 1]
    assert env.broken_course[2, 0] and not env.broken_agent[2, 0]
    assert env.broken_agent[2, 1] and not env.broken_course[2, 1]


def test_frozen_agents_are_no_obstacle(quiet_env: BatchedMultiAgentEnv) -> None:
    env = quiet_env
    env.active[3, 0] = False
    env.state[3, 1, [X, Y]] = env.state[3, 0, [X, Y]]
    _, rew, term, _, info = env.step(np.zeros((4, 3, 2)))
    assert not term[3, 1] and rew[3, 0] == 0.0 and not info["active"][3, 0]


def test_reaching_the_goal_and_success(make_toy: Make, no_noise: NoiseConfig) -> None:
    env = BatchedMultiAgentEnv(make_toy(2, noise=no_noise), 2, seed=0, autoreset=False)
    env.reset()
    env.state[0, :, X] = 3.0 - 0.45
    env.state[0, :, V] = 1.0
    env.state[0, 1, Y] = env.goals[0, 1, Y]
    _, rew, term, trunc, info = env.step(np.zeros((2, 2, 2)))
    np.testing.assert_array_equal(term[0], [True, True])
    np.testing.assert_array_equal(rew[0], [3.0, 3.0])
    assert not trunc.any()
    assert info["done"][0] and not info["done"][1]
    assert info["success"][0] and info["reached"][0].all()
    np.testing.assert_array_equal(info["reach_step"][0], [1, 1])
    assert info["episode_length"][0] == 1
    assert env.finished[0] and not env.finished[1]


def test_truncation_at_max_steps(make_toy: Make, no_noise: NoiseConfig) -> None:
    env = BatchedMultiAgentEnv(make_toy(2, noise=no_noise, max_steps=3), 1, seed=0, autoreset=False)
    env.reset()
    env.state[0, 0, X] = 5.0 - 0.2
    env.state[0, 0, V] = 1.0  # breaks on step 1
    for t in range(3):
        _, _, term, trunc, info = env.step(np.zeros((1, 2, 2)))
        assert bool(info["done"][0]) == (t == 2)
    np.testing.assert_array_equal(trunc[0], [False, True])  # only agents still active are truncated
    assert not term[0].any()
    assert not info["success"][0] and info["episode_length"][0] == 3
    assert info["broken_course"][0].tolist() == [True, False]


def test_autoreset_rule(make_toy: Make, no_noise: NoiseConfig) -> None:
    env = BatchedMultiAgentEnv(make_toy(2, noise=no_noise, max_steps=4), 3, seed=5)
    env.reset()
    env.state[1, :, X] = 3.0 - 0.45
    env.state[1, :, Y] = env.goals[1, :, Y]
    env.state[1, :, V] = 1.0
    before = env.obs.copy()
    obs, rew, term, trunc, info = env.step(np.zeros((3, 2, 2)))
    assert info["done"].tolist() == [False, True, False]
    assert term[1].all() and not trunc.any()
    # the final observation of the finished episode: both agents at their goal-side position
    final = info["final_obs"][1]
    np.testing.assert_allclose(final[:, 0], 3.0 - 0.35)
    assert info["success"][1] and info["episode_length"][1] == 1
    np.testing.assert_array_equal(info["episode_return"][1], rew[1])
    # the returned obs row is the first observation of a fresh episode
    assert env.active[1].all() and env.steps[1] == 0 and not env.reached[1].any()
    assert (obs[1, :, 0] < -2.4).all()
    assert np.array_equal(obs[1], env.obs[1]) and not np.array_equal(obs[1], before[1])
    # the summary stays in place until the next finished episode overwrites it
    for _ in range(3):
        _, _, _, trunc, info = env.step(np.zeros((3, 2, 2)))
    assert info["done"].tolist() == [True, False, True]
    assert trunc[0].all() and trunc[2].all()
    assert info["episode_length"].tolist() == [4, 1, 4]


def test_without_autoreset_a_finished_env_reports_done_once_and_stops_counting(
    make_toy: Make, no_noise: NoiseConfig
) -> None:
    env = BatchedMultiAgentEnv(make_toy(2, noise=no_noise, max_steps=3), 2, seed=5, autoreset=False)
    env.reset()
    env.state[1, :, X] = 3.0 - 0.45
    env.state[1, :, Y] = env.goals[1, :, Y]
    env.state[1, :, V] = 1.0
    _, _, _, _, info = env.step(np.zeros((2, 2, 2)))
    assert info["done"].tolist() == [False, True] and info["episode_length"][1] == 1
    dones = []
    for _ in range(4):
        _, rew, term, trunc, info = env.step(np.zeros((2, 2, 2)))
        dones.append(info["done"].tolist())
        assert rew[1].tolist() == [0.0, 0.0] and not term[1].any() and not trunc[1].any()
    # env 0 times out at step 3, once; env 1 finished at step 1 and reports nothing after
    assert dones == [[False, False], [True, False], [False, False], [False, False]]
    assert env.steps.tolist() == [3, 1]
    assert info["episode_length"].tolist() == [3, 1]
    assert env.finished.all()


def test_set_state_continues_exactly_where_get_state_left_off(make_toy: Make) -> None:
    env = BatchedMultiAgentEnv(make_toy(3), 4, seed=2)
    env.reset()
    actions = np.random.default_rng(7).uniform(-1, 1, size=(40, 4, 3, 2))
    for a in actions[:15]:
        env.step(a)
    saved = env.get_state()
    first = [env.step(a)[0].copy() for a in actions[15:]]
    env.set_state(saved)
    again = [env.step(a)[0].copy() for a in actions[15:]]
    np.testing.assert_array_equal(np.stack(first), np.stack(again))
    other = BatchedMultiAgentEnv(make_toy(3), 5, seed=2)
    with pytest.raises(ValueError, match="shape"):
        other.set_state(saved)


def test_same_seed_same_episode_different_seed_different(make_toy: Make) -> None:
    def rollout(seed: int) -> list[np.ndarray]:
        env = BatchedMultiAgentEnv(make_toy(3), 8, seed=seed)
        obs, _ = env.reset()
        out = [obs.copy()]
        actions = np.random.default_rng(99).uniform(-1.5, 1.5, size=(60, 8, 3, 2))
        for a in actions:
            obs, rew, term, trunc, info = env.step(a)
            out += [obs.copy(), rew.copy(), term.copy(), trunc.copy(), info["final_obs"].copy()]
        return out

    a, b, c = rollout(1), rollout(1), rollout(2)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0], c[0])
    # reset(seed) re-seeds
    env = BatchedMultiAgentEnv(make_toy(3), 8, seed=123)
    first, _ = env.reset(seed=1)
    assert np.array_equal(first, a[0])


def test_batched_step_equals_one_env_at_a_time(make_toy: Make, row_streams: Any) -> None:
    """E envs with row-aligned random streams step exactly like E one-env batches."""
    count, steps = 6, 80
    scenario = make_toy(3, max_steps=1000, shape=ShapeConfig(radius=0.4))
    batched = BatchedMultiAgentEnv(scenario, count, autoreset=False)
    batched.rng = row_streams([np.random.default_rng(100 + e) for e in range(count)])
    singles = [BatchedMultiAgentEnv(scenario, 1, seed=100 + e, autoreset=False) for e in range(count)]
    obs, _ = batched.reset()
    for e, env in enumerate(singles):
        np.testing.assert_array_equal(env.reset()[0][0], obs[e])
    actions = np.random.default_rng(7).uniform(-1.2, 1.2, size=(steps, count, 3, 2))
    actions[..., 1] *= 0.3  # keep them roughly on course, so collisions happen between them
    actions[:, :, 1, 1] = 1.0  # the middle agent turns into its neighbours
    events = 0
    for t in range(steps):
        obs, rew, term, trunc, info = batched.step(actions[t])
        events += int(term.sum())
        for e, env in enumerate(singles):
            o1, r1, te1, tr1, i1 = env.step(actions[t, e : e + 1])
            np.testing.assert_array_equal(o1[0], obs[e])
            np.testing.assert_array_equal(r1[0], rew[e])
            np.testing.assert_array_equal(te1[0], term[e])
            np.testing.assert_array_equal(tr1[0], trunc[e])
            assert i1["done"][0] == info["done"][e]
            np.testing.assert_array_equal(env.state[0], batched.state[e])
    assert events >= 3  # the comparison covered terminations, not just free driving


def test_solo_mode(make_toy: Make) -> None:
    env = BatchedMultiAgentEnv(make_toy(3), 2, solo=True, seed=0)
    env.reset()
    env.state[:, 1, [X, Y]] = env.state[:, 0, [X, Y]]  # overlapping: no collision in solo mode
    obs, _, term, _, _ = env.step(np.zeros((2, 3, 2)))
    assert not term.any() and not env.broken_agent.any()
    np.testing.assert_array_equal(obs[..., env.layout.others], 0.0)
    # goals come from the goal set
    assert np.isin(env.goals[..., 1], env.scenario.goal_set[:, 1]).all()


def test_agent_indices_select_a_subset(make_toy: Make) -> None:
    env = BatchedMultiAgentEnv(make_toy(3), 1, solo=True, seed=0, agent_indices=(2,))
    obs, _ = env.reset()
    assert env.agent_names == ("a2",) and obs.shape == (1, 1, 10)
    assert env.state[0, 0, Y] == -2.0


def test_heading_stays_wrapped_and_speeds_bounded(make_toy: Make) -> None:
    env = BatchedMultiAgentEnv(make_toy(3, max_steps=1000), 16, seed=3)
    env.reset()
    actions = np.random.default_rng(0).uniform(-3, 3, size=(100, 16, 3, 2))
    for a in actions:
        env.step(a)
        assert (np.abs(env.state[..., V]) <= 1.0).all() and (np.abs(env.state[..., 3]) <= 1.0).all()
        assert ((env.state[..., HEADING] >= -np.pi) & (env.state[..., HEADING] < np.pi)).all()


def test_autoreset_follows_the_documented_draw_order(make_toy: Make) -> None:
    """Replays the documented order with the public kernels: action noise, observation noise
    for every env (finished ones give their final observation), start sampling for the
    finished envs, then their first observation's noise."""
    from simcore.kinematics import advance
    from simcore.observation import write_observations

    scenario = make_toy(3, max_steps=6, shape=ShapeConfig(radius=0.6))
    env = BatchedMultiAgentEnv(scenario, 5, seed=21)
    env.reset()
    rng = np.random.default_rng(21)
    noise = scenario.noise
    off = ~np.eye(3, dtype=bool)

    def observe(state: np.ndarray, goals: np.ndarray, active: np.ndarray) -> np.ndarray:
        out = np.zeros((len(state), 3, env.layout.size))
        visible = active[:, None, :] & active[:, :, None] & off
        write_observations(out, state, goals, visible, env.layout, noise.own_observation,
                           noise.others_observation, rng)  # fmt: skip
        return out

    state, goals = scenario.sample(rng, 5, False)
    np.testing.assert_array_equal(observe(state, goals, np.ones((5, 3), dtype=bool)), env.obs)
    actions = np.random.default_rng(2).uniform(-1, 1, size=(20, 5, 3, 2))
    actions[..., 1] = 0.0
    resets = 0
    for a in actions:
        before_state, before_active, before_goals = env.state.copy(), env.active.copy(), env.goals.copy()
        got_obs, _, term, _, info = env.step(a)
        controls = np.clip(a, -1, 1) + rng.uniform(-noise.action, noise.action, size=a.shape)
        advance(before_state, controls, scenario.kinematics, before_active)  # the state the step ended in
        after_active = before_active & ~term
        observed = observe(before_state, before_goals, after_active)
        done = info["done"]
        np.testing.assert_array_equal(got_obs[~done], observed[~done])
        if done.any():
            rows = np.flatnonzero(done)
            np.testing.assert_array_equal(info["final_obs"][rows], observed[rows])
            new_state, new_goals = scenario.sample(rng, len(rows), False)
            np.testing.assert_array_equal(env.state[rows], new_state)
            np.testing.assert_array_equal(env.goals[rows], new_goals)
            first = observe(new_state, new_goals, np.ones((len(rows), 3), dtype=bool))
            np.testing.assert_array_equal(got_obs[rows], first)
            resets += len(rows)
    assert resets >= 5


def test_box_footprints_collide_by_their_rotated_outline(make_toy: Make, no_noise: NoiseConfig) -> None:
    box = ShapeConfig(kind="box", length=1.0, width=0.2)
    env = BatchedMultiAgentEnv(make_toy(2, noise=no_noise, shape=box), 2, seed=0, autoreset=False)
    env.reset()
    # env 0: a T, the second car across the first one's nose; env 1: the same gap, parallel
    env.state[:, 0, [X, Y, HEADING]] = [0.0, 0.0, 0.0]
    env.state[0, 1, [X, Y, HEADING]] = [0.55, 0.0, np.pi / 2]
    env.state[1, 1, [X, Y, HEADING]] = [0.0, 0.25, 0.0]
    _, _, term, _, _ = env.step(np.zeros((2, 2, 2)))
    np.testing.assert_array_equal(term, [[True, True], [False, False]])
    assert env.broken_agent[0].all() and not env.broken_agent[1].any()


def test_solo_restarts_keep_the_others_part_empty(make_toy: Make) -> None:
    env = BatchedMultiAgentEnv(make_toy(3, max_steps=2), 3, solo=True, seed=0)
    env.reset()
    restarts = 0
    for _ in range(5):
        obs, _, _, _, info = env.step(np.zeros((3, 3, 2)))
        np.testing.assert_array_equal(obs[..., env.layout.others], 0.0)
        restarts += int(info["done"].sum())
    assert restarts == 6  # every env timed out at steps 2 and 4
    np.testing.assert_array_equal(env.finished, [False, False, False])


def test_deep_copied_env_steps_like_the_original(make_toy: Make) -> None:
    import copy

    env = BatchedMultiAgentEnv(make_toy(3, max_steps=3), 4, seed=8)
    env.reset()
    env.steps[0] = 1  # env 0 restarts while the others continue
    twin = copy.deepcopy(env)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(7, 4, 3, 2))
    for a in actions:  # crosses several autoresets
        o1, r1, _, _, i1 = env.step(a)
        o2, r2, _, _, i2 = twin.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(i1["final_obs"][i1["done"]], i2["final_obs"][i2["done"]])
        np.testing.assert_array_equal(env.state, twin.state)
