"""Result files: sweep datasets saved as netCDF4/HDF5 (``.nc``), read back and re-plotted.

A result is an :class:`xarray.Dataset` (see :mod:`gearsim.jobs.dataset`) whose attributes
hold the case TOML text (``case_toml``), its SHA-256 (``case_hash``), the gearsim version, the
sweep definition (``sweep_definition``, JSON) and the sweep's own dimensions (``sweep_dims``,
JSON). Files are written with h5netcdf to a temporary name, fsync-ed and moved into place, so a
crash never leaves a half-written result under its name. netCDF has no complex type: a complex
output ``x`` is stored as ``x.real`` and ``x.imag`` and joined again on reading.
"""

from __future__ import annotations

import json
import os

import numpy as np

from gearsim.errors import CaseError

ENGINE = "h5netcdf"
_PART_ATTR = "gearsim_complex_part"


def save_result(ds, path: str) -> str:
    """Write ``ds`` to ``path`` atomically (netCDF4/HDF5 through h5netcdf); returns the path."""
    from gearsim.jobs.store import _fsync, _fsync_dir
    out = ds.copy()
    for name in list(out.data_vars):
        da = out[name]
        if np.iscomplexobj(da.values):
            out = out.drop_vars(name)
            for part, values in (("real", da.real), ("imag", da.imag)):
                out[f"{name}.{part}"] = values.assign_attrs({**da.attrs, _PART_ATTR: part})
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    tmp = os.path.join(folder, f".{os.path.basename(path)}.{os.getpid()}.tmp")
    try:
        out.to_netcdf(tmp, engine=ENGINE)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            _fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    _fsync_dir(folder)
    return path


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
    if "sweep_dims" not in ds.attrs:
        raise CaseError(f"result file {path} is not a gearsim sweep result (no sweep_dims "
                        f"attribute)")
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


def plot_variables(ds) -> list:
    """Names of the plottable (numeric) variables."""
    return [v for v in ds.data_vars if v not in ("status", "reason")]


def _select(da, sel: dict, path: str):
    for dim, value in sel.items():
        if dim not in da.dims:
            raise CaseError(f"--sel {dim}={value}: {da.name} has no dimension {dim}; its "
                            f"dimensions: {', '.join(da.dims)}")
        coord = da[dim].values
        if coord.dtype.kind in "iuf":
            try:
                v = float(value)
            except ValueError:
                raise CaseError(f"--sel {dim}={value}: {dim} is numeric; give a number") from None
            da = da.sel({dim: v}, method="nearest")
        else:
            if value not in coord:
                raise CaseError(f"--sel {dim}={value} is not a value of {dim}")
            da = da.sel({dim: value})
    return da


def _label(ds, dim: str) -> str:
    units = ds[dim].attrs.get("units", "") if dim in ds.coords else ""
    return f"{dim} [{units}]" if units else dim


def plot_result(ds, path: str, var: str | None = None, sel: dict | None = None,
                max_panels: int = 16) -> str:
    """Plot a result: lines over the sweep coordinate (1-D sweeps) or images with contours
    (2-D sweeps); one line or panel per value of the output's own dimension (``mode``...).

    Parameters
    ----------
    ds : xarray.Dataset
        A result (:func:`load_result`).
    path : str
        PNG to write.
    var : str, optional
        Variable to plot (default: the first numeric one).
    sel : dict, optional
        ``{dim: value}`` to fix dimensions (nearest value for numeric coordinates).

    Returns
    -------
    str
        ``path``.

    Raises
    ------
    CaseError
        For an unknown variable or dimension, or a selection that leaves too many dimensions.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = plot_variables(ds)
    if not names:
        raise CaseError("the result has no numeric variable to plot (every point failed?)")
    var = var or names[0]
    if var not in names:
        raise CaseError(f"--var {var} is not a variable of the result; variables: "
                        f"{', '.join(names)}")
    da = _select(ds[var], dict(sel or {}), path)
    if np.iscomplexobj(da.values):
        da = abs(da).rename(f"|{var}|")
    status = _select_status(ds, da)
    sdims = [d for d in result_sweep_dims(ds) if d in da.dims]
    other = [d for d in da.dims if d not in sdims]
    if len(sdims) not in (1, 2):
        raise CaseError(f"{var} has {len(sdims)} sweep dimensions left ({', '.join(sdims) or 'none'}); "
                        f"plots show 1 or 2: fix the others with --sel DIM=VALUE")
    if len(other) > 1:
        raise CaseError(f"{var} has dimensions {', '.join(other)} besides the sweep; fix all "
                        f"but one with --sel DIM=VALUE")
    title = f"{ds.attrs.get('case_name', '')} {var}".strip()
    if len(sdims) == 1:
        fig = _line_plot(plt, ds, da, sdims[0], other, status, var)
    else:
        fig = _image_plot(plt, ds, da, sdims, other, var, max_panels)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _select_status(ds, da):
    st = ds["status"]
    for dim in st.dims:
        if dim not in da.dims and dim in da.coords:
            st = st.sel({dim: da[dim].values})
    return st


def _line_plot(plt, ds, da, x, other, status, var):
    fig, ax = plt.subplots(figsize=(7, 4.5))
    xs = da[x].values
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
    failed = np.asarray(status.transpose(x).values) != "ok" if status.ndim == 1 else None
    if failed is not None and failed.any():
        ax.plot(xs[failed], np.full(failed.sum(), ax.get_ylim()[0]), "rx", label="failed")
        ax.legend(fontsize=7)
    ax.set_xlabel(_label(ds, x))
    ax.set_ylabel(f"{var} [{units}]" if units else var)
    ax.grid(alpha=0.3)
    return fig


def _image_plot(plt, ds, da, sdims, other, var, max_panels):
    y, x = sdims
    panels = [(None, da)] if not other else [
        (k, da.isel({other[0]: k})) for k in range(da.sizes[other[0]])]
    if len(panels) > max_panels:
        raise CaseError(f"{var} has {len(panels)} values of {other[0]}; plot at most "
                        f"{max_panels} panels: pick one with --sel {other[0]}=VALUE")
    cols = min(4, len(panels))
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols + 0.6, 3.2 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.set_axis_off()
    units = da.attrs.get("units", "")
    for ax, (k, field) in zip(axes.ravel(), panels):
        ax.set_axis_on()
        z = field.transpose(y, x).values
        xs, ys = field[x].values, field[y].values
        mesh = ax.pcolormesh(xs, ys, z, shading="nearest", cmap="viridis")
        finite = np.isfinite(z)
        if z.shape[0] >= 3 and z.shape[1] >= 3 and finite.all() and np.ptp(z) > 0:
            cs = ax.contour(xs, ys, z, levels=6, colors="k", linewidths=0.5)
            ax.clabel(cs, fontsize=6, fmt="%.4g")
        fig.colorbar(mesh, ax=ax, label=f"{var} [{units}]" if units else var)
        ax.set_xlabel(_label(ds, x), fontsize=8)
        ax.set_ylabel(_label(ds, y), fontsize=8)
        if k is not None:
            d = other[0]
            val = field[d].values if d in field.coords else k
            ax.set_title(f"{d} {val}", fontsize=8)
    return fig
