"""Dynamic transmission error of the shipped spur pair at 3000 rpm and 150 N m."""
import matplotlib.pyplot as plt

import gearsim

model = gearsim.load("cases/spur_pair_involute.toml")
dte = model.dte("3000 rpm", "150 N*m", damping=0.02, max_frequency="20 kHz")
print(dte.summary())                        # rms, peak-to-peak [m], dynamic factor, ...
fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6))
dte.plot_trace(ax=top)
dte.plot_spectrum(ax=bottom)                # mesh orders
fig.savefig("dte.png", dpi=100)
plt.close("all")
