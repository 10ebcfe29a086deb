"""A quick success-rate check of a run's final policies (the trainer's own acceptance helper).

``quick_success(run_dir, episodes=1000)`` plays exactly ``episodes`` episodes (one per env
of a batched env without autoreset, seeded) with every agent's final policy and returns
the success rate (every agent within the goal radius) and per-agent reach rates. The
full evaluation protocol (collisions, first arrival, Frechet, mixed agents) lives in
``trainers.evaluation``; this is the small, dependency-free check used by the training
benchmarks. ``python -m trainers.quick_eval RUN [RUN ...]`` prints it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from simcore.batched_env import BatchedMultiAgentEnv
from simcore.registry import make_scenario
from trainers.policy import load_run


def quick_success(
    run_dir: str | Path, episodes: int = 1000, *, seed: int = 12345, deterministic: bool = True, sa_only: bool = False
) -> dict[str, float]:
    run = load_run(run_dir)
    env = BatchedMultiAgentEnv(make_scenario(run.env_name, **run.env_config), episodes, seed=seed, autoreset=False)
    obs, _ = env.reset()
    rng = np.random.default_rng(seed)
    actions = np.zeros((episodes, env.num_agents, 2))
    success = np.zeros(episodes, dtype=bool)
    reached = np.zeros((episodes, env.num_agents), dtype=bool)
    length = np.zeros(episodes)
    for _ in range(env.scenario.max_steps):
        for i, policy in enumerate(run.policies):  # N <= 3 agents, every env in one call
            actions[:, i] = policy.act(obs[:, i], deterministic=deterministic, sa_only=sa_only, rng=rng)
        obs, _, _, _, info = env.step(actions)
        done = info["done"]  # without autoreset each env reports done once, on its last step
        success[done] = info["success"][done]
        reached[done] = info["reached"][done]
        length[done] = info["episode_length"][done]
        if env.finished.all():
            break
    out = {"success_rate": float(success.mean()), "mean_length": float(length.mean())}
    out.update({f"reach_{p.agent_name}": float(reached[:, i].mean()) for i, p in enumerate(run.policies)})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=12345)
    parser.add_argument("--stochastic", action="store_true")
    parser.add_argument("--sa-only", action="store_true")
    args = parser.parse_args()
    for run in args.runs:
        stats = quick_success(run, args.episodes, seed=args.seed, deterministic=not args.stochastic,
                              sa_only=args.sa_only)
        print(run, " ".join(f"{k}={v:.4f}" for k, v in stats.items()))


if __name__ == "__main__":
    main()
