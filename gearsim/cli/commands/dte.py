"""``gearsim dte CASE --speed 3000rpm --torque 100Nm``: steady-state dynamic transmission error."""

from __future__ import annotations

import json
import math
import os

import numpy as np

from gearsim.case.loader import load_case
from gearsim.cli.commands._grid import add_engine_options, axis_from_option, counts, run_points
from gearsim.errors import CaseError
from gearsim.case.units import to_si


def add_parser(sub):
    p = sub.add_parser("dte", help="dynamic transmission error at one speed and torque (LTV/NLTV)",
                       description="Integrates the periodic gear model (time-varying mesh, TE "
                                   "excitation, load) from its static state to the periodic "
                                   "steady state; per mesh: DTE trace and order spectrum, RMS "
                                   "and peak-to-peak, dynamic mesh force and dynamic factor, "
                                   "bearing forces, contact loss (--nonlinear). Writes DIR/dte.nc "
                                   "and two plots.")
    p.add_argument("case", help="path to a TOML case file")
    p.add_argument("--speed", default=None, metavar="S",
                   help="input speed, e.g. 3000rpm (default: [operating] speed); a range "
                        "A:B:N[unit] (e.g. 1000:10000:19rpm) runs a point-wise speed sweep "
                        "through the sweep engine (--executor, checkpoints, --resume)")
    p.add_argument("--torque", default=None, metavar="T",
                   help="input torque, e.g. 100Nm (default: [operating] torque)")
    add_model_options(p)
    p.add_argument("--harmonics", type=int, default=10, metavar="N",
                   help="mesh orders in the spectrum (default 10)")
    p.add_argument("--tol", type=float, default=None,
                   help="relative change of the Poincare section accepted as periodic "
                        "(default 1e-7, 1e-6 with --nonlinear)")
    p.add_argument("--max-periods", type=int, default=2000, metavar="N",
                   help="give up after N base periods (default 2000)")
    p.add_argument("--out", default="dte", metavar="DIR",
                   help="folder for dte.nc and the plots (default ./dte)")
    p.add_argument("--no-plot", action="store_true", help="write only the results file")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    g = p.add_argument_group("point-wise speed sweep (--speed A:B:N)")
    add_engine_options(g, "speed sweep")
    g.add_argument("--resume", action="store_true", help="continue an interrupted sweep")
    g.add_argument("--overwrite", action="store_true", help="replace an existing result")
    p.set_defaults(func=run)


def add_model_options(p, backends=("auto", "cvode", "scipy", "newmark"), default="auto"):
    """Options shared by ``gearsim dte`` and ``gearsim runup``."""
    p.add_argument("--backend", choices=backends, default=default,
                   help=f"time integrator (default {default})")
    p.add_argument("--nonlinear", action="store_true",
                   help="NLTV: contact springs with backlash (contact loss, back contact)")
    p.add_argument("--rotation-terms", action="store_true",
                   help="rotating flexible bodies (pseudo-forces, eq. 16)")
    p.add_argument("--damping", type=float, default=None, metavar="ZETA",
                   help="modal damping ratio added on every elastic mode (e.g. 0.05)")
    p.add_argument("--max-frequency", default=None, metavar="F",
                   help="keep only the modes below F (e.g. 20kHz): faster, see docs/dte.md")
    p.add_argument("--samples", type=int, default=32, metavar="N",
                   help="samples of K and F per mesh cycle (default 32)")
    p.add_argument("--rtol", type=float, default=1e-8, help="cvode/scipy tolerance (default 1e-8)")
    p.add_argument("--max-step", default=None, metavar="DT",
                   help="largest integrator step, e.g. 2us (cvode/scipy)")
    p.add_argument("--steps-per-period", type=int, default=None, metavar="N",
                   help="newmark steps per base period (default 512 for dte, 128 for runup)")


def quantity(value, kind, option, positive=True):
    """``value`` (text with units) in SI, or a one-line CaseError naming ``option``."""
    if value is None:
        return None
    try:
        out = to_si(value, kind)
    except ValueError as exc:
        raise CaseError(f"{option} = {value} {exc}") from None
    if positive and not out > 0:
        raise CaseError(f"{option} = {value}: must be positive")
    return out


def model_options(args) -> dict:
    """Keyword arguments of ``run_dte`` / ``run_runup`` from the shared options."""
    if args.damping is not None and not (math.isfinite(args.damping) and 0 <= args.damping < 1):
        raise CaseError(f"--damping = {args.damping}: a modal damping ratio in [0, 1)")
    if args.samples < 4:
        raise CaseError(f"--samples = {args.samples}: must be >= 4")
    if not (math.isfinite(args.rtol) and 1e-14 <= args.rtol < 1e-2):
        raise CaseError(f"--rtol = {args.rtol}: must be in [1e-14, 1e-2)")
    if args.steps_per_period is not None and args.steps_per_period < 8:
        raise CaseError(f"--steps-per-period = {args.steps_per_period}: must be >= 8")
    return {"nonlinear": args.nonlinear, "rotation_terms": args.rotation_terms,
            "damping": args.damping, "samples": args.samples, "rtol": args.rtol,
            "max_frequency": quantity(args.max_frequency, "frequency", "--max-frequency"),
            "max_step": quantity(args.max_step, "time", "--max-step")}


def run(args) -> int:
    from gearsim.analyses.dte import RPM, run_dte
    from gearsim.results.io import save_result
    case = load_case(args.case)
    if args.speed is not None and ":" in args.speed:
        return run_grid(args, case)
    speed = quantity(args.speed, "speed", "--speed")
    torque = quantity(args.torque, "torque", "--torque", positive=False)
    if speed is None and case.operating.speed is None:
        raise CaseError("--speed: not given and the case has no [operating] speed")
    if args.harmonics < 1:
        raise CaseError(f"--harmonics = {args.harmonics}: must be >= 1")
    if args.max_periods < 2:
        raise CaseError(f"--max-periods = {args.max_periods}: must be >= 2")
    if args.tol is not None and not (math.isfinite(args.tol) and 0 < args.tol < 1):
        raise CaseError(f"--tol = {args.tol}: must be in (0, 1)")
    kw = model_options(args)
    result = run_dte(case, speed, torque, backend=args.backend, harmonics=args.harmonics,
                     tol=args.tol, max_periods=args.max_periods,
                     steps_per_period=args.steps_per_period or 512, **kw)
    os.makedirs(args.out, exist_ok=True)
    files = {"result": save_result(result.to_dataset(), os.path.join(args.out, "dte.nc"))}
    if not args.no_plot:
        files["trace_plot"] = result.plot_trace(os.path.join(args.out, "dte_trace.png"))
        files["spectrum_plot"] = result.plot_spectrum(os.path.join(args.out, "dte_spectrum.png"),
                                                      args.harmonics)
    if args.json:
        d = result.to_dict(args.harmonics)
        d["files"] = files
        print(json.dumps(d, indent=1))
        return 0
    s = result.settings
    print(f"{result.case_name}: {result.speed * RPM:.6g} rpm, {result.torque:.4g} N m, "
          f"{'NLTV' if result.nonlinear else 'LTV'}, backend {result.backend}")
    print(f"  steady state after {result.n_periods} base periods (section change "
          f"{result.error:.2g}, {result.wall_time:.3g} s); {s['n_modes']} of {s['n_modes_all']} "
          f"elastic modes" + (f" (truncation error {s['truncation_error_fluctuation']:.2g})"
                              if s["n_modes"] < s["n_modes_all"] else ""))
    for m in result.meshes:
        d = result.summary(m)
        n_o = min(5, args.harmonics)
        amps = ", ".join(f"{a * 1e6:.3g}" for a in result.order_amplitudes(m, n_o))
        print(f"  {m}: DTE mean {d['dte_mean'] * 1e6:.4g} um, RMS {d['dte_rms'] * 1e6:.4g} um, "
              f"peak-to-peak {d['dte_peak_to_peak'] * 1e6:.4g} um")
        print(f"    orders 1..{n_o} [um]: {amps}")
        print(f"    mesh force: static {d['static_mesh_force']:.5g} N, max "
              f"{d['mesh_force_max']:.5g} N, min {d['mesh_force_min']:.5g} N; dynamic factor "
              f"{d['dynamic_factor']:.4g}")
        if result.nonlinear:
            print(f"    contact loss {100 * d['contact_loss_fraction']:.3g} % of the period, "
                  f"back contact {100 * d['back_contact_fraction']:.3g} %")
        elif d["negative_force_fraction"] > 0:
            print(f"    warning: the linear mesh force is negative for "
                  f"{100 * d['negative_force_fraction']:.3g} % of the period (the mesh would "
                  "lose contact): use --nonlinear")
    for shaft, F in result.bearing_force.items():
        parts = []
        for g in range(F.shape[1] // 6):
            radial = np.hypot(F[:, 6 * g], F[:, 6 * g + 1])
            gear = result.bearing_labels[shaft][6 * g].split(":")[0]
            parts.append(f"{gear} radial {radial.mean():.5g} N (+-{0.5 * np.ptp(radial):.3g})")
        print(f"  bearings {shaft}: " + "; ".join(parts))
    for k, v in files.items():
        print(f"  {k}: {v}")
    return 0


def run_grid(args, case) -> int:
    """``--speed A:B:N``: one steady-state run per speed through :func:`gearsim.jobs.run_sweep`
    (every finished point stored at once; serial, local or Dask give the same numbers)."""
    from gearsim.analyses.dte_grid import DTEPoint
    grid = axis_from_option("speed", args.speed, "--speed", "speed", "rpm", "rad/s",
                            positive=True)
    torque = quantity(args.torque, "torque", "--torque", positive=False)
    kw = model_options(args)
    kw.update(backend=args.backend, tol=args.tol, max_periods=args.max_periods,
              steps_per_period=args.steps_per_period or 512)
    with open(args.case, encoding="utf-8") as fh:
        text = fh.read()
    point = DTEPoint(text, os.path.abspath(args.case), torque, args.harmonics,
                     tuple(sorted(kw.items())), tuple(m.name for m in case.meshes))
    run = run_points("dte", point, grid, args, case, text, "dte_grid.nc")
    if run is None:
        return 130
    ds = run.dataset
    rms = ds["dte_rms"].values
    info = {**counts(run), "points": int(ds.sizes["speed"]),
            "speed_rpm": (ds["speed"].values / (2 * np.pi / 60)).tolist(),
            "dte_rms_um": (1e6 * rms).tolist()}
    if args.json:
        print(json.dumps(info, indent=1))
    else:
        for s, r in zip(info["speed_rpm"], rms):
            print(f"{s:10.1f} rpm  DTE rms " + ", ".join(f"{1e6 * x:.4g} um" for x in r))
        print(f"wrote {run.path} ({info['computed']} computed, {info['reused']} reused, "
              f"{info['failed']} failed)")
    return 0
