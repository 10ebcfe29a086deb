"""Batched env throughput: agent-steps per second of ``BatchedMultiAgentEnv.step`` on one core.

For each environment and ``num_envs`` the script builds the batched env, resets it,
pre-generates uniform random actions in ``[-1, 1]`` (a pool of 64 steps cycled through,
so action generation is not timed), warms up, then times blocks of ``step`` calls of about
``--seconds`` each (autoreset on, so finished episodes restart inside the timed loop as
they would in training). The median block is reported, with the best block and the
speed-up over ``num_envs = 1`` of the same environment (a baseline from the same run).
BLAS/OpenMP threads are pinned to 1 before numpy is imported, so the numbers are for one
core. On a shared machine the load average is printed with the table: other processes
lower the numbers.

    python benchmarks/env_throughput.py                      # the README table
    python benchmarks/env_throughput.py --envs R3 --num-envs 1024 --repeats 9
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402  (the thread settings must precede the numpy import)
import datetime  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402

import numpy as np  # noqa: E402

from simcore.registry import make_batched  # noqa: E402


@dataclass
class Result:
    env: str
    num_envs: int
    num_agents: int
    steps: int
    agent_steps_per_s: list[float]

    @property
    def median(self) -> float:
        return statistics.median(self.agent_steps_per_s)

    @property
    def best(self) -> float:
        return max(self.agent_steps_per_s)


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
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        for t in range(steps):
            env.step(actions[t % pool])
        elapsed = time.perf_counter() - start
        rates.append(steps * num_envs * n / elapsed)
    return Result(name, num_envs, n, steps, rates)


def table(results: list[Result]) -> str:
    base = {r.env: r.median for r in results if r.num_envs == 1}
    lines = [
        "| env | num_envs | agents | steps per block | env-steps/s | agent-steps/s (median) | best | vs num_envs=1 |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        ratio = f"{r.median / base[r.env]:.0f}x" if r.env in base else "-"
        lines.append(
            f"| {r.env} | {r.num_envs} | {r.num_agents} | {r.steps} | {r.median / r.num_agents:,.0f} | "
            f"{r.median:,.0f} | {r.best:,.0f} | {ratio} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", default=["R2", "R3"], help="environment names (simcore.registry)")
    parser.add_argument("--num-envs", nargs="+", type=int, default=[1, 64, 1024, 8192])
    parser.add_argument("--seconds", type=float, default=1.0, help="length of one timed block")
    parser.add_argument("--repeats", type=int, default=5, help="timed blocks per measurement")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    if not args.seconds > 0:
        parser.error(f"--seconds must be > 0, got {args.seconds}")
    if any(e < 1 for e in args.num_envs):
        parser.error(f"--num-envs values must be >= 1, got {args.num_envs}")
    results = []
    for name in args.envs:
        for num_envs in args.num_envs:
            result = measure(name, num_envs, args.seconds, args.repeats, args.seed)
            results.append(result)
            print(f"# {name} num_envs={num_envs}: {result.median:,.0f} agent-steps/s", file=sys.stderr, flush=True)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"{datetime.date.today().isoformat()}, numpy {np.__version__}, Python {platform.python_version()}, "
        f"{platform.processor() or platform.machine()}, one thread, load average at the end {load:.2f}\n"
    )
    print(table(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
