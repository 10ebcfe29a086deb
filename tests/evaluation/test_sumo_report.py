"""The SUMO report: collision kinds explained (and counted once in 'any'), TTC split by whom it is to."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("sumo_scenarios.env")

from evaluation.files import read_csv_columns
from evaluation.sumo.levels import summarise_level
from evaluation.sumo.report import TABLE_COLUMNS, sumo_markdown, write_sumo_report


def _row(course: bool, traffic: bool, agent: bool, ttc_agent: float, ttc_traffic: float) -> dict[str, Any]:
    return {"level": "heavy", "episode": 0, "seed": 0, "steps": 10, "success": not (course or traffic or agent),
            "reached_bottom": False, "reached_top": False,
            "collision_course": course, "collision_traffic": traffic, "collision_agent": agent,
            "gap_agent_m": 1.0, "gap_traffic_m": 0.5, "ttc_agent_s": ttc_agent, "ttc_traffic_s": ttc_traffic,
            "traffic_vehicles": 10.0, "traffic_speed_mps": 5.0, "delay_s": 3.0, "traffic_collisions": 0,
            "_vehicle_steps": 100.0, "_speed_sum": 500.0, "baseline_speed_mps": math.nan,
            "baseline_delay_s": math.nan, "delay_imposed_s": math.nan, "_base_vehicle_steps": 0.0,
            "_base_speed_sum": 0.0}  # fmt: skip


ROWS = [
    _row(True, True, False, math.inf, 0.5),  # one car left the road, the other hit traffic
    _row(False, True, False, 1.0, 0.2),  # hit traffic; the two learned cars came close too
    _row(False, True, False, math.inf, 3.0),
    _row(False, False, False, 2.0, 2.0),  # success
]


def test_collision_kinds_can_sum_past_100_percent_and_any_counts_each_episode_once() -> None:
    result = summarise_level("heavy", ROWS, ttc_threshold_s=1.5, step_length_s=0.1)
    assert (result.collision_course, result.collision_traffic, result.collision_agent) == (0.25, 0.75, 0.0)
    assert result.collision_any == 0.75
    assert result.success + result.collision_any <= 1.0


def test_ttc_below_the_threshold_is_split_into_car_car_and_traffic() -> None:
    result = summarise_level("heavy", ROWS, ttc_threshold_s=1.5, step_length_s=0.1)
    assert result.ttc_below_agent == 0.25  # only the second episode's cars came within 1.5 s of each other
    assert result.ttc_below_traffic == 0.5
    assert result.ttc_below == 0.5  # either


def test_the_table_has_both_ttc_columns_and_says_why_kinds_can_overlap(tmp_path: Path) -> None:
    result = summarise_level("heavy", ROWS, ttc_threshold_s=1.5, step_length_s=0.1)
    text = sumo_markdown([result], "t", 1.5)
    header = text.splitlines()[2]
    for label in ("coll. any", "TTC car-car < threshold", "TTC traffic < threshold"):
        assert f"| {label} |" in header
    assert "| TTC < threshold |" not in header
    assert "can sum past 100 %" in text and "one car can hit traffic while the other leaves the road" in text
    row = dict(zip([label for _, label, _ in TABLE_COLUMNS], text.splitlines()[4].strip("|").split(" | "),
                   strict=True))
    assert (row["coll. any"].strip(), row["TTC car-car < threshold"].strip()) == ("75.0%", "25.0%")
    paths = write_sumo_report([result], tmp_path, title="t", ttc_threshold_s=1.5)
    columns = read_csv_columns(paths["csv"])
    assert columns["ttc_below_agent"] == ["0.25"] and columns["ttc_below_traffic"] == ["0.5"]
    assert columns["collision_any"] == ["0.75"]
    assert paths["figure"].is_file()
