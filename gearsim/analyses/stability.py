"""Parametric-resonance stability chart of the LTV gear model over speed and one parameter.

::

    chart = model.stability("14000:26000:41 rpm", {"mesh.stiffness_variation": "0:0.6:7"})
    chart.regions, chart.summary(), chart.plot_chart()

The time-varying mesh stiffness (Vinayak & Singh 1998, §3.3, eqs. 17, 23: ``Gamma(theta*)``,
``h(theta*)``) makes the homogeneous LTV model

.. math:: M \\ddot q + C \\dot q + K(\\tau) q = 0, \\qquad \\tau = \\Omega t

parametrically excited: near ``f_mesh = 2 f_i / k`` (primary) and ``(f_i + f_j) / k`` (sum
combination) its solutions grow without bound unless damping stops them. At each point of a
grid (speed x parameter) the chart computes the **stability margin** ``max |mu|`` (the largest
Floquet multiplier over one base period: the monodromy matrix by the sixth-order Magnus
integrator, :class:`solvers.floquet.MagnusMonodromy`, or with ``method="gauss"`` by 8th-order
Gauss-Legendre, :func:`solvers.floquet.floquet_ltv`) of the system reduced to the first ``M``
elastic modes of its mean (:func:`gearsim.analyses.perturbation.modal_projection`; rigid-body
modes are exactly decoupled, the truncation of higher modes is the approximation, stated in the
result).

* The transmission error and the load only force the system: they do not enter its stability
  (the LTV model is linear); a torque axis therefore gives a chart that is constant along it.
* Parameter ``mesh.stiffness_variation = s`` scales the fluctuating part of the mesh stiffness
  relative to the case's own: ``K(tau) = <K> + s (K(tau) - <K>)`` (``s = 1`` is the case, ``s =
  0`` the LTI model). Any other parameter is a case field path (:mod:`gearsim.case.fields`):
  ``meshes[0].contact_ratio``, ``meshes[0].damping_ratio``, ``damping.modal_ratio``,
  ``shafts[0].lateral_stiffness``, ``operating.torque``, ...; each point edits the parsed case
  at that path and validates it again.
* Points run through :func:`gearsim.jobs.run_sweep` (serial, local processes, Dask; checkpoints
  and resume). Each worker builds the reduced system once per parameter value; the speed only
  sets ``Omega`` (the stiffness samples are functions of the mesh phase).
* **Regions**: connected components (8-neighbour) of the unstable set ``max |mu| > 1 + tol``,
  each labelled by the nearest resonance condition of the LTI modes at the component's lowest
  parameter row (primary ``2 f_i / k``, combination ``(f_i + f_j)/k``, ``k = 1..3``, among the
  conditions with a first-order coupling, :mod:`gearsim.analyses.perturbation`); ``f_base =
  speed x teeth / (2 pi)`` for one mesh.

Everything is in SI: speeds in rad/s (the ``speed`` coordinate), frequencies in Hz, the
parameter in the SI unit of its field; rpm appears only on plot axes.
"""

from __future__ import annotations

import collections
import hashlib
import json
import math
import os
import re
import tempfile
from dataclasses import dataclass, field

import numpy as np

from gearsim.case.fields import MISSING, get_field, set_fields
from gearsim.case.limits import as_count, check_size, check_speed
from gearsim.case.units import KINDS, as_si_range, parse_quantity, ureg
from gearsim.errors import CaseError
from gearsim.jobs.grid import Axis, Grid
from gearsim.results.base import Result, new_axes
from gearsim.safe_write import check_writable

VARIATION = "mesh.stiffness_variation"
SPEED = "speed"
DEFAULT_SPEED_POINTS = 61
DEFAULT_PARAMETER_POINTS = 11
#: Default modal basis: elastic modes below this multiple of the highest base frequency.
MODE_CUTOFF = 2.0
MAX_DEFAULT_MODES = 30
RPM = 2 * math.pi / 60.0          # rad/s per rpm (plot axes only)
#: Monodromy integrators of the chart (:meth:`StabilityPoint.floquet`).
METHODS = ("magnus", "gauss")
#: Fewest Magnus steps per base period on the chart. :meth:`solvers.floquet.MagnusMonodromy.steps`
#: gives 32 at high speeds (the stiffness harmonics' bound), where deep in a region ``max |mu|``
#: was 3e-7 (relative) off 8th-order Gauss-Legendre on the demo chart; 64 steps (error ~h^6)
#: bring it to 5e-9 for 15 % more time (``benchmarks/stability_chart.py``).
MIN_MAGNUS_STEPS = 64


# ----------------------------------------------------------------------------- axes
def speed_values(speed, n_default: int = DEFAULT_SPEED_POINTS) -> np.ndarray:
    """The chart's input speeds [rad/s], increasing, from a range argument
    (:func:`gearsim.case.units.as_si_range`; ``"A:B rpm"`` gives ``n_default`` points).

    Raises
    ------
    CaseError
        For a bad range, a unit that is not a speed, or a speed that is not positive (the mesh
        phase must advance).
    """
    values = np.unique(as_si_range(speed, "speed", "speed", n_default=n_default, positive=True))
    check_speed(float(values[-1]), "speed", speed)
    return values


@dataclass(frozen=True)
class CaseField:
    """A case field swept as the chart's parameter: its path and how a value is written.

    ``kind`` is ``"quantity"`` (written ``"<value> <unit>"`` with ``unit`` the SI unit),
    ``"integer"`` or ``"number"``.
    """

    path: str
    unit: str
    kind: str

    def case_value(self, value: float):
        """The value as the case holds it (a pint string for a quantity)."""
        if self.kind == "quantity":
            return f"{float(value)!r} {self.unit}"
        if self.kind == "integer":
            return int(round(value))
        return float(value)


def _quantity_kind(unit_text: str, path: str) -> str:
    """The :data:`gearsim.case.units.KINDS` entry of a unit (``"N/(mm*um)"`` ->
    ``stiffness_per_length``, ``GPa`` -> ``pressure``: among the kinds of its dimension, the
    one whose SI unit shares the most symbols with it)."""
    try:
        dim = ureg.Quantity(1.0, unit_text).dimensionality
    except Exception:
        raise CaseError(f"vary {path}: {unit_text!r} is not a unit") from None
    found = [k for k, (u, _) in KINDS.items() if ureg.Quantity(1.0, u).dimensionality == dim]
    if not found:
        raise CaseError(f"vary {path}: the unit {unit_text!r} is not one gearsim reads")
    def score(k):       # the SI unit whose symbols the written unit shares most
        return sum(1 if t in unit_text else -1 for t in re.findall(r"[A-Za-z]+", KINDS[k][0]))
    return max(found, key=score)


def _range_unit(spec) -> str | None:
    """The unit written in a range argument (``"0.5:2:11 GN/m^2"`` -> ``GN/m^2``), if any."""
    if hasattr(spec, "units"):
        return str(spec.units)
    if isinstance(spec, str):
        last = spec.replace(",", ":").split(":")[-1].strip()
        try:
            q = parse_quantity(last)
        except ValueError:
            return None
        return None if q.dimensionless else str(q.units)
    return None


def parameter_values(raw: dict, vary, n_default: int = DEFAULT_PARAMETER_POINTS):
    """The chart's parameter axis from ``vary`` (``{name: range}``, one entry, or None).

    Returns
    -------
    axis : Axis
        Named by the parameter, values in SI (``mesh.stiffness_variation = 1`` only when
        ``vary`` is None).
    field : CaseField or None
        The case field swept (None for ``mesh.stiffness_variation``).

    Raises
    ------
    CaseError
        For a bad path or values (``mesh.stiffness_variation`` must be >= 0 and is a plain
        factor; a field must hold a number or a quantity).
    """
    if vary is None:
        return Axis(VARIATION, (1.0,), ""), None
    if not isinstance(vary, dict) or len(vary) != 1:
        raise CaseError(f"vary = {vary!r}: give one parameter and its range, e.g. "
                        f"{{{VARIATION!r}: '0:0.5:11'}} or "
                        f"{{'meshes[0].contact_ratio': '1.2:1.8:7'}}")
    (path, spec), = vary.items()
    name = f"vary[{path!r}]"
    if path == VARIATION:
        if _range_unit(spec):
            raise CaseError(f"{name} = {spec!r}: {VARIATION} is a plain factor (1 = the case's "
                            f"own variation); give it without a unit")
        values = as_si_range(spec, "dimensionless", name, n_default=n_default)
        if np.any(values < 0):
            raise CaseError(f"{name} = {spec!r}: {VARIATION} must be >= 0 (0 = LTI, 1 = the "
                            f"case)")
        return Axis(VARIATION, tuple(np.unique(values)), ""), None
    current = get_field(_with_optional_table(raw, path), path, option="vary")
    shown = f"{name}: {path} = {current!r}"
    if isinstance(current, (dict, list)):
        raise CaseError(f"{name}: {path} is a {'table' if isinstance(current, dict) else 'list'}"
                        f"; address one number or quantity inside it")
    if isinstance(current, bool):
        raise CaseError(f"{shown} is true/false; only numbers and quantities can be varied")
    unit = _range_unit(spec)
    if isinstance(current, str) or (current is MISSING and unit):
        if isinstance(current, str):
            try:
                q = parse_quantity(current)
            except ValueError:
                raise CaseError(f"{shown} is text, not a quantity; only numbers and "
                                f"quantities can be varied") from None
            unit_text = str(q.units)
        else:
            unit_text = unit
        kind = _quantity_kind(unit_text, path)
        values = as_si_range(spec, kind, name, n_default=n_default)
        fld = CaseField(path, KINDS[kind][0], "quantity")
    elif isinstance(current, (int, float)) or current is MISSING:
        if unit:
            raise CaseError(f"{shown} is a plain number in the case; give the values without "
                            f"a unit")
        values = as_si_range(spec, "dimensionless", name, n_default=n_default)
        integral = bool(np.all(values == np.round(values)))
        if isinstance(current, int) and not integral:
            raise CaseError(f"{shown} is a whole number; the values {spec!r} are not")
        fld = CaseField(path, "", "integer" if isinstance(current, int) else "number")
    else:
        raise CaseError(f"{shown} cannot be varied (a {type(current).__name__})")
    return Axis(path, tuple(np.unique(values)), fld.unit), fld


# ----------------------------------------------------------------------------- points
_CACHE: collections.OrderedDict = collections.OrderedDict()
_CACHE_SIZE = 8


def _cached(key, make):
    """A small per-process cache (a worker builds each parameter row once)."""
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    value = make()
    _CACHE[key] = value
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return value


def _with_optional_table(raw: dict, path: str) -> dict:
    """``raw`` with the optional table a path starts in (``[damping]``, ``[operating]``) created
    when missing, as :meth:`gearsim.model.Model.with_changes` does."""
    head = path.split(".", 1)[0]
    if head in ("damping", "operating") and head not in raw:
        return dict(raw, **{head: {}})
    return raw


def _case_raw(raw: dict, fld: CaseField | None, value: float) -> dict:
    """The parsed case with the swept field set."""
    if fld is None:
        return raw
    return set_fields(_with_optional_table(raw, fld.path), {fld.path: fld.case_value(value)},
                      option="vary")


def case_key(raw: dict) -> str:
    """A hash of a parsed case (the cache key of its built systems)."""
    return hashlib.sha256(json.dumps(raw, sort_keys=True, default=str).encode()).hexdigest()


@dataclass(frozen=True)
class StabilityPoint:
    """Point function of the chart (picklable: the parsed case and plain fields).

    A point is ``{parameter: value, "speed": value [rad/s]}``. Outputs: ``max_multiplier``
    (``max |mu|``), ``growth_rate`` (``log max|mu| / T`` [1/s]), ``multiplier_angle``
    (argument of the dominant multiplier in ``[0, pi]``: ``pi`` for a period-doubling
    (odd-order primary) region, 0 for an even-order one), ``base_frequency`` [Hz] and
    ``natural_frequency`` [Hz] (the kept LTI modes, dimension ``mode``).
    """

    raw: dict = field(compare=False, repr=False)
    source: str | None
    key: str
    parameter: str
    field: CaseField | None
    n_modes: int
    samples: int = 32
    method: str = "magnus"

    dims = {"natural_frequency": ("mode",)}
    var_attrs = {
        "max_multiplier": {"units": "1", "long_name": "stability margin max |Floquet multiplier|"},
        "growth_rate": {"units": "1/s", "long_name": "largest Floquet exponent real part"},
        "multiplier_angle": {"units": "rad", "long_name": "argument of the dominant multiplier"},
        "base_frequency": {"units": "Hz", "long_name": "base (mesh) frequency"},
        "natural_frequency": {"units": "Hz", "long_name": "natural frequency of the kept LTI "
                                                          "mode (eq. 45)"}}

    @property
    def coords(self) -> dict:
        """``mode`` = 1..n_modes (position in the modal basis)."""
        return {"mode": np.arange(1, self.n_modes + 1)}

    @property
    def sweep_id(self) -> str:
        """What this point function computes (checked on resume; the case is hashed apart)."""
        f = self.field
        fd = f"{f.path}[{f.kind} {f.unit}]".replace(" ]", "]") if f is not None else "-"
        return (f"gearsim.analyses.stability.StabilityPoint(parameter={self.parameter}, "
                f"field={fd}, speed_unit=rad/s, n_modes={self.n_modes}, "
                f"samples={self.samples}"
                + ("" if self.method == "gauss" else f", method={self.method}") + ")")

    def built(self, value: float):
        """(LTIModel, PeriodicSystem at 1 rad/s input speed) at a parameter value."""
        v = 0.0 if self.field is None else float(value)
        return _cached(("built", self.key, self.field, v, self.samples),
                       lambda: _build(self.raw, self.source, self.field, v, self.samples))

    def projection(self, value: float, all_modes: bool = False):
        """``(ModalProjection, base omega per rad/s of input speed, info)`` at a parameter
        value on the first ``n_modes`` elastic modes (every one with ``all_modes``); for
        ``mesh.stiffness_variation`` the case's own (the scale is applied in
        :meth:`system`)."""
        v = 0.0 if self.field is None else float(value)
        n = None if all_modes else self.n_modes

        def make():
            from gearsim.analyses.perturbation import modal_projection
            lti, system = self.built(v)
            proj = modal_projection(system, n, free_dofs=lti.free_dofs)
            # carrier-frame terms of planetary sets, added per speed in system()
            proj = proj.with_frame_terms(lti.G_frame, lti.M_frame)
            return proj, float(system.omega), system.info
        return _cached(("projection", self.key, self.field, v, n, self.samples), make)

    def base_omega(self, speed: float, value: float) -> float:
        """Base angular frequency [rad/s] at input ``speed`` [rad/s]."""
        return float(speed) * self.projection(value)[1]

    def system(self, point: dict):
        """The reduced homogeneous PeriodicSystem at a point."""
        value = float(point[self.parameter])
        proj = self.projection(value)[0]
        s = value if self.field is None else 1.0
        return proj.system(self.base_omega(point[SPEED], value), s, speed=point[SPEED])

    def magnus(self, value: float):
        """The :class:`solvers.floquet.MagnusMonodromy` of the reduced system at a parameter
        value (built once per row: a speed only sets the step length)."""
        from solvers.floquet import MagnusMonodromy
        v = 0.0 if self.field is None else float(value)
        s = float(value) if self.field is None else 1.0
        return _cached(("magnus", self.key, self.field, v, s, self.n_modes, self.samples),
                       lambda: MagnusMonodromy(self.projection(value)[0].system(1.0, s)))

    def floquet(self, point: dict):
        """The Floquet multipliers at a point (:attr:`method`: ``"magnus"``, the sixth-order
        Magnus monodromy, or ``"gauss"``, 8th-order Gauss-Legendre)."""
        from solvers.floquet import floquet_ltv, multipliers
        if self.method == "gauss":
            return floquet_ltv(self.system(point))
        value = float(point[self.parameter])
        omega = self.base_omega(point[SPEED], value)
        proj = self.projection(value)[0]
        if getattr(proj, "G_frame", None) is not None or getattr(proj, "M_frame", None) is not None:
            # carrier-frame terms change C and K with the speed: one integrator per point
            from solvers.floquet import MagnusMonodromy
            s = value if self.field is None else 1.0
            mm = MagnusMonodromy(proj.system(1.0, s, speed=point[SPEED]))
        else:
            mm = self.magnus(value)
        return multipliers(mm(omega, steps=max(MIN_MAGNUS_STEPS, mm.steps(omega))),
                           2 * math.pi / omega, "monodromy-magnus")

    def __call__(self, point: dict) -> dict:
        value = float(point[self.parameter])
        proj = self.projection(value)[0]
        res = self.floquet(point)
        mu = res.multipliers[0]
        freq = np.full(self.n_modes, np.nan)
        freq[:proj.n_modes] = proj.frequencies_hz
        return {"max_multiplier": res.max_abs, "growth_rate": res.max_real_exponent,
                "multiplier_angle": float(abs(np.angle(mu))),
                "base_frequency": self.base_omega(point[SPEED], value) / (2 * math.pi),
                "natural_frequency": freq}


def reduced_model(model, modes: int | None = None, *, samples: int = 32):
    """The homogeneous LTV system of a model on its first ``modes`` elastic modes (all when
    None), as the chart's points use it.

    Returns
    -------
    projection : gearsim.analyses.perturbation.ModalProjection
        ``projection.system(base_omega, s)`` is the reduced system at a base angular frequency
        with the variation scaled by ``s``; ``projection.system(base_omega, s, speed=w)`` adds
        the carrier-frame terms of planetary sets at input speed ``w`` (as the chart's points
        do).
    omega_per_speed : float
        Base angular frequency per rad/s of input speed (``teeth`` for one mesh).
    """
    raw = model.raw
    source = os.path.abspath(model.path) if model.path else None
    point = StabilityPoint(raw, source, case_key(raw), VARIATION, None, modes or 1, int(samples))
    proj, per, _ = point.projection(1.0, all_modes=modes is None)
    return proj, per


def _build(raw, source, fld, value, samples):
    from gearsim.assembly.lti import build_lti_model
    from gearsim.assembly.periodic import build_periodic_system
    from gearsim.case.loader import load_case_dict
    lti = build_lti_model(load_case_dict(_case_raw(raw, fld, value), source))
    system = build_periodic_system(lti, speed=1.0, torque=0.0, samples=samples, frame_terms=False,
                                   include=("stiffness_variation",))
    if not system.info["mesh_harmonics"]:
        raise CaseError("no mesh has tooth counts, so nothing varies over a mesh cycle: give "
                        "meshes[i].teeth = [z1, z2] and contact_ratio (line meshes) or use "
                        "model = \"involute\"")
    return lti, system


# ----------------------------------------------------------------------------- regions
@dataclass
class Region:
    """One unstable region of the chart (a connected component of the unstable points)."""

    id: int
    condition: str                  # e.g. "2f6/1", "(f2+f6)/1"; "" if no condition is near
    kind: str                       # "primary", "sum" or "unknown"
    modes: tuple
    order: int
    speed_range: tuple              # sampled speeds [rad/s]
    parameter_range: tuple
    predicted_speed: float          # the condition's speed at the root row [rad/s]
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

    @classmethod
    def from_dict(cls, d: dict) -> "Region":
        """Inverse of :meth:`to_dict`."""
        return cls(int(d["id"]), d["condition"], d["kind"], tuple(d["modes"]), int(d["order"]),
                   tuple(d["speed_range"]), tuple(d["parameter_range"]),
                   float(d["predicted_speed"]), int(d["n_points"]), float(d["max_multiplier"]),
                   d["label"], list(d["conditions"]))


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
        Speed [rad/s] per Hz of base frequency.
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
@dataclass(repr=False)
class StabilityChart(Result):
    """A computed chart: the sweep result, its unstable regions and the first-order estimates.

    Attributes
    ----------
    dataset : xarray.Dataset
        Dimensions ``(parameter, speed[, mode])``: ``speed`` [rad/s], the parameter in SI;
        variables of :class:`StabilityPoint` plus the sweep engine's ``status``/``reason``.
    parameter : str
        ``mesh.stiffness_variation`` or a case field path.
    parameter_unit : str
        SI unit of the parameter ("" for plain numbers).
    tol : float
        A point is unstable when ``max |mu| > 1 + tol``.
    regions : list of Region
    estimates : list of list of (InstabilityEstimate, half-width Hz), or None
        Per parameter row, the first-order conditions of the requested orders in the speed
        range (None when not computed, or for a chart read back from a file).
    n_modes : int
    mode_numbers : (n_modes,) int array
    mode_labels : dict
        ``{mode number: label}`` of the case's LTI modes (:func:`gearsim.analyses.modal`).
    speed_per_hz : float
        Input speed [rad/s] per Hz of base frequency (``2 pi / teeth`` for one mesh).
    path : str or None
        The result file (``out``), if one was written.
    computed, reused : int
        Points computed by this call, and taken from an earlier run (resume).
    """

    kind = "stability_chart"

    dataset: object
    parameter: str
    parameter_unit: str
    tol: float
    regions: list
    estimates: list | None
    n_modes: int
    mode_numbers: np.ndarray
    mode_labels: dict
    speed_per_hz: float
    path: str | None = None
    computed: int = 0
    reused: int = 0

    @property
    def speeds(self) -> np.ndarray:
        """Input speeds [rad/s]."""
        return np.asarray(self.dataset[SPEED].values, dtype=float)

    @property
    def parameters(self) -> np.ndarray:
        """Parameter values (SI)."""
        return np.asarray(self.dataset[self.parameter].values, dtype=float)

    @property
    def margin(self) -> np.ndarray:
        """``max |mu|`` (n_parameter, n_speed)."""
        return self.dataset["max_multiplier"].transpose(self.parameter, SPEED).values

    @property
    def unstable(self) -> np.ndarray:
        """Unstable points (n_parameter, n_speed)."""
        return np.nan_to_num(self.margin, nan=0.0) > 1.0 + self.tol

    # ------------------------------------------------------------ Result protocol
    def to_dataset(self):
        """The sweep dataset with the chart's settings, modes and regions in attributes
        (``regions``, ``mode_labels``: JSON)."""
        ds = self.dataset.copy()
        ds.attrs.update({
            "gearsim_result": self.kind, "parameter": self.parameter,
            "parameter_unit": self.parameter_unit, "tol": float(self.tol),
            "n_modes": int(self.n_modes),
            "mode_numbers": json.dumps([int(m) for m in self.mode_numbers]),
            "mode_labels": json.dumps({str(k): v for k, v in self.mode_labels.items()}),
            "input_speed_per_base_hz": float(self.speed_per_hz),
            "regions": json.dumps([r.to_dict() for r in self.regions])})
        return ds

    @classmethod
    def from_dataset(cls, ds) -> "StabilityChart":
        """The chart of a saved result (regions as found; first-order estimates are not
        stored: ``estimates`` is None)."""
        a = ds.attrs
        return cls(ds, a["parameter"], a.get("parameter_unit", ""), float(a["tol"]),
                   [Region.from_dict(d) for d in json.loads(a.get("regions", "[]"))], None,
                   int(a["n_modes"]), np.asarray(json.loads(a["mode_numbers"]), dtype=int),
                   {int(k): v for k, v in json.loads(a.get("mode_labels", "{}")).items()},
                   float(a["input_speed_per_base_hz"]))

    def summary(self) -> dict:
        """The grid, the modal basis and the regions (speeds in rad/s, SI parameter)."""
        ds = self.dataset
        margin = np.nan_to_num(self.margin, nan=0.0)
        return {"case": ds.attrs.get("case_name", ""), "result": self.path,
                "parameter": self.parameter, "parameter_unit": self.parameter_unit,
                "parameter_values": [float(v) for v in self.parameters],
                "speed_min_rad_s": float(self.speeds.min()),
                "speed_max_rad_s": float(self.speeds.max()),
                "n_speeds": int(self.speeds.size), "tol": self.tol,
                "n_modes": int(self.n_modes),
                "modal_basis": {"n_modes": int(self.n_modes),
                                "modes": [int(m) for m in self.mode_numbers],
                                "note": "Floquet on the first n_modes elastic LTI modes (rigid-"
                                        "body modes exactly decoupled; higher modes truncated)"},
                "input_speed_per_base_hz_rad_s": float(self.speed_per_hz),
                "max_multiplier": float(margin.max()),
                "n_unstable_points": int(self.unstable.sum()),
                "n_failed": int((ds["status"].values != "ok").sum()),
                "n_regions": len(self.regions),
                "regions": [r.to_dict() for r in self.regions]}

    # ------------------------------------------------------------------- plot
    def plot_chart(self, ax=None, first_order: bool = True, title: str | None = None):
        """Draw the chart on ``ax`` (or a new figure) and return the axes: ``log10 max|mu|`` on
        the unstable points, region outlines and labels, and (for ``mesh.stiffness_variation``,
        when the estimates are known) the first-order boundaries dashed. Speeds in rpm."""
        ax = new_axes(ax, figsize=(8.0, 4.8))
        sp, pv = self.speeds / RPM, self.parameters
        unst = self.unstable
        if pv.size > 1:
            z = np.where(unst, np.log10(np.maximum(self.margin, 1.0)), np.nan)
            mesh = ax.pcolormesh(sp, pv, z, shading="nearest", cmap="Reds", vmin=0.0)
            ax.figure.colorbar(mesh, ax=ax, label="log10 max|mu| (unstable points)")
            if unst.any() and min(unst.shape) >= 2:
                ax.contour(sp, pv, unst.astype(float), levels=[0.5], colors="k",
                           linewidths=0.7)
        else:
            ax.plot(sp, self.margin[0], "k.-", lw=0.8)
            ax.axhline(1.0 + self.tol, color="r", lw=0.6)
            ax.set_ylabel("max |mu|")
        per_hz_rpm = self.speed_per_hz / RPM
        if first_order and self.estimates and self.parameter == VARIATION and pv.size > 1:
            s = np.linspace(0.0, pv.max(), 80)
            seen = set()
            for row in self.estimates:
                for e, _w in row:
                    if e.name in seen or e.threshold >= pv.max():
                        continue
                    seen.add(e.name)
                    b = [e.boundaries_hz(x) for x in s]
                    ok = np.array([x is not None for x in b])
                    lo = np.array([x[0] if x else np.nan for x in b]) * per_hz_rpm
                    hi = np.array([x[1] if x else np.nan for x in b]) * per_hz_rpm
                    ax.plot(lo[ok], s[ok], "--", color="0.35", lw=0.6)
                    ax.plot(hi[ok], s[ok], "--", color="0.35", lw=0.6)
        dp = np.diff(pv).min() if pv.size > 1 else 0.0
        for r in self.regions:            # under the tip of each region
            x = 0.5 * (r.speed_range[0] + r.speed_range[1]) / RPM
            y = r.parameter_range[0] - 0.6 * dp if pv.size > 1 else 1.0 + self.tol
            ax.annotate(r.condition or "?", (x, y), fontsize=6, ha="center", va="top",
                        rotation=90 if pv.size > 1 else 0, color="navy")
        ax.set_xlim(sp.min(), sp.max())
        ax.set_xlabel("input speed [rpm]")
        if pv.size > 1:
            unit = f" [{self.parameter_unit}]" if self.parameter_unit else ""
            ax.set_ylabel(self.parameter + unit)
        ax.set_title(title or f"{self.dataset.attrs.get('case_name', '')}: parametric "
                     f"stability ({self.n_modes} modes; dashed: first order)", fontsize=9)
        return ax

    def plot(self, ax=None, **kw):
        """:meth:`plot_chart`."""
        return self.plot_chart(ax=ax, **kw)


def default_modes(projection, top_base_hz: float, cutoff: float = MODE_CUTOFF,
                  cap: int = MAX_DEFAULT_MODES) -> int:
    """Elastic modes below ``cutoff x`` the highest base frequency (at least 1, at most
    ``cap``): they hold every primary region of orders 1..3 (``f_i <= 1.5 f_base``) and the sum
    regions of order 1 and 2 in the speed range."""
    n = int(np.sum(projection.frequencies_hz <= cutoff * top_base_hz))
    return max(1, min(cap, n))


def _check_settings(modes, samples, tol, orders, resume, retry_failed, out, method="magnus"):
    """One-line errors for the chart's settings (named as the arguments)."""
    if method not in METHODS:
        raise CaseError(f"method = {method!r}: expected one of {', '.join(METHODS)}")
    as_count(modes, "modes", 1, optional=True)
    as_count(samples, "samples", 8, 4096)
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not 0 < tol < 1:
        raise CaseError(f"tol = {tol!r}: must be in (0, 1), e.g. 1e-6")
    try:
        orders = tuple(int(k) for k in orders)
    except (TypeError, ValueError):
        raise CaseError(f"orders = {orders!r}: give whole numbers >= 1, e.g. (1, 2, 3)") from None
    if not orders or min(orders) < 1:
        raise CaseError(f"orders = {orders!r}: give whole numbers >= 1, e.g. (1, 2, 3)")
    if retry_failed and not resume:
        raise CaseError("retry_failed applies with resume only")
    if resume and out is None:
        raise CaseError("resume: give out, the result file of the chart to continue")
    return orders


def stability(model, speed, vary=None, *, damping=None, modes: int | None = None,
              samples: int = 32, tol: float = 1e-6, orders=(1, 2, 3), first_order: bool = True,
              progress=None, out=None, resume: bool = False, overwrite: bool = False,
              retry_failed: bool = False, executor="serial", workers: int | None = None,
              scheduler: str | None = None, method: str = "magnus",
              unrecorded_frame_terms: bool | None = None) -> StabilityChart:
    """Parametric-resonance stability chart over input speed x one parameter.

    Parameters
    ----------
    model : gearsim.Model
        A case with a time-varying mesh (tooth counts and ``contact_ratio`` on a line mesh, or
        an involute mesh).
    speed : str, array or pint quantity
        Input speeds: ``"14000:26000:41 rpm"`` (``"A:B rpm"``: 61 points), ``"1000,2000 rpm"``
        or SI values [rad/s]; positive.
    vary : dict, optional
        The second axis, ``{parameter: range}`` (``"A:B"`` gives 11 values):
        ``{"mesh.stiffness_variation": "0:2:21"}`` scales the fluctuating part of the mesh
        stiffness, ``K(tau) = <K> + s (K(tau) - <K>)`` (``s = 1`` is the case, 0 the LTI model);
        or a case field path, ``{"meshes[0].stiffness_per_length": "0.5:2:11 GN/m^2"}``,
        ``{"meshes[0].damping_ratio": [0, 0.01, 0.03]}`` (values in SI, or with a unit).
        Default: the case as it is (``s = 1``), a chart over speed only.
    damping : float, optional
        Modal damping ratio of every elastic mode, replacing the case's ``[damping]
        modal_ratio`` (``model.with_damping(damping)``; mesh damping of eq. 35 unchanged).
    modes : int, optional
        Floquet on the first ``modes`` elastic LTI modes (default :func:`default_modes`: those
        below twice the highest base frequency, at most 30).
    samples : int
        Stiffness samples per cycle of the fastest mesh (8..4096).
    tol : float
        Unstable when ``max |mu| > 1 + tol`` (undamped modes sit on the unit circle to
        round-off).
    orders : iterable of int
        Harmonics ``k`` of the base frequency considered for the first-order estimates and the
        region labels.
    first_order : bool
        Compute the first-order estimates (:mod:`gearsim.analyses.perturbation`) and label the
        regions by them; without, regions are unlabelled.
    method : {"magnus", "gauss"}
        Monodromy integrator: ``"magnus"`` (default), the sixth-order Magnus integrator
        (:class:`solvers.floquet.MagnusMonodromy`, built once per parameter value; its steps
        follow the stiffness harmonics rather than the oscillation), or ``"gauss"``, 8th-order
        Gauss-Legendre with ``h w <= 0.15`` (:func:`solvers.floquet.floquet_ltv`, the method
        before). On the demo chart (shipped spur pair, 11 modes, 105 points) they agree in
        ``max |mu|`` to 7e-10 near the stability boundary (``|mu| < 1.01``) and to 5e-9
        relative deep inside the regions, with the same unstable points and regions (their
        ``max |mu|`` to 1e-8), at ~1/9 of the CPU time (``benchmarks/stability_chart.py``).
    progress, out, resume, overwrite, retry_failed, executor, workers, scheduler
        The sweep engine's (:func:`gearsim.jobs.run_sweep`): ``out`` is the result file
        (netCDF; checkpoints in ``out.parts``, resumable); without it the chart stays in memory
        (checkpoints in a temporary folder, removed).
    unrecorded_frame_terms : bool, optional
        Planetary sets: the chart's definition records whether the carrier-frame terms are in
        (resuming with the other setting is refused); a store written before that record is
        refused unless this says how its points were computed (:mod:`gearsim.jobs.
        frame_record`).

    Returns
    -------
    StabilityChart

    Raises
    ------
    CaseError
        Bad arguments or case values (the case is built at both ends of the parameter range
        first), or a case without a mesh cycle.
    """
    from gearsim.analyses.modal import run_modal
    from gearsim.jobs import run_sweep
    from gearsim.analyses.frame_record import frame_record, reconciler
    orders = _check_settings(modes, samples, tol, orders, resume, retry_failed, out, method)
    if out is not None:
        check_writable(out)
    model = model.with_damping(damping)
    speeds = speed_values(speed)
    raw = model.raw
    parameter, fld = parameter_values(raw, vary)
    source = os.path.abspath(model.path) if model.path else None
    key = case_key(raw)
    probe = StabilityPoint(raw, source, key, parameter.name, fld, 1, int(samples))
    for v in sorted({parameter.values[0], parameter.values[-1]}):
        try:
            probe.projection(v)
        except CaseError as exc:
            unit = f" {parameter.unit}" if parameter.unit else ""
            raise CaseError([f"at {parameter.name} = {v:g}{unit}: {p}"
                             for p in exc.problems]) from None
    _check_something_varies(probe, parameter)
    first = float(parameter.values[0])
    base_proj, omega_per, _info = probe.projection(first, all_modes=True)
    speed_per_hz = 2 * math.pi / omega_per    # input rad/s per Hz of base frequency
    n_modes = int(modes) if modes is not None else default_modes(base_proj,
                                                                 speeds.max() / speed_per_hz)
    n_tau = int(samples) * max([1] + [int(v) for v in _info.get("mesh_harmonics", {}).values()])
    n_s, n_p = len(speeds), len(parameter.values)
    check_size("speed x vary", f"{n_s} x {n_p} points",
               n_s * n_p * (8.0 * (5 + n_modes) + 2048.0) + n_p * 16.0 * n_tau * n_modes ** 2,
               f"a chart of {n_s} speeds x {n_p} values on {n_modes} modes ({n_tau} samples "
               f"of each reduced model)", "the points of speed or vary")
    point = StabilityPoint(raw, source, key, parameter.name, fld, n_modes, int(samples),
                           method)
    grid = Grid((parameter, Axis(SPEED, tuple(speeds), "rad/s")))
    attrs = {"case_name": model.case.name, "case_source": source or "",
             "study": "parametric stability chart", "tol": float(tol), "n_modes": n_modes,
             "monodromy_method": method}
    kw = dict(executor=executor, workers=workers, scheduler=scheduler, resume=resume,
              overwrite=overwrite, retry_failed=retry_failed, case_text=model.text,
              case_files=model.case.referenced_file_hashes(), progress=progress,
              desc="stability", attrs=attrs, record=frame_record(model),
              reconcile=reconciler(unrecorded_frame_terms))
    if out is None:
        with tempfile.TemporaryDirectory(prefix="gearsim-stability-") as tmp:
            run = run_sweep(point, grid, os.path.join(tmp, "stability.nc"), durable=False,
                            **kw)
            ds = run.dataset.load()
    else:
        run = run_sweep(point, grid, os.fspath(out), **kw)
        ds = run.dataset
    labels = {k + 1: lab for k, lab in enumerate(run_modal(point.built(first)[0]).labels)}
    chart = analyse(ds, point, float(tol), orders, labels, speed_per_hz, first_order,
                    path=None if out is None else os.fspath(out), computed=len(run.computed),
                    reused=run.reused)
    if out is not None:
        chart.save(out)          # the regions and modes join the engine's result file
    return chart


#: Relative peak-to-peak of ``K(tau)`` under which the stiffness counts as constant.
CONSTANT_STIFFNESS = 1e-12


def stiffness_variation(system) -> float:
    """``max |K(tau_i) - K(tau_j)| / max |K|`` over the samples: 0 for a constant stiffness."""
    K = np.asarray(system.K_samples)
    return float(np.ptp(K, axis=0).max() / max(np.abs(K).max(), 1e-300))


def _check_something_varies(probe: StabilityPoint, parameter) -> None:
    """Refuse a chart on which nothing varies over a mesh cycle (issue 13 item 12): with a
    constant stiffness there is no parametric excitation, every point is stable and a chart
    would only say "no unstable point"."""
    values = [0.0] if probe.field is None else [float(v) for v in parameter.values]
    if probe.field is None and not np.any(np.asarray(parameter.values) != 0):
        worst = 0.0
    else:
        worst = max(stiffness_variation(probe.built(v)[1]) for v in values)
    if worst <= CONSTANT_STIFFNESS:
        at = "" if probe.field is None else f" at every {parameter.name} value"
        why = (f"{VARIATION} = 0 everywhere" if probe.field is None and worst == 0.0
               and np.all(np.asarray(parameter.values) == 0) else
               "e.g. an integer contact_ratio of a line mesh")
        raise CaseError(f"the mesh stiffness is constant over the mesh cycle{at} (relative "
                        f"variation {worst:.1e} <= {CONSTANT_STIFFNESS:.0e}; {why}): nothing "
                        "varies, so there is no parametric excitation and no point can be "
                        "unstable; give a time-varying mesh to chart")


def analyse(ds, point: StabilityPoint, tol: float, orders, mode_labels: dict,
            speed_per_hz: float, first_order: bool = True, path: str | None = None,
            computed: int = 0, reused: int = 0) -> StabilityChart:
    """Regions (and first-order estimates) of a chart dataset computed with ``point``."""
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
        if not first_order:
            per_row.append([])
            continue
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
    return StabilityChart(ds, pname, unit or "", tol, regions,
                          per_row if first_order else None, point.n_modes,
                          proj.mode_numbers[:point.n_modes], mode_labels, speed_per_hz, path,
                          computed, reused)
