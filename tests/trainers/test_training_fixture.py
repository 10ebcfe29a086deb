"""Training behaviour is pinned: tiny fixed-seed runs match metrics and final models recorded from the old code.

The fixtures (``tests/fixtures/training_metrics_<algo>.csv`` and ``training_runs.json``,
written by ``tests/fixtures/training_runs.py``, whose docstring tells their history) pin the
trainer's behaviour since before the algorithm interface, the run-folder module and the
sectioned config. On a machine whose CPU kind (:func:`tests.fixtures.trajectories.cpu_kind`:
model name, family, model, stepping and numpy's SIMD extensions) equals the recorded one, every
metrics column except the wall-clock and throughput ones must match bit for bit (as
written, ``%.6g``), and the final model tensors must have the recorded SHA-256. On another
CPU kind float rounding differs (vectorised kernels differ), so only a loose relative
tolerance on the numbers and the exact integer columns are checked there, and the model
digest is not.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from tests.fixtures.training_runs import ALGOS, metrics_rows, model_digest, train_tiny
from tests.fixtures.trajectories import cpu_kind

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
RECORDED = json.loads((FIXTURES / "training_runs.json").read_text())
SAME_CPU = RECORDED["cpu_model"] == cpu_kind()
EXACT_COLUMNS = ("iteration", "stage", "env_steps", "episodes")  # counts: equal on every machine
LOOSE_RTOL = 0.05


def _close(a: str, b: str) -> bool:
    x, y = float(a), float(b)
    if math.isnan(x) or math.isnan(y):
        return math.isnan(x) and math.isnan(y)
    return math.isclose(x, y, rel_tol=LOOSE_RTOL, abs_tol=1e-3)


@pytest.mark.parametrize("algo", ALGOS)
def test_tiny_run_matches_the_recording_of_the_old_code(tmp_path: Path, algo: str) -> None:
    run_dir = train_tiny(algo, tmp_path / algo)
    columns, rows = metrics_rows(run_dir / "metrics.csv")
    want_columns, want_rows = metrics_rows(FIXTURES / f"training_metrics_{algo}.csv")
    assert columns == want_columns
    assert len(rows) == len(want_rows)
    if SAME_CPU:
        for got, want in zip(rows, want_rows, strict=True):
            assert got == want, f"iteration {want['iteration']}"
        assert model_digest(run_dir / "final" / "model.pt") == RECORDED["final_model_sha256"][algo]
        return
    for got, want in zip(rows, want_rows, strict=True):
        for column in columns:
            if column in EXACT_COLUMNS:
                assert got[column] == want[column], (want["iteration"], column)
            else:
                assert _close(got[column], want[column]), (want["iteration"], column, got[column], want[column])
