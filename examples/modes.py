"""Modes of the paper's assembly I: the table, and the mode shapes of the first modes."""
import matplotlib.pyplot as plt

import gearsim

model = gearsim.load("cases/paper/assembly_I.toml")
modes = model.modal(n_modes=8)
print(modes.table())                        # frequencies, labels, the paper's values and error
axes = modes.plot_mode_shapes(modes=range(1, 5))   # one axes per mode
axes[0].figure.savefig("modes.png", dpi=100)
plt.close("all")
