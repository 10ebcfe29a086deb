"""Batched background traffic: an entity provider that drives every vehicle of every env with numpy.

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
  Leaders are found by sorting each env's road users by ``(lane, x)`` (one ``argsort`` along
  the env axis): the leader of a vehicle is the next one in its lane's run.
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
simulation per process; this is the same model family, vectorised over the batch.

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
from simcore.geometry import boxes_overlap
from simcore.kinematics import HEADING, V, X, Y
from simcore.road_frame import RoadFrame, RoadFrameError, check_curvature

TRAFFIC_SEED_STREAM = 0x7AFF1C
"""Second word of the provider's seed (``default_rng([seed, TRAFFIC_SEED_STREAM])``)."""

SPEED_FACTOR_BOUNDS = (0.2, 2.0)
"""SUMO's default bounds of a vehicle's speed factor."""

_NO_GAP = 1.0e9
"""Gap to an absent leader (the IDM interaction term is then ~0)."""
_IDM_PARAMS = ("accel", "inv_v0", "delta", "time_headway", "min_gap", "inv_two_sqrt_ab", "emergency_decel")
_MOBIL_PARAMS = ("politeness", "threshold", "keep_right", "safe_decel")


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


def _idm(
    v: np.ndarray, gap: np.ndarray, dv: np.ndarray, p: dict[str, np.ndarray], delta4: bool
) -> np.ndarray:
    """IDM acceleration for speeds ``v``, gaps ``gap`` (bumper to bumper) and approach
    rates ``dv = v - v_leader``; ``p`` holds the matching parameter arrays."""
    ratio = v * p["inv_v0"]
    if delta4:
        ratio *= ratio
        ratio *= ratio
    else:
        ratio = ratio ** p["delta"]
    desired = v * p["time_headway"]
    desired += v * dv * p["inv_two_sqrt_ab"]
    np.maximum(desired, 0.0, out=desired)
    desired += p["min_gap"]
    desired /= np.maximum(gap, 1e-6)
    desired *= desired
    acc = 1.0 - ratio
    acc -= desired
    acc *= p["accel"]
    np.maximum(acc, -p["emergency_decel"], out=acc)
    return acc


class BatchedTraffic(EntityProvider):
    """Background traffic of a straight or curved multi-lane road for every env (module docstring).

    Args:
        config: the validated parameters (world units).
        agent_half_length, agent_half_width: half the learned cars' length and width (their
            extent as leaders and in the start clearance).
        seed: seeds the provider's generator (the world re-seeds it with its own seed).
    """

    PARAMS = ("accel", "decel", "emergency_decel", "time_headway", "min_gap", "inv_v0", "delta",
              "inv_two_sqrt_ab", "politeness", "threshold", "keep_right", "safe_decel")  # fmt: skip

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
        self._lane_counts = np.array(config.lane_counts, dtype=np.int64)
        self._inflow = np.array(config.lane_inflow, dtype=np.float64)
        self._narrow = bool(config.narrowings)
        # the road frame (public, :mod:`simcore.road_frame`): positions along a lane are its own
        # length (road s on a straight road)
        self.frame = config.frame
        self._curved = self.frame.curved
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

    def _wall_ahead(self, lane: np.ndarray, front: np.ndarray) -> np.ndarray:
        """Where ``lane`` closes next ahead of a front at ``front``: the start of its first closed
        stretch not yet passed (inf: none). A front already inside one gets that stretch's start
        behind it (a negative gap: the IDM brakes at its floor). The loop runs over the road's
        few stretches, not over vehicles."""
        wall = np.full(np.shape(front), np.inf)
        for j in range(self._wall_from.shape[1]):
            start, end = self._wall_from[lane, j], self._wall_to[lane, j]
            np.minimum(wall, np.where(end > front, start, np.inf), out=wall)
        return wall

    def _closed_at(self, lane: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        """``lane`` is closed somewhere over ``[low, high]``."""
        closed = np.zeros(np.shape(low), dtype=bool)
        for j in range(self._wall_from.shape[1]):
            closed |= (self._wall_from[lane, j] <= high) & (self._wall_to[lane, j] > low)
        return closed

    @staticmethod
    def _new_stats() -> dict[str, int]:
        return {"entered": 0, "exited": 0, "lane_changes": 0, "dropped_blocked": 0, "dropped_no_slot": 0}

    # ------------------------------------------------------------------ state
    def _allocate(self, e: int, n: int) -> None:
        m, lanes = self.capacity, self.config.lanes
        self._num_envs, self._num_agents = e, n
        # the parameters of every slot, one [E, M] row per name of PARAMS (gathered together)
        self._param_rows = np.ones((len(self.PARAMS), e, m))
        self._param_flat = self._param_rows.reshape(len(self.PARAMS), e * m)
        self.params = {name: self._param_rows[i] for i, name in enumerate(self.PARAMS)}
        # the same values slot by slot ([E * M, len(PARAMS)]), so a few slots' parameters are one gather
        self._param_by_slot = np.ones((e * m, len(self.PARAMS)))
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
        self._px_flat[-1] = _NO_GAP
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
        self._group_base = (np.arange(e) * (lanes + 1))[:, None]
        self._row_base = (np.arange(e) * p)[:, None]
        self._positions = np.broadcast_to(np.arange(p), (e, p))
        self._phase = np.arange(m) % self._check_every
        self._leader_of = np.zeros(e * p, dtype=np.int64)
        self._lead_sorted = np.zeros((e, p), dtype=np.int64)
        self._lead_sorted[:, -1] = self._phantom
        self._pos = np.zeros(e * p, dtype=np.int64)
        self._tail = np.zeros((e, lanes + 1), dtype=np.int64)
        self._first = np.ones((e, p), dtype=bool)

    _STATE_ARRAYS = ("_px_flat", "_pv_flat", "_phl_flat", "_plane", "_param_rows", "_param_by_slot", "v0",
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
        t = self._table
        v0 = np.minimum(t["max_speed"][kind], self.config.speed_limit * factor)
        self.v0[env, slot] = v0
        for name in self.PARAMS:
            if name == "inv_v0":
                self.params[name][env, slot] = 1.0 / v0
            else:
                self.params[name][env, slot] = t[name][kind]
        flat = (np.asarray(env) * self.capacity + np.asarray(slot)).ravel()
        self._param_by_slot[flat] = self._param_flat[:, flat].T
        return v0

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
        hit = self._clear_hits(starts, world_x, y, heading, length, t["width"][kind])
        if self._narrow:
            hit |= self._closed_at(np.broadcast_to(lane_of, x.shape), rear, rear + length)
        env = np.repeat(np.asarray(rows), count).reshape(r, count)
        slot = np.broadcast_to(np.arange(count), (r, count))
        v0 = self._set_vehicles(env, slot, kind, factor)
        if self._narrow:  # before a lane drop, no faster than it can stop at the lane's end braking at b
            room = self._wall_ahead(np.broadcast_to(lane_of, x.shape), rear + length) - (rear + length)
            room -= t["min_gap"][kind]
            v0 = np.minimum(v0, np.sqrt(2.0 * t["decel"][kind] * np.maximum(room, 0.0)))
        self.lane[env, slot] = np.where(hit, c.lanes, lane_of)
        self.x[env, slot] = x
        self.v[env, slot] = v0
        self.hl[env, slot] = 0.5 * length
        out.state[:, :count, X] = world_x
        out.state[:, :count, Y] = y
        out.state[:, :count, V] = v0
        out.state[:, :count, 3] = 0.0
        out.state[:, :count, HEADING] = heading
        out.half_length[:, :count] = 0.5 * length
        out.half_width[:, :count] = 0.5 * t["width"][kind]
        out.mask[:, :count] = ~hit

    def _to_world(self, lane: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | float]:
        """World ``x, y`` and heading of lane positions ``x`` in lanes ``lane`` (on a straight
        road: ``x``, the lane's centre and 0)."""
        if self._curved:
            return self.frame.lane_to_world(lane, x)
        return x, (lane + 0.5) * self.config.lane_width, 0.0

    def _clear_hits(
        self, starts: np.ndarray, x: np.ndarray, y: np.ndarray, heading: np.ndarray | float, length: np.ndarray,
        width: np.ndarray,
    ) -> np.ndarray:  # fmt: skip
        """``[R, n]`` vehicles (world centres ``x, y``, headings ``heading``) inside a learned
        car's start clearance (the SUMO host's rule)."""
        c = self.config
        behind = c.start_clearance_behind
        h = starts[:, :, HEADING][:, :, None]
        cx = starts[:, :, X][:, :, None] - 0.5 * behind * np.cos(h)
        cy = starts[:, :, Y][:, :, None] - 0.5 * behind * np.sin(h)
        yy = np.broadcast_to(y, x.shape)
        hb = np.broadcast_to(heading, x.shape)[:, None, :]
        hit = boxes_overlap(
            cx, cy, h, x[:, None, :], yy[:, None, :], hb,
            self.agent_half_length + c.start_clearance + 0.5 * behind, self.agent_half_width + c.start_clearance,
            0.5 * length[:, None, :], 0.5 * width[:, None, :],
        )  # fmt: skip
        return np.asarray(hit.any(axis=1), dtype=bool)

    def step(self, state: np.ndarray, moving: np.ndarray, out: EntityBatch) -> None:
        c = self.config
        m = out.mask.shape[1]
        if m == 0:
            return
        lanes = c.lanes
        s = out.state
        mask = out.mask
        self.steps += 1
        # ---- the pool: traffic slots (its own arrays) then the moving learned cars, sorted by (env, lane, x)
        px, pv, plane, key = self._px, self._pv, self._plane, self._key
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
        np.add(plane, self._group_base, out=key)
        key *= self._width
        key += px
        key -= self._key_offset
        order = np.argsort(key, axis=1)
        order += self._row_base  # flat pool indices, sorted
        sg = plane.ravel()[order]
        # the leader of sorted position q is q + 1 in the same present lane, else the phantom
        lead = self._lead_sorted
        same = sg[:, 1:] == sg[:, :-1]
        same &= sg[:, :-1] < lanes
        np.copyto(lead[:, :-1], order[:, 1:])
        np.copyto(lead[:, :-1], self._phantom, where=~same)
        leader_of = self._leader_of
        leader_of[order] = lead
        # each lane's last road user: the first of its run (absent group ``lanes`` included)
        tail = self._tail
        tail.fill(self._phantom)
        first = self._first
        np.not_equal(sg[:, 1:], sg[:, :-1], out=first[:, 1:])
        te, tq = np.nonzero(first)
        tail[te, sg[te, tq]] = order[te, tq]
        li = leader_of.reshape(px.shape)[:, :m]
        x, v, hl = self.x, self.v, self.hl
        gap = self._px_flat[li]
        gap -= self._phl_flat[li]
        gap -= x
        gap -= hl
        dv = v - self._pv_flat[li]
        walls = None
        if self._narrow:  # the start of a closed stretch ahead: a standing leader
            front = x + hl
            wall_gap = self._wall_ahead(self.lane, front)
            wall_gap -= front
            wall_led = wall_gap < gap
            np.copyto(gap, wall_gap, where=wall_led)
            np.copyto(dv, v, where=wall_led)
            walls = wall_led, wall_gap
        acc = _idm(v, gap, dv, self.params, self._delta4)
        if c.lane_change and lanes > 1:
            self._lane_changes(order, sg, gap, li, acc, mask, m, out, walls)
        # ---- integrate (Euler, as SUMO's default)
        acc *= c.dt
        v += acc
        np.maximum(v, 0.0, out=v)
        acc[...] = v
        acc *= c.dt
        x += acc
        s[..., V] = v
        if self._curved:
            s[..., X], s[..., Y], s[..., HEADING] = self.frame.lane_to_world(self.lane, x)
        else:
            s[..., X] = x
        # ---- exits
        gone = x - hl > (self._lane_end[self.lane] if self._curved else c.road_end)
        gone &= mask
        if gone.any():
            self.stats["exited"] += int(np.count_nonzero(gone))
            mask &= ~gone
            self.lane[gone] = lanes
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

    def _lane_changes(
        self, order: np.ndarray, sg: np.ndarray, gap: np.ndarray, li: np.ndarray, acc: np.ndarray,
        mask: np.ndarray, m: int, out: EntityBatch,
        walls: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:  # fmt: skip
        """MOBIL for this step's candidates (a staggered 1 / interval of the slots); at most
        one change per env per step. Updates ``self.lane``, ``out`` y and ``acc`` in place.
        ``walls`` (lane drops): the vehicles whose leader is the start of a closed stretch
        (standing) and each vehicle's distance to its lane's next closed stretch; the target
        lane's closed stretch leads the same way there. The new follower's present
        acceleration leaves the walls out (MOBIL's politeness term). Strategic changes (as
        SUMO's LC2013 leaves a lane that does not continue): a vehicle whose lane ends within
        ``strategic_lookahead`` is a candidate every step, a change to a lane that ends later
        gains ``strategic_bias`` (under MOBIL's safety criterion as every change), and no vehicle
        changes to a lane that ends sooner than its own within the lookahead."""
        c = self.config
        lanes = c.lanes
        cand = mask & (self._phase == self.steps % self._check_every)
        leaving = None
        if walls is not None and c.strategic_bias > 0.0:
            leaving = mask & (walls[1] < c.strategic_lookahead)
            cand |= leaving
        ce, cm = np.nonzero(cand)
        if len(ce) == 0:
            return
        e, p = sg.shape
        fx, fv, fhl = self._px_flat, self._pv_flat, self._phl_flat
        flat_order = order.ravel()
        flat_key = self._key.ravel()[flat_order]  # sorted keys, one run per (env, lane)
        flat_g = sg.ravel()
        pos = self._pos
        pos[flat_order] = self._positions.ravel()  # sorted position of each pool member (within its row)
        flat_acc = acc.ravel()
        rows = self._param_flat
        accel, inv_v0 = self.PARAMS.index("accel"), self.PARAMS.index("inv_v0")

        def held(slots: np.ndarray) -> np.ndarray:
            """How much the leader holds each slot back: free-road minus actual acceleration."""
            ratio = self.v.ravel()[slots] * rows[inv_v0, slots]
            ratio *= ratio
            return rows[accel, slots] * (1.0 - ratio * ratio) - flat_acc[slots]

        def followers(ce: np.ndarray, cm: np.ndarray) -> tuple[np.ndarray, ...]:
            me = ce * p + cm  # pool indices
            cflat = ce * p + pos[me]  # sorted indices
            lane = self.lane[ce, cm]
            prev = np.maximum(cflat - 1, 0)
            fo = flat_order[prev]  # the old follower: sorted predecessor in the same lane
            fo_traffic = (pos[me] > 0) & (flat_g[prev] == lane) & (fo - ce * p < m)
            ci = ce * m + cm
            fi = np.where(fo_traffic, ce * m + (fo - ce * p), ci)
            return me, lane, fo, fo_traffic, ci, fi

        me, lane, fo, fo_traffic, ci, fi = followers(ce, cm)
        # only vehicles held back (or holding their follower back) can gain more than the
        # threshold by a change (a vehicle's acceleration is at most its free-road one); with
        # a keep-right bias, every vehicle off lane 0 is considered
        gain = held(ci) + rows[self.PARAMS.index("politeness"), ci] * np.where(fo_traffic, held(fi), 0.0)
        gain += rows[self.PARAMS.index("keep_right"), ci] * (lane > 0)
        keep = gain > rows[self.PARAMS.index("threshold"), ci]
        if leaving is not None:
            keep |= leaving[ce, cm]
        if not keep.any():
            return
        ce, cm = ce[keep], cm[keep]
        me, lane, fo, fo_traffic, ci, fi = followers(ce, cm)
        x, v, hl = fx[me], fv[me], fhl[me]
        params = self._gather_params(ci)
        acc_now = flat_acc[ci]
        lead_gap = gap.ravel()[ci]
        leader = li.ravel()[ci]
        gap_after = 2.0 * hl + lead_gap + (x - hl - fx[fo] - fhl[fo])
        f_speed = fv[fo]
        leader_speed = fv[leader] if walls is None else np.where(walls[0].ravel()[ci], 0.0, fv[leader])
        acc_fo_after = _idm(f_speed, gap_after, f_speed - leader_speed, self._gather_params(fi), self._delta4)
        old_term = np.where(fo_traffic, acc_fo_after - flat_acc[fi], 0.0)
        # both neighbour lanes in one pass: the first C entries look right (lane - 1), the next C left
        count = len(ce)
        d = np.repeat([-1, 1], count)
        ce2, x2, v2, hl2, ci2 = (np.concatenate((a, a)) for a in (ce, x, v, hl, ci))
        params2 = {k: np.concatenate((a, a)) for k, a in params.items()}
        target = np.concatenate((lane, lane)) + d
        top = e * p - 1
        valid = (target >= 0) & (target < lanes)
        if self._curved:  # the same road s (the same angle on the arc) in the target lane's length
            frame = self.frame
            x2 = frame.lane_position(np.clip(target, 0, lanes - 1), frame.road_position(target - d, x2))
        base = (ce2 * (lanes + 1) + np.clip(target, 0, lanes - 1)) * self._width
        idx = np.searchsorted(flat_key, base + (x2 - self._key_offset))
        ahead = np.minimum(idx, top)
        behind = np.maximum(idx - 1, 0)
        has_nl = (idx <= top) & (flat_key[ahead] >= base) & (flat_key[ahead] < base + self._width)
        has_nf = (idx > 0) & (flat_key[behind] >= base) & (flat_key[behind] < base + self._width)
        nl = np.where(has_nl, flat_order[ahead], self._phantom)
        nf = flat_order[behind]
        gap_front = fx[nl] - fhl[nl] - x2 - hl2
        gap_back = np.where(has_nf, x2 - hl2 - fx[nf] - fhl[nf], _NO_GAP)
        new_leader_speed = fv[nl]
        incentive_bias = None
        if self._narrow:  # the target lane's closed stretch: no change into it, and it leads when nearer
            in_range = np.clip(target, 0, lanes - 1)
            valid &= ~self._closed_at(in_range, x2 - hl2, x2 + hl2)
            wall_gap = self._wall_ahead(in_range, x2 + hl2) - (x2 + hl2)
            walled = wall_gap < gap_front
            gap_front = np.where(walled, wall_gap, gap_front)
            new_leader_speed = np.where(walled, 0.0, new_leader_speed)
            if leaving is not None and walls is not None:
                incentive_bias, sooner = self._strategic_terms(walls[1].ravel()[ci], wall_gap)
                valid &= ~sooner
        acc_self = _idm(v2, gap_front, v2 - new_leader_speed, params2, self._delta4)
        nf_traffic = has_nf & (nf - ce2 * p < m)
        nparams = self._gather_params(np.where(nf_traffic, ce2 * m + (nf - ce2 * p), ci2))
        nf_speed = fv[nf]
        acc_nf_after = _idm(nf_speed, gap_back, nf_speed - v2, nparams, self._delta4)
        gap_nf_now = fx[nl] - fhl[nl] - fx[nf] - fhl[nf]
        acc_nf_now = _idm(nf_speed, gap_nf_now, nf_speed - fv[nl], nparams, self._delta4)
        safe = valid & (gap_front > 0.0) & (gap_back > 0.0) & (acc_self >= -params2["safe_decel"])
        safe &= ~has_nf | (acc_nf_after >= -params2["safe_decel"])
        new_term = np.where(nf_traffic, acc_nf_after - acc_nf_now, 0.0)
        incentive = acc_self - np.concatenate((acc_now, acc_now))
        incentive += params2["politeness"] * (new_term + np.concatenate((old_term, old_term)))
        incentive -= params2["keep_right"] * d + params2["threshold"]
        if incentive_bias is not None:
            incentive += incentive_bias
        eligible = safe & (incentive > 0.0)
        incentive[~eligible] = -np.inf
        right, left = incentive[:count], incentive[count:]
        go_left = left > right  # a tie goes right
        best = np.where(go_left, left, right)
        best_lane = np.where(go_left, target[count:], target[:count])
        best_acc = np.where(go_left, acc_self[count:], acc_self[:count])
        go = np.flatnonzero(np.isfinite(best))
        if len(go) == 0:
            return
        # one change per env: the largest incentive (candidates come in env order)
        order_go = go[np.lexsort((-best[go], ce[go]))]
        first = np.concatenate(([True], ce[order_go][1:] != ce[order_go][:-1]))
        k = order_go[first]
        rows, slots = ce[k], cm[k]
        self.lane[rows, slots] = best_lane[k]
        if self._curved:  # the world position is written after the integration
            self.x[rows, slots] = x2[np.where(go_left[k], k + count, k)]
        else:
            out.state[rows, slots, Y] = (best_lane[k] + 0.5) * c.lane_width
        acc[rows, slots] = best_acc[k]
        # a changer behind the target lane's last road user becomes its last (for the arrivals)
        tail = self._tail[rows, best_lane[k]]
        rear = fx[me[k]] - fhl[me[k]]
        behind = (tail == self._phantom) | (rear < fx[tail] - fhl[tail])
        self._tail[rows[behind], best_lane[k][behind]] = me[k][behind]
        self.stats["lane_changes"] += len(k)

    def _strategic_terms(self, own_wall: np.ndarray, target_wall: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The strategic part of each (candidate, target lane) pair (``_lane_changes``; the
        candidates' distances to their own lane's end, then the targets' for the right and the
        left lanes), where the sooner of the two ends lies within ``strategic_lookahead``: the
        incentive bias, ``strategic_bias`` towards a lane that ends later (else 0), and whether
        the target lane ends sooner (the change is not made, as SUMO keeps to the lanes that
        continue)."""
        c = self.config
        own = np.concatenate((own_wall, own_wall))
        near = np.minimum(own, target_wall) < c.strategic_lookahead
        return np.where(near & (target_wall > own), c.strategic_bias, 0.0), near & (target_wall < own)

    def _gather_params(self, flat_slots: np.ndarray) -> dict[str, np.ndarray]:
        """Every parameter of the slots ``flat_slots`` (indices into the flattened ``[E, M]``), in one gather."""
        rows = self._param_by_slot[flat_slots]
        return {name: rows[:, i] for i, name in enumerate(self.PARAMS)}

    def _arrivals(self, state: np.ndarray, moving: np.ndarray, out: EntityBatch) -> None:
        """Advance the arrival clocks and insert the arrivals that have room (module docstring)."""
        c = self.config
        self.next_arrival -= c.dt
        due_e, due_l = np.nonzero(self.next_arrival <= 0.0)
        if len(due_e) == 0:
            return
        t = self._table
        kind = self.pending_type[due_e, due_l]
        factor = self.pending_factor[due_e, due_l]
        length = t["length"][kind]
        v0 = np.minimum(t["max_speed"][kind], c.speed_limit * factor)
        # the last road user of the lane (the first of its sorted run this step), where it is now
        tail = self._tail[due_e, due_l]
        last_rear = self._px_flat[tail] - self._phl_flat[tail]  # the phantom: far ahead
        last_v = self._pv_flat[tail]
        start = self._lane_start[due_l]
        gap = last_rear - (start + length)
        p = {name: t[name][kind] for name in ("accel", "time_headway", "min_gap", "delta", "inv_two_sqrt_ab",
                                               "emergency_decel")}  # fmt: skip
        p["inv_v0"] = 1.0 / v0
        acc = _idm(v0, gap, v0 - last_v, p, self._delta4)
        room = acc >= -t["decel"][kind]
        # free slots: the rank-th inserting lane of an env takes that env's rank-th free slot
        inserted_before = np.cumsum(room)
        first = np.searchsorted(due_e, due_e, side="left")
        rank = inserted_before - 1 - np.where(first > 0, inserted_before[np.maximum(first - 1, 0)], 0)
        cum_free = np.cumsum(~out.mask[due_e], axis=1)
        has_slot = cum_free[:, -1] > rank
        insert = room & has_slot
        if insert.any():
            slot = np.argmax(cum_free > rank[:, None], axis=1)
            ie, il, islot, ik = due_e[insert], due_l[insert], slot[insert], kind[insert]
            self._set_vehicles(ie, islot, ik, factor[insert])
            self.lane[ie, islot] = il
            centre = start[insert] + 0.5 * length[insert]
            self.x[ie, islot] = centre
            self.v[ie, islot] = v0[insert]
            self.hl[ie, islot] = 0.5 * length[insert]
            new = out.state[ie, islot]
            new[:, X], new[:, Y], new[:, HEADING] = self._to_world(il, centre)
            new[:, V] = v0[insert]
            new[:, 3] = 0.0
            out.state[ie, islot] = new
            out.half_length[ie, islot] = 0.5 * length[insert]
            out.half_width[ie, islot] = 0.5 * t["width"][ik]
            out.mask[ie, islot] = True
            self.stats["entered"] += int(np.count_nonzero(insert))
        drop = ~insert & (self.next_arrival[due_e, due_l] < -c.max_depart_delay)
        if drop.any():
            self.stats["dropped_blocked"] += int(np.count_nonzero(drop & ~room))
            self.stats["dropped_no_slot"] += int(np.count_nonzero(drop & room))
        done = insert | drop
        if done.any():
            de, dl = due_e[done], due_l[done]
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
