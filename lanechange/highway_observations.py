"""Observation types of the lane change's highway-env host.

``config={"observation": {...}}`` picks one (checked by
:func:`lanechange.highway_config.check_observation`):

* ``{"type": "MultiAgentObservation", "observation_config": {"type": "PaperObservation"}}``
  (the default): the paper's observation (:mod:`simcore.observation`: own 6, goal 4,
  7 per other car), one float32 vector per car, as a tuple (:class:`PaperObservations`);
* ``{"type": "PaperObservation"}``: the first car's (``bottom``) vector alone
  (:class:`PaperObservation`), as highway-env observes ``env.vehicle``;
* ``{"type": "Kinematics", ...}`` and ``{"type": "OccupancyGrid", ...}``: highway-env's own
  :class:`~highway_env.envs.common.observation.KinematicObservation` and
  :class:`~highway_env.envs.common.observation.OccupancyGridObservation`, observed by the
  first car; inside ``MultiAgentObservation`` highway-env's own
  :class:`~highway_env.envs.common.observation.MultiAgentObservation` gives one per car.
  They read highway-env's objects: ``env.road`` (lanes, ``road.vehicles`` and
  ``road.objects``, where the goals are landmarks), the learned cars
  (:class:`~lanechange.vehicle.KernelVehicle`, positions in metres on highway-env's
  screen frame) and highway-env's other vehicles. :class:`HighwayObservation` builds them
  with highway-env's ``observation_factory`` and, before each observation, refreshes the
  learned cars' lane indices and hides the learned cars that reached their goal or broke
  (they have left the core's world, see :func:`lanechange.road_users.live_road`).
  Without a ``features_range`` they normalise with ranges fitted to this road
  (:func:`fitted_ranges`) instead of highway-env's, which assume 4 m lanes and 40 m/s.

The paper's observation is computed by the core's world step with its noise; highway-env's
observations are computed by highway-env from the exact poses (no noise), in its own
units and normalisation (``docs/highway-env.md``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from highway_env.envs.common.observation import ObservationType, observation_factory

from lanechange.highway_config import MULTI_OBSERVATION, PAPER_OBSERVATION
from lanechange.road_users import live_road
from simcore.adapters import observation_space

if TYPE_CHECKING:
    from lanechange.highway_host import LaneChangeEnv


class PaperObservations(ObservationType):  # type: ignore[misc]
    """The paper's observation, one float32 vector per car, as a tuple."""

    def __init__(self, env: LaneChangeEnv) -> None:
        super().__init__(env)
        box = observation_space(env.world.layout.size, env.scenario)
        self._space = spaces.Tuple([box for _ in range(env.world.num_agents)])

    def space(self) -> spaces.Tuple:
        return self._space

    def observe(self) -> tuple[np.ndarray, ...]:
        obs = self.env.world.obs[0].astype(np.float32)
        return tuple(obs)


class PaperObservation(ObservationType):  # type: ignore[misc]
    """The paper's observation of the first car (``env.vehicle``) alone."""

    def __init__(self, env: LaneChangeEnv) -> None:
        super().__init__(env)
        self._space = observation_space(env.world.layout.size, env.scenario)

    def space(self) -> spaces.Box:
        return self._space

    def observe(self) -> np.ndarray:
        index = self.env.controlled_vehicles.index(self.observer_vehicle)
        return self.env.world.obs[0, index].astype(np.float32)


def fitted_ranges(env: LaneChangeEnv, config: Mapping[str, Any]) -> dict[str, Any]:
    """``config`` with a ``features_range`` fitted to the lane change's road if none is given.

    highway-env's default ranges assume its own roads (4 m lanes, 40 m/s cars): x within
    200 m, y within 4 m per lane, speeds within 80 m/s. Here lanes are ``lane_width *
    metres_per_unit`` wide (8 m by default) and cars reach ``v_max * metres_per_unit``
    (8 m/s), so those ranges would clip the first car's own y and squash every speed to
    about 0.1. The same rules with the lane change's sizes: x within the road length, y
    within the road width, speeds within twice the top speed (metres, m/s)."""
    if config["type"] == MULTI_OBSERVATION:
        return {**config, "observation_config": fitted_ranges(env, config["observation_config"])}
    if config.get("features_range") is not None:
        return dict(config)
    length, width = env.road_size_m
    speed = 2.0 * env.scenario.kinematics.v_max * env.frame.metres_per_unit
    ranges = {"vx": [-speed, speed], "vy": [-speed, speed]}
    if config["type"] == "Kinematics":
        ranges |= {"x": [-length, length], "y": [-width, width]}
    return {**config, "features_range": ranges}


class HighwayObservation(ObservationType):  # type: ignore[misc]
    """highway-env's own observation (``self.observation``) of the learned cars."""

    def __init__(self, env: LaneChangeEnv, config: Mapping[str, Any]) -> None:
        super().__init__(env)
        self.observation = observation_factory(env, fitted_ranges(env, config))

    def space(self) -> spaces.Space:
        return self.observation.space()

    def observe(self) -> Any:
        env = self.env
        for car in env.controlled_vehicles:
            car.on_state_update()  # the world step moved the rows; highway-env reads lane indices
        with live_road(env, env.world.active[0]):
            return self.observation.observe()


def make_observation(env: LaneChangeEnv, config: Mapping[str, Any]) -> ObservationType:
    """The observation type of a checked ``observation`` config."""
    if config["type"] == MULTI_OBSERVATION and config["observation_config"]["type"] == PAPER_OBSERVATION:
        return PaperObservations(env)
    if config["type"] == PAPER_OBSERVATION:
        return PaperObservation(env)
    return HighwayObservation(env, config)
