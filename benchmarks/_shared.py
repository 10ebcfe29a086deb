"""Pieces the trainer benchmarks share: sb3-contrib's TRPO set up as we compare against it, thread pinning, load.

``trainer_throughput.py`` (samples/s) and ``time_to_target.py`` (seconds until a goal-reach
rate) both train sb3-contrib's TRPO beside ours; this module holds the one definition of
that baseline (network, "defaults" and "matched" hyper-parameters, the vectorised env) so
the two scripts compare against the same thing. sb3-contrib is benchmark-only (the
``[bench]`` extra of ``pyproject.toml``) and is imported lazily.
"""

from __future__ import annotations

import os
from typing import Any

import torch

#: The network both sides train: ReLU 2 x 128 actor and critic (ours: ``TrainConfig.hidden``).
SB3_POLICY_KWARGS: dict[str, Any] = {"net_arch": {"pi": [128, 128], "vf": [128, 128]}}


def sb3_matched_kwargs(samples_per_update: int, num_envs: int) -> dict[str, Any]:
    """sb3-contrib TRPO hyper-parameters matched to ours (the TrainConfig defaults).

    10 CG steps, damping 0.1, Fisher on every 5th sample, lambda 0.98, max KL 0.01, 5 critic
    epochs in 8 minibatches with Adam at 1e-3, and ``samples_per_update`` env steps per update
    (split over ``num_envs`` envs)."""
    if samples_per_update % num_envs or samples_per_update % 8:
        raise ValueError(f"samples_per_update must be a multiple of num_envs ({num_envs}) and of 8, "
                         f"got {samples_per_update}")
    return {"n_steps": samples_per_update // num_envs, "batch_size": samples_per_update // 8,
            "n_critic_updates": 5, "cg_max_steps": 10, "cg_damping": 0.1, "target_kl": 0.01, "gae_lambda": 0.98,
            "sub_sampling_factor": 5, "learning_rate": 1e-3}


def make_sb3_env(env_id: str, num_envs: int, seed: int, env_kwargs: dict[str, Any] | None = None) -> Any:
    """``env_id`` for sb3: the plain Gymnasium env with one env, else ``num_envs`` in a ``DummyVecEnv``.

    DummyVecEnv (all envs in this process) rather than SubprocVecEnv: the env step costs
    tens of microseconds, far less than a pipe round trip, and the machine has 2 cores."""
    import gymnasium as gym

    if num_envs == 1:
        return gym.make(env_id, **(env_kwargs or {}))
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    return make_vec_env(env_id, n_envs=num_envs, seed=seed, env_kwargs=env_kwargs, vec_env_cls=DummyVecEnv)


def make_sb3_trpo(env: Any, matched: bool, seed: int, samples_per_update: int = 2048) -> Any:
    """sb3-contrib ``TRPO("MlpPolicy", env)`` with our network; its defaults, or :func:`sb3_matched_kwargs`."""
    from sb3_contrib import TRPO

    kwargs = sb3_matched_kwargs(samples_per_update, getattr(env, "num_envs", 1)) if matched else {}
    return TRPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0,
                policy_kwargs={**SB3_POLICY_KWARGS, "activation_fn": torch.nn.ReLU}, **kwargs)


def load_average() -> str:
    """The 1, 5 and 15 minute load averages (what ``uptime`` prints), for the record beside a measurement."""
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f}"
