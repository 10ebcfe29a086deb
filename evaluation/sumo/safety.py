"""Safety and traffic measurements of SUMO episodes: gaps, time-to-collision, delay.

Per step (:meth:`EpisodeRecorder.record`), for every active learned car and every other
vehicle it could meet (the other active learned car, every traffic vehicle):

* **gap**: the Euclidean distance between the two footprints (oriented boxes), 0 when
  they overlap; computed exactly as the smallest corner-to-edge distance of the two
  rectangles (:func:`box_gap`);
* **time-to-collision**: the time until the two boxes would first overlap if both kept
  their current velocities (a learned car moves along its direction of travel, heading
  plus slip angle; traffic along its heading), infinite if they never would
  (:func:`time_to_collision`, exact for translating boxes). This is the usual
  constant-velocity TTC, generalised to two dimensions so that a car changing lanes in
  front of traffic counts and a vehicle passing in the next lane does not.

An episode keeps the minimum of each, separately for the other learned car and for
traffic, converted to metres and seconds. Traffic speed and delay come from the env's
``traffic_stats`` (delay: the time lost against each vehicle's desired speed, as SUMO's
``timeLoss``); the delay the learned cars *impose* is the episode's delay minus that of the
same episode's traffic replayed without them (:meth:`~sumo_scenarios.env.SumoLaneChangeEnv.traffic_baseline`).

All of it is batched numpy over the ``[cars, others]`` pairs of a step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from simcore.geometry import boxes_overlap
from simcore.kinematics import HEADING, V, X, Y, travel_direction_and_yaw_rate

DEFAULT_TTC_THRESHOLD = 1.5
"""s: an episode whose smallest TTC falls below it counts as a conflict (a common threshold)."""


def box_corners(x: np.ndarray, y: np.ndarray, heading: np.ndarray, half_length: Any, half_width: Any) -> np.ndarray:
    """``[..., 4, 2]`` corners of oriented boxes, counter-clockwise."""
    c, s = np.cos(heading), np.sin(heading)
    hl = np.broadcast_to(half_length, np.shape(x))
    hw = np.broadcast_to(half_width, np.shape(x))
    signs = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    lx = signs[:, 0] * hl[..., None]  # [..., 4]
    ly = signs[:, 1] * hw[..., None]
    cx = x[..., None] + lx * c[..., None] - ly * s[..., None]
    cy = y[..., None] + lx * s[..., None] + ly * c[..., None]
    return np.stack([cx, cy], axis=-1)


def _corner_to_edge(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Smallest distance from each of ``points [..., 4, 2]`` to the edges of ``corners [..., 4, 2]``."""
    start = corners[..., None, :, :]  # [..., 1, 4 edges, 2]
    edge = np.roll(corners, -1, axis=-2)[..., None, :, :] - start
    rel = points[..., :, None, :] - start  # [..., 4 points, 4 edges, 2]
    t = np.clip(np.sum(rel * edge, axis=-1) / np.sum(edge * edge, axis=-1), 0.0, 1.0)
    nearest = rel - t[..., None] * edge
    return np.sqrt(np.min(np.sum(nearest * nearest, axis=-1), axis=(-2, -1)))


def box_gap(
    xa: np.ndarray, ya: np.ndarray, ha: np.ndarray, hla: Any, hwa: Any,
    xb: np.ndarray, yb: np.ndarray, hb: np.ndarray, hlb: Any, hwb: Any,
) -> np.ndarray:  # fmt: skip
    """Distance between oriented boxes a and b (broadcast), 0 where they overlap."""
    xa, ya, ha, xb, yb, hb = np.broadcast_arrays(xa, ya, ha, xb, yb, hb)
    a = box_corners(xa, ya, ha, hla, hwa)
    b = box_corners(xb, yb, hb, hlb, hwb)
    gap = np.minimum(_corner_to_edge(a, b), _corner_to_edge(b, a))
    overlap = boxes_overlap(xa, ya, ha, xb, yb, hb, hla, hwa, hlb, hwb)
    return np.where(overlap, 0.0, gap)


def time_to_collision(
    xa: np.ndarray, ya: np.ndarray, ha: np.ndarray, hla: Any, hwa: Any, va: np.ndarray,
    xb: np.ndarray, yb: np.ndarray, hb: np.ndarray, hlb: Any, hwb: Any, vb: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """Time until boxes a and b first overlap if both keep their velocities ``va, vb [..., 2]``
    (and headings): 0 if they overlap now, inf if they never will.

    Exact for translating boxes: they overlap exactly when their centre offset projects
    within the summed extents on all four edge normals (the separating-axis test), and each
    normal gives an interval of times when it does; the TTC is where the intersection of the
    four intervals starts.
    """
    xa, ya, ha, xb, yb, hb = np.broadcast_arrays(xa, ya, ha, xb, yb, hb)
    px, py = xb - xa, yb - ya
    rvx, rvy = vb[..., 0] - va[..., 0], vb[..., 1] - va[..., 1]
    ca, sa, cb, sb = np.cos(ha), np.sin(ha), np.cos(hb), np.sin(hb)
    cos_d = np.abs(ca * cb + sa * sb)
    sin_d = np.abs(ca * sb - sa * cb)
    axes = (
        (ca, sa, hla + hlb * cos_d + hwb * sin_d),
        (-sa, ca, hwa + hlb * sin_d + hwb * cos_d),
        (cb, sb, hlb + hla * cos_d + hwa * sin_d),
        (-sb, cb, hwb + hla * sin_d + hwa * cos_d),
    )
    start = np.full(np.shape(px), -np.inf)
    end = np.full(np.shape(px), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for ux, uy, radius in axes:
            offset = px * ux + py * uy
            rate = rvx * ux + rvy * uy
            still = rate == 0.0
            t0 = (-radius - offset) / rate
            t1 = (radius - offset) / rate
            lo = np.where(still, np.where(np.abs(offset) <= radius, -np.inf, np.inf), np.minimum(t0, t1))
            hi = np.where(still, np.where(np.abs(offset) <= radius, np.inf, -np.inf), np.maximum(t0, t1))
            start = np.maximum(start, lo)
            end = np.minimum(end, hi)
    hits = (start <= end) & (end >= 0.0)
    return np.where(hits, np.maximum(start, 0.0), np.inf)


@dataclass
class EpisodeMinima:
    """Per-episode minima (metres, seconds; inf when there was nothing to measure)."""

    gap_agent_m: float = math.inf
    gap_traffic_m: float = math.inf
    ttc_agent_s: float = math.inf
    ttc_traffic_s: float = math.inf


class EpisodeRecorder:
    """Accumulates gaps and TTCs of one episode from a :class:`~sumo_scenarios.env.SumoLaneChangeEnv`."""

    def __init__(self, env: Any) -> None:
        self.env = env
        units = env.scenario_file.units
        self._m = units.metres_per_unit
        self._s = units.seconds_per_unit
        self.minima = EpisodeMinima()

    def reset(self) -> None:
        self.minima = EpisodeMinima()

    def _velocity(self, state: np.ndarray, learned: bool) -> np.ndarray:
        if learned:
            phi, _ = travel_direction_and_yaw_rate(state, self.env.lane.kinematics)
        else:
            phi = state[:, HEADING]
        return np.stack([state[:, V] * np.cos(phi), state[:, V] * np.sin(phi)], axis=-1)

    def record(self, active: np.ndarray) -> None:
        """Measure the current step; ``active [N]`` the learned cars that were moving."""
        env = self.env
        cars = env.cars[0][active]
        if len(cars) == 0:
            return
        hl, hw = env._half_length, env._half_width
        v_cars = self._velocity(cars, learned=True)
        m = self.minima
        if len(cars) >= 2:  # the two learned cars (one pair)
            a, b = cars[0], cars[1]
            gap = box_gap(a[X], a[Y], a[HEADING], hl, hw, b[X], b[Y], b[HEADING], hl, hw)
            ttc = time_to_collision(
                a[X], a[Y], a[HEADING], hl, hw, v_cars[0], b[X], b[Y], b[HEADING], hl, hw, v_cars[1]
            )
            m.gap_agent_m = min(m.gap_agent_m, float(gap) * self._m)
            m.ttc_agent_s = min(m.ttc_agent_s, float(ttc) * self._s)
        snap = env.traffic
        if snap.count == 0:
            return
        t = snap.state
        box_a = (cars[:, None, X], cars[:, None, Y], cars[:, None, HEADING], hl, hw)
        box_b = (t[None, :, X], t[None, :, Y], t[None, :, HEADING], snap.half_length[None, :], snap.half_width[None, :])
        gap = box_gap(*box_a, *box_b)
        ttc = time_to_collision(*box_a, v_cars[:, None, :], *box_b, self._velocity(t, learned=False)[None, :, :])
        m.gap_traffic_m = min(m.gap_traffic_m, float(gap.min()) * self._m)
        m.ttc_traffic_s = min(m.ttc_traffic_s, float(ttc.min()) * self._s)
