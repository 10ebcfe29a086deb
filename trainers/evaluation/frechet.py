"""Alias of :mod:`evaluation.frechet` (see :mod:`trainers.evaluation`)."""

from evaluation.frechet import frechet_distance, frechet_distance_batch

__all__ = ["frechet_distance", "frechet_distance_batch"]
