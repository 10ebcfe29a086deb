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
3. The heading is kept in ``[-pi, pi)``.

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


# sin(u) / u = 1 - u^2/3! + u^4/5! - u^6/7! + u^8/9! - ...: for |u| <= 0.1 the dropped
# terms are below u^10 / 11! < 3e-18, under half an ulp of 1, and a few multiplies are
# much cheaper than numpy's scalar sin (the default half turn per step is <= 0.05)
_SINC_SERIES_LIMIT = 0.1
_SINC_SERIES = (1.0 / 362880.0, -1.0 / 5040.0, 1.0 / 120.0, -1.0 / 6.0)


def _sinc(u: np.ndarray) -> np.ndarray:
    """sin(u) / u, equal to 1 at u = 0 (a new array)."""
    if u.size and u.min() >= -_SINC_SERIES_LIMIT and u.max() <= _SINC_SERIES_LIMIT:
        u2 = u * u
        out = u2 * _SINC_SERIES[0]
        for coefficient in _SINC_SERIES[1:]:  # Horner over the four series terms
            out += coefficient
            out *= u2
        out += 1.0
        return out
    out = np.ones_like(u)
    np.divide(np.sin(u), u, out=out, where=u != 0)
    return out


def _wrap_after_turn(angle: np.ndarray) -> None:
    """Wrap ``angle`` to ``[-pi, pi)`` in place, touching only entries outside it (a heading
    in range plus one step's turn needs at most one shift of 2 pi; others take the modulo)."""
    if angle.size == 0:
        return
    high, low = angle.max(), angle.min()
    if high < np.pi and low >= -np.pi:
        return
    if high >= 3.0 * np.pi or low < -3.0 * np.pi:
        wrap_angle(angle, out=angle)
        return
    np.subtract(angle, 2.0 * np.pi, out=angle, where=angle >= np.pi)
    np.add(angle, 2.0 * np.pi, out=angle, where=angle < -np.pi)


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


def _assign(target: np.ndarray, value: np.ndarray, moving: np.ndarray | None) -> None:
    if moving is None:
        target[...] = value
    else:
        np.copyto(target, value, where=moving)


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
        moving: optional boolean mask ``[...]``; agents where it is False keep their state
            exactly.
    """
    dt = config.dt
    v, w, heading = state[..., V], state[..., W], state[..., HEADING]
    # 1. speeds, held for the step (in-place, a handful of temporaries for the hot path)
    new = np.multiply(controls[..., 0], config.max_acceleration * dt)
    new += v
    np.minimum(np.maximum(new, -config.v_max, out=new), config.v_max, out=new)  # clip, minus its overhead
    _assign(v, new, moving)
    np.multiply(controls[..., 1], config.max_angular_acceleration * dt, out=new)
    new += w
    np.minimum(np.maximum(new, -config.w_max, out=new), config.w_max, out=new)
    _assign(w, new, moving)
    # 2. the exact arc: chord v dt sinc(r dt / 2) in direction phi + r dt / 2; agents that
    #    do not move get a zero chord and turn, so x, y and heading stay exactly as they are
    phi, rate = travel_direction_and_yaw_rate(state, config)
    turn = np.multiply(rate, 0.5 * dt)
    chord = np.multiply(v, dt)
    chord *= _sinc(turn)
    if moving is not None:
        chord *= moving
    turn += phi  # now the chord's direction
    step = np.cos(turn, out=new)
    step *= chord
    state[..., X] += step
    np.sin(turn, out=step)
    step *= chord
    state[..., Y] += step
    # 3. heading last: for the unicycle ``phi`` is a view of it
    np.multiply(rate, dt, out=turn)
    if moving is not None:
        turn *= moving
    turn += heading
    _wrap_after_turn(turn)
    heading[...] = turn


def wrap_angle(angle: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Wrap angles to ``[-pi, pi)`` (into ``out`` if given, which may be ``angle`` itself)."""
    if out is None:
        return (angle + np.pi) % (2.0 * np.pi) - np.pi
    np.add(angle, np.pi, out=out)
    np.remainder(out, 2.0 * np.pi, out=out)
    out -= np.pi
    return out


def turning_radius(config: KinematicsConfig, w: float, v: float = 1.0) -> float:
    """Radius of the circle driven at constant ``w`` (and ``v`` for the unicycle)."""
    if config.model == "unicycle":
        return abs(v / w)
    beta = np.arctan(config.lr / (config.lf + config.lr) * np.tan(w * config.max_steer))
    return float(config.lr / abs(np.sin(beta)))
