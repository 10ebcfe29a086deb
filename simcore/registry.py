"""Scenarios and batched envs by env name, the one place a run's ``(env name, env config)`` becomes a world.

``make_scenario("C2-fixed", **config)`` and ``make_batched("R3", num_envs, ...)`` find the
env's domain in the registry of :mod:`simcore.domain` (entry points, loaded lazily), so the
core names no domain package. :data:`ENVIRONMENTS` is the live ``{env name: domain name}``
view of that registry (for command-line choices and config validation).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from simcore.batched_env import BatchedMultiAgentEnv
from simcore.domain import EnvNames, domain_of
from simcore.scenario import Scenario

ENVIRONMENTS: Mapping[str, str] = EnvNames()


def make_scenario(name: str, **config: Any) -> Scenario:
    """Build the named scenario; ``config`` overrides its domain config.

    An unknown name raises :class:`~simcore.domain.DomainError` (a ``ValueError``) listing the known ones.
    """
    return domain_of(name).make_scenario(name, **config)


def make_batched(
    name: str, num_envs: int, *, solo: bool = False, seed: int | None = None, **config: Any
) -> BatchedMultiAgentEnv:
    """Batched env of the named scenario."""
    return BatchedMultiAgentEnv(make_scenario(name, **config), num_envs, solo=solo, seed=seed)
