"""Alias of :mod:`evaluation.rollout` (see :mod:`trainers.evaluation`)."""

from evaluation.rollout import DEFAULT_BATCH_SIZE, Rollout, Trajectories, chunk_seed, run_episodes

__all__ = ["DEFAULT_BATCH_SIZE", "Rollout", "Trajectories", "chunk_seed", "run_episodes"]
