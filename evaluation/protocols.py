"""What evaluation needs of a trained policy and a run (structural types, no trainer import).

These mirror the trainer's ``trainers.policy.AgentPolicy`` and ``LoadedRun`` so that the
evaluation code (and its tests, with small fake policies) depends only on the interface;
the application layer (:mod:`iamarl`) reads run folders with ``trainers.policy.load_run``
and hands the runs in. :func:`scenario_of` is the one place the evaluation turns a run's
``(env name, env config)`` into a :class:`~simcore.scenario.Scenario`; everything below it
takes Scenario objects.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from simcore.config import deep_merge
from simcore.registry import make_scenario
from simcore.scenario import Scenario


@runtime_checkable
class Policy(Protocol):
    """One agent's final policy: numpy observations in, actions in ``[-1, 1]`` out."""

    agent_name: str
    algo: str

    def act(self, obs: np.ndarray, *, deterministic: bool = True, sa_only: bool = False) -> np.ndarray:
        """``obs [B, D]`` in the env's full observation layout -> ``actions [B, 2]``.

        ``sa_only=True`` (IATRPO only) uses the frozen stage-1 single-agent module alone.
        """
        ...


class Run(Protocol):
    """A finished training run as evaluation sees it."""

    run_dir: Path
    env_name: str
    env_config: dict[str, Any]
    algo: str
    seed: int
    policies: list[Any]  # Policy, in agent-index order
    metrics_csv: Path


def scenario_of(run: Run, **overrides: Any) -> Scenario:
    """The scenario ``run`` was trained on (its env and env config), with ``overrides`` merged in."""
    return make_scenario(run.env_name, **deep_merge(run.env_config, overrides))
