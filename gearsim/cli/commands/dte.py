"""``gearsim dte CASE --speed 3000rpm --torque 100Nm``: steady-state dynamic transmission error
(``gearsim.load(CASE).dte(speed, torque, ...)``; a speed range runs ``Model.dte_sweep``)."""

from __future__ import annotations

import json
import os

import numpy as np

from gearsim.cli.commands._grid import (add_engine_options, add_model_options,
                                        add_unrecorded_frame_terms, cli_names, counts, is_range,
                                        model_options, save_figure, unrecorded_frame_terms)

RPM = 60.0 / (2.0 * np.pi)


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
    p.add_argument("--check-resolution", action="store_true",
                   help="also solve at twice the samples and report the peak-to-peak change")
    p.add_argument("--out", default="dte", metavar="DIR",
                   help="folder for dte.nc (dte_grid.nc for a speed range) and the plots "
                        "(default ./dte)")
    p.add_argument("--no-plot", action="store_true", help="write only the results file")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    g = p.add_argument_group("point-wise speed sweep (--speed A:B:N)")
    add_engine_options(g, "speed sweep")
    g.add_argument("--resume", action="store_true", help="continue an interrupted sweep")
    g.add_argument("--overwrite", action="store_true", help="replace an existing result")
    add_unrecorded_frame_terms(g)
    p.set_defaults(func=run)


def dte_options(args) -> dict:
    """The keyword arguments of ``Model.dte`` from the options."""
    kw = {**model_options(args), "harmonics": args.harmonics, "tol": args.tol,
          "max_periods": args.max_periods}
    if getattr(args, "check_resolution", False):
        kw["check_resolution"] = True
    return kw


def run(args) -> int:
    import gearsim
    if is_range(args.speed):
        return run_grid(args)
    import warnings
    from gearsim.analyses.dte import UnstableSolutionWarning
    with cli_names(), warnings.catch_warnings():
        warnings.simplefilter("ignore", UnstableSolutionWarning)   # printed below
        result = gearsim.load(args.case).dte(args.speed, args.torque, **dte_options(args))
    os.makedirs(args.out, exist_ok=True)
    files = {"result": result.save(os.path.join(args.out, "dte.nc"))}
    if not args.no_plot:
        files["trace_plot"] = save_figure(
            lambda a, b: (result.plot_trace(a), result.plot_trace(b, quantity="mesh_force")),
            os.path.join(args.out, "dte_trace.png"), figsize=(12, 4.5), ncols=2)
        files["spectrum_plot"] = save_figure(result.plot_spectrum,
                                             os.path.join(args.out, "dte_spectrum.png"))
    if args.json:
        d = result.to_dict()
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
    print(f"  samples per mesh cycle: {s['samples']} ({s.get('samples_reason', 'given')})")
    if "resolution_check" in s:
        rc = s["resolution_check"]
        print(f"  resolution check: peak-to-peak changes by "
              f"{100 * rc['peak_to_peak_change']:.3g} % at {rc['samples_fine']} samples")
    for w in result.warnings:
        print(f"  warning: {w}")
    for m in result.meshes:
        d = result.mesh_summary(m)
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


def run_grid(args) -> int:
    """``--speed A:B:N``: ``Model.dte_sweep`` (one steady state per speed through the sweep
    engine; every finished point stored at once; serial, local or Dask give the same
    numbers)."""
    import gearsim
    from gearsim.jobs import SweepInterrupted
    os.makedirs(args.out, exist_ok=True)
    try:
        with cli_names():
            res = gearsim.load(args.case).dte_sweep(
                args.speed, args.torque, out=os.path.join(args.out, "dte_grid.nc"),
                resume=args.resume, overwrite=args.overwrite, executor=args.executor,
                workers=args.workers, scheduler=args.scheduler,
                unrecorded_frame_terms=unrecorded_frame_terms(args), **dte_options(args))
    except SweepInterrupted:  # main() says it in the command's words (--resume), status 130
        raise
    ds = res.dataset
    rms = ds["dte_rms"].values
    info = {**counts(res), "points": int(ds.sizes["speed"]),
            "speed_rpm": (ds["speed"].values * RPM).tolist(),
            "dte_rms_um": (1e6 * rms).tolist()}
    if not args.no_plot:
        info["tracks_plot"] = save_figure(res.plot_tracks,
                                          os.path.join(args.out, "dte_grid_tracks.png"))
    if args.json:
        print(json.dumps(info, indent=1))
    else:
        for s, r in zip(info["speed_rpm"], rms):
            print(f"{s:10.1f} rpm  DTE rms " + ", ".join(f"{1e6 * x:.4g} um" for x in r))
        print(f"wrote {res.path} ({info['computed']} computed, {info['reused']} reused, "
              f"{info['failed']} failed)")
    return 0
