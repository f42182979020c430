"""Finished sweep points -> a labelled :class:`xarray.Dataset` (and back, to resume).

The dataset has one dimension per sweep axis (a :class:`~gearsim.jobs.grid.Grid`), or one
dimension ``point`` (a :class:`~gearsim.jobs.grid.PointList`, whose parameters become
coordinates along it), followed by the dimensions each output declares (``mode``,
``harmonic``, ``mesh``, ``dof``...). Every output is float64 (complex128 for complex outputs),
NaN where a point failed; ``status`` ("ok" / "failed") and ``reason`` (the exception, "" when
ok) say which and why.
"""

from __future__ import annotations

import numpy as np

from gearsim.jobs.grid import Grid
from gearsim.jobs.store import PointRecord

RESERVED = ("status", "reason", "point")


class SweepDefinitionError(ValueError):
    """The point function's outputs cannot form one dataset (inconsistent dimensions)."""


def sweep_dims(space) -> tuple:
    """Dimension names of the sweep itself."""
    return tuple(space.names) if isinstance(space, Grid) else ("point",)


def _reference(records: dict) -> PointRecord | None:
    for i in sorted(records):
        if records[i].status == "ok":
            return records[i]
    return None


def _mismatch(outputs: dict, shapes: dict, kinds: dict, ref_index: int) -> str:
    if set(outputs) != set(shapes):
        return (f"outputs {sorted(outputs)} differ from those of point {ref_index} "
                f"{sorted(shapes)}")
    for name, arr in outputs.items():
        if arr.shape != shapes[name]:
            return (f"output {name} has shape {arr.shape}; point {ref_index} gave "
                    f"{shapes[name]}")
        if (arr.dtype.kind == "c") != kinds[name]:
            return f"output {name} is {'' if arr.dtype.kind == 'c' else 'not '}complex here " \
                   f"but not at point {ref_index}"
    return ""


def build_dataset(records: dict, space, dims: dict | None = None, coords: dict | None = None,
                  attrs: dict | None = None, var_attrs: dict | None = None):
    """Assemble the dataset of a finished sweep.

    Parameters
    ----------
    records : dict
        ``{index: PointRecord}`` for every point of ``space``.
    space : Grid or PointList
    dims : dict, optional
        ``{output: (dim, ...)}``, the dimensions of each output's own axes; undeclared
        ones are called ``<output>_dim0``, ...
    coords : dict, optional
        ``{dim: values}`` for those dimensions (e.g. ``{"mode": [1, 2, ...]}``).
    attrs : dict, optional
        Dataset attributes.
    var_attrs : dict, optional
        ``{output: {attribute: value}}`` (e.g. ``units``).

    Returns
    -------
    xarray.Dataset

    Raises
    ------
    SweepDefinitionError
        If the declared dimensions do not fit the outputs.
    """
    import xarray as xr

    dims = dict(dims or {})
    n = len(space)
    sdims = sweep_dims(space)
    ref = _reference(records)
    shapes = {k: v.shape for k, v in ref.outputs.items()} if ref else {}
    kinds = {k: v.dtype.kind == "c" for k, v in ref.outputs.items()} if ref else {}
    status = np.empty(n, dtype=object)
    reason = np.empty(n, dtype=object)
    for i in range(n):
        rec = records.get(i)
        if rec is None:
            status[i], reason[i] = "failed", "not computed"
        elif rec.status == "ok":
            bad = _mismatch(rec.outputs, shapes, kinds, ref.index)
            status[i], reason[i] = ("failed", bad) if bad else ("ok", "")
        else:
            status[i], reason[i] = "failed", rec.reason or "failed"

    var_dims, sizes = {}, {}
    for name, shape in shapes.items():
        d = tuple(dims[name]) if name in dims else tuple(f"{name}_dim{k}" for k in range(len(shape)))
        if len(d) != len(shape):
            raise SweepDefinitionError(f"output {name} has shape {shape} but its dimensions are "
                                       f"declared as {d}")
        for dn, size in zip(d, shape):
            if dn in sdims or dn in RESERVED:
                raise SweepDefinitionError(f"output {name}: dimension name {dn!r} is taken by the "
                                           f"sweep ({', '.join(sdims)}) or reserved")
            if sizes.setdefault(dn, size) != size:
                raise SweepDefinitionError(f"dimension {dn} has size {sizes[dn]} in one output and "
                                           f"{size} in {name}")
        var_dims[name] = d

    data_vars = {}
    ok = [i for i in range(n) if status[i] == "ok"]
    for name, shape in shapes.items():
        arr = np.full((n,) + shape, np.nan, dtype=np.complex128 if kinds[name] else np.float64)
        for i in ok:
            arr[i] = records[i].outputs[name]
        data_vars[name] = (sdims + var_dims[name], arr.reshape(space.shape + shape),
                           dict((var_attrs or {}).get(name, {})))
    data_vars["status"] = (sdims, np.array(status.tolist(), dtype=str).reshape(space.shape))
    data_vars["reason"] = (sdims, np.array(reason.tolist(), dtype=str).reshape(space.shape))

    all_coords = {}
    if isinstance(space, Grid):
        for a in space.axes:
            all_coords[a.name] = (a.name, np.array(a.values, dtype=float),
                                  {"units": a.unit} if a.unit else {})
    else:
        all_coords["point"] = ("point", np.arange(n))
        for key in space.names:
            vals = [p[key] for p in space.points()]
            arr = np.array(vals, dtype=str if any(isinstance(v, str) for v in vals) else float)
            all_coords[key] = ("point", arr)
    for dn, values in (coords or {}).items():
        if dn not in sizes:
            continue
        values = np.asarray(values)
        if values.shape != (sizes[dn],):
            raise SweepDefinitionError(f"coordinate {dn} has {values.size} values for a dimension "
                                       f"of size {sizes[dn]}")
        all_coords[dn] = (dn, values)
    return xr.Dataset(data_vars, all_coords, dict(attrs or {}))


def records_from_dataset(ds, space) -> dict:
    """``{index: PointRecord}`` from a saved dataset (to continue a consolidated sweep)."""
    sdims = sweep_dims(space)
    n = len(space)
    names = [v for v in ds.data_vars if v not in ("status", "reason")]
    arrays = {}
    for v in names:
        da = ds[v].transpose(*sdims, ...)
        arrays[v] = np.asarray(da.values).reshape((n,) + da.shape[len(sdims):])
    status = np.asarray(ds["status"].transpose(*sdims).values).reshape(n)
    reason = np.asarray(ds["reason"].transpose(*sdims).values).reshape(n)
    out = {}
    for i in range(n):
        if str(status[i]) == "ok":
            out[i] = PointRecord(i, "ok", {v: arrays[v][i].copy() for v in names}, "")
        else:
            out[i] = PointRecord(i, "failed", {}, str(reason[i]))
    return out
