"""Point function of a batch of run-ups (e.g. one per torque) through the sweep engine: each
point is a full transient run-up (:func:`gearsim.analyses.runup.run_runup`); its order tracks are
resampled onto a fixed speed grid so that every point has the same shape."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class RunupPoint:
    """Order tracks of one run-up at ``point = {"torque": N m}`` (picklable: plain fields).

    Parameters
    ----------
    case_text, source : str
        The case TOML and its file.
    speed_from, speed_to, duration : float
        The run-up [rad/s, rad/s, s].
    orders : int
        Mesh orders tracked (1..orders).
    meshes : tuple of str
    n_track : int
        Speeds of the output grid (``track_speed``), from ``speed_from`` to ``speed_to``.
    options : tuple of (name, value)
        Further keyword arguments of :func:`gearsim.analyses.runup.run_runup`.
    """
    case_text: str
    source: str | None
    speed_from: float
    speed_to: float
    duration: float
    orders: int
    meshes: tuple
    n_track: int = 100
    options: tuple = field(default_factory=tuple)

    dims = {"track_amplitude": ("mesh", "track_speed", "order")}
    var_attrs = {"track_amplitude": {"units": "m",
                                     "long_name": "DTE amplitude of each mesh order (one-sided)"}}

    @property
    def coords(self) -> dict:
        return {"mesh": np.array(self.meshes),
                "track_speed": np.linspace(self.speed_from, self.speed_to, self.n_track),
                "order": np.arange(1, self.orders + 1)}

    @property
    def sweep_id(self) -> str:
        return (f"gearsim.analyses.runup_grid.RunupPoint({self.speed_from!r}, {self.speed_to!r}, "
                f"{self.duration!r}, orders={self.orders}, n_track={self.n_track}, "
                f"options={self.options!r})")

    def __call__(self, point: dict) -> dict:
        from gearsim.case.loader import loads_case
        from gearsim.analyses.runup import run_runup
        case = loads_case(self.case_text, source=self.source)
        res = run_runup(case, self.speed_from, self.speed_to, self.duration,
                        float(point["torque"]), orders=self.orders, progress=False,
                        **dict(self.options))
        grid = self.coords["track_speed"]
        order = np.argsort(res.speed)
        out = np.full((len(self.meshes), self.n_track, self.orders), np.nan)
        for j, mesh in enumerate(self.meshes):
            for k in range(1, self.orders + 1):
                amp = res.amplitude(mesh, k)
                out[j, :, k - 1] = np.interp(grid, res.speed[order], amp[order],
                                             left=np.nan, right=np.nan)
        return {"track_amplitude": out}
