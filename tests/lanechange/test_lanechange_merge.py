"""The merge (a lane drop) and the road segments it is made of.

PettingZoo's API and seed tests, Gymnasium's check_env on the solo views and the
highway-env id; the documented road (the top lane ends half way) and cars; the off-road
area is a collision exactly where the lane has ended; interaction is required (alone each
goal seeker arrives, together they mostly collide); the highway-env host draws the road
per segment and steps like the twin; the segment list's named errors.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import lanechange
from lanechange.highway_host import LaneChangeEnv
from lanechange.road import highway_lane_index
from lanechange.scenario import LaneChangeConfig
from lanechange.segments import RoadSegment, lanes_between, off_road_areas
from simcore.config import ConfigError, from_dict
from simcore.kinematics import HEADING, W, X, Y
from simcore.observation import ObservationLayout
from simcore.traffic import TrafficConfigError
from tests.lanechange.test_lanechange_ncars import _seek_episodes

DOCUMENTED = {"ramp": (3, 1), "main": (1, 2)}  # name: (start lane, goal lane), lanechange.scenario's list


def test_parallel_api_and_seed() -> None:
    env = lanechange.parallel_env("merge")
    parallel_api_test(env, num_cycles=200)
    assert env.possible_agents == list(DOCUMENTED)
    parallel_seed_test(lambda: lanechange.parallel_env("merge"), num_cycles=100)


def test_solo_views_and_the_highway_id_pass_check_env() -> None:
    for agent in DOCUMENTED:
        check_env(gymnasium.make("lanechange/merge-solo-v0", agent=agent).unwrapped, skip_render_check=True)
    env = gymnasium.make("lanechange/merge-v0")
    obs, _ = env.reset(seed=0)
    assert len(obs) == 2 and obs[0].shape == (ObservationLayout(1).size,)
    env.close()


def test_the_documented_road_cars_and_goals() -> None:
    sc = lanechange.make_scenario("merge")
    c = sc.config
    assert c.road_segments == (RoadSegment(6.0, 4), RoadSegment(6.0, 3)) and c.has_lane_drop
    assert sc.off_road == ((6.0, 12.0, 3.0, 4.0),)  # the dropped top lane, from the drop to the end
    assert sc.agent_names == tuple(DOCUMENTED)
    state, goals = sc.sample_starts(np.random.default_rng(0), 50)
    for i, (start, goal) in enumerate(DOCUMENTED.values()):
        np.testing.assert_allclose(state[:, i, Y], start + 0.5)
        np.testing.assert_allclose(goals[:, i, Y], goal + 0.5)
    # the solo stage draws goals on the three lanes open at the goal only
    np.testing.assert_allclose(sc.goal_set[:, Y], [0.5, 1.5, 2.5])
    # the ramp car crosses the main car's path: their lateral order swaps
    (ramp_start, ramp_goal), (main_start, main_goal) = DOCUMENTED.values()
    assert np.sign(ramp_start - main_start) == -np.sign(ramp_goal - main_goal)
    # one segment (every other variant) keeps the whole rectangle as course
    assert lanechange.make_scenario("C2-fixed").off_road == () == lanechange.make_scenario("C2").off_road


def _drive_straight(variant: str, steps: int = 200, **config: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every car keeps its start lane at full speed (:func:`_keep_lane`): the footprint's
    extents ``[before, after, N, 4]`` (xmax, ymax) of the step each car's episode ended on,
    and whether it ended on the course (environment) collision."""
    env = lanechange.batched_env(variant, 1, seed=0, **config)
    env.autoreset = False
    env.reset()
    shape = env.scenario.shape
    ends = np.full((2, env.num_agents, 2), np.nan)
    lane_y = env.state[0, :, Y].copy()
    for _ in range(steps):
        before, was_active = _extents(env.state[0], shape), env.active[0].copy()
        env.step(_keep_lane(env.state, lane_y))
        new = was_active & ~env.active[0]
        ends[0, new], ends[1, new] = before[new], _extents(env.state[0], shape)[new]
        if not env.active[0].any():
            break
    return ends[0], ends[1], env.broken_course[0].copy()


def _keep_lane(state: np.ndarray, lane_y: np.ndarray) -> np.ndarray:
    """Full throttle, steering back to the lane centre ``lane_y`` against the action noise."""
    w_target = np.clip(-2.0 * (state[..., Y] - lane_y) - 3.0 * state[..., HEADING], -1.0, 1.0)
    angular = np.clip((w_target - state[..., W]) / 0.2, -1.0, 1.0)
    return np.stack([np.ones_like(angular), angular], axis=-1)


def _extents(state: np.ndarray, shape: object) -> np.ndarray:
    from simcore.geometry import axis_extents

    ex, ey = axis_extents(state[:, HEADING], shape)  # type: ignore[arg-type]
    return np.stack([state[:, X] + ex, state[:, Y] + ey], axis=-1)


def test_the_lane_ends_where_the_segment_drops_it() -> None:
    before, after, course = _drive_straight("merge")
    ramp, main = 0, 1
    assert course[ramp] and course[main] and after[main, 0] >= 12.0  # the main car's lane goes on to the road's end
    # the ramp car broke on the step its front first reached the drop at x = 6, inside the lane's y
    assert before[ramp, 0] < 6.0 <= after[ramp, 0] and after[ramp, 1] > 3.0
    # the same cars on a road without the drop (one segment) both drive through to the end
    _, after, course = _drive_straight("merge", segments=[{"length": 12.0, "lanes": 4}])
    assert course.all() and (after[:, 0] >= 12.0).all()


def test_interaction_is_required() -> None:
    alone, alone_crashed = _seek_episodes("merge", solo=True)
    assert (alone == 1.0).all() and not alone_crashed.any()  # alone, each goal seeker merges in time
    together, crashed = _seek_episodes("merge", solo=False)
    assert crashed.mean() > 0.75  # ... together they collide (measured: 81.5 % of 200 episodes)
    assert together.mean() < 0.3


def test_segments_are_helpers_of_one_list() -> None:
    segments = (RoadSegment(4.0, 3), RoadSegment(4.0, 2), RoadSegment(4.0, 3))
    assert off_road_areas(segments, 3, 1.0) == ((4.0, 8.0, 2.0, 3.0),)
    assert lanes_between(segments, 0.0, 3.9) == 3 and lanes_between(segments, 3.0, 5.0) == 2
    assert lanes_between(segments, 8.1, 12.0) == 3
    # a narrowing and widening road as a config: the lane reappears after the narrow stretch
    sc = lanechange.make_scenario("C2-fixed", lanes=3, segments=[{"length": 4, "lanes": 3}, {"length": 4, "lanes": 2},
                                                                  {"length": 4, "lanes": 3}])
    assert sc.off_road == ((4.0, 8.0, 2.0, 3.0),) and len(sc.goal_set) == 3


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"segments": [{"length": 6, "lanes": 4}, {"length": 5, "lanes": 3}]}, "add up to 11, but road_length = 12"),
        ({"segments": [{"length": 6, "lanes": 3}, {"length": 6, "lanes": 2}]}, "widest segment has 3 lanes"),
        ({"segments": [{"length": 6, "lanes": 4}, {"length": 6, "lanes": 0}]}, "'RoadSegment.lanes' = 0 is out of"),
        ({"segments": []}, "at least one segment"),
        ({"segments": [{"length": 12, "lanes": 4, "speed": 2}]}, "speed"),
        ({"variant": "C2", "segments": [{"length": 12, "lanes": 4}]}, "applies to the fixed-start variants"),
        ({"cars": [{"name": "a", "start_lane": 0, "goal_lane": 3}, {"name": "b", "start_lane": 3, "goal_lane": 0}]},
         "'LaneChangeConfig.cars[0].goal_lane' = 3 ('a') is out of range; allowed [0, 2] where the road has 3"),
        ({"segments": [{"length": 1, "lanes": 3}, {"length": 11, "lanes": 4}],
          "cars": [{"name": "a", "start_lane": 3, "goal_lane": 0}, {"name": "b", "start_lane": 0, "goal_lane": 3}]},
         "'LaneChangeConfig.cars[0].start_lane' = 3 ('a') is out of range; allowed [0, 2]"),
    ],
)
def test_bad_segments_are_named_errors(overrides: dict[str, object], message: str) -> None:
    with pytest.raises((ValueError, ConfigError, TrafficConfigError), match=None) as caught:
        from_dict(LaneChangeConfig, {"variant": "merge", **overrides})
    assert message in str(caught.value)


def _assert_no_overlaps_in_a_lane(traffic: object, mask: np.ndarray) -> None:
    """No two vehicles of one lane overlap (bumper to bumper along x, a straight road)."""
    lane = np.where(mask, traffic.lane, traffic.config.lanes)
    key = np.where(mask, traffic.x, np.inf)
    order = np.lexsort((key, lane), axis=-1)
    x, hl, lane = (np.take_along_axis(a, order, axis=-1) for a in (traffic.x, traffic.hl, lane))
    same = (lane[:, 1:] == lane[:, :-1]) & (lane[:, 1:] < traffic.config.lanes)
    gap = (x[:, 1:] - hl[:, 1:]) - (x[:, :-1] + hl[:, :-1])
    assert (gap[same] > -1e-9).all()


@pytest.mark.parametrize("level", ["medium", "heavy"])
def test_the_batched_traffic_merges_at_the_drop(level: str) -> None:
    env = lanechange.batched_env("merge", 32, seed=2, traffic=level)
    env.reset(seed=2)
    traffic = env.provider
    assert traffic.config.narrowings == ((6.0, np.inf, 3),)  # the top lane ends at x = 6, to the road's end
    ended = 0
    for _ in range(400):
        env.step(np.zeros((32, env.num_agents, 2)))
        on_closed = env.entities.mask & (traffic.lane == 3) & (traffic.x + traffic.hl > 6.0)
        assert not on_closed.any()
        _assert_no_overlaps_in_a_lane(traffic, env.entities.mask)
        ended += np.count_nonzero(env.entities.mask & (traffic.lane == 3))
    assert ended > 0 and traffic.stats["lane_changes"] > 0 and traffic.stats["exited"] > 0


def test_the_highway_env_road_has_a_lane_per_segment_and_open_lane() -> None:
    env = gymnasium.make("lanechange/merge-v0")
    host: LaneChangeEnv = env.unwrapped
    env.reset(seed=0)
    net = host.road.network
    assert len(net.graph["0"]["1"]) == 4 and len(net.graph["1"]["2"]) == 3
    s = host.frame.metres_per_unit
    index, start = highway_lane_index(host.lane_config, 2, 7.0)
    assert index == ("1", "2", 0) and start == 6.0  # the second segment's top lane is paper lane 2
    np.testing.assert_allclose(net.get_lane(index).start, [6.0 * s, (4 - 2.5) * s])
    with pytest.raises(ValueError, match=r"lane must be in \[0, 2\] at x = 7"):
        highway_lane_index(host.lane_config, 3, 7.0)
    vehicle = host.add_vehicle(1, 8.0, speed=0.5)
    np.testing.assert_allclose(host.frame.paper_position(vehicle.position), (8.0, 1.5))
    env.close()


def test_the_host_steps_like_the_twin_through_the_drop() -> None:
    env = gymnasium.make("lanechange/merge-v0")
    host: LaneChangeEnv = env.unwrapped
    twin = lanechange.batched_env("merge", 1, seed=11)
    twin.autoreset = False
    env.reset(seed=11)
    twin.reset()
    broke = False
    lane_y = twin.state[0, :, Y].copy()
    for _ in range(200):
        action = _keep_lane(twin.state, lane_y)[0]  # the ramp car keeps its lane into the drop
        env.step(tuple(action))
        twin.step(action[None])
        np.testing.assert_array_equal(host.world.state, twin.state)
        np.testing.assert_allclose(host.world.obs, twin.obs, rtol=0, atol=1e-9)
        broke |= bool(host.world.broken_course[0, 0])
        if not host.world.active[0].any():
            break
    assert broke


def test_the_picture_shows_the_off_road_area() -> None:
    from lanechange.pictures import record
    from lanechange.viewer import OFF_ROAD_COLOUR

    frame = record("merge", seed=0, max_steps=1)[0]
    green = np.all(frame == np.array(OFF_ROAD_COLOUR, dtype=frame.dtype), axis=-1)
    # the off-road area is the right half of the top lane: its pixels lie in the frame's right half
    rows, cols = np.nonzero(green)
    assert green.sum() > 500 and cols.min() > 0.45 * frame.shape[1] and rows.max() < 0.5 * frame.shape[0]
    assert not np.any(np.all(record("C2-fixed", seed=0, max_steps=1)[0] == OFF_ROAD_COLOUR, axis=-1))
