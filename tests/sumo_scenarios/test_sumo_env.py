"""The SUMO host with traffic (libsumo): PettingZoo API, rollouts, determinism, collisions.

One libsumo env is shared by the module (libsumo holds one simulation per process and
SUMO startup costs); tests that need another configuration close it first and it
restarts on its next reset.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import sumo_scenarios
from simcore.geometry import entity_hits
from simcore.kinematics import HEADING, V, X, Y
from simcore.observation import OTHER_DIM, ObservationLayout
from sumo_scenarios.env import SumoLaneChangeEnv


@pytest.fixture(scope="module")
def env(cache_dir: Path) -> Iterator[SumoLaneChangeEnv]:
    e = sumo_scenarios.parallel_env("C2", traffic="medium", cache_dir=str(cache_dir))
    yield e
    e.close()


def cruise(env: SumoLaneChangeEnv, accel: float = 0.3) -> dict[str, np.ndarray]:
    return {a: np.array([accel, 0.0]) for a in env.agents}


def test_pettingzoo_parallel_api(env: SumoLaneChangeEnv) -> None:
    parallel_api_test(env, num_cycles=300)
    assert env.observation_space("bottom").shape == (17,)
    assert env.metadata["name"] == "sumo_C2_medium_v0"


def test_200_step_rollout_with_medium_traffic(env: SumoLaneChangeEnv) -> None:
    space = env.observation_space("bottom")
    counts, steps, episodes = [], 0, 0
    obs, _ = env.reset(seed=11)
    while steps < 200:
        obs, _, _, _, infos = env.step(cruise(env))
        steps += 1
        counts.append(env.traffic.count)
        for agent, o in obs.items():
            assert space.contains(o), (agent, o)
        for info in infos.values():
            assert info["collision"] in ("", "course", "traffic", "agent")
        snap = env.traffic
        assert snap.state.shape == (snap.count, 5) and len(snap.ids) == snap.count
        assert np.all(snap.speed_mps >= 0) and np.all(snap.desired_mps > 0)
        # traffic centres lie on the SUMO road (paper frame): x in [-20, 20] (a vehicle just
        # inserted may hang half out of the road's start), y on the lane centres
        assert np.all((snap.state[:, X] > -21.0) & (snap.state[:, X] < 21.0))
        assert np.all((snap.state[:, Y] > 0) & (snap.state[:, Y] < 4))
        if not env.agents:
            episodes += 1
            stats = env.traffic_stats
            assert stats["steps"] == env.steps and stats["vehicle_steps"] > 0
            env.reset()
    assert 12 <= np.mean(counts) <= 28, "medium traffic holds about 20 vehicles"
    assert episodes >= 1


def test_reset_seed_reproduces_traffic_and_cars(env: SumoLaneChangeEnv) -> None:
    def rollout(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        obs, _ = env.reset(seed=seed)
        first = np.stack([obs[a] for a in env.possible_agents])
        cars, traffic = [], []
        for _ in range(40):
            if not env.agents:
                break
            env.step(cruise(env))
            cars.append(env.cars[0].copy())
            traffic.append(np.sort(env.traffic.state[:, X]))
        return first, np.stack(cars), np.concatenate(traffic)

    a, b, c = rollout(5), rollout(5), rollout(6)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.allclose(a[0], c[0])
    assert env.sumo_seed is not None


def test_start_clearance_keeps_traffic_away_from_the_cars(env: SumoLaneChangeEnv) -> None:
    for seed in range(6):
        env.reset(seed=seed)
        cars, t = env.cars[0], env.traffic.state
        for i in range(2):
            ahead = t[:, X] - cars[i, X]
            same_band = np.abs(t[:, Y] - cars[i, Y]) < 0.15 + 0.5 + env.traffic.half_width
            close = (
                same_band
                & (ahead > -(0.3 + 0.5 + 4.0 + env.traffic.half_length))
                & (ahead < 0.3 + 0.5 + env.traffic.half_length)
            )
            assert not close.any(), (seed, i, t[close])


def test_traffic_reacts_to_the_learned_cars(env: SumoLaneChangeEnv) -> None:
    """Two cars parked on the road slow the traffic behind them: more delay than the same
    episode's traffic without them."""
    seed, steps = 21, 150
    env.reset(seed=seed)
    for _ in range(steps):
        env.step({a: np.array([0.0, 0.0]) for a in env.agents})
        assert env.agents, "parked cars should not break"
    with_cars = dict(env.traffic_stats)
    without = env.traffic_baseline(seed, steps)
    assert without["steps"] == with_cars["steps"] == steps
    assert with_cars["delay_s"] > without["delay_s"] + 5.0, (with_cars, without)
    mean_with = with_cars["speed_sum_mps"] / with_cars["vehicle_steps"]
    mean_without = without["speed_sum_mps"] / without["vehicle_steps"]
    assert mean_with < mean_without
    assert env.agents == []
    with pytest.raises(RuntimeError, match="call reset"):
        env.step({})


def test_traffic_collision_breaks_the_car_and_removes_it(
    env: SumoLaneChangeEnv, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A traffic vehicle that SUMO reports on top of the bottom car is the world's
    entity collision: kind "traffic", the road-edge penalty, the car leaves SUMO."""
    env.reset(seed=3)
    provider = env.provider
    pull = provider._pull_traffic

    def pull_and_add_one_on_the_bottom_car(api: object) -> None:
        pull(api)
        snap = provider.traffic
        snap.ids = [*snap.ids, "ghost"]
        snap.state = np.concatenate([snap.state, env.cars[0, :1]])
        snap.half_length = np.append(snap.half_length, 0.6)
        snap.half_width = np.append(snap.half_width, 0.25)
        snap.radius = np.hypot(snap.half_length, snap.half_width)

    monkeypatch.setattr(provider, "_pull_traffic", pull_and_add_one_on_the_bottom_car)
    _, rewards, terminated, _, infos = env.step(cruise(env, 0.0))
    monkeypatch.undo()
    assert terminated == {"bottom": True, "top": False}
    assert infos["bottom"]["collision"] == "traffic" and infos["bottom"]["broken"]
    assert rewards["bottom"] == pytest.approx(-3.0)  # collision_penalty x scale
    assert env.agents == ["top"]
    assert list(env.in_sumo) == [False, True]
    assert "learned.bottom" not in env.simulation.api.vehicle.getIDList()


def test_traffic_box_test_uses_each_vehicle_size(env: SumoLaneChangeEnv) -> None:
    """The world's agent-versus-entity test with the SUMO cars' boxes and a 4.5 m x 1.8 m
    vehicle (1.286 x 0.514 units) just behind, then turned across the lane."""
    env.reset(seed=3)
    car = env.cars[:, :1]
    moving = np.ones((1, 1), dtype=bool)
    shape = env.lane.shape
    vehicle = np.zeros((1, 1, 5))
    half_length, half_width, mask = np.array([[0.643]]), np.array([[0.257]]), np.ones((1, 1), dtype=bool)

    def hits() -> bool:
        return bool(entity_hits(car, moving, shape, vehicle, half_length, half_width, mask)[0, 0])

    gap = 0.05
    vehicle[0, 0, Y] = car[0, 0, Y]
    for g, expected in ((gap, False), (-gap, True)):
        vehicle[0, 0, X] = car[0, 0, X] - 0.3 - 0.643 - g
        assert hits() == expected
    vehicle[0, 0, HEADING] = np.pi / 2  # turned across the lane: now 0.257 long in x
    vehicle[0, 0, X] = car[0, 0, X] - 0.3 - 0.257 - gap
    assert not hits()
    vehicle[0, 0, X] += 2 * gap
    assert hits()
    mask[:] = False
    assert not hits()


def test_actions_are_checked(env: SumoLaneChangeEnv) -> None:
    env.reset(seed=0)
    with pytest.raises(ValueError, match="missing actions for agents"):
        env.step({"bottom": np.zeros(2)})
    with pytest.raises(ValueError, match="not in play"):
        env.step({"bottom": np.zeros(2), "top": np.zeros(2), "ghost": np.zeros(2)})
    with pytest.raises(ValueError, match="shape"):
        env.step({"bottom": np.zeros(3), "top": np.zeros(2)})
    with pytest.raises(ValueError, match="finite"):
        env.step({"bottom": np.array([np.nan, 0.0]), "top": np.zeros(2)})


def test_observing_traffic_puts_the_nearest_vehicles_in_the_others_part(
    env: SumoLaneChangeEnv, cache_dir: Path
) -> None:
    env.close()  # one libsumo simulation per process
    seeing = sumo_scenarios.parallel_env(
        "C2", "heavy", cache_dir=str(cache_dir), traffic_config={"observe": True}, num_observed_others=3,
        noise={"own_observation": 0.0, "others_observation": 0.0},
    )  # fmt: skip
    try:
        layout = ObservationLayout(3)
        obs, _ = seeing.reset(seed=4)
        for _ in range(30):
            obs, *_ = seeing.step(cruise(seeing))
        assert obs["bottom"].shape == (layout.size,)
        everyone = np.concatenate([seeing.cars[0], seeing.traffic.state])
        me = everyone[0]
        distance = np.hypot(everyone[1:, X] - me[X], everyone[1:, Y] - me[Y])
        nearest = 1 + np.sort(np.argsort(distance, kind="stable")[:3])  # listed in index order
        others = obs["bottom"][layout.others].reshape(3, OTHER_DIM)
        np.testing.assert_allclose(others[:, 0], everyone[nearest, X] - me[X], atol=1e-5)
        np.testing.assert_allclose(others[:, 1], everyone[nearest, Y] - me[Y], atol=1e-5)
        np.testing.assert_allclose(others[:, 2], everyone[nearest, V], atol=1e-5)
        np.testing.assert_array_equal(others[:, 6], 1.0)
        assert seeing.observation_space("bottom").contains(obs["bottom"])
    finally:
        seeing.close()
