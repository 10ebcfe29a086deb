"""Other vehicles on the highway-env road are world entities: collide, seen, IDM reacts."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from highway_env.vehicle.behavior import IDMVehicle

import lanechange  # noqa: F401  (registers the ids)
from simcore.entities import EntityError
from simcore.kinematics import V, X, Y
from simcore.observation import OTHER_DIM

PARK = ((0.0, 0.0), (0.0, 0.0))


def make(**config: object) -> gymnasium.Env:
    return gymnasium.make(
        "lanechange/C2-fixed-v0",
        config={"noise": {"action": 0.0, "own_observation": 0.0, "others_observation": 0.0}, **config},
    )


def test_an_idm_vehicle_treats_a_parked_learned_car_as_its_leader() -> None:
    env = make()
    host = env.unwrapped
    env.reset(seed=0)
    car = host.world.state[0, 0]
    follower = host.add_vehicle(0, car[X] - 3.0, speed=0.8)
    assert isinstance(follower, IDMVehicle)
    speeds = []
    for _ in range(80):
        *_, info = env.step(PARK)
        speeds.append(follower.speed)
    assert not any(info["agents_hit_traffic"])
    assert speeds[-1] < 0.05 * speeds[0], "IDM should brake to a stop behind the parked car"
    x, _ = host.frame.paper_position(follower.position)
    assert x < car[X] - 0.3


def test_a_vehicle_on_top_of_a_car_is_a_traffic_collision() -> None:
    env = make()
    host = env.unwrapped
    env.reset(seed=1)
    car = host.world.state[0, 1]
    host.add_vehicle(2, car[X] + 0.1, speed=0.0)
    _, _, _, _, info = env.step(PARK)
    assert info["agents_hit_traffic"] == (False, True)
    assert info["agents_broken"] == (False, True)
    assert info["agents_rewards"][1] == pytest.approx(-3.0)


def test_the_cars_see_the_nearest_road_user() -> None:
    env = make(num_observed_others=2)
    host = env.unwrapped
    env.reset(seed=2)
    car = host.world.state[0, 0]
    host.add_vehicle(0, car[X] + 1.5, speed=0.2)
    obs, *_ = env.step(PARK)
    layout = host.world.layout
    others = np.asarray(obs[0])[layout.others].reshape(2, OTHER_DIM)
    entity = host.world.entities.state[0, 0]
    np.testing.assert_allclose(others[1, :3], [entity[X] - car[X], entity[Y] - car[Y], entity[V]], atol=1e-5)
    assert others[:, 6].tolist() == [1.0, 1.0]


def test_more_vehicles_than_the_capacity_is_a_named_error() -> None:
    env = make(entity_capacity=1)
    host = env.unwrapped
    env.reset(seed=3)
    host.add_vehicle(3, 5.0)
    host.add_vehicle(3, 8.0)
    with pytest.raises(EntityError, match="exceed the host's entity_capacity 1"):
        env.step(PARK)


def test_reset_clears_the_road_and_calls_create_road_users() -> None:
    env = make()
    host = env.unwrapped
    env.reset(seed=4)
    host.add_vehicle(3, 5.0)
    env.reset(seed=4)
    assert len(host.road.vehicles) == 2
    assert not host.world.entities.mask.any()
