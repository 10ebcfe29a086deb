"""Cross-play: who plays each cell, the diagonal is self-play, the paper's teams, the files, bad input."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from evaluation_fakes import GoalSeeker, Scripted, fake_runs

from evaluation.cross_play import cross_play, group_means, paper_mixed, trained_together, write_cross_play
from evaluation.mixed import evaluate_mixed
from evaluation.rollout import run_episodes
from simcore.registry import make_scenario
from trainers.partner_records import PartnerRecord, model_sha256, write_records


class Recording(GoalSeeker):
    """A GoalSeeker that logs (run seed, agent) whenever it acts."""

    def __init__(self, agent_name: str, seed: int, log: list[tuple[int, str]], cruise: float) -> None:
        super().__init__(agent_name, cruise=cruise)
        self.seed, self.log = seed, log

    def act(self, obs: np.ndarray, **kwargs: Any) -> np.ndarray:
        self.log.append((self.seed, self.agent_name))
        return super().act(obs, **kwargs)


def _recording(tmp_path: Path, env: str, agents: tuple[str, ...], seeds: range, log: list) -> list:
    runs = fake_runs(tmp_path, env, agents, "iatrpo", seeds)
    for run in runs:
        run.policies = [Recording(p.agent_name, run.seed, log, p.cruise) for p in run.policies]
    return runs


@pytest.mark.parametrize(("env", "agents"), [("R2", ("left", "right")), ("R3", ("left", "right", "bottom"))])
def test_each_cell_plays_slot_0_of_its_row_and_the_other_slots_of_its_column(
        tmp_path: Path, env: str, agents: tuple[str, ...]) -> None:
    log: list[tuple[int, str]] = []
    runs = _recording(tmp_path, env, agents, range(3), log)
    matrix, outcomes = cross_play(runs, 6, seed=1)
    assert matrix.labels == tuple(f"{env}-iatrpo-{s}" for s in range(3)) and matrix.success.shape == (3, 3)
    # the rollout calls the slots in order every step: the n-tuples of the log are the teams, cell by cell
    calls = [tuple(log[k : k + len(agents)]) for k in range(0, len(log), len(agents))]
    teams = [t for k, t in enumerate(calls) if k == 0 or t != calls[k - 1]]
    expected = [((i, agents[0]), *((j, a) for a in agents[1:])) for i in range(3) for j in range(3)]
    assert teams == expected
    assert len(outcomes) == 3 and all(o.num_episodes == 6 for row in outcomes for o in row)


def test_the_diagonal_is_self_play_on_the_same_episodes(tmp_path: Path) -> None:
    runs = fake_runs(tmp_path, "R2", ("left", "right"), "iatrpo", range(3))
    matrix, outcomes = cross_play(runs, 20, seed=3)
    scenario = make_scenario("R2")
    for k, run in enumerate(runs):
        own = run_episodes(scenario, run.policies, 20, seed=3).outcomes
        assert np.array_equal(outcomes[k][k].reach_step, own.reach_step)
        assert matrix.cells[k][k]["success"] == float(np.mean(own.success))


def test_a_bad_partner_shows_in_its_cells_only(tmp_path: Path) -> None:
    runs = fake_runs(tmp_path, "R2", ("left", "right"), "iatrpo", range(2))
    runs[1].policies[1] = Scripted("right", action=(1.0, 1.0))  # run 1's right robot circles and never arrives
    matrix, _ = cross_play(runs, 30, seed=0)
    success = matrix.success
    assert success[0, 0] > 0.2 and success[1, 0] > 0.2  # left of either run with run 0's right
    assert success[0, 1] == 0.0 and success[1, 1] == 0.0  # run 1's right in the other slot: never


def test_the_papers_two_agent_teams_are_the_off_diagonal_cells(tmp_path: Path) -> None:
    runs = fake_runs(tmp_path, "R2", ("left", "right"), "iatrpo", range(3))
    matrix, _ = cross_play(runs, 12, seed=2)
    mixed = paper_mixed(matrix, runs)
    assert mixed is not None and len(mixed) == 6
    played = evaluate_mixed(make_scenario("R2"), runs, 12, seed=2)
    assert mixed == [(r.team, float(np.mean(r.outcomes.success))) for r in played]
    runs[2].algo = "matrpo"
    mixed_algos, _ = cross_play(runs, 4, seed=2)
    assert not mixed_algos.one_algorithm and paper_mixed(mixed_algos, runs) is None
    runs[2].algo = "iatrpo"  # a partner-trained IATRPO seed is not one of the plain seeds
    labelled, _ = cross_play(runs, 4, seed=2, algos=["iatrpo", "iatrpo", "iatrpo+partners"])
    assert labelled.algos[2] == "iatrpo+partners" and paper_mixed(labelled, runs) is None
    with pytest.raises(ValueError, match="one algorithm per run"):
        cross_play(runs, 4, algos=["iatrpo"])


def test_the_files_hold_every_cell(tmp_path: Path) -> None:
    runs = fake_runs(tmp_path, "R2", ("left", "right"), "iatrpo", range(3))
    matrix, _ = cross_play(runs, 5, seed=0)
    paths = write_cross_play(matrix, tmp_path / "out", paper_mixed(matrix, runs), (77.05, 9.46), command="x")
    with paths["csv"].open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 9 and sum(r["self_play"] == "True" for r in rows) == 3
    assert {"row_run", "col_run", "success", "episodes", "collision_agent_any", "collision_course_any"} <= set(rows[0])
    cell = next(r for r in rows if r["row_run"].endswith("-0") and r["col_run"].endswith("-2"))
    assert float(cell["success"]) == pytest.approx(matrix.cells[0][2]["success"])
    for agent in ("left", "right"):  # who failed: each slot's outcome
        for metric in ("reached", "collision_course", "collision_agent", "timeout"):
            assert float(cell[f"{metric}/{agent}"]) == pytest.approx(matrix.cells[0][2][f"{metric}/{agent}"])
    assert paths["figure"].stat().st_size > 0 and paths["figure_csv"].is_file()
    text = paths["report"].read_text()
    assert "self-play (diagonal)" in text and "77.05 ± 9.46" in text and "over 6 teams" in text


def test_bad_input_is_named(tmp_path: Path) -> None:
    r2 = fake_runs(tmp_path, "R2", ("left", "right"), "iatrpo", range(2))
    c2 = fake_runs(tmp_path, "C2-fixed", ("bottom", "top"), "iatrpo", range(1))
    with pytest.raises(ValueError, match="at least 2 runs, got 1"):
        cross_play(r2[:1], 5)
    with pytest.raises(ValueError, match="runs of one env; got 2"):
        cross_play([*r2, *c2], 5)
    with pytest.raises(ValueError, match="given twice"):
        cross_play([r2[0], r2[0]], 5)
    r2[1].env_config = {"max_steps": 50}
    with pytest.raises(ValueError, match="one env config"):
        cross_play(r2, 5)
    r2[1].env_config = {"solo_goals": "own"}  # only the solo stage differs: allowed
    matrix, _ = cross_play(r2, 2)
    assert matrix.success.shape == (2, 2)


def _partner_trained(tmp_path: Path) -> list:
    """Runs 0 and 1 plain IATRPO (each with a final model file), run 2 trained with run 0 as its partner."""
    runs = fake_runs(tmp_path, "R2", ("left", "right"), "iatrpo", range(3))
    for k, run in enumerate(runs):
        final = Path(run.run_dir) / "final" / "model.pt"
        final.parent.mkdir(parents=True)
        final.write_bytes(f"model {k}".encode())
    sha = model_sha256(Path(runs[0].run_dir) / "final" / "model.pt")
    record = PartnerRecord(str(runs[0].run_dir), "R2", "iatrpo", 0, sha)
    write_records(Path(runs[2].run_dir), [record])
    return runs


def test_cells_of_runs_that_trained_together_are_marked_and_left_out_of_the_group_means(tmp_path: Path) -> None:
    runs = _partner_trained(tmp_path)
    together = trained_together(runs)
    assert together.tolist() == [[False, False, True], [False, False, False], [True, False, False]]
    matrix, _ = cross_play(runs, 10, seed=4, algos=["iatrpo", "iatrpo", "iatrpo+partners"])
    assert np.array_equal(matrix.together, together)
    groups = {(g.first, g.second): g for g in group_means(matrix)}
    assert set(groups) == {("iatrpo", "iatrpo"), ("iatrpo", "iatrpo+partners"), ("iatrpo+partners", "iatrpo+partners")}
    held = groups[("iatrpo", "iatrpo+partners")]
    success = matrix.success
    assert (held.cells, held.left_out) == (2, 2)  # run 2 with run 1 in both slots; with run 0 left out
    assert held.success[0] == pytest.approx((success[1, 2] + success[2, 1]) / 2)
    assert held.together_success[0] == pytest.approx((success[0, 2] + success[2, 0]) / 2)  # with its own partner
    plain = groups[("iatrpo", "iatrpo")]
    assert (plain.cells, plain.left_out) == (2, 0)
    assert plain.success[0] == pytest.approx((success[0, 1] + success[1, 0]) / 2)
    assert np.isnan(plain.together_success[0])
    alone = groups[("iatrpo+partners", "iatrpo+partners")]
    assert alone.cells == 0 and np.isnan(alone.success[0])  # one partner-trained run: no pair of its own


def test_a_moved_partner_is_recognised_by_its_model_bytes_and_the_files_say_so(tmp_path: Path) -> None:
    runs = _partner_trained(tmp_path)
    moved = tmp_path / "elsewhere" / Path(runs[0].run_dir).name
    shutil.copytree(runs[0].run_dir, moved)
    runs[0].run_dir = moved  # the partners.json of run 2 still names the old folder
    matrix, _ = cross_play(runs, 4, seed=0, algos=["iatrpo", "iatrpo", "iatrpo+partners"])
    assert matrix.together[0, 2] and matrix.together[2, 0]
    paths = write_cross_play(matrix, tmp_path / "out")
    with paths["csv"].open(newline="") as f:
        marked = {(r["row_run"], r["col_run"]) for r in csv.DictReader(f) if r["trained_together"] == "True"}
    assert marked == {(matrix.labels[0], matrix.labels[2]), (matrix.labels[2], matrix.labels[0])}
    with paths["groups"].open(newline="") as f:
        rows = {(r["first"], r["second"]): r for r in csv.DictReader(f)}
    assert rows[("iatrpo", "iatrpo+partners")]["left_out_trained_together"] == "2"
    together = (matrix.success[0, 2] + matrix.success[2, 0]) / 2
    assert float(rows[("iatrpo", "iatrpo+partners")]["trained_together_success_mean"]) == pytest.approx(together)
    text = paths["report"].read_text()
    assert "iatrpo with iatrpo+partners (held out, both slots)" in text
    assert f"2 cells of runs that trained together left out (their success: {100 * together:.2f} ±" in text


def test_without_partners_nothing_is_marked_and_no_groups_are_written(tmp_path: Path) -> None:
    runs = fake_runs(tmp_path, "R2", ("left", "right"), "iatrpo", range(2))
    matrix, _ = cross_play(runs, 4, seed=0)
    assert not matrix.together.any()
    paths = write_cross_play(matrix, tmp_path / "out", figure=False)
    assert "groups" not in paths and "held out" not in paths["report"].read_text()
