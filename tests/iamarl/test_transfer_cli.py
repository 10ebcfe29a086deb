"""``iamarl evaluate --on ENV...``: a shared set model trained on C-mix plays C2-fixed, C3 and C4; a
fixed-size one plays only its own count, and the table says why not."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from iamarl.cli import main
from trainers.api import train

TINY = {"num_envs": 4, "rollout_steps": 8, "stage1_iterations": 1, "stage2_iterations": 1, "hidden": [8],
        "set_hidden": 8, "vf_iters": 1, "vf_minibatches": 1, "critic_thread": False, "tensorboard": False}


@pytest.mark.slow
def test_a_mixture_run_plays_every_count_and_a_fixed_size_run_only_its_own(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    mix, c3 = tmp_path / "C-mix-iatrpo-s0", tmp_path / "C3-iatrpo-s0"
    train("C-mix", "iatrpo", 0, mix, {**TINY, "ma_module": "deepsets", "share_agents": True}, progress=False)
    train("C3", "iatrpo", 0, c3, TINY, progress=False)
    out = tmp_path / "out"
    code = main(["evaluate", str(mix), str(c3), "--on", "C2-fixed", "C3", "C4", "--episodes", "6",
                 "--out", str(out), "--no-progress", "--film", "--no-gifs"])
    assert code == 0
    films = sorted(p.name for p in (out / "films").iterdir())  # the first run's episode on each env
    assert films == [f"C-mix-iatrpo-s0-on-{env}-filmstrip.png" for env in ("C2-fixed", "C3", "C4")]
    with (out / "transfer.csv").open(newline="") as f:
        rows = {(r["run"], r["env"]): r for r in csv.DictReader(f)}
    assert len(rows) == 6
    for env, agents in (("C2-fixed", "2"), ("C3", "3"), ("C4", "4")):
        row = rows[(mix.name, env)]
        assert row["agents"] == agents and row["episodes"] == "6" and 0.0 <= float(row["success"]) <= 1.0
        assert row["label"] == "iatrpo, deepsets, shared" and row["trained_env"] == "C-mix"
    assert rows[(c3.name, "C3")]["success"] != "" and rows[(c3.name, "C4")]["success"] == ""
    table = capsys.readouterr().out
    assert "| iatrpo, deepsets, shared (trained on C-mix) |" in table
    assert "| iatrpo, mlp (trained on C3) | – |" in table  # C2-fixed: not played
    report = (out / "transfer.md").read_text()
    assert "Not played:" in report and "C3-iatrpo-s0 on C4" in report

    five = ('cars=[{name="a", start_lane=0, goal_lane=4}, {name="b", start_lane=1, goal_lane=3}, '
            '{name="c", start_lane=2, goal_lane=0}, {name="d", start_lane=3, goal_lane=1}, '
            '{name="e", start_lane=4, goal_lane=2}]')
    code = main(["evaluate", str(mix), "--on", "C4", "--on-set", "lanes=5", "--on-set", five, "--episodes", "4",
                 "--out", str(tmp_path / "five"), "--no-progress"])
    assert code == 0
    with (tmp_path / "five" / "transfer.csv").open(newline="") as f:
        (row,) = list(csv.DictReader(f))
    assert row["env"] == "C4 with cars, lanes" and row["agents"] == "5" and row["success"] != ""


def test_an_unknown_target_env_is_a_named_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = tmp_path / "R2-matrpo-s0"
    train("R2", "matrpo", 0, run, {**TINY, "iterations": 1}, progress=False)
    assert main(["evaluate", str(run), "--on", "R9", "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    assert "--on: unknown envs ['R9']; choose from" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
