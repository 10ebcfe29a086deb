"""Discrete Fréchet distance between polylines, iterative and vectorised.

The discrete Fréchet distance (Eiter and Mannila, 1994) of ``P = p_0..p_{n-1}`` and
``Q = q_0..q_{m-1}`` is the smallest ``eps`` such that two walkers, each stepping forwards
along its own sequence (one or both per move, never back), stay within ``eps`` of each
other from ``(p_0, q_0)`` to ``(p_{n-1}, q_{m-1})``. Its dynamic programme is

    c[i, j] = max(|p_i - q_j|, min(c[i-1, j], c[i, j-1], c[i-1, j-1])).

The common packages write it recursively and hit Python's recursion limit near 1,000
points; here it is an anti-diagonal wavefront: every cell on the diagonal ``i + j = k``
depends only on diagonals ``k - 1`` and ``k - 2``, so each diagonal is one numpy
expression, and a whole batch of curve pairs runs in the same ``n + m - 1`` iterations.
Memory is ``O(batch * n)`` (three diagonals), time ``O(batch * n * m)``.

Curves of different lengths in one batch: repeating a curve's last point does not change
the discrete Fréchet distance (a coupling may stay on a point while the other walker
advances), so :func:`frechet_distance_batch` pads each curve with its own last point up to
the batch length. Evaluation relies on this: a frozen agent's trajectory is its last
position repeated.
"""

from __future__ import annotations

import numpy as np

CHUNK = 256
"""Curve pairs per wavefront pass (measured fastest of 64, 256, 1000 on 201-point curves)."""


def _as_curves(name: str, curves: np.ndarray, ndim: int) -> np.ndarray:
    arr = np.asarray(curves, dtype=np.float64)
    if arr.ndim != ndim:
        shape = "[n, d]" if ndim == 2 else "[batch, n, d]"
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if arr.shape[-2] == 0:
        raise ValueError(f"{name} must hold at least one point, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite")
    return arr


def _pad_to_length(curves: np.ndarray, lengths: np.ndarray | None, name: str) -> np.ndarray:
    """Replace every point past ``lengths[b]`` by the curve's last valid point."""
    if lengths is None:
        return curves
    lengths = np.asarray(lengths)
    batch, n = curves.shape[:2]
    if lengths.shape != (batch,) or not np.issubdtype(lengths.dtype, np.integer):
        raise ValueError(f"{name} must be integers shaped ({batch},), got {lengths.dtype} {lengths.shape}")
    if (lengths < 1).any() or (lengths > n).any():
        raise ValueError(f"{name} must lie in [1, {n}], got min {lengths.min()} max {lengths.max()}")
    index = np.minimum(np.arange(n)[None, :], lengths[:, None] - 1)
    return np.take_along_axis(curves, index[..., None], axis=1)


def frechet_distance_batch(
    p: np.ndarray,
    q: np.ndarray,
    p_lengths: np.ndarray | None = None,
    q_lengths: np.ndarray | None = None,
) -> np.ndarray:
    """Discrete Fréchet distance of each pair ``(p[b], q[b])``.

    Args:
        p: ``[B, n, d]`` curves.
        q: ``[B, m, d]`` curves (same ``B`` and ``d``).
        p_lengths, q_lengths: optional ``[B]`` number of valid points of each curve (the
            rest is ignored); default: all points.

    Returns:
        ``[B]`` distances (Euclidean point metric).
    """
    p = _as_curves("p", p, 3)
    q = _as_curves("q", q, 3)
    if p.shape[0] != q.shape[0] or p.shape[2] != q.shape[2]:
        raise ValueError(f"p and q must share batch size and dimension, got {p.shape} and {q.shape}")
    p = _pad_to_length(p, p_lengths, "p_lengths")
    q = _pad_to_length(q, q_lengths, "q_lengths")
    out = np.empty(p.shape[0])
    for start in range(0, p.shape[0], CHUNK):  # chunks keep the diagonals in cache
        out[start : start + CHUNK] = _wavefront(p[start : start + CHUNK], q[start : start + CHUNK])
    return out


def _wavefront(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The anti-diagonal dynamic programme on curves ``p [B, n, d]``, ``q [B, m, d]``."""
    batch, n, dim = p.shape
    m = q.shape[1]
    # coordinate planes, q reversed so that every diagonal reads an ascending slice:
    # cell (i, j = k - i) pairs p[i] with q_rev[m - 1 - k + i]
    pc = [np.ascontiguousarray(p[..., c]) for c in range(dim)]
    qc = [np.ascontiguousarray(q[:, ::-1, c]) for c in range(dim)]
    # diagonal buffers: column i + 1 holds c[i, k - i]; column 0 stays +inf so that the
    # i - 1 neighbours of row 0 need no special case, and invalid cells are +inf
    older = np.full((batch, n + 1), np.inf)  # diagonal k - 2
    prev = np.full((batch, n + 1), np.inf)  # diagonal k - 1
    cur = np.full((batch, n + 1), np.inf)  # diagonal k
    prev[:, 1] = np.linalg.norm(p[:, 0] - q[:, 0], axis=-1)
    for k in range(1, n + m - 1):
        lo, hi = max(0, k - m + 1), min(k, n - 1)  # valid rows on this diagonal
        a, b = m - 1 - k + lo, m - k + hi
        dist = np.zeros((batch, hi + 1 - lo))
        for pk, qk in zip(pc, qc, strict=True):  # loop over the (two) coordinates, not over points
            delta = pk[:, lo : hi + 1] - qk[:, a:b]
            delta *= delta
            dist += delta
        np.sqrt(dist, out=dist)
        best = np.minimum(prev[:, lo : hi + 1], prev[:, lo + 1 : hi + 2])  # c[i-1, j], c[i, j-1]
        np.minimum(best, older[:, lo : hi + 1], out=best)  # c[i-1, j-1]
        cur.fill(np.inf)
        np.maximum(dist, best, out=cur[:, lo + 1 : hi + 2])
        older, prev, cur = prev, cur, older
    result: np.ndarray = prev[:, n].copy()
    return result


def frechet_distance(p: np.ndarray, q: np.ndarray) -> float:
    """Discrete Fréchet distance of two curves ``p [n, d]`` and ``q [m, d]``."""
    p = _as_curves("p", p, 2)
    q = _as_curves("q", q, 2)
    return float(frechet_distance_batch(p[None], q[None])[0])
