"""Success per traffic level in the batched background traffic (``iamarl evaluate --traffic``).

Every run is played at every requested level of its scenario's traffic
(:mod:`simcore.traffic`, the levels of ``lanechange/scenarios/<env>.toml``): the run's own env
config with only ``traffic`` replaced, so a policy that was trained seeing the traffic sees it
here too, and one trained on the empty road drives blind as it was trained. The same seeded
episodes for every run of a level. Results: one row per (run, level) with the success rate and
the collisions by kind (road, traffic, the other learned car: an episode counts under every
kind that happened in it, and once in ``collision_any``), as CSV and a markdown table, and a
figure of success against the level's density.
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

COLUMNS = ("run", "env", "algo", "seed", "level", "episodes", "success", "collision_any", "collision_road",
           "collision_traffic", "collision_car", "timeout")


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
                "run": str(run.run_dir), "env": run.env_name, "algo": run.algo, "seed": run.seed, "level": level,
                "episodes": episodes, "success": m["success"], "collision_any": float(broke.any(axis=1).mean()),
                "collision_road": m["collision_course_any"], "collision_traffic": m.get("collision_traffic_any", 0.0),
                "collision_car": m["collision_agent_any"], "timeout": m["timeout_any"],
            })
    return rows


def summary_table(rows: Sequence[dict[str, Any]], levels: Sequence[str]) -> list[str]:
    """Markdown: success (mean ± std over seeds, %) per (env, algo) and level."""
    groups: dict[tuple[str, str], dict[str, list[float]]] = {}
    for row in rows:
        groups.setdefault((row["env"], row["algo"]), {}).setdefault(row["level"], []).append(100 * row["success"])
    body = []
    for (env, algo), by_level in groups.items():
        cells = []
        for level in levels:
            values = by_level.get(level, [])
            mean, std = mean_std(values) if values else (float("nan"), float("nan"))
            cells.append(f"{mean:.1f} ± {std:.1f} ({len(values)})" if values else "–")
        body.append([env, algo, *cells])
    return markdown_table(["env", "algo", *[f"{level} success (%)" for level in levels]], body)


def write_traffic_levels(rows: Sequence[dict[str, Any]], levels: Sequence[str], densities: dict[str, float],
                         out: Path) -> dict[str, Path]:
    """``traffic_levels.csv``, ``traffic_levels.md`` and ``traffic_levels.png`` in ``out``."""
    from simcore.atomic import atomic_write_text

    out.mkdir(parents=True, exist_ok=True)
    csv_path = write_csv(out / "traffic_levels.csv", list(COLUMNS), [[row[c] for c in COLUMNS] for row in rows])
    lines = ["# Success per traffic level (batched traffic)", "",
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

    from simcore.atomic import atomic_write

    fig, ax = plt.subplots(figsize=(6.0, 4.0), dpi=120)
    x = [densities.get(level, float(i)) for i, level in enumerate(levels)]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["env"], row["algo"]), []).append(row)
    for (env, algo), group in groups.items():
        means, stds = [], []
        for level in levels:
            values = [100 * r["success"] for r in group if r["level"] == level]
            mean, std = mean_std(values) if values else (float("nan"), 0.0)
            means.append(mean)
            stds.append(std)
        lo = np.clip(np.array(means) - np.array(stds), 0, 100)
        hi = np.clip(np.array(means) + np.array(stds), 0, 100)
        ax.plot(x, means, marker="o", label=f"{env} {algo}")
        ax.fill_between(x, lo, hi, alpha=0.15)
    ax.set_xticks(x, [f"{level}\n{d:g}" for level, d in zip(levels, x, strict=True)])
    ax.set_xlabel("traffic level and density (vehicles per km and lane)")
    ax.set_ylabel("success (% of episodes)")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Success in batched traffic (band: ± std over seeds, cut to 0-100 %)", fontsize=9)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp))
    plt.close(fig)
    return path
