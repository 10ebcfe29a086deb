"""``python -m iamarl.conventions``: a row per run, and a run without joint arrivals said as such, not as NaN."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import iamarl.conventions as cli
from evaluation.conventions import ArrivalOrder, TeamOutcomes


def _order(both: list[int], share: list[float]) -> ArrivalOrder:
    n = len(both)
    return ArrivalOrder(edges=np.linspace(-1, 1, n + 1), episodes=np.full(n, 10), both_arrived=np.array(both),
                        first_share=np.array(share), overall=float(np.nanmean(share)) if any(both) else float("nan"))


def test_each_run_gets_its_kind_and_one_without_joint_arrivals_is_named(monkeypatch: pytest.MonkeyPatch,
                                                                        capsys: pytest.CaptureFixture[str]) -> None:
    orders = {"fixed": _order([5, 5], [1.0, 1.0]), "mixed": _order([5, 5], [0.9, 0.2]),
              "none": _order([0, 0], [np.nan, np.nan])}
    monkeypatch.setattr("trainers.policy.load_run", lambda path: SimpleNamespace(name=Path(path).name,
                                                                                 policies=[None, None]))
    monkeypatch.setattr(cli, "run_arrival_order", lambda run, *args: orders[run.name])
    assert cli.main(["fixed", "mixed", "none", "--edges", "-1", "0", "1"]) == 0
    rows = {line.split(" | ")[0].strip("| "): line for line in capsys.readouterr().out.splitlines()[2:]}
    assert rows["fixed"].endswith("| fixed |") and "100.0 %" in rows["fixed"]
    assert rows["mixed"].endswith("| situational |")
    assert rows["none"].endswith("| no episode with both arrivals |") and "nan" not in rows["none"]


def test_agents_out_of_range_are_a_named_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("trainers.policy.load_run", lambda path: SimpleNamespace(policies=[None, None]))
    with pytest.raises(SystemExit, match=r"--agents must be two different indices in \[0, 1\]"):
        cli.main(["run", "--agents", "0", "2"])
    with pytest.raises(SystemExit, match="two different indices"):
        cli.main(["run", "--agents", "1", "1"])


def test_partner_prints_a_table_per_team_with_a_row_per_bin(monkeypatch: pytest.MonkeyPatch,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    order = _order([4, 0], [0.75, np.nan])
    team = TeamOutcomes(order=order, agent_names=("bottom", "top"), success=np.array([0.4, np.nan]),
                        broken_course=np.array([[0.5, 0.0], [np.nan, np.nan]]), broken_agent=np.array([0.1, np.nan]),
                        timeout=np.array([0.0, np.nan]))
    calls: list[tuple[str, str]] = []
    monkeypatch.setattr("trainers.policy.load_run", lambda path: SimpleNamespace(name=Path(path).name,
                                                                                 policies=[None, None]))

    def fake_team(run: SimpleNamespace, partner: SimpleNamespace, *args: object) -> TeamOutcomes:
        calls.append((run.name, partner.name))
        return team

    monkeypatch.setattr(cli, "run_team_outcomes", fake_team)
    assert cli.main(["s10", "s11", "--partner", "s13", "--edges", "-1", "0", "1"]) == 0
    out = capsys.readouterr().out
    assert calls == [("s10", "s13"), ("s11", "s13")]
    assert "| start bin | episodes | success | bottom first (both arrived) | bottom broke on the course |" in out
    assert "| [-inf, 0) | 10 | 40 % | 75 % (4) | 50 % | 0 % | 10 % | 0 % |" in out
    assert "| [0, inf) | 10 | – | – (0) | – | – | – | – |" in out and "nan" not in out
