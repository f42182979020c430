"""``gearsim frf CASE --from GEAR:R,THETA --to GEAR:R,THETA``: driving/cross-point FRF."""

from __future__ import annotations

import json
import os

import numpy as np

import gearsim
from gearsim.cli.commands._figure import save, use_agg
from gearsim.cli.commands.modal import parse_range
from gearsim.errors import CaseError


def add_parser(sub):
    p = sub.add_parser("frf", help="driving- and cross-point FRF between gear points (eqs. 46-47)",
                       description="Compliance and accelerance between two points (r, theta[, z]) "
                                   "on the gears, by modal superposition or a direct solve; writes "
                                   "a CSV and a log-scale plot. Bare numbers are mm and degrees.")
    p.add_argument("case")
    p.add_argument("--from", dest="load", required=True, metavar="GEAR:R,THETA[,Z][:DIR]",
                   help="where the unit force acts (DIR: z transverse (default), r, t, x, y)")
    p.add_argument("--to", dest="response", required=True, metavar="GEAR:R,THETA[,Z][:DIR]",
                   help="where the response is taken")
    p.add_argument("--range", default="10:5000", metavar="F0:F1",
                   help="frequency range in Hz (default 10:5000)")
    p.add_argument("--points", type=int, default=2000, help="number of frequencies (default 2000)")
    p.add_argument("--damping", type=float, default=None,
                   help="modal damping ratio on every elastic mode; replaces the case's "
                        "[damping] modal_ratio (default: the case's; needed when the case has "
                        "no damping at all)")
    p.add_argument("--method", choices=("auto", "modal", "direct"), default="auto",
                   help="modal superposition, direct solve, or auto (default: modal unless "
                        "the case's mesh damping acts)")
    p.add_argument("--rigid", action="store_true", help="treat every gear body as rigid")
    p.add_argument("--measured", metavar="CSV", help="overlay a measured FRF (frequency_hz, magnitude)")
    p.add_argument("--out", default="frf", metavar="DIR", help="output folder (default ./frf)")
    p.add_argument("--orientation", metavar="A:B:STEP",
                   help="FRFs at several mesh positions theta* (e.g. 0:60:20deg), overlaid (§9)")
    p.add_argument("--json", action="store_true", help="print peak frequencies and file names as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from gearsim.analyses.frf import read_measured
    use_agg()
    if args.points < 2:
        raise CaseError(f"--points = {args.points} must be at least 2")
    model = gearsim.load(args.case)
    if args.rigid:
        model = model.rigid()
    measured = read_measured(args.measured) if args.measured else None
    orientation = parse_range(args.orientation) if args.orientation else None
    try:
        result = model.frf(args.response, args.load, _frequency(args.range), damping=args.damping,
                           method=args.method, orientation=orientation, points=args.points)
    except CaseError as exc:
        raise CaseError([_flags(p) for p in exc.problems], exc.source) from None
    os.makedirs(args.out, exist_ok=True)
    stem = "frf" if orientation is None else "frf_orientation"
    csv_path = os.path.join(args.out, f"{stem}.csv")
    png_path = os.path.join(args.out, f"{stem}.png")
    result.to_csv(csv_path)
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4))
    result.plot_magnitude(ax, measured=measured)
    fig.tight_layout()
    save(fig, png_path)
    info = {"csv": csv_path, "plot": png_path, "peaks_hz": result.peaks_hz(),
            "damping_ratio": result.damping_ratio, "method": result.method,
            "mesh_damping": result.mesh_damping}
    if orientation is not None:
        info["orientation_deg"] = np.degrees(orientation).tolist()
    if args.json:
        print(json.dumps(info, indent=1))
    elif orientation is None:
        peaks = info["peaks_hz"]
        print(f"FRF {result.describe()}: {len(peaks)} peaks "
              f"({', '.join(f'{p:.0f}' for p in peaks[:12])} Hz); wrote {csv_path}, {png_path}")
    else:
        print(f"FRF at {len(orientation)} mesh positions; wrote {csv_path}, {png_path}")
    return 0


def _frequency(text: str) -> str:
    """``F0:F1`` (Hz; a unit may follow) as the API's range text."""
    body = text.strip()
    if body.lower().endswith("hz"):
        body = body[:-2].strip()
    parts = body.split(":")
    if len(parts) != 2:
        raise CaseError(f"--range = {text} must be F0:F1 in Hz, e.g. 10:5000")
    try:
        a, b = (float(x) for x in parts)
    except ValueError:
        raise CaseError(f"--range = {text} must be F0:F1 in Hz, e.g. 10:5000") from None
    if not 0 < a < b:
        raise CaseError(f"--range = {text} needs 0 < F0 < F1")
    return f"{body} Hz"


def _flags(problem: str) -> str:
    """The API's argument names in a message as this command's options."""
    for name, flag in (("damping=", "--damping "), ("response = ", "--to "),
                       ("load = ", "--from "), ("method = ", "--method "),
                       ("include_mesh_damping = False", "a case without mesh damping")):
        problem = problem.replace(name, flag)
    return problem
