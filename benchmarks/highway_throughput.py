"""Throughput of the lane change: the highway-env host against stock highway-env, and the batched twin.

Measures, in one run and on one core (thread pools pinned to 1):

1. policy steps/s of ``lanechange/C2-v0`` (the highway-env host, two kernel-driven cars,
   array observations) against highway-env's stock ``highway-fast-v0`` configured the
   same way: two controlled vehicles, no traffic (``vehicles_count`` 0), continuous
   multi-agent actions (``MultiAgentAction`` of ``ContinuousAction``) and its
   ``Kinematics`` observation (``MultiAgentObservation``). Both are made with
   ``gymnasium.make``, fed the same random actions and reset when an episode ends; the
   two are timed in alternating rounds so that load from other processes hits both, and
   the best round of each is kept. Target: the C2 host at least 15 times faster.
2. agent-steps/s of the batched twin (``lanechange.batched_env("C2", num_envs)``, with
   autoreset) at 1024 and 8192 envs. Target: at least 1,000,000 agent-steps/s.

Rates are given per second of the process's CPU time (``time.process_time``: what one
core does, robust to other processes sharing the machine) and, in brackets, per second of
wall-clock time.

Run: ``nice .venv/bin/python benchmarks/highway_throughput.py`` (``--seconds`` per round,
``--rounds``, ``--json PATH`` to save the numbers).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402

import lanechange  # noqa: E402

HOST_TARGET_RATIO = 15.0
TWIN_TARGET = 1_000_000.0
STOCK_CONFIG: dict[str, Any] = {
    "controlled_vehicles": 2,
    "vehicles_count": 0,
    "action": {"type": "MultiAgentAction", "action_config": {"type": "ContinuousAction"}},
    "observation": {"type": "MultiAgentObservation", "observation_config": {"type": "Kinematics"}},
}


def make_host() -> gymnasium.Env:
    return gymnasium.make("lanechange/C2-v0")


def make_stock() -> gymnasium.Env:
    import highway_env  # noqa: F401  (registers highway-fast-v0)

    return gymnasium.make("highway-fast-v0", config=STOCK_CONFIG)


Rate = tuple[float, float]  # (per CPU second, per wall-clock second)


class Timer:
    """CPU and wall-clock time since construction."""

    def __init__(self) -> None:
        self.cpu, self.wall = time.process_time(), time.perf_counter()

    def elapsed(self) -> tuple[float, float]:
        return time.process_time() - self.cpu, time.perf_counter() - self.wall


def time_env(env: gymnasium.Env, actions: np.ndarray, seconds: float) -> Rate:
    """Policy steps/s over about ``seconds`` of CPU time (resets on episode end included)."""
    pool = [tuple(a) for a in actions]
    steps = 0
    timer = Timer()
    while True:
        for action in pool:
            _, _, terminated, truncated, _ = env.step(action)
            steps += 1
            if terminated or truncated:
                env.reset()
        cpu, wall = timer.elapsed()
        if cpu >= seconds:
            return steps / cpu, steps / wall


def time_twin(num_envs: int, seconds: float) -> Rate:
    """Agent-steps/s of the batched twin (random actions from a preallocated pool)."""
    env = lanechange.batched_env("C2", num_envs, seed=0)
    env.reset()
    pool = np.random.default_rng(0).uniform(-1.0, 1.0, size=(8, num_envs, env.num_agents, 2))
    for a in pool[:2]:
        env.step(a)  # warm-up
    steps = 0
    timer = Timer()
    while True:
        for a in pool:
            env.step(a)
        steps += len(pool)
        cpu, wall = timer.elapsed()
        if cpu >= seconds:
            per_step = num_envs * env.num_agents
            return steps * per_step / cpu, steps * per_step / wall


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="CPU seconds of one timed round")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds per env")
    parser.add_argument("--num-envs", type=int, nargs="+", default=[1024, 8192], help="batched twin sizes")
    parser.add_argument("--json", type=Path, default=None, help="write the results here (atomically)")
    args = parser.parse_args(argv)

    actions = np.random.default_rng(0).uniform(-1.0, 1.0, size=(64, 2, 2)).astype(np.float32)
    envs = {"lanechange/C2-v0 (highway-env host)": make_host(), "highway-fast-v0 (2 cars, no traffic)": make_stock()}
    for env in envs.values():
        env.reset(seed=0)
        time_env(env, actions[:8], 0.0)  # warm-up (first step runs gymnasium's passive checker)
    best: dict[str, Rate] = dict.fromkeys(envs, (0.0, 0.0))
    for _ in range(args.rounds):
        for name, env in envs.items():
            rate = time_env(env, actions, args.seconds)
            best[name] = max(best[name], rate)
    host_name, stock_name = envs
    ratio = best[host_name][0] / best[stock_name][0]
    wall_ratio = best[host_name][1] / best[stock_name][1]

    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.processor() or platform.machine()}")
    print(f"best of {args.rounds} alternating rounds of {args.seconds:.1f} CPU s, thread pools at 1")
    for name, (cpu, wall) in best.items():
        print(f"  {name:42s} {cpu:10.1f} steps/s  [wall {wall:8.1f}]")
    verdict = "meets" if ratio >= HOST_TARGET_RATIO else "MISSES"
    target = f"{HOST_TARGET_RATIO:.0f}x"
    print(f"  ratio host / stock: {ratio:.1f}x [wall {wall_ratio:.1f}x] ({verdict} the {target} target)")

    twin: dict[int, Rate] = {}
    for num_envs in args.num_envs:
        twin[num_envs] = time_twin(num_envs, args.seconds)
        cpu, wall = twin[num_envs]
        verdict = "meets" if cpu >= TWIN_TARGET else "MISSES"
        print(
            f"  batched twin C2, num_envs {num_envs:5d}: {cpu:12,.0f} agent-steps/s  [wall {wall:12,.0f}] "
            f"({verdict} the 1M target)"
        )

    if args.json is not None:
        result = {
            "host_steps_per_s": best[host_name],
            "stock_steps_per_s": best[stock_name],
            "ratio": ratio,
            "wall_ratio": wall_ratio,
            "twin_agent_steps_per_s": {str(k): v for k, v in twin.items()},
            "units": "(per CPU second, per wall-clock second)",
            "seconds": args.seconds,
            "rounds": args.rounds,
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=args.json.parent, delete=False, suffix=".tmp") as f:
            json.dump(result, f, indent=2)
        os.replace(f.name, args.json)
    for env in envs.values():
        env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
