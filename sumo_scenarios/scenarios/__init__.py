"""The shipped scenario files (``C2.toml``, ``C2-fixed.toml``); a package so that wheels include them.

Load them with :func:`sumo_scenarios.load_scenario` (``"C2"``, ``"C2-fixed"``); the format
is documented in ``sumo_scenarios/README.md``.
"""
