"""Evaluate a set of trained runs end to end: metrics, interaction, trajectory change, mixed teams.

:func:`evaluate_runs` groups the runs by (env, env config, algorithm) - the runs of one
group are the training seeds of one table cell - and for every run plays the same
``episodes`` seeded episodes (common random numbers: every run and every team meets the
same starts and noise). Per group it reports mean ± std over seeds of every metric of
:func:`evaluation.metrics.run_metrics`; for IATRPO runs the trajectory change
(:mod:`evaluation.compromise`; its full-policy replay *is* the evaluation, so
it costs one extra rollout, the SA-only one); for groups with at least as many seeds as
agents the mixed teams (:mod:`evaluation.mixed`). :func:`write_outputs` then
writes the CSVs, the JSON and the figures; :mod:`evaluation.report` the markdown.

Messages (a run evaluated, a warning) go to the ``log`` callable, by default the
:mod:`logging` logger ``evaluation.pipeline`` at level INFO (the ``iamarl`` command shows
them on stderr; a Python caller configures :mod:`logging` or passes its own ``log``).
"""

from __future__ import annotations

import json
import logging
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.compromise import TrajectoryChange, trajectory_change
from evaluation.figures import (
    agent_colours,
    plot_compromise,
    plot_first_arrival,
    plot_training_curves,
    plot_trajectories,
)
from evaluation.files import write_csv, write_json
from evaluation.films import save_episode_pictures
from evaluation.metrics import aggregate, mean_std, place_shares, run_metrics
from evaluation.mixed import DEFAULT_TEAMS, evaluate_mixed
from evaluation.protocols import Run, scenario_of
from evaluation.rollout import DEFAULT_BATCH_SIZE, Rollout, run_episodes
from simcore.scenario import Scenario
from trainers.algorithms import ALGORITHMS, get_algorithm

Logger = Callable[[str], None]
ALGO_ORDER = ALGORITHMS  # the paper tables' order, defined once by the trainer's algorithm registry
ENV_ORDER = ("C2-fixed", "C2", "R2", "R3")


_LOGGER = logging.getLogger(__name__)


@dataclass
class RunResult:
    """One run's evaluation."""

    run_dir: str
    seed: int
    metrics: dict[str, float]
    places: np.ndarray  # [A, A] place shares (see metrics.place_shares)
    frechet_mean: np.ndarray | None = None  # [A] mean Fréchet distance SA-only vs full
    frechet_share: np.ndarray | None = None  # [A]


@dataclass
class GroupResult:
    """All seeds of one (env, env config, algorithm; ``algo`` is the training label, :func:`run_label`)."""

    env_name: str
    algo: str
    env_config: dict[str, Any]
    agent_names: tuple[str, ...]
    scenario: Scenario = field(repr=False)  # built once from the env and env config (scenario_of)
    runs: list[RunResult] = field(default_factory=list)
    metrics_csvs: list[Path] = field(default_factory=list)
    mixed: list[tuple[tuple[int, ...], float]] = field(default_factory=list)  # (team seeds, success)
    mixed_note: str = ""
    showcase: Rollout | TrajectoryChange | None = None  # the first seed's rollout, for the figures
    showcase_policies: list[Any] = field(default_factory=list, repr=False)  # the first seed's, for the films

    @property
    def label(self) -> str:
        return f"{self.env_name}/{self.algo}"

    @property
    def seeds(self) -> list[int]:
        return [r.seed for r in self.runs]

    def summary(self) -> dict[str, tuple[float, float]]:
        """Mean ± std over seeds of every run metric."""
        return aggregate([r.metrics for r in self.runs])

    def success(self) -> tuple[float, float]:
        return mean_std(r.metrics["success"] for r in self.runs)

    def mixed_success(self) -> tuple[float, float] | None:
        return mean_std(s for _, s in self.mixed) if self.mixed else None

    def frechet_summary(self) -> dict[str, dict[str, tuple[float, float]]]:
        """``{"distance"|"share": {agent: (mean, std)}}`` over seeds (IATRPO groups)."""
        done = [r for r in self.runs if r.frechet_mean is not None and r.frechet_share is not None]
        if not done:
            return {}
        out: dict[str, dict[str, tuple[float, float]]] = {"distance": {}, "share": {}}
        for a, name in enumerate(self.agent_names):
            out["distance"][name] = mean_std(float(r.frechet_mean[a]) for r in done)  # type: ignore[index]
            out["share"][name] = mean_std(float(r.frechet_share[a]) for r in done)  # type: ignore[index]
        return out

    def place_summary(self) -> np.ndarray:
        """``[A, A, 2]`` mean and std over seeds of the place shares."""
        stack = np.stack([r.places for r in self.runs])
        with warnings.catch_warnings():  # all-NaN cells (no arrival in any seed) stay NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.stack([np.nanmean(stack, axis=0), np.nanstd(stack, axis=0)], axis=-1)


@dataclass
class Evaluation:
    """Every group's results and the settings that produced them."""

    groups: list[GroupResult]
    episodes: int
    seed: int
    sa_world: str
    wall_time: float = 0.0

    def group(self, env_name: str, algo: str) -> GroupResult | None:
        return next((g for g in self.groups if g.env_name == env_name and g.algo == algo), None)


def run_label(run: Run) -> str:
    """How a run's training is named in groups and reports: its ``label`` where it has one
    (``iatrpo+partners`` for a partner-robust IATRPO run), else its ``algo``."""
    return str(getattr(run, "label", "") or run.algo)


def _group_key(run: Run) -> tuple[str, str, str]:
    return run.env_name, json.dumps(run.env_config, sort_keys=True, default=str), run_label(run)


def _order(key: tuple[str, str, str]) -> tuple[int, str, int, str]:
    env, config, algo = key
    env_rank = ENV_ORDER.index(env) if env in ENV_ORDER else len(ENV_ORDER)
    base = algo.split("+")[0]  # a variant (iatrpo+partners) right after its algorithm
    algo_rank = ALGO_ORDER.index(base) if base in ALGO_ORDER else len(ALGO_ORDER)
    return env_rank, env + config, algo_rank, algo


def group_runs(runs: Sequence[Run]) -> list[list[Run]]:
    """Runs grouped by (env, env config, training label: :func:`run_label`, so partner-robust
    IATRPO runs form a group of their own beside plain IATRPO), seeds ascending; duplicate seeds
    are an error."""
    groups: dict[tuple[str, str, str], list[Run]] = {}
    for run in runs:
        groups.setdefault(_group_key(run), []).append(run)
    out = []
    for key in sorted(groups, key=_order):
        members = sorted(groups[key], key=lambda r: r.seed)
        seeds = [r.seed for r in members]
        if len(set(seeds)) != len(seeds):
            dirs = [str(r.run_dir) for r in members]
            raise ValueError(f"runs {dirs} of {key[0]}/{key[2]} repeat a seed ({seeds}); give each seed once")
        out.append(members)
    return out


def evaluate_runs(
    runs: Sequence[Run],
    *,
    episodes: int = 1000,
    seed: int = 0,
    frechet: bool = True,
    mixed: bool = True,
    mixed_count: int = DEFAULT_TEAMS,
    sa_world: str = "solo",
    batch_size: int = DEFAULT_BATCH_SIZE,
    log: Logger = _LOGGER.info,
    progress: Logger | None = None,
) -> Evaluation:
    """Evaluate ``runs`` (see the module docstring); returns the results, writes nothing.

    ``progress`` is called with a short status after every run and, with ``mixed``, after
    every group's mixed teams (run or skipped): ``len(runs)`` + (groups if ``mixed``) calls."""
    if not runs:
        raise ValueError("evaluate_runs needs at least one run")
    start = time.perf_counter()
    results = []
    grouped = group_runs(runs)
    pairs = [(m[0].env_name, run_label(m[0])) for m in grouped]
    for env, algo in sorted({p for p in pairs if pairs.count(p) > 1}):
        log(f"warning: runs of {env}/{algo} with different env configs form separate groups; "
            "the report's Tables I and II show only the first")
    for members in grouped:
        first = members[0]
        scenario = scenario_of(first)
        sa_scenario = scenario_of(first, solo_goals="own") if sa_world == "solo" else None
        group = GroupResult(first.env_name, run_label(first), dict(first.env_config), tuple(scenario.agent_names),
                            scenario)
        for run in members:
            tic = time.perf_counter()
            if len(run.policies) != scenario.num_agents:
                raise ValueError(f"run {run.run_dir} has {len(run.policies)} policies for {scenario.num_agents} agents")
            change: TrajectoryChange | None = None
            if frechet and get_algorithm(run.algo).has_single_agent_module:
                change = trajectory_change(scenario, run.policies, episodes, seed=seed, sa_world=sa_world,
                                           sa_scenario=sa_scenario, batch_size=batch_size)
                rollout = change.full
            else:
                rollout = run_episodes(scenario, run.policies, episodes, seed=seed,
                                       record=not group.runs, batch_size=batch_size)
            outcomes = rollout.outcomes
            result = RunResult(str(run.run_dir), run.seed, run_metrics(outcomes), place_shares(outcomes))
            if change is not None:
                result.frechet_mean, result.frechet_share = change.mean_distance, change.shares
            if not group.runs:
                group.showcase = change if change is not None else rollout
                group.showcase_policies = list(run.policies)
            group.runs.append(result)
            group.metrics_csvs.append(Path(run.metrics_csv))
            log(f"evaluated {group.label} seed {run.seed}: success {100 * result.metrics['success']:.1f}% "
                f"({time.perf_counter() - tic:.1f} s)")
            if progress is not None:
                progress(f"{group.label} seed {run.seed}")
        if mixed:
            if len(members) < scenario.num_agents:
                group.mixed_note = f"needs >= {scenario.num_agents} seeds, have {len(members)}"
            else:
                tic = time.perf_counter()
                teams = evaluate_mixed(scenario, members, episodes, seed=seed, count=mixed_count,
                                       batch_size=batch_size)
                group.mixed = [(t.team, float(np.mean(t.outcomes.success))) for t in teams]
                m, s = group.mixed_success() or (np.nan, np.nan)
                log(f"mixed {group.label}: {len(teams)} teams, success {100 * m:.1f} ± {100 * s:.1f}% "
                    f"({time.perf_counter() - tic:.1f} s)")
            if progress is not None:
                progress(f"{group.label} mixed teams" + (" skipped" if group.mixed_note else ""))
        results.append(group)
    return Evaluation(results, episodes, seed, sa_world, time.perf_counter() - start)


# ---------------------------------------------------------------------- outputs
def _slug(group: GroupResult) -> str:
    return f"{group.env_name}-{group.algo}"


def write_outputs(
    evaluation: Evaluation, out: Path, *, figures: bool = True, films: bool = True, gifs: bool = True,
    log: Logger = _LOGGER.info,
) -> dict[str, list[Path]]:
    """Write the CSVs, ``evaluation.json`` and (optionally) the figures and films under ``out``.

    Returns ``{"tables": [...], "figures": [...]}`` paths (figures as PNG, CSV pairs;
    films as filmstrip PNG and GIF of the first seed of every group).
    """
    out.mkdir(parents=True, exist_ok=True)
    written = {"tables": [*_write_tables(evaluation, out), write_json(out / "evaluation.json", to_json(evaluation))],
               "figures": []}
    if figures:
        written["figures"] = write_figures(evaluation, out / "figures")
    if films:
        for g in evaluation.groups:
            if not g.showcase_policies:
                continue
            tic = time.perf_counter()
            paths, seed, success = save_episode_pictures(g.scenario, g.showcase_policies,
                                                         out / "figures" / f"{_slug(g)}-episode",
                                                         seed=evaluation.seed, gif=gifs)
            written["figures"] += paths
            log(f"pictures {g.label} seed {g.runs[0].seed}: episode seed {seed} "
                f"({'success' if success else 'no success in 10 tries'}, {time.perf_counter() - tic:.1f} s)")
    return written


def _write_tables(evaluation: Evaluation, out: Path) -> list[Path]:
    per_run, summary, places, frechet, mixed_rows, success_rows = [], [], [], [], [], []
    for g in evaluation.groups:
        for r in g.runs:
            per_run += [[g.env_name, g.algo, r.seed, r.run_dir, k, v] for k, v in r.metrics.items()]
            for a, name in enumerate(g.agent_names):
                places.append([g.env_name, g.algo, r.seed, name, *r.places[a]])
                if r.frechet_mean is not None and r.frechet_share is not None:
                    frechet.append([g.env_name, g.algo, r.seed, name, r.frechet_mean[a], r.frechet_share[a]])
        summary += [[g.env_name, g.algo, len(g.runs), k, m, s] for k, (m, s) in g.summary().items()]
        mixed_rows += [[g.env_name, g.algo, "-".join(map(str, team)), success] for team, success in g.mixed]
        ms = g.mixed_success()
        success_rows.append([g.env_name, g.algo, len(g.runs), *g.success(), len(g.mixed),
                             *(ms if ms is not None else (np.nan, np.nan))])
    max_agents = max(len(g.agent_names) for g in evaluation.groups)
    place_cols = [f"place_{p + 1}" for p in range(max_agents)]
    places = [row + [np.nan] * (4 + max_agents - len(row)) for row in places]
    return [
        write_csv(out / "success.csv", ["env", "algo", "seeds", "success_mean", "success_std", "mixed_teams",
                                        "mixed_success_mean", "mixed_success_std"], success_rows),
        write_csv(out / "per_run.csv", ["env", "algo", "seed", "run_dir", "metric", "value"], per_run),
        write_csv(out / "summary.csv", ["env", "algo", "seeds", "metric", "mean", "std"], summary),
        write_csv(out / "places.csv", ["env", "algo", "seed", "agent", *place_cols], places),
        write_csv(out / "frechet.csv", ["env", "algo", "seed", "agent", "mean_distance", "share"], frechet),
        write_csv(out / "mixed.csv", ["env", "algo", "team_seeds", "success"], mixed_rows),
    ]


def to_json(evaluation: Evaluation) -> dict[str, Any]:
    """The evaluation as plain data (fractions, not percentages)."""
    return {
        "episodes": evaluation.episodes,
        "seed": evaluation.seed,
        "sa_world": evaluation.sa_world,
        "wall_time_s": evaluation.wall_time,
        "groups": [
            {
                "env": g.env_name, "algo": g.algo, "env_config": g.env_config, "agents": list(g.agent_names),
                "seeds": g.seeds, "success": g.success(),
                "summary": {k: list(v) for k, v in g.summary().items()},
                "mixed": {"teams": [{"seeds": list(t), "success": s} for t, s in g.mixed],
                          "success": g.mixed_success(), "note": g.mixed_note},
                "frechet": g.frechet_summary(),
                "runs": [{"run_dir": r.run_dir, "seed": r.seed, "metrics": r.metrics, "places": r.places,
                          "frechet_mean": r.frechet_mean, "frechet_share": r.frechet_share} for r in g.runs],
            }
            for g in evaluation.groups
        ],
    }


def write_figures(evaluation: Evaluation, out: Path) -> list[Path]:
    """Per env: training curves, first-arrival bars, compromise bars, a trajectory plot per algorithm."""
    written: list[Path] = []
    envs = list(dict.fromkeys(g.env_name for g in evaluation.groups))
    for env in envs:
        groups = [g for g in evaluation.groups if g.env_name == env]
        agents = groups[0].agent_names
        colours = agent_colours(groups[0].scenario)
        curves = {g.algo: g.metrics_csvs for g in groups if all(p.is_file() for p in g.metrics_csvs)}
        if curves:
            written += plot_training_curves(curves, agents, colours, out / f"{env}-training.png",
                                            f"{env}: training success and mean episode length per agent")
        first = {g.algo: {a: (float(m), float(s)) for a, (m, s) in zip(agents, g.place_summary()[:, 0], strict=True)}
                 for g in groups}
        written += plot_first_arrival(first, colours, out / f"{env}-first-arrival.png",
                                      f"{env}: which agent reaches its goal first")
        shares = {g.algo: g.frechet_summary()["share"] for g in groups if g.frechet_summary()}
        if shares:
            written += plot_compromise(shares, colours, out / f"{env}-compromise.png",
                                       f"{env}: share of trajectory change (Fréchet)")
        for g in groups:
            written += _trajectory_figure(g, out / f"{_slug(g)}-trajectories.png")
    return written


def _trajectory_figure(group: GroupResult, png: Path) -> list[Path]:
    scenario = group.scenario
    show = group.showcase
    if isinstance(show, TrajectoryChange):
        e = show.showcase_episode()
        full, single, goals = show.full.trajectories, show.single.trajectories, show.full.goals[e]
        assert full is not None and single is not None
        sa_paths: list[np.ndarray] | None = [single.path(e, a) for a in range(len(group.agent_names))]
    elif isinstance(show, Rollout) and show.trajectories is not None:
        success = np.asarray(show.outcomes.success)
        e = int(np.flatnonzero(success)[0]) if success.any() else 0
        full, goals, sa_paths = show.trajectories, show.goals[e], None
    else:
        return []
    paths = [full.path(e, a) for a in range(len(group.agent_names))]
    outcome = "success" if show_success(show, e) else "failure"
    title = f"{group.label} seed {group.runs[0].seed}, episode {e} ({outcome})"
    return plot_trajectories(scenario, paths, sa_paths, goals, agent_colours(scenario), png, title)


def show_success(show: Rollout | TrajectoryChange, episode: int) -> bool:
    rollout = show.full if isinstance(show, TrajectoryChange) else show
    return bool(rollout.outcomes.success[episode])
