"""Parametric-resonance stability chart of the LTV gear model over speed and one parameter.

The time-varying mesh stiffness (Vinayak & Singh 1998, §3.3, eqs. 17, 23: ``Gamma(theta*)``,
``h(theta*)``) makes the homogeneous LTV model

.. math:: M \\ddot q + C \\dot q + K(\\tau) q = 0, \\qquad \\tau = \\Omega t

parametrically excited: near ``f_mesh = 2 f_i / k`` (primary) and ``(f_i + f_j) / k`` (sum
combination) its solutions grow without bound unless damping stops them. At each point of a
grid (speed x parameter) the chart computes the **stability margin** ``max |mu|`` (the largest
Floquet multiplier over one base period, :func:`solvers.floquet.floquet_ltv`: the monodromy
matrix with all columns at once, Gauss-Legendre) of the system reduced to the first ``M``
elastic modes of its mean (:func:`gearsim.analyses.perturbation.modal_projection`; rigid-body modes are
exactly decoupled, the truncation of higher modes is the approximation, stated in the result).

* The transmission error and the load only force the system: they do not enter its stability
  (the LTV model is linear); a torque axis therefore gives a chart that is constant along it.
* Parameter ``mesh.stiffness_variation = s`` scales the fluctuating part of the mesh stiffness
  relative to the case's own: ``K(tau) = <K> + s (K(tau) - <K>)`` (``s = 1`` is the case, ``s =
  0`` the LTI model). Any other parameter is a case field path (:mod:`gearsim.case.fields`):
  ``meshes[0].contact_ratio``, ``meshes[0].damping_ratio``, ``damping.modal_ratio``,
  ``shafts[0].lateral_stiffness``, ``operating.torque``, ...
* Points run through :func:`gearsim.jobs.run_sweep` (serial, local processes, Dask; checkpoints
  and resume). Each worker builds the reduced system once per parameter value; the speed only
  sets ``Omega`` (the stiffness samples are functions of the mesh phase).
* **Regions**: connected components (8-neighbour) of the unstable set ``max |mu| > 1 + tol``,
  each labelled by the nearest resonance condition of the LTI modes at the component's lowest
  parameter row (primary ``2 f_i / k``, combination ``(f_i + f_j)/k``, ``k = 1..3``, among the
  conditions with a first-order coupling, :mod:`gearsim.analyses.perturbation`); ``f_base = speed x
  teeth`` for one mesh.
"""

from __future__ import annotations

import functools
import math
import os
import re
from dataclasses import dataclass, field

import numpy as np

from gearsim.errors import CaseError
from gearsim.jobs.grid import Axis, Grid, parse_axis

VARIATION = "mesh.stiffness_variation"
SPEED = "speed"
DEFAULT_SPEED_POINTS = 61
DEFAULT_PARAMETER_POINTS = 11
#: Default modal basis: elastic modes below this multiple of the highest base frequency.
MODE_CUTOFF = 2.0
MAX_DEFAULT_MODES = 30
_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_TWO_PART = re.compile(rf"^\s*({_NUM})\s*:\s*({_NUM})\s*([A-Za-z/][A-Za-z0-9/*^ ]*)?\s*$")


# ----------------------------------------------------------------------------- axes
def with_default_count(spec: str, n: int) -> str:
    """``A:B[unit]`` -> ``A:B:n[unit]`` (anything else unchanged)."""
    m = _TWO_PART.match(spec)
    if m:
        return f"{m.group(1)}:{m.group(2)}:{n}{m.group(3) or ''}"
    return spec


def speed_axis(text: str, n_default: int = DEFAULT_SPEED_POINTS) -> Axis:
    """``--speed A:B[:N][unit]`` (or ``V1,V2,...[unit]``) as the ``speed`` axis (unit default
    rpm; ``N`` default 61).

    Raises
    ------
    CaseError
        For bad syntax, a unit that is not a speed, or a speed that is not positive.
    """
    from gearsim.case.units import to_si
    _, values, unit = parse_axis(f"{SPEED}={with_default_count(text, n_default)}", "--speed")
    unit = unit or "rpm"
    try:
        to_si(f"1 {unit}", "speed")
    except ValueError:
        raise CaseError(f"--speed {text}: {unit!r} is not a speed unit; use rpm or rad/s, "
                        f"e.g. 1000:10000rpm") from None
    if np.any(values <= 0):
        raise CaseError(f"--speed {text}: speeds must be positive (the mesh phase must advance)")
    return Axis(SPEED, tuple(np.sort(values)), unit)


def parameter_axis(raw: dict, text: str | None, n_default: int = DEFAULT_PARAMETER_POINTS):
    """``--vary PATH=A:B[:N][unit]`` as an axis and its case field (``None`` for
    ``mesh.stiffness_variation`` or when no ``--vary`` is given: then ``s = 1`` only).

    Raises
    ------
    CaseError
        For a bad path or values (``mesh.stiffness_variation`` must be >= 0, without unit).
    """
    from gearsim.analyses.study import study_grid
    if text is None:
        return Axis(VARIATION, (1.0,), ""), None
    if "=" not in text:
        raise CaseError(f"--vary {text}: no '='; write PATH=START:STOP[:N][unit], e.g. "
                        f"{VARIATION}=0:0.5 or meshes[0].contact_ratio=1.2:1.8:7")
    path, spec = (s.strip() for s in text.split("=", 1))
    spec = with_default_count(spec, n_default)
    if path == VARIATION:
        _, values, unit = parse_axis(f"{path}={spec}", "--vary")
        if unit:
            raise CaseError(f"--vary {text}: {VARIATION} is a plain factor (1 = the case's own "
                            f"variation); give it without a unit")
        if np.any(values < 0):
            raise CaseError(f"--vary {text}: {VARIATION} must be >= 0 (0 = LTI, 1 = the case)")
        return Axis(VARIATION, tuple(np.sort(values)), ""), None
    grid, fields = study_grid(raw, [f"{path}={spec}"])
    a = grid.axes[0]
    return Axis(a.name, tuple(np.sort(a.values)), a.unit), fields[0]


# ----------------------------------------------------------------------------- points
@functools.lru_cache(maxsize=8)
def _built(case_text: str, source, fld, value: float, samples: int):
    """(Model, PeriodicSystem at 1 rad/s input speed) of the case at a parameter value (cached
    per process: a worker builds each parameter row once)."""
    from gearsim.case.loader import loads_case
    from gearsim.assembly.lti import build_lti_model
    from gearsim.assembly.periodic import build_periodic_system
    if fld is not None:
        import tomllib
        from gearsim.case.fields import set_fields
        from gearsim.case.tomlwrite import dumps
        case_text = dumps(set_fields(tomllib.loads(case_text), {fld.path: fld.toml_value(value)}))
    model = build_lti_model(loads_case(case_text, source=source))
    system = build_periodic_system(model, speed=1.0, torque=0.0, samples=samples,
                                   include=("stiffness_variation",))
    if not system.info["mesh_harmonics"]:
        raise CaseError("no mesh has tooth counts, so nothing varies over a mesh cycle: give "
                        "meshes[i].teeth = [z1, z2] and contact_ratio (line meshes) or use "
                        "model = \"involute\"")
    return model, system


@functools.lru_cache(maxsize=8)
def _projection(case_text: str, source, fld, value: float, n_modes, samples: int):
    """(ModalProjection, base omega per rad/s of input speed, info) at a parameter value."""
    from gearsim.analyses.perturbation import modal_projection
    model, system = _built(case_text, source, fld, value, samples)
    proj = modal_projection(system, n_modes, free_dofs=model.free_dofs)
    return proj, float(system.omega), system.info


@dataclass(frozen=True)
class StabilityPoint:
    """Point function of the chart (picklable: plain fields only).

    A point is ``{parameter: value, "speed": value}`` (speed in ``speed_unit``). Outputs:
    ``max_multiplier`` (``max |mu|``), ``growth_rate`` (``log max|mu| / T`` [1/s]),
    ``multiplier_angle`` (argument of the dominant multiplier in ``[0, pi]``: ``pi`` for a
    period-doubling (odd-order primary) region, 0 for an even-order one), ``base_frequency_hz``
    and ``frequency_hz`` (the kept LTI modes).
    """

    case_text: str
    source: str | None
    parameter: str
    field: object        # StudyField or None
    speed_unit: str
    n_modes: int
    samples: int = 32

    dims = {"frequency_hz": ("mode",)}
    var_attrs = {
        "max_multiplier": {"units": "1", "long_name": "stability margin max |Floquet multiplier|"},
        "growth_rate": {"units": "1/s", "long_name": "largest Floquet exponent real part"},
        "multiplier_angle": {"units": "rad", "long_name": "argument of the dominant multiplier"},
        "base_frequency_hz": {"units": "Hz", "long_name": "base (mesh) frequency"},
        "frequency_hz": {"units": "Hz", "long_name": "natural frequency of the kept LTI mode"}}

    @property
    def coords(self) -> dict:
        """``mode`` = 1..n_modes (position in the modal basis)."""
        return {"mode": np.arange(1, self.n_modes + 1)}

    @property
    def sweep_id(self) -> str:
        """What this point function computes (checked on resume)."""
        f = self.field
        fd = f"{f.path}[{f.kind} {f.unit}]".replace(" ]", "]") if f is not None else "-"
        return (f"gearsim.analyses.stability.StabilityPoint(parameter={self.parameter}, field={fd}, "
                f"speed_unit={self.speed_unit}, n_modes={self.n_modes}, samples={self.samples})")

    def projection(self, value: float):
        """``(ModalProjection, base omega per rad/s, info)`` at a parameter value; for
        ``mesh.stiffness_variation`` the case's own (the scale is applied in :meth:`system`)."""
        v = 0.0 if self.field is None else float(value)
        return _projection(self.case_text, self.source, self.field, v, self.n_modes,
                           self.samples)

    def base_omega(self, speed: float, value: float) -> float:
        """Base angular frequency [rad/s] at ``speed`` (in ``speed_unit``)."""
        from gearsim.case.units import to_si
        return to_si(f"{float(speed)!r} {self.speed_unit}", "speed") * self.projection(value)[1]

    def system(self, point: dict):
        """The reduced homogeneous PeriodicSystem at a point."""
        value = float(point[self.parameter])
        proj = self.projection(value)[0]
        s = value if self.field is None else 1.0
        return proj.system(self.base_omega(point[SPEED], value), s)

    def __call__(self, point: dict) -> dict:
        from solvers.floquet import floquet_ltv
        value = float(point[self.parameter])
        proj = self.projection(value)[0]
        res = floquet_ltv(self.system(point))
        mu = res.multipliers[0]
        freq = np.full(self.n_modes, np.nan)
        freq[:proj.n_modes] = proj.frequencies_hz
        return {"max_multiplier": res.max_abs, "growth_rate": res.max_real_exponent,
                "multiplier_angle": float(abs(np.angle(mu))),
                "base_frequency_hz": self.base_omega(point[SPEED], value) / (2 * math.pi),
                "frequency_hz": freq}


# ----------------------------------------------------------------------------- regions
@dataclass
class Region:
    """One unstable region of the chart (a connected component of the unstable points)."""

    id: int
    condition: str                  # e.g. "2f6/1", "(f2+f6)/1"; "" if no condition is near
    kind: str                       # "primary", "sum" or "unknown"
    modes: tuple
    order: int
    speed_range: tuple              # sampled speeds (speed unit)
    parameter_range: tuple
    predicted_speed: float          # the condition's speed at the root row (speed unit)
    n_points: int
    max_multiplier: float
    label: str
    conditions: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-able form."""
        return {"id": self.id, "label": self.label, "condition": self.condition,
                "kind": self.kind, "modes": list(self.modes), "order": self.order,
                "speed_range": list(self.speed_range),
                "parameter_range": list(self.parameter_range),
                "predicted_speed": self.predicted_speed, "n_points": self.n_points,
                "max_multiplier": self.max_multiplier, "conditions": list(self.conditions)}


def _expected_angle(e) -> float:
    """Argument (folded to [0, pi]) of the unstable multiplier at a condition's centre."""
    a = (e.omega[0] / e.centre_hz) % (2 * math.pi)      # omega_i T, T = 1 / f_base
    return min(a, 2 * math.pi - a)


def find_regions(unstable: np.ndarray, speeds: np.ndarray, params: np.ndarray,
                 estimates_at, speed_per_hz: float, margin: np.ndarray, angle: np.ndarray,
                 mode_labels: dict | None = None) -> list[Region]:
    """Connected components of ``unstable`` (rows: parameter, columns: speed), labelled.

    Parameters
    ----------
    estimates_at : callable
        ``row -> list of (InstabilityEstimate, damped first-order half-width [Hz] at that
        row)``: the candidate conditions.
    speed_per_hz : float
        Speed (speed unit) per Hz of base frequency.
    margin, angle : arrays like ``unstable``
        ``max |mu|`` and the dominant multiplier's argument.
    """
    from scipy import ndimage
    lab, n = ndimage.label(unstable, structure=np.ones((3, 3), dtype=int))
    regions = []
    ds = np.diff(speeds).min() if speeds.size > 1 else 0.0
    for r in range(1, n + 1):
        rows, cols = np.nonzero(lab == r)
        r0 = rows.min()
        c0 = cols[rows == r0]
        lo, hi = speeds[c0.min()] - 0.5 * ds, speeds[c0.max()] + 0.5 * ds
        i_peak = np.argmax(np.where(lab == r, margin, -np.inf))
        peak_angle = float(angle.ravel()[i_peak])
        est = [e for e in estimates_at(r0)]
        best, best_key = None, None
        mid = 0.5 * (lo + hi)
        for e, w in est:
            c = e.centre_hz * speed_per_hz
            d = 0.0 if lo <= c <= hi else min(abs(c - lo), abs(c - hi)) / c
            near = abs(c - mid) / (w * speed_per_hz + 0.5 * (hi - lo))
            key = (round(d, 6), round(abs(_expected_angle(e) - peak_angle), 1), near, -w)
            if best_key is None or key < best_key:
                best, best_key = e, key
        inside = set()
        for row in np.unique(rows):
            cc = cols[rows == row]
            a, b = speeds[cc.min()] - 0.5 * ds, speeds[cc.max()] + 0.5 * ds
            for e, _w in estimates_at(row):
                if a <= e.centre_hz * speed_per_hz <= b:
                    inside.add(e.name)
        spd = speeds[cols]
        prm = params[rows]
        if best is None:
            cond, kind, modes, order, pred, text = "", "unknown", (), 0, math.nan, "unlabelled"
        else:
            cond, kind, modes, order = best.name, best.kind, best.mode_numbers, best.order
            pred = best.centre_hz * speed_per_hz
            what = (f"mode {modes[0]}" if kind == "primary" else f"modes {modes[0]}+{modes[1]}")
            names = ", ".join(f"{mode_labels.get(m, '')}".strip() for m in sorted(set(modes))
                              ) if mode_labels else ""
            kind_text = "primary" if kind == "primary" else f"{kind} combination"
            text = f"{kind_text} {cond} ({what}{': ' + names if names else ''}), order {order}"
        regions.append(Region(r, cond, kind, tuple(int(m) for m in modes), int(order),
                              (float(spd.min()), float(spd.max())),
                              (float(prm.min()), float(prm.max())), float(pred), int(rows.size),
                              float(margin[rows, cols].max()), text, sorted(inside)))
    regions.sort(key=lambda g: (g.parameter_range[0], g.speed_range[0]))
    for i, g in enumerate(regions, 1):
        g.id = i
    return regions


# ----------------------------------------------------------------------------- the chart
@dataclass
class StabilityChart:
    """A computed chart: the sweep result, its unstable regions and the first-order estimates.

    Attributes
    ----------
    dataset : xarray.Dataset
        Dimensions ``(parameter, speed[, mode])``; variables of :class:`StabilityPoint`.
    parameter : str
    speed_unit, parameter_unit : str
    tol : float
        A point is unstable when ``max |mu| > 1 + tol``.
    regions : list of Region
    estimates : list of list of (InstabilityEstimate, half-width Hz)
        Per parameter row, the first-order conditions of orders 1..3 in the speed range.
    n_modes : int
    mode_numbers : (n_modes,) int array
    mode_labels : dict
        ``{mode number: label}`` from ``gearsim modal`` of the case.
    speed_per_hz : float
        Speed (speed unit) per Hz of base frequency (``60 / teeth`` for rpm and one mesh).
    path : str
        The result file.
    """

    dataset: object
    parameter: str
    speed_unit: str
    parameter_unit: str
    tol: float
    regions: list
    estimates: list
    n_modes: int
    mode_numbers: np.ndarray
    mode_labels: dict
    speed_per_hz: float
    path: str
    computed: int = 0
    reused: int = 0

    @property
    def speeds(self) -> np.ndarray:
        """Speed values (speed unit)."""
        return np.asarray(self.dataset[SPEED].values, dtype=float)

    @property
    def parameters(self) -> np.ndarray:
        """Parameter values."""
        return np.asarray(self.dataset[self.parameter].values, dtype=float)

    @property
    def margin(self) -> np.ndarray:
        """``max |mu|`` (n_parameter, n_speed)."""
        return self.dataset["max_multiplier"].transpose(self.parameter, SPEED).values

    @property
    def unstable(self) -> np.ndarray:
        """Unstable points (n_parameter, n_speed)."""
        return np.nan_to_num(self.margin, nan=0.0) > 1.0 + self.tol

    def to_dict(self) -> dict:
        """JSON-able summary: the grid, the modes, the regions."""
        ds = self.dataset
        return {"case": ds.attrs.get("case_name", ""), "result": self.path,
                "parameter": self.parameter, "parameter_unit": self.parameter_unit,
                "parameter_values": [float(v) for v in self.parameters],
                "speed_unit": self.speed_unit,
                "speed_range": [float(self.speeds.min()), float(self.speeds.max())],
                "n_speeds": int(self.speeds.size), "tol": self.tol,
                "modal_basis": {"n_modes": self.n_modes,
                                "modes": [int(m) for m in self.mode_numbers],
                                "note": "Floquet on the first n_modes elastic LTI modes (rigid-"
                                        "body modes exactly decoupled; higher modes truncated)"},
                "speed_per_base_hz": self.speed_per_hz,
                "n_unstable_points": int(self.unstable.sum()),
                "n_failed": int((ds["status"].values != "ok").sum()),
                "regions": [r.to_dict() for r in self.regions]}

    def plot(self, path: str, first_order: bool = True, title: str | None = None) -> str:
        """Write the chart as a PNG: ``max |mu|`` on the unstable points, region outlines and
        labels, and (for ``mesh.stiffness_variation``) the first-order boundaries dashed."""
        return plot_chart(self, path, first_order=first_order, title=title)


def default_modes(projection, top_base_hz: float, cutoff: float = MODE_CUTOFF,
                  cap: int = MAX_DEFAULT_MODES) -> int:
    """Elastic modes below ``cutoff x`` the highest base frequency (at least 1, at most
    ``cap``): they hold every primary region of orders 1..3 (``f_i <= 1.5 f_base``) and the sum
    regions of order 1 and 2 in the speed range."""
    n = int(np.sum(projection.frequencies_hz <= cutoff * top_base_hz))
    return max(1, min(cap, n))


def stability_chart(case_path: str, speed: Axis, parameter: Axis | None = None, fld=None, *,
                    out: str, n_modes: int | None = None, samples: int = 32,
                    tol: float = 1e-6, orders=(1, 2, 3), executor="serial",
                    workers: int | None = None, scheduler: str | None = None,
                    resume: bool = False, overwrite: bool = False, retry_failed: bool = False,
                    keep_parts: bool = False, progress=None) -> StabilityChart:
    """Compute the stability chart of a case over speed x one parameter.

    Parameters
    ----------
    case_path : str
        TOML case with a time-varying mesh (tooth counts and ``contact_ratio`` on a line mesh,
        or an involute mesh).
    speed : Axis
        :func:`speed_axis`.
    parameter, fld : Axis, StudyField or None
        :func:`parameter_axis` (default ``mesh.stiffness_variation = 1``).
    out : str
        Result file (netCDF); checkpoints in ``out.parts``.
    n_modes : int, optional
        Modal basis (default :func:`default_modes`).
    samples : int
        Stiffness samples per cycle of the fastest mesh.
    tol : float
        Unstable when ``max |mu| > 1 + tol`` (undamped modes sit on the unit circle to
        round-off).
    orders : iterable of int
        Harmonics of the base frequency considered for labels (``k = 1..3``).
    executor, workers, scheduler, resume, overwrite, retry_failed, keep_parts, progress
        As :func:`gearsim.jobs.run_sweep`.

    Raises
    ------
    CaseError
        Bad case or values (checked at both ends of the parameter range first).
    """
    from gearsim.case.loader import load_case
    from gearsim.analyses.modal import run_modal
    from gearsim.jobs import run_sweep
    if parameter is None:
        parameter = Axis(VARIATION, (1.0,), "")
    if not (isinstance(tol, float) and tol > 0):
        raise CaseError(f"--tol {tol!r}: must be a positive number (e.g. 1e-6)")
    case = load_case(case_path)
    with open(case_path, "rb") as fh:
        text = fh.read().decode("utf-8")
    source = os.path.abspath(case_path)
    probe = StabilityPoint(text, source, parameter.name, fld, speed.unit, 1, samples)
    for v in sorted({parameter.values[0], parameter.values[-1]}):
        try:
            probe.projection(v)
        except CaseError as exc:
            where = f"at {parameter.name} = {v:g}{(' ' + parameter.unit) if parameter.unit else ''}"
            raise CaseError([f"{where}: {p}" for p in exc.problems]) from None
    base_proj, omega_per, info = _projection(text, source, fld, 0.0 if fld is None else
                                             float(parameter.values[0]), None, samples)
    per_hz = 2 * math.pi / omega_per  # input rad/s per Hz of base frequency
    from gearsim.case.units import to_si
    speed_per_hz = per_hz / to_si(f"1 {speed.unit}", "speed")
    top = max(speed.values) / speed_per_hz
    if n_modes is None:
        n_modes = default_modes(base_proj, top)
    if n_modes < 1:
        raise CaseError(f"--modes {n_modes}: must be at least 1")
    point = StabilityPoint(text, source, parameter.name, fld, speed.unit, int(n_modes), samples)
    grid = Grid((parameter, speed))
    run = run_sweep(point, grid, out, executor=executor, workers=workers, scheduler=scheduler,
                    resume=resume, overwrite=overwrite, retry_failed=retry_failed,
                    case_text=text, keep_parts=keep_parts, progress=progress, desc="stability",
                    attrs={"case_name": case.name, "case_source": source,
                           "study": "parametric stability chart (gearsim stability)",
                           "tol": tol, "n_modes": int(n_modes)})
    modal = run_modal(_built(text, source, fld, 0.0 if fld is None else
                             float(parameter.values[0]), samples)[0])
    labels = {k + 1: lab for k, lab in enumerate(modal.labels)}
    return analyse(run.dataset, point, tol, orders, out, labels, speed_per_hz,
                   computed=len(run.computed), reused=run.reused)


def analyse(ds, point: StabilityPoint, tol: float, orders, path: str, mode_labels: dict,
            speed_per_hz: float, computed: int = 0, reused: int = 0) -> StabilityChart:
    """Regions and first-order estimates of a chart dataset computed with ``point``."""
    from gearsim.analyses.perturbation import first_order_regions
    pname = point.parameter
    speeds = np.asarray(ds[SPEED].values, dtype=float)
    params = np.asarray(ds[pname].values, dtype=float)
    margin = ds["max_multiplier"].transpose(pname, SPEED).values
    angle = ds["multiplier_angle"].transpose(pname, SPEED).values
    unstable = np.nan_to_num(margin, nan=0.0) > 1.0 + tol
    lo_hz, hi_hz = speeds.min() / speed_per_hz, speeds.max() / speed_per_hz
    per_row = []
    cache = {}
    for v in params:
        key = 0.0 if point.field is None else float(v)
        if key not in cache:
            cache[key] = first_order_regions(point.projection(key)[0], orders)
        s = float(v) if point.field is None else 1.0
        per_row.append([(e, e.half_width_hz(s)) for e in cache[key]
                        if lo_hz * 0.8 <= e.centre_hz <= hi_hz * 1.25])
    regions = find_regions(unstable, speeds, params, lambda r: per_row[r], speed_per_hz,
                           np.nan_to_num(margin, nan=0.0), np.nan_to_num(angle), mode_labels)
    proj = point.projection(0.0 if point.field is None else float(params[0]))[0]
    unit = ds[pname].attrs.get("units", "") if pname in ds.coords else ""
    return StabilityChart(ds, pname, point.speed_unit, unit or "", tol, regions, per_row,
                          point.n_modes, proj.mode_numbers[:point.n_modes], mode_labels,
                          speed_per_hz, path, computed, reused)


def plot_chart(chart: StabilityChart, path: str, first_order: bool = True,
               title: str | None = None) -> str:
    """PNG of a chart (see :meth:`StabilityChart.plot`); returns ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    sp, pv = chart.speeds, chart.parameters
    unst = chart.unstable
    fig, ax = plt.subplots(figsize=(8.0, 4.8))
    if pv.size > 1:
        z = np.where(unst, np.log10(np.maximum(chart.margin, 1.0)), np.nan)
        mesh = ax.pcolormesh(sp, pv, z, shading="nearest", cmap="Reds", vmin=0.0)
        fig.colorbar(mesh, ax=ax, label="log10 max|mu| (unstable points)")
        if unst.any() and min(unst.shape) >= 2:
            ax.contour(sp, pv, unst.astype(float), levels=[0.5], colors="k", linewidths=0.7)
    else:
        ax.plot(sp, chart.margin[0], "k.-", lw=0.8)
        ax.axhline(1.0 + chart.tol, color="r", lw=0.6)
        ax.set_ylabel("max |mu|")
    if first_order and chart.parameter == VARIATION and pv.size > 1:
        s = np.linspace(0.0, pv.max(), 80)
        seen = set()
        for row in chart.estimates:
            for e, _w in row:
                if e.name in seen or e.threshold >= pv.max():
                    continue
                seen.add(e.name)
                b = [e.boundaries_hz(x) for x in s]
                ok = np.array([x is not None for x in b])
                lo = np.array([x[0] if x else np.nan for x in b]) * chart.speed_per_hz
                hi = np.array([x[1] if x else np.nan for x in b]) * chart.speed_per_hz
                ax.plot(lo[ok], s[ok], "--", color="0.35", lw=0.6)
                ax.plot(hi[ok], s[ok], "--", color="0.35", lw=0.6)
    dp = np.diff(pv).min() if pv.size > 1 else 0.0
    for r in chart.regions:            # under the tip of each region
        x = 0.5 * (r.speed_range[0] + r.speed_range[1])
        y = r.parameter_range[0] - 0.6 * dp if pv.size > 1 else 1.0 + chart.tol
        ax.annotate(r.condition or "?", (x, y), fontsize=6, ha="center", va="top",
                    rotation=90 if pv.size > 1 else 0, color="navy")
    ax.set_xlim(sp.min(), sp.max())
    ax.set_xlabel(f"input speed [{chart.speed_unit}]")
    if pv.size > 1:
        unit = f" [{chart.parameter_unit}]" if chart.parameter_unit else ""
        ax.set_ylabel(chart.parameter + unit)
    ax.set_title(title or f"{chart.dataset.attrs.get('case_name', '')}: parametric stability "
                 f"({chart.n_modes} modes; dashed: first order)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
