"""``gearsim plot RESULT.nc``: re-plot a saved sweep result (lines for 1-D sweeps, images with
contours for 2-D ones)."""

from __future__ import annotations

import os

from gearsim.errors import CaseError


def add_parser(sub):
    """Register the subcommand on the ``gearsim`` argument parser."""
    p = sub.add_parser("plot", help="plot a saved sweep result (RESULT.nc)",
                       description="Plot a result written by a sweep ('gearsim study' ...): a "
                                   "line per mode over the sweep coordinate for a 1-D sweep, "
                                   "an image with contours (one panel per mode) for a 2-D one.")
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
    from gearsim.results.io import load_result, plot_result, plot_variables
    ds = load_result(args.result)
    if args.list:
        for v in plot_variables(ds):
            units = ds[v].attrs.get("units", "")
            print(f"{v} ({', '.join(ds[v].dims)}){' [' + units + ']' if units else ''}")
        return 0
    stem = os.path.splitext(args.result)[0]
    out = args.out or (f"{stem}.{args.var}.png" if args.var else f"{stem}.png")
    plot_result(ds, out, var=args.var, sel=parse_sel(args.sel))
    print(f"wrote {out}")
    return 0
