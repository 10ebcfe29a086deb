"""The cross-play heatmap: success (%) of every (slot-0 run, other-slots run) cell, annotated.

Drawn on a :class:`matplotlib.figure.Figure` (no pyplot), saved with
:func:`evaluation.figures.save_figure`; the matrix is written beside it as CSV (one row
per slot-0 run, one column per other-slots run), as every figure of the evaluation is.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from evaluation.figures import save_figure
from evaluation.files import write_csv


def plot_cross_play(
    success: np.ndarray, labels: Sequence[str], agent_names: Sequence[str], env_name: str, png: Path,
    marked: np.ndarray | None = None,
) -> tuple[Path, Path]:
    """The heatmap of ``success [K, K]`` (fractions; row: the run in slot 0, column: the run in the
    other slots) as ``png`` and the matrix in % as ``png`` with ``.csv``; returns both paths.

    ``marked`` (``[K, K]`` bool): cells whose runs trained together, starred and named in the title."""
    success = 100 * np.asarray(success, dtype=float)
    k = len(success)
    if success.shape != (k, k) or len(labels) != k or k < 1:
        raise ValueError(f"success must be a square [K, K] matrix with K = {len(labels)} labels, got {success.shape}")
    marked = np.zeros((k, k), bool) if marked is None else np.asarray(marked, dtype=bool)
    if marked.shape != (k, k):
        raise ValueError(f"marked must be [K, K] like success, got {marked.shape}")
    off_mask = ~np.eye(k, dtype=bool)
    diag = float(np.diag(success).mean())
    off = (float(success[off_mask].mean()), float(success[off_mask].std())) if k > 1 else (np.nan, np.nan)
    size = 1.6 + 0.75 * k
    fig = Figure(figsize=(size + 1.2, size))
    ax = fig.subplots()
    image = ax.imshow(success, vmin=0.0, vmax=100.0, cmap="viridis")
    for i in range(k):
        for j in range(k):
            value = success[i, j]
            ax.text(j, i, f"{value:.0f}" + ("*" if marked[i, j] else ""), ha="center", va="center", fontsize=8,
                    color="k" if value > 60 else "w", fontweight="bold" if i == j else "normal")
    ax.set_xticks(np.arange(k), labels, rotation=45, ha="right", fontsize=7)
    ax.set_yticks(np.arange(k), labels, fontsize=7)
    others = "slots " + ", ".join(agent_names[1:]) if len(agent_names) > 2 else agent_names[1]
    ax.set_xlabel(f"run playing {others}")
    ax.set_ylabel(f"run playing {agent_names[0]}")
    ax.set_title(f"{env_name} cross-play success (%)\nself-play (diagonal) {diag:.1f}, "
                 f"cross-play {off[0]:.1f} ± {off[1]:.1f}"
                 + ("\n* trained together (partner in training), not held out" if marked.any() else ""), fontsize=9)
    fig.colorbar(image, ax=ax, fraction=0.046, pad=0.04, label="success (%)")
    csv = write_csv(png.with_suffix(".csv"), ["row_run", *labels],
                    [[label, *success[i]] for i, label in enumerate(labels)])
    return save_figure(fig, png), csv
