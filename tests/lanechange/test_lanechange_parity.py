"""Parity: the highway-env host and the batched twin, same seed and actions, same episodes.

The host is made with ``gymnasium.make`` (so its wrappers are in the loop), read back
through highway-env's own vehicle objects (metres, screen frame) and compared with the
twin's arrays, noise included, over several episodes (the twin autoresets, the host is
reset without a seed, so both continue one random stream).
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import lanechange
from lanechange.highway_host import LaneChangeEnv
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.kinematics import HEADING, V, X, Y

TOL = 1e-9


def vehicle_states(host: LaneChangeEnv) -> np.ndarray:
    """``[N, 3]`` paper-unit x, y, heading and ``[N]`` speed read from highway-env's vehicles."""
    rows = []
    for vehicle in host.road.vehicles:
        x, y = host.frame.paper_position(vehicle.position)
        rows.append((x, y, -vehicle.heading, vehicle.speed / host.frame.metres_per_unit))
    return np.array(rows)


# C3 and C4 without the host's road-user slots (entity_capacity=0): with a provider, the core
# lists the others of an N >= 3 world differently once a car has left (see
# test_lanechange_ncars.py::test_host_with_road_user_slots_lists_others_like_the_twin)
@pytest.mark.parametrize(
    ("variant", "seed", "host_config"),
    [("C2", 3, {}), ("C2-fixed", 11, {}), ("C3", 5, {"entity_capacity": 0}), ("C4", 7, {"entity_capacity": 0})],
)
def test_host_and_twin_give_the_same_trajectories_noise_included(
    variant: str, seed: int, host_config: dict[str, int]
) -> None:
    env = gymnasium.make(f"lanechange/{variant}-v0", config={"metres_per_unit": 6.0, **host_config})
    host: LaneChangeEnv = env.unwrapped
    twin = lanechange.batched_env(variant, 1, seed=seed)
    assert twin.autoreset
    assert len(host.controlled_vehicles) == twin.num_agents == host.config["controlled_vehicles"]
    # some actions get clipped
    actions = np.random.default_rng(seed + 100).uniform(-1.3, 1.3, size=(400, twin.num_agents, 2))

    obs, _ = env.reset(seed=seed)
    twin_obs, _ = twin.reset()
    episodes, steps_in_episode, moving_steps = 0, 0, 0
    for t, action in enumerate(actions):
        np.testing.assert_allclose(np.stack(obs), twin_obs[0].astype(np.float32), rtol=0, atol=0)
        np.testing.assert_allclose(host.world.obs, twin.obs, rtol=0, atol=TOL)
        seen = vehicle_states(host)
        expected = twin.state[0][:, [X, Y, HEADING, V]]
        np.testing.assert_allclose(seen, expected, rtol=0, atol=TOL, err_msg=f"step {t}")
        np.testing.assert_allclose(host.world.goals, twin.goals, rtol=0, atol=0)

        obs, reward, terminated, truncated, info = env.step(tuple(action))
        twin_obs, twin_rewards, twin_term, twin_trunc, twin_info = twin.step(action[None])
        steps_in_episode += 1
        np.testing.assert_allclose(info["agents_rewards"], twin_rewards[0], rtol=0, atol=TOL)
        assert reward == pytest.approx(float(twin_rewards[0].mean()), abs=TOL)
        assert info["agents_terminated"] == tuple(twin_term[0].tolist())
        assert info["agents_truncated"] == tuple(twin_trunc[0].tolist())
        moving_steps += int(np.any(np.abs(host.world.state[0, :, V]) > 0))
        if twin_info["done"][0]:
            assert terminated or truncated
            assert info["success"] == bool(twin_info["success"][0])
            assert info["episode_length"] == steps_in_episode == int(twin_info["episode_length"][0])
            # the twin's row is already the next episode; the host's last obs is the twin's final obs
            np.testing.assert_allclose(np.stack(obs), twin_info["final_obs"][0].astype(np.float32), atol=0)
            obs, _ = env.reset()
            episodes, steps_in_episode = episodes + 1, 0
        else:
            assert not (terminated or truncated)
    assert episodes >= 2, "the action sequence should span several episodes"
    assert moving_steps > 50
    env.close()


def test_same_seed_same_episode_and_another_seed_another() -> None:
    def rollout(seed: int) -> np.ndarray:
        env = LaneChangeEnv(variant="C2")
        env.reset(seed=seed)
        states = []
        for _ in range(20):
            env.step((np.array([1.0, 0.2]), np.array([0.5, -0.2])))
            states.append(env.world.state[0].copy())
        env.close()
        return np.stack(states)

    a, b, c = rollout(5), rollout(5), rollout(6)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_reset_seed_matches_twin_reset_seed_in_an_existing_env() -> None:
    host = LaneChangeEnv(variant="C2-fixed")
    twin = BatchedMultiAgentEnv(lanechange.make_scenario("C2-fixed"), 1, autoreset=False)
    for seed in (0, 1, 2):
        host.reset(seed=seed)
        twin.reset(seed=seed)
        np.testing.assert_array_equal(host.world.state, twin.state)
        np.testing.assert_array_equal(host.world.obs, twin.obs)
    host.close()
