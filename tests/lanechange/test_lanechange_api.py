"""The public faces of the lane change: Gymnasium ids (highway-env host and solo views),
the PettingZoo view, rendering through highway-env's viewer, and config errors."""

from __future__ import annotations

import os
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import lanechange
from lanechange.highway_host import LaneChangeEnv, rgb
from simcore.config import ConfigError

VARIANTS = ["C2", "C2-fixed"]


def test_headless() -> None:
    assert os.environ["SDL_VIDEODRIVER"] == "dummy"


@pytest.mark.parametrize("variant", VARIANTS)
def test_gymnasium_make_highway_env_ids(variant: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # gymnasium's passive checker warns on any contract slip
        env = gymnasium.make(f"lanechange/{variant}-v0")
        assert isinstance(env.unwrapped, LaneChangeEnv)
        assert env.unwrapped.scenario.name == variant
        assert env.action_space == gymnasium.spaces.Tuple([gymnasium.spaces.Box(-1, 1, (2,), np.float32)] * 2)
        obs, info = env.reset(seed=0)
        assert isinstance(obs, tuple) and len(obs) == 2
        assert all(o.shape == (17,) and o.dtype == np.float32 for o in obs)
        assert env.observation_space.contains(obs)
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert isinstance(reward, float) and isinstance(terminated, bool) and isinstance(truncated, bool)
        assert len(info["agents_rewards"]) == 2 and len(info["agents_terminated"]) == 2
        env.close()


def test_highway_env_multi_agent_wrapper_reads_per_agent_rewards() -> None:
    from highway_env.envs.common.abstract import MultiAgentWrapper

    env = MultiAgentWrapper(gymnasium.make("lanechange/C2-v0"))
    env.reset(seed=1)
    _, rewards, terminated, _, info = env.step((np.zeros(2), np.zeros(2)))
    assert rewards == info["agents_rewards"] and len(rewards) == 2
    assert terminated == (False, False)


def frame_colour_at(env: LaneChangeEnv, frame: np.ndarray, position: np.ndarray) -> np.ndarray:
    px, py = env.viewer.sim_surface.vec2pix(position)
    return frame[py, px].astype(int)


@pytest.mark.parametrize("variant", VARIANTS)
def test_rgb_array_frames_show_cars_and_goals_in_their_colours(variant: str) -> None:
    env = gymnasium.make(f"lanechange/{variant}-v0", render_mode="rgb_array", config={"screen_width": 600})
    env.reset(seed=2)
    for _ in range(3):
        env.step((np.array([1.0, 0.0]), np.array([1.0, 0.0])))
    frame = env.render()
    host: LaneChangeEnv = env.unwrapped
    assert frame.shape == (host.config["screen_height"], 600, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # not the black frame stock highway-env gives under the dummy driver
    for vehicle, goal, name in zip(host.road.vehicles, host.road.objects, ("bottom", "top"), strict=True):
        colour = np.array(rgb(lanechange.AGENT_COLOURS[name]))
        assert np.abs(frame_colour_at(host, frame, vehicle.position) - colour).max() <= 2
        assert np.abs(frame_colour_at(host, frame, goal.position) - colour).max() <= 2
    env.close()


def test_human_mode_runs_headless() -> None:
    env = gymnasium.make("lanechange/C2-v0", render_mode="human")
    env.reset(seed=0)
    env.step((np.zeros(2), np.zeros(2)))
    assert env.render() is None
    assert env.unwrapped.viewer is not None and not env.unwrapped.viewer.offscreen
    env.close()


def test_render_without_mode_warns_and_returns_none() -> None:
    env = LaneChangeEnv(variant="C2")
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


@pytest.mark.parametrize("variant", VARIANTS)
def test_pettingzoo_parallel_api(variant: str) -> None:
    env = lanechange.parallel_env(variant)
    parallel_api_test(env, num_cycles=250)
    assert env.possible_agents == ["bottom", "top"]


@pytest.mark.parametrize("variant", VARIANTS)
def test_pettingzoo_parallel_seed(variant: str) -> None:
    parallel_seed_test(lambda: lanechange.parallel_env(variant), num_cycles=50)


def test_parallel_view_renders_through_highway_env() -> None:
    env = lanechange.parallel_env("C2", render_mode="rgb_array", screen_width=500, screen_height=200)
    env.reset(seed=0)
    env.step({a: np.array([1.0, 0.5]) for a in env.agents})
    frame = env.render()
    assert frame.shape == (200, 500, 3) and frame.std() > 10


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("agent", ["bottom", "top"])
def test_single_agent_views_pass_gymnasium_check_env(variant: str, agent: str) -> None:
    env = gymnasium.make(f"lanechange/{variant}-solo-v0", agent=agent, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (10,)
    frame = env.render()
    assert frame.ndim == 3 and frame.std() > 10
    env.close()


def test_configure_through_reset_options_and_keep_the_random_stream() -> None:
    env = LaneChangeEnv(variant="C2", config={"lanes": 5})
    assert env.world.scenario.config.lanes == 5 and len(env.road.network.graph["0"]["1"]) == 5
    env.reset(seed=0, options={"config": {"lanes": 6, "reward": {"scale": 1.0}}})
    assert env.world.scenario.config.lanes == 6 and env.scenario.reward.scale == 1.0
    assert env.scenario.reward.goal_radius == 0.4  # nested defaults kept (deep merge)
    assert len(env.road.network.graph["0"]["1"]) == 6
    assert env.world.goals[0, 0, 1] <= 6.0


@pytest.mark.parametrize(
    ("config", "match"),
    [
        ({"lanes": 2}, r"lanes.*\[3, 12\]"),
        ({"lane": 4}, r"unknown config key.*'lane'.*allowed keys"),
        ({"reward": {"scale": -1.0}}, r"RewardConfig\.scale.*\(0"),
        ({"noise": {"actoin": 0.1}}, r"unknown config key.*actoin"),
        ({"metres_per_unit": 0.0}, r"HostConfig\.metres_per_unit"),
        ({"screen_width": 10}, r"HostConfig\.screen_width.*\[64, 4096\]"),
        ({"fixed_goal_lanes": [0, 1]}, r"fixed_goal_lanes.*non-adjacent"),
        ({"kinematics": {"model": "unicycle"}}, r"bicycle"),
        ({"variant": "C2-fixed"}, r"conflicts.*lanechange/C2-fixed-v0"),
        ({"max_steps": 0}, r"max_steps"),
    ],
)
def test_bad_config_gets_a_clear_error(config: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        gymnasium.make("lanechange/C2-v0", config=config)


def test_bad_arguments_of_the_other_entry_points() -> None:
    with pytest.raises(ConfigError, match="variant"):
        lanechange.parallel_env("C5")
    with pytest.raises(ConfigError, match="screen_height"):
        lanechange.parallel_env("C2", screen_height=1)
    with pytest.raises(ConfigError, match="unknown config key"):
        lanechange.single_agent_env("C2", speed=3)
    with pytest.raises(ValueError, match="agent must be one of"):
        lanechange.single_agent_env("C2", agent="left")
    with pytest.raises(ValueError, match="render_mode"):
        LaneChangeEnv(variant="C2", render_mode="video")
    with pytest.raises(ConfigError, match="variant"):
        LaneChangeEnv(variant="C5")
