"""The evaluation pipeline and report on fixture data: fake runs, fake metrics CSVs, fake policies."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from evaluation_fakes import fake_runs

from evaluation.metrics import run_metrics
from evaluation.pipeline import evaluate_runs, group_runs, write_outputs
from evaluation.report import pct, write_report
from evaluation.rollout import run_episodes
from simcore.registry import make_scenario

EPISODES = 40


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> list:
    tmp = tmp_path_factory.mktemp("runs")
    return (fake_runs(tmp, "R2", ("left", "right"), "iatrpo", range(3))
            + fake_runs(tmp, "R2", ("left", "right"), "matrpo", range(2))
            + fake_runs(tmp, "C2-fixed", ("bottom", "top"), "iatrpo", range(1)))


@pytest.fixture(scope="module")
def evaluation(runs: list):
    return evaluate_runs(runs, episodes=EPISODES, seed=7, log=lambda _: None)


def test_groups_are_ordered_and_hold_their_seeds(evaluation, runs: list) -> None:
    assert [g.label for g in evaluation.groups] == ["C2-fixed/iatrpo", "R2/matrpo", "R2/iatrpo"]
    assert evaluation.group("R2", "iatrpo").seeds == [0, 1, 2]
    with pytest.raises(ValueError, match="repeat a seed"):
        group_runs([runs[0], runs[0]])


def test_success_is_the_seeded_rollout_of_each_run(evaluation, runs: list) -> None:
    run = runs[4]  # R2 matrpo seed 1
    direct = run_metrics(run_episodes(make_scenario("R2"), run.policies, EPISODES, seed=7).outcomes)
    got = evaluation.group("R2", "matrpo").runs[1].metrics
    assert got == direct
    group = evaluation.group("R2", "matrpo")
    assert group.success() == pytest.approx(
        (np.mean([r.metrics["success"] for r in group.runs]), np.std([r.metrics["success"] for r in group.runs])))


def test_iatrpo_groups_get_the_trajectory_change_and_all_get_mixed_teams(evaluation) -> None:
    iatrpo, matrpo = evaluation.group("R2", "iatrpo"), evaluation.group("R2", "matrpo")
    shares = iatrpo.frechet_summary()["share"]
    assert sum(m for m, _ in shares.values()) == pytest.approx(1.0)
    assert matrpo.frechet_summary() == {}
    assert len(iatrpo.mixed) == 6 and len(matrpo.mixed) == 2  # 3 * 2 and 2 * 1 ordered pairs
    assert all(len(set(team)) == 2 for team, _ in iatrpo.mixed + matrpo.mixed)
    single = evaluation.group("C2-fixed", "iatrpo")
    assert single.mixed == [] and "needs >= 2 seeds" in single.mixed_note


def test_outputs_and_report(evaluation, tmp_path: Path) -> None:
    written = write_outputs(evaluation, tmp_path, films=False)
    names = {p.name for p in written["tables"]}
    assert {"success.csv", "per_run.csv", "summary.csv", "places.csv", "frechet.csv", "mixed.csv",
            "evaluation.json"} <= names
    with (tmp_path / "success.csv").open() as f:
        table = {(r["env"], r["algo"]): r for r in csv.DictReader(f)}
    group = evaluation.group("R2", "iatrpo")
    assert float(table[("R2", "iatrpo")]["success_mean"]) == pytest.approx(group.success()[0], abs=1e-6)
    assert table[("R2", "iatrpo")]["mixed_teams"] == "6"
    data = json.loads((tmp_path / "evaluation.json").read_text())
    assert [g["env"] for g in data["groups"]] == ["C2-fixed", "R2", "R2"]
    pngs = {p.name for p in written["figures"] if p.suffix == ".png"}
    assert {"R2-training.png", "R2-first-arrival.png", "R2-compromise.png", "R2-iatrpo-trajectories.png",
            "R2-matrpo-trajectories.png", "C2-fixed-training.png"} <= pngs
    for png in written["figures"]:
        if png.suffix == ".png":
            assert png.with_suffix(".csv").is_file()

    report = write_report(evaluation, tmp_path / "report.md", figures=written["figures"], tables=written["tables"],
                          provenance={"command": "iamarl evaluate ..."})
    text = report.read_text()
    assert "Table I" in text and "Table II" in text
    assert "90.96 ± 1.43" in text and "77.05 ± 9.46" in text  # the paper's R2 cells
    assert f"{pct(group.success())} (3)" in text
    assert f"{pct(group.mixed_success())} (6)" in text
    assert "](figures/R2-compromise.png)" in text and "`iamarl evaluate ...`" in text
    for line in text.splitlines():  # every linked file exists
        if "](" in line and "http" not in line:
            target = line.split("](", 1)[1].split(")", 1)[0]
            assert (tmp_path / target).exists(), target


def test_films_of_the_first_seed_of_each_group(tmp_path: Path) -> None:
    runs = fake_runs(tmp_path, "R2", ("left", "right"), "matrpo", range(2))
    evaluation = evaluate_runs(runs, episodes=10, seed=0, frechet=False, mixed=False, log=lambda _: None)
    written = write_outputs(evaluation, tmp_path / "out", figures=False, gifs=False, log=lambda _: None)
    assert [p.name for p in written["figures"]] == ["R2-matrpo-episode-filmstrip.png"]


def test_partner_robust_runs_form_a_group_of_their_own(tmp_path: Path) -> None:
    import dataclasses

    plain = fake_runs(tmp_path / "plain", "R2", ("left", "right"), "iatrpo", range(2))
    robust = [dataclasses.replace(r, run_dir=tmp_path / f"robust-{r.seed}") for r in plain]
    for run in robust:
        run.label = "iatrpo+partners"  # as load_run labels a run trained with stage2_partners
    groups = group_runs(robust + plain)  # the same env, algo and seeds: not a repeated seed
    assert [[r.run_dir for r in g] for g in groups] == [[r.run_dir for r in plain], [r.run_dir for r in robust]]
    evaluation = evaluate_runs(plain + robust, episodes=4, seed=0, frechet=False, mixed=False, log=lambda _: None)
    assert [g.algo for g in evaluation.groups] == ["iatrpo", "iatrpo+partners"]
    with pytest.raises(ValueError, match="repeat a seed"):
        group_runs(plain + plain[:1])
