"""Seeded batched evaluation: exact episode counts, captured summaries, scripted outcomes."""

from __future__ import annotations

import numpy as np
import pytest
from evaluation_fakes import GoalSeeker, Scripted

from evaluation.metrics import run_metrics
from evaluation.rollout import run_episodes
from simcore.registry import make_scenario


def seekers(names: tuple[str, ...]) -> list[GoalSeeker]:
    return [GoalSeeker(a, cruise=0.7 + 0.1 * i) for i, a in enumerate(names)]


def test_head_on_robots_both_break_on_each_other() -> None:
    # no start randomness across the corridor: left and right drive straight at each other
    scenario = make_scenario("R2", start_spread=0.0, start_heading_noise=0.0)
    rollout = run_episodes(scenario, [Scripted("left"), Scripted("right")], 50, seed=3)
    m = run_metrics(rollout.outcomes)
    assert rollout.outcomes.num_episodes == 50
    assert m["success"] == 0.0
    assert m["collision_agent/left"] == m["collision_agent/right"] == 1.0
    assert m["collision_course_any"] == 0.0
    assert np.isnan(m["first_arrival/left"])
    assert (rollout.outcomes.episode_length < scenario.max_steps).all()


def test_standing_still_times_out_at_max_steps() -> None:
    scenario = make_scenario("R3", max_steps=30)
    policies = [Scripted(a, action=(0.0, 0.0)) for a in scenario.agent_names]
    outcomes = run_episodes(scenario, policies, 20, seed=0).outcomes
    assert (outcomes.episode_length == 30).all()
    m = run_metrics(outcomes)
    assert m["timeout_any"] == 1.0 and m["success"] == 0.0


def test_summaries_are_taken_when_each_episode_ends() -> None:
    scenario = make_scenario("R2")
    rollout = run_episodes(scenario, seekers(scenario.agent_names), 200, seed=1, record=True)
    o, tr = rollout.outcomes, rollout.trajectories
    assert tr is not None
    lengths = np.asarray(o.episode_length)
    # episodes end at different steps, and each summary belongs to its own end step
    assert len(np.unique(lengths)) > 10
    assert 0 < run_metrics(o)["success"] < 1
    np.testing.assert_array_equal(lengths, tr.lengths.max(axis=1) - 1)
    np.testing.assert_array_equal(o.reach_step[o.reached], (tr.lengths - 1)[o.reached])
    assert (np.asarray(o.success) == np.asarray(o.reached).all(axis=1)).all()
    # reached agents end within the goal radius; frozen agents repeat their last point
    end = tr.positions[np.arange(200)[:, None], tr.lengths - 1, np.arange(2)[None, :]]
    dist = np.linalg.norm(end - rollout.goals, axis=-1)
    assert (dist[o.reached] < scenario.reward.goal_radius).all()
    np.testing.assert_array_equal(tr.positions[:, -1], end)


def test_same_seed_same_episodes_other_seed_other_episodes() -> None:
    scenario = make_scenario("C2")
    a = run_episodes(scenario, seekers(scenario.agent_names), 64, seed=5, record=True)
    b = run_episodes(scenario, seekers(scenario.agent_names), 64, seed=5, record=True)
    c = run_episodes(scenario, seekers(scenario.agent_names), 64, seed=6, record=True)
    assert a.trajectories is not None and b.trajectories is not None and c.trajectories is not None
    np.testing.assert_array_equal(a.trajectories.positions, b.trajectories.positions)
    np.testing.assert_array_equal(a.outcomes.reach_step, b.outcomes.reach_step)
    assert not np.array_equal(a.goals, c.goals) or not np.array_equal(
        a.trajectories.positions[:, 0], c.trajectories.positions[:, 0])


def test_chunks_add_up_to_exactly_the_requested_episodes() -> None:
    scenario = make_scenario("R2", max_steps=40)
    r = run_episodes(scenario, seekers(scenario.agent_names), 250, seed=2, batch_size=100, record=True)
    assert r.outcomes.num_episodes == 250 and r.goals.shape == (250, 2, 2)
    assert r.trajectories is not None and r.trajectories.positions.shape[0] == 250
    # chunks are seeded independently: different starts in the first env of each chunk
    starts = r.trajectories.positions[[0, 100, 200], 0]
    assert len({tuple(s.ravel()) for s in starts}) == 3


def test_policies_see_only_running_envs() -> None:
    scenario = make_scenario("R2")
    seen: list[int] = []

    class Counting(GoalSeeker):
        def act(self, obs: np.ndarray, **kw: bool) -> np.ndarray:
            seen.append(len(obs))
            return super().act(obs, **kw)

    run_episodes(scenario, [Counting("left"), GoalSeeker("right")], 100, seed=0)
    assert seen[0] == 100 and seen[-1] < 100 and (np.diff(seen) <= 0).all()


def test_bad_arguments_are_named() -> None:
    scenario = make_scenario("R2")
    with pytest.raises(ValueError, match="got 1 policies for 2 agents"):
        run_episodes(scenario, [GoalSeeker("left")], 4, seed=0)
    with pytest.raises(ValueError, match="episodes must be an integer >= 1"):
        run_episodes(scenario, seekers(scenario.agent_names), 0, seed=0)

    class Wrong(GoalSeeker):
        def act(self, obs: np.ndarray, **kw: bool) -> np.ndarray:
            return np.zeros((len(obs), 3))

    with pytest.raises(ValueError, match="returned shape"):
        run_episodes(scenario, [Wrong("left"), GoalSeeker("right")], 4, seed=0)
    with pytest.raises(ValueError, match="sa_only needs an IATRPO"):
        run_episodes(scenario, [Scripted("left"), Scripted("right")], 4, seed=0, sa_only=True)
