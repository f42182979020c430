"""gearsim/analyses."""
