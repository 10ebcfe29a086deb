"""The N-car lane changes (C3, C4) and the car list they are made of.

PettingZoo's API and seed tests, Gymnasium's check_env on the solo views and the
highway-env ids, the starts and goals the module docstring documents, that interaction is
required (alone every car reaches its goal, together cars that ignore each other collide),
the car list's named errors, a custom list, the registry at 1024 envs and the pictures.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import lanechange
from lanechange.domain import DOMAIN
from lanechange.highway_host import LaneChangeEnv
from lanechange.scenario import AGENT_NAMES, CarSpec, LaneChangeConfig
from simcore.config import ConfigError, from_dict, to_dict
from simcore.geometry import pairwise_overlap
from simcore.kinematics import HEADING, V, W, X, Y
from simcore.observation import ObservationLayout
from simcore.registry import make_batched

N_CAR = ("C3", "C4")
DOCUMENTED = {  # name: (start lane, goal lane), as the docstring of lanechange.scenario lists them
    "C3": {"bottom": (0, 3), "middle": (1, 2), "top": (3, 0)},
    "C4": {"bottom": (0, 3), "lower": (1, 2), "upper": (2, 1), "top": (3, 0)},
}


@pytest.mark.parametrize("variant", N_CAR)
def test_parallel_api_and_seed(variant: str) -> None:
    env = lanechange.parallel_env(variant)
    parallel_api_test(env, num_cycles=200)
    assert env.possible_agents == list(DOCUMENTED[variant])
    parallel_seed_test(lambda: lanechange.parallel_env(variant), num_cycles=100)


@pytest.mark.parametrize("variant", N_CAR)
def test_solo_views_and_highway_ids_pass_check_env(variant: str) -> None:
    for agent in DOCUMENTED[variant]:
        check_env(gymnasium.make(f"lanechange/{variant}-solo-v0", agent=agent).unwrapped, skip_render_check=True)
    env = gymnasium.make(f"lanechange/{variant}-v0")
    host: LaneChangeEnv = env.unwrapped
    obs, _ = env.reset(seed=0)
    n = len(DOCUMENTED[variant])
    assert len(obs) == n == len(host.controlled_vehicles) == host.config["controlled_vehicles"]
    assert obs[0].shape == (ObservationLayout(n - 1).size,)
    assert len(set(map(tuple, host.agent_colours))) == n  # one colour per car
    env.close()


@pytest.mark.parametrize("variant", N_CAR)
def test_starts_and_goals_are_the_documented_lanes(variant: str) -> None:
    sc = lanechange.make_scenario(variant)
    c = sc.config
    assert sc.agent_names == tuple(DOCUMENTED[variant]) == DOMAIN.agent_names(variant)
    state, goals = sc.sample_starts(np.random.default_rng(0), 2000)
    for i, (start_lane, goal_lane) in enumerate(DOCUMENTED[variant].values()):
        np.testing.assert_array_equal(state[:, i, Y], (start_lane + 0.5) * c.lane_width)
        np.testing.assert_array_equal(goals[:, i, Y], (goal_lane + 0.5) * c.lane_width)
        x = state[:, i, X]
        assert x.min() >= c.start_x_min and x.max() <= c.start_x_min + c.start_x_range
        assert x.max() - x.min() > 0.95 * c.start_x_range
    np.testing.assert_array_equal(goals[..., X], c.road_length - c.goal_inset)
    assert (state[..., [V, W, HEADING]] == 0).all()
    assert not pairwise_overlap(state[..., X], state[..., Y], state[..., HEADING], sc.shape).any()


@pytest.mark.parametrize("variant", N_CAR)
def test_every_pair_must_swap_its_lateral_order(variant: str) -> None:
    lanes = list(DOCUMENTED[variant].values())
    for i, (start_i, goal_i) in enumerate(lanes):
        for start_j, goal_j in lanes[i + 1:]:
            assert np.sign(start_i - start_j) == -np.sign(goal_i - goal_j)


def _seek(obs: np.ndarray) -> np.ndarray:
    """Every car steers straight at its own goal at one cruise speed, ignoring the others."""
    layout = ObservationLayout(0)
    own, goal = obs[..., layout.own], obs[..., layout.goal]
    heading = np.arctan2(own[..., 5], own[..., 4])
    dx, dy = goal[..., 2], goal[..., 3]
    aim = np.clip(np.arctan2(dy, np.maximum(dx, 0.5)), -0.5, 0.5)
    w_target = np.clip(3.0 * (aim - heading), -1.0, 1.0)
    v_target = 0.7 * np.minimum(1.0, 0.3 + np.hypot(dx, dy) / 2.0)
    acceleration = np.clip((v_target - own[..., 2]) / 0.1, -1, 1)
    return np.stack([acceleration, np.clip((w_target - own[..., 3]) / 0.2, -1, 1)], -1)


def _seek_episodes(variant: str, solo: bool, count: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Per episode: the fraction of cars that reached their goals, and whether two cars collided."""
    env = lanechange.batched_env(variant, count, seed=0, solo=solo, solo_goals="own")
    obs, _ = env.reset()
    done = np.zeros(count, dtype=bool)
    reached = np.zeros((count, env.num_agents))
    crashed = np.zeros(count, dtype=bool)
    while not done.all():
        obs, _, _, _, info = env.step(_seek(obs))
        new = info["done"] & ~done
        reached[new] = info["reached"][new]
        crashed[new] = info["broken_agent"][new].any(axis=-1)
        done |= info["done"]
    return reached.mean(axis=-1), crashed


@pytest.mark.parametrize("variant", N_CAR)
def test_interaction_is_required(variant: str) -> None:
    alone, alone_crashed = _seek_episodes(variant, solo=True)
    assert (alone == 1.0).all() and not alone_crashed.any()  # the goal seeker drives each car home alone
    together, crashed = _seek_episodes(variant, solo=False)
    assert crashed.mean() > 0.95  # ... and together, ignoring each other, they collide (measured: 100 %)
    assert together.mean() < 0.5


def test_c2_and_c2_fixed_keep_their_two_cars() -> None:
    assert lanechange.make_scenario("C2").agent_names == AGENT_NAMES == DOMAIN.agent_names("C2-fixed")
    cars = from_dict(LaneChangeConfig, {"variant": "C2-fixed", "fixed_goal_lanes": [1, 3]}).car_list
    assert cars == (CarSpec("bottom", 1, 3), CarSpec("top", 3, 1))


def _car(name: str, start: int, goal: int, **extra: float) -> dict[str, object]:
    return {"name": name, "start_lane": start, "goal_lane": goal, **extra}


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"variant": "C2", "cars": [_car("a", 0, 2)] * 2}, r"'LaneChangeConfig.cars' applies to the fixed-start"),
        ({"variant": "C3", "cars": [_car("a", 0, 2)]}, r"at least 2 cars, got 1"),
        ({"variant": "C3", "cars": [_car("a", 0, 2), _car("a", 2, 0)]}, r"names must be distinct"),
        ({"variant": "C4", "lanes": 3}, r"'the C4 cars\[0\].goal_lane' = 3 \('bottom'\) is out of range; allowed"),
        ({"variant": "C3", "cars": [_car("a", 0, 0), _car("b", 2, 1)]}, r"cars\[0\].goal_lane' = 0.*differ"),
        ({"variant": "C3", "cars": [_car("a", 1, 0), _car("b", 1, 2)]}, r"start_lane' values must be distinct"),
        ({"variant": "C3", "cars": [_car("a", 0, 2), _car("b", 1, 2)]}, r"goal_lane' values must be distinct"),
        ({"variant": "C3", "cars": [_car("a", 0, 2, start_x_min=10.5), _car("b", 2, 0)]},
         r"cars\[0\].start_x_min.*< the goal x"),
        ({"variant": "C3", "cars": [_car("a", -1, 2)] * 2}, r"CarSpec.start_lane"),
        ({"variant": "C3", "cars": [_car("", 0, 2), _car("b", 2, 0)]}, r"cars\[0\].name' = '' must be a non-empty"),
        ({"variant": "C3", "cars": [{"name": "a", "speed": 2}] * 2}, r"unknown config key.*CarSpec"),
        ({"variant": "C3", "cars": ["a", "b"]}, r"'LaneChangeConfig.cars' = 'a' must be a table"),
    ],
)
def test_bad_car_lists_are_named_errors(overrides: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        lanechange.make_scenario(**overrides)  # type: ignore[arg-type]
    assert issubclass(ConfigError, ValueError)


def test_a_custom_car_list_is_its_own_scenario() -> None:
    cars = [
        {"name": "slow", "start_lane": 0, "goal_lane": 4, "start_x_min": 0.5, "start_x_range": 0.0},
        {"name": "fast", "start_lane": 4, "goal_lane": 0, "start_x_min": 2.0, "start_x_range": 1.5},
        {"name": "mid", "start_lane": 2, "goal_lane": 1},
    ]
    env = lanechange.batched_env("C3", 64, seed=1, lanes=5, cars=cars)
    env.reset()
    assert env.agent_names == ("slow", "fast", "mid")
    np.testing.assert_array_equal(env.state[:, 0, X], 0.5)
    assert env.state[:, 1, X].min() >= 2.0 and env.state[:, 1, X].max() <= 3.5
    np.testing.assert_array_equal(env.goals[:, :, Y], np.broadcast_to([4.5, 0.5, 1.5], (64, 3)))
    config = env.scenario.config
    assert from_dict(LaneChangeConfig, to_dict(config)) == config  # the list round-trips as tables
    assert to_dict(config)["cars"][1] == {"name": "fast", "start_lane": 4, "goal_lane": 0, "start_x_min": 2.0,
                                          "start_x_range": 1.5}


def test_registry_builds_c4_at_1024_envs() -> None:
    env = make_batched("C4", 1024, seed=0)
    obs, _ = env.reset()
    assert obs.shape == (1024, 4, 31)
    obs, rewards, *_ = env.step(np.zeros((1024, 4, 2)))
    assert rewards.shape == (1024, 4) and np.isfinite(obs).all()


@pytest.mark.parametrize("variant", N_CAR)
def test_pictures_draw_every_car(variant: str) -> None:
    from lanechange.pictures import record

    frames = record(variant, seed=0, max_steps=5)
    assert len(frames) == 6 and frames[0].ndim == 3
    assert not np.array_equal(frames[0], frames[-1])


def test_host_with_road_user_slots_lists_others_like_the_twin() -> None:
    env = gymnasium.make("lanechange/C3-v0")  # entity_capacity 16 (default): a provider with no vehicles
    host: LaneChangeEnv = env.unwrapped
    twin = lanechange.batched_env("C3", 1, seed=5)
    env.reset(seed=5)
    twin.reset()
    for action in np.random.default_rng(105).uniform(-1.3, 1.3, size=(120, 3, 2)):
        env.step(tuple(action))
        twin.step(action[None])
        np.testing.assert_array_equal(host.world.state, twin.state)
        np.testing.assert_allclose(host.world.obs, twin.obs, rtol=0, atol=1e-9)
        if not host.world.active[0].all():
            break
    env.close()
