"""Point-wise DTE speed sweep: one steady-state time integration per speed
(:func:`gearsim.analyses.dte.dte`), run through the sweep engine (:func:`gearsim.jobs.run_sweep`:
serial, local processes or Dask; every finished point stored at once, resumable).

::

    sweep = model.dte_sweep("2000:6000:21 rpm", "150 N*m", damping=0.02, out="dte_sweep.nc")
    sweep.plot_tracks()

Also here: :func:`run_point_sweep`, the engine call shared with the batch of run-ups
(:mod:`gearsim.analyses.runup_grid`), and :class:`PointSweepResult`, their result.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field

import numpy as np

from gearsim.case.units import as_si, as_si_range
from gearsim.case.limits import as_count, as_torque, check_speed
from gearsim.results.base import Result, new_axes

RPM = 60.0 / (2.0 * np.pi)


class PointSweepResult(Result):
    """The dataset of a point-wise sweep through the engine (SI units; one dimension per
    sweep axis, ``status``/``reason`` per point), with what the run did.

    Attributes
    ----------
    dataset : xarray.Dataset
    path : str or None
        The result file (``out``), if any.
    computed : list of int
        Points computed in this run; the others were reused from an earlier one (``reused``).
    """

    kind = "point_sweep"

    def __init__(self, dataset, path=None, computed=(), reused=0):
        self.dataset = dataset
        self.path = path
        self.computed = list(computed)
        self.reused = int(reused)

    @property
    def n_failed(self) -> int:
        """Points whose status is not ok."""
        return int((np.asarray(self.dataset["status"].values) != "ok").sum())

    def to_dataset(self):
        ds = self.dataset.copy()
        ds.attrs["gearsim_result"] = self.kind
        return ds

    @classmethod
    def from_dataset(cls, ds):
        return cls(ds, None, [], int(ds.sizes[next(iter(ds["status"].dims))]))

    def summary(self) -> dict:
        st = np.asarray(self.dataset["status"].values)
        return {"points": int(st.size), "failed": self.n_failed, "computed": len(self.computed),
                "reused": self.reused, "result": self.path or ""}


class DTESweepResult(PointSweepResult):
    """Steady-state DTE figures against the input speed: ``dte_rms``, ``dte_peak_to_peak``,
    ``dte_mean`` [m], ``dynamic_factor`` on ``(speed, mesh)``, ``order_amplitude`` [m] on
    ``(speed, mesh, order)``, ``n_periods``; ``speed`` [rad/s]."""

    kind = "dte_sweep"

    @property
    def speed(self) -> np.ndarray:
        """The speeds [rad/s]."""
        return np.asarray(self.dataset["speed"].values)

    def summary(self) -> dict:
        out = super().summary()
        ds = self.dataset
        for m in ds["mesh"].values:
            rms = np.asarray(ds["dte_rms"].sel(mesh=m).values)
            if np.isfinite(rms).any():
                i = int(np.nanargmax(rms))
                out[f"{m}.dte_rms_max_m"] = float(rms[i])
                out[f"{m}.speed_at_max_rad_s"] = float(self.speed[i])
        return out

    def plot_tracks(self, ax=None, mesh: str | None = None, orders=None):
        """DTE amplitude [µm] of each mesh order against the speed [rpm] (every mesh, or
        ``mesh``; orders 1..3 by default)."""
        ax = new_axes(ax)
        ds = self.dataset
        orders = list(orders) if orders is not None else \
            [int(o) for o in ds["order"].values[:3]]
        for m in ([mesh] if mesh else [str(v) for v in ds["mesh"].values]):
            for o in orders:
                a = ds["order_amplitude"].sel(mesh=m, order=o).values
                ax.plot(self.speed * RPM, a * 1e6, marker=".", label=f"{m} order {o}")
        ax.set_xlabel("input speed [rpm]")
        ax.set_ylabel("DTE amplitude [µm]")
        ax.legend()
        ax.grid(alpha=0.3)
        return ax

    def plot_rms(self, ax=None, quantity: str = "dte_rms"):
        """A per-mesh figure (``dte_rms``, ``dte_peak_to_peak`` [µm] or ``dynamic_factor``)
        against the speed [rpm]."""
        ax = new_axes(ax)
        ds = self.dataset
        scale = 1.0 if quantity == "dynamic_factor" else 1e6
        for m in ds["mesh"].values:
            ax.plot(self.speed * RPM, ds[quantity].sel(mesh=m).values * scale, marker=".",
                    label=str(m))
        ax.set_xlabel("input speed [rpm]")
        ax.set_ylabel(quantity.replace("_", " ") + ("" if scale == 1.0 else " [µm]"))
        ax.legend()
        ax.grid(alpha=0.3)
        return ax


def run_point_sweep(point, axis_name: str, values, unit: str, model, *, out=None,
                    resume=False, overwrite=False, executor="serial", workers=None,
                    scheduler=None, progress=None, desc="sweep", result_class=PointSweepResult,
                    unrecorded_frame_terms=None):
    """Run ``point`` over one axis through :func:`gearsim.jobs.run_sweep` into ``out`` (a
    temporary file when None: nothing kept); the case text of ``model`` is stored and hashed
    for resume, with (planetary sets) whether the carrier-frame terms are in
    (:mod:`gearsim.analyses.frame_record`; ``unrecorded_frame_terms``: how the points of a store
    written before that record were computed). Returns ``result_class(dataset, out, computed,
    reused)``."""
    from gearsim.jobs import Axis, Grid, run_sweep
    from gearsim.analyses.frame_record import frame_record, reconciler
    grid = Grid((Axis(axis_name, tuple(float(v) for v in values), unit),))
    attrs = {"case_name": model.case.name, "gearsim_result": result_class.kind}
    kw = dict(executor=executor, workers=workers, scheduler=scheduler, resume=resume,
              overwrite=overwrite, case_text=model.text,
              case_files=model.case.referenced_file_hashes(), desc=desc, attrs=attrs,
              progress=progress, record=frame_record(model),
              reconcile=reconciler(unrecorded_frame_terms))
    if out is None:
        with tempfile.TemporaryDirectory(prefix="gearsim-") as tmp:
            run = run_sweep(point, grid, os.path.join(tmp, "sweep.nc"), **kw)
            ds = run.dataset.load()
        return result_class(ds, None, run.computed, run.reused)
    run = run_sweep(point, grid, os.fspath(out), **kw)
    return result_class(run.dataset, run.path, run.computed, run.reused)


@dataclass(frozen=True)
class DTEPoint:
    """Steady-state DTE figures at ``point = {"speed": rad/s}`` (picklable: plain fields only).

    Parameters
    ----------
    case_text, source : str
        The case TOML (damping already in it) and its file (for relative paths).
    torque : float or None
        Input torque [N m] (None: the case's).
    orders : int
        Mesh orders kept in ``order_amplitude``.
    options : tuple of (name, value)
        Further keyword arguments of :func:`gearsim.analyses.dte.dte_of_lti` (backend, ...).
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
            "dynamic_factor": ("mesh",), "mesh_force_max": ("mesh",),
            "static_mesh_force": ("mesh",), "order_amplitude": ("mesh", "order"),
            "n_periods": ()}
    var_attrs = {"dte_rms": {"units": "m", "long_name": "RMS of the DTE fluctuation"},
                 "dte_peak_to_peak": {"units": "m", "long_name": "DTE peak-to-peak"},
                 "dte_mean": {"units": "m", "long_name": "mean DTE"},
                 "dynamic_factor": {"units": "1", "long_name": "max dynamic / static mesh force"},
                 "mesh_force_max": {"units": "N", "long_name": "largest dynamic mesh force"},
                 "static_mesh_force": {"units": "N", "long_name": "static mesh force"},
                 "order_amplitude": {"units": "m", "long_name": "DTE amplitude per mesh order"},
                 "n_periods": {"units": "1", "long_name": "base periods to steady state"}}

    @property
    def coords(self) -> dict:
        return {"mesh": np.array(self.meshes), "order": np.arange(1, self.orders + 1)}

    @property
    def sweep_id(self) -> str:
        """What is computed, checked on resume (the case itself is hashed apart)."""
        return (f"gearsim.analyses.dte_grid.DTEPoint(torque={self.torque!r}, "
                f"orders={self.orders}, options={self.options!r})")

    def __call__(self, point: dict) -> dict:
        from gearsim.analyses.dte import dte_of_lti
        from gearsim.assembly.lti import build_lti_model
        from gearsim.case.loader import loads_case
        lti = build_lti_model(loads_case(self.case_text, source=self.source))
        res = dte_of_lti(lti, float(point["speed"]), self.torque, harmonics=self.orders,
                         progress=False, **dict(self.options))
        out = {k: np.zeros(len(self.meshes)) for k in ("dte_rms", "dte_peak_to_peak", "dte_mean",
                                                       "dynamic_factor", "mesh_force_max",
                                                       "static_mesh_force")}
        out["order_amplitude"] = np.zeros((len(self.meshes), self.orders))
        for j, mesh in enumerate(self.meshes):
            s = res.mesh_summary(mesh)
            for k in ("dte_rms", "dte_peak_to_peak", "dte_mean", "dynamic_factor",
                      "mesh_force_max", "static_mesh_force"):
                out[k][j] = s[k]
            out["order_amplitude"][j] = res.order_amplitudes(mesh, self.orders)
        out["n_periods"] = float(res.n_periods)
        return out


def dte_sweep(model, speed, torque=None, *, progress=None, out=None, resume: bool = False,
              overwrite: bool = False, executor: str = "serial", workers: int | None = None,
              scheduler: str | None = None, damping=None, harmonics: int = 10,
              unrecorded_frame_terms: bool | None = None, **dte_options) -> DTESweepResult:
    """Point-wise DTE speed sweep: :func:`gearsim.analyses.dte.dte` at every speed, through
    the sweep engine.

    Parameters
    ----------
    model : gearsim.Model
    speed : range
        ``"2000:6000:21 rpm"``, ``"2000,4000 rpm"``, an array of rad/s or a pint array
        (:func:`gearsim.case.units.as_si_range`).
    torque : str, pint.Quantity or float, optional
        Input torque (default ``[operating] torque``).
    progress, out, resume, overwrite, executor, workers, scheduler
        As every long analysis (:mod:`gearsim.jobs`): ``out`` is the result file, each
        finished point is stored in ``out + ".parts"`` at once; ``resume`` continues it.
    damping : float, optional
        Modal damping ratio replacing ``[damping] modal_ratio``.
    harmonics : int
        Mesh orders of ``order_amplitude``.
    unrecorded_frame_terms : bool, optional
        Planetary sets: how the points of a store written before sweeps recorded the
        carrier-frame terms were computed (:mod:`gearsim.analyses.frame_record`; without it such a
        store is refused on resume).
    **dte_options
        The other keyword arguments of :func:`gearsim.analyses.dte.dte` (``nonlinear``,
        ``backend``, ``max_frequency``, ``steps_per_period``, ...).

    Returns
    -------
    DTESweepResult
        Failed points have status ``"failed"`` and a reason; the sweep goes on.
    """
    from gearsim.analyses.dte import check_model_options
    model = model.with_damping(damping)
    speeds = as_si_range(speed, "speed", "speed", positive=True)
    check_speed(float(np.max(speeds)), "speed", speed)
    torque = as_torque(torque)
    opts = dict(dte_options)
    for k in ("progress", "case_text"):
        opts.pop(k, None)
    for k in ("max_frequency",):
        if opts.get(k) is not None:
            opts[k] = as_si(opts[k], "frequency", k, positive=True)
    if opts.get("max_step") is not None:
        opts["max_step"] = as_si(opts["max_step"], "time", "max_step", positive=True)
    check_model_options(opts.get("samples", 32), opts.get("rtol", 1e-8))
    harmonics = as_count(harmonics, "harmonics", 1)
    point = DTEPoint(model.text, model.path and os.path.abspath(model.path), torque,
                     int(harmonics), tuple(sorted(opts.items())),
                     tuple(m.name for m in model.case.meshes))
    return run_point_sweep(point, "speed", speeds, "rad/s", model, out=out, resume=resume,
                           overwrite=overwrite, executor=executor, workers=workers,
                           scheduler=scheduler, progress=progress, desc="dte sweep",
                           result_class=DTESweepResult,
                           unrecorded_frame_terms=unrecorded_frame_terms)
