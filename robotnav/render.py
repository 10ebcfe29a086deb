"""RGB frames of the robot navigation course, drawn headless with matplotlib's Agg canvas.

:func:`render_frame` is what ``render_mode="rgb_array"`` of :func:`robotnav.parallel_env`
and :func:`robotnav.single_agent_env` returns. A frame shows one env of a
:class:`~simcore.batched_env.BatchedMultiAgentEnv`:

* the course: floor, walls (the scenario bounds) and, faintly, each robot's start region;
* the goals: a star in each robot's colour (:data:`robotnav.scenario.AGENT_COLOURS`) with
  a dashed circle of the goal radius, filled once the robot has reached it; goals of the
  goal set that no robot pursues (solo mode) as grey outlines;
* each robot as a disc of its true radius with a heading line and its trail;
  a broken robot is faded and marked with an x; a reached robot stays frozen at its goal;
* above the course (clear of the wall) a caption: the env name, the step and each robot's
  state in words in the robot's colour (``left: driving``, ``at goal`` or ``crashed``).

One :class:`CourseRenderer` (a Figure with its artists) is built per env and cached, so a
frame only moves artists and redraws the canvas. No pyplot: nothing global, no GUI.
"""

from __future__ import annotations

import weakref

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.offsetbox import AnchoredOffsetbox, HPacker, TextArea
from matplotlib.patches import Circle, Rectangle

from robotnav.scenario import AGENT_COLOURS, RobotNavScenario, start_boxes
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.kinematics import HEADING, X, Y
from simcore.scenario import Scenario

FLOOR = "#f5f4ef"
WALL = "#3a3a3a"
BROKEN_MARK = "#b00020"
DEFAULT_SIZE = 400
STATE_WORDS = ("driving", "at goal", "crashed")
"""How the caption names a robot's state: still moving, reached its goal, collided."""


class CourseRenderer:
    """A reusable figure for one scenario; :meth:`draw` turns an env row into an RGB frame."""

    def __init__(self, scenario: Scenario, agent_names: tuple[str, ...], size: int = DEFAULT_SIZE) -> None:
        self.scenario = scenario
        self.agent_names = agent_names
        self.size = size
        dpi = 100
        self.figure = Figure(figsize=(size / dpi, size / dpi), dpi=dpi, facecolor="white")
        self.canvas = FigureCanvasAgg(self.figure)
        ax = self.figure.add_axes((0.0, 0.0, 1.0, 1.0))
        self.ax = ax
        xmin, xmax, ymin, ymax = scenario.bounds
        span = max(xmax - xmin, ymax - ymin)
        margin, band = 0.06 * span, 0.08 * span  # band: the caption's strip above the top wall
        ax.set_xlim(xmin - margin - band / 2, xmax + margin + band / 2)
        ax.set_ylim(ymin - margin, ymax + margin + band)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, facecolor=FLOOR, edgecolor=WALL, lw=4, zorder=0))
        colours = [AGENT_COLOURS.get(name, "tab:green") for name in agent_names]
        self.colours = colours
        if isinstance(scenario, RobotNavScenario):
            self._draw_start_regions(scenario)
        goal_set = np.asarray(scenario.goal_set)
        self.spare_goals = Line2D(goal_set[:, 0], goal_set[:, 1], ls="", marker="*", ms=16, mfc="none",
                                  mec="#9a9a9a", mew=1.0, zorder=1)
        ax.add_line(self.spare_goals)
        radius = scenario.shape.radius
        goal_radius = scenario.reward.goal_radius
        self.goal_zones = [Circle((0, 0), goal_radius, fc=c, ec=c, alpha=0.6, ls="--", lw=1.2, fill=False, zorder=1)
                           for c in colours]
        self.goal_stars = [Line2D([0], [0], ls="", marker="*", ms=18, mfc=c, mec="black", mew=0.8, zorder=2)
                           for c in colours]
        self.trails = [Line2D([], [], color=c, lw=1.6, alpha=0.85, zorder=3) for c in colours]
        self.discs = [Circle((0, 0), radius, fc=c, ec="black", lw=1.0, zorder=4) for c in colours]
        self.headings = [Line2D([0, 0], [0, 0], color="black", lw=2.0, solid_capstyle="round", zorder=5)
                         for _ in colours]
        self.broken_marks = [Line2D([0], [0], ls="", marker="x", ms=12, mew=3.0, color=BROKEN_MARK, zorder=6)
                             for _ in colours]
        for artist in (*self.goal_zones, *self.discs):
            ax.add_patch(artist)
        for line in (*self.goal_stars, *self.trails, *self.headings, *self.broken_marks):
            ax.add_line(line)
        # the caption: "R3  step 12" and each robot's state in the robot's colour, in one row
        self.label = TextArea("", textprops={"fontsize": 8.5})
        self.states = [TextArea("", textprops={"fontsize": 8.5, "color": c, "fontweight": "bold"}) for c in colours]
        row = HPacker(children=[self.label, *self.states], align="baseline", pad=0, sep=9)
        ax.add_artist(AnchoredOffsetbox("upper center", child=row, pad=0.25, frameon=False,
                                        bbox_to_anchor=(0.5, 1.0), bbox_transform=ax.transAxes, borderpad=0.2))

    def _draw_start_regions(self, scenario: RobotNavScenario) -> None:
        boxes = dict(zip(scenario.agent_names, start_boxes(scenario.config), strict=True))
        for name, colour in zip(self.agent_names, self.colours, strict=True):
            if name in boxes:
                (x, y), (x_max, y_max) = boxes[name]
                self.ax.add_patch(Rectangle((x, y), x_max - x, y_max - y, fc=colour, ec="none", alpha=0.10, zorder=0.5))

    def draw(self, env: BatchedMultiAgentEnv, trails: list[np.ndarray], env_index: int = 0) -> np.ndarray:
        """An ``[H, W, 3]`` uint8 frame of env ``env_index`` with its ``trails`` (each ``[N, 2]``)."""
        e = env_index
        state, goals = env.state[e], env.goals[e]
        reached = env.reached[e]
        broken = env.broken_course[e] | env.broken_agent[e]
        path = np.stack(trails) if trails else np.zeros((0, env.num_agents, 2))
        used = np.zeros(len(self.scenario.goal_set), dtype=bool)
        for i in range(env.num_agents):  # drawing: a handful of artists, not a training path
            gx, gy = goals[i]
            used |= np.hypot(*(np.asarray(self.scenario.goal_set) - goals[i]).T) < 1e-9
            self.goal_stars[i].set_data([gx], [gy])
            zone = self.goal_zones[i]
            zone.center = (gx, gy)
            zone.set_fill(bool(reached[i]))
            zone.set_alpha(0.3 if reached[i] else 0.6)
            x, y, h = state[i, X], state[i, Y], state[i, HEADING]
            self.discs[i].center = (x, y)
            self.discs[i].set_alpha(0.35 if broken[i] else 1.0)
            r = 1.6 * self.scenario.shape.radius
            self.headings[i].set_data([x, x + r * np.cos(h)], [y, y + r * np.sin(h)])
            self.broken_marks[i].set_data([x], [y])
            self.broken_marks[i].set_visible(bool(broken[i]))
            self.trails[i].set_data(path[:, i, 0], path[:, i, 1])
        spare = np.asarray(self.scenario.goal_set)[~used]
        self.spare_goals.set_data(spare[:, 0], spare[:, 1])
        words = [STATE_WORDS[1] if reached[i] else STATE_WORDS[2] if broken[i] else STATE_WORDS[0]
                 for i in range(env.num_agents)]
        self.label.set_text(f"{self.scenario.name}  step {int(env.steps[e])}")
        for area, name, word in zip(self.states, self.agent_names, words, strict=True):
            area.set_text(f"{name}: {word}")
        self.canvas.draw()
        rgba = np.asarray(self.canvas.buffer_rgba())
        return rgba[..., :3].copy()

    def to_pixel(self, x: float, y: float) -> tuple[int, int]:
        """(row, column) of course point ``(x, y)`` in the frames this renderer returns."""
        px, py = self.ax.transData.transform((x, y))
        height = int(self.canvas.get_width_height()[1])
        return int(height - py), int(px)


_RENDERERS: weakref.WeakKeyDictionary[BatchedMultiAgentEnv, CourseRenderer] = weakref.WeakKeyDictionary()


def renderer_for(env: BatchedMultiAgentEnv, size: int = DEFAULT_SIZE) -> CourseRenderer:
    """The cached renderer of ``env`` (built on first use, or again if ``size`` changes)."""
    renderer = _RENDERERS.get(env)
    if renderer is None or renderer.size != size:
        renderer = CourseRenderer(env.scenario, env.agent_names, size)
        _RENDERERS[env] = renderer
    return renderer


def render_frame(
    env: BatchedMultiAgentEnv, trails: list[np.ndarray], *, env_index: int = 0, size: int = DEFAULT_SIZE
) -> np.ndarray:
    """RGB uint8 ``[size, size, 3]`` frame of env ``env_index`` of ``env`` (see module docstring)."""
    if not 0 <= env_index < env.num_envs:
        raise ValueError(f"env_index must be in [0, {env.num_envs - 1}], got {env_index}")
    return renderer_for(env, size).draw(env, trails, env_index)
