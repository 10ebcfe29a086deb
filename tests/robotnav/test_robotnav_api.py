"""robotnav through the standard checkers: PettingZoo's API and seed tests, Gymnasium's check_env."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import robotnav
from robotnav.scenario import VARIANT_AGENTS


@pytest.mark.parametrize("variant", ["R2", "R3", "R4"])
def test_parallel_api(variant: str) -> None:
    env = robotnav.parallel_env(variant)
    parallel_api_test(env, num_cycles=200)
    assert env.possible_agents == list(VARIANT_AGENTS[variant])
    assert env.possible_agents[:2] == ["left", "right"] and len(env.possible_agents) == int(variant[1])


@pytest.mark.parametrize("variant", ["R2", "R3", "R4"])
def test_parallel_seed(variant: str) -> None:
    parallel_seed_test(lambda: robotnav.parallel_env(variant), num_cycles=100)


@pytest.mark.parametrize("variant", ["R2", "R3", "R4"])
def test_parallel_same_seed_same_episode_different_seed_different(variant: str) -> None:
    def episode(seed: int) -> list[dict[str, np.ndarray]]:
        env = robotnav.parallel_env(variant)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        rng = np.random.default_rng(0)
        while env.agents:
            obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
            out.append(obs)
        return out

    a, b, c = episode(3), episode(3), episode(4)
    assert len(a) == len(b)
    assert all(x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0]["left"], c[0]["left"])


@pytest.mark.parametrize("variant", ["R2", "R3", "R4"])
def test_single_agent_check_env(variant: str) -> None:
    check_env(robotnav.single_agent_env(variant, agent="right"), skip_render_check=True)


@pytest.mark.parametrize("variant", ["R2", "R3", "R4"])
def test_registered_ids(variant: str) -> None:
    env = gymnasium.make(f"robotnav/{variant}-solo-v0", render_mode="rgb_array")
    check_env(env.unwrapped)  # includes the render checks
    obs, _ = env.reset(seed=0)
    assert obs.shape == (10,) and obs.dtype == np.float32
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    env.close()
    custom = gymnasium.make(f"robotnav/{variant}-solo-v0", agent="left", max_steps=7)
    assert custom.unwrapped.batched.scenario.max_steps == 7


def test_parallel_step_errors_name_the_problem() -> None:
    env = robotnav.parallel_env("R2")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action for agent 'left' must have shape \(2,\), got \(3,\)"):
        env.step({"left": np.zeros(3), "right": np.zeros(2)})
    with pytest.raises(ValueError, match=r"missing actions for agents \['right'\]"):
        env.step({"left": np.zeros(2)})
    with pytest.raises(ValueError, match=r"agents not in play: \['bottom'\]"):
        env.step({"left": np.zeros(2), "right": np.zeros(2), "bottom": np.zeros(2)})
    with pytest.raises(ValueError, match="actions must be finite; got nan"):
        env.step({"left": np.array([0.0, np.nan]), "right": np.zeros(2)})


def test_single_agent_step_errors_name_the_problem() -> None:
    env = robotnav.single_agent_env("R3", agent="bottom")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(2,\), got \(1, 2\)"):
        env.step(np.zeros((1, 2)))
    with pytest.raises(ValueError, match="actions must be finite"):
        env.step(np.array([np.inf, 0.0]))
    with pytest.raises(ValueError, match="agent must be one of"):
        robotnav.single_agent_env("R2", agent="bottom")


def test_parallel_agents_leave_when_done_and_info_reports_outcome() -> None:
    env = robotnav.parallel_env("R3")
    env.reset(seed=1)
    # drive straight at full speed: every robot ends (wall, other robot, goal or timeout)
    seen_done: set[str] = set()
    while env.agents:
        before = list(env.agents)
        _, _, term, trunc, info = env.step({a: np.array([1.0, 0.0]) for a in env.agents})
        for a in before:
            if term[a] or trunc[a]:
                assert a not in env.agents
                assert info[a]["reached"] or info[a]["broken"] or trunc[a]
                seen_done.add(a)
    assert seen_done == {"left", "right", "bottom"}
    with pytest.raises(RuntimeError, match="call reset"):
        env.step({})


def test_observation_space_holds_observations_from_random_play() -> None:
    env = robotnav.parallel_env("R3")
    space = env.observation_space("left")
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        while env.agents:
            for o in obs.values():
                assert space.contains(o)
            obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
    assert env.state().shape == (3 * 7,)
