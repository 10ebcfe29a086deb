"""The SUMO-hosted lane changes (C2, C2-fixed, C3, C4, merge): a PettingZoo ``ParallelEnv`` with background traffic.

A thin bridge around the one world step: the env is the core's PettingZoo view
(:class:`simcore.adapters.ParallelView`) of a one-env
:class:`~simcore.batched_env.BatchedMultiAgentEnv` of the scenario file's lane change,
whose other road users come from SUMO through :class:`SumoTraffic`, an
:class:`~simcore.entities.EntityProvider`. So clipping, action noise, the bicycle kernel,
the collision tests (course, traffic, the other learned car), the paper's reward,
observations and the episode bookkeeping are the batched env's own code: an episode here
is the batched env's episode for the same seed and actions, with SUMO's traffic as the
entities (with no traffic, bit for bit the batched twin's).

What SUMO does (:class:`SumoTraffic`):

* episode start (the world's ``reset``, after the cars' starts are drawn): SUMO reloads
  with the episode's SUMO seed, the learned cars are inserted at their starts, SUMO takes
  one step (which inserts the initial traffic at random free positions), and traffic
  within ``traffic.start_clearance`` of a car, or within ``start_clearance_behind`` behind
  it, is removed so nobody starts inside braking distance;
* every step (after the kernel moved the cars): the moving cars' poses are written into
  SUMO (front bumper, SUMO's reference point) with ``vehicle.moveToXY(keepRoute=2)``, so
  SUMO's traffic sees them, follows them, brakes for them and changes lanes around them;
  SUMO advances one step of ``dt * seconds_per_unit`` seconds, and every traffic vehicle's
  pose, speed and size (oriented boxes of each vehicle's size) become the world's entities;
* a car that reached its goal or broke is frozen and removed from SUMO after the step (no
  longer an obstacle, as in the other hosts).

Hitting traffic is collision kind ``"traffic"`` (``collision_penalty``, as for the road
edge; precedence road edge, traffic, other car).

Random draws: the world's generator in the batched env's order; SUMO's own seed for each
episode comes from a second generator seeded from the same seed (``[seed,
TRAFFIC_SEED_STREAM]``), so traffic never shifts the learned cars' draws.

Others part: with ``traffic.observe = false`` (default) it holds the other learned cars
(K = N - 1: 1 for C2, 3 for C4), the layout the policies were trained on; traffic is not
observed (but collides). With ``observe = true`` it holds the K nearest road users among
the other learned cars and the traffic (K = ``num_observed_others``, default N - 1), the
core's entity observation; traffic vehicles have ``w = 0``.

Learned cars: one SUMO vehicle per agent of the scenario file's lane change, id
``learned.<agent>`` (:func:`vehicle_ids`), of vType ``learned_<agent>``.

Measurements for evaluation (see :mod:`evaluation.sumo.safety`): :attr:`traffic` holds
this step's traffic vehicles (paper units, plus desired speeds in m/s) and
:attr:`traffic_stats` accumulates vehicle-steps, speeds, delay and traffic-only
collisions over the episode. :meth:`traffic_baseline` replays an episode's traffic
without the learned cars, to measure the delay they impose.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from itertools import chain
from typing import Any

import numpy as np
from gymnasium import spaces

from lanechange.scenario import AGENT_NAMES
from simcore.adapters import ParallelView
from simcore.entities import EntityBatch, EntityProvider
from simcore.geometry import boxes_overlap
from simcore.kinematics import HEADING, STATE_DIM, V, X, Y, wrap_angle
from sumo_scenarios.backend import Simulation, sumo_args
from sumo_scenarios.network import ROUTE, NetworkFiles, ensure_network
from sumo_scenarios.scenario_file import ScenarioFile

TRAFFIC_SEED_STREAM = 0x5C3D0
"""Second word of the seed of the generator that draws SUMO's per-episode seeds."""



def vehicle_ids(agent_names: tuple[str, ...]) -> tuple[str, ...]:
    """The SUMO vehicle ids of the learned cars, one per agent: ``learned.<agent>``."""
    return tuple(f"learned.{agent}" for agent in agent_names)


VEHICLE_IDS = vehicle_ids(AGENT_NAMES)
"""The learned cars' SUMO ids of C2 and C2-fixed (an env's own: :attr:`SumoTraffic.vehicle_ids`)."""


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


class SumoTraffic(EntityProvider):
    """SUMO as the world's entity provider (see the module docstring): owns the
    simulation, the learned cars' SUMO vehicles and the traffic read back each step.

    Args:
        scenario: the scenario file (network, routes, units, traffic options).
        lane: its lane change (the learned cars' kinematics and footprint).
        traffic_level: the level whose routes are loaded.
        simulation: the libsumo / TraCI connection.
        capacity: entity slots (the most traffic vehicles on the road at once; more is an
            :class:`~simcore.entities.EntityError` naming this argument).
        sumo_options: extra SUMO command-line options.
    """

    def __init__(
        self,
        scenario: ScenarioFile,
        lane: Any,
        traffic_level: str,
        simulation: Simulation,
        *,
        capacity: int,
        cache_dir: str | None = None,
        sumo_options: tuple[str, ...] = (),
    ) -> None:
        self.scenario_file = scenario
        self.lane = lane
        self.vehicle_ids = vehicle_ids(lane.agent_names)
        self.capacity = capacity
        self.observed = scenario.traffic.observe
        self.sim = simulation
        self.files: NetworkFiles = ensure_network(scenario, cache_dir)
        self._routes = self.files.routes_for(traffic_level)
        units = scenario.units
        self._m = units.metres_per_unit
        self._s = units.seconds_per_unit
        self.step_length = lane.kinematics.dt * self._s
        self._sumo_options = sumo_options
        self.half_length = 0.5 * lane.shape.length
        self.half_width = 0.5 * lane.shape.width
        self.traffic_rng = np.random.default_rng()
        self.in_sumo = np.zeros(lane.num_agents, dtype=bool)
        self.insert_learned = True
        self.traffic = TrafficSnapshot()
        self.traffic_stats = new_traffic_stats()
        self.sumo_seed: int | None = None
        self._cars = np.zeros((lane.num_agents, STATE_DIM))  # the learned cars' states of the last call
        self._constants: Any = None
        self._vars: list[int] = []
        self._vehicle_constants: dict[str, tuple[float, float, float]] = {}  # length, width, max speed

    # ------------------------------------------------------------------ provider hooks
    def seed(self, seed: int | None) -> None:
        if seed is not None:
            self.traffic_rng = np.random.default_rng([seed, TRAFFIC_SEED_STREAM])

    def reset(self, starts: np.ndarray, goals: np.ndarray, rows: np.ndarray, out: EntityBatch) -> None:
        self._cars = starts[0]
        self.traffic_stats = new_traffic_stats()
        self.sumo_seed = int(self.traffic_rng.integers(0, 2**31 - 1))
        api = self._start_simulation(self.sumo_seed)
        self.in_sumo[:] = False
        with self.sim.errors("starting the episode"):
            if self.insert_learned:
                self._insert_learned(api)
            api.simulationStep()
            self._pull_traffic(api)
            self._clear_start(api)
        self.write(out)

    def step(self, state: np.ndarray, moving: np.ndarray, out: EntityBatch) -> None:
        self._cars = state[0]
        sim = self.sim
        api = sim.api
        try:
            self._place_learned(api, moving[0] & self.in_sumo)
            api.simulationStep()
            self._pull_traffic(api)
            self._accumulate_traffic_stats(api)
        except sim.exceptions as error:
            raise sim.error(error, "simulating a step") from error
        self.write(out)

    def write(self, out: EntityBatch) -> None:
        """The traffic snapshot as the world's entities (env 0)."""
        snap = self.traffic
        try:
            out.write(0, snap.state, snap.half_length, snap.half_width)
        except ValueError as error:
            raise type(error)(f"{error} (SUMO traffic: pass a larger entity_capacity to the env)") from None

    def remove_finished(self, active: np.ndarray) -> None:
        """Take the cars that are no longer active (``[N]``) out of SUMO."""
        gone = ~active & self.in_sumo
        if not gone.any():
            return
        sim = self.sim
        try:
            for i in np.flatnonzero(gone):
                sim.api.vehicle.remove(self.vehicle_ids[i])
                self.in_sumo[i] = False
        except sim.exceptions as error:
            raise sim.error(error, "removing finished cars") from error

    # ------------------------------------------------------------------ SUMO I/O
    def _start_simulation(self, sumo_seed: int) -> Any:
        args = sumo_args(
            self.files.net,
            self._routes,
            step_length=self.step_length,
            seed=sumo_seed,
            lateral_resolution=self.scenario_file.sumo.lateral_resolution,
            max_depart_delay=self.scenario_file.sumo.max_depart_delay,
            extra=self._sumo_options,
        )
        self.sim.start_or_load(args)
        self._vehicle_constants.clear()  # ids repeat between episodes
        api = self.sim.api
        if self._constants is None:
            tc = self.sim._module.constants
            self._constants = tc
            # what changes every step is subscribed; a vehicle's size and maximum speed are
            # read once, when it departs (fewer values for libsumo to convert each step)
            self._vars = [tc.VAR_POSITION, tc.VAR_SPEED, tc.VAR_ANGLE, tc.VAR_ALLOWED_SPEED]
        return api

    def _place_learned(self, api: Any, rows: np.ndarray) -> None:
        """Move the learned cars of ``rows`` to their poses: SUMO's reference point is the
        front bumper (metres), its angle is in degrees clockwise from north."""
        m, hl = self._m, self.half_length
        for i, ((x, y, _, _, h), place) in enumerate(zip(self._cars.tolist(), rows.tolist(), strict=True)):
            if place:
                fx, fy = (x + hl * math.cos(h)) * m, (y + hl * math.sin(h)) * m
                api.vehicle.moveToXY(self.vehicle_ids[i], "", -1, fx, fy, 90.0 - math.degrees(h), keepRoute=2)

    def _insert_learned(self, api: Any) -> None:
        for i, agent in enumerate(self.lane.agent_names):
            api.vehicle.add(self.vehicle_ids[i], ROUTE, typeID=f"learned_{agent}", depart="now", departSpeed="0")
        self.in_sumo[:] = True
        self._place_learned(api, self.in_sumo)

    def _pull_traffic(self, api: Any) -> None:
        """Subscribe new traffic vehicles and read every traffic vehicle's pose and speed."""
        constants = self._vehicle_constants
        for vid in api.simulation.getDepartedIDList():
            if not vid.startswith("learned."):
                api.vehicle.subscribe(vid, self._vars)
                vehicle = api.vehicle
                constants[vid] = (vehicle.getLength(vid), vehicle.getWidth(vid), vehicle.getMaxSpeed(vid))
        results = api.vehicle.getAllSubscriptionResults()
        if not results:
            self.traffic = TrafficSnapshot()
            return
        tc = self._constants
        pos, spd, ang, allowed = tc.VAR_POSITION, tc.VAR_SPEED, tc.VAR_ANGLE, tc.VAR_ALLOWED_SPEED
        snap = self.traffic
        snap.ids = list(results)
        count = len(results)
        values = chain.from_iterable(
            (*r[pos], r[spd], r[ang], *constants[vid], r[allowed]) for vid, r in results.items()
        )  # per vehicle: x, y, speed, angle, length, width, max speed, allowed speed (SUMO units)
        raw = np.fromiter(values, dtype=np.float64, count=8 * count).reshape(count, 8)
        heading = np.radians(90.0 - raw[:, 3])
        half_length_m = 0.5 * raw[:, 4]
        state = np.zeros((len(raw), STATE_DIM))
        state[:, X] = (raw[:, 0] - half_length_m * np.cos(heading)) / self._m
        state[:, Y] = (raw[:, 1] - half_length_m * np.sin(heading)) / self._m
        state[:, V] = raw[:, 2] * (self._s / self._m)
        state[:, HEADING] = wrap_angle(heading)
        snap.state = state
        snap.half_length = half_length_m / self._m
        snap.half_width = 0.5 * raw[:, 5] / self._m
        snap.radius = np.hypot(snap.half_length, snap.half_width)
        snap.speed_mps = raw[:, 2]
        snap.desired_mps = np.minimum(raw[:, 7], raw[:, 6])

    def _clear_start(self, api: Any) -> None:
        """Remove traffic inside the start clearance of each learned car."""
        snap = self.traffic
        if snap.count == 0:
            return
        opts = self.scenario_file.traffic
        s = self._cars
        behind = opts.start_clearance_behind
        heading = s[:, HEADING]
        cx = s[:, X] - 0.5 * behind * np.cos(heading)
        cy = s[:, Y] - 0.5 * behind * np.sin(heading)
        t = snap.state
        hit = np.asarray(boxes_overlap(
            cx[:, None], cy[:, None], heading[:, None],
            t[None, :, X], t[None, :, Y], t[None, :, HEADING],
            self.half_length + opts.start_clearance + 0.5 * behind, self.half_width + opts.start_clearance,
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
            stats["delay_s"] += float(lost.sum()) * self.step_length
        collisions = api.simulation.getCollisions()
        if collisions:
            stats["traffic_collisions"] += sum(
                1 for c in collisions if not (c.collider.startswith("learned.") or c.victim.startswith("learned."))
            )

    def replay_without_learned(self, steps: int) -> None:
        """Advance SUMO ``steps`` steps with no learned car in it, accumulating the stats."""
        api = self.sim.api
        with self.sim.errors("replaying traffic without the learned cars"):
            for _ in range(steps):
                api.simulationStep()
                self._pull_traffic(api)
                self._accumulate_traffic_stats(api)

    def close(self) -> None:
        self.sim.close()
        self.in_sumo[:] = False
        self._constants = None


DEFAULT_ENTITY_CAPACITY = 128
"""Traffic vehicles the world keeps slots for (the shipped heavy level has far fewer at once)."""


class SumoLaneChangeEnv(ParallelView):
    """A lane change (C2, C2-fixed, C3, C4: one SUMO vehicle per learned car) hosted in SUMO with
    background traffic (see the module docstring)."""

    def __init__(
        self,
        scenario: ScenarioFile,
        traffic: str | None = None,
        backend: str = "libsumo",
        *,
        gui: bool = False,
        cache_dir: str | None = None,
        sumo_options: tuple[str, ...] = (),
        entity_capacity: int = DEFAULT_ENTITY_CAPACITY,
        render_mode: str | None = None,
    ) -> None:
        if isinstance(entity_capacity, bool) or not isinstance(entity_capacity, int) or entity_capacity < 1:
            raise ValueError(f"entity_capacity must be an integer >= 1, got {entity_capacity!r}")
        self.scenario_file = scenario
        self.traffic_level = scenario.traffic.default if traffic is None else traffic
        scenario.level(self.traffic_level)  # unknown level -> ValueError naming the levels
        self.backend = backend
        self.lane = scenario.lanechange_scenario()
        self.observe_traffic = scenario.traffic.observe
        if self.observe_traffic and self.lane.num_observed_others is None:
            # K = N - 1 by default: the other cars' slots, now shared with the nearest vehicles
            import dataclasses

            self.lane = dataclasses.replace(self.lane, num_observed_others=self.lane.num_agents - 1)
        sim = Simulation(backend, gui=gui)  # checks backend and gui before any file is written
        step_length = self.lane.kinematics.dt * scenario.units.seconds_per_unit
        # sumo-gui plays in real time (its --delay is the wall time per step, in ms)
        gui_options = ("--delay", f"{1000.0 * step_length:.0f}") if gui else ()
        self.provider = SumoTraffic(
            scenario, self.lane, self.traffic_level, sim,
            capacity=entity_capacity, cache_dir=cache_dir, sumo_options=(*gui_options, *sumo_options),
        )  # fmt: skip
        from lanechange.render import WorldRenderer

        super().__init__(
            self.lane, name=f"sumo_{scenario.name}_{self.traffic_level}_v0", entities=self.provider,
            render_mode=render_mode, render_fn=WorldRenderer() if render_mode is not None else None,
        )
        self.files = self.provider.files
        self.layout = self.batched.layout
        self.episode_seed: int | None = None
        self._half_length, self._half_width = self.provider.half_length, self.provider.half_width
        self._step_length = self.provider.step_length
        bound = self._observation_bound()
        self._obs_space = spaces.Box(-bound, bound, shape=(self.layout.size,), dtype=np.float32)
        self.observation_spaces = {a: self._obs_space for a in self.possible_agents}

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
            t.max_speed / (sf.units.metres_per_unit / sf.units.seconds_per_unit)
            for t in sf.vehicle_types
            if self.observe_traffic
        ]
        return float(2.0 * extent + max(speeds) + 1.0)

    # ------------------------------------------------------------------ the world's arrays
    @property
    def cars(self) -> np.ndarray:
        """``[1, N, 5]`` the learned cars' true states (paper units; the world's array)."""
        return self.batched.state

    @property
    def goals(self) -> np.ndarray:
        return self.batched.goals

    @property
    def obs(self) -> np.ndarray:
        """``[1, N, D]`` the cars' float64 observations (the world's buffer)."""
        return self.batched.obs

    @property
    def active(self) -> np.ndarray:
        return self.batched.active

    @property
    def reached(self) -> np.ndarray:
        return self.batched.reached

    @property
    def broken(self) -> dict[str, np.ndarray]:
        """``{kind: [1, N]}`` per collision kind (:data:`simcore.batched_env.COLLISION_KINDS`)."""
        return self.batched.broken_by_kind()

    @property
    def steps(self) -> int:
        return int(self.batched.steps[0])

    @property
    def rng(self) -> np.random.Generator:
        return self.batched.rng

    @property
    def traffic(self) -> TrafficSnapshot:
        return self.provider.traffic

    @property
    def traffic_stats(self) -> dict[str, float]:
        return self.provider.traffic_stats

    @property
    def in_sumo(self) -> np.ndarray:
        return self.provider.in_sumo

    @property
    def sumo_seed(self) -> int | None:
        return self.provider.sumo_seed

    # ------------------------------------------------------------------ API
    def reset(
        self, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Start an episode; ``seed`` re-seeds the learned cars' draws and SUMO's seeds."""
        self.episode_seed = seed
        return super().reset(seed=seed, options=options)

    def step(self, actions: Mapping[str, Any]) -> tuple[dict[str, Any], ...]:
        out = super().step(actions)
        self.provider.remove_finished(self.batched.active[0])
        return out

    def traffic_baseline(self, seed: int, steps: int) -> dict[str, float]:
        """Traffic statistics of the episode ``reset(seed)`` starts, over ``steps`` steps,
        with the learned cars absent from SUMO (same SUMO seed, same start clearance).

        The difference to the episode's own :attr:`traffic_stats` is the delay the learned
        cars impose. Leaves the env finished: call ``reset`` before stepping again.
        """
        self.provider.insert_learned = False
        try:
            self.reset(seed=seed)
        finally:
            self.provider.insert_learned = True
        self.agents = []
        self.provider.replay_without_learned(steps)
        return dict(self.traffic_stats)

    def sumo_positions(self) -> np.ndarray:
        """``[N, 2]`` the learned cars' centres as SUMO reports them, in paper units (NaN
        where a car is not in SUMO). For parity tests and debugging (one query per car)."""
        out = np.full((self.lane.num_agents, 2), np.nan)
        api = self.simulation.api
        m, hl = self.scenario_file.units.metres_per_unit, self._half_length
        for i in np.flatnonzero(self.in_sumo):
            vid = self.provider.vehicle_ids[i]
            fx, fy = api.vehicle.getPosition(vid)
            h = math.radians(90.0 - api.vehicle.getAngle(vid))
            out[i] = (fx / m - hl * math.cos(h), fy / m - hl * math.sin(h))
        return out

    def close(self) -> None:
        """Close SUMO (no process or libsumo state is left); the env may be reset again."""
        self.provider.close()
        self.agents = []

    @property
    def simulation(self) -> Simulation:
        return self.provider.sim
