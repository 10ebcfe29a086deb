"""R2, R3 and R4 multi-robot navigation: the config and the scenario (starts, goals, course).

The paper fixes three goals (top, left, right) and three start regions (left robot goes
right, right robot goes left, bottom robot goes up; R2 has no bottom robot), unicycle
kinematics and walls around the course. R4 (not in the paper) adds a fourth robot, ``top``,
that starts at the top and goes down to a fourth goal at the bottom, so all four robots
cross the centre (each robot's goal is opposite its start; R4's goal set is the four goals
top, left, right, bottom; R2's and R3's stay the paper's three). What the paper leaves open
is decided here and is config (every field of :class:`RobotNavConfig`):

* the course is the square ``[-half_size, half_size]^2`` (default 2, so 4 x 4 paper units);
  touching a wall is a collision with the environment;
* robots are discs of radius 0.15; goals sit ``goal_offset`` (1.6) from the centre on the
  top, left and right axes (R4: and the bottom axis);
* start regions are boxes ``start_depth`` deep (from ``start_inset`` off the wall inward)
  and ``2 * start_spread`` wide, centred on the left, right and bottom axes (R4: and the top);
* a robot starts at rest (v = w = 0) heading towards the course centre, plus uniform
  noise of ``start_heading_noise`` radians;
* dt = 0.1 and episodes are truncated after ``max_steps`` = 150 steps (15 time units;
  a straight crossing at full speed takes about 3.5);
* a robot that reaches its goal or collides is frozen and leaves the world;
* the solo stage (IATRPO's stage 1, ``solo_goals = "goal_set"``) draws each robot's goal
  from all three goals, as the paper's stage 1 learns "a policy that is capable of
  achieving multiple goals" with ``g ~ G`` and says nothing more. So a robot can draw the
  goal beside its own start: with the defaults about 15 % of solo starts (14.9 % of
  100 000 R2 draws) lie within ``goal_radius`` of the drawn goal, and the episode ends at
  the first step with the goal reward. That stays the default (stage 1 of every committed
  IATRPO run trained on it). ``solo_min_goal_distance`` > 0 (opt-in) draws only goals at
  least that far from the start, uniformly among them; it has no effect on the
  multi-agent task or on ``solo_goals = "own"`` (each robot's own goal, across the course).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from simcore.config import ConfigError, bounded, choice, nested
from simcore.geometry import ShapeConfig
from simcore.kinematics import HEADING, STATE_DIM, KinematicsConfig, X, Y
from simcore.rules import NoiseConfig, RewardConfig
from simcore.scenario import Scenario, shared_fields

VARIANT_AGENTS = {"R2": ("left", "right"), "R3": ("left", "right", "bottom"), "R4": ("left", "right", "bottom", "top")}
MIXTURES: dict[str, tuple[str, ...]] = {"R-mix": ("R2", "R3", "R4")}
"""Mixture variants (:mod:`simcore.mixture`): every episode one of these tasks, its robots in
the first of :data:`MIXTURE_AGENTS`' slots (2, 3 or 4 robots on the same course)."""
MIXTURE_AGENTS = ("robot0", "robot1", "robot2", "robot3")
AGENT_COLOURS = {"left": "tab:orange", "right": "tab:blue", "bottom": "tab:gray", "top": "tab:green",
                 "robot0": "tab:orange", "robot1": "tab:blue", "robot2": "tab:gray", "robot3": "tab:green"}
# start placement per role: (depth -> x, across -> x, depth -> y, across -> y, base heading);
# the left robot starts on the left facing +x, the right one on the right facing -x, the
# bottom one at the bottom facing +y, the top one at the top facing -y
START_ROLES = {
    "left": (1.0, 0.0, 0.0, 1.0, 0.0),
    "right": (-1.0, 0.0, 0.0, 1.0, np.pi),
    "bottom": (0.0, 1.0, 1.0, 0.0, 0.5 * np.pi),
    "top": (0.0, 1.0, -1.0, 0.0, -0.5 * np.pi),
}
GOAL_OF_ROLE = {"left": "right", "right": "left", "bottom": "top", "top": "bottom"}
"""Each robot's goal: the one opposite its start."""


@dataclass(frozen=True)
class RobotNavConfig:
    """Every knob of the robot navigation course (paper units)."""

    variant: str = choice("R3", tuple(VARIANT_AGENTS), doc="R2 (left, right), R3 (+ bottom) or R4 (+ bottom, top)")
    half_size: float = bounded(2.0, 0.5, None, doc="course is [-half_size, half_size]^2")
    goal_offset: float = bounded(1.6, 0.0, None, lo_open=True, doc="goal distance from the centre")
    start_inset: float = bounded(0.25, 0.0, None, doc="start box distance from the wall")
    start_depth: float = bounded(0.5, 0.0, None, doc="start box depth (towards the centre)")
    start_spread: float = bounded(0.8, 0.0, None, doc="start box half-width (across)")
    start_heading_noise: float = bounded(0.785, 0.0, 3.1416, doc="uniform heading noise at start (rad)")
    max_steps: int = bounded(150, 1, None, doc="episode truncation length")
    num_observed_others: int | None = field(default=None, metadata={"doc": "K (None: N - 1)"})
    solo_goals: str = choice("goal_set", ("own", "goal_set"), doc="goal draw in the solo stage")
    solo_min_goal_distance: float = bounded(
        0.0, 0.0, None, doc="solo stage, goal_set draw: only goals at least this far from the start (0: any)"
    )
    # RUF009 below: nested() returns a dataclasses.field with a default_factory; ruff cannot see that
    kinematics: KinematicsConfig = nested(KinematicsConfig, doc="unicycle limits")  # noqa: RUF009
    shape: ShapeConfig = nested(ShapeConfig, doc="robot footprint (disc)")  # noqa: RUF009
    reward: RewardConfig = nested(RewardConfig, doc="paper reward constants")  # noqa: RUF009
    noise: NoiseConfig = nested(NoiseConfig, doc="paper noise constants")  # noqa: RUF009

    def __post_init__(self) -> None:
        if self.kinematics.model != "unicycle":
            raise ConfigError("config field 'RobotNavConfig.kinematics.model' must be 'unicycle' for robots")
        if self.start_inset + self.start_depth >= self.half_size:
            raise ConfigError(
                "config fields 'RobotNavConfig.start_inset' + 'start_depth' must be < 'half_size' "
                f"({self.start_inset} + {self.start_depth} >= {self.half_size})"
            )
        if self.goal_offset >= self.half_size:
            raise ConfigError(
                f"config field 'RobotNavConfig.goal_offset' = {self.goal_offset} must be < half_size = {self.half_size}"
            )
        reach = guaranteed_goal_distance(self)
        if self.solo_min_goal_distance > reach:
            raise ConfigError(
                f"config field 'RobotNavConfig.solo_min_goal_distance' = {self.solo_min_goal_distance} must be in "
                f"[0, {reach:.4g}]: beyond that some start has no goal that far"
            )
        radius = self.shape.radius
        if self.start_inset < radius or self.start_spread + radius >= self.half_size:
            raise ConfigError(
                "config fields 'RobotNavConfig.start_inset' must be >= shape.radius and 'start_spread' + shape.radius "
                f"< half_size so robots start inside the walls (got start_inset={self.start_inset}, "
                f"start_spread={self.start_spread}, radius={radius}, half_size={self.half_size})"
            )


GOAL_NAMES = ("top", "left", "right", "bottom")
"""The goals in goal-set order (R2 and R3 use the first three, R4 all four)."""


def goal_layout(config: RobotNavConfig) -> np.ndarray:
    """``[G, 2]`` the goals: top, left, right (G = 3), and for R4 bottom (G = 4)."""
    g = config.goal_offset
    goals = np.array([[0.0, g], [-g, 0.0], [g, 0.0], [0.0, -g]])
    return goals if config.variant == "R4" else goals[:3]


def start_boxes(config: RobotNavConfig) -> np.ndarray:
    """``[N, 2, 2]`` each robot's start region as ``[[x_min, y_min], [x_max, y_max]]``."""
    c = config
    depth = np.array([-c.half_size + c.start_inset, -c.half_size + c.start_inset + c.start_depth])
    across = np.array([-c.start_spread, c.start_spread])
    roles = np.array([START_ROLES[agent] for agent in VARIANT_AGENTS[c.variant]])  # [N, 5]
    d, a = np.meshgrid(depth, across)  # the four corners
    x = d.ravel()[None] * roles[:, :1] + a.ravel()[None] * roles[:, 1:2]
    y = d.ravel()[None] * roles[:, 2:3] + a.ravel()[None] * roles[:, 3:4]
    corners = np.stack([x, y], axis=-1)  # [N, 4, 2]
    return np.stack([corners.min(axis=1), corners.max(axis=1)], axis=1)


def guaranteed_goal_distance(config: RobotNavConfig) -> float:
    """The largest ``solo_min_goal_distance`` that leaves every possible start a goal: per
    robot, the distance from its start box to its farthest goal, the smallest of those."""
    boxes = start_boxes(config)[:, None]  # [N, 1, 2, 2]
    goals = goal_layout(config)[None]  # [1, 3, 2]
    gap = np.maximum(np.maximum(boxes[:, :, 0] - goals, goals - boxes[:, :, 1]), 0.0)  # [N, 3, 2]
    return float(np.linalg.norm(gap, axis=-1).max(axis=1).min())


@dataclass(frozen=True)
class RobotNavScenario(Scenario):
    """R2 / R3 / R4 as a :class:`~simcore.scenario.Scenario`."""

    config: RobotNavConfig = field(default_factory=RobotNavConfig)

    @classmethod
    def from_config(cls, config: RobotNavConfig) -> RobotNavScenario:
        h = config.half_size
        goal_set = goal_layout(config)
        return cls(
            name=config.variant,
            agent_names=VARIANT_AGENTS[config.variant],
            bounds=(-h, h, -h, h),
            goal_set=goal_set,
            config=config,
            **shared_fields(config),
        )

    def agent_goals(self) -> np.ndarray:
        """``[N, 2]`` each robot's fixed goal (left -> right goal, right -> left, bottom -> top, top -> bottom)."""
        return self._agent_goals.copy()

    @cached_property
    def _agent_goals(self) -> np.ndarray:
        by_name = dict(zip(GOAL_NAMES, self.goal_set, strict=False))
        goals = np.stack([by_name[GOAL_OF_ROLE[a]] for a in self.agent_names])
        goals.flags.writeable = False
        return goals

    @cached_property
    def _start_roles(self) -> np.ndarray:
        roles = np.array([START_ROLES[agent] for agent in self.agent_names])  # [N, 5]
        roles.flags.writeable = False
        return roles

    def sample_starts(self, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Draw order: depth ``[count, N]``, across ``[count, N]``, heading noise ``[count, N]``."""
        c = self.config
        n = self.num_agents
        # depth along the inward axis, offset across it
        depth = -c.half_size + c.start_inset + rng.uniform(0.0, c.start_depth, size=(count, n))
        across = rng.uniform(-c.start_spread, c.start_spread, size=(count, n))
        heading_noise = rng.uniform(-c.start_heading_noise, c.start_heading_noise, size=(count, n))
        # per role: x = depth * dx + across * ax, y = depth * dy + across * ay, base heading
        roles = self._start_roles
        state = np.zeros((count, n, STATE_DIM))
        state[..., X] = depth * roles[:, 0] + across * roles[:, 1]
        state[..., Y] = depth * roles[:, 2] + across * roles[:, 3]
        state[..., HEADING] = roles[:, 4] + heading_noise
        goals = np.broadcast_to(self._agent_goals, (count, n, 2)).copy()
        return state, goals

    def sample(self, rng: np.random.Generator, count: int, solo: bool) -> tuple[np.ndarray, np.ndarray]:
        """The core's draw, or, in the solo stage with ``solo_min_goal_distance`` > 0, starts
        (:meth:`sample_starts`) and then one integer per robot choosing uniformly among the
        goals at least that far from its start (the same number of draws)."""
        minimum = self.config.solo_min_goal_distance
        if not (solo and self.solo_goals == "goal_set" and minimum > 0.0):
            return super().sample(rng, count, solo)
        state, _ = self.sample_starts(rng, count)
        distance = np.linalg.norm(state[..., None, :2] - self.goal_set, axis=-1)  # [count, N, 3]
        allowed = distance >= minimum
        pick = rng.integers(allowed.sum(axis=-1))  # [count, N]; every start has one (validated)
        rank = np.cumsum(allowed, axis=-1) - 1
        choice = np.argmax(allowed & (rank == pick[..., None]), axis=-1)
        return state, self.goal_set[choice]
