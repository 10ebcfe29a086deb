"""Mixed agents (Table II): teams whose members come from different training seeds.

With ``S`` runs (seeds) of one algorithm on an ``A``-agent task, a team assigns each
agent slot the policy of that agent from one run, all ``A`` runs distinct: there are
``S! / (S - A)!`` such ordered assignments (20 for 5 seeds and 2 agents, the paper's 20
pairs; 60 for triples, of which 20 are drawn). :func:`mixed_teams` lists them, drawing
``count`` without replacement with a seeded generator when there are more, and raises
when there are fewer seeds than agents. No team ever holds two agents of one seed.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from evaluation.metrics import EpisodeOutcomes
from evaluation.protocols import Run
from evaluation.rollout import DEFAULT_BATCH_SIZE, run_episodes
from simcore.scenario import Scenario

DEFAULT_TEAMS = 20


def mixed_teams(seeds: Sequence[int], num_agents: int, count: int = DEFAULT_TEAMS, *,
                rng_seed: int = 0) -> list[tuple[int, ...]]:
    """Up to ``count`` teams: tuples of ``num_agents`` distinct seeds, one per agent slot.

    The teams come in lexicographic order; when more than ``count`` exist, ``count`` are
    drawn without replacement (``numpy.random.default_rng(rng_seed)``) and kept in order.
    """
    unique = sorted(set(seeds))
    if len(unique) != len(seeds):
        raise ValueError(f"seeds must be distinct, got {list(seeds)}")
    if num_agents < 1:
        raise ValueError(f"num_agents must be >= 1, got {num_agents}")
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    if len(unique) < num_agents:
        raise ValueError(
            f"mixed teams of {num_agents} agents need at least {num_agents} seeds, got {len(unique)}: {unique}"
        )
    teams = list(itertools.permutations(unique, num_agents))
    if len(teams) > count:
        pick = np.sort(np.random.default_rng(rng_seed).choice(len(teams), size=count, replace=False))
        teams = [teams[i] for i in pick]
    return teams


@dataclass(frozen=True)
class MixedResult:
    """One team's evaluation."""

    team: tuple[int, ...]  # training seed of each agent slot
    outcomes: EpisodeOutcomes


def evaluate_mixed(
    scenario: Scenario,
    runs: Sequence[Run],
    episodes: int,
    *,
    seed: int,
    count: int = DEFAULT_TEAMS,
    batch_size: int = DEFAULT_BATCH_SIZE,
) -> list[MixedResult]:
    """Evaluate ``count`` mixed teams built from ``runs`` (one algorithm, one env, distinct seeds)."""
    by_seed = {run.seed: run for run in runs}
    if len(by_seed) != len(runs):
        raise ValueError(f"runs must have distinct seeds, got {[run.seed for run in runs]}")
    results = []
    for team in mixed_teams(list(by_seed), scenario.num_agents, count):
        policies = [by_seed[s].policies[slot] for slot, s in enumerate(team)]
        outcomes = run_episodes(scenario, policies, episodes, seed=seed, batch_size=batch_size).outcomes
        results.append(MixedResult(team, outcomes))
    return results
