"""Mixed agents: teams never hold two agents of one seed; counts and determinism."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from evaluation_fakes import GoalSeeker, fake_runs

from evaluation.mixed import evaluate_mixed, mixed_teams
from simcore.registry import make_scenario


@pytest.mark.parametrize(("seeds", "agents", "expected"), [(5, 2, 20), (5, 3, 20), (3, 3, 6), (2, 2, 2), (7, 2, 20)])
def test_teams_are_distinct_seeds_per_slot(seeds: int, agents: int, expected: int) -> None:
    teams = mixed_teams(list(range(seeds)), agents)
    assert len(teams) == expected == len(set(teams))
    for team in teams:
        assert len(team) == agents and len(set(team)) == agents  # never two from one seed


def test_five_seeds_two_agents_are_all_twenty_ordered_pairs() -> None:
    teams = mixed_teams([10, 11, 12, 13, 14], 2)
    assert set(teams) == {(a, b) for a in range(10, 15) for b in range(10, 15) if a != b}


def test_the_draw_is_seeded() -> None:
    assert mixed_teams(range(5), 3, rng_seed=1) == mixed_teams(range(5), 3, rng_seed=1)
    assert mixed_teams(range(5), 3, rng_seed=1) != mixed_teams(range(5), 3, rng_seed=2)


def test_too_few_seeds_is_an_error() -> None:
    with pytest.raises(ValueError, match="need at least 3 seeds, got 2"):
        mixed_teams([0, 1], 3)
    with pytest.raises(ValueError, match="seeds must be distinct"):
        mixed_teams([0, 0, 1], 2)


def test_evaluate_mixed_uses_one_agent_from_each_seed(tmp_path: Path) -> None:
    runs = fake_runs(tmp_path, "R3", ("left", "right", "bottom"), "iatrpo", range(4))
    log: list[tuple[str, int]] = []
    for run in runs:
        run.policies = [Tagged(p.agent_name, run.seed, log) for p in run.policies]
    scenario = make_scenario("R3", max_steps=20)
    results = evaluate_mixed(scenario, runs, 8, seed=0, count=5)
    assert len(results) == 5
    # the rollout calls slot 0, 1, 2 in turn every step: consecutive triples are the teams
    called = [tuple(log[i : i + 3]) for i in range(0, len(log), 3)]
    teams_called = [t for i, t in enumerate(called) if i == 0 or t != called[i - 1]]
    expected = [tuple(zip(("left", "right", "bottom"), r.team, strict=True)) for r in results]
    assert teams_called == expected
    for result in results:
        assert len(set(result.team)) == 3 and result.outcomes.num_episodes == 8


class Tagged(GoalSeeker):
    def __init__(self, agent_name: str, seed: int, log: list[tuple[str, int]]) -> None:
        super().__init__(agent_name)
        self.seed, self.log = seed, log

    def act(self, obs: np.ndarray, **kw: bool) -> np.ndarray:
        self.log.append((self.agent_name, self.seed))
        return super().act(obs, **kw)
