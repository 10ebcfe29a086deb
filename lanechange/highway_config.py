"""highway-env's config keys on the lane change: how each maps to the project's fields.

``gymnasium.make("lanechange/C2-v0", config={...})`` and ``env.unwrapped.configure({...})``
take three kinds of keys (the full table, with reasons, is ``docs/highway-env.md``):

* the project's own: every field of :class:`~lanechange.scenario.LaneChangeConfig` (the
  task) and of :class:`~lanechange.road.HostConfig` (units, rendering, capacity);
* highway-env's usual keys, translated here into those fields: ``duration`` [s] sets
  ``max_steps = duration * policy_frequency``; ``policy_frequency`` [Hz] sets
  ``kinematics.dt = 1 / policy_frequency``; ``simulation_frequency`` must equal the policy
  frequency (the bicycle integrates once per policy step, at ``kinematics.dt``: there
  are no sub-steps); ``lanes_count`` sets ``lanes``; ``observation`` and ``action`` pick
  the observation and action types (checked by :func:`check_observation` and
  :func:`check_action`); ``other_vehicles_type`` is the class
  :meth:`~lanechange.highway_host.LaneChangeEnv.add_vehicle` uses by default and
  ``neighbour_vehicles_connected_lanes`` is highway-env's road flag, both as in highway-env;
* highway-env's keys that the lane change fixes itself (:data:`READ_ONLY`): accepted only
  with the value ``env.config`` shows, so ``configure(env.config)`` round-trips; any
  other value is a :class:`~simcore.config.ConfigError` that says why.

A key of none of these kinds, or a translated key that contradicts a project key given
with it (``lanes_count`` and ``lanes``, ``duration`` and ``max_steps``,
``policy_frequency`` and ``kinematics.dt``), is a ``ConfigError`` naming the key and the
allowed keys or values. Nothing is rounded or clamped silently: a duration that is not a
whole number of policy steps, a frequency outside the kinematics' range, or an action
range beyond the bicycle's limits raises.

Written here rather than taken from highway-env: highway-env's ``configure`` is a plain
``dict.update`` that accepts any key and its observation and action classes ignore
unknown keyword arguments (``**kwargs``), so a typo would pass unnoticed.
"""

from __future__ import annotations

import importlib
import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from highway_env.envs.common.action import ContinuousAction
from highway_env.envs.common.observation import KinematicObservation, OccupancyGridObservation

from lanechange.road import HOST_KEYS, LANE_KEYS
from lanechange.scenario import LaneChangeConfig
from simcore.config import ConfigError
from simcore.kinematics import KinematicsConfig

PAPER_OBSERVATION = "PaperObservation"
PAPER_ACTION = "PaperAction"
MULTI_OBSERVATION = "MultiAgentObservation"
MULTI_ACTION = "MultiAgentAction"
MULTI = {"observation": MULTI_OBSERVATION, "action": MULTI_ACTION}

# per-car observation types: the project's own (no options) and highway-env's classes
OBSERVATION_CLASSES: dict[str, type | None] = {
    PAPER_OBSERVATION: None,
    "Kinematics": KinematicObservation,
    "OccupancyGrid": OccupancyGridObservation,
}
ACTION_CLASSES: dict[str, type | None] = {PAPER_ACTION: None, "ContinuousAction": ContinuousAction}

DEFAULT_OBSERVATION: dict[str, Any] = {"type": MULTI_OBSERVATION, "observation_config": {"type": PAPER_OBSERVATION}}
DEFAULT_ACTION: dict[str, Any] = {"type": MULTI_ACTION, "action_config": {"type": PAPER_ACTION}}

# the columns highway-env's Vehicle.to_dict gives (highway-env 1.12); tests compare with a live car
VEHICLE_FEATURES = (
    "presence", "x", "y", "vx", "vy", "heading", "cos_h", "sin_h", "cos_d", "sin_d", "long_off", "lat_off", "ang_off",
)
GRID_FEATURES = (*VEHICLE_FEATURES, "on_road")

# highway-env keys translated into project fields (value: what they set, for messages and docs)
TRANSLATED: dict[str, str] = {
    "duration": "max_steps = duration * policy_frequency (seconds, a whole number of steps)",
    "policy_frequency": "kinematics.dt = 1 / policy_frequency (Hz, >= 1)",
    "simulation_frequency": "must equal policy_frequency (one bicycle step per policy step)",
    "lanes_count": "lanes",
    "observation": "the observation type",
    "action": "the action type",
    "other_vehicles_type": "add_vehicle's default vehicle class (a dotted path)",
    "neighbour_vehicles_connected_lanes": "highway-env's road flag (bool)",
}
# highway-env keys the lane change sets itself (value: why)
READ_ONLY: dict[str, str] = {
    "scaling": "the lane-change viewer fits the whole road on the screen (set screen_width / screen_height)",
    "centering_position": "the lane-change viewer is centred on the road",
    "offscreen_rendering": "it follows render_mode (offscreen unless render_mode='human')",
    "manual_control": "keyboard control is not supported",
    "render_agent": "the lane-change viewer always draws the cars",
    "controlled_vehicles": "the lane change has one learned car per agent of its variant (C2: bottom, top; C4: "
    "four); a per-car observation or action type alone uses the first",
    "lanechange": "it shows the validated task and host configs; set their fields instead",
}
HIGHWAY_KEYS = frozenset(TRANSLATED) | frozenset(READ_ONLY)
ALL_KEYS = LANE_KEYS | HOST_KEYS | HIGHWAY_KEYS

_REL_TOL = 1e-9


@dataclass(frozen=True)
class HighwaySettings:
    """The highway-env side of the config: observation and action types, traffic class, road flag."""

    observation: Mapping[str, Any]
    action: Mapping[str, Any]
    other_vehicles_type: str = "highway_env.vehicle.behavior.IDMVehicle"
    neighbour_vehicles_connected_lanes: bool = False


def allowed_keys_message() -> str:
    return (
        f"allowed keys: {sorted(LANE_KEYS)} (task), {sorted(HOST_KEYS)} (highway-env host) and "
        f"{sorted(HIGHWAY_KEYS)} (highway-env's, see docs/highway-env.md)"
    )


def _number(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ConfigError(f"config key {key!r} = {value!r} must be a finite number > 0")
    return float(value)


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= _REL_TOL * max(abs(a), abs(b))


def translate(
    config: Mapping[str, Any] | None, lane: LaneChangeConfig, settings: HighwaySettings, shown: Mapping[str, Any]
) -> tuple[dict[str, Any], HighwaySettings]:
    """Split overrides into project overrides (task and host keys, translated keys added)
    and the new highway-env settings; ``lane`` is the current task config, ``shown`` the
    current ``env.config`` (for the read-only keys)."""
    overrides = dict(config or {})
    unknown = sorted(set(overrides) - ALL_KEYS)
    if unknown:
        raise ConfigError(f"unknown config key(s) {unknown} for the lane change; {allowed_keys_message()}")
    for key, reason in READ_ONLY.items():
        if key in overrides:
            value = overrides.pop(key)
            if key not in shown or value != shown[key]:
                raise ConfigError(
                    f"config key {key!r} = {value!r} cannot be changed on the lane change: {reason}; "
                    f"it is {shown.get(key)!r}"
                )
    project = {k: v for k, v in overrides.items() if k in LANE_KEYS or k in HOST_KEYS}
    if "lanes_count" in overrides:
        count = overrides["lanes_count"]
        if "lanes" in project and project["lanes"] != count:
            raise ConfigError(f"config keys 'lanes_count' = {count!r} and 'lanes' = {project['lanes']!r} disagree")
        project["lanes"] = count
    _translate_time(overrides, lane, project)
    new = HighwaySettings(
        observation=check_observation(overrides["observation"]) if "observation" in overrides else settings.observation,
        action=check_action(overrides["action"]) if "action" in overrides else settings.action,
        other_vehicles_type=_vehicle_class_path(overrides.get("other_vehicles_type", settings.other_vehicles_type)),
        neighbour_vehicles_connected_lanes=_flag(
            "neighbour_vehicles_connected_lanes",
            overrides.get("neighbour_vehicles_connected_lanes", settings.neighbour_vehicles_connected_lanes),
        ),
    )
    return project, new


def _translate_time(overrides: Mapping[str, Any], lane: LaneChangeConfig, project: dict[str, Any]) -> None:
    """``policy_frequency``, ``simulation_frequency`` and ``duration`` into ``kinematics.dt``
    and ``max_steps`` (in ``project``, in place)."""
    kinematics = project.get("kinematics")
    given_dt = kinematics.get("dt") if isinstance(kinematics, Mapping) else None
    dt = lane.kinematics.dt
    if isinstance(given_dt, (int, float)) and not isinstance(given_dt, bool):
        dt = float(given_dt)
    if "policy_frequency" in overrides:
        frequency = _number("policy_frequency", overrides["policy_frequency"])
        low, high = (KinematicsConfig.__dataclass_fields__["dt"].metadata["range"])[:2]
        if not low < 1.0 / frequency <= high:
            raise ConfigError(
                f"config key 'policy_frequency' = {frequency} Hz must be in [{1.0 / high:g}, inf): it sets "
                f"kinematics.dt = 1 / policy_frequency, allowed ({low:g}, {high:g}] s"
            )
        if given_dt is not None and not _close(1.0 / frequency, dt):
            raise ConfigError(
                f"config keys 'policy_frequency' = {frequency} Hz and 'kinematics.dt' = {given_dt} disagree "
                "(policy_frequency = 1 / dt)"
            )
        if not _close(1.0 / frequency, dt):  # a new time step; the same one keeps dt's bits
            dt = 1.0 / frequency
            project["kinematics"] = {**(kinematics if isinstance(kinematics, Mapping) else {}), "dt": dt}
    rate = 1.0 / dt
    if "simulation_frequency" in overrides:
        simulation = _number("simulation_frequency", overrides["simulation_frequency"])
        if not _close(simulation, rate):
            raise ConfigError(
                f"config key 'simulation_frequency' = {simulation} Hz must equal the policy frequency {rate:g} Hz: "
                "the bicycle integrates once per policy step, at kinematics.dt = 1 / policy_frequency; "
                "set policy_frequency (or both to the same value) to change the time step"
            )
    if "duration" in overrides:
        duration = _number("duration", overrides["duration"])
        steps = duration * rate
        whole = round(steps)
        if whole < 1 or not _close(steps, whole):
            raise ConfigError(
                f"config key 'duration' = {duration} s must be a whole number (>= 1) of policy steps of "
                f"{dt:g} s (it sets max_steps = duration * policy_frequency = {steps:g})"
            )
        if "max_steps" in project and project["max_steps"] != whole:
            raise ConfigError(
                f"config keys 'duration' = {duration} s ({whole} steps) and 'max_steps' = {project['max_steps']!r} "
                "disagree"
            )
        project["max_steps"] = whole


def _flag(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"config key {key!r} = {value!r} must be True or False")
    return value


def resolve_vehicle_class(path: str) -> type:
    """The class a dotted ``other_vehicles_type`` path names (a highway-env ``Vehicle`` subclass)."""
    from highway_env.vehicle.kinematics import Vehicle

    module_name, _, class_name = path.rpartition(".")
    try:
        cls = getattr(importlib.import_module(module_name), class_name) if module_name else None
    except (ImportError, AttributeError, ValueError):
        cls = None
    if not (isinstance(cls, type) and issubclass(cls, Vehicle)):
        raise ConfigError(
            f"config key 'other_vehicles_type' = {path!r} must be the dotted path of a highway-env Vehicle class, "
            "e.g. 'highway_env.vehicle.behavior.IDMVehicle'"
        )
    return cls


def _vehicle_class_path(path: Any) -> str:
    if not isinstance(path, str):
        raise ConfigError(f"config key 'other_vehicles_type' = {path!r} must be a dotted class path (str)")
    resolve_vehicle_class(path)
    return path


# ---------------------------------------------------------------------------- types
def _options(cls: type) -> set[str]:
    """The keyword options a highway-env observation or action class takes."""
    names = set(inspect.signature(cls).parameters) - {"env", "kwargs"}
    return names | {"type"}


def _spec(key: str, spec: Any) -> dict[str, Any]:
    if not isinstance(spec, Mapping) or "type" not in spec:
        raise ConfigError(f"config key {key!r} must be a dict with a 'type' (e.g. {{'type': 'Kinematics'}}); {spec!r}")
    return dict(spec)


def _head(
    key: str, spec: Any, top: str, inner: str, classes: Mapping[str, type | None], check: Callable[..., dict[str, Any]]
) -> tuple[dict[str, Any], type | None]:
    """What ``check_observation`` and ``check_action`` share: the copy, the multi-agent
    form (``top`` with its ``inner`` per-car config, checked by ``check``), the type name
    and the option names. Returns the copy and the highway-env class left to check (None:
    nothing more to check)."""
    spec = _spec(key, spec)
    kind, multi = spec["type"], MULTI[top]
    if kind == multi and key == top:
        _no_extra(key, spec, {"type", inner})
        if inner not in spec:
            raise ConfigError(f"config key {key!r} of type {multi!r} needs an {inner!r}")
        spec[inner] = check(spec[inner], f"{key}.{inner}")
        return spec, None
    if kind not in classes:
        allowed = sorted(classes) + ([multi] if key == top else [])
        raise ConfigError(f"config key '{key}.type' = {kind!r} is not supported on the lane change; allowed: {allowed}")
    cls = classes[kind]
    _no_extra(key, spec, {"type"} if cls is None else _options(cls))
    return spec, cls


def check_observation(spec: Any, key: str = "observation") -> dict[str, Any]:
    """A validated copy of an ``observation`` config: one of :data:`OBSERVATION_CLASSES`
    (observed by the first car) or ``MultiAgentObservation`` of one (one per car)."""
    spec, cls = _head(key, spec, "observation", "observation_config", OBSERVATION_CLASSES, check_observation)
    if cls is None:
        return spec
    allowed_features = VEHICLE_FEATURES if cls is KinematicObservation else GRID_FEATURES
    features = spec.get("features")
    if features is not None:
        if isinstance(features, str) or not isinstance(features, (list, tuple)) or not features:
            raise ConfigError(f"config key '{key}.features' = {features!r} must be a non-empty list of feature names")
        bad = [f for f in features if f not in allowed_features]
        if bad:
            raise ConfigError(
                f"config key '{key}.features': unknown feature(s) {bad}; allowed: {list(allowed_features)}"
            )
    if cls is KinematicObservation:
        count = spec.get("vehicles_count", 5)
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ConfigError(f"config key '{key}.vehicles_count' = {count!r} must be an int in [1, inf)")
        if spec.get("order", "sorted") not in ("sorted", "shuffled"):
            raise ConfigError(f"config key '{key}.order' = {spec['order']!r}; allowed: ['sorted', 'shuffled']")
    elif spec.get("absolute", False):
        raise ConfigError(f"config key '{key}.absolute' = True is not implemented by highway-env's OccupancyGrid")
    return spec


def check_action(spec: Any, key: str = "action") -> dict[str, Any]:
    """A validated copy of an ``action`` config: one of :data:`ACTION_CLASSES` (driving the
    first car) or ``MultiAgentAction`` of one (one per car). Ranges are checked against
    the bicycle's limits by :func:`continuous_ranges` when the env is built."""
    spec, cls = _head(key, spec, "action", "action_config", ACTION_CLASSES, check_action)
    if cls is None:
        return spec
    if spec.get("speed_range") is not None:
        raise ConfigError(
            f"config key '{key}.speed_range' is not supported: the bicycle bounds the speed itself "
            "(set kinematics.v_max instead)"
        )
    if spec.get("dynamical", False):
        raise ConfigError(
            f"config key '{key}.dynamical' = True is not supported: the cars are the paper's kinematic bicycle, "
            "not highway-env's dynamical BicycleVehicle"
        )
    for flag in ("longitudinal", "lateral", "clip"):
        if flag in spec and not isinstance(spec[flag], bool):
            raise ConfigError(f"config key '{key}.{flag}' = {spec[flag]!r} must be True or False")
    if not spec.get("longitudinal", True) and not spec.get("lateral", True):
        raise ConfigError(f"config keys '{key}.longitudinal' and '{key}.lateral' cannot both be False")
    return spec


def _no_extra(key: str, spec: Mapping[str, Any], allowed: set[str]) -> None:
    extra = sorted(set(spec) - allowed)
    if extra:
        raise ConfigError(
            f"unknown option(s) {extra} in config key {key!r} of type {spec['type']!r}; allowed: {sorted(allowed)}"
        )


def bicycle_limits(kinematics: KinematicsConfig, metres_per_unit: float) -> tuple[float, float]:
    """The largest acceleration (m/s²) and front-wheel angle (rad) the bicycle can take."""
    return kinematics.max_acceleration * metres_per_unit, kinematics.max_steer * kinematics.w_max


def continuous_ranges(
    spec: Mapping[str, Any], kinematics: KinematicsConfig, metres_per_unit: float, key: str = "action"
) -> tuple[tuple[float, float], tuple[float, float]]:
    """``(acceleration_range, steering_range)`` of a ``ContinuousAction`` config: the given
    ones, checked to lie within the bicycle's limits, or those limits (the defaults)."""
    acceleration, steering = bicycle_limits(kinematics, metres_per_unit)
    ranges = []
    for name, limit, unit in (("acceleration_range", acceleration, "m/s²"), ("steering_range", steering, "rad")):
        given = spec.get(name)
        if given is None:
            ranges.append((-limit, limit))
            continue
        try:
            low, high = (float(v) for v in given)
        except (TypeError, ValueError):
            raise ConfigError(f"config key '{key}.{name}' = {given!r} must be a pair (low, high)") from None
        tolerance = _REL_TOL * limit
        if not (-limit - tolerance <= low < high <= limit + tolerance):
            raise ConfigError(
                f"config key '{key}.{name}' = {given!r} must satisfy {-limit:g} <= low < high <= {limit:g} {unit} "
                "(the bicycle's limit: kinematics.max_acceleration * metres_per_unit for the acceleration, "
                "kinematics.max_steer * w_max for the steering angle)"
            )
        ranges.append((low, high))
    return ranges[0], ranges[1]


def action_configs(spec: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    """The per-car action config(s) inside ``spec`` (one, or the MultiAgentAction's inner one)."""
    return [spec["action_config"]] if spec["type"] == MULTI_ACTION else [spec]
