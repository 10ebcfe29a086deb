"""The cars' kinematic bicycle against closed forms, read through highway-env's objects.

Both paths a car can be stepped by are checked: the lane-change host (the world steps
all cars' rows at once) and highway-env's own ``Road.step`` driving a ``KernelVehicle``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from lanechange.highway_host import LaneChangeEnv
from lanechange.road import MetreFrame, make_road
from lanechange.scenario import LaneChangeConfig
from lanechange.vehicle import KernelVehicle
from simcore.kinematics import HEADING, KinematicsConfig, V, W, X, Y, advance

ZERO = (np.zeros(2), np.zeros(2))


def slip_angle(kin: KinematicsConfig, w: float) -> float:
    return float(np.arctan(kin.lr / (kin.lf + kin.lr) * np.tan(w * kin.max_steer)))


def test_straight_line_from_rest_through_the_host(make_host: Callable[..., LaneChangeEnv], stage) -> None:
    env = make_host("C2-fixed", quiet=True)
    stage(env, [(1.0, 0.5, 0.0), (1.0, 2.5, 0.0)])
    x0 = 1.0
    v, x = 0.0, x0
    for _ in range(15):
        env.step((np.array([1.0, 0.0]), np.array([0.0, 0.0])))
        v = min(v + 1.0 * 0.1, 1.0)  # max_acceleration 1, dt 0.1, v_max 1
        x += v * 0.1
        bottom = env.road.vehicles[0]
        px, py = env.frame.paper_position(bottom.position)
        assert px == pytest.approx(x, abs=1e-12)
        assert py == pytest.approx(0.5, abs=1e-12)
        assert bottom.heading == 0.0
        assert bottom.speed == pytest.approx(v * env.frame.metres_per_unit, abs=1e-12)
    top = env.world.state[0, 1]
    assert (top[X], top[Y], top[V]) == (1.0, 2.5, 0.0)  # zero action, no noise: it stays


def test_straight_line_at_an_angle(make_host: Callable[..., LaneChangeEnv], stage) -> None:
    env = make_host("C2", quiet=True)
    heading = 0.3
    stage(env, [(2.0, 1.0, heading, 0.5, 0.0), (2.0, 3.0, 0.0)])
    for k in range(1, 11):
        env.step(ZERO)
        s = env.world.state[0, 0]
        assert s[X] == pytest.approx(2.0 + 0.5 * 0.1 * k * np.cos(heading), abs=1e-12)
        assert s[Y] == pytest.approx(1.0 + 0.5 * 0.1 * k * np.sin(heading), abs=1e-12)
        assert s[HEADING] == pytest.approx(heading, abs=1e-15)
        assert env.road.vehicles[0].heading == pytest.approx(-heading, abs=1e-15)  # screen frame


@pytest.mark.parametrize("w", [1.0, 0.5, -0.7])
def test_constant_steering_drives_a_circle_of_radius_lr_over_sin_beta(
    make_host: Callable[..., LaneChangeEnv], stage, w: float
) -> None:
    env = make_host("C2", quiet=True)
    kin = env.scenario.kinematics
    beta = slip_angle(kin, w)
    radius = kin.lr / abs(np.sin(beta))
    h0, v = 0.0, 1.0
    centre = np.array([6.0, 2.0])  # the circle (radius < 1.4 here) and the car stay on the road
    phi = h0 + beta  # direction of travel; the centre is on its left for w > 0, right for w < 0
    start = centre - np.sign(w) * radius * np.array([-np.sin(phi), np.cos(phi)])
    stage(env, [(start[0], start[1], h0, v, w), (1.0, 3.5, 0.0)])
    metres_centre = env.frame.position(*centre)
    rate = v * np.sin(beta) / kin.lr
    for k in range(1, 50):  # more than one lap
        env.step(ZERO)
        s = env.world.state[0, 0]
        assert not env.world.broken_course[0, 0]
        assert np.hypot(*(s[[X, Y]] - centre)) == pytest.approx(radius, abs=1e-9)
        expected_heading = np.angle(np.exp(1j * (h0 + rate * 0.1 * k)))
        assert np.angle(np.exp(1j * (s[HEADING] - expected_heading))) == pytest.approx(0.0, abs=1e-9)
        metres = env.road.vehicles[0].position
        assert np.hypot(*(metres - metres_centre)) == pytest.approx(radius * env.frame.metres_per_unit, abs=1e-8)
        assert s[V] == v and s[W] == w


def test_kernel_vehicle_stepped_by_highway_env_road_matches_the_kernel() -> None:
    config = LaneChangeConfig()
    frame = MetreFrame(5.0, config.road_width)
    road = make_road(config, frame)
    kin = config.kinematics
    car = KernelVehicle(road, None, kin, frame, length=0.6, width=0.3)
    car.paper_state[:] = (1.0, 1.5, 0.0, 0.0, 0.0)
    road.vehicles.append(car)
    reference = car.paper_state.copy()
    controls = np.random.default_rng(0).uniform(-1, 1, size=(40, 2))
    for c in controls:
        car.act(c)
        road.act()  # highway-env's Road.act calls act() without an action: the controls stay
        road.step(kin.dt)
        advance(reference[None], c[None], kin)
        np.testing.assert_allclose(car.paper_state, reference, rtol=0, atol=1e-12)
        np.testing.assert_allclose(car.position, frame.position(reference[X], reference[Y]), atol=1e-12)
    assert car.lane_index[:2] == ("0", "1")
    assert car.action["steering"] == pytest.approx(-reference[W] * kin.max_steer)


def test_kernel_vehicle_state_is_a_view_and_construction_leaves_it_untouched() -> None:
    config = LaneChangeConfig()
    frame = MetreFrame(3.0, config.road_width)  # a scale whose metre round trip is inexact
    rows = np.array([[0.1, 0.7, 0.3, -0.2, 0.4]])
    before = rows.copy()
    car = KernelVehicle(make_road(config, frame), rows[0], config.kinematics, frame)
    np.testing.assert_array_equal(rows, before)
    rows[0, X] = 2.0
    assert car.position[0] == pytest.approx(6.0)
    car.speed = 1.5  # m/s
    assert rows[0, V] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="bicycle"):
        KernelVehicle(None, None, KinematicsConfig(model="unicycle"), frame)
    with pytest.raises(ValueError, match="shape"):
        car.act(np.zeros(3))
