"""The lane changes as a highway-env environment (``lanechange/C2-v0``, ``lanechange/C2-fixed-v0``, ``C3``, ``C4``).

:class:`LaneChangeEnv` subclasses highway-env's :class:`~highway_env.envs.common.abstract.AbstractEnv`:
a road of straight lanes (:func:`lanechange.road.make_road`), one controlled
:class:`~lanechange.vehicle.KernelVehicle` car per agent (C2: bottom, top; C3, C4: three, four) and one
:class:`~lanechange.vehicle.GoalLandmark` per car in the car's colour, rendered by
highway-env's viewer (:class:`lanechange.viewer.LaneChangeViewer`).

World state. The env owns a one-env :class:`~simcore.batched_env.BatchedMultiAgentEnv`
(``self.world``, ``autoreset=False``) of the same :class:`~lanechange.scenario.LaneChangeScenario`
the trainers use. Each car's state is a row of ``world.state`` (the vehicle's position,
heading and speed are views of it, in metres), each goal a row of ``world.goals``, and
each car's ``act`` writes into the action batch the world steps. A step is one call of
``world.step``: clip, action noise, the bicycle kernel, road-edge and car-car collisions,
the paper's reward, observations with noise. So this host and the batched twin
(``lanechange.batched_env``) draw the same random numbers in the same order and give the
same trajectories from the same seed and actions (``tests/lanechange/test_lanechange_parity.py``).

Other road users. Every vehicle on ``road.vehicles`` that is not a learned car (e.g.
highway-env's ``IDMVehicle``) is an entity of the world (:mod:`lanechange.road_users`):
the learned cars collide with it (collision kind ``"traffic"``, the road-edge penalty) and
see it among their K nearest others, in the world step shared with the batched and SUMO
hosts. Put them on the road per episode by overriding :meth:`LaneChangeEnv.create_road_users`
(called at every reset, like highway-env's ``_create_vehicles``), or after a reset with
:meth:`LaneChangeEnv.add_vehicle`; at most ``entity_capacity`` (host config, default 16)
at once. highway-env steps them (``act`` then ``step``) after the learned cars moved.

highway-env conventions (the whole mapping: ``docs/highway-env.md``):

* ``action``: by default (``{"type": "MultiAgentAction", "action_config": {"type":
  "PaperAction"}}``) a tuple with one ``(acceleration, angular acceleration)`` in
  ``[-1, 1]^2`` per car (values outside are clipped, as in the batched env), or an array
  ``[N, 2]``; highway-env's ``ContinuousAction`` is mapped onto the bicycle
  (:mod:`lanechange.highway_actions`); a per-car type alone drives the first car only;
* ``observation``: by default (``{"type": "MultiAgentObservation", "observation_config":
  {"type": "PaperObservation"}}``) a tuple with one float32 vector per car in the shared
  layout (:mod:`simcore.observation`: own 6, goal 4, 7 per other car; the float64 buffer is
  ``env.unwrapped.world.obs``); highway-env's own ``Kinematics`` and ``OccupancyGrid``
  classes, alone (the first car's) or in its ``MultiAgentObservation``
  (:mod:`lanechange.highway_observations`);
* ``reward``: the mean of the cars' rewards (as highway-env's multi-agent intersection);
  each car's own reward is ``info["agents_rewards"]``, its termination
  ``info["agents_terminated"]`` (highway-env's ``MultiAgentWrapper`` reads both);
* ``terminated``: no car is still driving (each reached its goal or broke); ``truncated``:
  ``max_steps`` reached with a car still driving. A car that reached or broke is frozen
  and no longer an obstacle; its later rewards are 0 and ``info["agents_active"]`` is False.

Seeding: ``reset(seed=s)`` re-seeds the world's generator with ``s`` exactly like
``BatchedMultiAgentEnv.reset(seed=s)``; ``reset()`` continues the stream.

Configuration: ``config`` is a flat dict of :class:`~lanechange.scenario.LaneChangeConfig`
fields (the task; nested tables such as ``reward`` as dicts, deep-merged),
:class:`~lanechange.road.HostConfig` fields (units and rendering) and highway-env's keys
(``duration``, ``policy_frequency``, ``simulation_frequency``, ``lanes_count``,
``observation``, ``action``, ...; translated by :mod:`lanechange.highway_config`);
``configure`` and ``reset(options={"config": ...})`` merge into the current config,
validated (a refused config changes nothing), and unknown keys raise. ``variant`` comes
from the Gymnasium id. ``env.config`` shows highway-env's keys with their real values
(``configure(env.config)`` round-trips) and the validated project configs under
``"lanechange"``.
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium
import numpy as np
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.vehicle.graphics import VehicleGraphics

from lanechange.highway_actions import make_action
from lanechange.highway_config import (
    DEFAULT_ACTION,
    DEFAULT_OBSERVATION,
    HighwaySettings,
    action_configs,
    continuous_ranges,
    resolve_vehicle_class,
    translate,
)
from lanechange.highway_observations import make_observation
from lanechange.road import HostConfig, MetreFrame, highway_lane_index, lane_longitudinal, make_road, split_config
from lanechange.road_users import RoadVehicles
from lanechange.scenario import AGENT_NAMES, VARIANTS, LaneChangeConfig, LaneChangeScenario, agent_colour
from lanechange.vehicle import GoalLandmark, KernelVehicle
from simcore.adapters import TrailRecorder
from simcore.batched_env import ACTION_DIM, BatchedMultiAgentEnv, check_seed
from simcore.config import ConfigError, from_dict


def rgb(colour: str) -> tuple[int, int, int]:
    """An 8-bit RGB triple of a matplotlib colour name (e.g. ``"tab:orange"``)."""
    from matplotlib.colors import to_rgb

    r, g, b = to_rgb(colour)
    return round(255 * r), round(255 * g), round(255 * b)


TRAFFIC_COLOUR = (170, 170, 170)
"""Other road users in frames of a shown world (light grey, unlike the learned cars' colours)."""


class LaneChangeEnv(AbstractEnv):  # type: ignore[misc]
    """A lane change (C2, C2-fixed, C3, C4, merge) hosted by highway-env (see the module docstring)."""

    metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array"], "render_fps": 10}  # noqa: RUF012 (gymnasium)
    viewer: Any
    action_type: Any
    observation_type: Any

    def __init__(
        self, config: dict[str, Any] | None = None, render_mode: str | None = None, variant: str | None = None
    ) -> None:
        if render_mode not in (None, "human", "rgb_array"):
            raise ValueError(f"render_mode must be None, 'human' or 'rgb_array', got {render_mode!r}")
        if variant is not None and variant not in VARIANTS:
            raise ConfigError(f"variant {variant!r} is not allowed; choose one of {list(VARIANTS)}")
        self._id_variant = variant
        self.lane_config = from_dict(LaneChangeConfig, {"variant": variant or "C2"})
        self.host_config = HostConfig()
        self.world: BatchedMultiAgentEnv = None  # type: ignore[assignment]  # set by configure
        self._scene_world: BatchedMultiAgentEnv | None = None  # the world the road objects view
        self.highway = HighwaySettings(copy.deepcopy(DEFAULT_OBSERVATION), copy.deepcopy(DEFAULT_ACTION))
        self._spaces_stale = True  # the observation and action types need building
        self._reset_seed: int | None = None
        self.trails = TrailRecorder()
        super().__init__(config, render_mode)  # highway-env resets once here, for its spaces
        self._user_reset = False  # a step needs the user's own reset first

    # ------------------------------------------------------------------ configuration
    @classmethod
    def default_config(cls) -> dict[str, Any]:
        config: dict[str, Any] = super().default_config()
        config.update(
            {
                "observation": copy.deepcopy(DEFAULT_OBSERVATION),
                "action": copy.deepcopy(DEFAULT_ACTION),
                "manual_control": False,
                "controlled_vehicles": len(AGENT_NAMES),
            }
        )
        return config

    def configure(self, config: dict[str, Any] | None) -> None:
        """Merge validated overrides (LaneChangeConfig and HostConfig keys, and highway-env's
        keys of :mod:`lanechange.highway_config`) into the config; on an error nothing changes."""
        project, highway = translate(config, self.lane_config, self.highway, self.config)
        lane, host = split_config(project)
        if self._id_variant is not None and lane.get("variant", self._id_variant) != self._id_variant:
            raise ConfigError(
                f"config field 'variant' = {lane['variant']!r} conflicts with this environment's variant "
                f"{self._id_variant!r}; make 'lanechange/{lane['variant']}-v0' instead"
            )
        lane_config = from_dict(LaneChangeConfig, lane, base=self.lane_config)
        host_config = from_dict(HostConfig, host, base=self.host_config)
        for spec in action_configs(highway.action):
            if spec["type"] == "ContinuousAction":
                continuous_ranges(spec, lane_config.kinematics, host_config.metres_per_unit)
        self.lane_config, self.host_config, self.highway = lane_config, host_config, highway
        self._spaces_stale = True
        self.scenario = LaneChangeScenario.from_config(self.lane_config)
        self.frame = MetreFrame(self.host_config.metres_per_unit, self.scenario.bounds[3])  # top: the screen's y = 0
        previous = self.world
        capacity = self.host_config.entity_capacity
        self.road_users = RoadVehicles(self, capacity) if capacity else None
        self.world = BatchedMultiAgentEnv(self.scenario, 1, autoreset=False, entities=self.road_users)
        if previous is not None:
            self.world.rng = previous.rng  # keep the random stream across a reconfiguration
        hz = 1.0 / self.lane_config.kinematics.dt
        h = self.host_config
        self.config.update(
            {
                "duration": self.lane_config.max_steps * self.lane_config.kinematics.dt,
                "simulation_frequency": hz,
                "policy_frequency": hz,
                "lanes_count": self.lane_config.lanes,
                "controlled_vehicles": self.world.num_agents,
                "observation": copy.deepcopy(highway.observation),  # a copy: editing env.config changes nothing
                "action": copy.deepcopy(highway.action),
                "other_vehicles_type": highway.other_vehicles_type,
                "neighbour_vehicles_connected_lanes": highway.neighbour_vehicles_connected_lanes,
                "screen_width": h.screen_width,
                "screen_height": h.screen_height,
                "show_trajectories": h.show_trajectories,
                "real_time_rendering": h.real_time_rendering,
                "offscreen_rendering": self.render_mode != "human",
                "lanechange": {"task": self.lane_config, "host": self.host_config},
            }
        )
        if self.viewer is not None:
            self.viewer.close()
            self.viewer = None

    def update_metadata(self, video_real_time_ratio: int = 1) -> None:
        # per instance (highway-env writes into the class-level dict)
        self.metadata = {**self.metadata, "render_fps": video_real_time_ratio * self.config["policy_frequency"]}

    def define_spaces(self) -> None:
        """The observation and action types of ``config["observation"]`` and
        ``config["action"]`` (:mod:`lanechange.highway_observations`,
        :mod:`lanechange.highway_actions`), built on the current scene."""
        if self._scene_world is not self.world:
            self._build_scene()
        if self._spaces_stale or self.action_type is None or self.action_type.env is not self:
            self.action_type = make_action(self, self.highway.action)
            self.observation_type = make_observation(self, self.highway.observation)
            self._spaces_stale = False
        self.action_space = self.action_type.space()
        self.observation_space = self.observation_type.space()

    # ------------------------------------------------------------------ scene
    @property
    def road_size_m(self) -> tuple[float, float]:
        """Road length and width in highway-env metres (a curved road's: the rectangle that holds it)."""
        s = self.frame.metres_per_unit
        xmin, xmax, ymin, ymax = self.scenario.bounds
        return (xmax - xmin) * s, (ymax - ymin) * s

    @property
    def road_centre_m(self) -> np.ndarray:
        """The centre of that rectangle in highway-env metres (where the viewer looks)."""
        xmin, xmax, ymin, ymax = self.scenario.bounds
        return self.frame.position(0.5 * (xmin + xmax), 0.5 * (ymin + ymax))

    def _build_scene(self) -> None:
        """Road, cars and goal landmarks viewing the rows of ``self.world``."""
        world, c = self.world, self.lane_config
        self.road = make_road(c, self.frame)
        self._actions = np.zeros((1, world.num_agents, ACTION_DIM))
        self.agent_colours = [rgb(agent_colour(name, i)) for i, name in enumerate(world.agent_names)]
        vehicles = [
            KernelVehicle(
                self.road,
                world.state[0, i],
                world.scenario.kinematics,
                self.frame,
                controls=self._actions[0, i],
                length=world.scenario.shape.length,
                width=world.scenario.shape.width,
                color=colour,
            )
            for i, colour in enumerate(self.agent_colours)
        ]
        goals = [
            GoalLandmark(self.road, world.goals[0, i], self.frame, world.scenario.reward.goal_radius, colour)
            for i, colour in enumerate(self.agent_colours)
        ]
        self.road.vehicles = vehicles
        self.road.objects = goals
        self.controlled_vehicles = vehicles
        self._scene_world = world
        self._spaces_stale = True  # the types hold the cars they observe and drive
        self._last: tuple[np.ndarray, ...] | None = None

    def _sync_flags(self) -> None:
        """Crashed cars in highway-env's crash colour, reached goals marked hit."""
        world = self.world
        broken = world.broken()[0].tolist()
        for vehicle, goal, colour, crashed, hit in zip(
            self.controlled_vehicles, self.road.objects, self.agent_colours, broken, world.reached[0].tolist(),
            strict=True,
        ):
            vehicle.crashed = crashed
            vehicle.color = VehicleGraphics.RED if crashed else colour
            goal.hit = hit

    def show_world(self, world: BatchedMultiAgentEnv, trails: list[np.ndarray]) -> None:
        """Point the scene at another one-env world (for rendering the PettingZoo and
        Gymnasium views of the same scenario); this env is then a viewer only."""
        if world.num_envs != 1:
            raise ValueError(f"can only show a one-env world, got num_envs = {world.num_envs}")
        if self.world is not world:
            self.world = world
            self._build_scene()
            self.define_spaces()
        self.trails.points = trails
        self._sync_flags()
        self.road.vehicles = [*self.controlled_vehicles, *self._road_user_figures(world)]

    def _road_user_figures(self, world: BatchedMultiAgentEnv) -> list[Any]:
        """Drawing-only highway-env vehicles for the world's other road users (its entity
        batch: SUMO traffic, batched traffic, scripted users), in the traffic colour.

        A loop over the one env's filled slots (at most the capacity), once per frame: a
        viewer, never in a step that training uses."""
        from highway_env.vehicle.kinematics import Vehicle

        entities, s = world.entities, self.frame.metres_per_unit
        figures = []
        for j in np.flatnonzero(entities.mask[0]).tolist():
            x, y, v, _, heading = entities.state[0, j].tolist()
            figure = Vehicle(self.road, self.frame.position(x, y), -heading, v * s)
            figure.LENGTH = 2.0 * float(entities.half_length[0, j]) * s
            figure.WIDTH = 2.0 * float(entities.half_width[0, j]) * s
            figure.color = TRAFFIC_COLOUR
            figures.append(figure)
        return figures

    # ------------------------------------------------------------------ gymnasium / highway-env API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[tuple[np.ndarray, ...], dict[str, Any]]:
        check_seed(seed)
        self._reset_seed = seed
        obs: tuple[np.ndarray, ...]
        obs, info = super().reset(seed=seed, options=options)
        self._user_reset = True
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """highway-env's step; before the first ``reset()`` and after the episode ended
        (terminated or truncated) it raises, as the PettingZoo views do, instead of returning
        reward 0 with both flags False."""
        if not self._user_reset:
            raise RuntimeError("step() called before reset(); call reset() first")
        if self._last is not None and self._done:
            raise RuntimeError("step() called after the episode ended; call reset() first")
        result: tuple[Any, float, bool, bool, dict[str, Any]] = super().step(action)
        return result

    def create_road_users(self) -> list[Any]:
        """The other vehicles an episode starts with (none here): override to add traffic,
        as highway-env's ``_create_vehicles`` (:meth:`add_vehicle` shows how to make one)."""
        return []

    def add_vehicle(
        self, paper_lane: int, x: float, speed: float = 0.0, vehicle_class: Any = None
    ) -> Any:
        """Put a highway-env vehicle (default: the class ``config["other_vehicles_type"]``
        names, highway-env's ``IDMVehicle``) on paper lane ``paper_lane`` (0 = bottom) at
        ``x`` with ``speed`` (paper units); it is an entity from the next step on. Returns
        the vehicle."""
        cls: Any = resolve_vehicle_class(self.highway.other_vehicles_type) if vehicle_class is None else vehicle_class
        s = self.frame.metres_per_unit
        lane_index, segment_start = highway_lane_index(self.lane_config, paper_lane, x)
        along = lane_longitudinal(self.lane_config, paper_lane, x - segment_start)  # x is s on a curved road
        vehicle = cls.make_on_lane(self.road, lane_index, longitudinal=along * s, speed=speed * s)
        self.road.vehicles.append(vehicle)
        return vehicle

    def _reset(self) -> None:
        self.road.vehicles = list(self.controlled_vehicles)
        self.road.vehicles.extend(self.create_road_users())
        self.world.reset(seed=self._reset_seed)
        self._reset_seed = None
        self._actions[:] = 0.0
        self._last = None
        self._sync_flags()
        self.trails.reset(self.world)

    def _simulate(self, action: Any = None) -> None:
        if action is not None:
            self.action_type.act(action)
        _, rewards, terminated, truncated, info = self.world.step(self._actions)
        self._last = (rewards[0].copy(), terminated[0].copy(), truncated[0].copy(), info["active"][0].copy())
        self._done = bool(info["done"][0])
        self._clipped = int(info["clipped_actions"])
        self.steps += 1
        self._sync_flags()
        self.trails.record(self.world)

    def _reward(self, action: Any) -> float:
        return 0.0 if self._last is None else float(self._last[0].mean())

    def _is_terminated(self) -> bool:
        return self._last is not None and self._done and not bool(self._last[2].any())

    def _is_truncated(self) -> bool:
        return self._last is not None and bool(self._last[2].any())

    def _info(self, obs: Any, action: Any = None) -> dict[str, Any]:
        world = self.world
        n = world.num_agents
        if self._last is None:
            rewards, terminated, truncated, active = np.zeros(n), np.zeros(n, bool), np.zeros(n, bool), world.active[0]
        else:
            rewards, terminated, truncated, active = self._last
        broken = world.broken()[0]
        info: dict[str, Any] = {
            "speed": self.vehicle.speed,
            "crashed": bool(broken.any()),
            "action": action,
            "agents_rewards": tuple(rewards.tolist()),
            "agents_terminated": tuple(terminated.tolist()),
            "agents_truncated": tuple(truncated.tolist()),
            "agents_active": tuple(active.tolist()),
            "agents_reached": tuple(world.reached[0].tolist()),
            "agents_broken": tuple(broken.tolist()),
            "agents_hit_traffic": tuple(world.broken_traffic[0].tolist()),
        }
        if self._last is not None:
            info["clipped_actions"] = self._clipped
            if self._done:
                info["success"] = bool(world.reached[0].all())
                info["episode_length"] = int(world.steps[0])
                info["episode_return"] = tuple(world.episode_return[0].tolist())
        return info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' or 'human' when making the env"
            )
            return None
        if self.viewer is None:
            from lanechange.viewer import LaneChangeViewer

            self.viewer = LaneChangeViewer(self)
        frame: np.ndarray | None = super().render()
        return frame

    def __deepcopy__(self, memo: dict[int, Any]) -> LaneChangeEnv:
        result: LaneChangeEnv = AbstractEnv.__deepcopy__(self, memo)
        actions, last = result._actions, result._last
        result._build_scene()  # copied vehicles would no longer view the copied world's rows
        result._actions[:] = actions
        result._last = last
        result._sync_flags()
        result.define_spaces()  # types bound to the rebuilt cars
        return result
