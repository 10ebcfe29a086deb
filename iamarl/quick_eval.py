"""A quick success-rate check of a run's final policies (the trainer's own acceptance helper).

``quick_success(run_dir, episodes=1000)`` plays exactly ``episodes`` seeded episodes with
every agent's final policy (:func:`evaluation.rollout.run_episodes`, the same
episodes as ``iamarl evaluate --seed`` with that seed) and returns the success rate
(every agent within the goal radius), the mean episode length and per-agent reach rates:
the small summary the training benchmarks print. The full protocol (collisions, first
arrival, Frechet, mixed agents) is ``iamarl evaluate``. ``python -m iamarl.quick_eval
RUN [RUN ...]`` prints it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from evaluation.rollout import run_episodes
from simcore.registry import make_scenario
from trainers.policy import load_run


def quick_success(
    run_dir: str | Path, episodes: int = 1000, *, seed: int = 12345, deterministic: bool = True, sa_only: bool = False
) -> dict[str, float]:
    """Success rate, mean episode length and ``reach_<agent>`` rates of ``episodes`` seeded episodes.

    Sampled actions (``deterministic=False``) come from each policy's own generator,
    seeded when the run is loaded, so the result is repeatable too."""
    run = load_run(run_dir)
    outcomes = run_episodes(make_scenario(run.env_name, **run.env_config), run.policies, episodes, seed=seed,
                            sa_only=sa_only, deterministic=deterministic).outcomes
    out = {"success_rate": float(outcomes.success.mean()), "mean_length": float(outcomes.episode_length.mean())}
    out.update({f"reach_{name}": float(outcomes.reached[:, i].mean()) for i, name in enumerate(outcomes.agent_names)})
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
