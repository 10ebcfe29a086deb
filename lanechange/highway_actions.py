"""Action types of the lane change's highway-env host, and the map from highway-env's
continuous action onto the bicycle's inputs.

``config={"action": {...}}`` picks one (checked by :func:`lanechange.highway_config.check_action`):

* ``{"type": "MultiAgentAction", "action_config": {"type": "PaperAction"}}`` (the default):
  the paper's action per car, normalised ``(acceleration, angular acceleration)`` in
  ``[-1, 1]^2`` (values outside are clipped by the world and counted in
  ``info["clipped_actions"]``), as a tuple or an array ``[N, 2]`` (N cars);
* ``{"type": "ContinuousAction", ...}``: highway-env's
  :class:`~highway_env.envs.common.action.ContinuousAction`, ``[acceleration, steering]``
  in ``[-1, 1]`` mapped by highway-env onto ``acceleration_range`` (m/s²) and
  ``steering_range`` (front-wheel angle, rad), then by :func:`bicycle_controls` onto the
  bicycle's inputs;
* a per-car type alone (``PaperAction``, ``ContinuousAction``) drives the first car
  (``bottom``, highway-env's ``env.vehicle``); the other cars keep their last controls
  (zero after a reset: it stays at its start), as highway-env's other controlled vehicles
  keep their last action. ``MultiAgentAction`` of one drives every car
  (:class:`MultiCarAction`, a tuple or an array with one row per car).

The map (:func:`bicycle_controls`). The bicycle's state holds its steering ``w`` (the
front-wheel angle is ``w * max_steer``) and its inputs are rates (:mod:`simcore.kinematics`).
highway-env's action is an acceleration and a steering *angle*, so:

* acceleration ``a`` m/s²  ->  ``a / (max_acceleration * metres_per_unit)``;
* steering angle ``delta`` rad (highway-env's frame, whose y axis points down, so a
  positive angle turns the car towards +y on the screen)  ->  the target
  ``w* = -delta / max_steer`` in the paper's frame, reached as fast as the steering rate
  allows: ``clip((w* - w) / (max_angular_acceleration * dt), -1, 1)``. Within the rate
  limit the car steers at ``delta`` during the step; a larger change takes several steps
  (a steering servo; highway-env's own kinematic car sets the angle at once).

The default ranges are the bicycle's limits (``+-max_acceleration * metres_per_unit``
m/s², ``+-max_steer * w_max`` rad), so ``[-1, 1]`` spans what the car can do; wider
ranges are refused (:func:`lanechange.highway_config.continuous_ranges`). The paper's
action noise is added to the mapped inputs, as to every action.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from highway_env.envs.common.action import ActionType, ContinuousAction, MultiAgentAction

from lanechange.highway_config import MULTI_ACTION, PAPER_ACTION, continuous_ranges
from lanechange.vehicle import KernelVehicle
from simcore.adapters import action_space
from simcore.kinematics import KinematicsConfig, W

if TYPE_CHECKING:
    from lanechange.highway_host import LaneChangeEnv


def bicycle_controls(
    acceleration: float, steering: float, state: np.ndarray, kinematics: KinematicsConfig, metres_per_unit: float
) -> np.ndarray:
    """The bicycle's normalised ``(acceleration, angular acceleration)`` for highway-env's
    ``acceleration`` (m/s²) and ``steering`` angle (rad, highway-env's frame) at ``state``
    (the car's paper-unit row); see the module docstring."""
    target = -steering / kinematics.max_steer
    rate = (target - state[W]) / (kinematics.max_angular_acceleration * kinematics.dt)
    return np.array([acceleration / (kinematics.max_acceleration * metres_per_unit), min(max(rate, -1.0), 1.0)])


class PaperAction(ActionType):  # type: ignore[misc]
    """The paper's ``(acceleration, angular acceleration)`` of one car (default: the first)."""

    def __init__(self, env: LaneChangeEnv, **config: Any) -> None:
        super().__init__(env)
        self._space = action_space()

    def space(self) -> spaces.Box:
        return self._space

    @property
    def vehicle_class(self) -> type:
        return KernelVehicle

    def act(self, action: Any) -> None:
        self.controlled_vehicle.act(action)


class BicycleContinuousAction(ContinuousAction):  # type: ignore[misc]
    """highway-env's ``ContinuousAction`` on a :class:`~lanechange.vehicle.KernelVehicle`:
    highway-env maps ``[-1, 1]`` onto its ranges, :func:`bicycle_controls` onto the bicycle."""

    def __init__(self, env: LaneChangeEnv, **config: Any) -> None:
        acceleration_range, steering_range = continuous_ranges(
            config, env.scenario.kinematics, env.frame.metres_per_unit
        )
        options = {k: v for k, v in config.items() if k not in ("type", "acceleration_range", "steering_range")}
        super().__init__(env, acceleration_range=acceleration_range, steering_range=steering_range, **options)

    @property
    def vehicle_class(self) -> type:
        return KernelVehicle

    def act(self, action: Any) -> None:
        arr = np.asarray(action, dtype=np.float64)
        if arr.shape != (self.size,):
            raise ValueError(f"a ContinuousAction has shape ({self.size},), got {arr.shape}")
        command = self.get_action(arr)  # highway-env's: finite check, clip, map onto the ranges
        vehicle = self.controlled_vehicle
        vehicle.act(
            bicycle_controls(
                command["acceleration"], command["steering"], vehicle.paper_state, self.env.scenario.kinematics,
                self.env.frame.metres_per_unit,
            )
        )
        self.last_action = action


PER_CAR: dict[str, type] = {PAPER_ACTION: PaperAction, "ContinuousAction": BicycleContinuousAction}


class MultiCarAction(MultiAgentAction):  # type: ignore[misc]
    """highway-env's ``MultiAgentAction`` over the lane change's per-car types: one action
    per car, as a tuple (highway-env's form) or an array with one row per car."""

    def __init__(self, env: LaneChangeEnv, action_config: Mapping[str, Any], **config: Any) -> None:
        ActionType.__init__(self, env)  # highway-env's __init__ would use its own factory
        self.action_config = dict(action_config)
        self.agents_action_types = []
        for vehicle in env.controlled_vehicles:
            action_type = PER_CAR[action_config["type"]](env, **action_config)
            action_type.controlled_vehicle = vehicle
            self.agents_action_types.append(action_type)

    @property
    def vehicle_class(self) -> type:
        return KernelVehicle

    def act(self, action: Any) -> None:
        types = self.agents_action_types
        if isinstance(action, np.ndarray):
            if action.ndim != 2 or len(action) != len(types):
                raise ValueError(f"an action array must have one row per car, ({len(types)}, size); got {action.shape}")
        elif not isinstance(action, (tuple, list)) or len(action) != len(types):
            raise ValueError(
                f"the action must be a tuple of {len(types)} actions, one per car "
                f"{list(self.env.world.agent_names)}; got {action!r}"
            )
        for agent_action, action_type in zip(action, types, strict=True):
            action_type.act(agent_action)


def make_action(env: LaneChangeEnv, config: Mapping[str, Any]) -> ActionType:
    """The action type of a checked ``action`` config."""
    if config["type"] == MULTI_ACTION:
        return MultiCarAction(env, config["action_config"])
    return PER_CAR[config["type"]](env, **config)

