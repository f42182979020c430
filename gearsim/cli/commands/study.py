"""``gearsim study CASE --vary PATH=START:STOP:N[unit]``: LTI natural frequencies over one or
two case fields, run by the sweep engine (checkpointed, resumable, serial / local / Dask)."""

from __future__ import annotations

import os
import sys

import numpy as np

from gearsim.errors import CaseError

MAX_VARY = 2


def add_parser(sub):
    """Register the subcommand on the ``gearsim`` argument parser."""
    p = sub.add_parser(
        "study", help="natural frequencies over one or two case fields (a design study)",
        description="Natural frequencies of the LTI model (eq. 45) over a grid of one or two "
                    "case fields. Each point edits the case at the field paths, validates it "
                    "and builds the model; results go to a netCDF file (re-plot it with "
                    "'gearsim plot'), each point checkpointed as it finishes so that an "
                    "interrupted study continues with --resume.")
    p.add_argument("case", help="path to a TOML case file")
    p.add_argument("--vary", action="append", default=[], metavar="PATH=START:STOP:N[unit]",
                   help="a field and its values, e.g. meshes[0].stiffness_per_length="
                        "0.5:2.0:16GN/m^2 or shafts[0].diameter=15:25:11mm (N values, ends "
                        "included; V1,V2,... lists values). The unit defaults to the one in the "
                        "case. Give once or twice.")
    p.add_argument("--modes", type=int, default=10, metavar="N",
                   help="frequencies kept per point (default 10)")
    p.add_argument("--rigid", action="store_true", help="treat every gear body as rigid")
    p.add_argument("--executor", default="local", choices=("serial", "local", "dask"),
                   help="where points run: serial (here), local processes (default), dask")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes or local Dask workers (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="Dask scheduler address, e.g. tcp://host:8786 (with --executor dask)")
    p.add_argument("--out", default=None, metavar="RESULT.nc",
                   help="result file (default: <case name>.study.nc here)")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted study stored at --out")
    p.add_argument("--retry-failed", action="store_true",
                   help="with --resume: compute the points that failed again")
    p.add_argument("--overwrite", action="store_true", help="replace an existing result")
    p.add_argument("--keep-parts", action="store_true",
                   help="keep the per-point checkpoint folder RESULT.nc.parts/")
    p.set_defaults(func=run)


def run(args) -> int:
    """Run the subcommand; returns the exit status (CaseError for bad input)."""
    from gearsim.case.loader import load_case
    from gearsim.jobs import SweepInterrupted, run_sweep
    from gearsim.analyses.study import ModalStudyPoint, study_grid

    if not 1 <= len(args.vary) <= MAX_VARY:
        raise CaseError(f"--vary is given {len(args.vary)} times; give it once or twice "
                        f"(PATH=START:STOP:N[unit])")
    if args.modes < 1:
        raise CaseError(f"--modes {args.modes} must be at least 1")
    if args.retry_failed and not args.resume:
        raise CaseError("--retry-failed applies with --resume only")
    case = load_case(args.case)
    with open(args.case, "rb") as fh:
        text = fh.read().decode("utf-8")
    grid, fields = study_grid(case.raw, args.vary)
    point_fn = ModalStudyPoint(text, os.path.abspath(args.case), fields, args.modes, args.rigid)
    _check_corners(point_fn, grid)
    out = args.out or f"{os.path.splitext(os.path.basename(args.case))[0]}.study.nc"
    try:
        result = run_sweep(point_fn, grid, out, executor=args.executor, workers=args.workers,
                           scheduler=args.scheduler, resume=args.resume,
                           overwrite=args.overwrite, retry_failed=args.retry_failed,
                           case_text=text, keep_parts=args.keep_parts, desc="study",
                           attrs={"case_name": case.name,
                                  "case_source": os.path.abspath(args.case),
                                  "study": "LTI natural frequencies (gearsim study)"})
    except SweepInterrupted as exc:
        print(f"gearsim study: {exc}", file=sys.stderr)
        return 130
    _report(result, grid)
    return 0


def _check_corners(point_fn, grid) -> None:
    """Validate the case at the grid's corners here, so bad values fail before the sweep."""
    import itertools
    for idx in itertools.product(*[(0, len(a.values) - 1) for a in grid.axes]):
        point = {a.name: a.values[i] for a, i in zip(grid.axes, idx)}
        try:
            point_fn.case_for(point)
        except CaseError as exc:
            where = ", ".join(f"{k} = {v:g}{(' ' + a.unit) if a.unit else ''}"
                              for (k, v), a in zip(point.items(), grid.axes))
            raise CaseError([f"at {where}: {p}" for p in exc.problems]) from None


def _report(result, grid) -> None:
    ds = result.dataset
    n = len(grid)
    failed = int((ds["status"].values != "ok").sum())
    print(f"{result.path}: {n} points ({failed} failed; {len(result.computed)} computed now, "
          f"{result.reused} from before) over {grid.describe()}")
    if failed:
        status = ds["status"].values.reshape(-1)
        reason = ds["reason"].values.reshape(-1)
        for i in np.flatnonzero(status != "ok")[:5]:
            point = grid.point(int(i))
            where = ", ".join(f"{k} = {v:g}" for k, v in point.items())
            print(f"  failed at {where}: {reason[i]}")
        if failed > 5:
            print(f"  ... and {failed - 5} more (see the 'reason' variable)")
    if len(grid.axes) == 1 and "frequency_hz" in ds:
        a = grid.axes[0]
        f = ds["frequency_hz"].values
        k = min(f.shape[1], 8)
        head = f"{a.name + (' [' + a.unit + ']' if a.unit else ''):>30} " + " ".join(
            f"{'f' + str(j + 1):>9}" for j in range(k))
        print(head)
        for v, row in zip(a.values, f):
            print(f"{v:>30.6g} " + " ".join(f"{x:9.2f}" for x in row[:k]))
    print(f"plot it: gearsim plot {result.path} --var frequency_hz")
