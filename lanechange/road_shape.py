"""Curved roads: a road of constant curvature, from road coordinates to the world and back.

A road is straight (curvature 0) or an arc of constant ``curvature`` (1 / radius of its
bottom edge, in 1 / paper units; positive bends left, towards +y, negative right). Road
coordinates are ``s``, the arc length along the bottom edge from the road's start, and
``d``, the distance from the bottom edge towards the top (lane ``k``'s centre is at
``d = (k + 0.5) * lane_width``). The road starts at the origin heading +x, as the straight
road does, so a curved road is the straight one bent around the centre ``(0, 1 /
curvature)``:

    x = (R - d) sin(s / R),  y = R - (R - d) cos(s / R),  heading = s / R   (R = 1 / curvature)

The world stays Cartesian (the kinematics, the collisions between cars and the observations
are those of the straight road, and exact); only the course and the lane geometry bend. The
course is the annular sector between the edges' radii and the radial lines at the road's
two ends (:func:`course_arc`, the core's :attr:`simcore.scenario.Scenario.course_arc`), the
starts and goals are placed with :func:`road_to_world`, and every host draws or builds the
same arc (highway-env's ``CircularLane``, SUMO's edge shape).

Written by hand: the map is three lines of trigonometry, and highway-env's ``CircularLane``
(one lane, one vehicle at a time) cannot place a batch of starts.
"""

from __future__ import annotations

import math

import numpy as np

from simcore.road_frame import check_curvature as check_road_frame_curvature


def check_curvature(curvature: float, road_length: float, road_width: float, where: str) -> None:
    """The rules of a curvature, as named errors: finite, ``|curvature| * road_length <= pi``
    and ``|curvature| * road_width <= 0.5`` (:func:`simcore.road_frame.check_curvature`, the
    traffic's road frame's own rules)."""
    check_road_frame_curvature(curvature, road_length, road_width, where, length_name="road_length")


def road_to_world(s: np.ndarray, d: np.ndarray, curvature: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World ``x, y`` and the road's heading at road coordinates ``s, d`` (broadcast)."""
    s, d = np.asarray(s, dtype=float), np.asarray(d, dtype=float)
    if curvature == 0.0:
        return s.copy(), d.copy(), np.zeros(np.broadcast(s, d).shape)
    radius = 1.0 / curvature
    angle = np.broadcast_to(s * curvature, np.broadcast(s, d).shape)
    return (radius - d) * np.sin(angle), radius - (radius - d) * np.cos(angle), angle.copy()


def world_to_road(x: np.ndarray, y: np.ndarray, curvature: float) -> tuple[np.ndarray, np.ndarray]:
    """Road coordinates ``s, d`` of world points ``x, y`` (the inverse of :func:`road_to_world`
    within the road's half circle)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if curvature == 0.0:
        return x.copy(), y.copy()
    radius = 1.0 / curvature
    dy = radius - y
    sign = math.copysign(1.0, radius)
    angle = np.arctan2(sign * x, sign * dy)
    return angle * radius, radius - sign * np.hypot(x, dy)


def course_arc(
    curvature: float, road_length: float, road_width: float
) -> tuple[float, float, float, float, float, float] | None:
    """The course of a curved road as ``(cx, cy, r_min, r_max, angle_mid, half_span)``: the
    points whose distance from the centre ``(cx, cy)`` is in ``[r_min, r_max]`` and whose polar
    angle about it lies within ``half_span`` of ``angle_mid`` (None on a straight road, whose
    course is its bounds rectangle)."""
    if curvature == 0.0:
        return None
    return road_sector(curvature, (0.0, road_length, 0.0, road_width))


def road_sector(
    curvature: float, area: tuple[float, float, float, float]
) -> tuple[float, float, float, float, float, float]:
    """The annular sector ``(cx, cy, r_min, r_max, angle_mid, half_span)`` that a rectangle
    ``(s_min, s_max, d_min, d_max)`` of road coordinates becomes on a curved road (curvature != 0):
    the whole course, or the stretch a lane drop leaves out (:func:`lanechange.segments.off_road_areas`)."""
    s_min, s_max, d_min, d_max = area
    radius = 1.0 / curvature
    inner, outer = sorted((abs(radius - d_min), abs(radius - d_max)))
    start = -math.pi / 2 if curvature > 0 else math.pi / 2  # the polar angle of the road's start
    mid = start + 0.5 * (s_min + s_max) * curvature
    return 0.0, radius, inner, outer, mid, 0.5 * abs((s_max - s_min) * curvature)


def course_bounds(curvature: float, road_length: float, road_width: float) -> tuple[float, float, float, float]:
    """The world rectangle ``(xmin, xmax, ymin, ymax)`` that holds the whole road."""
    if curvature == 0.0:
        return 0.0, road_length, 0.0, road_width
    s = np.linspace(0.0, road_length, 257)
    x, y, _ = road_to_world(np.concatenate([s, s]), np.concatenate([np.zeros_like(s), np.full_like(s, road_width)]),
                            curvature)
    return float(x.min()), float(x.max()), float(y.min()), float(y.max())
