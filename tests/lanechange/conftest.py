"""Fixtures for the lane-change tests: highway-env hosts with and without noise, and a
helper that stages car states directly in the host's world (the cars view its rows)."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import lanechange  # noqa: F401  (registers the ids after the headless setting)
from lanechange.highway_host import LaneChangeEnv

NO_NOISE = {"noise": {"action": 0.0, "own_observation": 0.0, "others_observation": 0.0}}

Host = Callable[..., LaneChangeEnv]


@pytest.fixture
def make_host() -> Iterator[Host]:
    """``make_host(variant="C2", quiet=False, **config)``: a reset host, closed afterwards."""
    made: list[LaneChangeEnv] = []

    def make(variant: str = "C2", quiet: bool = False, render_mode: str | None = None, **config: Any) -> LaneChangeEnv:
        merged = {**(NO_NOISE if quiet else {}), **config}
        env = LaneChangeEnv(config=merged, render_mode=render_mode, variant=variant)
        env.reset(seed=0)
        made.append(env)
        return env

    yield make
    for env in made:
        env.close()


def place(
    env: LaneChangeEnv, cars: Sequence[Sequence[float] | None], goals: Sequence[Sequence[float]] | None = None
) -> None:
    """Overwrite car rows with ``(x, y, heading[, v, w])`` (None keeps a car) and goals."""
    state = env.world.state[0]
    for i, car in enumerate(cars):
        if car is None:
            continue
        x, y, heading, *rest = car
        v, w = ([*list(rest), 0.0, 0.0])[:2]
        state[i] = (x, y, v, w, heading)
    if goals is not None:
        env.world.goals[0] = np.asarray(goals, dtype=float)


@pytest.fixture
def stage() -> Callable[..., None]:
    return place
