"""The lane change as a :class:`simcore.domain.Domain` (entry point ``lanechange`` of ``iamarl.domains``).

:data:`DOMAIN` delegates to the package's entry points (:func:`lanechange.make_scenario`,
:func:`lanechange.parallel_env`, :func:`lanechange.batched_env`); its renderer draws frames
with highway-env's viewer (:class:`lanechange.render.WorldRenderer`), taking the rendering
fields of :class:`lanechange.road.HostConfig` as options.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import lanechange
from lanechange.scenario import AGENT_COLOURS, MIXTURES, VARIANTS, variant_agent_names
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.domain import RenderFn
from simcore.scenario import Scenario


@dataclass(frozen=True)
class LaneChangeDomain:
    """C2, C2-fixed, C3, C4, merge and the mixture C-mix (see :mod:`lanechange`)."""

    name: str = "lanechange"
    variants: tuple[str, ...] = VARIANTS + tuple(MIXTURES)
    agent_colours: Mapping[str, str] = field(default_factory=lambda: dict(AGENT_COLOURS))

    def make_scenario(self, variant: str, **config: Any) -> Scenario:
        return lanechange.make_scenario(variant, **config)

    def agent_names(self, variant: str) -> tuple[str, ...]:
        return variant_agent_names(variant)

    def parallel_env(self, variant: str, render_mode: str | None = None, **config: Any) -> Any:
        return lanechange.parallel_env(variant, render_mode=render_mode, **config)

    def batched_env(
        self, variant: str, num_envs: int = 1, *, solo: bool = False, seed: int | None = None, **config: Any
    ) -> BatchedMultiAgentEnv:
        return lanechange.batched_env(variant, num_envs, solo=solo, seed=seed, **config)

    def renderer(self, scenario: Scenario, **options: Any) -> RenderFn:
        from lanechange.render import WorldRenderer
        from lanechange.road import HostConfig
        from simcore.config import from_dict

        from_dict(HostConfig, options)  # validate now, not at the first frame
        renderer: RenderFn = WorldRenderer(options)
        return renderer


DOMAIN = LaneChangeDomain()
