"""Other road users in the core world: the entity batch and the providers that fill it.

An *entity* is a road user that is not a learned agent: a SUMO traffic vehicle, a
highway-env ``IDMVehicle`` a user put on the road, a scripted obstacle, later a batched
traffic model. The learned agents are simply the road users with actions; everything that
involves the others (the agent-versus-entity collision test, seeing them among the K
nearest others, the reward) is done once, by the batched world step
(:class:`~simcore.batched_env.BatchedMultiAgentEnv`), whatever host supplies them.

:class:`EntityBatch` holds, per env, a fixed number (``capacity``) of entity slots as
preallocated arrays, so the world step stays batched with no per-entity Python loop:

==============  ============  ====================================================
array           shape         meaning (paper units and frame)
==============  ============  ====================================================
``state``       ``[E, M, 5]`` centre x, y, speed v, w (0 unless the model has one),
                              heading, the agents' state columns
``half_length`` ``[E, M]``    half the footprint's length along the heading
``half_width``  ``[E, M]``    half its width
``mask``        ``[E, M]``    True for the slots that hold an entity this step
==============  ============  ====================================================

Every entity's footprint is an oriented box. Unmasked slots are ignored (their values
may be anything finite).

:class:`EntityProvider` is what supplies them. The world calls it at fixed points, so
its random draws never mix with the world's (a provider that needs random numbers owns
a generator, seeded through :meth:`EntityProvider.seed`):

* ``seed(seed)`` from ``world.reset(seed=...)``, before anything else;
* ``reset(starts, goals, rows, out)`` when episodes begin in the env rows ``rows``
  (after the agents' starts are drawn, before they are observed): fill ``out`` (one row
  per entry of ``rows``, cleared beforehand) with the entities those episodes start with;
* ``step(state, moving, out)`` every step, after the learned agents moved and before
  collisions, rewards and observations: advance the entities (the agents' new states
  ``state [E, N, 5]`` are there to react to; ``moving [E, N]`` says which agents are still
  in the world) and write them into ``out`` (all E rows, not cleared: update in place or
  call :meth:`EntityBatch.clear`).

The world validates what a provider wrote (finite values in the masked slots, positive
sizes) and raises :class:`EntityError` naming the array and index; writing more entities
than the capacity through :meth:`EntityBatch.write` raises too.

Providers here: :class:`NoEntities` (today's empty scenes) and
:class:`ConstantVelocityEntities` (scripted straight-line movers, for tests and toy
scenes). The SUMO bridge (:mod:`sumo_scenarios.env`) and the highway-env host
(:mod:`lanechange.highway_host`) have their own.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numba
import numpy as np

from simcore.kinematics import HEADING, STATE_DIM, V, X, Y


class EntityError(ValueError):
    """An entity batch or provider broke its contract (shape, values or capacity)."""


class EntityBatch:
    """Fixed-capacity entity slots of ``num_envs`` envs (see the module docstring)."""

    ARRAYS = ("state", "half_length", "half_width", "mask")

    def __init__(self, num_envs: int, capacity: int) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer)) or capacity < 0:
            raise EntityError(f"entity capacity must be an integer >= 0, got {capacity!r}")
        self.state = np.zeros((num_envs, int(capacity), STATE_DIM))
        self.half_length = np.ones((num_envs, int(capacity)))  # empty slots keep a positive size
        self.half_width = np.ones((num_envs, int(capacity)))
        self.mask = np.zeros((num_envs, int(capacity)), dtype=bool)

    @classmethod
    def _of(cls, state: np.ndarray, half_length: np.ndarray, half_width: np.ndarray, mask: np.ndarray) -> EntityBatch:
        batch = cls.__new__(cls)
        batch.state, batch.half_length, batch.half_width, batch.mask = state, half_length, half_width, mask
        return batch

    @property
    def num_envs(self) -> int:
        return int(self.mask.shape[0])

    @property
    def capacity(self) -> int:
        return int(self.mask.shape[1])

    def rows(self, index: slice) -> EntityBatch:
        """A batch viewing the env rows ``index`` (a slice: writes go to this batch)."""
        return EntityBatch._of(self.state[index], self.half_length[index], self.half_width[index], self.mask[index])

    def assign_rows(self, rows: np.ndarray, source: EntityBatch) -> None:
        """Set env rows ``rows`` to the rows of ``source`` (one per entry of ``rows``)."""
        for name in self.ARRAYS:
            getattr(self, name)[rows] = getattr(source, name)

    def clear(self, rows: np.ndarray | slice | None = None) -> None:
        """Empty every slot of ``rows`` (all envs if None)."""
        index = slice(None) if rows is None else rows
        self.mask[index] = False

    def write(
        self,
        env: int,
        state: np.ndarray,
        half_length: float | np.ndarray,
        half_width: float | np.ndarray,
    ) -> None:
        """Set env ``env``'s entities to ``state [K, 5]`` with sizes (scalars or ``[K]``):
        they fill the first K slots, the rest are emptied. K above the capacity or a wrong
        shape raises :class:`EntityError`; the values are checked by :meth:`check` (which
        the world calls after every provider call)."""
        state = np.asarray(state, dtype=np.float64)
        if state.ndim != 2 or state.shape[1] != STATE_DIM:
            raise EntityError(f"entity state must have shape (count, {STATE_DIM}), got {state.shape}")
        count = state.shape[0]
        if count > self.capacity:
            raise EntityError(
                f"{count} entities in env {env} exceed the entity capacity {self.capacity}; "
                f"raise the capacity (e.g. entity_capacity=...) of the env or host"
            )
        lengths = np.asarray(half_length, dtype=np.float64)
        widths = np.asarray(half_width, dtype=np.float64)
        for name, sizes in (("half_length", lengths), ("half_width", widths)):
            if sizes.ndim and sizes.shape != (count,):
                raise EntityError(f"entity {name} must be a scalar or have shape ({count},), got {sizes.shape}")
        self.state[env, :count] = state
        self.half_length[env, :count] = lengths
        self.half_width[env, :count] = widths
        self.mask[env, :count] = True
        self.mask[env, count:] = False

    def check(self) -> None:
        """Raise :class:`EntityError` unless the arrays keep their shapes and every masked
        slot holds finite values and positive sizes (the world calls this after each
        provider call)."""
        if self.capacity == 0:
            return
        hl, hw = self.half_length, self.half_width
        expected = self.mask.shape
        for name, array, shape in (("state", self.state, (*expected, STATE_DIM)), ("half_length", hl, expected),
                                   ("half_width", hw, expected)):  # fmt: skip
            if array.shape != shape:
                raise EntityError(f"entity array {name!r} must keep its shape {shape}, got {array.shape}")
        m = self.mask
        if _masked_slots_valid(self.state, hl, hw, m):  # one compiled pass, stopping at the first bad slot
            return
        _check_values("entities", self.state[m], hl[m], hw[m], where=np.argwhere(m))

    def copy_state(self) -> dict[str, np.ndarray]:
        """Copies of the arrays (for checkpoints)."""
        return {k: getattr(self, k).copy() for k in self.ARRAYS}

    def load_state(self, arrays: dict[str, Any]) -> None:
        for key, value in arrays.items():
            current = getattr(self, key)
            value = np.asarray(value)
            if value.shape != current.shape:
                raise EntityError(f"saved entity array {key!r} has shape {value.shape}, the env has {current.shape}")
            current[...] = value


@numba.njit(cache=True)
def _masked_slots_valid(state: np.ndarray, half_length: np.ndarray, half_width: np.ndarray, mask: np.ndarray) -> bool:
    """Whether every masked slot holds finite values and positive sizes (:meth:`EntityBatch.check`)."""
    for e in range(mask.shape[0]):
        for j in range(mask.shape[1]):
            if not mask[e, j]:
                continue
            if not (half_length[e, j] > 0.0 and half_width[e, j] > 0.0 and np.isfinite(half_length[e, j])
                    and np.isfinite(half_width[e, j])):  # fmt: skip
                return False
            for c in range(state.shape[2]):
                if not np.isfinite(state[e, j, c]):
                    return False
    return True


def _check_values(
    what: str, state: np.ndarray, half_length: np.ndarray, half_width: np.ndarray, where: np.ndarray
) -> None:
    """The first non-finite value or non-positive size among the masked slots ``where``."""

    def position(i: int) -> str:
        return f"slot {tuple(int(v) for v in where[i])}"

    for name, values in (("state", state), ("half_length", half_length), ("half_width", half_width)):
        bad = ~np.isfinite(values)
        if bad.any():
            i = int(np.argwhere(bad)[0][0])
            raise EntityError(f"{what}: {name} must be finite; got {values[i]} at {position(i)}")
    for name, values in (("half_length", half_length), ("half_width", half_width)):
        bad = values <= 0.0
        if bad.any():
            i = int(np.argwhere(bad)[0][0])
            raise EntityError(f"{what}: {name} must be > 0; got {values[i]} at {position(i)}")


class EntityProvider(ABC):
    """Supplies the entities of every env of a world (see the module docstring).

    ``capacity`` is the number of entity slots per env the world allocates, and
    ``observed`` whether the learned agents see entities among their K nearest others
    (collisions with them count either way).
    """

    capacity: int = 0
    observed: bool = True

    def seed(self, seed: int | None) -> None:  # noqa: B027 - optional hook, no-op by default
        """Re-seed the provider's own random draws (called by ``world.reset(seed=...)``)."""

    @abstractmethod
    def reset(self, starts: np.ndarray, goals: np.ndarray, rows: np.ndarray, out: EntityBatch) -> None:
        """Episodes begin in env ``rows`` with agent states ``starts [R, N, 5]`` and goals
        ``goals [R, N, 2]``: fill ``out`` (R rows, cleared) with their first entities."""

    @abstractmethod
    def step(self, state: np.ndarray, moving: np.ndarray, out: EntityBatch) -> None:
        """The agents moved to ``state [E, N, 5]`` (``moving [E, N]``): advance the
        entities and write them into ``out`` (E rows)."""


class NoEntities(EntityProvider):
    """No other road users: the scenes of the paper.

    ``capacity`` > 0 keeps that many slots, always empty and observed, so a world without
    road users has the observation layout (K up to N - 1 + capacity) of one with them: the
    solo stage of a scenario with traffic trains the policy that will see the traffic
    (:class:`~simcore.batched_env.BatchedMultiAgentEnv` gives it only the K - (N - 1) slots that the
    layout needs beyond the other agents).
    """

    def __init__(self, capacity: int = 0) -> None:
        self.capacity = capacity

    def reset(self, starts: np.ndarray, goals: np.ndarray, rows: np.ndarray, out: EntityBatch) -> None:
        return None

    def step(self, state: np.ndarray, moving: np.ndarray, out: EntityBatch) -> None:
        return None


class ConstantVelocityEntities(EntityProvider):
    """Scripted entities that drive straight at constant speed: every episode starts
    them at ``initial [M, 5]`` (x, y, v, w, heading; ``w`` ignored) and each step moves
    each one ``v * dt`` along its heading. No random draws.

    Args:
        initial: ``[M, 5]`` start states (the same in every env).
        half_length, half_width: footprint (scalars or ``[M]``).
        dt: the world's time step.
        capacity: slots per env (default M).
        observed: whether agents see them.
    """

    def __init__(
        self,
        initial: np.ndarray,
        half_length: float | np.ndarray,
        half_width: float | np.ndarray,
        dt: float,
        *,
        capacity: int | None = None,
        observed: bool = True,
    ) -> None:
        self.initial = np.array(initial, dtype=np.float64, ndmin=2)
        count = self.initial.shape[0]
        self.capacity = count if capacity is None else capacity
        self.observed = observed
        probe = EntityBatch(1, self.capacity)
        probe.write(0, self.initial, half_length, half_width)  # shapes and capacity
        probe.check()  # values
        self._half_length = probe.half_length[0, :count].copy()
        self._half_width = probe.half_width[0, :count].copy()
        self.dt = float(dt)
        self.count = count

    def reset(self, starts: np.ndarray, goals: np.ndarray, rows: np.ndarray, out: EntityBatch) -> None:
        m = self.count
        out.state[:, :m] = self.initial
        out.half_length[:, :m] = self._half_length
        out.half_width[:, :m] = self._half_width
        out.mask[:, :m] = True

    def step(self, state: np.ndarray, moving: np.ndarray, out: EntityBatch) -> None:
        s = out.state[:, : self.count]
        step = s[..., V] * self.dt
        s[..., X] += step * np.cos(s[..., HEADING])
        s[..., Y] += step * np.sin(s[..., HEADING])
