"""Evaluation of trained runs: the paper's protocol, its figures and the reproduction.

Modules:
    frechet     discrete Fréchet distance (iterative, vectorised wavefront)
    metrics     success, per-agent outcomes, collisions by kind, first arrival, mean ± std
    rollout     seeded batched evaluation episodes, trajectory recording, SA-vs-full pairs
    mixed       combinations of agents from different training seeds
    pipeline    evaluates a set of runs end to end into tables, CSVs and JSON
    figures     matplotlib figures, each written as PNG with its data as CSV
    report      ``report.md`` with Tables I and II beside the paper's numbers
    reproduce   the whole experimental section: train (parallel, resumable), evaluate, report
    cli         ``iamarl evaluate`` and ``iamarl reproduce``
"""
