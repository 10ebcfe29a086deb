"""``iamarl.reproduce``'s backend hook and progress: the backend checks, the training bar's done / running /
failed, and the protocol's one bar over training and evaluation, sized by work."""

from __future__ import annotations

from pathlib import Path

import pytest

from iamarl.reproduce import Protocol, TrainJob, _is_running, protocol_work, reproduce, train_all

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


def test_the_protocol_work_counts_env_steps_of_training_and_of_evaluation(tmp_path: Path) -> None:
    protocol = Protocol(envs=("R2", "C2-fixed"), algos=("iatrpo", "matrpo"), seeds=2,
                        overrides={**TINY, "stage1_iterations": 3, "stage2_iterations": 5, "iterations": 7})
    jobs = protocol.jobs(tmp_path / "runs", critic_thread=False)
    by_algo = {job.algo: job for job in jobs if job.env == "R2"}
    batch = TINY["num_envs"] * TINY["rollout_steps"]
    assert by_algo["iatrpo"].work() == (3 + 5) * batch and by_algo["matrpo"].work() == 7 * batch
    c2 = next(job for job in jobs if job.env == "C2-fixed")
    assert c2.evaluation_work(10) == 10 * 200  # C2-fixed's max_steps
    train_steps, train_work, eval_steps, eval_work = protocol_work(jobs, jobs[:3], episodes=10, mixed_teams=4)
    assert train_steps == 3 and train_work == sum(job.work() for job in jobs[:3])
    assert eval_steps == 8 + 4  # every run, and one step per (env, algo) group's mixed teams
    assert eval_work == sum(job.evaluation_work(10) * (1 + 4 / 2) for job in jobs)  # 4 teams per group of 2


@pytest.mark.slow
def test_reproduce_shows_one_bar_for_training_and_evaluation(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    overrides = {**TINY, "iterations": 4, "num_envs": 8, "rollout_steps": 32}  # training: most of the work
    protocol = Protocol(envs=("R2",), algos=("matrpo",), seeds=2, episodes=1, mixed_teams=2, overrides=overrides,
                        gifs=False)
    report, failures = reproduce(protocol, tmp_path / "out", workers=1, log=lambda _: None, progress=True)
    assert failures == {} and report.is_file()
    lines = capsys.readouterr().err.splitlines()
    assert not [line for line in lines if line.startswith(("training:", "evaluating:"))]
    bar = [line for line in lines if line.startswith("protocol:")]
    shares = [int(line.split("(")[1].split(" %")[0]) for line in bar]
    assert shares == sorted(shares) and shares[-1] == 100 and bar[-1].startswith("protocol: 5/5 steps (100 %)")
    assert len(bar) == 5  # every step passes another 2 % of the work
    assert "training: 1 done, 0 running, 0 failed" in bar[0] and "training: 2 done" in bar[1]
    assert shares[1] > 50  # the two training runs are most of the work, though 2 of 5 steps
