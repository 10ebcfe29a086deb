"""The sweep file of ``iamarl sweep SWEEP.toml``: its parser and the expansion into trials (no Ray needed).

A sweep file is TOML (the format is documented in ``docs/sweeps.md``; an example is
``trainers/sweeps/example.toml``)::

    [sweep]
    name = "r2-kl"                 # the Tune experiment's name (letters, digits, - and _)
    envs = ["R2"]                  # env names (simcore.registry.ENVIRONMENTS)
    algos = ["iatrpo"]             # algorithms (evaluation.pipeline.ALGO_ORDER)
    seeds = 2                      # training seeds 0..N-1, or a list [0, 3]
    search = "grid"                # grid | random | optuna
    samples = 4                    # random / optuna: how many draws of [random]
    seed = 0                       # the sweep's own seed (the random draws, Optuna's sampler)
    objective = "success_rate"     # a metrics.csv column
    mode = "max"                   # max | min
    window = 5                     # objective: mean of the last `window` iterations (nan ones skipped)
    scheduler = "none"             # none | asha (early stopping on the objective, per iteration)
    max_failures = 3               # Tune retries of a failed trial (it resumes from its run folder)
    max_concurrent = 0             # trials at a time (0: as many as the CPUs allow)

    [sweep.asha]                   # only with scheduler = "asha"
    grace_period = 5               # iterations before a trial may be stopped
    reduction_factor = 2

    [fixed]                        # TrainConfig fields for every trial (as `--set`)
    stage1_iterations = 10

    [grid]                         # field = [values]: every combination (a cartesian product)
    max_kl = [0.005, 0.01]

    [random]                       # field = {low, high[, log]} or {choice = [...]}: `samples` draws
    vf_stepsize = {low = 1e-4, high = 1e-2, log = true}

Trials: ``envs x algos x seeds x grid x draws``. The ``samples`` draws of ``[random]`` are
made once from ``seed`` (``numpy.random.default_rng``) and shared by every env, algorithm,
seed and grid point, so the seeds replicate the same configuration. With ``optuna``
Optuna draws the ``[random]`` fields itself (``samples`` trials); it needs one env, one
algorithm and one seed, and no ``[grid]``.

Every mistake is a :class:`SweepFileError` (a ``ConfigError``) naming the file, the table
and the field before anything starts: an unknown key or field, an empty grid, a range with
low > high, a log range that is not positive, a choice without values, values a
:class:`~trainers.config.TrainConfig` refuses (checked for every trial with
:func:`trainers.api.resolve_config`). Hand-written on top of ``tomllib`` because the format
is the project's own: Tune's search-space objects are built from it later
(:mod:`iamarl.distributed.tune_runner`).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from simcore.config import ConfigError
from trainers.config import TrainConfig, load_toml

SEARCHES = ("grid", "random", "optuna")
SCHEDULERS = ("none", "asha")
MODES = ("max", "min")
NOT_SWEPT = ("env", "algo", "seed", "env_config")
"""TrainConfig fields a sweep sets in ``[sweep]`` (envs, algos, seeds) or not at all."""
SWEEP_KEYS = ("name", "envs", "algos", "seeds", "search", "samples", "seed", "objective", "mode", "window",
              "scheduler", "max_failures", "max_concurrent", "asha")
ASHA_KEYS = ("grace_period", "reduction_factor")
TABLES = ("sweep", "fixed", "grid", "random")


class SweepFileError(ConfigError):
    """A sweep file is malformed or asks for something the trainer refuses (the message names file and field)."""


@dataclass(frozen=True)
class Range:
    """A range to draw from: integers if both ends are integers, else floats (log-uniform if ``log``)."""

    low: float
    high: float
    log: bool = False

    @property
    def integer(self) -> bool:
        return isinstance(self.low, int) and isinstance(self.high, int)

    def draw(self, rng: np.random.Generator) -> Any:
        if self.integer:
            return int(rng.integers(int(self.low), int(self.high) + 1))
        if self.log:
            return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        return float(rng.uniform(self.low, self.high))


@dataclass(frozen=True)
class Choice:
    """One of ``values``, each equally likely."""

    values: tuple[Any, ...]

    def draw(self, rng: np.random.Generator) -> Any:
        return self.values[int(rng.integers(len(self.values)))]


@dataclass(frozen=True)
class Trial:
    """One training run of a sweep: its index, env, algo, seed and the swept fields' values."""

    index: int
    env: str
    algo: str
    seed: int
    values: dict[str, Any]
    overrides: dict[str, Any]
    """``[fixed]`` with ``values`` on top: the run's config overrides."""
    tag: str = ""
    """An Optuna trial's Tune trial id (its trials are not numbered in advance); empty for grid and random."""

    @property
    def name(self) -> str:
        """The trial's run folder name: ``t007-R2-iatrpo-s1`` (Optuna: ``o<trial id>-R2-iatrpo-s0``)."""
        head = f"o{self.tag}" if self.tag else f"t{self.index:03d}"
        return f"{head}-{self.env}-{self.algo}-s{self.seed}"

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Trial:
        return cls(**dict(data))


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file (see the module docstring for the meaning of each field)."""

    path: Path
    name: str
    envs: tuple[str, ...]
    algos: tuple[str, ...]
    seeds: tuple[int, ...]
    search: str = "grid"
    samples: int = 1
    seed: int = 0
    objective: str = "success_rate"
    mode: str = "max"
    window: int = 1
    scheduler: str = "none"
    grace_period: int = 5
    reduction_factor: int = 2
    max_failures: int = 3
    max_concurrent: int = 0
    fixed: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, tuple[Any, ...]] = field(default_factory=dict)
    draws: dict[str, Range | Choice] = field(default_factory=dict)

    @property
    def swept(self) -> list[str]:
        """The fields that vary between trials, grid ones first."""
        return [*self.grid, *self.draws]

    def drawn_values(self) -> list[dict[str, Any]]:
        """The ``samples`` draws of ``[random]`` (one empty dict without it), reproducible from ``seed``."""
        if not self.draws or self.search == "optuna":
            return [{}]
        rng = np.random.default_rng(self.seed)
        return [{name: spec.draw(rng) for name, spec in self.draws.items()} for _ in range(self.samples)]

    def trials(self) -> list[Trial]:
        """Every trial of a grid or random sweep, in a fixed order (Optuna's are drawn while it runs)."""
        grid_points = [dict(zip(self.grid, combo, strict=True)) for combo in itertools.product(*self.grid.values())]
        out: list[Trial] = []
        for env, algo, seed, point, drawn in itertools.product(self.envs, self.algos, self.seeds, grid_points,
                                                                self.drawn_values()):
            values = {**point, **drawn}
            out.append(Trial(len(out), env, algo, seed, values, {**self.fixed, **values}))
        return out

    def trial_count(self) -> int:
        return self.samples if self.search == "optuna" else len(self.trials())


# ---------------------------------------------------------------------- parsing
def _fail(path: Path, where: str, message: str) -> SweepFileError:
    return SweepFileError(f"sweep file {str(path)!r}: {where}: {message}")


def _fields() -> list[str]:
    return [f.name for f in dataclasses.fields(TrainConfig) if f.name not in NOT_SWEPT]


def _check_fields(path: Path, table: str, names: Mapping[str, Any]) -> None:
    allowed = _fields()
    for name in names:
        if name not in allowed:
            raise _fail(path, f"[{table}] {name}", f"unknown field; a sweep may set the TrainConfig fields {allowed} "
                                                   "(flat names; env, algo and seed come from [sweep])")


def _int(path: Path, key: str, value: Any, low: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise _fail(path, f"[sweep] {key}", f"must be an integer >= {low}, got {value!r}")
    return value


def _choice(path: Path, key: str, value: Any, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise _fail(path, f"[sweep] {key}", f"must be one of {list(allowed)}, got {value!r}")
    return str(value)


def _names(path: Path, key: str, value: Any, known: list[str]) -> tuple[str, ...]:
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, list) or not items:
        raise _fail(path, f"[sweep] {key}", f"must be a non-empty list of {known}, got {value!r}")
    bad = [v for v in items if v not in known]
    if bad:
        raise _fail(path, f"[sweep] {key}", f"unknown {bad}; choose from {known}")
    return tuple(dict.fromkeys(items))


def _seeds(path: Path, value: Any) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        return tuple(range(_int(path, "seeds", value, 1)))
    if (not isinstance(value, list) or not value
            or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in value)):
        raise _fail(path, "[sweep] seeds", f"must be a count >= 1 or a non-empty list of integers >= 0, got {value!r}")
    return tuple(dict.fromkeys(value))


def _draw_spec(path: Path, name: str, value: Any) -> Range | Choice:
    where = f"[random] {name}"
    if not isinstance(value, Mapping):
        raise _fail(path, where, f"must be a table {{low, high[, log]}} or {{choice = [...]}}, got {value!r}")
    keys = set(value)
    if keys == {"choice"}:
        values = value["choice"]
        if not isinstance(values, list) or not values:
            raise _fail(path, where, f"choice must be a non-empty list, got {values!r}")
        return Choice(tuple(tuple(v) if isinstance(v, list) else v for v in values))
    if not {"low", "high"} <= keys or not keys <= {"low", "high", "log"}:
        raise _fail(path, where, f"has the keys {sorted(keys)}; give low and high (and log), or choice")
    low, high, log = value["low"], value["high"], value.get("log", False)
    for end, v in (("low", low), ("high", high)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise _fail(path, where, f"{end} must be a finite number, got {v!r}")
    if not isinstance(log, bool):
        raise _fail(path, where, f"log must be true or false, got {log!r}")
    if low > high:
        raise _fail(path, where, f"low > high ({low} > {high}); give low <= high")
    if log and low <= 0:
        raise _fail(path, where, f"a log range needs low > 0, got low = {low}")
    return Range(low, high, log)


def _grid(path: Path, data: Mapping[str, Any]) -> dict[str, tuple[Any, ...]]:
    out: dict[str, tuple[Any, ...]] = {}
    for name, values in data.items():
        if not isinstance(values, list):
            raise _fail(path, f"[grid] {name}", f"must be a list of values, got {values!r}")
        if not values:
            raise _fail(path, f"[grid] {name}", "is an empty grid (no values); give at least one value")
        out[name] = tuple(tuple(v) if isinstance(v, list) else v for v in values)
    return out


def _table(path: Path, data: Mapping[str, Any], name: str) -> dict[str, Any]:
    value = data.get(name, {})
    if not isinstance(value, Mapping):
        raise _fail(path, f"[{name}]", f"must be a table, got {value!r}")
    return dict(value)


def parse_sweep(source: str | Path | Mapping[str, Any], *, path: str | Path | None = None) -> Sweep:
    """The :class:`Sweep` of a sweep file (or of its already loaded table, named ``path``); every trial's
    config is checked, so a :class:`SweepFileError` (or the trainer's ``ConfigError``) comes before any run."""
    from evaluation.pipeline import ALGO_ORDER
    from simcore.registry import ENVIRONMENTS

    if isinstance(source, Mapping):
        file = Path(path or "<sweep>")
        data = dict(source)
    else:
        file = Path(source)
        try:
            data = load_toml(file)
        except ConfigError as error:
            raise SweepFileError(str(error).replace("config file", "sweep file")) from None
    unknown_tables = [k for k in data if k not in TABLES]
    if unknown_tables:
        raise _fail(file, "top level", f"unknown table(s) {unknown_tables}; a sweep file has {list(TABLES)}")
    head = _table(file, data, "sweep")
    bad_keys = [k for k in head if k not in SWEEP_KEYS]
    if bad_keys:
        raise _fail(file, "[sweep]", f"unknown key(s) {bad_keys}; allowed: {list(SWEEP_KEYS)}")
    for required in ("envs", "algos"):
        if required not in head:
            raise _fail(file, "[sweep]", f"{required} is missing")
    name = head.get("name", file.stem)
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_-]+", name):
        raise _fail(file, "[sweep] name", f"must be letters, digits, - and _ only, got {name!r}")
    asha = head.get("asha", {})
    if not isinstance(asha, Mapping) or any(k not in ASHA_KEYS for k in asha):
        raise _fail(file, "[sweep.asha]", f"must be a table of {list(ASHA_KEYS)}, got {asha!r}")
    fixed, grid_data, random_data = (_table(file, data, t) for t in ("fixed", "grid", "random"))
    for table, names in (("fixed", fixed), ("grid", grid_data), ("random", random_data)):
        _check_fields(file, table, names)
    twice = sorted(set(grid_data) & set(random_data) | (set(fixed) & (set(grid_data) | set(random_data))))
    if twice:
        raise _fail(file, "tables", f"field(s) {twice} are set in more than one of [fixed], [grid], [random]")
    search = _choice(file, "search", head.get("search", "random" if random_data else "grid"), SEARCHES)
    sweep = Sweep(
        path=file, name=name,
        envs=_names(file, "envs", head["envs"], sorted(ENVIRONMENTS)),
        algos=_names(file, "algos", head["algos"], list(ALGO_ORDER)),
        seeds=_seeds(file, head.get("seeds", 1)),
        search=search,
        samples=_int(file, "samples", head.get("samples", 1), 1),
        seed=_int(file, "seed", head.get("seed", 0), 0),
        objective=str(head.get("objective", "success_rate")),
        mode=_choice(file, "mode", head.get("mode", "max"), MODES),
        window=_int(file, "window", head.get("window", 1), 1),
        scheduler=_choice(file, "scheduler", head.get("scheduler", "none"), SCHEDULERS),
        grace_period=_int(file, "asha.grace_period", asha.get("grace_period", 5), 1),
        reduction_factor=_int(file, "asha.reduction_factor", asha.get("reduction_factor", 2), 2),
        max_failures=_int(file, "max_failures", head.get("max_failures", 3), 0),
        max_concurrent=_int(file, "max_concurrent", head.get("max_concurrent", 0), 0),
        fixed=fixed, grid=_grid(file, grid_data),
        draws={n: _draw_spec(file, n, v) for n, v in random_data.items()},
    )
    _check_search(sweep)
    _check_trials(sweep)
    return sweep


def _check_search(sweep: Sweep) -> None:
    file = sweep.path
    if sweep.search == "grid" and sweep.draws:
        raise _fail(file, "[sweep] search", 'is "grid" but the file has a [random] table; use search = "random"')
    if sweep.search in ("random", "optuna") and not sweep.draws:
        raise _fail(file, "[random]", f'search = "{sweep.search}" needs at least one field to draw')
    if sweep.search == "optuna":
        if sweep.grid:
            raise _fail(file, "[grid]", 'search = "optuna" draws every swept field itself; move them to [random]')
        many = [k for k, v in (("envs", sweep.envs), ("algos", sweep.algos), ("seeds", sweep.seeds)) if len(v) != 1]
        if many:
            raise _fail(file, "[sweep]", f'search = "optuna" searches one (env, algo, seed); {many} have several')


def objective_columns(env: str) -> list[str]:
    """The metrics.csv columns of a run on ``env`` (what ``objective`` may name)."""
    from simcore.domain import domain_of
    from trainers.runfolder import metric_columns

    return metric_columns(domain_of(env).agent_names(env))


def _check_trials(sweep: Sweep) -> None:
    """Every trial's config through the trainer's own validation, and the objective against the columns."""
    from trainers.api import resolve_config

    for env in sweep.envs:
        columns = objective_columns(env)
        if sweep.objective not in columns or sweep.objective in ("iteration", "stage"):
            raise _fail(sweep.path, "[sweep] objective", f"{sweep.objective!r} is not a metrics.csv column of {env}; "
                                                          f"choose from {columns[2:]}")
    examples = sweep.trials()
    if sweep.search == "optuna":  # both ends of every range, and every choice
        examples = [Trial(0, sweep.envs[0], sweep.algos[0], sweep.seeds[0], {}, {**sweep.fixed, n: v})
                    for n, spec in sweep.draws.items()
                    for v in ((spec.low, spec.high) if isinstance(spec, Range) else spec.values)]
    for trial in examples:
        try:
            resolve_config(trial.env, trial.algo, trial.seed, trial.overrides)
        except ConfigError as error:
            raise _fail(sweep.path, f"trial {trial.name} ({trial.values or 'fixed values'})", str(error)) from None
