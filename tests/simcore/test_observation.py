"""The observation layout: named parts, exact values without noise, noise ranges, K nearest."""

from __future__ import annotations

import numpy as np
import pytest

from simcore.kinematics import STATE_DIM
from simcore.observation import (
    GOAL_DIM,
    OTHER_DIM,
    OWN_DIM,
    ObservationLayout,
    ObservationScratch,
    assemble_observations,
    draw_observation_noise,
    noise_shapes,
    select_others,
    write_observations,
)


def test_layout_parts_tile_the_vector() -> None:
    layout = ObservationLayout(num_others=2)
    assert (OWN_DIM, GOAL_DIM, OTHER_DIM) == (6, 4, 7)
    assert layout.size == 6 + 4 + 14
    parts = layout.parts()
    assert list(parts) == ["own", "goal", "others"]
    assert parts["own"] == slice(0, 6) and parts["goal"] == slice(6, 10) and parts["others"] == slice(10, 24)
    assert layout.own_and_goal == slice(0, 10)
    assert ObservationLayout(0).size == 10 and ObservationLayout(0).others == slice(10, 10)


def _state() -> tuple[np.ndarray, np.ndarray]:
    state = np.array([[[0.0, 0.0, 0.5, 0.1, 0.0], [1.0, 2.0, -0.5, 0.2, np.pi / 2], [-3.0, 1.0, 0.3, -0.1, np.pi]]])
    goals = np.array([[[2.0, 0.0], [1.0, -1.0], [0.0, 3.0]]])
    return state, goals


def test_exact_values_without_noise() -> None:
    state, goals = _state()
    layout = ObservationLayout(2)
    out = np.full((1, 3, layout.size), np.nan)
    visible = ~np.eye(3, dtype=bool)[None]
    write_observations(out, state, goals, visible, layout, 0.0, 0.0, np.random.default_rng(0))
    o = out[0, 1]  # agent 1 at (1, 2) heading +y
    np.testing.assert_allclose(o[layout.own], [1.0, 2.0, -0.5, 0.2, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(o[layout.goal], [1.0, -1.0, 0.0, -3.0])
    others = o[layout.others].reshape(2, OTHER_DIM)
    # slots in agent-index order: agent 0 then agent 2
    np.testing.assert_allclose(others[0], [-1.0, -2.0, 0.5, 0.1, 1.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(others[1], [-4.0, -1.0, 0.3, -0.1, -1.0, 0.0, 1.0], atol=1e-15)
    # agent 0's slots are agents 1 and 2
    np.testing.assert_allclose(out[0, 0, layout.others].reshape(2, 7)[:, :2], [[1.0, 2.0], [-3.0, 1.0]])


def test_invisible_others_are_zero_with_present_flag_zero() -> None:
    state, goals = _state()
    layout = ObservationLayout(2)
    out = np.full((1, 3, layout.size), np.nan)
    visible = ~np.eye(3, dtype=bool)[None]
    visible[0, :, 2] = False  # nobody sees agent 2
    write_observations(out, state, goals, visible, layout, 0.0, 0.1, np.random.default_rng(0))
    others = out[0, 0, layout.others].reshape(2, 7)
    assert others[0, 6] == 1.0
    np.testing.assert_array_equal(others[1], np.zeros(7))
    assert np.isfinite(out).all()


def test_noise_stays_within_its_half_widths() -> None:
    rng = np.random.default_rng(1)
    state = rng.uniform(-1, 1, size=(200, 3, STATE_DIM))
    goals = rng.uniform(-1, 1, size=(200, 3, 2))
    layout = ObservationLayout(2)
    visible = np.broadcast_to(~np.eye(3, dtype=bool), (200, 3, 3))
    clean = np.zeros((200, 3, layout.size))
    noisy = np.zeros_like(clean)
    write_observations(clean, state, goals, visible, layout, 0.0, 0.0, rng)
    write_observations(noisy, state, goals, visible, layout, 0.01, 0.1, rng)
    own_err = np.abs(noisy[..., :4] - clean[..., :4])
    assert own_err.max() <= 0.01 and own_err.max() > 0.009
    assert np.abs(noisy[..., 6:8] - clean[..., 6:8]).max() == 0.0  # the goal itself is exact
    assert np.abs(noisy[..., 8:10] - clean[..., 8:10]).max() <= 0.01 + 1e-12
    oth_n = noisy[..., 10:].reshape(200, 3, 2, 7)
    oth_c = clean[..., 10:].reshape(200, 3, 2, 7)
    # v, w of the others carry only the others' noise
    err = np.abs(oth_n[..., 2:4] - oth_c[..., 2:4])
    assert err.max() <= 0.1 and err.max() > 0.09
    # dx, dy mix the observer's own noise and the others' noise
    assert np.abs(oth_n[..., :2] - oth_c[..., :2]).max() <= 0.11 + 1e-12
    np.testing.assert_allclose(oth_n[..., 4] ** 2 + oth_n[..., 5] ** 2, 1.0)


def test_k_nearest_visible_in_index_order() -> None:
    state = np.zeros((1, 4, STATE_DIM))
    state[0, :, 0] = [0.0, 3.0, 1.0, 2.0]
    visible = ~np.eye(4, dtype=bool)[None]
    idx, present = select_others(state, visible, 2)
    # agent 0's nearest are agents 2 (d=1) and 3 (d=2), listed in index order
    np.testing.assert_array_equal(idx[0, 0], [2, 3])
    np.testing.assert_array_equal(idx[0, 1], [2, 3])
    assert present.all()
    visible[0, 0, 2] = False
    idx, present = select_others(state, visible, 2)
    np.testing.assert_array_equal(idx[0, 0], [1, 3])
    visible[0, 0, :] = False
    visible[0, 0, 3] = True
    idx, present = select_others(state, visible, 2)
    assert present[0, 0].tolist().count(True) == 1
    assert 3 in idx[0, 0][present[0, 0]]


def test_k_smaller_than_n_minus_one_in_write_observations() -> None:
    state = np.zeros((1, 4, STATE_DIM))
    state[0, :, 0] = [0.0, 3.0, 1.0, 2.0]
    goals = np.zeros((1, 4, 2))
    layout = ObservationLayout(1)
    out = np.zeros((1, 4, layout.size))
    visible = ~np.eye(4, dtype=bool)[None]
    write_observations(out, state, goals, visible, layout, 0.0, 0.0, np.random.default_rng(0))
    # the single slot holds the nearest other: agent 0 -> agent 2 (dx = 1); agent 1 -> agent 3 (dx = -1)
    assert out[0, 0, 10] == pytest.approx(1.0)
    assert out[0, 1, 10] == pytest.approx(-1.0)


def naive_observations(state: np.ndarray, goals: np.ndarray, visible: np.ndarray, k: int,
                       own_noise: np.ndarray, others_noise: np.ndarray) -> np.ndarray:
    """Loop-per-agent reference of the layout, given the noise draws."""
    e_count, n, _ = state.shape
    out = np.zeros((e_count, n, 10 + 7 * k))
    for e in range(e_count):
        for i in range(n):
            me = state[e, i] + own_noise[e, i]
            out[e, i, :6] = [me[0], me[1], me[2], me[3], np.cos(me[4]), np.sin(me[4])]
            out[e, i, 6:10] = [goals[e, i, 0], goals[e, i, 1], goals[e, i, 0] - me[0], goals[e, i, 1] - me[1]]
            if k < n - 1:  # the k nearest (unseen ones count as infinitely far), in index order
                dist = [np.hypot(*(state[e, j, :2] - state[e, i, :2])) if visible[e, i, j] else np.inf
                        for j in range(n)]
                nearest = sorted(sorted(range(n), key=lambda j, d=dist: (d[j], j))[:k])
                slots = [j if visible[e, i, j] else None for j in nearest]
            else:
                slots = [j if visible[e, i, j] else None for j in range(n) if j != i]
            for s, j in enumerate(slots):
                if j is None:
                    continue
                other = state[e, j] + others_noise[e, i, s]
                out[e, i, 10 + 7 * s : 17 + 7 * s] = [other[0] - me[0], other[1] - me[1], other[2], other[3],
                                                      np.cos(other[4]), np.sin(other[4]), 1.0]
    return out


@pytest.mark.parametrize(("n", "k"), [(2, 1), (3, 2), (3, 1), (4, 3), (4, 2), (3, 0)])
def test_matches_a_per_agent_reference(n: int, k: int) -> None:
    rng = np.random.default_rng(n * 10 + k)
    e = 7
    state = rng.uniform(-2, 2, size=(e, n, STATE_DIM))
    state[..., 4] = rng.uniform(-np.pi, np.pi, size=(e, n))
    goals = rng.uniform(-2, 2, size=(e, n, 2))
    visible = (rng.random((e, n, n)) < 0.7) & ~np.eye(n, dtype=bool)
    layout = ObservationLayout(k)
    out = np.full((e, n, layout.size), np.nan)
    write_observations(out, state, goals, visible, layout, 0.01, 0.1, np.random.default_rng(5))
    # the same draws, in the documented order and shapes
    draws = np.random.default_rng(5)
    own = draws.uniform(-0.01, 0.01, size=(e, n, STATE_DIM))
    others = draws.uniform(-0.1, 0.1, size=(e, n, k, STATE_DIM))
    np.testing.assert_allclose(out, naive_observations(state, goals, visible, k, own, others), rtol=0, atol=1e-14)


def test_scratch_and_split_calls_give_identical_results() -> None:
    rng = np.random.default_rng(2)
    state = rng.uniform(-1, 1, size=(6, 3, STATE_DIM))
    goals = rng.uniform(-1, 1, size=(6, 3, 2))
    visible = np.broadcast_to(~np.eye(3, dtype=bool), (6, 3, 3))
    layout = ObservationLayout(2)
    plain, reused, split = (np.zeros((6, 3, layout.size)) for _ in range(3))
    write_observations(plain, state, goals, visible, layout, 0.01, 0.1, np.random.default_rng(9))
    scratch = ObservationScratch(capacity=10)
    write_observations(np.zeros_like(reused), state, goals, visible, layout, 0.01, 0.1, np.random.default_rng(1),
                       scratch=scratch)  # fmt: skip
    write_observations(reused, state, goals, visible, layout, 0.01, 0.1, np.random.default_rng(9), scratch=scratch)
    own_shape, others_shape = noise_shapes(state.shape, layout)
    assert own_shape == (6, 3, 5) and others_shape == (6, 6, 5)
    own, others = np.empty(own_shape), np.empty(others_shape)
    draw_observation_noise(np.random.default_rng(9), 0.01, 0.1, own, others)
    assemble_observations(split, state, goals, visible, layout, own, others)
    np.testing.assert_array_equal(plain, reused)
    np.testing.assert_array_equal(plain, split)
    # scratch hands out leading views of arrays with room for `capacity` rows
    assert scratch.get("own_noise", (4, 3, 5)).base is not None
    assert scratch.get("own_noise", (12, 3, 5)).shape == (12, 3, 5)


@pytest.mark.parametrize(("n", "k", "entities"), [(2, 1, 0), (3, 2, 0), (3, 1, 0), (2, 3, 4)])
def test_a_batch_and_each_of_its_envs_alone_give_the_same_bits(n: int, k: int, entities: int) -> None:
    """A batch of envs and each of its envs alone give bit-identical observations, with and
    without a pool of other road users."""
    rng = np.random.default_rng(n * 10 + k + entities)
    e = 19
    state = rng.uniform(-3, 3, size=(e, n, STATE_DIM))
    goals = rng.uniform(-3, 3, size=(e, n, 2))
    p = n + entities
    pool = np.concatenate([state, rng.uniform(-3, 3, size=(e, entities, STATE_DIM))], axis=1) if entities else None
    visible = rng.random((e, n, p)) < 0.7
    visible[:, np.arange(n), np.arange(n)] = False
    layout = ObservationLayout(k)
    own_shape, others_shape = noise_shapes(state.shape, layout)
    own, others = rng.uniform(-0.1, 0.1, own_shape), rng.uniform(-0.1, 0.1, others_shape)
    many = np.zeros((e, n, layout.size))
    assemble_observations(many, state, goals, visible, layout, own.copy(), others, pool=pool)
    for env in range(e):
        one = np.zeros((1, n, layout.size))
        assemble_observations(
            one, state[env : env + 1], goals[env : env + 1], visible[env : env + 1], layout,
            own[env : env + 1].copy(), others[env : env + 1], pool=None if pool is None else pool[env : env + 1],
        )  # fmt: skip
        np.testing.assert_array_equal(one[0], many[env])
