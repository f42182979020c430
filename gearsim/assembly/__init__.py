"""gearsim/assembly."""
