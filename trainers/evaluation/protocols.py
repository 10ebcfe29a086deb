"""What evaluation needs of a trained policy and a run (structural types, no trainer import).

These mirror the trainer's ``trainers.policy.AgentPolicy`` and ``LoadedRun`` so that the
evaluation code (and its tests, with small fake policies) depends only on the interface;
``trainers.policy.load_run`` is imported only where a run folder is read from disk.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np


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
