"""Batched background traffic: an entity provider that drives every vehicle of every env in one compiled pass.

:class:`BatchedTraffic` is an :class:`~simcore.entities.EntityProvider` for a multi-lane
road of ``lanes`` lanes from ``road_start`` to ``road_end`` (paper units; the learned cars'
course lies inside). On a straight road (``curvature = 0``) it runs along +x and lane ``l``
has its centre at ``y = (l + 0.5) * lane_width``. A curved road (``curvature != 0``, the arc
over road ``s`` in ``[0, arc_length]``) is SUMO's: a straight approach along +x, the arc,
and a straight exit along its end tangent (:class:`simcore.road_frame.RoadFrame`); every
position below ("x") is then the vehicle's lane's own arc length (``l = s`` before the arc,
``g = 1 - curvature d`` of it per unit of ``s`` on it), so gaps, speeds, the inflow, the exit
and the start density are real lengths along each lane, the learned cars enter at their
lane's ``l`` of their road ``s`` with their speed along the road, MOBIL compares lanes at the
same ``s`` (the same angle), the narrowings' ``x_from, x_to`` are road ``s``, and each step
writes every vehicle's world ``x, y`` and the road's heading into the entity batch (the
straight road skips all of it, bit for bit). Every step it advances all ``E x M`` vehicle
slots at once, with no Python loop over envs or vehicles:

* **car following**: the Intelligent Driver Model (Treiber, Hennecke and Helbing 2000),
  ``acc = a [1 - (v / v0)^delta - (s* / s)^2]``, ``s* = s0 + max(0, v T + v dv / (2 sqrt(a b)))``,
  floored at ``-emergency_decel`` (as SUMO caps braking). The *leader* is the nearest road
  user ahead in the same lane among the traffic **and the moving learned cars**; a learned
  car counts, with its speed along x, only in the lane its centre is in (``learned_car_lanes =
  "centre"``, the default, as SUMO's lane-based model places a vehicle moved with
  ``moveToXY``) or in every lane its footprint overlaps (``"footprint"``: a car half-way
  across leads in both lanes, so the follower it is leaving does not drive into its rear
  corner; docs/traffic.md compares the two with SUMO). The speed and position
  update is SUMO's default (Euler): ``v' = max(0, v + acc dt)``, ``x' = x + v' dt``.
  Leaders are found by sorting each env's road users by ``(lane, x)`` (an insertion sort
  started from the last step's order): the leader of a vehicle is the next one in its lane's run.
* **lane changes**: MOBIL (Kesting, Treiber and Helbing 2007). A vehicle considers the
  lanes beside it once every ``lane_change_interval`` (staggered over the slots, as
  highway-env's ``LANE_CHANGE_DELAY`` does): it changes when the gap there is free (no
  overlap with the new leader or follower), the new follower would brake no harder than
  ``safe_decel`` (its own IDM, or the changer's parameters when the follower is a learned
  car), the changer itself no harder than ``safe_decel``, and the incentive
  ``acc~ - acc + p (dacc_new_follower + dacc_old_follower) + bias`` exceeds ``threshold``
  (``bias`` = ``keep_right`` towards lane 0, minus it away from it; a learned car's
  acceleration change is not counted, it is not driven by the model). The change is
  instantaneous, as SUMO's default (``--lanechange.duration 0``); at most one vehicle per
  env changes lanes per step, so two changers never meet in one gap.
* **entry and exit**: each lane has an inflow (vehicles per time unit; exponential or even
  headways). An arriving vehicle enters with its rear at ``road_start`` at its desired
  speed when the IDM would not brake harder than its comfortable ``decel`` behind the
  last road user of the lane (SUMO's ``departSpeed="desired"`` insertion check, in the
  IDM's terms); otherwise it waits, and is dropped after ``max_depart_delay``. A vehicle
  whose rear passes ``road_end`` leaves, and its slot is reused.
* **episode start**: ``round(density * lane length)`` vehicles per lane (as the SUMO routes
  of the same level) at random positions with at least each vehicle's ``min_gap`` between
  neighbours (uniform order statistics over the free length), at their desired speed;
  then the vehicles within ``start_clearance`` of a learned car, or ``start_clearance_behind``
  behind it, are removed (as the SUMO host does).
* **lane drops** (``narrowings``): stretches ``[x_from, x_to)`` of the road where only the
  lanes below ``open_lanes`` exist (the top ones end, as a road segment of fewer lanes). The
  start of a closed stretch ahead is a standing obstacle in the IDM of a vehicle in that lane
  (the usual way to drive a lane drop with IDM and MOBIL, as in Treiber's on-ramp): it
  brakes towards it, and the obstacle's growing braking term is MOBIL's incentive to merge.
  Strategic changes, as SUMO's LC2013 leaves a lane that does not continue: a vehicle whose
  lane ends within ``strategic_lookahead`` is a MOBIL candidate every step, a change towards
  a lane that ends later gains ``strategic_bias``, and no vehicle changes into a lane that
  ends sooner than its own (``strategic_bias = 0``: none of it).
  A change into a lane closed beside the vehicle's footprint is not allowed, a lane closed
  at the road's start gets no inflow, and the start population leaves out the vehicles
  placed on a closed stretch. A lane's ``density`` is per length of the whole lane, so a
  lane closed over part of it starts with proportionally fewer vehicles.
* **vehicle types**: drawn by ``share``; each vehicle's desired speed is
  ``min(max_speed, speed_limit * f)`` with a speed factor ``f ~ N(speed_factor, speed_dev)``
  clipped to ``[0.2, 2]`` (SUMO's default ``speedFactor`` bounds).

Why hand-written: highway-env's ``IDMVehicle`` / MOBIL are per-vehicle Python objects
(thousands of times too slow for 1024 envs x 20 vehicles per step) and SUMO is one
simulation per process; this is the same model family, run over the whole batch. The
per-step loops (the sort, IDM, MOBIL, the update, the arrivals, an episode's placement) are
numba kernels in :mod:`simcore.traffic_kernels` (why: its docstring); this module holds the
model's configuration, the random draws and the provider's state.

Random draws come from the provider's own ``numpy`` generator, re-seeded by :meth:`seed`
(the world calls it with its own seed, at construction and at ``reset(seed=...)``), so the
learned cars' draws never shift. The parameters are a typed, validated
:class:`TrafficConfig` (:class:`TrafficConfigError` names the field and its allowed range).
:attr:`BatchedTraffic.stats` counts entries, exits, lane changes and dropped arrivals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from simcore.config import ConfigError, bounded, choice, validate
from simcore.entities import EntityBatch, EntityError, EntityProvider
from simcore.kinematics import HEADING, V, X, Y
from simcore.road_frame import RoadFrame, RoadFrameError, check_curvature
from simcore.traffic_kernels import (
    NO_GAP,
    PARAMS,
    arrivals_into,
    closed_into,
    follow_and_change,
    place_start_into,
    set_vehicles_into,
)

TRAFFIC_SEED_STREAM = 0x7AFF1C
"""Second word of the provider's seed (``default_rng([seed, TRAFFIC_SEED_STREAM])``)."""

SPEED_FACTOR_BOUNDS = (0.2, 2.0)
"""SUMO's default bounds of a vehicle's speed factor."""


class TrafficConfigError(ConfigError):
    """The traffic parameters are invalid; the message names the field and its allowed range."""


def _validate(config: Any) -> None:
    """The fields' own ranges (:func:`simcore.config.validate`), as a :class:`TrafficConfigError`."""
    try:
        validate(config)
    except ConfigError as error:
        raise TrafficConfigError(str(error)) from None


@dataclass(frozen=True)
class VehicleClass:
    """One traffic vehicle type in the world's units (paper lengths and times)."""

    name: str = "car"
    share: float = bounded(1.0, 0.0, None, lo_open=True, doc="relative frequency in the mix")
    length: float = bounded(4.5 / 3.5, 0.0, None, lo_open=True, doc="vehicle length")
    width: float = bounded(1.8 / 3.5, 0.0, None, lo_open=True, doc="vehicle width")
    accel: float = bounded(2.6 / 3.5, 0.0, None, lo_open=True, doc="IDM a: maximum acceleration")
    decel: float = bounded(4.5 / 3.5, 0.0, None, lo_open=True, doc="IDM b: comfortable deceleration")
    emergency_decel: float = bounded(9.0 / 3.5, 0.0, None, lo_open=True, doc="largest deceleration")
    time_headway: float = bounded(1.0, 0.0, None, lo_open=True, doc="IDM T: desired time headway")
    min_gap: float = bounded(2.5 / 3.5, 0.0, None, doc="IDM s0: standstill gap to the leader")
    max_speed: float = bounded(13.89 / 3.5, 0.0, None, lo_open=True, doc="top speed")
    delta: float = bounded(4.0, 0.0, None, lo_open=True, doc="IDM acceleration exponent")
    speed_factor: float = bounded(1.0, 0.0, None, lo_open=True, doc="mean multiplier of the speed limit")
    speed_dev: float = bounded(0.1, 0.0, None, doc="standard deviation of the speed factor")
    politeness: float = bounded(0.3, 0.0, 1.0, doc="MOBIL p")
    threshold: float = bounded(0.2 / 3.5, 0.0, None, doc="MOBIL acceleration gain threshold")
    keep_right: float = bounded(0.0, 0.0, None, doc="MOBIL bias towards lane 0 (acceleration)")
    safe_decel: float = bounded(4.5 / 3.5, 0.0, None, lo_open=True, doc="MOBIL b_safe")

    def __post_init__(self) -> None:
        _validate(self)
        if self.emergency_decel < self.decel:
            raise TrafficConfigError(
                f"config field 'VehicleClass.emergency_decel' = {self.emergency_decel} of {self.name!r} must be "
                f">= its decel {self.decel}; allowed [{self.decel}, inf)"
            )

    @property
    def spacing(self) -> float:
        """Road length one standing vehicle takes: its length plus its minimum gap."""
        return self.length + self.min_gap


LEARNED_CAR_LANES = ("centre", "footprint")
"""The rules for the lanes in which the traffic sees a learned car (``TrafficConfig.learned_car_lanes``)."""


@dataclass(frozen=True)
class TrafficConfig:
    """Everything :class:`BatchedTraffic` needs, in the world's units (lengths in paper
    units, times in paper time units; per-lane tuples have one value per lane, lane 0 at
    the bottom, or one value for all lanes)."""

    lanes: int = bounded(4, 1, None, doc="number of lanes")
    lane_width: float = bounded(1.0, 0.0, None, lo_open=True, doc="lane width")
    road_start: float = bounded(-20.0, None, None, doc="x of the upstream end, where traffic enters")
    road_end: float = bounded(20.0, None, None, doc="x of the downstream end, where traffic leaves")
    speed_limit: float = bounded(2.0, 0.0, None, lo_open=True, doc="lane speed")
    dt: float = bounded(0.1, 0.0, None, lo_open=True, doc="time step")
    vehicle_types: tuple[VehicleClass, ...] = (VehicleClass(),)
    density: tuple[float, ...] = bounded((0.0,), 0.0, None, doc="vehicles per length unit and lane at the start")
    inflow: tuple[float, ...] = bounded((0.0,), 0.0, None, doc="vehicles per time unit entering each lane")
    insertion: str = choice("poisson", ("poisson", "uniform"), doc="inflow headways: exponential or even")
    populate: bool = True
    max_depart_delay: float = bounded(5.0, 0.0, None, doc="time an arrival waits for room before it is dropped")
    start_clearance: float = bounded(0.5, 0.0, None, doc="clearance around each learned car at an episode start")
    start_clearance_behind: float = bounded(4.0, 0.0, None, doc="extra clearance behind each learned car")
    lane_change: bool = True
    lane_change_interval: float = bounded(1.0, 0.0, None, lo_open=True, doc="time between a vehicle's MOBIL checks")
    capacity: int | None = None
    observed: bool = True
    learned_car_lanes: str = choice(
        "centre", LEARNED_CAR_LANES,
        doc="lanes where a learned car leads: every lane its footprint overlaps, or its centre's lane only",
    )
    strategic_bias: float = bounded(
        1.0, 0.0, None, doc="lane drops: MOBIL bias towards a lane that ends later (acceleration; 0: none)"
    )
    strategic_lookahead: float = bounded(
        float("inf"), 0.0, None, lo_open=True, allow_inf=True,
        doc="lane drops: how far ahead a lane's end makes its vehicles leave it (inf: anywhere on the road)",
    )
    narrowings: tuple[tuple[float, float, int], ...] = ()
    """Lane drops: ``(x_from, x_to, open_lanes)``, over ``[x_from, x_to)`` only lanes ``0 ..
    open_lanes - 1`` exist (``x_from`` may be ``-inf``, ``x_to`` ``inf``: to the road's ends;
    in road ``s`` on a curved road)."""
    curvature: float = bounded(0.0, None, None, doc="curvature of the road's arc (1 / radius of its bottom edge)")
    arc_length: float = bounded(0.0, 0.0, None, doc="road s length of the arc, which starts at s = 0")

    def __post_init__(self) -> None:
        _validate(self)
        if self.road_end <= self.road_start:
            raise TrafficConfigError(
                f"config field 'TrafficConfig.road_end' = {self.road_end} must be > road_start {self.road_start}; "
                f"allowed ({self.road_start}, inf)"
            )
        try:
            check_curvature(self.curvature, self.arc_length, self.lanes * self.lane_width, "TrafficConfig.curvature")
        except RoadFrameError as error:
            raise TrafficConfigError(str(error)) from None
        for name in ("density", "inflow"):
            values = getattr(self, name)
            if len(values) not in (1, self.lanes):
                raise TrafficConfigError(
                    f"config field 'TrafficConfig.{name}' = {list(values)} must have 1 or {self.lanes} (lanes) values"
                )
        for k, item in enumerate(self.narrowings):
            ok = isinstance(item, tuple) and len(item) == 3
            if ok:
                x_from, x_to, open_lanes = item
                ok = (not isinstance(open_lanes, bool) and isinstance(open_lanes, int) and 1 <= open_lanes < self.lanes
                      and not math.isnan(x_from) and not math.isnan(x_to) and x_from < x_to)
            if not ok:
                raise TrafficConfigError(
                    f"config field 'TrafficConfig.narrowings[{k}]' = {item!r} must be (x_from, x_to, open_lanes) with "
                    f"x_from < x_to and open_lanes an integer in [1, {self.lanes - 1}] (lanes - 1)"
                )
        if not self.vehicle_types:
            if any(self.lane_density) or any(self.lane_inflow):
                raise TrafficConfigError("config field 'TrafficConfig.vehicle_types' is empty but there is traffic")
        else:
            spacing = max(t.spacing for t in self.vehicle_types)
            limit = 1.0 / spacing
            for lane, (density, length) in enumerate(zip(self.lane_density, self.lane_lengths, strict=True)):
                if density * length > math.floor(length / spacing) + 1e-9:
                    raise TrafficConfigError(
                        f"config field 'TrafficConfig.density' = {density:g} in lane {lane} is more vehicles than "
                        f"the lane holds at the minimum gap (vehicle length + min_gap = {spacing:g}); "
                        f"allowed [0, {limit:g}] vehicles per length unit"
                    )
        if self.capacity is not None:
            if isinstance(self.capacity, bool) or not isinstance(self.capacity, int) or self.capacity < 1:
                raise TrafficConfigError(
                    f"config field 'TrafficConfig.capacity' = {self.capacity!r} must be an integer >= 1 or None"
                )
            need = self.initial_count
            if self.capacity < need:
                raise TrafficConfigError(
                    f"config field 'TrafficConfig.capacity' = {self.capacity} is too small for the {need} vehicles "
                    f"an episode starts with; allowed [{need}, inf)"
                )

    @property
    def road_length(self) -> float:
        return self.road_end - self.road_start

    @property
    def frame(self) -> RoadFrame:
        """The road's frame: lane lengths and world positions of road coordinates (:mod:`simcore.road_frame`)."""
        return RoadFrame(self.curvature, self.arc_length, self.lane_width, self.lanes)

    @property
    def lane_lengths(self) -> tuple[float, ...]:
        """Each lane's own length from ``road_start`` to ``road_end`` (the road length on a straight road)."""
        if self.curvature == 0.0:
            return (self.road_length,) * self.lanes
        return tuple(float(v) for v in self.frame.lane_lengths(self.road_start, self.road_end))

    @property
    def lane_density(self) -> tuple[float, ...]:
        return tuple(self.density) * self.lanes if len(self.density) == 1 else tuple(self.density)

    @property
    def lane_inflow(self) -> tuple[float, ...]:
        return tuple(self.inflow) * self.lanes if len(self.inflow) == 1 else tuple(self.inflow)

    @property
    def lane_counts(self) -> tuple[int, ...]:
        """Vehicles per lane at an episode start (``round(density * lane length)``, 0 without populate)."""
        if not self.populate:
            return (0,) * self.lanes
        return tuple(round(d * length) for d, length in zip(self.lane_density, self.lane_lengths, strict=True))

    @property
    def initial_count(self) -> int:
        return sum(self.lane_counts)

    @property
    def slots(self) -> int:
        """Entity slots per env: ``capacity``, or by default the start population plus a
        quarter of it and one per lane for fluctuations (an arrival that finds no free slot
        waits like a blocked one, counted in ``stats["dropped_no_slot"]`` if dropped)."""
        if self.capacity is not None:
            return self.capacity
        n = self.initial_count
        return max(1, n + (n + 3) // 4 + self.lanes) if n or any(self.lane_inflow) else 0


class BatchedTraffic(EntityProvider):
    """Background traffic of a straight or curved multi-lane road for every env (module docstring).

    Args:
        config: the validated parameters (world units).
        agent_half_length, agent_half_width: half the learned cars' length and width (their
            extent as leaders and in the start clearance).
        seed: seeds the provider's generator (the world re-seeds it with its own seed).
    """

    PARAMS = PARAMS

    def __init__(
        self, config: TrafficConfig, agent_half_length: float, agent_half_width: float, *, seed: int | None = None
    ) -> None:
        if not isinstance(config, TrafficConfig):
            raise TypeError(f"config must be a TrafficConfig, got {type(config).__name__}")
        self.config = config
        self.capacity = config.slots
        self.observed = config.observed
        self.agent_half_length = float(agent_half_length)
        self.agent_half_width = float(agent_half_width)
        self.rng = np.random.default_rng(None if seed is None else [seed, TRAFFIC_SEED_STREAM])
        types = config.vehicle_types
        self._delta4 = all(t.delta == 4.0 for t in types)
        shares = np.array([t.share for t in types]) if types else np.ones(1)
        self._cum_share = np.cumsum(shares / shares.sum())
        self._cum_share[-1] = 1.0
        self._table: dict[str, np.ndarray] = {}
        for name in ("length", "width", "accel", "decel", "emergency_decel", "time_headway", "min_gap",
                     "max_speed", "delta", "speed_factor", "speed_dev", "politeness", "threshold", "keep_right",
                     "safe_decel"):  # fmt: skip
            self._table[name] = np.array([getattr(t, name) for t in types]) if types else np.ones(1)
        self._table["inv_two_sqrt_ab"] = 1.0 / (2.0 * np.sqrt(self._table["accel"] * self._table["decel"]))
        # [len(PARAMS), types]: each type's parameters (inv_v0, per vehicle, is set from its own desired speed)
        self._type_params = np.stack([np.zeros_like(self._table["accel"]) if name == "inv_v0" else self._table[name]
                                      for name in self.PARAMS])  # fmt: skip
        self._lane_counts = np.array(config.lane_counts, dtype=np.int64)
        self._inflow = np.array(config.lane_inflow, dtype=np.float64)
        self._narrow = bool(config.narrowings)
        # the road frame (public, :mod:`simcore.road_frame`): positions along a lane are its own
        # length (road s on a straight road)
        self.frame = config.frame
        self._curved = self.frame.curved
        # what the compiled step and arrivals need of the frame: per-lane g, radius and arc end,
        # and 1 / curvature (unused on a straight road)
        self._lane_scale, self._lane_radius, self._lane_arc_end = self.frame.lane_tables()
        self._inv_curvature = 1.0 / self.frame.curvature if self._curved else 0.0
        every_lane = np.arange(config.lanes + 1)  # the last: an empty slot's
        self._lane_start = self.frame.lane_position(every_lane, np.full(config.lanes + 1, config.road_start))
        self._lane_end = self.frame.lane_position(every_lane, np.full(config.lanes + 1, config.road_end))
        self._wall_from, self._wall_to = self._closed_stretches(config)
        if self._curved:
            self._wall_from = self.frame.lane_position(every_lane[:, None], self._wall_from)
            self._wall_to = self.frame.lane_position(every_lane[:, None], self._wall_to)
        if self._narrow:  # a lane closed at the road's start has no inflow
            lanes = np.arange(config.lanes)
            start = self._lane_start[:-1]
            self._inflow[self._closed_at(lanes, start, start)] = 0.0
        self._check_every = max(1, round(config.lane_change_interval / config.dt))
        self._num_envs = 0
        self.stats = self._new_stats()

    @staticmethod
    def _closed_stretches(config: TrafficConfig) -> tuple[np.ndarray, np.ndarray]:
        """``[lanes + 1, J]`` starts and ends (road s) of each lane's closed stretches (padded with
        empty ones, ``(inf, -inf)``; the last row, the lane of an empty slot, has none)."""
        per_lane: list[list[tuple[float, float]]] = [[] for _ in range(config.lanes + 1)]
        for x_from, x_to, open_lanes in config.narrowings:
            for lane in range(open_lanes, config.lanes):
                per_lane[lane].append((float(x_from), float(x_to)))
        width = max(1, *(len(stretches) for stretches in per_lane))
        starts, ends = np.full((config.lanes + 1, width), np.inf), np.full((config.lanes + 1, width), -np.inf)
        for lane, stretches in enumerate(per_lane):
            for j, (x_from, x_to) in enumerate(sorted(stretches)):
                starts[lane, j], ends[lane, j] = x_from, x_to
        return starts, ends

    def _closed_at(self, lane: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        """``lane`` is closed somewhere over ``[low, high]``."""
        lane_b, low_b, high_b = np.broadcast_arrays(
            np.asarray(lane, dtype=np.int64), np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
        )
        closed = np.empty(low_b.shape, dtype=bool)
        closed_into(closed.reshape(-1), self._wall_from, self._wall_to, lane_b.ravel(), low_b.ravel(), high_b.ravel())
        return closed

    @staticmethod
    def _new_stats() -> dict[str, int]:
        return {"entered": 0, "exited": 0, "lane_changes": 0, "dropped_blocked": 0, "dropped_no_slot": 0}

    # ------------------------------------------------------------------ state
    def _allocate(self, e: int, n: int) -> None:
        m, lanes = self.capacity, self.config.lanes
        self._num_envs, self._num_agents = e, n
        # the parameters of every slot, one [E, M] row per name of PARAMS
        self._param_rows = np.ones((len(self.PARAMS), e, m))
        self.v0 = np.ones((e, m))
        self.next_arrival = np.full((e, lanes), np.inf)
        self.pending_type = np.zeros((e, lanes), dtype=np.int64)
        self.pending_factor = np.ones((e, lanes))
        self.steps = 0
        # the pool of road users that can lead (traffic slots, then the learned cars in the
        # lane of their centre, then, with footprint lanes, the learned cars again in the other
        # lane their footprint overlaps, if any), flat over envs, with one phantom leader at the
        # end (far ahead, standing): the leader of whoever has none, so every gap is a gather
        self._footprint = self.config.learned_car_lanes == "footprint"
        p = m + (2 * n if self._footprint else n)
        self._px_flat = np.zeros(e * p + 1)
        self._pv_flat = np.zeros(e * p + 1)
        self._phl_flat = np.zeros(e * p + 1)
        self._px_flat[-1] = NO_GAP
        self._px, self._pv, self._phl = (a[:-1].reshape(e, p) for a in (self._px_flat, self._pv_flat, self._phl_flat))
        self._phl[:, m:] = self.agent_half_length
        self._phantom = e * p
        self._plane = np.zeros((e, p), dtype=np.int64)
        # the traffic's own state: views of the pool (the entity batch gets x and v each
        # step); ``lane`` is ``lanes`` for an empty slot, so it sorts after every lane
        self.lane = self._plane[:, :m]  # integers (a statement of its own, so its type stays int)
        self.x, self.v, self.hl = self._px[:, :m], self._pv[:, :m], self._phl[:, :m]
        self.lane.fill(lanes)
        self._key = np.zeros((e, p))
        lowest = float(self._lane_start[:-1].min())
        self._width = float(self._lane_end[:-1].max()) - lowest + 64.0
        self._key_offset = lowest - 16.0
        # each env's order of its pool by (lane, x), kept from step to step (the sort's warm start)
        self._order = np.tile(np.arange(p, dtype=np.int64), (e, 1))
        self._phase = np.arange(m) % self._check_every
        self._tail = np.zeros((e, lanes + 1), dtype=np.int64)
        self._acc = np.zeros((e, m))
        # the step kernel's work arrays: sorted positions, leaders, gaps, lane-drop wall gaps, walls leading
        self._kernel_scratch = (np.zeros((e, p), dtype=np.int64), np.zeros((e, m), dtype=np.int64), np.zeros((e, m)),
                                np.full((e, m), np.inf), np.zeros((e, m), dtype=bool))  # fmt: skip
        # the arrivals' output: the (env, lane) of each done arrival, and the counts
        self._arrival_done = np.zeros((e * lanes, 2), dtype=np.int64)
        self._arrival_counts = np.zeros(3, dtype=np.int64)

    _STATE_ARRAYS = ("_px_flat", "_pv_flat", "_phl_flat", "_plane", "_param_rows", "v0",
                     "next_arrival", "pending_type", "pending_factor")  # fmt: skip

    def get_state(self) -> dict[str, Any]:
        """Copies of the provider's own state (vehicles, parameters, arrival clocks, step
        counter, generator, stats): with the world's entity arrays, enough to continue exactly
        (:meth:`simcore.batched_env.BatchedMultiAgentEnv.get_state` includes it)."""
        if self._num_envs == 0:
            return {}
        return {
            "arrays": {name: getattr(self, name).copy() for name in self._STATE_ARRAYS},
            "steps": self.steps,
            "rng": self.rng.bit_generator.state,
            "stats": dict(self.stats),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned (after a reset of a world of the same shape)."""
        if not state:
            return
        if self._num_envs == 0:
            raise EntityError("restore the traffic state after the world's reset (the provider allocates there)")
        for name, value in state["arrays"].items():
            if name == "_param_by_slot":  # saved before 2026-12-24: a copy of _param_rows, no longer kept
                continue
            current = getattr(self, name)
            value = np.asarray(value)
            if value.shape != current.shape:
                raise EntityError(
                    f"saved traffic array {name!r} has shape {value.shape}, the provider has {current.shape}"
                )
            current[...] = value
        self.steps = int(state["steps"])
        self.rng.bit_generator.state = state["rng"]
        self.stats = dict(state["stats"])

    def seed(self, seed: int | None) -> None:
        if seed is not None:
            self.rng = np.random.default_rng([seed, TRAFFIC_SEED_STREAM])
        self.stats = self._new_stats()

    def _draw_types(self, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Vehicle type indices and speed factors of ``shape`` new vehicles."""
        kind = np.searchsorted(self._cum_share, self.rng.random(shape), side="right")
        np.minimum(kind, len(self._cum_share) - 1, out=kind)
        t = self._table
        factor = t["speed_factor"][kind] + t["speed_dev"][kind] * self.rng.standard_normal(shape)
        np.clip(factor, *SPEED_FACTOR_BOUNDS, out=factor)
        return kind, factor

    def _first_arrivals(self, count: int) -> np.ndarray:
        """``[count, lanes]`` time to each lane's first arrival of an episode (inf without
        inflow): exponential (memoryless) or, for even headways, a uniform phase."""
        out = np.full((count, self.config.lanes), np.inf)
        lanes = np.flatnonzero(self._inflow > 0.0)
        if len(lanes):
            mean = 1.0 / self._inflow[lanes]
            if self.config.insertion == "uniform":
                out[:, lanes] = self.rng.random((count, len(lanes))) * mean
            else:
                out[:, lanes] = self.rng.exponential(1.0, (count, len(lanes))) * mean
        return out

    def _set_vehicles(self, env: np.ndarray, slot: np.ndarray, kind: np.ndarray, factor: np.ndarray) -> np.ndarray:
        """Store the parameters of new vehicles at ``(env, slot)``; returns their desired speeds."""
        shape = np.broadcast_shapes(np.shape(env), np.shape(slot), np.shape(kind), np.shape(factor))
        env, slot, kind, factor = (np.broadcast_to(a, shape).ravel() for a in (env, slot, kind, factor))
        v0 = np.empty(len(env))
        set_vehicles_into(self._param_rows, self.v0, v0, env.astype(np.int64), slot.astype(np.int64),
                          kind.astype(np.int64), factor.astype(np.float64), self._type_params,
                          self._table["max_speed"], float(self.config.speed_limit))  # fmt: skip
        return v0.reshape(shape)

    def place(
        self,
        out: EntityBatch,
        env: int,
        x: np.ndarray | list[float],
        lane: np.ndarray | list[int],
        speed: np.ndarray | list[float] | None = None,
        kind: int = 0,
    ) -> np.ndarray:
        """Put vehicles of type index ``kind`` (speed factor 1) into free slots of env ``env``
        at centres ``x`` (road s on a curved road) in lanes ``lane`` with speeds ``speed``
        (default: desired), e.g. for a scripted scene after ``world.reset()``; returns their
        slots. No free slot raises :class:`~simcore.entities.EntityError`."""
        road_s = np.atleast_1d(np.asarray(x, dtype=np.float64))
        lane = np.broadcast_to(np.asarray(lane, dtype=np.int64), road_s.shape)
        x = self.frame.lane_position(lane, road_s) if self._curved else road_s
        if self._num_envs == 0:
            raise EntityError("place vehicles after the world's reset (the provider allocates there)")
        if np.any((lane < 0) | (lane >= self.config.lanes)) or not 0 <= kind < len(self._cum_share):
            raise EntityError(
                f"lane must be in [0, {self.config.lanes - 1}] and kind in [0, {len(self._cum_share) - 1}]"
            )
        if self._narrow:
            half = 0.5 * self._table["length"][kind]
            closed = self._closed_at(lane, x - half, x + half)
            if closed.any():
                raise EntityError(
                    f"lane {int(lane[closed][0])} is closed at x = {float(road_s[closed][0]):g} (a lane drop)"
                )
        free = np.flatnonzero(~out.mask[env])
        if len(free) < len(x):
            raise EntityError(f"{len(x)} vehicles do not fit the {len(free)} free slots of env {env}")
        slots = free[: len(x)]
        kinds = np.full(len(x), kind)
        envs = np.full(len(x), env)
        v0 = self._set_vehicles(envs, slots, kinds, np.ones(len(x)))
        self.lane[env, slots] = lane
        t = self._table
        self.x[env, slots] = x
        self.v[env, slots] = v0 if speed is None else np.broadcast_to(np.asarray(speed, float), x.shape)
        self.hl[env, slots] = 0.5 * t["length"][kinds]
        out.state[env, slots] = 0.0
        out.state[env, slots, X], out.state[env, slots, Y], out.state[env, slots, HEADING] = self._to_world(lane, x)
        out.state[env, slots, V] = v0 if speed is None else np.broadcast_to(np.asarray(speed, float), x.shape)
        out.half_length[env, slots] = 0.5 * t["length"][kinds]
        out.half_width[env, slots] = 0.5 * t["width"][kinds]
        out.mask[env, slots] = True
        return slots

    # ------------------------------------------------------------------ hooks
    def reset(self, starts: np.ndarray, goals: np.ndarray, rows: np.ndarray, out: EntityBatch) -> None:
        c = self.config
        r, n = starts.shape[0], starts.shape[1]
        if self._num_envs == 0 or self._num_agents != n:
            self._allocate(int(np.max(rows)) + 1 if len(rows) else r, n)
        if len(rows) == 0:
            return
        self.lane[rows] = c.lanes  # every slot empty
        self.next_arrival[rows] = self._first_arrivals(r)
        kind, factor = self._draw_types((r, c.lanes))
        self.pending_type[rows], self.pending_factor[rows] = kind, factor
        count = int(self._lane_counts.sum())
        if count == 0:
            return
        lane_of = np.repeat(np.arange(c.lanes), self._lane_counts)  # [n]: vehicles grouped by lane
        kind, factor = self._draw_types((r, count))
        t = self._table
        length = t["length"][kind]
        spacing = length + t["min_gap"][kind]
        # uniform order statistics over each lane's free length, plus the spacing of those behind
        u = self.rng.random((r, count))
        u += lane_of
        u.sort(axis=1)
        u -= lane_of
        starts_of = np.concatenate(([0], np.cumsum(self._lane_counts)[:-1]))
        cum = np.cumsum(spacing, axis=1)
        block_sum = np.add.reduceat(spacing, starts_of[self._lane_counts > 0], axis=1)
        lane_sum = np.zeros((r, c.lanes))
        lane_sum[:, self._lane_counts > 0] = block_sum
        before = np.concatenate((np.zeros((r, 1)), cum[:, :-1]), axis=1)
        start_cum = before[:, starts_of[lane_of]]
        lane_start = self._lane_start[lane_of]
        span = self._lane_end[lane_of] - lane_start
        rear = lane_start + u * (span - lane_sum[:, lane_of]) + (before - start_cum)
        x = rear + 0.5 * length
        world_x, y, heading = self._to_world(np.broadcast_to(lane_of, x.shape), x)
        behind = c.start_clearance_behind  # the learned cars' start clearance (the SUMO host's rule)
        clear_half_length = self.agent_half_length + c.start_clearance + 0.5 * behind
        place_start_into(
            self._plane, self._px_flat, self._pv_flat, self._phl_flat, self._param_rows, self.v0, out.state,
            out.half_length, out.half_width, out.mask, np.asarray(rows, dtype=np.int64), lane_of, x, rear,
            np.broadcast_to(world_x, x.shape), np.broadcast_to(y, x.shape), np.broadcast_to(heading, x.shape), kind,
            factor, starts, self._type_params, t["length"], t["width"], t["max_speed"], float(c.speed_limit), c.lanes,
            behind, clear_half_length, self.agent_half_width + c.start_clearance, self._narrow, self._wall_from,
            self._wall_to,
        )  # fmt: skip

    def _to_world(self, lane: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | float]:
        """World ``x, y`` and heading of lane positions ``x`` in lanes ``lane`` (on a straight
        road: ``x``, the lane's centre and 0)."""
        if self._curved:
            return self.frame.lane_to_world(lane, x)
        return x, (lane + 0.5) * self.config.lane_width, 0.0

    def step(self, state: np.ndarray, moving: np.ndarray, out: EntityBatch) -> None:
        c = self.config
        m = out.mask.shape[1]
        if m == 0:
            return
        lanes = c.lanes
        s = out.state
        mask = out.mask
        self.steps += 1
        # ---- the pool: traffic slots (its own arrays) then the moving learned cars
        px, pv, plane = self._px, self._pv, self._plane
        n = state.shape[1]
        cars = slice(m, m + n)
        if self._curved:  # road coordinates of the cars, their lane's length and the road's heading
            road_s, across = self.frame.to_road(state[..., X], state[..., Y])
            heading = state[..., HEADING] - self.frame.heading(road_s)
        else:
            road_s, across, heading = state[..., X], state[..., Y], state[..., HEADING]
        np.multiply(state[..., V], np.cos(heading), out=pv[:, cars])
        car_lane = np.floor_divide(across, c.lane_width)
        np.clip(car_lane, 0, lanes - 1, out=car_lane)
        np.copyto(car_lane, lanes, where=~moving)
        plane[:, cars] = car_lane
        px[:, cars] = self.frame.lane_position(car_lane.astype(np.int64), road_s) if self._curved else road_s
        if self._footprint:
            self._footprint_lanes(road_s, across, heading, car_lane, m, n)
        changing = c.lane_change and lanes > 1
        # ---- car following, lane changes, the Euler update (SUMO's default) and the exits, env by env
        # (simcore/traffic_kernels.py)
        changes, exits = follow_and_change(
            self._px_flat, self._pv_flat, self._phl_flat, plane, mask, self._param_rows, self._key, self._order,
            self._tail, self._acc, s, self._lane_scale, self._lane_radius, self._lane_arc_end,
            float(self.frame.arc_length), self._inv_curvature, self._wall_from, self._wall_to, self._lane_end,
            lanes, self._width, self._key_offset, c.lane_width, c.dt, self._delta4, self._narrow, self._curved,
            changing, self._phase, self.steps % self._check_every, self._narrow and c.strategic_bias > 0.0,
            c.strategic_bias, c.strategic_lookahead, *self._kernel_scratch,
        )  # fmt: skip
        self.stats["lane_changes"] += changes
        self.stats["exited"] += exits
        self._arrivals(state, moving, out)

    def _footprint_lanes(
        self, road_s: np.ndarray, across: np.ndarray, heading: np.ndarray, car_lane: np.ndarray, m: int, n: int
    ) -> None:
        """The learned cars' second pool entries: each car again, in the lane beside its
        centre's that its footprint (a box of the world's car shape, at ``heading`` to the
        road, centred at road ``road_s, across``) reaches into, or absent (lane ``lanes``)
        when it lies in one lane."""
        c = self.config
        reach = self.agent_half_length * np.abs(np.sin(heading))
        reach += self.agent_half_width * np.abs(np.cos(heading))
        low = np.floor_divide(across - reach, c.lane_width)
        high = np.floor_divide(across + reach, c.lane_width)
        np.clip(low, 0, c.lanes - 1, out=low)
        np.clip(high, 0, c.lanes - 1, out=high)
        other = np.where(low != car_lane, low, high)
        np.copyto(other, c.lanes, where=(other == car_lane) | (car_lane == c.lanes))
        second = slice(m + n, m + 2 * n)
        self._plane[:, second] = other
        if self._curved:
            self._px[:, second] = self.frame.lane_position(other.astype(np.int64), road_s)
        else:
            self._px[:, second] = self._px[:, m : m + n]
        self._pv[:, second] = self._pv[:, m : m + n]

    def _arrivals(self, state: np.ndarray, moving: np.ndarray, out: EntityBatch) -> None:
        """Advance the arrival clocks and insert the arrivals that have room (module docstring;
        :func:`simcore.traffic_kernels.arrivals_into`), then draw the next vehicle and clock of
        each lane whose arrival entered or was dropped."""
        c, t = self.config, self._table
        counts = self._arrival_counts
        counts[:] = 0
        n_done = arrivals_into(
            self.next_arrival, self.pending_type, self.pending_factor, self._tail, self._px_flat, self._pv_flat,
            self._phl_flat, self._plane, out.mask, self._param_rows, self.v0, out.state, out.half_length,
            out.half_width, self._type_params, t["length"], t["width"], t["max_speed"], self._lane_start,
            float(c.speed_limit), c.lane_width, c.dt, c.max_depart_delay, self._delta4, self._curved,
            self._lane_radius, self._lane_arc_end, self._inv_curvature, self._arrival_done, counts,
        )  # fmt: skip
        if n_done == 0:
            return
        entered, blocked, no_slot = (int(count) for count in counts)
        self.stats["entered"] += entered
        self.stats["dropped_blocked"] += blocked
        self.stats["dropped_no_slot"] += no_slot
        de, dl = self._arrival_done[:n_done].T
        self.next_arrival[de, dl] += self._headway(dl)
        self.pending_type[de, dl], self.pending_factor[de, dl] = self._draw_types((len(de),))

    def _headway(self, lane: np.ndarray) -> np.ndarray:
        """Time from one arrival to the next in each of ``lane`` (lanes with an inflow)."""
        mean = 1.0 / self._inflow[lane]
        if self.config.insertion == "uniform":
            return mean
        out: np.ndarray = self.rng.exponential(1.0, len(lane)) * mean
        return out


__all__ = ["BatchedTraffic", "TrafficConfig", "TrafficConfigError", "VehicleClass"]
