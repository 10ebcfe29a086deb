"""Run folders under faults: one writer at a time (a dead holder's lock is taken over), torn or
missing metrics rows on resume."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from trainers.api import train
from trainers.runfolder import RunError
from trainers.runlock import LOCK_FILE, RunLockedError, run_lock

HOLD = """
import sys, time
from trainers.runlock import run_lock
with run_lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(float(sys.argv[2]))
"""


def hold_in_another_process(run_dir: Path, seconds: float) -> subprocess.Popen[str]:
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(run_dir), str(seconds)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    return proc


def test_a_second_writer_gets_a_named_error_and_touches_nothing(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    holder = hold_in_another_process(run_dir, 30.0)
    try:
        before = sorted(p.name for p in run_dir.iterdir())
        with pytest.raises(RunLockedError, match=rf"being written by pid {holder.pid} on host"):
            train("R2", "matrpo", 0, run_dir, {"iterations": 1, "num_envs": 2, "rollout_steps": 4}, progress=False)
        assert sorted(p.name for p in run_dir.iterdir()) == before == [LOCK_FILE]
        cli = subprocess.run(
            [sys.executable, "-m", "iamarl", "train", "--env", "R2", "--algo", "matrpo", "--run-dir", str(run_dir),
             "--set", "iterations=1", "--no-progress"],
            capture_output=True, text=True,
        )  # fmt: skip
        assert cli.returncode != 0 and "being written by" in cli.stderr and "Traceback" not in cli.stderr
    finally:
        holder.kill()
        holder.wait()


def test_the_lock_of_a_killed_writer_is_taken_over_with_a_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_dir = tmp_path / "run"
    holder = hold_in_another_process(run_dir, 30.0)
    holder.kill()  # SIGKILL: no clean release, its note stays
    holder.wait()
    assert f"pid {holder.pid}" in (run_dir / LOCK_FILE).read_text()
    with run_lock(run_dir):
        pass
    assert f"previous writer (pid {holder.pid}" in capsys.readouterr().err
    assert (run_dir / LOCK_FILE).read_text() == ""  # a clean release leaves no note


def test_the_lock_is_free_again_after_a_clean_release(tmp_path: Path) -> None:
    holder = hold_in_another_process(tmp_path, 0.0)
    holder.wait()
    start = time.perf_counter()
    with run_lock(tmp_path):
        pass
    assert time.perf_counter() - start < 1.0


SMALL = {"iterations": 4, "num_envs": 4, "rollout_steps": 8, "checkpoint_every": 1, "critic_thread": False}


def test_resume_drops_a_torn_metrics_row_with_a_message(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run_dir = tmp_path / "run"
    train("R2", "matrpo", 0, run_dir, SMALL, progress=False, stop_after=2)
    with (run_dir / "metrics.csv").open("a") as f:
        f.write("3,0,1")  # a kill in the middle of appending row 3
    train("R2", "matrpo", 0, run_dir, SMALL, progress=False)
    assert "dropped 1 torn row(s)" in capsys.readouterr().err
    lines = (run_dir / "metrics.csv").read_text().splitlines()
    assert [line.split(",")[0] for line in lines[1:]] == ["1", "2", "3", "4"]


def test_resume_without_metrics_csv_is_a_named_error(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    train("R2", "matrpo", 0, run_dir, SMALL, progress=False, stop_after=2)
    (run_dir / "metrics.csv").unlink()
    with pytest.raises(RunError, match="holds iterations up to 0, but the run resumes at iteration 2"):
        train("R2", "matrpo", 0, run_dir, SMALL, progress=False)
