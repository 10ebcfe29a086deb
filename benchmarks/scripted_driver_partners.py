"""The scripted gap-acceptance driver beside learned partners: is the rule itself partner-robust?

Issue 14 asks for agents that work with partners they never trained with. One idea is to
imitate a scripted rule (:mod:`trainers.imitation`) so that every seed shares its convention.
That helps with other seeds of the same rule only, unless the rule itself copes with partners
that follow their own convention. This script measures that: on the empty road of a run's
scenario (C2-fixed, C2), the :class:`lanechange.gap_acceptance.GapAcceptanceDriver` drives one
slot and the run's deterministic policy the other, one episode per env (env seed 0, no
autoreset), both slots in turn. It prints one markdown row per run: success and car-car
collisions with the driver as the bottom car and as the top car, and the driver with itself.

    .venv/bin/python benchmarks/scripted_driver_partners.py results/cross-play/fresh/runs/C2-fixed-iatrpo-s*-r2 \\
        results/paper-reproduction/runs/C2-fixed-iatrpo-s3 results/paper-reproduction/runs/C2-fixed-iatrpo-s4

Written here because the evaluation's rollout (``evaluation.rollout``) plays policies that see
observations only, while the driver reads the world's true states.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from evaluation.protocols import scenario_of
from lanechange.gap_acceptance import GapAcceptanceDriver
from simcore.batched_env import BatchedMultiAgentEnv
from trainers.policy import LoadedRun, load_run


def play(run: LoadedRun, driver_slot: int | None, episodes: int, late_slope: float = 0.0) -> tuple[float, float]:
    """(success, car-car collision) shares of ``episodes`` empty-road episodes with the driver in
    ``driver_slot`` and the run's policies in the others (None: the driver in every slot)."""
    env = BatchedMultiAgentEnv(scenario_of(run, traffic="none"), episodes, seed=0, autoreset=False)
    obs, _ = env.reset(seed=0)
    driver = GapAcceptanceDriver(env, late_slope=late_slope)
    learned = [i for i in range(env.num_agents) if driver_slot is not None and i != driver_slot]
    for _ in range(env.scenario.max_steps):
        actions = driver.act()
        for i in learned:
            actions[:, i] = np.where(env.active[:, i, None], run.policies[i].act(obs[:, i]), 0.0)
        obs, _, _, _, _ = env.step(actions)
        if not env.active.any():
            break
    return float(env.reached.all(axis=1).mean()), float(env.broken_agent.any(axis=1).mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="finished runs of one two-car lane-change env")
    parser.add_argument("--episodes", type=int, default=500, help="episodes per run and slot")
    parser.add_argument("--late-slope", type=float, default=0.0, help="the driver's late_slope (0: its default)")
    args = parser.parse_args()
    runs = [load_run(path) for path in args.runs]
    if any(len(run.policies) != 2 for run in runs):
        raise SystemExit("scripted_driver_partners.py pairs the driver with two-car runs (C2-fixed, C2) only")
    alone, alone_cc = play(runs[0], None, args.episodes, args.late_slope)
    print(f"{runs[0].env_name}, empty road, {args.episodes} episodes per cell, env seed 0; "
          f"the driver with itself: {100 * alone:.1f} % (car-car collisions {100 * alone_cc:.1f} %)\n")
    print("| partner run | driver bottom, partner top | car-car collisions | driver top, partner bottom "
          "| car-car collisions |")
    print("|---|---|---|---|---|")
    for path, run in zip(args.runs, runs, strict=True):
        bottom, bottom_cc = play(run, 0, args.episodes, args.late_slope)
        top, top_cc = play(run, 1, args.episodes, args.late_slope)
        print(f"| {path.name} | {100 * bottom:.1f} % | {100 * bottom_cc:.1f} % | {100 * top:.1f} % "
              f"| {100 * top_cc:.1f} % |", flush=True)


if __name__ == "__main__":
    main()
