"""``curves.png``: written into every run folder from its metrics.csv (trainers.curves)."""

from __future__ import annotations

import io
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from trainers.api import train
from trainers.curves import CurveWriter, draw_curves, moving_mean, read_metrics, stage_starts, write_curves

TINY = {"num_envs": 4, "rollout_steps": 8, "iterations": 3, "stage1_iterations": 2, "stage2_iterations": 2,
        "hidden": [16, 16], "vf_iters": 2, "vf_minibatches": 2, "checkpoint_every": 1, "tensorboard": False}


def _png_size(path: Path) -> tuple[int, int]:
    with Image.open(path) as image:
        assert image.format == "PNG"
        return image.size


@pytest.mark.parametrize("algo", ["iatrpo", "matrpo"])
def test_a_tiny_run_leaves_curves_png_in_its_folder(tmp_path: Path, algo: str) -> None:
    run_dir = train("R2", algo, 0, tmp_path / "run", TINY, progress=False)
    width, height = _png_size(run_dir / "curves.png")
    assert width > 800 and height > 250
    assert not list(run_dir.glob(".*.tmp*"))  # written atomically: no temporary file is left


def test_a_run_stopped_by_its_budget_has_curves_of_what_it_did(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    train("R2", "matrpo", 0, run_dir, TINY, progress=False, stop_after=1)
    assert not (run_dir / "DONE").exists()
    assert (run_dir / "curves.png").is_file()


def _table(stages: list[int], success: list[float]) -> dict[str, np.ndarray]:
    n = len(stages)
    return {"iteration": np.arange(1, n + 1, dtype=float), "stage": np.asarray(stages, dtype=float),
            "success_rate": np.asarray(success), "return_a": np.linspace(-1, 1, n), "ep_len_a": np.full(n, 9.0),
            "reach_a": np.asarray(success), "return_b": np.zeros(n), "ep_len_b": np.full(n, 7.0),
            "reach_b": np.asarray(success)}


def test_stage_boundaries_are_found_and_marked_on_every_panel() -> None:
    columns = _table([1, 1, 1, 2, 2], [0.0, 0.5, math.nan, 1.0, 1.0])
    assert stage_starts(columns) == [(4.0, 2)]
    assert stage_starts(_table([0, 0, 0], [0.0, 0.0, 0.0])) == []
    fig = draw_curves(columns, "R2 iatrpo seed 0")
    panels = fig.axes
    assert [ax.get_title() for ax in panels] == ["success rate", "episode return", "episode length"]
    for ax in panels:
        labels = {text.get_text() for text in ax.texts}
        assert labels == {"stage 1", "stage 2"}
        assert ax.get_xlabel() == "iteration" and ax.get_ylabel()
        assert any(list(line.get_xdata()) == [4.0, 4.0] for line in ax.get_lines())  # the boundary line
    legend = [t.get_text() for t in panels[0].get_legend().get_texts()]
    assert legend == ["success (all agents)", "a reached its goal", "b reached its goal"]


def test_no_line_or_mean_runs_across_a_stage_change() -> None:
    fig = draw_curves(_table([1, 1, 2, 2], [0.0, 0.0, 1.0, 1.0]))
    success = fig.axes[0]
    black = [line for line in success.get_lines() if line.get_color() == "k"]
    assert [list(line.get_xdata()) for line in black] == [[1.0, 2.0]] * 2 + [[3.0, 4.0]] * 2
    assert max(max(line.get_ydata()) for line in black[:2]) == 0.0  # stage 1 mean is not pulled up by stage 2


def test_moving_mean_skips_nan_and_uses_the_last_window_values() -> None:
    values = np.array([1.0, math.nan, 3.0, 5.0, math.nan])
    np.testing.assert_allclose(moving_mean(values, 2), [1.0, 1.0, 3.0, 4.0, 5.0])
    assert np.isnan(moving_mean(np.array([math.nan, math.nan]), 3)).all()
    with pytest.raises(ValueError, match="window"):
        moving_mean(values, 0)


def test_read_metrics_reads_nan_and_drops_torn_rows(tmp_path: Path) -> None:
    csv_file = tmp_path / "metrics.csv"
    csv_file.write_text("iteration,stage,success_rate,return_a\n1,0,nan,0.5\n2,0,0.25,1\n3,0\n")
    columns = read_metrics(csv_file)
    assert list(columns["iteration"]) == [1.0, 2.0]
    assert np.isnan(columns["success_rate"][0]) and columns["success_rate"][1] == 0.25
    path = write_curves(tmp_path)
    assert path == tmp_path / "curves.png" and _png_size(path)[0] > 800


def test_a_picture_that_cannot_be_drawn_warns_and_does_not_stop_training(tmp_path: Path) -> None:
    writer = CurveWriter(tmp_path / "no-such-run")
    with pytest.warns(RuntimeWarning, match="curves.png"):
        assert writer.write() is None


def test_maybe_write_draws_at_most_once_per_interval(tmp_path: Path) -> None:
    (tmp_path / "metrics.csv").write_text("iteration,stage,success_rate,return_a\n1,0,0.5,1\n")
    writer = CurveWriter(tmp_path, interval_s=3600.0)
    assert writer.maybe_write() is None and not (tmp_path / "curves.png").exists()
    writer.interval_s = 0.0
    assert writer.maybe_write() == tmp_path / "curves.png"


def test_iterations_without_an_ended_episode_say_so_and_draw_cleanly() -> None:
    columns = _table([1, 1, 2], [math.nan] * 3)
    for name in ("return_a", "return_b", "ep_len_a", "ep_len_b"):
        columns[name] = np.full(3, math.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "constrained_layout not applied" from labels outside the panels
        fig = draw_curves(columns)
        fig.savefig(io.BytesIO(), format="png")
    for ax in fig.axes:
        assert [t.get_text() for t in ax.texts if t.get_text().startswith("no episode")] == ["no episode has ended yet"]
        assert ax.get_legend() is None
