"""Several tasks in one batch: a scenario whose every episode is one of its components.

:class:`MixtureScenario` holds component scenarios with up to N agents each (say the
2-car C2-fixed, the 3-car C3 and the 4-car C4) and is itself an N-agent scenario: each
episode draws one component (by ``weights``), whose agents fill the first slots in their
own order; the slots it leaves are *absent* for that episode
(:attr:`~simcore.scenario.Scenario.variable_agents`, see :mod:`simcore.batched_env`: never
active, never seen, success when every present agent reaches its goal). One batched env
then trains one agent-count-agnostic model on every count at once, with no Python loop over
episodes or agents (the loop is over the few components).

The components must agree on everything the world applies to all slots alike: kinematics,
footprint, course bounds, reward and noise constants, episode length, the solo goal rule,
the observation radius and the slot rule. Each episode is drawn by its component's own
:meth:`~simcore.scenario.Scenario.sample`, solo rules included (the solo stage's goal
draw, R2's ``solo_min_goal_distance``), so it is exactly an episode of that task. The
components' goals together are the mixture's goal set (first appearance order).
Background traffic inside a mixture is not supported (a named error).

Absent slots are parked outside the course, ``PARK_GAP`` left of it on its lower edge, at
rest, with their goal on themselves; nothing reads them but their own (masked) observation.

Draw order (the parity contract): the component of every episode ``[count]``, then, per
component in order, its :meth:`~simcore.scenario.Scenario.sample` for its episodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from simcore.kinematics import STATE_DIM, X, Y
from simcore.scenario import Scenario

PARK_GAP = 10.0
"""How far left of the course an absent slot is parked."""
MATCHED_FIELDS = ("kinematics", "shape", "bounds", "off_road", "course_arc", "off_road_arcs", "reward", "noise",
                  "max_steps", "solo_goals", "observation_radius", "agent_slots")
"""What every component of a mixture must share."""


def _check_components(components: Sequence[Scenario], weights: Sequence[float] | None) -> np.ndarray:
    if len(components) < 1 or not all(isinstance(c, Scenario) for c in components):
        raise ValueError("MixtureScenario.components must be one or more Scenario objects")
    for component in components:
        if component.variable_agents:
            raise ValueError(f"MixtureScenario.components: {component.name!r} is itself a mixture; flatten it")
        if component.make_entities() is not None:
            raise ValueError(f"MixtureScenario.components: {component.name!r} brings road users (traffic); "
                             "a mixture supports components without traffic only")
    first = components[0]
    for other in components[1:]:
        for name in MATCHED_FIELDS:
            if getattr(other, name) != getattr(first, name):
                raise ValueError(
                    f"MixtureScenario.components must share '{name}': {first.name!r} has {getattr(first, name)!r}, "
                    f"{other.name!r} has {getattr(other, name)!r}"
                )
    w = np.full(len(components), 1.0) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != (len(components),) or not np.isfinite(w).all() or (w < 0).any() or w.sum() <= 0:
        raise ValueError(f"MixtureScenario.weights must be {len(components)} finite numbers >= 0 with a positive "
                         f"sum (one per component), got {weights!r}")
    probabilities: np.ndarray = w / w.sum()
    return probabilities


def mixture(name: str, components: Sequence[Scenario], weights: Sequence[float] | None = None,
            agent_names: Sequence[str] | None = None, num_observed_others: int | None = None) -> MixtureScenario:
    """A :class:`MixtureScenario` named ``name`` of ``components`` (drawn by ``weights``, default
    equal). ``agent_names``: one per slot (default ``agent0``, ``agent1``, ...; as many as the
    largest component has agents); ``num_observed_others``: K (default N - 1 of the mixture)."""
    probabilities = _check_components(components, weights)
    size = max(c.num_agents for c in components)
    names = tuple(agent_names) if agent_names is not None else tuple(f"agent{i}" for i in range(size))
    if len(names) != size or len(set(names)) != size:
        raise ValueError(f"MixtureScenario.agent_names must be {size} distinct names (the largest component's "
                         f"agent count), got {list(names)}")
    goals = np.concatenate([c.goal_set for c in components])
    unique_goals = goals[np.sort(np.unique(goals, axis=0, return_index=True)[1])]  # first appearance order
    first = components[0]
    return MixtureScenario(
        name=name, agent_names=names, kinematics=first.kinematics, shape=first.shape, bounds=first.bounds,
        off_road=first.off_road, course_arc=first.course_arc, off_road_arcs=first.off_road_arcs,
        goal_set=unique_goals, reward=first.reward, noise=first.noise, max_steps=first.max_steps,
        num_observed_others=num_observed_others, solo_goals=first.solo_goals,
        observation_radius=first.observation_radius, agent_slots=first.agent_slots,
        components=tuple(components), probabilities=probabilities,
    )


@dataclass(frozen=True)
class MixtureScenario(Scenario):
    """See the module docstring; build it with :func:`mixture` (which checks the components)."""

    components: tuple[Scenario, ...] = ()
    probabilities: np.ndarray = field(default_factory=lambda: np.ones(1), repr=False)

    def __post_init__(self) -> None:
        _check_components(self.components, list(self.probabilities))
        size = max(c.num_agents for c in self.components)
        if self.num_agents != size:
            raise ValueError(f"MixtureScenario.agent_names must be {size} names, got {list(self.agent_names)}")

    @property
    def variable_agents(self) -> bool:
        return any(c.num_agents < self.num_agents for c in self.components)

    @cached_property
    def park(self) -> np.ndarray:
        """``[STATE_DIM]`` the state of an absent slot: at rest, ``PARK_GAP`` left of the course."""
        state = np.zeros(STATE_DIM)
        state[X] = self.bounds[0] - PARK_GAP
        state[Y] = self.bounds[2]
        state.flags.writeable = False
        return state

    def _draw(self, rng: np.random.Generator, count: int, solo: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(state [count, N, 5], goals [count, N, 2], present [count, N])``."""
        which = rng.choice(len(self.components), size=count, p=self.probabilities)
        n = self.num_agents
        state = np.broadcast_to(self.park, (count, n, STATE_DIM)).copy()
        goals = np.ascontiguousarray(state[..., :2])
        present = np.zeros((count, n), dtype=bool)
        for k, component in enumerate(self.components):
            rows = np.flatnonzero(which == k)
            if not len(rows):
                continue
            size = component.num_agents
            state[rows, :size], goals[rows, :size] = component.sample(rng, len(rows), solo)
            present[rows, :size] = True
        return state, goals, present

    def sample_starts(self, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Starts and goals of the multi-agent task without the presence mask (absent slots parked)."""
        state, goals, _ = self._draw(rng, count, solo=False)
        return state, goals

    def sample_episodes(
        self, rng: np.random.Generator, count: int, solo: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Starts, goals and presence; the draw order is the module docstring's."""
        return self._draw(rng, count, solo)

    def sample(self, rng: np.random.Generator, count: int, solo: bool) -> tuple[np.ndarray, np.ndarray]:
        state, goals, _ = self._draw(rng, count, solo)
        return state, goals
