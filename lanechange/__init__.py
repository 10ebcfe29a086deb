"""lanechange package (see README)."""
