"""``gearsim stability CASE --speed A:B[:N]rpm [--vary PATH=A:B[:N]]``: parametric-resonance
stability chart of the LTV model (Floquet multipliers over speed x one parameter), unstable
regions labelled by their resonance condition."""

from __future__ import annotations

import json
import os
import sys

import numpy as np

from gearsim.errors import CaseError


def add_parser(sub):
    """Register the subcommand on the ``gearsim`` argument parser."""
    p = sub.add_parser(
        "stability", help="parametric-resonance stability chart (Floquet multipliers)",
        description="Stability of the time-varying (LTV) mesh model: at every speed and parameter "
                    "value the largest Floquet multiplier max|mu| of the homogeneous system "
                    "reduced to its first LTI modes. Unstable regions (max|mu| > 1 + tol) are "
                    "labelled by the nearest resonance condition of the LTI modes: primary "
                    "f_mesh = 2 f_i / k or sum combination (f_i + f_j) / k, k = 1..3. Points are "
                    "checkpointed (--resume) and run in parallel (--executor local).")
    p.add_argument("case", help="path to a TOML case with a time-varying mesh (teeth and "
                                "contact_ratio on a line mesh, or an involute mesh)")
    p.add_argument("--speed", required=True, metavar="A:B[:N][unit]",
                   help="input speeds, e.g. 1000:10000rpm (N = 61 by default; V1,V2,... lists "
                        "them; unit rpm by default, or rad/s)")
    p.add_argument("--vary", default=None, metavar="PATH=A:B[:N][unit]",
                   help="the second axis (N = 11 by default). mesh.stiffness_variation=0:0.5 "
                        "scales the fluctuating part of the mesh stiffness relative to the "
                        "case's own: K(tau) = <K> + s (K(tau) - <K>), s = 1 is the case, 0 the "
                        "LTI model. Or a case field: meshes[0].contact_ratio=1.2:1.8:7, "
                        "meshes[0].damping_ratio=0:0.1, damping.modal_ratio=0:0.05, "
                        "shafts[0].lateral_stiffness=1e8:1e9N/m, operating.torque=... "
                        "(torque does not enter the linear homogeneous system: the chart is "
                        "constant along it). Default: the case as it is (s = 1).")
    p.add_argument("--modes", type=int, default=None, metavar="M",
                   help="Floquet on the first M elastic LTI modes (default: the modes below "
                        "2 x the highest mesh frequency, at most 30)")
    p.add_argument("--samples", type=int, default=32, metavar="N",
                   help="stiffness samples per mesh cycle (default 32)")
    p.add_argument("--tol", type=float, default=1e-6,
                   help="unstable when max|mu| > 1 + tol (default 1e-6)")
    p.add_argument("--executor", default="local", choices=("serial", "local", "dask"),
                   help="where points run: serial (here), local processes (default), dask")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes or local Dask workers (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="Dask scheduler address (with --executor dask)")
    p.add_argument("--out", default=None, metavar="RESULT.nc",
                   help="result file (default <case name>.stability.nc here)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted chart at --out")
    p.add_argument("--retry-failed", action="store_true",
                   help="with --resume: compute failed points again")
    p.add_argument("--overwrite", action="store_true", help="replace an existing result")
    p.add_argument("--keep-parts", action="store_true", help="keep RESULT.nc.parts/")
    p.add_argument("--plot", nargs="?", const="", default=None, metavar="PNG",
                   help="write the chart (default <result>.png)")
    p.add_argument("--json", action="store_true",
                   help="print the regions (speed range, parameter range, label) as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    """Run the subcommand; returns the exit status (CaseError for bad input)."""
    from gearsim.case.loader import load_case
    from gearsim.analyses.stability import VARIATION, parameter_axis, speed_axis, stability_chart
    from gearsim.jobs import SweepInterrupted

    if args.modes is not None and args.modes < 1:
        raise CaseError(f"--modes {args.modes}: must be at least 1")
    if not 8 <= args.samples <= 4096:
        raise CaseError(f"--samples {args.samples}: must be between 8 and 4096")
    if not (args.tol > 0 and args.tol < 1):
        raise CaseError(f"--tol {args.tol}: must be in (0, 1), e.g. 1e-6")
    if args.retry_failed and not args.resume:
        raise CaseError("--retry-failed applies with --resume only")
    case = load_case(args.case)
    speed = speed_axis(args.speed)
    param, fld = parameter_axis(case.raw, args.vary)
    if fld is not None and fld.path.endswith("torque"):
        print(f"gearsim stability: note: {fld.path} does not enter the homogeneous LTV system "
              f"(the load only forces it): the chart is constant along it", file=sys.stderr)
    out = args.out or f"{os.path.splitext(os.path.basename(args.case))[0]}.stability.nc"
    try:
        chart = stability_chart(args.case, speed, param, fld, out=out, n_modes=args.modes,
                                samples=args.samples, tol=float(args.tol),
                                executor=args.executor, workers=args.workers,
                                scheduler=args.scheduler, resume=args.resume,
                                overwrite=args.overwrite, retry_failed=args.retry_failed,
                                keep_parts=args.keep_parts)
    except SweepInterrupted as exc:
        print(f"gearsim stability: {exc}", file=sys.stderr)
        return 130
    plot = None
    if args.plot is not None:
        plot = chart.plot(args.plot or os.path.splitext(out)[0] + ".png")
    if args.json:
        d = chart.to_dict()
        if plot:
            d["plot"] = plot
        print(json.dumps(d, indent=1))
        return 0
    d = chart.to_dict()
    pu = f" {chart.parameter_unit}" if chart.parameter_unit else ""
    print(f"{d['case']}: {chart.path}, {d['n_speeds']} speeds {d['speed_range'][0]:g}.."
          f"{d['speed_range'][1]:g} {chart.speed_unit} x {len(d['parameter_values'])} values of "
          f"{chart.parameter}; Floquet on modes {d['modal_basis']['modes'][0]}.."
          f"{d['modal_basis']['modes'][-1]} ({chart.computed} points computed now, "
          f"{chart.reused} from before; {d['n_failed']} failed)")
    if d["n_failed"]:
        ds = chart.dataset
        st = ds["status"].transpose(chart.parameter, "speed").values
        why = ds["reason"].transpose(chart.parameter, "speed").values
        for i, j in list(zip(*np.nonzero(st != "ok")))[:3]:
            print(f"  failed at {chart.parameter} = {chart.parameters[i]:g}, speed = "
                  f"{chart.speeds[j]:g} {chart.speed_unit}: {why[i, j]}")
    if chart.parameter == VARIATION:
        print(f"  {VARIATION}: K(tau) = <K> + s (K(tau) - <K>), s = 1 is the case")
    if not chart.regions:
        print("  no unstable point (max|mu| <= 1 + tol everywhere)")
    for r in chart.regions:
        print(f"  region {r.id}: {r.speed_range[0]:g}..{r.speed_range[1]:g} {chart.speed_unit}, "
              f"{chart.parameter} {r.parameter_range[0]:.4g}..{r.parameter_range[1]:.4g}{pu}, "
              f"max|mu| {r.max_multiplier:.4f}: {r.label}")
    if plot:
        print(f"  plot: {plot}")
    return 0
