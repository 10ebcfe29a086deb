"""``iamarl evaluate`` in a log file: its messages through logging (workers too) and progress lines without ``\\r``."""

from __future__ import annotations

from pathlib import Path

import pytest

from iamarl.cli import main
from trainers.api import train

TINY = {"num_envs": 4, "rollout_steps": 8, "iterations": 1, "hidden": [16, 16], "vf_iters": 1, "tensorboard": False,
        "env_config": {"max_steps": 40}}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("runs")
    for algo in ("matrpo", "independent"):
        train("R2", algo, 0, root / f"R2-{algo}-s0", TINY, progress=False)
    return root


def test_evaluate_in_one_process_logs_each_run_and_a_progress_line_per_step(
    runs: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    code = main(["evaluate", str(runs), "--episodes", "4", "--no-figures", "--out", str(tmp_path / "ev")])
    assert code == 0
    err = capfd.readouterr().err
    assert "\r" not in err  # not a terminal: plain lines, no redrawn bar
    lines = err.splitlines()
    assert "evaluated R2/matrpo seed 0" in err and "evaluated R2/independent seed 0" in err
    steps = [line for line in lines if line.startswith("evaluating: ")]
    # two runs and two groups' (skipped) mixed teams, each step past another 10 %: one line each
    assert [line.split(" (")[0] for line in steps] == [f"evaluating: {k}/4 steps" for k in range(1, 5)]
    assert steps[-1].endswith("R2/independent mixed teams skipped")


@pytest.mark.slow
def test_evaluate_with_worker_processes_shows_the_workers_messages_too(
    runs: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    code = main(["evaluate", str(runs), "--episodes", "4", "--no-figures", "--no-progress", "--jobs", "2",
                 "--out", str(tmp_path / "ev")])
    assert code == 0
    err = capfd.readouterr().err
    # logged in the spawned workers (a fresh interpreter each), shown because the parent shows its own
    assert "evaluated R2/matrpo seed 0" in err and "evaluated R2/independent seed 0" in err
    assert "evaluating: " not in err  # --no-progress
