"""A real two-node Ray cluster on loopback: reproduce and a sweep sent with ``--address``, a node killed.

``cluster_scenario.py`` runs inside a network and PID namespace of its own (``unshare``;
needs root, as CI has) so that all traffic stays on 127.0.0.1 and every process it starts
ends with it. Skipped when Ray, ``unshare`` or root is missing. About 2 minutes.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("ray")
pytest.importorskip("ray.tune")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("unshare") is None or shutil.which("ip") is None,
                       reason="needs unshare and ip (util-linux, iproute2)"),
    pytest.mark.skipif(os.geteuid() != 0, reason="needs root for a network namespace of its own"),
]

SCENARIO = Path(__file__).with_name("cluster_scenario.py")
ITERATIONS = 40
TINY = {"num_envs": 16, "rollout_steps": 16, "hidden": [8], "tensorboard": False, "critic_thread": False}
REPRODUCE_ITERATIONS = 30
HARD_TIMEOUT = 600.0  # seconds for the whole scenario (~130 s idle); its steps have their own bounds
REPRODUCE_SET = {**TINY, "iterations": REPRODUCE_ITERATIONS, "checkpoint_every": 5}
SWEEP = f"""
[sweep]
name = "loopback"
envs = ["R2"]
algos = ["matrpo"]
seeds = 1
window = 3
max_failures = 3
[fixed]
iterations = {ITERATIONS}
num_envs = 16
rollout_steps = 16
hidden = [8]
tensorboard = false
critic_thread = false
checkpoint_every = 5
[grid]
max_kl = [0.005, 0.01, 0.02]
"""


def _toml_value(value: Any) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value).replace(" ", "")


@pytest.fixture(scope="module")
def scenario(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    work = tmp_path_factory.mktemp("cluster")
    (work / "sweep.toml").write_text(SWEEP)
    (work / "sweep.json").write_text(json.dumps({"iterations": ITERATIONS,
                                                 "reproduce_iterations": REPRODUCE_ITERATIONS}))
    (work / "reproduce.set").write_text(" ".join(f"{k}={_toml_value(v)}" for k, v in REPRODUCE_SET.items()))
    cmd = ["unshare", "--net", "--pid", "--fork", "--kill-child", "--mount-proc",
           sys.executable, str(SCENARIO), str(work)]
    try:  # the hard bound of the whole scenario; ~130 s idle, more than 300 s beside two training runs on 2 cores
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=HARD_TIMEOUT, check=False)
        said = f"rc {proc.returncode}: {proc.stderr[-3000:]}"
    except subprocess.TimeoutExpired:  # --kill-child: the namespace and all of its processes end with unshare
        said = f"timed out after {HARD_TIMEOUT:g} s"
    found = work / "scenario.json"
    assert found.is_file(), f"the scenario wrote no result ({said})"
    result = json.loads(found.read_text())
    assert "total_s" in result, f"the scenario stopped early ({said}); it got as far as {sorted(result)}"
    return work, result


def _iterations(run_dir: Path) -> list[int]:
    with (run_dir / "metrics.csv").open() as f:
        return [int(row["iteration"]) for row in csv.DictReader(f)]


def test_the_cluster_stays_on_loopback_and_is_stopped(scenario: tuple[Path, dict[str, Any]]) -> None:
    _, result = scenario
    assert len(result["interfaces"]) == 1 and ": lo:" in result["interfaces"][0], result["interfaces"]
    assert result["ray_stop_rc"] == 0, result
    # the scenario ends on its own before the hard timeout would end the namespace; ~130 s on an idle machine
    assert result["total_s"] < HARD_TIMEOUT - 20, {k: v for k, v in result.items() if k.endswith("_s")}


def test_reproduce_on_the_cluster_uses_both_nodes_and_matches_one_process(
        scenario: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    from trainers.api import train
    from trainers.runfolder import TIMING_COLUMNS

    work, result = scenario
    assert result["reproduce_rc"] == 0, result["reproduce_err"]
    nodes = result["nodes"]
    assert set(result["reproduce_train_nodes"]) == {*nodes["head"], *nodes["workers"]}, result
    assert result["reproduce_eval_nodes"], "the two evaluation groups ran as Ray tasks"
    killed = result["task_killed_run"]  # its worker was SIGKILLed mid-run; Ray re-ran the task, which resumed
    assert killed is not None and 6 <= result["task_killed_rows"] < REPRODUCE_ITERATIONS, result
    assert _iterations(work / "reproduce" / "runs" / killed) == list(range(1, REPRODUCE_ITERATIONS + 1))
    assert (work / "reproduce" / "report.md").is_file()
    for algo in ("matrpo", "independent"):  # the same runs trained here, in this process, uninterrupted
        cluster_run = work / "reproduce" / "runs" / f"R2-{algo}-s0"
        here = train("R2", algo, 0, tmp_path / algo, dict(REPRODUCE_SET), progress=False)
        with (cluster_run / "metrics.csv").open() as a, (here / "metrics.csv").open() as b:
            rows_a, rows_b = list(csv.DictReader(a)), list(csv.DictReader(b))
        drop = set(TIMING_COLUMNS)
        assert [{k: v for k, v in r.items() if k not in drop} for r in rows_a] == \
               [{k: v for k, v in r.items() if k not in drop} for r in rows_b]
        assert (cluster_run / "final" / "model.pt").read_bytes() == (here / "final" / "model.pt").read_bytes()


def test_a_sweep_survives_a_killed_worker_node_with_every_iteration_once(
        scenario: tuple[Path, dict[str, Any]]) -> None:
    work, result = scenario
    assert result["sweep_rc"] == 0, result["sweep_err"]
    assert result["killed_trial"] is not None, "no trial ran on the worker node mid-way"
    assert 6 <= result["rows_at_kill"] < ITERATIONS
    nodes = result["nodes"]
    assert set(result["sweep_nodes"]) == {*nodes["head"], *nodes["workers"]}, result
    runs = sorted((work / "sweep" / "runs").iterdir())
    assert [r.name for r in runs] == ["t000-R2-matrpo-s0", "t001-R2-matrpo-s0", "t002-R2-matrpo-s0"]
    for run_dir in runs:
        assert (run_dir / "DONE").is_file(), run_dir
        assert _iterations(run_dir) == list(range(1, ITERATIONS + 1)), run_dir
    report = (work / "sweep" / "sweep.md").read_text()
    assert "3 finished" in report and (work / "sweep" / "sweep.png").is_file()


def test_a_sweep_whose_driver_was_killed_resumes_with_the_same_command(scenario: tuple[Path, dict[str, Any]]) -> None:
    work, result = scenario
    assert result["driver_killed_with_done"], "the driver was not killed mid-sweep"
    assert result["first_driver_rc"] == -9
    assert result["sweep_rc"] == 0 and "resuming the sweep" in result["sweep_err"], result["sweep_err"]
    for name in result["driver_killed_mid"]:  # the interrupted trial finished with each iteration once
        assert _iterations(work / "sweep" / "runs" / name) == list(range(1, ITERATIONS + 1))
