"""The SUMO plug-in of the evaluation: trained lane-change policies in SUMO traffic.

It measures what only a host with traffic can: collisions with traffic, the smallest gap
and time-to-collision to the other car and to traffic, traffic speed and the delay the
learned cars impose, per traffic level. It shares the evaluation's seeding
(:mod:`evaluation.seeding`), file writers, markdown tables and figure saving; it is the
only part of the evaluation that imports the SUMO host (and only when imported itself).

Modules:
    safety  gaps and time-to-collision of oriented boxes, the per-episode recorder
    levels  episodes per traffic level and their aggregates (:class:`~evaluation.sumo.levels.LevelResult`)
    report  ``sumo_eval.md``, the CSVs, the JSON and the figure
"""
