"""``python -m iamarl.conventions``: a row per run, and a run without joint arrivals said as such, not as NaN."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import iamarl.conventions as cli
from evaluation.conventions import ArrivalOrder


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
