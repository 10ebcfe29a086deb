"""The run folder, torch-free: the one reader and writer of ``config.toml``, ``DONE``, ``metrics.csv``, model paths.

Layout (``run_dir``)::

    config.toml            the resolved TrainConfig (sectioned, see trainers.config; flat ones still load);
                           its [runtime] fields are those of the latest (re)start
    resumes.log            one line per resume that changed a [runtime] field (which, from what, at
                           which iteration); absent when no resume changed one
    metrics.csv            one row per iteration of every phase (column ``stage``: 0 for
                           single-phase algorithms, 1 and 2 for the IATRPO stages)
    curves.png             success rate, episode return and length per iteration (trainers.curves)
    tb/                    TensorBoard events (runtime.tensorboard; a named warning if tensorboard is missing)
    stage1/                IATRPO stage 1: checkpoints/, final/, DONE (a phase folder)
    checkpoints/latest.pt  full training state of the last phase (atomic)
    checkpoints/best.pt    policy of the iteration with the best success rate so far
    final/model.pt         the final policy (see trainers.policy)
    DONE                   written last: the run is complete

Every phase folder (the run folder, ``stage1/``) has the same ``checkpoints/``, ``final/``
and ``DONE``; the paths come from :func:`final_model_path`, :func:`latest_checkpoint_path`
and :func:`best_model_path`. The model files themselves are torch files
(:mod:`trainers.checkpoints` reads and writes them); their metadata (:func:`model_meta`:
env, algo, seed, stage, agents, env_config) is built and checked here. ``config.toml`` is
the one source of a run's env, algo, seed and env config: :func:`check_model_meta` raises
a :class:`RunError` naming both files and the field where a model file disagrees with it.

Metrics columns: ``iteration`` (global, 1-based, continuing across IATRPO stages),
``stage``, cumulative ``env_steps`` / ``agent_steps`` (active agent-steps) and
``wall_time`` (seconds of rollouts + updates since the start of the run, accumulated
across stages and resumes), ``episodes`` ended this iteration and their ``success_rate``,
per agent ``return_<a>``, ``ep_len_<a>`` (steps the agent was active), ``reach_<a>``,
``kl_<a>``, ``value_loss_<a>``; then the means ``kl``, ``entropy``, ``value_loss``,
``step_fraction`` (accepted line-search fraction), ``samples_per_s`` and
``iteration_time``. Episode columns are ``nan`` where no episode ended in the iteration.
Every file is written atomically (:mod:`simcore.atomic`); ``metrics.csv`` grows by appends.
"""

from __future__ import annotations

import csv
import io
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from simcore.atomic import atomic_write_bytes
from trainers.config import TrainConfig, build_config, config_to_toml, load_toml

CONFIG_FILE = "config.toml"
DONE_FILE = "DONE"
METRICS_FILE = "metrics.csv"
RESUMES_FILE = "resumes.log"
INEXACT_RUNTIME_FIELDS = ("threads",)
"""[runtime] fields that change the bits: torch's reductions round differently with another thread count."""
MODEL_FILE = "model.pt"
TIMING_COLUMNS = ("samples_per_s", "iteration_time", "wall_time")
"""The wall-clock and throughput columns of ``metrics.csv`` (they differ between identical runs)."""
IDENTITY_FIELDS = ("env", "algo", "seed", "env_config")
"""What a model file's metadata must agree on with ``config.toml``."""


class RunError(RuntimeError):
    """A run folder is missing, incomplete or inconsistent (the message says what)."""


# ---------------------------------------------------------------------- paths
def config_path(run_dir: str | Path) -> Path:
    return Path(run_dir) / CONFIG_FILE


def metrics_path(run_dir: str | Path) -> Path:
    return Path(run_dir) / METRICS_FILE


def final_model_path(phase_dir: str | Path) -> Path:
    """A phase's final model (``<phase dir>/final/model.pt``)."""
    return Path(phase_dir) / "final" / MODEL_FILE


def latest_checkpoint_path(phase_dir: str | Path) -> Path:
    """A phase's full training state (``<phase dir>/checkpoints/latest.pt``)."""
    return Path(phase_dir) / "checkpoints" / "latest.pt"


def previous_checkpoint_path(phase_dir: str | Path) -> Path:
    """The checkpoint before the latest (``<phase dir>/checkpoints/previous.pt``): the fallback
    when ``latest.pt`` is unreadable."""
    return Path(phase_dir) / "checkpoints" / "previous.pt"


def best_model_path(phase_dir: str | Path) -> Path:
    """A phase's policy of its best iteration so far (``<phase dir>/checkpoints/best.pt``)."""
    return Path(phase_dir) / "checkpoints" / "best.pt"


def is_run_folder(path: str | Path) -> bool:
    """Whether ``path`` holds a run (a ``config.toml``), finished or not."""
    return config_path(path).is_file()


# ---------------------------------------------------------------------- DONE
def is_done(phase_dir: str | Path) -> bool:
    """Whether the run (or phase) folder is complete."""
    return (Path(phase_dir) / DONE_FILE).is_file()


def mark_done(phase_dir: str | Path) -> None:
    """Mark the run (or phase) folder complete; written last."""
    atomic_write_bytes(Path(phase_dir) / DONE_FILE, b"done\n")


# ---------------------------------------------------------------------- config.toml
def read_config(run_dir: str | Path, overrides: Mapping[str, Any] | None = None) -> TrainConfig:
    """The run's :class:`TrainConfig` from its ``config.toml`` (flat or sectioned), ``overrides`` merged in."""
    path = config_path(run_dir)
    if not path.is_file():
        raise RunError(f"{str(Path(run_dir))!r} is not a run folder (no {CONFIG_FILE})")
    return build_config(load_toml(path), overrides)


def write_config(run_dir: str | Path, config: TrainConfig) -> Path:
    """Write ``config`` as the run's sectioned ``config.toml`` (atomically)."""
    return atomic_write_bytes(config_path(run_dir), config_to_toml(config).encode())


def record_runtime_changes(run_dir: str | Path, stored: TrainConfig, now: TrainConfig, iteration: int) -> list[str]:
    """On a resume with other ``[runtime]`` values: rewrite ``config.toml`` with ``now``'s, add a line
    to ``resumes.log`` and warn (on stderr) when a change breaks bit-exactness; returns the changes.

    Only the ``[runtime]`` fields may differ between ``stored`` and ``now`` (the caller checks the
    others). A thread-count change is allowed but recorded: the run is then no longer bit-identical
    to one trained with the old count throughout, and the log says from which iteration on.
    """
    from trainers.config import RUNTIME_FIELDS

    changes = [f"{name} {getattr(stored, name)!r} -> {getattr(now, name)!r}"
               for name in RUNTIME_FIELDS if getattr(stored, name) != getattr(now, name)]
    if not changes:
        return []
    root = Path(run_dir)
    inexact = [name for name in INEXACT_RUNTIME_FIELDS if getattr(stored, name) != getattr(now, name)]
    note = (f"resumed after iteration {iteration} with {', '.join(changes)}"
            + (f"; {', '.join(inexact)} changed, so from iteration {iteration + 1} on the run is not bit-identical "
               f"to one trained with the old value throughout" if inexact else "") + "\n")
    log = root / RESUMES_FILE
    old = log.read_text(encoding="utf-8") if log.is_file() else ""
    atomic_write_bytes(log, (old + note).encode())
    write_config(root, now)
    if inexact:
        print(f"warning: {note.strip()} (recorded in {log})", file=sys.stderr)
    return changes


def complete_run(run_dir: str | Path) -> tuple[TrainConfig, Path]:
    """The config and final model path of a finished run; :class:`RunError` saying what is missing otherwise."""
    root = Path(run_dir)
    if not root.is_dir():
        raise RunError(f"run folder {str(root)!r} does not exist")
    config = read_config(root)
    final = final_model_path(root)
    if not is_done(root) or not final.is_file():
        raise RunError(f"run {str(root)!r} is incomplete (no {DONE_FILE} or final/{MODEL_FILE}); resume it with "
                       f"`iamarl train --run-dir {root} --resume`")
    return config, final


# ---------------------------------------------------------------------- model metadata
def model_meta(config: TrainConfig, stage: int, agents: Sequence[str]) -> dict[str, Any]:
    """The metadata every model file and checkpoint of phase ``stage`` of a run of ``config`` holds."""
    return {"env": config.env, "algo": config.algo, "seed": config.seed, "stage": stage, "agents": list(agents),
            "env_config": dict(config.env_config)}


def check_model_meta(meta: Mapping[str, Any], config: TrainConfig, model_file: Path, config_file: Path) -> None:
    """A :class:`RunError` naming both files and the field if the model's metadata disagrees with the config.

    Fields a (older) model file does not hold are not compared."""
    for name in IDENTITY_FIELDS:
        if name in meta and meta[name] != getattr(config, name):
            raise RunError(f"model file {str(model_file)!r} has {name} = {meta[name]!r} but {str(config_file)!r} "
                           f"has {name} = {getattr(config, name)!r}; the run folder is inconsistent")


# ---------------------------------------------------------------------- metrics.csv
def metric_columns(agents: Sequence[str]) -> list[str]:
    """The columns of ``metrics.csv`` for a run of ``agents`` (see the module docstring)."""
    cols = ["iteration", "stage", "env_steps", "agent_steps", "episodes", "success_rate"]
    for a in agents:
        cols += [f"return_{a}", f"ep_len_{a}", f"reach_{a}", f"kl_{a}", f"value_loss_{a}"]
    cols += ["kl", "entropy", "value_loss", "step_fraction", *TIMING_COLUMNS]
    return cols


class MetricsLog:
    """``metrics.csv``: appended row by row; truncated to a checkpoint's iteration on resume."""

    def __init__(self, path: Path, columns: list[str]) -> None:
        self.path = path
        self.columns = columns
        if not path.exists():
            atomic_write_bytes(path, (",".join(columns) + "\n").encode())

    def truncate(self, last_iteration: int) -> None:
        """Keep the rows up to ``last_iteration`` (a resumed checkpoint's), rewritten atomically.

        A torn row (a kill mid-append: too few fields, or an iteration that is not a whole
        number) is dropped with a message naming the file. A history that stops short of
        ``last_iteration`` (``metrics.csv`` deleted or cut) is a :class:`RunError`: the
        resumed run would otherwise silently restart its history."""
        with self.path.open(newline="") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            rows = list(reader)
        if header != self.columns:
            raise RunError(f"{str(self.path)!r} has the columns {header}, not this run's {self.columns}")
        whole = [r for r in rows if len(r) == len(self.columns) and r[0].isdigit()]
        if len(whole) != len(rows):
            print(f"{self.path}: dropped {len(rows) - len(whole)} torn row(s) (a writer stopped mid-row)",
                  file=sys.stderr)
        kept = [r for r in whole if int(r[0]) <= last_iteration]
        reached = int(kept[-1][0]) if kept else 0
        if reached != last_iteration:
            raise RunError(
                f"{str(self.path)!r} holds iterations up to {reached}, but the run resumes at iteration "
                f"{last_iteration}: its history is missing (deleted or cut); restore the file or start a new run folder"
            )
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(self.columns)
        writer.writerows(kept)
        atomic_write_bytes(self.path, out.getvalue().encode())

    def append(self, row: Mapping[str, Any]) -> None:
        with self.path.open("a", newline="") as f:
            csv.DictWriter(f, self.columns, lineterminator="\n").writerow({k: _fmt(row.get(k)) for k in self.columns})


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    return str(value)
