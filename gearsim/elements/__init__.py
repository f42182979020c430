"""gearsim/elements."""
