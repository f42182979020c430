"""gearsim/results."""
