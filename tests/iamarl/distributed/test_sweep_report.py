"""The sweep report from the trials' run folders (no Ray needed)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from iamarl.distributed.sweep_report import collect, objective_of, write_sweep_report
from iamarl.distributed.sweepfile import parse_sweep


def _run(root: Path, name: str, values: list[float], done: bool) -> Path:
    run_dir = root / name
    run_dir.mkdir(parents=True)
    lines = ["iteration,stage,success_rate"] + [f"{k},0,{v}" for k, v in enumerate(values, 1)]
    (run_dir / "metrics.csv").write_text("\n".join(lines) + "\n")
    if done:
        (run_dir / "DONE").write_text("done\n")
    return run_dir


def test_the_objective_is_the_mean_of_the_last_values_with_a_value(tmp_path: Path) -> None:
    run_dir = _run(tmp_path, "a", [0.1, 0.5, math.nan, 0.7, math.nan], done=True)
    iterations, value = objective_of(run_dir, "success_rate", 2)
    assert iterations == 5 and math.isclose(value, 0.6)
    assert math.isnan(objective_of(_run(tmp_path, "b", [math.nan], done=False), "success_rate", 3)[1])
    iterations, value = objective_of(tmp_path / "missing", "success_rate", 1)
    assert iterations == 0 and math.isnan(value)


def test_the_report_ranks_the_trials_and_draws_each_swept_field(tmp_path: Path) -> None:
    sweep = parse_sweep({"sweep": {"envs": ["R2"], "algos": ["matrpo"], "seeds": 2, "window": 2},
                         "grid": {"max_kl": [0.01, 0.02], "hidden": [[8], [16]]}}, path="s.toml")
    trials = sweep.trials()
    assert len(trials) == 8
    runs = tmp_path / "runs"
    placed = []
    for t in trials:
        if t.index == 7:
            placed.append((t, runs / t.name))  # never started
            continue
        placed.append((t, _run(runs, t.name, [0.0, t.index / 10, t.index / 10], done=t.index != 3)))
    results = collect(sweep, placed, failed={trials[5].name})
    by_name = {r.trial.name: r for r in results}
    assert by_name[trials[3].name].status == "stopped" and by_name[trials[7].name].status == "not started"
    assert by_name[trials[0].name].status == "finished" and by_name[trials[6].name].objective == 0.6
    report = write_sweep_report(sweep, results, tmp_path, {"command": "test"})
    text = report.read_text()
    assert f"**Best:** {trials[6].name}" in text and "7 finished" not in text and "6 finished" in text
    with (tmp_path / "sweep.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["trial"] for r in rows][:2] == [trials[6].name, trials[5].name]  # best first, nan last
    assert rows[-1]["trial"] == trials[7].name and rows[-1]["success_rate"] == ""
    assert set(rows[0]) >= {"max_kl", "hidden", "status", "iterations"}
    assert rows[0]["hidden"] == "[8]"  # t006: seed 1, (0.02, [8])
    assert (tmp_path / "sweep.png").stat().st_size > 1000
