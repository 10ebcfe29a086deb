"""R2 / R3 scenario: goals, start regions, headings, config checks, batched env entry point."""

from __future__ import annotations

import numpy as np
import pytest

import robotnav
from robotnav.scenario import VARIANT_AGENTS
from simcore.config import ConfigError
from simcore.geometry import outside_bounds, pairwise_overlap
from simcore.kinematics import HEADING, V, W, X, Y
from simcore.registry import make_batched


def test_goals_are_top_left_right_and_assigned_across() -> None:
    sc = robotnav.make_scenario("R3")
    np.testing.assert_allclose(sc.goal_set, [[0, 1.6], [-1.6, 0], [1.6, 0]])
    goals = dict(zip(sc.agent_names, sc.agent_goals(), strict=True))
    np.testing.assert_allclose(goals["left"], [1.6, 0])
    np.testing.assert_allclose(goals["right"], [-1.6, 0])
    np.testing.assert_allclose(goals["bottom"], [0, 1.6])
    assert robotnav.make_scenario("R2").agent_names == VARIANT_AGENTS["R2"] == ("left", "right")


def test_starts_lie_in_their_regions_at_rest_facing_inward() -> None:
    sc = robotnav.make_scenario("R3")
    c = sc.config
    state, goals = sc.sample_starts(np.random.default_rng(0), 4000)
    lo, hi = -c.half_size + c.start_inset, -c.half_size + c.start_inset + c.start_depth
    left, right, bottom = state[:, 0], state[:, 1], state[:, 2]
    assert ((left[:, X] >= lo) & (left[:, X] <= hi) & (np.abs(left[:, Y]) <= c.start_spread)).all()
    assert ((-right[:, X] >= lo) & (-right[:, X] <= hi) & (np.abs(right[:, Y]) <= c.start_spread)).all()
    assert ((bottom[:, Y] >= lo) & (bottom[:, Y] <= hi) & (np.abs(bottom[:, X]) <= c.start_spread)).all()
    assert (state[..., [V, W]] == 0).all()
    for i, base in enumerate([0.0, np.pi, np.pi / 2]):
        dev = np.angle(np.exp(1j * (state[:, i, HEADING] - base)))
        assert np.abs(dev).max() <= c.start_heading_noise + 1e-12
        assert np.abs(dev).max() > 0.9 * c.start_heading_noise
    # the regions are spread out: both signs of the across offset occur
    assert (left[:, Y] > 0.5).any() and (left[:, Y] < -0.5).any()
    # no start touches a wall or another robot
    assert not outside_bounds(state[..., X], state[..., Y], state[..., HEADING], sc.shape, sc.bounds).any()
    assert not pairwise_overlap(state[..., X], state[..., Y], state[..., HEADING], sc.shape).any()
    np.testing.assert_allclose(goals, np.broadcast_to(sc.agent_goals(), goals.shape))


def test_solo_goals_drawn_from_the_goal_set() -> None:
    env = robotnav.batched_env("R3", 500, solo=True, seed=0)
    env.reset()
    for g in robotnav.make_scenario("R3").goal_set:
        assert (np.abs(env.goals - g).sum(-1) < 1e-12).any(axis=0).all()  # every goal for every robot
    own = robotnav.batched_env("R3", 10, solo=True, seed=0, solo_goals="own")
    own.reset()
    np.testing.assert_allclose(own.goals, np.broadcast_to(own.scenario.agent_goals(), own.goals.shape))


def test_config_overrides_reach_the_scenario() -> None:
    sc = robotnav.make_scenario("R2", half_size=3.0, max_steps=77, reward={"scale": 1.0}, kinematics={"dt": 0.05})
    assert sc.bounds == (-3.0, 3.0, -3.0, 3.0) and sc.max_steps == 77
    assert sc.reward.scale == 1.0 and sc.reward.goal_radius == 0.4
    assert sc.kinematics.dt == 0.05 and sc.kinematics.model == "unicycle"
    env = make_batched("R2", 4, seed=0, max_steps=77)
    assert env.scenario.max_steps == 77 and env.num_agents == 2


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"variant": "R5"}, r"'RobotNavConfig.variant' = 'R5' is not allowed; choose one of \['R2', 'R3', 'R4'\]"),
        ({"speed": 1}, r"unknown config key\(s\) \['speed'\] for RobotNavConfig"),
        ({"half_size": 0.1}, r"'RobotNavConfig.half_size' = 0.1 is out of range; allowed \[0.5, inf\)"),
        ({"max_steps": "10"}, "'RobotNavConfig.max_steps' = '10' must be an integer"),
        ({"goal_offset": 2.5}, "'RobotNavConfig.goal_offset' = 2.5 must be < half_size"),
        ({"kinematics": {"model": "bicycle"}}, "'RobotNavConfig.kinematics.model' must be 'unicycle'"),
        ({"start_spread": 1.9}, "start_spread"),
        ({"start_inset": 0.1}, "start_inset"),
        ({"noise": {"action": -0.1}}, r"'NoiseConfig.action' = -0.1 is out of range"),
    ],
)
def test_config_errors_name_the_field(overrides: dict, message: str) -> None:
    variant = overrides.pop("variant", "R3")
    with pytest.raises(ConfigError, match=message):
        robotnav.make_scenario(variant, **overrides)
