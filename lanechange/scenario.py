"""The lane changes (C2, C2-fixed, the N-car C3, C4, and the merge): config and scenario on the shared core.

Paper rules (Section IV-B): two cars; each episode picks a pair of non-adjacent goal
lanes at the right end; the bottom car starts in the bottom-left quarter and goes to the
upper goal, the top car starts in the top-left quarter and goes to the lower goal; both
start with v = w = heading = 0. C2-fixed fixes the goals to lanes 1 and 3 (indices 0 and
2 from the bottom) and randomises the starts only along +x. Cars use the kinematic
bicycle (see :mod:`simcore.kinematics`: ``w`` is the normalised steering command).

Decisions the paper leaves open (all config, fields of :class:`LaneChangeConfig`):

* road: ``lanes`` = 4 straight lanes of ``lane_width`` = 1 (a goal radius of 0.4 fits a
  lane), ``road_length`` = 12; the road is the rectangle ``[0, road_length] x [0, lanes *
  lane_width]`` and touching its edges or ends is a collision with the environment;
* cars are 0.6 x 0.3 boxes (oriented-box collision test), wheelbase 0.4 (lf = lr = 0.2),
  steering up to 0.6 rad;
* goals sit on the lane centres at ``x = road_length - goal_inset`` (goal_inset = 1);
* C2 starts: uniform in the quarter with ``start_margin`` (0.25) kept from the road edge
  and the centre line, x in ``[start_x_min, road_length / 2]``;
* C2-fixed starts: the bottom car on the centre of the lower goal lane, the top car on the
  centre of the upper goal lane (so they swap lanes), x = ``start_x_min`` + U(0,
  ``start_x_range``);
* dt = 0.1, episodes truncated after ``max_steps`` = 200 steps.

N cars, one definition (:class:`CarSpec`, the config field ``cars``): a fixed-start variant
is a list of cars, each with a name, a start lane, a goal lane and a start x range; a car
starts at rest on the centre of its start lane, heading +x, at x = ``start_x_min`` + U(0,
``start_x_range``) (the car's own values, or the config's when left out), and its goal is the
centre of its goal lane at ``x = road_length - goal_inset``. Rules (named errors): at least
two cars, distinct names, lanes in ``[0, lanes - 1]``, distinct start lanes, distinct goal
lanes, goal lane != start lane. Draw order: one ``uniform [count, N]`` of x offsets (so
C2-fixed, the cars ``bottom`` ``low -> high`` and ``top`` ``high -> low`` of
``fixed_goal_lanes``, draws exactly what it drew before the list existed). ``cars`` left
out (None) means the variant's own list (name: start lane -> goal lane, 0 = bottom):

* C2-fixed: ``bottom`` 0 -> 2, ``top`` 2 -> 0 (from ``fixed_goal_lanes``; the paper's swap);
* C3: ``bottom`` 0 -> 3, ``middle`` 1 -> 2, ``top`` 3 -> 0;
* C4: ``bottom`` 0 -> 3, ``lower`` 1 -> 2, ``upper`` 2 -> 1, ``top`` 3 -> 0;
* merge: ``ramp`` 3 -> 1, ``main`` 1 -> 2, on a road whose top lane ends half way (below).

Road segments (:mod:`lanechange.segments`, the config field ``segments``, fixed-start variants):
the road as a list of ``(length, lanes)`` stretches laid from x = 0, lanes kept from the
bottom up, so a stretch with fewer lanes drops the top ones; what it drops is off the road
(touching it is a collision with the environment, :attr:`simcore.scenario.Scenario.off_road`).
Rules (named errors): the lengths add up to ``road_length``, the widest stretch has
``lanes`` lanes, a car's start lane is open over its whole start x range and its goal lane
at the goal. ``segments`` left out is one stretch of ``road_length x lanes``, except for the
**merge**: 4 lanes for x in [0, 6], then 3 (the top lane, 3, ends at ``road_length / 2``).
Its ``ramp`` car starts on the ending lane and must merge down to lane 1, across the path of
the ``main`` car, which moves up from lane 1 to lane 2: the lane drop forces the ramp car
over early, and the swap of their lateral order makes them interact (goal seekers that
ignore each other collide in 82 % of 200 episodes, and each arrives alone:
``tests/lanechange/test_lanechange_merge.py``). The solo stage's goals are the lanes open at
the goal. The batched background traffic drives the lane drop too (its ``narrowings``,
:func:`lanechange.segments.narrowings`: the end of a lane is a standing obstacle its vehicles
merge ahead of, :mod:`simcore.traffic`); the SUMO host's vehicles merge by SUMO's own model.

Curvature (:mod:`lanechange.road_shape`, the config field ``curvature``, any variant): the
road bent into an arc of constant curvature (1 / radius of its bottom edge; > 0 bends left).
Starts and goals are drawn in road coordinates (s along the bottom edge, d across it, as x
and y of the straight road, the same draws) and placed on the arc, each start heading along
the road; the world stays Cartesian, so the kinematics, the collisions between cars and the
observations are the straight road's, and the course is the annular sector between the
edges and the two radial ends (:attr:`simcore.scenario.Scenario.course_arc`, an exact test).
Rules (named errors): ``|curvature| * road_length <= pi`` (at most a half circle) and
``|curvature| * lanes * lane_width <= 0.5``. A lane drop bends with the road: each dropped
stretch becomes an annular sector off the road (:attr:`simcore.scenario.Scenario.off_road_arcs`,
:func:`lanechange.road_shape.road_sector`). highway-env draws it with ``CircularLane`` (one
per segment and lane) and SUMO with the arc as the edges' shapes (straight approach and
exit). The batched background traffic drives the same road (the straight upstream
approach, the course's arc, the straight exit along its end tangent;
:mod:`simcore.road_frame`): each vehicle drives in its own lane's arc length, so gaps,
speeds, the inflow, the exit and the start density are real distances along each lane
(an inner lane, shorter, starts with fewer vehicles), it heads along the road, and a lane
drop's end is at its road s on every lane.

Why these goals: interaction is required when two cars must swap their lateral order
(the one starting lower ends higher), since then their paths cross and, starting within
one unit of each other along x (``start_x_range`` = 1) and driving to the same goal x, a
car that ignores the others meets them where the paths cross. C4 reverses the four lanes,
so all six pairs swap. C3 puts three cars on the four lanes of the default road (starts 0,
1, 3; goals 3, 2, 0), so that their order from the bottom is reversed at the goals and all
three pairs swap (on three lanes a reversal would leave the middle car on its own lane,
which the rules forbid). ``tests/lanechange/test_lanechange_ncars.py``
checks the swaps, and that interaction is needed: a goal seeker that ignores the others
brings every car home when each drives alone (solo mode, own goals) and ends every one of
200 C3 and 200 C4 episodes with a car-car collision when they drive together
(``test_interaction_is_required``).

Background traffic (opt-in, off by default): ``traffic`` names a level of the variant's
scenario file (``lanechange/scenarios/<variant>.toml``, the file the SUMO host reads); the
scenario then brings a :class:`simcore.traffic.BatchedTraffic` provider with that level's
densities, vehicle types, IDM and MOBIL parameters (:meth:`LaneChangeScenario.make_entities`),
so every world built from it (the batched env, the PettingZoo and Gymnasium views) has the
traffic; a host with road users of its own (the highway-env host) refuses it by name.
``observe_traffic`` (None: the file's ``traffic.observe``) says whether the cars see it
among their K = ``num_observed_others`` nearest others, ``observation_radius`` (None:
unlimited) hides others farther than it, ``traffic_capacity`` (None: from the level) sets
the entity slots per env, and ``learned_car_lanes`` (None: the file's) the lanes in which the
traffic sees a learned car.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lanechange.road_shape import check_curvature, course_arc, course_bounds, road_sector, road_to_world
from lanechange.segments import RoadSegment, check_segments, lanes_between, narrowings, off_road_areas
from simcore.config import bounded, choice, nested
from simcore.geometry import ShapeConfig
from simcore.kinematics import HEADING, STATE_DIM, KinematicsConfig, X, Y
from simcore.rules import NoiseConfig, RewardConfig
from simcore.scenario import Scenario, shared_fields
from simcore.traffic import LEARNED_CAR_LANES, BatchedTraffic, TrafficConfig, TrafficConfigError
from simcore.traffic_file import TrafficSpec, load_traffic_spec

VARIANTS = ("C2", "C2-fixed", "C3", "C4", "merge")
FIXED_START_VARIANTS = ("C2-fixed", "C3", "C4", "merge")
"""The variants whose cars are a :class:`CarSpec` list (all but C2, which draws the paper's random starts)."""
AGENT_NAMES = ("bottom", "top")
"""The agents of C2 and C2-fixed (see :func:`variant_agent_names` for every variant)."""
MIXTURES: dict[str, tuple[str, ...]] = {"C-mix": ("C2-fixed", "C3", "C4")}
"""Mixture variants (:mod:`simcore.mixture`): every episode one of these tasks, its cars in the
first of :data:`MIXTURE_AGENTS`' slots (2, 3 or 4 cars on the same road)."""
MIXTURE_AGENTS = ("car0", "car1", "car2", "car3")
AGENT_COLOURS = {
    "bottom": "tab:orange", "top": "tab:blue", "middle": "tab:green", "lower": "tab:green", "upper": "tab:purple",
    "ramp": "tab:orange", "main": "tab:blue",
    "car0": "tab:orange", "car1": "tab:blue", "car2": "tab:green", "car3": "tab:purple",
}
FALLBACK_COLOURS = ("tab:orange", "tab:blue", "tab:green", "tab:purple", "tab:cyan", "tab:olive", "tab:pink",
                    "tab:brown")
"""Colours of cars whose names :data:`AGENT_COLOURS` does not know, by index (no red: the
highway-env viewer draws a crashed car red)."""
SCENARIO_DIR = Path(__file__).with_name("scenarios")
"""The shipped scenario files, one per variant (``C2.toml``, ``C2-fixed.toml``, ``C3.toml``, ``C4.toml``)."""
TRAFFIC_CONFIG_FIELDS = frozenset({"traffic", "observe_traffic", "traffic_capacity", "learned_car_lanes"})
"""The :class:`LaneChangeConfig` fields that choose the batched traffic (not keys of a scenario file's ``[agents]``)."""


@dataclass(frozen=True)
class CarSpec:
    """One learned car of a fixed-start lane change: it starts at rest on the centre of
    ``start_lane``, at x = start_x_min + U(0, start_x_range), and drives to the centre of
    ``goal_lane`` at the goal x (lanes count from 0 at the bottom; None: the config's value)."""

    name: str = ""
    start_lane: int = bounded(0, 0, None, doc="lane the car starts on (0 = bottom)")
    goal_lane: int = bounded(1, 0, None, doc="lane of the car's goal (0 = bottom)")
    start_x_min: float | None = field(default=None, metadata={"doc": "smallest start x (None: the config's)"})
    start_x_range: float | None = field(
        default=None, metadata={"doc": "start x spread along +x (None: the config's)"}
    )

    def __post_init__(self) -> None:  # the name is checked with the list (a default-built spec has none yet)
        for key in ("start_x_min", "start_x_range"):
            value = getattr(self, key)
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))
                                      or not math.isfinite(value) or value < 0):
                raise ValueError(f"config field 'CarSpec.{key}' = {value!r} must be None or a number in [0, inf)")


C3_CARS = (CarSpec("bottom", 0, 3), CarSpec("middle", 1, 2), CarSpec("top", 3, 0))
C4_CARS = (CarSpec("bottom", 0, 3), CarSpec("lower", 1, 2), CarSpec("upper", 2, 1), CarSpec("top", 3, 0))
MERGE_CARS = (CarSpec("ramp", 3, 1), CarSpec("main", 1, 2))
VARIANT_CARS: dict[str, tuple[CarSpec, ...]] = {"C3": C3_CARS, "C4": C4_CARS, "merge": MERGE_CARS}
"""The default car lists of the N-car variants (C2-fixed's follow ``fixed_goal_lanes``)."""


def variant_agent_names(variant: str) -> tuple[str, ...]:
    """The default agents of a variant (or the slots of a mixture variant), in index order."""
    if variant in MIXTURES:
        return MIXTURE_AGENTS
    if variant not in VARIANTS:
        raise ValueError(f"unknown lanechange variant {variant!r}; choose one of {list(VARIANTS) + list(MIXTURES)}")
    cars = VARIANT_CARS.get(variant)
    return AGENT_NAMES if cars is None else tuple(car.name for car in cars)


def agent_colour(name: str, index: int) -> str:
    """The matplotlib colour of a car: its name's in :data:`AGENT_COLOURS`, else one by index."""
    return AGENT_COLOURS.get(name, FALLBACK_COLOURS[index % len(FALLBACK_COLOURS)])


def _bicycle() -> KinematicsConfig:
    return KinematicsConfig(model="bicycle")


def _car() -> ShapeConfig:
    return ShapeConfig(kind="box", length=0.6, width=0.3)


@dataclass(frozen=True)
class LaneChangeConfig:
    """Every knob of the lane changes (paper units)."""

    variant: str = choice(
        "C2", VARIANTS, doc="C2 (random goal pair and starts), C2-fixed, C3 or C4 (fixed lanes, start x random)"
    )
    lanes: int = bounded(4, 3, 12, doc="number of lanes (non-adjacent goal pairs need >= 3)")
    lane_width: float = bounded(1.0, 0.0, None, lo_open=True, doc="lane width")
    road_length: float = bounded(12.0, 1.0, None, doc="road length")
    goal_inset: float = bounded(1.0, 0.0, None, lo_open=True, doc="goal distance from the road's right end")
    start_margin: float = bounded(0.25, 0.0, None, doc="start clearance from road edge and centre line")
    start_x_min: float = bounded(0.5, 0.0, None, doc="smallest start x")
    start_x_range: float = bounded(1.0, 0.0, None, doc="C2-fixed: start x spread along +x")
    fixed_goal_lanes: tuple[int, int] = bounded((0, 2), 0, None, doc="C2-fixed goal lanes (0 = bottom)")
    max_steps: int = bounded(200, 1, None, doc="episode truncation length")
    num_observed_others: int | None = field(default=None, metadata={"doc": "K (None: N - 1)"})
    solo_goals: str = choice("goal_set", ("own", "goal_set"), doc="goal draw in the solo stage")
    # RUF009 below: nested() returns a dataclasses.field with a default_factory; ruff cannot see that
    kinematics: KinematicsConfig = nested(_bicycle, doc="bicycle limits")  # type: ignore[arg-type]  # noqa: RUF009
    shape: ShapeConfig = nested(_car, doc="car footprint (box)")  # type: ignore[arg-type]  # noqa: RUF009
    reward: RewardConfig = nested(RewardConfig, doc="paper reward constants")  # noqa: RUF009
    noise: NoiseConfig = nested(NoiseConfig, doc="paper noise constants")  # noqa: RUF009
    observation_radius: float | None = field(
        default=None, metadata={"doc": "others farther than this are not observed (None: unlimited)"}
    )
    traffic: str | None = field(default=None, metadata={"doc": "traffic level of the variant's scenario file"})
    observe_traffic: bool | None = field(
        default=None, metadata={"doc": "cars see the traffic among their K nearest (None: the file's traffic.observe)"}
    )
    traffic_capacity: int | None = field(default=None, metadata={"doc": "traffic slots per env (None: from the level)"})
    learned_car_lanes: str | None = field(default=None, metadata={
        "doc": "lanes where the traffic sees a learned car: 'centre' (its centre's lane) or 'footprint' (every "
               "lane it overlaps); None: the file's traffic.learned_car_lanes (docs/traffic.md)"})
    cars: tuple[CarSpec, ...] | None = field(
        default=None,
        metadata={"doc": "fixed-start variants: the cars (name, start_lane, goal_lane, start_x_min, start_x_range); "
                  "None: the variant's own"},
    )
    segments: tuple[RoadSegment, ...] | None = field(
        default=None,
        metadata={"doc": "fixed-start variants: the road as segments (length, lanes), laid from x = 0, the top "
                  "lanes dropped where a segment has fewer; None: one segment of road_length x lanes (merge: "
                  "the top lane ends at road_length / 2)"},
    )
    curvature: float = field(
        default=0.0,
        metadata={"doc": "1 / radius of the road's bottom edge (> 0 bends left, < 0 right; 0: straight); "
                  "|curvature| <= pi / road_length and <= 0.5 / road width"},
    )
    agent_slots: str = choice(
        "shared", ("shared", "fixed"),
        doc="seeing traffic: the K nearest of the other car and the traffic alike (shared), or the other car "
        "in its own first slot, unlimited by the radius, and the K - 1 nearest vehicles after it (fixed)",
    )

    def __post_init__(self) -> None:
        radius = self.observation_radius
        if radius is not None and not (isinstance(radius, (int, float)) and math.isfinite(radius) and radius > 0):
            raise TrafficConfigError(
                f"config field 'LaneChangeConfig.observation_radius' = {radius!r} must be None or a finite "
                "number; allowed (0, inf)"
            )
        if self.kinematics.model != "bicycle":
            raise ValueError("config field 'LaneChangeConfig.kinematics.model' must be 'bicycle' for cars")
        low, high = self.fixed_goal_lanes
        if not (0 <= low < high < self.lanes and high - low >= 2):
            raise ValueError(
                f"config field 'fixed_goal_lanes' = {self.fixed_goal_lanes} must be two non-adjacent lanes "
                f"in [0, {self.lanes - 1}], lower first"
            )
        if self.goal_inset >= self.road_length:
            raise ValueError(f"config field 'goal_inset' = {self.goal_inset} must be < road_length")
        if self.start_x_min >= 0.5 * self.road_length:
            raise ValueError(f"config field 'start_x_min' = {self.start_x_min} must be < road_length / 2")
        half_road = 0.5 * self.lanes * self.lane_width
        if 2 * self.start_margin >= half_road:
            raise ValueError(f"config field 'start_margin' = {self.start_margin} leaves no room in a half road")
        if self.cars is not None and self.variant not in FIXED_START_VARIANTS:
            raise ValueError(
                "config field 'LaneChangeConfig.cars' applies to the fixed-start variants "
                f"{list(FIXED_START_VARIANTS)}; variant {self.variant!r} draws the paper's random starts"
            )
        check_curvature(self.curvature, self.road_length, self.road_width, "LaneChangeConfig.curvature")
        if self.learned_car_lanes not in (None, *LEARNED_CAR_LANES):
            raise ValueError(f"config field 'LaneChangeConfig.learned_car_lanes' = {self.learned_car_lanes!r} must be "
                             f"one of {list(LEARNED_CAR_LANES)} or None (the scenario file's)")
        if self.segments is not None and self.variant not in FIXED_START_VARIANTS:
            raise ValueError(
                "config field 'LaneChangeConfig.segments' applies to the fixed-start variants "
                f"{list(FIXED_START_VARIANTS)}; variant {self.variant!r} draws starts over the whole road width"
            )
        if self.variant in FIXED_START_VARIANTS:
            check_segments(self.road_segments, self.lanes, self.road_length, "LaneChangeConfig.segments")
            self._check_cars(self.car_list)

    def _check_cars(self, cars: tuple[CarSpec, ...]) -> None:
        """The rules of a car list (see the module docstring), as named errors."""
        where = "LaneChangeConfig.cars" if self.cars is not None else f"the {self.variant} cars"
        if len(cars) < 2:
            raise ValueError(f"config field 'LaneChangeConfig.cars' must list at least 2 cars, got {len(cars)}")
        for i, car in enumerate(cars):
            if not isinstance(car.name, str) or not car.name:
                raise ValueError(f"config field '{where}[{i}].name' = {car.name!r} must be a non-empty string")
        names = [car.name for car in cars]
        if len(set(names)) != len(names):
            raise ValueError(f"config field 'LaneChangeConfig.cars' names must be distinct, got {names}")
        goal_x = self.road_length - self.goal_inset
        half_length = 0.5 * self.shape.length
        for i, car in enumerate(cars):
            x_min, x_range = self.car_start_x(car)
            for key, x0, x1 in (("start_lane", x_min, x_min + x_range), ("goal_lane", goal_x, goal_x)):
                lane = getattr(car, key)
                open_lanes = lanes_between(self.road_segments, x0 - half_length, x1 + half_length)
                if not 0 <= lane < open_lanes:
                    where_on = (f"on a road of lanes = {self.lanes}" if open_lanes == self.lanes else
                                f"where the road has {open_lanes} lanes (x in [{x0:g}, {x1:g}], segments)")
                    raise ValueError(
                        f"config field '{where}[{i}].{key}' = {lane} ({car.name!r}) is out of range; "
                        f"allowed [0, {open_lanes - 1}] {where_on}"
                    )
            if car.goal_lane == car.start_lane:
                raise ValueError(
                    f"config field '{where}[{i}].goal_lane' = {car.goal_lane} ({car.name!r}) must differ from its "
                    "start_lane: every car changes lanes"
                )
            if x_min + x_range >= goal_x:
                raise ValueError(
                    f"config field '{where}[{i}].start_x_min' + 'start_x_range' = {x_min + x_range} ({car.name!r}) "
                    f"must be < the goal x = road_length - goal_inset = {goal_x}"
                )
        for key in ("start_lane", "goal_lane"):
            lanes = [getattr(car, key) for car in cars]
            if len(set(lanes)) != len(lanes):
                raise ValueError(f"config field '{where}[*].{key}' values must be distinct, got {lanes}")

    @property
    def car_list(self) -> tuple[CarSpec, ...]:
        """The cars of a fixed-start variant (``cars``, or the variant's own list); () for C2."""
        if self.variant not in FIXED_START_VARIANTS:
            return ()
        if self.cars is not None:
            return self.cars
        if self.variant == "C2-fixed":
            low, high = self.fixed_goal_lanes
            return (CarSpec("bottom", low, high), CarSpec("top", high, low))
        return VARIANT_CARS[self.variant]

    @property
    def road_segments(self) -> tuple[RoadSegment, ...]:
        """The road as segments (``segments``; merge: the top lane ends half way; else one segment)."""
        if self.segments is not None:
            return self.segments
        if self.variant == "merge":
            half = 0.5 * self.road_length
            return (RoadSegment(half, self.lanes), RoadSegment(self.road_length - half, self.lanes - 1))
        return (RoadSegment(self.road_length, self.lanes),)

    @property
    def has_lane_drop(self) -> bool:
        """Whether some segment has fewer lanes than the road's widest."""
        return any(segment.lanes < self.lanes for segment in self.road_segments)

    @property
    def goal_lanes(self) -> int:
        """The lanes open at the goal x (all of them without a lane drop there)."""
        goal_x, half_length = self.road_length - self.goal_inset, 0.5 * self.shape.length
        return lanes_between(self.road_segments, goal_x - half_length, goal_x + half_length)

    def car_start_x(self, car: CarSpec) -> tuple[float, float]:
        """A car's ``(start_x_min, start_x_range)``, the config's where the car leaves them out."""
        x_min = self.start_x_min if car.start_x_min is None else float(car.start_x_min)
        x_range = self.start_x_range if car.start_x_range is None else float(car.start_x_range)
        return x_min, x_range

    @property
    def agent_names(self) -> tuple[str, ...]:
        """The cars, in index order."""
        cars = self.car_list
        return AGENT_NAMES if not cars else tuple(car.name for car in cars)

    @property
    def observed_others(self) -> int:
        """K, the slots of the others part (``num_observed_others``, or N - 1 when None)."""
        return len(self.agent_names) - 1 if self.num_observed_others is None else self.num_observed_others

    @property
    def road_width(self) -> float:
        return self.lanes * self.lane_width

    def lane_centre(self, lane: np.ndarray | int) -> np.ndarray:
        return (np.asarray(lane) + 0.5) * self.lane_width


@functools.lru_cache(maxsize=16)
def goal_pairs(lanes: int) -> np.ndarray:
    """``[P, 2]`` every (lower, upper) pair of non-adjacent lanes (cached, read-only)."""
    pairs = np.array([(i, j) for i in range(lanes) for j in range(i + 2, lanes)])
    pairs.flags.writeable = False
    return pairs


@dataclass(frozen=True)
class LaneChangeScenario(Scenario):
    """A lane change as a :class:`~simcore.scenario.Scenario` (agents: ``config.agent_names``)."""

    config: LaneChangeConfig = field(default_factory=LaneChangeConfig)
    traffic_config: TrafficConfig | None = None

    @classmethod
    def from_config(cls, config: LaneChangeConfig) -> LaneChangeScenario:
        goal_x = config.road_length - config.goal_inset
        lanes = np.arange(config.goal_lanes)  # the solo stage's goals: every lane open at the goal x
        goals_x, goals_y, _ = road_to_world(np.full(len(lanes), goal_x), config.lane_centre(lanes), config.curvature)
        goal_set = np.stack([goals_x, goals_y], axis=1)
        dropped = off_road_areas(config.road_segments, config.lanes, config.lane_width)  # road coordinates
        curved = config.curvature != 0.0
        return cls(
            name=config.variant,
            agent_names=config.agent_names,
            bounds=course_bounds(config.curvature, config.road_length, config.road_width),
            off_road=() if curved else dropped,
            course_arc=course_arc(config.curvature, config.road_length, config.road_width),
            off_road_arcs=tuple(road_sector(config.curvature, area) for area in dropped) if curved else (),
            goal_set=goal_set,
            config=config,
            observation_radius=config.observation_radius,
            agent_slots=config.agent_slots,
            traffic_config=level_traffic_config(config),
            **shared_fields(config),
        )

    def make_entities(self) -> BatchedTraffic | None:
        """A fresh batched-traffic provider of the configured level (None without traffic)."""
        if self.traffic_config is None:
            return None
        shape = self.config.shape
        return BatchedTraffic(self.traffic_config, 0.5 * shape.length, 0.5 * shape.width)

    @functools.cached_property
    def car_layout(self) -> np.ndarray:
        """``[4, N]`` (fixed-start variants): start x min, start x range, start y, goal y per car (read-only)."""
        c = self.config
        cars = c.car_list
        x = np.array([c.car_start_x(car) for car in cars], dtype=float).reshape(len(cars), 2)
        start_y = c.lane_centre(np.array([car.start_lane for car in cars]))
        goal_y = c.lane_centre(np.array([car.goal_lane for car in cars]))
        layout = np.stack([x[:, 0], x[:, 1], start_y, goal_y])
        layout.flags.writeable = False
        return layout

    def sample_starts(self, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Draw order: C2 -> goal pair index, then x [count, 2], then y [count, 2];
        fixed-start variants (C2-fixed, C3, C4) -> x offsets [count, N]."""
        c = self.config
        n = self.num_agents
        state = np.zeros((count, n, STATE_DIM))
        goals = np.zeros((count, n, 2))
        goals[..., X] = c.road_length - c.goal_inset  # road coordinates (goal_set[0, X] on a straight road)
        if c.variant in FIXED_START_VARIANTS:
            x_min, x_range, start_y, goal_y = self.car_layout
            state[..., X] = x_min + rng.uniform(0.0, x_range, size=(count, n))
            state[..., Y] = start_y
            goals[..., Y] = goal_y
            return self._bend(state, goals)
        all_pairs = goal_pairs(c.lanes)
        pairs = all_pairs[rng.integers(len(all_pairs), size=count)]
        half_length = 0.5 * c.shape.length
        state[..., X] = rng.uniform(max(c.start_x_min, half_length), 0.5 * c.road_length - half_length, size=(count, 2))
        half_road = 0.5 * c.road_width
        y = rng.uniform(c.start_margin, half_road - c.start_margin, size=(count, 2))
        state[:, 0, Y] = y[:, 0]
        state[:, 1, Y] = half_road + y[:, 1]
        goals[:, 0, Y] = c.lane_centre(pairs[:, 1])
        goals[:, 1, Y] = c.lane_centre(pairs[:, 0])
        return self._bend(state, goals)

    def _bend(self, state: np.ndarray, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Starts and goals drawn in road coordinates (s, d), placed on a curved road
        (:func:`lanechange.road_shape.road_to_world`: a start heads along the road); a
        straight road's are returned as they are."""
        curvature = self.config.curvature
        if curvature != 0.0:
            state[..., X], state[..., Y], state[..., HEADING] = road_to_world(state[..., X], state[..., Y], curvature)
            goals[..., X], goals[..., Y], _ = road_to_world(goals[..., X], goals[..., Y], curvature)
        return state, goals


@functools.lru_cache(maxsize=16)
def shipped_traffic(variant: str, lanes: int) -> TrafficSpec:
    """The traffic tables of the variant's shipped scenario file, for a road of ``lanes`` lanes (cached)."""
    return load_traffic_spec(SCENARIO_DIR / f"{variant}.toml", lanes)


def level_traffic_config(config: LaneChangeConfig, spec: TrafficSpec | None = None) -> TrafficConfig | None:
    """The batched traffic parameters of ``config.traffic`` (None without traffic), from
    ``spec`` (default: the variant's shipped scenario file), on the configured road."""
    if config.traffic is None:
        return None
    spec = shipped_traffic(config.variant, config.lanes) if spec is None else spec
    model = spec.model_config(
        config.traffic, lane_width=config.lane_width, course_length=config.road_length, dt=config.kinematics.dt,
        capacity=config.traffic_capacity, observed=config.observe_traffic,
    )  # fmt: skip
    if config.learned_car_lanes is not None:
        model = dataclasses.replace(model, learned_car_lanes=config.learned_car_lanes)
    if config.curvature != 0.0:  # the course's arc, with the straight approach before it and exit after it
        model = dataclasses.replace(model, curvature=config.curvature, arc_length=config.road_length)
    if not config.has_lane_drop:
        return model
    return dataclasses.replace(model, narrowings=narrowings(config.road_segments, config.lanes))
