"""Other highway-env vehicles on the lane change's road, as the world's entities.

:class:`RoadVehicles` is the highway-env host's :class:`~simcore.entities.EntityProvider`:
every vehicle on ``env.road.vehicles`` that is not one of the learned cars (for example
highway-env's own :class:`~highway_env.vehicle.behavior.IDMVehicle`, placed with
:meth:`lanechange.highway_host.LaneChangeEnv.add_vehicle` or appended by hand) is an
entity of the host's one-env world: the learned cars collide with it (kind
``"traffic"``) and see it among their K nearest others, through the same world step as in
the batched and SUMO hosts.

Each step, after the kernel moved the learned cars, the provider updates the learned
cars' lane indices (so IDM and MOBIL treat them as leaders and followers), lets every
other vehicle ``act()`` (with the frozen learned cars, reached or broken, taken off the
road for that moment: in the core they have left the world) and then ``step(dt)`` in
highway-env's own order (all act, then all step), and reads their poses into the world.
Vehicles are highway-env Python objects, so this loops over them in Python; that is
highway-env's model, not a training path (training uses the batched twin).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

import numpy as np

from simcore.entities import EntityBatch, EntityError, EntityProvider
from simcore.kinematics import HEADING, STATE_DIM, V, X, Y, wrap_angle

if TYPE_CHECKING:
    from lanechange.highway_host import LaneChangeEnv


def other_vehicles(env: LaneChangeEnv) -> list[Any]:
    """The road's vehicles that are not learned cars, in road order."""
    learned = {id(v) for v in env.controlled_vehicles}
    return [v for v in env.road.vehicles if id(v) not in learned]


@contextmanager
def live_road(env: LaneChangeEnv, live: np.ndarray, others: list[Any] | None = None) -> Iterator[None]:
    """For the time of the block, ``env.road.vehicles`` holds only the learned cars where
    ``live`` (``[N]`` bool) is True, then the other vehicles (``others``, default: every
    non-learned vehicle on the road): a frozen car has left the core's world, so neither
    highway-env's drivers nor its observations should see it."""
    road = env.road
    everyone = road.vehicles
    cars = env.controlled_vehicles
    if others is None:
        others = other_vehicles(env)
    road.vehicles = [car for car, on in zip(cars, live, strict=True) if on] + others
    try:
        yield
    finally:
        road.vehicles = everyone


class RoadVehicles(EntityProvider):
    """The non-learned vehicles of a :class:`~lanechange.highway_host.LaneChangeEnv`'s road."""

    observed = True

    def __init__(self, env: LaneChangeEnv, capacity: int) -> None:
        self.env = env
        self.capacity = capacity

    def others(self) -> list[Any]:
        """The road's vehicles that are not learned cars, in road order."""
        return other_vehicles(self.env)

    def reset(self, starts: np.ndarray, goals: np.ndarray, rows: np.ndarray, out: EntityBatch) -> None:
        self.write(out)

    def step(self, state: np.ndarray, moving: np.ndarray, out: EntityBatch) -> None:
        env = self.env
        others = self.others()
        if others:
            for car in env.controlled_vehicles:
                car.on_state_update()
            with live_road(env, moving[0], others):
                for vehicle in others:
                    vehicle.act()
            dt = env.scenario.kinematics.dt
            for vehicle in others:
                vehicle.step(dt)
        self.write(out, others)

    def write(self, out: EntityBatch, others: list[Any] | None = None) -> None:
        """The other vehicles' poses, speeds and sizes in paper units into env 0 of ``out``."""
        others = self.others() if others is None else others
        if len(others) > self.capacity:
            raise EntityError(
                f"{len(others)} other vehicles on the road exceed the host's entity_capacity {self.capacity}; "
                f"make the env with config={{'entity_capacity': {len(others)}}} or more"
            )
        if not others:
            out.clear()
            return
        frame = self.env.frame
        s = frame.metres_per_unit
        state = np.zeros((len(others), STATE_DIM))
        x, y = frame.paper_position(np.array([v.position for v in others], dtype=np.float64))
        state[:, X], state[:, Y] = x, y
        state[:, V] = np.array([v.speed for v in others]) / s
        state[:, HEADING] = wrap_angle(-np.array([v.heading for v in others], dtype=np.float64))
        half_length = np.array([v.LENGTH for v in others]) / (2.0 * s)
        half_width = np.array([v.WIDTH for v in others]) / (2.0 * s)
        out.write(0, state, half_length, half_width)
