"""trainers package (see README)."""
