"""``gearsim campbell CASE --speed 0:10000rpm [--orders 1,2,3] [--rotation-terms]
[--frame-terms | --no-frame-terms]``: natural
frequencies against speed with mesh- and shaft-order lines, crossings marked, modes tracked by
MAC.

A thin wrapper over ``gearsim.load(CASE).campbell(speed, orders=..., ...)`` (``--speed`` text
without a unit is read in rpm).
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

from gearsim.cli.commands.stability import flag_names, save_figure, speed_text
from gearsim.errors import CaseError

RPM = 2 * np.pi / 60.0


def add_parser(sub):
    """Register the subcommand on the ``gearsim`` argument parser."""
    p = sub.add_parser(
        "campbell", help="Campbell diagram: frequencies vs speed, order lines, crossings",
        description="Natural frequencies against input speed (LTI model, eq. 45; with "
                    "--rotation-terms the stationary-frame model of turning flexible plate "
                    "bodies, whose travelling waves split as f +- n f_shaft), with mesh-order "
                    "lines f = k f_mesh and shaft-order lines f = k f_shaft, their crossings "
                    "with the mode lines, and each mode followed through crossings and veering "
                    "by MAC. Python: gearsim.load(CASE).campbell(speed, ...).")
    p.add_argument("case", help="path to a TOML case file")
    p.add_argument("--speed", required=True, metavar="A:B[:N][unit]",
                   help="input speeds, e.g. 0:10000rpm (N = 101 by default; unit rpm by "
                        "default, or rad/s)")
    p.add_argument("--orders", default="1,2,3", metavar="K1,K2,...",
                   help="mesh and shaft orders (default 1,2,3)")
    p.add_argument("--rotation-terms", action="store_true",
                   help="turning flexible bodies seen from the stationary mesh (plate bodies "
                        "with complete cos/sin pairs: odd n_circumferential, no holes); rigid "
                        "gears are unchanged")
    p.add_argument("--frame-terms", action=argparse.BooleanOptionalAction, default=None,
                   help="planetary sets: the Coriolis and centripetal terms of the carrier frame "
                        "at each speed (default: as the case's carrier_frame_terms; "
                        "--no-frame-terms draws the modes at rest)")
    p.add_argument("--modes", type=int, default=None, metavar="N",
                   help="modes followed (default: those below 1.1 x the highest order line, "
                        "at most 30)")
    p.add_argument("--rigid", action="store_true", help="treat every gear body as rigid")
    p.add_argument("--mac-min", type=float, default=0.8, metavar="X",
                   help="smallest MAC between steps before the step is refined (default 0.8)")
    p.add_argument("--out", default=None, metavar="RESULT.nc",
                   help="also save the diagram (netCDF; gearsim.open_result reads it)")
    p.add_argument("--plot", nargs="?", const="", default=None, metavar="PNG",
                   help="write the diagram (default <case name>.campbell.png)")
    p.add_argument("--json", action="store_true",
                   help="print speeds (rad/s), tracked frequencies, order lines and crossings "
                        "as JSON")
    p.set_defaults(func=run)


def parse_orders(text: str) -> list:
    """``1,2,3`` -> [1, 2, 3] (whole numbers >= 1)."""
    try:
        orders = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise CaseError(f"--orders {text}: give whole numbers >= 1, e.g. 1,2,3") from None
    if not orders or min(orders) < 1 or len(set(orders)) != len(orders):
        raise CaseError(f"--orders {text}: give distinct whole numbers >= 1, e.g. 1,2,3")
    return orders


def run(args) -> int:
    """Run the subcommand; returns the exit status."""
    import gearsim
    orders = parse_orders(args.orders)
    model = gearsim.load(args.case)
    try:
        diagram = model.campbell(speed_text(args.speed), orders=orders, n_modes=args.modes,
                                 rotation_terms=args.rotation_terms,
                                 frame_terms=args.frame_terms, rigid=args.rigid,
                                 mac_min=args.mac_min)
    except CaseError as exc:
        raise flag_names(exc) from None
    if args.out:
        diagram.save(args.out)
    plot = None
    if args.plot is not None:
        default = f"{os.path.splitext(os.path.basename(args.case))[0]}.campbell.png"
        plot = save_figure(diagram.plot, args.plot or default)
    if args.json:
        d = diagram.summary()
        if plot:
            d["plot"] = plot
        print(json.dumps(d, indent=1))
        return 0
    s = diagram.speed / RPM
    print(f"{diagram.case_name}: {diagram.frequencies_hz.shape[1]} modes over {s[0]:g}.."
          f"{s[-1]:g} rpm ({s.size} speeds){', rotation terms' if diagram.rotation_terms else ''}"
          f"{', carrier-frame terms' if diagram.frame_terms else ''}")
    for j, (m, lab) in enumerate(zip(diagram.mode_numbers, diagram.labels)):
        f = diagram.frequencies_hz[:, j]
        print(f"  mode {m:>3} {lab:<36} {f[0]:10.1f} .. {f[-1]:10.1f} Hz")
    print(f"  {len(diagram.crossings)} crossings with order lines:")
    for c in diagram.crossings:
        print(f"    mode {c.mode:>3} x {c.line.label:<22} at {c.speed / RPM:10.1f} rpm, "
              f"{c.frequency_hz:9.1f} Hz")
    if plot:
        print(f"  plot: {plot}")
    return 0
