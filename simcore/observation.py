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

With other road users (entities, :mod:`simcore.entities`) the candidates are the agents
followed by the entity slots (a *pool* of N + M road users): each agent observes its K
nearest visible road users among them, listed in pool order (agents first). When no
entity is visible this is exactly the agents-only observation (same slots, same values,
same draws). With a visibility radius, others farther than it count as not visible
(their slots are empty, as an absent agent's). Entities have no goal; their ``w`` column
is whatever their provider sets. With ``agent_slots="fixed"`` the other agents keep the
fixed slots of the agents-only layout (not limited by the radius) and the entities fill
the remaining K - (N - 1) slots, nearest first: the layout of a world with traffic then
starts with exactly the empty-road observation.
Noise is uniform: own x, y, v, w, heading each ``U(-own, own)``; each observer draws its
own ``U(-others, others)`` for every observed other's x, y, v, w, heading.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from simcore.kinematics import STATE_DIM, X, Y
from simcore.observation_kernels import nearest_into, observations_into

OWN_DIM = 6
GOAL_DIM = 4
OTHER_DIM = 7
PRESENT = OTHER_DIM - 1
"""Column of the present flag within an others slot."""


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


AGENT_SLOTS = ("shared", "fixed")
"""How the other agents share the others part with the entities (:func:`select_others`)."""


def select_others(
    state: np.ndarray,
    visible: np.ndarray,
    num_others: int,
    pool: np.ndarray | None = None,
    radius: float | None = None,
    agent_slots: str = "shared",
) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``[E, N, K]`` of each agent's K nearest visible others, in index order.

    ``visible[e, i, j]`` says whether agent i may observe road user j of ``pool``
    (``[E, P, 5]``; default: the agents themselves, P = N); with ``radius``, only those
    within it (centre distance). Returns the indices into the pool and a ``present`` mask
    (False where fewer than K others are visible).

    ``agent_slots="fixed"`` (a pool of the N agents followed by entities, K >= N - 1): the
    other agents keep the fixed slots of the agents-only layout (seen whenever
    ``visible`` says so, whatever the radius), and the other K - (N - 1) slots hold the
    nearest visible entities within the radius, nearest first.
    """
    n = state.shape[-2]
    if agent_slots == "fixed" and pool is not None:
        return _agents_then_nearest_entities(state, visible, num_others, pool, radius)
    if pool is None and num_others == n - 1:
        slots = fixed_slots(n)
        present = visible[..., np.arange(n)[:, None], slots]
        if radius is not None:
            dx = state[..., slots, X] - state[..., :, None, X]
            dy = state[..., slots, Y] - state[..., :, None, Y]
            present = present & (dx * dx + dy * dy <= radius * radius)
        return np.broadcast_to(slots, (*state.shape[:-2], n, n - 1)), present
    return _nearest_visible(state, visible, num_others, state if pool is None else pool, radius, n, by_index=True)


def _nearest_visible(
    state: np.ndarray, visible: np.ndarray, k: int, pool: np.ndarray, radius: float | None, agents: int = 0,
    by_index: bool = False, shift: int = 0,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Indices ``[..., N, k]`` into ``pool`` (plus ``shift``) of each agent's k nearest visible
    road users (within ``radius``), nearest first (``by_index``: in pool order), and whether
    each is seen (:func:`simcore.observation_kernels.nearest_into`). ``agents``: how many road
    users at the start of ``pool`` are the N agents themselves (0: none); the unseen other
    agents among them come next, before the agent itself and the unseen entities, so that
    unseen other agents fill the slots left over before anything else does, as in the
    agents-only layout where each keeps its own slot."""
    lead, n, p = state.shape[:-2], state.shape[-2], pool.shape[-2]
    flat_state = state.reshape(-1, n, STATE_DIM)
    rows = flat_state.shape[0]
    index = np.empty((rows, n, k), dtype=np.int64)
    present = np.empty((rows, n, k), dtype=bool)
    seen = np.empty((rows, n, p), dtype=bool)
    nearest_into(
        index, present, flat_state, visible.reshape(rows, n, p), pool.reshape(rows, p, STATE_DIM), 0, k,
        np.inf if radius is None else float(radius), agents, by_index, seen, shift,
    )  # fmt: skip
    return index.reshape(*lead, n, k), present.reshape(*lead, n, k)


def _agents_then_nearest_entities(
    state: np.ndarray, visible: np.ndarray, num_others: int, pool: np.ndarray, radius: float | None
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`select_others` with ``agent_slots="fixed"``: the agents-only fixed slots (no
    radius), then the nearest entities."""
    n = state.shape[-2]
    agent_index, agent_present = select_others(state, visible[..., :n], n - 1)
    k = num_others - (n - 1)
    if k == 0:
        return agent_index, agent_present
    nearest, present = _nearest_visible(state, visible[..., n:], k, pool[..., n:, :], radius, shift=n)
    return np.concatenate((agent_index, nearest), axis=-1), np.concatenate((agent_present, present), axis=-1)


@lru_cache(maxsize=64)
def _fixed_slot_index(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Flattened fixed slots ``[N * (N - 1)]`` and their positions in a flattened ``[N, N]``."""
    slots = fixed_slots(n).ravel()
    flat = np.repeat(np.arange(n), n - 1) * n + slots
    slots.flags.writeable = False
    flat.flags.writeable = False
    return slots, flat


class ObservationScratch:
    """Reusable work arrays for :func:`write_observations` (one per caller).

    Passing one saves the allocations of a call; results are identical with or without.
    Arrays are kept with at least ``capacity`` rows on their first (env) axis and handed
    out as leading views, so calls with varying batch sizes reuse them too.
    """

    def __init__(self, capacity: int = 0) -> None:
        self.capacity = capacity
        self._arrays: dict[str, np.ndarray] = {}

    def get(self, name: str, shape: tuple[int, ...], dtype: type = np.float64) -> np.ndarray:
        array = self._arrays.get(name)
        if (
            array is None
            or array.dtype != dtype
            or array.shape[1:] != shape[1:]
            or len(shape) == 0
            or array.shape[0] < shape[0]
        ):
            rows = max(shape[0], self.capacity) if shape else 0
            array = np.empty((rows, *shape[1:]) if shape else (), dtype=dtype)
            self._arrays[name] = array
        return array[: shape[0]] if shape else array


def uniform_into(rng: np.random.Generator, half_width: float, out: np.ndarray) -> np.ndarray:
    """Fill ``out`` with ``U(-half_width, half_width)`` draws, value for value what
    ``rng.uniform(-half_width, half_width, out.shape)`` returns (same stream, no allocation)."""
    rng.random(out=out)
    out *= half_width - -half_width  # uniform computes low + (high - low) * u
    out -= half_width
    return out


def noise_shapes(state_shape: tuple[int, ...], layout: ObservationLayout) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Shapes of the own noise ``[E, N, 5]`` and the others noise ``[E, N * K, 5]`` (the
    ``[E, N, K, 5]`` draw, flattened) that observing ``state[E, N, 5]`` takes."""
    lead = state_shape[:-1]
    return (*lead, STATE_DIM), (*lead[:-1], lead[-1] * layout.num_others, STATE_DIM)


def draw_observation_noise(
    rng: np.random.Generator, own_noise: float, others_noise: float, own_out: np.ndarray, others_out: np.ndarray
) -> None:
    """Draw the observation noise of one :func:`write_observations` call into ``own_out``
    and ``others_out`` (shapes from :func:`noise_shapes`), in its order: own, then others."""
    uniform_into(rng, own_noise, own_out)
    if others_out.size:
        uniform_into(rng, others_noise, others_out)


def write_observations(
    out: np.ndarray,
    state: np.ndarray,
    goals: np.ndarray,
    visible: np.ndarray,
    layout: ObservationLayout,
    own_noise: float,
    others_noise: float,
    rng: np.random.Generator,
    *,
    scratch: ObservationScratch | None = None,
    pool: np.ndarray | None = None,
    radius: float | None = None,
    agent_slots: str = "shared",
) -> None:
    """Fill ``out[E, N, layout.size]`` from the true ``state[E, N, 5]`` and ``goals[E, N, 2]``
    (and, with ``pool [E, P, 5]``, the other road users; see :func:`assemble_observations`).

    Draws, in this order, own noise ``[E, N, 5]`` then others noise ``[E, N, K, 5]`` from
    ``rng`` (the order is part of the parity contract between hosts). ``scratch`` (optional)
    keeps the work arrays between calls. The same as :func:`draw_observation_noise`
    followed by :func:`assemble_observations`.
    """
    scratch = scratch if scratch is not None else ObservationScratch()
    own_shape, others_shape = noise_shapes(state.shape, layout)
    own = scratch.get("own_noise", own_shape)
    others = scratch.get("others_noise", others_shape)
    draw_observation_noise(rng, own_noise, others_noise, own, others)
    assemble_observations(
        out, state, goals, visible, layout, own, others, scratch=scratch, pool=pool, radius=radius,
        agent_slots=agent_slots,
    )  # fmt: skip


def assemble_observations(
    out: np.ndarray,
    state: np.ndarray,
    goals: np.ndarray,
    visible: np.ndarray,
    layout: ObservationLayout,
    own_noise: np.ndarray,
    others_noise: np.ndarray,
    *,
    scratch: ObservationScratch | None = None,
    pool: np.ndarray | None = None,
    radius: float | None = None,
    agent_slots: str = "shared",
) -> None:
    """:func:`write_observations` with the noise already drawn (no random draws);
    ``own_noise`` is overwritten (it becomes the noisy own state).

    ``pool`` (``[E, P, 5]``, optional) is the set of observable road users, the agents
    followed by the entities; ``visible`` is then ``[E, N, P]``. ``radius`` (optional)
    hides the others farther than it, and ``agent_slots`` says whether the other agents
    keep fixed slots (see :func:`select_others`).

    The selection (:func:`select_others`) and the writing of every row are compiled loops
    (:mod:`simcore.observation_kernels`); ``scratch`` is not needed by them and is accepted
    for the callers that pass one to :func:`write_observations`.
    """
    n, k = state.shape[-2], layout.num_others
    empty_others = False  # every slot empty, +0.0: nobody sees anybody (a solo world)
    if k and pool is None and k == n - 1 and radius is None:  # fixed slots
        slots, flat = _fixed_slot_index(n)
        present = visible.reshape(*state.shape[:-2], n * n)[..., flat].reshape(*state.shape[:-1], k)
        index = np.broadcast_to(slots.reshape(n, k), (*state.shape[:-1], k))
    else:
        empty_others = k > 0 and not visible.any()
        if k and not empty_others:
            index, present = select_others(state, visible, k, pool, radius, agent_slots)
        else:
            index, present = np.zeros((*state.shape[:-1], k), np.int64), np.zeros((*state.shape[:-1], k), bool)
    observations_into(
        _env_rows(out), _env_rows(state), _env_rows(goals), _env_rows(own_noise), _env_rows(pool if pool is not None
        else state), _env_rows(index), _env_rows(present), _env_rows(others_noise), empty_others,
    )  # fmt: skip


def _env_rows(array: np.ndarray) -> np.ndarray:
    """``array [..., A, B]`` as ``[R, A, B]`` (one leading axis), a view of it (so writes reach it)."""
    if array.ndim == 3:
        return array
    rows = array.reshape(-1, *array.shape[-2:])
    if not np.shares_memory(rows, array):
        raise ValueError(f"an array of shape {array.shape} and strides {array.strides} has no [R, A, B] view")
    return rows
