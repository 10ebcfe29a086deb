"""The rgb_array renderer: frame format, robots and goals where they are, markers, reuse."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image

import robotnav
from robotnav.render import BROKEN_MARK, render_frame, renderer_for
from robotnav.scenario import AGENT_COLOURS
from simcore.kinematics import HEADING, X, Y
from simcore.pictures import record_episode, save_filmstrip, save_gif


def rgb(name: str) -> np.ndarray:
    return np.round(np.array(to_rgb(name)) * 255)


def near(frame: np.ndarray, pixel: tuple[int, int], colour: np.ndarray, tol: float = 3) -> bool:
    return bool(np.abs(frame[pixel].astype(float) - colour).max() <= tol)


def test_parallel_render_draws_each_robot_in_its_colour_at_its_position() -> None:
    env = robotnav.parallel_env("R3", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
    renderer = renderer_for(env.batched)
    state = env.batched.state[0]
    r = env.scenario.shape.radius
    for i, name in enumerate(env.possible_agents):
        # a point inside the disc, behind the centre (clear of the heading line)
        x = state[i, X] - 0.5 * r * np.cos(state[i, HEADING])
        y = state[i, Y] - 0.5 * r * np.sin(state[i, HEADING])
        assert near(frame, renderer.to_pixel(x, y), rgb(AGENT_COLOURS[name])), name
        # the goal star in the same colour
        gx, gy = env.batched.goals[0, i]
        assert near(frame, renderer.to_pixel(gx, gy), rgb(AGENT_COLOURS[name])), name
    # a wall pixel and a floor pixel
    assert near(frame, renderer.to_pixel(2.0, 0.5), rgb("#3a3a3a"))
    assert near(frame, renderer.to_pixel(0.9, 0.9), rgb("#f5f4ef"))


def test_frames_follow_the_episode_with_trails_and_markers() -> None:
    env = robotnav.parallel_env("R2", render_mode="rgb_array")
    env.reset(seed=1)
    first = env.render()
    renderer = renderer_for(env.batched)
    start = env.batched.state[0, 0, :2].copy()
    for _ in range(10):
        env.step({a: np.array([1.0, 0.0]) for a in env.agents})
    frame = env.render()
    assert renderer_for(env.batched) is renderer  # one figure per env, reused
    assert not np.array_equal(first, frame)
    # the left robot's trail passes through the midpoint of its (straight) path
    mid = 0.5 * (start + env.batched.state[0, 0, :2])
    trail_pixel = frame[renderer.to_pixel(*mid)].astype(float)
    assert np.abs(trail_pixel - rgb("#f5f4ef")).max() > 40
    # break the right robot against the wall: it is marked with an x at its centre
    env.batched.state[0, 1, [X, Y]] = [1.9, 0.0]
    env.batched.state[0, 1, 2] = 1.0
    env.batched.state[0, 1, HEADING] = 0.0
    env.step({a: np.zeros(2) for a in env.agents})
    assert env.batched.broken_course[0, 1]
    frame = env.render()
    assert near(frame, renderer.to_pixel(*env.batched.state[0, 1, :2]), rgb(BROKEN_MARK), tol=30)


def test_reached_robot_fills_its_goal_zone() -> None:
    env = robotnav.batched_env("R2", 1, seed=0)
    env.reset()
    renderer = renderer_for(env)
    goal = env.goals[0, 0]
    probe = (goal[0], goal[1] + 0.3)  # inside the goal zone, off the star and the robot
    before = render_frame(env, [])[renderer.to_pixel(*probe)].astype(float)
    env.reached[0, 0] = True
    env.state[0, 0, [X, Y]] = goal - [0.3, 0.0]
    after = render_frame(env, [])[renderer.to_pixel(*probe)].astype(float)
    colour = rgb(AGENT_COLOURS["left"])
    # the zone is tinted towards the robot's colour
    assert np.abs(after - colour).sum() < np.abs(before - colour).sum() - 60


def test_single_agent_render_and_no_render_mode() -> None:
    env = robotnav.single_agent_env("R3", agent="bottom", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (400, 400, 3)
    renderer = renderer_for(env.batched)
    s = env.batched.state[0, 0]
    probe = renderer.to_pixel(s[X] - 0.07 * np.cos(s[HEADING]), s[Y] - 0.07 * np.sin(s[HEADING]))
    assert near(frame, probe, rgb(AGENT_COLOURS["bottom"]))
    assert robotnav.single_agent_env("R3").render() is None
    with pytest.raises(ValueError, match="render_mode must be None or 'rgb_array'"):
        robotnav.parallel_env("R3", render_mode="human")


def test_render_frame_checks_env_index() -> None:
    env = robotnav.batched_env("R3", 2, seed=0)
    env.reset()
    assert render_frame(env, [], env_index=1, size=200).shape == (200, 200, 3)
    with pytest.raises(ValueError, match=r"env_index must be in \[0, 1\]"):
        render_frame(env, [], env_index=2)


def test_record_an_episode_to_gif_and_filmstrip(tmp_path: Path) -> None:
    env = robotnav.parallel_env("R3", render_mode="rgb_array", max_steps=12)
    rng = np.random.default_rng(0)
    frames = record_episode(env, lambda obs: {a: rng.uniform(-1, 1, 2) for a in obs}, seed=4)
    assert 2 <= len(frames) <= 13 and all(f.shape == (400, 400, 3) for f in frames)
    assert not np.array_equal(frames[0], frames[-1])
    with Image.open(save_gif(frames, tmp_path / "r3.gif", fps=10)) as gif:
        assert gif.n_frames == len(frames)
    with Image.open(save_filmstrip(frames, tmp_path / "r3.png")) as png:
        assert png.size == (5 * 400 + 4 * 6, 400)
