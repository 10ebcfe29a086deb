"""Batched collision geometry: circles, oriented boxes, rectangular course bounds and off-road areas.

All functions broadcast over leading axes, so the same code tests agent pairs
``[E, N, N]`` in the training envs and learned-car-versus-traffic pairs in the SUMO host.
Boxes use the separating-axis test on their four edge normals. Written by hand because
a batched numpy SAT is a dozen lines and no field library offers it without per-object
Python loops (shapely, highway-env's ``utils.are_polygons_intersecting``).

The box and circle-box tests are written once per pair and compiled (numba) twice: as
numpy ufuncs (:func:`boxes_overlap`, :func:`circle_box_overlap`, which broadcast like any
ufunc) and as scalar functions for compiled loops (:func:`box_overlaps`,
:func:`circle_box_overlaps`). :func:`entity_hits`, the agents-versus-traffic test of every
world step, is one such loop: the numpy version it replaced made a dozen passes over all
``E x N x M`` pairs and cost more than the empty-road world's whole step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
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


def overlaps_sectors(
    x: np.ndarray, y: np.ndarray, heading: np.ndarray, shape: ShapeConfig,
    sectors: tuple[tuple[float, float, float, float, float, float], ...],
) -> np.ndarray:
    """True where a footprint touches any annular sector ``(cx, cy, r_min, r_max, angle_mid,
    half_span)`` (the format of :func:`outside_arc_course`, half_span <= pi / 2): the off-road
    areas of a curved road (the stretch beyond a lane drop). The loop runs over the few sectors.

    Exact. A box is clipped to the sector's wedge (two half planes through the centre, a
    convex polygon of at most six corners); the distance from the centre takes every value
    between its least (the polygon's nearest point) and its greatest (a corner) on that
    connected polygon, so the box touches the sector iff the clipped polygon is not empty and
    that range meets ``[r_min, r_max]``. A circle touches it iff its centre is nearer than its
    radius to the sector (zero inside; else the nearest of the two arcs and two radial sides)."""
    hit = np.zeros(np.shape(x), dtype=bool)
    for cx, cy, r_min, r_max, mid, half_span in sectors:
        if shape.kind == "circle":
            hit |= _sector_distance(x - cx, y - cy, r_min, r_max, mid, half_span) < shape.radius
            continue
        first, last = mid - half_span, mid + half_span
        corners = _box_corners(x - cx, y - cy, heading, 0.5 * shape.length, 0.5 * shape.width)
        # the wedge: left of the first radial line, right of the last one
        polygon, valid = _clip(corners, np.ones(corners.shape[:-1], dtype=bool), (-math.sin(first), math.cos(first)))
        polygon, valid = _clip(polygon, valid, (math.sin(last), -math.cos(last)))
        far = np.where(valid, np.hypot(polygon[..., 0], polygon[..., 1]), -np.inf).max(axis=-1)
        hit |= valid.any(axis=-1) & (far >= r_min) & (_polygon_distance(polygon, valid) <= r_max)
    return hit


def _box_corners(x: np.ndarray, y: np.ndarray, heading: np.ndarray, hl: float, hw: float) -> np.ndarray:
    """``[..., 4, 2]`` the corners of oriented boxes, counter-clockwise."""
    c, s = np.cos(heading)[..., None], np.sin(heading)[..., None]
    u, v = np.array([hl, -hl, -hl, hl]), np.array([hw, hw, -hw, -hw])
    return np.stack([x[..., None] + u * c - v * s, y[..., None] + u * s + v * c], axis=-1)


def _clip(polygon: np.ndarray, valid: np.ndarray, normal: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """One Sutherland-Hodgman step, batched: the part of each convex polygon (``[..., V, 2]``
    corners in order, ``valid`` marking the real ones, the invalid ones repeating a real
    neighbour) where ``normal . p >= 0``; ``[..., 2V, 2]`` corners and their mask, the valid
    ones first (in order) and the tail repeating the last of them."""
    side = polygon[..., 0] * normal[0] + polygon[..., 1] * normal[1]
    next_index = _next_corner(valid)
    ahead = np.take_along_axis(polygon, next_index[..., None], axis=-2)
    side_ahead = np.take_along_axis(side, next_index, axis=-1)
    crosses = valid & (((side > 0) & (side_ahead < 0)) | ((side < 0) & (side_ahead > 0)))
    t = np.where(crosses, side / np.where(crosses, side - side_ahead, 1.0), 0.0)[..., None]
    crossing = polygon + t * (ahead - polygon)
    # per edge: the crossing point (if the edge crosses), then its end corner (if inside)
    points = np.stack([crossing, ahead], axis=-2).reshape(*polygon.shape[:-2], -1, 2)
    keep = np.stack([crosses, valid & (side_ahead >= 0)], axis=-1).reshape(*valid.shape[:-1], -1)
    order = np.argsort(~keep, axis=-1, kind="stable")
    count = keep.sum(axis=-1, keepdims=True)
    order = np.take_along_axis(order, np.minimum(np.arange(keep.shape[-1]), np.maximum(count - 1, 0)), axis=-1)
    return np.take_along_axis(points, order[..., None], axis=-2), np.arange(keep.shape[-1]) < count


def _next_corner(valid: np.ndarray) -> np.ndarray:
    """The index of each corner's successor in polygons whose ``valid`` corners come first:
    the next one, and the last real corner's is the first (the masked tail's, too)."""
    index = np.arange(valid.shape[-1])
    return np.where(index + 1 < valid.sum(axis=-1, keepdims=True), index + 1, 0)


def _polygon_distance(polygon: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """The distance from the origin to each convex polygon (0 inside; the masked corners
    repeat the last real one and close on the first, so they add only copies of real edges)."""
    edge = np.take_along_axis(polygon, _next_corner(valid)[..., None], axis=-2) - polygon
    length2 = (edge * edge).sum(axis=-1)
    t = np.clip(-(polygon * edge).sum(axis=-1) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    nearest = polygon + t[..., None] * edge
    distance = np.hypot(nearest[..., 0], nearest[..., 1]).min(axis=-1)
    cross = polygon[..., 0] * edge[..., 1] - polygon[..., 1] * edge[..., 0]  # the origin's side of each edge
    inside = ((cross >= 0) | (length2 == 0)).all(axis=-1) | ((cross <= 0) | (length2 == 0)).all(axis=-1)
    return np.where(inside, 0.0, distance)


def _sector_distance(
    px: np.ndarray, py: np.ndarray, r_min: float, r_max: float, mid: float, half_span: float
) -> np.ndarray:
    """The distance from points (relative to the centre) to the annular sector between radii
    ``r_min``, ``r_max`` and the polar angles within ``half_span`` (<= pi / 2) of ``mid``."""
    dist = np.hypot(px, py)
    in_wedge = np.abs(wrap_angle(np.arctan2(py, px) - mid)) <= half_span
    radial = np.where(dist < r_min, r_min - dist, np.maximum(dist - r_max, 0.0))
    nearest = np.full(np.shape(px), np.inf)
    for angle in (mid - half_span, mid + half_span):  # the radial sides, segments from r_min to r_max
        ux, uy = math.cos(angle), math.sin(angle)
        along = np.clip(px * ux + py * uy, r_min, r_max)
        nearest = np.minimum(nearest, np.hypot(px - along * ux, py - along * uy))
    return np.where(in_wedge, radial, nearest)


def circles_overlap(
    xa: np.ndarray, ya: np.ndarray, xb: np.ndarray, yb: np.ndarray, radius_sum: float
) -> np.ndarray:
    """True where circles centred at a and b (broadcast) overlap."""
    return (xa - xb) ** 2 + (ya - yb) ** 2 < radius_sum * radius_sum


def _box_pair(
    xa: float, ya: float, ha: float, xb: float, yb: float, hb: float,
    half_length_a: float, half_width_a: float, half_length_b: float, half_width_b: float,
) -> bool:  # fmt: skip
    """Separating-axis test of oriented boxes a and b (one pair)."""
    dx, dy = xb - xa, yb - ya
    ca, sa, cb, sb = math.cos(ha), math.sin(ha), math.cos(hb), math.sin(hb)
    # projections of the other box's axes on each candidate axis
    cos_diff = abs(ca * cb + sa * sb)  # |u_a . u_b| = |v_a . v_b|
    sin_diff = abs(ca * sb - sa * cb)  # |u_a . v_b| = |v_a . u_b|
    return (
        abs(dx * ca + dy * sa) <= half_length_a + half_length_b * cos_diff + half_width_b * sin_diff
        and abs(-dx * sa + dy * ca) <= half_width_a + half_length_b * sin_diff + half_width_b * cos_diff
        and abs(dx * cb + dy * sb) <= half_length_b + half_length_a * cos_diff + half_width_a * sin_diff
        and abs(-dx * sb + dy * cb) <= half_width_b + half_length_a * sin_diff + half_width_a * cos_diff
    )


def _circle_box_pair(
    cx: float, cy: float, radius: float, bx: float, by: float, bh: float, half_length: float, half_width: float
) -> bool:
    """Circle (centre cx, cy) against an oriented box (one pair): the box point nearest the
    centre, found in the box's frame, is within ``radius``."""
    dx, dy = cx - bx, cy - by
    c, s = math.cos(bh), math.sin(bh)
    u = dx * c + dy * s
    v = -dx * s + dy * c
    gap_u = u - min(max(u, -half_length), half_length)
    gap_v = v - min(max(v, -half_width), half_width)
    return gap_u * gap_u + gap_v * gap_v < radius * radius


box_overlaps = numba.njit(cache=True)(_box_pair)
"""Compiled :func:`_box_pair`, for compiled loops."""
circle_box_overlaps = numba.njit(cache=True)(_circle_box_pair)
"""Compiled :func:`_circle_box_pair`, for compiled loops."""

boxes_overlap = numba.vectorize(["b1(f8, f8, f8, f8, f8, f8, f8, f8, f8, f8)"], cache=True)(_box_pair)
"""``boxes_overlap(xa, ya, ha, xb, yb, hb, half_length_a, half_width_a, half_length_b, half_width_b)``:
the separating-axis test of oriented boxes a and b, a ufunc (all arguments broadcast)."""
circle_box_overlap = numba.vectorize(["b1(f8, f8, f8, f8, f8, f8, f8, f8)"], cache=True)(_circle_box_pair)
"""``circle_box_overlap(cx, cy, radius, bx, by, bh, half_length, half_width)``: circles against
oriented boxes, a ufunc (all arguments broadcast)."""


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

    One compiled loop over the pairs (no temporaries). Only pairs whose bounding circles
    touch go to the exact test (an exact prefilter: two footprints can only overlap if
    their circumscribed circles do), and the circle test itself only for pairs nearer along
    x than the sum of the half sizes and the agent's radius (a bound of the circles' reach,
    so also exact; it spares the ``hypot`` of the many far pairs along a road). The cost is
    one comparison per pair plus the exact test of the few near pairs; an agent's loop stops
    at its first hit.
    """
    hits = np.zeros(moving.shape, dtype=bool)
    if mask.shape[-1] == 0:
        return hits
    circle = shape.kind == "circle"
    hl, hw = 0.5 * shape.length, 0.5 * shape.width
    agent_radius = shape.radius if circle else float(np.hypot(hl, hw))
    _entity_hits_into(
        hits, state, moving, entity_state, half_length, half_width, mask, circle, shape.radius, hl, hw, agent_radius
    )
    return hits


@numba.njit(cache=True)
def _entity_hits_into(
    hits: np.ndarray, state: np.ndarray, moving: np.ndarray, entity_state: np.ndarray, half_length: np.ndarray,
    half_width: np.ndarray, mask: np.ndarray, circle: bool, radius: float, hl: float, hw: float, agent_radius: float,
) -> None:  # fmt: skip
    """:func:`entity_hits`' loop over every env, moving agent and present entity."""
    e_count, n = moving.shape
    m = mask.shape[1]
    for e in range(e_count):
        for i in range(n):
            if not moving[e, i]:
                continue
            x, y, heading = state[e, i, 0], state[e, i, 1], state[e, i, 4]
            for j in range(m):
                if not mask[e, j]:
                    continue
                ex, ey, eh = entity_state[e, j, 0], entity_state[e, j, 1], entity_state[e, j, 4]
                dx, dy = x - ex, y - ey
                if abs(dx) > half_length[e, j] + half_width[e, j] + agent_radius:
                    continue  # farther apart along x alone than the reach below can be (hypot(a, b) <= a + b)
                reach = np.hypot(half_length[e, j], half_width[e, j]) + agent_radius
                if dx * dx + dy * dy > reach * reach:
                    continue
                if circle:
                    hit = circle_box_overlaps(x, y, radius, ex, ey, eh, half_length[e, j], half_width[e, j])
                else:
                    hit = box_overlaps(x, y, heading, ex, ey, eh, hl, hw, half_length[e, j], half_width[e, j])
                if hit:
                    hits[e, i] = True
                    break
