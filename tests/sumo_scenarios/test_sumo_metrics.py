"""Gap and time-to-collision against brute force and closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from evaluation.sumo.safety import box_corners, box_gap, time_to_collision
from simcore.geometry import boxes_overlap


def perimeter(x: float, y: float, h: float, hl: float, hw: float, per_edge: int = 150) -> np.ndarray:
    corners = box_corners(np.array(x), np.array(y), np.array(h), hl, hw)
    t = np.linspace(0.0, 1.0, per_edge, endpoint=False)[:, None]
    return np.concatenate([corners[i] + t * (corners[(i + 1) % 4] - corners[i]) for i in range(4)])


def test_gap_of_aligned_boxes_is_the_distance_between_edges() -> None:
    assert box_gap(0.0, 0.0, 0.0, 1.0, 0.5, 3.0, 0.0, 0.0, 1.0, 0.5) == pytest.approx(1.0)
    assert box_gap(0.0, 0.0, 0.0, 1.0, 0.5, 0.0, 2.0, 0.0, 1.0, 0.5) == pytest.approx(1.0)
    # corner to corner: offsets of 1 along both axes
    assert box_gap(0.0, 0.0, 0.0, 1.0, 0.5, 3.0, 2.0, 0.0, 1.0, 0.5) == pytest.approx(np.sqrt(2.0))
    assert box_gap(0.0, 0.0, 0.0, 1.0, 0.5, 1.5, 0.0, 0.3, 1.0, 0.5) == 0.0  # overlapping


def test_gap_matches_brute_force_on_random_boxes() -> None:
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(25):
        a = (0.0, 0.0, rng.uniform(-np.pi, np.pi), rng.uniform(0.2, 1.5), rng.uniform(0.1, 0.8))
        b = (*rng.uniform(-4, 4, 2), rng.uniform(-np.pi, np.pi), rng.uniform(0.2, 1.5), rng.uniform(0.1, 0.8))
        gap = float(box_gap(*a, *b))
        if boxes_overlap(a[0], a[1], a[2], b[0], b[1], b[2], a[3], a[4], b[3], b[4]):
            assert gap == 0.0
            continue
        pa, pb = perimeter(*a), perimeter(*b)
        brute = np.sqrt(((pa[:, None, :] - pb[None, :, :]) ** 2).sum(-1)).min()
        assert gap == pytest.approx(brute, abs=0.025)  # sampling spacing <= 3 / 150
        assert gap <= brute + 1e-12  # exact distance never exceeds a sampled one
        checked += 1
    assert checked > 12


def test_ttc_closed_forms() -> None:
    still, east, west = np.zeros(2), np.array([1.0, 0.0]), np.array([-1.0, 0.0])
    # rear-end: 10 apart centre to centre, lengths 2 each, closing at 1 -> 8
    assert time_to_collision(0, 0, 0, 1, 0.5, east, 10, 0, 0, 1, 0.5, still) == pytest.approx(8.0)
    assert time_to_collision(0, 0, 0, 1, 0.5, east, 10, 0, 0, 1, 0.5, west) == pytest.approx(4.0)  # head-on
    assert time_to_collision(0, 0, 0, 1, 0.5, west, 10, 0, 0, 1, 0.5, still) == np.inf  # moving apart
    # passing in the next lane (lateral offset 3 > widths) never collides, though the centres approach
    assert time_to_collision(0, 0, 0, 1, 0.5, east, 10, 3, 0, 1, 0.5, still) == np.inf
    assert time_to_collision(0, 0, 0, 1, 0.5, east, 1.5, 0.2, 0.4, 1, 0.5, still) == 0.0  # overlapping now
    # a car turned across the lane ahead: it is 1.0 long in x (2 x half width 0.5)
    assert time_to_collision(0, 0, 0, 1, 0.5, east, 5, 0, np.pi / 2, 1, 0.5, still) == pytest.approx(3.5)


def test_ttc_matches_a_fine_simulation() -> None:
    rng = np.random.default_rng(1)
    dt = 1e-3
    times = np.arange(0.0, 6.0, dt)
    hits = 0
    for _ in range(30):
        ha, hb = rng.uniform(-np.pi, np.pi, 2)
        va, vb = rng.uniform(-1.5, 1.5, (2, 2))
        b = rng.uniform(-4, 4, 2)
        ttc = float(time_to_collision(0.0, 0.0, ha, 0.8, 0.3, va, b[0], b[1], hb, 0.6, 0.4, vb))
        overlap = boxes_overlap(va[0] * times, va[1] * times, ha, b[0] + vb[0] * times, b[1] + vb[1] * times, hb,
                                0.8, 0.3, 0.6, 0.4)  # fmt: skip
        first = times[np.argmax(overlap)] if overlap.any() else np.inf
        if np.isinf(first):
            assert ttc > times[-1] - dt
        else:
            assert ttc == pytest.approx(first, abs=2 * dt)
            hits += 1
    assert hits >= 5
