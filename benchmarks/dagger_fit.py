"""The DAgger fit's minibatch cost: the whole policy against the MA actor alone, one and two threads.

``trainers.imitation`` stores each row as the MA actor's normalised inputs plus the frozen SA
module's mean, so a fit minibatch runs the MA actor alone. This script times one Adam step on
the squared error of the policy mean, on ``--rows`` random rows, with the model of a committed
run (default: the C2 teacher run of seed 1), three ways:

* ``whole policy``: the mean from raw observations (SA module and both normalisers each
  minibatch, what the fit did before), one thread;
* ``MA actor``: the mean from the stored inputs and SA mean, one thread;
* ``MA actor, 2 threads``: the same with two torch threads (a run with the critic thread).

The three alternate in blocks of ``--steps`` steps, ``--repeats`` times (every block starts from
the same weights); times are wall-clock milliseconds per minibatch (two threads use two cores),
median of the blocks, with the ratio to the whole policy. It also checks that the two means
agree bit for bit.

    .venv/bin/python benchmarks/dagger_fit.py              # docs/traffic.md, "The fit's cost"
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import torch
from _shared import load_average

from trainers.checkpoints import load_model_file
from trainers.models import ActorCritic
from trainers.runfolder import final_model_path
from trainers.threads import torch_threads


def _step_timer(model: ActorCritic, mean_of: Callable[[ActorCritic], torch.Tensor], target: torch.Tensor,
                steps: int, threads: int) -> float:
    """Milliseconds per Adam step of ``steps`` steps on a fresh copy of ``model``."""
    fresh = copy.deepcopy(model)
    optimizer = torch.optim.Adam(list(fresh.actor.parameters()), lr=1e-3)
    with torch_threads(threads):
        started = time.perf_counter()
        for _ in range(steps):
            loss = ((mean_of(fresh) - target) ** 2).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        return (time.perf_counter() - started) / steps * 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", default="results/traffic/runs/C2-iatrpo+teacher-s1", help="a finished IATRPO run")
    parser.add_argument("--rows", type=int, default=4096, help="rows per minibatch (the fit's default)")
    parser.add_argument("--steps", type=int, default=60, help="steps per block")
    parser.add_argument("--repeats", type=int, default=3, help="blocks per way")
    args = parser.parse_args()
    model, _ = load_model_file(final_model_path(Path(args.run)))
    if model.base is None:
        raise SystemExit(f"{args.run} is not an IATRPO stage-2 run (its model has no SA base)")
    n, d = model.spec.num_agents, model.spec.obs_dim
    generator = torch.Generator().manual_seed(0)
    obs = torch.randn(n, args.rows, d, generator=generator)
    target = torch.randn(n, args.rows, 2, generator=generator)
    with torch.no_grad():
        inputs = model.actor_inputs(obs)
        base_mean = model.base.framed_mean(obs)

    def whole(m: ActorCritic) -> torch.Tensor:
        return m.framed_mean(obs)

    def ma_only(m: ActorCritic) -> torch.Tensor:
        return m.head(inputs) + base_mean

    with torch.no_grad():
        same = torch.equal(whole(model), ma_only(model))
    ways = {"whole policy": (whole, 1), "MA actor": (ma_only, 1), "MA actor, 2 threads": (ma_only, 2)}
    times: dict[str, list[float]] = {name: [] for name in ways}
    print(f"load before: {load_average()}")
    for _ in range(args.repeats):
        for name, (mean_of, threads) in ways.items():
            times[name].append(_step_timer(model, mean_of, target, args.steps, threads))
    print(f"load after: {load_average()}")
    print(f"{args.run}: {args.rows} rows per minibatch, {args.repeats} blocks of {args.steps} steps; "
          f"means bit-identical: {same}")
    print("| way | ms per minibatch (median) | fastest block | speed-up |")
    print("|---|---:|---:|---:|")
    base = statistics.median(times["whole policy"])
    for name, values in times.items():
        median = statistics.median(values)
        print(f"| {name} | {median:.1f} | {min(values):.1f} | {base / median:.2f}x |")


if __name__ == "__main__":
    main()
