"""Curved roads: the map between road coordinates and the world, the curved course (its
exact collision test against a sampled reference), starts and goals on the arc, a lane
keeper that follows the bend and a straight-ahead car that leaves it, the highway-env
host's circular lanes and its steps like the twin's, SUMO's lanes on the same arc and the
SUMO host's steps like the twin's, a lane drop on the curve (its off-road sector against a
sampled reference, in the twin and both hosts), and the named errors."""

from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import lanechange
from lanechange.highway_host import LaneChangeEnv
from lanechange.road import segment_nodes
from lanechange.road_shape import course_arc, road_sector, road_to_world, world_to_road
from lanechange.scenario import LaneChangeConfig
from simcore.config import from_dict
from simcore.geometry import ShapeConfig, outside_arc_course, overlaps_sectors
from simcore.kinematics import HEADING, W, X, Y

BENDS = (0.1, -0.1)


@pytest.mark.parametrize("curvature", BENDS)
def test_road_coordinates_map_to_the_arc_and_back(curvature: float) -> None:
    rng = np.random.default_rng(0)
    s, d = rng.uniform(0.0, 12.0, 200), rng.uniform(0.0, 4.0, 200)
    x, y, heading = road_to_world(s, d, curvature)
    back_s, back_d = world_to_road(x, y, curvature)
    np.testing.assert_allclose(back_s, s, atol=1e-12)
    np.testing.assert_allclose(back_d, d, atol=1e-12)
    radius = 1.0 / curvature
    np.testing.assert_allclose(np.hypot(x, y - radius), np.abs(radius - d), atol=1e-12)  # d: off the bottom edge
    np.testing.assert_allclose(heading, s * curvature)
    # the road starts at the origin heading +x, as the straight road does, and bends the said way
    x0, y0, h0 = road_to_world(np.array(0.0), np.array(0.0), curvature)
    assert (float(x0), float(y0), float(h0)) == (0.0, 0.0, 0.0)
    assert np.sign(road_to_world(np.array(6.0), np.array(0.0), curvature)[1]) == np.sign(curvature)
    straight = road_to_world(s, d, 0.0)
    np.testing.assert_array_equal(straight[0], s) and np.testing.assert_array_equal(straight[1], d)


def _leaves_reference(x: float, y: float, heading: float, curvature: float) -> bool:
    """Whether a 0.6 x 0.3 box leaves the road [0, 12] x [0, 4] (road coordinates), from
    400 points on its outline."""
    t = np.linspace(-1.0, 1.0, 101)
    u = np.concatenate([t * 0.3, t * 0.3, np.full_like(t, 0.3), np.full_like(t, -0.3)])
    v = np.concatenate([np.full_like(t, 0.15), np.full_like(t, -0.15), t * 0.15, t * 0.15])
    px = x + u * np.cos(heading) - v * np.sin(heading)
    py = y + u * np.sin(heading) + v * np.cos(heading)
    s, d = world_to_road(px, py, curvature)
    return bool(((s < 0) | (s > 12) | (d < 0) | (d > 4)).any())


@pytest.mark.parametrize("curvature", BENDS)
def test_the_curved_course_test_agrees_with_a_sampled_reference(curvature: float) -> None:
    arc = course_arc(curvature, 12.0, 4.0)
    box = ShapeConfig(kind="box", length=0.6, width=0.3)
    rng = np.random.default_rng(1)
    s, d, rel = rng.uniform(-0.5, 12.5, 4000), rng.uniform(-0.5, 4.5, 4000), rng.uniform(-np.pi, np.pi, 4000)
    x, y, road_heading = road_to_world(s, d, curvature)
    heading = road_heading + rel
    got = outside_arc_course(x, y, heading, box, arc)
    checked = 0
    for i in range(len(s)):
        # skip near-touching boxes (the sampled outline is 0.006 apart): either answer is right there
        grown = _leaves_reference(x[i], y[i], heading[i], curvature)
        if grown == _leaves_reference(x[i] + 0.004 * np.cos(rel[i]), y[i], heading[i], curvature):
            assert got[i] == grown, (s[i], d[i], rel[i])
            checked += 1
    assert checked > 3900 and 0.2 < got.mean() < 0.8  # both answers, well tested
    circle = ShapeConfig(kind="circle", radius=0.2)
    inside = road_to_world(np.array([6.0, 0.1, 6.0]), np.array([2.0, 2.0, 0.25]), curvature)
    np.testing.assert_array_equal(outside_arc_course(*inside, circle, arc), [False, True, False])


@pytest.mark.parametrize("curvature", BENDS)
def test_starts_and_goals_are_the_straight_roads_bent(curvature: float) -> None:
    for variant in ("C2", "C2-fixed", "C4"):
        straight = lanechange.make_scenario(variant)
        curved = lanechange.make_scenario(variant, curvature=curvature)
        state, goals = straight.sample_starts(np.random.default_rng(4), 64)
        bent, bent_goals = curved.sample_starts(np.random.default_rng(4), 64)
        s, d = world_to_road(bent[..., X], bent[..., Y], curvature)
        np.testing.assert_allclose(s, state[..., X], atol=1e-12)
        np.testing.assert_allclose(d, state[..., Y], atol=1e-12)
        np.testing.assert_allclose(bent[..., HEADING], curvature * state[..., X], atol=1e-12)  # along the road
        gs, gd = world_to_road(bent_goals[..., X], bent_goals[..., Y], curvature)
        np.testing.assert_allclose(np.stack([gs, gd], -1), goals, atol=1e-12)
        xmin, xmax, ymin, ymax = curved.bounds
        assert ((xmin <= bent[..., X]) & (bent[..., X] <= xmax) & (ymin <= bent[..., Y]) & (bent[..., Y] <= ymax)).all()
    assert lanechange.make_scenario("C2-fixed").course_arc is None


def _lane_keeper(state: np.ndarray, lane_d: np.ndarray, curvature: float, speed: float = 0.8) -> np.ndarray:
    """Steer back to the lane centre ``lane_d`` and along the road (road coordinates)."""
    s, d = world_to_road(state[..., X], state[..., Y], curvature)
    relative = (state[..., HEADING] - s * curvature + np.pi) % (2 * np.pi) - np.pi
    bend = np.arctan(0.4 * curvature / (1 - curvature * d))  # the steering that drives the lane's circle
    w_target = np.clip(bend / 0.6 - 2.0 * (d - lane_d) - 3.0 * relative, -1.0, 1.0)
    acceleration = np.clip((speed - state[..., 2]) / 0.1, -1.0, 1.0)
    return np.stack([acceleration, np.clip((w_target - state[..., W]) / 0.2, -1.0, 1.0)], axis=-1)


@pytest.mark.parametrize("curvature", BENDS)
def test_a_lane_keeper_follows_the_bend_and_a_straight_car_leaves_it(curvature: float) -> None:
    env = lanechange.batched_env("C2-fixed", 1, seed=0, curvature=curvature, max_steps=400)
    env.autoreset = False
    env.reset()
    lane_d = world_to_road(env.state[0, :, X], env.state[0, :, Y], curvature)[1]
    last_s = np.zeros(2)
    for _ in range(400):
        env.step(_lane_keeper(env.state, lane_d, curvature))
        s, d = world_to_road(env.state[0, :, X], env.state[0, :, Y], curvature)
        live = env.active[0]
        assert (np.abs(d - lane_d)[live] < 0.1).all()  # on its lane all the way round
        last_s = np.where(live, s, last_s)
        if not live.any():
            break
    assert env.broken_course[0].all() and (last_s > 11.5).all()  # each ended at the road's far end only
    # straight ahead (heading held at 0): the road bends away, and the car leaves over its edge
    env = lanechange.batched_env("C2-fixed", 1, seed=0, curvature=curvature)
    env.autoreset = False
    env.reset()
    for _ in range(200):
        w_target = np.clip(-3.0 * env.state[0, :, HEADING], -1.0, 1.0)
        env.step(np.stack([np.ones(2), np.clip((w_target - env.state[0, :, W]) / 0.2, -1, 1)], -1)[None])
        if not env.active[0].any():
            break
    s, d = world_to_road(env.state[0, :, X], env.state[0, :, Y], curvature)
    assert env.broken_course[0].all() and (s < 11.0).all()
    edge = d - 0.3 if curvature > 0 else d + 0.3  # the near side's reach
    assert (edge < 0).all() if curvature > 0 else (edge > 4.0).all()


def test_the_parallel_view_of_a_curved_road_passes_the_api_test() -> None:
    parallel_api_test(lanechange.parallel_env("C2-fixed", curvature=0.1), num_cycles=100)


@pytest.mark.parametrize("curvature", BENDS)
def test_the_highway_env_host_lays_circular_lanes_and_steps_like_the_twin(curvature: float) -> None:
    env = gymnasium.make("lanechange/C2-fixed-v0", config={"curvature": curvature})
    host: LaneChangeEnv = env.unwrapped
    env.reset(seed=3)
    twin = lanechange.batched_env("C2-fixed", 1, seed=3, curvature=curvature)
    twin.autoreset = False
    twin.reset()
    m = host.frame.metres_per_unit
    for paper_lane in range(4):
        lane = host.road.network.get_lane(("0", "1", 3 - paper_lane))
        along = np.linspace(0.0, lane.length, 7)
        points = np.array([host.frame.paper_position(lane.position(a, 0.0)) for a in along])
        s, d = world_to_road(points[:, 0], points[:, 1], curvature)
        np.testing.assert_allclose(d, paper_lane + 0.5, atol=1e-9)
        np.testing.assert_allclose(s[[0, -1]], [0.0, 12.0], atol=1e-9)
        assert lane.length == pytest.approx(12.0 * abs(1 / curvature - paper_lane - 0.5) * abs(curvature) * m)
    vehicle = host.add_vehicle(1, 6.0)
    x, y, _ = road_to_world(np.array(6.0), np.array(1.5), curvature)
    np.testing.assert_allclose(host.frame.paper_position(vehicle.position), (float(x), float(y)), atol=1e-9)
    host.road.vehicles.remove(vehicle)
    lane_d = world_to_road(twin.state[0, :, X], twin.state[0, :, Y], curvature)[1]
    for _ in range(200):
        action = _lane_keeper(twin.state, lane_d, curvature)[0]
        env.step(tuple(action))
        twin.step(action[None])
        np.testing.assert_array_equal(host.world.state, twin.state)
        np.testing.assert_allclose(host.world.obs, twin.obs, rtol=0, atol=1e-9)
        if not twin.active[0].any():
            break
    frame = gymnasium.make("lanechange/C2-fixed-v0", config={"curvature": curvature}, render_mode="rgb_array")
    frame.reset(seed=0)
    straight = gymnasium.make("lanechange/C2-fixed-v0", render_mode="rgb_array")
    straight.reset(seed=0)
    assert frame.render().shape == straight.render().shape and not np.array_equal(frame.render(), straight.render())
    for e in (env, frame, straight):
        e.close()


def _touches_reference(x: float, y: float, heading: float, curvature: float, area: tuple[float, ...]) -> bool:
    """Whether a 0.6 x 0.3 box touches the road-coordinate rectangle ``area = (s_min, s_max,
    d_min, d_max)`` of a curved road, from 400 points on its outline (at this size the box
    cannot hold the whole area)."""
    t = np.linspace(-1.0, 1.0, 101)
    u = np.concatenate([t * 0.3, t * 0.3, np.full_like(t, 0.3), np.full_like(t, -0.3)])
    v = np.concatenate([np.full_like(t, 0.15), np.full_like(t, -0.15), t * 0.15, t * 0.15])
    s, d = world_to_road(x + u * np.cos(heading) - v * np.sin(heading), y + u * np.sin(heading) + v * np.cos(heading),
                         curvature)
    return bool(((s >= area[0]) & (s <= area[1]) & (d >= area[2]) & (d <= area[3])).any())


@pytest.mark.parametrize("curvature", BENDS)
def test_a_dropped_stretch_bends_with_the_road_and_its_test_agrees_with_a_sampled_reference(curvature: float) -> None:
    area = (6.0, 12.0, 3.0, 4.0)  # the merge's: the top lane beyond x = 6
    scenario = lanechange.make_scenario("merge", curvature=curvature)
    assert scenario.off_road == () and scenario.off_road_arcs == (road_sector(curvature, area),)
    box = ShapeConfig(kind="box", length=0.6, width=0.3)
    rng = np.random.default_rng(2)
    s, d, rel = rng.uniform(5.0, 12.5, 4000), rng.uniform(2.0, 4.5, 4000), rng.uniform(-np.pi, np.pi, 4000)
    x, y, road_heading = road_to_world(s, d, curvature)
    heading = road_heading + rel
    got = overlaps_sectors(x, y, heading, box, scenario.off_road_arcs)
    checked = 0
    for i in range(len(s)):
        # skip near-touching boxes (the sampled outline is 0.006 apart): either answer is right there
        touches = _touches_reference(x[i], y[i], heading[i], curvature, area)
        if touches == _touches_reference(x[i] + 0.004 * np.cos(rel[i]), y[i], heading[i], curvature, area):
            assert got[i] == touches, (s[i], d[i], rel[i])
            checked += 1
    assert checked > 3900 and 0.2 < got.mean() < 0.8
    circle = ShapeConfig(kind="circle", radius=0.2)
    points = road_to_world(np.array([8.0, 8.0, 8.0, 5.5, 5.9]), np.array([3.5, 2.75, 2.85, 3.5, 3.5]), curvature)
    np.testing.assert_array_equal(overlaps_sectors(*points, circle, scenario.off_road_arcs),
                                  [True, False, True, False, True])


def _drive_lane_keepers(env: object, curvature: float, steps: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """Lane keepers on each car's start lane until every car is out; each car's last s and
    whether it left the course."""
    lane_d = world_to_road(env.state[0, :, X], env.state[0, :, Y], curvature)[1]
    last_s = np.zeros(env.num_agents)
    for _ in range(steps):
        env.step(_lane_keeper(env.state, lane_d, curvature))
        live = env.active[0]
        last_s = np.where(live, world_to_road(env.state[0, :, X], env.state[0, :, Y], curvature)[0], last_s)
        if not live.any():
            break
    return last_s, env.broken_course[0].copy()


@pytest.mark.parametrize("curvature", BENDS)
def test_on_a_curved_merge_the_ending_lane_stops_at_the_drop_and_the_kept_lane_goes_round(curvature: float) -> None:
    env = lanechange.batched_env("merge", 1, seed=0, curvature=curvature, max_steps=400)
    env.autoreset = False
    env.reset()
    last_s, broken = _drive_lane_keepers(env, curvature)
    ramp, main = env.agent_names.index("ramp"), env.agent_names.index("main")
    assert broken.all()
    gap = (6.0 - last_s[ramp]) * (1.0 - curvature * 3.5)  # along its lane to the drop at s = 6, while still in
    assert 0.3 < gap < 0.45  # its front (half a car length ahead) met the dropped stretch within a step
    assert last_s[main] > 11.5  # on lane 1 all the way to the road's end


@pytest.mark.parametrize("curvature", BENDS)
def test_the_hosts_lay_a_curved_lane_drop_and_step_like_the_twin(curvature: float, cache_dir_path: Path) -> None:
    import sumolib

    import sumo_scenarios
    from sumo_scenarios.network import ensure_network

    env = gymnasium.make("lanechange/merge-v0", config={"curvature": curvature}, render_mode="rgb_array")
    host: LaneChangeEnv = env.unwrapped
    env.reset(seed=3)
    for index, (s_from, s_to, lanes) in enumerate(((0.0, 6.0, 4), (6.0, 12.0, 3))):
        for paper_lane in range(lanes):
            lane = host.road.network.get_lane((*segment_nodes(index), lanes - 1 - paper_lane))
            along = np.linspace(0, lane.length, 5)
            points = np.array([host.frame.paper_position(lane.position(a, 0.0)) for a in along])
            s, d = world_to_road(points[:, 0], points[:, 1], curvature)
            np.testing.assert_allclose(d, paper_lane + 0.5, atol=1e-9)
            np.testing.assert_allclose(s[[0, -1]], [s_from, s_to], atol=1e-9)
    assert env.render().shape[2] == 3
    sf = sumo_scenarios.load_scenario("merge", {"road": {"curvature": curvature}})
    net = sumolib.net.readNet(str(ensure_network(sf, cache_dir_path).net))
    m = sf.units.metres_per_unit
    for edge, (s_from, s_to) in (("road.0", (0.3, 5.7)), ("road.1", (6.3, 11.7))):
        assert len(net.getEdge(edge).getLanes()) == (4 if edge == "road.0" else 3)
        for lane in net.getEdge(edge).getLanes():
            points = np.array(lane.getShape()) / m
            s, d = world_to_road(points[:, 0], points[:, 1], curvature)
            on_course = (s > s_from) & (s < s_to) & (points[:, 0] > 0)
            assert on_course.sum() > 10
            np.testing.assert_allclose(d[on_course], lane.getIndex() + 0.5, atol=0.005)
    sumo = sumo_scenarios.parallel_env("merge", traffic="none", curvature=curvature, cache_dir=str(cache_dir_path))
    twin = lanechange.batched_env("merge", 1, seed=3, curvature=curvature)
    sumo_twin = sumo.scenario_file.batched_env(1)
    for t in (twin, sumo_twin):
        t.autoreset = False
    try:
        sumo.reset(seed=3)
        sumo_twin.reset(seed=3)
        twin.reset()
        lane_d = world_to_road(twin.state[0, :, X], twin.state[0, :, Y], curvature)[1]
        for _ in range(200):
            action = np.where(twin.active[0][:, None], _lane_keeper(twin.state, lane_d, curvature)[0], 0.0)
            env.step(tuple(action))
            twin.step(action[None])
            np.testing.assert_array_equal(host.world.state, twin.state)
            keep = _lane_keeper(sumo_twin.state, lane_d, curvature)[0]
            sumo_action = np.where(sumo_twin.active[0][:, None], keep, 0.0)
            sumo.step({a: sumo_action[i] for i, a in enumerate(sumo.possible_agents) if a in sumo.agents})
            sumo_twin.step(sumo_action[None])
            np.testing.assert_array_equal(sumo.cars, sumo_twin.state)
            if not (twin.active[0].any() or sumo_twin.active[0].any()):
                break
        assert host.world.broken_course[0].all() and sumo_twin.broken_course[0].all()
    finally:
        sumo.close()
        env.close()


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"curvature": 0.2}, "too sharp for a road 4 wide; allowed |curvature| <= 0.5 / road width = 0.125"),
        ({"curvature": -0.2, "lanes": 3}, "too sharp for a road 3 wide"),
        ({"curvature": 0.3}, "bends the road through 3.6 rad"),
        ({"curvature": 0.1, "road_length": 40.0}, "through 4 rad; allowed |curvature| <= pi / road_length"),
        ({"curvature": float("nan")}, "must be a finite number"),
    ],
)
def test_bad_curvatures_are_named_errors(overrides: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError) as caught:
        from_dict(LaneChangeConfig, {"variant": "C2-fixed", **overrides})
    assert "LaneChangeConfig.curvature" in str(caught.value) and message in str(caught.value)


def test_sumo_lanes_follow_the_same_arc_and_the_sumo_host_steps_like_the_twin(cache_dir_path: Path) -> None:
    import sumolib

    import sumo_scenarios
    from sumo_scenarios.network import ensure_network

    sf = sumo_scenarios.load_scenario("C2-fixed", {"road": {"curvature": 0.1}})
    assert sf.to_dict()["road"]["curvature"] == 0.1 and "curvature" not in sumo_scenarios.load_scenario(
        "C2-fixed").to_dict()["road"]
    net = sumolib.net.readNet(str(ensure_network(sf, cache_dir_path).net))
    m = sf.units.metres_per_unit
    for lane in net.getEdge("road").getLanes():
        points = np.array(lane.getShape()) / m
        s, d = world_to_road(points[:, 0], points[:, 1], 0.1)
        on_course = (s > 0.3) & (s < 11.7) & (points[:, 0] > 0)
        assert on_course.sum() > 20
        np.testing.assert_allclose(d[on_course], lane.getIndex() + 0.5, atol=0.005)  # the polyline's sagitta
    env = sumo_scenarios.parallel_env("C2-fixed", traffic="none", curvature=0.1, cache_dir=str(cache_dir_path))
    twin = env.scenario_file.batched_env(1)
    twin.autoreset = False
    try:
        env.reset(seed=3)
        twin.reset(seed=3)
        lane_d = world_to_road(twin.state[0, :, X], twin.state[0, :, Y], 0.1)[1]
        compared = 0
        for _ in range(200):
            action = np.where(twin.active[0][:, None], _lane_keeper(twin.state, lane_d, 0.1)[0], 0.0)
            env.step({a: action[i] for i, a in enumerate(env.possible_agents) if a in env.agents})
            twin.step(action[None])
            np.testing.assert_array_equal(env.cars, twin.state)
            in_sumo = env.in_sumo
            np.testing.assert_allclose(env.sumo_positions()[in_sumo], twin.state[0, in_sumo, :2], rtol=0, atol=1e-9)
            compared += int(in_sumo.sum())
            if not twin.active[0].any():
                break
        assert compared > 100
    finally:
        env.close()


@pytest.fixture(scope="module")
def cache_dir_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("sumo-curved")
