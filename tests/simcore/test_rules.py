"""The paper's reward: every branch, their precedence, the distance sign, inactive agents."""

from __future__ import annotations

import numpy as np
import pytest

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
