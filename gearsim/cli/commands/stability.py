"""``gearsim stability CASE --speed A:B[:N]rpm [--vary PATH=A:B[:N]]``: parametric-resonance
stability chart of the LTV model (Floquet multipliers over speed x one parameter), unstable
regions labelled by their resonance condition.

A thin wrapper over ``gearsim.load(CASE).stability(speed, vary, ...)``: ``--vary NAME=RANGE``
becomes ``vary={NAME: RANGE}``, ``--speed`` text without a unit is read in rpm.
"""

from __future__ import annotations

import json
import os
import re
import sys

import numpy as np

from gearsim.cli.commands._grid import add_unrecorded_frame_terms, unrecorded_frame_terms
from gearsim.errors import CaseError

RPM = 2 * np.pi / 60.0
#: API argument name -> flag, for translating library messages.
FLAGS = {"speed": "--speed", "modes": "--modes", "samples": "--samples", "tol": "--tol",
         "damping": "--damping", "resume": "--resume", "retry_failed": "--retry-failed",
         "n_modes": "--modes", "orders": "--orders", "mac_min": "--mac-min",
         "method": "--method"}


def add_parser(sub):
    """Register the subcommand on the ``gearsim`` argument parser."""
    p = sub.add_parser(
        "stability", help="parametric-resonance stability chart (Floquet multipliers)",
        description="Stability of the time-varying (LTV) mesh model: at every speed and parameter "
                    "value the largest Floquet multiplier max|mu| of the homogeneous system "
                    "reduced to its first LTI modes. Unstable regions (max|mu| > 1 + tol) are "
                    "labelled by the nearest resonance condition of the LTI modes: primary "
                    "f_mesh = 2 f_i / k or sum combination (f_i + f_j) / k, k = 1..3. Points are "
                    "checkpointed (--resume) and run in parallel (--executor local). Python: "
                    "gearsim.load(CASE).stability(speed, vary, ...).")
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
    p.add_argument("--damping", default=None, metavar="ZETA",
                   help="modal damping ratio of every elastic mode, replacing the case's "
                        "[damping] modal_ratio (mesh damping unchanged)")
    p.add_argument("--modes", type=int, default=None, metavar="M",
                   help="Floquet on the first M elastic LTI modes (default: the modes below "
                        "2 x the highest mesh frequency, at most 30)")
    p.add_argument("--samples", type=int, default=32, metavar="N",
                   help="stiffness samples per mesh cycle (default 32)")
    p.add_argument("--tol", type=float, default=1e-6,
                   help="unstable when max|mu| > 1 + tol (default 1e-6)")
    p.add_argument("--method", default="magnus", choices=("magnus", "gauss"),
                   help="monodromy integrator: sixth-order Magnus (default) or Gauss-Legendre "
                        "(the method before; slower)")
    p.add_argument("--executor", default="local", choices=("serial", "local", "dask"),
                   help="where points run: serial (here), local processes (default), dask")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes or local Dask workers (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="Dask scheduler address (with --executor dask)")
    p.add_argument("--out", default=None, metavar="RESULT.nc",
                   help="result file (default <case name>.stability.nc here)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted chart at --out")
    add_unrecorded_frame_terms(p)
    p.add_argument("--retry-failed", action="store_true",
                   help="with --resume: compute failed points again")
    p.add_argument("--overwrite", action="store_true", help="replace an existing result")
    p.add_argument("--plot", nargs="?", const="", default=None, metavar="PNG",
                   help="write the chart (default <result>.png)")
    p.add_argument("--json", action="store_true",
                   help="print the chart's summary and regions (SI: speeds in rad/s) as JSON")
    p.set_defaults(func=run)


def speed_text(text: str) -> str:
    """``--speed`` text for the API: numbers without a unit are rpm."""
    if re.fullmatch(r"[\d.eE+\-:,\s]+", text):
        return f"{text} rpm"
    return text


def vary_dict(text: str | None):
    """``--vary NAME=RANGE`` as the API's ``vary={NAME: RANGE}`` (None when not given)."""
    if text is None:
        return None
    if "=" not in text:
        raise CaseError(f"--vary {text}: no '='; write PATH=START:STOP[:N][unit], e.g. "
                        f"mesh.stiffness_variation=0:0.5 or meshes[0].contact_ratio=1.2:1.8:7")
    name, spec = (s.strip() for s in text.split("=", 1))
    return {name: spec}


def flag_names(exc: CaseError) -> CaseError:
    """The library's message with argument names as the command's flags
    (``speed = '0:1000 rpm': ...`` -> ``--speed = '0:1000 rpm': ...``, the form
    :func:`gearsim.cli.translate` gives every command)."""
    out = []
    for line in exc.problems:
        line = re.sub(r"^vary\[('[^']*'|\"[^\"]*\")\]( =)?", "--vary", line)
        line = re.sub(r"^vary ", "--vary ", line)
        line = re.sub(r"\bunrecorded_frame_terms=(True|False)\b",
                      lambda k: "--unrecorded-frame-terms " + ("on" if k.group(1) == "True"
                                                               else "off"), line)
        for name, flag in FLAGS.items():
            if line.startswith(f"{name}: ") or line.startswith(f"{name} "):
                line = flag + line[len(name):]
                break
        out.append(line)
    return CaseError(out, exc.source)


def save_figure(draw, path: str) -> str:
    """Draw with ``draw(ax)`` on a new figure (no pyplot, no backend change) and write it."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(8.0, 4.8))
    draw(fig.add_subplot())
    fig.tight_layout()
    from gearsim.cli.commands._figure import write_figure
    write_figure(fig, path, dpi=100)
    return path


def run(args) -> int:
    """Run the subcommand; returns the exit status (CaseError for bad input)."""
    import gearsim
    from gearsim.analyses.stability import VARIATION
    from gearsim.jobs import SweepInterrupted

    model = gearsim.load(args.case)
    vary = vary_dict(args.vary)
    if vary and next(iter(vary)).endswith("torque"):
        print(f"gearsim stability: note: {next(iter(vary))} does not enter the homogeneous LTV "
              f"system (the load only forces it): the chart is constant along it",
              file=sys.stderr)
    out = args.out or f"{os.path.splitext(os.path.basename(args.case))[0]}.stability.nc"
    try:
        chart = model.stability(speed_text(args.speed), vary, damping=args.damping,
                                modes=args.modes, samples=args.samples, tol=float(args.tol),
                                executor=args.executor, workers=args.workers,
                                scheduler=args.scheduler, resume=args.resume,
                                overwrite=args.overwrite, retry_failed=args.retry_failed,
                                out=out, method=args.method,
                                unrecorded_frame_terms=unrecorded_frame_terms(args))
    except SweepInterrupted:  # main() says it in the command's words (--resume), status 130
        raise
    except CaseError as exc:
        raise flag_names(exc) from None
    plot = None
    if args.plot is not None:
        plot = save_figure(chart.plot_chart, args.plot or os.path.splitext(out)[0] + ".png")
    d = chart.summary()
    if args.json:
        if plot:
            d["plot"] = plot
        print(json.dumps(d, indent=1))
        return 0
    pu = f" {chart.parameter_unit}" if chart.parameter_unit else ""
    print(f"{d['case']}: {chart.path}, {d['n_speeds']} speeds "
          f"{d['speed_min_rad_s'] / RPM:g}..{d['speed_max_rad_s'] / RPM:g} rpm x "
          f"{len(d['parameter_values'])} values of {chart.parameter}; Floquet on modes "
          f"{d['modal_basis']['modes'][0]}..{d['modal_basis']['modes'][-1]} ({chart.computed} "
          f"points computed now, {chart.reused} from before; {d['n_failed']} failed)")
    if d["n_failed"]:
        ds = chart.dataset
        st = ds["status"].transpose(chart.parameter, "speed").values
        why = ds["reason"].transpose(chart.parameter, "speed").values
        for i, j in list(zip(*np.nonzero(st != "ok")))[:3]:
            print(f"  failed at {chart.parameter} = {chart.parameters[i]:g}, speed = "
                  f"{chart.speeds[j] / RPM:g} rpm: {why[i, j]}")
    if chart.parameter == VARIATION:
        print(f"  {VARIATION}: K(tau) = <K> + s (K(tau) - <K>), s = 1 is the case")
    if not chart.regions:
        print("  no unstable point (max|mu| <= 1 + tol everywhere)")
    for r in chart.regions:
        print(f"  region {r.id}: {r.speed_range[0] / RPM:g}..{r.speed_range[1] / RPM:g} rpm, "
              f"{chart.parameter} {r.parameter_range[0]:.4g}..{r.parameter_range[1]:.4g}{pu}, "
              f"max|mu| {r.max_multiplier:.4f}: {r.label}")
    if plot:
        print(f"  plot: {plot}")
    return 0
