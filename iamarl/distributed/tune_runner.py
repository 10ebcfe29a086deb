"""``iamarl sweep``: a parsed sweep (:mod:`iamarl.distributed.sweepfile`) run on Ray Tune's ``Tuner``.

The sweep folder ``<out>``::

    <out>/sweep.toml          the sweep file, copied at the first start (a rerun must give the same file)
    <out>/runs/<trial>/       one normal run folder per trial (trainers.api.train)
    <out>/tune/<name>/        Tune's experiment state (what Tuner.restore reads)
    <out>/sweep.md, .csv, .png   the report (iamarl.distributed.sweep_report)

Each trial is a function trainable that calls :func:`trainers.api.train` with its
``on_iteration`` hook, which reports every iteration to Tune (``tune.report``: the
iteration, the objective over the last ``window`` iterations, the raw column). ASHA
(``scheduler = "asha"``) stops trials on that objective with ``time_attr = "iteration"``;
Optuna (``search = "optuna"``) draws the ``[random]`` fields. A trial asks Tune for
``threads`` CPUs (twice that with the critic thread).

Failures and resumes: the trial's run folder is its checkpoint. A trial whose worker or
node dies is retried by Tune (``max_failures``) and the retry resumes the run folder from
its last checkpoint, so ``metrics.csv`` holds each iteration once. A killed driver is
resumed by running the same command again: ``Tuner.restore`` picks the experiment up
(finished trials stay finished, unfinished and errored ones resume their run folders). A
trial whose run folder is already ``DONE`` reports its recorded iterations and returns.

Ray is imported here at module level; only ``iamarl sweep`` imports this module.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from ray import tune
from ray.tune.schedulers import ASHAScheduler

from evaluation.files import read_csv_columns, to_floats
from iamarl.distributed.address import connect
from iamarl.distributed.sweep_report import collect, write_sweep_report
from iamarl.distributed.sweepfile import Choice, Range, Sweep, SweepFileError, Trial
from simcore.atomic import atomic_write_bytes
from simcore.progress import Progress
from trainers.runfolder import is_done, metrics_path

_LOGGER = logging.getLogger(__name__)
Logger = Callable[[str], None]


class ObjectiveWindow:
    """The mean of the last ``window`` non-nan values given to :meth:`add` (nan before the first)."""

    def __init__(self, window: int) -> None:
        self.window = window
        self.values: list[float] = []

    def add(self, value: Any) -> float:
        v = float(value)
        if v == v:  # not nan
            self.values = [*self.values, v][-self.window:]
        return sum(self.values) / len(self.values) if self.values else float("nan")


def _recorded_rows(run_dir: Path, column: str) -> list[tuple[int, float]]:
    """(iteration, objective column) of every row of ``metrics.csv``."""
    path = metrics_path(run_dir)
    if not path.is_file():
        return []
    cols = read_csv_columns(path)
    return list(zip((int(i) for i in cols.get("iteration", [])), to_floats(cols.get(column, [])), strict=True))


def trial_of(config: Mapping[str, Any], setup: Mapping[str, Any], trial_id: str) -> Trial:
    """The :class:`Trial` of one Tune trial: a grid/random sweep passes it whole, Optuna only the drawn values."""
    if "trial" in config:
        return Trial.from_dict(config["trial"])
    values = {name: config[name] for name in setup["swept"]}
    return Trial(0, setup["env"], setup["algo"], setup["seed"], values, {**setup["fixed"], **values}, tag=trial_id)


def run_trial(config: dict[str, Any], setup: dict[str, Any]) -> None:
    """The function trainable: train (or resume, or replay) one trial's run folder, reporting each iteration."""
    from trainers.api import train

    trial = trial_of(config, setup, tune.get_context().get_trial_id())
    run_dir = Path(setup["runs_dir"]) / trial.name
    column = setup["objective"]
    window = ObjectiveWindow(int(setup["window"]))
    primed = [False]

    def report(row: Mapping[str, Any]) -> None:
        if not primed[0]:  # a resumed run: the window starts with the iterations it already has
            primed[0] = True
            for iteration, value in _recorded_rows(run_dir, column):
                if iteration < int(row["iteration"]):
                    window.add(value)
        value = float(row[column])
        tune.report({"iteration": int(row["iteration"]), "objective": window.add(value), column: value,
                     "trial_name": trial.name})

    if is_done(run_dir):  # finished before the driver recorded it: report what it holds
        for iteration, value in _recorded_rows(run_dir, column):
            tune.report({"iteration": iteration, "objective": window.add(value), column: value,
                         "trial_name": trial.name})
        primed[0] = True
        return
    train(trial.env, trial.algo, trial.seed, run_dir, dict(trial.overrides), progress=False, on_iteration=report)


def _space(spec: Range | Choice) -> Any:
    if isinstance(spec, Choice):
        return tune.choice(list(spec.values))
    if spec.integer:
        return tune.randint(int(spec.low), int(spec.high) + 1)
    return tune.loguniform(spec.low, spec.high) if spec.log else tune.uniform(spec.low, spec.high)


def _max_iterations(sweep: Sweep) -> int:
    from trainers.algorithms import get_algorithm
    from trainers.api import resolve_config

    trials = sweep.trials() if sweep.search != "optuna" else [
        Trial(0, sweep.envs[0], sweep.algos[0], sweep.seeds[0], {}, dict(sweep.fixed))]
    most = 1
    for t in trials:
        cfg = resolve_config(t.env, t.algo, t.seed, t.overrides)
        most = max(most, sum(p.iterations for p in get_algorithm(t.algo).phases(cfg, Path())))
    return most


def cpus_per_trial(sweep: Sweep) -> float:
    """``threads`` x (2 with the critic thread, else 1) of the first trial's resolved config."""
    from trainers.api import resolve_config

    t = sweep.trials()[0] if sweep.search != "optuna" else None
    cfg = resolve_config(t.env if t else sweep.envs[0], t.algo if t else sweep.algos[0],
                         t.seed if t else sweep.seeds[0], t.overrides if t else sweep.fixed)
    return float(cfg.threads * (2 if cfg.critic_thread else 1))


_PROGRESS: dict[str, Any] = {"total": 0, "initial": 0, "enabled": False, "folders": []}
"""What this driver's :class:`SweepProgress` shows (set by :func:`run_sweep` before ``fit``)."""


class SweepProgress(tune.Callback):  # type: ignore[misc]
    """One :class:`simcore.progress.Progress` over the sweep's trials: done, running, failed, ETA.

    ``Tuner.restore`` brings back the callbacks pickled by the first driver, not new ones, so
    the bar and the counts are not pickled: they start from :data:`_PROGRESS`, which this
    driver's :func:`run_sweep` sets (the trials already finished count as done)."""

    def __init__(self) -> None:
        self._fresh()

    def _fresh(self) -> None:
        self.bar = Progress(_PROGRESS["total"], desc="sweep", unit="trials", initial=_PROGRESS["initial"],
                            enabled=_PROGRESS["enabled"], every=0)
        self.running: set[str] = set()
        self.done, self.failed, self.retries = int(_PROGRESS["initial"]), 0, 0

    def __getstate__(self) -> dict[str, Any]:
        return {}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._fresh()

    @staticmethod
    def _name(trial: Any) -> str:
        config = getattr(trial, "config", None) or {}
        return Trial.from_dict(config["trial"]).name if "trial" in config else str(trial.trial_id)

    def _status(self, what: str) -> str:
        retried = f", {self.retries} retried" if self.retries else ""
        return f"{self.done} done, {len(self.running)} running, {self.failed} failed{retried}; {what}"

    def on_trial_start(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
        self.running.add(trial.trial_id)

    def on_trial_recover(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
        self.retries += 1

    def on_trial_complete(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
        self.running.discard(trial.trial_id)
        folders: list[Path] = _PROGRESS["folders"]  # grid and random: the finished run folders are the count
        done = sum(is_done(f) for f in folders) if folders else self.done + 1
        step, self.done = max(0, done - self.done), max(done, self.done)
        self.bar.update(step, status=self._status(f"{self._name(trial)} done"))

    def on_trial_error(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
        self.running.discard(trial.trial_id)
        self.failed += 1
        self.bar.update(status=self._status(f"{self._name(trial)} failed"))

    def on_experiment_end(self, trials: list[Any], **info: Any) -> None:
        self.bar.close()


def _keep_sweep_file(sweep: Sweep, out: Path) -> None:
    """``<out>/sweep.toml``: written at the first start; a rerun with another file is a named error."""
    copy = out / "sweep.toml"
    text = sweep.path.read_bytes() if sweep.path.is_file() else b""
    if copy.is_file():
        if copy.read_bytes() != text:
            raise SweepFileError(f"sweep folder {str(out)!r} holds another sweep (its sweep.toml differs from "
                                 f"{str(sweep.path)!r}); give another --out, or the same file to resume it")
        return
    atomic_write_bytes(copy, text)


def run_sweep(sweep: Sweep, out: Path, *, address: str | None = None, progress: bool = True,
              log: Logger = _LOGGER.info, command: str = "") -> Path:
    """Run (or resume) ``sweep`` into ``out`` on the cluster at ``address`` (None: local Ray); returns ``sweep.md``."""
    start = time.perf_counter()
    out = Path(out).resolve()
    connect(address)  # an unreachable address fails here, before any folder is made
    out.mkdir(parents=True, exist_ok=True)
    _keep_sweep_file(sweep, out)
    runs_dir = out / "runs"
    trials = sweep.trials() if sweep.search != "optuna" else []
    setup = {"runs_dir": str(runs_dir), "objective": sweep.objective, "window": sweep.window,
             "swept": sweep.swept, "fixed": dict(sweep.fixed), "env": sweep.envs[0], "algo": sweep.algos[0],
             "seed": sweep.seeds[0]}
    trainable = tune.with_resources(tune.with_parameters(run_trial, setup=setup), {"cpu": cpus_per_trial(sweep)})
    if sweep.search == "optuna":
        from ray.tune.search.optuna import OptunaSearch

        param_space: dict[str, Any] = {name: _space(spec) for name, spec in sweep.draws.items()}
        search_alg: Any = OptunaSearch(seed=sweep.seed)
    else:
        param_space, search_alg = {"trial": tune.grid_search([t.to_dict() for t in trials])}, None
    # max_t one past the longest trial: ASHA would otherwise stop a trial at its last iteration, before its DONE
    scheduler = (ASHAScheduler(time_attr="iteration", max_t=_max_iterations(sweep) + 1,
                               grace_period=sweep.grace_period, reduction_factor=sweep.reduction_factor)
                 if sweep.scheduler == "asha" else None)
    initial = sum(is_done(runs_dir / t.name) for t in trials)
    _PROGRESS.update(total=sweep.trial_count(), initial=initial, enabled=progress,
                     folders=[runs_dir / t.name for t in trials])
    bar = SweepProgress()
    run_config = tune.RunConfig(name=sweep.name, storage_path=str(out / "tune"), verbose=0, callbacks=[bar],
                                failure_config=tune.FailureConfig(max_failures=sweep.max_failures))
    experiment = out / "tune" / sweep.name
    if tune.Tuner.can_restore(str(experiment)):
        log(f"resuming the sweep in {experiment} (finished trials are kept)")
        tuner = tune.Tuner.restore(str(experiment), trainable=trainable, resume_unfinished=True, resume_errored=True)
    else:
        log(f"sweep {sweep.name}: {sweep.trial_count()} trials ({sweep.search}"
            f"{', ASHA' if scheduler else ''}) -> {out}")
        tune_config = tune.TuneConfig(metric="objective", mode=sweep.mode, search_alg=search_alg, scheduler=scheduler,
                                      num_samples=sweep.samples if sweep.search == "optuna" else 1,
                                      max_concurrent_trials=sweep.max_concurrent or None)
        tuner = tune.Tuner(trainable, param_space=param_space, tune_config=tune_config, run_config=run_config)
    grid = tuner.fit()
    placed: list[tuple[Trial, Path]] = []
    failed: set[str] = set()
    for result in (grid[k] for k in range(len(grid))):
        trial_id = Path(result.path).name if result.path else ""
        trial = trial_of(result.config or {}, setup, _trial_id(result, trial_id))
        placed.append((trial, runs_dir / trial.name))
        if result.error is not None:
            failed.add(trial.name)
    placed.sort(key=lambda tp: (tp[0].index, tp[0].name))
    results = collect(sweep, placed, failed)
    provenance = {"command": command or "(python API)", "cluster": address or "a local Ray instance",
                  "wall time of this call": f"{time.perf_counter() - start:.0f} s"}
    report = write_sweep_report(sweep, results, out, provenance)
    log(f"sweep report: {report}")
    return report


def _trial_id(result: Any, fallback: str) -> str:
    """The Tune trial id of a ``Result`` (its metrics hold it once it reported; else its folder's name
    ``run_trial_<id>_...``)."""
    metrics = result.metrics or {}
    if "trial_id" in metrics:
        return str(metrics["trial_id"])
    parts = fallback.split("_")
    return parts[2] if len(parts) > 2 and parts[:2] == ["run", "trial"] else fallback
