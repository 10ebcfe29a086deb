"""highway-env objects of the lane change: the kernel-driven car and the goal landmark.

:class:`KernelVehicle` is a highway-env :class:`~highway_env.vehicle.kinematics.Vehicle`
whose state *is* a row of a paper-unit state array (``[x, y, v, w, heading]``, see
:mod:`simcore.kinematics`): ``position``, ``heading`` and ``speed`` are properties that
read and write that row through a :class:`~lanechange.road.MetreFrame`, so a car never
has two copies of its state that could drift apart.

* ``act(controls)`` stores the normalised ``(acceleration, angular acceleration)`` in the
  vehicle's control row (in the lane-change host that row is the host's action batch).
* ``step(dt)`` advances the row with :func:`simcore.kinematics.advance`, the same kernel
  the batched env and the SUMO host use. ``w`` is the normalised steering command: the
  front-wheel angle is ``w * max_steer`` and the bicycle geometry (``lf``, ``lr``) turns
  it into a slip angle and a yaw rate (details in :mod:`simcore.kinematics`).

``step`` runs when highway-env's own ``Road.step`` drives the car (e.g. a
``KernelVehicle`` placed on any highway-env road). The lane-change host instead advances
all cars' rows in one call of the same kernel inside its
:class:`~simcore.batched_env.BatchedMultiAgentEnv` world, which also adds the paper's
noise and applies its rules; a vehicle stepped alone gets no noise and no rules.
highway-env's crash "impact" physics does not apply: the model is kinematic.

:class:`GoalLandmark` is a highway-env :class:`~highway_env.vehicle.objects.Landmark`
whose position is a row of a goals array, drawn in its car's colour.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from highway_env.road.road import Road
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark

from lanechange.road import MetreFrame
from simcore.kinematics import HEADING, STATE_DIM, KinematicsConfig, V, W, X, Y, advance

Colour = tuple[int, int, int]


class KernelVehicle(Vehicle):  # type: ignore[misc]
    """A highway-env car stepped by the shared bicycle kernel (see module docstring).

    Args:
        road: the highway-env road.
        state: ``[5]`` float64 row in paper units, viewed (not copied); a fresh row is
            made if None.
        controls: ``[2]`` float64 row the vehicle's actions are written into (viewed);
            a fresh row is made if None.
        kinematics: the bicycle limits (``model`` must be ``"bicycle"``).
        frame: the paper-to-metre map.
        length, width: footprint in paper units.
        color: RGB colour highway-env's viewer draws the car in.
    """

    def __init__(
        self,
        road: Road | None,
        state: np.ndarray | None,
        kinematics: KinematicsConfig,
        frame: MetreFrame,
        *,
        controls: np.ndarray | None = None,
        length: float = 0.6,
        width: float = 0.3,
        color: Colour | None = None,
    ) -> None:
        if kinematics.model != "bicycle":
            raise ValueError(f"KernelVehicle needs kinematics.model = 'bicycle', got {kinematics.model!r}")
        self._state = np.zeros(STATE_DIM) if state is None else state
        self._controls = np.zeros(2) if controls is None else controls
        if self._state.shape != (STATE_DIM,) or self._controls.shape != (2,):
            raise ValueError(
                f"state must have shape (5,) and controls (2,), got {self._state.shape} and {self._controls.shape}"
            )
        self.kinematics = kinematics
        self.frame = frame
        self.LENGTH = length * frame.metres_per_unit
        self.WIDTH = width * frame.metres_per_unit
        if color is not None:
            self.color = color
        # highway-env's constructor assigns position, heading and speed; a round trip through
        # metres is not exact for every scale, so those writes must not touch the state row
        self._writable = False
        x, y = self._state[X], self._state[Y]
        super().__init__(road, frame.position(x, y), -self._state[HEADING], self._state[V] * frame.metres_per_unit)
        self._writable = True
        self._sync_action()

    # --- the state row seen in highway-env's units --------------------------------
    @property
    def position(self) -> np.ndarray:
        return self.frame.position(self._state[X], self._state[Y])

    @position.setter
    def position(self, value: Any) -> None:
        if self._writable:
            self._state[X], self._state[Y] = self.frame.paper_position(value)

    @property
    def heading(self) -> float:
        return float(-self._state[HEADING])

    @heading.setter
    def heading(self, value: float) -> None:
        if self._writable:
            self._state[HEADING] = -float(value)

    @property
    def speed(self) -> float:
        return float(self._state[V] * self.frame.metres_per_unit)

    @speed.setter
    def speed(self, value: float) -> None:
        if self._writable:
            self._state[V] = float(value) / self.frame.metres_per_unit

    @property
    def paper_state(self) -> np.ndarray:
        """The ``[x, y, v, w, heading]`` row in paper units (a view)."""
        return self._state

    @property
    def controls(self) -> np.ndarray:
        """The normalised ``(acceleration, angular acceleration)`` row (a view)."""
        return self._controls

    # --- highway-env's vehicle interface ------------------------------------------
    def act(self, action: Any = None) -> None:
        """Store normalised ``(acceleration, angular acceleration)``; None keeps the last."""
        if action is None:
            return
        arr = np.asarray(action, dtype=np.float64)
        if arr.shape != (2,):
            raise ValueError(f"a KernelVehicle action is (acceleration, angular acceleration), got shape {arr.shape}")
        self._controls[:] = arr
        self._sync_action()

    def step(self, dt: float) -> None:
        """Advance the state row by ``dt`` seconds with :func:`simcore.kinematics.advance`."""
        config = self.kinematics
        if dt != config.dt:
            config = dataclasses.replace(config, dt=float(dt))
        advance(self._state[None], self._controls[None], config)  # [1, 5] views: the kernel works on batches
        self._sync_action()
        self.on_state_update()

    def clip_actions(self) -> None:
        """Nothing to clip: the kernel bounds v and w itself."""

    def _sync_action(self) -> None:
        # highway-env's viewer and trajectory predictor read a dict in metres and radians
        s = self.frame.metres_per_unit
        self.action = {
            "acceleration": float(self._controls[0] * self.kinematics.max_acceleration * s),
            "steering": float(-self._state[W] * self.kinematics.max_steer),
        }

    @classmethod
    def create_from(cls, vehicle: Vehicle) -> KernelVehicle:
        """A detached copy (its own state and control rows) of a KernelVehicle."""
        if not isinstance(vehicle, KernelVehicle):
            raise TypeError("KernelVehicle.create_from needs a KernelVehicle")
        return cls(
            vehicle.road,
            vehicle.paper_state.copy(),
            vehicle.kinematics,
            vehicle.frame,
            controls=vehicle.controls.copy(),
            length=vehicle.LENGTH / vehicle.frame.metres_per_unit,
            width=vehicle.WIDTH / vehicle.frame.metres_per_unit,
            color=getattr(vehicle, "color", None),
        )


class GoalLandmark(Landmark):  # type: ignore[misc]
    """A goal drawn as a highway-env landmark in its car's colour; its position is a view
    of a ``[2]`` paper-unit goal row."""

    def __init__(self, road: Road | None, goal: np.ndarray, frame: MetreFrame, radius: float, color: Colour) -> None:
        self._goal = goal
        self.frame = frame
        self.radius = radius
        self.color = color
        self.LENGTH = self.WIDTH = radius * frame.metres_per_unit
        self._writable = False  # as in KernelVehicle: the constructor's write must not touch the row
        super().__init__(road, frame.position(goal[0], goal[1]))
        self._writable = True

    @property
    def position(self) -> np.ndarray:
        return self.frame.position(self._goal[0], self._goal[1])

    @position.setter
    def position(self, value: Any) -> None:
        if self._writable:
            self._goal[0], self._goal[1] = self.frame.paper_position(value)
