"""Success per traffic level in the batched background traffic (``iamarl evaluate --traffic``).

Every run is played at every requested level of its scenario's traffic
(:mod:`simcore.traffic`, the levels of ``lanechange/scenarios/<env>.toml``): the run's own env
config with only ``traffic`` replaced, so a policy that was trained seeing the traffic sees it
here too, and one trained on the empty road drives blind as it was trained. The same seeded
episodes for every run of a level. Results: one row per (run, level) with the success rate and
the collisions by kind (road, traffic, the other learned car: an episode counts under every
kind that happened in it, and once in ``collision_any``), as CSV and a markdown table, and a
figure of success against the level's density.

With SUMO results beside them (:func:`sumo_level_rows`, ``iamarl evaluate --traffic all
--sumo``) the same runs at the same levels in SUMO are rows of ``world = "sumo"``: the table
gives both worlds and the sim-to-sim gap (batched minus SUMO success, in points) per level,
the figure draws SUMO dashed. A SUMO row's ``timeout`` is the share of episodes with neither
a success nor a collision. Runs are grouped by env, algorithm and the traffic they were
trained in (``trained``: a level, or ``empty road``), so empty-road and traffic-trained
policies of one algorithm stand apart.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.files import write_csv
from evaluation.markdown import markdown_table
from evaluation.metrics import mean_std, run_metrics
from evaluation.protocols import Run, scenario_of
from evaluation.rollout import run_episodes

COLUMNS = ("run", "env", "algo", "seed", "trained", "world", "level", "episodes", "success", "collision_any",
           "collision_road", "collision_traffic", "collision_car", "timeout")


def algo_of(run: Run) -> str:
    """How ``run`` was trained, as reports name it: its label (e.g. ``iatrpo+teacher``), else its algorithm."""
    return str(getattr(run, "label", "") or run.algo)


def trained_in(run: Run) -> str:
    """The traffic level ``run`` was trained in, or ``"empty road"``."""
    level = run.env_config.get("traffic")
    return str(level) if level else "empty road"


def traffic_level_rows(
    runs: Sequence[Run], levels: Sequence[str], episodes: int, seed: int = 0
) -> list[dict[str, Any]]:
    """One row per (run, level): success and collisions (fractions of the episodes)."""
    rows = []
    for run in runs:
        for level in levels:
            outcomes = run_episodes(scenario_of(run, traffic=level), run.policies, episodes, seed=seed).outcomes
            m = run_metrics(outcomes)
            broke = np.asarray(outcomes.broken_course) | np.asarray(outcomes.broken_agent)
            if outcomes.broken_traffic is not None:
                broke = broke | np.asarray(outcomes.broken_traffic)
            rows.append({
                "run": str(run.run_dir), "env": run.env_name, "algo": algo_of(run), "seed": run.seed,
                "trained": trained_in(run), "world": "batched", "level": level, "episodes": episodes,
                "success": m["success"], "collision_any": float(broke.any(axis=1).mean()),
                "collision_road": m["collision_course_any"], "collision_traffic": m.get("collision_traffic_any", 0.0),
                "collision_car": m["collision_agent_any"], "timeout": m["timeout_any"],
            })
    return rows


def sumo_level_rows(run: Run, results: Sequence[Any]) -> list[dict[str, Any]]:
    """Rows of ``world = "sumo"`` from one run's :class:`evaluation.sumo.levels.LevelResult` list."""
    rows = []
    for r in results:
        rows.append({
            "run": str(run.run_dir), "env": run.env_name, "algo": algo_of(run), "seed": run.seed,
            "trained": trained_in(run), "world": "sumo", "level": r.level, "episodes": r.episodes,
            "success": r.success, "collision_any": r.collision_any, "collision_road": r.collision_course,
            "collision_traffic": r.collision_traffic, "collision_car": r.collision_agent,
            "timeout": _timeout_share(r.success, r.collision_any, r.episodes),
        })
    return rows


def _timeout_share(success: float, collision_any: float, episodes: int) -> float:
    """The share of ``episodes`` with neither a success nor a collision, from the other two shares,
    counted in whole episodes (a float difference such as ``1 - 0.94 - 0.06`` leaves ``5.6e-17``)."""
    if episodes == 0:
        return 0.0
    return max(0, episodes - round(success * episodes) - round(collision_any * episodes)) / episodes


def _groups(rows: Sequence[dict[str, Any]]) -> dict[tuple[str, str, str, str], dict[str, list[float]]]:
    """(env, algo, trained, world) -> level -> success values (%), in the rows' order."""
    groups: dict[tuple[str, str, str, str], dict[str, list[float]]] = {}
    for row in rows:
        key = (row["env"], row["algo"], row["trained"], row.get("world", "batched"))
        groups.setdefault(key, {}).setdefault(row["level"], []).append(100 * row["success"])
    return groups


def summary_table(rows: Sequence[dict[str, Any]], levels: Sequence[str]) -> list[str]:
    """Markdown: success (mean ± std over seeds, %) per (env, algo, trained, world) and level,
    and the batched-minus-SUMO gap of the means where a group has both worlds."""
    groups = _groups(rows)
    teams = list(dict.fromkeys(key[:3] for key in groups))  # each (env, algo, trained): batched, SUMO, gap
    ordered = [(key, groups[key]) for team in teams for world in ("batched", "sumo")
               if (key := (*team, world)) in groups]  # fmt: skip
    body = []
    for (env, algo, trained, world), by_level in ordered:
        cells = []
        for level in levels:
            values = by_level.get(level, [])
            mean, std = mean_std(values) if values else (float("nan"), float("nan"))
            cells.append(f"{mean:.1f} ± {std:.1f} ({len(values)})" if values else "–")
        body.append([env, algo, trained, world, *cells])
        other = groups.get((env, algo, trained, "batched"))
        if world == "sumo" and other is not None:
            gaps = []
            for level in levels:
                a, b = other.get(level, []), by_level.get(level, [])
                gaps.append(f"{np.mean(a) - np.mean(b):+.1f}" if a and b else "–")
            body.append([env, algo, trained, "gap (batched - SUMO, points)", *gaps])
    headers = ["env", "algo", "trained in", "evaluated in", *[f"{level} success (%)" for level in levels]]
    return markdown_table(headers, body)


def write_traffic_levels(rows: Sequence[dict[str, Any]], levels: Sequence[str], densities: dict[str, float],
                         out: Path) -> dict[str, Path]:
    """``traffic_levels.csv``, ``traffic_levels.md`` and ``traffic_levels.png`` in ``out``."""
    from simcore.atomic import atomic_write_text

    out.mkdir(parents=True, exist_ok=True)
    csv_path = write_csv(out / "traffic_levels.csv", list(COLUMNS), [[row[c] for c in COLUMNS] for row in rows])
    worlds = "batched traffic and SUMO" if any(r.get("world") == "sumo" for r in rows) else "batched traffic"
    lines = [f"# Success per traffic level ({worlds})", "",
             "Mean ± std over the runs (their count in brackets) of the success rate; per-run rows with the "
             "collisions by kind: `traffic_levels.csv`. Definitions: `evaluation/traffic_levels.py`.", "",
             *summary_table(rows, levels), ""]
    md_path = atomic_write_text(out / "traffic_levels.md", "\n".join(lines))
    png_path = _figure(rows, levels, densities, out / "traffic_levels.png")
    return {"csv": csv_path, "markdown": md_path, "figure": png_path}


def _figure(rows: Sequence[dict[str, Any]], levels: Sequence[str], densities: dict[str, float], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_hex

    from simcore.atomic import atomic_write

    many = len(_groups(rows)) > 2  # the legend goes below the axes, off the curves
    fig, ax = plt.subplots(figsize=(6.0, 6.0 if many else 4.0), dpi=120)
    x = [densities.get(level, float(i)) for i, level in enumerate(levels)]
    colours: dict[tuple[str, str, str], str] = {}
    for (env, algo, trained, world), by_level in _groups(rows).items():
        means, stds = [], []
        for level in levels:
            values = by_level.get(level, [])
            mean, std = mean_std(values) if values else (float("nan"), 0.0)
            means.append(mean)
            stds.append(std)
        lo = np.clip(np.array(means) - np.array(stds), 0, 100)
        hi = np.clip(np.array(means) + np.array(stds), 0, 100)
        key = (env, algo, trained)
        line = ax.plot(x, means, marker="o" if world == "batched" else "s", color=colours.get(key),
                       linestyle="-" if world == "batched" else "--",
                       label=f"{env} {algo}, trained: {trained}, in {world}")[0]  # fmt: skip
        colours.setdefault(key, to_hex(line.get_color()))
        ax.fill_between(x, lo, hi, alpha=0.15, color=colours[key])
    ax.set_xticks(x, [f"{level}\n{d:g}" for level, d in zip(levels, x, strict=True)])
    ax.set_xlabel("traffic level and density (vehicles per km and lane)")
    ax.set_ylabel("success (% of episodes)")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    if many:
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=1)
    else:
        ax.legend(fontsize=8)
    worlds = " and SUMO (dashed)" if any(r.get("world") == "sumo" for r in rows) else ""
    ax.set_title(f"Success in batched traffic{worlds}\n(band: ± std over seeds, cut to 0-100 %)", fontsize=9)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp))
    plt.close(fig)
    return path
