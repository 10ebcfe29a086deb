"""The batched background traffic (simcore.traffic): IDM, learned cars as leaders, MOBIL,
entry and exit at the level's density, seeding, the named errors, and seeing traffic
within the visibility radius."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from simcore.batched_env import BatchedMultiAgentEnv
from simcore.entities import EntityBatch, EntityError
from simcore.kinematics import STATE_DIM, V, X, Y
from simcore.observation import OTHER_DIM, ObservationLayout
from simcore.rules import NoiseConfig
from simcore.traffic import BatchedTraffic, TrafficConfig, TrafficConfigError, VehicleClass
from tests.simcore.conftest import toy_scenario

CAR = VehicleClass()
PARKED = VehicleClass(name="parked", max_speed=1e-6, accel=1e-9, politeness=0.0)  # stands still, stays in lane


def standalone(
    config: TrafficConfig, envs: int = 1, agents: int = 2, seed: int = 0
) -> tuple[BatchedTraffic, EntityBatch]:
    """A provider reset for ``envs`` envs with the learned cars far off the road."""
    provider = BatchedTraffic(config, 0.3, 0.15, seed=seed)
    out = EntityBatch(envs, provider.capacity)
    starts = np.zeros((envs, agents, STATE_DIM))
    starts[..., Y] = -100.0
    provider.reset(starts, np.zeros((envs, agents, 2)), np.arange(envs), out)
    return provider, out


def cars_away(envs: int = 1, agents: int = 2) -> tuple[np.ndarray, np.ndarray]:
    state = np.zeros((envs, agents, STATE_DIM))
    state[..., Y] = -100.0
    return state, np.zeros((envs, agents), dtype=bool)


def one_lane(**changes: object) -> TrafficConfig:
    base = {"lanes": 1, "road_start": 0.0, "road_end": 1000.0, "vehicle_types": (CAR, PARKED), "capacity": 4}
    return TrafficConfig(**{**base, **changes})  # type: ignore[arg-type]


def test_idm_stops_behind_a_stopped_leader_without_collision() -> None:
    provider, out = standalone(one_lane())
    provider.place(out, 0, [60.0], [0], speed=[0.0], kind=1)  # parked leader
    provider.place(out, 0, [5.0], [0], speed=[CAR.max_speed * 0.5])
    state, moving = cars_away()
    smallest = np.inf
    for _ in range(1500):
        provider.step(state, moving, out)
        lead, follow = out.state[0, 0], out.state[0, 1]
        gap = lead[X] - follow[X] - out.half_length[0, 0] - out.half_length[0, 1]
        smallest = min(smallest, gap)
    assert out.state[0, 1, V] < 1e-3
    assert 0.5 * CAR.min_gap < smallest <= gap < 2.0 * CAR.min_gap


def test_free_road_speed_tends_to_the_desired_speed() -> None:
    provider, out = standalone(one_lane(speed_limit=10.0))
    provider.place(out, 0, [1.0], [0], speed=[0.0])
    state, moving = cars_away()
    for _ in range(600):
        provider.step(state, moving, out)
    v0 = min(CAR.max_speed, 10.0)
    assert out.state[0, 0, V] == pytest.approx(v0, rel=0.01)
    assert out.state[0, 0, V] <= v0


def test_a_learned_car_is_a_leader_in_the_lane_of_its_centre() -> None:
    config = one_lane(lanes=2, lane_change=False)
    provider, out = standalone(config)
    provider.place(out, 0, [5.0, 5.0], [0, 1], speed=[1.0, 1.0])
    state, moving = cars_away()
    state[0, 0, [X, Y]] = (40.0, 0.4)  # stopped, centre in lane 0
    moving[0, 0] = True
    state[0, 1, [X, Y]] = (40.0, 1.6)  # in lane 1 but not moving (finished): ignored
    for _ in range(1500):
        provider.step(state, moving, out)
    behind_car = out.state[0, 0]
    assert behind_car[V] < 1e-3 and behind_car[X] < 40.0 - 0.3
    assert out.state[0, 1, X] > 100.0  # the lane-1 vehicle drove past the finished car


@pytest.mark.parametrize("rule", ["footprint", "centre"])
def test_a_car_half_way_across_leads_in_both_lanes_with_footprint_lanes(rule: str) -> None:
    """A stopped car whose centre is in lane 1 but whose footprint reaches 0.1 into lane 0:
    with footprint lanes the lane-0 follower stops behind it; with centre lanes it drives on
    (into it: the traffic does not test collisions, the world does)."""
    provider, out = standalone(one_lane(lanes=2, lane_change=False, learned_car_lanes=rule))
    provider.place(out, 0, [5.0], [0], speed=[1.0])
    state, moving = cars_away()
    state[0, 0, [X, Y]] = (40.0, 1.05)  # half-width 0.15 at heading 0: reaches down to y = 0.9
    moving[0, 0] = True
    for _ in range(1500):
        provider.step(state, moving, out)
    follower = out.state[0, 0]
    if rule == "footprint":
        assert follower[V] < 1e-3 and follower[X] < 40.0 - 0.3
    else:
        assert follower[X] > 100.0
    # turned across the lane line, the same car reaches lane 0 from higher up (|sin h| of its length)
    provider, out = standalone(one_lane(lanes=2, lane_change=False, learned_car_lanes=rule))
    provider.place(out, 0, [5.0], [0], speed=[1.0])
    state[0, 0, [X, Y, 4]] = (40.0, 1.2, -0.9)  # reach 0.3 sin 0.9 + 0.15 cos 0.9 = 0.33
    for _ in range(1500):
        provider.step(state, moving, out)
    assert (out.state[0, 0, X] < 40.0) == (rule == "footprint")


def test_mobil_changes_lane_past_a_slow_leader_but_not_into_an_occupied_gap() -> None:
    config = one_lane(lanes=2, capacity=6, lane_change_interval=0.1)
    provider, out = standalone(config)
    provider.place(out, 0, [20.0], [0], speed=[0.0], kind=1)  # parked in lane 0
    (follower,) = provider.place(out, 0, [12.0], [0], speed=[1.0])
    state, moving = cars_away()
    for _ in range(30):
        provider.step(state, moving, out)
    assert provider.lane[0, follower] == 1 and out.state[0, follower, Y] == pytest.approx(1.5)
    # the same scene with lane 1 occupied beside the follower: it stays and stops
    provider, out = standalone(config)
    provider.place(out, 0, [20.0], [0], speed=[0.0], kind=1)
    (follower,) = provider.place(out, 0, [12.0], [0], speed=[1.0])
    # a column parked beside it, with gaps (1.21) shorter than a car (1.29): no room anywhere
    provider.place(out, 0, [12.5, 15.0, 17.5, 20.0], [1, 1, 1, 1], speed=0.0, kind=1)
    for _ in range(200):
        provider.step(state, moving, out)
        assert provider.lane[0, follower] == 0
    assert out.state[0, follower, V] < 1e-2


def test_a_vehicle_on_an_ending_lane_stops_before_its_end_when_it_cannot_merge() -> None:
    # lane 1 ends at x = 30; lane 0 beside it is a parked column with no room: it waits at the end
    config = one_lane(lanes=2, capacity=20, lane_change_interval=0.1, narrowings=((30.0, 1000.0, 1),))
    provider, out = standalone(config)
    provider.place(out, 0, np.arange(0.0, 45.0, 2.5), 0, speed=0.0, kind=1)
    (car,) = provider.place(out, 0, [10.0], [1], speed=[1.5])
    state, moving = cars_away()
    front = []
    for _ in range(600):
        provider.step(state, moving, out)
        front.append(out.state[0, car, X] + out.half_length[0, car])
        assert provider.lane[0, car] == 1
    assert max(front) < 30.0 and out.state[0, car, V] < 1e-3
    assert 30.0 - front[-1] < 2.0 * CAR.min_gap  # it drove up to the end, as behind a standing leader


def test_a_vehicle_on_an_ending_lane_merges_before_its_end() -> None:
    config = one_lane(lanes=2, capacity=4, lane_change_interval=0.1, narrowings=((30.0, 1000.0, 1),))
    provider, out = standalone(config)
    (car,) = provider.place(out, 0, [10.0], [1], speed=[1.5])
    state, moving = cars_away()
    lanes, xs = [], []
    for _ in range(600):
        provider.step(state, moving, out)
        lanes.append(int(provider.lane[0, car]))
        xs.append(float(out.state[0, car, X]))
    merged = lanes.index(0)
    assert xs[merged] + out.half_length[0, car] < 30.0  # over before the end
    assert set(lanes[merged:]) == {0} and xs[-1] > 100.0  # and on, past the drop
    assert provider.stats["lane_changes"] == 1


def _drop_road_run(**changes: object) -> tuple[int, int, int]:
    """Two lanes, the top one ending at x = 30, traffic in both (16 envs, 400 steps): the
    vehicle-steps on the ending lane within 5 units of its end, those farther up, and the
    changes from the kept lane into the ending one before its end."""
    config = TrafficConfig(lanes=2, road_start=-20.0, road_end=60.0, density=(0.12,), inflow=(0.25,),
                           narrowings=((30.0, math.inf, 1),), **changes)  # type: ignore[arg-type]
    provider, out = standalone(config, envs=16, seed=5)
    state, moving = cars_away(16)
    near = far = entered = 0
    for _ in range(400):
        ending = out.mask & (provider.lane == 1)
        front = provider.x + provider.hl
        near += int(np.count_nonzero(ending & (front > 25.0)))
        far += int(np.count_nonzero(ending & (front <= 25.0)))
        kept = out.mask & (provider.lane == 0) & (front < 30.0)
        x_before = provider.x.copy()
        provider.step(state, moving, out)
        same = out.mask & (provider.x > x_before)  # the same vehicle in the slot (a new one starts behind)
        entered += int(np.count_nonzero(kept & same & (provider.lane == 1)))
    return near, far, entered


def test_strategic_changes_empty_an_ending_lane_early_and_keep_vehicles_off_it() -> None:
    near, far, entered = _drop_road_run()
    plain_near, plain_far, plain_entered = _drop_road_run(strategic_bias=0.0)
    _, late_far, late_entered = _drop_road_run(strategic_lookahead=5.0)
    assert entered == 0 and plain_entered > 0  # MOBIL alone moves vehicles onto the ending lane
    assert far < 0.8 * plain_far and near <= plain_near  # they leave it early, as SUMO's strategic changes
    assert late_far > 1.2 * far and late_entered > 0  # with a short lookahead, only near its end


def test_nothing_changes_into_nor_starts_on_nor_enters_a_closed_lane() -> None:
    # lane 1 is closed over [20, 60): a vehicle behind a parked one in lane 0 beside it does not change
    config = one_lane(lanes=2, capacity=6, lane_change_interval=0.1, narrowings=((20.0, 60.0, 1),))
    provider, out = standalone(config)
    provider.place(out, 0, [40.0], [0], speed=[0.0], kind=1)
    (follower,) = provider.place(out, 0, [30.0], [0], speed=[1.0])
    state, moving = cars_away()
    for _ in range(300):
        provider.step(state, moving, out)
        assert provider.lane[0, follower] == 0
    with pytest.raises(EntityError, match="lane 1 is closed at x = 25"):
        provider.place(out, 0, [25.0], [1])
    # a start population and an inflow: the closed stretch stays empty, a lane closed at the start gets no inflow
    busy = TrafficConfig(lanes=3, road_start=-20.0, road_end=40.0, density=(0.2,), inflow=(0.4,),
                         narrowings=((-math.inf, 10.0, 1), (25.0, math.inf, 2)))
    provider, out = standalone(busy, envs=16, seed=3)
    state, moving = cars_away(16)
    counts = np.zeros(3)
    for _ in range(400):
        present = out.mask
        x, hl, lane = provider.x, provider.hl, provider.lane
        assert not (present & (lane >= 1) & (x - hl < 10.0)).any()  # lanes 1, 2 closed up to x = 10
        assert not (present & (lane == 2) & (x + hl > 25.0)).any()  # lane 2 closed from x = 25
        counts += [np.count_nonzero(present & (lane == k)) for k in range(3)]
        provider.step(state, moving, out)
    assert counts.min() > 0  # every lane has traffic where it is open
    assert provider.stats["exited"] > 0


@pytest.mark.parametrize("bad", [((10.0, 5.0, 1),), ((0.0, 10.0, 2),), ((0.0, 10.0, 0),), ((0.0, 10.0),)])
def test_bad_narrowings_are_named_errors(bad: tuple) -> None:
    message = r"'TrafficConfig.narrowings\[0\]' = .* open_lanes an integer in \[1, 1\]"
    with pytest.raises(TrafficConfigError, match=message):
        TrafficConfig(lanes=2, narrowings=bad)


def test_vehicles_enter_and_leave_and_the_density_stays_near_the_levels() -> None:
    density = 36.0 * 3.5 / 1000.0  # 36 vehicles per km and lane, in vehicles per unit (3.5 m)
    config = TrafficConfig(
        vehicle_types=(dataclasses.replace(CAR, speed_dev=0.0),), density=(density,), inflow=(density * 2.0,)
    )
    provider, out = standalone(config, envs=64)
    state, moving = cars_away(64)
    counts = []
    for _ in range(600):
        provider.step(state, moving, out)
        counts.append(out.mask.sum(axis=1).mean())
        assert np.all(out.state[..., X][out.mask] - out.half_length[out.mask] <= config.road_end)
    assert provider.stats["entered"] > 100 and provider.stats["exited"] > 100
    expected = density * config.road_length * config.lanes
    assert np.mean(counts[300:]) == pytest.approx(expected, rel=0.15)
    assert out.mask.sum(axis=1).max() <= provider.capacity


def test_seeding_is_reproducible() -> None:
    density = 0.12
    config = TrafficConfig(vehicle_types=(CAR, VehicleClass(name="van", share=0.3, length=1.7)),
                           density=(density,), inflow=(0.2,))  # fmt: skip

    def run(seed: int) -> np.ndarray:
        world = BatchedMultiAgentEnv(toy_like(), 8, seed=seed, entities=BatchedTraffic(config, 0.3, 0.15))
        world.reset()
        for _ in range(40):
            world.step(np.zeros((8, 2, 2)))
        return np.concatenate([world.entities.state[world.entities.mask].ravel(), world.obs.ravel()])

    assert np.array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


def test_what_an_empty_slot_holds_changes_nothing() -> None:
    """The compiled step skips empty slots (they lead and follow no one and are rewritten when
    reused): garbage written into them every step leaves every observable array the same."""
    import lanechange

    def run(poison: bool) -> list[np.ndarray]:
        world = lanechange.batched_env("C2", 8, seed=5, traffic="medium", observe_traffic=True, num_observed_others=4,
                                       observation_radius=4.0)  # fmt: skip
        world.reset()
        provider = world.provider
        assert isinstance(provider, BatchedTraffic)
        rng = np.random.default_rng(0)
        actions = rng.uniform(-1.0, 1.0, (120, 8, 2, 2))
        seen = []
        for a in actions:
            if poison:
                empty = ~world.entities.mask
                provider.x[empty] = rng.uniform(-1e3, 1e3, int(empty.sum()))
                provider.v[empty] = rng.uniform(0.0, 1e3, int(empty.sum()))
            obs, reward, terminated, truncated, _ = world.step(a)
            mask = world.entities.mask
            seen += [obs.copy(), reward.copy(), terminated.copy(), truncated.copy(), mask.copy(),
                     world.entities.state[mask].copy()]  # fmt: skip
        assert provider.stats["exited"] > 0 and provider.stats["lane_changes"] > 0  # slots were emptied and reused
        return seen

    for clean, poisoned in zip(run(False), run(True), strict=True):
        np.testing.assert_array_equal(clean, poisoned)


def toy_like(**changes: object):  # type: ignore[no-untyped-def]
    """The toy scenario of two agents (y = 2 and y = 0) without noise."""
    return dataclasses.replace(toy_scenario(2, noise=NoiseConfig(0.0, 0.0, 0.0), max_steps=1000), **changes)


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: TrafficConfig(density=(-0.1,)), "TrafficConfig.density"),
        (lambda: VehicleClass(max_speed=-1.0), "VehicleClass.max_speed"),
        (lambda: TrafficConfig(speed_limit=-2.0), "TrafficConfig.speed_limit"),
        (lambda: TrafficConfig(density=(0.6,)), "TrafficConfig.density"),  # > 1 / (length + min_gap)
        (lambda: TrafficConfig(density=(0.1,), capacity=3), "TrafficConfig.capacity"),
        (lambda: TrafficConfig(density=(0.1, 0.2)), "TrafficConfig.density"),
    ],
)
def test_bad_parameters_are_named_errors(build, field: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(TrafficConfigError, match=field.replace(".", r"\.") + r".*allowed|" + field.replace(".", r"\.")):
        build()


def test_too_many_vehicles_names_the_allowed_density() -> None:
    spacing = CAR.length + CAR.min_gap
    with pytest.raises(TrafficConfigError, match=rf"allowed \[0, {1.0 / spacing:.4g}"):
        TrafficConfig(density=(0.6,))
    with pytest.raises(TrafficConfigError, match=r"capacity' = 3 is too small .* allowed \[16, inf\)"):
        TrafficConfig(density=(0.1,), capacity=3)


def test_k_larger_than_the_capacity_is_a_named_error() -> None:
    provider = BatchedTraffic(TrafficConfig(density=(0.1,)), 0.3, 0.15)
    with pytest.raises(ValueError, match=r"num_observed_others must be in \[0, 2[0-9]\]"):
        BatchedMultiAgentEnv(toy_like(num_observed_others=100), 1, entities=provider)


@pytest.mark.parametrize("radius", [None, 3.0])
def test_the_k_nearest_see_a_vehicle_within_the_radius_but_not_beyond(radius: float | None) -> None:
    config = TrafficConfig(lanes=2, road_start=-5.0, road_end=5.0, vehicle_types=(PARKED,), capacity=4,
                           start_clearance=0.0, start_clearance_behind=0.0)  # fmt: skip
    scenario = toy_like(num_observed_others=3, observation_radius=radius)
    world = BatchedMultiAgentEnv(scenario, 1, seed=0, entities=BatchedTraffic(config, 0.3, 0.15))
    world.reset()
    x0 = world.state[0, 0, X]  # agent 0 drives along y = 2, agent 1 along y = 0 (about 2 away)
    world.provider.place(world.entities, 0, [x0 + 1.0, x0 + 4.0], [1, 1], speed=[0.0, 0.0])
    world.step(np.zeros((1, 2, 2)))
    me, cars = world.state[0, 0], world.entities.state[0]
    distances = np.hypot(cars[:2, X] - me[X], cars[:2, Y] - me[Y])
    assert distances[0] < 3.0 < distances[1]
    others = world.obs[0, 0, ObservationLayout(3).others].reshape(3, OTHER_DIM)
    seen = others[others[:, 6] == 1.0]
    offsets = {round(float(dx), 9) for dx in seen[:, 0]}
    other_agent, near, far = (round(float(x - me[X]), 9) for x in (world.state[0, 1, X], cars[0, X], cars[1, X]))
    if radius is None:  # K = 3: the other agent and both vehicles
        assert offsets == {other_agent, near, far}
    else:  # the far vehicle's slot is empty, as an absent agent's
        assert offsets == {other_agent, near}
        assert np.all(others[others[:, 6] == 0.0] == 0.0)


def test_fixed_agent_slots_keep_the_other_agent_first_and_list_vehicles_nearest_first() -> None:
    """agent_slots="fixed": slot 0 is the other agent even beyond the radius; then the
    vehicles within the radius, nearest first; a vehicle beyond it is absent."""
    config = TrafficConfig(lanes=2, road_start=-5.0, road_end=9.0, vehicle_types=(PARKED,), capacity=4,
                           start_clearance=0.0, start_clearance_behind=0.0)  # fmt: skip
    scenario = toy_like(num_observed_others=3, observation_radius=1.5, agent_slots="fixed")
    world = BatchedMultiAgentEnv(scenario, 1, seed=0, entities=BatchedTraffic(config, 0.3, 0.15))
    world.reset()
    me = world.state[0, 0]  # agent 0 drives along y = 2, agent 1 along y = 0: 2 away, beyond the radius
    x0 = float(me[X])
    world.provider.place(world.entities, 0, [x0 + 6.0, x0 + 1.0, x0 + 0.5], [1, 1, 1], speed=[0.0, 0.0, 0.0])
    world.step(np.zeros((1, 2, 2)))
    me, cars = world.state[0, 0], world.entities.state[0]
    others = world.obs[0, 0, ObservationLayout(3).others].reshape(3, OTHER_DIM)
    assert others[:, 6].tolist() == [1.0, 1.0, 1.0]
    assert others[0, 0] == pytest.approx(world.state[0, 1, X] - me[X])  # the other agent, 2 away
    assert others[1, 0] == pytest.approx(cars[2, X] - me[X])  # the nearest vehicle first
    assert others[2, 0] == pytest.approx(cars[1, X] - me[X])
    # shared slots: the other agent is beyond the radius, so it is not seen at all
    shared = BatchedMultiAgentEnv(dataclasses.replace(scenario, agent_slots="shared"), 1, seed=0,
                                  entities=BatchedTraffic(config, 0.3, 0.15))  # fmt: skip
    shared.reset()
    shared.provider.place(shared.entities, 0, [x0 + 6.0, x0 + 1.0, x0 + 0.5], [1, 1, 1], speed=[0.0, 0.0, 0.0])
    shared.step(np.zeros((1, 2, 2)))
    seen = shared.obs[0, 0, ObservationLayout(3).others].reshape(3, OTHER_DIM)
    assert seen[:, 6].sum() == 2.0 and not np.any(np.isclose(seen[:, 0], others[0, 0]))
    with pytest.raises(ValueError, match=r"num_observed_others must be at least 1 .*agent_slots='fixed', got 0"):
        BatchedMultiAgentEnv(dataclasses.replace(scenario, num_observed_others=0), 1,
                             entities=BatchedTraffic(config, 0.3, 0.15))  # fmt: skip
    with pytest.raises(ValueError, match=r"agent_slots must be one of \['shared', 'fixed'\], got 'both'"):
        BatchedMultiAgentEnv(dataclasses.replace(scenario, agent_slots="both"), 1)


def test_the_world_state_restores_the_traffic_exactly() -> None:
    config = TrafficConfig(vehicle_types=(CAR,), density=(0.12,), inflow=(0.3,))
    world = BatchedMultiAgentEnv(toy_like(), 4, seed=1, entities=BatchedTraffic(config, 0.3, 0.15))
    world.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, (30, 4, 2, 2))
    for step in actions[:10]:
        world.step(step)
    saved = world.get_state()
    runs = []
    for _ in range(2):
        world.set_state(saved)
        for step in actions[10:]:
            world.step(step)
        runs.append(np.concatenate([world.entities.state.ravel(), world.obs.ravel(), world.entities.mask.ravel()]))
    np.testing.assert_array_equal(runs[0], runs[1])
