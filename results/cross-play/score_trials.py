"""Score C2-fixed partner-robust runs for the trials of results/cross-play/README.md.

For each run folder given: its self-play success, its success with the nine partners of
population A (``trainers/configs/C2-fixed-partners-iatrpo.toml``, both slots: 18 teams) and
with the held-out IATRPO seeds 3 and 4 (both slots: 4 teams), each team on the same seeded
episodes (:func:`evaluation.rollout.run_episodes`, evaluation seed 0). A quick look for
trials, written by hand because the cross-play matrix of the same runs (``iamarl evaluate
--cross-play``) plays every pair of the partners too, 6x the episodes.

    python results/cross-play/score_trials.py 200 results/cross-play/trials/*
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from evaluation.cross_play import team
from evaluation.protocols import scenario_of
from evaluation.rollout import run_episodes
from trainers.api import partners_config_file
from trainers.config import build_config, load_toml
from trainers.policy import load_run

HELD_OUT = ("results/paper-reproduction/runs/C2-fixed-iatrpo-s3", "results/paper-reproduction/runs/C2-fixed-iatrpo-s4")


def with_partners(path: str, partners: Sequence[str], episodes: int) -> float:
    """Mean success (%) of run ``path`` with each partner run, in both slots."""
    learner = load_run(path)
    scenario = scenario_of(learner)
    success = []
    for partner_dir in partners:
        partner = load_run(partner_dir)
        for policies in (team(learner, partner), team(partner, learner)):
            success.append(run_episodes(scenario, policies, episodes, seed=0).outcomes.success.mean())
    return 100.0 * float(np.mean(success))


def main(argv: list[str]) -> None:
    episodes, runs = int(argv[0]), argv[1:]
    population = build_config(load_toml(partners_config_file("C2-fixed", "iatrpo"))).stage2_partners
    print("| run | self-play | training partners (18 teams) | held-out IATRPO s3, s4 (4 teams) |")
    print("|---|---|---|---|")
    for path in runs:
        run = load_run(path)
        own = 100.0 * float(run_episodes(scenario_of(run), run.policies, episodes, seed=0).outcomes.success.mean())
        print(f"| {Path(path).name} | {own:.2f} | {with_partners(path, population, episodes):.2f} | "
              f"{with_partners(path, HELD_OUT, episodes):.2f} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
