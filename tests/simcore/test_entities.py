"""Other road users in the world step: the entity batch, providers, collisions, observation."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from simcore.batched_env import BatchedMultiAgentEnv
from simcore.entities import ConstantVelocityEntities, EntityBatch, EntityError, EntityProvider, NoEntities
from simcore.geometry import ShapeConfig, circle_box_overlap
from simcore.kinematics import HEADING, V, X, Y
from simcore.observation import OTHER_DIM, ObservationLayout
from simcore.rules import NoiseConfig

NO_NOISE = NoiseConfig(action=0.0, own_observation=0.0, others_observation=0.0)


def oncoming(y: float, x: float = 3.0, speed: float = 1.0) -> ConstantVelocityEntities:
    """One 0.3 x 0.15 (half sizes) box driving towards -x on the line ``y``."""
    return ConstantVelocityEntities(np.array([[x, y, speed, 0.0, np.pi]]), 0.3, 0.15, dt=0.1)


class Misbehaving(EntityProvider):
    """A provider that writes ``value`` into the first slot's x on every step."""

    capacity = 2

    def __init__(self, value: float) -> None:
        self.value = value

    def reset(self, starts: np.ndarray, goals: np.ndarray, rows: np.ndarray, out: EntityBatch) -> None:
        out.state[:, 0] = (0.0, 4.0, 0.0, 0.0, 0.0)
        out.half_length[:, 0] = out.half_width[:, 0] = 0.1
        out.mask[:, 0] = True

    def step(self, state: np.ndarray, moving: np.ndarray, out: EntityBatch) -> None:
        out.state[:, 0, X] = self.value


# ---------------------------------------------------------------- the batch's contract
def test_write_fills_the_first_slots_and_empties_the_rest() -> None:
    batch = EntityBatch(2, 3)
    batch.write(1, np.ones((2, 5)), 0.5, [0.2, 0.3])
    assert batch.mask.tolist() == [[False, False, False], [True, True, False]]
    np.testing.assert_array_equal(batch.half_width[1, :2], [0.2, 0.3])
    batch.write(1, np.ones((1, 5)), 0.5, 0.2)
    assert batch.mask[1].tolist() == [True, False, False]


@pytest.mark.parametrize(
    ("state", "half_length", "message"),
    [
        (np.ones((4, 5)), 0.5, "exceed the entity capacity 3"),
        (np.ones((2, 4)), 0.5, r"shape \(count, 5\)"),
        (np.array([[0.0, np.nan, 0, 0, 0]]), 0.5, r"state must be finite; got .*nan.* at slot \(0, 0\)"),
        (np.ones((1, 5)), 0.0, "half_length must be > 0"),
        (np.ones((1, 5)), np.inf, "half_length must be finite"),
    ],
)
def test_bad_entities_get_a_named_error(state: np.ndarray, half_length: float, message: str) -> None:
    batch = EntityBatch(1, 3)
    with pytest.raises(EntityError, match=message):
        batch.write(0, state, half_length, 0.1)
        batch.check()  # values are checked here (the world calls it after every provider call)


@pytest.mark.parametrize("capacity", [-1, 1.5, True])
def test_capacity_must_be_a_non_negative_integer(capacity: object) -> None:
    with pytest.raises(EntityError, match="capacity must be an integer >= 0"):
        EntityBatch(1, capacity)  # type: ignore[arg-type]


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_a_provider_writing_non_finite_values_is_caught_by_the_world(make_toy: Callable, value: float) -> None:
    env = BatchedMultiAgentEnv(make_toy(2), 2, seed=0, entities=Misbehaving(value))
    env.reset()
    with pytest.raises(EntityError, match=r"entities: state must be finite; got .* at slot \(0, 0\)"):
        env.step(np.zeros((2, 2, 2)))


def test_a_provider_that_replaces_an_array_with_another_shape_is_caught(make_toy: Callable) -> None:
    class Reshaping(Misbehaving):
        def step(self, state: np.ndarray, moving: np.ndarray, out: EntityBatch) -> None:
            out.state = np.zeros((1, 3, 5))

    env = BatchedMultiAgentEnv(make_toy(2), 1, seed=0, entities=Reshaping(0.0))
    env.reset()
    with pytest.raises(EntityError, match=r"entity array 'state' must keep its shape \(1, 2, 5\), got \(1, 3, 5\)"):
        env.step(np.zeros((1, 2, 2)))


def test_the_world_wants_a_provider(make_toy: Callable) -> None:
    with pytest.raises(TypeError, match="EntityProvider"):
        BatchedMultiAgentEnv(make_toy(2), 1, entities=object())  # type: ignore[arg-type]


def test_k_may_reach_into_the_entity_slots_only_when_they_are_observed(make_toy: Callable) -> None:
    provider = ConstantVelocityEntities(np.zeros((3, 5)), 0.1, 0.1, dt=0.1)
    assert BatchedMultiAgentEnv(make_toy(2, num_observed_others=4), 1, entities=provider).layout.num_others == 4
    with pytest.raises(ValueError, match=r"num_observed_others must be in \[0, 4\] for 2 agents and 3 observed"):
        BatchedMultiAgentEnv(make_toy(2, num_observed_others=5), 1, entities=provider)
    hidden = ConstantVelocityEntities(np.zeros((3, 5)), 0.1, 0.1, dt=0.1, observed=False)
    with pytest.raises(ValueError, match=r"in \[0, 1\] for 2 agents"):
        BatchedMultiAgentEnv(make_toy(2, num_observed_others=2), 1, entities=hidden)


# ---------------------------------------------------------------- world behaviour
def test_no_entities_in_view_gives_the_agents_only_episode_bit_for_bit(make_toy: Callable) -> None:
    """A provider whose entities are far out of the course changes nothing a step returns
    (same draws, same observations): the entity path reduces to today's."""
    far = ConstantVelocityEntities(np.array([[50.0, 50.0, 0.0, 0.0, 0.0]]), 0.1, 0.1, dt=0.1)
    masked = ConstantVelocityEntities(np.array([[0.0, 0.0, 0.0, 0.0, 0.0]]), 0.1, 0.1, dt=0.1)
    actions = np.random.default_rng(4).uniform(-1, 1, size=(80, 3, 3, 2))
    plain = BatchedMultiAgentEnv(make_toy(3), 3, seed=5)
    worlds = [BatchedMultiAgentEnv(make_toy(3), 3, seed=5, entities=far), plain]
    empty = BatchedMultiAgentEnv(make_toy(3), 3, seed=5, entities=NoEntities())
    worlds.append(empty)
    outputs = [w.reset()[0].copy() for w in worlds]
    for a in actions:
        results = [w.step(a) for w in worlds]
        for r in results[1:]:
            np.testing.assert_array_equal(results[0][0], r[0])
            np.testing.assert_array_equal(results[0][1], r[1])
    assert all(np.array_equal(outputs[0], o) for o in outputs)
    assert masked.capacity == 1


def test_an_oncoming_entity_breaks_the_agent_with_the_course_penalty(make_toy: Callable) -> None:
    scenario = make_toy(2, noise=NO_NOISE)
    env = BatchedMultiAgentEnv(scenario, 1, seed=0, entities=oncoming(y=2.0, x=-1.0, speed=3.0))
    env.reset()
    for _ in range(30):
        _, rewards, terminated, _, _ = env.step(np.zeros((1, 2, 2)))
        if terminated[0, 0]:
            break
    assert terminated[0, 0] and not terminated[0, 1]
    assert rewards[0, 0] == pytest.approx(-scenario.reward.collision_penalty * scenario.reward.scale)
    assert env.broken_traffic[0].tolist() == [True, False]
    assert not env.broken_course[0, 0] and not env.broken_agent[0, 0]
    gap = env.entities.state[0, 0, X] - env.state[0, 0, X]
    assert gap < 0.15 + 0.3 + 1e-9  # the boxes touch (circle radius 0.15, half length 0.3)


def test_the_episode_summary_reports_traffic_collisions(make_toy: Callable) -> None:
    env = BatchedMultiAgentEnv(make_toy(1, noise=NO_NOISE), 2, seed=0, entities=oncoming(y=2.0, x=-2.0, speed=5.0))
    env.reset()
    for _ in range(10):
        *_, info = env.step(np.zeros((2, 1, 2)))
        if info["done"].any():
            break
    assert info["done"].all() and info["broken_traffic"].all() and not info["success"].any()
    # autoreset: the restarted envs begin with the provider's start entities again
    np.testing.assert_array_equal(env.entities.state[:, 0], np.tile([-2.0, 2.0, 5.0, 0.0, np.pi], (2, 1)))


def test_agents_observe_their_k_nearest_road_users_agents_first(make_toy: Callable) -> None:
    """K = 3 of 2 other agents and 2 entities: each agent sees its 3 nearest, in pool
    order (agents, then entity slots), with the entity's state in the 7-column layout."""
    entities = ConstantVelocityEntities(
        np.array([[-2.0, 2.5, 0.5, 0.0, 0.3], [4.0, -3.0, 0.0, 0.0, 0.0]]), 0.2, 0.1, dt=0.1
    )
    env = BatchedMultiAgentEnv(make_toy(3, noise=NO_NOISE, num_observed_others=3), 1, seed=1, entities=entities)
    obs, _ = env.reset()
    layout = ObservationLayout(3)
    pool = np.concatenate([env.state[0], env.entities.state[0]])
    for i in range(3):
        others = obs[0, i, layout.others].reshape(3, OTHER_DIM)
        distance = np.hypot(pool[:, X] - pool[i, X], pool[:, Y] - pool[i, Y])
        distance[i] = np.inf
        seen = np.sort(np.argsort(distance, kind="stable")[:3])
        np.testing.assert_allclose(others[:, 0], pool[seen, X] - pool[i, X], atol=1e-12)
        np.testing.assert_allclose(others[:, 1], pool[seen, Y] - pool[i, Y], atol=1e-12)
        np.testing.assert_allclose(others[:, 2], pool[seen, V], atol=1e-12)
        np.testing.assert_allclose(others[:, 4], np.cos(pool[seen, HEADING]), atol=1e-12)
        np.testing.assert_array_equal(others[:, 6], 1.0)
        if i == 0:  # the entity at (-2, 2.5) is agent 0's nearest road user
            assert 3 in seen


def test_solo_mode_has_no_entities(make_toy: Callable) -> None:
    env = BatchedMultiAgentEnv(make_toy(2, noise=NO_NOISE), 1, solo=True, seed=0, entities=oncoming(2.0, -1.0, 3.0))
    env.reset()
    assert env.entities.capacity == 0
    for _ in range(30):
        env.step(np.zeros((1, 2, 2)))
    assert not env.broken_traffic.any()


def test_checkpoints_hold_the_entities(make_toy: Callable) -> None:
    env = BatchedMultiAgentEnv(make_toy(2), 2, seed=3, entities=oncoming(2.0))
    env.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, size=(20, 2, 2, 2))
    for a in actions[:7]:
        env.step(a)
    saved = env.get_state()
    first = [env.step(a)[0].copy() for a in actions[7:]]
    env.set_state(saved)
    again = [env.step(a)[0].copy() for a in actions[7:]]
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------- geometry
def test_circle_box_overlap_agrees_with_dense_sampling() -> None:
    rng = np.random.default_rng(0)
    for _ in range(300):
        cx, cy, bx, by = rng.uniform(-1, 1, size=4)
        bh, r = rng.uniform(-np.pi, np.pi), rng.uniform(0.05, 0.5)
        hl, hw = rng.uniform(0.05, 0.6, size=2)
        # points of the box on a fine grid, in world coordinates
        u, v = np.meshgrid(np.linspace(-hl, hl, 60), np.linspace(-hw, hw, 60))
        px = bx + u * np.cos(bh) - v * np.sin(bh)
        py = by + u * np.sin(bh) + v * np.cos(bh)
        nearest = np.sqrt(((px - cx) ** 2 + (py - cy) ** 2).min())
        if abs(nearest - r) < 0.03:
            continue  # too close to call with the grid
        assert bool(circle_box_overlap(cx, cy, r, bx, by, bh, hl, hw)) == (nearest < r)


def test_robots_collide_with_entities_as_circles(make_toy: Callable) -> None:
    env = BatchedMultiAgentEnv(
        make_toy(1, noise=NO_NOISE, shape=ShapeConfig(kind="circle", radius=0.15)), 1, seed=0, autoreset=False,
        entities=ConstantVelocityEntities(np.array([[0.0, 2.0 + 0.15 + 0.1 + 0.01, 0.0, 0.0, 0.0]]), 0.3, 0.1, dt=0.1),
    )  # fmt: skip
    env.reset()
    env.state[0, 0, X] = 0.0
    env.step(np.zeros((1, 1, 2)))
    assert not env.broken_traffic[0, 0]  # 0.01 apart
    env.entities.state[0, 0, Y] -= 0.02
    env.step(np.zeros((1, 1, 2)))
    assert env.broken_traffic[0, 0]
