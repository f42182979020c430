"""gearsim/analyses/hb_sweep."""
