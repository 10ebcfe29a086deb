"""The scenario description every domain fills in, and what the batched env needs of it.

A :class:`Scenario` says who the agents are, how they move (kinematics and footprint),
where the course ends, which goals exist, the reward and noise constants, the episode
length, and how episodes start (:meth:`Scenario.sample_starts`). The batched env, the
PettingZoo and Gymnasium views and every host read nothing else, so a new domain is one
subclass.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from simcore.entities import EntityProvider
from simcore.geometry import ShapeConfig
from simcore.kinematics import KinematicsConfig
from simcore.rules import NoiseConfig, RewardConfig

SHARED_CONFIG_FIELDS = ("kinematics", "shape", "reward", "noise", "max_steps", "num_observed_others", "solo_goals")
"""Fields every domain config carries under the same name as the :class:`Scenario` field."""


def shared_fields(config: Any) -> dict[str, Any]:
    """The :data:`SHARED_CONFIG_FIELDS` of a domain config, as keyword arguments for a scenario."""
    return {name: getattr(config, name) for name in SHARED_CONFIG_FIELDS}


@dataclass(frozen=True)
class Scenario(ABC):
    """Static description of a multi-agent goal-reaching task.

    Attributes:
        name: short id, e.g. ``"R3"`` or ``"C2-fixed"``.
        agent_names: one name per agent, in index order.
        kinematics: motion model shared by all agents.
        shape: footprint shared by all agents.
        bounds: the course rectangle ``(xmin, xmax, ymin, ymax)``; leaving it is a collision.
        off_road: rectangles ``(xmin, xmax, ymin, ymax)`` inside the bounds that are not
            course (e.g. the road beyond a lane drop); touching one is a collision with the
            environment, as leaving the bounds is (none: the whole rectangle is course).
        off_road_arcs: the same for a curved course: annular sectors ``(cx, cy, r_min, r_max,
            angle_mid, half_span)`` that are not course (a lane drop on a curved road,
            :func:`simcore.geometry.overlaps_sectors`).
        course_arc: a curved course ``(cx, cy, r_min, r_max, angle_mid, half_span)``, an
            annular sector (:func:`simcore.geometry.outside_arc_course`) that replaces the
            bounds rectangle as the course (which then only frames it); None: the rectangle.
        goal_set: ``[G, 2]`` every goal position of the task.
        reward, noise: the paper's constants.
        max_steps: episode truncation length.
        num_observed_others: K of the others part (None: every other agent, N - 1).
        solo_goals: in solo mode, ``"own"`` keeps each agent's own goal distribution,
            ``"goal_set"`` draws each agent's goal uniformly from ``goal_set``.
        observation_radius: others (agents or entities) farther than this from an agent
            are absent from its others part (None: no limit).
        agent_slots: with entities, ``"shared"``: the K nearest of agents and entities
            alike; ``"fixed"``: the other agents keep their own slots (not limited by the
            radius), the entities fill the rest, nearest first (:mod:`simcore.observation`).
    """

    name: str
    agent_names: tuple[str, ...]
    kinematics: KinematicsConfig
    shape: ShapeConfig
    bounds: tuple[float, float, float, float]
    goal_set: np.ndarray = field(repr=False)
    reward: RewardConfig = field(default_factory=RewardConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    max_steps: int = 200
    num_observed_others: int | None = None
    solo_goals: str = "goal_set"
    observation_radius: float | None = None
    agent_slots: str = "shared"
    off_road: tuple[tuple[float, float, float, float], ...] = ()
    course_arc: tuple[float, float, float, float, float, float] | None = None
    off_road_arcs: tuple[tuple[float, float, float, float, float, float], ...] = ()

    @property
    def num_agents(self) -> int:
        return len(self.agent_names)

    @property
    def variable_agents(self) -> bool:
        """Whether some episodes leave agent slots empty (:meth:`sample_episodes` gives a presence mask)."""
        return False

    def make_entities(self) -> EntityProvider | None:
        """A fresh provider of the other road users this scenario brings (e.g. background
        traffic), used by a world built without an explicit one; None: none."""
        return None

    @abstractmethod
    def sample_starts(self, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Draw ``count`` episode starts: states ``[count, N, 5]`` and goals ``[count, N, 2]``."""

    def sample(self, rng: np.random.Generator, count: int, solo: bool) -> tuple[np.ndarray, np.ndarray]:
        """Episode starts for the multi-agent task or, with ``solo``, the single-agent stage.

        Draw order (part of the parity contract): :meth:`sample_starts`, then, in solo mode
        with ``solo_goals="goal_set"``, one integer per agent choosing its goal.
        """
        state, goals = self.sample_starts(rng, count)
        if solo and self.solo_goals == "goal_set":
            choice = rng.integers(len(self.goal_set), size=(count, self.num_agents))
            goals = self.goal_set[choice]
        return state, goals

    def sample_episodes(
        self, rng: np.random.Generator, count: int, solo: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """:meth:`sample` and which agent slots hold an agent, ``[count, N]`` bool (None: all,
        the case of every scenario without :attr:`variable_agents`); what the batched env calls."""
        state, goals = self.sample(rng, count, solo)
        return state, goals, None
