"""Frames of the SUMO host (``render_mode="rgb_array"``): the project's highway-env viewer draws the
learned cars and SUMO's traffic from the world's states; the batched traffic is drawn the same way."""

from __future__ import annotations

import numpy as np
import pytest

import lanechange
import sumo_scenarios
from lanechange.highway_host import TRAFFIC_COLOUR


def traffic_pixels(frame: np.ndarray) -> int:
    return int((frame == np.array(TRAFFIC_COLOUR, dtype=np.uint8)).all(axis=-1).sum())


def frames(env: object, steps: int) -> list[np.ndarray]:
    env.reset(seed=0)  # type: ignore[attr-defined]
    out = [env.render()]  # type: ignore[attr-defined]
    for _ in range(steps):
        env.step({a: np.array([0.5, 0.0]) for a in env.agents})  # type: ignore[attr-defined]
        out.append(env.render())  # type: ignore[attr-defined]
    env.close()  # type: ignore[attr-defined]
    return out


def test_the_sumo_host_draws_its_traffic() -> None:
    heavy = frames(sumo_scenarios.parallel_env("C2-fixed", traffic="heavy", render_mode="rgb_array"), 5)
    empty = frames(sumo_scenarios.parallel_env("C2-fixed", traffic="none", render_mode="rgb_array"), 5)
    assert heavy[0].dtype == np.uint8 and heavy[0].ndim == 3 and heavy[0].shape == empty[0].shape
    assert all(traffic_pixels(f) > 500 for f in heavy)  # SUMO's vehicles, in the traffic colour
    assert all(traffic_pixels(f) == 0 for f in empty)
    assert not np.array_equal(heavy[0], heavy[-1])  # the scene moves


def test_the_batched_traffic_is_drawn_by_the_same_viewer() -> None:
    shown = frames(lanechange.parallel_env("C2", render_mode="rgb_array", traffic="medium"), 2)
    assert all(traffic_pixels(f) > 500 for f in shown)
    seeing = lanechange.parallel_env("C2", render_mode="rgb_array", traffic="medium", observe_traffic=True,
                                     num_observed_others=4, observation_radius=4.0)  # a traffic config's world
    assert all(traffic_pixels(f) > 500 for f in frames(seeing, 1))


def test_a_render_mode_other_than_rgb_array_is_a_named_error() -> None:
    with pytest.raises(ValueError, match="render_mode must be None or 'rgb_array'"):
        sumo_scenarios.parallel_env("C2", render_mode="human")
