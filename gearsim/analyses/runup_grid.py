"""A batch of run-ups (one per torque) through the sweep engine: each point is a full
transient run-up (:func:`gearsim.analyses.runup.runup`); its order tracks are resampled onto a
fixed speed grid (``track_speed``) so that every point has the same shape.

::

    batch = model.runup_batch("2000 rpm", "20000 rpm", "0.1 s", "60,140 N*m", damping=0.02)
    batch.plot_tracks()
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from gearsim.analyses.dte_grid import RPM, PointSweepResult, run_point_sweep
from gearsim.case.units import as_si, as_si_range
from gearsim.case.limits import as_count, as_speed, as_torque
from gearsim.errors import CaseError
from gearsim.results.base import new_axes


class RunupBatchResult(PointSweepResult):
    """Order tracks of a batch of run-ups: ``track_amplitude`` [m] on ``(torque, mesh,
    track_speed, order)``, ``torque`` [N m], ``track_speed`` [rad/s]."""

    kind = "runup_batch"

    def summary(self) -> dict:
        out = super().summary()
        ds = self.dataset
        a = np.asarray(ds["track_amplitude"].values)
        for j, T in enumerate(ds["torque"].values):
            for i, m in enumerate(ds["mesh"].values):
                if np.isfinite(a[j, i, :, 0]).any():
                    out[f"{m}.order1_peak_m@{float(T):g}N_m"] = float(np.nanmax(a[j, i, :, 0]))
        return out

    def plot_tracks(self, ax=None, mesh: str | None = None, order: int = 1):
        """The order-``order`` amplitude [µm] against the speed [rpm], one line per torque."""
        ax = new_axes(ax)
        ds = self.dataset
        m = mesh or str(ds["mesh"].values[0])
        sp = np.asarray(ds["track_speed"].values) * RPM
        for T in ds["torque"].values:
            a = ds["track_amplitude"].sel(torque=T, mesh=m, order=order).values
            ax.plot(sp, a * 1e6, label=f"{float(T):g} N m")
        ax.set_xlabel("input speed [rpm]")
        ax.set_ylabel(f"{m} order {order} DTE amplitude [µm]")
        ax.legend()
        ax.grid(alpha=0.3)
        return ax


@dataclass(frozen=True)
class RunupPoint:
    """Order tracks of one run-up at ``point = {"torque": N m}`` (picklable: plain fields).

    Parameters
    ----------
    case_text, source : str
        The case TOML (damping already in it) and its file.
    speed_from, speed_to, duration : float
        The run-up [rad/s, rad/s, s].
    orders : int
        Mesh orders tracked (1..orders).
    meshes : tuple of str
    n_track : int
        Speeds of the output grid (``track_speed``), from ``speed_from`` to ``speed_to``.
    options : tuple of (name, value)
        Further keyword arguments of :func:`gearsim.analyses.runup.runup_system`; the model
        options ``nonlinear``, ``rotation_terms``, ``samples``, ``max_frequency`` build it.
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
        from gearsim.analyses.runup import runup_system
        from gearsim.assembly.lti import build_lti_model
        from gearsim.assembly.reduction import gear_system
        from gearsim.case.loader import loads_case
        lti = build_lti_model(loads_case(self.case_text, source=self.source))
        opts = dict(self.options)
        model_kw = {k: opts.pop(k) for k in ("nonlinear", "rotation_terms", "samples",
                                             "max_frequency") if k in opts}
        gs = gear_system(lti, self.speed_from, float(point["torque"]), **model_kw)
        res = runup_system(gs, self.speed_from, self.speed_to, self.duration,
                           orders=self.orders, progress=False, **opts)
        grid = self.coords["track_speed"]
        order = np.argsort(res.speed)
        out = np.full((len(self.meshes), self.n_track, self.orders), np.nan)
        for j, mesh in enumerate(self.meshes):
            for k in range(1, self.orders + 1):
                amp = res.amplitude(mesh, k)
                out[j, :, k - 1] = np.interp(grid, res.speed[order], amp[order],
                                             left=np.nan, right=np.nan)
        return {"track_amplitude": out}


def runup_batch(model, speed_from, speed_to, duration, torques, *, damping=None,
                orders: int = 3, n_track: int = 100, executor: str = "serial",
                workers: int | None = None, scheduler: str | None = None, out=None,
                resume: bool = False, overwrite: bool = False, progress=None,
                unrecorded_frame_terms: bool | None = None,
                **runup_options) -> RunupBatchResult:
    """A batch of run-ups, one per torque (:func:`gearsim.analyses.runup.runup` each),
    through the sweep engine.

    Parameters
    ----------
    model : gearsim.Model
    speed_from, speed_to, duration
        As :func:`gearsim.analyses.runup.runup`.
    torques : range
        ``"60,140 N*m"``, ``"50:150:3 N*m"``, an array of N m or a pint array.
    damping : float, optional
        Modal damping ratio replacing ``[damping] modal_ratio``.
    orders : int
        Mesh orders tracked.
    n_track : int
        Speeds of the common output grid ``track_speed``.
    executor, workers, scheduler, out, resume, overwrite, progress
        As every long analysis (:mod:`gearsim.jobs`): each finished run-up is stored in
        ``out + ".parts"`` at once.
    unrecorded_frame_terms : bool, optional
        Planetary sets: how the points of a store written before sweeps recorded the
        carrier-frame terms were computed (:mod:`gearsim.analyses.frame_record`; without it such a
        store is refused on resume).
    **runup_options
        The other keyword arguments of :func:`gearsim.analyses.runup.runup` (``backend``,
        ``block_periods``, ``steps_per_period``, ``start``, ...; not its own ``out``).

    Returns
    -------
    RunupBatchResult
    """
    from gearsim.analyses.dte import check_model_options
    from gearsim.analyses.runup import _check_ramp
    model = model.with_damping(damping)
    f = as_speed(speed_from, "speed_from")
    t = as_speed(speed_to, "speed_to")
    d = as_si(duration, "time", "duration", positive=True)
    if None in (f, t, d):
        raise CaseError("speed_from, speed_to and duration must be given")
    _check_ramp(f, t, d)
    T = np.asarray([as_torque(v, "torques") for v in
                    as_si_range(torques, "torque", "torques")], dtype=float)
    for k in ("chunks", "callback", "case_text"):
        if k in runup_options:
            raise CaseError(f"{k}: not an option of a batch of run-ups")
    opts = dict(runup_options)
    if opts.get("max_frequency") is not None:
        opts["max_frequency"] = as_si(opts["max_frequency"], "frequency", "max_frequency",
                                      positive=True)
    if opts.get("max_step") is not None:
        opts["max_step"] = as_si(opts["max_step"], "time", "max_step", positive=True)
    check_model_options(opts.get("samples", 32), opts.get("rtol", 1e-7))
    orders = as_count(orders, "orders", 1)
    n_track = as_count(n_track, "n_track", 2)
    point = RunupPoint(model.text, model.path and os.path.abspath(model.path), f, t, d,
                       int(orders), tuple(m.name for m in model.case.meshes), int(n_track),
                       options=tuple(sorted(opts.items())))
    return run_point_sweep(point, "torque", T, "N*m", model, out=out, resume=resume,
                           overwrite=overwrite, executor=executor, workers=workers,
                           scheduler=scheduler, progress=progress, desc="runup batch",
                           result_class=RunupBatchResult,
                           unrecorded_frame_terms=unrecorded_frame_terms)
