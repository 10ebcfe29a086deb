"""The sweep report: ``sweep.md`` (a table of every trial, best first), ``sweep.csv`` and ``sweep.png``.

The numbers come from the trials' run folders, not from Tune's result log: a trial's
objective is the mean of the last ``window`` non-nan values of the objective column of its
``metrics.csv``, over whatever iterations it ran (a trial ASHA stopped early ran fewer).
The figure has one panel per swept field, the objective of every trial against that
field's value (a numeric axis for numbers, one position per value otherwise; a log axis
for a log range), so the seeds of one configuration show as a column of points.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from evaluation.figures import save_figure
from evaluation.files import read_csv_columns, to_floats, write_csv, write_text
from evaluation.markdown import markdown_table
from iamarl.distributed.sweepfile import Range, Sweep, Trial
from trainers.runfolder import is_done, metrics_path


@dataclass(frozen=True)
class TrialResult:
    trial: Trial
    run_dir: Path
    status: str
    """``finished`` (DONE), ``stopped`` (early, by the scheduler, or not resumed yet), ``failed``, ``not started``."""
    iterations: int
    objective: float


def objective_of(run_dir: Path, column: str, window: int) -> tuple[int, float]:
    """(iterations in ``metrics.csv``, mean of the last ``window`` non-nan values of ``column``; nan if none)."""
    path = metrics_path(run_dir)
    if not path.is_file():
        return 0, math.nan
    cols = read_csv_columns(path)
    values = [v for v in to_floats(cols.get(column, [])) if not math.isnan(v)]
    tail = values[-window:]
    return len(cols.get("iteration", [])), (sum(tail) / len(tail) if tail else math.nan)


def collect(sweep: Sweep, placed: Sequence[tuple[Trial, Path]], failed: set[str]) -> list[TrialResult]:
    """The results of the trials ``placed`` (trial, run folder); ``failed``: names of the trials Tune gave up on."""
    out = []
    for trial, run_dir in placed:
        iterations, value = objective_of(run_dir, sweep.objective, sweep.window)
        status = ("finished" if is_done(run_dir) else "failed" if trial.name in failed
                  else "stopped" if iterations else "not started")
        out.append(TrialResult(trial, run_dir, status, iterations, value))
    return out


def _sorted(results: Sequence[TrialResult], mode: str) -> list[TrialResult]:
    sign = -1.0 if mode == "max" else 1.0
    return sorted(results, key=lambda r: (math.isnan(r.objective), sign * r.objective if not math.isnan(r.objective)
                                          else 0.0, r.trial.index))


def _text(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, tuple):
        return "[" + ", ".join(map(str, value)) + "]"
    return str(value)


def write_sweep_report(sweep: Sweep, results: Sequence[TrialResult], out: Path,
                       provenance: Mapping[str, str] | None = None) -> Path:
    """Write ``sweep.md``, ``sweep.csv`` and ``sweep.png`` into ``out``; returns the markdown file."""
    fields = sweep.swept
    header = ["trial", "env", "algo", "seed", *fields, "status", "iterations", sweep.objective]
    ranked = _sorted(results, sweep.mode)
    rows = [[r.trial.name, r.trial.env, r.trial.algo, r.trial.seed, *(r.trial.values.get(f) for f in fields),
             r.status, r.iterations, r.objective] for r in ranked]
    csv_path = write_csv(out / "sweep.csv", header, [[_text(v) if isinstance(v, tuple) else v for v in row]
                                                     for row in rows])
    png = _figure(sweep, results, out / "sweep.png")
    counts = {s: sum(r.status == s for r in results) for s in ("finished", "stopped", "failed", "not started")}
    lines = [f"# Sweep {sweep.name}", "",
             f"- sweep file: `{sweep.path}`; search: {sweep.search}; scheduler: {sweep.scheduler}",
             f"- objective: {sweep.mode} of `{sweep.objective}` (mean of the last {sweep.window} iteration(s) with a "
             "value, from each trial's metrics.csv)",
             f"- trials: {len(results)} ({', '.join(f'{n} {s}' for s, n in counts.items() if n)})",
             f"- fixed fields: `{sweep.fixed or {}}`", ""]
    best = next((r for r in ranked if not math.isnan(r.objective)), None)
    if best is not None:
        lines += [f"**Best:** {best.trial.name} {best.trial.values or ''}: {sweep.objective} = "
                  f"{best.objective:.4g} (`{best.run_dir}`)", ""]
    lines += markdown_table(header, [[_text(v) for v in row] for row in rows])
    lines += ["", f"![objective against each swept field]({png.name})", "",
              f"Data: `{csv_path.name}`. Every trial is a run folder under `{Path('runs')}`.", ""]
    if provenance:
        lines += ["## Provenance", "", *(f"- {k}: {v}" for k, v in provenance.items()), ""]
    return write_text(out / "sweep.md", "\n".join(lines))


def _figure(sweep: Sweep, results: Sequence[TrialResult], png: Path) -> Path:
    from matplotlib.figure import Figure

    fields = sweep.swept or ["seed"]
    fig = Figure(figsize=(4.0 * len(fields), 3.4))
    axes = fig.subplots(1, len(fields), squeeze=False)[0]
    for ax, name in zip(axes, fields, strict=True):
        xs = [r.trial.seed if name == "seed" else r.trial.values.get(name) for r in results]
        ys = [r.objective for r in results]
        numeric = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs)
        if numeric:
            ax.scatter(xs, ys, alpha=0.8)
            spec = sweep.draws.get(name)
            if isinstance(spec, Range) and spec.log:
                ax.set_xscale("log")
        else:
            labels = list(dict.fromkeys(_text(x) for x in xs))
            ax.scatter([labels.index(_text(x)) for x in xs], ys, alpha=0.8)
            ax.set_xticks(range(len(labels)), labels, rotation=20)
        ax.set_xlabel(name)
        ax.set_ylabel(sweep.objective)
        ax.grid(alpha=0.3)
    fig.suptitle(f"sweep {sweep.name}: {sweep.objective} ({sweep.mode}) per trial")
    return save_figure(fig, png)
