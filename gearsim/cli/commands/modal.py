"""``gearsim modal CASE``: natural frequencies and labelled modes of the LTI model (eq. 45),
with orientation (§9) and Ritz-convergence studies and mode-shape pictures."""

from __future__ import annotations

import json
import os

import numpy as np

import gearsim
from gearsim.cli.commands._figure import save, use_agg
from gearsim.errors import CaseError
from gearsim.case.units import to_si


def add_parser(sub):
    p = sub.add_parser("modal", help="natural frequencies and mode labels (LTI, eq. 45)",
                       description="Natural frequencies of the time-averaged (LTI) model, each "
                                   "mode labelled by its dominant motion; where the case names "
                                   "a reference table, the published value and the error %% "
                                   "are shown beside it.")
    p.add_argument("case", help="path to a TOML case file")
    p.add_argument("--modes", type=int, default=None, metavar="N", help="show the lowest N modes")
    p.add_argument("--rigid", action="store_true",
                   help="treat every gear body as rigid (6 coordinates per gear)")
    p.add_argument("--orientation", metavar="A:B:STEP",
                   help="frequencies against mesh position theta*, e.g. 0:60:5deg (holes "
                        "moving past the mesh, paper §9)")
    p.add_argument("--convergence", action="store_true",
                   help="table of frequencies against the plate Ritz basis (Nr, Ntheta)")
    p.add_argument("--plot", action="store_true", help="write mode-shape (or orientation) plots")
    p.add_argument("--out", default="modal", metavar="DIR", help="folder for plots (default ./modal)")
    p.add_argument("--json", action="store_true",
                   help='print {"frequencies_hz": [...], "labels": [...], ...} on stdout')
    p.set_defaults(func=run)


def parse_range(text: str, option: str = "--orientation") -> np.ndarray:
    """``A:B:STEP[unit]`` (unit on any part, default deg) -> angles [rad], B included."""
    parts = text.split(":")
    if len(parts) != 3:
        raise CaseError(f"{option} = {text} must be A:B:STEP, e.g. 0:60:5deg")
    unit = "deg"
    for u in ("deg", "rad"):
        if parts[2].strip().endswith(u):
            unit = u
    vals = []
    for part in parts:
        part = part.strip()
        if not part.endswith(("deg", "rad")):
            part += f" {unit}"
        try:
            vals.append(to_si(part, "angle"))
        except ValueError as exc:
            raise CaseError(f"{option} = {text}: {part} {exc}") from None
    a, b, step = vals
    if step <= 0 or b < a:
        raise CaseError(f"{option} = {text} needs STEP > 0 and B >= A")
    n = int(np.floor((b - a) / step + 1e-9)) + 1
    if n > 2000:
        raise CaseError(f"{option} = {text} gives {n} angles; at most 2000")
    return a + step * np.arange(n)


def run(args) -> int:
    if args.plot:
        use_agg()
    model = gearsim.load(args.case)
    if args.rigid:
        model = model.rigid()
    if args.convergence:
        try:
            study = model.convergence_study(n_modes=args.modes or 16)
        except CaseError as exc:
            raise CaseError(str(exc).replace("convergence_study", "--convergence")) from None
        print(json.dumps(study.to_dict(), indent=1) if args.json else study.table())
        return 0
    if args.orientation:
        study = model.orientation_study(parse_range(args.orientation), n_modes=args.modes or 20)
        if args.plot:
            os.makedirs(args.out, exist_ok=True)
            save(study.plot().figure, os.path.join(args.out, "orientation.png"))
        if args.json:
            print(json.dumps(study.to_dict(), indent=1))
        else:
            print(f"{model.case.name}: frequencies [Hz] against mesh position theta*")
            print(study.table())
        return 0
    result = model.modal(n_modes=args.modes)
    if args.plot:
        os.makedirs(args.out, exist_ok=True)
        save(result.plot_mode_shapes()[0].figure, os.path.join(args.out, "modes.png"), dpi=110)
    if args.json:
        print(json.dumps(result.to_dict(), indent=1))
    else:
        print(f"{model.case.name}: {len(result.frequencies_hz)} modes")
        print(result.table())
        if args.plot:
            print(f"mode shapes: {os.path.join(args.out, 'modes.png')}")
    return 0

