"""Lane-change scenario files (TOML): the dataclasses, the loader and its validation.

One file describes a lane-change scenario completely (the format is documented, table by
table, in ``sumo_scenarios/README.md``): the road, the two learned cars (their start
regions and goal sets through the lane change's rule parameters), the reward and noise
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
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from lanechange.scenario import LaneChangeConfig, LaneChangeScenario
from simcore.config import ConfigError, bounded, check_field, choice, deep_merge, from_dict, to_dict, tomllib
from simcore.rules import NoiseConfig, RewardConfig

T = TypeVar("T")

FORMAT_VERSION = 1
SCENARIO_DIR = Path(__file__).with_name("scenarios")
TRAFFIC_LEVELS = ("none", "light", "medium", "heavy")
"""The levels every shipped scenario defines (user files may define any names)."""

_ID = re.compile(r"^[A-Za-z0-9_.-]+$")


class ScenarioFileError(ConfigError):
    """A scenario file is invalid; ``errors`` lists one ``"path: message"`` per bad field."""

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
    """One ``[[traffic.vehicle_types]]`` entry: a SUMO ``vType`` (SI units)."""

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

    def lanechange_scenario(self) -> LaneChangeScenario:
        return LaneChangeScenario.from_config(self.lane_change)

    def batched_env(self, num_envs: int = 1, *, solo: bool = False, seed: int | None = None) -> Any:
        """The batched (training) twin of this scenario's lane change."""
        from simcore.batched_env import BatchedMultiAgentEnv

        return BatchedMultiAgentEnv(self.lanechange_scenario(), num_envs, solo=solo, seed=seed)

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
    def level_names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.levels)

    def level(self, name: str | None = None) -> TrafficLevelConfig:
        """The named traffic level (``None``: ``traffic.default``)."""
        name = self.traffic.default if name is None else name
        for level_name, level in self.levels:
            if level_name == name:
                return level
        raise ValueError(
            f"unknown traffic level {name!r} in scenario {self.name!r}; choose one of {list(self.level_names)}"
        )

    def per_lane(self, values: tuple[float, ...]) -> tuple[float, ...]:
        """A per-lane tuple from one value for all lanes or one per lane."""
        lanes = self.lane_change.lanes
        return tuple(values) * lanes if len(values) == 1 else tuple(values)

    def mean_desired_speed(self) -> float:
        """Share-weighted mean desired speed of the traffic mix (m/s)."""
        limit = self.units.speed_to_si(self.road.speed_limit)
        total = sum(t.share for t in self.vehicle_types)
        return sum(t.share * min(t.max_speed, limit * t.speed_factor) for t in self.vehicle_types) / total

    def inflow(self, name: str | None = None) -> tuple[float, ...]:
        """Vehicles per hour entering each lane at the level."""
        level = self.level(name)
        if level.vehicles_per_hour:
            return self.per_lane(level.vehicles_per_hour)
        speed_kmh = 3.6 * self.mean_desired_speed() if self.vehicle_types else 0.0
        return tuple(d * speed_kmh for d in self.per_lane(level.density))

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
        return {
            "format": FORMAT_VERSION,
            "name": self.name,
            "description": self.description,
            "units": to_dict(self.units),
            "road": {
                "lanes": lane["lanes"],
                "lane_width": lane["lane_width"],
                "length": lane["road_length"],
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
_ROAD_LANE_KEYS = {"lanes": "lanes", "lane_width": "lane_width", "length": "road_length"}
_LANE_FROM_OTHER_TABLES = frozenset({"lanes", "lane_width", "road_length", "reward", "noise"})
_AGENT_KEYS = frozenset(f.name for f in dataclasses.fields(LaneChangeConfig)) - _LANE_FROM_OTHER_TABLES
TOP_LEVEL_KEYS = ("format", "name", "description", "units", "road", "agents", "reward", "noise", "traffic", "sumo")
_TRAFFIC_COLLECTIONS = ("vehicle_types", "levels")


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
        return tomllib.loads(path.read_text(encoding="utf-8")), str(path)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioFileError(str(path), [f"TOML syntax: {error}"]) from error
    except UnicodeDecodeError as error:
        problem = f"not a text (UTF-8) TOML file: {error.reason} at byte {error.start}"
        raise ScenarioFileError(str(path), [problem]) from None


def load_scenario(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None) -> ScenarioFile:
    """Load and validate a shipped scenario (``"C2"``, ``"C2-fixed"``) or a ``.toml`` path.

    ``overrides`` are merged into the file before validation; they take the same keys as
    :func:`apply_overrides`.
    """
    table, source = read_scenario_table(name_or_path)
    if overrides:
        tables = [k for k in TOP_LEVEL_KEYS if k not in ("format", "name", "description")]
        lane_fields = sorted(_AGENT_KEYS | {"lanes", "lane_width", "road_length"})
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

    Keys may be scenario-file tables (``units``, ``road``, ``agents``, ``reward``,
    ``noise``, ``traffic``, ``sumo``; merged key by key) or flat
    :class:`~lanechange.scenario.LaneChangeConfig` fields (``max_steps=100``,
    ``road_length=14``, ``variant="C2-fixed"``), which go where the file keeps them; so the
    ``env_config`` of a trained lane-change run applies unchanged. Unknown keys are kept
    and reported by the validation.
    """
    out = deep_merge({}, table)
    for key, value in overrides.items():
        if key in ("units", "road", "agents", "reward", "noise", "traffic", "sumo"):
            if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
                out[key] = deep_merge(out[key], value)
            else:
                out[key] = value
        elif key in ("lanes", "lane_width"):
            out.setdefault("road", {})[key] = value
        elif key == "road_length":
            out.setdefault("road", {})["length"] = value
        elif key in _AGENT_KEYS:
            agents = out.setdefault("agents", {})
            if isinstance(value, Mapping) and isinstance(agents.get(key), Mapping):
                agents[key] = deep_merge(agents[key], value)
            else:
                agents[key] = value
        else:
            out[key] = value
    return out


class _Collector:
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
                value = _as_tuple(value)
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


def _as_tuple(value: Any) -> Any:
    """One number for a per-lane tuple field becomes a one-entry list."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return [value]
    return value


def parse_scenario(table: Mapping[str, Any], source: str = "<dict>") -> ScenarioFile:
    """Validate a raw scenario table; raises :class:`ScenarioFileError` listing every problem."""
    c = _Collector()
    if not isinstance(table, Mapping):
        raise ScenarioFileError(source, [f"<file>: must be a table, got {table!r}"])
    for key in table:
        if key not in TOP_LEVEL_KEYS:
            c.add(key, f"unknown key; allowed top-level keys: {list(TOP_LEVEL_KEYS)}")
    fmt = table.get("format", FORMAT_VERSION)
    if fmt != FORMAT_VERSION:
        c.add("format", f"= {fmt!r} is not supported; this version reads format {FORMAT_VERSION}")
    name = table.get("name")
    if not isinstance(name, str) or not _ID.match(name):
        c.add("name", f"= {name!r} must be a non-empty string of letters, digits, '_', '.', '-'")
        name = "invalid"
    description = table.get("description", "")
    if not isinstance(description, str):
        c.add("description", f"= {description!r} must be a string")
        description = ""

    units = c.build(UnitsConfig, table.get("units"), "units")

    # the lane change: [road] lane keys, [agents], [reward], [noise]
    road = c.table(table.get("road"), "road")
    lane_overrides: dict[str, Any] = {}
    lane_overrides.update(
        c.check_keys(
            LaneChangeConfig, {k: v for k, v in road.items() if k in _ROAD_LANE_KEYS}, "road", rename=_ROAD_LANE_KEYS
        )
    )
    road_extra = {k: v for k, v in road.items() if k not in _ROAD_LANE_KEYS}
    road_fields = {f.name for f in dataclasses.fields(RoadTrafficConfig)}
    for key in sorted(set(road_extra) - road_fields):
        c.add(f"road.{key}", f"unknown key; allowed keys: {sorted(set(_ROAD_LANE_KEYS) | road_fields)}")
    road_traffic = c.build(RoadTrafficConfig, {k: v for k, v in road_extra.items() if k in road_fields}, "road")
    agents = c.table(table.get("agents"), "agents")
    lane_overrides.update(c.check_keys(LaneChangeConfig, agents, "agents", allowed=_AGENT_KEYS))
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
        c.add("agents", str(error))
    if lane_change is not None and lane_change.shape.kind != "box":
        c.add("agents.shape.kind", f"= {lane_change.shape.kind!r}: the SUMO host needs cars as boxes ('box')")

    # traffic
    traffic = c.table(table.get("traffic"), "traffic")
    options = c.build(TrafficOptions, {k: v for k, v in traffic.items() if k not in _TRAFFIC_COLLECTIONS}, "traffic")
    types_raw = traffic.get("vehicle_types", [])
    vehicle_types: list[VehicleTypeConfig] = []
    if not isinstance(types_raw, list):
        c.add("traffic.vehicle_types", f"must be an array of tables ([[traffic.vehicle_types]]), got {types_raw!r}")
        types_raw = []
    for i, entry in enumerate(types_raw):
        vtype = c.build(VehicleTypeConfig, entry, f"traffic.vehicle_types[{i}]")
        if vtype is None:
            continue
        if not _ID.match(vtype.id) or vtype.id.startswith("learned"):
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
    lanes = lane_change.lanes if lane_change is not None else lane_overrides.get("lanes", LaneChangeConfig().lanes)
    for level_name, entry in levels_raw.items():
        path = f"traffic.levels.{level_name}"
        if not _ID.match(level_name):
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
    if not levels:
        c.add("traffic.levels", "must define at least one traffic level, e.g. [traffic.levels.none]")
    if options is not None and levels and options.default not in dict(levels):
        names = [n for n, _ in levels]
        c.add("traffic.default", f"= {options.default!r} is not a defined level; choose one of {names}")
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
    assert lane_change is not None and units is not None and road_traffic is not None
    assert options is not None and sumo is not None
    return ScenarioFile(
        name=name,
        description=description,
        lane_change=lane_change,
        units=units,
        road=road_traffic,
        traffic=options,
        vehicle_types=tuple(vehicle_types),
        levels=tuple(levels),
        sumo=sumo,
        source=source,
    )
