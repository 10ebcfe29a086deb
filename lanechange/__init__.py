"""The lane changes (C2, C2-fixed, C3, C4, merge): a highway-env scenario and its batched twin.

Two cars (C2, C2-fixed; paper, Section IV-B), three (C3) or four (C4) cross each other's
lanes to reach goals at the right end of a straight road; in the merge, a lane ends half way
and its car must merge across the other's path (rules, the N-car definition, road segments
and open decisions in :mod:`lanechange.scenario`).

=====================  ==============================================================
Import                 ``import lanechange`` (registers the Gymnasium ids below)
Variants               ``C2`` (random non-adjacent goal pair, random starts in the
                       left quarters), ``C2-fixed`` (goals on lanes 1 and 3, start
                       randomness only along +x), ``C3``, ``C4`` (three / four cars
                       that reverse their lane order, C2-fixed-style starts; any list
                       of cars with ``cars=[{"name": ..., "start_lane": ...,
                       "goal_lane": ...}, ...]``), ``merge`` (the top of four lanes
                       ends at x = 6; any road with ``segments=[{"length": ...,
                       "lanes": ...}, ...]``); any variant on a curved road with
                       ``curvature=k`` (1 / radius; > 0 bends left)
Agents                 C2, C2-fixed: ``bottom`` (orange), ``top`` (blue); C3:
                       ``bottom`` 0 -> 3, ``middle`` (green) 1 -> 2, ``top`` 3 -> 0;
                       C4: ``bottom`` 0 -> 3, ``lower`` (green) 1 -> 2, ``upper``
                       (purple) 2 -> 1, ``top`` 3 -> 0; merge: ``ramp`` (orange) 3 -> 1,
                       ``main`` (blue) 1 -> 2 (start lane -> goal lane, 0 = bottom)
Action space           ``Box(-1, 1, (2,))`` per car: normalised acceleration and angular
                       acceleration; ``w`` is the steering command of the kinematic
                       bicycle (:mod:`simcore.kinematics`)
Observation space      ``Box(-b, b, (10 + 7 K,))`` per car (b = 25 by default; K = N - 1:
                       17 for C2, 24 for C3, 31 for C4): own (6), goal (4), each other
                       car (7), see :mod:`simcore.observation`
Reward                 the paper's, times 3 (:mod:`simcore.rules`)
Arguments              every field of :class:`~lanechange.scenario.LaneChangeConfig`
                       (nested tables as dicts, e.g. ``reward={"scale": 1}``) and, for
                       rendering, of :class:`~lanechange.road.HostConfig`; unknown keys
                       and out-of-range values raise
highway-env ids        ``lanechange/C2-v0``, ``lanechange/C2-fixed-v0``,
                       ``lanechange/C3-v0``, ``lanechange/C4-v0``, ``lanechange/merge-v0``
                       (``gymnasium.make(id, config={...}, render_mode=...)``; tuple
                       actions and observations, per-car rewards in
                       ``info["agents_rewards"]``; see :mod:`lanechange.highway_host`);
                       also highway-env's keys (``duration``, ``policy_frequency``,
                       ``lanes_count``, ``observation={"type": "Kinematics"}``, ...;
                       ``docs/highway-env.md``)
Single-agent ids       ``lanechange/C2-solo-v0``, ``lanechange/C2-fixed-solo-v0``,
                       ``lanechange/C3-solo-v0``, ``lanechange/C4-solo-v0``,
                       ``lanechange/merge-solo-v0`` (one car
                       alone, own state and goal only; ``agent="bottom"``, ``"top"``, ...)
Render modes           highway-env ids: ``"rgb_array"``, ``"human"``; views: ``"rgb_array"``
                       (all drawn by highway-env's viewer; headless with
                       ``SDL_VIDEODRIVER=dummy``)
Version                v0: first release
=====================  ==============================================================

Entry points:

* :func:`parallel_env` – the PettingZoo ``ParallelEnv``;
* :func:`single_agent_env` – one car alone as a Gymnasium env (the curriculum's solo stage);
* :func:`batched_env` – the :class:`~simcore.batched_env.BatchedMultiAgentEnv` for training
  (the same kernel, rules and noise streams as the highway-env host);
* :func:`make_scenario` – the scenario object itself;
* :class:`lanechange.highway_host.LaneChangeEnv` – the highway-env environment class;
* :data:`lanechange.domain.DOMAIN` – the scenarios, views and renderer as a
  :class:`simcore.domain.Domain` (found by the core through the ``iamarl.domains`` entry
  point ``lanechange``).

Background traffic (opt-in): ``batched_env("C2", 1024, traffic="medium")`` (any view or
host built from the config, too) adds the batched IDM/MOBIL traffic of that level of the
variant's scenario file (``lanechange/scenarios/<variant>.toml``, the file the SUMO host
reads); ``observe_traffic=True, num_observed_others=K, observation_radius=R`` let the cars
see their K nearest road users within R. See :mod:`simcore.traffic` and ``docs/traffic.md``.

Pictures of an episode (GIF and five-frame filmstrip): ``python -m lanechange.pictures``.
"""

from __future__ import annotations

from typing import Any

import gymnasium

from lanechange.scenario import (
    AGENT_COLOURS,
    MIXTURE_AGENTS,
    MIXTURES,
    VARIANTS,
    CarSpec,
    LaneChangeConfig,
    LaneChangeScenario,
)
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.config import from_dict
from simcore.mixture import MixtureScenario, mixture

__all__ = [
    "AGENT_COLOURS",
    "VARIANTS",
    "CarSpec",
    "LaneChangeConfig",
    "LaneChangeScenario",
    "batched_env",
    "make_scenario",
    "parallel_env",
    "single_agent_env",
]


def make_scenario(variant: str = "C2", **config: Any) -> LaneChangeScenario | MixtureScenario:
    """The C2 / C2-fixed / C3 / C4 / merge scenario with ``config`` overrides (validated; unknown keys raise),
    or the mixture ``C-mix`` of C2-fixed, C3 and C4 (``config`` applies to each; :mod:`simcore.mixture`)."""
    if variant in MIXTURES:
        parts = [make_scenario(name, **config) for name in MIXTURES[variant]]
        return mixture(variant, parts, agent_names=MIXTURE_AGENTS)
    return LaneChangeScenario.from_config(from_dict(LaneChangeConfig, {"variant": variant, **config}))


def _scenario_and_renderer(variant: str, config: dict[str, Any]) -> tuple[LaneChangeScenario | MixtureScenario, Any]:
    """The scenario and its renderer (None for a mixture, which has no single road to draw)."""
    from lanechange.domain import DOMAIN
    from lanechange.road import split_config

    task, host = split_config(config)
    scenario = make_scenario(variant, **task)
    if isinstance(scenario, MixtureScenario):
        if host:
            raise ValueError(f"{variant} is a mixture of tasks and is not drawn; host options {sorted(host)} "
                             "apply to its components (C2-fixed, C3, C4)")
        return scenario, None
    return scenario, DOMAIN.renderer(scenario, **host)


def parallel_env(variant: str = "C2", render_mode: str | None = None, **config: Any) -> Any:
    """PettingZoo ``ParallelEnv`` of a lane change (``config``: task and host fields)."""
    from simcore.adapters import ParallelView

    scenario, renderer = _scenario_and_renderer(variant, config)
    return ParallelView(scenario, render_mode=render_mode, render_fn=renderer, name=f"lanechange_{variant}_v0")


def single_agent_env(variant: str = "C2", agent: str | int = 0, render_mode: str | None = None, **config: Any) -> Any:
    """Gymnasium env: one car alone (solo mode), observing its own state and goal."""
    from simcore.adapters import SingleAgentView

    scenario, renderer = _scenario_and_renderer(variant, config)
    return SingleAgentView(scenario, agent, render_mode=render_mode, render_fn=renderer)


def batched_env(
    variant: str = "C2", num_envs: int = 1, *, solo: bool = False, seed: int | None = None, **config: Any
) -> BatchedMultiAgentEnv:
    """Batched training env of a lane change (``traffic="medium"`` etc. adds background traffic)."""
    return BatchedMultiAgentEnv(make_scenario(variant, **config), num_envs, solo=solo, seed=seed)


for _variant in VARIANTS:
    _id = f"lanechange/{_variant}-v0"
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point="lanechange.highway_host:LaneChangeEnv", kwargs={"variant": _variant})
    _solo_id = f"lanechange/{_variant}-solo-v0"
    if _solo_id not in gymnasium.registry:
        gymnasium.register(id=_solo_id, entry_point="lanechange:single_agent_env", kwargs={"variant": _variant})
