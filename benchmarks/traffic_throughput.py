"""Batched C2 with background traffic: env-steps per second on one core, against no traffic in the same run.

Configurations (all ``lanechange.batched_env("C2", num_envs, ...)``, autoreset on, uniform
random actions from a pre-generated pool of 64 steps):

* ``no traffic``: the default env (the baseline);
* ``medium, unobserved``: ``traffic="medium"`` (about 20 vehicles per env; the cars collide
  with the traffic but their others part holds the other car only, K = 1);
* ``medium, observed K=4 r=4``: ``observe_traffic=True, num_observed_others=4,
  observation_radius=4.0`` (the cars see their 4 nearest road users within 4 units);
* ``static 20 entities, observed K=4``: 20 scripted constant-velocity entities, the world's
  own entity cost (collisions and the pooled observation) without a traffic model;
* with ``--curvature K``, also ``medium, unobserved, curvature K``: the medium traffic on the
  course bent into an arc (the road frame's conversions, ``simcore/road_frame.py``).

The configurations are stepped in alternating blocks of about ``--seconds`` CPU seconds
each (so all see the same machine load), ``--repeats`` times; rates are env steps (one
step of one env, both cars) per second of the process's CPU time, median of the blocks,
with the ratio to the baseline of the same run. Threads are pinned to 1 before numpy loads.

    .venv/bin/python benchmarks/traffic_throughput.py                 # docs/traffic.md
    .venv/bin/python benchmarks/traffic_throughput.py --num-envs 256 --repeats 3
    .venv/bin/python benchmarks/traffic_throughput.py --curvature 0.08 --seconds 1 --repeats 3
    .venv/bin/python benchmarks/traffic_throughput.py --against 54bf1a4   # speed-up over a revision

With ``--against REV`` the script instead compares the working tree with git revision ``REV``
(extracted with ``git archive`` to a temporary directory): the traffic configurations
(``--configs``, default the medium ones), each timed in a fresh process per block
(``PYTHONPATH`` at one tree or the other; the block's env built, reset and warmed up 20
steps, then about ``--seconds`` CPU seconds of steps timed), the two trees alternating
block by block ``--repeats`` times, so both see the same load; it prints the median rates
and their ratio (with ``--curvature K`` also the medium traffic on the curved road). Only
``lanechange.batched_env`` is called in the worker, so any revision with batched traffic works.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402  (the thread settings must precede the numpy import)
import json  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

import lanechange  # noqa: E402
from simcore.batched_env import BatchedMultiAgentEnv  # noqa: E402
from simcore.entities import ConstantVelocityEntities  # noqa: E402


def static_entities(num_envs: int, seed: int) -> BatchedMultiAgentEnv:
    count = 20
    initial = np.zeros((count, 5))
    initial[:, 0] = np.linspace(-20.0, 20.0, count)
    initial[:, 1] = 0.5 + np.arange(count) % 4
    provider = ConstantVelocityEntities(initial, 0.64, 0.26, 0.1)
    scenario = lanechange.make_scenario("C2", num_observed_others=4)
    return BatchedMultiAgentEnv(scenario, num_envs, seed=seed, entities=provider)


TRAFFIC_KWARGS: dict[str, dict[str, Any]] = {
    "no traffic": {},
    "medium, unobserved": {"traffic": "medium"},
    "medium, observed K=4 r=4": {"traffic": "medium", "observe_traffic": True, "num_observed_others": 4,
                                 "observation_radius": 4.0},
}
"""The C2 configurations (``lanechange.batched_env("C2", ...)`` keyword arguments); ``--against`` compares these."""

CONFIGS: dict[str, Callable[[int, int], Any]] = {
    **{name: (lambda e, s, kwargs=kwargs: lanechange.batched_env("C2", e, seed=s, **kwargs))
       for name, kwargs in TRAFFIC_KWARGS.items()},
    "static 20 entities, observed K=4": static_entities,
}  # fmt: skip


_WORKER = """
import os, sys, time
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[var] = "1"
import json
import numpy as np
import lanechange
kwargs, e, seconds, seed = json.loads(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
env = lanechange.batched_env("C2", e, seed=seed, **kwargs)
env.reset()
actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (64, e, 2, 2))
for k in range(20):
    env.step(actions[k % 64])
start, k = time.process_time(), 0
while time.process_time() - start < seconds:
    env.step(actions[k % 64])
    k += 1
print(k * e / (time.process_time() - start))
"""


def _block_rate(root: Path, kwargs: dict[str, Any], num_envs: int, seconds: float, seed: int) -> float:
    """One timed block of the C2 env with ``kwargs`` in a fresh process importing the tree at ``root``."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    done = subprocess.run(
        [sys.executable, "-c", _WORKER, json.dumps(kwargs), str(num_envs), str(seconds), str(seed)],
        capture_output=True, text=True, env=env, cwd=root, check=True,
    )  # fmt: skip
    return float(done.stdout.strip().splitlines()[-1])


def compare_against(
    rev: str, configs: dict[str, dict[str, Any]], num_envs: int, seconds: float, repeats: int, seed: int
) -> None:
    """Print the median env-steps/s of each configuration (name: ``batched_env`` keyword
    arguments) at ``rev`` and in the working tree, and the ratio."""
    here = Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "archive", rev], cwd=here, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        trees = {rev: Path(tmp), "working tree": here}
        for root in trees.values():  # compile and cache each tree's kernels before timing
            _block_rate(root, next(iter(configs.values())), 8, 0.01, seed)
        rates: dict[tuple[str, str], list[float]] = {}
        for _ in range(repeats):
            for name, kwargs in configs.items():
                for label, root in trees.items():
                    rate = _block_rate(root, kwargs, num_envs, seconds, seed)
                    rates.setdefault((name, label), []).append(rate)
    print(f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    print(f"num_envs = {num_envs}, {repeats} alternating blocks of ~{seconds:g} CPU s each (one process per "
          "block), env-steps per CPU second, median")  # fmt: skip
    print(f"| configuration | at {rev} | working tree | speed-up |\n|---|---:|---:|---:|")
    for name in configs:
        old, new = (statistics.median(rates[name, label]) for label in trees)
        print(f"| {name} | {old:,.0f} | {new:,.0f} | {new / old:.2f}x |")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--curvature", type=float, default=0.0, help="also the medium traffic on a curved road")
    parser.add_argument("--against", metavar="REV", help="compare the working tree with this git revision")
    parser.add_argument("--configs", nargs="+", choices=list(TRAFFIC_KWARGS),
                        default=["medium, unobserved", "medium, observed K=4 r=4"],
                        help="the configurations --against compares")  # fmt: skip
    args = parser.parse_args(argv)
    curved = f"medium, unobserved, curvature {args.curvature:g}"
    curved_kwargs = {"traffic": "medium", "curvature": args.curvature}
    if args.against:
        configs = {name: TRAFFIC_KWARGS[name] for name in args.configs}
        if args.curvature:
            configs[curved] = curved_kwargs
        compare_against(args.against, configs, args.num_envs, args.seconds, args.repeats, args.seed)
        return
    e = args.num_envs
    envs = {name: build(e, args.seed) for name, build in CONFIGS.items()}
    if args.curvature:
        envs[curved] = lanechange.batched_env("C2", e, seed=args.seed, **curved_kwargs)
    actions = np.random.default_rng(args.seed).uniform(-1.0, 1.0, (64, e, 2, 2))
    steps = {}
    for name, env in envs.items():
        env.reset()
        start = time.process_time()
        for k in range(20):
            env.step(actions[k % 64])
        steps[name] = max(5, int(args.seconds / ((time.process_time() - start) / 20)))
    rates: dict[str, list[float]] = {name: [] for name in envs}
    vehicles: dict[str, list[float]] = {name: [] for name in envs}
    for _ in range(args.repeats):
        for name, env in envs.items():
            start = time.process_time()
            for k in range(steps[name]):
                env.step(actions[k % 64])
            rates[name].append(steps[name] * e / (time.process_time() - start))
            vehicles[name].append(float(env.entities.mask.sum()) / e)
    print(f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    print(f"num_envs = {e}, {args.repeats} blocks of ~{args.seconds:g} CPU s each, env-steps per CPU second")
    base = statistics.median(rates["no traffic"])
    print("| configuration | vehicles per env | env-steps/s (median) | best | ratio to no traffic |")
    print("|---|---|---|---|---|")
    for name in envs:
        median = statistics.median(rates[name])
        print(f"| {name} | {statistics.mean(vehicles[name]):.1f} | {median:,.0f} | {max(rates[name]):,.0f} "
              f"| {median / base:.3f} |")  # fmt: skip


if __name__ == "__main__":
    main()
