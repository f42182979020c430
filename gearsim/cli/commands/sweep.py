"""``gearsim sweep CASE --from 1000rpm --to 10000rpm``: steady-state DTE against speed by
harmonic balance, a thin wrapper over ``gearsim.load(CASE).hb_sweep(...)``
(:func:`gearsim.analyses.hb_sweep.hb_sweep`): parse, call, print, save the CSV and the plot."""

from __future__ import annotations

import json
import math
import os
import re
import sys

import numpy as np

from gearsim.cli.commands._grid import add_unrecorded_frame_terms, unrecorded_frame_terms
from gearsim.errors import CaseError


def add_parser(sub):
    """Register the subcommand on the ``gearsim`` argument parser."""
    p = sub.add_parser(
        "sweep", help="steady-state DTE against speed by harmonic balance (LTV or NLTV)",
        description="Steady-state dynamic transmission error against input speed. LTV (the "
                    "paper's linear periodic model): one harmonic-balance solve per speed of a "
                    "uniform grid, with the Floquet multipliers of the homogeneous system "
                    "(the monodromy matrix, or Hill's method) and a harmonic-count check at every "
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
    p.add_argument("--stability", default=None, choices=("monodromy", "hill", "none"),
                   help="Floquet multipliers at every point (default monodromy; --nonlinear: "
                        "hill, the default, or none; multi-frequency route: none, the default, "
                        "or hill, the quasi-periodic Hill estimate)")
    p.add_argument("--stability-modes", type=int, default=12, metavar="N",
                   help="LTV stability model: lowest N elastic modes (default 12)")
    p.add_argument("--stability-harmonics", type=int, default=6, metavar="N",
                   help="LTV stability model: harmonics of --stability hill (default 6)")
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
    p.add_argument("--route", default="auto", choices=("auto", "single", "multi"),
                   help="single-frequency harmonic balance on the common period, or the "
                        "multi-frequency one on the torus of mesh and shaft phases (sidebands, "
                        "two-stage trains); auto: multi when the common period is long "
                        "(default auto; the route taken and why are printed)")
    p.add_argument("--qp-orders", type=int, nargs="+", default=None, metavar="P",
                   help="multi-frequency route: harmonic orders, one for all base phases or one "
                        "per phase (default mesh 8, shaft 3)")
    p.add_argument("--qp-truncation", default="box", choices=("box", "total"),
                   help="multi-frequency route: box or total-degree harmonic set (default box)")
    p.add_argument("--out", default=None, metavar="RESULT.nc",
                   help="result file (default <case name>.sweep.nc here)")
    p.add_argument("--csv", default=None, metavar="FILE", help="also write a CSV table")
    p.add_argument("--plot", nargs="?", const="", default=None, metavar="PNG",
                   help="write a plot (default <result>.png)")
    p.add_argument("--json", action="store_true",
                   help="print the result's summary as JSON (SI units: m, rad/s, Hz)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep at --out")
    add_unrecorded_frame_terms(p)
    p.add_argument("--overwrite", action="store_true", help="replace an existing result")
    p.set_defaults(func=run)


#: Library argument names -> the options that set them.
OPTIONS = {"speed": "--from/--to", "harmonic_check": "--no-harmonic-check",
           "out": "--out",
           "check_raise": "--no-harmonic-check"}


def _option(name: str) -> str:
    return OPTIONS.get(name, "--" + name.replace("_", "-"))


def _flags(line: str) -> str:
    """A library message in option terms: ``harmonics = 0: ...`` -> ``--harmonics = 0: ...``,
    ``resume=True`` -> ``--resume``, ``damping=0.02`` -> ``--damping 0.02``."""
    m = re.match(r"^([a-z_]+)( = |: )", line)
    if m and m.group(1) not in ("point",):
        line = _option(m.group(1)) + line[len(m.group(1)):]
    line = re.sub(r"\b(resume|overwrite)=True\b", lambda k: "--" + k.group(1), line)
    line = re.sub(r"\bunrecorded_frame_terms=(True|False)\b",
                  lambda k: "--unrecorded-frame-terms " + ("on" if k.group(1) == "True"
                                                           else "off"), line)
    return re.sub(r"\b(damping)=([0-9.]+)", lambda k: f"--{k.group(1)} {k.group(2)}", line)


def _speed(text, option):
    from gearsim.case.units import as_si
    try:
        return as_si(text, "speed", option, positive=True)
    except CaseError as exc:
        raise CaseError([_flags(p) for p in exc.problems]) from None


def call_args(args) -> dict:
    """The keyword arguments of ``model.hb_sweep`` from the parsed options."""
    if args.points < 2:
        raise CaseError(f"--points = {args.points}: need at least 2")
    a = _speed(args.speed_from, "--from")
    b = _speed(args.speed_to, "--to")
    if a == b:
        raise CaseError(f"--from = --to = {args.speed_from}: give a range")
    H = args.harmonics if args.harmonics is not None else (15 if args.nonlinear else 20)
    return dict(speed=np.linspace(a, b, args.points), torque=args.torque, harmonics=H,
                damping=args.damping, nonlinear=args.nonlinear, modes=args.modes,
                direction=args.direction, stability=args.stability,
                stability_modes=args.stability_modes,
                stability_harmonics=args.stability_harmonics,
                harmonic_check=not args.no_harmonic_check, orders=args.orders,
                samples=args.samples, slices=args.slices, contact_damping=args.contact_damping,
                route=args.route, qp_truncation=args.qp_truncation,
                qp_orders=(None if args.qp_orders is None else args.qp_orders[0]
                           if len(args.qp_orders) == 1 else list(args.qp_orders)))


def run(args) -> int:
    """Run the subcommand; returns the exit status."""
    import gearsim
    from gearsim.analyses.hb_sweep.output import csv_text
    from gearsim.jobs.engine import SweepInterrupted
    from gearsim.safe_write import write_file_bytes

    if args.resume and args.overwrite:
        raise CaseError("--resume and --overwrite exclude each other")
    kw = call_args(args)
    out = args.out or f"{os.path.splitext(os.path.basename(args.case))[0]}.sweep.nc"
    try:
        model = gearsim.load(args.case)
        result = model.hb_sweep(**kw, out=out, resume=args.resume, overwrite=args.overwrite,
                                unrecorded_frame_terms=unrecorded_frame_terms(args))
    except CaseError as exc:
        raise CaseError([_flags(p) for p in exc.problems], exc.source) from None
    except SweepInterrupted as exc:
        print(f"gearsim sweep: {_flags(str(exc))}", file=sys.stderr)
        return 130
    from gearsim.results.spectrum import OrderSpectrumResult
    if isinstance(result, OrderSpectrumResult):
        return _spectrum_output(args, result, out)
    info = result.summary()
    info["result"] = out
    if args.csv:
        text = csv_text(result).encode("utf-8")
        write_file_bytes(args.csv, text)
        info["csv"] = args.csv
    if args.plot is not None:
        info["plot"] = _plot(args, out, (8, 5.5), lambda fig: result.plot_dte(ax=fig.subplots()))
    if args.json:
        print(json.dumps(info, indent=1))
        return 0
    _report(info, result)
    return 0


RPM, UM = 30 / math.pi, 1e6      # display units


def _plot(args, out, size, draw) -> str:
    """Draw a figure of ``size`` inches with ``draw(fig)`` and write it to ``--plot`` (default:
    beside the result file); returns the path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from gearsim.cli.commands._figure import write_figure
    png = args.plot or os.path.splitext(out)[0] + ".png"
    fig = plt.figure(figsize=size)
    draw(fig)
    fig.tight_layout()
    write_figure(fig, png, dpi=110)
    plt.close(fig)
    return png


def _spectrum_output(args, result, out) -> int:
    """Print, plot and tabulate a multi-frequency sweep (an order spectrum)."""
    info = result.summary()
    info["result"] = out
    if args.csv:
        from gearsim.safe_write import write_file_bytes
        write_file_bytes(args.csv, spectrum_csv(result).encode("utf-8"))
        info["csv"] = args.csv
    if args.plot is not None:
        def draw(fig):
            a1, a2 = fig.subplots(1, 2)
            result.plot_spectrum(ax=a1)
            result.plot_waterfall(ax=a2)
        info["plot"] = _plot(args, out, (12, 5), draw)
    if args.json:
        print(json.dumps(info, indent=1))
        return 0
    print(f"{result.attrs.get('case_name', '')}: route {info['route']}: {info['route_reason']}")
    print(f"  {info['n_speed']} speeds, {info['n_lines']} lines on the phases {info['phases']} "
          f"(orders {result.attrs.get('harmonic_orders', '')}, "
          f"{result.attrs.get('truncation', '')} truncation)")
    for m in result.meshes:
        print(f"  {m}: largest lines: " + "; ".join(info[f"top_lines_{m}"][:5]))
    print(f"  stability: {result.attrs.get('stability', 'none')}"
          + (f": {info['n_unstable']} unstable of {info['n_speed']} speeds (largest real "
             f"exponent {info['max_real_exponent_per_s']:.4g} 1/s)" if "n_unstable" in info else ""))
    print(f"  result: {out}" + (f", csv: {info['csv']}" if "csv" in info else "")
          + (f", plot: {info['plot']}" if "plot" in info else ""))
    return 0


def spectrum_csv(result, floor: float = 1e-6) -> str:
    """CSV rows ``speed_rpm, mesh, order, line, amplitude_um`` of the lines above ``floor`` x
    the largest."""
    amp = result.amplitude
    top = max(float(amp[..., 1:].max()) if amp.size else 0.0, 1e-300)
    rows = ["speed_rpm,mesh,order,line,amplitude_um"]
    for i, s in enumerate(result.speed):
        for mi, m in enumerate(result.meshes):
            for j in np.argsort(result.order):
                if j and amp[i, mi, j] >= floor * top:
                    rows.append(f"{s * RPM:.6g},{m},{result.order[j]:.8g},"
                                f"\"{result.labels[j]}\",{amp[i, mi, j] * UM:.8g}")
    return "\n".join(rows) + "\n"


def _report(info, result) -> None:
    print(f"{info['case']}: {info['method']}")
    print(f"  route: {result.route}: {result.dataset.attrs.get('route_reason', '')}")
    print(f"  {info['n_points']} points over {info['speed_min_rad_s'] * RPM:.6g}-"
          f"{info['speed_max_rad_s'] * RPM:.6g} rpm ({result.reused} from before), "
          f"H = {info['harmonics']}, {info['modes']} elastic modes (rigid drive-line rotation "
          f"removed), modal damping {100 * info['modal_damping_ratio']:.3g} %")
    if info["unbalanced_load"] > 1e-6:
        print(f"  note: the load does net work on the rigid drive-line rotation ("
              f"{100 * info['unbalanced_load']:.3g} % of its gross work, e.g. a tooth ratio "
              f"unlike the radius ratio); with the mean speed imposed the drive takes it")
    if info["undamped_modes"]:
        print(f"  note: {info['undamped_modes']} of the modes have no damping: their Floquet "
              f"multipliers sit on the unit circle (stability marginal; --damping adds modal "
              f"damping)")
    for m, d in info["meshes"].items():
        peaks = ", ".join(f"{s * RPM:.5g}" for s in d["peak_speeds_rad_s"])
        print(f"  {m}: max DTE RMS {d['max_rms_m'] * UM:.4g} um at "
              f"{d['max_rms_speed_rad_s'] * RPM:.5g} rpm ({d['max_rms_mesh_frequency_hz']:.5g} Hz)"
              f"; peaks at {peaks} rpm")
    print(f"  stability: {info['stability']}")
    if info["unstable_ranges_rad_s"]:
        rng = ", ".join(f"{a * RPM:.5g}-{b * RPM:.5g}" for a, b in info["unstable_ranges_rad_s"])
        print(f"    unstable at {rng} rpm")
    elif info["all_stable"]:
        print("    every point stable")
    if info["folds"]:
        print("  folds at " + ", ".join(f"{f['speed_rad_s'] * RPM:.6g} rpm "
                                        f"({f['mesh_frequency_hz']:.6g} Hz)"
                                        for f in info["folds"]))
    other = [b for b in info["bifurcations"] if b["kind"] != "fold"]
    if other:
        print("  bifurcations: " + ", ".join(f"{b['kind']} at {b['speed_rad_s'] * RPM:.5g} rpm"
                                             for b in other[:10])
              + (f" and {len(other) - 10} more" if len(other) > 10 else ""))
    conv = "converged at every point" if info["harmonics_converged"] else "NOT converged everywhere"
    chg = info["worst_harmonic_change"]
    top = info["worst_top_energy_fraction"]
    print(f"  harmonics: {conv} (worst top-energy fraction {top if top is None else f'{top:.2g}'}"
          + (f", worst change {chg:.2g})" if chg is not None and math.isfinite(chg) else ")"))
    print(f"  result: {info['result']}" + (f", csv: {info['csv']}" if "csv" in info else "")
          + (f", plot: {info['plot']}" if "plot" in info else ""))
