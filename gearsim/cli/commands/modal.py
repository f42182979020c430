"""``gearsim modal CASE``: natural frequencies and labelled modes of the LTI model (eq. 45),
with orientation (§9) and Ritz-convergence studies and mode-shape pictures."""

from __future__ import annotations

import json
import os

import numpy as np

from gearsim.case.loader import load_case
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
    from gearsim.analyses.modal import run_modal
    from gearsim.assembly.lti import build_lti_model
    case = load_case(args.case)
    if args.rigid:
        from gearsim.case.spec import with_rigid_bodies
        case = with_rigid_bodies(case)
    n_modes = args.modes
    if args.convergence:
        from gearsim.analyses.studies import convergence_study
        if not any(g.body.model == "plate" for g in case.gears):
            raise CaseError("--convergence needs at least one gear with body.model = plate")
        bases = [(3, 5), (4, 7), (5, 8), (7, 11), (9, 13), (11, 15)]
        study = convergence_study(case, bases, n_modes or 16)
        print(json.dumps(study.to_dict(), indent=1) if args.json else study.table())
        return 0
    model = build_lti_model(case)
    if args.orientation:
        from gearsim.analyses.studies import orientation_study
        study = orientation_study(model, parse_range(args.orientation), n_modes or 20)
        if args.plot:
            os.makedirs(args.out, exist_ok=True)
            study.plot(os.path.join(args.out, "orientation.png"))
        if args.json:
            print(json.dumps(study.to_dict(), indent=1))
        else:
            print(f"{case.name}: frequencies [Hz] against mesh position theta*")
            print(f"{'theta*':>8} " + " ".join(f"{k + 1:>7}" for k in range(study.frequencies_hz.shape[1])))
            for th, row in zip(study.theta, study.frequencies_hz):
                print(f"{np.degrees(th):8.2f} " + " ".join(f"{x:7.1f}" for x in row))
            print(f"{'spread':>8} " + " ".join(f"{x:7.2f}" for x in study.spread_hz()))
        return 0
    result = run_modal(model, n_modes=n_modes)
    if args.plot:
        from gearsim.results.plots import plot_mode_shapes
        os.makedirs(args.out, exist_ok=True)
        plot_mode_shapes(model, result, os.path.join(args.out, "modes.png"))
    if args.json:
        print(json.dumps(result.to_dict(), indent=1))
    else:
        print(f"{case.name}: {len(result.frequencies_hz)} modes")
        print(result.table())
        if args.plot:
            print(f"mode shapes: {os.path.join(args.out, 'modes.png')}")
    return 0
