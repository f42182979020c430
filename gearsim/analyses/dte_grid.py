"""Point function of a point-wise DTE speed sweep: one steady-state time integration per speed
(:func:`gearsim.analyses.dte.run_dte`), run through the sweep engine (serial, local processes or Dask;
checkpointed per point, resumable)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class DTEPoint:
    """Steady-state DTE figures at ``point = {"speed": rad/s}`` (picklable: plain fields only).

    Parameters
    ----------
    case_text, source : str
        The case TOML and its file (for relative paths).
    torque : float or None
        Input torque [N m] (None: the case's).
    orders : int
        Mesh orders kept in ``order_amplitude``.
    options : tuple of (name, value)
        Further keyword arguments of :func:`gearsim.analyses.dte.run_dte` (backend, damping, ...).
    meshes : tuple of str
        Mesh names (the ``mesh`` coordinate).
    """
    case_text: str
    source: str | None
    torque: float | None
    orders: int
    options: tuple = field(default_factory=tuple)
    meshes: tuple = ()

    dims = {"dte_rms": ("mesh",), "dte_peak_to_peak": ("mesh",), "dte_mean": ("mesh",),
            "dynamic_factor": ("mesh",), "order_amplitude": ("mesh", "order"),
            "n_periods": ()}
    var_attrs = {"dte_rms": {"units": "m", "long_name": "RMS of the DTE fluctuation"},
                 "dte_peak_to_peak": {"units": "m", "long_name": "DTE peak-to-peak"},
                 "dte_mean": {"units": "m", "long_name": "mean DTE"},
                 "dynamic_factor": {"units": "1", "long_name": "max dynamic / static mesh force"},
                 "order_amplitude": {"units": "m", "long_name": "DTE amplitude per mesh order"},
                 "n_periods": {"units": "1", "long_name": "base periods to steady state"}}

    @property
    def coords(self) -> dict:
        return {"mesh": np.array(self.meshes), "order": np.arange(1, self.orders + 1)}

    @property
    def sweep_id(self) -> str:
        """What is computed, checked on resume (the case itself is hashed apart)."""
        return (f"gearsim.analyses.dte_grid.DTEPoint(torque={self.torque!r}, orders={self.orders}, "
                f"options={self.options!r})")

    def __call__(self, point: dict) -> dict:
        from gearsim.case.loader import loads_case
        from gearsim.analyses.dte import run_dte
        case = loads_case(self.case_text, source=self.source)
        res = run_dte(case, float(point["speed"]), self.torque, harmonics=self.orders,
                      progress=False, **dict(self.options))
        out = {k: np.zeros(len(self.meshes)) for k in ("dte_rms", "dte_peak_to_peak", "dte_mean",
                                                       "dynamic_factor")}
        out["order_amplitude"] = np.zeros((len(self.meshes), self.orders))
        for j, mesh in enumerate(self.meshes):
            s = res.summary(mesh)
            out["dte_rms"][j] = s["dte_rms"]
            out["dte_peak_to_peak"][j] = s["dte_peak_to_peak"]
            out["dte_mean"][j] = s["dte_mean"]
            out["dynamic_factor"][j] = s["dynamic_factor"]
            out["order_amplitude"][j] = res.order_amplitudes(mesh, self.orders)
        out["n_periods"] = float(res.n_periods)
        return out
