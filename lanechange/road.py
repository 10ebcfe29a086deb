"""The highway-env side of the lane change: host config, paper-to-metre frame, the road.

highway-env works in metres on a screen whose y axis points down: its viewer draws 1 m
tyres, 0.72 m headlights and 4.33 m lane stripes whatever the car size, so cars of the
paper's size (0.6 x 0.3 units) would be unreadable at a 1 unit = 1 m scale. The host
therefore keeps the paper's units for every rule (the world state is the batched env's
arrays) and maps them into highway-env metres only for highway-env's objects:

* ``x_m = x * metres_per_unit``, ``y_m = (road_width - y) * metres_per_unit`` and
  ``heading_m = -heading``: a mirror image, so that the bottom car (lane 0, small y) is
  drawn at the bottom of the screen as in the paper's Figure 1;
* speeds are reported in m/s (``v * metres_per_unit``; the time step is in seconds);
* highway-env's lane ids count from the top of the screen, so paper lane ``k`` (from the
  bottom) is highway-env lane ``lanes - 1 - k`` of the edge ``("0", "1")``.

:class:`HostConfig` holds these host-only knobs; everything that changes the task lives in
:class:`lanechange.scenario.LaneChangeConfig`. :func:`split_config` separates a flat
mapping of overrides into the two, so ``gymnasium.make("lanechange/C2-v0",
config={"lanes": 5, "metres_per_unit": 6})`` works and an unknown key is an error that
lists both tables' keys.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from highway_env.road.lane import CircularLane, LineType, StraightLane
from highway_env.road.road import Road, RoadNetwork

from lanechange.scenario import LaneChangeConfig
from lanechange.segments import segment_starts
from simcore.config import ConfigError, bounded


@dataclass(frozen=True)
class HostConfig:
    """Rendering, unit and capacity knobs of the highway-env host (they never change the task)."""

    metres_per_unit: float = bounded(8.0, 0.0, None, lo_open=True, doc="highway-env metres per paper unit")
    screen_width: int = bounded(900, 64, 4096, doc="viewer width (px)")
    screen_height: int = bounded(320, 64, 4096, doc="viewer height (px)")
    show_trajectories: bool = dataclasses.field(default=True, metadata={"doc": "draw each car's path so far"})
    real_time_rendering: bool = dataclasses.field(
        default=False, metadata={"doc": "human mode: wait so that one step lasts dt seconds"}
    )
    entity_capacity: int = bounded(
        16, 0, 4096, doc="most other (non-learned) vehicles on the road at once; 0: none allowed"
    )


LANE_KEYS = frozenset(f.name for f in dataclasses.fields(LaneChangeConfig))
HOST_KEYS = frozenset(f.name for f in dataclasses.fields(HostConfig))


def split_config(overrides: Mapping[str, Any] | None) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split flat overrides into (LaneChangeConfig keys, HostConfig keys); unknown keys raise."""
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - LANE_KEYS - HOST_KEYS)
    if unknown:
        raise ConfigError(
            f"unknown config key(s) {unknown} for the lane change; allowed keys: "
            f"{sorted(LANE_KEYS)} (task) and {sorted(HOST_KEYS)} (highway-env host)"
        )
    lane = {k: v for k, v in overrides.items() if k in LANE_KEYS}
    host = {k: v for k, v in overrides.items() if k in HOST_KEYS}
    return lane, host


@dataclass(frozen=True)
class MetreFrame:
    """The map between paper units (y up) and highway-env metres (y down)."""

    metres_per_unit: float
    road_width: float

    def position(self, x: Any, y: Any) -> np.ndarray:
        """highway-env position ``[..., 2]`` of paper coordinates ``x, y``."""
        s = self.metres_per_unit
        return np.stack([np.asarray(x) * s, (self.road_width - np.asarray(y)) * s], axis=-1)

    def paper_position(self, position: Any) -> tuple[Any, Any]:
        """Paper ``(x, y)`` of a highway-env position ``[..., 2]``."""
        p = np.asarray(position, dtype=np.float64)
        s = self.metres_per_unit
        return p[..., 0] / s, self.road_width - p[..., 1] / s


def segment_nodes(index: int) -> tuple[str, str]:
    """The highway-env edge of road segment ``index`` (the first, a road of one segment's, ``("0", "1")``)."""
    return str(index), str(index + 1)


def make_road(config: LaneChangeConfig, frame: MetreFrame) -> Road:
    """A highway-env road: per road segment (:mod:`lanechange.segments`) an edge
    ``(str(i), str(i + 1))`` with one lane per open lane, spanning the segment's x.

    Lanes are listed from the top of the screen (highway-env's convention), a segment's top
    lane being its highest open one; the outer lines are continuous (leaving the road is a
    collision), the others striped. A dropped lane simply has no highway-env lane there,
    so the viewer shows the road narrowing. On a curved road each lane of a segment is a
    ``CircularLane`` over the segment's stretch (:func:`curved_lane`).
    """
    net = RoadNetwork()
    s = frame.metres_per_unit
    width = config.lane_width * s
    segments = config.road_segments
    for index, (start, segment) in enumerate(zip(segment_starts(segments), segments, strict=True)):
        x0, x1 = start * s, (start + segment.length) * s
        for paper_lane in range(segment.lanes - 1, -1, -1):  # the top of the screen first
            top = LineType.CONTINUOUS_LINE if paper_lane == segment.lanes - 1 else LineType.STRIPED
            bottom = LineType.CONTINUOUS_LINE if paper_lane == 0 else LineType.NONE
            if config.curvature != 0.0:
                lane = curved_lane(config, frame, paper_lane, (top, bottom), (start, start + segment.length))
            else:
                y = (config.lanes - paper_lane - 0.5) * width
                lane = StraightLane([x0, y], [x1, y], width=width, line_types=(top, bottom))
            net.add_lane(*segment_nodes(index), lane)
    return Road(network=net, np_random=np.random.RandomState(0), record_history=False)


def curved_lane(
    config: LaneChangeConfig, frame: MetreFrame, paper_lane: int, line_types: tuple[Any, Any],
    span: tuple[float, float],
) -> Any:
    """highway-env's ``CircularLane`` of paper lane ``paper_lane`` on a curved road
    (:mod:`lanechange.road_shape`): the arc of its centre line over the road coordinates
    ``span = (s_from, s_to)`` (a road segment's stretch), in
    highway-env metres (the screen's mirror image turns a left bend clockwise-looking, which
    highway-env calls ``clockwise=False`` as its phase then falls)."""
    s_from, s_to = span
    s = frame.metres_per_unit
    radius = 1.0 / config.curvature
    d = float(config.lane_centre(paper_lane))
    centre = frame.position(0.0, radius)
    start = 0.5 * np.pi if config.curvature > 0 else -0.5 * np.pi
    # highway-env draws a CONTINUOUS_LINE as one straight stripe; CONTINUOUS follows the arc
    line_types = tuple(LineType.CONTINUOUS if t == LineType.CONTINUOUS_LINE else t for t in line_types)
    return CircularLane(
        centre, abs(radius - d) * s, start - s_from * config.curvature, start - s_to * config.curvature,
        clockwise=config.curvature < 0, width=config.lane_width * s, line_types=line_types,
    )


def lane_longitudinal(config: LaneChangeConfig, paper_lane: int, s: float) -> float:
    """The arc length (paper units) along paper lane ``paper_lane``'s centre at road coordinate
    ``s`` (:mod:`lanechange.road_shape`; on a straight road, ``s`` itself)."""
    if config.curvature == 0.0:
        return s
    radius = 1.0 / config.curvature
    return s * (radius - float(config.lane_centre(paper_lane))) / radius


def highway_lane_index(config: LaneChangeConfig, paper_lane: int, x: float = 0.0) -> tuple[tuple[str, str, int], float]:
    """highway-env lane index of the paper's lane ``paper_lane`` (0 = bottom) in the road
    segment at ``x``, and that segment's start x (paper units)."""
    segments = config.road_segments
    starts = segment_starts(segments)
    index = max(i for i, start in enumerate(starts) if start <= max(x, 0.0))
    open_lanes = segments[index].lanes
    if not 0 <= paper_lane < open_lanes:
        raise ValueError(f"lane must be in [0, {open_lanes - 1}] at x = {x:g}, got {paper_lane}")
    return (*segment_nodes(index), open_lanes - 1 - paper_lane), starts[index]
