"""The paper's reward, conflict and success rules, batched.

Per agent and step, first match wins (paper, Section IV; everything times ``scale``):

=============================  ==============================================
case                           reward
=============================  ==============================================
collision with the course      ``-collision_penalty``            (agent breaks)
collision with another agent   ``-conflict_penalty`` (multi-agent only; both break)
``d(s, g) < goal_radius``      ``+goal_reward``                  (agent reached)
otherwise                      ``-d / distance_divisor`` (``distance_sign="negative"``)
                               or ``+d / distance_divisor`` as printed
                               (``distance_sign="paper_literal"``),
                               minus ``action_cost * |u|^2`` (beyond the paper;
                               0 by default)
=============================  ==============================================

``u`` is the agent's clipped action command of the step (both controls, before the
action noise). An ``action_cost`` above 0 asks a policy to command no more than it needs,
e.g. a car at top speed to cruise at an acceleration command near 0 rather than near 1 (the
speed clip hides every command from 0 to 1 there). Tried for training in traffic
(docs/traffic.md, "Why training in traffic stalls"): it did not help there.

The printed paper rewards distance (``+d/1000``), which would pay an agent for staying
away; we read that as a sign typo, so ``negative`` is the default and the literal
reading stays selectable. A broken or reached agent is frozen and leaves the world: it is
no longer an obstacle, it gets no further reward, and its later steps are masked out.
An episode succeeds when every agent reached its goal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simcore.config import bounded, choice


@dataclass(frozen=True)
class RewardConfig:
    """Reward constants (paper defaults)."""

    scale: float = bounded(3.0, 0.0, None, lo_open=True, doc="multiplies every reward")
    goal_radius: float = bounded(0.4, 0.0, None, lo_open=True, doc="reached when d < goal_radius")
    goal_reward: float = bounded(1.0, 0.0, None, doc="reward on reaching the goal")
    collision_penalty: float = bounded(1.0, 0.0, None, doc="penalty for hitting the course")
    conflict_penalty: float = bounded(1.0, 0.0, None, doc="penalty C for hitting another agent")
    distance_divisor: float = bounded(1000.0, 0.0, None, lo_open=True, doc="distance term is d / divisor")
    action_cost: float = bounded(
        0.0, 0.0, None, doc="per-step cost times the squared action command |u|^2 (beyond the paper; 0: off)"
    )
    distance_sign: str = choice(
        "negative", ("negative", "paper_literal"), doc="sign of the distance term: -d or the printed +d"
    )


@dataclass(frozen=True)
class NoiseConfig:
    """Uniform noise half-widths (paper defaults)."""

    action: float = bounded(0.1, 0.0, None, doc="action noise U(-a, a) on both controls")
    own_observation: float = bounded(0.01, 0.0, None, doc="own-state observation noise")
    others_observation: float = bounded(0.1, 0.0, None, doc="others' observation noise")


def step_rewards(
    distance: np.ndarray,
    hit_course: np.ndarray,
    hit_agent: np.ndarray,
    active: np.ndarray,
    config: RewardConfig,
    commands: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rewards, newly reached and newly broken masks for agents active this step.

    Args:
        distance: distance to goal after the move.
        hit_course: collided with the course bounds.
        hit_agent: collided with another active agent (all False in solo mode).
        active: agents that moved this step; the others get reward 0 and no events.
        commands: the clipped action commands ``[..., 2]`` of the step; needed (and read) only
            with ``config.action_cost > 0``.
    """
    broke_course = hit_course & active
    free = active & ~hit_course  # active and clear of the course
    broke_agent = hit_agent & free
    reached = distance < config.goal_radius
    reached &= free
    reached &= ~hit_agent
    sign = -1.0 if config.distance_sign == "negative" else 1.0
    reward = np.multiply(distance, sign)
    reward /= config.distance_divisor
    if config.action_cost > 0.0:
        if commands is None:
            raise ValueError("step_rewards needs the action commands when RewardConfig.action_cost > 0")
        reward -= config.action_cost * np.einsum("...i,...i->...", commands, commands)
    np.copyto(reward, 0.0, where=~active)
    np.copyto(reward, config.goal_reward, where=reached)
    np.copyto(reward, -config.conflict_penalty, where=broke_agent)
    np.copyto(reward, -config.collision_penalty, where=broke_course)
    reward *= config.scale
    return reward, reached, broke_course | broke_agent
