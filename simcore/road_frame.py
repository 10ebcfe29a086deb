"""The road frame of a multi-lane road that may bend: road, lane and world coordinates.

The road runs along +x to ``s = 0``, then along an arc of constant ``curvature`` (1 / radius
of its bottom edge; > 0 bends left, towards +y) for ``0 <= s <= arc_length``, then straight
on along the arc's end tangent: the straight upstream approach, the course's arc and the
straight downstream exit of the SUMO network (``sumo_scenarios.network.centre_line``). With
curvature 0 it is the straight road along +x.

Coordinates:

* **road** ``(s, d)``: ``s`` the arc length along the bottom edge (``s = x`` before the arc
  and on a straight road), ``d`` the distance from the bottom edge; lane ``k``'s centre is
  at ``d_k = (k + 0.5) * lane_width``;
* **lane** ``l``: the arc length along lane ``k``'s own centre line, ``l = s`` before the
  arc. On the arc the lane's centre has radius ``|R - d_k|`` (``R = 1 / curvature``), so it
  runs ``g_k = 1 - curvature * d_k`` of lane length per unit of ``s``; off the arc ``g = 1``:
  ``l = s + (g_k - 1) clip(s, 0, arc_length)``. Two points of different lanes at the same
  ``s`` lie on the same radial line (the same angle on the arc);
* **world** ``(x, y, heading)``: on the arc ``x = (R - d) sin(s / R)``, ``y = R - (R - d)
  cos(s / R)``, ``heading = s / R`` (the formula of ``lanechange.road_shape``, which
  ``simcore`` does not import); before and after it, the straight lines continuing it.

:meth:`RoadFrame.to_road` inverts the world map for any point of the road's neighbourhood
(the learned cars): the polar angle about the arc's centre, taken in the window of width
``2 pi`` centred on the arc's middle, says whether a point lies before the arc's start
radius, on the arc or past its end radius (exact for bends up to a half circle).

Every method takes arrays (broadcast) and runs without Python loops; a lane index of
``lanes`` (the traffic's empty slot) is a lane with ``g = 1``. The per-point rules between
lane length, road ``s`` and world (:func:`lane_length`, :func:`road_length`,
:func:`lane_point`) are written once as scalar functions and compiled twice with numba: as
ufuncs for the methods, and as scalar functions for the traffic's compiled step
(:mod:`simcore.traffic_kernels`), so both give the same bits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

MAX_BEND = math.pi
"""The largest angle the arc may turn through (a half circle)."""
MAX_CURVATURE_WIDTH = 0.5
"""The largest ``|curvature| * road width`` (every lane's ``g`` lies in ``[0.5, 1.5]``)."""


def _lane_length(g: float, s: float, arc_length: float) -> float:
    """Lane length of road ``s`` in a lane of scale ``g`` (the lane length per unit of ``s`` on
    an arc of ``arc_length``)."""
    return s + (g - 1.0) * min(max(s, 0.0), arc_length)


def _road_length(g: float, ell: float, arc_length: float) -> float:
    """Road ``s`` of lane length ``ell`` in a lane of scale ``g`` (the inverse of :func:`_lane_length`)."""
    return ell + (1.0 / g - 1.0) * min(max(ell, 0.0), g * arc_length)


def _lane_point(radius: float, arc_end: float, ell: float, inv_curvature: float) -> tuple[float, float, float]:
    """World ``x, y, heading`` of lane length ``ell`` on a lane centre line of signed radius
    ``radius`` whose arc ends at lane length ``arc_end`` (``inv_curvature``: the road's
    ``1 / curvature``): on the arc the heading is ``l / radius``; off it the lane runs straight on."""
    on_arc = min(max(ell, 0.0), arc_end)
    heading = on_arc / radius
    along = ell - on_arc
    cos, sin = math.cos(heading), math.sin(heading)
    x = radius * sin
    x += along * cos
    y = along * sin
    y -= radius * cos
    y += inv_curvature
    return x, y, heading


lane_length_at = numba.njit(cache=True)(_lane_length)
"""Compiled :func:`_lane_length`, for compiled loops."""
road_length_at = numba.njit(cache=True)(_road_length)
"""Compiled :func:`_road_length`, for compiled loops."""
lane_point_at = numba.njit(cache=True)(_lane_point)
"""Compiled :func:`_lane_point`, for compiled loops."""
lane_length = numba.vectorize(["f8(f8, f8, f8)"], cache=True)(_lane_length)
"""``lane_length(g, s, arc_length)``: :func:`_lane_length` as a ufunc (arguments broadcast)."""
road_length = numba.vectorize(["f8(f8, f8, f8)"], cache=True)(_road_length)
"""``road_length(g, ell, arc_length)``: :func:`_road_length` as a ufunc (arguments broadcast)."""


@numba.njit(cache=True)
def _lane_points_into(
    x: np.ndarray, y: np.ndarray, heading: np.ndarray, radius: np.ndarray, arc_end: np.ndarray, ell: np.ndarray,
    inv_curvature: float,
) -> None:  # fmt: skip
    """:func:`_lane_point` of 1-d arrays into ``x, y, heading``."""
    for i in range(ell.shape[0]):
        x[i], y[i], heading[i] = lane_point_at(radius[i], arc_end[i], ell[i], inv_curvature)


def lane_point(
    radius: np.ndarray, arc_end: np.ndarray, ell: np.ndarray, inv_curvature: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_lane_point` of arrays (broadcast): world ``x, y, heading``."""
    radius, arc_end, ell = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (radius, arc_end, ell)))
    shape = ell.shape
    x, y, heading = np.empty(shape), np.empty(shape), np.empty(shape)
    _lane_points_into(x.reshape(-1), y.reshape(-1), heading.reshape(-1), radius.ravel(), arc_end.ravel(), ell.ravel(),
                      float(inv_curvature))  # fmt: skip
    return x, y, heading


class RoadFrameError(ValueError):
    """A road frame's parameters are invalid; the message names the field and its allowed range."""


@dataclass(frozen=True)
class RoadFrame:
    """The piecewise road (approach straight, arc, exit straight) of ``lanes`` lanes (module docstring)."""

    curvature: float = 0.0
    arc_length: float = 0.0
    lane_width: float = 1.0
    lanes: int = 1
    _centre: np.ndarray = field(init=False, repr=False, compare=False)
    _scale: np.ndarray = field(init=False, repr=False, compare=False)
    _radius: np.ndarray = field(init=False, repr=False, compare=False)  # signed, R g (R - d on the lanes)
    _arc_end: np.ndarray = field(init=False, repr=False, compare=False)  # lane length at the arc's end

    def __post_init__(self) -> None:
        if isinstance(self.lanes, bool) or not isinstance(self.lanes, int) or self.lanes < 1:
            raise RoadFrameError(f"config field 'RoadFrame.lanes' = {self.lanes!r} must be an integer >= 1")
        if not math.isfinite(self.lane_width) or self.lane_width <= 0.0:
            raise RoadFrameError(
                f"config field 'RoadFrame.lane_width' = {self.lane_width!r} must be finite and > 0; allowed (0, inf)"
            )
        check_curvature(self.curvature, self.arc_length, self.lanes * self.lane_width, "RoadFrame.curvature")
        if not math.isfinite(self.arc_length) or self.arc_length < 0.0:
            raise RoadFrameError(
                f"config field 'RoadFrame.arc_length' = {self.arc_length!r} must be finite and >= 0; allowed [0, inf)"
            )
        centre = (np.arange(self.lanes + 1) + 0.5) * self.lane_width
        scale = 1.0 - self.curvature * centre
        scale[-1] = 1.0  # the empty slot's lane
        object.__setattr__(self, "_centre", centre)
        object.__setattr__(self, "_scale", scale)
        object.__setattr__(self, "_radius", scale / self.curvature if self.curved else np.full_like(scale, np.inf))
        object.__setattr__(self, "_arc_end", scale * self.arc_length)

    @property
    def curved(self) -> bool:
        return self.curvature != 0.0 and self.arc_length > 0.0

    @property
    def bend(self) -> float:
        """The signed angle the road turns through (its exit's heading)."""
        return self.curvature * self.arc_length

    def lane_centre(self, lane: np.ndarray) -> np.ndarray:
        """``d`` of lane ``lane``'s centre."""
        out: np.ndarray = self._centre[lane]
        return out

    def lane_scale(self, lane: np.ndarray) -> np.ndarray:
        """``g``: lane length per unit of ``s`` on the arc, of lane ``lane``."""
        out: np.ndarray = self._scale[lane]
        return out

    def lane_tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``[lanes + 1]`` per lane (the empty slot's last): ``g``, the signed radius of its
        centre line (inf on a straight road) and its lane length at the arc's end."""
        return self._scale, self._radius, self._arc_end

    def lane_position(self, lane: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Lane length ``l`` of road ``s`` in lane ``lane``."""
        out: np.ndarray = lane_length(self.lane_scale(lane), s, self.arc_length)
        return out

    def road_position(self, lane: np.ndarray, ell: np.ndarray) -> np.ndarray:
        """Road ``s`` of lane length ``ell`` in lane ``lane`` (the inverse of :meth:`lane_position`)."""
        out: np.ndarray = road_length(self.lane_scale(lane), ell, self.arc_length)
        return out

    def lane_lengths(self, start: float, end: float) -> np.ndarray:
        """``[lanes]`` lane length of each lane between road ``s = start`` and ``s = end``."""
        on_arc = max(0.0, min(end, self.arc_length) - max(start, 0.0))
        out: np.ndarray = (end - start) + (self._scale[:-1] - 1.0) * on_arc
        return out

    def heading(self, s: np.ndarray) -> np.ndarray:
        """The road's heading at road ``s``."""
        out: np.ndarray = self.curvature * np.clip(s, 0.0, self.arc_length)
        return out

    def to_world(self, s: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World ``x, y`` and the road's heading at road coordinates ``s, d``."""
        if not self.curved:
            s, d = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(d, dtype=float))
            return s.copy(), d.copy(), np.zeros(s.shape)
        on_arc = np.clip(s, 0.0, self.arc_length)
        along = s - on_arc  # < 0 on the approach, > 0 on the exit
        heading = self.curvature * on_arc
        cos, sin = np.cos(heading), np.sin(heading)
        radius = 1.0 / self.curvature
        x = (radius - d) * sin + along * cos
        y = radius - (radius - d) * cos + along * sin
        return x, y, heading

    def lane_to_world(self, lane: np.ndarray, ell: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World ``x, y, heading`` of the point at lane length ``ell`` on lane ``lane``'s centre
        (:meth:`to_world` of its road ``s`` and ``d``, in fewer operations: on the arc the
        heading is ``l / (R - d)``, and off it the lane length runs on at 1 per unit of ``s``)."""
        if not self.curved:
            return self.to_world(self.road_position(lane, ell), self.lane_centre(lane))
        return lane_point(self._radius[lane], self._arc_end[lane], ell, 1.0 / self.curvature)

    def to_road(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Road ``s, d`` of world points ``x, y`` (the inverse of :meth:`to_world`)."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if not self.curved:
            return x.copy(), y.copy()
        radius = 1.0 / self.curvature
        sign = math.copysign(1.0, radius)
        dy = radius - y
        # the unsigned angle turned from the start radius, in the window centred on the arc's middle
        half = 0.5 * abs(self.bend)
        turned = np.arctan2(x, sign * dy)
        turned = np.mod(turned - half + math.pi, 2.0 * math.pi) + (half - math.pi)
        s = turned / abs(self.curvature)
        d = radius - sign * np.hypot(x, dy)
        # before the start radius: the approach along +x; past the end radius: the exit straight
        before, past = turned < 0.0, turned > abs(self.bend)
        s = np.where(before, x, s)
        d = np.where(before, y, d)
        end = self.bend
        ex, ey = x - radius * math.sin(end), y - radius * (1.0 - math.cos(end))
        s = np.where(past, self.arc_length + ex * math.cos(end) + ey * math.sin(end), s)
        d = np.where(past, ey * math.cos(end) - ex * math.sin(end), d)
        return s, d


def check_curvature(
    curvature: float, arc_length: float, road_width: float, where: str, length_name: str = "arc_length"
) -> None:
    """A curvature's rules, as a :class:`RoadFrameError` naming ``where``: finite,
    ``|curvature| * arc_length <= pi`` and ``|curvature| * road_width <= 0.5`` (the bend's
    length named ``length_name`` in the message: the lane change's is ``road_length``)."""
    if isinstance(curvature, bool) or not isinstance(curvature, (int, float)) or not math.isfinite(curvature):
        raise RoadFrameError(
            f"config field '{where}' = {curvature!r} must be a finite number (1 / radius; 0: straight)"
        )
    if abs(curvature) * arc_length > MAX_BEND + 1e-12:
        raise RoadFrameError(
            f"config field '{where}' = {curvature:g} bends the road through {abs(curvature) * arc_length:.3g} rad; "
            f"allowed |curvature| <= pi / {length_name} = {MAX_BEND / arc_length:.4g} (at most a half circle)"
        )
    if abs(curvature) * road_width > MAX_CURVATURE_WIDTH + 1e-12:
        raise RoadFrameError(
            f"config field '{where}' = {curvature:g} is too sharp for a road {road_width:g} wide; allowed "
            f"|curvature| <= {MAX_CURVATURE_WIDTH} / road width = {MAX_CURVATURE_WIDTH / road_width:.4g}"
        )


__all__ = ["MAX_BEND", "MAX_CURVATURE_WIDTH", "RoadFrame", "RoadFrameError", "check_curvature", "lane_length",
           "lane_length_at", "lane_point", "lane_point_at", "road_length", "road_length_at"]
