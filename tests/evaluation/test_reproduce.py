"""``iamarl reproduce`` and ``iamarl evaluate``: protocol, resumability and an end-to-end smoke run.

The smoke run trains the real trainer (``trainers.api.train``) with a tiny budget on R2
(IATRPO and MATRPO, two seeds, two worker processes), evaluates, and writes the report.
It takes about 40 s on 2 busy cores, hence ``slow``; it is the CI version of
``iamarl reproduce --quick``.
"""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import pytest

from iamarl.cli import build_parser, main
from iamarl.evaluate_cli import find_runs, protocol_from_args
from iamarl.reproduce import QUICK, Protocol

TINY = {"num_envs": 8, "rollout_steps": 20, "iterations": 2, "stage1_iterations": 1, "stage2_iterations": 1,
        "checkpoint_every": 1, "tensorboard": False, "hidden": [16, 16], "env_config": {"max_steps": 50}}


def test_protocol_defaults_are_the_paper_and_quick_is_small() -> None:
    full = Protocol()
    assert full.envs == ("C2-fixed", "C2", "R2", "R3") and full.algos == ("matrpo", "iatrpo", "independent")
    assert (full.seeds, full.episodes, full.mixed_teams) == (5, 1000, 20)
    assert len(full.jobs(Path("runs"))) == 60
    assert set(QUICK.envs) == {"R2", "C2-fixed"} and set(QUICK.algos) == {"iatrpo"}
    assert QUICK.seeds == 2 and QUICK.episodes == 200
    assert "Shortened budgets" in QUICK.note  # the quick report says its budgets are not the tuned ones


def test_jobs_are_named_like_the_trainer_and_longest_first() -> None:
    jobs = Protocol(envs=("C2-fixed", "R3"), algos=("matrpo", "iatrpo"), seeds=2).jobs(Path("r"))
    assert [j.run_dir.name for j in jobs[:3]] == ["R3-iatrpo-s0", "R3-iatrpo-s1", "R3-matrpo-s0"]
    assert jobs[-1].run_dir == Path("r/C2-fixed-matrpo-s1") and jobs[-1].overrides["threads"] == 1
    assert jobs[-1].overrides["critic_thread"] is True
    busy = Protocol(envs=("R2",), seeds=1, overrides={"critic_thread": True}).jobs(Path("r"), critic_thread=False)
    assert busy[0].overrides["critic_thread"] is True  # the protocol's own overrides win
    assert Protocol(envs=("R2",), seeds=1).jobs(Path("r"), critic_thread=False)[0].overrides["critic_thread"] is False


@pytest.mark.parametrize(("field", "value", "message"), [
    ("envs", ("R9",), "envs must be a non-empty subset"),
    ("algos", ("ppo",), "algos must be a non-empty subset"),
    ("seeds", 0, "seeds must be an integer >= 1"),
    ("episodes", 1.5, "episodes must be an integer >= 1"),
])
def test_bad_protocols_are_named(field: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Protocol(**{field: value})  # type: ignore[arg-type]


def test_command_line_builds_the_protocol() -> None:
    args = build_parser().parse_args(["reproduce", "--quick", "--seeds", "3", "--set", "iterations=4",
                                      "--algos", "iatrpo", "--no-gifs"])
    protocol = protocol_from_args(args)
    assert protocol.seeds == 3 and protocol.algos == ("iatrpo",) and protocol.envs == QUICK.envs
    assert protocol.overrides["iterations"] == 4 and protocol.overrides["num_envs"] == QUICK.overrides["num_envs"]
    assert protocol.gifs is False and protocol.episodes == 200


def test_find_runs_and_its_errors(tmp_path: Path) -> None:
    for name in ("a/R2-iatrpo-s0", "a/R2-iatrpo-s1", "b/C2-matrpo-s0", "c/too/deep/R3-iatrpo-s0"):
        (tmp_path / name).mkdir(parents=True)
        (tmp_path / name / "config.toml").write_text("")
    assert [p.name for p in find_runs([tmp_path / "a"])] == ["R2-iatrpo-s0", "R2-iatrpo-s1"]
    assert [p.name for p in find_runs([tmp_path])] == ["R2-iatrpo-s0", "R2-iatrpo-s1", "C2-matrpo-s0"]
    assert find_runs([tmp_path / "a" / "R2-iatrpo-s1", tmp_path / "a"])[0].name == "R2-iatrpo-s1"
    with pytest.raises(FileNotFoundError, match="neither a run folder"):
        find_runs([tmp_path / "missing"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no run folder"):
        find_runs([tmp_path / "empty"])


@pytest.mark.slow
def test_reproduce_end_to_end_then_resume_then_evaluate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("trainers.api")
    from iamarl.reproduce import reproduce, train_all

    protocol = Protocol(envs=("R2",), algos=("iatrpo", "matrpo"), seeds=2, episodes=20, mixed_teams=2,
                        overrides=TINY, gifs=False)
    out = tmp_path / "report"
    logs: list[str] = []
    report, failures = reproduce(protocol, out, workers=2, command="iamarl reproduce --tiny", log=logs.append)
    assert failures == {}
    text = report.read_text()
    assert "Table I" in text and "90.96 ± 1.43" in text and "`iamarl reproduce --tiny`" in text
    with (out / "success.csv").open() as f:
        rows = {r["algo"]: r for r in csv.DictReader(f)}
    assert set(rows) == {"iatrpo", "matrpo"} and rows["iatrpo"]["seeds"] == "2" and rows["iatrpo"]["mixed_teams"] == "2"
    assert 0.0 <= float(rows["iatrpo"]["success_mean"]) <= 1.0
    for name in ("R2-training.png", "R2-first-arrival.png", "R2-compromise.png", "R2-iatrpo-trajectories.png",
                 "R2-iatrpo-episode-filmstrip.png"):
        assert (out / "figures" / name).is_file(), name
    with (out / "training.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 4
    done = {p.parent.name for p in (out / "runs").glob("*/DONE")}
    assert done == {"R2-iatrpo-s0", "R2-iatrpo-s1", "R2-matrpo-s0", "R2-matrpo-s1"}

    # resumable: the same jobs again train nothing, a missing one is trained
    stamps = {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*/final/model.pt")}
    logs.clear()
    assert train_all(protocol.jobs(out / "runs"), 2, logs.append) == {}
    assert logs == ["4 of 4 runs already finished (DONE); skipping them"]
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    more = replace(protocol, seeds=3).jobs(out / "runs")
    logs.clear()
    assert train_all(more, 1, logs.append) == {}
    assert logs[0] == "4 of 6 runs already finished (DONE); skipping them" and len(logs) == 4
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    # a finished run trained with another config is reused, and the log says so
    changed = replace(protocol, overrides={**protocol.overrides, "max_kl": 0.02}).jobs(out / "runs")
    logs.clear()
    assert train_all(changed, 1, logs.append) == {}
    warnings = [line for line in logs if line.startswith("warning:")]
    assert len(warnings) == 4 and all("['max_kl']" in w and "reused as it is" in w for w in warnings)
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps

    # --no-train: an interim report of the finished runs; the missing seed is listed, not trained
    logs.clear()
    report, failures = reproduce(replace(protocol, seeds=4), out, workers=1, train=False, log=logs.append)
    assert failures == {} and not (out / "runs" / "R2-iatrpo-s3").exists()
    assert "2 of 8 runs not trained: R2/iatrpo seed 3, R2/matrpo seed 3" in logs
    text = report.read_text()
    assert "Not trained yet (2 of the protocol's runs, left out):** R2/iatrpo seed 3, R2/matrpo seed 3" in text
    assert "training: none in this call (`--no-train`)" in text and "training wall time: none (--no-train)" in text

    # iamarl evaluate on the finished runs
    code = main(["evaluate", str(out / "runs"), "--episodes", "10", "--out", str(tmp_path / "ev"), "--no-figures"])
    assert code == 0
    assert "Table I" in capsys.readouterr().out
    assert (tmp_path / "ev" / "report.md").is_file() and (tmp_path / "ev" / "evaluation.json").is_file()


def test_evaluate_reports_bad_folders(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", str(tmp_path / "nothing")]) == 2
    assert "neither a run folder" in capsys.readouterr().err
    (tmp_path / "R2-iatrpo-s0").mkdir()
    (tmp_path / "R2-iatrpo-s0" / "config.toml").write_text("")
    assert main(["evaluate", str(tmp_path)]) == 2
    assert "unfinished runs" in capsys.readouterr().err


def test_parallel_evaluation_groups_by_the_run_config_not_the_folder_name(tmp_path: Path) -> None:
    from iamarl.reproduce import _group_of

    def run(name: str, text: str) -> Path:
        (tmp_path / name).mkdir()
        (tmp_path / name / "config.toml").write_text(text)
        return tmp_path / name

    a = run("first", 'env = "R2"\nalgo = "iatrpo"\nseed = 0\n\n[env_config]\nmax_steps = 50\n')
    b = run("R2-iatrpo-s1", 'env = "R2"\nalgo = "iatrpo"\nseed = 1\n\n[env_config]\nmax_steps = 50\n')
    c = run("R2-iatrpo-s2", 'env = "R2"\nalgo = "iatrpo"\nseed = 2\n')
    assert _group_of(a) == _group_of(b) != _group_of(c)
    with pytest.raises(ValueError, match="cannot read the run config"):
        _group_of(run("broken", "env = \n"))


def test_the_iamarl_command_has_every_subcommand_and_the_trainer_its_own() -> None:
    import argparse

    import trainers.cli

    def commands(parser: argparse.ArgumentParser) -> list[str]:
        action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        return list(action.choices)

    assert commands(build_parser()) == ["train", "evaluate", "reproduce", "sweep", "sumo-eval", "sumo-net"]
    assert commands(trainers.cli.build_parser()) == ["train"]
    assert main([]) == 2  # no subcommand: the help, exit code 2


def test_the_protocol_note_opens_the_reports_protocol_section() -> None:
    from iamarl.reproduce import _training_notes

    lines = _training_notes(QUICK, [], {}, train_seconds=1.0)
    assert lines[:3] == ["## Protocol", "", QUICK.note]
    assert _training_notes(Protocol(), [], {}, train_seconds=1.0)[2].startswith("- environments")
