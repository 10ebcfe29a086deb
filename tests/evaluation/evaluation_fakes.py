"""Small stand-ins for trained policies and run folders (evaluation tests only).

``GoalSeeker`` follows the trainer's ``AgentPolicy`` interface with a hand-written
controller: steer towards the goal and hold a cruise speed. Its "multi-agent" part slows
down by ``yield_factor`` while another agent is observed within ``yield_radius``, so the
full policy and its single-agent module (``sa_only=True``) take different paths when
agents meet, as an IATRPO policy would. ``replay`` is ``trajectory_change`` on a named
env's default scenario.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.compromise import TrajectoryChange, trajectory_change
from simcore.observation import GOAL_DIM, OTHER_DIM, OWN_DIM
from simcore.registry import make_scenario
from trainers.algorithms import get_algorithm


def replay(env_name: str, policies: Any, episodes: int, *, sa_world: str = "solo", **kwargs: Any) -> TrajectoryChange:
    """``trajectory_change`` of ``env_name``'s default scenario (and its ``solo_goals="own"`` twin for solo)."""
    sa_scenario = make_scenario(env_name, solo_goals="own") if sa_world == "solo" else None
    return trajectory_change(make_scenario(env_name), policies, episodes, sa_world=sa_world, sa_scenario=sa_scenario,
                             **kwargs)


@dataclass
class GoalSeeker:
    agent_name: str
    algo: str = "iatrpo"
    cruise: float = 0.8
    yield_factor: float = 0.2
    yield_radius: float = 1.2
    calls: int = 0

    def act(self, obs: np.ndarray, *, deterministic: bool = True, sa_only: bool = False) -> np.ndarray:
        if sa_only and not get_algorithm(self.algo).has_single_agent_module:
            raise ValueError(f"sa_only needs an IATRPO policy, this one is {self.algo!r}")
        self.calls += 1
        v, w = obs[:, 2], obs[:, 3]
        heading = np.arctan2(obs[:, 5], obs[:, 4])
        dx, dy = obs[:, 8], obs[:, 9]
        err = np.angle(np.exp(1j * (np.arctan2(dy, dx) - heading)))
        w_target = np.clip(2.0 * err, -1.0, 1.0)
        v_target = self.cruise * np.clip(np.hypot(dx, dy), 0.2, 1.0) * (np.abs(err) < 1.2)
        if not sa_only:
            others = obs[:, OWN_DIM + GOAL_DIM :].reshape(len(obs), -1, OTHER_DIM)
            near = (others[..., 6] > 0) & (np.hypot(others[..., 0], others[..., 1]) < self.yield_radius)
            v_target = np.where(near.any(axis=1), self.yield_factor * v_target, v_target)
        return np.clip(np.stack([5.0 * (v_target - v), 3.0 * (w_target - w)], axis=1), -1.0, 1.0)


@dataclass
class Scripted:
    """Plays a fixed action for every env (e.g. full throttle straight ahead)."""

    agent_name: str
    action: tuple[float, float] = (1.0, 0.0)
    algo: str = "matrpo"

    def act(self, obs: np.ndarray, *, deterministic: bool = True, sa_only: bool = False) -> np.ndarray:
        if sa_only:
            raise ValueError("sa_only needs an IATRPO policy")
        return np.tile(np.asarray(self.action, dtype=float), (len(obs), 1))


@dataclass
class FakeRun:
    run_dir: Path
    env_name: str
    algo: str
    seed: int
    policies: list[Any]
    metrics_csv: Path
    env_config: dict[str, Any] = field(default_factory=dict)


def write_metrics_csv(path: Path, agents: tuple[str, ...], iterations: int = 20, seed: int = 0,
                      stages: bool = False) -> Path:
    """A metrics CSV shaped like the trainer's (episode lengths falling as it learns)."""
    rng = np.random.default_rng(seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    columns = ["iteration", "success_rate", *[f"ep_len_{a}" for a in agents]]
    if stages:
        columns.insert(1, "stage")
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for it in range(iterations):
            frac = it / max(iterations - 1, 1)
            row: list[Any] = [it]
            if stages:
                row.append(1 if it < iterations // 2 else 2)
            row.append(round(frac, 3))
            row.extend(round(150 * (1 - 0.7 * frac) + rng.normal(0, 3), 2) for _ in agents)
            writer.writerow(row)
    return path


def fake_runs(tmp: Path, env_name: str, agents: tuple[str, ...], algo: str, seeds: range,
              **seeker: Any) -> list[FakeRun]:
    """One fake run per seed, the cruise speed varying slightly with the seed."""
    runs = []
    for s in seeds:
        run_dir = tmp / f"{env_name}-{algo}-{s}"
        csv_path = write_metrics_csv(run_dir / "metrics.csv", agents, seed=s, stages=algo == "iatrpo")
        policies = [GoalSeeker(a, algo=algo, cruise=0.7 + 0.05 * s + 0.1 * i, **seeker) for i, a in enumerate(agents)]
        runs.append(FakeRun(run_dir, env_name, algo, s, policies, csv_path))
    return runs
