"""The evaluation's figures: each a PNG with the data drawn in it beside it as CSV.

* :func:`plot_training_curves` - per algorithm (a column each) the training success rate
  (top) and the mean episode length per agent (bottom, the paper's Figure 7) against the
  iteration, mean over seeds with a ±std band; IATRPO's curves cover both stages and mark
  where stage 2 begins;
* :func:`plot_first_arrival` - each agent's first-arrival share per algorithm (Figure 5);
* :func:`plot_compromise` - each agent's share of the trajectory change (Figure 4);
  both bar charts draw ±std over seeds as error bars clipped to 0-100 % (a share cannot
  leave that range; the CSV keeps the unclipped std) and say so under the bars;
* :func:`plot_trajectories` - one episode, SA-only paths dashed, multi-agent paths solid,
  starts as dots and goals as stars in the agents' colours (Figures 2 and 3), axes in the
  paper's length units.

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
from simcore.atomic import atomic_write
from simcore.domain import DomainError, domain_of
from simcore.scenario import Scenario

FALLBACK_COLOURS = ("tab:orange", "tab:blue", "tab:gray", "tab:green", "tab:red", "tab:purple")
DPI = 120
LENGTH_UNIT = "paper length units"
"""The unit of positions: the paper's (the lane change's lane width is 1; SUMO maps it to 3.5 m)."""


def agent_colours(scenario: Scenario) -> dict[str, str]:
    """A colour per agent of ``scenario``: its domain's (:attr:`simcore.domain.Domain.agent_colours`),
    else from :data:`FALLBACK_COLOURS` (a scenario of no registered domain, an agent it gives none)."""
    colours: Mapping[str, str] = {}
    with contextlib.suppress(DomainError):
        colours = domain_of(scenario.name).agent_colours
    fallback = FALLBACK_COLOURS
    return {a: colours.get(a, fallback[i % len(fallback)]) for i, a in enumerate(scenario.agent_names)}


def save_figure(fig: Figure, png: Path, *, dpi: int = DPI, tight: bool = True) -> Path:
    """Write ``fig`` as the PNG ``png`` atomically (:func:`simcore.atomic.atomic_write`); returns ``png``."""
    return atomic_write(png, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi,
                                                     bbox_inches="tight" if tight else None))


# ------------------------------------------------------------------ training curves
SUCCESS = "success_rate"
"""The key of the training success rate in :func:`read_curve`'s result (``nan`` where the CSV has none)."""


def read_curve(metrics_csv: Path, agents: Sequence[str]) -> dict[str, np.ndarray]:
    """``iteration``, ``stage`` (0 if absent), ``success_rate`` and ``ep_len_<agent>`` (as ``<agent>``) of a
    metrics CSV."""
    columns = read_csv_columns(metrics_csv)
    for name in ("iteration", *(f"ep_len_{a}" for a in agents)):
        if name not in columns:
            raise ValueError(f"metrics CSV {metrics_csv} has no column {name!r}; columns: {sorted(columns)}")
    out = {"iteration": np.asarray(to_floats(columns["iteration"]))}
    out["stage"] = np.asarray(to_floats(columns["stage"])) if "stage" in columns else np.zeros_like(out["iteration"])
    for a in agents:
        out[a] = np.asarray(to_floats(columns[f"ep_len_{a}"]))
    out[SUCCESS] = (np.asarray(to_floats(columns[SUCCESS])) if SUCCESS in columns
                    else np.full_like(out["iteration"], np.nan))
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


def _band(ax: Any, it: np.ndarray, mean: np.ndarray, std: np.ndarray, cut: float | None, colour: str, label: str,
          band: bool, limits: tuple[float, float] = (-np.inf, np.inf)) -> None:
    """``mean`` (and, with ``band``, ``mean ± std`` cut to ``limits``) against ``it``, broken where stage 2
    starts (``cut``)."""
    parts = [np.ones(it.shape, dtype=bool)] if cut is None else [it < cut, it >= cut]
    low, high = np.clip(mean - std, *limits), np.clip(mean + std, *limits)
    for k, part in enumerate(parts):
        ax.plot(it[part], mean[part], color=colour, lw=1.5, label=label if k == 0 else None)
        if band:
            ax.fill_between(it[part], low[part], high[part], color=colour, alpha=0.2, lw=0)


def plot_training_curves(
    metrics: Mapping[str, Sequence[Path]],
    agents: Sequence[str],
    colours: Mapping[str, str],
    png: Path,
    title: str,
) -> list[Path]:
    """Figure 7 and the training success: ``metrics`` maps an algorithm to its runs' metrics CSVs (one per seed).

    The CSV has a row per (algorithm, agent, iteration): the episode length's mean and std
    over seeds, the number of seeds, and the algorithm's success rate at that iteration
    (mean and std over seeds, in %, the same in every agent's row)."""
    algos = [a for a in metrics if metrics[a]]
    if not algos:
        raise ValueError("plot_training_curves needs at least one metrics CSV")
    fig = Figure(figsize=(4.2 * len(algos), 5.6), layout="constrained")
    grid = fig.subplots(2, len(algos), squeeze=False, sharex="col")
    rows: list[list[Any]] = []
    for column, algo in enumerate(algos):
        top, bottom = grid[0, column], grid[1, column]
        curves = [read_curve(p, agents) for p in metrics[algo]]
        stage2 = [c["iteration"][c["stage"] == 2].min() for c in curves if (c["stage"] == 2).any()]
        cut = min(stage2) if stage2 else None
        it, success, success_std, _ = _mean_over_seeds(curves, SUCCESS)
        _band(top, it, 100 * success, 100 * success_std, cut, "k", "all agents reached their goals", len(curves) > 1,
              (0.0, 100.0))
        by_iteration = {int(i): (100 * m, 100 * s) for i, m, s in zip(it, success, success_std, strict=True)}
        for agent in agents:
            it, mean, std, count = _mean_over_seeds(curves, agent)
            _band(bottom, it, mean, std, cut, colours[agent], agent, len(curves) > 1)
            rows += [[algo, agent, int(i), m, s, int(c), *by_iteration.get(int(i), (np.nan, np.nan))]
                     for i, m, s, c in zip(it, mean, std, count, strict=True)]
        for ax in (top, bottom):
            if cut is not None:
                ax.axvline(cut, color="k", ls=":", lw=1)
                ax.annotate("stage 2", (cut, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -3),
                            textcoords="offset points", va="top", fontsize=8)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="best")
        top.set_title(f"{algo} ({len(curves)} seed{'s' if len(curves) > 1 else ''})", fontsize=10)
        top.set_ylim(-3, 103)
        top.set_ylabel("training success (%)")
        bottom.set_xlabel("iteration")
        bottom.set_ylabel("mean episode length (steps)")
    note = " (mean ± std over seeds, success band cut to 0–100 %)" if any(len(metrics[a]) > 1 for a in algos) else ""
    fig.suptitle(f"{title}{note}")
    csv_path = png.with_suffix(".csv")
    write_csv(csv_path, ["algo", "agent", "iteration", "mean_ep_len", "std_ep_len", "seeds", "mean_success_pct",
                         "std_success_pct"], rows)
    return [save_figure(fig, png), csv_path]


# ------------------------------------------------------------------ bars
def clipped_errors(means: Sequence[float], stds: Sequence[float], lo: float = 0.0, hi: float = 100.0) -> np.ndarray:
    """``[2, n]`` asymmetric error bars: ``mean ± std`` cut at ``lo`` and ``hi`` (a share stays in 0-100 %)."""
    m, s = np.asarray(means, dtype=float), np.asarray(stds, dtype=float)
    return np.stack([np.minimum(s, np.maximum(m - lo, 0.0)), np.minimum(s, np.maximum(hi - m, 0.0))])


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
        ax.bar(x, means, width, yerr=clipped_errors(means, stds), color=colours.get(agent, "tab:gray"), label=agent,
               capsize=3)
        rows += [[g, agent, m, s] for g, m, s in zip(groups, means, stds, strict=True)]
    ax.set_xticks(np.arange(len(groups)), groups)
    ax.set_ylim(0, 118)  # room for the legend above 100 %
    ax.set_yticks(range(0, 101, 20))
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, ncols=len(agents), loc="upper center")
    ax.set_xlabel("error bars: ± std over seeds, clipped to 0–100 %", fontsize=8, color="0.3")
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
    handles.append(Line2D([], [], color="k", ls="", marker="o", ms=6, label="start"))
    handles.append(Line2D([], [], color="w", ls="", marker="*", ms=12, mec="k", mew=0.6, label="goal"))
    lane_width = getattr(getattr(scenario, "config", None), "lane_width", None)
    ax.set_xlabel(f"x ({LENGTH_UNIT}" + (f"; a lane is {lane_width:g} wide)" if lane_width else ")"))
    ax.set_ylabel(f"y ({LENGTH_UNIT})")
    ax.set_title(title)
    ax.legend(handles=handles, fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    csv_path = png.with_suffix(".csv")
    write_csv(csv_path, ["agent", "policy", "step", "x", "y"], rows)
    return [save_figure(fig, png), csv_path]
