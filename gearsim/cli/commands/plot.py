"""``gearsim plot RESULT.nc``: re-plot a saved result (lines for 1-D sweeps, images with
contours for 2-D ones, one panel per value of a further dimension such as ``mode``).

The API route: ``gearsim.open_result(path).plot(var=..., sel=..., ax=ax)``
(:func:`gearsim.results.io.plot_dataset` on its dataset); this command lays out the panels and
writes the picture.
"""

from __future__ import annotations

import os

from gearsim.errors import CaseError

#: Most panels one picture may hold (a 2-D sweep with one panel per mode).
MAX_PANELS = 16


def add_parser(sub):
    """Register the subcommand on the ``gearsim`` argument parser."""
    p = sub.add_parser("plot", help="plot a saved result (RESULT.nc)",
                       description="Plot a result written by a sweep ('gearsim study' ...) or by "
                                   "Result.save: a line per mode over the sweep coordinate for "
                                   "a 1-D sweep, an image with contours (one panel per mode) "
                                   "for a 2-D one.")
    p.add_argument("result", help="a result file (.nc)")
    p.add_argument("--var", default=None, help="variable to plot (default: the first one)")
    p.add_argument("--sel", action="append", default=[], metavar="DIM=VALUE",
                   help="fix a dimension, e.g. --sel mode=3 (nearest value for numbers)")
    p.add_argument("--out", default=None, metavar="PNG",
                   help="picture to write (default: RESULT with .png, or RESULT.VAR.png)")
    p.add_argument("--list", action="store_true", help="list the variables and dimensions")
    p.set_defaults(func=run)


def parse_sel(items) -> dict:
    """``["mode=3", ...]`` -> ``{"mode": "3"}``."""
    out = {}
    for item in items:
        if "=" not in item:
            raise CaseError(f"--sel {item} must be DIM=VALUE, e.g. mode=3")
        k, v = (s.strip() for s in item.split("=", 1))
        if not k or not v:
            raise CaseError(f"--sel {item} must be DIM=VALUE, e.g. mode=3")
        out[k] = v
    return out


def run(args) -> int:
    """Run the subcommand; returns the exit status (CaseError for bad input)."""
    import gearsim
    from gearsim.results.io import plotted_dims, plottable_variables

    ds = gearsim.open_result(args.result).to_dataset()
    names = plottable_variables(ds)
    if args.list:
        for v in names:
            units = ds[v].attrs.get("units", "")
            print(f"{v} ({', '.join(ds[v].dims)}){' [' + units + ']' if units else ''}")
        return 0
    if args.var is not None and args.var not in names:
        raise CaseError(f"--var {args.var} is not a variable of the result; variables: "
                        f"{', '.join(names)}")
    sel = parse_sel(args.sel)
    try:
        var, sweep, other = plotted_dims(ds, args.var, sel)
    except CaseError as exc:
        raise CaseError(str(exc).replace("sel={DIM: VALUE}", "--sel DIM=VALUE")) from None
    panels = [{}]
    if len(sweep) == 2 and other:
        d = other[0]
        n = ds.sizes[d]
        if n > MAX_PANELS:
            raise CaseError(f"{var} has {n} values of {d}; plot at most {MAX_PANELS} panels: "
                            f"pick one with --sel {d}=VALUE")
        panels = [{d: (ds[d].values[k] if d in ds.coords else k)} for k in range(n)]
    stem = os.path.splitext(args.result)[0]
    out = args.out or (f"{stem}.{args.var}.png" if args.var else f"{stem}.png")
    save_panels(ds, var, sel, panels, out)
    print(f"wrote {out}")
    return 0


def save_panels(ds, var: str, sel: dict, panels: list, path: str) -> str:
    """Draw ``var`` once per panel selection (each added to ``sel``) and write ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gearsim.results.io import plot_dataset

    if len(panels) == 1:
        fig, axes = plt.subplots(figsize=(7, 4.5), squeeze=False)
    else:
        cols = min(4, len(panels))
        rows = -(-len(panels) // cols)
        fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols + 0.6, 3.2 * rows),
                                 squeeze=False)
    for ax in axes.ravel()[len(panels):]:
        ax.set_axis_off()
    for ax, extra in zip(axes.ravel(), panels):
        plot_dataset(ds, var=var, sel={**sel, **extra}, ax=ax)
        if extra:
            (d, v), = extra.items()
            ax.set_title(f"{d} {v}", fontsize=8)
    if len(panels) > 1:
        fig.suptitle(f"{ds.attrs.get('case_name', '')} {var}".strip(), fontsize=10)
    fig.tight_layout()
    from gearsim.cli.commands._figure import write_figure
    write_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
