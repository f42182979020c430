"""gearsim/elements/mesh."""
