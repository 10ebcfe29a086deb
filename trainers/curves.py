"""``curves.png``: a run's training curves, drawn from its ``metrics.csv``.

Three panels against the iteration: the success rate (all agents reached their goals)
with each agent's goal-reach rate, each agent's episode return and each agent's episode
length. Each series is drawn raw (thin) and as a moving mean over
:data:`SMOOTHING` iterations (bold); iterations in which no episode ended (``nan``) are
left out of both. Where the stage changes (IATRPO: stage 1 solo, stage 2 multi-agent) a
dotted vertical line marks the first iteration of the new stage.

The trainer (:func:`trainers.run.run_training`) writes the picture when a call ends (the
run finished, its iteration budget ran out or it was stopped) and, during training, at
most every :data:`REDRAW_INTERVAL_S` seconds (:meth:`CurveWriter.maybe_write`); always
atomically (:mod:`simcore.atomic`). The figure is a :class:`matplotlib.figure.Figure`
without pyplot (no display, no global state), and matplotlib is imported only when a
picture is drawn, so importing the trainer stays light. The evaluation's mean-over-seeds
Figure 7 is :func:`evaluation.figures.plot_training_curves` (the trainer may not import
the evaluation layer; this module draws one run, that one many).
"""

from __future__ import annotations

import contextlib
import csv
import io
import itertools
import time
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from simcore.atomic import atomic_write_bytes

CURVES_FILE = "curves.png"
SMOOTHING = 10
"""Iterations in the moving mean of each curve."""
REDRAW_INTERVAL_S = 30.0
"""Least wall time between two pictures drawn during training. One picture takes about 0.4 s
(550 or 1,300 iterations; matplotlib's import adds 0.4 s to the first), so this costs the
trainer about 1.5 % of its time (timed: :func:`write_curves` on copies of
``results/paper-reproduction/runs/R3-matrpo-s3`` and ``C2-iatrpo-s0``, median of 5, load 3 on 2 cores)."""


def curves_path(run_dir: str | Path) -> Path:
    return Path(run_dir) / CURVES_FILE


def read_metrics(metrics_csv: str | Path) -> dict[str, np.ndarray]:
    """The numeric columns of ``metrics.csv`` as float arrays (empty or unparsable cells are ``nan``)."""
    with Path(metrics_csv).open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            raise ValueError(f"{metrics_csv} is empty (no header row)")
        rows = [r for r in reader if len(r) == len(header)]
    table = np.full((len(rows), len(header)), np.nan)
    for i, row in enumerate(rows):
        for j, cell in enumerate(row):
            with contextlib.suppress(ValueError):  # an empty cell stays nan
                table[i, j] = float(cell)
    return {name: table[:, j] for j, name in enumerate(header)}


def agents_of(columns: dict[str, np.ndarray]) -> list[str]:
    """The agent names of a metrics table, from its ``return_<agent>`` columns, in column order."""
    return [name[len("return_"):] for name in columns if name.startswith("return_")]


def moving_mean(values: np.ndarray, window: int) -> np.ndarray:
    """The mean of the finite values among the last ``window`` (``nan`` where there are none)."""
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    finite = np.isfinite(values)
    sums = np.concatenate([[0.0], np.cumsum(np.where(finite, values, 0.0))])
    counts = np.concatenate([[0], np.cumsum(finite)])
    hi = np.arange(1, values.size + 1)
    lo = np.maximum(hi - window, 0)
    n = counts[hi] - counts[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, (sums[hi] - sums[lo]) / np.maximum(n, 1), np.nan)


def stage_starts(columns: dict[str, np.ndarray]) -> list[tuple[float, int]]:
    """``(iteration, stage)`` of every iteration whose stage differs from the one before it."""
    iteration = columns["iteration"]
    return [(float(iteration[rows.start]), int(columns["stage"][rows.start])) for rows in _segments(columns)[1:]]


def _segments(columns: dict[str, np.ndarray]) -> list[slice]:
    """The row ranges of one stage each (one range when there is no ``stage`` column)."""
    n = columns["iteration"].size
    stage = columns.get("stage")
    if stage is None or n < 2:
        return [slice(0, n)]
    cuts = [0, *(np.flatnonzero(stage[1:] != stage[:-1]) + 1).tolist(), n]
    return [slice(a, b) for a, b in itertools.pairwise(cuts)]


def _series(ax: Any, x: np.ndarray, y: np.ndarray, segments: list[slice], colour: str, label: str,
            scale: float = 1.0, style: str = "-") -> None:
    """``y`` raw (thin) and smoothed (bold) per stage, so no line or mean runs across a stage change."""
    for k, rows in enumerate(segments):
        xs, ys = x[rows], y[rows]
        keep = np.isfinite(ys)
        ax.plot(xs[keep], scale * ys[keep], style, color=colour, lw=0.6, alpha=0.35)
        smooth = moving_mean(ys, SMOOTHING)
        keep = np.isfinite(smooth)
        ax.plot(xs[keep], scale * smooth[keep], style, color=colour, lw=1.6, label=label if k == 0 else None)


def draw_curves(columns: dict[str, np.ndarray], title: str = "", colours: Mapping[str, str] | None = None) -> Any:
    """The figure of :func:`write_curves` (a :class:`matplotlib.figure.Figure`); ``colours``: one
    matplotlib colour per agent (default: matplotlib's cycle)."""
    from matplotlib.figure import Figure

    if "iteration" not in columns:
        raise ValueError(f"metrics table has no column 'iteration'; columns: {sorted(columns)}")
    agents = agents_of(columns)
    palette = [(colours or {}).get(agent, f"C{k}") for k, agent in enumerate(agents)]
    x = columns["iteration"]
    segments = _segments(columns)
    fig = Figure(figsize=(13.0, 3.6), layout="constrained")
    success, returns, lengths = fig.subplots(1, 3)
    if "success_rate" in columns:
        _series(success, x, columns["success_rate"], segments, "k", "success (all agents)", 100.0)
    for agent, colour in zip(agents, palette, strict=True):
        if f"reach_{agent}" in columns:
            _series(success, x, columns[f"reach_{agent}"], segments, colour, f"{agent} reached its goal", 100.0, "--")
        _series(returns, x, columns[f"return_{agent}"], segments, colour, agent)
        if f"ep_len_{agent}" in columns:
            _series(lengths, x, columns[f"ep_len_{agent}"], segments, colour, agent)
    success.set_ylim(-3, 103)
    panels = ((success, "success rate", "episodes (%)"), (returns, "episode return", "return per agent"),
              (lengths, "episode length", "steps the agent was active"))
    starts = stage_starts(columns)
    if starts and x.size:  # name the first stage too
        first = columns["stage"][0]
        starts = [(float(x[0]), int(first)), *starts]
    for ax, name, ylabel in panels:
        has_data = any(len(line.get_xdata()) for line in ax.get_lines())
        for k, (at, stage) in enumerate(starts):
            if k:  # the first stage starts at the left edge
                ax.axvline(at, color="0.3", ls=":", lw=1.0)
            ax.annotate(f"stage {stage}", (at, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -3),
                        textcoords="offset points", va="top", fontsize=8, color="0.3")
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("iteration")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if x.size:  # the stage labels stay inside the panel, drawn or not
            pad = 0.5 if x.size == 1 else 0.0
            ax.set_xlim(x[0] - pad, x[-1] + pad)
        if has_data:
            ax.legend(fontsize=7, loc="best")
        else:
            ax.text(0.5, 0.5, "no episode has ended yet", transform=ax.transAxes, ha="center", va="center",
                    color="0.4")
    note = f"thin: per iteration; bold: mean of the last {SMOOTHING} iterations"
    fig.suptitle(f"{title}   ({note})" if title else note, fontsize=10)
    return fig


def write_curves(run_dir: str | Path, title: str = "", colours: Mapping[str, str] | None = None) -> Path:
    """Draw ``run_dir/metrics.csv`` into ``run_dir/curves.png`` (atomically); returns the PNG's path."""
    root = Path(run_dir)
    fig = draw_curves(read_metrics(root / "metrics.csv"), title, colours)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    return atomic_write_bytes(curves_path(root), buffer.getvalue())


class CurveWriter:
    """Writes a run's ``curves.png``: on :meth:`write` always, on :meth:`maybe_write` at most every ``interval_s``.

    Drawing never stops training: an error while drawing becomes a :class:`RuntimeWarning`
    naming the file (the metrics, which the picture only shows, are already written)."""

    def __init__(self, run_dir: str | Path, title: str = "", colours: Mapping[str, str] | None = None,
                 interval_s: float = REDRAW_INTERVAL_S) -> None:
        self.run_dir = Path(run_dir)
        self.title = title
        self.colours = colours
        self.interval_s = interval_s
        self.last = time.monotonic()

    def write(self) -> Path | None:
        self.last = time.monotonic()
        try:
            return write_curves(self.run_dir, self.title, self.colours)
        except (OSError, ValueError, RuntimeError) as error:
            warnings.warn(f"could not draw {curves_path(self.run_dir)}: {error}", RuntimeWarning, stacklevel=2)
            return None

    def maybe_write(self) -> Path | None:
        """:meth:`write` if ``interval_s`` seconds have passed since the last picture, else nothing."""
        if time.monotonic() - self.last < self.interval_s:
            return None
        return self.write()
