"""Cross-play: every run's agent in slot 0 against every run's agents in the other slots.

For ``K`` runs of one env (any algorithms; rows and columns are labelled by run name),
cell ``(i, j)`` is the team whose slot 0 plays run ``i``'s slot-0 policy and whose other
slots (1 .. N-1) play run ``j``'s policies of those slots. The diagonal is self-play (each
run's own team); the off-diagonal cells are teams that never trained together. For the
two-agent envs this is every ordered pair of runs, both slots: cell ``(i, j)`` has ``i``
bottom/first and ``j`` top/second, cell ``(j, i)`` the other way round. For an N-agent env
(R3) the matrix is slot 0 against the rest filled from one run, so ``K x K`` cells instead
of ``K^N`` teams; the paper's mixed triples (one seed per slot) are
:func:`evaluation.mixed.evaluate_mixed`'s, reported beside the matrix.

Every cell plays the same seeded episodes (:func:`evaluation.rollout.run_episodes`, the
rollout the mixed teams use, all episodes of a cell in one batch): common random numbers,
so cells differ only by who plays. When the runs are one algorithm's seeds,
:func:`paper_mixed` gives the paper's 20-team protocol on them: for two agents its teams
*are* off-diagonal cells (read from the matrix, not played again), for more agents they
are played with :func:`evaluation.mixed.evaluate_mixed`.

Held out or not: a partner-robust IATRPO run's ``partners.json`` records the SHA-256 of each
partner's final model (:mod:`trainers.partner_records`). A cell whose two runs trained together
(one run's final model is among the other's partners) is marked in
:attr:`CrossPlay.trained_together`, starred in the heatmap, and left out of
:func:`group_means`: the success of each pair of training labels (``iatrpo+partners`` with
``iatrpo``, ...) over both slots and over held-out cells only, which is the number the
partner-robust training is judged by.

Runs must share the env and its config; ``solo_goals`` (which only shapes the solo
stage 1, never a team's episodes) may differ, so IATRPO runs (``solo_goals = "own"`` on
the lane change) and MATRPO runs can meet.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.cross_play_figure import plot_cross_play
from evaluation.files import write_csv, write_text
from evaluation.markdown import markdown_table
from evaluation.metrics import EpisodeOutcomes, mean_std, run_metrics
from evaluation.mixed import DEFAULT_TEAMS, evaluate_mixed, mixed_teams
from evaluation.protocols import Run, scenario_of
from evaluation.rollout import DEFAULT_BATCH_SIZE, run_episodes
from simcore.scenario import Scenario
from trainers.partner_records import model_sha256, recorded_partners
from trainers.runfolder import final_model_path

SOLO_ONLY_FIELDS = ("solo_goals",)
"""Env-config fields that only change the solo stage, so runs that differ in them may cross-play."""
CELL_METRICS = ("success", "collision_agent_any", "collision_course_any", "timeout_any", "episode_length")
"""The per-cell numbers of ``cross_play.csv`` (keys of :func:`evaluation.metrics.run_metrics`)."""
AGENT_METRICS = ("reached", "collision_course", "collision_agent", "timeout")
"""Per-agent columns of ``cross_play.csv`` (``<metric>/<agent>``): who failed in a cell, the row's
slot-0 agent or the column's."""


@dataclass(frozen=True)
class CrossPlay:
    """A cross-play matrix: ``cells[i][j]`` the metrics of run ``i`` in slot 0 with run ``j`` in the other slots."""

    labels: tuple[str, ...]
    runs: tuple[str, ...]  # run folders, as given
    algos: tuple[str, ...]
    seeds: tuple[int, ...]
    env_name: str
    agent_names: tuple[str, ...]
    episodes: int
    seed: int
    cells: tuple[tuple[dict[str, float], ...], ...]
    wall_time: float = 0.0
    trained_together: tuple[tuple[bool, ...], ...] = ()  # [K][K]; empty: no run trained with partners

    @property
    def together(self) -> np.ndarray:
        """``[K, K]`` bool: the cell's two runs trained together (not held out); see :func:`trained_together`."""
        k = len(self.labels)
        return np.array(self.trained_together, dtype=bool) if self.trained_together else np.zeros((k, k), bool)

    @property
    def success(self) -> np.ndarray:
        """``[K, K]`` success rates (fractions)."""
        return np.array([[cell["success"] for cell in row] for row in self.cells])

    def diagonal(self) -> tuple[float, float]:
        """Mean and std (ddof 0) of the self-play success."""
        return mean_std(np.diag(self.success))

    def off_diagonal(self) -> tuple[float, float]:
        """Mean and std (ddof 0) of the success of the cells whose runs differ."""
        s = self.success
        return mean_std(s[~np.eye(len(s), dtype=bool)])

    @property
    def one_algorithm(self) -> bool:
        """The runs are seeds of one algorithm (the paper's mixed teams apply)."""
        return len(set(self.algos)) == 1 and len(set(self.seeds)) == len(self.seeds)


def run_label(run: Run) -> str:
    """A run's row / column label: its folder name."""
    return Path(run.run_dir).name


def check_runs(runs: Sequence[Run]) -> Scenario:
    """The one scenario ``runs`` share; a ``ValueError`` naming the runs when they cannot cross-play."""
    if len(runs) < 2:
        raise ValueError(f"cross-play needs at least 2 runs, got {len(runs)}: {[str(r.run_dir) for r in runs]}")
    dirs = [str(r.run_dir) for r in runs]
    if len(set(dirs)) != len(dirs):
        raise ValueError(f"cross-play: a run is given twice: {dirs}")
    envs = {r.env_name for r in runs}
    if len(envs) != 1:
        by_env = {env: [str(r.run_dir) for r in runs if r.env_name == env] for env in sorted(envs)}
        raise ValueError(f"cross-play needs runs of one env; got {len(envs)}: {by_env}")

    def task(run: Run) -> str:
        return json.dumps({k: v for k, v in run.env_config.items() if k not in SOLO_ONLY_FIELDS},
                          sort_keys=True, default=str)

    configs = {task(r) for r in runs}
    if len(configs) != 1:
        by_config = {c: [str(r.run_dir) for r in runs if task(r) == c] for c in sorted(configs)}
        raise ValueError(f"cross-play needs runs of one env config (fields other than {list(SOLO_ONLY_FIELDS)}); "
                         f"got {by_config}")
    scenario = scenario_of(runs[0])
    for run in runs:
        if len(run.policies) != scenario.num_agents:
            raise ValueError(f"run {run.run_dir} has {len(run.policies)} policies for {scenario.num_agents} agents")
    return scenario


def trained_together(runs: Sequence[Run]) -> np.ndarray:
    """``[K, K]`` bool: cell ``(i, j)``, ``i != j``, pairs two runs of which one trained with the other as a
    stage-2 partner: the other's ``final/model.pt`` SHA-256 is in its ``partners.json``. Such a cell is
    not a held-out team. Hashing compares the model bytes, so a run copied elsewhere is still recognised."""
    k = len(runs)
    partners = [{p.model_sha256 for p in recorded_partners(r.run_dir)} for r in runs]
    if not any(partners):
        return np.zeros((k, k), dtype=bool)
    finals = [final_model_path(r.run_dir) for r in runs]
    hashes = [model_sha256(f) if f.is_file() else None for f in finals]
    trained_with = np.array([[h is not None and h in mine for h in hashes] for mine in partners])  # i had j
    return (trained_with | trained_with.T) & ~np.eye(k, dtype=bool)


@dataclass(frozen=True)
class GroupCells:
    """The off-diagonal cells pairing a run of label ``first`` with a run of label ``second`` (either slot)."""

    first: str
    second: str
    cells: int  # held-out cells counted
    left_out: int  # cells of runs that trained together, not counted
    success: tuple[float, float]  # mean, std (ddof 0) over the counted cells; nan when none
    together_success: tuple[float, float] = (float("nan"), float("nan"))  # the same over the left-out cells


def group_means(matrix: CrossPlay) -> list[GroupCells]:
    """Per pair of training labels (in the order the labels first appear, each with itself and the later
    ones): the success over the off-diagonal cells with one run of each label, both slots, leaving out
    the cells whose runs trained together (their success is kept apart, in ``together_success``: how a
    partner-robust run does with its own training partners)."""
    labels = list(dict.fromkeys(matrix.algos))
    algos = np.array(matrix.algos)
    k = len(algos)
    off = ~np.eye(k, dtype=bool)
    together = matrix.together
    success = matrix.success
    groups = []
    for a, first in enumerate(labels):
        for second in labels[a:]:
            row_a, row_b = algos[:, None] == first, algos[:, None] == second
            pair = off & ((row_a & row_b.T) | (row_b & row_a.T))
            held = pair & ~together
            left = pair & together
            groups.append(GroupCells(first, second, int(held.sum()), int(left.sum()), _mean_std_or_nan(success[held]),
                                     _mean_std_or_nan(success[left])))
    return groups


def _mean_std_or_nan(values: np.ndarray) -> tuple[float, float]:
    return mean_std(values) if values.size else (float("nan"), float("nan"))


def team(row: Run, col: Run) -> list[Any]:
    """The policies of cell ``(row, col)``: ``row``'s slot 0, ``col``'s other slots."""
    return [row.policies[0], *col.policies[1:]]


def cross_play(
    runs: Sequence[Run],
    episodes: int,
    *,
    seed: int = 0,
    batch_size: int = DEFAULT_BATCH_SIZE,
    progress: Callable[[str], None] | None = None,
    algos: Sequence[str] | None = None,
) -> tuple[CrossPlay, list[list[EpisodeOutcomes]]]:
    """Play every cell (see the module docstring); returns the matrix and each cell's outcomes.

    ``algos``: how each run was trained (default ``run.algo``); the application passes the
    trainer's label, e.g. ``iatrpo+partners`` for a partner-robust IATRPO run, so such a run
    is not counted among plain IATRPO seeds."""
    scenario = check_runs(runs)
    if algos is not None and len(algos) != len(runs):
        raise ValueError(f"algos must name one algorithm per run: {len(algos)} for {len(runs)} runs")
    labels = [run_label(r) for r in runs]
    if len(set(labels)) != len(labels):  # two folders of one name in different places
        labels = [str(r.run_dir) for r in runs]
    start = time.perf_counter()
    outcomes: list[list[EpisodeOutcomes]] = []
    for i, row in enumerate(runs):
        outcomes.append([])
        for j, col in enumerate(runs):
            outcomes[i].append(run_episodes(scenario, team(row, col), episodes, seed=seed,
                                            batch_size=batch_size).outcomes)
            if progress is not None:
                progress(f"{labels[i]} x {labels[j]}")
    cells = tuple(tuple(run_metrics(o) for o in row_outcomes) for row_outcomes in outcomes)
    matrix = CrossPlay(
        labels=tuple(labels), runs=tuple(str(r.run_dir) for r in runs),
        algos=tuple(algos) if algos is not None else tuple(r.algo for r in runs),
        seeds=tuple(r.seed for r in runs), env_name=runs[0].env_name, agent_names=tuple(scenario.agent_names),
        episodes=episodes, seed=seed, cells=cells, wall_time=time.perf_counter() - start,
        trained_together=tuple(tuple(bool(v) for v in row) for row in trained_together(runs)),
    )
    return matrix, outcomes


def paper_mixed(
    matrix: CrossPlay, runs: Sequence[Run], *, count: int = DEFAULT_TEAMS, batch_size: int = DEFAULT_BATCH_SIZE
) -> list[tuple[tuple[int, ...], float]] | None:
    """The paper's mixed teams of ``runs`` (one algorithm's seeds) as ``(team seeds, success)``; None when
    the runs are not one algorithm's seeds or are fewer than the agents.

    Two agents: every team is the off-diagonal cell (seed of slot 0, seed of slot 1) of
    ``matrix`` (same episodes, so the same number ``evaluate_mixed`` gives). More agents:
    the teams are played with :func:`evaluation.mixed.evaluate_mixed`.
    """
    agents = len(matrix.agent_names)
    if not matrix.one_algorithm or len(runs) < agents:
        return None
    if agents == 2:
        index = {s: k for k, s in enumerate(matrix.seeds)}
        success = matrix.success
        return [(t, float(success[index[t[0]], index[t[1]]])) for t in mixed_teams(matrix.seeds, 2, count)]
    scenario = scenario_of(runs[0])
    results = evaluate_mixed(scenario, runs, matrix.episodes, seed=matrix.seed, count=count, batch_size=batch_size)
    return [(r.team, float(np.mean(r.outcomes.success))) for r in results]


# ---------------------------------------------------------------------- outputs
def long_rows(matrix: CrossPlay) -> tuple[list[str], list[list[Any]]]:
    """``cross_play.csv``: one row per cell (header, rows), with each agent's outcome columns."""
    per_agent = [f"{m}/{a}" for a in matrix.agent_names for m in AGENT_METRICS]
    header = ["row_run", "col_run", "row_algo", "col_algo", "row_seed", "col_seed", "self_play",
              "trained_together", "episodes", *CELL_METRICS, *per_agent]
    rows = []
    k = len(matrix.labels)
    together = matrix.together
    for i in range(k):
        for j in range(k):
            cell = matrix.cells[i][j]
            rows.append([matrix.labels[i], matrix.labels[j], matrix.algos[i], matrix.algos[j], matrix.seeds[i],
                         matrix.seeds[j], i == j, bool(together[i, j]), matrix.episodes,
                         *(cell[m] for m in CELL_METRICS), *(cell[m] for m in per_agent)])
    return header, rows


def shows_groups(matrix: CrossPlay) -> bool:
    """The group means say more than the off-diagonal mean: several labels, or cells left out."""
    return len(set(matrix.algos)) > 1 or bool(matrix.together.any())


def _pct(value: tuple[float, float]) -> str:
    return f"{100 * value[0]:.2f} ± {100 * value[1]:.2f}"


def summary_lines(matrix: CrossPlay, mixed: list[tuple[tuple[int, ...], float]] | None,
                  paper: tuple[float, float] | None = None) -> list[str]:
    """The small table (success %, rows: slot 0; columns: the other slots) and the means under it."""
    header = [f"slot 0 \\ {'slots 1+' if len(matrix.agent_names) > 2 else 'slot 1'}", *matrix.labels]
    success = matrix.success
    rows = [[label, *(f"{100 * v:.1f}" for v in success[i])] for i, label in enumerate(matrix.labels)]
    lines = markdown_table(header, rows)
    lines += ["", f"- self-play (diagonal): {_pct(matrix.diagonal())} % over {len(success)} runs",
              f"- cross-play (off-diagonal): {_pct(matrix.off_diagonal())} % over {len(success) ** 2 - len(success)} "
              "cells"]
    if shows_groups(matrix):
        for g in group_means(matrix):
            left = (f"; {g.left_out} cells of runs that trained together left out (their success: "
                    f"{_pct(g.together_success)} %)" if g.left_out else "")
            lines.append(f"- {g.first} with {g.second} (held out, both slots): "
                         + (f"{_pct(g.success)} % over {g.cells} cells{left}" if g.cells else f"no cells{left}"))
    if mixed:
        lines.append(f"- the paper's mixed teams on these seeds: {_pct(mean_std(s for _, s in mixed))} % over "
                     f"{len(mixed)} teams" + (" (= off-diagonal cells)" if len(matrix.agent_names) == 2 else
                                                " (one seed per slot)"))
    if paper is not None:
        lines.append(f"- the paper's Table II ({matrix.env_name}, {matrix.algos[0]}): "
                     f"{paper[0]:.2f} ± {paper[1]:.2f} %")
    lines.append(f"- {matrix.episodes} episodes per cell, evaluation seed {matrix.seed}; "
                 f"agents {list(matrix.agent_names)}")
    return lines


def write_cross_play(
    matrix: CrossPlay,
    out: Path,
    mixed: list[tuple[tuple[int, ...], float]] | None = None,
    paper: tuple[float, float] | None = None,
    *,
    figure: bool = True,
    command: str = "",
) -> dict[str, Path]:
    """Write ``cross_play.csv``, ``cross_play.md`` (table and means), ``cross_play_mixed.csv`` (the mixed
    teams, if any) and the heatmap (``figures/cross_play_heatmap.png`` and ``.csv``) under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    header, rows = long_rows(matrix)
    written = {"csv": write_csv(out / "cross_play.csv", header, rows)}
    if mixed:
        written["mixed"] = write_csv(out / "cross_play_mixed.csv", ["team_seeds", "success"],
                                     [["-".join(map(str, t)), s] for t, s in mixed])
    text = [f"# Cross-play: {matrix.env_name}", "", *summary_lines(matrix, mixed, paper), "",
            f"Wall time of the cells: {matrix.wall_time:.0f} s."]
    if command:
        text += ["", "Command:", "", f"    {command}"]
    written["report"] = write_text(out / "cross_play.md", "\n".join(text) + "\n")
    if shows_groups(matrix):
        written["groups"] = write_csv(
            out / "cross_play_groups.csv", ["first", "second", "cells", "left_out_trained_together", "success_mean",
                                            "success_std", "trained_together_success_mean",
                                            "trained_together_success_std"],
            [[g.first, g.second, g.cells, g.left_out, *g.success, *g.together_success] for g in group_means(matrix)])
    if figure:
        png, csv = plot_cross_play(matrix.success, matrix.labels, matrix.agent_names, matrix.env_name,
                                   out / "figures" / "cross_play_heatmap.png", marked=matrix.together)
        written["figure"], written["figure_csv"] = png, csv
    return written
