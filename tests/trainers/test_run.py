"""Runs end to end: CLI smoke runs per algorithm, resume == uninterrupted, run-folder contract."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from trainers.api import train
from trainers.cli import main
from trainers.policy import load_run
from trainers.runfolder import TIMING_COLUMNS, RunError

TINY = {"num_envs": 4, "rollout_steps": 8, "iterations": 3, "stage1_iterations": 2, "stage2_iterations": 2,
        "hidden": [16, 16], "vf_iters": 2, "vf_minibatches": 2, "checkpoint_every": 1}


def _set_args(values: dict) -> list[str]:
    out = []
    for key, value in values.items():
        text = str(value).lower() if isinstance(value, bool) else str(value)
        out += ["--set", f"{key}={text}"]
    return out


def _metrics(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in csv.DictReader(f)]


@pytest.mark.parametrize(("env", "algo"), [("R3", "iatrpo"), ("C2-fixed", "matrpo"), ("R2", "independent")])
def test_cli_smoke_run_writes_a_complete_run_folder(tmp_path: Path, env: str, algo: str) -> None:
    run_dir = tmp_path / "run"
    code = main(["train", "--env", env, "--algo", algo, "--seed", "1", "--run-dir", str(run_dir), "--no-progress",
                 *_set_args(TINY)])
    assert code == 0
    for name in ("config.toml", "metrics.csv", "DONE", "final/model.pt", "checkpoints/latest.pt"):
        assert (run_dir / name).is_file(), name
    rows = _metrics(run_dir / "metrics.csv")
    expected = 4 if algo == "iatrpo" else 3
    assert [int(r["iteration"]) for r in rows] == list(range(1, expected + 1))
    if algo == "iatrpo":
        assert [r["stage"] for r in rows] == ["1", "1", "2", "2"]
        assert (run_dir / "stage1" / "final" / "model.pt").is_file()
    run = load_run(run_dir)
    assert (run.env_name, run.algo, run.seed) == (env, algo, 1)
    n = len(run.policies)
    assert n == (3 if env == "R3" else 2)
    obs_dim = 10 + 7 * (n - 1)
    actions = run.policies[0].act(np.zeros((5, obs_dim)))
    assert actions.shape == (5, 2) and np.all(np.abs(actions) <= 1)
    for column in ("success_rate", f"ep_len_{run.policies[0].agent_name}", "kl", "entropy", "value_loss"):
        assert column in rows[0]
    if algo == "iatrpo":
        sa = run.policies[0].act(np.zeros((5, obs_dim)), sa_only=True)
        assert sa.shape == (5, 2)
    else:
        with pytest.raises(ValueError, match="sa_only"):
            run.policies[0].act(np.zeros((5, obs_dim)), sa_only=True)
    # a finished run is left alone by a second call
    before = (run_dir / "metrics.csv").read_text()
    train(env, algo, 1, run_dir, progress=False)
    assert (run_dir / "metrics.csv").read_text() == before


@pytest.mark.parametrize("algo", ["iatrpo", "matrpo"])
def test_resume_gives_the_same_metrics_as_an_uninterrupted_run(tmp_path: Path, algo: str) -> None:
    cfg = {**TINY, "iterations": 4, "stage1_iterations": 3, "stage2_iterations": 3, "checkpoint_every": 2}
    full = train("R2", algo, 3, tmp_path / "full", cfg, progress=False)
    part = tmp_path / "part"
    # stop twice at awkward points: mid stage 1 (between checkpoints is not possible: the budget
    # checkpoints), then again later
    train("R2", algo, 3, part, cfg, progress=False, stop_after=1)
    assert not (part / "DONE").exists()
    with pytest.raises(RunError):
        load_run(part)
    train("R2", algo, 3, part, cfg, progress=False, stop_after=3)
    train("R2", algo, 3, part, cfg, progress=False)
    assert (part / "DONE").exists()
    assert _metrics(part / "metrics.csv") == _metrics(full / "metrics.csv")
    a, b = load_run(full), load_run(part)
    obs = np.random.default_rng(0).normal(size=(7, 17))
    for pa, pb in zip(a.policies, b.policies, strict=True):
        np.testing.assert_array_equal(pa.act(obs), pb.act(obs))


@pytest.mark.parametrize("algo", ["iatrpo", "matrpo"])
def test_the_critic_thread_changes_nothing_but_speed(tmp_path: Path, algo: str) -> None:
    """Critic on its own thread, next rollout collected meanwhile: the same run, bit for bit."""
    cfg = {**TINY, "iterations": 5, "stage1_iterations": 4, "stage2_iterations": 4, "checkpoint_every": 3}
    runs = {}
    for threaded in (False, True):
        run_dir = tmp_path / f"threaded-{threaded}"
        train("R2", algo, 2, run_dir, {**cfg, "critic_thread": threaded}, progress=False)
        runs[threaded] = run_dir
    assert _metrics(runs[True] / "metrics.csv") == _metrics(runs[False] / "metrics.csv")
    a, b = load_run(runs[False]), load_run(runs[True])
    obs = np.random.default_rng(0).normal(size=(7, 17))
    for pa, pb in zip(a.policies, b.policies, strict=True):
        np.testing.assert_array_equal(pa.act(obs), pb.act(obs))


def test_resume_after_a_crash_between_checkpoints(tmp_path: Path) -> None:
    cfg = {**TINY, "iterations": 5, "checkpoint_every": 2}
    full = train("R2", "independent", 0, tmp_path / "full", cfg, progress=False)
    part = tmp_path / "part"

    class Crash(Exception):
        pass

    def crash_at_3(row: dict) -> None:
        if row["iteration"] == 3:
            raise Crash

    with pytest.raises(Crash):
        train("R2", "independent", 0, part, cfg, progress=False, on_iteration=crash_at_3)
    assert len(_metrics(part / "metrics.csv")) == 3  # row 3 was written, its checkpoint was not
    train("R2", "independent", 0, part, cfg, progress=False)
    assert _metrics(part / "metrics.csv") == _metrics(full / "metrics.csv")


def test_cli_errors_are_clear(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["train", "--env", "R2", "--algo", "iatrpo", "--run-dir", str(tmp_path / "x"),
                 "--set", "max_kll=0.1", "--no-progress"]) == 2
    assert "unknown config key(s) ['max_kll']" in capsys.readouterr().err
    assert main(["train", "--env", "R2", "--algo", "iatrpo", "--run-dir", str(tmp_path / "x"),
                 "--set", "max_kl=-1", "--no-progress"]) == 2
    assert "max_kl" in capsys.readouterr().err
    assert main(["train", "--run-dir", str(tmp_path / "nothing"), "--resume"]) == 2
    assert "nothing to resume" in capsys.readouterr().err
    run_dir = tmp_path / "r"
    train("R2", "independent", 0, run_dir, {**TINY, "iterations": 2}, progress=False, stop_after=1)
    # an existing partial run needs --resume; changing a training field on resume is refused
    assert main(["train", "--env", "R2", "--algo", "independent", "--run-dir", str(run_dir), "--no-progress"]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["train", "--run-dir", str(run_dir), "--resume", "--set", "max_kl=0.02", "--no-progress"]) == 2
    assert "cannot change ['max_kl']" in capsys.readouterr().err
    assert main(["train", "--run-dir", str(run_dir), "--resume", "--threads", "1", "--no-progress"]) == 0
    assert load_run(run_dir).algo == "independent"


def test_stage2_can_load_stage1_from_another_run(tmp_path: Path) -> None:
    first = train("R2", "iatrpo", 0, tmp_path / "first", {**TINY, "stage2_iterations": 0}, progress=False)
    second = train("R2", "iatrpo", 0, tmp_path / "second", {**TINY, "stage1_dir": str(first)}, progress=False)
    assert not (second / "stage1").exists()
    rows = _metrics(second / "metrics.csv")
    assert [r["stage"] for r in rows] == ["2", "2"]
    obs = np.random.default_rng(1).normal(size=(4, 17))
    sa_first = load_run(first).policies[1].act(obs, sa_only=True)
    sa_second = load_run(second).policies[1].act(obs, sa_only=True)
    np.testing.assert_array_equal(sa_first, sa_second)
    with pytest.raises(RunError, match="no finished IATRPO stage 1"):
        train("R2", "iatrpo", 0, tmp_path / "third", {**TINY, "stage1_dir": str(tmp_path)}, progress=False)


def test_load_run_reads_the_run_from_config_toml_and_refuses_a_model_that_disagrees(tmp_path: Path) -> None:
    run_dir = train("R2", "independent", 0, tmp_path / "r", {**TINY, "iterations": 1}, progress=False)
    text = (run_dir / "config.toml").read_text()
    assert text.startswith('algo = "independent"\nseed = 0\n\n[env]\nname = "R2"\n')  # written sectioned
    (run_dir / "config.toml").write_text(text.replace("seed = 0", "seed = 5"))
    with pytest.raises(RunError, match=r"model\.pt' has seed = 0 but .*config\.toml' has seed = 5"):
        load_run(run_dir)
