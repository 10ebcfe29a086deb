"""Frames of any one-env lane-change world, drawn by highway-env's viewer.

The PettingZoo and Gymnasium views (:mod:`simcore.adapters`) run their own
:class:`~simcore.batched_env.BatchedMultiAgentEnv`; :class:`WorldRenderer` is the
``render_fn`` they call. It keeps one render-only :class:`~lanechange.highway_host.LaneChangeEnv`
whose cars and goals view the given world's rows (:meth:`LaneChangeEnv.show_world`), so
every view of the lane change is drawn by the same highway-env scene.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from simcore.batched_env import BatchedMultiAgentEnv


class WorldRenderer:
    """``render_fn(world, trails) -> RGB frame [H, W, 3]`` for the adapters.

    Args:
        host_config: :class:`~lanechange.road.HostConfig` overrides (e.g. ``screen_width``).
    """

    def __init__(self, host_config: Mapping[str, Any] | None = None) -> None:
        self.host_config = dict(host_config or {})
        self._host: Any = None

    def __call__(self, world: BatchedMultiAgentEnv, trails: list[np.ndarray]) -> np.ndarray:
        if self._host is None:
            from lanechange.highway_host import LaneChangeEnv
            from lanechange.scenario import TRAFFIC_CONFIG_FIELDS

            task = dataclasses.asdict(world.scenario.config)  # type: ignore[attr-defined]
            # the viewer shows the world's road users (its entity batch); it brings none of its own
            task.update(dict.fromkeys(TRAFFIC_CONFIG_FIELDS))
            self._host = LaneChangeEnv(config={**task, **self.host_config}, render_mode="rgb_array")
        self._host.show_world(world, trails)
        frame: np.ndarray = self._host.render()
        return frame

    def close(self) -> None:
        if self._host is not None:
            self._host.close()
            self._host = None
