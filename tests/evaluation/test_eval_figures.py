"""Figures: each PNG is written with its data as CSV, and the CSV holds what was drawn."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from evaluation_fakes import GoalSeeker, replay, write_metrics_csv

from evaluation.figures import (
    agent_colours,
    clipped_errors,
    plot_compromise,
    plot_first_arrival,
    plot_training_curves,
    plot_trajectories,
)
from simcore.registry import make_scenario


def rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def is_png(path: Path) -> bool:
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_colours_come_from_the_domain() -> None:
    assert agent_colours(make_scenario("R3")) == {"left": "tab:orange", "right": "tab:blue", "bottom": "tab:gray"}
    assert agent_colours(make_scenario("C2")) == {"bottom": "tab:orange", "top": "tab:blue"}


def test_a_scenario_of_no_domain_gets_the_fallback_colours() -> None:
    scenario = dataclasses.replace(make_scenario("R3"), name="R3-unregistered")
    assert agent_colours(scenario) == {"left": "tab:orange", "right": "tab:blue", "bottom": "tab:gray"}


def test_training_curves_average_seeds_and_mark_stage_two(tmp_path: Path) -> None:
    agents = ("bottom", "top")
    iatrpo = [write_metrics_csv(tmp_path / f"i{s}.csv", agents, iterations=10, seed=s, stages=True) for s in (0, 1)]
    matrpo = [write_metrics_csv(tmp_path / "m0.csv", agents, iterations=6, seed=2)]
    png, data = plot_training_curves({"iatrpo": iatrpo, "matrpo": matrpo}, agents,
                                     agent_colours(make_scenario("C2-fixed")), tmp_path / "curves.png", "C2-fixed")
    assert is_png(png)
    table = rows(data)
    assert len(table) == 2 * 10 + 2 * 6
    first = next(r for r in table if r["algo"] == "iatrpo" and r["agent"] == "top" and r["iteration"] == "3")
    want = [float(rows(p)[3]["ep_len_top"]) for p in iatrpo]
    assert float(first["mean_ep_len"]) == pytest.approx(np.mean(want), rel=1e-5)
    assert float(first["std_ep_len"]) == pytest.approx(np.std(want), rel=1e-4, abs=1e-4)
    assert first["seeds"] == "2"
    success = [100 * float(rows(p)[3]["success_rate"]) for p in iatrpo]  # the success curve's data, in %
    assert float(first["mean_success_pct"]) == pytest.approx(np.mean(success), rel=1e-5)
    assert float(first["std_success_pct"]) == pytest.approx(np.std(success), rel=1e-4, abs=1e-4)


def test_missing_column_is_named(tmp_path: Path) -> None:
    path = write_metrics_csv(tmp_path / "m.csv", ("a",))
    with pytest.raises(ValueError, match="no column 'ep_len_b'"):
        plot_training_curves({"x": [path]}, ("a", "b"), {"a": "r", "b": "g"}, tmp_path / "c.png", "t")


def test_error_bars_stay_within_0_and_100_percent() -> None:
    low, high = clipped_errors([5.0, 50.0, 97.0, 0.0], [10.0, 10.0, 10.0, 0.0])
    np.testing.assert_allclose(low, [5.0, 10.0, 10.0, 0.0])
    np.testing.assert_allclose(high, [10.0, 10.0, 3.0, 0.0])
    means = np.array([5.0, 50.0, 97.0])
    assert ((means - low[:3]) >= 0).all() and ((means + high[:3]) <= 100).all()


def test_bars_write_percentages(tmp_path: Path) -> None:
    colours = agent_colours(make_scenario("R2"))
    data = {"iatrpo": {"left": (0.5, 0.1), "right": (0.5, 0.1)}, "matrpo": {"left": (0.9, 0.05), "right": (0.1, 0.05)}}
    png, table = plot_first_arrival(data, colours, tmp_path / "first.png", "R2")
    assert is_png(png)
    got = {(r["group"], r["agent"]): float(r["first_arrival_mean_pct"]) for r in rows(table)}
    assert got[("matrpo", "left")] == pytest.approx(90.0)
    png, table = plot_compromise({"iatrpo": {"left": (0.3, 0.0), "right": (0.7, 0.0)}}, colours,
                                 tmp_path / "share.png", "R2")
    assert is_png(png) and len(rows(table)) == 2


def test_trajectory_plot_holds_both_policies(tmp_path: Path) -> None:
    policies = [GoalSeeker(a) for a in ("left", "right", "bottom")]
    change = replay("R3", policies, 8, seed=0)
    e = change.showcase_episode()
    assert change.full.trajectories is not None and change.single.trajectories is not None
    full = [change.full.trajectories.path(e, a) for a in range(3)]
    single = [change.single.trajectories.path(e, a) for a in range(3)]
    scenario = make_scenario("R3")
    png, table = plot_trajectories(scenario, full, single, change.full.goals[e],
                                   agent_colours(scenario), tmp_path / "traj.png", "R3")
    assert is_png(png)
    table_rows = rows(table)
    assert len(table_rows) == sum(len(p) for p in full + single)
    assert {r["policy"] for r in table_rows} == {"multi-agent", "single-agent"}


def test_filmstrip_and_gif_of_a_successful_episode(tmp_path: Path) -> None:
    from PIL import Image

    from evaluation.films import save_episode_pictures

    policies = [GoalSeeker("left", cruise=0.7), GoalSeeker("right", cruise=0.9)]
    paths, seed, success = save_episode_pictures(make_scenario("R2", max_steps=80), policies, tmp_path / "R2-iatrpo",
                                                 seed=0, tries=10)
    assert success and 0 <= seed < 10
    strip, gif = paths
    assert strip.name == "R2-iatrpo-filmstrip.png" and is_png(strip)
    with Image.open(gif) as image:
        assert image.format == "GIF" and image.n_frames > 5
