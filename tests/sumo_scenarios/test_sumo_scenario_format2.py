"""Scenario files of format 2 (a list of learned cars, ``[[agents]]``, their shared settings
in ``[learned]``), files that give only a road, and what stays of format 1: the shipped
files load with the content hashes they had, a format-2 file normalises to the format-1
content of the same lane change, overrides reach the list, every bad car key is named, and
``iamarl sumo-net --train-config`` writes the training config of a file."""

from __future__ import annotations

from pathlib import Path

import pytest

import lanechange
from iamarl.cli import main
from lanechange.scenario import CarSpec
from simcore.config import tomllib
from sumo_scenarios import ScenarioFileError, load_scenario
from sumo_scenarios.scenario_file import default_variant, parse_scenario

THREE_CARS = """\
format = 2
description = "three learned cars reverse their lanes on a five-lane road"

[road]
lanes = 5
length = 14.0

[learned]
max_steps = 250

[[agents]]
name = "low"
start_lane = 0
goal_lane = 4

[[agents]]
name = "mid"
start_lane = 2
goal_lane = 1
start_x_min = 1.0

[[agents]]
name = "high"
start_lane = 4
goal_lane = 0
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def test_format_1_files_keep_loading_with_the_same_identity() -> None:
    # the content hashes of the shipped files before format 2 existed (main at a33d9b7)
    assert load_scenario("C2").content_hash() == "05cb72d5a0a76fb2efcbe2aaa77b67c31283f9d22d8065e99bd734d8b3907196"
    assert load_scenario("C2-fixed").content_hash() == (
        "8bb71889ebbdafde54aadc04199ff71746c5b69dfa38483426ea0ebc5b278718"
    )


def test_a_later_field_counts_in_the_identity_only_away_from_its_default() -> None:
    shipped = load_scenario("C2-fixed")
    assert "action_cost" not in shipped.to_dict()["reward"]
    costly = load_scenario("C2-fixed", {"reward": {"action_cost": 0.01}})
    assert costly.to_dict()["reward"]["action_cost"] == 0.01
    assert costly.content_hash() != shipped.content_hash()
    assert load_scenario("C2-fixed", {"reward": {"action_cost": 0.0}}).content_hash() == shipped.content_hash()


def test_a_list_of_cars_maps_onto_the_lane_changes_car_list(tmp_path: Path) -> None:
    sf = load_scenario(write(tmp_path, "three_cars", THREE_CARS))
    assert sf.name == "three_cars" and sf.variant == "C3" and sf.level_names == ("none",)  # traffic left out
    c = sf.lane_change
    assert c.cars == (CarSpec("low", 0, 4), CarSpec("mid", 2, 1, start_x_min=1.0), CarSpec("high", 4, 0))
    assert (c.lanes, c.road_length, c.max_steps) == (5, 14.0, 250)
    env = sf.batched_env(8, seed=0)
    env.reset()
    assert env.agent_names == ("low", "mid", "high") and env.obs.shape == (8, 3, 24)
    assert env.state[:, 1, 0].min() >= 1.0
    # the same lane change as the env built from the file's overrides
    assert lanechange.make_scenario(sf.variant, **sf.lanechange_overrides()).config == c


def test_a_format_2_file_normalises_to_format_1_content(tmp_path: Path) -> None:
    sf = load_scenario(write(tmp_path, "three_cars", THREE_CARS))
    content = sf.to_dict()
    assert content["format"] == 1 and content["agents"]["cars"][1] == {
        "name": "mid", "start_lane": 2, "goal_lane": 1, "start_x_min": 1.0}
    again = parse_scenario(content, "normalised")
    assert again.lane_change == sf.lane_change and again.content_hash() == sf.content_hash()


def test_variant_follows_the_number_of_cars_unless_given(tmp_path: Path) -> None:
    assert [default_variant(n) for n in (2, 3, 4, 6)] == ["C2-fixed", "C3", "C4", "C4"]
    two = THREE_CARS.replace('[[agents]]\nname = "high"\nstart_lane = 4\ngoal_lane = 0\n', "")
    assert load_scenario(write(tmp_path, "two", two)).variant == "C2-fixed"
    named = THREE_CARS.replace("max_steps = 250", 'max_steps = 250\nvariant = "C4"')
    assert load_scenario(write(tmp_path, "named", named)).variant == "C4"


def test_overrides_reach_the_list_and_the_shared_settings(tmp_path: Path) -> None:
    path = write(tmp_path, "three_cars", THREE_CARS)
    cars = [{"name": "a", "start_lane": 0, "goal_lane": 2}, {"name": "b", "start_lane": 2, "goal_lane": 0}]
    sf = load_scenario(path, {"max_steps": 30, "lanes": 6, "cars": cars})
    assert sf.lane_change.max_steps == 30 and sf.lane_change.lanes == 6
    assert sf.lane_change.agent_names == ("a", "b")


def test_a_file_with_only_a_road_loads(tmp_path: Path) -> None:
    sf = load_scenario(write(tmp_path, "road_only", "[road]\nlanes = 5\n"))
    assert sf.lane_change.lanes == 5 and sf.level_names == ("none",) and sf.traffic.default == "none"
    assert sf.variant == "C2"


@pytest.mark.parametrize(
    ("text", "messages"),
    [
        ('[[agents]]\nname = "a"\nstart_lane = 0\ngoal_lane = 9\n[[agents]]\nstart_lane = 2\ngoal_lane = 0\n'
         'speed = 3\n',
         ["agents[0].goal_lane: = 9 is out of range; allowed [0, 3] on a road of road.lanes = 4",
          "agents[1].name: required", "agents[1].speed: unknown key"]),
        ('[[agents]]\nname = "a"\nstart_lane = 0\ngoal_lane = 2\n[[agents]]\nname = "b"\nstart_lane = 0\n'
         'goal_lane = 1\n',
         ["learned: config field 'LaneChangeConfig.cars[*].start_lane' values must be distinct, got [0, 0]"]),
        ('format = 1\n[[agents]]\nname = "a"\n', ["agents: is a list of cars ([[agents]]), which needs format = 2"]),
        ('format = 2\n[agents]\nvariant = "C3"\n', ["agents: must be a list of car tables ([[agents]]) in format 2"]),
        ('format = 1\n[learned]\nmax_steps = 3\n', ["learned: is format 2's table of the cars' shared settings"]),
        ("format = 3\n", ["format: = 3 is not supported; this version reads formats [1, 2]"]),
        ('[learned]\nspeed = 2\n[[agents]]\nname = "a"\nstart_lane = 0\ngoal_lane = 2\n[[agents]]\nname = "b"\n'
         'start_lane = 2\ngoal_lane = 0\nstart_x_range = -1\n',
         ["learned.speed: unknown key", "agents[1]: config field 'CarSpec.start_x_range' = -1"]),
    ],
)
def test_bad_car_lists_name_every_field(tmp_path: Path, text: str, messages: list[str]) -> None:
    with pytest.raises(ScenarioFileError) as caught:
        load_scenario(write(tmp_path, "bad", text))
    for message in messages:
        assert any(error.startswith(message) for error in caught.value.errors), (message, caught.value.errors)


def test_sumo_net_writes_the_training_config_of_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, "three_cars", THREE_CARS)
    out = tmp_path / "three_cars-train.toml"
    assert main(["sumo-net", str(path), "--cache-dir", str(tmp_path / "cache"), "--train-config", str(out)]) == 0
    assert f"training config: {out}" in capsys.readouterr().out
    env = tomllib.loads(out.read_text())["env"]
    assert env["name"] == "C3"
    assert lanechange.make_scenario(env["name"], **env["config"]).config == load_scenario(path).lane_change
    assert out.read_text().startswith("# training config of scenario 'three_cars'")


MERGE_ROAD = """\
format = 2

[[road.segments]]
length = 5.0
lanes = 3

[[road.segments]]
length = 7.0
lanes = 2

[[agents]]
name = "ramp"
start_lane = 2
goal_lane = 0

[[agents]]
name = "main"
start_lane = 0
goal_lane = 1
"""


def test_road_segments_give_the_road_its_lanes_and_length(tmp_path: Path) -> None:
    sf = load_scenario(write(tmp_path, "drop", MERGE_ROAD))
    lane = sf.lane_change
    assert (lane.lanes, lane.road_length, lane.has_lane_drop) == (3, 12.0, True)
    assert sf.lanechange_scenario().off_road == ((5.0, 12.0, 2.0, 3.0),)
    assert sf.to_dict()["road"]["segments"] == [{"length": 5.0, "lanes": 3}, {"length": 7.0, "lanes": 2}]
    # the same road by overrides of the shipped C2-fixed (a road of one segment has no segments key)
    assert "segments" not in load_scenario("C2-fixed").to_dict()["road"]
    shipped = load_scenario("merge")
    assert shipped.lane_change.road_segments == lanechange.make_scenario("merge").config.road_segments


@pytest.mark.parametrize(
    ("text", "messages"),
    [
        (MERGE_ROAD.replace("length = 7.0\n", ""), ["road.segments[1].length: required"]),
        (MERGE_ROAD.replace("lanes = 2", "lanes = 0"), ["road.segments[1].lanes", "allowed [1, 12]"]),
        (MERGE_ROAD.replace("lanes = 2", "lanes = 2\nspeed = 1"), ["road.segments[1].speed: unknown key"]),
        ("format = 2\n[road]\nsegments = 3\n", ["road.segments: = 3 must be a non-empty list"]),
        (MERGE_ROAD.replace("[[road.segments]]\nlength = 5.0", "[road]\nlength = 14.0\n[[road.segments]]\nlength = 5.0",
                            1), ["lengths add up to 12, but road_length = 14"]),
        (MERGE_ROAD.replace("goal_lane = 1", "goal_lane = 2"),
         ["cars[1].goal_lane' = 2 ('main') is out of range; allowed [0, 1] where the road has 2 lanes"]),
    ],
)
def test_bad_road_segments_are_named(tmp_path: Path, text: str, messages: list[str]) -> None:
    with pytest.raises(ScenarioFileError) as caught:
        load_scenario(write(tmp_path, "bad", text))
    for message in messages:
        assert message in str(caught.value)
