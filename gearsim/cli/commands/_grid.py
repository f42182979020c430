"""What the point-wise CLI sweeps share (``dte --speed A:B:N``, ``runup --torque A,B``): a
one-axis grid from an option with units, and a run through the sweep engine with the CLI's
executor options and Ctrl-C handling. (Not a subcommand: the leading underscore keeps it out of
the CLI's discovery.)"""

from __future__ import annotations

import os
import sys

import numpy as np

from gearsim.errors import CaseError
from gearsim.case.units import to_si


def add_engine_options(p, what: str) -> None:
    """``--executor/--workers/--scheduler`` for a point-wise sweep of ``what``."""
    p.add_argument("--executor", choices=("serial", "local", "dask"), default="local",
                   help=f"{what}: where the points run (default: local processes)")
    p.add_argument("--workers", type=int, default=None, help=f"{what}: local/dask workers")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help=f"{what}: Dask scheduler address, e.g. tcp://host:8786")


def axis_from_option(name: str, text: str, option: str, kind: str, default_unit: str,
                     si_unit: str, positive: bool = False):
    """``START:STOP:N[unit]`` or ``V1,V2,...[unit]`` as a one-axis :class:`Grid` in SI."""
    from gearsim.jobs.grid import Axis, Grid, parse_axis
    _, values, unit = parse_axis(f"{name}={text}", option)
    unit = unit or default_unit
    try:
        scale = to_si(f"1 {unit}", kind)
    except ValueError:
        raise CaseError(f"{option} = {text}: {unit!r} is not a {kind} unit "
                        f"(e.g. {default_unit})") from None
    if positive and np.any(np.asarray(values) <= 0):
        raise CaseError(f"{option} = {text}: values must be positive")
    return Grid((Axis(name, tuple(float(v) * scale for v in values), si_unit),))


def run_points(command: str, point, grid, args, case, text: str, out_name: str):
    """Run ``point`` over ``grid`` into ``args.out/out_name`` (``text``: the case TOML, stored
    and hashed for resume); ``None`` if interrupted (the points done are stored and ``--resume``
    continues)."""
    from gearsim.jobs import SweepInterrupted, run_sweep
    os.makedirs(args.out, exist_ok=True)
    out = os.path.join(args.out, out_name)
    try:
        return run_sweep(point, grid, out, executor=args.executor, workers=args.workers,
                         scheduler=args.scheduler, resume=args.resume,
                         overwrite=args.overwrite, case_text=text, desc=command,
                         attrs={"case_name": case.name})
    except SweepInterrupted as exc:
        print(f"gearsim {command}: {exc}", file=sys.stderr)
        return None


def counts(run) -> dict:
    return {"result": run.path, "computed": len(run.computed), "reused": run.reused,
            "failed": run.n_failed}
