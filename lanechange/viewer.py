"""highway-env's viewer, framed on the whole lane-change road and able to draw headless.

:class:`LaneChangeViewer` is highway-env's :class:`~highway_env.envs.common.graphics.EnvViewer`
with three changes, each for a reason:

* the window is fixed on the whole road (``window_position`` is the road's centre and the
  scaling fits the road to the screen) instead of following the first car;
* it draws even when ``SDL_VIDEODRIVER=dummy``: highway-env's viewer disables drawing
  under the dummy driver, so stock ``rgb_array`` frames come out black on a headless
  machine;
* ``display`` adds the lane-change decorations between highway-env's road and its
  vehicles: the off-road areas where the road drops lanes (filled, since highway-env
  draws lanes as lines on one grey ground), the road ends (touching either is a
  collision), each goal's reach circle
  (radius ``goal_radius``) in its car's colour, and each car's path so far.

Road, landmarks and cars are drawn by highway-env's own ``RoadGraphics``,
``RoadObjectGraphics`` and ``VehicleGraphics``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pygame
from highway_env.envs.common.graphics import EnvViewer
from highway_env.road.graphics import RoadGraphics, RoadObjectGraphics

from lanechange.road_shape import road_to_world
from lanechange.segments import off_road_areas

if TYPE_CHECKING:
    from lanechange.highway_host import LaneChangeEnv

ROAD_END_COLOUR = (240, 240, 240)
OFF_ROAD_COLOUR = (74, 110, 64)
TRAIL_WIDTH_PX = 2
MARGIN_M = (2.0, 3.0)  # screen margin around the road, metres (x, y)


class GoalGraphics(RoadObjectGraphics):  # type: ignore[misc]
    """highway-env's landmark drawing, in the landmark's own colour."""

    @classmethod
    def get_color(cls, object_: Any, transparent: bool = False) -> tuple[int, ...]:
        colour = tuple(getattr(object_, "color", cls.DEFAULT_COLOR))
        return (*colour[:3], 30) if transparent else colour


class LaneChangeViewer(EnvViewer):  # type: ignore[misc]
    """highway-env's viewer for :class:`~lanechange.highway_host.LaneChangeEnv` (see module docstring)."""

    def __init__(self, env: LaneChangeEnv) -> None:
        super().__init__(env)
        self.enabled = True  # draw under the dummy video driver too (see module docstring)
        length_m, width_m = env.road_size_m
        scaling = min(
            self.config["screen_width"] / (length_m + 2 * MARGIN_M[0]),
            self.config["screen_height"] / (width_m + 2 * MARGIN_M[1]),
        )
        self.sim_surface.scaling = scaling
        self.sim_surface.centering_position = [0.5, 0.5]

    def window_position(self) -> np.ndarray:
        return np.asarray(self.env.road_centre_m, dtype=float)

    def display(self) -> None:
        env = self.env
        surface = self.sim_surface
        surface.move_display_window_to(self.window_position())
        RoadGraphics.display(env.road, surface)
        self._draw_off_road()
        self._draw_road_ends()
        for goal in env.road.objects:
            self._draw_reach_circle(goal)
            GoalGraphics.display(goal, surface, offscreen=self.offscreen)
        if env.host_config.show_trajectories:
            self._draw_trails()
        RoadGraphics.display_traffic(
            env.road, surface, simulation_frequency=env.config["simulation_frequency"], offscreen=self.offscreen
        )
        if not self.offscreen:
            self.screen.blit(surface, (0, 0))
            if env.config["real_time_rendering"]:
                self.clock.tick(env.config["policy_frequency"])
            pygame.display.flip()

    def _draw_off_road(self) -> None:
        surface = self.sim_surface
        frame = self.env.frame
        c = self.env.lane_config
        if c.curvature != 0.0:  # the dropped stretches bent with the road: a filled outline each
            for s_min, s_max, d_min, d_max in off_road_areas(c.road_segments, c.lanes, c.lane_width):
                s = np.linspace(s_min, s_max, 65)
                x, y, _ = road_to_world(np.concatenate([s, s[::-1]]),
                                        np.concatenate([np.full_like(s, d_max), np.full_like(s, d_min)]), c.curvature)
                pixels = [surface.vec2pix(point) for point in frame.position(x, y)]
                pygame.draw.polygon(surface, OFF_ROAD_COLOUR, pixels)
            return
        for xmin, xmax, ymin, ymax in self.env.scenario.off_road:
            (left, top), (right, bottom) = frame.position(np.array([xmin, xmax]), np.array([ymax, ymin]))
            x0, y0 = surface.pos2pix(left, top)
            x1, y1 = surface.pos2pix(right, bottom)
            edge = max(surface.pix(0.15), 1)  # keep highway-env's edge line visible
            pygame.draw.rect(surface, OFF_ROAD_COLOUR, pygame.Rect(x0, y0, x1 - x0, y1 - y0 - edge))

    def _draw_road_ends(self) -> None:
        c = self.env.lane_config
        surface = self.sim_surface
        line = max(surface.pix(0.3), 1)
        for s in (0.0, c.road_length):  # across the road at each end (radial on a curved road)
            x, y, _ = road_to_world(np.array([s, s]), np.array([0.0, c.road_width]), c.curvature)
            (x0, y0), (x1, y1) = self.env.frame.position(x, y)
            pygame.draw.line(surface, ROAD_END_COLOUR, surface.pos2pix(x0, y0), surface.pos2pix(x1, y1), line)

    def _draw_reach_circle(self, goal: Any) -> None:
        surface = self.sim_surface
        radius = max(surface.pix(goal.radius * goal.frame.metres_per_unit), 2)
        pygame.draw.circle(surface, goal.color, surface.vec2pix(goal.position), radius, 2)

    def _draw_trails(self) -> None:
        points = self.env.trails.points
        if len(points) < 2:
            return
        surface = self.sim_surface
        path = np.stack(points)  # [T, N, 2] paper units
        metres = self.env.frame.position(path[..., 0], path[..., 1])
        pixels = ((metres - surface.origin) * surface.scaling).astype(int)
        for i, colour in enumerate(self.env.agent_colours):
            pygame.draw.lines(surface, colour, False, pixels[:, i].tolist(), TRAIL_WIDTH_PX)
