"""Evaluation speed: the vectorised Fréchet wavefront against plain dynamic programmes, and rollouts.

Run: ``nice .venv/bin/python benchmarks/evaluation_speed.py [--run RUN_DIR]``

1. Discrete Fréchet distance of 2-D curve pairs, three ways, on the same random curves:
   the textbook recursive memoised definition (what common packages do), the textbook
   iterative row-by-row DP in plain Python, and :func:`evaluation.frechet.
   frechet_distance_batch` (anti-diagonal wavefront, numpy, batched). The recursive one is
   also tried on 2,000-point curves, where it exceeds Python's recursion limit.
2. Evaluation rollouts (:func:`evaluation.rollout.run_episodes`): episodes per
   second with the final policies of ``--run`` (a trained run folder), or with a stand-in
   MLP of the same size if none is given, one torch thread.
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
from pathlib import Path

import numpy as np

from evaluation.frechet import frechet_distance_batch


def recursive(p: np.ndarray, q: np.ndarray) -> float:
    """The recursive memoised definition (Eiter and Mannila), as the common packages write it."""

    @functools.cache
    def c(i: int, j: int) -> float:
        d = float(np.hypot(*(p[i] - q[j])))
        if i == 0 and j == 0:
            return d
        if i == 0:
            return max(c(0, j - 1), d)
        if j == 0:
            return max(c(i - 1, 0), d)
        return max(min(c(i - 1, j), c(i - 1, j - 1), c(i, j - 1)), d)

    return c(len(p) - 1, len(q) - 1)


def rowwise(p: np.ndarray, q: np.ndarray) -> float:
    """Iterative row-by-row DP, plain Python loops over the cells."""
    n, m = len(p), len(q)
    dist = np.hypot(p[:, None, 0] - q[None, :, 0], p[:, None, 1] - q[None, :, 1]).tolist()
    prev = [0.0] * m
    for i in range(n):
        row = [0.0] * m
        for j in range(m):
            d = dist[i][j]
            if i == 0:
                row[j] = d if j == 0 else max(row[j - 1], d)
            elif j == 0:
                row[j] = max(prev[0], d)
            else:
                row[j] = max(min(prev[j], prev[j - 1], row[j - 1]), d)
        prev = row
    return prev[-1]


def timed(fn, *args) -> tuple[float, object]:  # type: ignore[no-untyped-def]
    tic = time.process_time()
    out = fn(*args)
    return time.process_time() - tic, out


def frechet_section(pairs: int, points: int) -> None:
    rng = np.random.default_rng(0)
    p = rng.normal(size=(pairs, points, 2)).cumsum(axis=1) * 0.05
    q = rng.normal(size=(pairs, points, 2)).cumsum(axis=1) * 0.05
    t_batch, batch = timed(frechet_distance_batch, p, q)
    k = min(pairs, 20)
    t_row, row = timed(lambda: [rowwise(p[b], q[b]) for b in range(k)])
    t_rec, rec = timed(lambda: [recursive(p[b], q[b]) for b in range(k)])
    assert np.allclose(batch[:k], row) and np.allclose(row, rec)
    per = {"wavefront (batched numpy)": t_batch / pairs, "row-wise DP (plain Python)": t_row / k,
           "recursive memoised (plain Python)": t_rec / k}
    print(f"\nFréchet, {points} x {points} points, CPU ms per pair ({pairs} pairs batched; {k} for the others)")
    print("| method | ms per pair | vs wavefront |\n|---|---|---|")
    for name, sec in per.items():
        print(f"| {name} | {1000 * sec:.3f} | {sec / per['wavefront (batched numpy)']:.1f}x |")


def long_curves() -> None:
    t = np.linspace(0, 2 * np.pi, 2000)
    p, q = np.stack([np.cos(t), np.sin(t)], 1), 1.5 * np.stack([np.cos(t), np.sin(t)], 1)
    sec, d = timed(frechet_distance_batch, p[None], q[None])
    print(f"\n2,000 x 2,000 points: wavefront {1000 * sec:.0f} ms CPU, distance {d[0]:.6f} (exact 0.5)")
    try:
        recursive(p, q)
        print("recursive: finished (recursion limit raised?)")
    except RecursionError:
        print(f"recursive: RecursionError (Python's limit is {sys.getrecursionlimit()})")


def rollout_section(run_dir: Path | None, episodes: int) -> None:
    import torch

    from evaluation.rollout import run_episodes
    from simcore.registry import make_scenario

    torch.set_num_threads(1)
    if run_dir is not None:
        from trainers.policy import load_run

        run = load_run(run_dir)
        env_name, config, policies = run.env_name, run.env_config, run.policies
        label = f"final policies of {run_dir}"
    else:
        env_name, config = "R2", {}
        net = torch.nn.Sequential(torch.nn.Linear(17, 128), torch.nn.ReLU(), torch.nn.Linear(128, 128),
                                  torch.nn.ReLU(), torch.nn.Linear(128, 2))

        class Stand:
            algo, agent_name = "matrpo", "x"

            def act(self, obs: np.ndarray, **_: bool) -> np.ndarray:
                with torch.no_grad():
                    return torch.tanh(net(torch.as_tensor(obs, dtype=torch.float32))).numpy().astype(np.float64)

        policies = [Stand(), Stand()]
        label = "a stand-in 2 x 128 MLP per agent"
    scenario = make_scenario(env_name, **config)
    tic, wall = time.process_time(), time.perf_counter()
    rollout = run_episodes(scenario, policies, episodes, seed=0)
    cpu, wall = time.process_time() - tic, time.perf_counter() - wall
    steps = int(np.asarray(rollout.outcomes.episode_length).sum())
    print(f"\nrollouts on {env_name} with {label}: {episodes} episodes, {steps} env steps (summed episode "
          f"lengths) in {cpu:.2f} s CPU ({wall:.2f} s wall): {episodes / cpu:.0f} episodes/s, "
          f"{steps / cpu:,.0f} env steps/s per core")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", type=Path, default=None, help="trained run folder for the rollout timing")
    parser.add_argument("--episodes", type=int, default=1000)
    args = parser.parse_args()
    frechet_section(pairs=1000, points=150)
    long_curves()
    rollout_section(args.run, args.episodes)


if __name__ == "__main__":
    main()
