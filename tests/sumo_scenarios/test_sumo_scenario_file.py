"""Scenario files: the shipped ones, every validation error, overrides, identity."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import lanechange
from lanechange.scenario import LaneChangeConfig
from sumo_scenarios import TRAFFIC_LEVELS, ScenarioFileError, load_scenario, shipped_scenarios
from sumo_scenarios.scenario_file import SCENARIO_DIR, parse_scenario, read_scenario_table


def test_shipped_scenarios_define_the_four_levels_and_the_lane_change_defaults() -> None:
    assert shipped_scenarios() == ("C2", "C2-fixed", "C3", "C4", "merge")
    for name in shipped_scenarios():
        sf = load_scenario(name)
        assert sf.name == name
        assert sf.level_names == TRAFFIC_LEVELS
        # the file spells out the lane change exactly as the lanechange package defines it (merge, a
        # format-2 file, lists its cars and road segments: the variant's own)
        own = LaneChangeConfig(variant=name)
        assert sf.lane_change.car_list == own.car_list and sf.lane_change.road_segments == own.road_segments
        assert dataclasses.replace(sf.lane_change, cars=None, segments=None) == own
        assert sf.traffic.default == "medium"
        assert sf.inflow("none") == (0.0,) * 4
        light, medium, heavy = (sum(sf.inflow(level)) for level in ("light", "medium", "heavy"))
        assert 0 < light < medium < heavy


def test_the_same_file_builds_the_lane_change_of_the_other_hosts() -> None:
    sf = load_scenario("C2", {"max_steps": 50, "road": {"lanes": 5}})
    twin = sf.batched_env(1, seed=3)
    reference = lanechange.batched_env("C2", 1, seed=3, **sf.lanechange_overrides())
    assert twin.scenario.config == reference.scenario.config
    assert twin.scenario.config.lanes == 5 and twin.scenario.max_steps == 50
    np.testing.assert_array_equal(twin.reset()[0], reference.reset()[0])
    host = sf.highway_env()
    assert host.unwrapped.lane_config == sf.lane_change
    host.close()


def test_every_bad_field_is_named_with_its_path() -> None:
    overrides = {
        "road": {"lanes": 2, "speed_limit": -1.0, "bogus": 1},
        "agents": {"kinematics": {"dt": 0.0}, "max_steps": "long"},
        "reward": {"scale": "three"},
        "noise": {"action": -0.1},
        "units": {"metres_per_unit": 0},
        "traffic": {
            "default": "rush-hour",
            "levels": {"medium": {"density": [1.0, 2.0]}, "light": {"insertion": "burst"}},
        },
        "sumo": {"lateral_resolution": -1},
    }
    with pytest.raises(ScenarioFileError) as info:
        load_scenario("C2", overrides)
    errors = info.value.errors
    paths = [e.split(":")[0] for e in errors]
    expected = [
        "road.lanes",
        "road.speed_limit",
        "road.bogus",
        "agents.kinematics.dt",
        "agents.max_steps",
        "reward.scale",
        "noise.action",
        "units.metres_per_unit",
        "traffic.default",
        "traffic.levels.medium.density",
        "traffic.levels.light.insertion",
        "sumo.lateral_resolution",
    ]
    assert sorted(paths) == sorted(expected), errors
    text = str(info.value)
    assert "allowed [3, 12]" in text  # lanes: the range
    assert "choose one of ['poisson', 'uniform']" in text
    assert "one value or one per lane (4)" in text
    assert "'rush-hour' is not a defined level" in text
    assert f"{len(expected)} problem(s) in scenario file" in text


def test_cross_field_rules_are_reported() -> None:
    with pytest.raises(ScenarioFileError, match=r"agents: .*fixed_goal_lanes.*non-adjacent"):
        load_scenario("C2-fixed", {"fixed_goal_lanes": [0, 1]})
    with pytest.raises(ScenarioFileError, match=r"lane_change_model: = 'SL2015' needs the sublane model"):
        load_scenario("C2", {"traffic": {"vehicle_types": [{"id": "car", "lane_change_model": "SL2015"}]}})
    with pytest.raises(ScenarioFileError, match=r"vehicle_types\[1\].id: = 'car' is used twice"):
        load_scenario("C2", {"traffic": {"vehicle_types": [{"id": "car"}, {"id": "car"}]}})
    with pytest.raises(ScenarioFileError, match=r"agents\.shape\.kind: = 'circle'"):
        load_scenario("C2", {"shape": {"kind": "circle"}})
    with pytest.raises(ScenarioFileError, match=r"has traffic but traffic\.vehicle_types is empty"):
        load_scenario("C2", {"traffic": {"vehicle_types": []}})


def test_flat_lane_change_keys_go_where_the_file_keeps_them() -> None:
    sf = load_scenario("C2", {"road_length": 14.0, "lanes": 5, "variant": "C2-fixed", "reward": {"scale": 1.0}})
    assert sf.lane_change.road_length == 14.0 and sf.lane_change.lanes == 5
    assert sf.lane_change.variant == "C2-fixed" and sf.lane_change.reward.scale == 1.0
    assert sf.lane_change.reward.goal_radius == 0.4  # nested tables merge, not replace
    assert sf.lane_change.kinematics.model == "bicycle"


def test_a_user_file_with_only_some_keys_gets_the_defaults(tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text(
        'name = "mine"\n'
        "[road]\nlanes = 3\n"
        '[agents]\nvariant = "C2-fixed"\n'
        '[[traffic.vehicle_types]]\nid = "car"\n'
        "[traffic.levels.medium]\ndensity = [10.0, 20.0, 30.0]\n"
    )
    sf = load_scenario(path)
    assert sf.source == str(path)
    assert sf.lane_change.lanes == 3 and sf.lane_change.fixed_goal_lanes == (0, 2)
    assert sf.level_names == ("medium",) and sf.per_lane(sf.level("medium").density) == (10.0, 20.0, 30.0)
    assert sf.units.metres_per_unit == 3.5


def test_syntax_errors_and_unknown_names_are_clear(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(ScenarioFileError, match="TOML syntax"):
        load_scenario(bad)
    with pytest.raises(ValueError, match=r"unknown scenario 'C5'.*\['C2', 'C2-fixed', 'C3', 'C4', 'merge'\]"):
        load_scenario("C5")
    with pytest.raises(FileNotFoundError):
        load_scenario(tmp_path / "missing.toml")
    sf = load_scenario("C2")
    with pytest.raises(ValueError, match=r"unknown traffic level 'rush'.*\['none', 'light', 'medium', 'heavy'\]"):
        sf.level("rush")


def test_content_hash_follows_content_not_formatting(tmp_path: Path) -> None:
    table, _ = read_scenario_table("C2")
    text = (SCENARIO_DIR / "C2.toml").read_text()
    recommented = tmp_path / "C2.toml"
    recommented.write_text("# another comment\n" + text.replace("# the course", "#  the road"))
    base = load_scenario("C2").content_hash()
    assert load_scenario(recommented).content_hash() == base
    assert parse_scenario(table).content_hash() == base
    assert load_scenario("C2", {"road": {"speed_limit": 2.5}}).content_hash() != base
    assert load_scenario("C2-fixed").content_hash() != base


def test_to_dict_round_trips() -> None:
    sf = load_scenario("C2", {"traffic": {"observe": True}})
    again = parse_scenario(sf.to_dict())
    assert again == sf


def test_a_binary_scenario_file_is_a_named_error(tmp_path: Path) -> None:
    path = tmp_path / "photo.toml"
    path.write_bytes(bytes(range(128, 256)))
    with pytest.raises(ScenarioFileError, match=r"photo.toml[\s\S]*not a text \(UTF-8\) TOML file"):
        load_scenario(path)


def test_the_batched_traffic_reads_the_same_tables_as_sumo() -> None:
    """One parser: the file's batched traffic equals lanechange's for the shipped file, and
    the MOBIL keys sit next to the vTypes."""
    sf = load_scenario("C2")
    assert [t.mobil_politeness for t in sf.vehicle_types] == [0.3, 0.3]
    ours = sf.batched_env(2, seed=0, traffic="heavy")
    theirs = lanechange.batched_env("C2", 2, seed=0, traffic="heavy")
    assert ours.provider.config == theirs.provider.config
    np.testing.assert_array_equal(ours.reset()[0], theirs.reset()[0])
    np.testing.assert_array_equal(ours.entities.state, theirs.entities.state)
    assert sf.lanechange_scenario().traffic_config is None  # no level, no traffic


def test_format_1_files_without_the_new_keys_load_unchanged(tmp_path: Path) -> None:
    text = (SCENARIO_DIR / "C2.toml").read_text()
    old = "\n".join(line for line in text.splitlines() if not line.startswith("mobil_"))
    path = tmp_path / "old.toml"
    path.write_text(old)
    sf = load_scenario(path)
    assert sf == load_scenario("C2")  # the same content, the defaults filled in
    assert sf.vehicle_types[0].mobil_threshold == 0.2  # the defaults are the shipped values


def test_traffic_errors_name_the_field() -> None:
    with pytest.raises(ScenarioFileError) as info:
        load_scenario("C2", {"traffic": {"levels": {"heavy": {"density": 130.0}}}})
    assert "traffic.levels.heavy.density: = 130 vehicles/km in lane 0 is more than the road holds" in str(info.value)
    assert "allowed [0, 117.6]" in str(info.value)
    with pytest.raises(ScenarioFileError, match=r"traffic.vehicle_types\[0\].mobil_politeness: .*allowed \[0.0, 1.0\]"):
        load_scenario("C2", {"traffic": {"vehicle_types": [{"id": "car", "mobil_politeness": 2.0}]}})
    with pytest.raises(ScenarioFileError, match=r"traffic.vehicle_types\[0\].max_speed: .*out of range"):
        load_scenario("C2", {"traffic": {"vehicle_types": [{"id": "car", "max_speed": -1.0}]}})
    with pytest.raises(ScenarioFileError, match=r"traffic.levels.light.density: .*out of range"):
        load_scenario("C2", {"traffic": {"levels": {"light": {"density": -1.0}}}})
    with pytest.raises(ScenarioFileError, match=r"agents.traffic: unknown key"):
        load_scenario("C2", {"agents": {"traffic": "medium"}})


def test_sumo_with_observe_true_has_the_batched_traffic_layout_and_radius(cache_dir: Path) -> None:
    import sumo_scenarios

    config = {"num_observed_others": 4, "observation_radius": 3.0}
    batched = lanechange.batched_env("C2", 1, seed=0, traffic="light", observe_traffic=True, **config)
    env = sumo_scenarios.parallel_env(
        "C2", "light", cache_dir=str(cache_dir), traffic_config={"observe": True}, **config
    )
    try:
        obs, _ = env.reset(seed=0)
        assert env.layout == batched.layout and env.batched.radius == batched.radius == 3.0
        for _ in range(20):
            obs, *_ = env.step({a: np.array([0.5, 0.0]) for a in env.agents})
        world = env.batched
        for agent in env.possible_agents:
            if agent not in obs:
                continue
            others = obs[agent][world.layout.others].reshape(4, 7)
            seen = others[others[:, 6] == 1.0]
            # every present slot is within the radius (noise: at most 0.1 per coordinate)
            assert np.all(np.hypot(seen[:, 0], seen[:, 1]) <= 3.0 + 0.3)
    finally:
        env.close()


def test_a_file_with_only_a_road_table_loads_with_its_name_and_an_empty_road(tmp_path: Path) -> None:
    from sumo_scenarios.scenario_file import load_scenario

    path = tmp_path / "my_road.toml"
    path.write_text("[road]\nlength = 14.0\n")
    scenario = load_scenario(path)
    assert scenario.name == "my_road"  # left out: the file's own name
    assert scenario.level_names == ("none",) and scenario.traffic.default == "none"
    assert scenario.lane_change.road_length == 14.0


def test_the_learned_car_lanes_key_reaches_the_batched_traffic() -> None:
    assert lanechange.batched_env("C2", 1, traffic="light").provider.config.learned_car_lanes == "centre"
    sf = load_scenario("C2", {"traffic": {"learned_car_lanes": "footprint"}})
    assert sf.batched_env(1, seed=0, traffic="light").provider.config.learned_car_lanes == "footprint"
    with pytest.raises(ScenarioFileError, match=r"traffic.learned_car_lanes: .*'centre', 'footprint'"):
        load_scenario("C2", {"traffic": {"learned_car_lanes": "sublane"}})


def test_sumo_keeps_the_other_car_in_its_own_slot_with_fixed_agent_slots(cache_dir: Path) -> None:
    import sumo_scenarios

    config = {"num_observed_others": 3, "observation_radius": 1.0, "agent_slots": "fixed"}
    env = sumo_scenarios.parallel_env(
        "C2-fixed", "medium", cache_dir=str(cache_dir), traffic_config={"observe": True}, **config
    )
    try:
        assert env.batched.agent_slots == "fixed"
        obs, _ = env.reset(seed=1)
        for _ in range(10):
            world = env.batched
            if len(obs) == 2:  # both cars drive: each sees the other in slot 0, however far
                for i, agent in enumerate(env.possible_agents):
                    slot0 = obs[agent][world.layout.others][:7]
                    true_dx = world.state[0, 1 - i, 0] - world.state[0, i, 0]
                    assert slot0[6] == 1.0 and abs(slot0[0] - true_dx) <= 0.25
            obs, *_ = env.step({a: np.array([0.5, 0.0]) for a in env.agents})
    finally:
        env.close()
