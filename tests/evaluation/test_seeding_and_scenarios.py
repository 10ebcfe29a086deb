"""One seeding rule for every evaluation, and the one way from a run to its scenario."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import pytest

from evaluation.protocols import scenario_of
from evaluation.rollout import chunk_seed
from evaluation.seeding import derived_seed
from evaluation.sumo.levels import episode_seed


def test_the_protocol_and_the_sumo_plugin_seed_alike() -> None:
    # pinned: the values both evaluations used before they shared the rule
    assert [derived_seed(s, k) for s, k in ((0, 0), (0, 1), (7, 3))] == [2968811710, 3964924996, 3466196061]
    for s, k in ((0, 0), (3, 9), (12345, 2)):
        assert chunk_seed(s, k) == episode_seed(s, k) == derived_seed(s, k)


@dataclass
class FakeRun:
    env_name: str
    env_config: dict[str, Any] = field(default_factory=dict)


def test_scenario_of_builds_the_run_env_with_overrides_merged_table_by_table() -> None:
    run = FakeRun("R2", {"max_steps": 77, "reward": {"scale": 2.0}})
    scenario = scenario_of(run)
    assert scenario.name == "R2" and scenario.max_steps == 77 and scenario.reward.scale == 2.0
    solo = scenario_of(run, solo_goals="own", reward={"goal_reward": 5.0})
    assert solo.solo_goals == "own" and solo.reward.scale == 2.0 and solo.reward.goal_reward == 5.0
    assert run.env_config == {"max_steps": 77, "reward": {"scale": 2.0}}  # the run is left as it was
    with pytest.raises(ValueError, match="unknown environment 'R7'"):
        scenario_of(FakeRun("R7"))
