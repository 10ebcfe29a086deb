"""Policies on tasks other than the one they were trained on: success per (run, env).

Issue 13's table: one set-based model trained on a mixture of 2, 3 and 4 cars (``C-mix``)
played on C2-fixed, C3 and C4 alone, beside fixed-size models trained on each. The caller
(:mod:`iamarl.transfer_cli`) loads each run rebuilt for the target env's agents and others
(:func:`trainers.policy.load_run` with ``num_agents`` / ``num_others``) and hands it here
with its ``env_name`` set to the target; :func:`transfer_row` plays the seeded episodes
(:func:`evaluation.rollout.run_episodes`, the same episodes for every run of one env) and
:func:`write_transfer` writes the rows and a table per trained env and algorithm, with
the training time beside it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from evaluation.files import write_csv, write_text
from evaluation.markdown import markdown_table
from evaluation.metrics import mean_std, run_metrics
from evaluation.protocols import Run, scenario_of
from evaluation.rollout import run_episodes

COLUMNS = ("run", "trained_env", "label", "seed", "env", "agents", "episodes", "success", "collision_agent_any",
           "collision_course_any", "timeout_any", "episode_length", "train_wall_time_s")


@dataclass(frozen=True)
class TransferRow:
    """One run on one env (``success`` etc. fractions; ``None`` where the run cannot play the env)."""

    run: str
    trained_env: str
    label: str  # the training's name in the table, e.g. "iatrpo, deepsets, shared"
    seed: int
    env: str
    agents: int
    episodes: int
    metrics: dict[str, float] | None
    train_wall_time_s: float
    note: str = ""  # why there are no metrics

    def values(self) -> list[Any]:
        m = self.metrics or {}
        return [self.run, self.trained_env, self.label, self.seed, self.env, self.agents, self.episodes,
                *(m.get(k, "") for k in COLUMNS[7:12]), round(self.train_wall_time_s, 1)]


def transfer_row(run: Run, trained_env: str, label: str, train_seconds: float, episodes: int, seed: int,
                 run_name: str, env_label: str | None = None) -> TransferRow:
    """Play ``episodes`` seeded episodes of ``run`` on ``run.env_name`` with ``run.env_config``
    (its target); ``env_label``: the target's name in the table (default the env name)."""
    scenario = scenario_of(run)
    rollout = run_episodes(scenario, run.policies, episodes, seed=seed)
    return TransferRow(run_name, trained_env, label, run.seed, env_label or run.env_name, scenario.num_agents,
                       episodes, run_metrics(rollout.outcomes), train_seconds)


def transfer_table(rows: Sequence[TransferRow]) -> list[str]:
    """Markdown: a row per (trained env, label), a column per target env with the success
    mean ± std over seeds (and how many), and the mean training wall time."""
    envs = list(dict.fromkeys(r.env for r in rows))
    groups = list(dict.fromkeys((r.trained_env, r.label) for r in rows))
    body = []
    for trained, label in groups:
        mine = [r for r in rows if (r.trained_env, r.label) == (trained, label)]
        cells = []
        for env in envs:
            played = [r.metrics["success"] for r in mine if r.env == env and r.metrics is not None]
            if not played:
                cells.append("–")
                continue
            m, s = mean_std(played)
            cells.append(f"{100 * m:.1f} ± {100 * s:.1f} ({len(played)})")
        seconds = {r.run: r.train_wall_time_s for r in mine}
        body.append([f"{label} (trained on {trained})", *cells, f"{sum(seconds.values()) / len(seconds):.0f}"])
    return markdown_table(["trained", *envs, "training wall time per run (s)"], body)


def write_transfer(rows: Sequence[TransferRow], out: Path, command: str, episodes: int, seed: int) -> dict[str, Path]:
    """``transfer.csv`` (a row per run and env) and ``transfer.md`` (the table and the notes)."""
    out.mkdir(parents=True, exist_ok=True)
    csv_path = write_csv(out / "transfer.csv", list(COLUMNS), [r.values() for r in rows])
    notes = sorted({f"- {r.run} on {r.env}: {r.note}" for r in rows if r.note})
    text = ["# Policies on other tasks", "", f"Command: `{command}`", "",
            f"Success (%) over {episodes} seeded episodes per run and env (evaluation seed {seed}); mean ± std "
            "over seeds (how many). Deterministic policies.", "", *transfer_table(rows), ""]
    if notes:
        text += ["Not played:", "", *notes, ""]
    md_path = out / "transfer.md"
    write_text(md_path, "\n".join(text))
    return {"csv": csv_path, "report": md_path}
