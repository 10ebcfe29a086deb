"""Lane-change scenario files (TOML): the dataclasses, the loader and its validation.

One file describes a lane-change scenario completely (the format is documented, table by
table, in ``sumo_scenarios/README.md``): the road, the learned cars (format 1: their start
regions and goal sets through the lane change's rule parameters in ``[agents]``; format 2:
a list of cars, ``[[agents]]``, each with its start lane, start x range and goal lane, their
shared settings in ``[learned]``; both map onto :class:`lanechange.scenario.LaneChangeConfig`,
format 2's list onto its ``cars``), the reward and noise
constants, the scale between the paper's units and metres, the background traffic
(vehicle types with their SUMO driver models, and named traffic levels as per-lane
densities or flows) and a few SUMO options. The same :class:`ScenarioFile` builds

* the lane change of the other hosts: :attr:`ScenarioFile.lane_change` is a
  :class:`lanechange.scenario.LaneChangeConfig` (``lanechange_overrides()`` gives it as the
  keyword overrides ``lanechange.batched_env`` and the highway-env host take), and
* the SUMO network and routes (:mod:`sumo_scenarios.network`).

Units: ``[road]``, ``[agents]``, ``[reward]`` and ``[noise]`` are in paper units (a lane is
about 1 wide, speeds are in units per time unit); ``[traffic]`` vehicle types, densities
and flows are in SUMO's SI units (metres, seconds, vehicles per km or hour), because that
is how traffic is usually specified. ``[units]`` converts between the two.

Validation reuses :mod:`simcore.config` (``from_dict`` and the field helpers): every key is
checked on its own first, so the :class:`ScenarioFileError` lists *every* bad field with
its dotted path in the file, then cross-field rules are checked. Written by hand (rather
than a schema library) because the lane-change fields already carry their ranges in
``simcore.config`` metadata, and the file maps onto those dataclasses directly.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from lanechange.scenario import (
    SCENARIO_DIR,
    TRAFFIC_CONFIG_FIELDS,
    CarSpec,
    LaneChangeConfig,
    LaneChangeScenario,
    level_traffic_config,
)
from lanechange.segments import RoadSegment
from simcore.config import bounded, deep_merge, from_dict, to_dict
from simcore.rules import NoiseConfig, RewardConfig
from simcore.traffic_file import (
    ID_PATTERN,
    RoadTrafficConfig,
    TableCollector,
    TrafficFileError,
    TrafficLevelConfig,
    TrafficOptions,
    TrafficSpec,
    UnitsConfig,
    VehicleTypeConfig,
    parse_traffic_tables,
    read_toml,
)

__all__ = [
    "FORMATS", "FORMAT_VERSION", "SCENARIO_DIR", "TRAFFIC_LEVELS", "RoadTrafficConfig", "ScenarioFile",
    "ScenarioFileError", "SumoConfig", "TrafficLevelConfig", "TrafficOptions", "UnitsConfig", "VehicleTypeConfig",
    "apply_overrides", "load_scenario", "parse_scenario", "read_scenario_table", "scenario_path", "shipped_scenarios",
]

T = TypeVar("T")

FORMAT_VERSION = 1
"""The format of the normalised content (:meth:`ScenarioFile.to_dict`, the content hash):
format 1's tables, whatever format the file was written in, so a file's identity does not
change with the format it is written in."""
FORMATS = (1, 2)
"""The formats this version reads: 1 (``[agents]``: the lane change's car rules) and 2
(``[[agents]]``: a list of learned cars, their shared settings in ``[learned]``)."""
CAR_KEYS = tuple(f.name for f in dataclasses.fields(CarSpec))
"""The keys of one ``[[agents]]`` table (format 2)."""
REQUIRED_CAR_KEYS = ("name", "start_lane", "goal_lane")
TRAFFIC_LEVELS = ("none", "light", "medium", "heavy")
"""The levels every shipped scenario defines (user files may define any names)."""


class ScenarioFileError(TrafficFileError):
    """A scenario file is invalid; ``errors`` lists one ``"path: message"`` per bad field."""


# --------------------------------------------------------------------------- tables
@dataclass(frozen=True)
class SumoConfig:
    """``[sumo]``: simulation options."""

    lateral_resolution: float = bounded(0.0, 0.0, None, doc="sublane width in m (0: sublane model off)")
    max_depart_delay: float = bounded(5.0, 0.0, None, doc="s a blocked inflow vehicle waits before it is dropped")


@dataclass(frozen=True)
class ScenarioFile:
    """A validated scenario file (see the module docstring and ``README.md``)."""

    name: str
    description: str
    lane_change: LaneChangeConfig
    units: UnitsConfig
    road: RoadTrafficConfig
    traffic: TrafficOptions
    vehicle_types: tuple[VehicleTypeConfig, ...]
    levels: tuple[tuple[str, TrafficLevelConfig], ...]
    sumo: SumoConfig
    source: str = dataclasses.field(default="<dict>", compare=False)

    # -------------------------------------------------------------- lane change side
    @property
    def variant(self) -> str:
        return self.lane_change.variant

    def lanechange_overrides(self) -> dict[str, Any]:
        """The lane change as keywords of ``lanechange.make_scenario(sf.variant, **overrides)``
        (and ``batched_env``, ``parallel_env``): every field but ``variant``."""
        return {k: v for k, v in to_dict(self.lane_change).items() if k != "variant"}

    def lanechange_scenario(self, traffic: str | None = None) -> LaneChangeScenario:
        """The lane change; with ``traffic`` (a level of this file), with this file's batched
        traffic of that level (the same tables the SUMO routes are written from)."""
        if traffic is None:
            return LaneChangeScenario.from_config(self.lane_change)
        config = dataclasses.replace(self.lane_change, traffic=traffic)
        scenario = LaneChangeScenario.from_config(dataclasses.replace(config, traffic=None))
        model = level_traffic_config(config, self.traffic_spec)
        assert model is not None
        model = dataclasses.replace(model, max_depart_delay=self.sumo.max_depart_delay / self.units.seconds_per_unit)
        return dataclasses.replace(scenario, config=config, traffic_config=model)

    def batched_env(
        self, num_envs: int = 1, *, solo: bool = False, seed: int | None = None, traffic: str | None = None
    ) -> Any:
        """The batched (training) twin of this scenario's lane change; ``traffic`` (a level
        of this file) adds the batched background traffic of that level."""
        from simcore.batched_env import BatchedMultiAgentEnv

        return BatchedMultiAgentEnv(self.lanechange_scenario(traffic), num_envs, solo=solo, seed=seed)

    def highway_env(self, render_mode: str | None = None, **host_config: Any) -> Any:
        """The highway-env host of this lane change (``gymnasium.make("lanechange/<variant>-v0")``).

        ``host_config`` takes :class:`lanechange.road.HostConfig` fields; ``metres_per_unit``
        defaults to this file's ``units.metres_per_unit``.
        """
        import gymnasium

        import lanechange  # noqa: F401  (registers the ids)

        config = {**self.lanechange_overrides(), "metres_per_unit": self.units.metres_per_unit, **host_config}
        return gymnasium.make(f"lanechange/{self.lane_change.variant}-v0", config=config, render_mode=render_mode)

    # -------------------------------------------------------------- traffic side
    @property
    def traffic_spec(self) -> TrafficSpec:
        """The traffic tables as the batched traffic reads them (:mod:`simcore.traffic_file`)."""
        return TrafficSpec(
            self.units, self.road, self.traffic, self.vehicle_types, self.levels, self.lane_change.lanes, self.name
        )

    @property
    def level_names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.levels)

    def level(self, name: str | None = None) -> TrafficLevelConfig:
        """The named traffic level (``None``: ``traffic.default``)."""
        return self.traffic_spec.level(name)

    def per_lane(self, values: tuple[float, ...]) -> tuple[float, ...]:
        """A per-lane tuple from one value for all lanes or one per lane."""
        return self.traffic_spec.per_lane(values)

    def mean_desired_speed(self) -> float:
        """Share-weighted mean desired speed of the traffic mix (m/s)."""
        return self.traffic_spec.mean_desired_speed()

    def inflow(self, name: str | None = None) -> tuple[float, ...]:
        """Vehicles per hour entering each lane at the level."""
        return self.traffic_spec.inflow(name)

    @property
    def road_start(self) -> float:
        """x of the road's upstream end (paper units; the course starts at 0)."""
        return -self.road.upstream

    @property
    def road_end(self) -> float:
        return self.lane_change.road_length + self.road.downstream

    # -------------------------------------------------------------- identity
    def to_dict(self) -> dict[str, Any]:
        """The normalised file content (every default filled in) as TOML-shaped tables."""
        lane = to_dict(self.lane_change)
        agents = {k: v for k, v in lane.items() if k not in _LANE_FROM_OTHER_TABLES}
        # fields added after format 1 are left out at their defaults, so a file keeps its identity
        for table, key, default in _LATER_DEFAULTS:
            where = agents if table == "agents" else lane[table]
            if where.get(key, default) == default:
                where.pop(key, None)
        return {
            "format": FORMAT_VERSION,
            "name": self.name,
            "description": self.description,
            "units": to_dict(self.units),
            "road": {
                "lanes": lane["lanes"],
                "lane_width": lane["lane_width"],
                "length": lane["road_length"],
                **({"segments": lane["segments"]} if lane.get("segments") is not None else {}),
                **({"curvature": lane["curvature"]} if lane.get("curvature", 0.0) != 0.0 else {}),
                **to_dict(self.road),
            },
            "agents": agents,
            "reward": lane["reward"],
            "noise": lane["noise"],
            "traffic": {
                **to_dict(self.traffic),
                "vehicle_types": [to_dict(t) for t in self.vehicle_types],
                "levels": {name: to_dict(level) for name, level in self.levels},
            },
            "sumo": to_dict(self.sumo),
        }

    def content_hash(self) -> str:
        """SHA-256 of the normalised content (hex), the identity of the scenario."""
        blob = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()


# --------------------------------------------------------------------------- loading
_ROAD_LANE_KEYS = {"lanes": "lanes", "lane_width": "lane_width", "length": "road_length", "curvature": "curvature"}
SEGMENT_KEYS = ("length", "lanes")
"""The keys of one ``[[road.segments]]`` table (both required)."""
_LATER_DEFAULTS = (("agents", "learned_car_lanes", None), ("reward", "action_cost", 0.0))
"""Normalised-content keys added after the shipped files' identities were fixed: (table, key,
default); :meth:`ScenarioFile.to_dict` leaves each out at its default (as ``road.curvature``)."""
_LANE_FROM_OTHER_TABLES = frozenset({"lanes", "lane_width", "road_length", "segments", "curvature", "reward", "noise"})
_AGENT_KEYS = (
    frozenset(f.name for f in dataclasses.fields(LaneChangeConfig)) - _LANE_FROM_OTHER_TABLES - TRAFFIC_CONFIG_FIELDS
)
TOP_LEVEL_KEYS = ("format", "name", "description", "units", "road", "agents", "learned", "reward", "noise", "traffic",
                  "sumo")


def shipped_scenarios() -> tuple[str, ...]:
    """Names of the scenario files shipped with the package."""
    return tuple(sorted(p.stem for p in SCENARIO_DIR.glob("*.toml")))


def scenario_path(name_or_path: str | Path) -> Path:
    """The file of a shipped scenario name (``"C2"``) or an explicit path."""
    candidate = Path(name_or_path)
    if candidate.suffix == ".toml" or candidate.exists():
        if candidate.is_dir():
            raise ScenarioFileError(str(candidate), ["is a directory; give a .toml file"])
        if not candidate.is_file():
            raise FileNotFoundError(f"scenario file {candidate} does not exist")
        return candidate
    shipped = SCENARIO_DIR / f"{name_or_path}.toml"
    if shipped.is_file():
        return shipped
    raise ValueError(
        f"unknown scenario {str(name_or_path)!r}: not a shipped scenario {list(shipped_scenarios())} "
        "and not a path to a .toml file"
    )


def read_scenario_table(name_or_path: str | Path) -> tuple[dict[str, Any], str]:
    """The raw TOML table of a scenario file and its source name (syntax errors raise)."""
    path = scenario_path(name_or_path)
    try:
        return read_toml(path), str(path)
    except TrafficFileError as error:
        raise ScenarioFileError(error.source, error.errors) from None


def load_scenario(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None) -> ScenarioFile:
    """Load and validate a shipped scenario (``"C2"``, ``"C2-fixed"``, ``"C3"``, ``"C4"``) or a ``.toml`` path.

    ``overrides`` are merged into the file before validation; they take the same keys as
    :func:`apply_overrides`.
    """
    table, source = read_scenario_table(name_or_path)
    if overrides:
        tables = [k for k in TOP_LEVEL_KEYS if k not in ("format", "name", "description")]
        lane_fields = sorted(_AGENT_KEYS | {"lanes", "lane_width", "road_length", "segments", "curvature"})
        unknown = [k for k in overrides if k not in tables and k not in lane_fields]
        if unknown:
            raise ScenarioFileError(
                f"{source} (overrides)",
                [f"{k}: unknown key; allowed: scenario tables {tables} and lane-change fields {lane_fields}"
                 for k in unknown],
            )  # fmt: skip
        table = apply_overrides(table, overrides)
    return parse_scenario(table, source)


def apply_overrides(table: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Deep-merge ``overrides`` into a raw scenario table.

    Keys may be scenario-file tables (``units``, ``road``, ``agents``, ``learned``, ``reward``,
    ``noise``, ``traffic``, ``sumo``; merged key by key) or flat
    :class:`~lanechange.scenario.LaneChangeConfig` fields (``max_steps=100``,
    ``road_length=14``, ``variant="C2-fixed"``), which go where the file keeps them (format 2:
    ``cars`` replaces the ``[[agents]]`` list, the other car fields go to ``[learned]``); so the
    ``env_config`` of a trained lane-change run applies unchanged. Unknown keys are kept
    and reported by the validation.
    """
    out = deep_merge({}, table)
    listed = isinstance(out.get("agents"), list) or "learned" in out  # format 2
    settings = "learned" if listed else "agents"
    for key, value in overrides.items():
        if key in ("units", "road", "agents", "learned", "reward", "noise", "traffic", "sumo"):
            if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
                out[key] = deep_merge(out[key], value)
            else:
                out[key] = value
        elif key in ("lanes", "lane_width", "segments", "curvature"):
            out.setdefault("road", {})[key] = value
        elif key == "road_length":
            out.setdefault("road", {})["length"] = value
        elif key == "cars" and listed:
            out["agents"] = value
        elif key in _AGENT_KEYS:
            agents = out.setdefault(settings, {})
            if isinstance(value, Mapping) and isinstance(agents.get(key), Mapping):
                agents[key] = deep_merge(agents[key], value)
            else:
                agents[key] = value
        else:
            out[key] = value
    return out


def default_variant(count: int) -> str:
    """The variant of a format-2 file that lists ``count`` cars and names none: the env name a
    run of it trains as (2 cars: C2-fixed, 3: C3, 4 or more: C4)."""
    return {2: "C2-fixed", 3: "C3"}.get(count, "C4")


def _agent_table(table: Mapping[str, Any], fmt: Any, c: TableCollector) -> tuple[dict[str, Any], str]:
    """The :class:`LaneChangeConfig` keys of the learned cars and the table they came from:
    format 1's ``[agents]``; format 2's ``[learned]`` with the ``[[agents]]`` list as ``cars``
    (each car checked key by key, as ``agents[i].key``)."""
    raw = table.get("agents")
    if fmt != 2:
        if isinstance(raw, list):
            c.add("agents", "is a list of cars ([[agents]]), which needs format = 2 (format 1's [agents] is a table)")
            return {}, "agents"
        if "learned" in table:
            c.add("learned", "is format 2's table of the cars' shared settings; format 1 keeps them in [agents]")
        return dict(c.table(raw, "agents")), "agents"
    learned = dict(c.table(table.get("learned"), "learned"))
    if "cars" in learned:
        c.add("learned.cars", "list the cars as [[agents]] tables")
        learned.pop("cars")
    if raw is None:
        return learned, "learned"
    if not isinstance(raw, list):
        c.add("agents", "must be a list of car tables ([[agents]]) in format 2; their shared settings go in [learned]")
        return learned, "learned"
    road = table.get("road")
    lanes = road.get("lanes", LaneChangeConfig().lanes) if isinstance(road, Mapping) else LaneChangeConfig().lanes
    before = len(c.errors)
    cars = []
    for path, entry, car, _ in _listed_tables(raw, "agents", CarSpec, REQUIRED_CAR_KEYS, CAR_KEYS, "car", c):
        if car is None:
            continue
        for key in ("start_lane", "goal_lane"):
            lane = getattr(car, key)
            if key in entry and isinstance(lanes, int) and not 0 <= lane < lanes:
                c.add(f"{path}.{key}", f"= {lane} is out of range; allowed [0, {lanes - 1}] on a road of "
                      f"road.lanes = {lanes}")
        cars.append(to_dict(car))
    if len(c.errors) == before:  # the list's own rules (distinct lanes, ...) on whole cars only
        learned["cars"] = cars
    learned.setdefault("variant", default_variant(len(raw)))
    return learned, "learned"


def _listed_tables(
    raw: list[Any], where: str, cls: type[T], required: tuple[str, ...], keys: tuple[str, ...], what: str,
    c: TableCollector,
) -> list[tuple[str, Mapping[str, Any], T | None, list[str]]]:
    """Each table of a TOML list (``[[agents]]``, ``[[road.segments]]``) checked key by key as
    ``where[i].key``: ``(path, table, built or None, missing required keys)`` per table (one
    that is not a table is reported and left out)."""
    out = []
    optional = [k for k in keys if k not in required]
    for i, entry in enumerate(raw):
        path = f"{where}[{i}]"
        if not isinstance(entry, Mapping):
            c.add(path, f"must be a table, got {entry!r}")
            continue
        missing = [key for key in required if key not in entry]
        for key in missing:
            c.add(f"{path}.{key}", f"required (each {what} has {list(required)}"
                  + (f"; optional: {optional})" if optional else ")"))
        out.append((path, entry, c.build(cls, entry, path), missing))
    return out


def _road_segments(road: Mapping[str, Any], c: TableCollector) -> dict[str, Any]:
    """The :class:`LaneChangeConfig` keys of ``road.segments`` (each segment checked key by key,
    as ``road.segments[i].key``): ``segments`` and, where ``[road]`` leaves them out, the
    ``lanes`` (the widest segment's) and ``road_length`` (their sum) they imply."""
    raw = road.get("segments")
    if raw is None:
        return {}
    if not isinstance(raw, list) or not raw:
        c.add("road.segments", f"= {raw!r} must be a non-empty list of segment tables ([[road.segments]], "
              f"each with {list(SEGMENT_KEYS)})")
        return {}
    segments = [segment for _, _, segment, missing in
                _listed_tables(raw, "road.segments", RoadSegment, SEGMENT_KEYS, SEGMENT_KEYS, "segment", c)
                if segment is not None and not missing]
    if len(segments) != len(raw):
        return {}
    out: dict[str, Any] = {"segments": [to_dict(segment) for segment in segments]}
    if "lanes" not in road:
        out["lanes"] = max(segment.lanes for segment in segments)
    if "length" not in road:
        out["road_length"] = sum(float(segment.length) for segment in segments)
    return out


def parse_scenario(table: Mapping[str, Any], source: str = "<dict>") -> ScenarioFile:
    """Validate a raw scenario table; raises :class:`ScenarioFileError` listing every problem."""
    c = TableCollector()
    if not isinstance(table, Mapping):
        raise ScenarioFileError(source, [f"<file>: must be a table, got {table!r}"])
    for key in table:
        if key not in TOP_LEVEL_KEYS:
            c.add(key, f"unknown key; allowed top-level keys: {list(TOP_LEVEL_KEYS)}")
    fmt = table.get("format", 2 if isinstance(table.get("agents"), list) or "learned" in table else 1)
    if fmt not in FORMATS or isinstance(fmt, bool):
        c.add("format", f"= {fmt!r} is not supported; this version reads formats {list(FORMATS)}")
    name = table.get("name")
    if name is None and ID_PATTERN.match(Path(source).stem):  # left out: the file's own name
        name = Path(source).stem
    if not isinstance(name, str) or not ID_PATTERN.match(name):
        c.add("name", f"= {name!r} must be a non-empty string of letters, digits, '_', '.', '-'")
        name = "invalid"
    description = table.get("description", "")
    if not isinstance(description, str):
        c.add("description", f"= {description!r} must be a string")
        description = ""

    # the lane change: [road] lane keys, [agents], [reward], [noise]
    road = c.table(table.get("road"), "road")
    lane_overrides: dict[str, Any] = {}
    lane_overrides.update(
        c.check_keys(
            LaneChangeConfig, {k: v for k, v in road.items() if k in _ROAD_LANE_KEYS}, "road", rename=_ROAD_LANE_KEYS
        )
    )
    lane_overrides.update(_road_segments(road, c))
    agents, agents_path = _agent_table(table, fmt, c)
    lane_overrides.update(c.check_keys(LaneChangeConfig, agents, agents_path, allowed=_AGENT_KEYS))
    reward = c.build(RewardConfig, table.get("reward"), "reward")
    noise = c.build(NoiseConfig, table.get("noise"), "noise")
    if reward is not None:
        lane_overrides["reward"] = to_dict(reward)
    if noise is not None:
        lane_overrides["noise"] = to_dict(noise)
    lane_change: LaneChangeConfig | None = None
    try:  # cross-field rules, on the fields that passed (bad ones were reported above)
        lane_change = from_dict(LaneChangeConfig, lane_overrides)
    except ValueError as error:
        c.add(agents_path, str(error))
    if lane_change is not None and lane_change.shape.kind != "box":
        c.add("agents.shape.kind", f"= {lane_change.shape.kind!r}: the SUMO host needs cars as boxes ('box')")

    # [units], the traffic keys of [road], [traffic]: the parser the batched traffic shares
    lanes = lane_change.lanes if lane_change is not None else lane_overrides.get("lanes", LaneChangeConfig().lanes)
    spec = parse_traffic_tables(table, lanes, c, other_road_keys=frozenset({*_ROAD_LANE_KEYS, "segments"}), name=name)
    vehicle_types = spec.vehicle_types if spec is not None else ()
    sumo = c.build(SumoConfig, table.get("sumo"), "sumo")
    if sumo is not None and sumo.lateral_resolution == 0.0:
        for i, vtype in enumerate(vehicle_types):
            if vtype.lane_change_model == "SL2015":
                c.add(
                    f"traffic.vehicle_types[{i}].lane_change_model",
                    "= 'SL2015' needs the sublane model: set sumo.lateral_resolution > 0 (e.g. 0.8)",
                )

    if c.errors:
        raise ScenarioFileError(source, c.errors)
    assert lane_change is not None and spec is not None and sumo is not None
    return ScenarioFile(
        name=name,
        description=description,
        lane_change=lane_change,
        units=spec.units,
        road=spec.road,
        traffic=spec.options,
        vehicle_types=spec.vehicle_types,
        levels=spec.levels,
        sumo=sumo,
        source=source,
    )
