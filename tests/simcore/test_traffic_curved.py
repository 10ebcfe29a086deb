"""The batched background traffic on a curved road (simcore.traffic with TrafficConfig.curvature):
vehicles on their lanes' centre lines heading along the road, no overlaps, the straight road's
real speeds and densities in every lane, lane changes at the same road s, a learned car on the
arc as a leader, a lane drop on the arc, and the named errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import lanechange
from lanechange.scenario import LaneChangeConfig, level_traffic_config
from simcore.config import from_dict
from simcore.entities import EntityBatch
from simcore.geometry import boxes_overlap
from simcore.kinematics import HEADING, STATE_DIM, V, X, Y
from simcore.traffic import BatchedTraffic, TrafficConfig, TrafficConfigError, VehicleClass

ARC = 12.0  # the C2-fixed course: s in [0, 12], with 20 units of approach and 8 of exit
CAR = VehicleClass()
PARKED = VehicleClass(name="parked", max_speed=1e-6, accel=1e-9, politeness=0.0)


def level_config(curvature: float, level: str) -> TrafficConfig:
    config = from_dict(LaneChangeConfig, {"variant": "C2-fixed", "traffic": level, "curvature": curvature})
    traffic = level_traffic_config(config)
    assert traffic is not None
    return traffic


def standalone(
    config: TrafficConfig, envs: int = 1, seed: int = 0, starts: np.ndarray | None = None
) -> tuple[BatchedTraffic, EntityBatch]:
    """A provider reset for ``envs`` envs with the two learned cars at ``starts`` (default: far off the road)."""
    provider = BatchedTraffic(config, 0.3, 0.15, seed=seed)
    out = EntityBatch(envs, provider.capacity)
    provider.reset(cars_away(envs)[0] if starts is None else starts, np.zeros((envs, 2, 2)), np.arange(envs), out)
    return provider, out


def cars_away(envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
    state = np.zeros((envs, 2, STATE_DIM))
    state[..., Y] = -100.0
    return state, np.zeros((envs, 2), dtype=bool)


def road_s(provider: BatchedTraffic) -> np.ndarray:
    """Each slot's road s, from its lane length."""
    return provider.frame.road_position(provider.lane, provider.x)


def check_on_lanes(provider: BatchedTraffic, out: EntityBatch) -> None:
    """Every vehicle's world centre on its lane's centre line, heading along the road, and no
    two vehicles of a lane overlapping (world boxes)."""
    c, frame = provider.config, provider.frame
    mask = out.mask
    radius, arc = 1.0 / c.curvature, c.arc_length
    s = road_s(provider)[mask]
    d = frame.lane_centre(provider.lane[mask])
    x, y, heading = out.state[..., X][mask], out.state[..., Y][mask], out.state[..., HEADING][mask]
    on_arc, before, past = (s >= 0.0) & (s <= arc), s < 0.0, s > arc
    np.testing.assert_allclose(np.hypot(x, y - radius)[on_arc], np.abs(radius - d[on_arc]), rtol=0, atol=1e-9)
    np.testing.assert_allclose(heading[on_arc], s[on_arc] * c.curvature, rtol=0, atol=1e-12)
    np.testing.assert_allclose(y[before], d[before], rtol=0, atol=1e-9)
    assert np.all(heading[before] == 0.0)
    end = c.curvature * arc
    ex, ey = radius * np.sin(end), radius * (1.0 - np.cos(end))  # the bottom edge's end
    across = (y[past] - ey) * np.cos(end) - (x[past] - ex) * np.sin(end)  # off the end tangent line
    np.testing.assert_allclose(across, d[past], rtol=0, atol=1e-9)
    np.testing.assert_allclose(heading[past], end, rtol=0, atol=1e-12)
    # no overlap between two vehicles of one lane (all pairs of slots of an env)
    st, hl, hw = out.state, out.half_length, out.half_width
    same = (provider.lane[:, :, None] == provider.lane[:, None, :]) & mask[:, :, None] & mask[:, None, :]
    same &= ~np.eye(mask.shape[1], dtype=bool)
    hit = boxes_overlap(st[:, :, None, X], st[:, :, None, Y], st[:, :, None, HEADING],
                        st[:, None, :, X], st[:, None, :, Y], st[:, None, :, HEADING],
                        hl[:, :, None], hw[:, :, None], hl[:, None, :], hw[:, None, :])  # fmt: skip
    assert not (hit & same).any()


@pytest.mark.parametrize("level", ["medium", "heavy"])
@pytest.mark.parametrize("curvature", [0.08, -0.08])
def test_vehicles_stay_on_their_lane_centres_head_along_the_road_and_never_overlap(
    curvature: float, level: str
) -> None:
    provider, out = standalone(level_config(curvature, level), envs=32)
    state, moving = cars_away(32)
    check_on_lanes(provider, out)
    for _ in range(300):
        provider.step(state, moving, out)
        check_on_lanes(provider, out)
    stats = provider.stats
    assert stats["entered"] > 500 and stats["exited"] > 500 and stats["lane_changes"] > 100


def lane_statistics(config: TrafficConfig, envs: int = 32, steps: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """Per lane: vehicles per unit of the lane's own length, and the mean real speed (the world
    centre's displacement per step, over the vehicles in the lane before and after it), over
    ``steps`` steps."""
    provider, out = standalone(config, envs=envs)
    state, moving = cars_away(envs)
    count, moved, speed = np.zeros(config.lanes), np.zeros(config.lanes), np.zeros(config.lanes)
    for _ in range(steps):
        lane, mask, centre = provider.lane.copy(), out.mask.copy(), out.state[..., [X, Y]].copy()
        provider.step(state, moving, out)
        step = np.hypot(*(out.state[..., [X, Y]] - centre).transpose(2, 0, 1)) / config.dt
        stayed = mask & out.mask & (provider.lane == lane) & (step < 5.0)  # not a slot reused by an arrival
        np.testing.assert_allclose(step[stayed], out.state[..., V][stayed], rtol=1e-3)  # V is the real speed
        for k in range(config.lanes):
            count[k] += np.count_nonzero(out.mask & (provider.lane == k))
            moved[k] += np.count_nonzero(stayed & (lane == k))
            speed[k] += step[stayed & (lane == k)].sum()
    return count / (steps * envs * np.array(config.lane_lengths)), speed / moved


@pytest.mark.parametrize("curvature", [0.08, -0.08])
def test_every_lane_has_the_straight_roads_real_density_and_speed(curvature: float) -> None:
    # the lanes' g = 1 - curvature d_k run from 0.72 to 1.28: unscaled, the inner lanes would be
    # slowed (real speed g v) and crowded (the straight road's count on a shorter lane)
    straight_density, straight_speed = lane_statistics(level_config(0.0, "medium"))
    density, speed = lane_statistics(level_config(curvature, "medium"))
    np.testing.assert_allclose(density, straight_density, rtol=0.1)
    np.testing.assert_allclose(speed, straight_speed, rtol=0.03)
    g = 1.0 - curvature * (np.arange(4) + 0.5)
    np.testing.assert_allclose(level_config(curvature, "medium").lane_lengths, 40.0 + (g - 1.0) * ARC, rtol=1e-15)


def test_lane_changes_keep_the_road_s() -> None:
    config = level_config(0.08, "heavy")
    provider, out = standalone(config, envs=32)
    state, moving = cars_away(32)
    changes = on_arc = 0
    for _ in range(300):
        before_lane, before_s, before_mask = provider.lane.copy(), road_s(provider), out.mask.copy()
        provider.step(state, moving, out)
        changed = before_mask & out.mask & (provider.lane != before_lane) & (before_s < config.road_end - 1.0)
        # where it was this step, in the new lane: back by this step's travel
        back = provider.frame.road_position(provider.lane, provider.x - provider.v * config.dt)
        np.testing.assert_allclose(back[changed], before_s[changed], rtol=0, atol=1e-9)
        changes += int(changed.sum())
        on_arc += int((changed & (before_s > 0.0) & (before_s < ARC)).sum())
    assert changes > 100 and on_arc > 20


def test_a_learned_car_standing_on_the_arc_is_a_leader() -> None:
    config = TrafficConfig(lanes=2, road_start=-20.0, road_end=20.0, curvature=0.1, arc_length=ARC,
                           density=(0.1,), inflow=(0.5,), lane_change=False)  # fmt: skip
    envs = 8
    frame = config.frame
    state, moving = cars_away(envs)
    car_s = 6.0  # on the arc, in the inner lane (1): g = 0.85
    state[:, 0, X], state[:, 0, Y], state[:, 0, HEADING] = frame.to_world(np.array(car_s), frame.lane_centre(1))
    moving[:, 0] = True
    provider, out = standalone(config, envs=envs, starts=state)  # the start clearance keeps its place free
    car_front = frame.lane_position(np.array(1), np.array(car_s)) + provider.agent_half_length
    for _ in range(600):
        provider.step(state, moving, out)
        behind = out.mask & (provider.lane == 1) & (road_s(provider) < car_s)
        # bumper to bumper along the lane, and the world boxes: nothing reaches the car
        assert np.all((car_front - 2 * provider.agent_half_length - provider.x - provider.hl)[behind] > 0.0)
        hit = boxes_overlap(state[:, :1, X], state[:, :1, Y], state[:, :1, HEADING],
                            out.state[..., X], out.state[..., Y], out.state[..., HEADING],
                            provider.agent_half_length, provider.agent_half_width,
                            out.half_length, out.half_width)  # fmt: skip
        assert not (hit & out.mask).any()
    queue = out.mask & (provider.lane == 1)
    assert not (queue & (road_s(provider) > car_s)).any()  # nothing passed it
    nearest = np.where(queue, provider.x, -np.inf).argmax(axis=1)
    assert np.all(provider.v[np.arange(envs), nearest] < 1e-3)  # the queue behind it stands
    assert provider.stats["exited"] > 20  # lane 0 flows on


def test_a_lane_ending_on_the_arc_stops_its_vehicles_at_the_end_and_keeps_its_start_population_out() -> None:
    end_s = 6.0  # lane 1 (inner) ends half way round the arc
    config = TrafficConfig(lanes=2, road_start=-20.0, road_end=20.0, curvature=0.1, arc_length=ARC,
                           vehicle_types=(CAR, PARKED), capacity=30, lane_change_interval=0.1,
                           narrowings=((end_s, np.inf, 1),))  # fmt: skip
    provider, out = standalone(config)
    frame = provider.frame
    provider.place(out, 0, np.arange(-19.0, 20.0, 1.6), 0, speed=0.0, kind=1)  # lane 0: a parked column
    (car,) = provider.place(out, 0, [-10.0], [1], speed=[1.5])
    state, moving = cars_away()
    end = float(frame.lane_position(np.array(1), np.array(end_s)))
    for _ in range(600):
        provider.step(state, moving, out)
        assert provider.lane[0, car] == 1 and provider.x[0, car] + provider.hl[0, car] < end
    assert out.state[0, car, V] < 1e-3 and end - (provider.x[0, car] + provider.hl[0, car]) < 2.0 * CAR.min_gap
    s, d = frame.to_road(out.state[0, car, X], out.state[0, car, Y])
    assert 0.0 < s < end_s and d == pytest.approx(1.5, abs=1e-9)  # standing on the arc, in its lane
    # a start population and an inflow keep off the closed stretch, in the lane's own length
    busy = dataclasses.replace(config, vehicle_types=(CAR,), capacity=None, density=(0.15,), inflow=(0.5,))
    provider, out = standalone(busy, envs=16, seed=1)
    state, moving = cars_away(16)
    for _ in range(300):
        assert not (out.mask & (provider.lane == 1) & (provider.x + provider.hl > end)).any()
        provider.step(state, moving, out)
    assert provider.stats["lane_changes"] > 0 and provider.stats["exited"] > 0


@pytest.mark.parametrize("rule", ["footprint", "centre"])
def test_a_car_across_a_lane_line_on_the_arc_leads_in_both_lanes_with_footprint_lanes(rule: str) -> None:
    # centre in lane 1, 0.05 above the lane line, heading along the road: its half width 0.15
    # reaches into lane 0, where a follower stops behind it only with footprint lanes
    config = TrafficConfig(lanes=2, road_start=-20.0, road_end=60.0, curvature=0.2, arc_length=ARC,
                           vehicle_types=(CAR,), capacity=2, lane_change=False, learned_car_lanes=rule)  # fmt: skip
    provider, out = standalone(config)
    provider.place(out, 0, [-15.0], [0], speed=[1.0])
    state, moving = cars_away()
    state[0, 0, X], state[0, 0, Y], state[0, 0, HEADING] = config.frame.to_world(np.array(8.0), np.array(1.05))
    moving[0, 0] = True
    for _ in range(1500):
        provider.step(state, moving, out)
    if rule == "footprint":  # stopped before the car's rear, in lane 0's own length
        rear = provider.frame.lane_position(np.array(0), np.array(8.0)) - provider.agent_half_length
        front = provider.x[0, 0] + provider.hl[0, 0]
        assert provider.v[0, 0] < 1e-3 and 0.0 < rear - front < 2.0 * CAR.min_gap  # drove up to it
    else:
        assert road_s(provider)[0, 0] > 30.0  # drove on past it


@pytest.mark.parametrize("curvature", [0.1, -0.1])
def test_the_curved_merge_keeps_its_traffic_off_the_ended_lane(curvature: float) -> None:
    env = lanechange.batched_env("merge", 32, seed=2, traffic="medium", curvature=curvature)
    env.reset(seed=2)
    traffic = env.provider
    assert isinstance(traffic, BatchedTraffic) and traffic.config.narrowings == ((6.0, np.inf, 3),)
    end = traffic.frame.lane_position(np.array(3), np.array(6.0))  # the top lane's end, in its own length
    ended = 0
    for _ in range(400):
        env.step(np.zeros((32, env.num_agents, 2)))
        top = env.entities.mask & (traffic.lane == 3)
        assert not (top & (traffic.x + traffic.hl > end)).any()
        ended += np.count_nonzero(top)
        check_on_lanes(traffic, env.entities)
    assert ended > 0 and traffic.stats["lane_changes"] > 0 and traffic.stats["exited"] > 0


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"curvature": float("nan")}, "'TrafficConfig.curvature' = nan must be a finite number"),
        ({"curvature": 0.2, "arc_length": 10.0}, "'TrafficConfig.curvature' = 0.2 is too sharp for a road 4 wide; "
                                                 "allowed |curvature| <= 0.5 / road width = 0.125"),
        ({"curvature": 0.1, "arc_length": 40.0}, "'TrafficConfig.curvature' = 0.1 bends the road through 4 rad; "
                                                 "allowed |curvature| <= pi / arc_length"),
        ({"arc_length": -1.0}, "'TrafficConfig.arc_length' = -1.0"),
    ],
)  # fmt: skip
def test_bad_curvatures_are_named_errors(changes: dict[str, float], message: str) -> None:
    with pytest.raises(TrafficConfigError) as caught:
        TrafficConfig(**changes)  # type: ignore[arg-type]
    assert message in str(caught.value)


def test_the_curved_lanechange_env_runs_with_traffic_and_its_state_restores() -> None:
    env = lanechange.batched_env("C2-fixed", 16, seed=2, traffic="medium", curvature=0.08)
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(50):
        obs, reward, *_ = env.step(rng.uniform(-1, 1, (16, env.num_agents, 2)))
    assert np.isfinite(obs).all() and np.isfinite(reward).all()
    provider = env.provider
    assert isinstance(provider, BatchedTraffic) and provider.config.curvature == 0.08
    check_on_lanes(provider, env.entities)
    saved = env.get_state()
    actions = rng.uniform(-1, 1, (20, 16, env.num_agents, 2))
    first = [env.step(a)[0].copy() for a in actions]
    env.set_state(saved)
    again = [env.step(a)[0].copy() for a in actions]
    np.testing.assert_array_equal(np.stack(first), np.stack(again))
