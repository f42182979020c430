"""Speed-sweep results: the labelled dataset, CSV, the JSON summary and the plot.

Dataset (:func:`build_dataset`; written as netCDF4/HDF5 by :func:`gearsim.results.io.save_result`,
read back by :func:`gearsim.results.io.load_result`):

* LTV: dimension ``speed`` (input speed [rpm], the sweep's grid); NLTV: dimension ``point``
  (the branch, in continuation order) with ``speed(point)`` as a coordinate (a branch that turns
  at folds has several points at one speed);
* ``mesh`` (names), ``harmonic`` (mesh orders 1..K), ``base_harmonic`` (0..H, harmonics of the
  base frequency) and ``mesh_frequency(., mesh)`` [Hz];
* ``dte_mean``, ``dte_rms`` (RMS of the alternating part), ``dte_ptp`` [um] per mesh,
  ``dte_amplitude`` [um] per mesh order, ``dte_coefficients`` (complex ``Y_k`` [um],
  ``y = sum_{k=-H..H} Y_k e^{i k theta}``), ``stable`` (1/0, NaN without stability),
  ``max_multiplier``, ``multipliers`` (complex), ``top_energy_fraction``, ``harmonic_change``,
  ``harmonics_converged``, ``residual``, ``bifurcations`` (flags between the previous point and
  this one), ``fold_speed`` [rpm] (located folds), ``status``/``reason`` (as every sweep result).

Attributes: the case text and hash, the definition (JSON) and its hash, the method, modes,
stability method, damping, torque, ``complete`` ("yes"/"no") and the located folds.
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
import json
import math

import numpy as np

RPM = 30.0 / math.pi          # rad/s -> rpm
UM = 1e6                      # m -> um
MARKERS = {"fold": ("o", "tab:red"), "multiplier+1": ("D", "tab:orange"),
           "period-doubling": ("s", "tab:purple"), "neimark-sacker": ("^", "tab:green")}


def build_dataset(run):
    """The :class:`xarray.Dataset` of a :class:`~gearsim.analyses.hb_sweep.run.SpeedSweepRun`."""
    import xarray as xr

    from gearsim import __version__
    from gearsim.analyses.hb_sweep.solve import LTVStability

    sm, s = run.model, run.model.settings
    pts = sorted(run.points, key=lambda p: p.index)
    nltv = run.definition["method"] == "nltv"
    dim = "point" if nltv else "speed"
    speed = np.array([p.speed for p in pts])
    rpm = np.round(speed * RPM, 9)            # 3000 rpm, not 3000.0000000000005
    H = s.harmonics
    coords = {"mesh": list(sm.meshes), "harmonic": np.arange(1, s.orders + 1),
              "base_harmonic": np.arange(H + 1)}
    if nltv:
        coords["point"] = np.array([p.index for p in pts])
        coords["speed"] = (dim, rpm, {"units": "rpm", "long_name": "input speed"})
    else:
        coords["speed"] = ("speed", rpm, {"units": "rpm", "long_name": "input speed"})
    fm = sm.mesh_frequency_hz(speed) if len(pts) else np.zeros((0, len(sm.meshes)))
    coords["mesh_frequency"] = ((dim, "mesh"), fm, {"units": "Hz", "long_name": "mesh frequency"})

    def stack(key, scale=UM):
        return np.array([p.metrics[key] for p in pts]) * scale

    n_mesh = len(sm.meshes)
    empty = (0, n_mesh)
    data = {
        "dte_mean": ((dim, "mesh"), stack("mean") if pts else np.zeros(empty),
                     {"units": "um", "long_name": "mean DTE (static deflection along the mesh normal)"}),
        "dte_rms": ((dim, "mesh"), stack("rms") if pts else np.zeros(empty),
                    {"units": "um", "long_name": "RMS of the alternating DTE"}),
        "dte_ptp": ((dim, "mesh"), stack("ptp") if pts else np.zeros(empty),
                    {"units": "um", "long_name": "peak-to-peak DTE"}),
        "dte_amplitude": ((dim, "mesh", "harmonic"),
                          stack("orders") if pts else np.zeros(empty + (s.orders,)),
                          {"units": "um", "long_name": "DTE amplitude of the mesh order"}),
        "dte_coefficients": ((dim, "mesh", "base_harmonic"),
                             stack("coefficients") if pts else np.zeros(empty + (H + 1,), complex),
                             {"units": "um", "long_name": "complex DTE harmonics Y_k of the base "
                              "frequency, y = sum_k Y_k exp(i k theta), k = -H..H"}),
    }
    scalar = {
        "stable": ([p.stable for p in pts], "", "1: all Floquet multipliers inside the unit circle"),
        "max_multiplier": ([p.max_multiplier for p in pts], "", "largest Floquet multiplier modulus"),
        "top_energy_fraction": ([p.metrics["top_fraction"] for p in pts], "",
                                "DTE energy share of the top H//5 harmonics"),
        "harmonic_change": ([p.harmonic_change for p in pts], "",
                            "DTE change when H is raised, over its peak-to-peak"),
        "harmonics_converged": ([float(p.converged) for p in pts], "",
                                "1: top_energy_fraction <= 1e-8 and harmonic_change <= 1e-4"),
        "residual": ([p.residual for p in pts], "", "relative harmonic-balance residual"),
        "fold_speed": ([p.fold_speed * RPM for p in pts], "rpm", "located fold on this step"),
    }
    for name, (vals, units, long) in scalar.items():
        data[name] = (dim, np.asarray(vals, float), {"units": units, "long_name": long})
    nmu = max((p.multipliers.size for p in pts), default=0)
    if nmu:
        mult = np.full((len(pts), nmu), np.nan + 0j)
        for i, p in enumerate(pts):
            mult[i, :p.multipliers.size] = p.multipliers
        data["multipliers"] = ((dim, "multiplier"), mult,
                               {"units": "", "long_name": "Floquet multipliers"})
    data["bifurcations"] = (dim, np.array([",".join(p.flags) for p in pts], dtype=str),
                            {"long_name": "bifurcations since the previous point"})
    data["status"] = (dim, np.array(["ok"] * len(pts), dtype=str), {})
    data["reason"] = (dim, np.array([""] * len(pts), dtype=str), {})
    folds = [p.fold_speed * RPM for p in pts if math.isfinite(p.fold_speed)]
    stab = LTVStability(sm).describe() if not nltv else (
        "Floquet multipliers by Hill's method on the harmonic-balance Jacobian"
        if s.stability == "hill" else "not computed")
    case = sm.case
    attrs = {
        "case_toml": run.case_text, "case_hash": run.definition["case_hash"],
        "case_name": case.name, "case_source": case.source or "",
        "gearsim_version": __version__,
        "sweep_definition": json.dumps(run.definition, sort_keys=True),
        "definition_hash": _hash(run.definition), "sweep_dims": json.dumps([dim]),
        "point_function": "gearsim.analyses.hb_sweep.model", "n_points": len(pts), "n_failed": 0,
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "method": ("NLTV: pseudo-arclength continuation of the harmonic balance" if nltv else
                   "LTV: harmonic balance, one structured solve per speed"),
        "harmonics": H, "modes": sm.system.n, "n_elastic_modes": sm.n_elastic,
        "rigid_modes_removed": sm.n_rigid, "unbalanced_load": sm.unbalanced_load,
        "undamped_modes": int(sm.info.get("undamped_modes", 0)),
        "natural_frequencies_hz": np.asarray(sm.natural_frequencies_hz, float),
        "stability": stab, "damping": "case" if s.damping is None else float(s.damping),
        "torque_nm": float(s.torque) if s.torque is not None else float(case.operating.torque or 0.0),
        "base_period_revolutions": float(sm.base_period),
        "mesh_harmonics": json.dumps(sm.mesh_harmonics), "folds_rpm": json.dumps(folds),
        "complete": "yes" if run.complete else "no",
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _hash(definition):
    from gearsim.analyses.hb_sweep.run import definition_hash
    return definition_hash(definition)


def _dim(ds) -> str:
    return json.loads(ds.attrs["sweep_dims"])[0]


# ----------------------------------------------------------------------------- CSV / JSON
def csv_text(ds) -> str:
    """One row per point: speed, per mesh its frequency and DTE numbers [um], stability and
    the harmonic check."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    meshes = [str(m) for m in ds["mesh"].values]
    orders = [int(k) for k in ds["harmonic"].values]
    head = ["point", "speed_rpm"]
    for m in meshes:
        head += [f"mesh_frequency_hz:{m}", f"dte_mean_um:{m}", f"dte_rms_um:{m}",
                 f"dte_ptp_um:{m}"] + [f"dte_order{k}_um:{m}" for k in orders]
    head += ["stable", "max_multiplier", "top_energy_fraction", "harmonic_change",
             "harmonics_converged", "bifurcations", "fold_speed_rpm"]
    w.writerow(head)
    n = ds.sizes[_dim(ds)]
    for i in range(n):
        row = [i, _f(ds["speed"].values[i])]
        for j in range(len(meshes)):
            row += [_f(ds["mesh_frequency"].values[i, j]), _f(ds["dte_mean"].values[i, j]),
                    _f(ds["dte_rms"].values[i, j]), _f(ds["dte_ptp"].values[i, j])]
            row += [_f(v) for v in ds["dte_amplitude"].values[i, j]]
        row += [_f(ds[v].values[i]) for v in ("stable", "max_multiplier", "top_energy_fraction",
                                               "harmonic_change", "harmonics_converged")]
        row += [str(ds["bifurcations"].values[i]), _f(ds["fold_speed"].values[i])]
        w.writerow(row)
    return buf.getvalue()


def write_csv(ds, path: str) -> str:
    """Write :func:`csv_text` atomically; returns the path."""
    from gearsim.jobs.store import atomic_write_bytes
    text = csv_text(ds).encode("utf-8")
    atomic_write_bytes(path, lambda fh: fh.write(text))
    return path


def _f(v) -> str:
    v = float(v)
    return "" if math.isnan(v) else f"{v:.10g}"


def local_maxima(y: np.ndarray, top: int = 5) -> np.ndarray:
    """Indices of the ``top`` largest interior local maxima of ``y`` (plus an end point that is
    the global maximum), in increasing index order."""
    y = np.asarray(y, float)
    if y.size == 0:
        return np.zeros(0, int)
    idx = [i for i in range(1, y.size - 1) if y[i] > y[i - 1] and y[i] >= y[i + 1]]
    g = int(np.nanargmax(y))
    if g in (0, y.size - 1):
        idx.append(g)
    idx = sorted(idx, key=lambda i: -y[i])[:top]
    return np.array(sorted(idx), dtype=int)


def summary(ds, top: int = 5) -> dict:
    """JSON-able summary: per mesh the largest DTE RMS and the speeds of its peaks; folds,
    bifurcations, unstable ranges and the harmonic check."""
    dim = _dim(ds)
    speed = ds["speed"].values
    out = {"case": ds.attrs.get("case_name", ""), "method": ds.attrs.get("method", ""),
           "complete": ds.attrs.get("complete") == "yes", "n_points": int(ds.sizes[dim]),
           "speed_rpm": [float(np.min(speed)), float(np.max(speed))] if speed.size else [],
           "harmonics": int(ds.attrs.get("harmonics", 0)), "modes": int(ds.attrs.get("modes", 0)),
           "stability": ds.attrs.get("stability", ""), "meshes": {}}
    for j, m in enumerate(ds["mesh"].values):
        rms = ds["dte_rms"].values[:, j]
        if not rms.size:
            continue
        g = int(np.nanargmax(rms))
        pk = local_maxima(rms, top)
        out["meshes"][str(m)] = {
            "max_rms_um": float(rms[g]), "max_rms_speed_rpm": float(speed[g]),
            "max_rms_mesh_frequency_hz": float(ds["mesh_frequency"].values[g, j]),
            "max_ptp_um": float(np.nanmax(ds["dte_ptp"].values[:, j])),
            "peak_speeds_rpm": [float(speed[i]) for i in pk],
            "peak_mesh_frequencies_hz": [float(ds["mesh_frequency"].values[i, j]) for i in pk],
            "peak_rms_um": [float(rms[i]) for i in pk]}
    fold = ds["fold_speed"].values
    m0 = ds["mesh_frequency"].values[:, 0] if ds["mesh_frequency"].size else np.zeros(0)
    out["folds"] = [{"speed_rpm": float(f), "mesh_frequency_hz":
                     float(f / speed[i] * m0[i]) if speed[i] else math.nan}
                    for i, f in enumerate(fold) if math.isfinite(f)]
    out["bifurcations"] = [{"kind": k, "speed_rpm": float(speed[i])}
                           for i, b in enumerate(ds["bifurcations"].values) for k in str(b).split(",")
                           if k]
    st = ds["stable"].values
    out["unstable_ranges_rpm"] = _runs(speed, st == 0.0)
    out["all_stable"] = bool(np.all(st == 1.0)) if np.isfinite(st).all() else None
    conv = ds["harmonics_converged"].values
    out["harmonics_converged"] = bool(np.all(conv == 1.0))
    out["worst_top_energy_fraction"] = _nanmax(ds["top_energy_fraction"].values)
    out["worst_harmonic_change"] = _nanmax(ds["harmonic_change"].values)
    out["unbalanced_load"] = float(ds.attrs.get("unbalanced_load", 0.0))
    out["undamped_modes"] = int(ds.attrs.get("undamped_modes", 0))
    return out


def _nanmax(a):
    a = np.asarray(a, float)
    return float(np.nanmax(a)) if np.isfinite(a).any() else None


def _runs(x, mask) -> list:
    runs, i = [], 0
    while i < len(mask):
        if mask[i]:
            j = i
            while j + 1 < len(mask) and mask[j + 1]:
                j += 1
            runs.append([float(x[i]), float(x[j])])
            i = j + 1
        else:
            i += 1
    return runs


# ----------------------------------------------------------------------------- plot
def plot_speed_sweep(ds, path: str, orders: int = 3) -> str:
    """DTE RMS per mesh against speed (stable solid, unstable dashed, bifurcations marked; mesh
    frequency on the top axis) and the DTE amplitudes of the first mesh orders. Returns ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speed = ds["speed"].values
    st = ds["stable"].values
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, m in enumerate(ds["mesh"].values):
        c = colors[j % len(colors)]
        y = ds["dte_rms"].values[:, j]
        _segments(ax, speed, y, st, c, f"{m} RMS")
        fold = ds["fold_speed"].values
        for i, b in enumerate(ds["bifurcations"].values):
            for k in str(b).split(","):
                if k in MARKERS:
                    mk, mc = MARKERS[k]
                    x = fold[i] if k == "fold" and np.isfinite(fold[i]) else speed[i]
                    ax.plot(x, y[i], mk, color=mc, ms=6, mfc="none", mew=1.5,
                            label=k if k not in ax.get_legend_handles_labels()[1] else None)
        for K in range(min(orders, ds.sizes["harmonic"])):
            a = ds["dte_amplitude"].values[:, j, K]
            _segments(ax2, speed, a, st, colors[(j + K + 1) % len(colors)], f"{m} order {K + 1}")
    ax.set_ylabel("DTE RMS [um]")
    ax2.set_ylabel("DTE amplitude [um]")
    ax2.set_yscale("log")
    ax2.set_xlabel("input speed [rpm]")
    for a in (ax, ax2):
        a.grid(alpha=0.3)
        a.legend(fontsize=7, loc="best")
    if speed.size and ds["mesh_frequency"].size and speed[0] > 0:
        ratio = float(ds["mesh_frequency"].values[0, 0] / speed[0])
        if ratio > 0:
            top = ax.secondary_xaxis("top", functions=(lambda s: s * ratio, lambda f: f / ratio))
            top.set_xlabel(f"mesh frequency of {ds['mesh'].values[0]} [Hz]")
    fig.suptitle(f"{ds.attrs.get('case_name', '')}: {ds.attrs.get('method', '')}\n"
                 "solid: stable, dashed: unstable", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _segments(ax, x, y, stable, color, label):
    """Plot ``y(x)`` solid where stable (or unknown), dashed where unstable."""
    unstable = stable == 0.0
    first = True
    i = 0
    n = len(x)
    while i < n:
        j = i
        while j + 1 < n and unstable[j + 1] == unstable[i]:
            j += 1
        k = min(j + 1, n - 1)            # join to the next segment
        ax.plot(x[i:k + 1], y[i:k + 1], "--" if unstable[i] else "-", color=color, lw=1.2,
                label=label if first else None)
        first = False
        i = j + 1
