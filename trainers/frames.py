"""Agent frames: a fixed reflection or rotation of one agent's observation and action (torch-free).

A model with ``agent_frames`` (one name per agent, :data:`FRAMES`) reads each agent's
observation in that agent's frame and maps its action back: agent ``i``'s network sees
``obs * sign + offset`` and its action mean is ``mean * action_sign``. With weights shared
by every agent (``share_agents``) and frames that map the agents' tasks onto each other
(C2-fixed: the top car mirrored about the line between the two goal lanes drives the bottom
car's task; R2: the right robot turned half a circle about the centre drives the left
robot's), the agents cannot tell their slots apart: a convention such as "the bottom car
goes first" cannot be represented, only rules that read the situation ("the car ahead goes
first", "keep right"). That is the symmetry other-play (Hu et al. 2020) builds on; here it
is built into the policy rather than sampled.

The transforms are exact sign flips and offsets of the layout's columns
(:mod:`simcore.observation`: own ``x, y, v, w, cos h, sin h``; goal ``gx, gy, gx - x,
gy - y``; each others slot ``dx, dy, v, w, cos h, sin h, present``; actions: acceleration
and angular acceleration / steering rate), so they commute with the Gaussian policy: a sign
flip of an action column and of its mean leaves the log-probability unchanged.

==============  ===================================  ==========================
frame           positions                            headings, w, action
==============  ===================================  ==========================
``identity``    unchanged                            unchanged
``mirror-y``    y -> 2 cy - y (about y = cy)         h -> -h, w -> -w, steer -> -steer
``mirror-x``    x -> 2 cx - x (about x = cx)         h -> pi - h, w -> -w, steer -> -steer
``rotate-180``  (x, y) -> 2 (cx, cy) - (x, y)        h -> h + pi; w, actions unchanged
==============  ===================================  ==========================

Written by hand: the transforms are a handful of column signs, no library's business.
"""

from __future__ import annotations

from dataclasses import dataclass

OWN_GOAL_DIM = 10  # simcore.observation's OWN_DIM + GOAL_DIM
SLOT_DIM = 7  # simcore.observation.OTHER_DIM
ACTION_DIM = 2

FRAMES = ("identity", "mirror-y", "mirror-x", "rotate-180")

# per frame: (x sign, y sign, cos sign, sin sign, w sign, action (acc, steer) signs)
_SIGNS: dict[str, tuple[float, float, float, float, float, tuple[float, float]]] = {
    "identity": (1.0, 1.0, 1.0, 1.0, 1.0, (1.0, 1.0)),
    "mirror-y": (1.0, -1.0, 1.0, -1.0, -1.0, (1.0, -1.0)),
    "mirror-x": (-1.0, 1.0, -1.0, 1.0, -1.0, (1.0, -1.0)),
    "rotate-180": (-1.0, -1.0, -1.0, -1.0, 1.0, (1.0, 1.0)),
}


@dataclass(frozen=True)
class FrameTransform:
    """One agent's frame as column signs and offsets: ``obs' = obs * obs_sign + obs_offset``,
    ``action' = action * action_sign`` (each its own inverse: applying it twice is the identity)."""

    obs_sign: tuple[float, ...]
    obs_offset: tuple[float, ...]
    action_sign: tuple[float, ...]


def check_frames(frames: tuple[str, ...], num_agents: int, where: str) -> None:
    """A named ``ValueError`` unless ``frames`` is empty or one known frame per agent."""
    if frames and len(frames) != num_agents:
        raise ValueError(f"{where} = {list(frames)} must name one frame per agent ({num_agents}), or be empty")
    for name in frames:
        if name not in FRAMES:
            raise ValueError(f"{where} holds {name!r}; choose each of {list(FRAMES)}")


def frame_transform(name: str, centre: tuple[float, float], obs_dim: int) -> FrameTransform:
    """The :class:`FrameTransform` of frame ``name`` about ``centre = (cx, cy)`` for observations
    of ``obs_dim`` columns (own, goal, then whole others slots)."""
    if name not in FRAMES:
        raise ValueError(f"frame {name!r}; choose one of {list(FRAMES)}")
    if obs_dim < OWN_GOAL_DIM or (obs_dim - OWN_GOAL_DIM) % SLOT_DIM:
        raise ValueError(f"obs_dim = {obs_dim} is not own + goal ({OWN_GOAL_DIM}) plus whole others slots ({SLOT_DIM})")
    sx, sy, sc, ss, sw, action = _SIGNS[name]
    cx, cy = centre
    ox, oy = (1.0 - sx) * cx, (1.0 - sy) * cy  # x' = sx x + (1 - sx) cx: 2 cx - x when flipped
    sign = [sx, sy, 1.0, sw, sc, ss,  # own: x, y, v, w, cos, sin
            sx, sy, sx, sy]  # goal: gx, gy, gx - x, gy - y
    offset = [ox, oy, 0.0, 0.0, 0.0, 0.0, ox, oy, 0.0, 0.0]
    for _ in range((obs_dim - OWN_GOAL_DIM) // SLOT_DIM):
        sign += [sx, sy, 1.0, sw, sc, ss, 1.0]  # dx, dy, v, w, cos, sin, present
        offset += [0.0] * SLOT_DIM
    return FrameTransform(tuple(sign), tuple(offset), action)


def is_identity(frames: tuple[str, ...]) -> bool:
    """Whether ``frames`` change nothing (empty, or every agent's frame the identity)."""
    return all(name == "identity" for name in frames)
