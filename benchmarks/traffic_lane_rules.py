"""One run's success and collisions in batched traffic under both ``traffic.learned_car_lanes`` rules.

The same policies, episodes and seeds (``evaluation.rollout.run_episodes``, deterministic
policies, evaluation seed 0); only the rule by which the traffic sees a learned car as a
leader changes: the lane of its centre (``centre``, the default, as SUMO's lane-based
model) or every lane its footprint overlaps (``footprint``). docs/traffic.md's table of the
two rules against SUMO comes from it::

    .venv/bin/python benchmarks/traffic_lane_rules.py RUN --levels light medium --episodes 200
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from evaluation.metrics import run_metrics
from evaluation.protocols import scenario_of
from evaluation.rollout import run_episodes
from lanechange.scenario import LaneChangeScenario
from trainers.policy import load_run

RULES = ("centre", "footprint")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a finished lane-change run folder")
    parser.add_argument("--levels", nargs="+", default=["light", "medium"], help="traffic levels")
    parser.add_argument("--episodes", type=int, default=200, help="episodes per level and rule")
    args = parser.parse_args()
    torch.set_num_threads(1)
    run = load_run(args.run)
    print("| level | rule | success | traffic collisions | road | car-car |")
    print("|---|---|---|---|---|---|")
    for level in args.levels:
        for rule in RULES:
            scenario = scenario_of(run, traffic=level, learned_car_lanes=rule)
            if not isinstance(scenario, LaneChangeScenario) or scenario.traffic_config is None:
                raise SystemExit(f"level {level!r} has no traffic")
            outcomes = run_episodes(scenario, run.policies, args.episodes, seed=0).outcomes
            m = run_metrics(outcomes)
            cells = [m["success"], m.get("collision_traffic_any", 0.0), m["collision_course_any"],
                     m["collision_agent_any"]]  # fmt: skip
            print(f"| {level} | {rule} | " + " | ".join(f"{100 * c:.1f} %" for c in cells) + " |")


if __name__ == "__main__":
    main()
