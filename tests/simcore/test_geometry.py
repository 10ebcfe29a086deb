"""Collision geometry: circles, oriented boxes (SAT, against an independent polygon test), bounds."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from simcore.geometry import ShapeConfig, axis_extents, boxes_overlap, circles_overlap, outside_bounds, pairwise_overlap

CIRCLE = ShapeConfig(kind="circle", radius=0.15)
BOX = ShapeConfig(kind="box", length=0.6, width=0.3)


def test_circles_overlap_just_inside_and_not_just_outside() -> None:
    a = np.array(0.0)
    assert circles_overlap(a, a, np.array(0.3 - 1e-9), a, 0.3)
    assert not circles_overlap(a, a, np.array(0.3 + 1e-9), a, 0.3)
    # diagonal distance
    d = 0.3 / np.sqrt(2)
    assert circles_overlap(a, a, np.array(d - 1e-9), np.array(d - 1e-9), 0.3)
    assert not circles_overlap(a, a, np.array(d + 1e-9), np.array(d + 1e-9), 0.3)


def test_axis_aligned_boxes() -> None:
    z = np.array(0.0)
    # side by side along x: touching at gap 0 counts, a tiny gap does not
    assert boxes_overlap(z, z, z, np.array(0.6), z, z, 0.3, 0.15, 0.3, 0.15)
    assert not boxes_overlap(z, z, z, np.array(0.6 + 1e-9), z, z, 0.3, 0.15, 0.3, 0.15)
    assert not boxes_overlap(z, z, z, z, np.array(0.3 + 1e-9), z, 0.3, 0.15, 0.3, 0.15)
    assert boxes_overlap(z, z, z, np.array(0.5), np.array(0.2), z, 0.3, 0.15, 0.3, 0.15)


def test_rotated_box_separated_although_bounding_boxes_overlap() -> None:
    z = np.array(0.0)
    # a unit square rotated 45 degrees near the corner of an axis-aligned one: their
    # axis-aligned bounding boxes overlap, the boxes do not (needs the rotated axes)
    h = np.sqrt(0.5)  # half-diagonal of the rotated unit square
    centre = 0.5 + h - 0.05
    assert not boxes_overlap(z, z, z, np.array(centre), np.array(centre), np.array(np.pi / 4), 0.5, 0.5, 0.5, 0.5)
    # along the x axis the rotated square's corner pokes into the side
    assert boxes_overlap(z, z, z, np.array(0.5 + h - 0.05), z, np.array(np.pi / 4), 0.5, 0.5, 0.5, 0.5)
    assert not boxes_overlap(z, z, z, np.array(0.5 + h + 0.05), z, np.array(np.pi / 4), 0.5, 0.5, 0.5, 0.5)


def test_crossing_thin_boxes_overlap_at_right_angles() -> None:
    z = np.array(0.0)
    # a plus sign: no corner of either box lies inside the other
    assert boxes_overlap(z, z, z, z, z, np.array(np.pi / 2), 1.0, 0.05, 1.0, 0.05)


def _corners(x: float, y: float, h: float, hl: float, hw: float) -> np.ndarray:
    c, s = np.cos(h), np.sin(h)
    local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    return np.array([x, y]) + local @ np.array([[c, s], [-s, c]])


def _segments_cross(p: np.ndarray, q: np.ndarray, r: np.ndarray, s: np.ndarray) -> bool:
    def orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
        return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    return orient(p, q, r) * orient(p, q, s) < 0 and orient(r, s, p) * orient(r, s, q) < 0


def _inside(point: np.ndarray, poly: np.ndarray) -> bool:
    edges = np.roll(poly, -1, axis=0) - poly
    rel = point - poly
    signs = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
    return bool((signs > 0).all() or (signs < 0).all())


def polygons_intersect(a: np.ndarray, b: np.ndarray) -> bool:
    """Reference test, independent of SAT: a corner inside the other polygon or crossing edges."""
    if any(_inside(p, b) for p in a) or any(_inside(p, a) for p in b):
        return True
    return any(_segments_cross(a[i], a[(i + 1) % 4], b[j], b[(j + 1) % 4]) for i in range(4) for j in range(4))


coord = st.floats(-1.5, 1.5, allow_nan=False)
angle = st.floats(-np.pi, np.pi, allow_nan=False)
half = st.floats(0.05, 1.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(xb=coord, yb=coord, ha=angle, hb=angle, la=half, wa=half, lb=half, wb=half)
def test_sat_agrees_with_polygon_reference(
    xb: float, yb: float, ha: float, hb: float, la: float, wa: float, lb: float, wb: float
) -> None:
    # skip near-touching cases, where either answer is right; growing and shrinking only
    # box a also breaks the reference's degenerate cases (collinear edges, shared corners)
    eps = 1e-6
    b = _corners(xb, yb, hb, lb, wb)
    grown = polygons_intersect(_corners(0, 0, ha, la + eps, wa + eps), b)
    shrunk = polygons_intersect(_corners(0, 0, ha, la - eps, wa - eps), b)
    assume(grown == shrunk)
    z = np.array(0.0)
    got = boxes_overlap(z, z, np.array(ha), np.array(xb), np.array(yb), np.array(hb), la, wa, lb, wb)
    assert bool(got) == grown


def test_boxes_overlap_is_symmetric_and_batched() -> None:
    rng = np.random.default_rng(0)
    x, y, h = (rng.uniform(-1, 1, size=(20, 4)) for _ in range(3))
    m = pairwise_overlap(x, y, h, BOX)
    assert m.shape == (20, 4, 4)
    assert 0 < m.sum() < m.size - 4 * 20  # both outcomes occur
    np.testing.assert_array_equal(m, np.swapaxes(m, -1, -2))
    assert not m[:, np.arange(4), np.arange(4)].any()
    for e in range(20):
        for i in range(4):
            for j in range(4):
                if i != j:
                    ref = polygons_intersect(_corners(x[e, i], y[e, i], h[e, i], 0.3, 0.15),
                                             _corners(x[e, j], y[e, j], h[e, j], 0.3, 0.15))
                    assert m[e, i, j] == ref


def test_pairwise_circles() -> None:
    x = np.array([[0.0, 0.29, 1.0]])
    y = np.zeros((1, 3))
    m = pairwise_overlap(x, y, y, CIRCLE)
    np.testing.assert_array_equal(m[0], [[False, True, False], [True, False, False], [False, False, False]])


def test_outside_bounds_circle_touching_walls() -> None:
    bounds = (-2.0, 2.0, -1.0, 1.0)
    x = np.array([0.0, 2.0 - 0.15, 2.0 - 0.15 + 1e-9, -2.0 + 0.15 - 1e-9, 0.0])
    y = np.array([0.0, 0.0, 0.0, 0.0, -1.0 + 0.1])
    got = outside_bounds(x, y, np.zeros(5), CIRCLE, bounds)
    np.testing.assert_array_equal(got, [False, False, True, True, True])


def test_outside_bounds_box_uses_its_rotated_extent() -> None:
    bounds = (0.0, 10.0, 0.0, 1.0)
    # a 0.6 x 0.3 car at y = 0.5 fits the 1-wide road lengthwise, not crosswise
    assert not outside_bounds(np.array(5.0), np.array(0.5), np.array(0.0), BOX, bounds)
    assert not outside_bounds(np.array(5.0), np.array(0.5), np.array(np.pi / 2), BOX, bounds)
    assert outside_bounds(np.array(5.0), np.array(0.25), np.array(np.pi / 2), BOX, bounds)
    ex, ey = axis_extents(np.array(np.pi / 4), BOX)
    assert float(ex) == pytest.approx((0.3 + 0.15) * np.sqrt(0.5))
    assert float(ey) == pytest.approx(float(ex))


def test_overlaps_rectangles_is_a_reach_test_box_by_box() -> None:
    from simcore.geometry import overlaps_rectangles

    areas = ((6.0, 12.0, 3.0, 4.0), (0.0, 1.0, 0.0, 0.5))
    box = ShapeConfig(kind="box", length=0.6, width=0.3)
    x = np.array([[5.69, 5.71, 5.9, 3.0, 0.5]])
    y = np.array([[3.5, 3.5, 2.84, 3.5, 0.5]])
    heading = np.array([[0.0, 0.0, 0.0, 0.0, 0.0]])
    # a front 0.01 short of the area, 0.01 into it, a side 0.01 short, far away, inside the second area
    np.testing.assert_array_equal(overlaps_rectangles(x, y, heading, box, areas), [[False, True, False, False, True]])
    # a box turned 90 degrees reaches up by its half length: at y = 2.75 it touches y = 3 from below
    assert overlaps_rectangles(np.array(7.0), np.array(2.71), np.array(np.pi / 2), box, areas)
    assert not overlaps_rectangles(np.array(7.0), np.array(2.69), np.array(np.pi / 2), box, areas)
    circle = ShapeConfig(kind="circle", radius=0.2)
    x, y = np.array([5.79, 5.81, 5.84, 5.87]), np.array([3.5, 3.5, 2.84, 2.87])
    got = overlaps_rectangles(x, y, np.zeros(4), circle, areas)
    np.testing.assert_array_equal(got, [False, True, False, True])  # the corner (6, 3): 0.226, then 0.184 away
    assert overlaps_rectangles(np.zeros(3), np.zeros(3), np.zeros(3), box, ()).shape == (3,)


def test_overlaps_sectors_clips_boxes_to_the_wedge_and_measures_circles_to_the_sector() -> None:
    from simcore.geometry import overlaps_sectors

    # the sector of radii [5, 6] about the origin, polar angles within 0.25 of pi / 2 (straight up)
    sector = ((0.0, 0.0, 5.0, 6.0, np.pi / 2, 0.25),)
    box = ShapeConfig(kind="box", length=0.6, width=0.3)
    edge_x = 5.5 * np.sin(0.25)  # the x where the radial end line crosses r = 5.5
    x = np.array([0.0, 0.0, 0.0, 0.0, 0.0, edge_x + 0.15 / np.cos(0.25) + 0.01, edge_x + 0.15 / np.cos(0.25) - 0.01])
    y = np.array([5.5, 4.84, 4.86, 6.16, 6.14, 5.5 * np.cos(0.25), 5.5 * np.cos(0.25)])
    heading = np.full(7, np.pi / 2 - 0.25)  # the last two: along the end line, a side 0.01 beyond it, then 0.01 in
    heading[:5] = np.pi / 2  # upright: the box reaches 0.3 up and down
    heading[1:5] = 0.0  # flat: 0.15 up and down
    got = overlaps_sectors(x, y, heading, box, sector)
    np.testing.assert_array_equal(got, [True, False, True, False, True, False, True])
    # a box that straddles the end line touches through its corner; one past the outer circle's reach does not
    assert overlaps_sectors(np.array(edge_x + 0.2), np.array(5.4), np.array(0.3), box, sector)
    assert not overlaps_sectors(np.array(1.4), np.array(6.4), np.array(0.0), box, sector)
    circle = ShapeConfig(kind="circle", radius=0.2)
    cx = np.array([0.0, 0.0, 0.0, 5.5 * np.sin(0.25) + 0.21 / np.cos(0.25), 5.5 * np.sin(0.25) + 0.19 / np.cos(0.25)])
    cy = np.array([5.5, 4.81, 4.79, 5.5 * np.cos(0.25), 5.5 * np.cos(0.25)])
    got = overlaps_sectors(cx, cy, np.zeros(5), circle, sector)
    np.testing.assert_array_equal(got, [True, True, False, False, True])
    # beyond a corner of the sector (outside the wedge and the outer circle) the distance is to that corner
    corner = 6.0 * np.array([np.sin(0.25), np.cos(0.25)])
    near, far = corner + 0.14, corner + 0.145  # 0.198 and 0.205 away
    got = overlaps_sectors(np.array([near[0], far[0]]), np.array([near[1], far[1]]), np.zeros(2), circle, sector)
    np.testing.assert_array_equal(got, [True, False])
    assert overlaps_sectors(np.zeros(3), np.zeros(3), np.zeros(3), box, ()).shape == (3,)


@settings(max_examples=200, deadline=None)
@given(x=st.floats(4.0, 8.0), y=st.floats(2.0, 4.5), heading=angle)
def test_overlaps_rectangles_agrees_with_polygon_reference(x: float, y: float, heading: float) -> None:
    from simcore.geometry import overlaps_rectangles

    eps = 1e-6
    area = np.array([[6.0, 3.0], [12.0, 3.0], [12.0, 4.0], [6.0, 4.0]])
    grown = polygons_intersect(_corners(x, y, heading, 0.3 + eps, 0.15 + eps), area)
    assume(grown == polygons_intersect(_corners(x, y, heading, 0.3 - eps, 0.15 - eps), area))
    box = ShapeConfig(kind="box", length=0.6, width=0.3)
    got = overlaps_rectangles(np.array(x), np.array(y), np.array(heading), box, ((6.0, 12.0, 3.0, 4.0),))
    assert bool(got) == grown


@pytest.mark.parametrize("shape", [BOX, CIRCLE], ids=["box", "circle"])
def test_entity_hits_agrees_with_every_pair_tested(shape: ShapeConfig) -> None:
    """``entity_hits`` skips far pairs by two bounds (the x distance, then the bounding
    circles); it must find what the exact test of every pair finds, thin and long entities,
    stopped agents and empty slots included."""
    from simcore.geometry import circle_box_overlap, entity_hits

    rng = np.random.default_rng(3)
    e, n, m = 400, 3, 12
    state = np.zeros((e, n, 5))
    state[..., 0], state[..., 1] = rng.uniform(0.0, 3.0, (e, n)), rng.uniform(0.0, 1.0, (e, n))
    state[..., 4] = rng.uniform(-np.pi, np.pi, (e, n))
    entities = np.zeros((e, m, 5))
    entities[..., 0], entities[..., 1] = rng.uniform(-1.0, 4.0, (e, m)), rng.uniform(-0.5, 1.5, (e, m))
    entities[..., 4] = rng.uniform(-np.pi, np.pi, (e, m))
    half_length = rng.uniform(0.01, 1.2, (e, m))
    half_width = np.where(rng.random((e, m)) < 0.3, 1e-4, rng.uniform(0.01, 0.4, (e, m)))  # some needles
    mask = rng.random((e, m)) < 0.8
    moving = rng.random((e, n)) < 0.9
    got = entity_hits(state, moving, shape, entities, half_length, half_width, mask)

    a = state[:, :, None, :]
    b = entities[:, None, :, :]
    if shape.kind == "circle":
        pair = circle_box_overlap(a[..., 0], a[..., 1], shape.radius, b[..., 0], b[..., 1], b[..., 4],
                                  half_length[:, None, :], half_width[:, None, :])  # fmt: skip
    else:
        pair = boxes_overlap(a[..., 0], a[..., 1], a[..., 4], b[..., 0], b[..., 1], b[..., 4], 0.5 * shape.length,
                             0.5 * shape.width, half_length[:, None, :], half_width[:, None, :])  # fmt: skip
    expected = (pair & mask[:, None, :]).any(axis=2) & moving
    assert 0 < expected.sum() < expected.size  # both outcomes occur
    np.testing.assert_array_equal(got, expected)
