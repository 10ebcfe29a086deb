"""The double lane change (C2, C2-fixed).

This package will hold the highway-env scenario and its registered Gymnasium ids (see
the lane-change issue); today it holds the scenario on the shared core.

* :func:`make_scenario` – the scenario object;
* :func:`batched_env` – the batched twin for training.
"""

from __future__ import annotations

from typing import Any

from lanechange.scenario import AGENT_COLOURS, LaneChangeConfig, LaneChangeScenario
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.config import from_dict

__all__ = ["AGENT_COLOURS", "LaneChangeConfig", "LaneChangeScenario", "batched_env", "make_scenario"]


def make_scenario(variant: str = "C2", **config: Any) -> LaneChangeScenario:
    """The C2 / C2-fixed scenario with ``config`` overrides (validated; unknown keys raise)."""
    return LaneChangeScenario.from_config(from_dict(LaneChangeConfig, {"variant": variant, **config}))


def batched_env(
    variant: str = "C2", num_envs: int = 1, *, solo: bool = False, seed: int | None = None, **config: Any
) -> BatchedMultiAgentEnv:
    """Batched training env of C2 or C2-fixed."""
    return BatchedMultiAgentEnv(make_scenario(variant, **config), num_envs, solo=solo, seed=seed)
