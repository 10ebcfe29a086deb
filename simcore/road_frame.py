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
``lanes`` (the traffic's empty slot) is a lane with ``g = 1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

MAX_BEND = math.pi
"""The largest angle the arc may turn through (a half circle)."""
MAX_CURVATURE_WIDTH = 0.5
"""The largest ``|curvature| * road width`` (every lane's ``g`` lies in ``[0.5, 1.5]``)."""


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

    def lane_position(self, lane: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Lane length ``l`` of road ``s`` in lane ``lane``."""
        return s + (self.lane_scale(lane) - 1.0) * np.clip(s, 0.0, self.arc_length)

    def road_position(self, lane: np.ndarray, ell: np.ndarray) -> np.ndarray:
        """Road ``s`` of lane length ``ell`` in lane ``lane`` (the inverse of :meth:`lane_position`)."""
        g = self.lane_scale(lane)
        return ell + (1.0 / g - 1.0) * np.clip(ell, 0.0, g * self.arc_length)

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
        on_arc = np.minimum(np.maximum(ell, 0.0), self._arc_end[lane])
        radius = self._radius[lane]
        heading = on_arc / radius
        along = ell - on_arc
        cos, sin = np.cos(heading), np.sin(heading)
        x = radius * sin
        x += along * cos
        y = along * sin
        y -= radius * cos
        y += 1.0 / self.curvature
        return x, y, heading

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


__all__ = ["MAX_BEND", "MAX_CURVATURE_WIDTH", "RoadFrame", "RoadFrameError", "check_curvature"]
