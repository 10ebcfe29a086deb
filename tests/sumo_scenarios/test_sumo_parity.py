"""No-traffic parity: the SUMO host, the batched twin and the highway-env host agree.

Same scenario file, seed and actions: the SUMO host's states, observations, rewards and
terminations equal the batched twin's, and the cars' positions *as SUMO reports them*
(front bumper converted back to the centre) match the kernel's to 1e-9; the highway-env
host's vehicles follow the same trajectories. Both SUMO backends are checked. With the
same scripted road users injected in each host (SUMO vehicles moved by ``moveToXY``,
highway-env vehicles, the batched world's ConstantVelocityEntities) the three agree too.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import sumo_scenarios
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.entities import ConstantVelocityEntities
from simcore.kinematics import HEADING, V, X, Y
from sumo_scenarios.network import ROUTE

TOL = 1e-9


def actions_for(seed: int, steps: int, cars: int = 2) -> np.ndarray:
    """Mostly forward actions with steering, some outside the box (clipped)."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.2, 1.2, size=(steps, cars, 2))
    actions[..., 0] = np.abs(actions[..., 0])
    return actions


@pytest.mark.parametrize(
    ("backend", "variant", "seed"), [("libsumo", "C2", 7), ("traci", "C2-fixed", 3), ("libsumo", "C3", 5),
                                     ("libsumo", "C4", 4), ("libsumo", "merge", 6)],
)
def test_sumo_host_matches_the_batched_twin_without_traffic(
    backend: str, variant: str, seed: int, cache_dir: Path
) -> None:
    env = sumo_scenarios.parallel_env(variant, traffic="none", backend=backend, cache_dir=str(cache_dir))
    twin = env.scenario_file.batched_env(1)  # no entity slots: the SUMO host's empty ones list the same others
    twin.autoreset = False
    assert env.possible_agents == list(env.lane.agent_names) and len(env.provider.vehicle_ids) == env.lane.num_agents
    try:
        compared = 0
        for episode_seed in (seed, seed + 1, seed + 2):
            env.reset(seed=episode_seed)
            twin.reset(seed=episode_seed)
            np.testing.assert_array_equal(env.obs, twin.obs)
            np.testing.assert_allclose(env.sumo_positions(), twin.state[0, :, :2], rtol=0, atol=TOL)
            for action in actions_for(episode_seed, 200, twin.num_agents):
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


# ------------------------------------------------------------------ the same scripted entities in each host
SCRIPTED = np.array([[3.2, 0.5, 0.0, 0.0, 0.0], [2.5, 1.5, 0.3, 0.0, 0.0], [5.0, 2.5, 0.2, 0.0, 0.0]])
"""Scripted road users (x, y, v, w, heading; the learned cars' 0.6 x 0.3 size): one parked
in the bottom car's lane, two driving +x at constant speed in the lanes the cars cross."""


def script_sumo(env: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    """Insert :data:`SCRIPTED` into SUMO as vehicles moved along their straight lines with
    ``moveToXY`` every step (SUMO then reports them back as its traffic)."""
    provider = env.provider
    m, hl, dt = env.scenario_file.units.metres_per_unit, env._half_length, env.lane.kinematics.dt
    ids = [f"scripted.{i}" for i in range(len(SCRIPTED))]
    insert, place = provider._insert_learned, provider._place_learned
    step = {"n": 0}

    def move(api: Any, n: int) -> None:
        for vid, s in zip(ids, SCRIPTED, strict=True):
            x = s[X] + n * s[V] * dt
            api.vehicle.moveToXY(vid, "", -1, (x + hl) * m, s[Y] * m, 90.0, keepRoute=2)
            if n > 0:
                api.vehicle.setSpeed(vid, s[V] * m)

    def insert_with_scripted(api: Any) -> None:
        for vid, s in zip(ids, SCRIPTED, strict=True):
            api.vehicle.add(vid, ROUTE, typeID="learned_bottom", depart="now", departSpeed=str(s[V] * m))
        step["n"] = -1
        insert(api)

    def place_with_scripted(api: Any, rows: np.ndarray) -> None:
        place(api, rows)
        step["n"] += 1
        move(api, step["n"])

    monkeypatch.setattr(provider, "_insert_learned", insert_with_scripted)
    monkeypatch.setattr(provider, "_place_learned", place_with_scripted)


def scripted_highway_vehicles(host: Any) -> list[Any]:
    """:data:`SCRIPTED` as plain highway-env vehicles (zero steering and acceleration:
    they drive straight at constant speed under highway-env's own bicycle)."""
    from highway_env.vehicle.kinematics import Vehicle

    s = host.frame.metres_per_unit
    vehicles = []
    for row in SCRIPTED:
        vehicle = Vehicle(host.road, host.frame.position(row[X], row[Y]), -row[HEADING], row[V] * s)
        vehicle.LENGTH, vehicle.WIDTH = 0.6 * s, 0.3 * s
        vehicles.append(vehicle)
    return vehicles


def test_the_three_hosts_agree_with_the_same_scripted_entities(
    cache_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """SUMO (entities read back from SUMO), highway-env (its own vehicles) and the batched
    world (ConstantVelocityEntities) give the same observations (the cars see the nearest
    road user beside the other car, K = 2), rewards and collision kinds to 1e-9."""
    env = sumo_scenarios.parallel_env(
        "C2-fixed", traffic="none", cache_dir=str(cache_dir), traffic_config={"observe": True}, num_observed_others=2
    )
    script_sumo(env, monkeypatch)
    highway = env.scenario_file.highway_env()
    host = highway.unwrapped
    monkeypatch.setattr(host, "create_road_users", lambda: scripted_highway_vehicles(host))
    provider = ConstantVelocityEntities(SCRIPTED, 0.3, 0.15, dt=env.lane.kinematics.dt)
    twin = BatchedMultiAgentEnv(env.lane, 1, autoreset=False, entities=provider)
    kinds: list[str] = []
    compared = 0
    try:
        for seed in (2, 5, 9, 12):
            env.reset(seed=seed)
            highway.reset(seed=seed)
            twin.reset(seed=seed)
            np.testing.assert_allclose(env.obs, twin.obs, rtol=0, atol=TOL)
            np.testing.assert_allclose(host.world.obs, twin.obs, rtol=0, atol=TOL)
            for action in actions_for(seed + 70, 200):
                live = list(env.agents)
                sumo_actions = {a: action[i] for i, a in enumerate(env.possible_agents) if a in live}
                _, rewards, _, _, infos = env.step(sumo_actions)
                step = tuple(np.where(host.world.active[0][:, None], action, 0.0))
                _, _, terminated, truncated, info = highway.step(step)
                _, twin_rewards, _, _, twin_info = twin.step(np.where(twin.active[0][:, None], action, 0.0)[None])
                for world in (env.batched, host.world):
                    seen = world.entities.state[world.entities.mask]
                    np.testing.assert_allclose(seen, twin.entities.state[0], rtol=0, atol=TOL)
                    np.testing.assert_allclose(world.obs, twin.obs, rtol=0, atol=TOL)
                    np.testing.assert_array_equal(world.broken_traffic, twin.broken_traffic)
                    np.testing.assert_array_equal(world.broken_agent, twin.broken_agent)
                np.testing.assert_allclose(info["agents_rewards"], twin_rewards[0], rtol=0, atol=TOL)
                for i, agent in enumerate(env.possible_agents):
                    if agent in rewards:
                        assert rewards[agent] == pytest.approx(twin_rewards[0, i], abs=TOL)
                        if infos[agent]["collision"]:
                            kinds.append(infos[agent]["collision"])
                compared += 1
                if twin_info["done"][0]:
                    assert not env.agents and (terminated or truncated)
                    break
        assert compared > 50
        assert "traffic" in kinds, f"a car should have hit a scripted road user; collisions: {kinds}"
    finally:
        highway.close()
        env.close()
