"""R2 / R3 / R4 multi-robot navigation on the shared core (unicycle robots, no physics engine).

================  ==========================================================
Import            ``import robotnav``
Agents            R2: ``left``, ``right``; R3: ``left``, ``right``, ``bottom``; R4: ``left``,
                  ``right``, ``bottom``, ``top`` (four robots crossing, each to the goal
                  opposite its start; see :mod:`robotnav.scenario`)
Action space      ``Box(-1, 1, (2,))``: normalised acceleration, angular acceleration
Observation       ``Box(-b, b, (10 + 7 K,), float32)`` with ``b = 2 half_size + 1``: own (6),
                  goal (4), others (7 per slot), see :mod:`simcore.observation`; the
                  single-agent views observe own and goal only, ``(10,)``
Render modes      ``"rgb_array"``: matplotlib (Agg) frames, see :mod:`robotnav.render`
Arguments         every field of :class:`robotnav.scenario.RobotNavConfig`, nested tables
                  as dicts (e.g. ``reward={"scale": 3}``); unknown keys raise
Gymnasium ids     ``robotnav/R2-solo-v0``, ``robotnav/R3-solo-v0``, ``robotnav/R4-solo-v0``
                  (one agent, solo; pass ``agent="left"`` etc.)
Solo goals        drawn from all goals (the paper's ``g ~ G``; R4: four), so about 15 % of
                  solo starts lie within reach of their goal and end at the first step;
                  ``solo_min_goal_distance=0.4`` (opt-in) draws only goals that need
                  driving (see :mod:`robotnav.scenario`)
Version           v0: first release
================  ==========================================================

Entry points:

* :func:`parallel_env` – the PettingZoo ``ParallelEnv``;
* :func:`batched_env` – the :class:`~simcore.batched_env.BatchedMultiAgentEnv` for training;
* :func:`make_scenario` – the scenario object itself;
* :data:`robotnav.domain.DOMAIN` – all of the above as a :class:`simcore.domain.Domain`
  (found by the core through the ``iamarl.domains`` entry point ``robotnav``).
"""

from __future__ import annotations

from typing import Any

import gymnasium

from robotnav.scenario import (
    AGENT_COLOURS,
    MIXTURE_AGENTS,
    MIXTURES,
    VARIANT_AGENTS,
    RobotNavConfig,
    RobotNavScenario,
)
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.config import from_dict
from simcore.mixture import MixtureScenario, mixture

__all__ = [
    "AGENT_COLOURS",
    "RobotNavConfig",
    "RobotNavScenario",
    "batched_env",
    "make_scenario",
    "parallel_env",
    "single_agent_env",
]


def make_scenario(variant: str = "R3", **config: Any) -> RobotNavScenario | MixtureScenario:
    """The R2 / R3 / R4 scenario with ``config`` overrides (validated; unknown keys raise), or the
    mixture ``R-mix`` of R2, R3 and R4 (``config`` applies to each; :mod:`simcore.mixture`)."""
    if variant in MIXTURES:
        return mixture(variant, [make_scenario(name, **config) for name in MIXTURES[variant]],
                       agent_names=MIXTURE_AGENTS)
    return RobotNavScenario.from_config(from_dict(RobotNavConfig, {"variant": variant, **config}))


def _render(env: BatchedMultiAgentEnv, trails: list[Any]) -> Any:
    from robotnav.render import render_frame

    return render_frame(env, trails)


def parallel_env(variant: str = "R3", render_mode: str | None = None, **config: Any) -> Any:
    """PettingZoo ``ParallelEnv`` of R2, R3 or R4."""
    from simcore.adapters import ParallelView

    scenario = make_scenario(variant, **config)
    render = None if isinstance(scenario, MixtureScenario) else _render  # a mixture is not drawn
    return ParallelView(scenario, render_mode=render_mode, render_fn=render, name=f"robotnav_{variant}_v0")


def single_agent_env(
    variant: str = "R3", agent: str | int = 0, render_mode: str | None = None, **config: Any
) -> Any:
    """Gymnasium env: one robot alone (solo mode), observing own state and goal."""
    from simcore.adapters import SingleAgentView

    return SingleAgentView(make_scenario(variant, **config), agent, render_mode=render_mode, render_fn=_render)


def batched_env(
    variant: str = "R3", num_envs: int = 1, *, solo: bool = False, seed: int | None = None, **config: Any
) -> BatchedMultiAgentEnv:
    """Batched training env of R2, R3 or R4."""
    return BatchedMultiAgentEnv(make_scenario(variant, **config), num_envs, solo=solo, seed=seed)


for _variant in VARIANT_AGENTS:
    _id = f"robotnav/{_variant}-solo-v0"
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point="robotnav:single_agent_env", kwargs={"variant": _variant})
