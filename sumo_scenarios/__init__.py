"""The lane changes (C2, C2-fixed, C3, C4, merge) hosted in SUMO with background traffic, and scenario files.

================  ==========================================================
Import            ``import sumo_scenarios`` (never needs SUMO; SUMO is imported when
                  an env first resets)
Scenarios         shipped: ``C2``, ``C2-fixed``, ``C3``, ``C4`` (``lanechange/scenarios/*.toml``); or
                  a path to your own ``.toml`` (format: ``sumo_scenarios/README.md``)
Traffic levels    ``none``, ``light``, ``medium`` (about 20 vehicles), ``heavy``
Agents            the learned cars of the file's lane change (C2: ``bottom``, ``top``;
                  C4: ``bottom``, ``lower``, ``upper``, ``top``), SUMO ids ``learned.<agent>``
Action space      ``Box(-1, 1, (2,))``: normalised acceleration, steering rate
Observation       ``Box(-b, b, (10 + 7 K,))``: own (6), goal (4), others (7 per slot),
                  the lane change's layout (:mod:`simcore.observation`), K = N - 1
Arguments         ``scenario``, ``traffic``, ``backend`` (``"libsumo"`` or ``"traci"``),
                  ``gui`` (TraCI only: open ``sumo-gui``), ``cache_dir`` (generated
                  networks), and overrides: LaneChangeConfig fields (``max_steps=100``,
                  ``reward={"scale": 3}``) or scenario tables (``road={"speed_limit": 3}``;
                  the ``[traffic]`` table as ``traffic_config={"observe": True}``);
                  unknown keys raise
Version           v0: first release
================  ==========================================================

Entry points:

* :func:`parallel_env` – the PettingZoo ``ParallelEnv`` (:class:`~sumo_scenarios.env.SumoLaneChangeEnv`);
* :func:`load_scenario` – a validated :class:`~sumo_scenarios.scenario_file.ScenarioFile`,
  which also builds the lane change of the other hosts (``.lane_change``,
  ``.lanechange_overrides()``, ``.batched_env()``);
* :func:`ensure_network` – the cached SUMO network and routes of a scenario;
* ``iamarl sumo-eval RUN`` – trained policies in SUMO traffic (:mod:`evaluation.sumo`,
  the evaluation layer's SUMO plug-in).

With libsumo (the default) there is one simulation per process: ``close()`` an env
before making another, or use ``backend="traci"``.
"""

from __future__ import annotations

from typing import Any

from sumo_scenarios.backend import SumoError, SumoNotAvailableError
from sumo_scenarios.scenario_file import (
    TRAFFIC_LEVELS,
    ScenarioFile,
    ScenarioFileError,
    load_scenario,
    shipped_scenarios,
)

__all__ = [
    "TRAFFIC_LEVELS",
    "ScenarioFile",
    "ScenarioFileError",
    "SumoError",
    "SumoNotAvailableError",
    "ensure_network",
    "load_scenario",
    "parallel_env",
    "shipped_scenarios",
]


def ensure_network(scenario: str | ScenarioFile = "C2", cache_dir: str | None = None, *, force: bool = False) -> Any:
    """The generated (cached) network and routes of a scenario (name, path or object)."""
    from sumo_scenarios.network import ensure_network as _ensure

    sf = scenario if isinstance(scenario, ScenarioFile) else load_scenario(scenario)
    return _ensure(sf, cache_dir, force=force)


def parallel_env(
    scenario: str | ScenarioFile = "C2",
    traffic: str | None = None,
    backend: str = "libsumo",
    *,
    gui: bool = False,
    cache_dir: str | None = None,
    render_mode: str | None = None,
    traffic_config: dict[str, Any] | None = None,
    **config: Any,
) -> Any:
    """PettingZoo ``ParallelEnv`` of a lane-change scenario in SUMO traffic.

    ``scenario`` is a shipped name, a ``.toml`` path or a loaded :class:`ScenarioFile`;
    ``traffic`` a level of that file (``None``: the file's default); ``traffic_config``
    overrides the file's ``[traffic]`` table (e.g. ``{"observe": True}``); ``config`` the
    other overrides (see the table above).
    """
    from sumo_scenarios.env import SumoLaneChangeEnv

    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode must be None or 'rgb_array' (frames drawn by the project's highway-env "
                         f"viewer from the SUMO states; for SUMO's own GUI pass backend='traci', gui=True), "
                         f"got {render_mode!r}")
    if traffic_config is not None:
        config = {**config, "traffic": traffic_config}
    if isinstance(scenario, ScenarioFile):
        if config:
            raise ValueError("pass overrides with a scenario name or path, not with a loaded ScenarioFile")
        sf = scenario
    else:
        sf = load_scenario(scenario, config)
    return SumoLaneChangeEnv(sf, traffic, backend, gui=gui, cache_dir=cache_dir, render_mode=render_mode)
