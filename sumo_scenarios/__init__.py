"""sumo_scenarios package (see README)."""
