"""Run folders under faults: one writer at a time (a dead holder's lock is taken over), torn or
missing metrics rows, corrupt checkpoints and model files, temporary files of killed writers."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from simcore.config import ConfigError
from trainers.api import train
from trainers.checkpoints import load_model_file
from trainers.runfolder import (
    TIMING_COLUMNS,
    RunError,
    final_model_path,
    latest_checkpoint_path,
    previous_checkpoint_path,
)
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


def metrics_without_timing(run_dir: Path) -> list[list[str]]:
    lines = [line.split(",") for line in (run_dir / "metrics.csv").read_text().splitlines()]
    keep = [i for i, name in enumerate(lines[0]) if name not in TIMING_COLUMNS]
    return [[row[i] for i in keep] for row in lines]


def test_a_corrupt_latest_checkpoint_falls_back_to_the_one_before_and_resumes_exactly(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    whole = tmp_path / "whole"
    train("R2", "matrpo", 0, whole, SMALL, progress=False)
    broken = tmp_path / "broken"
    train("R2", "matrpo", 0, broken, SMALL, progress=False, stop_after=3)
    latest = latest_checkpoint_path(broken)
    assert previous_checkpoint_path(broken).is_file()
    latest.write_bytes(latest.read_bytes()[:100])  # truncated: a disk or copy fault
    train("R2", "matrpo", 0, broken, SMALL, progress=False)
    err = capsys.readouterr().err
    assert "latest.pt' is not a readable checkpoint" in err and "resuming from the checkpoint before it" in err
    assert metrics_without_timing(broken) == metrics_without_timing(whole)
    assert final_model_path(broken).read_bytes() == final_model_path(whole).read_bytes()


def test_no_readable_checkpoint_is_a_named_error(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    train("R2", "matrpo", 0, run_dir, SMALL, progress=False, stop_after=3)
    for path in (latest_checkpoint_path(run_dir), previous_checkpoint_path(run_dir)):
        path.write_bytes(b"garbage")
    with pytest.raises(RunError, match=r"no readable checkpoint in .*latest.pt.*previous.pt"):
        train("R2", "matrpo", 0, run_dir, SMALL, progress=False)


def test_a_garbage_model_file_is_a_named_error(tmp_path: Path) -> None:
    bad = tmp_path / "model.pt"
    bad.write_bytes(b"\\x00not a model")
    with pytest.raises(RunError, match=r"model.pt' is not a readable checkpoint or model file"):
        load_model_file(bad)


def test_temporary_files_of_a_killed_writer_are_removed_at_the_next_start(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_dir = tmp_path / "run"
    train("R2", "matrpo", 0, run_dir, SMALL, progress=False, stop_after=2)
    leftover = run_dir / "checkpoints" / ".latest.pt.abc123.tmp.pt"
    leftover.write_bytes(b"half a checkpoint")
    train("R2", "matrpo", 0, run_dir, SMALL, progress=False)
    assert not leftover.exists()
    assert "a temporary file a stopped writer left behind" in capsys.readouterr().err


def test_config_files_that_are_directories_or_disagree_with_the_command_are_named_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"is a directory; give a \.toml file"):
        train("R2", "matrpo", 0, tmp_path / "a", {"iterations": 1}, progress=False, config_file=tmp_path)
    sectioned = tmp_path / "sectioned.toml"
    sectioned.write_text('algo = "matrpo"\n[env]\nname = "R3"\n')
    with pytest.raises(ConfigError, match=r"sets env = 'R3' but the command asks for 'R2'"):
        train("R2", "matrpo", 0, tmp_path / "b", {"iterations": 1}, progress=False, config_file=sectioned)
    flat = tmp_path / "flat.toml"
    flat.write_text('algo = "iatrpo"\nenv = "R2"\n')
    with pytest.raises(ConfigError, match=r"sets algo = 'iatrpo' but the command asks for 'matrpo'"):
        train("R2", "matrpo", 0, tmp_path / "c", {"iterations": 1}, progress=False, config_file=flat)
    assert not any((tmp_path / name).exists() for name in "abc")  # nothing was made


def test_resume_with_another_thread_count_is_recorded_and_warned(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from trainers.runfolder import RESUMES_FILE, read_config

    run_dir = tmp_path / "run"
    train("R2", "matrpo", 0, run_dir, {**SMALL, "threads": 1}, progress=False, stop_after=2)
    train("R2", "matrpo", 0, run_dir, {"checkpoint_every": 2}, progress=False, stop_after=1)
    assert "warning" not in capsys.readouterr().err  # checkpoint_every changes no bits: recorded only
    assert read_config(run_dir).checkpoint_every == 2
    from iamarl.cli import main

    assert main(["train", "--run-dir", str(run_dir), "--resume", "--threads", "2", "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "warning: resumed after iteration 3 with threads 1 -> 2" in err and "not bit-identical" in err
    assert read_config(run_dir).threads == 2  # config.toml says what the run now uses
    log = (run_dir / RESUMES_FILE).read_text().splitlines()
    assert log[0] == "resumed after iteration 2 with checkpoint_every 1 -> 2"
    assert log[1].startswith("resumed after iteration 3 with threads 1 -> 2; threads changed, so from iteration 4 on")
