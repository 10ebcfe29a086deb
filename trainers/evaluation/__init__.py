"""Moved: the evaluation is the top-level package :mod:`evaluation` (the application's commands are :mod:`iamarl`).

Only the two modules that code outside this worktree's scope still imports remain here as
aliases of their new homes, ``trainers.evaluation.rollout`` (``trainers/quick_eval.py``)
and ``trainers.evaluation.frechet`` (``benchmarks/evaluation_speed.py``); delete this
package once those import :mod:`evaluation.rollout` and :mod:`evaluation.frechet`.
"""
