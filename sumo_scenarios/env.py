"""The SUMO-hosted double lane change: a PettingZoo ``ParallelEnv`` with background traffic.

The two learned cars live in the paper's frame and units and move through the shared
bicycle kernel (:func:`simcore.kinematics.advance`) exactly as in the batched and
highway-env hosts; every step their poses are written into SUMO as vehicles with
``vehicle.moveToXY(keepRoute=2)``, so SUMO's background traffic sees them, follows
them, brakes for them and changes lanes around them. SUMO drives the traffic.

One step (``actions`` for every agent in ``agents``):

1. actions are clipped to ``[-1, 1]``, action noise ``U(-a, a)`` ``[1, 2, 2]`` is drawn,
   and the kernel advances the active cars;
2. the active cars are placed in SUMO (their front bumper, SUMO's reference point) and
   SUMO advances one step of ``dt * seconds_per_unit`` seconds;
3. collisions, with the shared geometry: the course bounds
   (:func:`simcore.geometry.outside_bounds`), the other learned car
   (:func:`simcore.geometry.pairwise_overlap`) and every traffic vehicle
   (:func:`simcore.geometry.boxes_overlap`, oriented boxes of each vehicle's size);
4. the paper's reward (:func:`simcore.rules.step_rewards`); hitting traffic counts as a
   collision with the environment (``collision_penalty``); precedence when several
   happen at once: course, traffic, other car. A car that reached its goal or broke is
   frozen and removed from SUMO (no longer an obstacle, as in the other hosts);
5. observations (:func:`simcore.observation.write_observations`).

Random draws use one generator in the batched env's order (reset: start sampling, then
observation noise; step: action noise, then observation noise), so with no traffic an
episode here is the batched env's episode for the same seed and actions (tested to
1e-9, and SUMO's reported positions of the cars match the kernel's). SUMO's own seed
for each episode comes from a second generator seeded from the same seed, so traffic
never shifts the learned cars' draws.

Others part: with ``traffic.observe = false`` (default) it holds the other learned car
(K = 1), the layout the policies were trained on. With ``observe = true`` it holds the K
nearest vehicles among the other learned car and the traffic (K =
``num_observed_others``, default 1); traffic vehicles have ``w = 0``. That path builds a
combined ``[learned + traffic]`` state and runs ``write_observations`` on it (drawing
noise for the traffic rows too, which are then dropped).

Reset: SUMO reloads with the episode's seed, the cars are inserted at their starts,
SUMO takes one step (which inserts the initial traffic at random free positions), and
traffic within ``traffic.start_clearance`` of a car, or within
``start_clearance_behind`` behind it, is removed so nobody starts inside braking distance.

Measurements for evaluation (see :mod:`sumo_scenarios.metrics`): :attr:`traffic` holds
this step's traffic vehicles (paper units, plus desired speeds in m/s) and
:attr:`traffic_stats` accumulates vehicle-steps, speeds, delay and traffic-only
collisions over the episode. :meth:`traffic_baseline` replays an episode's traffic
without the learned cars, to measure the delay they impose.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from lanechange.scenario import AGENT_NAMES
from simcore.batched_env import ACTION_DIM
from simcore.geometry import boxes_overlap, outside_bounds, pairwise_overlap
from simcore.kinematics import HEADING, STATE_DIM, V, X, Y, advance
from simcore.observation import ObservationLayout, write_observations
from simcore.rules import step_rewards
from sumo_scenarios.backend import Simulation, sumo_args
from sumo_scenarios.network import ROUTE, NetworkFiles, ensure_network
from sumo_scenarios.scenario_file import ScenarioFile

TRAFFIC_SEED_STREAM = 0x5C3D0
"""Second word of the seed of the generator that draws SUMO's per-episode seeds."""

VEHICLE_IDS = tuple(f"learned.{agent}" for agent in AGENT_NAMES)
COLLISION_KINDS = ("course", "traffic", "agent")


@dataclass
class TrafficSnapshot:
    """The traffic vehicles after the last step (paper units unless named otherwise).

    Attributes:
        ids: SUMO vehicle ids, in row order.
        state: ``[M, 5]`` centre x, y, speed v (paper units per time unit), w = 0, heading.
        half_length, half_width: ``[M]`` half sizes of each vehicle's box.
        radius: ``[M]`` half diagonal (radius of the box's circumscribed circle).
        speed_mps, desired_mps: ``[M]`` speed and desired speed (min of the lane speed times
            the vehicle's speed factor and its maximum speed), m/s.
    """

    ids: list[str] = field(default_factory=list)
    state: np.ndarray = field(default_factory=lambda: np.zeros((0, STATE_DIM)))
    half_length: np.ndarray = field(default_factory=lambda: np.zeros(0))
    half_width: np.ndarray = field(default_factory=lambda: np.zeros(0))
    radius: np.ndarray = field(default_factory=lambda: np.zeros(0))
    speed_mps: np.ndarray = field(default_factory=lambda: np.zeros(0))
    desired_mps: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def count(self) -> int:
        return len(self.ids)

    def keep(self, mask: np.ndarray) -> None:
        self.ids = [vid for vid, k in zip(self.ids, mask, strict=True) if k]
        self.state = self.state[mask]
        self.half_length = self.half_length[mask]
        self.half_width = self.half_width[mask]
        self.radius = self.radius[mask]
        self.speed_mps = self.speed_mps[mask]
        self.desired_mps = self.desired_mps[mask]


def new_traffic_stats() -> dict[str, float]:
    """Episode accumulators: vehicle-steps, summed speeds (m/s), delay (s), traffic-only collisions."""
    return {"vehicle_steps": 0.0, "speed_sum_mps": 0.0, "delay_s": 0.0, "traffic_collisions": 0.0, "steps": 0.0}


class SumoLaneChangeEnv(ParallelEnv):  # type: ignore[misc]
    """C2 / C2-fixed hosted in SUMO with background traffic (see the module docstring)."""

    metadata: dict[str, Any] = {  # noqa: RUF012 - PettingZoo's attribute, replaced per instance
        "render_modes": [],
        "name": "sumo_lanechange_v0",
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: ScenarioFile,
        traffic: str | None = None,
        backend: str = "libsumo",
        *,
        gui: bool = False,
        cache_dir: str | None = None,
        sumo_options: tuple[str, ...] = (),
    ) -> None:
        self.scenario_file = scenario
        self.traffic_level = scenario.traffic.default if traffic is None else traffic
        scenario.level(self.traffic_level)  # unknown level -> ValueError naming the levels
        self.backend = backend
        self.metadata = {**self.metadata, "name": f"sumo_{scenario.name}_{self.traffic_level}_v0"}
        self.lane = scenario.lanechange_scenario()
        self.possible_agents = list(self.lane.agent_names)
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        n = self.lane.num_agents
        self.observe_traffic = scenario.traffic.observe
        k = self.lane.num_observed_others
        if self.observe_traffic:
            k = 1 if k is None else k
            if k < 0:
                raise ValueError(f"num_observed_others must be >= 0, got {k}")
        else:
            k = n - 1 if k is None else k
            if not 0 <= k <= n - 1:
                raise ValueError(f"num_observed_others must be in [0, {n - 1}] when traffic.observe is false, got {k}")
        self.layout = ObservationLayout(k)
        self._sim = Simulation(backend, gui=gui)  # checks backend and gui before any file is written
        self.files: NetworkFiles = ensure_network(scenario, cache_dir)
        self._routes = self.files.routes_for(self.traffic_level)
        units = scenario.units
        self._m = units.metres_per_unit
        self._s = units.seconds_per_unit
        self._step_length = self.lane.kinematics.dt * self._s
        # sumo-gui plays in real time (its --delay is the wall time per step, in ms)
        gui_options = ("--delay", f"{1000.0 * self._step_length:.0f}") if gui else ()
        self._sumo_options = (*gui_options, *sumo_options)
        # the learned cars' boxes (paper units)
        self._half_length = 0.5 * self.lane.shape.length
        self._half_width = 0.5 * self.lane.shape.width
        self._radius = math.hypot(self._half_length, self._half_width)

        self.rng = np.random.default_rng()
        self._traffic_rng = np.random.default_rng()
        self.cars = np.zeros((1, n, STATE_DIM))  # the learned cars' true states (paper units)
        self.goals = np.zeros((1, n, 2))
        self.active = np.zeros((1, n), dtype=bool)
        self.reached = np.zeros((1, n), dtype=bool)
        self.broken = {kind: np.zeros((1, n), dtype=bool) for kind in COLLISION_KINDS}
        self.steps = 0
        self.obs = np.zeros((1, n, self.layout.size))
        self._actions = np.zeros((1, n, ACTION_DIM))
        self._not_self = ~np.eye(n, dtype=bool)
        self.in_sumo = np.zeros(n, dtype=bool)
        self.traffic = TrafficSnapshot()
        self.traffic_stats = new_traffic_stats()
        self.episode_seed: int | None = None
        self.sumo_seed: int | None = None
        self._constants: Any = None
        self._vars: list[int] = []

        bound = self._observation_bound()
        self._obs_space = spaces.Box(-bound, bound, shape=(self.layout.size,), dtype=np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, shape=(ACTION_DIM,), dtype=np.float32)
        self.observation_spaces = {a: self._obs_space for a in self.possible_agents}
        self.action_spaces = {a: self._act_space for a in self.possible_agents}

    # ------------------------------------------------------------------ spaces
    def _observation_bound(self) -> float:
        """Coordinates and offsets stay within twice the road's largest coordinate (plus a
        margin for one step and noise); speeds within the fastest vehicle's (paper units)."""
        sf = self.scenario_file
        extent = (
            max(abs(sf.road_start), abs(sf.road_end), self.lane.config.road_width)
            if self.observe_traffic
            else (float(np.max(np.abs(self.lane.bounds))))
        )
        speeds = [self.lane.kinematics.v_max] + [
            t.max_speed / (self._m / self._s) for t in sf.vehicle_types if self.observe_traffic
        ]
        return float(2.0 * extent + max(speeds) + 1.0)

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    # ------------------------------------------------------------------ SUMO I/O
    def _start_simulation(self, sumo_seed: int) -> Any:
        args = sumo_args(
            self.files.net,
            self._routes,
            step_length=self._step_length,
            seed=sumo_seed,
            lateral_resolution=self.scenario_file.sumo.lateral_resolution,
            max_depart_delay=self.scenario_file.sumo.max_depart_delay,
            extra=self._sumo_options,
        )
        self._sim.start_or_load(args)
        api = self._sim.api
        if self._constants is None:
            tc = self._sim._module.constants
            self._constants = tc
            self._vars = [
                tc.VAR_POSITION, tc.VAR_SPEED, tc.VAR_ANGLE, tc.VAR_LENGTH, tc.VAR_WIDTH,
                tc.VAR_ALLOWED_SPEED, tc.VAR_MAXSPEED,
            ]  # fmt: skip
        return api

    def _front_xy_angle(self, i: int) -> tuple[float, float, float]:
        """SUMO pose of learned car ``i``: front-bumper x, y in metres and angle in degrees."""
        x, y, h = self.cars[0, i, X], self.cars[0, i, Y], self.cars[0, i, HEADING]
        fx = (x + self._half_length * math.cos(h)) * self._m
        fy = (y + self._half_length * math.sin(h)) * self._m
        return fx, fy, 90.0 - math.degrees(h)

    def _place_learned(self, api: Any, rows: np.ndarray) -> None:
        for i in np.flatnonzero(rows):
            fx, fy, angle = self._front_xy_angle(int(i))
            api.vehicle.moveToXY(VEHICLE_IDS[i], "", -1, fx, fy, angle, keepRoute=2)

    def _insert_learned(self, api: Any) -> None:
        for i, agent in enumerate(self.possible_agents):
            api.vehicle.add(VEHICLE_IDS[i], ROUTE, typeID=f"learned_{agent}", depart="now", departSpeed="0")
        self.in_sumo[:] = True
        self._place_learned(api, self.in_sumo)

    def _remove_learned(self, api: Any, rows: np.ndarray) -> None:
        for i in np.flatnonzero(rows & self.in_sumo):
            api.vehicle.remove(VEHICLE_IDS[i])
            self.in_sumo[i] = False

    def _pull_traffic(self, api: Any) -> None:
        """Subscribe new traffic vehicles and read every traffic vehicle's pose and speed."""
        for vid in api.simulation.getDepartedIDList():
            if not vid.startswith("learned."):
                api.vehicle.subscribe(vid, self._vars)
        results = api.vehicle.getAllSubscriptionResults()
        tc = self._constants
        if not results:
            self.traffic = TrafficSnapshot()
            return
        snap = self.traffic
        snap.ids = list(results)
        pos, spd, ang, length, width, allowed, vmax = (
            tc.VAR_POSITION, tc.VAR_SPEED, tc.VAR_ANGLE, tc.VAR_LENGTH, tc.VAR_WIDTH, tc.VAR_ALLOWED_SPEED,
            tc.VAR_MAXSPEED,
        )  # fmt: skip
        raw = np.array(
            [(*r[pos], r[spd], r[ang], r[length], r[width], r[allowed], r[vmax]) for r in results.values()],
            dtype=np.float64,
        )
        heading = np.radians(90.0 - raw[:, 3])
        half_length_m = 0.5 * raw[:, 4]
        state = np.zeros((len(raw), STATE_DIM))
        state[:, X] = (raw[:, 0] - half_length_m * np.cos(heading)) / self._m
        state[:, Y] = (raw[:, 1] - half_length_m * np.sin(heading)) / self._m
        state[:, V] = raw[:, 2] * (self._s / self._m)
        state[:, HEADING] = (heading + np.pi) % (2.0 * np.pi) - np.pi
        snap.state = state
        snap.half_length = half_length_m / self._m
        snap.half_width = 0.5 * raw[:, 5] / self._m
        snap.radius = np.hypot(snap.half_length, snap.half_width)
        snap.speed_mps = raw[:, 2]
        snap.desired_mps = np.minimum(raw[:, 6], raw[:, 7])

    def _traffic_hits(self) -> np.ndarray:
        """``[1, N]`` learned cars overlapping any traffic vehicle.

        Only pairs whose bounding circles touch go to the box test (an exact prefilter:
        boxes can only overlap if their circumscribed circles do)."""
        snap = self.traffic
        hits = np.zeros((1, self.lane.num_agents), dtype=bool)
        if snap.count == 0:
            return hits
        s = self.cars[0]
        t = snap.state
        dx = s[:, None, X] - t[None, :, X]
        dy = s[:, None, Y] - t[None, :, Y]
        reach = self._radius + snap.radius[None, :]
        near = dx * dx + dy * dy <= reach * reach
        if not near.any():
            return hits
        i, j = np.nonzero(near)
        overlap = boxes_overlap(
            s[i, X], s[i, Y], s[i, HEADING], t[j, X], t[j, Y], t[j, HEADING],
            self._half_length, self._half_width, snap.half_length[j], snap.half_width[j],
        )  # fmt: skip
        hits[0, i[overlap]] = True
        return hits

    def _agent_hits(self, moving: np.ndarray) -> np.ndarray:
        """``[1, N]`` learned cars overlapping another moving learned car (the batched env's
        rule, with the same exact bounding-circle prefilter)."""
        x, y = self.cars[0, :, X], self.cars[0, :, Y]
        dx = x[:, None] - x[None, :]
        dy = y[:, None] - y[None, :]
        near_pairs = int(np.count_nonzero(dx * dx + dy * dy <= (2.0 * self._radius) ** 2)) - self.lane.num_agents
        if near_pairs == 0:  # the diagonal (each car with itself) is always near
            return np.zeros((1, self.lane.num_agents), dtype=bool)
        pairs = pairwise_overlap(self.cars[..., X], self.cars[..., Y], self.cars[..., HEADING], self.lane.shape)
        pairs &= moving[:, :, None] & moving[:, None, :]
        return np.asarray(pairs.any(axis=-1))

    def _clear_start(self, api: Any) -> None:
        """Remove traffic inside the start clearance of each learned car."""
        snap = self.traffic
        if snap.count == 0:
            return
        opts = self.scenario_file.traffic
        s = self.cars[0]
        behind = opts.start_clearance_behind
        heading = s[:, HEADING]
        cx = s[:, X] - 0.5 * behind * np.cos(heading)
        cy = s[:, Y] - 0.5 * behind * np.sin(heading)
        t = snap.state
        hit = np.asarray(boxes_overlap(
            cx[:, None], cy[:, None], heading[:, None],
            t[None, :, X], t[None, :, Y], t[None, :, HEADING],
            self._half_length + opts.start_clearance + 0.5 * behind, self._half_width + opts.start_clearance,
            snap.half_length[None, :], snap.half_width[None, :],
        ).any(axis=0), dtype=bool)  # fmt: skip
        for vid in (vid for vid, h in zip(snap.ids, hit, strict=True) if h):
            api.vehicle.unsubscribe(vid)  # a subscription to a removed vehicle fails the next step
            api.vehicle.remove(vid)
        snap.keep(~hit)

    def _accumulate_traffic_stats(self, api: Any) -> None:
        snap = self.traffic
        stats = self.traffic_stats
        stats["steps"] += 1
        if snap.count:
            speed = snap.speed_mps
            stats["vehicle_steps"] += snap.count
            stats["speed_sum_mps"] += float(speed.sum())
            lost = np.maximum(1.0 - speed / np.maximum(snap.desired_mps, 1e-9), 0.0)
            stats["delay_s"] += float(lost.sum()) * self._step_length
        collisions = api.simulation.getCollisions()
        if collisions:
            stats["traffic_collisions"] += sum(
                1 for c in collisions if not (c.collider.startswith("learned.") or c.victim.startswith("learned."))
            )

    # ------------------------------------------------------------------ observations
    def _observe(self) -> None:
        noise = self.lane.noise
        n = self.lane.num_agents
        learned_visible = self.active[:, None, :] & self.active[:, :, None] & self._not_self
        if not self.observe_traffic:
            write_observations(
                self.obs, self.cars, self.goals, learned_visible, self.layout,
                noise.own_observation, noise.others_observation, self.rng,
            )  # fmt: skip
            return
        m = self.traffic.count
        state = np.concatenate([self.cars, self.traffic.state[None]], axis=1)
        goals = np.concatenate([self.goals, np.zeros((1, m, 2))], axis=1)
        visible = np.zeros((1, n + m, n + m), dtype=bool)
        visible[:, :n, :n] = learned_visible
        visible[:, :n, n:] = self.active[:, :, None]
        out = np.zeros((1, n + m, self.layout.size))
        write_observations(
            out, state, goals, visible, self.layout, noise.own_observation, noise.others_observation, self.rng
        )
        self.obs[:] = out[:, :n]

    def _obs_dict(self, agents: list[str]) -> dict[str, np.ndarray]:
        return {a: self.obs[0, self._index[a]].astype(np.float32) for a in agents}

    # ------------------------------------------------------------------ API
    def _begin_episode(self, seed: int | None, *, learned_in_sumo: bool) -> Any:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
            self._traffic_rng = np.random.default_rng([seed, TRAFFIC_SEED_STREAM])
        self.episode_seed = seed
        state, goals = self.lane.sample(self.rng, 1, solo=False)
        self.cars[:] = state
        self.goals[:] = goals
        self.active[:] = True
        self.reached[:] = False
        for flags in self.broken.values():
            flags[:] = False
        self.steps = 0
        self.traffic_stats = new_traffic_stats()
        self.sumo_seed = int(self._traffic_rng.integers(0, 2**31 - 1))
        api = self._start_simulation(self.sumo_seed)
        self.in_sumo[:] = False
        with self._sim.errors("starting the episode"):
            if learned_in_sumo:
                self._insert_learned(api)
            api.simulationStep()
            self._pull_traffic(api)
            self._clear_start(api)
        return api

    def reset(
        self, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Start an episode; ``seed`` re-seeds the learned cars' draws and SUMO's seeds."""
        self._begin_episode(seed, learned_in_sumo=True)
        self._observe()
        self.agents = list(self.possible_agents)
        return self._obs_dict(self.agents), {a: {} for a in self.agents}

    def step(self, actions: Mapping[str, Any]) -> tuple[dict[str, Any], ...]:
        live = self.agents
        if not live:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        if len(actions) != len(live) or any(a not in actions for a in live):
            unknown = sorted(set(actions) - set(live))
            if unknown:
                raise ValueError(f"actions given for agents not in play: {unknown}; agents in play: {live}")
            raise ValueError(f"missing actions for agents {[a for a in live if a not in actions]}")
        batch = self._actions
        batch[:] = 0.0
        for agent in live:
            arr = np.asarray(actions[agent], dtype=np.float64)
            if arr.shape != (ACTION_DIM,):
                raise ValueError(f"action for agent '{agent}' must have shape (2,), got {arr.shape}")
            batch[0, self._index[agent]] = arr
        if not np.isfinite(batch).all():
            raise ValueError(f"actions must be finite, got {dict(actions)}")
        lane = self.lane
        moving = self.active.copy()
        a = lane.noise.action
        controls = np.clip(batch, -1.0, 1.0) + self.rng.uniform(-a, a, size=batch.shape)
        advance(self.cars, controls, lane.kinematics, moving)
        self.steps += 1

        sim = self._sim
        api = sim.api
        try:
            self._place_learned(api, moving[0] & self.in_sumo)
            api.simulationStep()
            self._pull_traffic(api)
            self._accumulate_traffic_stats(api)
        except sim.exceptions as error:
            raise sim.error(error, f"simulating step {self.steps}") from error

        x, y, heading = self.cars[..., X], self.cars[..., Y], self.cars[..., HEADING]
        hit_course = outside_bounds(x, y, heading, lane.shape, lane.bounds)
        hit_agent = self._agent_hits(moving)
        hit_traffic = self._traffic_hits() & ~hit_course
        distance = np.hypot(self.goals[..., X] - x, self.goals[..., Y] - y)
        rewards, reached, broke = step_rewards(distance, hit_course | hit_traffic, hit_agent, moving, lane.reward)
        terminated = reached | broke
        timeout = self.steps >= lane.max_steps
        if terminated.any():
            self.reached |= reached
            self.broken["course"] |= broke & hit_course
            self.broken["traffic"] |= broke & hit_traffic
            self.broken["agent"] |= broke & ~hit_course & ~hit_traffic
            self.active &= ~terminated
        done = timeout or not self.active.any()
        self._observe()

        index = self._index
        reward_list = rewards[0].tolist()
        term_list = terminated[0].tolist()
        trunc_list = (self.active[0] & timeout).tolist()
        obs_d = self._obs_dict(live)
        rew_d = {a: reward_list[index[a]] for a in live}
        term_d = {a: term_list[index[a]] for a in live}
        trunc_d = {a: trunc_list[index[a]] for a in live}
        reached_list = self.reached[0].tolist()
        kinds = [next((k for k in COLLISION_KINDS if self.broken[k][0, i]), "") for i in range(len(reached_list))]
        info_d: dict[str, dict[str, Any]] = {}
        for agent in live:
            i = index[agent]
            info_d[agent] = {"reached": reached_list[i], "broken": bool(kinds[i]), "collision": kinds[i]}
            if done:
                info_d[agent]["success"] = all(reached_list)
        if done:
            self.active[:] = False
        if done or terminated.any():
            try:
                self._remove_learned(api, ~self.active[0])
            except sim.exceptions as error:
                raise sim.error(error, "removing finished cars") from error
        self.agents = [a for a in live if not (term_d[a] or trunc_d[a])]
        return obs_d, rew_d, term_d, trunc_d, info_d

    def traffic_baseline(self, seed: int, steps: int) -> dict[str, float]:
        """Traffic statistics of the episode ``reset(seed)`` starts, over ``steps`` steps,
        with the learned cars absent from SUMO (same SUMO seed, same start clearance).

        The difference to the episode's own :attr:`traffic_stats` is the delay the learned
        cars impose. Leaves the env finished: call ``reset`` before stepping again.
        """
        api = self._begin_episode(seed, learned_in_sumo=False)
        self.agents = []
        with self._sim.errors("replaying traffic without the learned cars"):
            for _ in range(steps):
                api.simulationStep()
                self._pull_traffic(api)
                self._accumulate_traffic_stats(api)
        return dict(self.traffic_stats)

    def sumo_positions(self) -> np.ndarray:
        """``[N, 2]`` the learned cars' centres as SUMO reports them, in paper units (NaN
        where a car is not in SUMO). For parity tests and debugging (one query per car)."""
        out = np.full((self.lane.num_agents, 2), np.nan)
        api = self._sim.api
        for i in np.flatnonzero(self.in_sumo):
            fx, fy = api.vehicle.getPosition(VEHICLE_IDS[i])
            h = math.radians(90.0 - api.vehicle.getAngle(VEHICLE_IDS[i]))
            out[i] = (fx / self._m - self._half_length * math.cos(h), fy / self._m - self._half_length * math.sin(h))
        return out

    def render(self) -> None:
        """No frame renderer: open SUMO's GUI with ``backend="traci", gui=True``."""
        return None

    def state(self) -> np.ndarray:  # type: ignore[override]
        """Global state: every learned car's true (x, y, v, w, heading) and goal, flattened."""
        return np.concatenate([self.cars[0], self.goals[0]], axis=1).ravel().astype(np.float32)

    def close(self) -> None:
        """Close SUMO (no process or libsumo state is left); the env may be reset again."""
        self._sim.close()
        self.agents = []
        self.in_sumo[:] = False
        self._constants = None

    @property
    def simulation(self) -> Simulation:
        return self._sim
