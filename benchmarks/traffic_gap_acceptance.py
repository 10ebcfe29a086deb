"""A scripted reference driver in batched traffic: how much of the traffic can a car avoid at all?

One learned-car slot of a lane-change scenario (``agent_indices``, the other car absent) is
driven by a hand-written gap-acceptance rule that reads the true states (no noise, no
learning), vectorised over the envs, through the same batched traffic, kinematics and
collision test the training uses:

* **lane by lane** towards the goal lane: the car enters the next lane only when that lane
  is free of traffic from ``back`` behind to ``front`` ahead of it, where ``back`` covers the
  distance a faster vehicle closes in ``--back-time`` seconds (plus both half-lengths and a
  margin) and ``front`` the distance the car closes on a slower one in ``--front-time``;
  once it has started a change it commits to it;
* **steering**: a cascade on the lateral error (heading reference, then steering reference,
  then the steering-rate command), at full throttle;
* **braking**: full brake when a slower vehicle ahead in a lane its footprint overlaps is
  within one second of the car's speed plus both half-lengths; past ``--hurry-x`` a car
  that is not yet in its goal lane slows to half speed to wait for a gap before the road
  ends.

It prints one markdown row per level and car: success, traffic collisions, road
collisions and timeouts, per car driven alone in traffic. Beside it, the learned policies'
traffic hits per car come from ``benchmarks/traffic_behaviour.py`` (both cars driving).
Used in docs/traffic.md ("Can the traffic be avoided?")::

    .venv/bin/python benchmarks/traffic_gap_acceptance.py --env C2-fixed --levels none light medium heavy

Written here because no library drives our bicycle cars through our batched traffic; it is
a reference, not a baseline a policy is trained against.
"""

from __future__ import annotations

import argparse

import numpy as np

from simcore.batched_env import BatchedMultiAgentEnv
from simcore.kinematics import HEADING, V, W, X, Y
from simcore.registry import make_scenario


class GapAcceptanceDriver:
    """The rule of the module docstring for every car slot of ``env``, all envs at once.

    The other learned cars count as road users like the traffic; to break the tie of two cars
    waiting for each other, the ``k``-th car waits at ``wait_speed * 0.4 ** k`` and keeps out of
    a lane an earlier car near it is heading for. Call :meth:`restart` for the envs whose
    episode (re)started, then :meth:`act` once per step."""

    def __init__(self, env: BatchedMultiAgentEnv, back_time: float = 1.0, front_time: float = 1.0,
                 hurry_x: float = 8.0, wait_speed: float = 0.5) -> None:
        self.env = env
        self.back_time, self.front_time, self.hurry_x = back_time, front_time, hurry_x
        self.lane_width = float(env.scenario.config.lane_width)
        e, n = env.num_envs, env.num_agents
        shape = env.scenario.config.shape
        self.car_half_length, self.car_half_width = 0.5 * float(shape.length), 0.5 * float(shape.width)
        self.waits_at = wait_speed * 0.4 ** np.arange(n)  # [N]
        self.not_self = ~np.eye(n, dtype=bool)
        self.goal_lane = np.zeros((e, n), dtype=int)
        self.step_dir = np.zeros((e, n), dtype=int)
        self.target = np.zeros((e, n), dtype=int)
        self.actions = np.zeros((e, n, 2))
        self.restart(np.arange(e))

    def lane_of(self, y: np.ndarray) -> np.ndarray:
        return np.floor(y / self.lane_width).astype(int)

    def restart(self, rows: np.ndarray) -> None:
        """Start the lane plan of the envs ``rows`` from their cars' current lanes and goals."""
        env = self.env
        start_lane = self.lane_of(env.state[rows, :, Y])
        self.goal_lane[rows] = self.lane_of(env.goals[rows, :, 1])
        self.step_dir[rows] = np.sign(self.goal_lane[rows] - start_lane)
        self.target[rows] = start_lane

    def act(self) -> np.ndarray:
        """This step's actions ``[E, N, 2]`` (zeros for the cars no longer driving)."""
        env, lw, n, e = self.env, self.lane_width, self.env.num_agents, self.env.num_envs
        target, goal_lane = self.target, self.goal_lane
        car = env.state  # [E, N, 5]
        # the road users each car looks at: the traffic, then the other learned cars still driving
        users = np.concatenate([env.entities.state, car], axis=1)  # [E, P, 5]
        half_length = np.concatenate([env.entities.half_length, np.full((e, n), self.car_half_length)], axis=1)
        half_width = np.concatenate([env.entities.half_width, np.full((e, n), self.car_half_width)], axis=1)
        present = np.concatenate([np.repeat(env.entities.mask[:, None], n, axis=1),
                                  env.active[:, None, :] & self.not_self[None]], axis=2)  # [E, N, P]
        dx = users[:, None, :, X] - car[..., None, X]  # [E, N, P]
        reach = half_length[:, None] + self.car_half_length + 0.3
        closing_from_behind = np.maximum(0.0, users[:, None, :, V] - car[..., None, V])
        closing_on_ahead = np.maximum(0.0, car[..., None, V] - users[:, None, :, V])
        in_window = ((dx > -(reach + closing_from_behind * self.back_time))
                     & (dx < reach + closing_on_ahead * self.front_time))
        centred = np.abs(car[..., Y] - (target + 0.5) * lw) < 0.15 * lw
        wants = centred & (target != goal_lane)
        candidate = target + self.step_dir
        lane_gap = np.abs(users[:, None, :, Y] - (candidate[..., None] + 0.5) * lw)
        blocked = np.any(present & in_window & (lane_gap < 0.5 * lw + half_width[:, None]), axis=2)
        own_lane = self.lane_of(car[..., Y])
        for k in range(n):  # priority order: car k keeps out of the lane an earlier car near it is heading for
            if k:
                earlier = present[:, k, -n:][:, :k] & in_window[:, k, -n:][:, :k]
                blocked[:, k] |= np.any(earlier & (target[:, :k] == candidate[:, k:k + 1]), axis=1)
                # and gives up a change it has begun (centre still in its lane) into a lane an earlier car took
                taken = np.any(earlier & (target[:, :k] == target[:, k:k + 1]), axis=1)
                target[:, k] = np.where(taken & (own_lane[:, k] != target[:, k]), own_lane[:, k], target[:, k])
            target[:, k] = np.where(wants[:, k] & ~blocked[:, k], candidate[:, k], target[:, k])
        # steering: lateral error -> heading reference -> steering reference -> steering-rate command
        heading_ref = np.clip(1.5 * ((target + 0.5) * lw - car[..., Y]), -0.5, 0.5)
        w_ref = np.clip(2.5 * (heading_ref - car[..., HEADING]), -1.0, 1.0)
        actions = self.actions
        actions[..., 1] = np.clip(5.0 * (w_ref - car[..., W]), -1.0, 1.0)
        # throttle: full, unless a slower road user ahead in an overlapped lane is close, the car waits
        # for a gap, or the road end nears with the car not yet in its goal lane
        overlaps_car = np.abs(users[:, None, :, Y] - car[..., None, Y]) < half_width[:, None] + 0.5 * lw
        slower = users[:, None, :, V] < car[..., None, V]
        ahead = present & overlaps_car & (dx > 0) & (dx < reach + car[..., None, V]) & slower
        late = (car[..., X] > self.hurry_x) & (own_lane != goal_lane) & (car[..., V] > 0.5)
        late |= wants & blocked & (car[..., V] > self.waits_at)
        actions[..., 0] = np.where(np.any(ahead, axis=2), -1.0, np.where(late, -0.5, 1.0))
        actions[~env.active] = 0.0
        return actions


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
    args = parser.parse_args()
    print(f"{args.env}, {args.episodes} episodes per level and car, back {args.back_time} s, "
          f"front {args.front_time} s, hurry past x = {args.hurry_x}, learned_car_lanes "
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
                        wait_speed=args.wait_speed)
            print(f"| {level} | {name} | " + " | ".join(f"{100 * row[k]:.1f} %" for k in keys) + " |")

if __name__ == "__main__":
    main()
