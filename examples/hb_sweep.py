"""Steady-state DTE against speed by harmonic balance, with Hill stability of each point."""
import matplotlib.pyplot as plt

import gearsim

model = gearsim.load("cases/spur_pair_involute.toml")
sweep = model.hb_sweep("2000:40000:120 rpm", harmonics=10, damping=0.02)
print(sweep.summary())                      # resonance peaks, unstable ranges
ax = sweep.plot_dte()                       # stable branches solid, unstable dashed
ax.figure.savefig("hb_sweep.png", dpi=100)
sweep.save("hb_sweep.nc")                   # gearsim.open_result("hb_sweep.nc") reads it back
plt.close("all")
