"""``iamarl evaluate --cross-play`` on real (tiny) run folders: the files, the table, the named errors."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from iamarl.cli import main
from trainers.api import train

TINY = {"num_envs": 4, "rollout_steps": 8, "stage1_iterations": 1, "stage2_iterations": 1, "iterations": 1,
        "hidden": [8], "vf_iters": 1, "vf_minibatches": 1, "critic_thread": False}


def test_cross_play_writes_the_matrix_of_runs_of_different_algorithms(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    runs = [tmp_path / "runs" / name for name in ("R2-iatrpo-s0", "R2-iatrpo-s1", "R2-matrpo-s0")]
    for run, (algo, seed) in zip(runs, (("iatrpo", 0), ("iatrpo", 1), ("matrpo", 0)), strict=True):
        train("R2", algo, seed, run, TINY, progress=False)
    out = tmp_path / "out"
    code = main(["evaluate", *map(str, runs), "--cross-play", "--episodes", "4", "--out", str(out), "--no-progress"])
    assert code == 0
    table = capsys.readouterr().out
    assert "| R2-iatrpo-s0 | " in table and "self-play (diagonal)" in table
    assert "paper's mixed teams" not in table  # two algorithms: no paper teams
    with (out / "cross_play.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["row_run"], r["col_run"]) for r in rows] == [(a.name, b.name) for a in runs for b in runs]
    assert {r["col_algo"] for r in rows} == {"iatrpo", "matrpo"} and all(r["episodes"] == "4" for r in rows)
    assert (out / "figures" / "cross_play_heatmap.png").is_file() and (out / "cross_play.md").is_file()
    assert main(["evaluate", str(runs[0]), "--cross-play", "--episodes", "2", "--out", str(out)]) == 2
    assert "cross-play needs at least 2 runs, got 1" in capsys.readouterr().err
    other = tmp_path / "runs" / "C2-fixed-iatrpo-s0"
    train("C2-fixed", "iatrpo", 0, other, TINY, progress=False)
    assert main(["evaluate", str(runs[0]), str(other), "--cross-play", "--episodes", "2", "--out", str(out)]) == 2
    assert "cross-play needs runs of one env; got 2" in capsys.readouterr().err


def test_a_named_population_joins_the_matrix_under_its_own_label(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    runs = [tmp_path / "runs" / f"R2-iatrpo-s{seed}" for seed in (0, 1)]
    fresh = tmp_path / "fresh" / "R2-iatrpo-s2"
    for seed, run in enumerate([*runs, fresh]):
        train("R2", "iatrpo", seed, run, TINY, progress=False)
    out = tmp_path / "out"
    code = main(["evaluate", *map(str, runs), "--population", "fresh", str(fresh), "--cross-play", "--episodes", "2",
                 "--out", str(out), "--no-progress", "--no-figures"])
    assert code == 0
    assert "iatrpo with iatrpo (fresh) (held out, both slots)" in capsys.readouterr().out
    with (out / "cross_play.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["row_algo"] for r in rows[::3]] == ["iatrpo", "iatrpo", "iatrpo (fresh)"]
    with (out / "cross_play_groups.csv").open(newline="") as f:
        groups = {(g["first"], g["second"]): int(g["cells"]) for g in csv.DictReader(f)}
    assert groups == {("iatrpo", "iatrpo"): 2, ("iatrpo", "iatrpo (fresh)"): 4, ("iatrpo (fresh)", "iatrpo (fresh)"): 0}


@pytest.mark.parametrize(("extra", "message"), [
    (["--population", "fresh"], "--population fresh names no runs"),
    (["--population", " ", "RUN"], "--population needs a name before its runs"),
    (["--population", "a", "RUN", "--population", "a", "RUN"], "--population a is given twice"),
    (["--population", "a", "RUN", "--no-cross-play"], "give --cross-play too"),
])
def test_bad_populations_are_named(tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str],
                                   message: str) -> None:
    run = tmp_path / "R2-iatrpo-s0"
    train("R2", "iatrpo", 0, run, TINY, progress=False)
    extra = [str(run) if word == "RUN" else word for word in extra]
    cross = [] if "--no-cross-play" in extra else ["--cross-play"]
    extra = [word for word in extra if word != "--no-cross-play"]
    assert main(["evaluate", str(run), *extra, *cross, "--episodes", "2", "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err
