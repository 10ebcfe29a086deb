"""The evaluation layer: the paper's protocol, SUMO's safety metrics, the reports and figures.

It takes policies and runs as structural types (:mod:`evaluation.protocols`) and
:class:`~simcore.scenario.Scenario` objects, and imports the core (``simcore``), in the
SUMO plug-in the SUMO host, and of the trainer only its torch-free algorithm registry
(:mod:`trainers.algorithms`: names, titles, which have a single-agent module); never the
application (:mod:`iamarl` reads run folders and hands them in). Neither the trainer nor
a host imports it back.

Modules:
    protocols   what evaluation needs of a policy and a run; ``scenario_of(run)``
    seeding     the one seeding rule (``derived_seed(seed, k)``) of every evaluation
    frechet     discrete Fréchet distance (iterative, vectorised wavefront)
    metrics     success, per-agent outcomes, collisions by kind, first arrival, mean ± std
    rollout     seeded batched evaluation episodes (exactly N), trajectory recording
    compromise  SA-only vs full replays of the same episodes, Fréchet shares (Figure 4)
    mixed       teams of agents from different training seeds (Table II)
    pipeline    evaluates a set of runs end to end into tables, CSVs and JSON
    figures     matplotlib figures, each written as PNG with its data as CSV; ``save_figure``
    films       filmstrips and GIFs of final policies, drawn by the domain's renderer
    files       atomic text, CSV and JSON writers
    markdown    markdown tables
    report      ``report.md`` with Tables I and II beside the paper's numbers
    sumo        the SUMO plug-in: TTC, minimum gap, imposed delay per traffic level
"""
