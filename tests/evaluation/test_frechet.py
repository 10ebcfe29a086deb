"""Discrete Fréchet distance: hand-worked cases, metric identities, long curves, batching."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from evaluation.frechet import frechet_distance, frechet_distance_batch


def reference(p: np.ndarray, q: np.ndarray) -> float:
    """Textbook row-by-row dynamic programme with plain loops (slow, obviously right)."""
    n, m = len(p), len(q)
    c = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            d = float(np.linalg.norm(p[i] - q[j]))
            if i == 0 and j == 0:
                c[i, j] = d
            elif i == 0:
                c[i, j] = max(d, c[i, j - 1])
            elif j == 0:
                c[i, j] = max(d, c[i - 1, j])
            else:
                c[i, j] = max(d, min(c[i - 1, j], c[i, j - 1], c[i - 1, j - 1]))
    return float(c[-1, -1])


curves = st.integers(1, 12).flatmap(
    lambda n: arrays(np.float64, (n, 2), elements=st.floats(-5, 5, allow_nan=False, width=32))
)


def test_parallel_lines_are_their_offset_apart() -> None:
    p = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    assert frechet_distance(p, p + np.array([0.0, 1.0])) == pytest.approx(1.0)


def test_detour_costs_its_apex() -> None:
    # Q's middle point (1, 1) must be coupled with (0, 0) or (2, 0) of P: sqrt(2).
    p = np.array([[0.0, 0.0], [2.0, 0.0]])
    q = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]])
    assert frechet_distance(p, q) == pytest.approx(math.sqrt(2.0))


def test_hand_worked_three_by_two() -> None:
    # P = (0,0) (1,0) (2,0); Q = (0,1) (2,1). Couplings: P1 must meet Q0 or Q1, both at
    # distance sqrt(2); endpoints are 1 apart, so the answer is sqrt(2).
    p = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    q = np.array([[0.0, 1.0], [2.0, 1.0]])
    assert frechet_distance(p, q) == pytest.approx(math.sqrt(2.0))


def test_reversed_direction_is_the_length() -> None:
    # Walking a segment forwards against walking it backwards: the starts are 3 apart.
    p = np.stack([np.linspace(0, 3, 7), np.zeros(7)], axis=1)
    assert frechet_distance(p, p[::-1]) == pytest.approx(3.0)


def test_single_points() -> None:
    assert frechet_distance(np.array([[0.0, 0.0]]), np.array([[3.0, 4.0]])) == pytest.approx(5.0)
    # one point against a curve: the farthest point of the curve
    q = np.array([[1.0, 0.0], [0.0, 2.0], [-1.0, 0.0]])
    assert frechet_distance(np.zeros((1, 2)), q) == pytest.approx(2.0)


@settings(max_examples=60, deadline=None)
@given(curves, curves)
def test_matches_reference_and_identities(p: np.ndarray, q: np.ndarray) -> None:
    d = frechet_distance(p, q)
    assert d == pytest.approx(reference(p, q), abs=1e-9)
    assert d == pytest.approx(frechet_distance(q, p), abs=1e-12)  # symmetric
    assert frechet_distance(p, p) == 0.0
    ends = max(np.linalg.norm(p[0] - q[0]), np.linalg.norm(p[-1] - q[-1]))
    assert d >= ends - 1e-12
    # at least the discrete Hausdorff distance: every point is coupled with some point
    pair = np.linalg.norm(p[:, None] - q[None], axis=-1)
    assert d >= max(pair.min(axis=1).max(), pair.min(axis=0).max()) - 1e-12


@settings(max_examples=40, deadline=None)
@given(curves, curves, curves)
def test_triangle_inequality(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> None:
    assert frechet_distance(p, r) <= frechet_distance(p, q) + frechet_distance(q, r) + 1e-9


@settings(max_examples=40, deadline=None)
@given(curves, curves, st.integers(0, 11), st.integers(1, 4))
def test_repeating_a_point_changes_nothing(p: np.ndarray, q: np.ndarray, at: int, times: int) -> None:
    at = at % len(p)
    padded = np.insert(p, at, np.repeat(p[at : at + 1], times, axis=0), axis=0)
    assert frechet_distance(padded, q) == pytest.approx(frechet_distance(p, q), abs=1e-12)


def test_translation_by_a_constant() -> None:
    rng = np.random.default_rng(0)
    p = rng.normal(size=(50, 2)).cumsum(axis=0)
    assert frechet_distance(p, p + np.array([3.0, -4.0])) == pytest.approx(5.0)


def test_two_thousand_points_beyond_the_recursion_limit() -> None:
    assert sys.getrecursionlimit() < 2000 * 2
    t = np.linspace(0.0, 2 * np.pi, 2000)
    p = np.stack([np.cos(t), np.sin(t)], axis=1)
    q = np.stack([1.5 * np.cos(t), 1.5 * np.sin(t)], axis=1)
    assert frechet_distance(p, q) == pytest.approx(0.5, abs=1e-9)
    assert frechet_distance(p, q[:1500]) > 0.5  # q stops three quarters round


def test_batch_matches_single_and_respects_lengths() -> None:
    rng = np.random.default_rng(1)
    p = rng.normal(size=(6, 9, 2))
    q = rng.normal(size=(6, 7, 2))
    p_len = np.array([9, 1, 4, 9, 2, 5])
    q_len = np.array([7, 3, 1, 2, 7, 6])
    got = frechet_distance_batch(p, q, p_len, q_len)
    want = [reference(p[b, : p_len[b]], q[b, : q_len[b]]) for b in range(6)]
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_bad_input_is_named() -> None:
    with pytest.raises(ValueError, match="p must have shape"):
        frechet_distance(np.zeros(3), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="at least one point"):
        frechet_distance(np.zeros((0, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="finite"):
        frechet_distance(np.array([[np.nan, 0.0]]), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="share batch size"):
        frechet_distance_batch(np.zeros((2, 3, 2)), np.zeros((3, 3, 2)))
    with pytest.raises(ValueError, match=r"p_lengths must lie in \[1, 3\]"):
        frechet_distance_batch(np.zeros((2, 3, 2)), np.zeros((2, 3, 2)), np.array([0, 3]))


def test_any_dimension() -> None:
    rng = np.random.default_rng(2)
    p, q = rng.normal(size=(8, 3)), rng.normal(size=(5, 3))
    assert frechet_distance(p, q) == pytest.approx(reference(p, q), abs=1e-12)


def test_batch_larger_than_a_chunk() -> None:
    rng = np.random.default_rng(3)
    p = rng.normal(size=(300, 4, 2))
    q = rng.normal(size=(300, 6, 2))
    got = frechet_distance_batch(p, q)
    for b in (0, 255, 256, 299):
        assert got[b] == pytest.approx(reference(p[b], q[b]), abs=1e-12)
