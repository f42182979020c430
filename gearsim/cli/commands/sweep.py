"""``gearsim sweep CASE --from 1000rpm --to 10000rpm``: steady-state DTE against speed by
harmonic balance (LTV: one solve per speed; NLTV: continuation through folds), with Floquet
stability, a harmonic check per point, netCDF/CSV/JSON results, a plot, interrupt and resume."""

from __future__ import annotations

import json
import math
import os
import sys

from gearsim.errors import CaseError


def add_parser(sub):
    """Register the subcommand on the ``gearsim`` argument parser."""
    p = sub.add_parser(
        "sweep", help="steady-state DTE against speed by harmonic balance (LTV or NLTV)",
        description="Steady-state dynamic transmission error against input speed. LTV (the "
                    "paper's linear periodic model): one harmonic-balance solve per speed of a "
                    "uniform grid, with the Floquet multipliers of the homogeneous system "
                    "(Hill's method or the monodromy matrix) and a harmonic-count check at every "
                    "point. --nonlinear (contact loss and backlash on mesh cells): pseudo-"
                    "arclength continuation in speed, folds passed and located, Hill stability. "
                    "The rigid drive-line rotation is removed (the mean speed is imposed). "
                    "Results: netCDF (--out), CSV, JSON summary, a plot. Ctrl-C keeps the points "
                    "so far; --resume continues.")
    p.add_argument("case", help="path to a TOML case file")
    p.add_argument("--from", dest="speed_from", required=True, metavar="SPEED",
                   help="first speed of the input gear, e.g. 1000rpm")
    p.add_argument("--to", dest="speed_to", required=True, metavar="SPEED",
                   help="last speed, e.g. 10000rpm")
    p.add_argument("--points", type=int, default=200, metavar="N",
                   help="LTV: speeds on a uniform grid, ends included (default 200); --nonlinear: "
                        "the largest speed step is the range / (N - 1)")
    p.add_argument("--harmonics", type=int, default=None, metavar="H",
                   help="harmonics of the base (mesh) frequency (default 20, --nonlinear 15)")
    d = p.add_mutually_exclusive_group()
    d.add_argument("--up", dest="direction", action="store_const", const="up",
                   help="traverse the range upward (default: from --from towards --to)")
    d.add_argument("--down", dest="direction", action="store_const", const="down",
                   help="traverse the range downward")
    p.add_argument("--torque", default=None, metavar="T",
                   help="input torque, e.g. 100Nm (default: [operating] torque)")
    p.add_argument("--nonlinear", action="store_true",
                   help="NLTV: mesh contact cells with contact loss and backlash (continuation)")
    p.add_argument("--modes", type=int, default=None, metavar="M",
                   help="keep the lowest M elastic modes (default all; --nonlinear at most 12)")
    p.add_argument("--damping", type=float, default=None, metavar="ZETA",
                   help="modal damping ratio (replaces [damping] modal_ratio)")
    p.add_argument("--stability", default="hill", choices=("hill", "monodromy", "none"),
                   help="Floquet multipliers at every point (default hill; --nonlinear: hill "
                        "or none)")
    p.add_argument("--stability-modes", type=int, default=12, metavar="N",
                   help="LTV stability model: lowest N elastic modes (default 12)")
    p.add_argument("--stability-harmonics", type=int, default=6, metavar="N",
                   help="LTV stability model: Hill harmonics (default 6)")
    p.add_argument("--no-harmonic-check", action="store_true",
                   help="LTV: skip the second solve with more harmonics at every point")
    p.add_argument("--orders", type=int, default=5, metavar="K",
                   help="mesh orders whose DTE amplitudes are reported (default 5)")
    p.add_argument("--samples", type=int, default=32, metavar="N",
                   help="samples per mesh cycle of the periodic model (default 32)")
    p.add_argument("--slices", type=int, default=None, metavar="N",
                   help="slices per contact line (default each mesh's slices)")
    p.add_argument("--contact-damping", default="linear", choices=("linear", "contact"),
                   help="--nonlinear: mesh damping always acting (linear, default, as Kahraman "
                        "& Singh) or only while in contact")
    p.add_argument("--out", default=None, metavar="RESULT.nc",
                   help="result file (default <case name>.sweep.nc here)")
    p.add_argument("--csv", default=None, metavar="FILE", help="also write a CSV table")
    p.add_argument("--plot", nargs="?", const="", default=None, metavar="PNG",
                   help="write a plot (default <result>.png)")
    p.add_argument("--json", action="store_true",
                   help="print a JSON summary (peak speeds, max RMS, folds, bifurcations)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep at --out")
    p.add_argument("--overwrite", action="store_true", help="replace an existing result")
    p.set_defaults(func=run)


def _speed(text, option):
    from gearsim.case.units import to_si
    try:
        v = to_si(text, "speed")
    except ValueError as exc:
        raise CaseError(f"{option} = {text} {exc}") from None
    if not v > 0:
        raise CaseError(f"{option} = {text}: must be a positive speed, e.g. 1000rpm")
    return v


def settings_from_args(args):
    """:class:`~gearsim.analyses.hb_sweep.model.SweepSettings` from the parsed options (one line per bad
    option)."""
    from gearsim.analyses.hb_sweep.model import SweepSettings
    from gearsim.case.units import to_si

    torque = None
    if args.torque is not None:
        try:
            torque = to_si(args.torque, "torque")
        except ValueError as exc:
            raise CaseError(f"--torque = {args.torque} {exc}") from None
    H = args.harmonics if args.harmonics is not None else (15 if args.nonlinear else 20)
    s = SweepSettings(harmonics=H, modes=args.modes, nonlinear=args.nonlinear, torque=torque,
                      damping=args.damping, samples=args.samples, slices=args.slices,
                      stability=args.stability, stability_modes=args.stability_modes,
                      stability_harmonics=args.stability_harmonics,
                      check_raise=0 if args.no_harmonic_check else None, orders=args.orders,
                      contact_damping=args.contact_damping)
    try:
        s.validate()
    except CaseError as exc:
        raise CaseError([_option(p) for p in exc.problems]) from None
    return s


def _option(problem: str) -> str:
    """``harmonics = 0: ...`` -> ``--harmonics = 0: ...``."""
    name, _, rest = problem.partition(" = ")
    opt = {"check_raise": "--no-harmonic-check"}.get(name, "--" + name.replace("_", "-"))
    return f"{opt} = {rest}" if rest else problem


def run(args) -> int:
    """Run the subcommand; returns the exit status."""
    from gearsim.case.loader import load_case
    from gearsim.analyses.hb_sweep.output import plot_speed_sweep, summary, write_csv
    from gearsim.analyses.hb_sweep.run import SpeedSweepInterrupted, run_speed_sweep

    if args.resume and args.overwrite:
        raise CaseError("--resume and --overwrite exclude each other")
    if args.points < 2:
        raise CaseError(f"--points = {args.points}: need at least 2")
    a = _speed(args.speed_from, "--from")
    b = _speed(args.speed_to, "--to")
    if a == b:
        raise CaseError(f"--from = --to = {args.speed_from}: give a range")
    settings = settings_from_args(args)
    case = load_case(args.case)
    with open(args.case, "rb") as fh:
        text = fh.read().decode("utf-8")
    out = args.out or f"{os.path.splitext(os.path.basename(args.case))[0]}.sweep.nc"
    try:
        result = run_speed_sweep(case, settings, a, b, points=args.points,
                                 direction=args.direction, out=out, resume=args.resume,
                                 overwrite=args.overwrite, case_text=text)
    except SpeedSweepInterrupted as exc:
        print(f"gearsim sweep: {exc}", file=sys.stderr)
        if exc.run.points:
            print(f"gearsim sweep: partial result in {out}", file=sys.stderr)
        return 130
    ds = result.dataset
    info = summary(ds)
    info["result"] = out
    if args.csv:
        info["csv"] = write_csv(ds, args.csv)
    if args.plot is not None:
        png = args.plot or os.path.splitext(out)[0] + ".png"
        info["plot"] = plot_speed_sweep(ds, png)
    if args.json:
        print(json.dumps(info, indent=1))
        return 0
    _report(info, ds, result)
    return 0


def _report(info, ds, result) -> None:
    reused = getattr(result, "reused", 0)
    print(f"{info['case']}: {info['method']}")
    print(f"  {info['n_points']} points over {info['speed_rpm'][0]:.6g}-{info['speed_rpm'][1]:.6g} "
          f"rpm ({reused} from before), H = {info['harmonics']}, {info['modes']} elastic modes "
          f"(rigid drive-line rotation removed)")
    if info["unbalanced_load"] > 1e-6:
        print(f"  note: the load does net work on the rigid drive-line rotation ("
              f"{100 * info['unbalanced_load']:.3g} % of its gross work, e.g. a tooth ratio "
              f"unlike the radius ratio); with the mean speed imposed the drive takes it")
    if info["undamped_modes"]:
        print(f"  note: {info['undamped_modes']} of the modes have no damping: their Floquet "
              f"multipliers sit on the unit circle (stability marginal; --damping adds modal "
              f"damping)")
    for m, d in info["meshes"].items():
        peaks = ", ".join(f"{s:.5g}" for s in d["peak_speeds_rpm"])
        print(f"  {m}: max DTE RMS {d['max_rms_um']:.4g} um at {d['max_rms_speed_rpm']:.5g} rpm "
              f"({d['max_rms_mesh_frequency_hz']:.5g} Hz); peaks at {peaks} rpm")
    print(f"  stability: {info['stability']}")
    if info["unstable_ranges_rpm"]:
        rng = ", ".join(f"{a:.5g}-{b:.5g}" for a, b in info["unstable_ranges_rpm"])
        print(f"    unstable at {rng} rpm")
    elif info["all_stable"]:
        print("    every point stable")
    if info["folds"]:
        print("  folds at " + ", ".join(f"{f['speed_rpm']:.6g} rpm ({f['mesh_frequency_hz']:.6g} Hz)"
                                        for f in info["folds"]))
    other = [b for b in info["bifurcations"] if b["kind"] != "fold"]
    if other:
        print("  bifurcations: " + ", ".join(f"{b['kind']} at {b['speed_rpm']:.5g} rpm"
                                             for b in other[:10])
              + (f" and {len(other) - 10} more" if len(other) > 10 else ""))
    conv = "converged at every point" if info["harmonics_converged"] else "NOT converged everywhere"
    chg = info["worst_harmonic_change"]
    print(f"  harmonics: {conv} (worst top-energy fraction {info['worst_top_energy_fraction']:.2g}"
          + (f", worst change {chg:.2g})" if chg is not None and math.isfinite(chg) else ")"))
    print(f"  result: {info['result']}" + (f", csv: {info['csv']}" if "csv" in info else "")
          + (f", plot: {info['plot']}" if "plot" in info else ""))
