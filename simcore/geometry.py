"""Batched collision geometry: circles, oriented boxes, rectangular course bounds and off-road areas.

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
from simcore.kinematics import wrap_angle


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


def outside_arc_course(
    x: np.ndarray, y: np.ndarray, heading: np.ndarray, shape: ShapeConfig,
    arc: tuple[float, float, float, float, float, float],
) -> np.ndarray:
    """True where a footprint leaves an annular-sector course ``arc = (cx, cy, r_min, r_max,
    angle_mid, half_span)`` (a curved road: the points at a distance in ``[r_min, r_max]`` from
    ``(cx, cy)`` whose polar angle is within ``half_span`` of ``angle_mid``, with half_span <= pi / 2).

    Exact: a box is inside the outer disk iff its corners are, beyond a radial end line (a
    half plane near the road) iff a corner is, and it meets the inner disk by the
    circle-box test; a circle by its centre's distance from each boundary."""
    cx, cy, r_min, r_max, mid, half_span = arc
    if shape.kind == "circle":
        r = shape.radius
        dx, dy = x - cx, y - cy
        dist = np.hypot(dx, dy)
        side = np.abs(wrap_angle(np.arctan2(dy, dx) - mid))  # angle off the middle radial line
        # past an end's radial line, or nearer to it than r (its distance: dist sin(angle to it))
        near_end = (side > half_span) | (dist * np.sin(np.maximum(half_span - side, 0.0)) < r)
        return (dist + r > r_max) | (dist - r < r_min) | near_end
    hl, hw = 0.5 * shape.length, 0.5 * shape.width
    c, s = np.cos(heading), np.sin(heading)
    hit = circle_box_overlap(np.array(cx), np.array(cy), r_min, x, y, heading, hl, hw)
    for u, v in ((hl, hw), (hl, -hw), (-hl, hw), (-hl, -hw)):
        qx = x + u * c - v * s - cx
        qy = y + u * s + v * c - cy
        hit |= qx * qx + qy * qy > r_max * r_max
        hit |= np.abs(wrap_angle(np.arctan2(qy, qx) - mid)) > half_span
    return hit


def overlaps_rectangles(
    x: np.ndarray, y: np.ndarray, heading: np.ndarray, shape: ShapeConfig,
    rectangles: tuple[tuple[float, float, float, float], ...],
) -> np.ndarray:
    """True where a footprint touches any axis-aligned rectangle ``(xmin, xmax, ymin, ymax)``
    (the exact box or circle test; the loop runs over the few rectangles, not the agents)."""
    hit = np.zeros(np.shape(x), dtype=bool)
    upright = np.zeros(())
    hl, hw = 0.5 * shape.length, 0.5 * shape.width
    for xmin, xmax, ymin, ymax in rectangles:
        cx, cy = np.array(0.5 * (xmin + xmax)), np.array(0.5 * (ymin + ymax))
        hx, hy = 0.5 * (xmax - xmin), 0.5 * (ymax - ymin)
        if shape.kind == "circle":
            hit |= circle_box_overlap(x, y, shape.radius, cx, cy, upright, hx, hy)
        else:
            hit |= boxes_overlap(x, y, heading, cx, cy, upright, hl, hw, hx, hy)
    return hit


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


def circle_box_overlap(
    cx: np.ndarray,
    cy: np.ndarray,
    radius: float,
    bx: np.ndarray,
    by: np.ndarray,
    bh: np.ndarray,
    half_length: float | np.ndarray,
    half_width: float | np.ndarray,
) -> np.ndarray:
    """True where circles (centre cx, cy) overlap oriented boxes (all arguments broadcast):
    the box point nearest the centre, found in the box's frame, is within ``radius``."""
    dx, dy = cx - bx, cy - by
    c, s = np.cos(bh), np.sin(bh)
    u = dx * c + dy * s
    v = -dx * s + dy * c
    gap_u = u - np.clip(u, -half_length, half_length)
    gap_v = v - np.clip(v, -half_width, half_width)
    return gap_u * gap_u + gap_v * gap_v < radius * radius


def entity_hits(
    state: np.ndarray,
    moving: np.ndarray,
    shape: ShapeConfig,
    entity_state: np.ndarray,
    half_length: np.ndarray,
    half_width: np.ndarray,
    mask: np.ndarray,
) -> np.ndarray:
    """``[E, N]`` moving agents (footprint ``shape``) overlapping any masked entity box.

    Args:
        state: ``[E, N, 5]`` agents; moving: ``[E, N]``.
        entity_state: ``[E, M, 5]``; half_length, half_width, mask: ``[E, M]``.

    Only pairs whose bounding circles touch go to the exact test (an exact prefilter:
    two footprints can only overlap if their circumscribed circles do), so the cost is
    one distance per pair plus the exact test of the few near pairs.
    """
    hits = np.zeros(moving.shape, dtype=bool)
    if mask.shape[-1] == 0:
        return hits
    x, y, heading = state[..., 0], state[..., 1], state[..., 4]
    ex, ey, eh = entity_state[..., 0], entity_state[..., 1], entity_state[..., 4]
    dx = x[:, :, None] - ex[:, None, :]
    dy = y[:, :, None] - ey[:, None, :]
    if shape.kind == "circle":
        agent_radius = shape.radius
    else:
        hl, hw = 0.5 * shape.length, 0.5 * shape.width
        agent_radius = float(np.hypot(hl, hw))
    reach = np.hypot(half_length, half_width)
    reach += agent_radius
    reach *= reach
    dx2 = dx * dx
    dx2 += dy * dy
    near = dx2 <= reach[:, None, :]
    near &= mask[:, None, :]
    near &= moving[:, :, None]
    if not near.any():
        return hits
    e, i, j = np.nonzero(near)
    if shape.kind == "circle":
        overlap = circle_box_overlap(
            x[e, i], y[e, i], shape.radius, ex[e, j], ey[e, j], eh[e, j], half_length[e, j], half_width[e, j]
        )
    else:
        overlap = boxes_overlap(
            x[e, i], y[e, i], heading[e, i], ex[e, j], ey[e, j], eh[e, j], hl, hw, half_length[e, j], half_width[e, j]
        )
    hits[e[overlap], i[overlap]] = True
    return hits
