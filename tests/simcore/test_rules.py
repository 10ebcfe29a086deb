"""The paper's reward: every branch, their precedence, the distance sign, inactive agents; the action cost."""

from __future__ import annotations

import numpy as np
import pytest

from simcore.registry import make_batched, make_scenario
from simcore.rules import RewardConfig, step_rewards

CFG = RewardConfig()  # scale 3, radius 0.4, divisor 1000, distance_sign negative


def one(distance: float, course: bool = False, agent: bool = False, active: bool = True,
        config: RewardConfig = CFG) -> tuple[float, bool, bool]:
    r, reached, broke = step_rewards(
        np.array([distance]), np.array([course]), np.array([agent]), np.array([active]), config
    )
    return float(r[0]), bool(reached[0]), bool(broke[0])


def test_course_collision() -> None:
    assert one(2.0, course=True) == (-3.0, False, True)


def test_agent_collision() -> None:
    assert one(2.0, agent=True) == (-3.0, False, True)


def test_reached() -> None:
    assert one(0.39) == (3.0, True, False)
    # d < radius is strict
    assert one(0.4)[1] is False


@pytest.mark.parametrize("distance", [0.5, 2.0, 7.5])
def test_distance_term_both_signs(distance: float) -> None:
    assert one(distance) == (pytest.approx(-3.0 * distance / 1000), False, False)
    literal = RewardConfig(distance_sign="paper_literal")
    assert one(distance, config=literal) == (pytest.approx(3.0 * distance / 1000), False, False)


def test_precedence_course_then_agent_then_reached() -> None:
    cfg = RewardConfig(collision_penalty=1.0, conflict_penalty=2.0, goal_reward=0.5)
    # course beats agent and reaching
    assert one(0.1, course=True, agent=True, config=cfg) == (-3.0, False, True)
    # agent collision beats reaching
    assert one(0.1, agent=True, config=cfg) == (-6.0, False, True)
    assert one(0.1, config=cfg) == (1.5, True, False)


def test_inactive_agents_get_nothing() -> None:
    assert one(0.1, course=True, agent=True, active=False) == (0.0, False, False)


def test_scale_multiplies_every_branch() -> None:
    cfg = RewardConfig(scale=1.0)
    assert one(2.0, course=True, config=cfg)[0] == -1.0
    assert one(0.1, config=cfg)[0] == 1.0
    assert one(2.0, config=cfg)[0] == pytest.approx(-0.002)


def test_batched_shapes() -> None:
    rng = np.random.default_rng(0)
    d = rng.uniform(0, 3, size=(7, 3))
    course, agent, active = (rng.random((7, 3)) < 0.3 for _ in range(3))
    r, reached, broke = step_rewards(d, course, agent, active, CFG)
    assert r.shape == reached.shape == broke.shape == (7, 3)
    for e in range(7):
        for i in range(3):
            assert (r[e, i], reached[e, i], broke[e, i]) == pytest.approx(
                one(d[e, i], course[e, i], agent[e, i], active[e, i])
            )


def test_action_cost_on_the_distance_steps_only() -> None:
    cfg = RewardConfig(action_cost=0.01)
    commands = np.array([[0.5, -1.0], [1.0, 1.0], [0.3, 0.4], [1.0, 0.0]])
    distance = np.array([2.0, 0.1, 2.0, 2.0])
    course = np.array([False, False, True, False])
    active = np.array([True, True, True, False])
    r, reached, broke = step_rewards(distance, course, np.zeros(4, bool), active, cfg, commands)
    # a moving step pays the cost of |u|^2 = 1.25; reaching, breaking and resting agents do not
    assert r[0] == pytest.approx(3.0 * (-2.0 / 1000 - 0.01 * 1.25))
    assert r[1:].tolist() == [3.0, -3.0, 0.0]
    assert reached.tolist() == [False, True, False, False] and broke.tolist() == [False, False, True, False]


def test_action_cost_zero_is_the_papers_reward_and_needs_no_commands() -> None:
    d = np.array([2.0, 0.2])
    plain = step_rewards(d, np.zeros(2, bool), np.zeros(2, bool), np.ones(2, bool), CFG)
    with_commands = step_rewards(d, np.zeros(2, bool), np.zeros(2, bool), np.ones(2, bool), CFG, np.ones((2, 2)))
    assert plain[0].tolist() == with_commands[0].tolist()
    with pytest.raises(ValueError, match="action_cost"):
        step_rewards(d, np.zeros(2, bool), np.zeros(2, bool), np.ones(2, bool), RewardConfig(action_cost=0.1))


def test_action_cost_must_not_be_negative() -> None:
    with pytest.raises(ValueError, match=r"'RewardConfig.action_cost' = -0.1 is out of range; allowed \[0.0, inf\)"):
        make_scenario("C2-fixed", reward={"action_cost": -0.1})


def test_the_world_charges_the_clipped_commands() -> None:
    plain = make_batched("C2-fixed", 8, seed=3)
    costly = make_batched("C2-fixed", 8, seed=3, reward={"action_cost": 0.02})
    plain.reset(seed=3)
    costly.reset(seed=3)
    actions = np.random.default_rng(0).uniform(-1.5, 1.5, size=(8, 2, 2))  # some beyond the box
    for _ in range(5):
        _, r_plain, term, _, _ = plain.step(actions)
        _, r_costly, _, _, _ = costly.step(actions)
        assert not term.any()
        squared = np.square(np.clip(actions, -1.0, 1.0)).sum(axis=-1)
        np.testing.assert_allclose(r_plain - r_costly, 3.0 * 0.02 * squared, rtol=1e-12)
