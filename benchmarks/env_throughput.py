"""Batched env throughput: agent-steps per second of ``BatchedMultiAgentEnv.step`` on one core.

For each environment and ``num_envs`` the script builds the batched env, resets it,
pre-generates uniform random actions in ``[-1, 1]`` (a pool of 64 steps cycled through,
so action generation is not timed), warms up, then times blocks of ``step`` calls of about
``--seconds`` each (autoreset on, so finished episodes restart inside the timed loop as
they would in training). Rates are per second of the process's CPU time, i.e. what one
core does, so other jobs on a shared machine count against it as little as possible; the
wall-clock rate is printed beside them (with the load average). The median block is
reported, with the best block and the speed-up over ``num_envs = 1`` of the same
environment (a baseline from the same run). BLAS/OpenMP threads are pinned to 1 before
numpy is imported.

With ``--against REV`` the script instead compares the working tree's env step with the
one at git revision ``REV`` (its ``simcore`` and ``robotnav`` are extracted to a temporary
directory under other package names), the two stepped in alternating blocks in one
process, so both see the same machine load; it prints both rates and their ratio.

    python benchmarks/env_throughput.py                      # the README table
    python benchmarks/env_throughput.py --envs R3 --num-envs 1024 --repeats 9
    python benchmarks/env_throughput.py --envs C2-fixed C3 C4 --num-envs 1 1024   # the N-car lane changes
    python benchmarks/env_throughput.py --against 416751d    # speed-up over a revision

Any env name of ``simcore.registry`` works (``--envs C4 R4``). The N-car variants, measured
2026-12-15 (``--envs C2-fixed C3 C4 --num-envs 1 1024 --repeats 5``, then ``--envs R3 R4
--num-envs 1024 --repeats 5``; the machine shared with a full-protocol timing run and
another engineer's jobs, load average 6.8-7.3 on 2 cores, so wall-clock rates were half the
per-CPU-second ones), agent-steps per CPU second at 1024 envs, median of 5 blocks:

======== ====== ============ ==========================================
env      agents agent-steps/s  note
======== ====== ============ ==========================================
C2-fixed 2      1,231,957    baseline of the same run
C3       3      1,287,230
C4       4      1,260,340    target >= 1,000,000 (issue 13): met
R3       3      1,402,075
R4       4      1,234,847
======== ====== ============ ==========================================
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402  (the thread settings must precede the numpy import)
import datetime  # noqa: E402
import importlib  # noqa: E402
import io  # noqa: E402
import platform  # noqa: E402
import re  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tarfile  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from simcore.registry import make_batched  # noqa: E402


@dataclass
class Result:
    env: str
    num_envs: int
    num_agents: int
    steps: int
    agent_steps_per_s: list[float]  # per CPU second
    wall_agent_steps_per_s: list[float]

    @property
    def median(self) -> float:
        return statistics.median(self.agent_steps_per_s)

    @property
    def best(self) -> float:
        return max(self.agent_steps_per_s)

    @property
    def wall_median(self) -> float:
        return statistics.median(self.wall_agent_steps_per_s)


def measure(name: str, num_envs: int, seconds: float, repeats: int, seed: int) -> Result:
    env = make_batched(name, num_envs, seed=seed)
    env.reset(seed=seed)
    n = env.num_agents
    pool = 64
    actions = np.random.default_rng(seed + 1).uniform(-1.0, 1.0, size=(pool, num_envs, n, 2))
    for t in range(20):  # warm-up: caches, buffers, first autoresets
        env.step(actions[t % pool])
    start = time.perf_counter()
    for t in range(20):
        env.step(actions[t % pool])
    per_step = (time.perf_counter() - start) / 20
    steps = max(10, int(seconds / per_step))
    rates, wall_rates = [], []
    for _ in range(repeats):
        start, cpu_start = time.perf_counter(), time.process_time()
        for t in range(steps):
            env.step(actions[t % pool])
        cpu, wall = time.process_time() - cpu_start, time.perf_counter() - start
        rates.append(steps * num_envs * n / cpu)
        wall_rates.append(steps * num_envs * n / wall)
    return Result(name, num_envs, n, steps, rates, wall_rates)


def load_revision(rev: str, into: Path) -> Any:
    """``robotnav`` of git revision ``rev`` (with its ``simcore``) imported as ``robotnav_rev``."""
    root = Path(__file__).resolve().parent.parent
    archive = subprocess.run(
        ["git", "-C", str(root), "archive", "--format=tar", rev, "simcore", "robotnav"],
        check=True, capture_output=True,
    ).stdout  # fmt: skip
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    for package in ("simcore", "robotnav"):
        (into / package).rename(into / f"{package}_rev")
    for source in into.rglob("*.py"):
        text = re.sub(r"\b(simcore|robotnav)\b(?=[.:\s\"])", r"\1_rev", source.read_text())
        source.write_text(text)
    sys.path.insert(0, str(into))
    return importlib.import_module("robotnav_rev")


def compare(name: str, num_envs: int, seconds: float, repeats: int, seed: int, old_package: Any) -> str:
    """One table row: old and new env stepped in alternating blocks, medians and ratio."""
    import robotnav

    envs = {
        "old": old_package.batched_env(name, num_envs, seed=seed),
        "new": robotnav.batched_env(name, num_envs, seed=seed),
    }
    n = envs["new"].num_agents
    actions = np.random.default_rng(seed + 1).uniform(-1.0, 1.0, size=(64, num_envs, n, 2))
    for env in envs.values():
        env.reset(seed=seed)
        for t in range(20):
            env.step(actions[t % 64])
    start = time.process_time()
    for t in range(20):
        envs["new"].step(actions[t % 64])
    steps = max(10, int(0.5 * seconds / ((time.process_time() - start) / 20)))
    rates: dict[str, list[float]] = {"old": [], "new": []}
    for _ in range(repeats):
        for key, env in envs.items():
            cpu_start = time.process_time()
            for t in range(steps):
                env.step(actions[t % 64])
            rates[key].append(steps * num_envs * n / (time.process_time() - cpu_start))
    old, new = statistics.median(rates["old"]), statistics.median(rates["new"])
    return f"| {name} | {num_envs} | {old:,.0f} | {new:,.0f} | {new / old:.2f}x |"


def table(results: list[Result]) -> str:
    base = {r.env: r.median for r in results if r.num_envs == 1}
    lines = [
        "| env | num_envs | agents | steps per block | env-steps/s | agent-steps/s (median) | best | wall clock |"
        " vs num_envs=1 |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        ratio = f"{r.median / base[r.env]:.0f}x" if r.env in base else "-"
        lines.append(
            f"| {r.env} | {r.num_envs} | {r.num_agents} | {r.steps} | {r.median / r.num_agents:,.0f} | "
            f"{r.median:,.0f} | {r.best:,.0f} | {r.wall_median:,.0f} | {ratio} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", default=["R2", "R3"], help="environment names (simcore.registry)")
    parser.add_argument("--num-envs", nargs="+", type=int, default=[1, 64, 1024, 8192])
    parser.add_argument("--seconds", type=float, default=1.0, help="length of one timed block")
    parser.add_argument("--repeats", type=int, default=5, help="timed blocks per measurement")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--against", metavar="REV", help="compare with the env step at this git revision")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    if not args.seconds > 0:
        parser.error(f"--seconds must be > 0, got {args.seconds}")
    if any(e < 1 for e in args.num_envs):
        parser.error(f"--num-envs values must be >= 1, got {args.num_envs}")
    if args.against:
        from robotnav.domain import DOMAIN as ROBOTS

        ROBOT_ENVS = ROBOTS.variants

        others = [e for e in args.envs if e not in ROBOT_ENVS]
        if others:
            parser.error(f"--against compares the robot envs {list(ROBOT_ENVS)} (it loads robotnav at REV); "
                         f"got {others}")
        with tempfile.TemporaryDirectory() as tmp:
            old_package = load_revision(args.against, Path(tmp))
            rows = [
                compare(name, num_envs, args.seconds, args.repeats, args.seed, old_package)
                for name in args.envs
                for num_envs in args.num_envs
            ]
        print(f"{datetime.date.today().isoformat()}, agent-steps per CPU second, one thread, alternating blocks\n")
        print(f"| env | num_envs | at {args.against} | working tree | speed-up |\n|---|---:|---:|---:|---:|")
        print("\n".join(rows))
        return 0
    results = []
    for name in args.envs:
        for num_envs in args.num_envs:
            result = measure(name, num_envs, args.seconds, args.repeats, args.seed)
            results.append(result)
            print(f"# {name} num_envs={num_envs}: {result.median:,.0f} agent-steps/s", file=sys.stderr, flush=True)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"{datetime.date.today().isoformat()}, numpy {np.__version__}, Python {platform.python_version()}, "
        f"{platform.processor() or platform.machine()}, one thread, rates per CPU second, "
        f"load average at the end {load:.2f}\n"
    )
    print(table(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
