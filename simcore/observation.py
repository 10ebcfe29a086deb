"""The shared observation layout (own state, goal, others) and its batched assembly.

Every host hands the trainer the same flat vector per agent, cut into named parts:

=========  =====  ==========================================================
part       size   columns
=========  =====  ==========================================================
own        6      x, y, v, w, cos(heading), sin(heading)       (noisy: own noise)
goal       4      goal x, goal y, goal x - x, goal y - y       (offset uses noisy own x, y)
others     7 K    per slot: dx, dy, v, w, cos h, sin h, present (noisy: others noise)
=========  =====  ==========================================================

The others part holds the K nearest *active* other agents (K = N - 1 by default), listed
in agent-index order, so with K = N - 1 slot ``j`` always describes the same agent. A
slot with no active agent (done, absent, or solo mode) is all zeros with present = 0.
Noise is uniform: own x, y, v, w, heading each ``U(-own, own)``; each observer draws its
own ``U(-others, others)`` for every observed other's x, y, v, w, heading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simcore.kinematics import HEADING, STATE_DIM, V, W, X, Y

OWN_DIM = 6
GOAL_DIM = 4
OTHER_DIM = 7


@dataclass(frozen=True)
class ObservationLayout:
    """Where each named part sits in the flat per-agent observation vector."""

    num_others: int

    @property
    def own(self) -> slice:
        return slice(0, OWN_DIM)

    @property
    def goal(self) -> slice:
        return slice(OWN_DIM, OWN_DIM + GOAL_DIM)

    @property
    def others(self) -> slice:
        return slice(OWN_DIM + GOAL_DIM, self.size)

    @property
    def own_and_goal(self) -> slice:
        return slice(0, OWN_DIM + GOAL_DIM)

    @property
    def size(self) -> int:
        return OWN_DIM + GOAL_DIM + OTHER_DIM * self.num_others

    def parts(self) -> dict[str, slice]:
        return {"own": self.own, "goal": self.goal, "others": self.others}


def fixed_slots(n: int) -> np.ndarray:
    """``[N, N - 1]``: with K = N - 1 every other agent has a fixed slot (j < i -> slot j,
    j > i -> slot j - 1)."""
    base = np.arange(n - 1)
    return base[None, :] + (base[None, :] >= np.arange(n)[:, None])


def select_others(
    state: np.ndarray, visible: np.ndarray, num_others: int
) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``[E, N, K]`` of each agent's K nearest visible others, in index order.

    ``visible[e, i, j]`` says whether agent i may observe agent j. Returns the indices and
    a ``present`` mask (False where fewer than K others are visible).
    """
    n = state.shape[-2]
    if num_others == n - 1:
        slots = fixed_slots(n)
        present = visible[..., np.arange(n)[:, None], slots]
        return np.broadcast_to(slots, (*state.shape[:-2], n, n - 1)), present
    dx = state[..., None, :, X] - state[..., :, None, X]
    dy = state[..., None, :, Y] - state[..., :, None, Y]
    dist = np.where(visible, dx * dx + dy * dy, np.inf)
    nearest = np.argsort(dist, axis=-1, kind="stable")[..., :num_others]
    nearest.sort(axis=-1)
    present = np.take_along_axis(visible, nearest, axis=-1)
    return nearest, present


def write_observations(
    out: np.ndarray,
    state: np.ndarray,
    goals: np.ndarray,
    visible: np.ndarray,
    layout: ObservationLayout,
    own_noise: float,
    others_noise: float,
    rng: np.random.Generator,
) -> None:
    """Fill ``out[E, N, layout.size]`` from the true ``state[E, N, 5]`` and ``goals[E, N, 2]``.

    Draws, in this order, own noise ``[E, N, 5]`` then others noise ``[E, N, K, 5]`` from
    ``rng`` (the order is part of the parity contract between hosts).
    """
    lead = state.shape[:-1]
    k = layout.num_others
    noisy = state + rng.uniform(-own_noise, own_noise, size=(*lead, STATE_DIM))
    out[..., 0] = noisy[..., X]
    out[..., 1] = noisy[..., Y]
    out[..., 2] = noisy[..., V]
    out[..., 3] = noisy[..., W]
    out[..., 4] = np.cos(noisy[..., HEADING])
    out[..., 5] = np.sin(noisy[..., HEADING])
    out[..., 6:8] = goals
    out[..., 8] = goals[..., 0] - noisy[..., X]
    out[..., 9] = goals[..., 1] - noisy[..., Y]
    if k == 0:
        return
    n = state.shape[-2]
    if k == n - 1:  # fixed slots: plain indexing, several times faster than take_along_axis
        slots = fixed_slots(n)
        seen = state[..., slots, :]  # [E,N,K,5]
        present = visible[..., np.arange(n)[:, None], slots]
    else:
        idx, present = select_others(state, visible, k)
        seen = np.take_along_axis(state[..., None, :, :], idx[..., None], axis=-2)  # [E,N,K,5]
    seen = seen + rng.uniform(-others_noise, others_noise, size=(*lead, k, STATE_DIM))
    others = out[..., OWN_DIM + GOAL_DIM :].reshape((*lead, k, OTHER_DIM))
    others[..., 0] = seen[..., X] - noisy[..., None, X]
    others[..., 1] = seen[..., Y] - noisy[..., None, Y]
    others[..., 2] = seen[..., V]
    others[..., 3] = seen[..., W]
    others[..., 4] = np.cos(seen[..., HEADING])
    others[..., 5] = np.sin(seen[..., HEADING])
    others[..., 6] = 1.0
    others[~present] = 0.0  # empty slots (faster than multiplying the strided view by the mask)
