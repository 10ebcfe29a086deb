"""A scripted gap-acceptance driver for the lane changes: the privileged teacher and reference in traffic.

:class:`GapAcceptanceDriver` drives every learned-car slot of a
:class:`~simcore.batched_env.BatchedMultiAgentEnv` of a straight lane-change road from the
world's *true* states (the cars, the traffic, the goals; no observation noise, every road user
seen), vectorised over the envs:

* **lane by lane** towards the goal lane: a car enters the next lane only when that lane is free
  of road users (traffic and the other learned cars) from ``back`` behind to ``front`` ahead of
  it: both half-lengths plus 0.3 units, plus the distance a faster follower closes in
  ``back_time`` seconds behind and the distance the car closes on a slower one in
  ``front_time`` ahead. Once a change has begun the car commits to it;
* **waiting**: a car whose next lane is blocked slows to ``wait_speed`` (so the traffic, faster
  than the learned cars, passes it and brings a gap sooner), and past ``hurry_x`` a car not yet
  in its goal lane slows to half speed before the road ends;
* **running late** (with ``late_slope`` > 0): a car whose lateral distance to its goal per unit of
  x left to it exceeds ``late_slope`` chains its lane changes (it may begin the next one within
  0.4 lane widths of the current lane's centre instead of 0.15) and steers up to a heading of
  ``arctan(1.5 * slope)``, at most 1 rad, instead of 0.5 rad: on C2 a car that starts late on the
  road with three lanes to cross needs more than 0.5 rad (``tan 0.5 = 0.55`` units across per unit
  along) to reach its goal before the road ends;
* **braking**: full brake when a slower road user ahead in a lane its footprint overlaps is
  within one second at the car's speed plus both half-lengths;
* **steering**: a cascade on the lateral error (heading reference, steering reference, then the
  steering-rate command), otherwise full throttle;
* **between the learned cars** a priority order: the ``k``-th car waits at ``wait_speed *
  0.4 ** k``, keeps out of the lane an earlier car near it is heading for, and gives up a change
  it has begun (its centre still in its lane) into a lane an earlier car took.

On C2-fixed it reaches 100 / 95.6 / 90.1 / 79.9 % (both cars) at none / light / medium / heavy
batched traffic (``benchmarks/traffic_gap_acceptance.py``). On C2 the defaults reach 93.1 % with no
traffic and 50.6 % at heavy; with ``late_slope = 0.45`` and no hurrying (``hurry_x`` past the road
end) 99.7 / 95.4 / 90.2 / 86.4 % (docs/traffic.md, "Running late, on C2"). It is what
``stage2_teacher = "gap-acceptance"`` imitates (:mod:`trainers.imitation`): a privileged expert
whose behaviour the observation-based MA module learns by DAgger.

Written here because highway-env's rule-based vehicles (``IDMVehicle``, MOBIL) are per-vehicle
Python objects on highway-env's own road and do not drive our kinematic bicycle cars in the
batched world; SUMO's LC2013 drives SUMO's vehicles only.
"""

from __future__ import annotations

import numpy as np

from lanechange.scenario import LaneChangeConfig
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.kinematics import HEADING, V, W, X, Y
from simcore.scenario import Scenario


class GapAcceptanceDriver:
    """The rule of the module docstring for every car slot of ``env`` (a straight road), all envs at once.

    The other learned cars count as road users like the traffic; to break the tie of two cars
    waiting for each other, the ``k``-th car waits at ``wait_speed * 0.4 ** k`` and keeps out of
    a lane an earlier car near it is heading for. Call :meth:`restart` for the envs whose
    episode (re)started, then :meth:`act` once per step."""

    @staticmethod
    def road_of(scenario: Scenario) -> LaneChangeConfig:
        """``scenario``'s lane-change config; a ValueError unless it is a straight road of full lanes."""
        config = getattr(scenario, "config", None)
        if not isinstance(config, LaneChangeConfig):
            raise ValueError(f"GapAcceptanceDriver drives the lane changes only, not {scenario.name!r}")
        if config.curvature != 0.0 or len(config.road_segments) > 1:
            raise ValueError("GapAcceptanceDriver drives straight roads of full lanes only; this scenario has "
                             f"curvature = {config.curvature} and road segments {config.road_segments!r}")
        return config

    def __init__(self, env: BatchedMultiAgentEnv, back_time: float = 1.0, front_time: float = 1.0,
                 hurry_x: float = 8.0, wait_speed: float = 0.5, late_slope: float = 0.0) -> None:
        config = self.road_of(env.scenario)
        for name, value in (("back_time", back_time), ("front_time", front_time), ("wait_speed", wait_speed),
                            ("late_slope", late_slope)):
            if not np.isfinite(value) or value < 0.0:
                raise ValueError(f"GapAcceptanceDriver {name} must be a finite number >= 0, got {value!r}")
        self.env = env
        self.back_time, self.front_time, self.hurry_x = back_time, front_time, hurry_x
        self.late_slope = late_slope
        self.lane_width = float(config.lane_width)
        e, n = env.num_envs, env.num_agents
        shape = config.shape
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
        tolerance: np.ndarray | float = 0.15  # how near its lane's centre a car may begin its next change
        max_heading: np.ndarray | float = 0.5
        if self.late_slope:  # running late: chain the lane changes, steer harder (module docstring)
            slope = np.abs(env.goals[..., 1] - car[..., Y]) / np.maximum(env.goals[..., 0] - car[..., X] - 0.2, 0.1)
            tolerance = np.where(slope > self.late_slope, 0.4, 0.15)
            max_heading = np.clip(np.arctan(1.5 * slope), 0.5, 1.0)
        centred = np.abs(car[..., Y] - (target + 0.5) * lw) < tolerance * lw
        wants = centred & (target != goal_lane)
        candidate = target + self.step_dir
        lane_gap = np.abs(users[:, None, :, Y] - (candidate[..., None] + 0.5) * lw)
        blocked = np.any(present & in_window & (lane_gap < 0.5 * lw + half_width[:, None]), axis=2)
        own_lane = self.lane_of(car[..., Y])
        # a car that another controller has driven past its planned lane plans on from where it is
        target[...] = np.where((own_lane - target) * self.step_dir > 0, own_lane, target)
        for k in range(n):  # priority order: car k keeps out of the lane an earlier car near it is heading for
            if k:
                earlier = present[:, k, -n:][:, :k] & in_window[:, k, -n:][:, :k]
                blocked[:, k] |= np.any(earlier & (target[:, :k] == candidate[:, k:k + 1]), axis=1)
                # and gives up a change it has begun (centre still in its lane) into a lane an earlier car took
                taken = np.any(earlier & (target[:, :k] == target[:, k:k + 1]), axis=1)
                target[:, k] = np.where(taken & (own_lane[:, k] != target[:, k]), own_lane[:, k], target[:, k])
            target[:, k] = np.where(wants[:, k] & ~blocked[:, k], candidate[:, k], target[:, k])
        # steering: lateral error -> heading reference -> steering reference -> steering-rate command
        heading_ref = np.clip(1.5 * ((target + 0.5) * lw - car[..., Y]), -max_heading, max_heading)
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
