"""No-traffic parity: the SUMO host, the batched twin and the highway-env host agree.

Same scenario file, seed and actions: the SUMO host's states, observations, rewards and
terminations equal the batched twin's, and the cars' positions *as SUMO reports them*
(front bumper converted back to the centre) match the kernel's to 1e-9; the highway-env
host's vehicles follow the same trajectories. Both SUMO backends are checked.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import sumo_scenarios
from simcore.kinematics import HEADING, V, X, Y

TOL = 1e-9


def actions_for(seed: int, steps: int) -> np.ndarray:
    """Mostly forward actions with steering, some outside the box (clipped)."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.2, 1.2, size=(steps, 2, 2))
    actions[..., 0] = np.abs(actions[..., 0])
    return actions


@pytest.mark.parametrize(("backend", "variant", "seed"), [("libsumo", "C2", 7), ("traci", "C2-fixed", 3)])
def test_sumo_host_matches_the_batched_twin_without_traffic(
    backend: str, variant: str, seed: int, cache_dir: Path
) -> None:
    env = sumo_scenarios.parallel_env(variant, traffic="none", backend=backend, cache_dir=str(cache_dir))
    twin = env.scenario_file.batched_env(1)
    twin.autoreset = False
    try:
        compared = 0
        for episode_seed in (seed, seed + 1, seed + 2):
            env.reset(seed=episode_seed)
            twin.reset(seed=episode_seed)
            np.testing.assert_array_equal(env.obs, twin.obs)
            np.testing.assert_allclose(env.sumo_positions(), twin.state[0, :, :2], rtol=0, atol=TOL)
            for action in actions_for(episode_seed, 200):
                batch = np.where(twin.active[0][:, None], action, 0.0)[None]
                _, rewards, terminated, truncated, _ = env.step(
                    {a: action[i] for i, a in enumerate(env.possible_agents) if a in env.agents}
                )
                _, twin_rewards, twin_term, twin_trunc, info = twin.step(batch)
                np.testing.assert_array_equal(env.cars, twin.state)
                np.testing.assert_array_equal(env.obs, twin.obs)
                for i, agent in enumerate(env.possible_agents):
                    if agent in rewards:
                        assert rewards[agent] == twin_rewards[0, i]
                        assert terminated[agent] == twin_term[0, i]
                        assert truncated[agent] == twin_trunc[0, i]
                in_sumo = env.in_sumo
                assert list(in_sumo) == list(twin.active[0])
                seen = env.sumo_positions()
                np.testing.assert_allclose(seen[in_sumo], twin.state[0, in_sumo, :2], rtol=0, atol=TOL)
                compared += int(in_sumo.sum())
                if info["done"][0]:
                    assert not env.agents
                    break
        assert compared > 100, "the cars should have been compared in SUMO over many steps"
    finally:
        env.close()


def test_sumo_host_matches_the_highway_env_host_without_traffic(cache_dir: Path) -> None:
    env = sumo_scenarios.parallel_env("C2", traffic="none", cache_dir=str(cache_dir))
    highway = env.scenario_file.highway_env()
    host = highway.unwrapped
    compared = 0
    try:
        for seed in (2, 9):
            env.reset(seed=seed)
            highway.reset(seed=seed)
            for action in actions_for(seed + 50, 200):
                live = [a for a in env.possible_agents if a in env.agents]
                _, rewards, *_ = env.step({a: action[i] for i, a in enumerate(env.possible_agents) if a in live})
                step = tuple(np.where(host.world.active[0][:, None], action, 0.0))
                _, _, terminated, truncated, info = highway.step(step)
                np.testing.assert_array_equal(env.obs, host.world.obs)
                for i, agent in enumerate(env.possible_agents):
                    if agent in rewards:
                        assert rewards[agent] == info["agents_rewards"][i]
                # highway-env's vehicles (metres, screen frame) against SUMO's (metres, y up)
                for i, vehicle in enumerate(host.road.vehicles[:2]):
                    x, y = host.frame.paper_position(vehicle.position)
                    np.testing.assert_allclose([x, y, -vehicle.heading], env.cars[0, i, [X, Y, HEADING]], atol=TOL)
                    assert vehicle.speed / host.frame.metres_per_unit == pytest.approx(env.cars[0, i, V], abs=TOL)
                seen = env.sumo_positions()
                live_rows = env.in_sumo
                np.testing.assert_allclose(seen[live_rows], host.world.state[0, live_rows, :2], atol=TOL)
                compared += int(live_rows.sum())
                if terminated or truncated:
                    assert not env.agents
                    break
        assert compared > 50
    finally:
        highway.close()
        env.close()
