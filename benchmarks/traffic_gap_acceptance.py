"""The scripted gap-acceptance driver in batched traffic: how much of the traffic can a car avoid at all?

Drives the cars of a lane-change scenario with :class:`lanechange.gap_acceptance.GapAcceptanceDriver`
(true states, no noise, no learning; its rule is in that module's docstring) through the same
batched traffic, kinematics and collision test the training uses, one episode per env (env seed
0), and prints one markdown row per level: the share of episodes in which both cars arrive, and
per car-episode the shares reached, hit by traffic, off the road, in a car-car collision, and
out of time. ``--alone`` adds each car driven alone (the other absent). Beside it, the learned
policies' numbers come from ``benchmarks/traffic_behaviour.py``. Used in docs/traffic.md
("A scripted driver, and imitating it")::

    .venv/bin/python benchmarks/traffic_gap_acceptance.py --env C2-fixed --episodes 1000 --alone
    .venv/bin/python benchmarks/traffic_gap_acceptance.py --env C2 --episodes 1000 --late-slope 0.45 --hurry-x 12
"""

from __future__ import annotations

import argparse

import numpy as np

from lanechange.gap_acceptance import GapAcceptanceDriver
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.registry import make_scenario


def drive(env: BatchedMultiAgentEnv, **rule: float) -> dict[str, float]:
    """One episode per env (``env`` without autoreset, reset with seed 0) under the rule; the
    shares of episodes where every car reached its goal, and of car-episodes per outcome."""
    env.reset(seed=0)
    driver = GapAcceptanceDriver(env, **rule)
    for _ in range(env.scenario.max_steps):
        env.step(driver.act())
        if not env.active.any():
            break
    reached, traffic, road, agent = env.reached, env.broken_traffic, env.broken_course, env.broken_agent
    return {"success": float(np.all(reached, axis=1).mean()), "car reached": float(reached.mean()),
            "traffic collision": float(traffic.mean()), "road collision": float(road.mean()),
            "car-car collision": float(agent.mean()),
            "timeout": float(np.mean(~reached & ~traffic & ~road & ~agent))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="C2-fixed", choices=["C2-fixed", "C2"])
    parser.add_argument("--levels", nargs="+", default=["none", "light", "medium", "heavy"])
    parser.add_argument("--episodes", type=int, default=1000, help="episodes (envs) per level and car")
    parser.add_argument("--back-time", type=float, default=1.0, help="s of a faster follower's closing kept free")
    parser.add_argument("--front-time", type=float, default=1.0, help="s of closing on a slower leader kept free")
    parser.add_argument("--learned-car-lanes", default=None, choices=["centre", "footprint"],
                        help="which lanes the car leads in for the traffic (default: the scenario file's)")
    parser.add_argument("--wait-speed", type=float, default=0.5,
                        help="a car waiting for a gap slows to this speed (units/s; 1 = v_max: it does not slow)")
    parser.add_argument("--alone", action="store_true", help="also drive each car alone (the other absent)")
    parser.add_argument("--hurry-x", type=float, default=8.0, help="x past which a car not in its goal lane slows")
    parser.add_argument("--late-slope", type=float, default=0.0,
                        help="lateral distance per unit of x left past which a car runs late (0: never)")
    args = parser.parse_args()
    print(f"{args.env}, {args.episodes} episodes per level and car, back {args.back_time} s, "
          f"front {args.front_time} s, hurry past x = {args.hurry_x}, late slope {args.late_slope}, learned_car_lanes "
          f"{args.learned_car_lanes or 'of the file'}\n")
    keys = ("success", "car reached", "traffic collision", "road collision", "car-car collision", "timeout")
    print("| level | cars | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 2) + "|")
    for level in args.levels:
        lanes = {} if args.learned_car_lanes is None else {"learned_car_lanes": args.learned_car_lanes}
        scenario = make_scenario(args.env, traffic=level, **lanes)
        slots = [(name, (i,)) for i, name in enumerate(scenario.agent_names)] if args.alone else []
        slots.append(("both", tuple(range(scenario.num_agents))))
        for name, indices in slots:
            env = BatchedMultiAgentEnv(scenario, args.episodes, seed=0, autoreset=False, agent_indices=indices)
            row = drive(env, back_time=args.back_time, front_time=args.front_time, hurry_x=args.hurry_x,
                        wait_speed=args.wait_speed, late_slope=args.late_slope)
            print(f"| {level} | {name} | " + " | ".join(f"{100 * row[k]:.1f} %" for k in keys) + " |")

if __name__ == "__main__":
    main()
