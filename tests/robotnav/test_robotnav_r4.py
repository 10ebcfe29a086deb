"""R4 (four robots crossing): goals opposite the starts, the top robot's start region and
heading, R2/R3 unchanged by the fourth goal, the domain, the registry and the renderer."""

from __future__ import annotations

import numpy as np

import robotnav
from robotnav.domain import DOMAIN
from robotnav.render import CourseRenderer
from robotnav.scenario import VARIANT_AGENTS, start_boxes
from simcore.geometry import outside_bounds, pairwise_overlap
from simcore.kinematics import HEADING, V, W, X, Y
from simcore.registry import make_batched


def test_r4_goals_are_opposite_the_starts() -> None:
    sc = robotnav.make_scenario("R4")
    assert sc.agent_names == ("left", "right", "bottom", "top")
    np.testing.assert_allclose(sc.goal_set, [[0, 1.6], [-1.6, 0], [1.6, 0], [0, -1.6]])
    goals = dict(zip(sc.agent_names, sc.agent_goals(), strict=True))
    np.testing.assert_allclose(goals["left"], [1.6, 0])
    np.testing.assert_allclose(goals["right"], [-1.6, 0])
    np.testing.assert_allclose(goals["bottom"], [0, 1.6])
    np.testing.assert_allclose(goals["top"], [0, -1.6])
    # each goal lies on the far side of the course from its robot's start region
    centres = start_boxes(sc.config).mean(axis=1)  # [4, 2]
    for centre, goal in zip(centres, sc.agent_goals(), strict=True):
        assert np.dot(centre, goal) < 0


def test_r2_and_r3_keep_the_papers_three_goals() -> None:
    for variant in ("R2", "R3"):
        np.testing.assert_allclose(robotnav.make_scenario(variant).goal_set, [[0, 1.6], [-1.6, 0], [1.6, 0]])


def test_r4_top_robot_starts_at_the_top_facing_down() -> None:
    sc = robotnav.make_scenario("R4")
    c = sc.config
    state, goals = sc.sample_starts(np.random.default_rng(0), 4000)
    top = state[:, 3]
    lo, hi = -c.half_size + c.start_inset, -c.half_size + c.start_inset + c.start_depth
    assert ((-top[:, Y] >= lo) & (-top[:, Y] <= hi) & (np.abs(top[:, X]) <= c.start_spread)).all()
    assert (top[:, X] > 0.5).any() and (top[:, X] < -0.5).any()
    dev = np.angle(np.exp(1j * (top[:, HEADING] + np.pi / 2)))
    assert np.abs(dev).max() <= c.start_heading_noise + 1e-12
    assert (state[..., [V, W]] == 0).all()
    assert not outside_bounds(state[..., X], state[..., Y], state[..., HEADING], sc.shape, sc.bounds).any()
    assert not pairwise_overlap(state[..., X], state[..., Y], state[..., HEADING], sc.shape).any()
    np.testing.assert_allclose(goals, np.broadcast_to(sc.agent_goals(), goals.shape))


def test_r4_paths_all_cross_the_centre() -> None:
    """Interaction: the straight segment of every robot from its start box centre to its goal
    passes within a robot diameter of the course centre, where all four meet."""
    sc = robotnav.make_scenario("R4")
    starts = start_boxes(sc.config).mean(axis=1)
    for start, goal in zip(starts, sc.agent_goals(), strict=True):
        t = np.clip(-np.dot(start, goal - start) / np.dot(goal - start, goal - start), 0, 1)
        assert np.linalg.norm(start + t * (goal - start)) < 2 * sc.shape.radius


def test_r4_solo_stage_draws_from_all_four_goals() -> None:
    env = robotnav.batched_env("R4", 400, solo=True, seed=0)
    env.reset()
    for g in env.scenario.goal_set:
        assert (np.abs(env.goals - g).sum(-1) < 1e-12).any(axis=0).all()


def test_r4_domain_registry_and_render() -> None:
    assert "R4" in DOMAIN.variants and DOMAIN.agent_names("R4") == VARIANT_AGENTS["R4"]
    assert set(VARIANT_AGENTS["R4"]) <= set(DOMAIN.agent_colours)
    env = make_batched("R4", 8, seed=3)
    env.reset()
    assert env.obs.shape == (8, 4, 10 + 7 * 3)
    renderer = CourseRenderer(env.scenario, env.agent_names)
    frame = renderer.draw(env, [])
    assert frame.ndim == 3 and frame.dtype == np.uint8
    # the four start regions are drawn, one faint patch each
    assert sum(p.get_alpha() == 0.10 for p in renderer.ax.patches) == 4
