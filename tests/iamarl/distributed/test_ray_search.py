"""``iamarl sweep`` with Optuna and ASHA on a local Ray instance (in a network namespace of its own:
only ``lo``, so the instance talks over 127.0.0.1). Skipped without Ray, Optuna, ``unshare`` or root.
About a minute."""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("ray.tune")
pytest.importorskip("optuna")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("unshare") is None or shutil.which("ip") is None, reason="needs unshare and ip"),
    pytest.mark.skipif(os.geteuid() != 0, reason="needs root for a network namespace of its own"),
]

ROOT = Path(__file__).resolve().parents[3]
ITERATIONS = 12
SWEEP = f"""
[sweep]
name = "search"
envs = ["R2"]
algos = ["matrpo"]
search = "optuna"
samples = 4
seed = 3
scheduler = "asha"
objective = "entropy"
mode = "min"
[sweep.asha]
grace_period = 3
reduction_factor = 2
[fixed]
iterations = {ITERATIONS}
num_envs = 8
rollout_steps = 16
hidden = [8]
tensorboard = false
critic_thread = false
[random]
max_kl = {{low = 0.001, high = 0.1, log = true}}
vf_iters = {{low = 1, high = 3}}
"""


def test_optuna_draws_the_trials_and_asha_stops_some_early(tmp_path: Path) -> None:
    (tmp_path / "search.toml").write_text(SWEEP)
    out = tmp_path / "out"
    script = f"ip link set lo up && exec {sys.executable} -m iamarl sweep {tmp_path / 'search.toml'} --out {out}"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "RAY_AUTH_MODE": "disabled", "RAY_USAGE_STATS_ENABLED": "0"}
    # a bound against a hang: the sweep ends in about a minute on an idle machine, minutes beside training runs
    proc = subprocess.run(["unshare", "--net", "--pid", "--fork", "--kill-child", "--mount-proc", "sh", "-c", script],
                          capture_output=True, text=True, timeout=480, env=env, check=False)
    assert proc.returncode == 0, proc.stderr[-4000:]
    runs = sorted((out / "runs").iterdir())
    assert len(runs) == 4 and all(r.name.startswith("o") for r in runs)
    with (out / "sweep.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 and len({(r["max_kl"], r["vf_iters"]) for r in rows}) == 4  # four distinct draws
    assert all(0.001 <= float(r["max_kl"]) <= 0.1 and r["vf_iters"] in ("1", "2", "3") for r in rows)
    iterations = {r["trial"]: int(r["iterations"]) for r in rows}
    status = {r["trial"]: r["status"] for r in rows}
    assert "finished" in status.values(), status  # the best runs to its end and is DONE
    assert any(n < ITERATIONS for n in iterations.values()), iterations  # ASHA stopped at least one at a rung
    for r in rows:
        expected = ITERATIONS if r["status"] == "finished" else int(r["iterations"])
        with (out / "runs" / r["trial"] / "metrics.csv").open() as f:
            assert [int(x["iteration"]) for x in csv.DictReader(f)] == list(range(1, expected + 1))
    assert float(rows[0]["entropy"]) == min(float(r["entropy"]) for r in rows)  # the report ranks best first
