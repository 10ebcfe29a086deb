"""Instructions per env step (valgrind callgrind), the working tree against a git revision.

Wall and CPU time on a shared machine drift by several per cent between runs (this
project's ``env_throughput.py --against HEAD``, identical code on both sides, reads
0.97x-1.02x), too much to see a change of one per cent. Instruction counts are
deterministic for the same binary, inputs and environment, whatever else runs: callgrind
counts what one process executes (numpy's C loops, the interpreter, and for the SUMO host
libsumo's C++ too). Instructions are not time (cache misses and SIMD width differ), so
read this beside the timing benchmarks, not instead of them.

For each side (``--against REV``: its ``simcore``, ``lanechange``, ``robotnav`` and
``sumo_scenarios`` extracted with ``git archive`` to a temporary folder and put first on
``PYTHONPATH``; ``HEAD`` means the working tree) the script runs a small driver twice
under callgrind, with ``--steps A`` and ``--steps B`` steps after the same set-up, and
reports ``(count(B) - count(A)) / (B - A)``: the instructions of one step, set-up, imports
and first-call costs cancelled.

Workloads: ``R2``, ``R3``, ``C2`` (the batched env at ``--num-envs``, random actions,
autoreset) and ``sumo`` (the SUMO host, C2 at medium traffic, the throughput
benchmark's actions, resets included).

    python benchmarks/step_instructions.py --against 446c31d --workloads R2 R3 sumo
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tarfile
import tempfile
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("simcore", "lanechange", "robotnav", "sumo_scenarios")

DRIVER = textwrap.dedent(
    """
    import os, sys
    os.environ["OMP_NUM_THREADS"] = "1"
    import numpy as np
    workload, steps, num_envs = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    if workload == "sumo":
        import sumo_scenarios
        env = sumo_scenarios.parallel_env("C2", traffic="medium")
        rng = np.random.default_rng(0)
        pool = np.stack([rng.uniform(0.1, 0.5, 4096), rng.uniform(-0.3, 0.3, 4096)], axis=-1)
        env.reset(seed=1)
        for k in range(steps):
            env.step({a: pool[k % 4096] for a in env.agents})
            if not env.agents:
                env.reset(seed=k)
        env.close()
    else:
        from simcore.registry import make_batched
        env = make_batched(workload, num_envs, seed=0)
        env.reset()
        actions = np.random.default_rng(0).uniform(-1, 1, (64, num_envs, env.num_agents, 2))
        for i in range(steps):
            env.step(actions[i % 64])
    """
)


def extract(revision: str, into: Path) -> Path:
    """The packages of ``revision`` in ``into`` (a folder to put first on ``PYTHONPATH``)."""
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", "--format=tar", revision, *PACKAGES], capture_output=True, check=True
    ).stdout
    import io

    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    return into


def count(path: Path, driver: Path, workload: str, steps: int, num_envs: int) -> int:
    env = {**os.environ, "PYTHONPATH": f"{path}{os.pathsep}{ROOT}", "PYTHONHASHSEED": "0"}
    result = subprocess.run(
        ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", sys.executable, str(driver),
         workload, str(steps), str(num_envs)],
        capture_output=True, text=True, env=env, cwd=tempfile.gettempdir(),
    )  # fmt: skip
    found = re.search(r"Collected : (\d+)", result.stderr)
    if result.returncode != 0 or found is None:
        raise RuntimeError(f"callgrind run failed ({workload}, {steps} steps):\n{result.stderr[-2000:]}")
    return int(found.group(1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--against", required=True, help="git revision to compare with (HEAD: the working tree)")
    parser.add_argument("--workloads", nargs="+", default=["R2", "R3"], choices=["R2", "R3", "C2", "sumo"])
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--steps", type=int, nargs=2, default=(100, 300), metavar=("A", "B"))
    args = parser.parse_args()
    a, b = args.steps
    if not 0 <= a < b:
        raise SystemExit(f"--steps A B needs 0 <= A < B, got {a} {b}")
    with tempfile.TemporaryDirectory() as tmp:
        driver = Path(tmp) / "driver.py"
        driver.write_text(DRIVER)
        old = extract(args.against, Path(tmp) / "old") if args.against != "HEAD" else ROOT
        print(f"| workload | instructions per step at {args.against} | working tree | ratio (old / new) |")
        print("|---|---:|---:|---:|")
        for workload in args.workloads:
            per_step = []
            for side in (old, ROOT):
                counts = [count(side, driver, workload, steps, args.num_envs) for steps in (a, b)]
                per_step.append((counts[1] - counts[0]) / (b - a))
            print(f"| {workload} | {per_step[0]:,.0f} | {per_step[1]:,.0f} | {per_step[0] / per_step[1]:.3f} |")


if __name__ == "__main__":
    main()
