"""``iamarl.reproduce``'s backend hook: the backend checks and the training bar's done / running / failed."""

from __future__ import annotations

from pathlib import Path

import pytest

from iamarl.reproduce import Protocol, TrainJob, _is_running, reproduce, train_all

TINY = {"iterations": 1, "num_envs": 2, "rollout_steps": 4, "hidden": [8], "tensorboard": False,
        "critic_thread": False}


def test_an_unknown_backend_or_an_address_without_ray_is_refused_before_anything_starts(tmp_path: Path) -> None:
    protocol = Protocol(envs=("R2",), algos=("matrpo",), seeds=1, overrides=TINY)
    with pytest.raises(ValueError, match="backend must be one of"):
        reproduce(protocol, tmp_path / "out", backend="dask")
    with pytest.raises(ValueError, match="address is for backend='ray'"):
        reproduce(protocol, tmp_path / "out", address="127.0.0.1:6379")
    assert not (tmp_path / "out").exists()


def test_the_training_bar_counts_done_running_and_failed_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                                               ) -> None:
    jobs = Protocol(envs=("R2",), algos=("matrpo",), seeds=2, overrides=TINY).jobs(tmp_path / "runs",
                                                                                   critic_thread=False)
    bad = TrainJob("R2", "matrpo", 9, tmp_path / "runs" / "bad", {**TINY, "iterations": -1})
    failures = train_all([*jobs, bad], 1, lambda _: None, progress=True)
    assert list(failures) == [bad.label]
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("training:")]
    assert len(lines) == 3
    assert "1/3 runs" in lines[0] and "1 done, 0 running, 0 failed" in lines[0]
    assert "3/3 runs" in lines[-1] and "2 done, 0 running, 1 failed; failed R2/matrpo seed 9" in lines[-1]


def test_a_run_is_running_while_its_lock_names_a_holder(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    assert not _is_running(run_dir)
    run_dir.mkdir()
    (run_dir / ".lock").write_text("")
    assert not _is_running(run_dir)
    (run_dir / ".lock").write_text("pid 12 on host h\n")
    assert _is_running(run_dir)
