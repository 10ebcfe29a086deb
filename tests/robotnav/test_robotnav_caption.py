"""The frame caption: step and each robot's state in words, above the course, clear of the wall."""

from __future__ import annotations

import itertools

import numpy as np

import robotnav
from robotnav.render import render_frame, renderer_for
from simcore.kinematics import HEADING, X, Y


def test_caption_spells_out_each_robots_state_in_its_colour() -> None:
    env = robotnav.batched_env("R2", 1, seed=0)
    env.reset()
    renderer = renderer_for(env)
    render_frame(env, [])
    assert renderer.label.get_text() == "R2  step 0"
    assert [area.get_text() for area in renderer.states] == ["left: driving", "right: driving"]
    assert [area._text.get_color() for area in renderer.states] == renderer.colours
    env.reached[0, 0] = True
    env.state[0, 1, [X, Y]] = [1.9, 0.0]
    env.state[0, 1, HEADING] = 0.0
    env.broken_course[0, 1] = True
    render_frame(env, [])
    assert [area.get_text() for area in renderer.states] == ["left: at goal", "right: crashed"]


def test_caption_sits_above_the_top_wall_for_three_robots() -> None:
    env = robotnav.batched_env("R3", 1, seed=0)
    env.reset()
    env.broken_course[0, :] = True  # the longest words
    frame = render_frame(env, [])
    renderer = renderer_for(env)
    drawn = renderer.canvas.get_renderer()
    boxes = [area.get_window_extent(drawn) for area in (renderer.label, *renderer.states)]
    wall_top = renderer.ax.transData.transform((0.0, renderer.scenario.bounds[3]))[1] + 2  # + half the wall line
    height, width = frame.shape[:2]
    for box in boxes:
        assert box.y0 > wall_top, "caption overlaps the wall"
        assert box.x0 >= 0 and box.x1 <= width and box.y1 <= height, "caption leaves the frame"
    assert all(a.x1 <= b.x0 for a, b in itertools.pairwise(boxes))  # side by side, not overlapping
    assert np.asarray(frame).shape == (400, 400, 3)
