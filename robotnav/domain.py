"""Multi-robot navigation as a :class:`simcore.domain.Domain` (entry point ``robotnav`` of ``iamarl.domains``).

:data:`DOMAIN` delegates to the package's entry points (:func:`robotnav.make_scenario`,
:func:`robotnav.parallel_env`, :func:`robotnav.batched_env`); its renderer is the
matplotlib one of :mod:`robotnav.render` (no options).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import robotnav
from robotnav.scenario import AGENT_COLOURS, MIXTURE_AGENTS, MIXTURES, VARIANT_AGENTS
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.domain import RenderFn
from simcore.scenario import Scenario


@dataclass(frozen=True)
class RobotNavDomain:
    """R2, R3 and R4 (see :mod:`robotnav`)."""

    name: str = "robotnav"
    variants: tuple[str, ...] = (*VARIANT_AGENTS, *MIXTURES)
    agent_colours: Mapping[str, str] = field(default_factory=lambda: dict(AGENT_COLOURS))

    def make_scenario(self, variant: str, **config: Any) -> Scenario:
        return robotnav.make_scenario(variant, **config)

    def agent_names(self, variant: str) -> tuple[str, ...]:
        if variant in MIXTURES:
            return MIXTURE_AGENTS
        if variant not in VARIANT_AGENTS:
            raise ValueError(f"unknown robotnav variant {variant!r}; choose one of {[*VARIANT_AGENTS, *MIXTURES]}")
        return VARIANT_AGENTS[variant]

    def parallel_env(self, variant: str, render_mode: str | None = None, **config: Any) -> Any:
        return robotnav.parallel_env(variant, render_mode=render_mode, **config)

    def batched_env(
        self, variant: str, num_envs: int = 1, *, solo: bool = False, seed: int | None = None, **config: Any
    ) -> BatchedMultiAgentEnv:
        return robotnav.batched_env(variant, num_envs, solo=solo, seed=seed, **config)

    def renderer(self, scenario: Scenario, **options: Any) -> RenderFn:
        from robotnav.render import render_frame

        if options:
            raise ValueError(f"the robotnav renderer takes no options, got {sorted(options)}")
        return render_frame


DOMAIN = RobotNavDomain()
