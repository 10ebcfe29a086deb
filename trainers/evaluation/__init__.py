"""Evaluation of trained runs: the paper's protocol, its figures and the reproduction.

Modules:
    protocols   what evaluation needs of a policy and a run (structural types)
    frechet     discrete Fréchet distance (iterative, vectorised wavefront)
    metrics     success, per-agent outcomes, collisions by kind, first arrival, mean ± std
    rollout     seeded batched evaluation episodes (exactly N), trajectory recording
    compromise  SA-only vs full replays of the same episodes, Fréchet shares (Figure 4)
    mixed       teams of agents from different training seeds (Table II)
    pipeline    evaluates a set of runs end to end into tables, CSVs and JSON
    figures     matplotlib figures, each written as PNG with its data as CSV
    films       filmstrips and GIFs of final policies (simcore.pictures)
    files       atomic text, CSV and JSON writers
    report      ``report.md`` with Tables I and II beside the paper's numbers
    reproduce   the whole experimental section: train (parallel, resumable), evaluate, report
    cli         ``iamarl evaluate`` and ``iamarl reproduce``
"""
