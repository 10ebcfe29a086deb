"""The SUMO plug-in's outputs: the per-level table, CSVs, JSON and the figure.

:func:`write_sumo_report` writes ``sumo_eval.md`` (the table of :data:`TABLE_COLUMNS`),
``sumo_eval.csv`` (one row per level, every aggregate of
:class:`~evaluation.sumo.levels.LevelResult`; also the data of the figure's bars),
``sumo_eval.json``, ``sumo_eval_episodes.csv`` (one row per episode) and the figure
``sumo_eval.png``, all atomically, with the evaluation's writers (:mod:`evaluation.files`),
markdown tables (:mod:`evaluation.markdown`) and figure saving (:mod:`evaluation.figures`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from evaluation.figures import save_figure
from evaluation.files import write_csv, write_json, write_text
from evaluation.markdown import markdown_table
from evaluation.sumo.levels import LevelResult
from evaluation.sumo.safety import DEFAULT_TTC_THRESHOLD

EPISODE_COLUMNS = (
    "level", "episode", "seed", "steps", "success", "reached_bottom", "reached_top",
    "collision_course", "collision_traffic", "collision_agent", "gap_agent_m", "gap_traffic_m",
    "ttc_agent_s", "ttc_traffic_s", "traffic_vehicles", "traffic_speed_mps", "delay_s",
    "baseline_speed_mps", "baseline_delay_s", "delay_imposed_s", "traffic_collisions",
)  # fmt: skip

TABLE_COLUMNS = (
    ("level", "level", "{}"),
    ("episodes", "episodes", "{}"),
    ("success", "success", "{:.1%}"),
    ("collision_any", "coll. any", "{:.1%}"),
    ("collision_course", "coll. road", "{:.1%}"),
    ("collision_traffic", "coll. traffic", "{:.1%}"),
    ("collision_agent", "coll. car-car", "{:.1%}"),
    ("gap_agent_m", "min gap car (m)", "{:.2f}"),
    ("gap_traffic_m", "min gap traffic (m)", "{:.2f}"),
    ("ttc_traffic_s", "min TTC traffic (s, median)", "{:.2f}"),
    ("ttc_below_agent", "TTC car-car < threshold", "{:.1%}"),
    ("ttc_below_traffic", "TTC traffic < threshold", "{:.1%}"),
    ("traffic_vehicles", "vehicles", "{:.1f}"),
    ("traffic_speed_mps", "traffic speed (m/s)", "{:.2f}"),
    ("baseline_speed_mps", "speed without cars (m/s)", "{:.2f}"),
    ("delay_imposed_s", "delay imposed (veh-s/episode)", "{:.1f}"),
)


def _fmt(value: Any, spec: str) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "–"
    return spec.format(value)


def sumo_markdown(results: Sequence[LevelResult], title: str, ttc_threshold_s: float) -> str:
    """``sumo_eval.md``: one table row per level and the definitions below it."""
    rows = [[_fmt(getattr(r, key), spec) for key, _, spec in TABLE_COLUMNS] for r in results]
    lines = [f"# {title}", "", *markdown_table([label for _, label, _ in TABLE_COLUMNS], rows)]
    lines += [
        "",
        "Collisions: the share of episodes in which a learned car left the road (road), hit a traffic vehicle "
        "(traffic) or hit the other learned car (car-car). An episode counts under every kind that happened in "
        "it: each car stops at its first collision, but one car can hit traffic while the other leaves the road, "
        "so road + traffic + car-car can sum past 100 %. 'coll. any' counts each episode once "
        "(success + coll. any <= 100 %).",
        "",
        f"Gaps are footprint-to-footprint distances (means of each episode's minimum). TTC columns: the share of "
        f"episodes whose smallest time-to-collision fell below {ttc_threshold_s} s, to the other learned car "
        "(car-car) and to traffic, counted separately; 'min TTC traffic' is the median over episodes of each "
        "episode's smallest TTC to traffic. 'delay imposed' is the traffic's extra time loss against the same "
        "episode replayed without the learned cars. Definitions: `evaluation/sumo/levels.py`.",
        "",
    ]
    return "\n".join(lines)


def write_sumo_report(
    results: Sequence[LevelResult], out_dir: Path, *, title: str, ttc_threshold_s: float = DEFAULT_TTC_THRESHOLD,
    meta: dict[str, Any] | None = None,
) -> dict[str, Path]:  # fmt: skip
    """Write ``sumo_eval.{md,csv,json,png}`` and ``sumo_eval_episodes.csv`` (atomically)."""
    out_dir = Path(out_dir)
    paths = {
        "markdown": out_dir / "sumo_eval.md",
        "csv": out_dir / "sumo_eval.csv",
        "json": out_dir / "sumo_eval.json",
        "episodes": out_dir / "sumo_eval_episodes.csv",
        "figure": out_dir / "sumo_eval.png",
    }
    write_text(paths["markdown"], sumo_markdown(results, title, ttc_threshold_s))
    summaries = [r.summary() for r in results]
    columns = list(summaries[0]) if summaries else []
    write_csv(paths["csv"], columns, [[s[c] for c in columns] for s in summaries])
    write_json(paths["json"], {"title": title, "ttc_threshold_s": ttc_threshold_s, **(meta or {}),
                               "levels": summaries})  # fmt: skip
    rows = [row for r in results for row in r.rows]
    episode_cols = episode_columns(rows)
    write_csv(paths["episodes"], episode_cols, [[_cell(row.get(c, math.nan)) for c in episode_cols] for row in rows])
    plot_results(results, paths["figure"], title, ttc_threshold_s)
    return paths


def episode_columns(rows: Sequence[Mapping[str, Any]]) -> tuple[str, ...]:
    """:data:`EPISODE_COLUMNS` with one ``reached_<agent>`` column per learned car of the rows
    (C2's ``reached_bottom``, ``reached_top`` without rows)."""
    reached = [key for key in rows[0] if key.startswith("reached_")] if rows else ["reached_bottom", "reached_top"]
    at = EPISODE_COLUMNS.index("reached_bottom")
    return (*EPISODE_COLUMNS[:at], *reached, *EPISODE_COLUMNS[at + 2:])


def _cell(value: Any) -> Any:
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return value


def plot_results(results: Sequence[LevelResult], path: Path, title: str, ttc_threshold_s: float) -> Path:
    """A 2 x 2 PNG: outcomes, smallest gaps, smallest TTCs, traffic speed and imposed delay."""
    levels = [r.level for r in results]
    x = np.arange(len(levels))
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    axes = fig.subplots(2, 2)
    ax = axes[0, 0]
    bars = (("success", "success", "tab:green"), ("collision_any", "any collision", "tab:orange"),
            ("collision_course", "road", "tab:gray"), ("collision_traffic", "traffic", "tab:red"),
            ("collision_agent", "car-car", "tab:purple"))  # fmt: skip
    width = 0.16
    for j, (key, label, colour) in enumerate(bars):
        ax.bar(x + (j - (len(bars) - 1) / 2) * width, [100 * getattr(r, key) for r in results], width, label=label,
               color=colour)
    ax.set_xticks(x, levels)
    ax.set_ylabel("episodes (%)")
    ax.set_ylim(0, 125)  # room for the legend above the bars
    ax.set_yticks(range(0, 101, 20))
    ax.set_title("outcome per traffic level (an episode can have several collision kinds)", fontsize=10)
    ax.legend(fontsize=8, ncols=3, loc="upper center")

    def box(ax: Any, key: str, label: str, threshold: float | None = None) -> None:
        data = [[row[key] for row in r.rows if math.isfinite(row[key])] for r in results]
        positions = [i for i, d in enumerate(data) if d]
        if positions:
            ax.boxplot([data[i] for i in positions], positions=positions, widths=0.5)
        if threshold is not None:
            ax.axhline(threshold, color="tab:red", lw=1, ls="--", label=f"{threshold} s")
            ax.legend(fontsize=8)
        ax.set_xticks(x, levels)
        ax.set_xlim(-0.6, len(levels) - 0.4)
        ax.set_ylabel(label)

    box(axes[0, 1], "gap_traffic_m", "smallest gap to traffic per episode (m)")
    axes[0, 1].set_title("closest approach to traffic")
    box(axes[1, 0], "ttc_traffic_s", "smallest TTC to traffic per episode (s)", ttc_threshold_s)
    axes[1, 0].set_title("time-to-collision with traffic")
    ax = axes[1, 1]
    ax.bar(x - 0.2, [r.traffic_speed_mps for r in results], 0.4, label="with learned cars", color="tab:blue")
    ax.bar(x + 0.2, [r.baseline_speed_mps for r in results], 0.4, label="without", color="tab:cyan")
    ax.set_xticks(x, levels)
    ax.set_xlim(-0.6, len(levels) - 0.4)
    speeds = [v for r in results for v in (r.traffic_speed_mps, r.baseline_speed_mps) if math.isfinite(v)]
    ax.set_ylim(0, 1.4 * max(speeds, default=1.0))  # room for the legend
    ax.set_ylabel("mean traffic speed (m/s)")
    ax.set_title("traffic speed and imposed delay")
    twin = ax.twinx()
    twin.plot(x, [r.delay_imposed_s for r in results], "o-", color="tab:red", label="delay imposed")
    twin.set_ylabel("delay imposed (vehicle-s per episode)", color="tab:red")
    delays = [r.delay_imposed_s for r in results if math.isfinite(r.delay_imposed_s)]
    twin.set_ylim(min(0.0, *delays) if delays else 0.0, 1.4 * max(delays, default=1.0) or 1.0)
    handles = ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
    ax.legend(handles, [h.get_label() for h in handles], fontsize=8, loc="upper left", ncols=3)
    fig.suptitle(title)
    return save_figure(fig, path, dpi=110, tight=False)
