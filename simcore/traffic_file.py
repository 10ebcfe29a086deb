"""The traffic side of a lane-change scenario file: its tables, their validation, one parser.

A scenario file (format: ``sumo_scenarios/README.md``) holds ``[units]`` (paper units to
metres and seconds), ``[road]`` (lanes and course, plus the traffic's ``speed_limit``,
``upstream`` and ``downstream``), ``[traffic]`` (options, SUMO vTypes and named levels) and
the learned cars' tables. This module holds the dataclasses of the traffic tables and the
one parser of them (:func:`parse_traffic_tables`), used both by the SUMO host
(:mod:`sumo_scenarios.scenario_file`, which adds the lane change and SUMO tables) and by the
domains' batched traffic (``lanechange.batched_env(..., traffic="medium")``), which may not
import the SUMO package. :class:`TrafficSpec` is the parsed result;
:meth:`TrafficSpec.model_config` turns one level into the batched model's
:class:`~simcore.traffic.TrafficConfig` in the world's units (the mapping of the SUMO vType
fields to the IDM and MOBIL parameters is documented in ``docs/traffic.md``).

Validation reuses :mod:`simcore.config` (``from_dict`` and the field helpers):
:class:`TableCollector` checks every key on its own, so a file's error lists *every* bad
field with its dotted path. Written by hand (rather than a schema library) because the
fields already carry their ranges in ``simcore.config`` metadata.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from simcore.config import ConfigError, bounded, check_field, choice, from_dict, to_dict, tomllib
from simcore.traffic import LEARNED_CAR_LANES, TrafficConfig, TrafficConfigError, VehicleClass

T = TypeVar("T")

ID_PATTERN = re.compile(r"^[A-Za-z0-9_.-]+$")
"""Names of scenarios, vehicle types and levels: letters, digits, ``_ . -``."""
TRAFFIC_COLLECTIONS = ("vehicle_types", "levels")
ROAD_TRAFFIC_KEYS = ("speed_limit", "upstream", "downstream")


class TrafficFileError(ConfigError):
    """A scenario file's traffic tables are invalid; ``errors`` lists one ``"path: message"`` per bad field."""

    def __init__(self, source: str, errors: list[str]) -> None:
        self.source = source
        self.errors = list(errors)
        lines = "\n".join(f"  - {e}" for e in self.errors)
        super().__init__(f"{len(self.errors)} problem(s) in scenario file {source}:\n{lines}")


# --------------------------------------------------------------------------- tables
@dataclass(frozen=True)
class UnitsConfig:
    """``[units]``: the scale between paper units and SUMO's metres and seconds."""

    metres_per_unit: float = bounded(3.5, 0.0, None, lo_open=True, doc="metres per paper length unit")
    seconds_per_unit: float = bounded(1.0, 0.0, None, lo_open=True, doc="seconds per paper time unit")

    def speed_to_si(self, speed: float) -> float:
        """Paper speed (units per time unit) in m/s."""
        return speed * self.metres_per_unit / self.seconds_per_unit


@dataclass(frozen=True)
class RoadTrafficConfig:
    """The SUMO-only keys of ``[road]`` (paper units); lanes, lane width and length go to
    the lane change."""

    speed_limit: float = bounded(2.0, 0.0, None, lo_open=True, doc="lane speed limit for traffic (paper units)")
    upstream: float = bounded(20.0, 0.0, None, doc="road before the course, where traffic enters")
    downstream: float = bounded(8.0, 0.0, None, doc="road after the course, where traffic leaves")


@dataclass(frozen=True)
class VehicleTypeConfig:
    """One ``[[traffic.vehicle_types]]`` entry: a SUMO ``vType`` (SI units), plus the batched
    model's MOBIL keys (``mobil_*``; SUMO ignores them)."""

    id: str = dataclasses.field(default="car", metadata={"doc": "SUMO vType id"})
    share: float = bounded(1.0, 0.0, None, lo_open=True, doc="relative frequency in the traffic mix")
    car_follow_model: str = choice("Krauss", ("Krauss", "IDM"), doc="SUMO carFollowModel")
    lane_change_model: str = choice("LC2013", ("LC2013", "SL2015"), doc="SUMO laneChangeModel")
    length: float = bounded(4.5, 0.0, None, lo_open=True, doc="m")
    width: float = bounded(1.8, 0.0, None, lo_open=True, doc="m")
    min_gap: float = bounded(2.5, 0.0, None, doc="standstill gap to the leader (m)")
    accel: float = bounded(2.6, 0.0, None, lo_open=True, doc="m/s^2")
    decel: float = bounded(4.5, 0.0, None, lo_open=True, doc="comfortable deceleration (m/s^2)")
    emergency_decel: float = bounded(9.0, 0.0, None, lo_open=True, doc="m/s^2")
    tau: float = bounded(1.0, 0.0, None, lo_open=True, doc="desired time headway (s)")
    sigma: float = bounded(0.5, 0.0, 1.0, doc="Krauss driver imperfection")
    delta: float = bounded(4.0, 0.0, None, lo_open=True, doc="IDM acceleration exponent")
    max_speed: float = bounded(13.89, 0.0, None, lo_open=True, doc="m/s")
    speed_factor: float = bounded(1.0, 0.0, None, lo_open=True, doc="mean multiplier of the speed limit")
    speed_dev: float = bounded(0.1, 0.0, None, doc="standard deviation of the speed factor")
    lc_strategic: float = bounded(1.0, 0.0, None, doc="LC2013/SL2015 lcStrategic")
    lc_cooperative: float = bounded(1.0, 0.0, 1.0, doc="lcCooperative")
    lc_speed_gain: float = bounded(1.0, 0.0, None, doc="lcSpeedGain")
    lc_keep_right: float = bounded(1.0, 0.0, None, doc="lcKeepRight")
    lc_assertive: float = bounded(1.0, 0.0, None, lo_open=True, doc="lcAssertive")
    mobil_politeness: float = bounded(0.3, 0.0, 1.0, doc="batched traffic: MOBIL politeness p")
    mobil_threshold: float = bounded(0.2, 0.0, None, doc="batched traffic: MOBIL gain threshold (m/s^2)")
    mobil_keep_right: float = bounded(0.0, 0.0, None, doc="batched traffic: MOBIL bias towards lane 0 (m/s^2)")
    mobil_safe_decel: float = bounded(4.0, 0.0, None, lo_open=True, doc="batched traffic: MOBIL b_safe (m/s^2)")


@dataclass(frozen=True)
class TrafficLevelConfig:
    """One ``[traffic.levels.NAME]`` table (SI units; one value for every lane or one per
    lane, lane 0 at the bottom)."""

    density: tuple[float, ...] = bounded((0.0,), 0.0, 150.0, doc="vehicles per km and lane")
    vehicles_per_hour: tuple[float, ...] = bounded(
        (), 0.0, 3600.0, doc="inflow per lane; empty: density x mean desired speed"
    )
    insertion: str = choice("poisson", ("poisson", "uniform"), doc="inflow headways: exponential or even")
    populate: bool = dataclasses.field(default=True, metadata={"doc": "start episodes with the road at density"})


NO_TRAFFIC_LEVEL = "none"
"""The one level of a file without ``[traffic.levels]`` (density 0), and then its default."""


@dataclass(frozen=True)
class TrafficOptions:
    """The scalar keys of ``[traffic]``."""

    default: str = dataclasses.field(default="medium", metadata={"doc": "level used when none is named"})
    start_clearance: float = bounded(0.5, 0.0, None, doc="paper units kept free around each learned car at reset")
    start_clearance_behind: float = bounded(
        4.0, 0.0, None, doc="extra clearance behind each learned car at reset (paper units)"
    )
    observe: bool = dataclasses.field(
        default=False,
        metadata={"doc": "others part: false -> the other learned car only; true -> nearest K of all vehicles"},
    )
    learned_car_lanes: str = choice(
        "centre", LEARNED_CAR_LANES,
        doc="lanes where traffic sees a learned car: all its footprint overlaps (SUMO's sublane model, "
        "sumo.lateral_resolution > 0) or its centre's (SUMO's lane-based model)",
    )


class TableCollector:
    """Validates tables key by key, collecting one message per bad field."""

    def __init__(self) -> None:
        self.errors: list[str] = []

    def add(self, path: str, message: str) -> None:
        self.errors.append(f"{path}: {message}")

    def table(self, value: Any, path: str) -> Mapping[str, Any]:
        if value is None:
            return {}
        if not isinstance(value, Mapping):
            self.add(path, f"must be a table, got {value!r}")
            return {}
        return value

    def check_keys(
        self,
        cls: type,
        table: Mapping[str, Any],
        path: str,
        *,
        base: Any = None,
        rename: Mapping[str, str] | None = None,
        allowed: frozenset[str] | None = None,
    ) -> dict[str, Any]:
        """Check each key of ``table`` on its own against ``cls`` (from ``base``).

        Returns the good keys (renamed to ``cls`` field names; nested tables as dicts).
        """
        rename = dict(rename or {})
        base = cls() if base is None else base
        fields = {f.name: f for f in dataclasses.fields(cls)}
        allowed_keys = set(fields) if allowed is None else set(allowed)
        listed = sorted(rename) if rename else sorted(allowed_keys)
        good: dict[str, Any] = {}
        for key, value in table.items():
            name = rename.get(key, key)
            where = f"{path}.{key}"
            if name not in allowed_keys or (rename and key not in rename):
                self.add(where, f"unknown key; allowed keys: {listed}")
                continue
            current = getattr(base, name)
            if dataclasses.is_dataclass(current):
                sub = self.build(type(current), value, where, base=current)
                if sub is not None:
                    good[name] = to_dict(sub)
                continue
            if isinstance(current, tuple):
                value = as_tuple(value)
            try:
                from_dict(cls, {name: value}, base)
            except ConfigError as error:
                self.add(where, str(error))
                continue
            except ValueError:
                # a cross-field rule fired against the defaults: check the value itself only;
                # the rule is checked again on the whole table
                try:
                    check_field(cls.__name__, fields[name], tuple(value) if isinstance(value, list) else value)
                except ConfigError as error:
                    self.add(where, str(error))
                    continue
            good[name] = value
        return good

    def build(self, cls: type[T], value: Any, path: str, *, base: T | None = None) -> T | None:
        """Validate a whole table into ``cls`` (None if any field was bad)."""
        table = self.table(value, path)
        before = len(self.errors)
        good = self.check_keys(cls, table, path, base=base)
        if len(self.errors) > before:
            return None
        try:
            return from_dict(cls, good, base)
        except ValueError as error:
            self.add(path, str(error))
            return None


def as_tuple(value: Any) -> Any:
    """One number for a per-lane tuple field becomes a one-entry list."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return [value]
    return value




@dataclass(frozen=True)
class TrafficSpec:
    """The parsed ``[units]``, traffic keys of ``[road]`` and ``[traffic]`` of a scenario file."""

    units: UnitsConfig
    road: RoadTrafficConfig
    options: TrafficOptions
    vehicle_types: tuple[VehicleTypeConfig, ...]
    levels: tuple[tuple[str, TrafficLevelConfig], ...]
    lanes: int
    name: str = "scenario"

    @property
    def level_names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.levels)

    def level(self, name: str | None = None) -> TrafficLevelConfig:
        """The named traffic level (``None``: ``traffic.default``); an unknown name raises
        :class:`~simcore.traffic.TrafficConfigError` listing the defined ones."""
        name = self.options.default if name is None else name
        for level_name, level in self.levels:
            if level_name == name:
                return level
        raise TrafficConfigError(
            f"unknown traffic level {name!r} in scenario {self.name!r} (config field 'traffic'); "
            f"choose one of {list(self.level_names)}"
        )

    def per_lane(self, values: tuple[float, ...]) -> tuple[float, ...]:
        """A per-lane tuple from one value for all lanes or one per lane."""
        return tuple(values) * self.lanes if len(values) == 1 else tuple(values)

    def desired_speed(self, vtype: VehicleTypeConfig) -> float:
        """A vehicle type's mean desired speed (m/s): its top speed or the lane speed times its speed factor."""
        return min(vtype.max_speed, self.units.speed_to_si(self.road.speed_limit) * vtype.speed_factor)

    def mean_desired_speed(self) -> float:
        """Share-weighted mean desired speed of the traffic mix (m/s)."""
        total = sum(t.share for t in self.vehicle_types)
        return sum(t.share * self.desired_speed(t) for t in self.vehicle_types) / total

    def inflow(self, name: str | None = None) -> tuple[float, ...]:
        """Vehicles per hour entering each lane at the level."""
        level = self.level(name)
        if level.vehicles_per_hour:
            return self.per_lane(level.vehicles_per_hour)
        speed_kmh = 3.6 * self.mean_desired_speed() if self.vehicle_types else 0.0
        return tuple(d * speed_kmh for d in self.per_lane(level.density))

    def vehicle_classes(self) -> tuple[VehicleClass, ...]:
        """The vehicle types in the world's units: SUMO ``accel, decel, emergencyDecel, tau,
        minGap, maxSpeed, delta`` become the IDM's ``a, b, -, T, s0, -, delta`` (the desired
        speed ``v0`` is drawn per vehicle from the speed limit, ``speedFactor`` and ``speedDev``),
        the ``mobil_*`` keys MOBIL's ``p``, threshold, bias and ``b_safe``."""
        m, s = self.units.metres_per_unit, self.units.seconds_per_unit
        acc = s * s / m
        return tuple(
            VehicleClass(
                name=t.id, share=t.share, length=t.length / m, width=t.width / m, accel=t.accel * acc,
                decel=t.decel * acc, emergency_decel=t.emergency_decel * acc, time_headway=t.tau / s,
                min_gap=t.min_gap / m, max_speed=t.max_speed * s / m, delta=t.delta, speed_factor=t.speed_factor,
                speed_dev=t.speed_dev, politeness=t.mobil_politeness, threshold=t.mobil_threshold * acc,
                keep_right=t.mobil_keep_right * acc, safe_decel=t.mobil_safe_decel * acc,
            )
            for t in self.vehicle_types
        )  # fmt: skip

    def model_config(
        self,
        level: str | None,
        *,
        lane_width: float,
        course_length: float,
        dt: float,
        max_depart_delay: float = 5.0,
        capacity: int | None = None,
        observed: bool | None = None,
    ) -> TrafficConfig:
        """The batched model's parameters of ``level`` on this road (world units): the road
        runs from ``-upstream`` to ``course_length + downstream``; densities per km and lane
        become vehicles per length unit, inflows per hour vehicles per time unit.
        ``observed`` None takes ``traffic.observe``; ``max_depart_delay`` is in seconds."""
        m, s = self.units.metres_per_unit, self.units.seconds_per_unit
        chosen = self.level(level)
        if capacity is None and not any(self.per_lane(chosen.density)) and not any(self.inflow(level)):
            # an empty level keeps the slots of the file's largest, so a K that fits the
            # other levels fits it too (one observation layout for every level)
            others = [
                self.model_config(name, lane_width=lane_width, course_length=course_length, dt=dt).slots
                for name in self.level_names
                if any(self.per_lane(self.level(name).density)) or any(self.inflow(name))
            ]
            capacity = max(others, default=None)
        return TrafficConfig(
            lanes=self.lanes, lane_width=lane_width, road_start=-self.road.upstream,
            road_end=course_length + self.road.downstream, speed_limit=self.road.speed_limit, dt=dt,
            vehicle_types=self.vehicle_classes(),
            density=tuple(d * m / 1000.0 for d in self.per_lane(chosen.density)),
            inflow=tuple(q * s / 3600.0 for q in self.inflow(level)), insertion=chosen.insertion,
            populate=chosen.populate, max_depart_delay=max_depart_delay / s,
            start_clearance=self.options.start_clearance, start_clearance_behind=self.options.start_clearance_behind,
            capacity=capacity, observed=self.options.observe if observed is None else observed,
            learned_car_lanes=self.options.learned_car_lanes,
        )  # fmt: skip


def read_toml(path: Path) -> dict[str, Any]:
    """The raw table of a TOML file (a syntax or encoding error raises :class:`TrafficFileError`)."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as error:
        raise TrafficFileError(str(path), [f"TOML syntax: {error}"]) from error
    except UnicodeDecodeError as error:
        problem = f"not a text (UTF-8) TOML file: {error.reason} at byte {error.start}"
        raise TrafficFileError(str(path), [problem]) from None


def parse_traffic_tables(
    table: Mapping[str, Any],
    lanes: int,
    c: TableCollector,
    *,
    other_road_keys: frozenset[str] = frozenset(),
    name: str = "scenario",
) -> TrafficSpec | None:
    """Validate ``[units]``, the traffic keys of ``[road]`` and ``[traffic]`` of a raw
    scenario table, adding one message per bad field to ``c`` (None if any was bad).
    ``lanes`` is the road's lane count (per-lane values); ``other_road_keys`` are the
    ``[road]`` keys another parser reads (the lane change's)."""
    before = len(c.errors)
    units = c.build(UnitsConfig, table.get("units"), "units")
    road = c.table(table.get("road"), "road")
    extra = {k: v for k, v in road.items() if k not in other_road_keys}
    for key in sorted(set(extra) - set(ROAD_TRAFFIC_KEYS)):
        c.add(f"road.{key}", f"unknown key; allowed keys: {sorted(set(other_road_keys) | set(ROAD_TRAFFIC_KEYS))}")
    road_traffic = c.build(RoadTrafficConfig, {k: v for k, v in extra.items() if k in ROAD_TRAFFIC_KEYS}, "road")
    traffic = c.table(table.get("traffic"), "traffic")
    options = c.build(TrafficOptions, {k: v for k, v in traffic.items() if k not in TRAFFIC_COLLECTIONS}, "traffic")
    types_raw = traffic.get("vehicle_types", [])
    vehicle_types: list[VehicleTypeConfig] = []
    if not isinstance(types_raw, list):
        c.add("traffic.vehicle_types", f"must be an array of tables ([[traffic.vehicle_types]]), got {types_raw!r}")
        types_raw = []
    for i, entry in enumerate(types_raw):
        vtype = c.build(VehicleTypeConfig, entry, f"traffic.vehicle_types[{i}]")
        if vtype is None:
            continue
        if not ID_PATTERN.match(vtype.id) or vtype.id.startswith("learned"):
            c.add(
                f"traffic.vehicle_types[{i}].id",
                f"= {vtype.id!r} must be letters, digits, '_', '.', '-' "
                "and must not start with 'learned' (reserved for the learned cars)",
            )
        elif vtype.id in {t.id for t in vehicle_types} or vtype.id == "traffic":
            c.add(f"traffic.vehicle_types[{i}].id", f"= {vtype.id!r} is used twice (or is the reserved 'traffic')")
        vehicle_types.append(vtype)
    levels_raw = c.table(traffic.get("levels", {}), "traffic.levels")
    levels: list[tuple[str, TrafficLevelConfig]] = []
    for level_name, entry in levels_raw.items():
        path = f"traffic.levels.{level_name}"
        if not ID_PATTERN.match(level_name):
            c.add(path, "level names must be letters, digits, '_', '.', '-'")
            continue
        level = c.build(TrafficLevelConfig, entry, path)
        if level is None:
            continue
        for key in ("density", "vehicles_per_hour"):
            values = getattr(level, key)
            if len(values) not in ((0, 1, lanes) if key == "vehicles_per_hour" else (1, lanes)):
                c.add(f"{path}.{key}", f"= {list(values)} must have one value or one per lane ({lanes})")
        if (any(level.density) or any(level.vehicles_per_hour)) and not types_raw:
            c.add(path, "has traffic but traffic.vehicle_types is empty")
        levels.append((level_name, level))
    if "levels" not in traffic:  # left out: an empty road (a file that is about its road and cars)
        levels = [(NO_TRAFFIC_LEVEL, TrafficLevelConfig())]
        if options is not None and "default" not in traffic:
            options = dataclasses.replace(options, default=NO_TRAFFIC_LEVEL)
    if not levels:
        c.add("traffic.levels", "must define at least one traffic level, e.g. [traffic.levels.none]")
    if options is not None and levels and options.default not in dict(levels):
        names = [n for n, _ in levels]
        c.add("traffic.default", f"= {options.default!r} is not a defined level; choose one of {names}")
    if len(c.errors) > before or units is None or road_traffic is None or options is None:
        return None
    spec = TrafficSpec(units, road_traffic, options, tuple(vehicle_types), tuple(levels), lanes, name)
    _check_levels_fit(spec, c)
    return spec if len(c.errors) == before else None


def _check_levels_fit(spec: TrafficSpec, c: TableCollector) -> None:
    """Every level's density must fit the road at the vehicles' minimum gaps (named per level)."""
    if not spec.vehicle_types:
        return
    spacing = max(t.length + t.min_gap for t in spec.vehicle_types)
    limit = 1000.0 / spacing
    for name, level in spec.levels:
        for lane, density in enumerate(spec.per_lane(level.density)):
            if density > limit:
                c.add(
                    f"traffic.levels.{name}.density",
                    f"= {density:g} vehicles/km in lane {lane} is more than the road holds at the minimum gap "
                    f"(longest vehicle + its min_gap = {spacing:g} m); allowed [0, {limit:.4g}]",
                )
                break


def load_traffic_spec(path: Path, lanes: int | None = None) -> TrafficSpec:
    """The traffic tables of the scenario file ``path`` (``lanes`` None: the file's
    ``road.lanes``, default 4); raises :class:`TrafficFileError` listing every bad field."""
    table = read_toml(path)
    road = table.get("road", {})
    if lanes is None:
        lanes = road.get("lanes", 4) if isinstance(road, Mapping) else 4
        if isinstance(lanes, bool) or not isinstance(lanes, int) or lanes < 1:
            raise TrafficFileError(str(path), [f"road.lanes: = {lanes!r} must be an integer >= 1"])
    c = TableCollector()
    name = table.get("name", path.stem)
    spec = parse_traffic_tables(
        table, lanes, c, other_road_keys=frozenset({"lanes", "lane_width", "length", "segments", "curvature"}),
        name=str(name),
    )
    if spec is None:
        raise TrafficFileError(str(path), c.errors)
    return spec
