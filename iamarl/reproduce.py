"""The paper's whole experimental section in one call: train, evaluate, mixed teams, figures, report.

:func:`reproduce` runs a :class:`Protocol` into a report folder::

    <out>/runs/<env>-<algo>-s<seed>/   one training run each (trainers.api.train)
    <out>/report.md                    Tables I and II beside the paper, details, figures, provenance
    <out>/*.csv, evaluation.json       the numbers in the report
    <out>/training.csv                 per run: iterations, training wall time, last training success
    <out>/figures/                     PNG + CSV per figure, filmstrips, GIFs

Training jobs run in parallel worker processes (``multiprocessing`` spawn context,
``jobs`` at a time; 1 runs them in this process), longest expected first. The protocol is
resumable: a finished run (``DONE`` in its folder) is skipped, a stopped one continues
from its last checkpoint (``trainers.api.train``), so rerunning the same command after an
interruption redoes nothing. A failed run is reported and left out of the evaluation;
the command then exits non-zero.

Evaluation uses every finished run, groups them by env and algorithm and, with ``jobs``
> 1, evaluates the groups in parallel processes too.

``backend="ray"`` runs the same training runs and evaluation groups as Ray tasks instead
(:class:`iamarl.distributed.pool.RayPool`, on the cluster at ``address`` or a local Ray
instance; the ``ray`` extra); the results are the same bits.

Budgets: each run uses the trainer's defaults and its tuned ``trainers/configs/<env>-<algo>.toml``,
then :attr:`Protocol.overrides` (``--set key=value``) on top. :data:`QUICK` is the small
version (R2 and C2-fixed, 2 seeds, IATRPO, shortened budgets, 200 evaluation
episodes) that finishes in a few minutes on 2 cores.

Messages (a run trained, a run evaluated, a warning) go to ``log``, by default INFO on the
:mod:`logging` loggers ``iamarl.reproduce`` and ``evaluation.pipeline`` (workers too).
The ``iamarl`` command shows them as plain lines on stderr
(:func:`simcore.progress.log_to_stderr` of :data:`LOGGERS`); a Python caller configures
:mod:`logging` the same way or passes its own ``log``. ``progress=True`` adds one
:class:`simcore.progress.Progress` for the whole protocol: a step per training run, per
run evaluated and per group's mixed teams, with the runs done / running / failed. Its
share and time left follow the work (:func:`protocol_work`: env steps, a run's training
``iterations x num_envs x rollout_steps``, an evaluation ``episodes x max_steps`` per run
and per mixed team), so a long C2 run counts for more than a short R2 one.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
import time
import traceback
from collections.abc import Callable, Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

from evaluation.files import read_csv_columns, to_floats, write_csv
from evaluation.markdown import markdown_table
from evaluation.mixed import DEFAULT_TEAMS
from evaluation.pipeline import ALGO_ORDER, ENV_ORDER, Evaluation, evaluate_runs, write_outputs
from evaluation.report import write_report
from simcore.progress import Progress, StderrHandler, log_to_stderr
from simcore.registry import ENVIRONMENTS
from trainers.algorithms import get_algorithm
from trainers.config import TrainConfig, build_config
from trainers.runfolder import config_path, is_done, read_config
from trainers.runlock import LOCK_FILE

Logger = Callable[[str], None]
BACKENDS = ("local", "ray")
"""Where ``reproduce`` runs its tasks: this machine's processes, or Ray tasks (:mod:`iamarl.distributed.pool`)."""
LOGGERS = ("iamarl", "evaluation")
"""The loggers whose INFO messages the ``iamarl`` command shows on stderr (:func:`simcore.progress.log_to_stderr`)."""
_LOGGER = logging.getLogger(__name__)


@dataclass(frozen=True)
class Protocol:
    """What to train and how to evaluate it (defaults: the paper's full protocol)."""

    envs: tuple[str, ...] = ENV_ORDER
    algos: tuple[str, ...] = ALGO_ORDER
    seeds: int = 5
    episodes: int = 1000
    mixed_teams: int = DEFAULT_TEAMS
    eval_seed: int = 0
    overrides: dict[str, Any] = field(default_factory=dict)
    gifs: bool = True
    threads: int = 1
    note: str = ""
    """Said at the top of the report's protocol section (e.g. that the budgets are shortened)."""

    def __post_init__(self) -> None:
        unknown = [e for e in self.envs if e not in ENVIRONMENTS]
        if unknown or not self.envs:
            raise ValueError(f"envs must be a non-empty subset of {sorted(ENVIRONMENTS)}, got {list(self.envs)}")
        bad = [a for a in self.algos if a not in ALGO_ORDER]
        if bad or not self.algos:
            raise ValueError(f"algos must be a non-empty subset of {list(ALGO_ORDER)}, got {list(self.algos)}")
        for name, value in (("seeds", self.seeds), ("episodes", self.episodes), ("mixed_teams", self.mixed_teams),
                            ("threads", self.threads)):
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        from trainers.api import resolve_config

        for env in self.envs:  # a bad override fails here, before any run is trained
            for algo in self.algos:
                resolve_config(env, algo, 0, {"threads": self.threads, **self.overrides})

    def jobs(self, runs_dir: Path, critic_thread: bool = True) -> list[TrainJob]:
        """Every (env, algo, seed) training job, longest expected first (R3 and IATRPO's two stages).

        ``critic_thread`` is the trainer's runtime switch (a second thread per run); the
        protocol's ``overrides`` win over it."""
        weight = {"R3": 3, "C2": 2, "R2": 1, "C2-fixed": 0}
        order = sorted(((e, a) for e in self.envs for a in self.algos),
                       key=lambda ea: (-weight.get(ea[0], 0), -_phase_count(ea[1])))
        overrides = {"threads": self.threads, "critic_thread": critic_thread, **self.overrides}
        return [TrainJob(e, a, s, runs_dir / f"{e}-{a}-s{s}", overrides) for e, a in order for s in range(self.seeds)]


QUICK_OVERRIDES: dict[str, Any] = {
    "num_envs": 64,
    "rollout_steps": 64,
    "stage1_iterations": 80,
    "stage2_iterations": 120,
    "checkpoint_every": 20,
    "tensorboard": False,
}
"""Shortened budgets of ``--quick``: the tuned configs' batch (4,096 env steps per iteration),
IATRPO 80 + 120 iterations instead of the configs' 150 + 400. The committed runs' stage 1
reaches 90 % goal reach by iteration 27-65 and stage 2 90 % success 30-80 iterations after
it starts (``results/paper-reproduction/runs/*-iatrpo-s*/metrics.csv``)."""

QUICK_NOTE = ("**Shortened budgets.** This is the quick version of the protocol: IATRPO only, 2 seeds, "
              "80 + 120 training iterations per run instead of the tuned configs' 150 + 400, and 200 "
              "evaluation episodes instead of 1000. The full protocol: `iamarl reproduce`.")

QUICK = Protocol(envs=("C2-fixed", "R2"), algos=("iatrpo",), seeds=2, episodes=200,
                 overrides=QUICK_OVERRIDES, gifs=True, note=QUICK_NOTE)


@dataclass(frozen=True)
class TrainJob:
    env: str
    algo: str
    seed: int
    run_dir: Path
    overrides: dict[str, Any]

    @property
    def label(self) -> str:
        return f"{self.env}/{self.algo} seed {self.seed}"

    @property
    def done(self) -> bool:
        return is_done(self.run_dir)

    @cached_property
    def config(self) -> TrainConfig:
        """The run's resolved config (defaults, its tuned config file, the overrides), read once."""
        from trainers.api import resolve_config

        return resolve_config(self.env, self.algo, self.seed, self.overrides)

    @cached_property
    def _work(self) -> float:
        iterations = sum(phase.iterations for phase in get_algorithm(self.algo).phases(self.config, self.run_dir))
        return float(iterations * self.config.num_envs * self.config.rollout_steps)

    def work(self) -> float:
        """The run's training work in env steps: its phases' iterations x ``num_envs x rollout_steps``."""
        return self._work

    def evaluation_work(self, episodes: int) -> float:
        """The env steps of evaluating the run, at most: ``episodes x`` its env's ``max_steps``."""
        from simcore.registry import make_scenario

        return float(episodes * make_scenario(self.env, **self.config.env_config).max_steps)


def protocol_work(jobs: Sequence[TrainJob], train: Sequence[TrainJob], episodes: int, mixed_teams: int,
                  mixed: bool = True) -> tuple[int, float, int, float]:
    """The whole protocol's steps and work for one :class:`~simcore.progress.Progress`:
    ``(training steps, training work, evaluation steps, evaluation work)`` when the runs
    ``train`` are trained and all of ``jobs`` then evaluated (work in env steps: see
    :meth:`TrainJob.work` and :meth:`TrainJob.evaluation_work`; a group's mixed teams count
    ``mixed_teams`` evaluations of one of its runs)."""
    groups: dict[tuple[str, str], TrainJob] = {}
    for job in jobs:
        groups.setdefault((job.env, job.algo), job)
    evaluation = sum(job.evaluation_work(episodes) for job in jobs)
    if mixed:
        evaluation += sum(mixed_teams * job.evaluation_work(episodes) for job in groups.values())
    return (len(train), sum(job.work() for job in train), len(jobs) + (len(groups) if mixed else 0),
            float(evaluation))


def _train_one(job: TrainJob) -> tuple[TrainJob, float, str]:
    """Worker: train one job; returns (job, seconds, error text or "")."""
    tic = time.perf_counter()
    try:
        from trainers.api import train

        train(job.env, job.algo, job.seed, job.run_dir, dict(job.overrides), progress=False)
    except Exception:  # reported to the parent, which carries on with the other runs
        return job, time.perf_counter() - tic, traceback.format_exc()
    return job, time.perf_counter() - tic, ""


def _worker_logging(shown: bool) -> None:
    """Pool initializer: a worker shows its messages as the parent does (a spawned interpreter starts bare)."""
    if shown:
        log_to_stderr(*LOGGERS)


def make_pool(workers: int) -> Any:
    """A spawn-context process pool (fresh interpreters: no forked torch or matplotlib state).

    Its workers show their :mod:`logging` messages on stderr when this process does
    (:func:`simcore.progress.log_to_stderr` of :data:`LOGGERS`, as the ``iamarl`` command sets)."""
    shown = any(isinstance(h, StderrHandler) for h in logging.getLogger("evaluation").handlers)
    return multiprocessing.get_context("spawn").Pool(workers, initializer=_worker_logging, initargs=(shown,))


def train_all(jobs: Sequence[TrainJob], workers: int, log: Logger = _LOGGER.info, *, pool: Any = None,
              progress: bool = False, bar: Progress | None = None) -> dict[str, str]:
    """Train every unfinished job with ``workers`` processes; returns ``{label: error}`` of the failures.

    ``pool``: an existing :func:`make_pool` pool to use (it stays open); otherwise one is
    made and closed here (none when ``workers`` is 1: the jobs run in this process).
    ``progress``: a :class:`simcore.progress.Progress` over the runs on stderr; ``bar``: an
    existing one to advance instead (a step per run, with :meth:`TrainJob.work` when it
    counts work; it stays open), as :func:`reproduce` does for the whole protocol.
    """
    from trainers.api import config_drift

    todo = [j for j in jobs if not j.done]
    skipped = len(jobs) - len(todo)
    if skipped:
        log(f"{skipped} of {len(jobs)} runs already finished (DONE); skipping them")
    for job in jobs:
        drift = config_drift(job.env, job.algo, job.seed, job.run_dir, job.overrides)
        if drift:
            state = "finished and reused as it is" if job.done else "resumed with its own config"
            log(f"warning: {job.run_dir} was trained with other values of {drift} than the config now gives; "
                f"it is {state} (delete the folder to train it afresh)")
    failures: dict[str, str] = {}
    if not todo:
        return failures
    if hasattr(pool, "ray"):
        log(f"training {len(todo)} runs as Ray tasks")
    else:
        log(f"training {len(todo)} runs with {workers} worker process{'es' if workers > 1 else ''}")
    own = pool is None and workers > 1
    if own:
        pool = make_pool(min(workers, len(todo)))
    results: Any = map(_train_one, todo) if pool is None else pool.imap_unordered(_train_one, todo)
    shared = bar is not None
    if bar is None:
        bar = Progress(len(todo), desc="training", unit="runs", enabled=progress, every=0)
    returned: set[Path] = set()
    try:
        for k, (job, seconds, error) in enumerate(results, 1):
            status = "failed" if error else "trained"
            log(f"[{k}/{len(todo)}] {status} {job.label} in {seconds:.0f} s -> {job.run_dir}")
            if error:
                failures[job.label] = error
                log(error)
            returned.add(job.run_dir)
            running = sum(_is_running(j.run_dir) for j in todo if j.run_dir not in returned)
            bar.update(status=f"training: {k - len(failures)} done, {running} running, {len(failures)} failed; "
                              f"{status} {job.label}", work=job.work() if bar.work_total is not None else None)
    finally:
        if not shared:
            bar.close()
        if own:
            pool.close()
            pool.join()
    return failures


def _is_running(run_dir: Path) -> bool:
    """Whether a writer holds ``run_dir`` now: its ``.lock`` names a holder (:mod:`trainers.runlock`
    clears the note on release; a killed writer's note stays until the retry takes over)."""
    try:
        return bool((run_dir / LOCK_FILE).read_bytes().strip())
    except OSError:
        return False


def _evaluate_dirs(dirs: Sequence[Path], kwargs: dict[str, Any]) -> Evaluation:
    """Worker: load the runs of one group and evaluate them."""
    import torch

    from trainers.policy import load_run

    kwargs = dict(kwargs)
    torch.set_num_threads(int(kwargs.pop("threads", 1)))
    return evaluate_runs([load_run(d) for d in dirs], **kwargs)


def _group_of(run_dir: Path) -> str:
    """The (env, env config, training label) key of a run folder, from its ``config.toml``
    (the label as :func:`evaluation.pipeline.run_label` groups: ``iatrpo+partners`` apart)."""
    try:
        config = read_config(run_dir)
    except (OSError, ValueError) as error:
        raise ValueError(f"cannot read the run config {config_path(run_dir)}: {error}") from None
    return json.dumps([config.env, config.env_config, get_algorithm(config.algo).label(config)], sort_keys=True)


def _phase_count(algo: str) -> int:
    """How many training phases ``algo`` runs (IATRPO's two stages take longest)."""
    return len(get_algorithm(algo).phases(build_config({"algo": algo}), Path()))


def _evaluate_group(job: tuple[int, Sequence[Path], dict[str, Any]]) -> tuple[int, Evaluation]:
    """Worker: :func:`_evaluate_dirs` of group ``k`` of ``job = (k, dirs, kwargs)``, returned with ``k``
    (``imap_unordered`` hands the groups back as they finish)."""
    k, dirs, kwargs = job
    return k, _evaluate_dirs(dirs, kwargs)


def evaluate_dirs(
    dirs: Sequence[Path], *, workers: int = 1, threads: int = 1, log: Logger = _LOGGER.info, pool: Any = None,
    progress: bool = False, bar: Progress | None = None, step_work: float | None = None, **kwargs: Any,
) -> Evaluation:
    """Evaluate run folders; with ``workers`` > 1 (or a ``pool``), one (env, algo) group per worker process.

    ``progress``: a :class:`simcore.progress.Progress` on stderr, a step per run and per group's
    mixed teams (in worker processes a group's steps arrive together when it is done); ``bar``:
    an existing one to advance instead (it stays open), each step with ``step_work`` when it
    counts work."""
    groups: dict[str, list[Path]] = {}
    for d in dirs:  # as pipeline.group_runs groups them: env, env config, algorithm
        groups.setdefault(_group_of(d), []).append(d)
    mixed = bool(kwargs.get("mixed", True))
    own = bar is None
    if bar is None:
        bar = Progress(len(dirs) + (len(groups) if mixed else 0), desc="evaluating", unit="steps", enabled=progress)
    use_bar = bar

    def advance(steps: int, status: str) -> None:
        use_bar.update(steps, status=status, work=None if use_bar.work_total is None else steps * (step_work or 0.0))

    tic = time.perf_counter()
    if len(groups) == 1 or (pool is None and workers == 1):
        with bar if own else nullcontext(bar):
            evaluation = _evaluate_dirs(list(dirs), {"threads": threads, "log": log,
                                                     "progress": lambda status: advance(1, status), **kwargs})
    else:
        args = [(k, g, {"threads": threads, **kwargs}) for k, g in enumerate(groups.values())]
        found: dict[int, Evaluation] = {}
        with (bar if own else nullcontext(bar)), (make_pool(min(workers, len(groups))) if pool is None
                                                  else nullcontext(pool)) as use:
            for k, part in use.imap_unordered(_evaluate_group, args):
                found[k] = part
                advance(len(args[k][1]) + mixed, f"{part.groups[0].label} done")
        parts = [found[k] for k in range(len(args))]
        merged = [g for part in parts for g in part.groups]
        order = {(e, a): k for k, (e, a) in enumerate((e, a) for e in ENV_ORDER for a in ALGO_ORDER)}
        merged.sort(key=lambda g: order.get((g.env_name, g.algo), len(order)))
        evaluation = replace(parts[0], groups=merged)  # the workers logged their progress themselves
    evaluation.wall_time = time.perf_counter() - tic
    return evaluation


def training_table(jobs: Sequence[TrainJob], out: Path) -> tuple[Path, list[list[Any]]]:
    """``training.csv``: per finished run, its iterations, training wall time and last training success."""
    rows: list[list[Any]] = []
    for job in jobs:
        csv_path = job.run_dir / "metrics.csv"
        if not job.done or not csv_path.is_file():
            continue
        cols = read_csv_columns(csv_path)
        wall = to_floats(cols.get("wall_time", ["nan"]))  # accumulates over the whole run, stages included
        success = to_floats(cols.get("success_rate", ["nan"]))
        rows.append([job.env, job.algo, job.seed, len(cols["iteration"]), wall[-1], success[-1] if success else ""])
    path = write_csv(out / "training.csv", ["env", "algo", "seed", "iterations", "train_wall_time_s",
                                            "last_train_success"], rows)
    return path, rows


def _training_notes(protocol: Protocol, rows: Sequence[Sequence[Any]], failures: dict[str, str],
                    train_seconds: float | None, missing: Sequence[str] = ()) -> list[str]:
    """The report's protocol section; ``train_seconds`` None: this call trained nothing (``--no-train``)."""
    from trainers.api import default_config_file

    lines = ["## Protocol", "", *([protocol.note, ""] if protocol.note else []),
             f"- environments: {', '.join(protocol.envs)}; algorithms: {', '.join(protocol.algos)}; "
             f"seeds: 0..{protocol.seeds - 1}",
             f"- evaluation: {protocol.episodes} seeded episodes per run (seed {protocol.eval_seed}, the same "
             f"episodes for every run), up to {protocol.mixed_teams} mixed teams per (env, algorithm)",
             f"- budget overrides on top of the trainer's defaults and configs: `{protocol.overrides or {}}`"]
    configs = sorted({str(p.relative_to(p.parent.parent)) for e in protocol.envs for a in protocol.algos
                      if (p := default_config_file(e, a)) is not None})
    if configs:
        lines.append(f"- tuned config files used: {', '.join(configs)}")
    if train_seconds is None:
        lines += ["- training: none in this call (`--no-train`); each run's own training time is below", ""]
    else:
        lines += [f"- training wall time (all runs, {protocol.threads} torch thread(s) per run): {train_seconds:.0f} s",
                  ""]
    if rows:
        lines += markdown_table(
            ["env", "algo", "seed", "iterations", "training wall time (s)", "last training success"],
            [[e, a, str(s), str(it), f"{w:.0f}", f"{100 * float(x):.1f} %"] for e, a, s, it, w, x in rows])
        lines.append("")
    if failures:
        lines += ["**Failed runs (left out of the evaluation):** " + ", ".join(sorted(failures)), ""]
    if missing:
        lines += [f"**Not trained yet ({len(missing)} of the protocol's runs, left out):** " + ", ".join(missing), ""]
    return lines


def reproduce(
    protocol: Protocol,
    out: Path,
    *,
    workers: int | None = None,
    command: str = "",
    title: str = "Paper reproduction",
    log: Logger = _LOGGER.info,
    train: bool = True,
    progress: bool = False,
    backend: str = "local",
    address: str | None = None,
) -> tuple[Path, dict[str, str]]:
    """Train, evaluate and report ``protocol`` into ``out``; returns (report path, failures).

    ``train=False`` trains nothing: the report covers the protocol's runs that have
    finished and lists the others as not trained (an interim report of a long protocol).
    ``progress``: progress indicators on stderr for the training and the evaluation.
    ``backend``: ``"local"`` (processes on this machine) or ``"ray"`` (Ray tasks on the cluster at
    ``address``, None: a local Ray instance); ``workers`` then defaults to the cluster's CPUs."""
    start = time.perf_counter()
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
    if address is not None and backend != "ray":
        raise ValueError("address is for backend='ray' (--backend ray --address HOST:PORT)")
    out = Path(out)
    pool: Any = None
    cpus = os.cpu_count() or 1
    if backend == "ray":  # a bad or unreachable address fails here, before anything is trained
        from iamarl.distributed.pool import RayPool

        pool = RayPool(address)
        cpus = pool.total_cpus()
    workers = workers or cpus
    # a run's critic thread needs a core of its own: only when the workers leave one spare each
    jobs = protocol.jobs(out / "runs", critic_thread=2 * workers * protocol.threads <= cpus)
    if pool is None and workers > 1:
        pool = make_pool(min(workers, len(jobs)))  # one pool: workers import torch once
    bar = _protocol_bar(jobs, protocol, train, progress)
    try:
        failures = train_all(jobs, workers, log, pool=pool, bar=bar) if train else {}
        train_seconds = time.perf_counter() - start
        finished = [j.run_dir for j in jobs if j.done]
        missing = [j.label for j in jobs if not j.done and j.label not in failures]
        if missing:
            log(f"{len(missing)} of {len(jobs)} runs not trained: {', '.join(missing)}")
        if not finished:
            raise RuntimeError(f"no run finished; failures: {sorted(failures)}")
        log(f"evaluating {len(finished)} runs ({protocol.episodes} episodes each)")
        steps = bar.total - bar.done  # the evaluation's share, planned for every run
        step_work = (bar.work_total - bar.work_done) / steps if bar.work_total is not None and steps else 0.0
        evaluation = evaluate_dirs(finished, workers=workers, threads=protocol.threads, log=log, pool=pool,
                                   bar=bar, step_work=step_work, episodes=protocol.episodes,
                                   seed=protocol.eval_seed, mixed_count=protocol.mixed_teams)
        if bar.done < bar.total:  # runs that failed or were not trained are not evaluated
            bar.update(bar.total - bar.done, status=f"{len(jobs) - len(finished)} runs not evaluated",
                       work=None if bar.work_total is None else max(0.0, bar.work_total - bar.work_done))
    finally:
        bar.close()
        if pool is not None:
            pool.close()
            pool.join()
    import torch

    torch.set_num_threads(protocol.threads)  # the films' policies run in this process
    written = write_outputs(evaluation, out, gifs=protocol.gifs, log=log)
    train_csv, rows = training_table(jobs, out)
    notes = _training_notes(protocol, rows, failures, train_seconds if train else None, missing)
    total = time.perf_counter() - start
    provenance = {"command": command or "(python API)", "total wall time": f"{total:.0f} s",
                  "training wall time": f"{train_seconds:.0f} s" if train else "none (--no-train)",
                  "worker processes": workers if backend == "local" else f"Ray tasks ({address or 'local Ray'}, "
                                                                         f"{cpus} CPUs)",
                  "git commit": _git_commit()}
    report = write_report(evaluation, out / "report.md", title=title, figures=written["figures"],
                          tables=[train_csv, *written["tables"]], provenance=provenance, notes=notes)
    log(f"report: {report} ({total:.0f} s in all)")
    return report, failures


def _protocol_bar(jobs: Sequence[TrainJob], protocol: Protocol, train: bool, enabled: bool) -> Progress:
    """The one :class:`~simcore.progress.Progress` of :func:`reproduce`: the unfinished runs' training, then
    every run's evaluation and each group's mixed teams, sized by their work (:func:`protocol_work`)."""
    if not enabled:
        return Progress(0, enabled=False)
    todo = [j for j in jobs if not j.done] if train else []
    train_steps, train_work, eval_steps, eval_work = protocol_work(jobs, todo, protocol.episodes,
                                                                  protocol.mixed_teams)
    return Progress(train_steps + eval_steps, desc="protocol", unit="steps", every=0.02,
                    work_total=train_work + eval_work)


def _git_commit() -> str:
    import subprocess

    try:
        root = Path(__file__).resolve().parents[1]
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
        return sha + (" (uncommitted changes)" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
