"""Result files: result datasets saved as netCDF4/HDF5 (``.nc``), read back and plotted.

A sweep result is an :class:`xarray.Dataset` (see :mod:`gearsim.jobs.dataset`) whose attributes
hold the case TOML text (``case_toml``), its SHA-256 (``case_hash``), the gearsim version, the
sweep definition (``sweep_definition``, JSON) and the sweep's own dimensions (``sweep_dims``,
JSON). Files are encoded with h5netcdf in memory, the free space and the file-size limit are
checked, and the bytes are written to a temporary name, fsync-ed and moved into place, so a crash
never leaves a half-written result under its name, and a write that fails (no permission, disk
full, file-size limit) raises one :class:`~gearsim.errors.OutputError` line naming the file and
the reason, with the temporary file removed. :func:`check_writable` checks an output location
before a long job starts. netCDF has no complex type: a complex
output ``x`` is stored as ``x.real`` and ``x.imag`` and joined again on reading. A result saved by
:meth:`gearsim.results.base.Result.save` carries a ``gearsim_result`` attribute instead of (or
besides) ``sweep_dims``.

:func:`plot_dataset` draws one variable on a matplotlib axes (no file, no backend switch); the
``gearsim plot`` command lays out panels and writes the picture.
"""

from __future__ import annotations

import json
import os

import numpy as np

from gearsim.errors import CaseError
from gearsim.safe_write import write_file_bytes

ENGINE = "h5netcdf"
_PART_ATTR = "gearsim_complex_part"


def save_result(ds, path: str) -> str:
    """Write ``ds`` to ``path`` atomically (netCDF4/HDF5 through h5netcdf); returns the path.

    The file is encoded in memory first (so that HDF5 never writes to a file that fails), then
    written by :func:`write_file_bytes`.

    Raises
    ------
    OutputError
        When the file cannot be written (naming it and the reason); nothing is left behind.
    """
    out = ds.copy()
    for name in list(out.data_vars):
        da = out[name]
        if np.iscomplexobj(da.values):
            out = out.drop_vars(name)
            for part, values in (("real", da.real), ("imag", da.imag)):
                out[f"{name}.{part}"] = values.assign_attrs({**da.attrs, _PART_ATTR: part})
    with _no_dask_scheduler():   # in memory: no distributed write lock on a BytesIO
        data = bytes(out.to_netcdf(engine=ENGINE))
    return write_file_bytes(path, data)


def _no_dask_scheduler():
    """While a dask.distributed client is the default scheduler, xarray takes a distributed
    lock named by the write target, which an in-memory buffer cannot be: encode synchronously."""
    import contextlib
    try:
        import dask
    except ImportError:
        return contextlib.nullcontext()
    return dask.config.set(scheduler="synchronous")


def load_result(path: str):
    """Read a result file into memory.

    Raises
    ------
    CaseError
        If the file does not exist or is not a gearsim result.
    """
    import xarray as xr
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise CaseError(f"result file {path} does not exist")
    try:
        ds = xr.load_dataset(path, engine=ENGINE)
    except Exception as exc:
        raise CaseError(f"result file {path} cannot be read as netCDF4/HDF5 "
                        f"({type(exc).__name__}: {exc})".splitlines()[0]) from None
    if "sweep_dims" not in ds.attrs and "gearsim_result" not in ds.attrs:
        raise CaseError(f"result file {path} is not a gearsim result (neither a sweep_dims nor "
                        f"a gearsim_result attribute)")
    for name in list(ds.data_vars):
        if ds[name].attrs.get(_PART_ATTR) == "real" and name.endswith(".real"):
            base = name[:-5]
            imag = ds[base + ".imag"]
            joined = (ds[name] + 1j * imag).assign_attrs(
                {k: v for k, v in ds[name].attrs.items() if k != _PART_ATTR})
            ds = ds.drop_vars([name, base + ".imag"])
            ds[base] = joined
    return ds


def result_sweep_dims(ds) -> tuple:
    """The sweep's own dimensions of a result (from its ``sweep_dims`` attribute)."""
    return tuple(json.loads(ds.attrs["sweep_dims"]))


def plottable_variables(ds) -> list:
    """Names of the plottable (numeric) variables."""
    return [v for v in ds.data_vars if v not in ("status", "reason")
            and np.asarray(ds[v].values).dtype.kind in "iufcb"]


def plotted_dims(ds, var: str | None = None, sel: dict | None = None) -> tuple:
    """What :func:`plot_dataset` would draw for ``var`` after ``sel``.

    Returns
    -------
    var : str
        The variable (default: the first numeric one).
    sweep : tuple of str
        The 1 or 2 dimensions along the axes: the result's sweep dimensions (its ``sweep_dims``
        attribute) left after ``sel``, or, for a result without one, the variable's dimensions
        (one: a line; two or more: the first two as an image).
    other : tuple of str
        At most one further dimension: one line per value (1-D), one panel per value (2-D).

    Raises
    ------
    CaseError
        For an unknown variable or dimension, or a selection that leaves too many dimensions.
    """
    da, var = _variable(ds, var, sel)
    if "sweep_dims" in ds.attrs:
        sdims = [d for d in result_sweep_dims(ds) if d in da.dims]
    else:
        sdims = list(da.dims[:1] if da.ndim < 2 else da.dims[:2])
    other = [d for d in da.dims if d not in sdims]
    if len(sdims) not in (1, 2):
        raise CaseError(f"{var} has {len(sdims)} sweep dimensions left "
                        f"({', '.join(sdims) or 'none'}); plots show 1 or 2: fix the others "
                        f"with sel={{DIM: VALUE}}")
    if len(other) > 1:
        raise CaseError(f"{var} has dimensions {', '.join(other)} besides the sweep; fix all "
                        f"but one with sel={{DIM: VALUE}}")
    return var, tuple(sdims), tuple(other)


def plot_dataset(ds, var: str | None = None, sel: dict | None = None, ax=None):
    """Plot one variable of a result dataset on ``ax``: lines over the sweep coordinate (1-D
    sweeps, one line per value of the variable's own dimension such as ``mode``, failed points
    marked) or an image with contours (2-D sweeps).

    Draws on the given axes (or a new figure's, as :func:`gearsim.results.base.new_axes`); never
    saves a file or changes the matplotlib backend.

    Parameters
    ----------
    ds : xarray.Dataset
        A result (:func:`load_result`, ``Result.to_dataset()``).
    var : str, optional
        Variable to plot (default: the first numeric one).
    sel : dict, optional
        ``{dim: value}`` to fix dimensions: the nearest value for numeric coordinates, the
        position for a dimension without coordinate.
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.axes.Axes

    Raises
    ------
    CaseError
        For an unknown variable or dimension, or a selection that leaves too many dimensions
        (a 2-D sweep with a further dimension needs ``sel`` for it: one image per axes).
    """
    var, sdims, other = plotted_dims(ds, var, sel)
    da, _ = _variable(ds, var, sel)
    if len(sdims) == 2 and other:
        raise CaseError(f"{var}: a 2-D sweep with the further dimension {other[0]} needs one "
                        f"image per value: choose one with sel={{{other[0]!r}: VALUE}}")
    if ax is None:  # as gearsim.results.base.new_axes (not imported: base imports this module)
        import matplotlib.pyplot as plt
        _, ax = plt.subplots()
    if len(sdims) == 1:
        _line_plot(ax, ds, da, sdims[0], other, _select_status(ds, da), var)
    else:
        _image_plot(ax, ds, da, sdims, var)
    title = f"{ds.attrs.get('case_name', '')} {var}".strip()
    ax.set_title(title, fontsize=9)
    return ax


def _variable(ds, var, sel):
    """``(DataArray of var after sel, magnitude if complex; var name)``."""
    names = plottable_variables(ds)
    if not names:
        raise CaseError("the result has no numeric variable to plot (every point failed?)")
    var = var or names[0]
    if var not in names:
        raise CaseError(f"var = {var!r} is not a variable of the result; variables: "
                        f"{', '.join(names)}")
    da = _select(ds[var], dict(sel or {}))
    if np.iscomplexobj(da.values):
        da = abs(da).rename(f"|{var}|")
    return da, var


def _select(da, sel: dict):
    for dim, value in sel.items():
        if dim not in da.dims:
            raise CaseError(f"sel {dim}={value}: {da.name} has no dimension {dim}; its "
                            f"dimensions: {', '.join(da.dims)}")
        if dim not in da.coords:
            try:
                k = int(value)
            except (TypeError, ValueError):
                raise CaseError(f"sel {dim}={value}: {dim} has no coordinate; give a "
                                f"position 0..{da.sizes[dim] - 1}") from None
            if not 0 <= k < da.sizes[dim]:
                raise CaseError(f"sel {dim}={value}: position out of range "
                                f"0..{da.sizes[dim] - 1}")
            da = da.isel({dim: k})
            continue
        coord = da[dim].values
        if coord.dtype.kind in "iuf":
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise CaseError(f"sel {dim}={value}: {dim} is numeric; give a number") from None
            da = da.sel({dim: v}, method="nearest")
        else:
            if value not in coord:
                raise CaseError(f"sel {dim}={value} is not a value of {dim}")
            da = da.sel({dim: value})
    return da


def _label(ds, dim: str) -> str:
    units = ds[dim].attrs.get("units", "") if dim in ds.coords else ""
    return f"{dim} [{units}]" if units else dim


def _select_status(ds, da):
    """The ``status`` of the points shown (None for a result without one)."""
    if "status" not in ds:
        return None
    st = ds["status"]
    for dim in st.dims:
        if dim not in da.dims:
            if dim not in da.coords:
                return None
            st = st.sel({dim: da[dim].values})
    return st


def _line_plot(ax, ds, da, x, other, status, var):
    xs = da[x].values if x in da.coords else np.arange(da.sizes[x])
    units = da.attrs.get("units", "")
    if other:
        d = other[0]
        for k in range(da.sizes[d]):
            line = da.isel({d: k})
            ax.plot(xs, line.transpose(x).values, ".-", lw=1, label=f"{d} {da[d].values[k]}"
                    if d in da.coords else f"{d} {k}")
        if da.sizes[d] <= 12:
            ax.legend(fontsize=7)
    else:
        ax.plot(xs, da.transpose(x).values, ".-", lw=1)
    if status is not None and status.ndim == 1 and x in status.dims:
        failed = np.asarray(status.transpose(x).values) != "ok"
        if failed.any():
            ax.plot(xs[failed], np.full(failed.sum(), ax.get_ylim()[0]), "rx", label="failed")
            ax.legend(fontsize=7)
    ax.set_xlabel(_label(ds, x))
    ax.set_ylabel(f"{var} [{units}]" if units else var)
    ax.grid(alpha=0.3)


def _image_plot(ax, ds, da, sdims, var):
    y, x = sdims
    units = da.attrs.get("units", "")
    z = da.transpose(y, x).values
    xs = da[x].values if x in da.coords else np.arange(da.sizes[x])
    ys = da[y].values if y in da.coords else np.arange(da.sizes[y])
    mesh = ax.pcolormesh(xs, ys, z, shading="nearest", cmap="viridis")
    finite = np.isfinite(z)
    if z.shape[0] >= 3 and z.shape[1] >= 3 and finite.all() and np.ptp(z) > 0:
        cs = ax.contour(xs, ys, z, levels=6, colors="k", linewidths=0.5)
        ax.clabel(cs, fontsize=6, fmt="%.4g")
    ax.figure.colorbar(mesh, ax=ax, label=f"{var} [{units}]" if units else var)
    ax.set_xlabel(_label(ds, x), fontsize=8)
    ax.set_ylabel(_label(ds, y), fontsize=8)
