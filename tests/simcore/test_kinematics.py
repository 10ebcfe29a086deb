"""Kinematics kernels against closed-form motion, and the bounds as properties."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from simcore.kinematics import HEADING, STATE_DIM, KinematicsConfig, V, W, X, Y, advance, turning_radius, wrap_angle

UNICYCLE = KinematicsConfig()
BICYCLE = KinematicsConfig(model="bicycle")


def run(state: np.ndarray, controls: np.ndarray, config: KinematicsConfig, steps: int) -> list[np.ndarray]:
    out = []
    for _ in range(steps):
        advance(state, controls, config)
        out.append(state.copy())
    return out


def single(x: float = 0.0, y: float = 0.0, v: float = 0.0, w: float = 0.0, heading: float = 0.0) -> np.ndarray:
    state = np.zeros((1, 1, STATE_DIM))
    state[0, 0] = (x, y, v, w, heading)
    return state


@pytest.mark.parametrize("config", [UNICYCLE, BICYCLE], ids=["unicycle", "bicycle"])
def test_straight_line_at_constant_speed(config: KinematicsConfig) -> None:
    heading = 0.7
    state = single(x=1.0, y=-2.0, v=0.8, heading=heading)
    steps = 100
    states = run(state, np.zeros((1, 1, 2)), config, steps)
    t = steps * config.dt
    expected = [1.0 + 0.8 * t * np.cos(heading), -2.0 + 0.8 * t * np.sin(heading)]
    np.testing.assert_allclose(states[-1][0, 0, [X, Y]], expected, atol=1e-12)
    assert states[-1][0, 0, HEADING] == pytest.approx(heading, abs=1e-12)


def test_straight_line_accelerating_from_rest_saturates_at_v_max() -> None:
    config = UNICYCLE
    state = single()
    steps = 30
    states = run(state, np.array([[[1.0, 0.0]]]), config, steps)
    # zero-order hold: speed is updated first, then held for the step
    speeds = np.minimum(np.arange(1, steps + 1) * config.max_acceleration * config.dt, config.v_max)
    np.testing.assert_allclose([s[0, 0, V] for s in states], speeds, atol=1e-12)
    np.testing.assert_allclose(states[-1][0, 0, X], config.dt * speeds.sum(), atol=1e-12)
    assert states[-1][0, 0, Y] == 0.0


def test_unicycle_constant_turn_rate_drives_a_circle() -> None:
    v, w, h0 = 0.9, 0.6, 0.3
    state = single(x=0.5, y=0.25, v=v, w=w, heading=h0)
    radius = v / w
    centre = np.array([0.5, 0.25]) + radius * np.array([-np.sin(h0), np.cos(h0)])
    states = run(state, np.zeros((1, 1, 2)), UNICYCLE, 200)
    for k, s in enumerate(states, start=1):
        angle = h0 + w * k * UNICYCLE.dt
        expected = centre + radius * np.array([np.sin(angle), -np.cos(angle)])
        np.testing.assert_allclose(s[0, 0, [X, Y]], expected, atol=1e-12)
        assert s[0, 0, HEADING] == pytest.approx(float(wrap_angle(np.array(angle))), abs=1e-12)
    assert turning_radius(UNICYCLE, w, v) == pytest.approx(radius)


@pytest.mark.parametrize("steer", [0.5, -1.0, 0.1])
def test_bicycle_constant_steering_drives_a_circle_of_radius_lr_over_sin_beta(steer: float) -> None:
    c = BICYCLE
    v, h0 = 0.7, -0.4
    beta = np.arctan(c.lr / (c.lf + c.lr) * np.tan(steer * c.max_steer))
    radius = c.lr / np.sin(beta)  # signed: negative turns clockwise
    rate = v * np.sin(beta) / c.lr
    phi0 = h0 + beta  # the centre of gravity moves at the slip angle to the heading
    centre = np.array([0.0, 0.0]) + radius * np.array([-np.sin(phi0), np.cos(phi0)])
    state = single(v=v, w=steer, heading=h0)
    states = run(state, np.zeros((1, 1, 2)), c, 300)
    for k, s in enumerate(states, start=1):
        angle = phi0 + rate * k * c.dt
        expected = centre + radius * np.array([np.sin(angle), -np.cos(angle)])
        np.testing.assert_allclose(s[0, 0, [X, Y]], expected, atol=1e-9)
        assert np.hypot(*(s[0, 0, [X, Y]] - centre)) == pytest.approx(abs(radius), abs=1e-9)
    assert turning_radius(c, steer) == pytest.approx(abs(radius))


def test_zero_turn_rate_limit_is_smooth() -> None:
    a, b = single(v=1.0, w=0.0, heading=0.2), single(v=1.0, w=1e-9, heading=0.2)
    advance(a, np.zeros((1, 1, 2)), UNICYCLE)
    advance(b, np.zeros((1, 1, 2)), UNICYCLE)
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_moving_mask_freezes_agents_exactly() -> None:
    rng = np.random.default_rng(3)
    state = rng.uniform(-1, 1, size=(4, 3, STATE_DIM))
    before = state.copy()
    moving = np.array([[True, False, True]] * 4)
    advance(state, rng.uniform(-1, 1, size=(4, 3, 2)), UNICYCLE, moving)
    np.testing.assert_array_equal(state[:, 1], before[:, 1])
    assert not np.allclose(state[:, 0], before[:, 0])


def test_batched_advance_equals_one_agent_at_a_time() -> None:
    rng = np.random.default_rng(4)
    for config in (UNICYCLE, BICYCLE):
        state = rng.uniform(-1, 1, size=(5, 3, STATE_DIM))
        controls = rng.uniform(-1.1, 1.1, size=(5, 3, 2))
        batched = state.copy()
        advance(batched, controls, config)
        for e in range(5):
            for i in range(3):
                one = state[e : e + 1, i : i + 1].copy()
                advance(one, controls[e : e + 1, i : i + 1], config)
                np.testing.assert_allclose(batched[e, i], one[0, 0], rtol=0, atol=1e-15)


finite = st.floats(-50.0, 50.0, allow_nan=False)
unit = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    model=st.sampled_from(["unicycle", "bicycle"]),
    dt=st.floats(0.01, 1.0),
    v=unit,
    w=unit,
    heading=st.floats(-np.pi, np.pi, exclude_max=True),
    controls=arrays(np.float64, (8, 2), elements=finite),
)
def test_speed_and_turn_bounds_are_never_exceeded(
    model: str, dt: float, v: float, w: float, heading: float, controls: np.ndarray
) -> None:
    config = KinematicsConfig(model=model, dt=dt)
    state = single(v=v, w=w, heading=heading)
    for control in controls:
        advance(state, control[None, None, :], config)
        assert -config.v_max <= state[0, 0, V] <= config.v_max
        assert -config.w_max <= state[0, 0, W] <= config.w_max
        assert -np.pi <= state[0, 0, HEADING] < np.pi
        assert np.isfinite(state).all()
        # one step never moves farther than v_max * dt
    assert np.hypot(state[0, 0, X], state[0, 0, Y]) <= len(controls) * config.v_max * dt + 1e-12


@settings(max_examples=40, deadline=None)
@given(angle=st.floats(-1e4, 1e4, allow_nan=False))
def test_wrap_angle_lands_in_half_open_interval(angle: float) -> None:
    wrapped = float(wrap_angle(np.array(angle)))
    assert -np.pi <= wrapped < np.pi
    assert np.cos(wrapped) == pytest.approx(np.cos(angle), abs=1e-9)
    assert np.sin(wrapped) == pytest.approx(np.sin(angle), abs=1e-9)


@settings(max_examples=80, deadline=None)
@given(u=st.floats(-2.0, 2.0, allow_nan=False))
def test_sinc_series_and_direct_branches_agree(u: float) -> None:
    from simcore.kinematics import _sinc

    got = float(_sinc(np.array([u]))[0])  # |u| <= 0.1: series, else sin(u) / u
    expected = 1.0 if u == 0 else np.sin(u) / u
    assert got == pytest.approx(expected, rel=4e-16, abs=0)


@settings(max_examples=80, deadline=None)
@given(angles=arrays(np.float64, 6, elements=st.floats(-40.0, 40.0, allow_nan=False)))
def test_heading_wrap_after_a_turn(angles: np.ndarray) -> None:
    from simcore.kinematics import _wrap_after_turn

    wrapped = angles.copy()
    _wrap_after_turn(wrapped)
    assert ((wrapped >= -np.pi) & (wrapped < np.pi)).all()
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=1e-12)
    np.testing.assert_allclose(np.sin(wrapped), np.sin(angles), atol=1e-12)
    inside = (angles >= -np.pi) & (angles < np.pi)
    if (np.abs(angles) < 3 * np.pi).all():  # the shift-only path leaves in-range angles untouched
        np.testing.assert_array_equal(wrapped[inside], angles[inside])


def test_large_turn_per_step_uses_the_direct_sinc() -> None:
    config = KinematicsConfig(dt=1.0, max_angular_acceleration=2.0)  # half turn 0.5 rad per step
    v, w = 1.0, 1.0
    state = single(v=v, w=w)
    states = run(state, np.zeros((1, 1, 2)), config, 9)
    centre = np.array([0.0, 1.0])
    for k, s in enumerate(states, start=1):
        np.testing.assert_allclose(s[0, 0, [X, Y]], centre + np.array([np.sin(k), -np.cos(k)]), atol=1e-12)
