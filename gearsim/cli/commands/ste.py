"""``gearsim ste CASE --torque 100Nm``: loaded static transmission error over a mesh cycle."""

from __future__ import annotations

import json
import os

from gearsim.case.loader import load_case
from gearsim.errors import CaseError
from gearsim.case.units import to_si


def add_parser(sub):
    p = sub.add_parser("ste", help="loaded static transmission error over a mesh cycle",
                       description="Static equilibrium of one mesh at a torque over one mesh "
                                   "cycle, slices free to lose contact: loaded STE (peak-to-"
                                   "peak, mesh-order harmonics) and mesh stiffness against "
                                   "the mesh position theta*.")
    p.add_argument("case", help="path to a TOML case file")
    p.add_argument("--torque", default=None, metavar="T",
                   help="torque on the driving gear, e.g. 100Nm (default: [operating] torque)")
    p.add_argument("--mesh", default=None, metavar="NAME", help="which mesh (default the first)")
    p.add_argument("--slices", type=int, default=None, metavar="N",
                   help="slices per contact line (default the mesh's slices)")
    p.add_argument("--samples", type=int, default=64, metavar="N",
                   help="mesh positions over the cycle (default 64)")
    p.add_argument("--torsion", action="store_true",
                   help="only the driving gear's rotation (rigid gears and bearings)")
    p.add_argument("--harmonics", type=int, default=5, metavar="N",
                   help="mesh-order harmonics to report (default 5)")
    p.add_argument("--plot", action="store_true", help="write ste.png (STE and mesh stiffness)")
    p.add_argument("--out", default="ste", metavar="DIR", help="folder for the plot (default ./ste)")
    p.add_argument("--json", action="store_true",
                   help="print contact ratios, STE peak-to-peak and harmonics, mesh stiffness "
                        "mean and fluctuation (and the curves) as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from gearsim.analyses.static_te import loaded_static_te, plot_static_te
    case = load_case(args.case)
    torque = None
    if args.torque is not None:
        try:
            torque = to_si(args.torque, "torque")
        except ValueError as exc:
            raise CaseError(f"--torque = {args.torque} {exc}") from None
    if args.slices is not None and args.slices < 1:
        raise CaseError(f"--slices = {args.slices} must be >= 1")
    mesh = args.mesh if args.mesh is not None else 0
    result = loaded_static_te(case, mesh, torque, samples=args.samples, slices=args.slices,
                              dofs="torsion" if args.torsion else "all")
    plot = None
    if args.plot:
        os.makedirs(args.out, exist_ok=True)
        plot = plot_static_te(result, os.path.join(args.out, "ste.png"))
    if args.json:
        d = result.to_dict(args.harmonics)
        if plot:
            d["plot"] = plot
        print(json.dumps(d, indent=1))
        return 0
    cr = result.contact_ratios
    k = result.mesh_stiffness
    print(f"{case.name}: mesh {result.mesh}, T = {result.torque:.4g} N m (W = {result.load:.4g} N)")
    print(f"  contact ratios: transverse {cr['transverse']:.4f}, overlap {cr['overlap']:.4f}, "
          f"total {cr['total']:.4f}")
    print(f"  loaded STE: mean {result.ste.mean() * 1e6:.4g} um, peak-to-peak "
          f"{result.peak_to_peak * 1e6:.4g} um")
    harm = ", ".join(f"{h * 1e6:.3g}" for h in result.harmonics(args.harmonics))
    print(f"  STE harmonics (mesh orders 1..{args.harmonics}) [um]: {harm}")
    print(f"  mesh stiffness: mean {k.mean() * 1e-6:.4g} N/um, fluctuation "
          f"{(k.max() - k.min()) * 1e-6:.4g} N/um ({100 * (k.max() - k.min()) / k.mean():.3g} %)")
    if plot:
        print(f"  plot: {plot}")
    return 0
