"""Parametric-resonance stability chart over speed and the mesh-stiffness variation."""
import matplotlib.pyplot as plt

import gearsim

model = gearsim.load("cases/spur_pair_involute.toml")
chart = model.stability("5000:60000:31 rpm", vary={"mesh.stiffness_variation": "0:2:5"},
                        samples=16)
for region in chart.regions:                # labelled unstable regions
    print(region.label, region.speed_range, region.max_multiplier)
ax = chart.plot_chart()
ax.figure.savefig("stability.png", dpi=100)
plt.close("all")
