"""Compiled kernels of the observation's others part: the K nearest visible road users, and the slots.

:func:`nearest_into` picks, for every (env, agent) row, the ``k`` nearest visible road users of
a pool (within a radius), in the order a stable ``argsort`` of the distances gives (ties by
pool index; the unseen last, the other agents before the agent itself and the entities when
``agents`` says the pool starts with them); :func:`observations_into` writes each observed road
user's slot (noisy position relative to the observer's noisy own position, noisy speed, yaw
rate and heading as cos / sin, the present flag; an empty slot all zeros). The layout and the
rules are :mod:`simcore.observation`'s. :func:`observations_into` writes the whole vector of
every row (own part, goal part, the slots).

Why compiled (numba) and not numpy: with traffic the pool has 30-45 road users per env, and
the numpy version (distances, a stable argsort over the pool, sorting the picks, six
``take_along_axis`` gathers and the slot arithmetic on ``[E, N, K]`` arrays) cost more than
the empty-road world's whole step. One pass per row does it here. Every floating-point
operation is the one the numpy code did, in the same order (no ``fastmath``): the recorded
trajectories replay bit for bit (``tests/test_behaviour_fixture.py``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from simcore.kinematics import HEADING, X, Y


@numba.njit(cache=True)
def _before(rank_a: int, value_a: float, rank_b: int, value_b: float) -> bool:
    """Whether key ``(rank_a, value_a)`` sorts strictly before ``(rank_b, value_b)``."""
    return rank_a < rank_b or (rank_a == rank_b and value_a < value_b)


@numba.njit(cache=True)
def nearest_into(
    index: np.ndarray, present: np.ndarray, state: np.ndarray, visible: np.ndarray, pool: np.ndarray,
    first: int, k: int, radius: float, agents: int, by_index: bool, seen: np.ndarray, shift: int,
) -> None:  # fmt: skip
    """For every row ``(e, i)`` of ``state [E, N, 5]``: the ``k`` nearest road users of ``pool [E, P, 5]``
    that ``visible [E, N, P]`` lets agent i see within ``radius`` (``inf``: no limit), into
    ``index[e, i, first : first + k]`` (pool indices plus ``shift``) and ``present`` (seen);
    ``seen [E, N, P]`` receives ``visible`` limited to the radius.

    Order: nearest first, ties by pool index, then the unseen (present False): with ``agents >
    0`` (the pool's first ``agents`` are the agents themselves) the other agents first, then the
    agent itself and the entities, each by index; ``by_index``: the k picked listed in pool order.
    """
    e_count, n = state.shape[0], state.shape[1]
    p = pool.shape[1]
    rank = np.empty(k, np.int64)  # 0 seen (by distance), 1 unseen other agent, 2 the rest unseen
    value = np.empty(k)
    pick = np.empty(k, np.int64)
    limit = radius * radius
    for e in range(e_count):
        for i in range(n):
            x, y = state[e, i, X], state[e, i, Y]
            filled = 0
            for j in range(p):
                see = visible[e, i, j]
                squared = 0.0
                if see:  # the distance only of a visible road user (the others' is never read)
                    dx = pool[e, j, X] - x
                    dy = pool[e, j, Y] - y
                    squared = dx * dx + dy * dy
                    see = squared <= limit
                seen[e, i, j] = see
                r = 0 if see else (1 if agents == 0 or (j < agents and j != i) else 2)
                d = squared if see else 0.0
                if filled == k and not _before(r, d, rank[k - 1], value[k - 1]):
                    continue
                # insert after every kept key that is not after it (stable: ties keep pool order)
                q = filled if filled < k else k - 1
                while q > 0 and _before(r, d, rank[q - 1], value[q - 1]):
                    if q < k:
                        rank[q], value[q], pick[q] = rank[q - 1], value[q - 1], pick[q - 1]
                    q -= 1
                rank[q], value[q], pick[q] = r, d, j
                if filled < k:
                    filled += 1
            if by_index:  # insertion sort of the k picks by pool index
                for a in range(1, k):
                    o, b = pick[a], a - 1
                    while b >= 0 and pick[b] > o:
                        pick[b + 1] = pick[b]
                        b -= 1
                    pick[b + 1] = o
            for s in range(k):
                index[e, i, first + s] = pick[s] + shift
                present[e, i, first + s] = seen[e, i, pick[s]]


@numba.njit(cache=True)
def observations_into(
    out: np.ndarray, state: np.ndarray, goals: np.ndarray, own_noise: np.ndarray, source: np.ndarray,
    index: np.ndarray, present: np.ndarray, others_noise: np.ndarray, empty_others: bool,
) -> None:  # fmt: skip
    """Every row's observation into ``out [E, N, size]``.

    Own part: the noisy own state ``own_noise + state`` (left in ``own_noise``), x, y, v, w and
    the heading as cos / sin. Goal part: ``goals [E, N, 2]`` and their offset from the noisy
    own position. Others part: slot ``s`` of agent ``i`` in env ``e`` describes road user
    ``index[e, i, s]`` of ``source [E, P, 5]`` with the noise ``others_noise[e, i * K + s]``,
    its position relative to the observer's noisy own one; an empty slot (``present`` False)
    is all zeros (each value times 0, as the numpy layout scaled them); ``empty_others``: every
    slot +0.0 (nobody sees anybody)."""
    e_count, n = state.shape[0], state.shape[1]
    k = index.shape[2]
    for e in range(e_count):
        for i in range(n):
            for c in range(5):
                own_noise[e, i, c] += state[e, i, c]
            ox, oy = own_noise[e, i, X], own_noise[e, i, Y]
            out[e, i, 0] = ox
            out[e, i, 1] = oy
            out[e, i, 2] = own_noise[e, i, 2]
            out[e, i, 3] = own_noise[e, i, 3]
            out[e, i, 4] = math.cos(own_noise[e, i, HEADING])
            out[e, i, 5] = math.sin(own_noise[e, i, HEADING])
            out[e, i, 6] = goals[e, i, 0]
            out[e, i, 7] = goals[e, i, 1]
            out[e, i, 8] = goals[e, i, 0] - ox
            out[e, i, 9] = goals[e, i, 1] - oy
            for s in range(k):
                col = 10 + 7 * s
                if empty_others:
                    for c in range(7):
                        out[e, i, col + c] = 0.0
                    continue
                j = index[e, i, s]
                entry = i * k + s
                sx = source[e, j, X] + others_noise[e, entry, X]
                sx -= ox
                sy = source[e, j, Y] + others_noise[e, entry, Y]
                sy -= oy
                v = source[e, j, 2] + others_noise[e, entry, 2]
                w = source[e, j, 3] + others_noise[e, entry, 3]
                heading = source[e, j, HEADING] + others_noise[e, entry, HEADING]
                c_, sn = math.cos(heading), math.sin(heading)
                if present[e, i, s]:
                    out[e, i, col + 6] = 1.0
                else:
                    out[e, i, col + 6] = 0.0
                    sx, sy, v, w, c_, sn = sx * 0.0, sy * 0.0, v * 0.0, w * 0.0, c_ * 0.0, sn * 0.0
                out[e, i, col] = sx
                out[e, i, col + 1] = sy
                out[e, i, col + 2] = v
                out[e, i, col + 3] = w
                out[e, i, col + 4] = c_
                out[e, i, col + 5] = sn
