"""``gearsim frf CASE --from GEAR:R,THETA --to GEAR:R,THETA``: driving/cross-point FRF."""

from __future__ import annotations

import json
import os

import numpy as np

from gearsim.case.loader import load_case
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
                   help="modal damping ratio (default: the case's, else 0.02)")
    p.add_argument("--method", choices=("modal", "direct"), default="modal")
    p.add_argument("--rigid", action="store_true", help="treat every gear body as rigid")
    p.add_argument("--measured", metavar="CSV", help="overlay a measured FRF (frequency_hz, magnitude)")
    p.add_argument("--out", default="frf", metavar="DIR", help="output folder (default ./frf)")
    p.add_argument("--orientation", metavar="A:B:STEP",
                   help="FRFs at several mesh positions theta* (e.g. 0:60:20deg), overlaid (§9)")
    p.add_argument("--json", action="store_true", help="print peak frequencies and file names as JSON")
    p.set_defaults(func=run)


def _range(text):
    try:
        a, b = (float(x.lower().replace("hz", "")) for x in text.split(":"))
    except ValueError:
        raise CaseError(f"--range = {text} must be F0:F1 in Hz, e.g. 10:5000") from None
    if not 0 < a < b:
        raise CaseError(f"--range = {text} needs 0 < F0 < F1")
    return a, b


def run(args) -> int:
    from gearsim.analyses.frf import parse_point, read_measured, run_frf
    from gearsim.assembly.lti import build_lti_model
    case = load_case(args.case)
    if args.rigid:
        from gearsim.case.spec import with_rigid_bodies
        case = with_rigid_bodies(case)
    f0, f1 = _range(args.range)
    if args.points < 2:
        raise CaseError(f"--points = {args.points} must be at least 2")
    zeta = args.damping if args.damping is not None else (case.modal_damping_ratio or 0.02)
    if not 0 < zeta < 1:
        raise CaseError(f"--damping = {zeta} must lie between 0 and 1")
    load = parse_point(args.load, case, "--from")
    response = parse_point(args.response, case, "--to")
    measured = read_measured(args.measured) if args.measured else None
    model = build_lti_model(case)
    freqs = np.linspace(f0, f1, args.points)
    os.makedirs(args.out, exist_ok=True)
    if args.orientation:
        return _run_orientations(args, model, response, load, freqs, zeta, measured)
    result = run_frf(model, response, load, freqs, zeta, args.method)
    csv_path = os.path.join(args.out, "frf.csv")
    png_path = os.path.join(args.out, "frf.png")
    result.to_csv(csv_path)
    result.plot(png_path, measured)
    peaks = _peaks(freqs, np.abs(result.accelerance))
    info = {"csv": csv_path, "plot": png_path, "peaks_hz": peaks, "damping_ratio": zeta,
            "method": args.method}
    if args.json:
        print(json.dumps(info, indent=1))
    else:
        print(f"FRF {response.describe()} / {load.describe()}: {len(peaks)} peaks "
              f"({', '.join(f'{p:.0f}' for p in peaks[:12])} Hz); wrote {csv_path}, {png_path}")
    return 0


def _peaks(freqs, mag):
    return [float(freqs[k]) for k in range(1, len(mag) - 1)
            if mag[k] > mag[k - 1] and mag[k] >= mag[k + 1]]


def _run_orientations(args, model, response, load, freqs, zeta, measured) -> int:
    """FRFs at each theta* (bodies turned with their speed ratios), one CSV and one plot."""
    import csv

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gearsim.cli.commands.modal import parse_range
    from gearsim.analyses.frf import run_frf
    from gearsim.elements.layout import speed_ratios
    angles = parse_range(args.orientation)
    ratios = speed_ratios(model.case)
    curves = [run_frf(model.with_orientation(ratios * th), response, load, freqs, zeta,
                      args.method) for th in angles]
    csv_path = os.path.join(args.out, "frf_orientation.csv")
    png_path = os.path.join(args.out, "frf_orientation.png")
    with open(csv_path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["frequency_hz"] + [f"accelerance_abs_theta_{np.degrees(t):g}deg" for t in angles])
        for k, f in enumerate(freqs):
            w.writerow([f"{f:.6g}"] + [f"{abs(c.accelerance[k]):.9e}" for c in curves])
    fig, ax = plt.subplots(figsize=(7, 4))
    for th, c in zip(angles, curves):
        ax.semilogy(freqs, np.abs(c.accelerance), lw=1, label=f"θ* = {np.degrees(th):g}°")
    if measured is not None:
        ax.semilogy(measured[0], measured[1], "k--", label="measured")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("accelerance |A| [(m/s²)/N]")
    ax.set_title(f"{response.describe()} / {load.describe()} at mesh positions θ*", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png_path, dpi=120)
    plt.close(fig)
    info = {"csv": csv_path, "plot": png_path, "orientation_deg": np.degrees(angles).tolist(),
            "peaks_hz": [_peaks(freqs, np.abs(c.accelerance)) for c in curves]}
    if args.json:
        print(json.dumps(info, indent=1))
    else:
        print(f"FRF at {len(angles)} mesh positions; wrote {csv_path}, {png_path}")
    return 0
