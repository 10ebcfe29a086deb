"""Fixtures for the core tests: a tiny domain-free scenario the tests control exactly.

``ToyScenario`` puts N agents in the square ``[-5, 5]^2``: agent i starts near
``(-3, 2 - 2 i)`` heading +x with a random x offset, and its goal is ``(3, 2 - 2 i)``.
Tests overwrite ``env.state`` / ``env.goals`` after ``reset`` to stage collisions.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pytest

from simcore.batched_env import BatchedMultiAgentEnv
from simcore.geometry import ShapeConfig
from simcore.kinematics import STATE_DIM, KinematicsConfig, X, Y
from simcore.rules import NoiseConfig, RewardConfig
from simcore.scenario import Scenario


@dataclass(frozen=True)
class ToyScenario(Scenario):
    """N agents on parallel lanes in ``[-5, 5]^2`` (see module docstring)."""

    start_jitter: float = 0.5

    def sample_starts(self, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
        n = self.num_agents
        lanes = 2.0 - 2.0 * np.arange(n)
        state = np.zeros((count, n, STATE_DIM))
        state[..., X] = -3.0 + rng.uniform(0.0, self.start_jitter, size=(count, n))
        state[..., Y] = lanes
        goals = np.zeros((count, n, 2))
        goals[..., X] = 3.0
        goals[..., Y] = lanes
        return state, goals


def toy_scenario(
    num_agents: int = 3,
    *,
    shape: ShapeConfig | None = None,
    kinematics: KinematicsConfig | None = None,
    noise: NoiseConfig | None = None,
    reward: RewardConfig | None = None,
    max_steps: int = 50,
    num_observed_others: int | None = None,
) -> ToyScenario:
    names = tuple(f"a{i}" for i in range(num_agents))
    goal_set = np.array([[3.0, 2.0 - 2.0 * i] for i in range(num_agents)])
    return ToyScenario(
        name="toy",
        agent_names=names,
        kinematics=kinematics or KinematicsConfig(),
        shape=shape or ShapeConfig(),
        bounds=(-5.0, 5.0, -5.0, 5.0),
        goal_set=goal_set,
        reward=reward or RewardConfig(),
        noise=noise or NoiseConfig(),
        max_steps=max_steps,
        num_observed_others=num_observed_others,
    )


NO_NOISE = NoiseConfig(action=0.0, own_observation=0.0, others_observation=0.0)


@dataclass
class RowStreams:
    """A stand-in for ``numpy.random.Generator`` that gives row ``e`` of every batched draw
    from generator ``e``, so a batch of E envs draws exactly what E one-env batches draw.

    Every draw the batched env makes has the env axis first, so this lines the streams up
    without touching the env's code.
    """

    generators: list[np.random.Generator] = field(default_factory=list)

    def _rows(self, count: int) -> list[np.random.Generator]:
        assert count == len(self.generators), f"draw for {count} rows from {len(self.generators)} streams"
        return self.generators

    def uniform(self, low: float = 0.0, high: float = 1.0, size: tuple[int, ...] = ()) -> np.ndarray:
        gens = self._rows(size[0])
        return np.stack([g.uniform(low, high, size=size[1:]) for g in gens])

    def random(self, size: tuple[int, ...] = (), dtype: type = np.float64, out: np.ndarray | None = None) -> np.ndarray:
        shape = out.shape if out is not None else size
        gens = self._rows(shape[0])
        values = np.stack([g.random(size=shape[1:]) for g in gens])
        if out is not None:
            out[...] = values
            return out
        return values

    def integers(self, low: int, high: int | None = None, size: tuple[int, ...] = ()) -> np.ndarray:
        gens = self._rows(size[0])
        return np.stack([g.integers(low, high, size=size[1:]) for g in gens])


@pytest.fixture
def make_toy() -> Callable[..., ToyScenario]:
    """The :func:`toy_scenario` factory (a fixture, so test modules need no imports from here)."""
    return toy_scenario


@pytest.fixture
def row_streams() -> type[RowStreams]:
    return RowStreams


@pytest.fixture
def quiet_env() -> BatchedMultiAgentEnv:
    """Four toy envs of three agents without noise (exact expected values)."""
    env = BatchedMultiAgentEnv(toy_scenario(noise=NO_NOISE), 4, seed=0)
    env.reset()
    return env


@pytest.fixture
def no_noise() -> NoiseConfig:
    return NO_NOISE
