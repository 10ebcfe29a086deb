"""The Ray pool's CPU counts and lost-task results, and that the default install never imports Ray."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from iamarl.distributed.pool import cpus_of, lost_result
from iamarl.reproduce import Protocol, TrainJob


def test_a_training_run_asks_for_two_cpus_with_the_critic_thread_else_one(tmp_path: Path) -> None:
    protocol = Protocol(envs=("R2",), algos=("matrpo",), seeds=1, overrides={"iterations": 1})
    with_critic, = protocol.jobs(tmp_path, critic_thread=True)
    without, = protocol.jobs(tmp_path, critic_thread=False)
    assert cpus_of(with_critic) == 2.0 and cpus_of(without) == 1.0
    two_threads = TrainJob("R2", "matrpo", 0, tmp_path, {"threads": 2, "critic_thread": True})
    assert cpus_of(two_threads) == 4.0
    assert cpus_of((0, [tmp_path], {"threads": 3})) == 3.0 and cpus_of("anything") == 1.0


def test_a_lost_training_task_is_a_failed_run_and_a_lost_evaluation_raises(tmp_path: Path) -> None:
    job = TrainJob("R2", "matrpo", 0, tmp_path, {})
    back, seconds, error = lost_result(job, RuntimeError("node died"), 3)
    assert back is job and seconds == 0.0 and "lost after 3 retries" in error and "node died" in error
    with pytest.raises(RuntimeError, match="node died"):
        lost_result((0, [tmp_path], {}), RuntimeError("node died"), 3)


def test_the_command_and_the_sweep_parser_do_not_import_ray() -> None:
    code = ("import sys, iamarl.cli, iamarl.reproduce, iamarl.sweep_cli, iamarl.distributed.sweepfile, "
            "iamarl.distributed.sweep_report, iamarl.distributed.address, iamarl.distributed.pool; "
            "iamarl.cli.build_parser(); print(sorted(m for m in sys.modules if m == 'ray' or m.startswith('ray.')))")
    root = Path(__file__).resolve().parents[3]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root,
                         env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"}).stdout.strip()
    assert out == "[]"
