"""Road segments: a straight road whose lane count changes along x (a lane drop, a merge).

A road is a list of :class:`RoadSegment`, each a length and a lane count, laid end to end
from x = 0. Lanes count from 0 at the bottom and every segment keeps its lanes from the
bottom up, so a segment with fewer lanes than the road's widest drops the **top** lanes
(its own ``lanes .. road lanes - 1``); a later segment may bring them back. The road's
bounds stay the rectangle of the widest segment; what a narrower segment leaves out is an
**off-road area**, an axis-aligned rectangle (:func:`off_road_areas`) that the core treats
as the course's edge (:attr:`simcore.scenario.Scenario.off_road`: touching it is a
collision with the environment, as leaving the bounds is; on a curved road the same
rectangle of road coordinates, bent into an annular sector, :attr:`~simcore.scenario.Scenario.off_road_arcs`).

The same list is the road of every host: the batched twin (the off-road areas), the
highway-env host (one highway-env lane per segment and lane, :func:`lanechange.road.make_road`)
and SUMO (one edge per segment, :mod:`sumo_scenarios.network`, where netconvert joins the
edges and SUMO's own vehicles merge at the drop).

Written by hand: highway-env builds a lane drop from lanes of its own (its ``merge-v0``
is a fixed hand-laid network), and neither it nor SUMO has a lane-count list that the
batched core could read.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from simcore.config import bounded


@dataclass(frozen=True)
class RoadSegment:
    """One stretch of the road: ``length`` units with ``lanes`` lanes (counted from the bottom)."""

    length: float = bounded(12.0, 0.0, None, lo_open=True, doc="segment length along x")
    lanes: int = bounded(4, 1, 12, doc="lanes of this segment, from the bottom (the top ones are dropped)")


def segment_starts(segments: Sequence[RoadSegment]) -> list[float]:
    """The x at which each segment starts (the first at 0)."""
    starts, x = [], 0.0
    for segment in segments:
        starts.append(x)
        x += float(segment.length)
    return starts


def check_segments(segments: Sequence[RoadSegment], lanes: int, road_length: float, where: str) -> None:
    """The rules of a segment list, as named errors: at least one segment, lengths adding up
    to ``road_length``, every lane count in ``[1, lanes]`` and the widest equal to ``lanes``."""
    if not segments:
        raise ValueError(f"config field '{where}' must list at least one segment")
    for i, segment in enumerate(segments):
        if not isinstance(segment, RoadSegment):
            raise ValueError(f"config field '{where}[{i}]' = {segment!r} must be a road segment (length, lanes)")
        if not 1 <= segment.lanes <= lanes:
            raise ValueError(
                f"config field '{where}[{i}].lanes' = {segment.lanes} is out of range; allowed [1, {lanes}] "
                f"(the road's lanes)"
            )
    total = sum(float(s.length) for s in segments)
    if not math.isclose(total, road_length, rel_tol=1e-9, abs_tol=1e-9):
        raise ValueError(
            f"config field '{where}' lengths add up to {total:g}, but road_length = {road_length:g}; "
            "they must be equal"
        )
    widest = max(s.lanes for s in segments)
    if widest != lanes:
        raise ValueError(
            f"config field '{where}': the widest segment has {widest} lanes, but lanes = {lanes}; "
            "they must be equal (lanes is the road's widest point)"
        )


def lanes_between(segments: Sequence[RoadSegment], x0: float, x1: float) -> int:
    """The fewest lanes of any segment overlapping ``[x0, x1]`` (the lanes open all the way)."""
    fewest = max(s.lanes for s in segments)
    for start, segment in zip(segment_starts(segments), segments, strict=True):
        if start < x1 and start + segment.length > x0:
            fewest = min(fewest, segment.lanes)
    return fewest


def narrowings(segments: Sequence[RoadSegment], lanes: int) -> tuple[tuple[float, float, int], ...]:
    """The batched traffic's lane drops (:attr:`simcore.traffic.TrafficConfig.narrowings`):
    ``(x_from, x_to, open_lanes)`` of every segment with fewer than ``lanes`` lanes. The first
    segment reaches back over the upstream road (``-inf``), the last on over the downstream road
    (``inf``), as the SUMO network's first and last edges do."""
    starts = segment_starts(segments)
    last = len(segments) - 1
    return tuple(
        (-math.inf if k == 0 else start, math.inf if k == last else start + float(segment.length), segment.lanes)
        for k, (start, segment) in enumerate(zip(starts, segments, strict=True))
        if segment.lanes < lanes
    )


def off_road_areas(
    segments: Sequence[RoadSegment], lanes: int, lane_width: float
) -> tuple[tuple[float, float, float, float], ...]:
    """``(xmin, xmax, ymin, ymax)`` of every dropped stretch: above a segment's own lanes, up to
    the road's widest (none on a road of one lane count)."""
    top = lanes * lane_width
    return tuple(
        (start, start + float(segment.length), segment.lanes * lane_width, top)
        for start, segment in zip(segment_starts(segments), segments, strict=True)
        if segment.lanes < lanes
    )
