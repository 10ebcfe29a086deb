"""Batched collision geometry: circles, oriented boxes, and rectangular course bounds.

All functions broadcast over leading axes, so the same code tests agent pairs
``[E, N, N]`` in the training envs and learned-car-versus-traffic pairs in the SUMO host.
Boxes use the separating-axis test on their four edge normals. Written by hand because
a batched numpy SAT is a dozen lines and no field library offers it without per-object
Python loops (shapely, highway-env's ``utils.are_polygons_intersecting``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simcore.config import bounded, choice


@dataclass(frozen=True)
class ShapeConfig:
    """Footprint of every agent: a circle (robots) or an oriented box (cars)."""

    kind: str = choice("circle", ("circle", "box"), doc="footprint kind")
    radius: float = bounded(0.15, 0.0, None, lo_open=True, doc="circle radius")
    length: float = bounded(0.6, 0.0, None, lo_open=True, doc="box length along the heading")
    width: float = bounded(0.3, 0.0, None, lo_open=True, doc="box width")


def axis_extents(heading: np.ndarray, shape: ShapeConfig) -> tuple[np.ndarray, np.ndarray]:
    """Half-extents along x and y of each footprint's axis-aligned bounding box."""
    if shape.kind == "circle":
        r = np.full(np.shape(heading), shape.radius)
        return r, r
    c, s = np.abs(np.cos(heading)), np.abs(np.sin(heading))
    hl, hw = 0.5 * shape.length, 0.5 * shape.width
    return hl * c + hw * s, hl * s + hw * c


def outside_bounds(
    x: np.ndarray, y: np.ndarray, heading: np.ndarray, shape: ShapeConfig, bounds: tuple[float, float, float, float]
) -> np.ndarray:
    """True where a footprint crosses the rectangle ``(xmin, xmax, ymin, ymax)``."""
    ex: float | np.ndarray
    ey: float | np.ndarray
    if shape.kind == "circle":  # the same arithmetic as axis_extents' arrays, without them
        ex = ey = shape.radius
    else:
        ex, ey = axis_extents(heading, shape)
    xmin, xmax, ymin, ymax = bounds
    return (x - ex < xmin) | (x + ex > xmax) | (y - ey < ymin) | (y + ey > ymax)


def circles_overlap(
    xa: np.ndarray, ya: np.ndarray, xb: np.ndarray, yb: np.ndarray, radius_sum: float
) -> np.ndarray:
    """True where circles centred at a and b (broadcast) overlap."""
    return (xa - xb) ** 2 + (ya - yb) ** 2 < radius_sum * radius_sum


def boxes_overlap(
    xa: np.ndarray,
    ya: np.ndarray,
    ha: np.ndarray,
    xb: np.ndarray,
    yb: np.ndarray,
    hb: np.ndarray,
    half_length_a: float | np.ndarray,
    half_width_a: float | np.ndarray,
    half_length_b: float | np.ndarray,
    half_width_b: float | np.ndarray,
) -> np.ndarray:
    """Separating-axis test for oriented boxes a and b (all arguments broadcast)."""
    dx, dy = xb - xa, yb - ya
    ca, sa, cb, sb = np.cos(ha), np.sin(ha), np.cos(hb), np.sin(hb)
    # projections of the other box's axes on each candidate axis
    cos_diff = np.abs(ca * cb + sa * sb)  # |u_a . u_b| = |v_a . v_b|
    sin_diff = np.abs(ca * sb - sa * cb)  # |u_a . v_b| = |v_a . u_b|
    overlap = np.abs(dx * ca + dy * sa) <= half_length_a + half_length_b * cos_diff + half_width_b * sin_diff
    overlap &= np.abs(-dx * sa + dy * ca) <= half_width_a + half_length_b * sin_diff + half_width_b * cos_diff
    overlap &= np.abs(dx * cb + dy * sb) <= half_length_b + half_length_a * cos_diff + half_width_a * sin_diff
    overlap &= np.abs(-dx * sb + dy * cb) <= half_width_b + half_length_a * sin_diff + half_width_a * cos_diff
    return overlap


def pairwise_overlap(x: np.ndarray, y: np.ndarray, heading: np.ndarray, shape: ShapeConfig) -> np.ndarray:
    """``[..., N, N]`` overlap matrix of N same-shaped footprints (diagonal False).

    Tests each unordered pair once (the tests are exactly symmetric) and mirrors it.
    """
    n = x.shape[-1]
    hit = np.zeros((*x.shape, n), dtype=bool)
    if n < 2:
        return hit
    i, j = np.triu_indices(n, 1)
    if shape.kind == "circle":
        pair = circles_overlap(x[..., i], y[..., i], x[..., j], y[..., j], 2.0 * shape.radius)
    else:
        hl, hw = 0.5 * shape.length, 0.5 * shape.width
        xi, yi, hi = x[..., i], y[..., i], heading[..., i]
        pair = boxes_overlap(xi, yi, hi, x[..., j], y[..., j], heading[..., j], hl, hw, hl, hw)
    hit[..., i, j] = pair
    hit[..., j, i] = pair
    return hit
