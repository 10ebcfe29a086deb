"""The shipped lane-change scenario files (``C2.toml``, ``C2-fixed.toml``, ``C3.toml``, ``C4.toml``).

A package so that wheels include them.

Each file describes its variant completely: the road, the learned cars, reward and noise,
and the background traffic (SUMO vTypes with the batched model's IDM/MOBIL keys, and the
traffic levels). ``lanechange.batched_env(variant, traffic=LEVEL)`` reads its traffic
tables (:mod:`simcore.traffic_file`); :func:`sumo_scenarios.load_scenario` (``"C2"``,
``"C2-fixed"``, ``"C3"``, ``"C4"``) reads all of it for the SUMO host. The format is documented in
``sumo_scenarios/README.md``.
"""
