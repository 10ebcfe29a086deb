"""The four environments of the paper by name, for the trainer and the command line.

``make_scenario("C2-fixed", **config)`` and ``make_batched("R3", num_envs, ...)`` import
the domain package lazily, so the core stays free of domain imports.
"""

from __future__ import annotations

import importlib
from typing import Any

from simcore.batched_env import BatchedMultiAgentEnv
from simcore.scenario import Scenario

ENVIRONMENTS: dict[str, str] = {"C2": "lanechange", "C2-fixed": "lanechange", "R2": "robotnav", "R3": "robotnav"}


def make_scenario(name: str, **config: Any) -> Scenario:
    """Build the named scenario; ``config`` overrides its domain config."""
    if name not in ENVIRONMENTS:
        raise ValueError(f"unknown environment {name!r}; choose one of {sorted(ENVIRONMENTS)}")
    module = importlib.import_module(ENVIRONMENTS[name])
    scenario: Scenario = module.make_scenario(name, **config)
    return scenario


def make_batched(
    name: str, num_envs: int, *, solo: bool = False, seed: int | None = None, **config: Any
) -> BatchedMultiAgentEnv:
    """Batched env of the named scenario."""
    return BatchedMultiAgentEnv(make_scenario(name, **config), num_envs, solo=solo, seed=seed)
