"""Batched kinematics kernels: the unicycle (robots) and the kinematic bicycle (cars).

State arrays have shape ``[..., 5]`` with the columns named by :data:`X`, :data:`Y`,
:data:`V`, :data:`W`, :data:`HEADING`. Controls have shape ``[..., 2]``: normalised
acceleration and normalised angular acceleration, each in ``[-1, 1]`` before noise.

One step of length ``dt``:

1. ``v <- clip(v + a * max_acceleration * dt, -v_max, v_max)`` and
   ``w <- clip(w + alpha * max_angular_acceleration * dt, -w_max, w_max)`` (the paper's
   bounds: v and w in [-1, 1]).
2. The pose moves along the exact arc of constant speed ``v`` and constant yaw rate ``r``
   for ``dt`` (zero-order hold): the chord is ``v dt sinc(r dt / 2)`` long and points at
   ``phi + r dt / 2``, where ``phi`` is the direction of travel. This is exact for
   piecewise-constant ``v, w`` (no Euler drift), smooth at ``r = 0``, and is why the tests
   can compare against closed-form lines and circles to 1e-12.

Unicycle: ``phi = heading`` and ``r = w``.

Kinematic bicycle (Kong et al. 2015, reference point at the centre of gravity): ``w`` is
a normalised steering command, the front-wheel angle is ``delta = w * max_steer``, the
slip angle is ``beta = atan(lr / (lf + lr) * tan(delta))``, ``phi = heading + beta`` and
``r = v sin(beta) / lr``. With constant steering the centre of gravity drives a circle of
radius ``lr / sin(beta)``.

Written by hand because no library offers these kernels batched over
``[num_envs, num_agents]`` with in-place numpy updates; highway-env's own bicycle steps
one Python object per vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simcore.config import bounded, choice

X, Y, V, W, HEADING = 0, 1, 2, 3, 4
STATE_DIM = 5


@dataclass(frozen=True)
class KinematicsConfig:
    """Motion model and its limits (paper units)."""

    model: str = choice("unicycle", ("unicycle", "bicycle"), doc="motion model")
    dt: float = bounded(0.1, 0.0, 1.0, lo_open=True, doc="time step")
    max_acceleration: float = bounded(1.0, 0.0, None, lo_open=True, doc="|dv/dt| at action 1")
    max_angular_acceleration: float = bounded(
        2.0, 0.0, None, lo_open=True, doc="|dw/dt| at action 1"
    )
    v_max: float = bounded(1.0, 0.0, None, lo_open=True, doc="speed bound, v in [-v_max, v_max]")
    w_max: float = bounded(1.0, 0.0, None, lo_open=True, doc="bound on w, w in [-w_max, w_max]")
    lf: float = bounded(0.2, 0.0, None, lo_open=True, doc="bicycle: centre of gravity to front axle")
    lr: float = bounded(0.2, 0.0, None, lo_open=True, doc="bicycle: centre of gravity to rear axle")
    max_steer: float = bounded(0.6, 0.0, 1.5, lo_open=True, doc="bicycle: front-wheel angle at w = 1 (rad)")


def _sinc(u: np.ndarray) -> np.ndarray:
    """sin(u) / u, equal to 1 at u = 0."""
    return np.sinc(u / np.pi)


def travel_direction_and_yaw_rate(
    state: np.ndarray, config: KinematicsConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Direction of travel ``phi`` and yaw rate ``r`` of each agent at its current v, w."""
    v = state[..., V]
    w = state[..., W]
    heading = state[..., HEADING]
    if config.model == "unicycle":
        return heading, w
    beta = np.arctan(config.lr / (config.lf + config.lr) * np.tan(w * config.max_steer))
    return heading + beta, v * np.sin(beta) / config.lr


def advance(
    state: np.ndarray,
    controls: np.ndarray,
    config: KinematicsConfig,
    moving: np.ndarray | None = None,
) -> None:
    """Advance ``state`` by one step of ``config.dt`` in place.

    Args:
        state: ``[..., 5]`` float array, updated in place.
        controls: ``[..., 2]`` normalised (acceleration, angular acceleration), noise
            already added.
        config: the motion model.
        moving: optional boolean mask ``[...]``; agents where it is False keep their state.
    """
    dt = config.dt
    v_new = np.clip(state[..., V] + controls[..., 0] * (config.max_acceleration * dt), -config.v_max, config.v_max)
    w_new = np.clip(
        state[..., W] + controls[..., 1] * (config.max_angular_acceleration * dt), -config.w_max, config.w_max
    )
    if moving is not None:
        v_new = np.where(moving, v_new, state[..., V])
        w_new = np.where(moving, w_new, state[..., W])
    state[..., V] = v_new
    state[..., W] = w_new
    phi, rate = travel_direction_and_yaw_rate(state, config)
    half_turn = rate * (0.5 * dt)
    chord = v_new * dt * _sinc(half_turn)
    direction = phi + half_turn
    dx = chord * np.cos(direction)
    dy = chord * np.sin(direction)
    dh = rate * dt
    if moving is not None:
        dx = np.where(moving, dx, 0.0)
        dy = np.where(moving, dy, 0.0)
        dh = np.where(moving, dh, 0.0)
    state[..., X] += dx
    state[..., Y] += dy
    heading = wrap_angle(state[..., HEADING] + dh)
    state[..., HEADING] = heading if moving is None else np.where(moving, heading, state[..., HEADING])


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap angles to ``[-pi, pi)``."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def turning_radius(config: KinematicsConfig, w: float, v: float = 1.0) -> float:
    """Radius of the circle driven at constant ``w`` (and ``v`` for the unicycle)."""
    if config.model == "unicycle":
        return abs(v / w)
    beta = np.arctan(config.lr / (config.lf + config.lr) * np.tan(w * config.max_steer))
    return float(config.lr / abs(np.sin(beta)))
