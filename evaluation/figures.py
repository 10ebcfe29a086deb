"""The evaluation's figures: each a PNG with the data drawn in it beside it as CSV.

* :func:`plot_training_curves` - mean episode length per agent against iteration, one
  panel per algorithm, mean over seeds with a ±std band (the paper's Figure 7); IATRPO's
  curve covers both stages and marks where stage 2 begins;
* :func:`plot_first_arrival` - each agent's first-arrival share per algorithm (Figure 5);
* :func:`plot_compromise` - each agent's share of the trajectory change (Figure 4);
* :func:`plot_trajectories` - one episode, SA-only paths dashed, multi-agent paths solid,
  starts as dots and goals as stars in the agents' colours (Figures 2 and 3).

Figures are drawn on :class:`matplotlib.figure.Figure` objects directly (no pyplot), so
they need no display, hold no global state and are safe in worker processes. Every
function returns the paths it wrote.
"""

from __future__ import annotations

import contextlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from evaluation.files import read_csv_columns, to_floats, write_csv
from simcore.domain import DomainError, domain_of
from simcore.scenario import Scenario

FALLBACK_COLOURS = ("tab:orange", "tab:blue", "tab:gray", "tab:green", "tab:red", "tab:purple")
DPI = 120


def agent_colours(scenario: Scenario) -> dict[str, str]:
    """A colour per agent of ``scenario``: its domain's (:attr:`simcore.domain.Domain.agent_colours`),
    else from :data:`FALLBACK_COLOURS` (a scenario of no registered domain, an agent it gives none)."""
    colours: Mapping[str, str] = {}
    with contextlib.suppress(DomainError):
        colours = domain_of(scenario.name).agent_colours
    fallback = FALLBACK_COLOURS
    return {a: colours.get(a, fallback[i % len(fallback)]) for i, a in enumerate(scenario.agent_names)}


def save_figure(fig: Figure, png: Path, *, dpi: int = DPI, tight: bool = True) -> Path:
    """Write ``fig`` as the PNG ``png`` atomically (a temporary file moved into place); returns ``png``."""
    png.parent.mkdir(parents=True, exist_ok=True)
    tmp = png.with_name(f".{png.stem}.tmp.png")
    fig.savefig(tmp, dpi=dpi, bbox_inches="tight" if tight else None)
    tmp.replace(png)
    return png


# ------------------------------------------------------------------ training curves
def read_curve(metrics_csv: Path, agents: Sequence[str]) -> dict[str, np.ndarray]:
    """``iteration``, ``stage`` (0 if absent) and ``ep_len_<agent>`` columns of a metrics CSV."""
    columns = read_csv_columns(metrics_csv)
    for name in ("iteration", *(f"ep_len_{a}" for a in agents)):
        if name not in columns:
            raise ValueError(f"metrics CSV {metrics_csv} has no column {name!r}; columns: {sorted(columns)}")
    out = {"iteration": np.asarray(to_floats(columns["iteration"]))}
    out["stage"] = np.asarray(to_floats(columns["stage"])) if "stage" in columns else np.zeros_like(out["iteration"])
    for a in agents:
        out[a] = np.asarray(to_floats(columns[f"ep_len_{a}"]))
    return out


def _mean_over_seeds(curves: Sequence[Mapping[str, np.ndarray]], agent: str) -> tuple[np.ndarray, ...]:
    iterations = np.unique(np.concatenate([c["iteration"] for c in curves]))
    table = np.full((len(curves), len(iterations)), np.nan)
    for row, c in enumerate(curves):
        table[row, np.searchsorted(iterations, c["iteration"])] = c[agent]
    valid = np.isfinite(table)
    count = valid.sum(axis=0)
    total = np.where(valid, table, 0.0).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        var = np.where(valid, (table - mean) ** 2, 0.0).sum(axis=0) / np.maximum(count, 1)
    return iterations, mean, np.sqrt(np.where(count > 0, var, np.nan)), count


def plot_training_curves(
    metrics: Mapping[str, Sequence[Path]],
    agents: Sequence[str],
    colours: Mapping[str, str],
    png: Path,
    title: str,
) -> list[Path]:
    """Figure 7: ``metrics`` maps an algorithm to its runs' metrics CSVs (one per seed)."""
    algos = [a for a in metrics if metrics[a]]
    if not algos:
        raise ValueError("plot_training_curves needs at least one metrics CSV")
    fig = Figure(figsize=(4.2 * len(algos), 3.2))
    axes = fig.subplots(1, len(algos), squeeze=False)[0]
    rows: list[list[Any]] = []
    for ax, algo in zip(axes, algos, strict=True):
        curves = [read_curve(p, agents) for p in metrics[algo]]
        for agent in agents:
            it, mean, std, count = _mean_over_seeds(curves, agent)
            ax.plot(it, mean, color=colours[agent], label=agent, lw=1.5)
            if len(curves) > 1:
                ax.fill_between(it, mean - std, mean + std, color=colours[agent], alpha=0.2, lw=0)
            rows += [[algo, agent, int(i), m, s, int(c)] for i, m, s, c in zip(it, mean, std, count, strict=True)]
        stage2 = [c["iteration"][c["stage"] == 2].min() for c in curves if (c["stage"] == 2).any()]
        if stage2:
            ax.axvline(min(stage2), color="k", ls=":", lw=1)
            ax.text(min(stage2), ax.get_ylim()[1], " stage 2", va="top", fontsize=8)
        ax.set_title(f"{algo} ({len(curves)} seed{'s' if len(curves) > 1 else ''})")
        ax.set_xlabel("iteration")
        ax.set_ylabel("mean episode length (steps)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    csv_path = png.with_suffix(".csv")
    write_csv(csv_path, ["algo", "agent", "iteration", "mean_ep_len", "std_ep_len", "seeds"], rows)
    return [save_figure(fig, png), csv_path]


# ------------------------------------------------------------------ bars
def _grouped_bars(
    data: Mapping[str, Mapping[str, tuple[float, float]]],
    colours: Mapping[str, str],
    png: Path,
    title: str,
    ylabel: str,
    value_name: str,
) -> list[Path]:
    groups = list(data)
    agents = list(dict.fromkeys(a for g in groups for a in data[g]))
    if not groups or not agents:
        raise ValueError(f"no data to plot for {title!r}")
    fig = Figure(figsize=(1.2 + 1.4 * len(groups) * max(1, len(agents)) / 2, 3.2))
    ax = fig.subplots()
    width = 0.8 / len(agents)
    rows: list[list[Any]] = []
    for k, agent in enumerate(agents):
        means = [100 * data[g].get(agent, (np.nan, np.nan))[0] for g in groups]
        stds = [100 * data[g].get(agent, (np.nan, np.nan))[1] for g in groups]
        x = np.arange(len(groups)) + (k - (len(agents) - 1) / 2) * width
        ax.bar(x, means, width, yerr=stds, color=colours.get(agent, "tab:gray"), label=agent, capsize=3)
        rows += [[g, agent, m, s] for g, m, s in zip(groups, means, stds, strict=True)]
    ax.set_xticks(np.arange(len(groups)), groups)
    ax.set_ylim(0, 105)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    csv_path = png.with_suffix(".csv")
    write_csv(csv_path, ["group", "agent", f"{value_name}_mean_pct", f"{value_name}_std_pct"], rows)
    return [save_figure(fig, png), csv_path]


def plot_first_arrival(
    data: Mapping[str, Mapping[str, tuple[float, float]]], colours: Mapping[str, str], png: Path, title: str
) -> list[Path]:
    """Figure 5: ``data[algo][agent] = (mean, std)`` first-arrival share (fractions) over seeds."""
    return _grouped_bars(data, colours, png, title, "reached its goal first (%)", "first_arrival")


def plot_compromise(
    data: Mapping[str, Mapping[str, tuple[float, float]]], colours: Mapping[str, str], png: Path, title: str
) -> list[Path]:
    """Figure 4: ``data[group][agent] = (mean, std)`` share of the total Fréchet distance (fractions)."""
    return _grouped_bars(data, colours, png, title, "share of trajectory change (%)", "frechet_share")


# ------------------------------------------------------------------ trajectories
def draw_course(ax: Any, scenario: Scenario) -> None:
    """The course rectangle and, for the lane change, its lane lines."""
    xmin, xmax, ymin, ymax = scenario.bounds
    ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, fill=False, lw=1.5, color="k"))
    config = getattr(scenario, "config", None)
    lanes, width = getattr(config, "lanes", None), getattr(config, "lane_width", None)
    if lanes and width:
        for k in range(1, int(lanes)):
            ax.plot([xmin, xmax], [ymin + k * width] * 2, color="0.6", ls=(0, (6, 6)), lw=0.8)
    pad = 0.05 * max(xmax - xmin, ymax - ymin)
    ax.set_xlim(xmin - pad, xmax + pad)
    ax.set_ylim(ymin - pad, ymax + pad)
    ax.set_aspect("equal")


def plot_trajectories(
    scenario: Scenario,
    full: Sequence[np.ndarray],
    single: Sequence[np.ndarray] | None,
    goals: np.ndarray,
    colours: Mapping[str, str],
    png: Path,
    title: str,
) -> list[Path]:
    """One episode: ``full[a]`` (solid) and ``single[a]`` (dashed, SA-only) paths ``[L, 2]``, ``goals [A, 2]``."""
    agents = scenario.agent_names
    if len(full) != len(agents) or (single is not None and len(single) != len(agents)) or len(goals) != len(agents):
        raise ValueError(f"need one path and one goal per agent {agents}")
    xmin, xmax, ymin, ymax = scenario.bounds
    aspect = (xmax - xmin) / (ymax - ymin)
    fig = Figure(figsize=(min(10.0, 3.2 * aspect + 1.5), 3.6))
    ax = fig.subplots()
    draw_course(ax, scenario)
    rows: list[list[Any]] = []
    for a, name in enumerate(agents):
        colour = colours[name]
        kinds = [("multi-agent", full[a], "-")]
        if single is not None:
            kinds.append(("single-agent", single[a], "--"))
        for kind, path, style in kinds:
            ax.plot(path[:, 0], path[:, 1], style, color=colour, lw=1.6)
            rows += [[name, kind, t, x, y] for t, (x, y) in enumerate(path)]
        ax.plot(*full[a][0], "o", color=colour, ms=6)
        ax.plot(*goals[a], "*", color=colour, ms=16, mec="k", mew=0.6)
    handles = [Line2D([], [], color=colours[name], lw=3, label=name) for name in agents]
    handles.append(Line2D([], [], color="k", ls="-", label="multi-agent"))
    if single is not None:
        handles.append(Line2D([], [], color="k", ls="--", label="single-agent (SA only)"))
    ax.set_title(title)
    ax.legend(handles=handles, fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    csv_path = png.with_suffix(".csv")
    write_csv(csv_path, ["agent", "policy", "step", "x", "y"], rows)
    return [save_figure(fig, png), csv_path]
