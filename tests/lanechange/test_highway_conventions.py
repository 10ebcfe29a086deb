"""highway-env's conventions on ``lanechange/C2-v0``: its config keys, its observation
classes (Kinematics, OccupancyGrid, MultiAgentObservation) on the learned cars, its
ContinuousAction mapped onto the bicycle, named errors, and ``env.config`` round trips."""

from __future__ import annotations

import copy
import warnings
from typing import Any

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from highway_env.envs.common.action import ContinuousAction
from highway_env.envs.common.observation import (
    KinematicObservation,
    MultiAgentObservation,
    OccupancyGridObservation,
    observation_factory,
)
from highway_env.vehicle.kinematics import Vehicle

import lanechange
from lanechange.highway_config import DEFAULT_ACTION, DEFAULT_OBSERVATION, VEHICLE_FEATURES
from lanechange.highway_host import LaneChangeEnv
from simcore.config import ConfigError
from simcore.kinematics import V, W, X, Y

KINEMATICS = {"type": "Kinematics"}
GRID = {"type": "OccupancyGrid"}
PAPER = {"type": "PaperObservation"}
OBSERVATIONS = {
    "Kinematics": KINEMATICS,
    "OccupancyGrid": GRID,
    "PaperObservation": PAPER,
    "Multi-Kinematics": {"type": "MultiAgentObservation", "observation_config": KINEMATICS},
    "Multi-OccupancyGrid": {"type": "MultiAgentObservation", "observation_config": GRID},
    "Multi-Paper": DEFAULT_OBSERVATION,
}
CONTINUOUS = {"type": "ContinuousAction"}
MULTI_CONTINUOUS = {"type": "MultiAgentAction", "action_config": CONTINUOUS}
NO_NOISE = {"noise": {"action": 0.0, "own_observation": 0.0, "others_observation": 0.0}}


def make(variant: str = "C2", quiet: bool = True, **config: Any) -> tuple[gymnasium.Env, LaneChangeEnv]:
    env = gymnasium.make(f"lanechange/{variant}-v0", config={**(NO_NOISE if quiet else {}), **config})
    return env, env.unwrapped


# ---------------------------------------------------------------------------- the target script
def test_a_highway_env_users_script_gets_highway_envs_kinematics_observation() -> None:
    env = gymnasium.make("lanechange/C2-v0", config={"duration": 20, "observation": {"type": "Kinematics"}})
    host: LaneChangeEnv = env.unwrapped
    assert isinstance(host.observation_type.observation, KinematicObservation)
    assert host.config["observation"] == {"type": "Kinematics"}
    assert host.lane_config.max_steps == 200 and host.config["duration"] == pytest.approx(20.0)
    obs, _ = env.reset(seed=0)
    assert env.observation_space == gymnasium.spaces.Box(-np.inf, np.inf, (5, 5), np.float32)
    assert obs.shape == (5, 5) and obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert host.observation_type.observation.features == ["presence", "x", "y", "vx", "vy"]
    for _ in range(5):
        obs, *_ = env.step(((1.0, 0.0), (1.0, 0.0)))
    # row 0 is the first car (bottom), absolute, in highway-env's metres, normalised by the
    # ranges fitted to the road: x / road length, y / road width, speed / (2 v_max)
    length, width = host.road_size_m
    s = host.frame.metres_per_unit
    bottom, top = host.world.state[0]
    speed = 2.0 * host.scenario.kinematics.v_max * s
    own = [1.0, bottom[X] * s / length, (host.lane_config.road_width - bottom[Y]) * s / width]
    np.testing.assert_allclose(obs[0, :3], own, atol=1e-6)
    assert obs[0, 3] == pytest.approx(bottom[V] * s * np.cos(bottom[4]) / speed, abs=1e-6)
    # the others are relative to it: the top car and the two goal landmarks (road objects)
    rel = np.array([(top[X] - bottom[X]) * s / length, (bottom[Y] - top[Y]) * s / width])
    rows = obs[1:][obs[1:, 0] == 1.0]
    assert len(rows) == 3
    assert np.min(np.abs(rows[:, 1:3] - rel).sum(axis=1)) < 1e-5


def test_duration_truncates_the_episode() -> None:
    env, host = make(duration=3)
    assert host.lane_config.max_steps == 30
    env.reset(seed=0)
    for step in range(1, 31):
        _, _, terminated, truncated, _ = env.step(((0.0, 0.0), (0.0, 0.0)))
        assert truncated == (step == 30) and not terminated


# ---------------------------------------------------------------------------- key mapping
def test_frequencies_and_duration_map_onto_dt_and_max_steps() -> None:
    _, host = make(policy_frequency=4, simulation_frequency=4, duration=2.5)
    assert host.scenario.kinematics.dt == 0.25 and host.lane_config.max_steps == 10
    assert host.config["policy_frequency"] == host.config["simulation_frequency"] == 4.0
    _, host = make(policy_frequency=10)  # the current rate: dt's bits are kept
    assert host.lane_config == lanechange.LaneChangeConfig(variant="C2", noise=host.lane_config.noise)


def test_highway_envs_multi_agent_snippet_runs() -> None:
    """highway-env's documented multi-agent config, with its continuous action."""
    env, host = make(
        controlled_vehicles=2,
        observation={"type": "MultiAgentObservation", "observation_config": {"type": "Kinematics"}},
        action=MULTI_CONTINUOUS,
    )
    obs, _ = env.reset(seed=0)
    obs, reward, *_ = env.step(env.action_space.sample())
    assert len(obs) == 2 and isinstance(reward, float) and host.config["controlled_vehicles"] == 2


def test_lanes_count_is_the_number_of_lanes() -> None:
    env, host = make(lanes_count=5)
    assert host.lane_config.lanes == 5 and len(host.road.network.graph["0"]["1"]) == 5
    assert host.config["lanes_count"] == 5
    env.reset(seed=0, options={"config": {"lanes_count": 6}})
    assert host.lane_config.lanes == 6 and len(host.road.network.graph["0"]["1"]) == 6


@pytest.mark.parametrize(
    ("config", "match"),
    [
        ({"durtion": 20}, r"unknown config key.*'durtion'.*allowed keys.*'lanes'.*'screen_width'.*'duration'"),
        ({"duration": 2.55}, r"'duration' = 2\.55 s must be a whole number .* policy steps of 0\.1 s"),
        ({"duration": 0}, r"'duration' = 0 must be a finite number > 0"),
        ({"duration": 20, "max_steps": 100}, r"'duration' = 20\.0 s \(200 steps\) and 'max_steps' = 100 disagree"),
        ({"simulation_frequency": 15}, r"'simulation_frequency' = 15\.0 Hz must equal the policy frequency 10 Hz"),
        ({"simulation_frequency": 15, "policy_frequency": 5}, r"simulation_frequency.*must equal.*5 Hz"),
        ({"policy_frequency": 0.5}, r"'policy_frequency' = 0\.5 Hz must be in \[1, inf\).*kinematics\.dt"),
        ({"policy_frequency": 5, "kinematics": {"dt": 0.1}}, r"'policy_frequency' = 5\.0 Hz and 'kinematics\.dt'"),
        ({"lanes_count": 5, "lanes": 6}, r"'lanes_count' = 5 and 'lanes' = 6 disagree"),
        ({"lanes_count": 2}, r"lanes.*\[3, 12\]"),
        ({"scaling": 10}, r"'scaling' = 10 cannot be changed.*fits the whole road"),
        ({"manual_control": True}, r"'manual_control' = True cannot be changed"),
        ({"controlled_vehicles": 1}, r"'controlled_vehicles' = 1 cannot be changed.*one learned car per agent.*is 2"),
        ({"other_vehicles_type": "highway_env.vehicle.behavior.Nope"}, r"other_vehicles_type.*Vehicle class"),
        ({"neighbour_vehicles_connected_lanes": 1}, r"neighbour_vehicles_connected_lanes.*True or False"),
        ({"observation": "Kinematics"}, r"'observation' must be a dict with a 'type'"),
        (
            {"observation": {"type": "Lidar"}},
            r"'observation\.type' = 'Lidar' is not supported.*"
            r"\['Kinematics', 'OccupancyGrid', 'PaperObservation', 'MultiAgentObservation'\]",
        ),
        ({"observation": {"type": "Kinematics", "vehicle_count": 7}}, r"unknown option.*'vehicle_count'.*'vehicles_"),
        ({"observation": {"type": "Kinematics", "features": ["x", "speed"]}}, r"unknown feature.*'speed'.*'presen"),
        ({"observation": {"type": "Kinematics", "vehicles_count": 0}}, r"vehicles_count' = 0 must be an int in \[1"),
        ({"observation": {"type": "OccupancyGrid", "absolute": True}}, r"absolute.*not implemented"),
        ({"observation": {"type": "MultiAgentObservation"}}, r"needs an 'observation_config'"),
        (
            {"observation": {"type": "MultiAgentObservation", "observation_config": {"type": "MultiAgentObservation"}}},
            r"observation\.observation_config\.type.*not supported",
        ),
        (
            {"action": {"type": "DiscreteMetaAction"}},
            r"'action\.type' = 'DiscreteMetaAction' is not supported.*"
            r"\['ContinuousAction', 'PaperAction', 'MultiAgentAction'\]",
        ),
        ({"action": {**CONTINUOUS, "acceleration_range": [-5, 9]}}, r"acceleration_range.*-8 <= low < high <= 8"),
        ({"action": {**CONTINUOUS, "steering_range": [-0.785, 0.785]}}, r"steering_range.*<= 0\.6 rad"),
        ({"action": {"type": "ContinuousAction", "speed_range": [0, 10]}}, r"speed_range.*kinematics\.v_max"),
        ({"action": {"type": "ContinuousAction", "dynamical": True}}, r"dynamical.*kinematic bicycle"),
        ({"action": {"type": "ContinuousAction", "longitudinal": False, "lateral": False}}, r"cannot both be"),
        ({"action": {"type": "PaperAction", "clip": True}}, r"unknown option.*'clip'.*allowed: \['type'\]"),
    ],
)
def test_bad_highway_env_keys_get_named_errors(config: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        gymnasium.make("lanechange/C2-v0", config=config)


def test_a_refused_configure_changes_nothing() -> None:
    _, host = make(observation=KINEMATICS)
    before = copy.deepcopy(host.config)
    with pytest.raises(ConfigError, match="acceleration_range"):
        host.configure({"lanes_count": 5, "action": {"type": "ContinuousAction", "acceleration_range": [-9, 9]}})
    assert host.config == before and host.lane_config.lanes == 4


def test_env_config_shows_real_types_and_round_trips() -> None:
    env, host = make()
    assert host.config["observation"] == DEFAULT_OBSERVATION
    assert host.config["action"] == DEFAULT_ACTION
    # highway-env's own factory knows the outer type (its inner one is the project's)
    outer = {"type": "MultiAgentObservation", "observation_config": KINEMATICS}
    assert isinstance(observation_factory(host, outer), MultiAgentObservation)
    obs, _ = env.reset(seed=3)
    shown = copy.deepcopy(host.config)
    host.configure(host.config)
    assert host.config == shown
    again, _ = env.reset(seed=3)
    np.testing.assert_array_equal(np.stack(obs), np.stack(again))


def test_explicit_default_types_give_the_default_episode() -> None:
    actions = np.random.default_rng(0).uniform(-1, 1, size=(40, 2, 2))
    runs = []
    explicit = {"observation": DEFAULT_OBSERVATION, "action": DEFAULT_ACTION, "duration": 20, "lanes_count": 4}
    for config in ({}, explicit):
        env, _ = make(quiet=False, **config)
        obs, _ = env.reset(seed=5)
        trace = [np.stack(obs)]
        for action in actions:
            obs, reward, *_ = env.step(tuple(action))
            trace.append(np.append(np.stack(obs).ravel(), reward))
        runs.append(trace)
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------------------- observations
def test_vehicle_features_are_highway_envs() -> None:
    _, host = make()
    assert tuple(host.vehicle.to_dict()) == VEHICLE_FEATURES


def test_multi_agent_kinematics_is_highway_envs_multi_agent_observation() -> None:
    env, host = make(observation=OBSERVATIONS["Multi-Kinematics"])
    inner = host.observation_type.observation
    assert isinstance(inner, MultiAgentObservation)
    assert [t.observer_vehicle for t in inner.agents_observation_types] == host.controlled_vehicles
    obs, _ = env.reset(seed=1)
    assert isinstance(obs, tuple) and [o.shape for o in obs] == [(5, 5), (5, 5)]
    length, _ = host.road_size_m
    for i, o in enumerate(obs):  # each car's own row first
        assert o[0, 1] == pytest.approx(host.world.state[0, i, X] * host.frame.metres_per_unit / length, abs=1e-6)


def test_occupancy_grid_on_the_learned_cars() -> None:
    env, host = make(observation=GRID)
    assert isinstance(host.observation_type.observation, OccupancyGridObservation)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, 11, 11)  # presence, vx, vy, on_road on highway-env's 5 m cells
    presence, on_road = obs[0], obs[3]
    assert presence[5, 5] == 1.0  # the observing car sits in the centre cell
    assert on_road.max() == 1.0 and on_road.min() == 0.0  # the bottom car sees the road's lower edge
    gap = host.frame.position(*host.world.state[0, 1, [X, Y]]) - host.vehicle.position
    i, j = (np.floor((gap + 27.5) / 5.0)).astype(int)
    if 0 <= i < 11 and 0 <= j < 11:
        assert presence[i, j] == 1.0


def test_a_frozen_car_leaves_highway_envs_observations(stage: Any) -> None:
    env, host = make("C2-fixed", observation={"type": "Kinematics", "see_behind": True}, action=DEFAULT_ACTION)
    env.reset(seed=0)
    goal = host.world.goals[0, 1]
    stage(host, [None, (goal[0], goal[1], 0.0)])  # the top car on its goal: it reaches at the next step
    obs, *_ = env.step(((0.0, 0.0), (0.0, 0.0)))
    assert host.world.reached[0].tolist() == [False, True]
    assert int(obs[:, 0].sum()) == 3  # itself and the two goal landmarks, no longer the top car
    assert len(host.road.vehicles) == 2  # still on the road for the viewer


def test_paper_observation_alone_is_the_first_cars() -> None:
    env, host = make(quiet=False, observation=PAPER)
    obs, _ = env.reset(seed=2)
    assert obs.shape == (17,)
    np.testing.assert_array_equal(obs, host.world.obs[0, 0].astype(np.float32))


def test_switching_the_observation_type_by_reset_options() -> None:
    env, _ = make()
    obs, _ = env.reset(seed=0, options={"config": {"observation": GRID}})
    assert obs.shape == (4, 11, 11) and env.unwrapped.observation_space.shape == (4, 11, 11)
    obs, _ = env.reset(seed=0, options={"config": {"observation": DEFAULT_OBSERVATION}})
    assert isinstance(obs, tuple) and obs[0].shape == (17,)


def test_a_deep_copy_observes_its_own_cars() -> None:
    env, host = make(observation=OBSERVATIONS["Multi-Kinematics"])
    env.reset(seed=0)
    twin = copy.deepcopy(host)
    for _ in range(5):
        twin.step(((1.0, 0.0), (1.0, 0.0)))
    agents = twin.observation_type.observation.agents_observation_types
    assert [t.observer_vehicle for t in agents] == twin.controlled_vehicles
    assert not np.array_equal(twin.observation_type.observe()[0], host.observation_type.observe()[0])


# ---------------------------------------------------------------------------- actions
def test_continuous_action_acceleration_in_metres_per_second_squared() -> None:
    env, host = make(action=CONTINUOUS)
    assert isinstance(host.action_type, ContinuousAction)
    assert env.action_space == gymnasium.spaces.Box(-1, 1, (2,), np.float32)
    assert host.action_type.acceleration_range == (-8.0, 8.0)  # max_acceleration * metres_per_unit
    env.reset(seed=0)
    top = host.world.state[0, 1].copy()
    env.step(np.array([0.5, 0.0], dtype=np.float32))
    assert host.vehicle.speed == pytest.approx(4.0 * 0.1)  # 4 m/s² for 0.1 s
    np.testing.assert_array_equal(host.world.state[0, 1], top)  # a single action drives the first car only


def test_continuous_action_steering_is_a_front_wheel_angle() -> None:
    env, host = make(action=CONTINUOUS)
    env.reset(seed=0)
    max_steer = host.scenario.kinematics.max_steer

    def angle() -> float:  # highway-env's front-wheel angle (its frame) of the first car
        return float(-host.world.state[0, 0, W] * max_steer)

    env.step(np.array([1.0, 0.1], dtype=np.float32))  # 0.06 rad: within one step's steering rate
    assert angle() == pytest.approx(0.06)
    assert host.world.state[0, 0, W] == pytest.approx(-0.1)
    env.step(np.array([1.0, 1.0], dtype=np.float32))  # 0.6 rad: the servo turns at its rate limit
    steps = [angle()]
    for _ in range(6):
        env.step(np.array([1.0, 1.0], dtype=np.float32))
        steps.append(angle())
    assert steps[0] == pytest.approx(0.06 + 0.2 * 0.6)  # max_angular_acceleration * dt * max_steer per step
    assert steps[-1] == pytest.approx(0.6) and np.all(np.diff(steps) >= -1e-12)


def test_continuous_action_turns_the_way_highway_envs_own_car_turns() -> None:
    env, host = make(action=CONTINUOUS)
    env.reset(seed=0)
    start = host.vehicle.position.copy()
    reference = Vehicle(host.road, start.copy(), heading=0.0, speed=0.0)
    stock = ContinuousAction(host, acceleration_range=(-8.0, 8.0), steering_range=(-0.6, 0.6))
    stock.controlled_vehicle = reference
    for _ in range(15):
        action = np.array([0.5, 0.4], dtype=np.float32)
        env.step(action)
        stock.act(action)
        reference.step(0.1)
    assert host.vehicle.heading > 0.05 and reference.heading > 0.05  # positive steering: heading grows
    assert np.sign(host.vehicle.position[1] - start[1]) == np.sign(reference.position[1] - start[1]) == 1.0


def test_multi_agent_continuous_action_drives_both_cars() -> None:
    env, host = make(action=MULTI_CONTINUOUS)
    assert env.action_space == gymnasium.spaces.Tuple([gymnasium.spaces.Box(-1, 1, (2,), np.float32)] * 2)
    env.reset(seed=0)
    env.step((np.array([1.0, 0.0]), np.array([0.5, 0.0])))
    np.testing.assert_allclose(host.world.state[0, :, V], [0.1, 0.05])
    env.step(np.array([[1.0, 0.0], [1.0, 0.0]]))  # an array with one row per car
    np.testing.assert_allclose(host.world.state[0, :, V], [0.2, 0.15])
    with pytest.raises(ValueError, match="one per car"):
        env.step((np.zeros(2),))
    with pytest.raises(ValueError, match="finite"):
        env.step((np.array([np.nan, 0.0]), np.zeros(2)))


def test_longitudinal_only_continuous_action() -> None:
    env, host = make(action={"type": "ContinuousAction", "lateral": False, "acceleration_range": [-4, 4]})
    assert env.action_space.shape == (1,)
    env.reset(seed=0)
    env.step(np.array([1.0], dtype=np.float32))
    assert host.vehicle.speed == pytest.approx(0.4) and host.world.state[0, 0, W] == 0.0


def test_other_vehicles_type_is_add_vehicles_default() -> None:
    from highway_env.vehicle.behavior import LinearVehicle

    env, host = make(other_vehicles_type="highway_env.vehicle.behavior.LinearVehicle")
    env.reset(seed=0)
    assert isinstance(host.add_vehicle(3, 8.0), LinearVehicle)


# ---------------------------------------------------------------------------- Gymnasium's checker
def checked(host: LaneChangeEnv) -> None:
    """Gymnasium's ``check_env``; its only allowed warning is about the infinite bounds of
    highway-env's own observation spaces (``Box(-inf, inf)``, as on highway-env's envs)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(host, skip_render_check=True)
    others = [str(w.message) for w in caught if "infinity" not in str(w.message)]
    assert others == []
    if host.config["observation"] in (PAPER, DEFAULT_OBSERVATION):
        assert caught == []  # the paper's spaces are bounded


@pytest.mark.parametrize("variant", lanechange.VARIANTS)
@pytest.mark.parametrize("observation", list(OBSERVATIONS))
def test_check_env_passes_with_each_observation_type(variant: str, observation: str) -> None:
    _, host = make(variant, quiet=False, observation=OBSERVATIONS[observation])
    checked(host)


@pytest.mark.parametrize("action", [CONTINUOUS, MULTI_CONTINUOUS, {"type": "PaperAction"}])
def test_check_env_passes_with_each_action_type(action: dict[str, Any]) -> None:
    _, host = make(quiet=False, observation=KINEMATICS, action=action)
    checked(host)
